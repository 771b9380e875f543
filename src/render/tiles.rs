//! The frame buffer cut into screen tiles: the unit of parallel casting. Each tile composites
//! the bricks that cover it in visibility order, so every pixel composites its samples in
//! ray order whatever the thread count.

use crate::camera::PixelRect;
use crate::classes::WeightedBrick;
use crate::composite::PixelAcc;
use crate::cull::feedback::CompositedImage;
use crate::frame::{CasterKind, FrameContext, PlacedBrick};
use crate::image::Image;
use crate::raycast::classified::{cast_rect_classified, ClassSampler};
use crate::raycast::packet::{cast_rect, CastMask};
use crate::raycast::scalar::cast_rect_scalar;
use crate::sampler::{Sampler, VoxelData};
use crate::stats::{FrameStats, SampleCount};
use pofvol_bricks::DecodedBrick;
use rayon::prelude::*;
use std::sync::{Arc, OnceLock};
use wide::f32x8;

/// Edge of a screen tile in pixels: the unit of parallel casting.
pub const TILE: usize = 32;

/// The frame buffer cut into screen tiles, each composited independently.
pub(crate) struct Tiles {
    width: usize,
    height: usize,
    across: usize,
    tiles: Vec<Tile>,
}

struct Tile {
    rect: PixelRect,
    acc: Vec<PixelAcc>,
    /// Pixels not yet terminated.
    live: usize,
}

impl Tile {
    /// Casts `batch`'s bricks that cover this tile (number `index` of the frame's), in
    /// visibility order, counting the samples taken into `out`.
    fn cast(&mut self, index: usize, ctx: &FrameContext, batch: &CastBatch, out: &mut TileSamples) {
        let mine = &batch.slots[batch.starts[index] as usize..batch.starts[index + 1] as usize];
        for &slot in mine {
            if self.live == 0 {
                break;
            }
            let slot = slot as usize;
            let b = &ctx.bricks[batch.part[slot]];
            let Some(r) = b.rect.intersect(&self.rect) else {
                continue;
            };
            if b.classified {
                let Some(w) = batch.weighted(ctx, slot) else {
                    continue;
                };
                let block = class_sampler(b, w, batch.padded);
                let (acc, rect) = (&mut self.acc[..], self.rect);
                let (n, stopped) = cast_rect_classified(ctx, acc, rect, r, &block);
                out.total += n;
                out.by_owner[b.worker as usize] += n.taken;
                self.live -= stopped;
                continue;
            }
            let (occupied, mask) = batch.cells(ctx, slot);
            let sampler = b.sampler(&batch.data[slot], occupied, batch.padded);
            // The casters skip pixels that have stopped and say how many stop here, so the
            // tile knows when it is finished without scanning its pixels.
            let (acc, rect) = (&mut self.acc[..], self.rect);
            let (n, stopped) = cast_with(batch.caster, ctx, acc, rect, r, &sampler, mask);
            out.total += n;
            out.by_owner[b.worker as usize] += n.taken;
            self.live -= stopped;
        }
    }

    fn acc_at(&self, i: usize, j: usize) -> &PixelAcc {
        &self.acc[(j - self.rect.y0) * (self.rect.x1 - self.rect.x0) + (i - self.rect.x0)]
    }

    /// Whether every pixel inside `r` has terminated; stops at the first still running
    /// (before a frame's first cast, that is the first pixel of every brick).
    fn all_done_in(&self, r: PixelRect) -> bool {
        let w = self.rect.x1 - self.rect.x0;
        (r.y0..r.y1).all(|j| {
            let row = (j - self.rect.y0) * w;
            self.acc[row + r.x0 - self.rect.x0..row + r.x1 - self.rect.x0]
                .iter()
                .all(PixelAcc::done)
        })
    }
}

impl Tiles {
    pub(crate) fn new(width: usize, height: usize) -> Tiles {
        let across = width.div_ceil(TILE);
        let down = height.div_ceil(TILE);
        let mut tiles = Vec::with_capacity(across * down);
        for ty in 0..down {
            for tx in 0..across {
                let rect = PixelRect {
                    x0: tx * TILE,
                    y0: ty * TILE,
                    x1: ((tx + 1) * TILE).min(width),
                    y1: ((ty + 1) * TILE).min(height),
                };
                let n = (rect.x1 - rect.x0) * (rect.y1 - rect.y0);
                tiles.push(Tile {
                    rect,
                    acc: vec![PixelAcc::default(); n],
                    live: n,
                });
            }
        }
        Tiles {
            width,
            height,
            across,
            tiles,
        }
    }

