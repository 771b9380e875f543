//! One frame, flowing one way through its stages:
//!
//! 1. **order** — weights → empty-brick skip → front-to-back order (`order`) → bricks placed
//!    on screen, the [`FrameContext`](crate::frame) built;
//! 2. **cull** — a culler's pre-pass, POFs only, no voxel touched (`culling`), and its
//!    per-batch decisions in the streaming loop (`streaming`); or the exact oracle, a driver
//!    of its own (`oracle`);
//! 3. **page in** — per-worker caches, static Hilbert-curve ownership ([`paging`]), in spans
//!    that fit the caches;
//! 4. **cast** — per screen tile, brick by brick in visibility order ([`tiles`], casters in
//!    `raycast`);
//! 5. **composite** — the tiles into the image, and the frame's stats.
//!
//! A stage reads what the earlier ones left in the frame context and imports no module
//! above it; a new stage (a reader ahead of the casters, a feedback pass between cull and
//! cast) slots in between two of these.

mod culling;
#[cfg(test)]
mod feedback_verdicts;
mod fragments;
mod oracle;
pub mod paging;
mod reuse;
mod rounds;
pub mod stream;
mod streaming;
pub mod tiles;
mod warm;

use crate::camera::{Camera, Projector};
use crate::classes::ClassLevels;
use crate::clip::Trimmed;
use crate::cull::feedback::FeedbackCull;
use crate::error::Result;
pub use crate::frame::{CasterKind, CullMode, FrameSettings, DEFAULT_PREFETCH};
use crate::frame::{ClassFrame, FrameContext, PlacedBrick};
use crate::gradient::GradientFilter;
use crate::image::Image;
use crate::lod::{Cutter, FrameCut, Keep, LevelBrick};
use crate::pof::PofStore;
use crate::shading::Shading;
use crate::stats::FrameStats;
use crate::tf::{
    classify_choice, BasisTables, Classify, PreintBases, SegmentTable, TableAxis, TfFamily,
    WeightedFamily,
};
use culling::{driver, Driver, Prepass};
pub use fragments::OwnedFrame;
use glam::DVec3;
use paging::Pager;
use pofvol_bricks::{Curve, Level, Store};
use rayon::prelude::*;
use reuse::{FrameReuse, Keyed, Ordered};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;
use tiles::Tiles;
pub use warm::Warming;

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
    /// The level-of-detail cut and its caches.
    cutter: Cutter,
    /// The last frame's resolved classification, keyed by (classify, weights, step): the
    /// resolution reads every level-0 brick's range (62 ms a frame on the 32 GiB phantom),
    /// and a warm frame or an orbit keeps all three.
    classification: Mutex<Option<Keyed<Classify>>>,
    /// The classified levels of this store and family, where current (`classes`).
    classes: Option<Arc<ClassLevels>>,
    /// The TF family (what `Classify::Auto` reads its peaks from).
    tf: TfFamily,
    /// The family's per-basis cumulative integrals, built on the first pre-integrated frame.
    preint: OnceLock<PreintBases>,
}

