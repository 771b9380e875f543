//! One frame, flowing one way: weights → empty-brick skip → front-to-back order → cull (POFs
//! only, no voxel touched) → the visible list → page in (per-worker caches, static
//! Hilbert-curve ownership) → cast per screen tile, brick by brick in visibility order →
//! image + stats.

use crate::camera::{Camera, PixelRect};
use crate::cull::{self, Combine};
use crate::error::{Error, Result};
use crate::image::Image;
use crate::pof::PofStore;
use crate::raycast::{self, cast_scalar, PixelAcc, Sampler};
use crate::stats::FrameStats;
use crate::tf::{BasisTables, FrameTable, TableAxis, TfFamily};
use glam::DVec3;
use pofvol_bricks::{Brick, BrickCache, Curve, DecodedBrick, Store};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Edge of a screen tile in pixels: the unit of parallel casting.
pub const TILE: usize = 32;

/// Which bricks a frame culls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CullMode {
    /// Render every non-empty brick.
    None,
    /// Cull with the precomputed POFs (default when they exist).
    Pof,
    /// The sequential oracle: cull on the real composited image.
    Exact,
}

/// Which caster samples the bricks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CasterKind {
    /// Explicit SIMD: consecutive samples of a ray in 16 AVX-512 or 8 `wide` lanes (default).
    Simd,
    /// One ray at a time (the conformance reference for the SIMD caster).
    Scalar,
}

/// Per-frame settings.
#[derive(Clone, Debug)]
pub struct FrameSettings {
    /// Sample distance in units of the smallest spacing; default 0.5.
    pub step: f64,
    /// Culling; default `Pof` when POFs exist, else `None`.
    pub cull: CullMode,
    /// Opacity at which a pixel counts as opaque for culling; default 0.95.
    pub threshold: f64,
    /// How POF bases combine; default `Bound`.
    pub combine: Combine,
    /// Caster; default `Simd`.
    pub caster: CasterKind,
    /// Gradient shading; default off.
    pub shade: bool,
}

impl Default for FrameSettings {
    fn default() -> FrameSettings {
        FrameSettings {
            step: 0.5,
            cull: CullMode::None,
            threshold: 0.95,
            combine: Combine::Bound,
            caster: CasterKind::Simd,
            shade: false,
        }
    }
}

/// A store opened for rendering with one TF family: tables, POFs, worker caches.
pub struct Renderer {
    store: Arc<Store>,
    tables: BasisTables,
    pofs: Option<PofStore>,
    caches: Vec<Mutex<BrickCache>>,
    /// Worker owning each brick: rank along the curve mod workers (the paper's 4.1).
    owner: Vec<u16>,
    spacing: DVec3,
    /// The last frame's tiles and rays, reset and reused by the next frame of the same
    /// size (no fresh megabytes to zero and fault in every frame).
    spare: Mutex<Option<(Tiles, raycast::PixelRays)>>,
}

/// A brick placed for one frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlacedBrick {
    pub id: u32,
    /// The brick's value range, apron included (from the store's index).
    pub range: (f32, f32),
    pub rect: PixelRect,
    pub base: [f32; 3],
    pub lo: [f32; 3],
    pub hi: [f32; 3],
    pub hi_inclusive: [bool; 3],
}

impl PlacedBrick {
    pub(crate) fn sampler<'a>(
        &self,
        brick: &'a Brick,
        occupied: &'a [i32],
        p: usize,
    ) -> Sampler<'a> {
        Sampler {
            data: raycast::VoxelData::of(&brick.voxels),
            size: [p; 3],
            base: self.base,
            lo: self.lo,
            hi: self.hi,
            hi_inclusive: self.hi_inclusive,
            occupied,
            cells: brick.cells,
        }
    }
}

/// What the frame pipeline shares between its stages.
pub(crate) struct FrameContext<'a> {
    pub camera: &'a Camera,
    pub rays: raycast::PixelRays,
    pub table: FrameTable,
    pub delta: f32,
    pub bricks: Vec<PlacedBrick>,
    pub shading: Option<raycast::Shading>,
}

