//! The flags that say what a frame shows and how — the store, the TF family, the camera and
//! the frame settings — declared once for `render` and `view` (each flattens them into its
//! own flags), so that the two commands take the same spellings, defaults and checks.

use super::render::{parse_lod, starting_view};
use super::util::parse_size;
use crate::values::{CasterArg, ClassifyArg, CombineArg, CullArg, CurveArg, ViewArg};
use clap::Args;
use pofvol::camera::Projection;
use pofvol::clip::ClipBox;
use pofvol::error::{Error, Result};
use pofvol::scene::RenderSettings;
use pofvol::threads::worker_threads;
use std::path::PathBuf;

/// The store, TF family, camera and frame flags.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// The store.
    pub store: PathBuf,
    /// Transfer-function family (JSON; the format is in docs/GUIDE.md).
    #[arg(long)]
    pub tf: PathBuf,
    /// Weights k0,k1,... overriding the file's (one per basis, each ≥ 0).
    #[arg(long, allow_hyphen_values = true)]
    pub k: Option<String>,
    /// Polar angle of the eye direction from +z, degrees (docs/GUIDE.md, Camera)
    /// [default: 90; with no --theta, --phi, --up or --view, a store with a patient
    /// orientation is seen from the front (--view anterior)].
    #[arg(long, allow_negative_numbers = true)]
    pub theta: Option<f64>,
    /// Azimuth of the eye direction from +x towards +y, degrees [default: -90].
    #[arg(long, allow_negative_numbers = true)]
    pub phi: Option<f64>,
    /// View-up X Y Z (world), projected onto the image plane [default: +z; +y looking along z].
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
    pub up: Option<Vec<f64>>,
    /// A named view of a store whose patient orientation is known (NIfTI or DICOM input): anterior,
    /// posterior, left, right (head up), superior, inferior (face up). Replaces --theta,
    /// --phi and --up.
    #[arg(long, value_enum, conflicts_with_all = ["theta", "phi", "up"])]
    pub view: Option<ViewArg>,
    /// Magnification: > 1 zooms in (ortho: half-height R/F; perspective: the eye moves in).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub zoom: f64,
    /// Orthographic projection (the default).
    #[arg(long, conflicts_with = "fov")]
    pub ortho: bool,
    /// Perspective projection with this vertical field of view, degrees.
    #[arg(long, allow_negative_numbers = true)]
    pub fov: Option<f64>,
    /// Image size WxH.
    #[arg(long, default_value = "512x512")]
    pub size: String,
    /// Sample distance in units of the smallest voxel spacing.
    #[arg(long, allow_negative_numbers = true)]
    pub step: Option<f64>,
    /// feedback (default: the real image so far, plus POF bounds where POFs exist), pof
    /// (POFs alone), exact (the sequential oracle) or none.
    #[arg(long, value_enum)]
    pub cull: Option<CullArg>,
    /// Lookahead in bricks: the next batch read (and decided) while one is cast.
    #[arg(long, default_value_t = pofvol::render::DEFAULT_PREFETCH)]
    pub prefetch: usize,
    /// Opacity beyond which a pixel counts as opaque for culling.
    #[arg(long, default_value_t = pofvol::frame::DEFAULT_THRESHOLD, allow_negative_numbers = true)]
    pub threshold: f64,
    /// bound (Σ kᵢ·min Dᵢ, conservative) or sets (POF sets, aggressive).
    #[arg(long, value_enum, default_value_t = CombineArg::Bound)]
    pub pof_combine: CombineArg,
    /// POF file [default: the TF family's, STORE.pof-<hash>, or an old store's STORE.pof]. [pofvol]
    #[arg(long)]
    pub pof: Option<PathBuf>,
    /// Memory budget of decoded bricks, MiB.
    #[arg(long, default_value_t = 1024)]
    pub cache_mb: u64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Gradient shading (off by default).
    #[arg(long)]
    pub shade: bool,
    /// simd (explicit SIMD, the widest this CPU runs: 16 AVX-512 lanes or 8; simd8 and
    /// simd16 pick the width) or scalar (the conformance reference).
    #[arg(long, value_enum, default_value_t = CasterArg::Simd)]
    pub caster: CasterArg,
    /// Curve dealing bricks to workers: hilbert or z. [pofvol]
    #[arg(long, value_enum, default_value_t = CurveArg::Hilbert)]
    pub curve: CurveArg,
    /// Classification: auto (per frame: pre where a weighted basis has an opacity peak
    /// narrower than one step's value change, else post; the casters classify post), post
    /// (each sample looked up) or pre (consecutive samples' segment pre-integrated; so far
    /// only with --reference, unshaded).
    #[arg(long, value_enum, default_value_t = ClassifyArg::Auto)]
    pub classify: ClassifyArg,
    /// Level of detail: auto (per brick the coarsest level whose voxel spans at most
    /// --lod-pixels pixels and whose estimated image error stays within --lod-tolerance) or
    /// N (level N everywhere; 0 is full resolution). Stores without levels: 0.
    #[arg(long, default_value = "auto")]
    pub lod: String,
    /// With --lod auto: the largest on-screen size of a drawn voxel, pixels.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub lod_pixels: f64,
    /// With --lod auto: the bound on a brick's estimated image error — the spread of what
    /// one voxel of its level does to a ray (opacity, premultiplied colour) over the values
    /// the brick holds; a brick over it is drawn finer (E ≥ 0; 1 bounds nothing)
    /// [default: 1, no bound: the pixel cut alone; 0.3 keeps CThead at 64² within 0.01 dB
    /// of level 0, docs/PERFORMANCE.md]. [pofvol]
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    pub lod_tolerance: Option<f64>,
    /// Draw coarse levels by classifying the means of their values, as stores without
    /// classified levels are drawn, instead of through the classified levels `pofvol pof`
    /// computes (per basis, the footprint's mean extinction, colour and covariances).
    /// [pofvol]
    #[arg(long)]
    pub value_levels: bool,
    /// With a ParaView preset as --tf: map its colour positions onto LO..HI (data
    /// values) [default: the preset's own positions]. [pofvol]
    #[arg(long, num_args = 2, value_names = ["LO", "HI"], allow_negative_numbers = true)]
    pub range: Option<Vec<f64>>,
    /// Render only what lies inside this box, world units (the volume's box is
    /// [0,(X−1)sx] × …): X0 ≤ x < X1 and so on. [pofvol]
    #[arg(long, num_args = 6, value_names = ["X0", "X1", "Y0", "Y1", "Z0", "Z1"], allow_negative_numbers = true)]
    pub clip: Option<Vec<f64>>,
}

