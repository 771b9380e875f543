//! The figures pofvol reports mean what they say: `info --histogram` percentiles are the
//! data's own (checked against the sorted voxels, numpy's linear rule, for every type),
//! `compare` says "inf" for identical images and states its 1/255 threshold, render stats
//! name the coarse POF file culling used, `--cull pof` says when a drawn level has no POFs,
//! `pof -q` is quiet, and a reader that closes the pipe early ends pofvol quietly.

mod common;

use common::binary::{ok, pofvol, s};
use std::fs;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;

/// numpy.percentile(values, p) (the "linear" rule) of `sorted`.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let r = (sorted.len() - 1) as f64 * p / 100.0;
    let lo = r.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (r - r.floor()) * (sorted[hi] - sorted[lo])
}

/// Converts `bytes` (a raw volume of `dims` and `dtype`) and returns `info --histogram
/// --json --bins bins`.
fn histogram(
    dir: &Path,
    dims: [usize; 3],
    dtype: &str,
    bytes: &[u8],
    bins: &str,
) -> serde_json::Value {
    let raw = dir.join(format!("v_{}x{}x{}_{dtype}.raw", dims[0], dims[1], dims[2]));
    fs::write(&raw, bytes).unwrap();
    let store = dir.join(format!("{dtype}.store"));
    ok(&["convert", s(&raw), "-o", s(&store), "--brick", "8"]);
    let o = ok(&["info", s(&store), "--histogram", "--json", "--bins", bins]);
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn percentiles_are_the_datas_not_the_bins() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dims = [21usize, 13, 11];
    let n = dims.iter().product::<usize>();
    let mut rng = 0x9e3779b97f4a7c15u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    // Mostly zeros, as an MRI head in its box is: the median is 0, whatever the bins.
    let u8s: Vec<u8> = (0..n)
        .map(|_| {
            if next() % 100 < 78 {
                0
            } else {
                (next() % 256) as u8
            }
        })
        .collect();
    let u16s: Vec<u16> = (0..n).map(|_| (next() % 4000) as u16).collect();
    let i16s: Vec<i16> = (0..n).map(|_| (next() % 3000) as i16 - 1024).collect();
    let f32s: Vec<f32> = (0..n)
        .map(|_| (next() % 1_000_000) as f32 / 977.0 - 300.0)
        .collect();
    let cases: Vec<(&str, Vec<u8>, Vec<f64>)> = vec![
        (
            "uint8",
            u8s.clone(),
            u8s.iter().map(|&v| v as f64).collect(),
        ),
        (
            "uint16",
            u16s.iter().flat_map(|v| v.to_le_bytes()).collect(),
            u16s.iter().map(|&v| v as f64).collect(),
        ),
        (
            "int16",
            i16s.iter().flat_map(|v| v.to_le_bytes()).collect(),
            i16s.iter().map(|&v| v as f64).collect(),
        ),
        (
            "float32",
            f32s.iter().flat_map(|v| v.to_le_bytes()).collect(),
            f32s.iter().map(|&v| v as f64).collect(),
        ),
    ];
    for (dtype, bytes, mut values) in cases {
        values.sort_by(f64::total_cmp);
        for bins in ["4", "32"] {
            let v = histogram(d, dims, dtype, &bytes, bins);
            for p in [1.0, 5.0, 50.0, 95.0, 99.0] {
                let got = v["percentiles"][format!("p{p}")].as_f64().unwrap();
                let want = percentile(&values, p);
                assert!(
                    (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "{dtype}, {bins} bins, p{p}: {got} != {want}"
                );
            }
        }
        if dtype == "uint8" {
            let v = histogram(d, dims, dtype, &bytes, "4");
            assert_eq!(v["percentiles"]["p50"], 0.0, "{v}");
        }
    }
}

/// A tiny store and TF, as `scene` in first_contact.rs: a ball (100) in 32³ u8.
fn ball(dir: &Path) -> (PathBuf, PathBuf) {
    let n = 32usize;
    let mut v = vec![0u8; n * n * n];
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let r2 = [x, y, z]
                    .iter()
                    .map(|&c| (c as f64 - 15.5).powi(2))
                    .sum::<f64>();
                if r2 < 100.0 {
                    v[(z * n + y) * n + x] = 100 + (x % 7) as u8;
                }
            }
        }
    }
    let raw = dir.join("b_32x32x32_uint8.raw");
    fs::write(&raw, v).unwrap();
    let store = dir.join("b.store");
    ok(&["convert", s(&raw), "-o", s(&store), "--brick", "8"]);
    let tf = dir.join("tf.json");
    fs::write(
        &tf,
        r#"{ "bases": [ { "name": "ball", "opacity": [[50, 0.0], [100, 0.9], [255, 0.9]],
              "color": [[50, 1.0, 1.0, 1.0], [255, 1.0, 1.0, 1.0]] } ] }"#,
    )
    .unwrap();
    (store, tf)
}