impl Renderer {
    /// Opens `store` for `tf`, with `cache_bytes` of decoded bricks shared out over
    /// `threads` workers, bricks dealt along `curve`.
    pub fn new(
        store: Arc<Store>,
        tf: &TfFamily,
        pofs: Option<PofStore>,
        cache_bytes: usize,
        threads: usize,
        curve: Curve,
    ) -> Renderer {
        let h = store.header();
        let tables = BasisTables::new(tf, TableAxis::for_store(h));
        let ranks = curve.ranks(store.grid().counts);
        let owner = ranks
            .iter()
            .map(|&r| (r as usize % threads) as u16)
            .collect();
        let caches = (0..threads)
            .map(|_| Mutex::new(BrickCache::new(cache_bytes / threads)))
            .collect();
        let spacing = DVec3::from_array(h.spacing);
        Renderer {
            store,
            tables,
            pofs,
            caches,
            owner,
            spacing,
            spare: Mutex::new(None),
        }
    }

    /// The store.
    pub fn store(&self) -> &Store {
        &self.store
    }

    /// The per-basis tables.
    pub fn tables(&self) -> &BasisTables {
        &self.tables
    }

    /// Whether POFs are loaded.
    pub fn has_pofs(&self) -> bool {
        self.pofs.is_some()
    }

    /// World extent of the volume's box.
    pub fn extent(&self) -> DVec3 {
        let d = self.store.header().dims;
        DVec3::new(d[0] as f64 - 1.0, d[1] as f64 - 1.0, d[2] as f64 - 1.0) * self.spacing
    }

