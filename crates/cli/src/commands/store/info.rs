//! `pofvol info`: a store's header, levels, source, and (asked for) the bricks a TF
//! family empties and the value histogram.

use super::stale_temporaries::warn_of_stale_temporaries;
use crate::out::say;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::histogram::{Histogram, PERCENTILES};
use pofvol::tf::{BasisTables, TableAxis, TfFamily};
use pofvol_bricks::{SourceRecord, Store};
use serde_json::json;
use std::path::PathBuf;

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
