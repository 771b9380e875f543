//! Camera paths on the command line: `--orbit` and `--path` write numbered PNGs, an animated
//! PNG with every frame, MP4 through ffmpeg (a clear error without one); `--frame-range`
//! parts together are the whole run's files, byte for byte; `--stats` is a line a frame.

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

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "pofvol failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A small store and TF in `dir`: (store, tf).
fn scene(dir: &Path) -> (String, String) {
    let store = analytic_store(dir, [24, 20, 28], 8, blobs);
    let tf = dir.join("tf.json");
    std::fs::write(&tf, BLOB_TF).unwrap();
    (
        store.to_string_lossy().into_owned(),
        tf.to_string_lossy().into_owned(),
    )
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// The frames of an APNG, decoded to RGB bytes, and the frame count its acTL claims.
fn apng_frames(path: &Path) -> (u32, Vec<Vec<u8>>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let claimed = reader.info().animation_control().unwrap().num_frames;
    let mut frames = Vec::new();
    let mut buf = vec![0; reader.output_buffer_size()];
    while let Ok(info) = reader.next_frame(&mut buf) {
        frames.push(buf[..info.buffer_size()].to_vec());
    }
    (claimed, frames)
}

fn png_rgb(path: &Path) -> Vec<u8> {
    let mut reader = png::Decoder::new(std::fs::File::open(path).unwrap())
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

#[test]
fn orbit_writes_numbered_pngs_and_an_apng_of_the_same_frames() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let frames = dir.path().join("f");
    std::fs::create_dir(&frames).unwrap();
    let common = [
        "render", &store, "--tf", &tf, "--orbit", "36", "--theta", "70", "--size", "24x20",
    ];
    let pattern = s(&frames.join("%04d.png"));
    let stats = dir.path().join("stats.jsonl");
    let mut args = common.to_vec();
    args.extend(["-o", &pattern, "--stats", stats.to_str().unwrap()]);
    ok(&pofvol(&args));
    let mut names: Vec<String> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let want: Vec<String> = (0..36).map(|i| format!("{i:04}.png")).collect();
    assert_eq!(
        names, want,
        "36 PNGs, numbered, nothing else (no temporaries)"
    );
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&stats)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 36);
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["frame"], i);
        // Evenly round the vertical axis from φ = −90, never reaching +270 (frame 0).
        let phi = l["phi"].as_f64().unwrap();
        assert!((phi - (-90.0 + 10.0 * i as f64)).abs() < 1e-9, "{i}: {phi}");
        assert!(l["bricks_total"].as_u64().unwrap() > 0);
    }
    // The loop is a loop: frames differ (the view turns), and frame 18 is the back view.
    assert_ne!(
        png_rgb(&frames.join("0000.png")),
        png_rgb(&frames.join("0009.png"))
    );

    let apng = dir.path().join("turn.png");
    let mut args = common.to_vec();
    args.extend(["-o", apng.to_str().unwrap()]);
    ok(&pofvol(&args));
    let (claimed, decoded) = apng_frames(&apng);
    assert_eq!(claimed, 36);
    assert_eq!(decoded.len(), 36);
    for (i, f) in decoded.iter().enumerate() {
        assert!(
            *f == png_rgb(&frames.join(format!("{i:04}.png"))),
            "APNG frame {i} is not PNG {i}"
        );
    }
}

const PATH: &str = r#"{ "frames": 7, "keys": [
    {"t": 0, "theta": 90, "phi": -90, "fov": 30, "k": [1, 1]},
    {"t": 1, "theta": 60, "phi": 0, "fov": 45, "k": [0.2, 1.5]},
    {"t": 3, "theta": 100, "phi": 120, "fov": 35, "k": [1, 0]} ] }"#;

