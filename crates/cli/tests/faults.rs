//! Faults under a running frame: a store or POF file that shrinks between frames
//! is an error naming the file and the brick (never SIGBUS), files replaced by rename are
//! never mixed into a frame, and concurrent processes rendering one store agree bit for bit.
//!
//! The truncations happen between two frames of one renderer, at a point the test
//! chooses, so the outcome does not depend on timing.

mod common;

use common::binary::pofvol;

use common::*;
use pofvol::camera::Projection;
use pofvol::pof::{self, Encoding, PofOptions, PofStore, ViewGrid};
use pofvol::render::{CullMode, FrameSettings, Renderer};
use pofvol::tf::TfFamily;
use pofvol_bricks::{Curve, Store};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Smooth values over the whole box: every brick is non-empty under `BLOB_TF`.
fn everywhere(x: f64, y: f64, z: f64) -> f64 {
    90.0 + 60.0 * (x * 0.21).sin() * (y * 0.17).cos() + 40.0 * (z * 0.13).sin()
}

/// A second volume for replacing a store: nearly opaque everywhere, so its POFs would cull
/// most of `blobs` if a frame mixed them in.
fn other(x: f64, y: f64, z: f64) -> f64 {
    200.0 + 20.0 * (x * 0.3).sin() * (y * 0.2 + z * 0.1).cos()
}

fn tf() -> TfFamily {
    TfFamily::parse(BLOB_TF).unwrap()
}

fn write_tf(dir: &Path) -> PathBuf {
    let p = dir.join("tf.json");
    std::fs::write(&p, BLOB_TF).unwrap();
    p
}

/// Precomputes the POFs of `store` into `out` (atomically, as `pofvol pof` does).
fn precompute(store: &Path, tf: &TfFamily, encoding: Encoding, out: &Path) {
    let s = Store::open(store).unwrap();
    let opts = PofOptions {
        views: ViewGrid {
            n_theta: 18,
            n_phi: 36,
        },
        encoding,
        sets: false,
        subdiv: 2,
    };
    with_threads(2, || pof::precompute(&s, tf, opts, out, &|_, _| {})).unwrap();
}

/// A renderer of 2 workers whose caches keep nothing, so every frame reads its bricks again.
fn uncached(store: &Path, tf: &TfFamily, pof: Option<&Path>) -> Renderer {
    let store = Arc::new(Store::open(store).unwrap());
    let pofs = pof.map(|p| PofStore::open(p, &store, tf).unwrap());
    Renderer::new(store, tf, pofs, 1, 2, Curve::Hilbert)
}

fn settings(cull: CullMode) -> FrameSettings {
    FrameSettings {
        cull,
        ..FrameSettings::plain()
    }
}

/// Renders a 40×40 frame at (θ, φ) on 2 threads.
fn frame(
    r: &Renderer,
    theta: f64,
    phi: f64,
    cull: CullMode,
) -> pofvol::error::Result<pofvol::image::Image> {
    let cam = camera(r, theta, phi, Projection::Ortho, 40, 40);
    let k = tf().weights;
    with_threads(2, || {
        r.render(&cam, &k, &settings(cull)).map(|(img, _)| img)
    })
}

fn truncate(path: &Path, len: u64) {
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .unwrap()
        .set_len(len)
        .unwrap();
}

/// The error's one line names `path`, a brick and the truncation.
fn assert_names_file_and_brick(err: &str, path: &Path) {
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(&path.display().to_string()),
        "names the file: {err}"
    );
    assert!(err.contains("brick "), "names the brick: {err}");
    assert!(err.contains("truncated"), "says what happened: {err}");
}

#[test]
fn a_store_truncated_between_frames_is_an_error_naming_the_file_and_the_brick() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [48, 40, 56], 8, everywhere);
    let tf = tf();
    let r = uncached(&store, &tf, None);
    frame(&r, 60.0, 30.0, CullMode::None).expect("the first frame renders");
    let len = std::fs::metadata(&store).unwrap().len();
    truncate(&store, len / 2);
    for cull in [CullMode::None, CullMode::Exact] {
        let Err(err) = frame(&r, 60.0, 30.0, cull) else {
            panic!("a frame over a truncated store rendered");
        };
        let err = err.to_string();
        assert_names_file_and_brick(&err, &store);
    }
    // The same for a reader outside the frame (the reference and `pof` read so).
    let (mut raw, mut vals) = (Vec::new(), Vec::new());
    let s = r.store();
    let last = (0..s.grid().len() as u32)
        .max_by_key(|&id| s.entry(id).unwrap().offset)
        .unwrap();
    let err = s.read_brick_f32(0, last, &mut raw, &mut vals).unwrap_err();
    assert_names_file_and_brick(&err.to_string(), &store);
    assert!(err.to_string().contains(&format!("brick {last}")), "{err}");
}

#[test]
fn a_pof_file_truncated_between_frames_is_an_error_naming_the_file_and_the_brick() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [48, 40, 56], 8, blobs);
    let tf = tf();
    for encoding in [Encoding::Table, Encoding::Poly] {
        let pof_path = dir.path().join(format!("{encoding:?}.pof"));
        precompute(&store, &tf, encoding, &pof_path);
        let r = uncached(&store, &tf, Some(&pof_path));
        if encoding == Encoding::Table {
            // Tables are read a view at a time: a frame at another view reads again.
            frame(&r, 60.0, 30.0, CullMode::Pof).expect("the first frame renders");
        }
        truncate(&pof_path, 200);
        let Err(err) = frame(&r, 130.0, 250.0, CullMode::Pof) else {
            panic!("a frame over a truncated POF file rendered");
        };
        let err = err.to_string();
        assert_names_file_and_brick(&err, &pof_path);
    }
}

