//! `pofvol convert`: a volume of any read format into a store, with its levels.

use crate::commands::output_guard::{Kind, Plan};
use crate::commands::util::progress_bar;
use crate::out::say;
use crate::values::{CurveArg, DtypeArg, NonFiniteArg};
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol_bricks::{open_source, ConvertOptions, Levels, SourceOverrides};
use std::path::PathBuf;

/// `pofvol convert`.
#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input volume: .raw, .raw.gz, .nrrd/.nhdr, .nii, .nii.gz; an OME-Zarr folder (NGFF 0.4
    /// on Zarr v2, 0.5 on Zarr v3: blosc, zstd, gzip, sharding; the finest level, spacing and
    /// origin from its transforms; stored levels of ⌈d/2⌉ voxels at twice the scale become
    /// the pyramid's levels, else it is built, stderr says which); a .tif/.tiff multi-page or BigTIFF file, or a folder of
    /// 2-D TIFF slices in natural name order (u8/u16/i16/f32, strips or tiles); a folder of
    /// one DICOM series (order by ImagePositionPatient, spacing from PixelSpacing and the
    /// positions, RescaleSlope/Intercept applied: CT gives HU; pass the folder, not one
    /// file); FreeSurfer .mgh/.mgz; NumPy .npy (3-D, C or Fortran order). MINC and other
    /// formats not read are named as such. See docs/input-formats.md.
    pub input: PathBuf,
    /// Output store.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Voxels along X Y Z (raw input; else from the name like name_256x256x128_uint8.raw).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"])]
    pub dims: Option<Vec<u64>>,
    /// Voxel type: u8, u16, i16, f32 (raw input; else from the name).
    #[arg(long, value_enum, ignore_case = true)]
    pub dtype: Option<DtypeArg>,
    /// World distance between voxels along X Y Z [default: 1 1 1, or the header's].
    #[arg(long, num_args = 3, value_names = ["SX", "SY", "SZ"], allow_negative_numbers = true)]
    pub spacing: Option<Vec<f64>>,
    /// Brick edge in voxels.
    #[arg(long, default_value_t = 16)]
    pub brick: u32,
    /// Apron voxels stored around each brick: 2 gives `--shade` its smooth central-difference
    /// gradients (docs/GUIDE.md), at ~1.4x the decoded size of 1. [pofvol]
    #[arg(long, default_value_t = ConvertOptions::default().apron)]
    pub apron: u32,
    /// zstd compression level (1–22).
    #[arg(long, default_value_t = 3)]
    pub level: i32,
    /// NaN/inf in float volumes: reject (default) or zero (NaN → 0, ±inf → ±max). [pofvol]
    #[arg(long, value_enum, default_value_t = NonFiniteArg::Reject)]
    pub non_finite: NonFiniteArg,
    /// Payload layout curve: hilbert or z. [pofvol]
    #[arg(long, value_enum, default_value_t = CurveArg::Hilbert)]
    pub curve: CurveArg,
    /// Resolution levels beside level 0: auto (halve until one brick holds a level) or N
    /// (0: none).
    #[arg(long, default_value = "auto")]
    pub levels: String,
    /// OME-Zarr, 4-D NIfTI or multi-frame MGH: the time point (frame) to convert
    /// [default: 0].
    #[arg(long, value_name = "N")]
    pub t: Option<u64>,
    /// OME-Zarr with a channel axis: the channel to convert [default: 0].
    #[arg(long, value_name = "N")]
    pub c: Option<u64>,
    /// DICOM folder holding several series: the SeriesInstanceUID to convert (the error
    /// without it lists them) [default: the only series].
    #[arg(long, value_name = "UID")]
    pub series: Option<String>,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

