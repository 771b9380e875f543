//! `pofvol sweep` end to end on a small phantom: the CSV has the contract's columns and one
//! row per run, the error falls as the step shrinks, the plot and the files a peer tool
//! needs are written, and bad output folders fail cleanly.

use std::path::Path;
use std::process::{Command, Output};

/// The contract's columns, in order.
const HEADER: &str =
    "view,step,cull,threshold,caster,ms,psnr,max_abs,bricks_visible,bytes_read,lod";

/// A two-basis family scaled for the phantom's u16 values (skin 1000–1150, bone 1600–2600),
/// semi-transparent so that every step has something to get wrong.
const TF: &str = r#"{ "bases": [
    { "name": "skin", "opacity": [[950, 0.0], [1050, 0.08], [1150, 0.08], [1250, 0.0]],
      "color": [[950, 0.9, 0.6, 0.5], [1250, 0.9, 0.6, 0.5]] },
    { "name": "bone", "opacity": [[1500, 0.0], [1800, 0.8], [2600, 0.8]],
      "color": [[1500, 1.0, 1.0, 0.95], [2600, 1.0, 1.0, 0.95]] } ],
  "weights": [1.0, 1.0] }"#;

fn pofvol(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pofvol"))
        .args(args)
        .output()
        .expect("run pofvol")
}

fn ok(args: &[&str]) {
    let out = pofvol(args);
    assert!(
        out.status.success(),
        "pofvol {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

/// One parsed CSV row: the fields the checks look at.
struct Row {
    step: f64,
    cull: String,
    threshold: String,
    caster: String,
    ms: f64,
    psnr: f64,
}

/// Reads sweep.csv, checking the header and the shape of every row.
fn read_csv(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).expect("sweep.csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER), "header must be the contract's");
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 11, "row '{l}' has {} fields", f.len());
            let num = |i: usize| -> f64 {
                f[i].parse()
                    .unwrap_or_else(|_| panic!("field {i} of '{l}' is not a number"))
            };
            f[0].parse::<usize>().expect("view is an index");
            f[8].parse::<u64>().expect("bricks_visible is a count");
            f[9].parse::<u64>().expect("bytes_read is a count");
            Row {
                step: num(1),
                cull: f[2].into(),
                threshold: f[3].into(),
                caster: f[4].into(),
                ms: num(5),
                psnr: num(6),
            }
        })
        .collect()
}

#[test]
fn sweep_writes_the_contract_csv_and_a_plot() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("phantom.store");
    let tf = d.join("tf.json");
    std::fs::write(&tf, TF).unwrap();
    ok(&["synth", "-o", s(&store), "--dims", "48", "48", "40"]);
    ok(&["pof", s(&store), "--tf", s(&tf), "--views", "8x8"]);
    let out = d.join("out");
    ok(&[
        "sweep",
        s(&store),
        "--tf",
        s(&tf),
        "--views",
        "1",
        "--size",
        "48x48",
        "-o",
        s(&out),
    ]);

    let rows = read_csv(&out.join("sweep.csv"));
    // With POFs: none × {simd, scalar} + {pof, feedback, exact} × 3 thresholds = 11
    // settings, and the level axis (lod 1, 2, auto: the store has levels 0..2) × {none,
    // pof T=0.95} = 6 more; 4 steps.
    assert_eq!(rows.len(), 17 * 4, "one row per run");
    assert_eq!(rows.iter().filter(|r| r.cull == "feedback").count(), 3 * 4);
    for r in &rows {
        assert!(
            ["none", "pof", "feedback", "exact"].contains(&r.cull.as_str()),
            "cull {}",
            r.cull
        );
        assert!(["simd", "scalar"].contains(&r.caster.as_str()));
        assert_eq!(
            r.cull == "none",
            r.threshold.is_empty() || r.threshold == "0"
        );
        if r.caster == "scalar" {
            assert_eq!(
                r.cull, "none",
                "the scalar caster runs without culling only"
            );
        }
        assert!(r.ms > 0.0 && r.ms.is_finite(), "ms {}", r.ms);
        // Finite, or at most the cap identical images get.
        assert!(r.psnr.is_finite() && r.psnr <= 999.0, "psnr {}", r.psnr);
    }
    let psnr_at = |step: f64| {
        rows.iter()
            .find(|r| r.cull == "none" && r.caster == "simd" && r.step == step)
            .map(|r| r.psnr)
            .expect("none simd at every step")
    };
    assert!(
        psnr_at(0.25) >= psnr_at(2.0),
        "error must fall as the step shrinks: {} dB at 0.25 vs {} dB at 2",
        psnr_at(0.25),
        psnr_at(2.0)
    );

    let svg = std::fs::read_to_string(out.join("sweep.svg")).expect("sweep.svg");
    assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"));
    let views = std::fs::read_to_string(out.join("views.csv")).expect("views.csv");
    assert_eq!(views.lines().next(), Some("view,theta,phi"));
    assert_eq!(views.lines().count(), 2);
    let pfm = std::fs::read(out.join("ref_view0.pfm")).expect("reference PFM");
    assert!(pfm.starts_with(b"PF\n48 48\n"));
}