/// The camera angles without --theta/--phi: from −y, head (+z) up.
const DEFAULT_ANGLES: (f64, f64) = (90.0, -90.0);

impl SceneArgs {
    /// `--theta`, or its default.
    pub fn theta(&self) -> f64 {
        self.theta.unwrap_or(DEFAULT_ANGLES.0)
    }

    /// `--phi`, or its default.
    pub fn phi(&self) -> f64 {
        self.phi.unwrap_or(DEFAULT_ANGLES.1)
    }

    /// The library's render settings for these flags; `moving`: a turntable or camera path
    /// places the camera itself (no default named view).
    pub fn settings(&self, moving: bool) -> Result<RenderSettings> {
        let placed = self.theta.is_some() || self.phi.is_some() || self.up.is_some();
        Ok(RenderSettings {
            k: self.k.clone(),
            theta: self.theta(),
            phi: self.phi(),
            projection: match self.fov {
                Some(fov) => Projection::Perspective { fov },
                None => Projection::Ortho,
            },
            size: parse_size("--size", &self.size)?,
            step: self.step,
            cull: self.cull.map(Into::into),
            threshold: self.threshold,
            combine: self.pof_combine.into(),
            pof: self.pof.clone(),
            cache_mb: self.cache_mb,
            prefetch: self.prefetch,
            threads: worker_threads(self.threads)?,
            shade: self.shade,
            caster: self.caster.into(),
            curve: self.curve.into(),
            classify: self.classify.into(),
            lod: parse_lod(&self.lod, self.lod_pixels)?,
            lod_tolerance: self.lod_tolerance_checked()?,
            classified_levels: !self.value_levels,
            up: self.up.as_ref().map(|u| [u[0], u[1], u[2]]),
            view: starting_view(self.view.map(Into::into), placed || moving, &self.store)?,
            zoom: self.zoom,
            tf_range: super::tf::range_pair(&self.range),
            clip: self.clip.as_deref().map(ClipBox::from_bounds).transpose()?,
            ..RenderSettings::new(&self.store, &self.tf)
        })
    }

    /// The POF file the frames read: `--pof`, or the one beside the store keyed by the TF's
    /// family (the unkeyed legacy name when the TF does not load: the command then fails on
    /// the TF anyway).
    pub fn pof_path(&self) -> PathBuf {
        self.pof.clone().unwrap_or_else(|| {
            match pofvol::tf::TfFamily::load_with_range(
                &self.tf,
                super::tf::range_pair(&self.range),
            ) {
                Ok(tf) => pofvol::pof::family_path(&self.store, &tf),
                Err(_) => pofvol::pof::legacy_path(&self.store),
            }
        })
    }

    /// `--lod-tolerance`, which refines the auto cut: an error beside a forced level.
    fn lod_tolerance_checked(&self) -> Result<Option<f64>> {
        match self.lod_tolerance {
            Some(_) if self.lod != "auto" => Err(Error::new(
                "--lod-tolerance",
                format!("refines --lod auto, not --lod {}", self.lod),
            )),
            t => Ok(t),
        }
    }
}
