//! Occlusion feedback culling (Li, Mueller and Kaufman's occlusion clipping; the ray-guided
//! renderers): before a brick is read, its footprint is tested against the *real* image
//! composited so far, plus the POF lower bounds of the bricks already decided but not yet
//! cast; it is culled when every pixel its box covers is past the threshold there. Without
//! POFs the real image alone decides.
//!
//! The frame decides in batches of visibility order (the lookahead): batch n is decided
//! against the image after batches ..n−2 were cast plus the bounds of batch n−1 and of the
//! bricks of batch n kept so far, and is read while batch n−1 is cast. So what is culled
//! depends on the batch size, never on timing or the thread count. A batch is decided by
//! screen tile (`DecisionTile::decide`), the tiles in parallel, and a tile may decide as
//! soon as its own pixels hold the image it needs (the frame fuses deciding with casting:
//! `render::rounds`). A tile knows only its own verdicts, so a kept brick's pending credit
//! is added on the tiles where one of its pixels kept it, not on the rest of its footprint:
//! the verdicts depend on the fixed `DECISION_TILE` edge too, and keep at least what
//! crediting the whole footprint would (fewer credits, less culled). The test
//! `render::feedback_verdicts` pins them to this definition with a sequential reference.
//!
//! Conservative: a culled brick's covered pixels are past T in an estimate that is at most
//! the opacity the frame really reaches in front of it (real image ∪ lower bounds of bricks
//! that will be cast), so culling changes no pixel by more than 1 − T.

use super::columns;
use super::pending::PendingCredits;
use crate::frame::FrameContext;
use crate::pof::BrickBound;
use glam::{DVec3, Vec3};

/// Tile edge of the decision pass: each tile's verdicts depend on its own pixels only, and
/// on this edge (what a tile credits is its own), so it stays fixed.
pub(crate) const DECISION_TILE: usize = 64;
const _: () = assert!(DECISION_TILE <= 64, "a tile row is one u64 of open pixels");

/// What feedback culling reads of the image composited so far.
pub(crate) trait CompositedImage: Sync {
    /// Transmittance of pixel (i, j) so far.
    fn transmittance(&self, i: usize, j: usize) -> f32;
}

/// What credits the bricks decided but not yet cast: every placed brick's POF bound
/// (`cull::pof::brick_bounds`, the frame's one computation, shared with POF culling).
pub(crate) struct PendingBounds<'a> {
    /// Per brick of `ctx.bricks`, its bound.
    pub bounds: &'a [BrickBound],
    /// World spacing.
    pub spacing: DVec3,
}

/// The feedback culler of one frame: per decision tile, the POF credits of the two batches
/// that may be pending (decided, not yet in the image), a ring indexed by batch parity.
///
/// A batch is decided tile by tile (`DecisionTile::decide`, the tiles in any order or in
/// parallel, each after its own pixels hold the image it needs); a brick is kept when any
/// tile keeps it.
pub(crate) struct FeedbackCull {
    /// Transmittance at or below which a pixel counts as opaque: 1 − T.
    t_opaque: f32,
    width: usize,
    height: usize,
    tiles: Vec<DecisionTile>,
}

/// One `DECISION_TILE` square of the frame and the credits pending on its pixels.
pub(crate) struct DecisionTile {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
    /// What the kept bricks of the batches of either parity credit its pixels.
    pending: PendingCredits,
    /// Per pixel row, bit k: pixel x0 + k was not opaque in the real image when last read
    /// (all its pixels at the frame's start). The image only darkens, so a cleared bit stays
    /// true, and a scan skips 64 opaque pixels with one test; the pixels it still reads are
    /// those it read before, in the same order: the same verdicts.
    open: Vec<u64>,
}

/// One batch to decide (`FeedbackCull::batch`): its bricks and what credits each while it
/// is pending.
pub(crate) struct Batch<'a> {
    n: usize,
    bricks: &'a [usize],
    /// Per slot, whether its POF bound claims anything.
    credits: Vec<bool>,
    /// The frame's bounds, per brick of ctx.bricks.
    bounds: Option<&'a [BrickBound]>,
    spacing: Vec3,
    t_opaque: f32,
}

impl FeedbackCull {
    /// A culler for a `width` × `height` frame at opacity `threshold`.
    pub(crate) fn new(width: usize, height: usize, threshold: f64) -> FeedbackCull {
        let mut tiles = Vec::new();
        for y0 in (0..height).step_by(DECISION_TILE) {
            for x0 in (0..width).step_by(DECISION_TILE) {
                let (x1, y1) = (
                    (x0 + DECISION_TILE).min(width),
                    (y0 + DECISION_TILE).min(height),
                );
                let mut tile = DecisionTile {
                    x0,
                    y0,
                    x1,
                    y1,
                    pending: PendingCredits::new(x0, y0, x1, y1),
                    open: Vec::new(),
                };
                tile.open_all();
                tiles.push(tile);
            }
        }
        FeedbackCull {
            t_opaque: (1.0 - threshold) as f32,
            width,
            height,
            tiles,
        }
    }

