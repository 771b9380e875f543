//! One frame, flowing one way through its stages:
//!
//! 1. **order** — weights → empty-brick skip → front-to-back order (`order`) → bricks placed
//!    on screen, the [`FrameContext`](crate::frame) built;
//! 2. **cull** — POFs only, no voxel touched (`cull::pof`), or the exact oracle
//!    (`cull::exact`) → the visible list;
//! 3. **page in** — per-worker caches, static Hilbert-curve ownership ([`paging`]), in spans
//!    that fit the caches;
//! 4. **cast** — per screen tile, brick by brick in visibility order ([`tiles`], casters in
//!    `raycast`);
//! 5. **composite** — the tiles into the image, and the frame's stats.
//!
//! A stage reads what the earlier ones left in the frame context and imports no module
//! above it; a new stage (a reader ahead of the casters, a feedback pass between cull and
//! cast) slots in between two of these.

#[cfg(test)]
mod feedback_verdicts;
mod fragments;
pub mod paging;
mod reuse;
mod rounds;
pub mod stream;
pub mod tiles;

use crate::camera::{Camera, Projector};
use crate::clip::{ClipBox, Trimmed};
use crate::cull::exact::{exact_cull, OracleImage};
use crate::cull::feedback::{FeedbackCull, PendingBounds};
use crate::error::{Error, Result};
pub use crate::frame::{CasterKind, CullMode, FrameSettings, DEFAULT_PREFETCH};
use crate::frame::{FrameContext, PlacedBrick};
use crate::gradient::GradientFilter;
use crate::image::Image;
use crate::lod::{LevelBrick, Lod};
use crate::lod_tolerance::SubtreeRanges;
use crate::pof::PofStore;
use crate::shading::Shading;
use crate::stats::FrameStats;
use crate::tf::{BasisTables, TableAxis, TfFamily};
pub use fragments::OwnedFrame;
use glam::DVec3;
use paging::Pager;
use pofvol_bricks::{Curve, Level, Store};
use rayon::prelude::*;
use reuse::{FrameReuse, Keyed, Ordered};
use rounds::{Plan, Verdict};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;
use stream::BrickStream;
use tiles::Tiles;

/// A store opened for rendering with one TF family: tables, POFs, worker caches.
pub struct Renderer {
    store: Arc<Store>,
    tables: BasisTables,
    /// POFs per level (index 0: level 0), where they exist.
    pofs: Vec<Option<PofStore>>,
    pager: Pager,
    spacing: DVec3,
    /// What the last frame left for the next: its buffers, and its order stage, rays and
    /// table, reused where the next frame's inputs are the same (`reuse`).
    spare: Mutex<Option<FrameReuse>>,
    /// The last feedback frame's culler, likewise.
    spare_feedback: Mutex<Option<FeedbackCull>>,
    /// Every brick's range with the bricks under it, built on the first frame that refines
    /// by `--lod-tolerance` (`lod_tolerance`).
    subtree_ranges: OnceLock<SubtreeRanges>,
}