#[test]
fn compare_says_inf_for_identical_images_and_states_its_threshold() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = ball(d);
    let png = d.join("a.png");
    ok(&[
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--size",
        "16x16",
        "-o",
        s(&png),
    ]);
    let text = String::from_utf8(ok(&["compare", s(&png), s(&png)]).stdout).unwrap();
    assert!(text.contains("psnr inf dB"), "{text}");
    assert!(text.contains("1/255"), "{text}");
    let v: serde_json::Value =
        serde_json::from_slice(&ok(&["compare", s(&png), s(&png), "--json"]).stdout).unwrap();
    assert_eq!(v["psnr"], "inf", "{v}");
    assert_eq!(v["pixels_off"], 0);
    assert!((v["pixels_off_threshold"].as_f64().unwrap() - 1.0 / 255.0).abs() < 1e-12);
    let help = String::from_utf8(ok(&["compare", "--help"]).stdout).unwrap();
    assert!(help.contains("1/255") && help.contains("inf"), "{help}");
}

#[test]
fn stats_name_the_coarse_pofs_used_and_pof_culling_says_what_it_lacks() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = ball(d);
    ok(&[
        "pof",
        s(&store),
        "--tf",
        s(&tf),
        "--views",
        "6x6",
        "--min-level",
        "1",
        "-q",
    ]);
    // The classified levels are computed from level 0, the read `--min-level 1` skips.
    let classes = fs::read_dir(d)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension() == Some("classes".as_ref()))
        .count();
    assert_eq!(classes, 0, "pof --min-level 1 wrote classified levels");
    let stats = d.join("s.json");
    let png = d.join("a.png");
    let render = |lod: &str| {
        let o = pofvol()
            .args([
                "render",
                s(&store),
                "--tf",
                s(&tf),
                "--size",
                "16x16",
                "-o",
                s(&png),
                "--stats",
                s(&stats),
                "--cull",
                "pof",
                "--lod",
                lod,
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(&stats).unwrap()).unwrap();
        (String::from_utf8_lossy(&o.stderr).into_owned(), v)
    };
    // Level 1 drawn, its POFs used: the stats name that file.
    let (e, v) = render("1");
    assert!(e.is_empty(), "{e}");
    let pof = v["pof"]
        .as_str()
        .unwrap_or_else(|| panic!("pof is null: {v}"));
    assert!(pof.ends_with(".l1") && Path::new(pof).exists(), "{v}");
    // Level 0 drawn, which has no POFs: said, with what culls instead, and no file named.
    let (e, v) = render("0");
    assert!(
        e.contains("warning") && e.contains("no POFs of level 0") && e.contains("value range"),
        "{e}"
    );
    assert!(v["pof"].is_null(), "{v}");
}

#[test]
fn pof_quiet_prints_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = ball(dir.path());
    let o = ok(&["pof", s(&store), "--tf", s(&tf), "--views", "6x6", "-q"]);
    assert!(o.stdout.is_empty() && o.stderr.is_empty());
    let loud = ok(&["pof", s(&store), "--tf", s(&tf), "--views", "6x6"]);
    assert!(!loud.stdout.is_empty());
}

#[test]
fn a_reader_that_stops_early_ends_pofvol_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _) = ball(dir.path());
    // `pofvol info STORE --histogram --bins 20000 | head -1`: twenty thousand lines, one read.
    let mut child = pofvol()
        .args(["info", s(&store), "--histogram", "--bins", "20000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("store"), "{first}");
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{e}");
    assert!(!e.contains("Broken pipe") && e.is_empty(), "{e}");
}
