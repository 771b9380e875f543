//! `--classify auto`, the default: post-classification, bit for bit, under the shipped smooth
//! TFs; pre-integration (in the f64 reference) under a TF with a peak narrower than one
//! step's value change.

mod common;

use std::path::Path;
use std::process::{Command, Output};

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

fn classify_of(stats: &Path) -> String {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(stats).unwrap()).unwrap();
    v["classify"]
        .as_str()
        .expect("stats name the classification")
        .to_string()
}

/// An iso-like spike at the phantom's bone (1600–2600): 20 values at half maximum.
const SPIKE_TF: &str = r#"{ "bases": [
    { "name": "iso", "opacity": [[1780, 0.0], [1800, 0.9], [1820, 0.0]],
      "color": [[1780, 1.0, 1.0, 0.9], [1820, 1.0, 1.0, 0.9]] } ],
  "weights": [1.0] }"#;

#[test]
fn auto_is_post_under_smooth_tfs_and_pre_under_a_spike() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("phantom.store");
    ok(&["synth", "-o", s(&store), "--dims", "64", "64", "56"]);
    let smooth = common::repo_root().join("tf/phantom.json");
    let spike = d.join("spike.json");
    std::fs::write(&spike, SPIKE_TF).unwrap();
    let render = |tf: &Path, extra: &[&str], name: &str| {
        let (png, stats) = (
            d.join(format!("{name}.png")),
            d.join(format!("{name}.json")),
        );
        let mut args = vec![
            "render",
            s(&store),
            "--tf",
            s(tf),
            "--theta",
            "60",
            "--phi",
            "30",
        ];
        args.extend(["--size", "64x64", "-o", s(&png), "--stats", s(&stats)]);
        args.extend(extra);
        ok(&args);
        (std::fs::read(&png).unwrap(), classify_of(&stats))
    };
    // The shipped TF: auto (the default) is post, the same bytes, at every usual step.
    // In the casters and in the reference (where auto could pre-integrate).
    for step in ["0.25", "0.5", "1", "2", "4"] {
        for reference in [&[][..], &["--reference"][..]] {
            let flags =
                |c: &'static str| [&["--step", step, "--classify", c][..], reference].concat();
            let (a, ca) = render(&smooth, &flags("auto"), "auto");
            let (p, cp) = render(&smooth, &flags("post"), "post");
            assert_eq!(
                (ca.as_str(), cp.as_str()),
                ("post", "post"),
                "step {step} {reference:?}"
            );
            assert!(a == p, "step {step} {reference:?}: auto differs from post");
        }
    }
    // The spike is stepped over at step 2 but not at 0.25: the reference pre-integrates
    // then, and its image is the pre-integrated one.
    let (a, ca) = render(&spike, &["--step", "2", "--reference"], "spike_auto");
    let (p, cp) = render(
        &spike,
        &["--step", "2", "--reference", "--classify", "pre"],
        "spike_pre",
    );
    assert_eq!((ca.as_str(), cp.as_str()), ("pre", "pre"));
    assert!(a == p, "auto at step 2 is not the pre-integrated reference");
    let (_, fine) = render(&spike, &["--step", "0.25", "--reference"], "spike_fine");
    assert_eq!(fine, "post", "a step that resolves the spike stays post");
    // The casters pre-integrate where auto chooses pre: the same bytes as --classify pre.
    let (a, cast) = render(&spike, &["--step", "2"], "spike_cast");
    let (p, forced) = render(
        &spike,
        &["--step", "2", "--classify", "pre"],
        "spike_cast_pre",
    );
    let (q, _) = render(
        &spike,
        &["--step", "2", "--classify", "post"],
        "spike_cast_post",
    );
    assert_eq!((cast.as_str(), forced.as_str()), ("pre", "pre"));
    assert!(
        a == p,
        "auto at step 2 is not the pre-integrated casters' image"
    );
    assert!(a != q, "the pre-integrated casters drew post's image");
}