    /// Renders one frame with weights `k`.
    pub fn render(
        &self,
        camera: &Camera,
        k: &[f64],
        s: &FrameSettings,
    ) -> Result<(Image, FrameStats)> {
        let t_start = Instant::now();
        if !(s.step > 0.0 && s.step.is_finite()) {
            return Err(Error::new(
                "--step",
                format!("{} is not a positive number", s.step),
            ));
        }
        if !(s.threshold > 0.0 && s.threshold < 1.0) {
            return Err(Error::new(
                "--threshold",
                format!("{} is not in (0, 1)", s.threshold),
            ));
        }
        let grid = *self.store.grid();
        let mut stats = FrameStats::new(grid.len(), self.caches.len());
        let bytes_before = self.store.bytes_read();
        let delta = s.step * self.spacing.min_element();

        // Empty bricks: zero extinction over their value range for every weighted basis.
        let mut ids: Vec<u32> = (0..grid.len() as u32)
            .filter(|&id| {
                let e = self.store.entry(id);
                !self.tables.empty(k, e.min, e.max)
            })
            .collect();
        stats.bricks_empty = grid.len() - ids.len();
        crate::order::front_to_back(&mut ids, &grid, camera, self.spacing);
        let bricks: Vec<PlacedBrick> = ids
            .iter()
            .filter_map(|&id| self.place(camera, id))
            .collect();
        let (mut tiles, mut rays) = match self.spare.lock().unwrap().take() {
            Some((mut t, rays)) if (t.width, t.height) == (camera.width, camera.height) => {
                t.reset();
                (t, rays)
            }
            spare => (
                Tiles::new(camera.width, camera.height),
                spare.map(|(_, r)| r).unwrap_or_default(),
            ),
        };
        rays.fill(camera, self.spacing, delta);
        let ctx = FrameContext {
            camera,
            rays,
            table: self.tables.combine(k, delta),
            delta: delta as f32,
            bricks,
            shading: s.shade.then(|| raycast::Shading::new(self.spacing)),
        };

        let t_cull = Instant::now();
        let visible: Vec<usize> = match s.cull {
            CullMode::None => (0..ctx.bricks.len()).collect(),
            CullMode::Pof => {
                let pofs = self.pofs.as_ref().ok_or_else(|| {
                    Error::new(
                        "--cull pof",
                        "no POFs for this store and TF: run `pofvol pof` first",
                    )
                })?;
                cull::pof_cull(&ctx, pofs, k, s.threshold, s.combine, &self.spacing)?
            }
            CullMode::Exact => {
                // The oracle renders while it culls; it is sequential by definition.
                let vis = self.exact_cull(&ctx, s, &mut tiles, &mut stats)?;
                stats.ms_cull = ms(t_cull);
                vis
            }
        };
        if s.cull != CullMode::Exact {
            stats.ms_cull = ms(t_cull);
        }
        stats.bricks_visible = visible.len();
        if s.cull == CullMode::Exact {
            stats.visible_ids = visible.iter().map(|&b| ctx.bricks[b].id).collect();
        }
        stats.bricks_culled = ctx.bricks.len() - visible.len();
        stats.bricks_offscreen = ids.len() - ctx.bricks.len();

        if s.cull != CullMode::Exact {
            // Page in and cast in chunks that fit the cache budget, in visibility order, so
            // an over-budget visible set streams instead of overflowing memory.
            let per_brick = self.brick_cost();
            let budget = self
                .caches
                .iter()
                .map(|c| c.lock().unwrap().budget())
                .sum::<usize>();
            // Chunks also let early ray termination reach across bricks: before a chunk is
            // paged in, a brick whose every footprint pixel has already stopped is skipped —
            // exactly, since a stopped pixel takes no more samples.
            let fits = (budget / per_brick.max(1)).max(self.caches.len()).max(1);
            let chunk = fits.min((visible.len() / 16).max(64));
            let mut taken = vec![0usize; self.caches.len()];
            for span in self.spans(&ctx, &visible, chunk, fits) {
                let part: Vec<usize> = span
                    .iter()
                    .copied()
                    .filter(|&b| !tiles.all_done(ctx.bricks[b].rect))
                    .collect();
                stats.bricks_terminated += span.len() - part.len();
                stats
                    .visible_ids
                    .extend(part.iter().map(|&b| ctx.bricks[b].id));
                let part = &part[..];
                let t_io = Instant::now();
                let data = self.page_in(&ctx, part, &mut taken)?;
                stats.ms_io += ms(t_io);
                let t_cast = Instant::now();
                tiles.cast(
                    &ctx,
                    part,
                    &data,
                    grid.padded(),
                    s.caster,
                    &self.owner,
                    &mut stats,
                );
                stats.ms_raycast += ms(t_cast);
            }
        }

        let t_comp = Instant::now();
        let image = tiles.image();
        *self.spare.lock().unwrap() = Some((tiles, ctx.rays));
        stats.ms_composite = ms(t_comp);
        stats.bytes_read = self.store.bytes_read() - bytes_before;
        for c in &self.caches {
            let c = c.lock().unwrap();
            stats.cache_used_bytes += c.used_bytes() as u64;
        }
        stats.ms_total = ms(t_start);
        Ok((image, stats))
    }

    /// What a cache charges for one decoded brick (`Brick::cost_for`).
    fn brick_cost(&self) -> usize {
        let g = self.store.grid();
        let narrow = self.store.header().dtype.narrow_offset().is_some();
        pofvol_bricks::Brick::cost_for(g.brick as usize, g.apron as usize, narrow)
    }