    /// Width and height in pixels.
    pub(crate) fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Every pixel back to empty, for the next frame.
    pub(crate) fn reset(&mut self) {
        self.tiles.par_iter_mut().for_each(|t| {
            t.acc.fill(PixelAcc::default());
            t.live = t.acc.len();
        });
    }

    /// Whether every pixel of `r` has stopped (early ray termination).
    pub(crate) fn all_done(&self, r: PixelRect) -> bool {
        let (tx0, tx1) = (r.x0 / TILE, (r.x1 - 1) / TILE);
        let (ty0, ty1) = (r.y0 / TILE, (r.y1 - 1) / TILE);
        for ty in ty0..=ty1 {
            for tx in tx0..=tx1 {
                let t = &self.tiles[ty * self.across + tx];
                if t.live == 0 {
                    continue;
                }
                if let Some(q) = r.intersect(&t.rect) {
                    if !t.all_done_in(q) {
                        return false;
                    }
                }
            }
        }
        true
    }

    pub(crate) fn acc(&self, i: usize, j: usize) -> PixelAcc {
        *self.tiles[(j / TILE) * self.across + i / TILE].acc_at(i, j)
    }

    /// Casts bricks `part` (indices into ctx.bricks, in visibility order; `data` holds their
    /// voxels) into every tile they cover. Tiles run in parallel; within a tile bricks go in
    /// order, so each pixel composites its samples in ray order whatever the thread count.
    pub(crate) fn cast(
        &mut self,
        ctx: &FrameContext,
        part: &[usize],
        data: &[DecodedBrick],
        padded: usize,
        caster: CasterKind,
        stats: &mut FrameStats,
    ) {
        let batch = self.prepare(ctx, part, data, padded, caster);
        self.cast_prepared(ctx, &batch, stats);
    }

    /// Casts `batch` (`prepare`d) as `cast` does.
    pub(crate) fn cast_prepared(
        &mut self,
        ctx: &FrameContext,
        batch: &CastBatch,
        stats: &mut FrameStats,
    ) {
        let workers = stats.worker_samples.len();
        let per_tile: Vec<TileSamples> = self
            .tiles
            .par_iter_mut()
            .enumerate()
            // Tiles differ in cost by orders of magnitude (centre against corner): one task
            // each, so that work stealing balances them (rayon's default halves would not).
            .with_max_len(1)
            .map(|(ti, tile)| {
                let mut out = TileSamples::new(workers);
                tile.cast(ti, ctx, batch, &mut out);
                out
            })
            .collect();
        for s in &per_tile {
            s.add_to(stats);
        }
    }

