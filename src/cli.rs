//! Command-line flags (clap) and dispatch to the commands in `cmd/`.
//!
//! The flags are those of `../shared/CONTRACT.md`; additions are marked in their help.
// The "[pofvol]" that marks an addition in `--help` is text, not a rustdoc link.
#![allow(rustdoc::broken_intra_doc_links)]

use crate::error::Result;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Out-of-core volume rendering with plenoptic-opacity-function visibility culling.
///
/// A volume is converted once into a compressed brick store; its plenoptic opacity functions
/// (POFs) are precomputed once per transfer-function family; every frame then culls occluded
/// bricks from the POFs alone before a voxel is read.
#[derive(Parser, Debug)]
#[command(name = "pofvol", version, about, long_about = None)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
// Parsed once per process: the size difference between variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Convert a raw / raw.gz / NRRD / NIfTI volume into a brick store, streaming.
    Convert(ConvertArgs),
    /// Print a store's dims, type, bricks, value range and compression.
    Info(InfoArgs),
    /// Write a store's voxels (or a region) back out as raw little-endian bytes.
    Export(ExportArgs),
    /// Check every brick's checksum and size; exit 2 naming the bad bricks.
    Verify(VerifyArgs),
    /// Write a deterministic CT-like head phantom of any size, raw or straight into a store.
    Synth(SynthArgs),
    /// Precompute the plenoptic opacity functions of every non-empty brick.
    Pof(PofArgs),
    /// Render one image (or N warm frames) of a store.
    Render(RenderArgs),
    /// Compare two images (PNG or PFM): RMSE, PSNR, max abs error, pixels off.
    Compare(CompareArgs),
    /// Time against error: render a grid of settings from seeded views against --reference.
    Sweep(SweepArgs),
    /// Synthesise a small phantom, convert, precompute POFs and render it with culling.
    Demo(DemoArgs),
}

/// `pofvol convert`.
#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input volume: .raw, .raw.gz, .nrrd/.nhdr, .nii, .nii.gz.
    pub input: PathBuf,
    /// Output store.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Voxels along X Y Z (raw input; else from the name like name_256x256x128_uint8.raw).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"])]
    pub dims: Option<Vec<u64>>,
    /// Voxel type: u8, u16, i16, f32 (raw input; else from the name).
    #[arg(long)]
    pub dtype: Option<String>,
    /// World distance between voxels along X Y Z [default: 1 1 1, or the header's].
    #[arg(long, num_args = 3, value_names = ["SX", "SY", "SZ"], allow_negative_numbers = true)]
    pub spacing: Option<Vec<f64>>,
    /// Brick edge in voxels.
    #[arg(long, default_value_t = 16)]
    pub brick: u32,
    /// zstd compression level (1–22).
    #[arg(long, default_value_t = 3)]
    pub level: i32,
    /// NaN/inf in float volumes: reject (default) or zero (NaN → 0, ±inf → ±max). [pofvol]
    #[arg(long, default_value = "reject")]
    pub non_finite: String,
    /// Payload layout curve: hilbert or z. [pofvol]
    #[arg(long, default_value = "hilbert")]
    pub curve: String,
}

/// `pofvol info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The store.
    pub store: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `pofvol export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The store.
    pub store: PathBuf,
    /// Output raw file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Half-open voxel region X0,Y0,Z0,X1,Y1,Z1 [default: the whole volume].
    #[arg(long)]
    pub region: Option<String>,
}

/// `pofvol verify`.
#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// The store.
    pub store: PathBuf,
}

/// `pofvol synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Output: a .raw file, or anything else for a brick store written directly.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Voxels along X Y Z.
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], required = true)]
    pub dims: Vec<u64>,
    /// u16 (CThead's scale) or u8 (the same divided by 16).
    #[arg(long, default_value = "u16")]
    pub dtype: String,
    /// Seed of the noise and small structures.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Brick edge when writing a store.
    #[arg(long, default_value_t = 16)]
    pub brick: u32,
}