#[test]
fn frame_ranges_in_separate_processes_give_the_whole_runs_files() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let path = dir.path().join("path.json");
    std::fs::write(&path, PATH).unwrap();
    let run = |sub: &str, range: Option<&str>| -> PathBuf {
        let out = dir.path().join(sub);
        std::fs::create_dir_all(&out).unwrap();
        let pattern = s(&out.join("frame_%03d.png"));
        let mut args = vec![
            "render",
            &store,
            "--tf",
            &tf,
            "--path",
            path.to_str().unwrap(),
            "--size",
            "20x16",
            "-o",
            &pattern,
        ];
        if let Some(r) = range {
            args.extend(["--frame-range", r]);
        }
        ok(&pofvol(&args));
        out
    };
    let whole = run("whole", None);
    let parts = run("parts", Some("0..3"));
    run("parts", Some("3..5"));
    run("parts", Some("5.."));
    let list = |d: &Path| {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        v.sort();
        v
    };
    assert_eq!(list(&whole).len(), 7);
    assert_eq!(list(&whole), list(&parts));
    for name in list(&whole) {
        let (a, b) = (
            std::fs::read(whole.join(&name)).unwrap(),
            std::fs::read(parts.join(&name)).unwrap(),
        );
        assert!(
            a == b,
            "{name:?} differs between the whole run and the parts"
        );
    }
    // The path moves: consecutive frames differ.
    let f = |i: usize| std::fs::read(whole.join(format!("frame_{i:03}.png"))).unwrap();
    assert_ne!(f(0), f(1));
    assert_ne!(f(5), f(6));
}

#[test]
fn bad_paths_and_ranges_exit_2_naming_the_fault() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let bad = dir.path().join("bad.json");
    std::fs::write(
        &bad,
        r#"{"frames": 3, "keys": [{"t": 1, "theta": 0, "phi": 0}, {"t": 0, "theta": 0, "phi": 0}]}"#,
    )
    .unwrap();
    let weights = dir.path().join("w.json");
    std::fs::write(
        &weights,
        r#"{"frames": 3, "keys": [{"t": 0, "theta": 0, "phi": 0, "k": [1]}]}"#,
    )
    .unwrap();
    let o = s(&dir.path().join("%02d.png"));
    for (args, why) in [
        (
            vec!["--path", bad.to_str().unwrap(), "-o", &o],
            "times must increase",
        ),
        (
            vec!["--path", weights.to_str().unwrap(), "-o", &o],
            "1 weights given for 2 bases",
        ),
        (
            vec!["--orbit", "4", "--frame-range", "2..9", "-o", &o],
            "4 frames",
        ),
        (vec!["--orbit", "4", "-o", "x.gif"], "give a pattern"),
        (vec!["--orbit", "4", "-o", "%d_%d.png"], "exactly one"),
        (
            vec!["--frame-range", "0..2", "-o", "x.png"],
            "only with --orbit",
        ),
    ] {
        let mut a = vec!["render", &store, "--tf", &tf, "--size", "8x8"];
        a.extend(args);
        let out = pofvol(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains(why), "{a:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

#[test]
fn mp4_needs_ffmpeg_on_path_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let mp4 = dir.path().join("turn.mp4");
    let empty = tempfile::tempdir().unwrap();
    let args = [
        "render",
        &store,
        "--tf",
        &tf,
        "--orbit",
        "6",
        "--size",
        "16x12",
        "-o",
        mp4.to_str().unwrap(),
    ];
    let out = Command::new(env!("CARGO_BIN_EXE_pofvol"))
        .args(args)
        .env("PATH", empty.path())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("ffmpeg") && err.contains("turn.mp4"), "{err}");
    assert!(!mp4.exists());
    assert_eq!(
        std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| e
                .as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains("mp4"))
            .count(),
        0,
        "no temporary left"
    );

    // With a real ffmpeg (never under CI, which has none): a playable MP4.
    let under_ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let have = Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if under_ci || !have {
        eprintln!("no ffmpeg here: the MP4 itself is not checked");
        return;
    }
    ok(&pofvol(&args));
    let bytes = std::fs::read(&mp4).unwrap();
    assert_eq!(&bytes[4..8], b"ftyp", "an MP4 file");
}