    /// What casting bricks `part` (as `cast`) needs before any tile casts: each tile's
    /// bricks.
    pub(crate) fn prepare<'a>(
        &self,
        ctx: &FrameContext,
        part: &'a [usize],
        data: &'a [DecodedBrick],
        padded: usize,
        caster: CasterKind,
    ) -> CastBatch<'a> {
        // Each tile's bricks, in visibility order: binned once (counted, then placed), not
        // tested by every tile.
        let covered = |bi: usize| {
            let r = ctx.bricks[bi].rect;
            let empty = r.x0 >= r.x1 || r.y0 >= r.y1;
            let (ty, tx) = if empty {
                (1..1, 1..1)
            } else {
                (
                    r.y0 / TILE..(r.y1 - 1) / TILE + 1,
                    r.x0 / TILE..(r.x1 - 1) / TILE + 1,
                )
            };
            ty.flat_map(move |ty| tx.clone().map(move |tx| (ty, tx)))
        };
        let mut starts = vec![0u32; self.tiles.len() + 1];
        for &bi in part {
            for (ty, tx) in covered(bi) {
                starts[ty * self.across + tx + 1] += 1;
            }
        }
        for t in 0..self.tiles.len() {
            starts[t + 1] += starts[t];
        }
        let mut fill = starts.clone();
        let mut slots = vec![0u32; starts[self.tiles.len()] as usize];
        for (slot, &bi) in part.iter().enumerate() {
            for (ty, tx) in covered(bi) {
                let f = &mut fill[ty * self.across + tx];
                slots[*f as usize] = slot as u32;
                *f += 1;
            }
        }
        CastBatch {
            part,
            data,
            padded,
            caster: caster.resolved(),
            cells: part.iter().map(|_| OnceLock::new()).collect(),
            weighted: part.iter().map(|_| OnceLock::new()).collect(),
            starts,
            slots,
        }
    }

    /// The tiles grouped into blocks of `edge` pixels (a multiple of `TILE`), in row-major
    /// order of blocks, each borrowed for one task: what feedback culling decides by.
    pub(crate) fn blocks_mut(&mut self, edge: usize) -> Vec<TileBlock<'_>> {
        assert!(edge.is_multiple_of(TILE), "a block is whole tiles");
        let k = edge / TILE;
        let (across, down) = (self.across, self.tiles.len() / self.across);
        let blocks_across = across.div_ceil(k);
        let mut blocks: Vec<TileBlock> = (0..down.div_ceil(k) * blocks_across)
            .map(|b| {
                let (tx0, ty0) = ((b % blocks_across) * k, (b / blocks_across) * k);
                TileBlock {
                    tx0,
                    ty0,
                    across: k.min(across - tx0),
                    tiles: Vec::with_capacity(k * k),
                }
            })
            .collect();
        for (ti, t) in self.tiles.iter_mut().enumerate() {
            let (tx, ty) = (ti % across, ti / across);
            blocks[(ty / k) * blocks_across + tx / k]
                .tiles
                .push((ti, t));
        }
        blocks
    }

    pub(crate) fn image(&self) -> Image {
        let width = self.width;
        let n = width * self.height;
        // Written in place, not zeroed first: the tiles cover the image exactly.
        let mut pixels: Vec<[f32; 4]> = Vec::with_capacity(n);
        // One band of tiles per chunk of TILE rows, filled in parallel.
        pixels.spare_capacity_mut()[..n]
            .par_chunks_mut((width * TILE).max(1))
            .enumerate()
            .for_each(|(ty, band)| {
                for t in &self.tiles[ty * self.across..(ty + 1) * self.across] {
                    let w = t.rect.x1 - t.rect.x0;
                    for (j, row) in t.acc.chunks_exact(w).enumerate() {
                        let out = &mut band[j * width + t.rect.x0..][..w];
                        for (p, a) in out.iter_mut().zip(row) {
                            p.write([a.rgb[0], a.rgb[1], a.rgb[2], 1.0 - a.t]);
                        }
                    }
                }
            });
        // SAFETY: the tiles partition the image, so every one of the n pixels was written.
        unsafe { pixels.set_len(n) };
        Image {
            width,
            height: self.height,
            pixels,
        }
    }
}

impl CompositedImage for Tiles {
    fn transmittance(&self, i: usize, j: usize) -> f32 {
        self.acc(i, j).t
    }
}

/// One batch of bricks ready to cast (`Tiles::prepare`): their voxels, visible cells, and
/// per tile the slots of those covering it, in visibility order.
pub(crate) struct CastBatch<'a> {
    part: &'a [usize],
    data: &'a [DecodedBrick],
    padded: usize,
    caster: CasterKind,
    /// Per slot, its visible cells (`CastBatch::cells`), computed by the first tile to cast it.
    cells: Vec<OnceLock<(Vec<i32>, CastMask)>>,
    /// Per slot of a classified brick, the brick as the frame's weights draw it
    /// (`ClassFrame::brick`), likewise fetched by the first tile to cast it.
    weighted: Vec<OnceLock<Option<Arc<WeightedBrick>>>>,
    /// Tile t's slots are `slots[starts[t]..starts[t + 1]]`.
    starts: Vec<u32>,
    slots: Vec<u32>,
}

impl CastBatch<'_> {
    /// Whether it has no brick.
    pub(crate) fn is_empty(&self) -> bool {
        self.part.is_empty()
    }

    /// Which macro cells of brick `slot` this frame's table can see (`visible_cells`): once
    /// per brick, by the first tile that casts it (not in a pass of its own before the tiles
    /// start: one barrier less per batch).
    fn cells(&self, ctx: &FrameContext, slot: usize) -> (&[i32], &CastMask) {
        let (m, mask) = self.cells[slot].get_or_init(|| {
            visible_cells(
                ctx,
                &ctx.bricks[self.part[slot]],
                &self.data[slot],
                self.padded,
            )
        });
        (m, mask)
    }

    /// Classified brick `slot` as the frame's weights draw it, `None` where nothing shows.
    fn weighted(&self, ctx: &FrameContext, slot: usize) -> Option<&WeightedBrick> {
        self.weighted[slot]
            .get_or_init(|| weighted_brick(ctx, &ctx.bricks[self.part[slot]]))
            .as_deref()
    }
}

