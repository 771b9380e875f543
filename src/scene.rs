//! A scene opened for rendering: [`RenderSettings`] (with documented defaults) opened into
//! a store, TF family, POFs, renderer, camera and frame settings, every value checked. What
//! `pofvol render`, `sweep` and `demo` share, so no command copies another's defaults.

use crate::camera::{Camera, Projection};
use crate::classes::ClassLevels;
use crate::clip::ClipBox;
use crate::error::{Error, Message, Result};
use crate::frame::{CasterKind, CullMode, FrameSettings, PofUse, REFERENCE_STEP};
use crate::gradient::GradientFilter;
use crate::image::Image;
use crate::lod::Lod;
use crate::occupied_box::occupied_box;
use crate::orientation::{self, NamedView};
use crate::pof::{self, Combine, PofStore};
use crate::render::Renderer;
use crate::setting::Setting;
use crate::supersample;
use crate::task::Task;
use crate::tf::{BasisTables, Classify, TableAxis, TfFamily, WeightedFamily};
use glam::DVec3;
use pofvol_bricks::{Curve, Store, StoreSetting, Wording};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use crate::frame::MIN_STEP;

/// How to open and render a scene. [`RenderSettings::new`] gives the defaults: the frame's
/// from `FrameSettings::default()`, the one place they are written.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// The store.
    pub store: PathBuf,
    /// The transfer-function family (JSON, see the contract).
    pub tf: PathBuf,
    /// Weights `k0,k1,...` overriding the file's; default `None` (the file's).
    pub k: Option<String>,
    /// Polar angle of the eye direction, degrees; default 90.
    pub theta: f64,
    /// Azimuth of the eye direction, degrees; default −90.
    pub phi: f64,
    /// Projection; default orthographic.
    pub projection: Projection,
    /// Image width and height; default 512 × 512.
    pub size: (usize, usize),
    /// Sample distance in units of the smallest spacing; default `None`: the frame's
    /// default (`frame::DEFAULT_STEP`), or [`REFERENCE_STEP`] for the reference.
    pub step: Option<f64>,
    /// Culling; default `None`: the frame's default, `Feedback` (with POF bounds when POFs
    /// exist).
    pub cull: Option<CullMode>,
    /// Opacity beyond which a pixel counts as opaque for culling; default
    /// `frame::DEFAULT_THRESHOLD`.
    pub threshold: f64,
    /// How POF bases combine; default `Bound`.
    pub combine: Combine,
    /// POF file; default `None`: the TF family's (`pof::find`), used when it exists and
    /// matches.
    pub pof: Option<PathBuf>,
    /// Memory budget of decoded bricks, MiB; default 1024.
    pub cache_mb: u64,
    /// Lookahead of the streaming frame, bricks; default `frame::DEFAULT_PREFETCH`.
    pub prefetch: usize,
    /// Worker threads; default all cores.
    pub threads: usize,
    /// Render the f64 reference instead (image order, exact clipping); default off.
    pub reference: bool,
    /// Gradient shading; default off.
    pub shade: bool,
    /// Caster; default `Simd`.
    pub caster: CasterKind,
    /// Curve dealing bricks to workers; default Hilbert.
    pub curve: Curve,
    /// Classification; default `Auto` (resolved per frame by `tf::classify_choice::resolve`;
    /// the casters pre-integrate where it resolves to `Pre`, `FrameSettings::classify`).
    pub classify: Classify,
    /// Level of detail; default `Lod::AUTO` (level 0 on a store without levels; the
    /// reference is always full resolution).
    pub lod: Lod,
    /// The auto cut's error tolerance (`FrameSettings::lod_tolerance`); default `None`,
    /// `lod::DEFAULT_TOLERANCE`.
    pub lod_tolerance: Option<f64>,
    /// View-up (world); default `None`: world +z, or +y looking along z (the contract's rule).
    pub up: Option<[f64; 3]>,
    /// A named view (replaces θ, φ and the view-up); default `None`. Needs the store's
    /// patient orientation: an error for stores without one.
    pub view: Option<NamedView>,
    /// Magnification; default 1 (the volume's bounding sphere just fits).
    pub zoom: f64,
    /// A ParaView preset's range: its colour positions mapped onto (lo, hi); default `None`
    /// (the preset's own positions; a pofvol TF takes none).
    pub tf_range: Option<(f64, f64)>,
    /// The clipping box, world units; default `None` (the whole volume).
    pub clip: Option<ClipBox>,
    /// Rays per pixel along each image axis, box-filtered (`supersample`); default 1.
    pub supersample: usize,
    /// Draw coarse levels through the classified levels (`classes`) where they are current;
    /// default on (off: by their value means, as stores without them are drawn).
    pub classified_levels: bool,
    /// Per-pixel jitter of the first sample (`FrameSettings::jitter`, also the
    /// reference's); default `frame::DEFAULT_JITTER`.
    pub jitter: bool,
    /// Frame the camera on the data the TF can see (`Camera::fitted_to` of
    /// `occupied_box`, inside the clip box), not the volume's bounding sphere; default off.
    pub fit: bool,
}

