//! SIGINT, SIGTERM and SIGHUP sent to the real binary while it writes: it exits with
//! 128 + the signal, leaves no hidden temporary (`.NAME.tmp-PID`) and no output under the
//! requested name. Temporaries of a writer killed outright are reported by `verify` and
//! `info` and removed by the next write of the same file.

mod common;

use common::binary::{ok, pofvol, run, s};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The hidden temporaries in `dir`.
fn temporaries(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().contains(".tmp-"))
        .collect()
}

/// Runs `pofvol args` (writing into `dir`), sends `signal` as soon as a temporary appears
/// there, and checks the contract: exit 128 + signal, no temporary, no `output`.
fn interrupted(dir: &Path, args: &[&str], signal: i32, output: &Path) {
    assert!(temporaries(dir).is_empty(), "{:?}", temporaries(dir));
    let mut child = pofvol()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("{args:?} ended ({status}) before its temporary appeared: make the work bigger");
        }
        if !temporaries(dir).is_empty() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{args:?}: no temporary"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    // SAFETY: kill only sends a signal to the child we spawned (its PID is positive).
    let r = unsafe { libc::kill(child.id() as i32, signal) };
    assert_eq!(r, 0);
    let status = child.wait().unwrap();
    assert_eq!(
        status.code(),
        Some(128 + signal),
        "{args:?} after signal {signal}: {status}"
    );
    assert!(
        temporaries(dir).is_empty(),
        "{args:?} after signal {signal} left {:?}",
        temporaries(dir)
    );
    assert!(!output.exists(), "{} exists", output.display());
}

#[test]
fn signals_during_writes_remove_the_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A 64 MiB raw volume to convert (written outside the folder under watch).
    let src = tempfile::tempdir().unwrap();
    let raw = src.path().join("big_256x256x512_uint16.raw");
    ok(&["synth", "-o", s(&raw), "--dims", "256", "256", "512"]);

    let store = d.join("big.store");
    interrupted(
        d,
        &["convert", s(&raw), "-o", s(&store), "--levels", "0"],
        libc::SIGINT,
        &store,
    );
    interrupted(
        d,
        &[
            "synth",
            "-o",
            s(&store),
            "--dims",
            "256",
            "256",
            "512",
            "--levels",
            "0",
        ],
        libc::SIGTERM,
        &store,
    );
    let raw_out = d.join("phantom.raw");
    interrupted(
        d,
        &["synth", "-o", s(&raw_out), "--dims", "256", "256", "512"],
        libc::SIGHUP,
        &raw_out,
    );

    // A store with many non-empty bricks: its POF file takes a while to write.
    let small = src.path().join("head.store");
    ok(&[
        "synth",
        "-o",
        s(&small),
        "--dims",
        "128",
        "128",
        "128",
        "--brick",
        "8",
        "--levels",
        "0",
    ]);
    let tf = src.path().join("tf.json");
    std::fs::write(&tf, pofvol::synth::PHANTOM_TF).unwrap();
    let pof = d.join("head.pof");
    interrupted(
        d,
        &["pof", s(&small), "--tf", s(&tf), "-o", s(&pof)],
        libc::SIGHUP,
        &pof,
    );

    // An animated PNG is one temporary from the first frame to the last.
    let movie = d.join("orbit.png");
    interrupted(
        d,
        &[
            "render",
            s(&small),
            "--tf",
            s(&tf),
            "--orbit",
            "500",
            "--size",
            "256x256",
            "-o",
            s(&movie),
        ],
        libc::SIGINT,
        &movie,
    );
}

#[test]
fn temporaries_of_dead_writers_are_reported_and_then_removed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("v.store");
    ok(&["synth", "-o", s(&store), "--dims", "16", "16", "16"]);
    // What a writer killed outright (SIGKILL) leaves: PID 2^31 − 2 is no running process.
    let stale = d.join(".v.store.tmp-2147483646");
    std::fs::write(&stale, vec![0u8; 4096]).unwrap();
    // A live process's temporary (this test's own PID) is never touched.
    let live = d.join(format!(".v.store.tmp-{}", std::process::id()));
    std::fs::write(&live, b"in progress").unwrap();
    for command in ["verify", "info"] {
        let o = run(&[command, s(&store)]);
        assert!(o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains("warning") && e.contains(".v.store.tmp-2147483646") && e.contains("4096"),
            "{command}: {e}"
        );
        assert!(
            !e.contains(&format!("tmp-{}", std::process::id())),
            "{command}: {e}"
        );
    }
    // The next write of the store removes the dead writer's temporary, not the live one.
    ok(&["synth", "-o", s(&store), "--dims", "16", "16", "16"]);
    assert!(!stale.exists());
    assert!(live.exists());
}