fn weighted_brick(ctx: &FrameContext, b: &PlacedBrick) -> Option<Arc<WeightedBrick>> {
    ctx.classes.as_ref().and_then(|c| c.brick(b))
}

/// The classified sampler of brick `b` drawn as `w` (`p` voxels a side): the value
/// sampler's geometry and macro cells over `w`'s voxels.
fn class_sampler<'a>(b: &PlacedBrick, w: &'a WeightedBrick, p: usize) -> ClassSampler<'a> {
    ClassSampler {
        geometry: Sampler {
            data: VoxelData::Wide(&[]),
            size: [p; 3],
            place: b.place,
            occupied: &w.occupied,
            cells: w.cells,
        },
        voxels: &w.voxels,
        normals: &w.normals,
        stride: 1 << b.level,
    }
}

/// Which macro cells of `brick` (decoded as `data`) this frame's table can see (empty: no
/// per-sample test at all, for a brick whose every cell can), and what the SIMD caster
/// derives from that.
fn visible_cells(
    ctx: &FrameContext,
    brick: &PlacedBrick,
    data: &DecodedBrick,
    padded: usize,
) -> (Vec<i32>, CastMask) {
    let mut m: Vec<i32> = data
        .ranges
        .iter()
        .map(|&(mn, mx)| -i32::from(!ctx.table.transparent(mn, mx)))
        .collect();
    if !ctx.cell_skipping || m.iter().all(|&o| o != 0) {
        m.clear();
    }
    let mask = CastMask::new(&brick.sampler(data, &m, padded));
    (m, mask)
}