    /// A culler for a frame as `new`, reusing `spare` (an earlier frame's) when it has the
    /// same size: nothing pending, and no fresh megabytes to fault in every frame.
    pub(crate) fn reuse(
        spare: Option<FeedbackCull>,
        width: usize,
        height: usize,
        threshold: f64,
    ) -> FeedbackCull {
        match spare {
            Some(mut f) if (f.width, f.height) == (width, height) => {
                f.t_opaque = (1.0 - threshold) as f32;
                for t in &mut f.tiles {
                    t.pending.clear(0);
                    t.pending.clear(1);
                    t.open_all();
                }
                f
            }
            _ => FeedbackCull::new(width, height, threshold),
        }
    }

    /// Batch number `n`, the bricks `bricks` (indices into ctx.bricks, in visibility order),
    /// ready to decide; `bounds` (if any) credits the kept bricks until they are cast.
    pub(crate) fn batch<'a>(
        &self,
        n: usize,
        bricks: &'a [usize],
        bounds: Option<&PendingBounds<'a>>,
    ) -> Batch<'a> {
        Batch {
            n,
            bricks,
            credits: bricks
                .iter()
                .map(|&bi| bounds.is_some_and(|p| !p.bounds[bi].is_zero()))
                .collect(),
            bounds: bounds.map(|p| p.bounds),
            spacing: bounds.map_or(Vec3::ONE, |p| p.spacing.as_vec3()),
            t_opaque: self.t_opaque,
        }
    }

    /// The decision tiles, in row-major order (`DECISION_TILE` squares from the top left).
    pub(crate) fn tiles_mut(&mut self) -> &mut [DecisionTile] {
        &mut self.tiles
    }
}

impl Batch<'_> {
    /// Its bricks, indices into ctx.bricks.
    pub(crate) fn bricks(&self) -> &[usize] {
        self.bricks
    }
}

impl DecisionTile {
    /// Every pixel open: the start of a frame.
    fn open_all(&mut self) {
        let row = columns(0, self.x1 - self.x0);
        self.open.clear();
        self.open.resize(self.y1 - self.y0, row);
    }

    /// Its top-left pixel.
    pub(crate) fn origin(&self) -> (usize, usize) {
        (self.x0, self.y0)
    }

    /// Decides `batch` (number n) in this tile: sets `keep[slot]` (one per slot, false on
    /// entry) where a pixel of this tile keeps the brick. Batches are decided in order;
    /// `image` must hold, on this tile's pixels, every batch before n − 1 cast and no later
    /// one.
    pub(crate) fn decide(
        &mut self,
        ctx: &FrameContext,
        batch: &Batch,
        image: &impl CompositedImage,
        keep: &mut [bool],
    ) {
        let (t_opaque, w, sp) = (batch.t_opaque, ctx.camera.width, batch.spacing);
        let cur = batch.n % 2;
        let t = self;
        // This slot held batch n − 2, which is in the image now.
        t.pending.clear(cur);
        assert_eq!(keep.len(), batch.bricks.len(), "a verdict per slot");
        for (slot, &bi) in batch.bricks.iter().enumerate() {
            let b = &ctx.bricks[bi];
            let (bx0, by0) = (b.rect.x0.max(t.x0), b.rect.y0.max(t.y0));
            let (bx1, by1) = (b.rect.x1.min(t.x1), b.rect.y1.min(t.y1));
            if bx0 >= bx1 || by0 >= by1 {
                continue;
            }
            // Kept as soon as one covered pixel is not yet opaque.
            let cols = columns(bx0 - t.x0, bx1 - t.x0);
            let mut seen = false;
            'scan: for j in by0..by1 {
                let row = j - t.y0;
                let mut open = t.open[row] & cols;
                while open != 0 {
                    let k = open.trailing_zeros() as usize;
                    open &= open - 1;
                    let i = t.x0 + k;
                    let tr = image.transmittance(i, j);
                    if tr <= t_opaque {
                        t.open[row] &= !(1 << k);
                        continue;
                    }
                    // The chord first: the pending depth is the same whenever it is folded
                    // (its terms in list order), and most pixels of a footprint's rectangle
                    // that are asked about lie outside the box itself.
                    if ctx
                        .rays
                        .get(j * w + i)
                        .chord(b.place.lo, b.place.hi, ctx.delta)
                        <= 0.0
                    {
                        continue;
                    }
                    let p = t.pending.at(ctx, i, j, batch.bounds, sp);
                    if p > 0.0 && tr * (-p).exp() <= t_opaque {
                        continue;
                    }
                    seen = true;
                    break 'scan;
                }
            }
            if !seen {
                continue;
            }
            keep[slot] = true;
            if batch.credits[slot] {
                t.pending.push(cur, bi);
            }
        }
    }
}
