//! `convert`, `pyramid`, `info`, `export`, `verify`: the store's own commands.

use super::output_guard::{Kind, Plan};
use super::util::progress_bar;
use crate::out::say;
use crate::values::{CurveArg, DtypeArg, NonFiniteArg};
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::histogram::{Histogram, PERCENTILES};
use pofvol::tf::{BasisTables, TableAxis, TfFamily};
use pofvol_bricks::atomic::AtomicFile;
use pofvol_bricks::{open_source, ConvertOptions, Levels, SourceOverrides, SourceRecord, Store};
use rayon::prelude::*;
use serde_json::json;
use std::io::{BufWriter, Write};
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

/// `pofvol pyramid`.
#[derive(Args, Debug)]
pub struct PyramidArgs {
    /// The store (rewritten in place, atomically).
    pub store: PathBuf,
    /// Resolution levels beside level 0: auto (halve until one brick holds a level) or N.
    #[arg(long, default_value = "auto")]
    pub levels: String,
    /// zstd compression level (1–22) of the new levels.
    #[arg(long, default_value_t = 3)]
    pub level: i32,
}

/// `pofvol info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The store.
    pub store: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also count the bricks empty under this TF family (zero opacity for every basis over
    /// the brick's values): the non-empty ones are those `pofvol pof` computes POFs for. [pofvol]
    #[arg(long)]
    pub tf: Option<PathBuf>,
    /// Also read every voxel and print the value histogram and the data's exact
    /// 1/5/50/95/99th percentiles (numpy's linear rule; not the bins'), to place a TF's
    /// points. f32 stores take a second pass.
    #[arg(long)]
    pub histogram: bool,
    /// Histogram bins (with --histogram).
    #[arg(long, default_value_t = 32, requires = "histogram")]
    pub bins: usize,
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
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

/// `pofvol verify`.
#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// The store.
    pub store: PathBuf,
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

/// `pofvol pyramid`: the store rewritten with its levels, level 0's payloads kept.
pub fn pyramid(a: PyramidArgs) -> Result<()> {
    let levels = parse_levels(&a.levels)?;
    let dims = Store::open(&a.store)?.header().dims;
    let bar = progress_bar(dims[2], "pyramid");
    let report =
        pofvol_bricks::add_levels(&a.store, levels, a.level, &|done, _| bar.set_position(done))?;
    bar.finish_and_clear();
    let l0 = report.level_payload_bytes[0].max(1) as f64;
    let above: u64 = report.level_payload_bytes[1..].iter().sum();
    say!(
        "{}: {} levels, {:.1} MB of levels above 0 ({:.1}% of level 0)",
        a.store.display(),
        report.header.levels,
        above as f64 / 1e6,
        100.0 * above as f64 / l0
    )?;
    Ok(())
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

/// `pofvol info`.
pub fn info(a: InfoArgs) -> Result<()> {
    let store = Store::open(&a.store)?;
    warn_of_stale_temporaries(&a.store);
    let h = store.header();
    let g = store.grid();
    if !(1..=100_000).contains(&a.bins) {
        return Err(Error::new(
            "--bins",
            format!("{} is not in 1..=100000", a.bins),
        ));
    }
    // The brick vocabulary (docs/GUIDE.md): *constant* bricks hold one value (data only, no
    // TF); *empty* bricks have zero opacity under a TF over their values (needs --tf).
    let constant = store.entries()?.iter().filter(|e| e.min == e.max).count();
    let raw = h.dims.iter().product::<u64>() * h.dtype.size() as u64;
    let level_bytes = (0..store.levels())
        .map(|l| Ok(store.level(l)?.payload_bytes()))
        .collect::<pofvol_bricks::Result<Vec<u64>>>()?;
    let record = SourceRecord::read(&a.store, h)?.unwrap_or_default();
    let tf_family = a.tf.as_ref().map(|p| TfFamily::load(p)).transpose()?;
    let mut v = json!({
        "dims": h.dims, "dtype": h.dtype.name(), "spacing": h.spacing,
        "brick": h.brick, "apron": h.apron, "bricks_per_axis": g.counts,
        "bricks_total": g.len(), "bricks_constant": constant,
        // The contract's fields, kept as they always were: constant bricks.
        "bricks_empty": constant, "bricks_nonempty": g.len() - constant,
        "value_min": h.value_min, "value_max": h.value_max,
        "bytes_on_disk": h.file_len, "bytes_raw": raw,
        "compression_ratio": raw as f64 / h.file_len as f64,
        "curve": format!("{:?}", h.curve).to_lowercase(), "version": pofvol_bricks::format::VERSION,
        "levels": store.levels(),
        "level_dims": (0..store.levels()).map(|l| store.level_grid(l).dims).collect::<Vec<_>>(),
        "level_payload_bytes": level_bytes,
        "source_format": h.source_format.name(),
    });
    let orientation = pofvol::orientation::recorded(&a.store)?;
    v["orientation"] = orientation
        .map(|o| json!({"right": o.right.to_array(), "anterior": o.anterior.to_array(), "superior": o.superior.to_array()}))
        .into();
    if let (Some(tf_path), Some(tf)) = (&a.tf, &tf_family) {
        let tables = BasisTables::new(tf, TableAxis::for_store(h));
        let nonempty = pofvol::pof::nonempty_bricks(store.level(0)?, &tables).len();
        v["tf"] = tf_path.display().to_string().into();
        v["bricks_empty_under_tf"] = (g.len() - nonempty).into();
        v["bricks_nonempty_under_tf"] = nonempty.into();
    }
    // The POF files beside the store, each with the TF family it was computed for.
    let pof_files: Vec<serde_json::Value> = pofvol::pof::beside(&a.store)
        .into_iter()
        .map(
            |(path, level)| match pofvol::pof::PofFileInfo::read(&path) {
                Ok(f) => json!({
                    "path": path.display().to_string(), "level": level,
                    "tf_family": format!("{:016x}", f.family), "tf_bases": f.names,
                    "bases": f.bases, "views": format!("{}x{}", f.views.n_theta, f.views.n_phi),
                    "bricks": f.records, "fits_store": f.fits_store(&store),
                    "fits_tf": tf_family.as_ref().map(|t| f.fits_tf(t)),
                }),
                Err(e) => json!({
                    "path": path.display().to_string(), "level": level, "error": e.to_string(),
                }),
            },
        )
        .collect();
    v["pof_files"] = pof_files.clone().into();
    let hist = if a.histogram {
        let hist = Histogram::of_store(&store, a.bins)?;
        let pct: serde_json::Map<String, serde_json::Value> = PERCENTILES
            .iter()
            .zip(&hist.percentiles)
            .map(|(p, &v)| (format!("p{p}"), v.into()))
            .collect();
        v["percentiles"] = pct.into();
        v["histogram"] = json!({
            "bins": a.bins,
            "edges": (0..=a.bins).map(|b| hist.edge(b)).collect::<Vec<_>>(),
            "counts": hist.counts,
        });
        Some(hist)
    } else {
        None
    };
    let r = record.to_json();
    for (key, field) in [
        ("source_axes", "axes"),
        ("source_picked", "picked"),
        ("source_origin", "origin"),
        ("source_levels", "levels"),
    ] {
        v[key] = r[field].clone();
    }
    if a.json {
        return say!("{}", serde_json::to_string_pretty(&v).expect("JSON"));
    }
    say!("store       {}", a.store.display())?;
    say!(
        "dims        {} x {} x {} {}",
        h.dims[0],
        h.dims[1],
        h.dims[2],
        h.dtype
    )?;
    say!(
        "spacing     {} {} {}",
        h.spacing[0],
        h.spacing[1],
        h.spacing[2]
    )?;
    say!(
        "bricks      {} ({} x {} x {} of {}³, apron {}), {constant} constant (one value)",
        g.len(),
        g.counts[0],
        g.counts[1],
        g.counts[2],
        h.brick,
        h.apron
    )?;
    if let Some(tf) = &a.tf {
        say!(
            "under TF    {} empty, {} non-empty ({})",
            v["bricks_empty_under_tf"],
            v["bricks_nonempty_under_tf"],
            tf.display()
        )?;
    }
    say!("values      {} .. {}", h.value_min, h.value_max)?;
    say!(
        "levels      {} (source {})",
        store.levels(),
        h.source_format.name()
    )?;
    say!("source      {}", describe_record(&record))?;
    match orientation {
        Some(o) => say!(
            "orientation patient anterior along world {:.2?}, superior along {:.2?} (--view works)",
            o.anterior.to_array(),
            o.superior.to_array()
        )?,
        None => say!("orientation unknown (--view needs NIfTI or DICOM input)")?,
    }
    if pof_files.is_empty() {
        say!("pof files   none (`pofvol pof STORE --tf TF` computes them, one set per TF)")?;
    }
    for (i, f) in pof_files.iter().enumerate() {
        let head = if i == 0 { "pof files  " } else { "           " };
        let Some(family) = f["tf_family"].as_str() else {
            say!(
                "{head} {}: {}",
                f["path"].as_str().unwrap_or(""),
                f["error"].as_str().unwrap_or("")
            )?;
            continue;
        };
        let fits = match f["fits_tf"].as_bool() {
            Some(true) => ", fits --tf",
            Some(false) => ", another TF than --tf",
            None => "",
        };
        let state = if f["fits_store"] == true {
            "current"
        } else {
            "stale: computed for other data"
        };
        say!(
            "{head} {}: level {}, TF bases {} (family {family}), {} bricks, {state}{fits}",
            f["path"].as_str().unwrap_or(""),
            f["level"],
            f["tf_bases"]
                .as_str()
                .filter(|n| !n.is_empty())
                .unwrap_or("(unnamed)"),
            f["bricks"]
        )?;
    }
    say!(
        "on disk     {} bytes ({:.2}x compression of {} raw bytes)",
        h.file_len,
        raw as f64 / h.file_len as f64,
        raw
    )?;
    if let Some(hist) = hist {
        let pct: Vec<String> = PERCENTILES
            .iter()
            .zip(&hist.percentiles)
            .map(|(p, v)| format!("{p}%: {v}"))
            .collect();
        say!("percentiles {} (of the voxels, exact)", pct.join(", "))?;
        let most = hist.counts.iter().copied().max().unwrap_or(1).max(1);
        for (b, &c) in hist.counts.iter().enumerate() {
            // A log scale: air and background would flatten every other bar.
            let bar = ((c as f64).ln_1p() / (most as f64).ln_1p() * 40.0).round() as usize;
            say!(
                "  {:>12.1} .. {:<12.1} {:>12} {}",
                hist.edge(b),
                hist.edge(b + 1),
                c,
                "#".repeat(bar)
            )?;
        }
    }
    Ok(())
}

/// `info`'s source line: the source's axes and picks, origin, and the stored levels taken.
fn describe_record(r: &SourceRecord) -> String {
    let axes = r
        .axes
        .as_ref()
        .map_or("z,y,x".to_string(), |a| a.to_string());
    let [x, y, z] = r.origin;
    let levels = match r.levels.len() {
        0 => String::new(),
        1 => format!("; level {} read, pyramid built by halving", r.levels[0]),
        n => format!(
            "; levels {} are store levels 0..{}",
            r.levels.join(", "),
            n - 1
        ),
    };
    format!("axes {axes}, origin {x} {y} {z}{levels}")
}

/// `pofvol export`: one brick layer at a time, so memory stays bounded.
pub fn export(a: ExportArgs) -> Result<()> {
    Plan::new(a.force)
        .input("STORE", &a.store)
        .output("-o", &a.output, Kind::Raw)
        .check()?;
    let store = Store::open(&a.store)?;
    let h = store.header().clone();
    let g = *store.grid();
    let (lo, hi) = match &a.region {
        None => ([0; 3], h.dims),
        Some(r) => parse_region(r, h.dims)?,
    };
    let s = h.dtype.size();
    let p = g.padded();
    let ap = g.apron as u64;
    let b = g.brick as u64;
    let (rx, ry) = ((hi[0] - lo[0]) as usize, (hi[1] - lo[1]) as usize);
    let mut out = AtomicFile::create(&a.output)?;
    {
        let mut w = BufWriter::with_capacity(1 << 20, out.file());
        let bz0 = (lo[2] / b) as u32;
        let bz1 = hi[2].div_ceil(b) as u32;
        for bz in bz0..bz1 {
            let z0 = (bz as u64 * b).max(lo[2]);
            let z1 = ((bz as u64 + 1) * b).min(hi[2]);
            let len = rx
                .checked_mul(ry)
                .and_then(|v| v.checked_mul((z1 - z0) as usize * s))
                .ok_or_else(|| Error::new(a.store.display(), "the region is too large"))?;
            let mut slab = Vec::new();
            slab.try_reserve_exact(len).map_err(|_| {
                Error::new(
                    a.store.display(),
                    format!("one brick layer of the region ({len} bytes) does not fit in memory"),
                )
            })?;
            slab.resize(len, 0u8);
            let bricks: Vec<[u32; 3]> = ((lo[1] / b) as u32..hi[1].div_ceil(b) as u32)
                .flat_map(|by| {
                    ((lo[0] / b) as u32..hi[0].div_ceil(b) as u32).map(move |bx| [bx, by, bz])
                })
                .collect();
            let decoded: Vec<Result<([u32; 3], Vec<u8>)>> = bricks
                .par_iter()
                .map(|&c| {
                    let mut buf = Vec::new();
                    store.read_brick_bytes(0, g.id(c), &mut buf)?;
                    Ok((c, buf))
                })
                .collect();
            for d in decoded {
                let (c, buf) = d?;
                let o = g.origin(c);
                let xr = (o[0].max(lo[0]), (o[0] + b).min(hi[0]));
                let yr = (o[1].max(lo[1]), (o[1] + b).min(hi[1]));
                for z in z0..z1 {
                    for y in yr.0..yr.1 {
                        let lz = (z - o[2] + ap) as usize;
                        let ly = (y - o[1] + ap) as usize;
                        let lx = (xr.0 - o[0] + ap) as usize;
                        let src = ((lz * p + ly) * p + lx) * s;
                        let n = (xr.1 - xr.0) as usize * s;
                        let dst = (((z - z0) as usize * ry + (y - lo[1]) as usize) * rx
                            + (xr.0 - lo[0]) as usize)
                            * s;
                        slab[dst..dst + n].copy_from_slice(&buf[src..src + n]);
                    }
                }
            }
            w.write_all(&slab)
                .map_err(|e| Error::new(a.output.display(), format!("cannot write: {e}")))?;
        }
        w.flush()
            .map_err(|e| Error::new(a.output.display(), format!("cannot write: {e}")))?;
    }
    out.commit()?;
    Ok(())
}

fn parse_region(r: &str, dims: [u64; 3]) -> Result<([u64; 3], [u64; 3])> {
    let v: Vec<u64> = r
        .split(',')
        .map(|x| x.trim().parse::<u64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| Error::new("--region", format!("'{r}' is not X0,Y0,Z0,X1,Y1,Z1")))?;
    if v.len() != 6 {
        return Err(Error::new("--region", format!("'{r}' needs 6 numbers")));
    }
    let (lo, hi) = ([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
    for a in 0..3 {
        if lo[a] >= hi[a] || hi[a] > dims[a] {
            return Err(Error::new(
                "--region",
                format!(
                    "'{r}' is empty or outside the volume {}x{}x{}",
                    dims[0], dims[1], dims[2]
                ),
            ));
        }
    }
    Ok((lo, hi))
}

/// `pofvol verify`.
pub fn verify(a: VerifyArgs) -> Result<()> {
    let store = Store::open(&a.store)?;
    warn_of_stale_temporaries(&a.store);
    let bad = store.verify();
    // The source record and the orientation: read as `info` and `--view` read them.
    SourceRecord::read(&a.store, store.header())?;
    pofvol::orientation::recorded(&a.store)?;
    if bad.is_empty() {
        say!(
            "{}: all {} bricks verified",
            a.store.display(),
            store.grid().len()
        )?;
        return Ok(());
    }
    eprintln!("pofvol: {}", bad[0]);
    Err(Error::new(
        a.store.display(),
        format!(
            "{} of {} bricks are corrupt (the first is shown above)",
            bad.len(),
            store.grid().len()
        ),
    ))
}

/// Warns of temporaries beside `store` (of it, its POF files, its side files) that a writer
/// killed outright left: hidden, and as large as what was being written. The next write of
/// the same file removes them; the warning says so, and how much space they hold.
fn warn_of_stale_temporaries(store: &std::path::Path) {
    let Some(name) = store.file_name().and_then(|n| n.to_str()) else {
        return;
    };
    let dir = store.parent().unwrap_or(std::path::Path::new(""));
    let stale = pofvol_bricks::atomic::stale_temporaries(dir, name);
    if stale.is_empty() {
        return;
    }
    let bytes: u64 = stale
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    let names: Vec<String> = stale.iter().map(|p| p.display().to_string()).collect();
    eprintln!(
        "pofvol: warning: {} temporary file(s) of {bytes} bytes left by interrupted runs \
         (safe to delete; the next write of the same file removes them): {}",
        stale.len(),
        names.join(", ")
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