/// What a frame's first stage gives its driver (`Renderer::first_stage`).
pub(crate) struct FirstStage<'c> {
    /// The frame's bricks, rays, table and shading.
    pub ctx: FrameContext<'c>,
    /// The stats so far: the cut's counts and levels.
    pub stats: FrameStats,
    /// The order stage's (total, kept, clipped), which go back with its bricks for the
    /// next frame (`reuse::Ordered`).
    pub counts: (usize, usize, usize),
    /// The reuse keys of the order, the rays and the table.
    pub order_key: String,
    /// See `order_key`.
    pub rays_key: String,
    /// See `order_key`.
    pub table_key: String,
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
        let pager = Pager::new(&store, cache_bytes, threads, curve);
        let spacing = DVec3::from_array(h.spacing);
        Renderer {
            store,
            tables,
            pofs: vec![pofs],
            pager,
            spacing,
            spare: Mutex::new(None),
            spare_feedback: Mutex::new(None),
            subtree_ranges: OnceLock::new(),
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

    /// Adds the POFs of coarser levels: `coarse[i]` is level i + 1's, where it exists
    /// (culling credits a brick of a level without POFs only its value-range floor).
    pub fn with_level_pofs(mut self, coarse: Vec<Option<PofStore>>) -> Renderer {
        self.pofs.truncate(1);
        self.pofs.extend(coarse);
        self
    }

    /// Whether POFs are loaded (of any level).
    pub fn has_pofs(&self) -> bool {
        self.pofs.iter().any(Option::is_some)
    }

    /// The POFs of level 0, if loaded.
    pub fn pofs(&self) -> Option<&PofStore> {
        self.pofs[0].as_ref()
    }

    /// World spacing.
    pub fn spacing(&self) -> DVec3 {
        self.spacing
    }

    /// Number of workers (threads) this renderer deals bricks to.
    pub fn caches_len(&self) -> usize {
        self.pager.workers()
    }

    /// Counters of every worker's cache, summed.
    pub fn cache_counters(&self) -> pofvol_bricks::CacheCounters {
        self.pager.counters()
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
        check_settings(s)?;
        let bytes_before = self.store.bytes_read();

        // Stage 1, order (`order`), and the frame's rays and table: each taken from the
        // last frame where computed from the same inputs (`reuse`), bit for bit the same.
        let mut spare = self.spare.lock().unwrap().take().unwrap_or_default();
        let FirstStage {
            ctx,
            mut stats,
            counts: (total, kept, clipped),
            order_key,
            rays_key,
            table_key,
        } = self.first_stage(camera, k, s, &mut spare)?;
        let mut tiles = match spare.tiles.take() {
            Some(mut t) if t.size() == (camera.width, camera.height) => {
                t.reset();
                t
            }
            _ => Tiles::new(camera.width, camera.height),
        };

        stats.ms_order = ms(t_start);

        // Stage 2, cull: POFs alone (pof, and feedback's first pass), or the oracle. The
        // bounds are computed once, for POF culling and feedback's pending credits alike.
        let t_cull = Instant::now();
        let bounds = match s.cull {
            CullMode::Pof | CullMode::Feedback if self.has_pofs() => Some(
                crate::cull::pof::brick_bounds(&ctx, &self.pofs, k, s.combine, &self.spacing)?,
            ),
            _ => None,
        };
        let candidates: Vec<usize> = match (s.cull, &bounds) {
            (CullMode::None, _) | (CullMode::Feedback, None) => (0..ctx.bricks.len()).collect(),
            (CullMode::Pof | CullMode::Feedback, Some(b)) => {
                crate::cull::pof::pof_cull(&ctx, b, s.threshold, &self.spacing)
            }
            (CullMode::Pof, None) => {
                return Err(Error::new(
                    "--cull pof",
                    "no POFs for this store and TF: run `pofvol pof` first",
                ))
            }
            (CullMode::Exact, _) => {
                // The oracle renders while it culls (stages 3 and 4 per brick, in order).
                let mut oracle = Oracle {
                    renderer: self,
                    ctx: &ctx,
                    caster: s.caster,
                    tiles: &mut tiles,
                    stats: &mut stats,
                    taken: vec![0; self.pager.workers()],
                };
                let vis = exact_cull(&ctx, s.threshold, &mut oracle)?;
                stats.visible_ids = vis.iter().map(|&b| ctx.bricks[b].id).collect();
                stats.bricks_cast = vis.len();
                stats.bricks_culled_feedback = ctx.bricks.len() - vis.len();
                vis
            }
        };
        stats.ms_cull = ms(t_cull);
        stats.bricks_offscreen = kept - ctx.bricks.len() - clipped;
        if s.cull != CullMode::Exact {
            stats.bricks_culled_pof = ctx.bricks.len() - candidates.len();
            // Stages 3 and 4, streamed: feedback decisions, reads and casts overlapped.
            let pending = bounds.as_deref().map(|bounds| PendingBounds {
                bounds,
                spacing: self.spacing,
            });
            self.stream_frame(&ctx, &candidates, s, pending, &mut tiles, &mut stats)?;
        }
        stats.bricks_visible = stats.bricks_cast;
        stats.bricks_culled =
            stats.bricks_culled_pof + stats.bricks_culled_feedback + stats.bricks_terminated;

        // Stage 5, composite.
        let t_comp = Instant::now();
        let image = tiles.image();
        let FrameContext {
            rays,
            table,
            bricks,
            ..
        } = ctx;
        *self.spare.lock().unwrap() = Some(FrameReuse {
            tiles: Some(tiles),
            rays: Some(Keyed {
                key: rays_key,
                value: rays,
            }),
            table: Some(Keyed {
                key: table_key,
                value: table,
            }),
            order: Some(Keyed {
                key: order_key,
                value: Ordered {
                    bricks,
                    total,
                    kept,
                    clipped,
                },
            }),
            placements: spare.placements,
            kept_ids: spare.kept_ids,
        });
        stats.ms_composite = ms(t_comp);
        stats.bytes_read = self.store.bytes_read() - bytes_before;
        stats.cache_used_bytes += self.pager.used_bytes();
        stats.ms_total = ms(t_start);
        Ok((image, stats))
    }

    /// Stage 1, order: the level of detail's cut, front to back (`lod`), less its empty
    /// bricks (zero extinction over their value range for every weighted basis), placed on
    /// screen (`place`). `bricks` and `placements` are buffers to fill (their contents are
    /// dropped); `kept_ids`, the non-empty bricks of a one-level cut's level, kept for the
    /// next frame.
    fn order(
        &self,
        camera: &Camera,
        k: &[f64],
        s: &FrameSettings,
        mut bricks: Vec<PlacedBrick>,
        placements: &mut Vec<Placement>,
        kept_ids: &mut Option<Keyed<Vec<u32>>>,
    ) -> Result<Ordered> {
        let empty = |index: &Level, id: u32| {
            let e = index.entry(id);
            self.tables.empty(k, e.min, e.max)
        };
        let (ids, total) = match (s.lod, s.lod_tolerance) {
            (Lod::Auto { .. }, Some(tolerance)) => {
                // Refined by the TF from the whole cut, then the empty bricks dropped.
                let cut = crate::lod::cut(&self.store, camera, self.spacing, s.lod)?;
                let ranges = match self.subtree_ranges.get() {
                    Some(r) => r,
                    None => {
                        let r = SubtreeRanges::new(&self.store)?;
                        self.subtree_ranges.get_or_init(|| r)
                    }
                };
                let cut = crate::lod_tolerance::refine_by_tf(
                    &self.store,
                    ranges,
                    camera,
                    self.spacing,
                    &self.tables,
                    k,
                    crate::lod_tolerance::Tolerance::new(tolerance),
                    cut,
                )?;
                crate::lod::kept(&self.store, cut, |index, id| !empty(index, id))?
            }
            // The empty bricks dropped before the sort (fewer to sort, same order); those
            // of a one-level cut are the last frame's where its level and weights were the
            // same (a moving camera's), bit for bit.
            _ => {
                let keep = |index: &Level, id: u32| !empty(index, id);
                crate::lod::cut_kept_by(&self.store, camera, self.spacing, s.lod, keep, |l| {
                    let key = reuse::key(&(l, k));
                    let ids = match kept_ids.take() {
                        Some(c) if c.key == key => c.value,
                        _ => crate::lod::kept_ids(&self.store, l, keep)?,
                    };
                    *kept_ids = Some(Keyed {
                        key,
                        value: ids.clone(),
                    });
                    Ok(ids)
                })?
            }
        };
        // The indices of the levels the kept bricks are drawn at (loaded above).
        let drawn = crate::lod::level_indices(&self.store, &ids)?;
        let index = |b: &LevelBrick| drawn[b.level as usize].expect("loaded above");
        // Placed in parallel (footprints of tens of thousands of bricks), kept in order.
        let projector = camera.projector();
        ids.par_iter()
            .map(|&b| self.place(&projector, b, index(&b), s.clip.as_ref()))
            .collect_into_vec(placements);
        bricks.clear();
        bricks.reserve(ids.len());
        let mut clipped = 0;
        for placement in placements.drain(..) {
            match placement {
                Placement::OnScreen(p) => bricks.push(p),
                Placement::Clipped => clipped += 1,
                Placement::OffScreen => {}
            }
        }
        Ok(Ordered {
            bricks,
            total,
            kept: ids.len(),
            clipped,
        })
    }

    /// Stage 1 of a frame, as every frame driver starts one (`render`, `owned_frame`): the
    /// order stage (the level-of-detail cut, placed and sorted front to back), the frame's
    /// stats counted from it, and the context of rays, table and shading. The order, rays and
    /// table come from `spare` (the last frame's) where their inputs repeat, bit for bit the
    /// same.
    pub(crate) fn first_stage<'c>(
        &self,
        camera: &'c Camera,
        k: &[f64],
        s: &FrameSettings,
        spare: &mut FrameReuse,
    ) -> Result<FirstStage<'c>> {
        let delta = s.step * self.spacing.min_element();
        let order_key = reuse::key(&(camera, k, s.lod, s.lod_tolerance, s.clip));
        let ordered = match spare.order.take() {
            Some(o) if o.key == order_key => o.value,
            // The last frame's bricks lend their buffer (no fresh megabytes to fault in).
            last => {
                let buffer = last.map(|o| o.value.bricks).unwrap_or_default();
                self.order(
                    camera,
                    k,
                    s,
                    buffer,
                    &mut spare.placements,
                    &mut spare.kept_ids,
                )?
            }
        };
        let mut stats = FrameStats::new(ordered.total, self.pager.workers());
        stats.bricks_empty = ordered.total - ordered.kept;
        stats.bricks_clipped = ordered.clipped;
        stats.count_levels(
            self.store.levels(),
            ordered.bricks.iter().map(|b| b.level),
            s.lod.forced(),
        );
        let rays_key = reuse::key(&(camera, delta, s.jitter));
        let rays = match spare.rays.take() {
            Some(r) if r.key == rays_key => r.value,
            spare_rays => {
                let mut rays = spare_rays.map(|r| r.value).unwrap_or_default();
                rays.fill(camera, self.spacing, delta, s.jitter);
                rays
            }
        };
        let table_key = reuse::key(&(k, delta));
        let table = match spare.table.take().and_then(|t| t.matching(&table_key)) {
            Some(t) => t,
            None => self.tables.combine(k, delta),
        };
        let counts = (ordered.total, ordered.kept, ordered.clipped);
        let ctx = FrameContext {
            camera,
            rays,
            table,
            delta: delta as f32,
            bricks: ordered.bricks,
            shading: s.shade.then(|| {
                let apron = self.store.grid().apron;
                Shading::new(self.spacing).with_filter(GradientFilter::for_apron(apron))
            }),
            cell_skipping: s.cell_skipping,
        };
        Ok(FirstStage {
            ctx,
            stats,
            counts,
            order_key,
            rays_key,
            table_key,
        })
    }

    /// Stages 3 and 4 of a frame whose `candidates` (indices into ctx.bricks, visibility
    /// order) survived POF culling: batches decided (feedback culling, or only early
    /// termination), read by the reader stage one batch ahead, and cast in order.
    ///
    /// Batches: with `feedback`, `prefetch` candidates each, whatever the caches hold (so
    /// that the culling, which changes the image, is the same on every frame and for every
    /// thread count: `stream_feedback`); otherwise the spans of `Pager::spans` (a warm frame
    /// is one span cast over all tiles at once, and skipping terminated bricks is exact).
    /// Batch n is decided once batch n − 2 is cast, then read while batch n − 1 is cast.
    fn stream_frame(
        &self,
        ctx: &FrameContext,
        candidates: &[usize],
        s: &FrameSettings,
        pending: Option<PendingBounds>,
        tiles: &mut Tiles,
        stats: &mut FrameStats,
    ) -> Result<()> {
        let workers = self.pager.workers();
        let per_brick = Pager::brick_cost(&self.store).max(1);
        let fits = (self.pager.budget() / per_brick).max(workers).max(1);
        // Two batches are in flight at once: together they fit the caches.
        let prefetch = s.prefetch.clamp(1, (fits / 2).max(1));
        if s.cull == CullMode::Feedback {
            let batches: Vec<&[usize]> = candidates.chunks(prefetch).collect();
            return self.stream_feedback(ctx, &batches, s, pending, tiles, stats);
        }
        let batches = self.pager.spans(ctx, candidates, prefetch, fits);
        // Which of batch n to read; the rest terminated.
        let decide = |n: usize, tiles: &Tiles, stats: &mut FrameStats| -> Vec<usize> {
            let t = Instant::now();
            let mut kept = Vec::with_capacity(batches[n].len());
            for &b in batches[n] {
                if tiles.all_done(ctx.bricks[b].rect) {
                    stats.bricks_terminated += 1;
                } else {
                    kept.push(b);
                }
            }
            stats
                .visible_ids
                .extend(kept.iter().map(|&b| ctx.bricks[b].id));
            stats.ms_cull += ms(t);
            kept
        };
        let p = self.store.grid().padded();
        let mut taken = vec![0usize; workers];
        std::thread::scope(|scope| -> Result<()> {
            let mut stream = BrickStream::start(scope, &self.pager, &self.store);
            let mut ahead = std::collections::VecDeque::new();
            let mut ask =
                |n: usize, stream: &mut BrickStream, tiles: &Tiles, stats: &mut FrameStats| {
                    let kept = decide(n, tiles, stats);
                    let plan = self.pager.plan(&self.store, ctx, &kept, &mut taken);
                    stream.request(n, kept.len(), plan);
                    kept
                };
            for n in 0..batches.len().min(2) {
                ahead.push_back(ask(n, &mut stream, tiles, stats));
            }
            for n in 0..batches.len() {
                let part = ahead
                    .pop_front()
                    .expect("each batch asked for before it is cast");
                let data = stream.collect(n)?;
                if !part.is_empty() {
                    let t_cast = Instant::now();
                    tiles.cast(ctx, &part, &data, p, s.caster, stats);
                    stats.ms_raycast += ms(t_cast);
                    stats.bricks_cast += part.len();
                }
                drop(data);
                if n + 2 < batches.len() {
                    ahead.push_back(ask(n + 2, &mut stream, tiles, stats));
                }
            }
            stats.ms_io += stream.ms_read();
            stats.ms_io_wait += stream.ms_waited();
            Ok(())
        })
    }

    /// `stream_frame` under feedback culling: `batches` decided by `cull::feedback` in
    /// rounds fused with casting (`rounds`). Batches 0 and 1 are decided against the empty
    /// image; each round then casts the next batch, and the one after it too if its bricks
    /// are in hand (every batch of a warm frame), each tile deciding batch m + 2 as soon as
    /// it has cast batch m. Which batches share a round depends on timing; the verdicts
    /// never do (`rounds`).
    fn stream_feedback(
        &self,
        ctx: &FrameContext,
        batches: &[&[usize]],
        s: &FrameSettings,
        pending: Option<PendingBounds>,
        tiles: &mut Tiles,
        stats: &mut FrameStats,
    ) -> Result<()> {
        let spare = self.spare_feedback.lock().unwrap().take();
        let (w, h) = (ctx.camera.width, ctx.camera.height);
        let mut feedback = FeedbackCull::reuse(spare, w, h, s.threshold);
        let p = self.store.grid().padded();
        let mut taken = vec![0usize; self.pager.workers()];
        std::thread::scope(|scope| -> Result<()> {
            let mut stream = BrickStream::start(scope, &self.pager, &self.store);
            // The kept bricks of the batches decided and asked for, not yet cast, in order.
            let mut ahead = std::collections::VecDeque::new();
            // Counts batch n's verdict by cause and asks the readers for its kept bricks.
            let mut settle =
                |n: usize, v: Verdict, stream: &mut BrickStream, stats: &mut FrameStats| {
                    let t = Instant::now();
                    let mut kept = Vec::with_capacity(v.keep.len());
                    for (slot, &b) in batches[n].iter().enumerate() {
                        if v.keep[slot] {
                            kept.push(b);
                        } else if v.terminated[slot] {
                            stats.bricks_terminated += 1;
                        } else {
                            stats.bricks_culled_feedback += 1;
                        }
                    }
                    stats
                        .visible_ids
                        .extend(kept.iter().map(|&b| ctx.bricks[b].id));
                    let plan = self.pager.plan(&self.store, ctx, &kept, &mut taken);
                    stream.request(n, kept.len(), plan);
                    stats.ms_cull += ms(t);
                    kept
                };
            let mut plan = Plan::first(batches.len());
            loop {
                let Plan { cast, decide } = &plan;
                let data = cast
                    .iter()
                    .map(|&n| stream.collect(n))
                    .collect::<Result<Vec<_>>>()?;
                let parts: Vec<Vec<usize>> = cast
                    .iter()
                    .map(|_| {
                        ahead
                            .pop_front()
                            .expect("each batch asked for before it is cast")
                    })
                    .collect();
                let t_prep = Instant::now();
                let casts: Vec<_> = parts
                    .iter()
                    .zip(&data)
                    .map(|(part, d)| tiles.prepare(ctx, part, d, p, s.caster))
                    .collect();
                stats.ms_raycast += ms(t_prep);
                let decides: Vec<_> = decide
                    .iter()
                    .map(|&n| feedback.batch(n, batches[n], pending.as_ref()))
                    .collect();
                let steps = plan.steps();
                let verdicts =
                    rounds::round(ctx, tiles, &mut feedback, &casts, &decides, &steps, stats);
                stats.bricks_cast += parts.iter().map(Vec::len).sum::<usize>();
                drop(casts);
                drop(data);
                for (&n, v) in decide.iter().zip(verdicts) {
                    ahead.push_back(settle(n, v, &mut stream, stats));
                }
                match plan.next(batches.len(), |n| stream.ready(n)) {
                    Some(following) => plan = following,
                    None => break,
                }
            }
            stats.ms_io += stream.ms_read();
            stats.ms_io_wait += stream.ms_waited();
            *self.spare_feedback.lock().unwrap() = Some(feedback);
            Ok(())
        })
    }

    /// Where brick `b` lies on screen, which samples it owns (its drawn box, `lod`, trimmed
    /// to the clip box: the one place rays are clipped to it) and how its sampler reads them
    /// (`index`: its level's).
    fn place(
        &self,
        camera: &Projector,
        b: LevelBrick,
        index: &Level,
        clip: Option<&ClipBox>,
    ) -> Placement {
        let level = b.level as usize;
        let grid = index.grid();
        let c = grid.coords(b.id);
        let ob = crate::lod::drawn_box(&self.store, level, c);
        let owned = Trimmed {
            lo: [0, 1, 2].map(|i| ob[i].0 as f32),
            hi: [0, 1, 2].map(|i| ob[i].1 as f32),
            hi_inclusive: [0, 1, 2].map(|i| ob[i].2),
            clipped: false,
        };
        let owned = match clip {
            None => owned,
            Some(clip) => match clip.trim(self.spacing, owned.lo, owned.hi, owned.hi_inclusive) {
                Some(t) => t,
                None => return Placement::Clipped,
            },
        };
        let corner = |v: [f32; 3]| DVec3::from_array(v.map(f64::from)) * self.spacing;
        let Some(rect) = camera.footprint(corner(owned.lo), corner(owned.hi)) else {
            return Placement::OffScreen;
        };
        let (base, scale) = crate::lod::sampler_transform(grid, level, c);
        let e = index.entry(b.id);
        Placement::OnScreen(PlacedBrick {
            level: b.level,
            id: b.id,
            worker: self.pager.owner(b.level, b.id),
            range: (e.min, e.max),
            rect,
            base,
            scale,
            apron: grid.apron as i32,
            lo: owned.lo,
            hi: owned.hi,
            hi_inclusive: owned.hi_inclusive,
            clipped: owned.clipped,
        })
    }
}

