//! What the frame's stages share: the settings of a frame, the bricks placed on screen and
//! the frame context (camera, pixel rays, the frame's table, shading) that every stage after
//! placement reads. The stages, in order: order (`order`) → cull (`cull`) → page in
//! (`render::paging`) → cast (`raycast`, per screen tile in `render::tiles`) → composite
//! (`render::tiles`). Each stage takes a `FrameContext` and imports nothing above it.

use crate::camera::{Camera, PixelRect};
use crate::clip::ClipBox;
use crate::error::{Error, Result};
use crate::lod::Lod;
use crate::pof::Combine;
use crate::rays::PixelRays;
use crate::sampler::{BrickPlacement, Sampler, VoxelData};
use crate::setting::Setting;
use crate::shading::Shading;
use crate::tf::{Classify, FrameTable};
use pofvol_bricks::Brick;

/// Which bricks a frame culls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CullMode {
    /// Render every non-empty brick.
    None,
    /// Cull with the precomputed POFs alone (the paper's culling).
    Pof,
    /// Occlusion feedback (`cull::feedback`): POF culling first where POFs exist, then each
    /// batch of the survivors against the real image composited so far plus the POF bounds
    /// of the bricks decided but not yet cast (the real image alone without POFs). The
    /// command line's default.
    Feedback,
    /// The sequential oracle: cull on the real composited image.
    Exact,
}

/// Which caster samples the bricks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CasterKind {
    /// Explicit SIMD at the widest width the CPU runs: [`CasterKind::Simd16`] where it has
    /// AVX-512F, else [`CasterKind::Simd8`] (default).
    Simd,
    /// Explicit SIMD, 8 `wide` lanes (every build).
    Simd8,
    /// Explicit SIMD, 16 AVX-512 lanes (CPUs with AVX-512F only, detected at run time;
    /// elsewhere a frame refuses it).
    Simd16,
    /// One ray at a time (the conformance reference for the SIMD caster).
    Scalar,
}

/// What a culling mode does with the POFs: where a scene looks for them, what it says when
/// they are missing or stale.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PofUse {
    /// Reads none.
    Ignored,
    /// Culls with them where they exist; without them the image alone decides.
    WhereFound,
    /// Culls with nothing else: a frame without them is refused.
    Required,
}

impl CullMode {
    /// The contract's spelling (`--cull`, the stats' `cull`).
    pub const fn name(self) -> &'static str {
        match self {
            CullMode::None => "none",
            CullMode::Pof => "pof",
            CullMode::Feedback => "feedback",
            CullMode::Exact => "exact",
        }
    }

    /// What this mode does with the POFs.
    pub const fn pof_use(self) -> PofUse {
        match self {
            CullMode::None | CullMode::Exact => PofUse::Ignored,
            CullMode::Feedback => PofUse::WhereFound,
            CullMode::Pof => PofUse::Required,
        }
    }
}

impl CasterKind {
    /// The `--caster` spelling (the stats' `caster`).
    pub const fn name(self) -> &'static str {
        match self {
            CasterKind::Simd => "simd",
            CasterKind::Simd8 => "simd8",
            CasterKind::Simd16 => "simd16",
            CasterKind::Scalar => "scalar",
        }
    }

    /// Whether this CPU runs the caster (only `Simd16` may be missing: it needs AVX-512F,
    /// detected at run time).
    pub fn is_built(self) -> bool {
        match self {
            CasterKind::Simd16 => crate::simd::has_avx512(),
            _ => true,
        }
    }

    /// The SIMD widths this build compiles, narrowest first: what conformance tests cover.
    pub fn simd_widths() -> Vec<CasterKind> {
        [CasterKind::Simd8, CasterKind::Simd16]
            .into_iter()
            .filter(|c| c.is_built())
            .collect()
    }

    /// `Simd` resolved to the width it runs at; other kinds unchanged.
    pub fn resolved(self) -> CasterKind {
        match self {
            CasterKind::Simd if CasterKind::Simd16.is_built() => CasterKind::Simd16,
            CasterKind::Simd => CasterKind::Simd8,
            other => other,
        }
    }
}

