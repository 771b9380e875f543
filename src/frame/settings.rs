//! The settings of a frame: every frame default, the one place they are written, and the
//! one check of the values.

use super::{CasterKind, CullMode};
use crate::clip::ClipBox;
use crate::error::{Error, Result};
use crate::lod::Lod;
use crate::pof::Combine;
use crate::setting::Setting;
use crate::tf::Classify;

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
        if !self.caster.runs_here() {
            return Err(Error::setting(
                Setting::Caster,
                format!(
                    "{} needs AVX-512F, which this CPU does not have (simd picks the widest loop it runs)",
                    self.caster.name()
                ),
            ));
        }
        if self.prefetch == 0 {
            return Err(Error::setting(Setting::Prefetch, "must be at least 1"));
        }
        Ok(())
    }
}
