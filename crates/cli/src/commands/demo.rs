//! `pofvol demo`: the README's first command. Everything it needs it makes itself.

use super::output_guard::{Kind, Plan};
use super::render::{render_to, Outputs};
use crate::out::say;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::frame::CullMode;
use pofvol::lod::Lod;
use pofvol::pof::{self, Encoding, PofOptions, ViewGrid};
use pofvol::scene::RenderSettings;
use pofvol::synth::{PhantomSource, PHANTOM_TF};
use pofvol::tf::TfFamily;
use pofvol_bricks::{ConvertOptions, Dtype, Store};
use std::path::Path;
use std::path::PathBuf;

/// `pofvol demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output image.
    #[arg(short, long, default_value = "demo.png")]
    pub output: PathBuf,
    /// Phantom edge in voxels. [pofvol]
    #[arg(long, default_value_t = 128)]
    pub size: u64,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

/// `pofvol demo`.
pub fn demo(a: DemoArgs) -> Result<()> {
    if !(16..=512).contains(&a.size) {
        return Err(Error::new(
            "--size",
            "the demo phantom edge must be in 16..=512",
        ));
    }
    let stem = a.output.with_extension("");
    let store_path = stem.with_extension("store");
    let tf_path = stem.with_file_name(format!(
        "{}-tf.json",
        stem.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    ));
    let stats_path = stem.with_extension("stats.json");
    // The POF file is keyed by the TF family, which the demo knows before writing it.
    let family = TfFamily::parse(PHANTOM_TF).map_err(|e| Error::new("the demo's TF", e))?;
    let pof_path = pof::family_path(&store_path, &family);
    Plan::new(a.force)
        .output("-o", &a.output, Kind::Png)
        .output("the demo's store", &store_path, Kind::Store)
        .output("the demo's TF", &tf_path, Kind::Tf)
        .output("the demo's stats", &stats_path, Kind::Json)
        .output("the demo's POF file", &pof_path, Kind::Pof)
        .check()?;
    let n = a.size;
    say!(
        "1/4 synthesising a {n}³ u16 head phantom into {}",
        store_path.display()
    )?;
    let mut src = PhantomSource::new([n, n, n], Dtype::U16, 1)?;
    // Bricks of 8: a phantom this small has few bricks of 16 wholly behind its skull, and
    // culling is what the demo shows.
    pofvol_bricks::convert(
        &mut src,
        Path::new("synth"),
        &store_path,
        &ConvertOptions {
            brick: 8,
            // Two voxels of apron: smooth central-difference gradients for the shading.
            apron: 2,
            ..ConvertOptions::default()
        },
        &|_, _| {},
    )?;
    pofvol_bricks::atomic::write_atomic(&tf_path, |w| w.write_all(PHANTOM_TF.as_bytes()))?;
    let tf = TfFamily::load(&tf_path)?;
    let store = Store::open(&store_path)?;
    say!("2/4 precomputing POFs (36x36 views, 2 bases)")?;
    let views = ViewGrid {
        n_theta: 36,
        n_phi: 36,
    };
    let s = pof::precompute(
        &store,
        &tf,
        PofOptions {
            views,
            encoding: Encoding::Table,
            sets: false,
            subdiv: 2,
        },
        &pof_path,
        &|_, _| {},
    )?;
    say!("    {} bricks in {:.1} s", s.bricks, s.seconds)?;
    say!("3/4 rendering with POF culling")?;
    let settings = RenderSettings {
        // Weights that make skin and skull opaque enough to hide what lies behind them,
        // seen from the front, head up (the phantom's head points along +z).
        k: Some("4,4".into()),
        theta: 90.0,
        phi: -90.0,
        step: Some(0.25),
        cull: Some(CullMode::Pof),
        // Full resolution, which auto picks anyway for this size: the POFs are level 0's
        // (and `--cull pof` would warn about the levels it has none for).
        lod: Lod::Level(0),
        cache_mb: 256,
        shade: true,
        ..RenderSettings::new(&store_path, &tf_path)
    };
    let out = Outputs {
        image: &a.output,
        float: None,
        stats: Some(&stats_path),
        background: pofvol::image::OPAQUE_BLACK,
        summary: false,
    };
    render_to(&settings, 0, &out)?;
    let stats = std::fs::read_to_string(&stats_path).unwrap_or_default();
    say!("4/4 done: image {}", a.output.display())?;
    say!(
        "    store {}, TF {}, stats {}",
        store_path.display(),
        tf_path.display(),
        stats_path.display()
    )?;
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(&stats) {
        let u = |k: &str| v[k].as_u64().unwrap_or(0);
        let nonempty = u("bricks_total") - u("bricks_empty");
        say!(
            "    view theta 90 phi -90: POFs culled {} of {nonempty} non-empty bricks ({:.0}%) \
             before reading them; {} cast, {} skipped by early termination; {:.1} ms",
            u("bricks_culled_pof"),
            100.0 * u("bricks_culled_pof") as f64 / nonempty.max(1) as f64,
            u("bricks_cast"),
            u("bricks_terminated"),
            v["ms_total"].as_f64().unwrap_or(0.0)
        )?;
    }
    Ok(())
}
