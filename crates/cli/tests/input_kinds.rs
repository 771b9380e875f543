//! Inputs a user's own scans come in: `.npy` and `.mgz` are read voxel for voxel, 4-D
//! NIfTI and multi-frame MGH take `--t`, and what is not read (one DICOM file, a DICOMDIR,
//! MINC) is said plainly instead of being taken for raw.

mod common;

use common::binary::{ok, run, s};

use std::fs;
use std::io::Write;
use std::path::Path;

/// Exit 2, one line on stderr mentioning every word of `words`, and no store written.
fn refused(input: &Path, out: &Path, words: &[&str]) {
    let o = run(&["convert", s(input), "-o", s(out)]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
    for w in words {
        assert!(e.contains(w), "{w:?} in {e}");
    }
    assert!(!out.exists());
}

/// Converts `input` (with `extra` flags) and returns the store's level 0 as exported raw
/// bytes and its `info --json`.
fn convert(input: &Path, extra: &[&str]) -> (Vec<u8>, serde_json::Value) {
    let dir = input.parent().unwrap();
    let store = dir.join("out.store");
    let mut args = vec!["convert", s(input), "-o", s(&store), "--brick", "8"];
    args.extend_from_slice(extra);
    ok(&args);
    let raw = dir.join("out.raw");
    ok(&["export", s(&store), "-o", s(&raw)]);
    let info = serde_json::from_slice(&ok(&["info", s(&store), "--json"]).stdout).unwrap();
    (fs::read(raw).unwrap(), info)
}

/// A `.npy` file: version 1 header padded to 64 bytes, then `data`.
fn npy(path: &Path, descr: &str, fortran: bool, shape: [usize; 3], data: &[u8]) {
    let mut h = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': ({}, {}, {}), }}",
        if fortran { "True" } else { "False" },
        shape[0],
        shape[1],
        shape[2]
    );
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut f = fs::File::create(path).unwrap();
    f.write_all(b"\x93NUMPY\x01\x00").unwrap();
    f.write_all(&(h.len() as u16).to_le_bytes()).unwrap();
    f.write_all(h.as_bytes()).unwrap();
    f.write_all(data).unwrap();
}

#[test]
fn npy_arrays_read_voxel_for_voxel() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (x, y, z) = (5usize, 4, 3);
    // The volume, X fastest, as the store exports it.
    let want: Vec<u16> = (0..x * y * z).map(|i| (i * 37 % 1000) as u16).collect();
    let le: Vec<u8> = want.iter().flat_map(|v| v.to_le_bytes()).collect();
    // C order, shape (Z, Y, X): the same bytes.
    let p = d.join("c.npy");
    npy(&p, "<u2", false, [z, y, x], &le);
    let (got, info) = convert(&p, &[]);
    assert_eq!(got, le);
    assert_eq!(info["dims"], serde_json::json!([x, y, z]));
    assert_eq!(info["source_format"], "npy");
    // Fortran order, shape (X, Y, Z), big-endian: the same volume.
    let be: Vec<u8> = want.iter().flat_map(|v| v.to_be_bytes()).collect();
    let p = d.join("f.npy");
    npy(&p, ">u2", true, [x, y, z], &be);
    assert_eq!(convert(&p, &[]).0, le);
    // float32 in C order.
    let f: Vec<u8> = (0..x * y * z)
        .flat_map(|i| (i as f32 * 0.5 - 3.0).to_le_bytes())
        .collect();
    let p = d.join("v.npy");
    npy(&p, "<f4", false, [z, y, x], &f);
    assert_eq!(convert(&p, &[]).0, f);
    // A float64 array is named, not read as something else.
    let p = d.join("d.npy");
    npy(&p, "<f8", false, [z, y, x], &vec![0u8; x * y * z * 8]);
    refused(&p, &d.join("no.store"), &["d.npy", "<f8", "not supported"]);
}

/// A FreeSurfer MGZ: uchar, `frames` frames of 4×3×2, directions x → left, y → superior,
/// z → anterior (a coronal stack).
fn mgz(path: &Path, frames: u8) -> Vec<Vec<u8>> {
    let mut h = Vec::new();
    for v in [1i32, 4, 3, 2, frames as i32, 0, 0] {
        h.extend_from_slice(&v.to_be_bytes());
    }
    h.extend_from_slice(&1i16.to_be_bytes());
    for v in [1f32, 1.0, 2.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0] {
        h.extend_from_slice(&v.to_be_bytes());
    }
    h.resize(284, 0);
    let volumes: Vec<Vec<u8>> = (0..frames)
        .map(|t| (0..24).map(|i| i as u8 + 100 * t).collect())
        .collect();
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(&h).unwrap();
    for v in &volumes {
        e.write_all(v).unwrap();
    }
    fs::write(path, e.finish().unwrap()).unwrap();
    volumes
}

