//! Shading needs an apron of 2 for smooth gradients: `render --shade` on a store with a
//! thinner one says so in one line naming the fix; `synth --apron` writes the apron asked
//! for, as `convert --apron` does; the demo, which shades an apron-2 phantom, warns of
//! nothing.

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

#[test]
fn the_demo_warns_of_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("demo.png");
    let o = ok(&["demo", "-o", s(&png), "--size", "32"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("warning"), "the demo's stderr: {err}");
}
