//! What a command may write over, through the real binary: an output that names one of the
//! command's inputs, two outputs with one name, a store, POF file or TF under an output's
//! name, an output whose extension is not its kind's: each exit 2 before any work, the
//! file untouched and no other output written. A file of another kind is replaced only
//! with `--force`; one of the output's own kind is replaced.

mod common;

use common::binary::{fails, ok, s};
use std::fs;
use std::path::{Path, PathBuf};

/// A small store with its TF and POF file, in `d`.
fn scene(d: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let store = d.join("victim.store");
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
    let tf = d.join("mni.json");
    fs::write(&tf, pofvol::synth::PHANTOM_TF).unwrap();
    let before = snapshot(d);
    ok(&["pof", s(&store), "--tf", s(&tf), "--views", "4x4"]);
    // The POF file pof wrote, whatever its name (keyed by the TF family).
    let pof = snapshot(d)
        .into_iter()
        .map(|(p, _)| p)
        .find(|p| !before.iter().any(|(b, _)| b == p))
        .expect("pof wrote a file");
    (store, tf, pof)
}

/// Every file in `d` with its bytes, to show a refused command changed nothing.
fn snapshot(d: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = fs::read_dir(d)
        .unwrap()
        .flatten()
        .map(|e| (e.path(), fs::read(e.path()).unwrap_or_default()))
        .collect();
    v.sort();
    v
}

/// Runs a command that must be refused (exit 2 mentioning `mention`) and checks that no
/// file in `d` changed or appeared.
fn refused(d: &Path, args: &[&str], mention: &[&str]) {
    let before = snapshot(d);
    fails(args, mention);
    assert_eq!(snapshot(d), before, "{args:?} changed files");
}

#[test]
fn an_output_never_replaces_an_input_or_another_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf, pof) = scene(d);
    let png = d.join("out.png");
    let render = |extra: &[&str]| {
        let mut a = vec!["render", s(&store), "--tf", s(&tf), "--size", "8x8"];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let as_str = |v: &[String]| {
        v.iter()
            .map(|x| x.as_str())
            .collect::<Vec<_>>()
            .join("\u{1}")
    };
    let cases: Vec<(Vec<String>, &[&str])> = vec![
        // The store as stats.
        (
            render(&["-o", s(&png), "--stats", s(&store)]),
            &["--stats", "STORE"],
        ),
        // The TF as stats.
        (
            render(&["-o", s(&png), "--stats", s(&tf)]),
            &["--stats", "--tf"],
        ),
        // The POF file as the image.
        (render(&["-o", s(&pof)]), &["-o"]),
        // One name for two outputs, also spelt differently.
        (
            render(&[
                "-o",
                s(&d.join("same.pfm")),
                "--float",
                s(&d.join("same.pfm")),
            ]),
            &["-o", "--float", "same file"],
        ),
        (
            render(&[
                "-o",
                s(&d.join("same.pfm")),
                "--float",
                s(&d.join(".").join("same.pfm")),
            ]),
            &["same file"],
        ),
        // The image's name for the float image; a text name for it.
        (
            render(&["-o", s(&png), "--float", s(&png)]),
            &["--float", "same file"],
        ),
        (
            render(&["-o", s(&png), "--float", s(&d.join("f.png"))]),
            &["--float", ".pfm"],
        ),
        (
            render(&["-o", s(&png), "--float", s(&d.join("y.txt"))]),
            &["--float", ".pfm"],
        ),
        (
            render(&["-o", s(&png), "--stats", s(&d.join("stats.png"))]),
            &["--stats", ".json"],
        ),
    ];
    for (args, mention) in &cases {
        let a = as_str(args);
        refused(d, &a.split('\u{1}').collect::<Vec<_>>(), mention);
    }
    // Other commands: convert onto its input, export onto the store, pof onto the TF or
    // the store, tf convert onto itself, synth onto a TF.
    let raw = d.join("v_16x16x16_uint8.raw");
    fs::write(&raw, vec![7u8; 4096]).unwrap();
    refused(d, &["convert", s(&raw), "-o", s(&raw)], &["INPUT"]);
    refused(
        d,
        &["convert", s(&raw), "-o", s(&tf)],
        &["transfer function"],
    );
    refused(d, &["export", s(&store), "-o", s(&store)], &["STORE"]);
    refused(d, &["export", s(&store), "-o", s(&pof)], &["POF file"]);
    refused(
        d,
        &["pof", s(&store), "--tf", s(&tf), "-o", s(&tf)],
        &["--tf"],
    );
    refused(
        d,
        &["pof", s(&store), "--tf", s(&tf), "-o", s(&store)],
        &["STORE"],
    );
    refused(d, &["tf", "convert", s(&tf), s(&tf)], &["IN"]);
    refused(
        d,
        &["synth", "-o", s(&tf), "--dims", "8", "8", "8"],
        &["transfer function"],
    );
    refused(
        d,
        &["synth", "-o", s(&pof), "--dims", "8", "8", "8"],
        &["POF file"],
    );
    // --force never lets a store, POF or TF go.
    refused(
        d,
        &["export", s(&store), "-o", s(&tf), "--force"],
        &["never overwritten"],
    );
    // A movie's stats onto the store; a movie onto the TF's name.
    refused(
        d,
        &[
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--size",
            "8x8",
            "--orbit",
            "2",
            "-o",
            s(&d.join("m.png")),
            "--stats",
            s(&store),
        ],
        &["--stats"],
    );
}

