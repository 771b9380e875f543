//! ParaView colour-map presets as `--tf`: JSON and XML read as a family of one basis (so
//! POFs are computed for them and cull), `tf convert` writes the project's format, `--range`
//! maps the positions, and broken presets exit 2 naming the file and the fault.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn pofvol(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pofvol"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn preset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/presets")
        .join(name)
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "pofvol failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn tf_convert_writes_a_family_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cw.json");
    let p = preset("cool_warm.json");
    ok(&pofvol(&[
        "tf",
        "convert",
        p.to_str().unwrap(),
        out.to_str().unwrap(),
        "--range",
        "20",
        "220",
    ]));
    let tf = pofvol::tf::TfFamily::load(&out).unwrap();
    assert_eq!(tf.bases.len(), 1, "a preset is a family of one basis");
    let b = &tf.bases[0];
    assert_eq!(b.name, "Cool to Warm");
    // Positions 0..1 mapped onto 20..220: opacity 0.05 at the middle, 0.6 at the top.
    assert!((b.opacity_at(120.0) - 0.05).abs() < 1e-12);
    assert!((b.opacity_at(220.0) - 0.6).abs() < 1e-12);
    assert_eq!(b.opacity_at(19.0), 0.0);
    // Diverging: the ends are the preset's colours, the middle near white.
    let c0 = b.color_at(20.0);
    assert!((c0[2] - 0.754).abs() < 2e-3, "{c0:?}");
    assert!(
        b.color_at(120.0).iter().all(|&v| v > 0.8),
        "{:?}",
        b.color_at(120.0)
    );
    // Without a range the positions are the preset's own.
    let own = pofvol::tf::TfFamily::load(&p).unwrap();
    assert!((own.bases[0].opacity_at(0.5) - 0.05).abs() < 1e-12);

    let xml = pofvol::tf::TfFamily::load(&preset("bone.xml")).unwrap();
    assert_eq!(xml.bases[0].name, "bone ramp");
    assert!((xml.bases[0].opacity_at(160.0) - 0.1).abs() < 1e-12);
    assert_eq!(xml.bases[0].color_at(255.0), [1.0, 1.0, 0.95]);
    // No opacity points: a ramp from 0 to the default over the colour positions.
    let ramp = pofvol::tf::TfFamily::load(&preset("no_opacity_hsv.json")).unwrap();
    assert_eq!(ramp.bases[0].opacity_at(-1.0), 0.0);
    assert!(
        (ramp.bases[0].opacity_at(1.0) - pofvol::tf::paraview::DEFAULT_RAMP_OPACITY).abs() < 1e-12
    );
}

#[test]
fn a_preset_renders_and_its_pofs_cull() {
    let dir = tempfile::tempdir().unwrap();
    // An opaque wall (8 ≤ y < 16) in front of the blobs, seen from −y: POFs cull behind it.
    let wall = |x: f64, y: f64, z: f64| {
        if (8.0..16.0).contains(&y) {
            200.0
        } else {
            blobs(x, y, z)
        }
    };
    let store = analytic_store(dir.path(), [40, 36, 44], 8, wall);
    let store = store.to_str().unwrap();
    let tf = preset("bone.xml");
    let tf = tf.to_str().unwrap();
    ok(&pofvol(&["pof", store, "--tf", tf, "--views", "12x12"]));
    let stats = dir.path().join("s.json");
    let img = dir.path().join("a.png");
    ok(&pofvol(&[
        "render",
        store,
        "--tf",
        tf,
        "--k",
        "8",
        "--cull",
        "pof",
        "--size",
        "48x48",
        "-o",
        img.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
    ]));
    let st: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(st["bricks_visible"].as_u64().unwrap() > 0, "{st}");
    assert!(
        st["bricks_culled_pof"].as_u64().unwrap() > 0,
        "the preset's POFs cull: {st}"
    );
    // The same family written by `tf convert` renders the same image.
    let conv = dir.path().join("bone.json");
    ok(&pofvol(&["tf", "convert", tf, conv.to_str().unwrap()]));
    let img2 = dir.path().join("b.png");
    ok(&pofvol(&[
        "render",
        store,
        "--tf",
        conv.to_str().unwrap(),
        "--k",
        "8",
        "--cull",
        "none",
        "--size",
        "48x48",
        "-o",
        img2.to_str().unwrap(),
    ]));
    let cmp = ok(&pofvol(&[
        "compare",
        img.to_str().unwrap(),
        img2.to_str().unwrap(),
        "--json",
    ]));
    let cmp: serde_json::Value = serde_json::from_str(&cmp).unwrap();
    // Identical images have no finite PSNR: `compare --json` says "inf".
    let psnr = cmp["psnr"].as_f64().unwrap_or_else(|| {
        assert_eq!(cmp["psnr"], "inf", "{cmp}");
        f64::INFINITY
    });
    assert!(psnr > 35.0, "{cmp}");
}

#[test]
fn broken_presets_exit_2_naming_the_file_and_fault() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.json");
    for (file, why) in [
        ("bad_space.json", "unknown colour space"),
        ("empty_points.json", "RGBPoints is empty"),
        ("unsorted.xml", "not monotonic"),
    ] {
        let p = preset(file);
        let o = pofvol(&["tf", "convert", p.to_str().unwrap(), out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(file) && err.contains(why), "{file}: {err}");
        assert_eq!(err.trim().lines().count(), 1);
        assert!(!out.exists());
    }
    // --range on a pofvol TF is refused, as is an empty range.
    let tf = dir.path().join("tf.json");
    std::fs::write(&tf, BLOB_TF).unwrap();
    let o = pofvol(&[
        "tf",
        "convert",
        tf.to_str().unwrap(),
        out.to_str().unwrap(),
        "--range",
        "0",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let p = preset("cool_warm.json");
    let o = pofvol(&[
        "tf",
        "convert",
        p.to_str().unwrap(),
        out.to_str().unwrap(),
        "--range",
        "5",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("LO < HI"));
}