/// Casts one brick's samples over `r` into the accumulators `acc` of the pixels of `tile`
/// (row-major) with the caster `caster` (resolved): the samples taken, and how many pixels
/// stopped.
fn cast_with(
    caster: CasterKind,
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    sampler: &Sampler,
    mask: &CastMask,
) -> (SampleCount, usize) {
    match caster {
        CasterKind::Scalar => cast_rect_scalar(ctx, acc, tile, r, sampler),
        CasterKind::Simd | CasterKind::Simd8 => {
            cast_rect::<f32x8>(ctx, acc, tile, r, sampler, mask)
        }
        #[cfg(target_arch = "x86_64")]
        CasterKind::Simd16 => {
            // SAFETY: a frame resolves its caster to `Simd16` only where the CPU has
            // AVX-512F (`CasterKind::runs_here`, checked when the frame is set up).
            unsafe { crate::raycast::lanes16::cast_rect16(ctx, acc, tile, r, sampler, mask) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        CasterKind::Simd16 => unreachable!("the frame refuses an unbuilt caster"),
    }
}

/// Rows of a run's rectangle cast by one task (`cast_run`).
const RUN_BAND: usize = 16;

/// Casts `bricks` (each with its decoded data, in visibility order) one after another into
/// `acc`, the accumulators of the pixels of `rect` (row-major), whatever they hold: a pixel
/// stopped (early termination) by one brick, or before, is skipped by the next, as in a
/// tile. Bands of rows are cast in parallel. What a process that owns some of a frame's
/// bricks composites of its own consecutive ones (`render::fragments`). Returns the samples
/// taken and skipped.
pub(crate) fn cast_run(
    ctx: &FrameContext,
    bricks: &[(&PlacedBrick, &DecodedBrick)],
    padded: usize,
    caster: CasterKind,
    acc: &mut [PixelAcc],
    rect: PixelRect,
) -> SampleCount {
    let caster = caster.resolved();
    // Classified bricks draw their weighted voxels (`ClassFrame::brick`), not their values
    // (which are not read); the others their values, through their visible cells.
    let cells: Vec<Option<(Vec<i32>, CastMask)>> = bricks
        .iter()
        .map(|(b, d)| (!b.classified).then(|| visible_cells(ctx, b, d, padded)))
        .collect();
    let samplers: Vec<Option<Sampler>> = bricks
        .iter()
        .zip(&cells)
        .map(|((b, d), c)| {
            c.as_ref()
                .map(|(occupied, _)| b.sampler(d, occupied, padded))
        })
        .collect();
    let weighted: Vec<Option<Arc<WeightedBrick>>> = bricks
        .iter()
        .map(|(b, _)| b.classified.then(|| weighted_brick(ctx, b)).flatten())
        .collect();
    let w = rect.x1 - rect.x0;
    if w == 0 {
        return SampleCount::default();
    }
    acc.par_chunks_mut(w * RUN_BAND)
        .enumerate()
        .map(|(i, band)| {
            let y0 = rect.y0 + i * RUN_BAND;
            let tile = PixelRect {
                x0: rect.x0,
                x1: rect.x1,
                y0,
                y1: y0 + band.len() / w,
            };
            let mut n = SampleCount::default();
            for (j, (b, _)) in bricks.iter().enumerate() {
                let Some(r) = b.rect.intersect(&tile) else {
                    continue;
                };
                if let Some(w) = &weighted[j] {
                    let block = class_sampler(b, w, padded);
                    n += cast_rect_classified(ctx, band, tile, r, &block).0;
                } else if let (Some(sampler), Some((_, mask))) = (&samplers[j], &cells[j]) {
                    n += cast_with(caster, ctx, band, tile, r, sampler, mask).0;
                }
            }
            n
        })
        .reduce(SampleCount::default, |mut a, b| {
            a += b;
            a
        })
}

/// Samples taken casting, in all and by the worker owning each brick (of one tile, or of
/// one block in a round).
pub(crate) struct TileSamples {
    total: SampleCount,
    by_owner: Vec<u64>,
}

impl TileSamples {
    /// None yet, of `workers` workers' bricks.
    pub(crate) fn new(workers: usize) -> TileSamples {
        TileSamples {
            total: SampleCount::default(),
            by_owner: vec![0; workers],
        }
    }

    /// Adds these samples to the frame's counts.
    pub(crate) fn add_to(&self, stats: &mut FrameStats) {
        stats.samples += self.total.taken;
        stats.samples_skipped += self.total.skipped;
        for (w, &n) in self.by_owner.iter().enumerate() {
            stats.worker_samples[w] += n;
        }
    }
}

/// A square block of the frame's tiles, borrowed by one task (`Tiles::blocks_mut`).
pub(crate) struct TileBlock<'t> {
    /// Its first tile's column and row.
    tx0: usize,
    ty0: usize,
    /// Tiles across it.
    across: usize,
    /// Its tiles in row-major order, each with its index in the frame.
    tiles: Vec<(usize, &'t mut Tile)>,
}

impl TileBlock<'_> {
    /// Its top-left pixel.
    pub(crate) fn origin(&self) -> (usize, usize) {
        (self.tx0 * TILE, self.ty0 * TILE)
    }

    /// The pixels it covers.
    pub(crate) fn rect(&self) -> PixelRect {
        let first = &self.tiles[0].1.rect;
        let last = &self.tiles[self.tiles.len() - 1].1.rect;
        PixelRect {
            x0: first.x0,
            y0: first.y0,
            x1: last.x1,
            y1: last.y1,
        }
    }

    /// Casts `batch`'s bricks into this block's tiles, one after another (the block is one
    /// task of a round; measured, tiles cast in parallel inside it were no faster), counting
    /// the samples into `out`.
    pub(crate) fn cast(&mut self, ctx: &FrameContext, batch: &CastBatch, out: &mut TileSamples) {
        for (ti, tile) in &mut self.tiles {
            tile.cast(*ti, ctx, batch, out);
        }
    }

    /// How many of `batch`'s bricks cover its tiles, counted once per tile: its share of
    /// the batch's work.
    pub(crate) fn bricks_in(&self, batch: &CastBatch) -> usize {
        self.tiles
            .iter()
            .map(|&(ti, _)| (batch.starts[ti + 1] - batch.starts[ti]) as usize)
            .sum()
    }

    fn tile(&self, i: usize, j: usize) -> &Tile {
        let (tx, ty) = (i / TILE - self.tx0, j / TILE - self.ty0);
        &*self.tiles[ty * self.across + tx].1
    }

    /// Whether every pixel of `r` inside this block has stopped (early ray termination).
    pub(crate) fn all_done(&self, r: PixelRect) -> bool {
        self.tiles.iter().all(|(_, t)| {
            // Stops at the first pixel still running.
            t.live == 0
                || r.intersect(&t.rect).is_none_or(|q| {
                    (q.y0..q.y1).all(|j| (q.x0..q.x1).all(|i| t.acc_at(i, j).done()))
                })
        })
    }
}

impl CompositedImage for TileBlock<'_> {
    fn transmittance(&self, i: usize, j: usize) -> f32 {
        self.tile(i, j).acc_at(i, j).t
    }
}
