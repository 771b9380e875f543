//! Feedback culling's pending credits on one decision tile: the POF lower bounds of the bricks
//! kept but not yet cast, per pixel, summed only when the pixel is asked about.
//!
//! Feedback culling asks for a pixel's pending optical depth only where the real image is not
//! yet opaque, and mostly at the first pixels of a brick's footprint (a brick is kept at its
//! first pixel that is not past T). Crediting every pixel of every kept brick at once, as POF
//! culling must, cost about a fifth of a warm frame. So the kept bricks of each batch parity
//! are listed, and a pixel asked about folds in the bricks listed since it was last asked, in
//! list order: the same terms, added in the same order, as crediting at once, hence the same
//! bits. Crediting at once skipped pixels already opaque in the real image (they decide
//! nothing again); a pixel asked about is not opaque now, and the image only darkens, so it
//! was not opaque then either, and gets the same terms.

use crate::frame::FrameContext;
use crate::pof::BrickBound;
use glam::Vec3;

/// The pending credits of one decision tile, for the two batches that may be pending (a ring
/// indexed by batch parity).
pub(crate) struct PendingCredits {
    x0: usize,
    y0: usize,
    w: usize,
    /// Per parity, the kept bricks with a bound (indices into ctx.bricks), in decision order.
    lists: [Vec<u32>; 2],
    /// Per parity, the generation of its list; a pixel that saw another holds nothing of it.
    stamp: [u32; 2],
    /// The last generation handed out.
    last: u32,
    /// Per pixel, per parity, what it has folded in (both parities side by side: one
    /// cache line per pixel asked about).
    cells: Vec<[Folded; 2]>,
}

/// What one pixel has folded in of one parity's list.
#[derive(Clone, Copy, Default)]
struct Folded {
    /// The list's generation it refers to.
    seen: u32,
    /// List entries folded in.
    count: u32,
    /// Their optical depth, summed in list order.
    depth: f32,
}

impl PendingCredits {
    /// Nothing pending on the pixels [x0, x1) × [y0, y1).
    pub(crate) fn new(x0: usize, y0: usize, x1: usize, y1: usize) -> PendingCredits {
        PendingCredits {
            x0,
            y0,
            w: x1 - x0,
            lists: [Vec::new(), Vec::new()],
            // Every pixel starts at generation 0, the lists' own, with nothing.
            stamp: [0; 2],
            last: 0,
            cells: vec![[Folded::default(); 2]; (x1 - x0) * (y1 - y0)],
        }
    }

    /// Empties parity `p`: its batch is in the image now (or a new frame begins). Nothing is
    /// zeroed: the pixels see a new generation.
    pub(crate) fn clear(&mut self, p: usize) {
        self.lists[p].clear();
        if self.last == u32::MAX {
            // Generations would repeat: start over from zeroed pixels.
            self.cells.fill([Folded::default(); 2]);
            self.last = 0;
            self.stamp = [0; 2];
        }
        self.last += 1;
        self.stamp[p] = self.last;
    }

    /// Brick `bi` (its bound in the frame's bounds) is kept and pending in parity `p`.
    pub(crate) fn push(&mut self, p: usize, bi: usize) {
        self.lists[p].push(bi as u32);
    }

    /// The pending optical depth at pixel (i, j) of the tile, a pixel not opaque in the real
    /// image: both parities' credits, each summed in list order, then added. `bounds` are the
    /// frame's bounds (`PendingBounds`), `sp` the world spacing.
    pub(crate) fn at(
        &mut self,
        ctx: &FrameContext,
        i: usize,
        j: usize,
        bounds: Option<&[BrickBound]>,
        sp: Vec3,
    ) -> f32 {
        let q = (j - self.y0) * self.w + (i - self.x0);
        let mut total = [0.0f32; 2];
        for p in 0..2 {
            if self.lists[p].is_empty() {
                // Nothing listed in this generation: nothing folded (no POFs, or none kept).
                continue;
            }
            let cell = self.cells[q][p];
            let (count, depth) = if cell.seen == self.stamp[p] {
                (cell.count as usize, cell.depth)
            } else {
                (0, 0.0)
            };
            let list = &self.lists[p];
            total[p] = depth;
            if count == list.len() {
                continue;
            }
            let bounds = bounds.expect("only bricks with a bound are listed");
            let ray = ctx.rays.get(j * ctx.camera.width + i);
            let (o, s) = (Vec3::from_array(ray.o) * sp, Vec3::from_array(ray.s) * sp);
            let mut d = depth;
            for &bi in &list[count..] {
                let b = &ctx.bricks[bi as usize];
                let r = b.rect;
                if i < r.x0 || i >= r.x1 || j < r.y0 || j >= r.y1 {
                    continue;
                }
                let c = ray.chord(b.place.lo, b.place.hi, ctx.delta);
                if c <= 0.0 {
                    continue;
                }
                d += bounds[bi as usize].credit(o, s, c, ctx.delta);
            }
            self.cells[q][p] = Folded {
                seen: self.stamp[p],
                count: list.len() as u32,
                depth: d,
            };
            total[p] = d;
        }
        total[0] + total[1]
    }
}