    /// Cuts the visible list into the spans a frame pages in and casts one after another:
    /// at most `fits` bricks each (what the caches hold), and at most `chunk` bricks that
    /// must be read. Bricks already cached cost no I/O, so they do not end a span: a warm
    /// frame is one span, cast over all tiles at once (no barrier between spans, no tile
    /// idle while another works), and a cold one still checks for terminated pixels before
    /// each `chunk` of reads.
    fn spans<'v>(
        &self,
        ctx: &FrameContext,
        visible: &'v [usize],
        chunk: usize,
        fits: usize,
    ) -> Vec<&'v [usize]> {
        let caches: Vec<_> = self.caches.iter().map(|c| c.lock().unwrap()).collect();
        let mut spans = Vec::new();
        let (mut start, mut reads) = (0, 0);
        for (k, &b) in visible.iter().enumerate() {
            let id = ctx.bricks[b].id;
            let cached = caches[self.owner[id as usize] as usize].contains(id);
            if k - start == fits || (!cached && reads == chunk) {
                spans.push(&visible[start..k]);
                (start, reads) = (k, 0);
            }
            reads += usize::from(!cached);
        }
        if start < visible.len() {
            spans.push(&visible[start..]);
        }
        spans
    }

    /// Where brick `id` lies on screen and which samples it owns; `None` if off-screen.
    fn place(&self, camera: &Camera, id: u32) -> Option<PlacedBrick> {
        let grid = self.store.grid();
        let c = grid.coords(id);
        let ob = grid.owned_box(c);
        let lo = DVec3::new(ob[0].0, ob[1].0, ob[2].0);
        let hi = DVec3::new(ob[0].1, ob[1].1, ob[2].1);
        let rect = camera.footprint(lo * self.spacing, hi * self.spacing)?;
        let o = grid.origin(c);
        let a = grid.apron as f32;
        let e = self.store.entry(id);
        Some(PlacedBrick {
            id,
            range: (e.min, e.max),
            rect,
            base: [0, 1, 2].map(|i| o[i] as f32 - a),
            lo: [0, 1, 2].map(|i| ob[i].0 as f32),
            hi: [0, 1, 2].map(|i| ob[i].1 as f32),
            hi_inclusive: [0, 1, 2].map(|i| ob[i].2),
        })
    }

    /// Decodes the bricks `part` (indices into ctx.bricks): each worker pages in its own
    /// bricks through its own cache, in parallel; no lock is shared between workers.
    /// `taken[w]` counts the bricks worker w has handed out this frame; beyond what its
    /// cache can hold, bricks are decoded without being kept (see `BrickCache::get_with`).
    fn page_in(
        &self,
        ctx: &FrameContext,
        part: &[usize],
        taken: &mut [usize],
    ) -> Result<Vec<DecodedBrick>> {
        let n = self.caches.len();
        let per_brick = self.brick_cost();
        let mut mine: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (slot, &b) in part.iter().enumerate() {
            mine[self.owner[ctx.bricks[b].id as usize] as usize].push(slot);
        }
        let loaded: Vec<Result<Vec<(usize, DecodedBrick)>>> = mine
            .par_iter()
            .zip(taken.par_iter_mut())
            .enumerate()
            .map(|(w, (slots, taken))| {
                let mut cache = self.caches[w].lock().unwrap();
                let fits = cache.budget() / per_brick.max(1);
                slots
                    .iter()
                    .map(|&slot| {
                        let keep = *taken < fits;
                        *taken += 1;
                        Ok((
                            slot,
                            cache.get_with(&self.store, ctx.bricks[part[slot]].id, keep)?,
                        ))
                    })
                    .collect()
            })
            .collect();
        let mut out: Vec<Option<DecodedBrick>> = vec![None; part.len()];
        for l in loaded {
            for (slot, b) in l? {
                out[slot] = Some(b);
            }
        }
        Ok(out
            .into_iter()
            .map(|b| b.expect("every slot loaded"))
            .collect())
    }

    /// The exact oracle: bricks front to back on the whole image, a brick culled when every
    /// pixel its box covers is already ≥ T opaque in the real composited image.
    fn exact_cull(
        &self,
        ctx: &FrameContext,
        s: &FrameSettings,
        tiles: &mut Tiles,
        stats: &mut FrameStats,
    ) -> Result<Vec<usize>> {
        let t_opaque = (1.0 - s.threshold) as f32;
        let mut visible = Vec::new();
        let mut taken = vec![0usize; self.caches.len()];
        let p = self.store.grid().padded();
        for (bi, b) in ctx.bricks.iter().enumerate() {
            let covered = cull::covered_pixels(ctx, b);
            let occluded = covered.iter().all(|&(i, j)| tiles.acc(i, j).t <= t_opaque);
            if occluded {
                continue;
            }
            visible.push(bi);
            let t_io = Instant::now();
            let data = self.page_in(ctx, &[bi], &mut taken)?;
            stats.ms_io += ms(t_io);
            let t_cast = Instant::now();
            tiles.cast(ctx, &[bi], &data, p, s.caster, &self.owner, stats);
            stats.ms_raycast += ms(t_cast);
        }
        Ok(visible)
    }

    /// Counters of every worker's cache, summed.
    pub fn cache_counters(&self) -> pofvol_bricks::CacheCounters {
        let mut t = pofvol_bricks::CacheCounters::default();
        for c in &self.caches {
            let c = c.lock().unwrap().counters();
            t.hits += c.hits;
            t.misses += c.misses;
            t.bytes_read += c.bytes_read;
        }
        t
    }

    /// The POFs, if loaded.
    pub fn pofs(&self) -> Option<&PofStore> {
        self.pofs.as_ref()
    }

    /// World spacing.
    pub fn spacing(&self) -> DVec3 {
        self.spacing
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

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
    fn new(width: usize, height: usize) -> Tiles {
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

    /// Every pixel back to empty, for the next frame.
    fn reset(&mut self) {
        self.tiles.par_iter_mut().for_each(|t| {
            t.acc.fill(PixelAcc::default());
            t.live = t.acc.len();
        });
    }

    /// Whether every pixel of `r` has stopped (early ray termination).
    fn all_done(&self, r: PixelRect) -> bool {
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

    fn acc(&self, i: usize, j: usize) -> PixelAcc {
        let t = &self.tiles[(j / TILE) * self.across + i / TILE];
        t.acc[(j - t.rect.y0) * (t.rect.x1 - t.rect.x0) + (i - t.rect.x0)]
    }

    /// Casts bricks `part` (indices into ctx.bricks, in visibility order; `data` holds their
    /// voxels) into every tile they cover. Tiles run in parallel; within a tile bricks go in
    /// order, so each pixel composites its samples in ray order whatever the thread count.
    #[allow(clippy::too_many_arguments)]
    fn cast(
        &mut self,
        ctx: &FrameContext,
        part: &[usize],
        data: &[DecodedBrick],
        padded: usize,
        caster: CasterKind,
        owner: &[u16],
        stats: &mut FrameStats,
    ) {
        let workers = stats.worker_samples.len();
        // Which macro cells of each brick this frame's table can see (empty: no per-sample
        // test at all, for a brick whose every cell can), and what the SIMD caster derives
        // from that once per brick.
        let (occupied, masks): (Vec<Vec<i32>>, Vec<raycast::simd::CastMask>) = part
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
                let mask = raycast::simd::CastMask::new(&ctx.bricks[bi].sampler(b, &m, padded));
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
                    let (n, stopped) = match caster {
                        CasterKind::Scalar => cast_rect_scalar(ctx, tile, r, &sampler),
                        CasterKind::Simd => raycast::simd::cast_rect(
                            ctx,
                            &mut tile.acc,
                            tile.rect,
                            r,
                            &sampler,
                            &masks[slot],
                        ),
                    };
                    total += n;
                    by_owner[owner[b.id as usize] as usize] += n;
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

    fn image(&self) -> Image {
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

/// The scalar caster over the pixels of `r`: samples taken, pixels that stopped.
fn cast_rect_scalar(
    ctx: &FrameContext,
    tile: &mut Tile,
    r: PixelRect,
    sampler: &Sampler,
) -> (u64, usize) {
    let w = tile.rect.x1 - tile.rect.x0;
    let (mut n, mut stopped) = (0, 0);
    for j in r.y0..r.y1 {
        for i in r.x0..r.x1 {
            let acc = &mut tile.acc[(j - tile.rect.y0) * w + (i - tile.rect.x0)];
            if acc.done() {
                continue;
            }
            let ray = &ctx.rays.get(j * ctx.camera.width + i);
            let (n0, n1) = ray.sample_range(sampler.lo, sampler.hi);
            n += cast_scalar(ray, n0, n1, sampler, &ctx.table, ctx.shading.as_ref(), acc);
            stopped += usize::from(acc.done());
        }
    }
    (n, stopped)
}

impl Renderer {
    /// Number of workers (threads) this renderer deals bricks to.
    pub fn caches_len(&self) -> usize {
        self.caches.len()
    }
}
