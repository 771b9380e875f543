//! `pofvol demo`: the README's first command. Everything it needs it makes itself.

use super::synth::PhantomSource;
use super::util::check_output;
use crate::cli::{DemoArgs, RenderArgs};
use crate::error::{Error, Result};
use crate::pof::{self, Encoding, PofOptions, ViewGrid};
use crate::tf::TfFamily;
use pofvol_bricks::{ConvertOptions, Dtype, Store};
use std::path::Path;

/// A TF family for the phantom (CThead's u16 scale): faint skin, a solid skull.
pub const PHANTOM_TF: &str = r#"{ "bases": [
    { "name": "skin", "opacity": [[900, 0.0], [1000, 0.03], [1150, 0.03], [1250, 0.0]],
      "color": [[900, 0.95, 0.65, 0.55], [1250, 0.95, 0.7, 0.6]] },
    { "name": "bone", "opacity": [[1450, 0.0], [1900, 0.25], [2600, 0.6]],
      "color": [[1450, 0.9, 0.85, 0.7], [2600, 1.0, 1.0, 0.95]] } ],
  "weights": [0.6, 1.0] }
"#;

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
    let args = RenderArgs {
        store: store_path.clone(),
        tf: tf_path.clone(),
        k: Some("1.5,0.5".into()),
        theta: 80.0,
        phi: -70.0,
        ortho: false,
        fov: None,
        size: "512x512".into(),
        step: Some(0.25),
        cull: Some("pof".into()),
        threshold: 0.95,
        pof_combine: "bound".into(),
        pof: None,
        cache_mb: 256,
        prefetch: crate::render::DEFAULT_PREFETCH,
        threads: None,
        reference: false,
        shade: true,
        caster: "simd".into(),
        curve: "hilbert".into(),
        frames: 0,
        output: a.output.clone(),
        float: None,
        stats: Some(stats_path.clone()),
    };
    super::render::render(args)?;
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
