//! The frame buffer cut into screen tiles: the unit of parallel casting. Each tile composites
//! the bricks that cover it in visibility order, so every pixel composites its samples in
//! ray order whatever the thread count.

use crate::camera::PixelRect;
use crate::composite::PixelAcc;
use crate::cull::feedback::CompositedImage;
use crate::frame::{CasterKind, FrameContext};
use crate::image::Image;
use crate::raycast::packet::{cast_rect, CastMask};
use crate::raycast::scalar::cast_rect_scalar;
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
use crate::simd::avx512::F;
use crate::stats::FrameStats;
use pofvol_bricks::DecodedBrick;
use rayon::prelude::*;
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
    /// Slots of the bricks being cast that cover this tile, in visibility order.
    bricks: Vec<u32>,
}

impl Tile {
    /// Terminated pixels inside `r`.
    fn done_in(&self, r: PixelRect) -> usize {
        let w = self.rect.x1 - self.rect.x0;
        (r.y0..r.y1)
            .map(|j| {
                let row = (j - self.rect.y0) * w;
                self.acc[row + r.x0 - self.rect.x0..row + r.x1 - self.rect.x0]
                    .iter()
                    .filter(|a| a.done())
                    .count()
            })
            .sum()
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
                    bricks: Vec::new(),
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
                    if t.done_in(q) < q.area() {
                        return false;
                    }
                }
            }
        }
        true
    }

    pub(crate) fn acc(&self, i: usize, j: usize) -> PixelAcc {
        let t = &self.tiles[(j / TILE) * self.across + i / TILE];
        t.acc[(j - t.rect.y0) * (t.rect.x1 - t.rect.x0) + (i - t.rect.x0)]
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
        let workers = stats.worker_samples.len();
        let caster = caster.resolved();
        // Which macro cells of each brick this frame's table can see (empty: no per-sample
        // test at all, for a brick whose every cell can), and what the SIMD caster derives
        // from that once per brick.
        let (occupied, masks): (Vec<Vec<i32>>, Vec<CastMask>) = part
            .par_iter()
            .zip(data)
            .map(|(&bi, b)| {
                let mut m: Vec<i32> = b
                    .ranges
                    .iter()
                    .map(|&(mn, mx)| -i32::from(!ctx.table.transparent(mn, mx)))
                    .collect();
                if m.iter().all(|&o| o != 0) {
                    m.clear();
                }
                let mask = CastMask::new(&ctx.bricks[bi].sampler(b, &m, padded));
                (m, mask)
            })
            .unzip();
        // Each tile's bricks, in visibility order: binned once, not tested by every tile.
        for t in &mut self.tiles {
            t.bricks.clear();
        }
        for (slot, &bi) in part.iter().enumerate() {
            let r = ctx.bricks[bi].rect;
            if r.x0 >= r.x1 || r.y0 >= r.y1 {
                continue;
            }
            for ty in r.y0 / TILE..=(r.y1 - 1) / TILE {
                for tx in r.x0 / TILE..=(r.x1 - 1) / TILE {
                    self.tiles[ty * self.across + tx].bricks.push(slot as u32);
                }
            }
        }
        let per_tile: Vec<(u64, Vec<u64>)> = self
            .tiles
            .par_iter_mut()
            // Tiles differ in cost by orders of magnitude (centre against corner): one task
            // each, so that work stealing balances them (rayon's default halves would not).
            .with_max_len(1)
            .map(|tile| {
                let mut by_owner = vec![0u64; workers];
                let mut total = 0;
                let bricks = std::mem::take(&mut tile.bricks);
                for &slot in &bricks {
                    if tile.live == 0 {
                        break;
                    }
                    let slot = slot as usize;
                    let b = &ctx.bricks[part[slot]];
                    let Some(r) = b.rect.intersect(&tile.rect) else {
                        continue;
                    };
                    let sampler = b.sampler(&data[slot], &occupied[slot], padded);
                    // The casters skip pixels that have stopped and say how many stop here,
                    // so the tile knows when it is finished without scanning its pixels.
                    let (acc, rect) = (&mut tile.acc[..], tile.rect);
                    let (n, stopped) = match caster {
                        CasterKind::Scalar => cast_rect_scalar(ctx, acc, rect, r, &sampler),
                        CasterKind::Simd | CasterKind::Simd8 => {
                            cast_rect::<f32x8>(ctx, acc, rect, r, &sampler, &masks[slot])
                        }
                        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
                        CasterKind::Simd16 => {
                            cast_rect::<F>(ctx, acc, rect, r, &sampler, &masks[slot])
                        }
                        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
                        CasterKind::Simd16 => unreachable!("the frame refuses an unbuilt caster"),
                    };
                    total += n;
                    by_owner[b.worker as usize] += n;
                    tile.live -= stopped;
                }
                tile.bricks = bricks;
                (total, by_owner)
            })
            .collect();
        for (total, by_owner) in per_tile {
            stats.samples += total;
            for (w, n) in by_owner.into_iter().enumerate() {
                stats.worker_samples[w] += n;
            }
        }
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
