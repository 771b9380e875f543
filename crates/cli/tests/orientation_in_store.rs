//! The patient orientation lives in the store itself: a store copied alone keeps its named
//! views; an old store's side file is still read; and a damaged orientation, in the store
//! or in the side file, fails `info` and `verify` alike.

mod common;

use common::binary::{ok, run, s, write_nifti_u8};
use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};

/// Exit 2 and one line on stderr that mentions `what`.
fn fails<S: AsRef<OsStr>>(args: &[S], what: &str) {
    let o = run(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(e.contains(what), "{what:?} in {e}");
}

/// A 16³ u8 NIfTI-1 whose sform stores the slices head first (k towards the feet):
/// superior is world −z.
fn nifti(path: &Path) {
    nifti_with(path, -1.0);
}

/// A 16³ u8 NIfTI-1 with sform diag(1, 1, `z`): RAS for `z` = 1. Its voxels: a block at
/// low x (the patient's right) and y > 4, so front and back views differ.
fn nifti_with(path: &Path, z: f32) {
    let voxels: Vec<u8> = (0..16 * 16 * 16)
        .map(|i| {
            if (i / 16) % 16 > 4 && i % 16 < 6 {
                120
            } else {
                0
            }
        })
        .collect();
    let srow = [
        [1f32, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, z, 15.0],
    ];
    write_nifti_u8(path, [16, 16, 16], &voxels, srow);
}

fn orientation(store: &Path) -> serde_json::Value {
    let o = ok(&["info", s(store), "--json"]);
    serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["orientation"].clone()
}

fn tf(dir: &Path) -> PathBuf {
    let p = dir.join("tf.json");
    fs::write(
        &p,
        r#"{ "bases": [ { "opacity": [[60, 0.0], [120, 0.5], [255, 0.5]] } ] }"#,
    )
    .unwrap();
    p
}

#[test]
fn a_store_copied_alone_keeps_its_orientation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let nii = d.join("head.nii");
    nifti(&nii);
    let store = d.join("head.store");
    ok(&["convert", s(&nii), "-o", s(&store), "--brick", "8"]);
    assert!(!pofvol::orientation::sidecar_path(&store).exists());
    let elsewhere = d.join("copy");
    fs::create_dir(&elsewhere).unwrap();
    let copy = elsewhere.join("moved.store");
    fs::copy(&store, &copy).unwrap();
    let o = orientation(&copy);
    assert_eq!(o["superior"], serde_json::json!([0.0, 0.0, -1.0]), "{o}");
    let png = d.join("a.png");
    ok(&[
        "render",
        s(&copy),
        "--tf",
        s(&tf(d)),
        "--size",
        "8x8",
        "--view",
        "anterior",
        "-o",
        s(&png),
    ]);
    ok(&["verify", s(&copy)]);
    // `pyramid` rewrites the store and keeps it.
    ok(&["pyramid", s(&copy), "--levels", "1"]);
    assert_eq!(orientation(&copy), o);
}

#[test]
fn an_old_stores_side_file_is_read_and_damage_fails_info_and_verify_alike() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // An old store: no orientation in it, the side file beside it.
    let raw = d.join("v_16x16x16_uint8.raw");
    fs::write(&raw, vec![7u8; 16 * 16 * 16]).unwrap();
    let old = d.join("old.store");
    ok(&["convert", s(&raw), "-o", s(&old), "--brick", "8"]);
    let side = pofvol::orientation::sidecar_path(&old);
    fs::write(
        &side,
        r#"{"voxel_to_patient_ras":[[1,0,0],[0,0,1],[0,1,0]]}"#,
    )
    .unwrap();
    assert_eq!(
        orientation(&old)["anterior"],
        serde_json::json!([0.0, 0.0, 1.0])
    );
    fs::write(&side, "{ damaged").unwrap();
    fails(&["info", s(&old)], "orientation.json");
    fails(&["verify", s(&old)], "orientation.json");
    // Converting again over it removes the stale file.
    ok(&["convert", s(&raw), "-o", s(&old), "--brick", "8"]);
    assert!(!side.exists());
    // A damaged orientation inside a store.
    let nii = d.join("head.nii");
    nifti(&nii);
    let store = d.join("head.store");
    ok(&["convert", s(&nii), "-o", s(&store), "--brick", "8"]);
    let mut b = fs::read(&store).unwrap();
    let at = b
        .windows(20)
        .rposition(|w| w == b"voxel_to_patient_ras")
        .expect("the orientation is in the store");
    b[at + 25] ^= 1;
    fs::write(&store, b).unwrap();
    fails(&["info", s(&store)], "record");
    fails(&["verify", s(&store)], "record");
}

#[test]
fn a_patient_is_seen_from_the_front_by_default() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tf = tf(d);
    let nii = d.join("ras.nii");
    nifti_with(&nii, 1.0);
    let store = d.join("ras.store");
    ok(&["convert", s(&nii), "-o", s(&store), "--brick", "8"]);
    let render = |name: &str, extra: &[&str]| {
        let out = d.join(name);
        let mut a = vec![
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--size",
            "16x16",
            "-o",
            s(&out),
        ];
        a.extend_from_slice(extra);
        ok(&a);
        fs::read(out).unwrap()
    };
    let default = render("d.pfm", &[]);
    assert_eq!(default, render("a.pfm", &["--view", "anterior"]));
    // RAS: anterior is +y, and the old default eye at −y saw the back of the head.
    let behind = render("b.pfm", &["--theta", "90", "--phi", "-90"]);
    assert_ne!(default, behind);
    assert_eq!(behind, render("p.pfm", &["--view", "posterior"]));
}
