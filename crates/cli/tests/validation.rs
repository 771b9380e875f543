//! Flags whose values used to panic, write an unreadable store, or give a black image
//! without a word: each is refused (exit 2, nothing written) or warned of, through the real
//! binary; and `--summary` is honoured for movies when stderr is not a terminal.

mod common;

use common::binary::{fails, ok, run, s};
use std::fs;
use std::path::{Path, PathBuf};

/// A 16³ phantom store and its TF in `d`.
fn scene(d: &Path) -> (PathBuf, PathBuf) {
    let store = d.join("v.store");
    ok(&[
        "synth",
        "-o",
        s(&store),
        "--dims",
        "16",
        "16",
        "16",
        "--levels",
        "0",
    ]);
    let tf = d.join("tf.json");
    fs::write(&tf, pofvol::synth::PHANTOM_TF).unwrap();
    (store, tf)
}

#[test]
fn pof_subdiv_outside_its_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    for bad in ["0", "9", "64"] {
        fails(
            &[
                "pof",
                s(&store),
                "--tf",
                s(&tf),
                "--views",
                "4x4",
                "--subdiv",
                bad,
            ],
            &["--subdiv", "1..=8"],
        );
        assert!(!dir.path().join("v.store.pof").exists());
    }
    ok(&[
        "pof",
        s(&store),
        "--tf",
        s(&tf),
        "--views",
        "4x4",
        "--subdiv",
        "8",
    ]);
}

#[test]
fn convert_spacing_must_be_a_spacing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = d.join("v_8x8x8_uint8.raw");
    fs::write(&raw, vec![9u8; 512]).unwrap();
    let out = d.join("out.store");
    for bad in [
        ["0", "1", "1"],
        ["-1", "1", "1"],
        ["nan", "1", "1"],
        ["1e-30", "1", "1"],
        ["1", "inf", "1"],
        ["1", "1", "1e5"],
    ] {
        let mut a = vec!["convert", s(&raw), "-o", s(&out), "--spacing"];
        a.extend_from_slice(&bad);
        fails(&a, &["--spacing"]);
        assert!(!out.exists(), "{bad:?} wrote a store");
    }
    ok(&[
        "convert",
        s(&raw),
        "-o",
        s(&out),
        "--spacing",
        "0.5",
        "0.5",
        "2",
    ]);
    ok(&["info", s(&out)]);
}

#[test]
fn a_tiny_step_is_refused_and_the_smallest_one_renders() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    let png = d.join("x.png");
    for bad in ["1e-5", "3e-6", "0.0009"] {
        fails(
            &[
                "render",
                s(&store),
                "--tf",
                s(&tf),
                "--size",
                "8x8",
                "--step",
                bad,
                "-o",
                s(&png),
            ],
            &["--step", "0.001"],
        );
        assert!(!png.exists());
    }
    let stats = d.join("s.json");
    ok(&[
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--size",
        "8x8",
        "--step",
        "0.001",
        "-o",
        s(&png),
        "--stats",
        s(&stats),
    ]);
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(v["samples"].as_u64().unwrap() > 0, "{v}");
}

#[test]
fn a_clip_box_outside_the_volume_warns() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    let png = d.join("x.png");
    let with = |clip: [&str; 6]| {
        let mut a = vec![
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--size",
            "8x8",
            "-o",
            s(&png),
            "--clip",
        ];
        a.extend_from_slice(&clip);
        let o = ok(&a);
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // The world box is [0, 15]³.
    let e = with(["100", "200", "0", "15", "0", "15"]);
    assert!(
        e.contains("warning") && e.contains("--clip") && e.contains("15"),
        "{e}"
    );
    let e = with(["0", "15", "-9", "-1", "0", "15"]);
    assert!(e.contains("--clip"), "{e}");
    // A box that meets the volume says nothing.
    let e = with(["0", "8", "0", "15", "0", "15"]);
    assert!(!e.contains("--clip"), "{e}");
}

#[test]
fn the_reference_with_a_culling_mode_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    let png = d.join("x.png");
    for cull in ["pof", "none", "feedback"] {
        fails(
            &[
                "render",
                s(&store),
                "--tf",
                s(&tf),
                "--size",
                "8x8",
                "--reference",
                "--cull",
                cull,
                "-o",
                s(&png),
            ],
            &["--cull", "--reference"],
        );
    }
    assert!(!png.exists());
}

#[test]
fn movie_summary_is_printed_on_request_when_stderr_is_a_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    let apng = d.join("m.png");
    let args = |extra: &'static str| {
        let mut a = vec![
            "render".to_string(),
            s(&store).into(),
            "--tf".into(),
            s(&tf).into(),
            "--size".into(),
            "8x8".into(),
            "--orbit".into(),
            "3".into(),
            "-o".into(),
            s(&apng).into(),
        ];
        if !extra.is_empty() {
            a.push(extra.into());
        }
        a
    };
    // Output::stderr is a pipe: no summary unless asked.
    let quiet = run(&args(""));
    assert!(quiet.status.success());
    assert!(!String::from_utf8_lossy(&quiet.stderr).contains("frames in"));
    let asked = run(&args("--summary"));
    assert!(asked.status.success());
    let e = String::from_utf8_lossy(&asked.stderr);
    assert!(e.contains("3 frames in") && e.contains("m.png"), "{e}");
}

#[test]
fn the_sixteen_lane_caster_runs_where_the_cpu_has_avx512_and_is_refused_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    let png = d.join("x.png");
    let args = [
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--size",
        "8x8",
        "--caster",
        "simd16",
        "-o",
        s(&png),
    ];
    if pofvol::simd::has_avx512() {
        ok(&args);
        assert!(png.exists());
    } else {
        // Every build compiles the 16-lane loop; the refusal names the CPU, not the build.
        let e = fails(&args, &["--caster", "simd16", "AVX-512F"]);
        assert!(!e.contains("build"), "{e}");
        assert!(!png.exists());
    }
}