/// Everything a render needs, validated.
pub struct Scene {
    /// The renderer over the store, with the POFs if any.
    pub renderer: Renderer,
    /// The TF family.
    pub tf: TfFamily,
    /// The weights.
    pub k: Vec<f64>,
    /// The frame settings.
    pub settings: FrameSettings,
    /// Whether frames are the f64 reference's (`Scene::render_frame`), not the casters'.
    pub reference: bool,
    /// The classification asked for (resolved per frame by `Scene::render_frame`).
    pub classify: Classify,
    /// The camera, at the supersampled size (`supersample` times the image's each way).
    pub camera: Camera,
    /// Rays per pixel along each axis: the frame is rendered by `camera` and
    /// [`Scene::finish`] box-filters it down to the image's size.
    pub supersample: usize,
    /// The finest-level POF file the frame culls with, if any (a coarse level's when level 0
    /// has none).
    pub pof_path: Option<PathBuf>,
    /// Things the user should know that do not stop the render (one line each, without a
    /// prefix): a stale POF file not used, a TF that misses the data's values.
    pub warnings: Vec<Message>,
}

impl RenderSettings {
    /// The defaults (see each field) for `store` and `tf`.
    pub fn new(store: impl Into<PathBuf>, tf: impl Into<PathBuf>) -> RenderSettings {
        let frame = FrameSettings::default();
        RenderSettings {
            store: store.into(),
            tf: tf.into(),
            k: None,
            theta: 90.0,
            phi: -90.0,
            projection: Projection::Ortho,
            size: (512, 512),
            step: None,
            cull: None,
            threshold: frame.threshold,
            combine: frame.combine,
            pof: None,
            cache_mb: 1024,
            prefetch: frame.prefetch,
            threads: crate::threads::all_cores(),
            reference: false,
            shade: frame.shade,
            caster: frame.caster,
            curve: Curve::Hilbert,
            classify: frame.classify,
            lod: frame.lod,
            lod_tolerance: frame.lod_tolerance,
            up: None,
            view: None,
            zoom: 1.0,
            tf_range: None,
            clip: frame.clip,
            supersample: 1,
            classified_levels: frame.classified_levels,
            jitter: frame.jitter,
            fit: false,
        }
    }

