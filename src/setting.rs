//! The settings a user chooses, by name: a library error says which one is at fault
//! ([`crate::error::Error::setting`]), and a front end says it in its own terms (the binary
//! as its flag), so the library knows no command line.

use pofvol_bricks::StoreSetting;
use std::fmt;

/// A setting of a scene, a frame, a camera path or a computation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Setting {
    /// A setting of reading a source or writing a store.
    Store(StoreSetting),
    /// The TF's weights (`RenderSettings::k`).
    Weights,
    /// A ParaView preset's value range (`RenderSettings::tf_range`).
    TfRange,
    /// The eye's polar angle.
    Theta,
    /// The eye's azimuth.
    Phi,
    /// The perspective field of view.
    Fov,
    /// The orthographic projection (instead of perspective).
    Orthographic,
    /// The image size.
    Size,
    /// The magnification.
    Zoom,
    /// The view-up.
    Up,
    /// A named view.
    View,
    /// The clipping box.
    Clip,
    /// A turntable's frame count.
    Orbit,
    /// The frames of a camera path to render.
    FrameRange,
    /// The sample distance.
    Step,
    /// The culling opacity threshold.
    Threshold,
    /// The caster.
    Caster,
    /// The culling mode.
    Cull,
    /// How POF bases combine.
    PofCombine,
    /// POFs of the pairs of TF bases too (for combining them as sets).
    PofSets,
    /// Worker threads.
    Threads,
    /// The decoded-brick cache's budget.
    CacheBudget,
    /// The streaming lookahead.
    Prefetch,
    /// Rays per pixel along each image axis.
    Supersample,
    /// Rays per pixel along each axis of a sweep's reference image.
    ReferenceSupersample,
    /// Gradient shading.
    Shade,
    /// The f64 reference renderer.
    Reference,
    /// Classification, post or pre-integrated.
    Classify,
    /// The level of detail.
    Lod,
    /// The auto level's pixels per voxel.
    LodPixels,
    /// The TF-aware refinement of the auto cut.
    LodTolerance,
    /// POF sub-footprints per side.
    Subdiv,
}

impl Setting {
    /// The setting's own name, as the library says it.
    pub fn name(self) -> &'static str {
        match self {
            Setting::Store(s) => s.name(),
            Setting::Weights => "weights",
            Setting::TfRange => "TF range",
            Setting::Theta => "theta",
            Setting::Phi => "phi",
            Setting::Fov => "field of view",
            Setting::Orthographic => "orthographic projection",
            Setting::Size => "size",
            Setting::Zoom => "zoom",
            Setting::Up => "view-up",
            Setting::View => "named view",
            Setting::Clip => "clip box",
            Setting::Orbit => "orbit",
            Setting::FrameRange => "frame range",
            Setting::Step => "step",
            Setting::Threshold => "threshold",
            Setting::Caster => "caster",
            Setting::Cull => "cull",
            Setting::PofCombine => "POF combine",
            Setting::PofSets => "POF sets",
            Setting::Threads => "threads",
            Setting::CacheBudget => "cache budget",
            Setting::Prefetch => "prefetch",
            Setting::Supersample => "supersample",
            Setting::ReferenceSupersample => "reference supersample",
            Setting::Shade => "shade",
            Setting::Reference => "reference",
            Setting::Classify => "classify",
            Setting::Lod => "level of detail",
            Setting::LodPixels => "LOD pixels",
            Setting::LodTolerance => "LOD tolerance",
            Setting::Subdiv => "subdivisions",
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