/// What a frame's first stage gives its driver (`Renderer::first_stage`).
pub(crate) struct FirstStage<'c> {
    /// The frame's bricks, rays, table and shading.
    pub ctx: FrameContext<'c>,
    /// The stats so far: the cut's counts and levels.
    pub stats: FrameStats,
    /// The order stage's (total, kept, clipped, lod_error), which go back with its bricks for the
    /// next frame (`reuse::Ordered`).
    pub counts: (usize, usize, usize, f64),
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
        let cutter = Cutter::new(store.clone(), spacing);
        Renderer {
            store,
            tables,
            pofs: vec![pofs],
            pager,
            spacing,
            spare: Mutex::new(None),
            spare_feedback: Mutex::new(None),
            cutter,
            classification: Mutex::new(None),
            classes: None,
            tf: tf.clone(),
            preint: OnceLock::new(),
        }
    }

    /// How the casters classify a frame under weights `k` and settings `s`: `s.classify`
    /// with `Auto` resolved (`classify_choice::resolve`), so `Post` or a pre-integrating one.
    pub fn classification(&self, k: &[f64], s: &FrameSettings) -> Result<Classify> {
        let key = reuse::key(&(s.classify, k, s.step));
        let mut last = self
            .classification
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        if let Some(c) = last.as_ref().filter(|c| c.key == key) {
            return Ok(c.value);
        }
        let value = classify_choice::resolve(
            s.classify,
            &self.store,
            WeightedFamily::new(&self.tf, k),
            s.step,
        )?;
        *last = Some(Keyed { key, value });
        Ok(value)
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

    /// Adds the classified levels (`classes`): coarse bricks are then drawn through them
    /// unless a frame's settings say otherwise (`FrameSettings::classified_levels`).
    pub fn with_classes(mut self, classes: Option<ClassLevels>) -> Renderer {
        self.classes = classes.map(Arc::new);
        self
    }

    /// Whether the classified levels are loaded.
    pub fn has_classes(&self) -> bool {
        self.classes.is_some()
    }

    /// The classified levels a frame of settings `s` draws coarse bricks through.
    fn drawn_classes(&self, s: &FrameSettings) -> Option<&Arc<ClassLevels>> {
        self.classes.as_ref().filter(|_| s.classified_levels)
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

    /// Decoded bytes the caches hold now.
    pub fn cache_used_bytes(&self) -> u64 {
        self.pager.used_bytes()
    }

    /// World extent of the volume's box.
    pub fn extent(&self) -> DVec3 {
        let d = self.store.header().dims;
        DVec3::new(d[0] as f64 - 1.0, d[1] as f64 - 1.0, d[2] as f64 - 1.0) * self.spacing
    }

    /// Renders one frame with weights `k`; its stats complete (cache counts and the
    /// workers' imbalance included).
    pub fn render(
        &self,
        camera: &Camera,
        k: &[f64],
        s: &FrameSettings,
    ) -> Result<(Image, FrameStats)> {
        s.check()?;
        let before = self.cache_counters();
        let (image, mut stats) = self.render_driven(camera, k, s, driver(s.cull, self, s))?;
        let after = self.cache_counters();
        stats.cache_hits = after.hits - before.hits;
        stats.cache_misses = after.misses - before.misses;
        stats.finish();
        Ok((image, stats))
    }

    /// `render`, stages 2–4 run by `driver` (checked settings).
    fn render_driven(
        &self,
        camera: &Camera,
        k: &[f64],
        s: &FrameSettings,
        driver: Driver,
    ) -> Result<(Image, FrameStats)> {
        let t_start = Instant::now();
        let bytes_before = self.bytes_read();

        // Stage 1, order (`order`), and the frame's rays and table: each taken from the
        // last frame where computed from the same inputs (`reuse`), bit for bit the same.
        let mut spare = self.spare.lock().unwrap().take().unwrap_or_default();
        let FirstStage {
            ctx,
            mut stats,
            counts: (total, kept, clipped, lod_error),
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

        // Stage 2, cull: the culler's pre-pass (POFs alone, before a voxel is read), then
        // stages 3 and 4 streamed, its decisions, reads and casts overlapped; or the oracle,
        // which casts while it culls.
        let t_cull = Instant::now();
        stats.bricks_offscreen = kept - ctx.bricks.len() - clipped;
        match driver {
            Driver::Oracle => {
                self.cast_exact(&ctx, s, &mut tiles, &mut stats)?;
                stats.ms_cull = ms(t_cull);
            }
            Driver::Streamed(mut culler) => {
                let candidates = culler.prepass(&Prepass::new(self, &ctx, k, s))?;
                stats.ms_cull = ms(t_cull);
                stats.bricks_culled_pof = ctx.bricks.len() - candidates.len();
                self.stream(&ctx, &candidates, &mut *culler, s, &mut tiles, &mut stats)?;
            }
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
                    lod_error,
                },
            }),
            placements: spare.placements,
        });
        stats.ms_composite = ms(t_comp);
        stats.bytes_read = self.bytes_read() - bytes_before;
        stats.cache_used_bytes += self.pager.used_bytes();
        stats.ms_total = ms(t_start);
        if let Some(fault) = self.classes.as_ref().and_then(|c| c.take_fault()) {
            return Err(fault);
        }
        Ok((image, stats))
    }

    /// Bytes read from the store and the classified levels' file so far.
    fn bytes_read(&self) -> u64 {
        self.store.bytes_read() + self.classes.as_ref().map_or(0, |c| c.bytes_read())
    }

    /// Stage 1, order: the level of detail's cut, front to back (`lod`), less its empty
    /// bricks (zero extinction over their value range for every weighted basis), placed on
    /// screen (`place`). `bricks` and `placements` are buffers to fill (their contents are
    /// dropped).
    fn order(
        &self,
        camera: &Camera,
        k: &[f64],
        s: &FrameSettings,
        mut bricks: Vec<PlacedBrick>,
        placements: &mut Vec<Placement>,
    ) -> Result<Ordered> {
        let classes = self.drawn_classes(s);
        // Pre-integrated, a segment with both ends in a brick's range reads the table up to
        // the entry after its top's (`SegmentTable`): one entry more must be transparent.
        let pre = self.classification(k, s)? != Classify::Post;
        let above = if pre {
            1.0 / self.tables.axis.scale
        } else {
            0.0
        };
        let member = self.tables.member(k);
        let empty = |index: &Level, id: u32| match classes {
            // A classified brick shows what its footprint's values show, whatever its own.
            Some(c) if index.number() > 0 => c.empty(index.number(), id, k),
            _ => {
                let e = index.entry(id);
                member.empty(e.min, e.max + above)
            }
        };
        let keep = Keep {
            keep: |index: &Level, id: u32| !empty(index, id),
            key: &reuse::key(&(k, classes.is_some(), pre)),
        };
        let FrameCut {
            bricks: ids,
            total,
            lod_error,
        } = self
            .cutter
            .cut(camera, s.lod, s.lod_tolerance, member, keep)?;
        // The indices of the levels the kept bricks are drawn at (loaded above).
        let drawn = crate::lod::level_indices(&self.store, &ids)?;
        let index = |b: &LevelBrick| drawn[b.level as usize].expect("loaded above");
        // Placed in parallel (footprints of tens of thousands of bricks), kept in order.
        let projector = camera.projector();
        ids.par_iter()
            .map(|&b| self.place(&projector, b, index(&b), s))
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
            lod_error,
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
        let order_key = reuse::key(&(
            camera,
            k,
            s.classify,
            s.step,
            s.lod,
            s.lod_tolerance,
            s.clip,
            self.drawn_classes(s).is_some(),
        ));
        let ordered = match spare.order.take() {
            Some(o) if o.key == order_key => o.value,
            // The last frame's bricks lend their buffer (no fresh megabytes to fault in).
            last => {
                let buffer = last.map(|o| o.value.bricks).unwrap_or_default();
                self.order(camera, k, s, buffer, &mut spare.placements)?
            }
        };
        let mut stats = FrameStats::new(ordered.total, self.pager.workers());
        stats.bricks_empty = ordered.total - ordered.kept;
        stats.bricks_clipped = ordered.clipped;
        stats.lod_error = ordered.lod_error;
        stats.count_levels(
            self.store.levels(),
            ordered.bricks.iter().map(|b| b.level),
            s.lod.forced(),
        );
        stats.bricks_classified = ordered.bricks.iter().filter(|b| b.classified).count();
        let rays_key = reuse::key(&(camera, delta, s.jitter));
        let rays = match spare.rays.take() {
            Some(r) if r.key == rays_key => r.value,
            spare_rays => {
                let mut rays = spare_rays.map(|r| r.value).unwrap_or_default();
                rays.fill(camera, self.spacing, delta, s.jitter);
                rays
            }
        };
        let pre = self.classification(k, s)? != Classify::Post;
        let table_key = reuse::key(&(k, delta, pre));
        let table = match spare.table.take().and_then(|t| t.matching(&table_key)) {
            Some(t) => t,
            None if pre => {
                let preint = self.preint.get_or_init(|| PreintBases::new(&self.tables));
                let segments = SegmentTable::new(&preint.combine(k), self.tables.axis, delta);
                self.tables.member(k).combine(delta).with_pre(segments)
            }
            None => self.tables.member(k).combine(delta),
        };
        let counts = (
            ordered.total,
            ordered.kept,
            ordered.clipped,
            ordered.lod_error,
        );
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
            // Pre-integrated cells are passed only while a step stays within one cell of the
            // last (`scalar::cast_scalar_pre`): cells are 4 voxels, a step at most `step`.
            cell_skipping: s.cell_skipping && !(pre && s.step > pofvol_bricks::MACRO as f64),
            classes: self.drawn_classes(s).map(|levels| ClassFrame {
                levels: levels.clone(),
                k: k.iter().map(|&x| x as f32).collect(),
                voxel: self.spacing.min_element() as f32,
                shaded: s.shade,
            }),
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

    /// Where brick `b` lies on screen, which samples it owns (its drawn box, `lod`, trimmed
    /// to the clip box: the one place rays are clipped to it) and how its sampler reads them
    /// (`index`: its level's).
    fn place(
        &self,
        camera: &Projector,
        b: LevelBrick,
        index: &Level,
        s: &FrameSettings,
    ) -> Placement {
        let clip = s.clip.as_ref();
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
            place: crate::sampler::BrickPlacement {
                base,
                scale,
                apron: grid.apron as i32,
                lo: owned.lo,
                hi: owned.hi,
                hi_inclusive: owned.hi_inclusive,
            },
            clipped: owned.clipped,
            classified: level > 0 && self.drawn_classes(s).is_some(),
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

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