#[test]
fn a_file_of_another_kind_needs_force_and_one_of_the_same_kind_is_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf, _) = scene(d);
    let png = d.join("out.png");
    let pfm = d.join("out.pfm");
    let stats = d.join("stats.json");
    let render = |extra: &[&str]| {
        let mut a = vec!["render", s(&store), "--tf", s(&tf), "--size", "8x8"];
        a.extend_from_slice(extra);
        ok(&a);
    };
    render(&["-o", s(&png), "--float", s(&pfm), "--stats", s(&stats)]);
    // The same kinds again: replaced, no --force needed.
    render(&["-o", s(&png), "--float", s(&pfm), "--stats", s(&stats)]);
    // A PFM under the PNG's name, a PNG under the stats' name: refused without --force.
    let odd_png = d.join("odd.png");
    fs::copy(&pfm, &odd_png).unwrap();
    refused(
        d,
        &["render", s(&store), "--tf", s(&tf), "-o", s(&odd_png)],
        &["--force", "PFM"],
    );
    let odd_stats = d.join("odd.json");
    fs::copy(&png, &odd_stats).unwrap();
    refused(
        d,
        &[
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "-o",
            s(&png),
            "--stats",
            s(&odd_stats),
        ],
        &["--force", "PNG"],
    );
    // With --force they are replaced by what was asked for.
    render(&["-o", s(&odd_png), "--stats", s(&odd_stats), "--force"]);
    assert!(fs::read(&odd_png).unwrap().starts_with(b"\x89PNG"));
    assert!(fs::read_to_string(&odd_stats)
        .unwrap()
        .trim_start()
        .starts_with('{'));
    // A store may be converted again over itself (the same kind), from another input.
    let raw = d.join("v_16x16x16_uint8.raw");
    fs::write(&raw, vec![7u8; 4096]).unwrap();
    ok(&["convert", s(&raw), "-o", s(&store)]);
}

#[test]
fn demo_refuses_an_image_name_it_cannot_write_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let jpg = d.join("x.jpg");
    let started = std::time::Instant::now();
    refused(d, &["demo", "-o", s(&jpg)], &["-o", ".png"]);
    assert!(
        started.elapsed().as_secs_f64() < 5.0,
        "refused only after work"
    );
    assert!(
        fs::read_dir(d).unwrap().next().is_none(),
        "demo wrote files"
    );
}