/// Where a brick lies in a frame.
pub(crate) enum Placement {
    /// On screen, to be culled or cast.
    OnScreen(PlacedBrick),
    /// Wholly outside the clip box: neither culled nor read.
    Clipped,
    /// Outside the image.
    OffScreen,
}

/// The exact oracle's image: the frame's tiles, each kept brick paged in and cast as the
/// oracle decides.
struct Oracle<'r, 'f> {
    renderer: &'r Renderer,
    ctx: &'f FrameContext<'f>,
    caster: CasterKind,
    tiles: &'f mut Tiles,
    stats: &'f mut FrameStats,
    taken: Vec<usize>,
}

impl OracleImage for Oracle<'_, '_> {
    fn transmittance(&self, i: usize, j: usize) -> f32 {
        self.tiles.acc(i, j).t
    }

    fn cast(&mut self, b: usize) -> Result<()> {
        let r = self.renderer;
        let t_io = Instant::now();
        let data = r.pager.page_in(&r.store, self.ctx, &[b], &mut self.taken)?;
        self.stats.ms_io += ms(t_io);
        let t_cast = Instant::now();
        let p = r.store.grid().padded();
        self.tiles
            .cast(self.ctx, &[b], &data, p, self.caster, self.stats);
        self.stats.ms_raycast += ms(t_cast);
        Ok(())
    }
}

/// Refuses settings no frame can take.
fn check_settings(s: &FrameSettings) -> Result<()> {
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
    if !s.caster.is_built() {
        return Err(Error::new(
            "--caster",
            format!("{} is not in this build", s.caster.name()),
        ));
    }
    Ok(())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