/// `pofvol convert`.
pub fn convert(a: ConvertArgs) -> Result<()> {
    Plan::new(a.force)
        .input("INPUT", &a.input)
        .output("-o", &a.output, Kind::Store)
        .check()?;
    if let Some(s) = &a.spacing {
        check_spacing(s)?;
    }
    let over = SourceOverrides {
        dims: a.dims.map(|d| [d[0], d[1], d[2]]),
        dtype: a.dtype.map(Into::into),
        spacing: a.spacing.map(|s| [s[0], s[1], s[2]]),
        t: a.t,
        c: a.c,
        series: a.series,
    };
    // Every field is set today; the update keeps this compiling when options are added.
    #[allow(clippy::needless_update)]
    let opts = ConvertOptions {
        brick: a.brick,
        apron: a.apron,
        level: a.level,
        curve: a.curve.into(),
        non_finite: a.non_finite.into(),
        levels: parse_levels(&a.levels)?,
        ..ConvertOptions::default()
    };
    let mut src = open_source(&a.input, &over)?;
    describe_source(&a.input, src.as_ref());
    let started = std::time::Instant::now();
    let bar = progress_bar(src.info().dims[2], "convert");
    let report = pofvol_bricks::convert(src.as_mut(), &a.input, &a.output, &opts, &|done, _| {
        bar.set_position(done)
    })?;
    bar.finish_and_clear();
    pofvol::orientation::remove_stale_sidecar(&a.output)?;
    if let Some(note) = &report.pyramid.note {
        eprintln!("pofvol: {}: {note}", a.input.display());
    }
    let secs = started.elapsed().as_secs_f64();
    say!(
        "{}: {} bricks, {:.1} MB in, {:.1} MB out ({:.2}x), {:.1} MB/s",
        a.output.display(),
        report.header.brick_count,
        report.bytes_in as f64 / 1e6,
        report.bytes_out as f64 / 1e6,
        report.bytes_in as f64 / report.bytes_out.max(1) as f64,
        report.bytes_in as f64 / 1e6 / secs.max(1e-9)
    )?;
    print_levels_and_times(&report)?;
    Ok(())
}

/// The second line of `convert` and `synth`: the levels' overhead and the phases' times.
pub fn print_levels_and_times(r: &pofvol_bricks::ConvertReport) -> Result<()> {
    let l0 = r.level_payload_bytes[0].max(1) as f64;
    let above: u64 = r.level_payload_bytes[1..].iter().sum();
    let t = r.timings;
    say!(
        "  {} levels (+{:.1}% of level 0); s: waiting for input {:.1}, bricking+compressing {:.1}, writing {:.1}, sync {:.1}",
        r.header.levels,
        100.0 * above as f64 / l0,
        t.wait_read,
        t.pack,
        t.write,
        t.finish
    )
}

/// `--levels auto|N`.
pub fn parse_levels(s: &str) -> Result<Levels> {
    s.parse().map_err(|e| Error::new("--levels", e))
}

/// Says which volume of a multi-axis or multiscale source (OME-Zarr) is converted, and
/// which of its stored levels halve every axis as pofvol's pyramid does (those become
/// pyramid levels).
fn describe_source(input: &std::path::Path, src: &dyn pofvol_bricks::VolumeSource) {
    let Some(axes) = src.axes() else { return };
    let levels: Vec<String> = src
        .levels()
        .iter()
        .map(|l| {
            let halves = if l.halves { "" } else { " (not a 2x level)" };
            let [x, y, z] = l.dims;
            format!("{} {x}x{y}x{z}{halves}", l.name)
        })
        .collect();
    let which = match src.levels().first() {
        Some(l) => format!("; converting level {} of: {}", l.name, levels.join(", ")),
        None => String::new(),
    };
    // A closed stdout is reported by the summary line that follows.
    let _ = say!(
        "{}: {}, axes {axes}{which}",
        input.display(),
        src.format().name(),
    );
}

/// The spacings `--spacing` accepts: each in [1e-6, 1e6] world units, and at most 1000
/// times its smallest along another axis (the sample step follows the smallest, so a larger
/// ratio puts millions of samples on a ray).
const SPACING_RANGE: (f64, f64) = (1e-6, 1e6);
const SPACING_MAX_RATIO: f64 = 1e3;

/// `--spacing SX SY SZ`, checked before anything is read or written.
fn check_spacing(s: &[f64]) -> Result<()> {
    let (lo, hi) = SPACING_RANGE;
    if let Some(bad) = s.iter().find(|v| !(**v >= lo && **v <= hi)) {
        return Err(Error::new(
            "--spacing",
            format!("{bad} is not a voxel spacing in [{lo:e}, {hi:e}] (world units)"),
        ));
    }
    let (min, max) = s
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    if max > SPACING_MAX_RATIO * min {
        return Err(Error::new(
            "--spacing",
            format!(
                "{max} is more than {SPACING_MAX_RATIO} times {min}: give the spacings in one unit"
            ),
        ));
    }
    Ok(())
}
