//! Shading needs an apron of 2 for smooth gradients, and the casters' pre-integration for
//! exact segment fronts at brick entries: `render --shade`, or a frame classified pre, on a
//! store with a thinner one says so in one line naming the fix; `synth --apron` writes the
//! apron asked for, as `convert --apron` does; the demo, which shades an apron-2 phantom,
//! warns of nothing.

mod common;

use common::binary::{fails, ok, run, s};
use std::path::Path;

fn info_apron(store: &Path) -> u64 {
    let o = ok(&["info", s(store), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["apron"].as_u64().expect("info --json gives the apron")
}

#[test]
fn shading_a_thin_apron_says_how_to_shade_smoothly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tf = d.join("tf.json");
    std::fs::write(&tf, pofvol::synth::PHANTOM_TF).unwrap();
    let thin = d.join("thin.store");
    let wide = d.join("wide.store");
    let dims = ["--dims", "24", "24", "24", "--levels", "0"];
    ok(&[&["synth", "-o", s(&thin)][..], &dims].concat());
    ok(&[&["synth", "-o", s(&wide), "--apron", "2"][..], &dims].concat());
    assert_eq!(info_apron(&thin), 1, "synth's default apron");
    assert_eq!(info_apron(&wide), 2, "synth --apron 2");
    fails(
        &[
            &["synth", "-o", s(&d.join("x.store")), "--apron", "99"][..],
            &dims,
        ]
        .concat(),
        &["apron"],
    );
    let png = d.join("i.png");
    let render = |store: &Path, shade: bool| {
        let mut args = vec!["render", s(store), "--tf", s(&tf), "--size", "16x16", "-q"];
        args.extend(["-o", s(&png), "--force"]);
        if shade {
            args.push("--shade");
        }
        let o = run(&args);
        assert!(o.status.success(), "{args:?}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let warned = render(&thin, true);
    let lines: Vec<&str> = warned.lines().filter(|l| l.contains("--apron 2")).collect();
    assert_eq!(lines.len(), 1, "one line naming the fix: {warned}");
    assert!(
        lines[0].contains("--shade") && lines[0].contains(s(&thin)),
        "{warned}"
    );
    assert!(!lines[0].contains("  "), "one line of prose: {warned}");
    assert!(
        !render(&thin, false).contains("apron"),
        "no --shade, no warning"
    );
    assert!(
        !render(&wide, true).contains("apron"),
        "apron 2 shades smoothly"
    );
}

/// An iso spike ~1% of the phantom's range wide: `--classify auto` pre-integrates it.
const SPIKE_TF: &str = r#"{ "bases": [
    { "name": "iso", "opacity": [[1780, 0.0], [1800, 0.9], [1820, 0.0]],
      "color": [[1780, 1.0, 1.0, 0.9], [1820, 1.0, 1.0, 0.9]] } ],
  "weights": [1.0] }"#;

#[test]
fn pre_integrating_on_a_thin_apron_says_how_to_get_exact_fronts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spike = d.join("spike.json");
    std::fs::write(&spike, SPIKE_TF).unwrap();
    let smooth = d.join("smooth.json");
    std::fs::write(&smooth, pofvol::synth::PHANTOM_TF).unwrap();
    let thin = d.join("thin.store");
    let wide = d.join("wide.store");
    let dims = ["--dims", "72", "72", "64", "--levels", "0"];
    ok(&[&["synth", "-o", s(&thin)][..], &dims].concat());
    ok(&[&["synth", "-o", s(&wide), "--apron", "2"][..], &dims].concat());
    let png = d.join("i.png");
    let render = |store: &Path, tf: &Path, extra: &[&str]| {
        // At step 1 the spike is narrower than a quarter of a step's value change here.
        let mut args = vec!["render", s(store), "--tf", s(tf), "--size", "16x16", "-q"];
        args.extend(["--step", "1", "-o", s(&png), "--force"]);
        args.extend(extra);
        let o = run(&args);
        assert!(o.status.success(), "{args:?}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    for extra in [&[][..], &["--classify", "pre"][..]] {
        let warned = render(&thin, &spike, extra);
        let lines: Vec<&str> = warned.lines().filter(|l| l.contains("--apron 2")).collect();
        assert_eq!(
            lines.len(),
            1,
            "one line naming the fix ({extra:?}): {warned}"
        );
        assert!(
            lines[0].contains("--classify") && lines[0].contains(s(&thin)),
            "{warned}"
        );
    }
    assert!(
        !render(&thin, &spike, &["--classify", "post"]).contains("apron"),
        "post-classified: no warning"
    );
    assert!(
        !render(&thin, &smooth, &[]).contains("apron"),
        "the shipped smooth TF stays post: no warning"
    );
    assert!(
        !render(&wide, &spike, &[]).contains("apron"),
        "apron 2 gives exact fronts"
    );
    assert!(
        !render(&thin, &spike, &["--reference"]).contains("apron"),
        "the reference reads the whole volume"
    );
}

#[test]
fn the_demo_warns_of_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("demo.png");
    let o = ok(&["demo", "-o", s(&png), "--size", "32"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("warning"), "the demo's stderr: {err}");
}