    /// Opens store, TF and POFs and checks every setting.
    pub fn open(&self) -> Result<Scene> {
        let store = Arc::new(Store::open(&self.store)?);
        let tf = TfFamily::load_with_range(&self.tf, self.tf_range)?;
        let k = match &self.k {
            Some(s) => tf.parse_weights(s)?,
            None => tf.weights.clone(),
        };
        let (w, h) = supersample::supersampled_size(
            Setting::Supersample,
            self.supersample,
            self.size,
            MAX_SIDE,
        )?;
        crate::threads::worker_threads(Some(self.threads))?;
        // The casters pre-integrate without self-attenuation; the pre-integrated reference
        // does not shade.
        if self.classify == Classify::PreAttenuated && (!self.reference || self.shade) {
            return Err(Error::setting_value(
                Setting::Classify,
                "pre-attenuated",
                "only the unshaded reference renderer integrates self-attenuation",
            ));
        }
        if self.classify == Classify::Pre && self.reference && self.shade {
            return Err(Error::setting_value(
                Setting::Classify,
                "pre",
                "the reference renderer pre-integrates only unshaded",
            ));
        }
        if self.cache_mb == 0 {
            return Err(Error::setting(Setting::CacheBudget, "must be at least 1"));
        }
        let pof_path = self
            .pof
            .clone()
            .unwrap_or_else(|| pof::find(&self.store, store.levels(), &tf));
        let defaults = FrameSettings::default();
        let cull = self.cull.unwrap_or(defaults.cull);
        let mut warnings = Vec::new();
        // POF files that are there but do not fit (another TF, damaged): said, not used.
        let mut stale = Vec::new();
        let pofs = if pof_path.exists() {
            match PofStore::open(&pof_path, &store, &tf) {
                Ok(p) => Some(p),
                // Explicitly asked-for POFs must be right; the default file may just be stale:
                // say so, and render without culling (the image is right, only slower).
                Err(e) if self.pof.is_some() || cull.pof_use() == PofUse::Required => {
                    return Err(e)
                }
                Err(e) => {
                    stale.push(e);
                    None
                }
            }
        } else if self.pof.is_some() {
            return Err(Error::new(pof_path.display(), "POF file does not exist"));
        } else {
            None
        };
        // Coarser levels' POFs beside it (`pof::level_path`), where present and current.
        let level_pofs: Vec<Option<PofStore>> = (1..store.levels())
            .map(|l| {
                let p = pof::level_path(&pof_path, l);
                if !p.exists() {
                    return None;
                }
                PofStore::open_level(&p, &store, l, &tf)
                    .map_err(|e| stale.push(e))
                    .ok()
            })
            .collect();
        let classes = self.classes(&store, &tf, &pof_path, pofs.is_some(), &mut warnings);
        if let Some(e) = stale.first() {
            if cull.pof_use() == PofUse::WhereFound {
                let more = match stale.len() {
                    1 => String::new(),
                    n => format!(" (and {} more POF files)", n - 1),
                };
                warnings.push(Message::text(format!(
                    "{e}{more}: not using them (culling by the image alone, slower)"
                )));
            }
        }
        let any_pofs = pofs.is_some() || level_pofs.iter().any(Option::is_some);
        // The levels drawn without POFs while others have them: their bricks are culled by
        // the opacity floor of their value range alone, which `--cull pof` should say.
        let has_pofs = |l: usize| match l {
            0 => pofs.is_some(),
            _ => level_pofs[l - 1].is_some(),
        };
        let bare: Vec<usize> = match self.lod {
            _ if self.reference => Vec::new(),
            Lod::Level(n) => vec![n],
            Lod::Auto { .. } => (0..store.levels()).collect(),
        }
        .into_iter()
        .filter(|&l| l < store.levels() && !has_pofs(l))
        .collect();
        if cull.pof_use() == PofUse::Required && any_pofs && !bare.is_empty() {
            let names: Vec<String> = bare.iter().map(|l| l.to_string()).collect();
            warnings.push(Message::setting_value(
                Setting::Cull,
                "pof",
                Wording::from(format!(
                    "no POFs of level {} for this TF ({}): bricks drawn there are culled by \
                     their value range's opacity floor alone (run ",
                    names.join(", "),
                    pof::level_path(&pof_path, bare[0]).display(),
                ))
                .term(self.pof_task())
                .text(")"),
            ));
        }
        // The finest POF file culling reads, recorded in the stats.
        let used_pof = match self.lod {
            Lod::Level(n) => Some(n).filter(|&n| n < store.levels() && has_pofs(n)),
            Lod::Auto { .. } => (0..store.levels()).find(|&l| has_pofs(l)),
        }
        .map(|l| pof::level_path(&pof_path, l));
        if cull.pof_use() == PofUse::Required && !any_pofs {
            return Err(Error::setting_value(
                Setting::Cull,
                "pof",
                Wording::from(format!("no POFs at {}: run ", pof_path.display()))
                    .term(self.pof_task())
                    .text(" first"),
            ));
        }
        if self.combine == Combine::Sets && !pofs.as_ref().is_some_and(|p| p.has_sets()) {
            return Err(Error::setting_value(
                Setting::PofCombine,
                "sets",
                Wording::from("the POFs were computed without ").term(Setting::PofSets),
            ));
        }
        let settings = FrameSettings {
            step: self.step.unwrap_or(if self.reference {
                REFERENCE_STEP
            } else {
                defaults.step
            }),
            cull,
            threshold: self.threshold,
            combine: self.combine,
            caster: self.caster,
            shade: self.shade,
            prefetch: self.prefetch,
            lod: self.lod,
            lod_tolerance: self.lod_tolerance,
            clip: self.clip,
            classified_levels: self.classified_levels,
            jitter: self.jitter,
            classify: self.classify,
            ..defaults
        };
        settings.check()?;
        if let Some(w) =
            tf_range_warning(&store, WeightedFamily::new(&tf, &k), &self.tf, &self.store)
        {
            warnings.push(w);
        }
        if let Some(w) = self.shade_apron_warning(&store) {
            warnings.push(w);
        }
        let cache = (self.cache_mb as usize).saturating_mul(1 << 20);
        // The POF file the frame's culling reads, recorded in the stats.
        let pof_path = used_pof.filter(|_| !self.reference && cull.pof_use() != PofUse::Ignored);
        let renderer = Renderer::new(store, &tf, pofs, cache, self.threads, self.curve)
            .with_level_pofs(level_pofs)
            .with_classes(classes);
        if let Some(w) = self.preint_apron_warning(&renderer, &k, &settings)? {
            warnings.push(w);
        }
        let camera = Camera::new(
            self.theta,
            self.phi,
            self.projection,
            renderer.extent(),
            w,
            h,
        )?;
        if let Some(c) = &self.clip {
            let ext = renderer.extent();
            let meets = (0..3).all(|a| c.lo[a] <= ext[a] && c.hi[a] > 0.0);
            if !meets {
                warnings.push(Message::setting(
                    Setting::Clip,
                    format!(
                        "the box misses the volume, whose world box is [0, {}] x [0, {}] x \
                         [0, {}]: the image will be empty",
                        ext.x, ext.y, ext.z
                    ),
                ));
            }
        }
        let camera = orientation::place_camera(
            camera,
            &self.store,
            renderer.store().header().spacing,
            self.view,
            self.up,
            self.zoom,
        )?;
        let camera = match self.fitted_box(&renderer, &k)? {
            Some((lo, hi)) => camera.fitted_to(lo, hi)?,
            None => camera,
        };
        Ok(Scene {
            renderer,
            tf,
            k,
            settings,
            reference: self.reference,
            classify: self.classify,
            camera,
            supersample: self.supersample,
            pof_path,
            warnings,
        })
    }
}