#[test]
fn a_store_and_pof_file_replaced_during_a_run_are_never_mixed_into_a_frame() {
    let dir = tempfile::tempdir().unwrap();
    let tf = tf();
    let store = analytic_store(dir.path(), [48, 40, 56], 8, blobs);
    let pof_path = pof::legacy_path(&store);
    precompute(&store, &tf, Encoding::Table, &pof_path);
    // What the old files give at a second view, before anything is replaced.
    let before = frame(
        &uncached(&store, &tf, Some(&pof_path)),
        120.0,
        200.0,
        CullMode::Pof,
    )
    .unwrap();
    let running = uncached(&store, &tf, Some(&pof_path));
    frame(&running, 60.0, 30.0, CullMode::Pof).unwrap();
    let old_store = Store::open(&store).unwrap();

    // `convert -o` and `pof` over the same names: new files renamed into place.
    let raw = dir.path().join("other_48x40x56_uint8.raw");
    let mut bytes = Vec::new();
    for z in 0..56 {
        for y in 0..40 {
            for x in 0..48 {
                bytes.push(other(x as f64, y as f64, z as f64).clamp(0.0, 255.0) as u8);
            }
        }
    }
    std::fs::write(&raw, bytes).unwrap();
    convert(&raw, &store, 8, None);
    precompute(&store, &tf, Encoding::Table, &pof_path);

    // The running renderer still sees the old store and POFs, both of them, whole: its
    // bricks and the new view's POF chunks are read after the replacement.
    let after = frame(&running, 120.0, 200.0, CullMode::Pof).unwrap();
    assert!(same_bits(&before, &after), "the frame mixed in new data");
    // The new files do give another image (the replacement did replace)...
    let new = frame(
        &uncached(&store, &tf, Some(&pof_path)),
        120.0,
        200.0,
        CullMode::Pof,
    )
    .unwrap();
    assert!(!same_bits(&before, &new));
    // ...and new POFs are refused for the store opened before them.
    let err = PofStore::open(&pof_path, &old_store, &tf).err().unwrap();
    assert!(err.to_string().contains("another store"), "{err}");
}

/// CPU time the process has used so far, in clock ticks (0 once it is gone).
fn cpu_ticks(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            // Fields after the command name (in parentheses): utime and stime are 14 and 15.
            let rest = &s[s.rfind(')')? + 2..];
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
        })
        .unwrap_or(0)
}

/// A child process killed when the test ends, passed or failed (its frames never end).
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_binary_exits_2_with_one_line_when_the_store_is_truncated_mid_run() {
    let dir = tempfile::tempdir().unwrap();
    // 216 non-empty bricks of 16³: ~2.5 MB decoded, over the 1 MB cache, so every frame
    // reads the store again.
    let store = analytic_store(dir.path(), [96, 96, 96], 16, everywhere);
    let tf_path = write_tf(dir.path());
    let out = dir.path().join("out.png");
    let mut guard = Killed(
        pofvol()
            .args([
                "render",
                store.to_str().unwrap(),
                "--tf",
                tf_path.to_str().unwrap(),
            ])
            .args([
                "--theta",
                "60",
                "--phi",
                "30",
                "--size",
                "24x24",
                "--cache-mb",
                "1",
            ])
            // Full resolution: a coarse level of a tiny image fits the 1 MB cache, and a
            // frame that reads nothing cannot meet the truncation.
            .args([
                "--lod",
                "0",
                "--cull",
                "none",
                "--frames",
                "100000000",
                "-o",
                out.to_str().unwrap(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let child = &mut guard.0;
    // Past the open (milliseconds) and into the frames: it has used 30 ticks of CPU time
    // (0.3 s at the usual 100 a second).
    let len = std::fs::metadata(&store).unwrap().len();
    let started = Instant::now();
    while cpu_ticks(child.id()) < 30 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the render ended early"
        );
        assert!(started.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    truncate(&store, len / 2);
    let done = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if done.elapsed() > Duration::from_secs(120) {
            panic!("the render went on over a truncated store");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(
        status.code(),
        Some(2),
        "exit status {status:?}, stderr: {err}"
    );
    assert_names_file_and_brick(err.trim_end(), &store);
    assert!(!out.exists(), "no output under the requested name");
}

#[test]
fn eight_processes_rendering_one_store_at_once_give_the_image_one_alone_gives() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [48, 40, 56], 8, blobs);
    let tf = tf();
    precompute(&store, &tf, Encoding::Table, &pof::legacy_path(&store));
    let tf_path = write_tf(dir.path());
    let render = |name: &str| {
        let mut c = pofvol();
        c.args([
            "render",
            store.to_str().unwrap(),
            "--tf",
            tf_path.to_str().unwrap(),
        ])
        .args([
            "--theta",
            "70",
            "--phi",
            "40",
            "--size",
            "48x40",
            "--cache-mb",
            "1",
        ])
        .args(["--threads", "2", "--frames", "3", "-o"])
        .arg(dir.path().join(format!("{name}.png")))
        .arg("--float")
        .arg(dir.path().join(format!("{name}.pfm")))
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
        c
    };
    let alone = render("alone").output().unwrap();
    assert!(
        alone.status.success(),
        "{}",
        String::from_utf8_lossy(&alone.stderr)
    );
    let want = std::fs::read(dir.path().join("alone.pfm")).unwrap();
    let children: Vec<_> = (0..8)
        .map(|i| render(&format!("p{i}")).spawn().unwrap())
        .collect();
    for (i, c) in children.into_iter().enumerate() {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let got = std::fs::read(dir.path().join(format!("p{i}.pfm"))).unwrap();
        assert!(got == want, "process {i} gave another image");
    }
}
