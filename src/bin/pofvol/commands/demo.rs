//! `pofvol demo`: the README's first command. Everything it needs it makes itself.

use super::render::{render_to, Outputs};
use super::util::check_output;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::frame::CullMode;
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
}

/// `pofvol demo`.
pub fn demo(a: DemoArgs) -> Result<()> {
    check_output("-o", &a.output)?;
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
    let n = a.size;
    println!(
        "1/4 synthesising a {n}³ u16 head phantom into {}",
        store_path.display()
    );
    let mut src = PhantomSource::new([n, n, n], Dtype::U16, 1)?;
    pofvol_bricks::convert(
        &mut src,
        Path::new("synth"),
        &store_path,
        &ConvertOptions::default(),
        &|_, _| {},
    )?;
    pofvol_bricks::atomic::write_atomic(&tf_path, |w| w.write_all(PHANTOM_TF.as_bytes()))?;
    let tf = TfFamily::load(&tf_path)?;
    let store = Store::open(&store_path)?;
    println!("2/4 precomputing POFs (36x36 views, 2 bases)");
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
        &pof::default_path(&store_path),
        &|_, _| {},
    )?;
    println!("    {} bricks in {:.1} s", s.bricks, s.seconds);
    println!("3/4 rendering with POF culling");
    let settings = RenderSettings {
        k: Some("1.5,0.5".into()),
        theta: 80.0,
        phi: -70.0,
        step: Some(0.25),
        cull: Some(CullMode::Pof),
        cache_mb: 256,
        shade: true,
        ..RenderSettings::new(&store_path, &tf_path)
    };
    let out = Outputs {
        png: &a.output,
        float: None,
        stats: Some(&stats_path),
    };
    render_to(&settings, 0, &out)?;
    let stats = std::fs::read_to_string(&stats_path).unwrap_or_default();
    println!("4/4 done: image {}", a.output.display());
    println!(
        "    store {}, TF {}, stats {}",
        store_path.display(),
        tf_path.display(),
        stats_path.display()
    );
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(&stats) {
        println!(
            "    bricks: {} total, {} empty, {} visible, {} culled by POFs; {:.1} ms",
            v["bricks_total"],
            v["bricks_empty"],
            v["bricks_visible"],
            v["bricks_culled"],
            v["ms_total"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(())
}