/// `pofvol pof`.
#[derive(Args, Debug)]
pub struct PofArgs {
    /// The store.
    pub store: PathBuf,
    /// Transfer-function family (JSON, see the contract).
    #[arg(long)]
    pub tf: PathBuf,
    /// Sample views as THETAxPHI.
    #[arg(long, default_value = "36x36")]
    pub views: String,
    /// table (exact minima per view) or poly (cubic in θ, φ, shifted down to stay conservative).
    #[arg(long, default_value = "table")]
    pub encoding: String,
    /// Also store the paper's POF sets (the aggressive multi-basis estimate).
    #[arg(long)]
    pub sets: bool,
    /// Sub-footprints per side: S×S minima per view (1 = the paper's single minimum). [pofvol]
    #[arg(long, default_value_t = 2)]
    pub subdiv: usize,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output POF file [default: STORE.pof beside the store]. [pofvol]
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `pofvol render`.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// The store.
    pub store: PathBuf,
    /// Transfer-function family (JSON, see the contract).
    #[arg(long)]
    pub tf: PathBuf,
    /// Weights k0,k1,... overriding the file's (one per basis, each ≥ 0).
    #[arg(long, allow_negative_numbers = true)]
    pub k: Option<String>,
    /// Polar angle of the eye direction, degrees.
    #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
    pub theta: f64,
    /// Azimuth of the eye direction, degrees.
    #[arg(long, default_value_t = -90.0, allow_negative_numbers = true)]
    pub phi: f64,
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
    /// feedback (default: the real image so far plus POF bounds where POFs exist), pof (POFs
    /// alone), exact (the sequential oracle) or none.
    #[arg(long)]
    pub cull: Option<String>,
    /// Lookahead in bricks: the next batch read (and decided) while one is cast.
    #[arg(long, default_value_t = pofvol_prefetch())]
    pub prefetch: usize,
    /// Opacity beyond which a pixel counts as opaque for culling.
    #[arg(long, default_value_t = 0.95, allow_negative_numbers = true)]
    pub threshold: f64,
    /// bound (Σ kᵢ·min Dᵢ, conservative) or sets (POF sets, aggressive).
    #[arg(long, default_value = "bound")]
    pub pof_combine: String,
    /// POF file [default: STORE.pof]. [pofvol]
    #[arg(long)]
    pub pof: Option<PathBuf>,
    /// Memory budget of decoded bricks, MiB.
    #[arg(long, default_value_t = 1024)]
    pub cache_mb: u64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// The f64 reference: image order, exact clipping, step 1/16, no culling or early stop.
    #[arg(long)]
    pub reference: bool,
    /// Gradient shading (off by default).
    #[arg(long)]
    pub shade: bool,
    /// simd (explicit SIMD, 16 AVX-512 or 8 lanes as built) or scalar (the conformance
    /// reference).
    #[arg(long, default_value = "simd")]
    pub caster: String,
    /// Curve dealing bricks to workers: hilbert or z. [pofvol]
    #[arg(long, default_value = "hilbert")]
    pub curve: String,
    /// Render N more warm frames after the first and report their times.
    #[arg(long, default_value_t = 0)]
    pub frames: usize,
    /// Output PNG (8-bit RGB over black).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the linear premultiplied RGB as PFM.
    #[arg(long)]
    pub float: Option<PathBuf>,
    /// Write the frame's statistics as JSON.
    #[arg(long)]
    pub stats: Option<PathBuf>,
}

/// `pofvol compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// First image (PNG or PFM).
    pub a: PathBuf,
    /// Second image (PNG or PFM).
    pub b: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `pofvol sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The store.
    pub store: PathBuf,
    /// Transfer-function family.
    #[arg(long)]
    pub tf: PathBuf,
    /// Number of seeded random views.
    #[arg(long, default_value_t = 3)]
    pub views: usize,
    /// Seed of the views.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (created if missing; its parent must exist).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Image size WxH. [pofvol]
    #[arg(long, default_value = "256x256")]
    pub size: String,
    /// Worker threads [default: all cores]. [pofvol]
    #[arg(long)]
    pub threads: Option<usize>,
}

/// `pofvol demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output image.
    #[arg(short, long, default_value = "demo.png")]
    pub output: PathBuf,
    /// Phantom edge in voxels. [pofvol]
    #[arg(long, default_value_t = 128)]
    pub size: u64,
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    use crate::cmd;
    match cli.command {
        Command::Convert(a) => cmd::store::convert(a),
        Command::Info(a) => cmd::store::info(a),
        Command::Export(a) => cmd::store::export(a),
        Command::Verify(a) => cmd::store::verify(a),
        Command::Synth(a) => cmd::synth::synth(a),
        Command::Pof(a) => cmd::pof::pof(a),
        Command::Render(a) => cmd::render::render(a),
        Command::Compare(a) => cmd::compare::compare(a),
        Command::Sweep(a) => cmd::sweep::sweep(a),
        Command::Demo(a) => cmd::demo::demo(a),
    }
}

const fn pofvol_prefetch() -> usize {
    crate::render::DEFAULT_PREFETCH
}