#[test]
fn sweep_without_pofs_skips_pof_culling() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("bare.store");
    let tf = d.join("tf.json");
    std::fs::write(&tf, TF).unwrap();
    ok(&["synth", "-o", s(&store), "--dims", "32", "32", "32"]);
    let out = d.join("out");
    ok(&[
        "sweep",
        s(&store),
        "--tf",
        s(&tf),
        "--views",
        "1",
        "--size",
        "16x16",
        "-o",
        s(&out),
    ]);
    let rows = read_csv(&out.join("sweep.csv"));
    assert_eq!(
        rows.len(),
        10 * 4,
        "none × 2 casters + (feedback, exact) × 3 thresholds + none at lod 1 and auto (no level 2), 4 steps"
    );
    assert!(rows.iter().all(|r| r.cull != "pof"));
    assert_eq!(rows.iter().filter(|r| r.cull == "feedback").count(), 3 * 4);
}

#[test]
fn sweep_refuses_an_output_whose_parent_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("s.store");
    let tf = d.join("tf.json");
    std::fs::write(&tf, TF).unwrap();
    ok(&["synth", "-o", s(&store), "--dims", "16", "16", "16"]);
    let out = d.join("no").join("such").join("dir");
    let r = pofvol(&["sweep", s(&store), "--tf", s(&tf), "-o", s(&out)]);
    assert_eq!(r.status.code(), Some(2), "bad input exits 2");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains("does not exist"), "{err}");
    assert!(!d.join("no").exists(), "nothing is created");

    // A missing TF is caught before the output folder is made.
    let out = d.join("out");
    let r = pofvol(&[
        "sweep",
        s(&store),
        "--tf",
        s(&d.join("none.json")),
        "-o",
        s(&out),
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(!out.exists(), "no folder left behind for bad input");
}

#[test]
fn sweep_measures_against_the_supersampled_reference_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("p.store");
    let tf = d.join("tf.json");
    std::fs::write(&tf, TF).unwrap();
    ok(&["synth", "-o", s(&store), "--dims", "32", "32", "32"]);
    let out = d.join("out");
    let sweep = |out: &Path, n: &str| {
        pofvol(&[
            "sweep",
            s(&store),
            "--tf",
            s(&tf),
            "--views",
            "1",
            "--size",
            "12x10",
            "--reference-supersample",
            n,
            "-o",
            s(out),
        ])
    };
    assert!(sweep(&out, "2").status.success());
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(meta["reference_supersample"], 2);
    // The reference is `render --reference --supersample 2` of the same view.
    let views = std::fs::read_to_string(out.join("views.csv")).unwrap();
    let v: Vec<&str> = views.lines().nth(1).unwrap().split(',').collect();
    let want = d.join("want.pfm");
    ok(&[
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--theta",
        v[1],
        "--phi",
        v[2],
        "--size",
        "12x10",
        "--reference",
        "--supersample",
        "2",
        "-q",
        "-o",
        s(&want),
    ]);
    let got = pofvol::image::Image::read(&out.join("ref_view0.pfm")).unwrap();
    let want = pofvol::image::Image::read(&want).unwrap();
    assert_eq!((got.width, got.height), (12, 10));
    assert_eq!(got, want);

    let r = sweep(&d.join("out0"), "0");
    assert_eq!(r.status.code(), Some(2), "bad input exits 2");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains("--reference-supersample"), "{err}");
    assert!(!d.join("out0").exists(), "nothing is created");
}