impl RenderSettings {
    /// The classified levels beside the family's POFs (`pof::classes_path` of `pof_path`),
    /// where the frames can draw coarse levels and the file is current; stale there, or
    /// missing beside the family's current POFs (`current_pofs`: an older `pof`), one warning
    /// naming the command that adds them (coarse levels are then drawn by their value means).
    fn classes(
        &self,
        store: &Store,
        tf: &TfFamily,
        pof_path: &std::path::Path,
        current_pofs: bool,
        warnings: &mut Vec<Message>,
    ) -> Option<ClassLevels> {
        let coarse = match self.lod {
            Lod::Level(n) => n > 0,
            Lod::Auto { .. } => true,
        };
        if !self.classified_levels || self.reference || !coarse || store.levels() < 2 {
            return None;
        }
        let path = pof::classes_path(pof_path);
        let fix = Wording::from("coarse levels are drawn by their value means (run ")
            .term(self.pof_task())
            .text(" to add them)");
        if !path.exists() {
            // Said beside current POFs (an older `pof` that did not write them); a store never
            // given `pof`, or with stale POFs, is told so by its other warnings.
            if current_pofs {
                warnings.push(Message::new(
                    format_args!("no classified levels at {}", path.display()),
                    fix,
                ));
            }
            return None;
        }
        match ClassLevels::open(&path, store, tf) {
            Ok(c) => Some(c),
            Err(e) => {
                warnings.push(Message::text(e.message().worded().text(": ").then(fix)));
                None
            }
        }
    }