#[test]
fn mgz_volumes_read_with_their_orientation_and_frames() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = d.join("brain.mgz");
    let volumes = mgz(&p, 2);
    let (got, info) = convert(&p, &[]);
    assert_eq!(got, volumes[0]);
    assert_eq!(info["source_format"], "mgh");
    assert_eq!(info["spacing"], serde_json::json!([1.0, 1.0, 2.0]));
    assert_eq!(
        info["orientation"]["right"],
        serde_json::json!([-1.0, 0.0, 0.0]),
        "{info}"
    );
    assert_eq!(
        info["orientation"]["superior"],
        serde_json::json!([0.0, 1.0, 0.0]),
        "{info}"
    );
    let (got, info) = convert(&p, &["--t", "1"]);
    assert_eq!(got, volumes[1]);
    assert_eq!(info["source_picked"], serde_json::json!({"t": 1}), "{info}");
    let o = run(&["convert", s(&p), "-o", s(&d.join("x.store")), "--t", "2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("0..1"));
}

#[test]
fn four_d_nifti_takes_t() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut h = vec![0u8; 352];
    let put = |h: &mut Vec<u8>, o: usize, b: &[u8]| h[o..o + b.len()].copy_from_slice(b);
    put(&mut h, 0, &348i32.to_le_bytes());
    for (i, v) in [4i16, 4, 3, 2, 3, 1, 1, 1].iter().enumerate() {
        put(&mut h, 40 + 2 * i, &v.to_le_bytes());
    }
    put(&mut h, 70, &2i16.to_le_bytes());
    put(&mut h, 72, &8i16.to_le_bytes());
    for i in 0..8 {
        put(&mut h, 76 + 4 * i, &1f32.to_le_bytes());
    }
    put(&mut h, 108, &352f32.to_le_bytes());
    put(&mut h, 344, b"n+1\0");
    let volume = |t: usize| (0..24).map(|i| (i + 50 * t) as u8).collect::<Vec<u8>>();
    for t in 0..3 {
        h.extend(volume(t));
    }
    let p = d.join("fmri.nii");
    fs::write(&p, h).unwrap();
    assert_eq!(convert(&p, &[]).0, volume(0));
    let (got, info) = convert(&p, &["--t", "2"]);
    assert_eq!(got, volume(2));
    assert_eq!(info["source_picked"], serde_json::json!({"t": 2}), "{info}");
}

#[test]
fn formats_not_read_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("x.store");
    // MINC: named, even with dims in the name that would make it a valid raw file.
    let p = d.join("scan_4x4x4_uint8.mnc");
    fs::write(&p, [0u8; 64]).unwrap();
    refused(&p, &out, &["MINC", "not a format pofvol reads"]);
    // One DICOM file, by its name or by its content: pass the folder.
    let mut dcm = vec![0u8; 128];
    dcm.extend_from_slice(b"DICM");
    dcm.resize(512, 0);
    for name in ["IM0001.dcm", "IM0002"] {
        let p = d.join(name);
        fs::write(&p, &dcm).unwrap();
        refused(&p, &out, &[name, "one DICOM file", "pass the folder"]);
    }
}

/// A DICOMDIR: the preamble, the mark, and a file meta group naming the directory class.
fn dicomdir() -> Vec<u8> {
    let mut b = vec![0u8; 128];
    b.extend_from_slice(b"DICM");
    // (0002,0002) UI MediaStorageSOPClassUID, explicit VR little endian.
    let uid = b"1.2.840.10008.1.3.10\0";
    b.extend_from_slice(&[0x02, 0x00, 0x02, 0x00, b'U', b'I']);
    b.extend_from_slice(&(uid.len() as u16).to_le_bytes());
    b.extend_from_slice(uid);
    b.resize(600, 0);
    b
}

#[test]
fn a_dicomdir_is_set_aside_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A disc's top folder: its index and a subfolder of images.
    let disc = d.join("disc");
    fs::create_dir_all(disc.join("IMAGES")).unwrap();
    fs::write(disc.join("DICOMDIR-bigEnd"), dicomdir()).unwrap();
    refused(
        &disc,
        &d.join("x.store"),
        &["DICOMDIR", "pass the folder", "IMAGES"],
    );
    // Beside a real series, it is skipped and the series converts.
    let Some(series) = common::shared_data("formats/headsq_dicom") else {
        return;
    };
    let copy = d.join("series");
    fs::create_dir(&copy).unwrap();
    for e in fs::read_dir(&series).unwrap() {
        let e = e.unwrap();
        fs::copy(e.path(), copy.join(e.file_name())).unwrap();
    }
    fs::write(copy.join("DICOMDIR"), dicomdir()).unwrap();
    fs::write(copy.join("INDEX"), dicomdir()).unwrap();
    let (_, info) = convert(&copy, &[]);
    assert_eq!(info["dims"], serde_json::json!([64, 64, 93]));
}