/// Per-frame settings. `FrameSettings::default()` holds every frame default, the one place
/// they are written (`scene::RenderSettings::new` takes its own from it): feedback culling,
/// automatic levels. [`FrameSettings::plain`] is a frame without either (no culling, full
/// resolution: what the conformance tests compare). [`FrameSettings::check`] is the one
/// check of the values.
#[derive(Clone, Debug)]
pub struct FrameSettings {
    /// Sample distance in units of the smallest spacing, in [`MIN_STEP`] ..= [`MAX_STEP`];
    /// default [`DEFAULT_STEP`].
    pub step: f64,
    /// Culling; default `Feedback`.
    pub cull: CullMode,
    /// Opacity at which a pixel counts as opaque for culling, in (0, 1); default
    /// [`DEFAULT_THRESHOLD`].
    pub threshold: f64,
    /// How POF bases combine; default `Bound`.
    pub combine: Combine,
    /// Caster; default `Simd`.
    pub caster: CasterKind,
    /// Gradient shading; default off.
    pub shade: bool,
    /// Lookahead of the streaming frame, in bricks: the reader pages in the next batch of
    /// this many bricks (at most) while the casters work on the current one, and feedback
    /// culling decides a batch this many bricks ahead of the image. Default
    /// [`DEFAULT_PREFETCH`]; clamped to half of what the caches hold.
    pub prefetch: usize,
    /// Level of detail; default `Lod::AUTO` (level 0 on a store without levels).
    pub lod: Lod,
    /// With `Lod::Auto`: the tolerance of the estimated image error (the `--lod-tolerance`
    /// flag): a brick whose estimate exceeds it is drawn finer (`lod::refine_by_error`).
    /// Default `None`: `lod::DEFAULT_TOLERANCE`; ignored with a forced level.
    pub lod_tolerance: Option<f64>,
    /// The clipping box (`clip`): only what lies inside is rendered; default `None`, the
    /// whole volume.
    pub clip: Option<ClipBox>,
    /// Empty-space skipping inside bricks: samples in macro cells the frame's table makes
    /// transparent are passed unread, runs of them in one step. Images are the same bits
    /// either way (a skipped sample is an exact no-op); only `samples` (fewer) and the time
    /// change. Default on; off is for checking exactly that.
    pub cell_skipping: bool,
    /// Draw bricks of levels above 0 through the classified levels (`classes`) where the
    /// renderer has them (default); off: by the means of their values, classified after.
    pub classified_levels: bool,
    /// Per-pixel jitter of each ray's first sample (`sample_phase`): a fraction of a step
    /// hashed from the pixel, so rays no longer all start on one plane (whose sampling shows
    /// as rings on surfaces). Bit-reproducible: the phase depends on the pixel alone.
    /// Default off (`DEFAULT_JITTER`).
    pub jitter: bool,
    /// How the casters classify: post, pre-integrated, or chosen per frame (`Auto`,
    /// `tf::classify_choice::resolve`). `PreAttenuated` is drawn as `Pre` (the casters have
    /// no self-attenuation). Coarse bricks drawn through the classified levels stay post.
    /// Default `Auto` (post under the shipped TFs, the same bits).
    pub classify: Classify,
}

/// The default `FrameSettings::prefetch` (measured: docs/PERFORMANCE.md).
pub const DEFAULT_PREFETCH: usize = 64;

/// Whether rays' first samples are jittered by default (`FrameSettings::jitter`), the one
/// place this default is written (measured: docs/PERFORMANCE.md).
pub const DEFAULT_JITTER: bool = false;

/// The opacity at which a pixel counts as opaque for culling (`threshold`): the one place
/// this default is written.
pub const DEFAULT_THRESHOLD: f64 = 0.95;

/// The default sample distance (`FrameSettings::step`), in units of the smallest spacing.
pub const DEFAULT_STEP: f64 = 0.5;

/// The f64 reference's default sample distance: a sixteenth of a voxel.
pub const REFERENCE_STEP: f64 = 1.0 / 16.0;

/// The smallest sample distance, in units of the smallest voxel spacing: a thousand samples
/// a voxel is far past any visible difference, and much smaller steps run out of samples.
pub const MIN_STEP: f64 = 1e-3;

/// The largest sample distance: far beyond any volume's side, in voxels.
pub const MAX_STEP: f64 = 1e4;

impl Default for FrameSettings {
    fn default() -> FrameSettings {
        FrameSettings {
            step: DEFAULT_STEP,
            cull: CullMode::Feedback,
            threshold: DEFAULT_THRESHOLD,
            combine: Combine::Bound,
            caster: CasterKind::Simd,
            shade: false,
            prefetch: DEFAULT_PREFETCH,
            lod: Lod::AUTO,
            lod_tolerance: None,
            clip: None,
            cell_skipping: true,
            classified_levels: true,
            jitter: DEFAULT_JITTER,
            classify: Classify::Auto,
        }
    }
}

impl FrameSettings {
    /// The defaults without culling, at full resolution: a frame whose every brick is cast
    /// at level 0 (what the conformance tests compare).
    pub fn plain() -> FrameSettings {
        FrameSettings {
            cull: CullMode::None,
            lod: Lod::Level(0),
            ..FrameSettings::default()
        }
    }