    /// Computing the POFs of this scene's store for its TF family.
    fn pof_task(&self) -> Task {
        Task::Pofs {
            store: self.store.clone(),
            tf: self.tf.clone(),
        }
    }

    /// With `shade`, on a store whose apron is too thin for central differences: its
    /// gradients are each cell's own (`GradientFilter::for_apron`), which on smooth data
    /// (MRI above all) shows the voxel grid as a crosshatch. One line naming the fix.
    fn shade_apron_warning(&self, store: &Store) -> Option<Message> {
        let apron = store.grid().apron;
        (self.shade && GradientFilter::for_apron(apron) == GradientFilter::Cell).then(|| {
            Message::setting(
                Setting::Shade,
                Wording::from(format!(
                    "{} has an apron of {apron}, so it shades with per-cell gradients \
                 (a voxel crosshatch on smooth data such as MRI); convert (or synth) it with ",
                    self.store.display()
                ))
                .term(Setting::Store(StoreSetting::Apron))
                .text(" 2 for smooth shading"),
            )
        })
    }

    /// A frame the casters pre-integrate, on a store whose apron is thinner than 2: a
    /// segment's front at a brick's entry through a high face lies past the stored voxels and
    /// is read at the nearest one (docs/GUIDE.md, `--classify`), which under a spike TF shows
    /// as seams along brick faces (measured up to 0.4 on the synth phantom). One line naming
    /// the fix; the reference reads the whole volume and needs none.
    fn preint_apron_warning(
        &self,
        renderer: &Renderer,
        k: &[f64],
        settings: &FrameSettings,
    ) -> Result<Option<Message>> {
        let apron = renderer.store().grid().apron;
        if self.reference || apron >= 2 || renderer.classification(k, settings)? == Classify::Post {
            return Ok(None);
        }
        Ok(Some(Message::setting(
            Setting::Classify,
            Wording::from(format!(
                "{} has an apron of {apron}, so pre-integrated segments that enter a brick \
                 through its far faces take their front from the nearest stored voxel (seams \
                 along brick faces under a sharp TF); convert (or synth) it with ",
                self.store.display()
            ))
            .term(Setting::Store(StoreSetting::Apron))
            .text(" 2"),
        )))
    }

    /// With `fit`, the world box to frame: the TF's occupied box inside the clip box;
    /// `None` without `fit` or when nothing is left (the image is empty anyway, and the
    /// TF-range or clip warning says why).
    fn fitted_box(&self, renderer: &Renderer, k: &[f64]) -> Result<Option<(DVec3, DVec3)>> {
        if !self.fit {
            return Ok(None);
        }
        let b = occupied_box(
            renderer.store(),
            renderer.tables().member(k),
            renderer.spacing(),
        )?;
        Ok(match (b, &self.clip) {
            (Some((lo, hi)), Some(c)) => c.intersect(lo, hi),
            (b, _) => b,
        })
    }
}

/// The largest rendered image side, pixels (supersampled included).
pub const MAX_SIDE: usize = 16384;

impl Scene {
    /// The image of a frame rendered by this scene's camera: box-filtered to the image's
    /// size when supersampled (unchanged otherwise).
    pub fn finish(&self, frame: Image) -> Image {
        match self.supersample {
            1 => frame,
            n => supersample::box_filter(&frame, n),
        }
    }
}

/// A warning when no weighted basis of `member` has any opacity over the store's value
/// range: every brick is empty and the image will be black.
fn tf_range_warning(
    store: &Store,
    member: WeightedFamily,
    tf_path: &Path,
    store_path: &Path,
) -> Option<Message> {
    let h = store.header();
    let tables = BasisTables::new(member.family, TableAxis::for_store(h));
    tables
        .member(member.weights)
        .empty(h.value_min, h.value_max)
        .then(|| {
            Message::new(
                tf_path.display(),
                Wording::from(format!(
                    "no weighted basis has opacity within the data's values {} .. {}: the image \
                 will be empty (see ",
                    h.value_min, h.value_max,
                ))
                .term(Task::Histogram {
                    store: store_path.to_path_buf(),
                })
                .text(" to place the TF)"),
            )
        })
}