    /// Refuses values no frame can take: the one check of them, for a scene and for a
    /// frame rendered directly.
    pub fn check(&self) -> Result<()> {
        let step = self.step;
        if !(step > 0.0 && step.is_finite() && step <= MAX_STEP) {
            return Err(Error::setting(
                Setting::Step,
                format!("{step} is not a positive number"),
            ));
        }
        if step < MIN_STEP {
            return Err(Error::setting(
                Setting::Step,
                format!(
                    "{step} is below {MIN_STEP} (a voxel sampled more than {} times; the \
                     reference uses {REFERENCE_STEP})",
                    1.0 / MIN_STEP
                ),
            ));
        }
        if !(self.threshold > 0.0 && self.threshold < 1.0) {
            return Err(Error::setting(
                Setting::Threshold,
                format!("{} is not in (0, 1)", self.threshold),
            ));
        }
        if !self.caster.is_built() {
            return Err(Error::setting(
                Setting::Caster,
                format!("{} is not in this build", self.caster.name()),
            ));
        }
        if self.prefetch == 0 {
            return Err(Error::setting(Setting::Prefetch, "must be at least 1"));
        }
        Ok(())
    }
}

/// A brick placed for one frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlacedBrick {
    /// Pyramid level (0: full resolution).
    pub level: u8,
    /// Brick id in its level's grid.
    pub id: u32,
    /// The worker whose cache holds it (`render::paging`).
    pub worker: u16,
    /// The brick's value range, apron included (from the store's index).
    pub range: (f32, f32),
    /// Its footprint on screen.
    pub rect: PixelRect,
    /// Where its voxels sit among the rays' positions (`lod::sampler_transform`), and its
    /// owned box (`lod::drawn_box`).
    pub place: BrickPlacement,
    /// Whether the clip box trimmed its owned box (then its POF, which speaks for the whole
    /// brick, is not used: `cull::pof::brick_bound`).
    pub clipped: bool,
    /// Whether it is drawn through the classified levels (`classes`; a coarse brick): then
    /// neither its value range nor its level's POFs speak for what is drawn.
    pub classified: bool,
}

impl PlacedBrick {
    /// Level-0 brick `id` owning the box [lo, hi) (voxel units) over `rect`, value range
    /// `range`, nothing clipped: for tests of culling, which read no voxel.
    #[cfg(test)]
    pub(crate) fn bare(
        id: u32,
        rect: PixelRect,
        lo: [f32; 3],
        hi: [f32; 3],
        range: (f32, f32),
    ) -> PlacedBrick {
        PlacedBrick {
            level: 0,
            id,
            worker: 0,
            range,
            rect,
            place: BrickPlacement::level0(lo, hi),
            clipped: false,
            classified: false,
        }
    }

    /// The sampler over the decoded `brick` (`p` voxels a side, apron included), with the
    /// frame's macro-cell mask `occupied`.
    pub(crate) fn sampler<'a>(
        &self,
        brick: &'a Brick,
        occupied: &'a [i32],
        p: usize,
    ) -> Sampler<'a> {
        Sampler {
            data: VoxelData::of(&brick.voxels),
            size: [p; 3],
            place: self.place,
            occupied,
            cells: brick.cells,
        }
    }
}

/// What the frame pipeline shares between its stages.
pub(crate) struct FrameContext<'a> {
    pub camera: &'a Camera,
    /// Every pixel's ray, row by row.
    pub rays: PixelRays,
    /// The frame's table (weights and step applied).
    pub table: FrameTable,
    /// Sample distance, world units.
    pub delta: f32,
    /// The non-empty bricks on screen, front to back.
    pub bricks: Vec<PlacedBrick>,
    /// Shading, when on.
    pub shading: Option<Shading>,
    /// Whether the casters skip samples in transparent macro cells (`FrameSettings`).
    pub cell_skipping: bool,
    /// The classified levels and the frame's weights, where coarse bricks are drawn through
    /// them (`PlacedBrick::classified`).
    pub classes: Option<ClassFrame>,
}

/// The classified levels as one frame draws them.
pub(crate) struct ClassFrame {
    /// The file's records.
    pub levels: std::sync::Arc<crate::classes::ClassLevels>,
    /// The frame's weights, one per basis.
    pub k: Vec<f32>,
    /// The world length of a level-0 voxel along a ray (the smallest spacing): a level-l
    /// voxel's footprint is 2ˡ of them (`classes::frame_channels`' path length).
    pub voxel: f32,
}

impl ClassFrame {
    /// Brick `b` as the frame's weights draw it (`ClassLevels::weighted`), `None` where
    /// nothing shows (or the record failed, which the frame reports after casting).
    pub fn brick(&self, b: &PlacedBrick) -> Option<std::sync::Arc<crate::classes::WeightedBrick>> {
        self.levels
            .weighted(b.level as usize, b.id, &self.k, self.voxel)
    }
}
