//! OME-Zarr, TIFF and DICOM input: each converts to a store whose exported voxels
//! equal the source's and whose spacing is the source's; hostile variants exit 2 with one
//! line naming the file and leave nothing under the output name.
//!
//! The shared fixtures (`../shared/data/formats`, written by ome-zarr-py, tifffile, pydicom)
//! are checked against their raw volumes. The tiny fixtures in `tests/data/formats` (written
//! by zarr-python, tifffile, pydicom: `make.py` there) cover the other layouts; their voxels
//! are a formula of position (`expected`). Everything runs through the real binary.

mod common;

use common::binary::run;

use pofvol_bricks::{open_source, SourceOverrides};
use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/formats")
        .join(name)
}

/// Converts `input` (with `flags`) and exports it; returns the voxels and the spacing.
fn convert_export(dir: &Path, input: &Path, flags: &[&str]) -> (Vec<u8>, [f64; 3], String) {
    let store = dir.join("out.store");
    let raw = dir.join("out.raw");
    let _ = fs::remove_file(&store);
    let mut args: Vec<&OsStr> = vec!["convert".as_ref(), input.as_os_str(), "-o".as_ref()];
    args.push(store.as_os_str());
    args.extend(flags.iter().map(|f| OsStr::new(*f)));
    let out = run(&args);
    assert!(
        out.status.success(),
        "convert {} {flags:?} failed: {}",
        input.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let out = run(&[
        "export".as_ref(),
        store.as_os_str(),
        "-o".as_ref(),
        raw.as_os_str(),
    ]);
    assert!(out.status.success());
    let info = run(&["info".as_ref(), store.as_os_str(), "--json".as_ref()]);
    let json: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let sp = json["spacing"].as_array().unwrap();
    let spacing = [0, 1, 2].map(|i| sp[i].as_f64().unwrap());
    let dtype = json["dtype"].as_str().unwrap().to_string();
    (fs::read(&raw).unwrap(), spacing, dtype)
}

/// Must fail the contract's way: exit 2, one stderr line mentioning every word of `mention`
/// (case-insensitive), no panic, nothing under `-o`.
fn convert_fails(dir: &Path, input: &Path, flags: &[&str], mention: &[&str]) -> String {
    let store = dir.join("bad.store");
    let mut args: Vec<&OsStr> = vec!["convert".as_ref(), input.as_os_str(), "-o".as_ref()];
    args.push(store.as_os_str());
    args.extend(flags.iter().map(|f| OsStr::new(*f)));
    let out = run(&args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{input:?} {flags:?}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(!stderr.contains("panick"), "{stderr}");
    let lower = stderr.to_lowercase();
    for m in mention {
        assert!(lower.contains(&m.to_lowercase()), "'{m}' not in: {stderr}");
    }
    assert!(!store.exists(), "a failed convert left {}", store.display());
    let leftovers: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("bad.store"))
        .collect();
    assert!(leftovers.is_empty(), "temp files left: {leftovers:?}");
    stderr
}

/// Voxel types of the tiny fixtures.
#[derive(Clone, Copy)]
enum T {
    U8,
    U16,
    I16,
    F32,
}

/// The tiny fixtures' voxels (make.py `volume`): 13 × 11 × 9, little-endian.
fn expected(t: T, time: u64, c: u64) -> Vec<u8> {
    let mut out = Vec::new();
    for z in 0..9u64 {
        for y in 0..11u64 {
            for x in 0..13u64 {
                let v = (x + 3 * y + 7 * z + 11 * time + 17 * c) % 251;
                match t {
                    T::U8 => out.push(v as u8),
                    T::U16 => out.extend((v as u16 * 250 + 3).to_le_bytes()),
                    T::I16 => out.extend((v as i16 * 130 - 16000).to_le_bytes()),
                    T::F32 => out.extend((v as f32 * 0.25 - 20.0).to_le_bytes()),
                }
            }
        }
    }
    out
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
}

// ---------------------------------------------------------------------------------------
// The shared fixtures, voxel for voxel against their raw volumes
// ---------------------------------------------------------------------------------------

#[test]
fn shared_ome_zarr_equals_its_raw_volume() {
    let (Some(zarr), Some(raw)) = (
        common::shared_data("formats/cthead.ome.zarr"),
        common::shared_data("cthead_256x256x113_uint16.raw"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (voxels, spacing, dtype) = convert_export(dir.path(), &zarr, &["--brick", "32"]);
    assert_eq!(dtype, "u16");
    assert!(
        voxels == fs::read(raw).unwrap(),
        "voxels differ from the raw"
    );
    assert!(close(spacing, [1.0, 1.0, 2.0]), "{spacing:?}");
    let src = open_source(&zarr, &SourceOverrides::default()).unwrap();
    assert_eq!(src.format().name(), "zarr");
    let levels = src.levels();
    assert_eq!(levels.len(), 3);
    assert_eq!(levels[1].dims, [128, 128, 56]);
    assert_eq!(levels[2].dims, [64, 64, 28]);
    // ome-zarr-py rounds 113 / 2 down; pofvol's level 1 is ⌈113/2⌉ = 57 deep.
    assert!(!levels[1].halves);
    assert!((levels[1].spacing[2] - 4.035714285714286).abs() < 1e-12);
    assert!((levels[2].origin[0] - 1.5).abs() < 1e-12);
}

#[test]
fn shared_tiff_folder_equals_its_raw_volume() {
    let (Some(tiff), Some(raw)) = (
        common::shared_data("formats/tooth_tiff"),
        common::shared_data("tooth_103x94x161_uint16.raw"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (voxels, spacing, dtype) = convert_export(dir.path(), &tiff, &[]);
    assert_eq!(dtype, "u16");
    assert!(
        voxels == fs::read(raw).unwrap(),
        "voxels differ from the raw"
    );
    assert!(close(spacing, [1.0, 1.0, 1.0]), "{spacing:?}");
}

#[test]
fn shared_dicom_series_equals_its_raw_volume_in_hu() {
    let (Some(dicom), Some(raw)) = (
        common::shared_data("formats/headsq_dicom"),
        common::shared_data("headsq_64x64x93_uint16.raw"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (voxels, spacing, dtype) = convert_export(dir.path(), &dicom, &[]);
    assert_eq!(dtype, "i16");
    let hu: Vec<u8> = fs::read(raw)
        .unwrap()
        .chunks_exact(2)
        .flat_map(|b| ((u16::from_le_bytes([b[0], b[1]]) as i32 - 1024) as i16).to_le_bytes())
        .collect();
    assert!(voxels == hu, "voxels differ from raw - 1024");
    assert!(close(spacing, [3.2, 3.2, 1.5]), "{spacing:?}");
}

/// The series' ImageOrientationPatient (1 0 0 0 1 0: i towards the patient's left, j towards
/// the back, in DICOM's LPS) reaches the store's orientation in RAS terms, so named views work.
#[test]
fn dicom_orientation_gives_named_views() {
    let Some(dicom) = common::shared_data("formats/headsq_dicom") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("h.store");
    let out = run(&[
        "convert".as_ref(),
        dicom.as_os_str(),
        "-o".as_ref(),
        store.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info = run(&["info".as_ref(), store.as_os_str(), "--json".as_ref()]);
    let json: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let axis = |name: &str| {
        let v = json["orientation"][name]
            .as_array()
            .unwrap_or_else(|| panic!("no orientation.{name} in {json}"));
        [0, 1, 2].map(|i| v[i].as_f64().unwrap())
    };
    assert!(
        close(axis("right"), [-1.0, 0.0, 0.0]),
        "{:?}",
        axis("right")
    );
    assert!(
        close(axis("anterior"), [0.0, -1.0, 0.0]),
        "{:?}",
        axis("anterior")
    );
    assert!(
        close(axis("superior"), [0.0, 0.0, 1.0]),
        "{:?}",
        axis("superior")
    );
    let tf = common::repo_root().join("tf/headsq.json");
    let png = dir.path().join("a.png");
    let out = run(&[
        "render".as_ref(),
        store.as_os_str(),
        "--tf".as_ref(),
        tf.as_os_str(),
        "--view".as_ref(),
        "anterior".as_ref(),
        "--size".as_ref(),
        "32x32".as_ref(),
        "-o".as_ref(),
        png.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(png.exists());
}

// ---------------------------------------------------------------------------------------
// Other layouts: Zarr v2/v3, blosc/gzip/zstd/sharding, t and c axes
// ---------------------------------------------------------------------------------------

#[test]
fn zarr_v2_blosc_with_t_and_c_axes() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("v2_blosc_tczyx.ome.zarr");
    for (t, c) in [(0, 0), (1, 2)] {
        let (ts, cs) = (t.to_string(), c.to_string());
        let (voxels, spacing, dtype) = convert_export(
            dir.path(),
            &input,
            &["--t", &ts, "--c", &cs, "--brick", "4"],
        );
        assert_eq!(dtype, "u8");
        assert!(voxels == expected(T::U8, t, c), "t {t} c {c}");
        // Level scale times the multiscale's scale.
        assert!(close(spacing, [0.5, 1.0, 5.0]), "{spacing:?}");
    }
    let over = SourceOverrides {
        t: Some(1),
        c: Some(2),
        ..SourceOverrides::default()
    };
    let src = open_source(&input, &over).unwrap();
    // Translation, then the multiscale's scale.
    assert!(close(src.origin(), [6.0, -8.0, 20.0]), "{:?}", src.origin());
    assert_eq!(src.axes().unwrap().to_string(), "t,c,z,y,x (t=1, c=2)");
    let l = src.levels();
    assert_eq!(l[1].dims, [7, 6, 5]);
    assert!(l[1].halves);
    assert!(close(l[1].spacing, [1.0, 2.0, 10.0]));

    convert_fails(
        dir.path(),
        &input,
        &["--t", "2"],
        &["--t 2", "out of range", "2 time"],
    );
    convert_fails(
        dir.path(),
        &input,
        &["--c", "3"],
        &["--c 3", "out of range"],
    );
}

/// Level `l` of the store at `path`, assembled from its bricks (X fastest).
fn level_voxels(path: &Path, l: usize) -> (Vec<u8>, [u64; 3]) {
    let store = pofvol_bricks::Store::open(path).unwrap();
    let level = store.level(l).unwrap();
    let g = *level.grid();
    let s = store.header().dtype.size();
    let (p, a, b) = (g.padded(), g.apron as u64, g.brick as u64);
    let d = g.dims;
    let mut out = vec![0u8; (d[0] * d[1] * d[2]) as usize * s];
    let mut buf = Vec::new();
    for id in 0..g.len() as u32 {
        store.read_brick_bytes(l, id, &mut buf).unwrap();
        let o = g.origin(g.coords(id));
        for z in o[2]..(o[2] + b).min(d[2]) {
            for y in o[1]..(o[1] + b).min(d[1]) {
                for x in o[0]..(o[0] + b).min(d[0]) {
                    let (lx, ly, lz) = ((x - o[0] + a) as usize, (y - o[1] + a), (z - o[2] + a));
                    let src = ((lz as usize * p + ly as usize) * p + lx) * s;
                    let dst = (((z * d[1] + y) * d[0]) + x) as usize * s;
                    out[dst..dst + s].copy_from_slice(&buf[src..src + s]);
                }
            }
        }
    }
    (out, d)
}

/// pofvol's own halving of a u8 volume of `d` (bricks/FORMAT.md "Levels").
fn halve_u8(v: &[u8], d: [u64; 3]) -> Vec<u8> {
    let h = d.map(|n| n.div_ceil(2));
    let at = |x: u64, y: u64, z: u64| {
        let c = |i: u64, n: u64| i.min(n - 1);
        v[((c(z, d[2]) * d[1] + c(y, d[1])) * d[0] + c(x, d[0])) as usize] as u32
    };
    let mut out = Vec::new();
    for z in 0..h[2] {
        for y in 0..h[1] {
            for x in 0..h[0] {
                let mut s = 0;
                for (i, j, k) in (0..8).map(|n| (n & 1, (n >> 1) & 1, n >> 2)) {
                    s += at(2 * x + i, 2 * y + j, 2 * z + k);
                }
                out.push(((s + 4) / 8) as u8);
            }
        }
    }
    out
}

/// Every other voxel of a u8 volume of `d`: what the fixture's stored level 1 holds.
fn subsample_u8(v: &[u8], d: [u64; 3]) -> Vec<u8> {
    let mut out = Vec::new();
    for z in (0..d[2]).step_by(2) {
        for y in (0..d[1]).step_by(2) {
            for x in (0..d[0]).step_by(2) {
                out.push(v[((z * d[1] + y) * d[0] + x) as usize]);
            }
        }
    }
    out
}

#[test]
fn zarr_stored_levels_become_pyramid_levels_when_they_follow_the_rule() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("v2_blosc_tczyx.ome.zarr");
    let store = dir.path().join("s.store");
    let level0 = expected(T::U8, 1, 2);
    let d0 = [13, 11, 9];
    let convert = |input: &Path| {
        let _ = fs::remove_file(&store);
        let out = run(&[
            "convert".as_ref(),
            input.as_os_str(),
            "-o".as_ref(),
            store.as_os_str(),
            "--t".as_ref(),
            "1".as_ref(),
            "--c".as_ref(),
            "2".as_ref(),
            "--brick".as_ref(),
            "4".as_ref(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).into_owned()
    };

    // Level "1" is 7x6x5 = ⌈13x11x9 / 2⌉ at twice the scale: it is the store's level 1
    // (every other voxel, not the mean), and level 2 is halved from it.
    let said = convert(&input);
    assert_eq!(said.lines().count(), 1, "{said}");
    assert!(
        said.contains("level 1 is the stored level 1; level 2 built by halving 1"),
        "{said}"
    );
    let (l0, _) = level_voxels(&store, 0);
    assert!(l0 == level0);
    let (l1, d1) = level_voxels(&store, 1);
    assert_eq!(d1, [7, 6, 5]);
    let stored = subsample_u8(&level0, d0);
    assert!(
        stored != halve_u8(&level0, d0),
        "the fixture must tell the two apart"
    );
    assert!(l1 == stored, "level 1 is not the stored level");
    let (l2, d2) = level_voxels(&store, 2);
    assert_eq!(d2, [4, 3, 3]);
    assert!(
        l2 == halve_u8(&stored, d1),
        "level 2 is not halved from the stored level"
    );
    let info = run(&["info".as_ref(), store.as_os_str(), "--json".as_ref()]);
    let j: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(j["source_levels"], serde_json::json!(["0", "1"]));
    assert_eq!(
        j["source_axes"],
        serde_json::json!(["t", "c", "z", "y", "x"])
    );
    assert_eq!(j["source_picked"], serde_json::json!({"t": 1, "c": 2}));
    assert_eq!(j["source_origin"], serde_json::json!([6.0, -8.0, 20.0]));
    let text = run(&["info".as_ref(), store.as_os_str()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("source      axes t,c,z,y,x (t=1, c=2), origin 6 -8 20; levels 0, 1 are store levels 0..1"),
        "{text}"
    );

    // The same level rounded down on z (4 = ⌊9/2⌋), or at another scale: the pyramid is
    // built from level 0, and the message says why.
    for (what, edit, why) in [
        (
            "shape",
            Box::new(|v: &mut serde_json::Value| v["shape"][2] = 4.into())
                as Box<dyn Fn(&mut serde_json::Value)>,
            "stored level 1 is 7x6x4, halving 0 gives 7x6x5",
        ),
        (
            "scale",
            Box::new(|v: &mut serde_json::Value| {
                v["multiscales"][0]["datasets"][1]["coordinateTransformations"][0]["scale"][2] =
                    7.5.into()
            }),
            "stored level 1 has spacing 1 2 15, not twice 0's 0.5 1 5",
        ),
    ] {
        let copy = dir.path().join(format!("{what}.ome.zarr"));
        copy_tree(&input, &copy);
        let file = if what == "shape" {
            copy.join("1/.zarray")
        } else {
            copy.join(".zattrs")
        };
        edit_json(&file, edit);
        let said = convert(&copy);
        assert!(
            said.contains("levels 1..2 built by halving 0"),
            "{what}: {said}"
        );
        assert!(said.contains(why), "{what}: {said}");
        let (l1, _) = level_voxels(&store, 1);
        assert!(l1 == halve_u8(&level0, d0), "{what}: level 1 is not built");
        let info = run(&["info".as_ref(), store.as_os_str(), "--json".as_ref()]);
        let j: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
        assert_eq!(j["source_levels"], serde_json::json!(["0"]), "{what}");
    }

    // A truncated chunk of the stored level is an error naming that level's array.
    let copy = dir.path().join("cut.ome.zarr");
    copy_tree(&input, &copy);
    truncate(&copy.join("1/1.2.0.0.0"), 0.5);
    convert_fails(
        dir.path(),
        &copy,
        &["--t", "1", "--c", "2", "--brick", "4"],
        &["cut.ome.zarr/1", "cannot read the chunks"],
    );
}

#[test]
fn zarr_v2_gzip_big_endian_i16() {
    let dir = tempfile::tempdir().unwrap();
    let (voxels, spacing, dtype) = convert_export(
        dir.path(),
        &fixture("v2_gzip_i16.ome.zarr"),
        &["--brick", "8"],
    );
    assert_eq!(dtype, "i16");
    assert!(voxels == expected(T::I16, 0, 0));
    assert!(close(spacing, [1.0, 2.0, 3.0]), "{spacing:?}");
}

#[test]
fn zarr_v3_sharded_f32_channel() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("v3_sharded_f32.ome.zarr");
    let (voxels, spacing, dtype) = convert_export(dir.path(), &input, &["--c", "1"]);
    assert_eq!(dtype, "f32");
    assert!(voxels == expected(T::F32, 0, 1));
    assert!(close(spacing, [0.5, 0.5, 0.75]), "{spacing:?}");
    convert_fails(
        dir.path(),
        &input,
        &["--t", "1"],
        &["--t 1", "no such axis"],
    );

    // An axis that is neither spatial nor t nor c cannot be picked from.
    let renamed = dir.path().join("q.ome.zarr");
    copy_tree(&input, &renamed);
    edit_json(&renamed.join("zarr.json"), |v| {
        v["attributes"]["ome"]["multiscales"][0]["axes"][0] = serde_json::json!({"name": "q"})
    });
    convert_fails(dir.path(), &renamed, &[], &["axis 'q' has 2 entries"]);
}

#[test]
fn zarr_v3_blosc_u16() {
    let dir = tempfile::tempdir().unwrap();
    let (voxels, _, dtype) = convert_export(
        dir.path(),
        &fixture("v3_blosc_u16.ome.zarr"),
        &["--brick", "2"],
    );
    assert_eq!(dtype, "u16");
    assert!(voxels == expected(T::U16, 0, 0));
}

// ---------------------------------------------------------------------------------------
// Other layouts: multi-page, BigTIFF, tiles, ImageJ spacing, natural order
// ---------------------------------------------------------------------------------------

#[test]
fn tiff_layouts() {
    let dir = tempfile::tempdir().unwrap();
    for (name, t, spacing) in [
        ("pages_u8_lzw.tif", T::U8, [1.0, 1.0, 1.0]),
        ("bigtiff_f32_tiled.tif", T::F32, [1.0, 1.0, 1.0]),
        ("imagej_u16.tif", T::U16, [0.4, 0.6, 1.75]),
        ("slices_i16", T::I16, [1.0, 1.0, 1.0]),
    ] {
        let (voxels, got, _) = convert_export(dir.path(), &fixture(name), &["--brick", "4"]);
        assert!(voxels == expected(t, 0, 0), "{name}");
        assert!(close(got, spacing), "{name}: {got:?}");
    }
    // --spacing overrides what the file says.
    let (_, got, _) = convert_export(
        dir.path(),
        &fixture("imagej_u16.tif"),
        &["--spacing", "2", "3", "4"],
    );
    assert!(close(got, [2.0, 3.0, 4.0]));
}

// ---------------------------------------------------------------------------------------
// DICOM: several series, oblique orientation, rescale to i16 and f32
// ---------------------------------------------------------------------------------------

/// The two series of `dicom_two_series` (make.py `dicoms`): 7 × 5 × 6.
fn dicom_expected(series_b: bool) -> Vec<u8> {
    let mut out = Vec::new();
    for z in 0..6i64 {
        for y in 0..5i64 {
            for x in 0..7i64 {
                if series_b {
                    let b = (x * 37 - y * 50 + z * 90).rem_euclid(2048) - 1024;
                    out.extend((b as f32 * 0.5 + 10.0).to_le_bytes());
                } else {
                    let a = (x * 100 + y * 10 + z * 300) % 4096;
                    out.extend(((a - 1024) as i16).to_le_bytes());
                }
            }
        }
    }
    out
}

const SERIES_A: &str = "1.2.826.0.1.3680043.8.498.1";
const SERIES_B: &str = "1.2.826.0.1.3680043.8.498.2";

#[test]
fn dicom_series_are_picked_ordered_and_rescaled() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("dicom_two_series");
    convert_fails(
        dir.path(),
        &input,
        &[],
        &["2 series", "--series", SERIES_A, SERIES_B],
    );
    convert_fails(
        dir.path(),
        &input,
        &["--series", "1.2.3"],
        &["no series 1.2.3", SERIES_A],
    );

    let (voxels, spacing, dtype) = convert_export(dir.path(), &input, &["--series", SERIES_A]);
    assert_eq!(dtype, "i16");
    assert!(voxels == dicom_expected(false));
    // PixelSpacing (row, column) = (0.9, 0.7); positions 2.5 apart; SliceThickness says 99.
    assert!(close(spacing, [0.7, 0.9, 2.5]), "{spacing:?}");

    let (voxels, spacing, dtype) = convert_export(dir.path(), &input, &["--series", SERIES_B]);
    assert_eq!(dtype, "f32");
    assert!(voxels == dicom_expected(true));
    assert!(close(spacing, [1.0, 1.0, 1.25]), "{spacing:?}");
}

/// A copy of series A alone, for cutting up.
fn series_a_copy(dir: &Path) -> PathBuf {
    let d = dir.join("series_a");
    fs::create_dir_all(&d).unwrap();
    for e in fs::read_dir(fixture("dicom_two_series")).unwrap() {
        let e = e.unwrap();
        if e.file_name().to_string_lossy().starts_with('A') {
            fs::copy(e.path(), d.join(e.file_name())).unwrap();
        }
    }
    d
}

#[test]
fn dicom_missing_or_doubled_slices_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let series = series_a_copy(dir.path());
    // Removing an end slice leaves an even series; removing an inner one leaves a gap.
    let names: Vec<PathBuf> = fs::read_dir(&series)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let (mut even, mut gap) = (0, 0);
    for f in &names {
        let bytes = fs::read(f).unwrap();
        fs::remove_file(f).unwrap();
        let out = run(&[
            "convert".as_ref(),
            series.as_os_str(),
            "-o".as_ref(),
            dir.path().join("cut.store").as_os_str(),
        ]);
        let _ = fs::remove_file(dir.path().join("cut.store"));
        if out.status.success() {
            even += 1;
        } else {
            let e = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2));
            assert!(
                e.contains("uneven slices") && e.contains("5.0000 mm"),
                "{e}"
            );
            gap += 1;
        }
        fs::write(f, bytes).unwrap();
    }
    assert_eq!((even, gap), (2, 4));

    fs::copy(&names[0], series.join("Z_copy.dcm")).unwrap();
    convert_fails(dir.path(), &series, &[], &["same position", "Z_copy.dcm"]);
}

// ---------------------------------------------------------------------------------------
// Hostile inputs
// ---------------------------------------------------------------------------------------

fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            fs::copy(e.path(), &target).unwrap();
        }
    }
}

fn truncate(path: &Path, keep_fraction: f64) {
    let bytes = fs::read(path).unwrap();
    fs::write(
        path,
        &bytes[..(bytes.len() as f64 * keep_fraction) as usize],
    )
    .unwrap();
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(path).unwrap()).unwrap();
    edit(&mut v);
    fs::write(path, serde_json::to_vec(&v).unwrap()).unwrap();
}

#[test]
fn hostile_zarr() {
    let dir = tempfile::tempdir().unwrap();
    let zarr = dir.path().join("h.ome.zarr");
    copy_tree(&fixture("v3_blosc_u16.ome.zarr"), &zarr);
    let meta = zarr.join("0/zarr.json");
    let original = fs::read(&meta).unwrap();

    // A truncated chunk.
    let chunk = zarr.join("0/c/1/1/0");
    let chunk_bytes = fs::read(&chunk).unwrap();
    truncate(&chunk, 0.5);
    convert_fails(
        dir.path(),
        &zarr,
        &[],
        &["h.ome.zarr", "cannot read the chunks"],
    );
    fs::write(&chunk, &chunk_bytes).unwrap();

    // Lying metadata: chunks of u16 declared as f32 decode to the wrong size.
    edit_json(&meta, |v| v["data_type"] = "float32".into());
    convert_fails(dir.path(), &zarr, &[], &["h.ome.zarr"]);
    fs::write(&meta, &original).unwrap();

    // Huge declared dims: refused before anything is allocated or read.
    edit_json(&meta, |v| {
        v["shape"] = serde_json::json!([9, 1_000_000, 1_000_000])
    });
    convert_fails(dir.path(), &zarr, &[], &["h.ome.zarr", "plane"]);
    edit_json(&meta, |v| {
        v["shape"] = serde_json::json!([1u64 << 50, 1u64 << 50, 1u64 << 50])
    });
    convert_fails(dir.path(), &zarr, &[], &["h.ome.zarr"]);
    fs::write(&meta, &original).unwrap();

    // Malformed metadata.
    fs::write(&meta, b"{ not json").unwrap();
    convert_fails(dir.path(), &zarr, &[], &["h.ome.zarr"]);
    fs::write(&meta, &original).unwrap();
    edit_json(&zarr.join("zarr.json"), |v| {
        v["attributes"]["ome"]["multiscales"][0]["axes"] = serde_json::json!([{"name": "q"}])
    });
    convert_fails(dir.path(), &zarr, &[], &["h.ome.zarr", "axes"]);

    // A group that is not an image.
    fs::write(
        zarr.join("zarr.json"),
        br#"{"zarr_format": 3, "node_type": "group", "attributes": {}}"#,
    )
    .unwrap();
    convert_fails(dir.path(), &zarr, &[], &["multiscales"]);
}

/// A minimal uncompressed little-endian TIFF of one 16-bit page whose header may lie:
/// `width` × `height` declared, `data` stored.
fn tiny_tiff(width: u32, height: u32, data: &[u8]) -> Vec<u8> {
    let entries: [(u16, u16, u32, u32); 8] = [
        (256, 4, 1, width),             // ImageWidth, LONG
        (257, 4, 1, height),            // ImageLength
        (258, 3, 1, 16),                // BitsPerSample
        (259, 3, 1, 1),                 // Compression: none
        (262, 3, 1, 1),                 // Photometric: black is zero
        (273, 4, 1, 8),                 // StripOffsets: right after the 8-byte header
        (278, 4, 1, height),            // RowsPerStrip
        (279, 4, 1, data.len() as u32), // StripByteCounts
    ];
    let mut out = b"II*\0".to_vec();
    out.extend((8 + data.len() as u32).to_le_bytes());
    out.extend(data);
    out.extend((entries.len() as u16).to_le_bytes());
    for (tag, kind, count, value) in entries {
        out.extend(tag.to_le_bytes());
        out.extend(kind.to_le_bytes());
        out.extend(count.to_le_bytes());
        if kind == 3 {
            out.extend((value as u16).to_le_bytes());
            out.extend([0, 0]);
        } else {
            out.extend(value.to_le_bytes());
        }
    }
    out.extend(0u32.to_le_bytes());
    out
}

#[test]
fn hostile_tiff() {
    let dir = tempfile::tempdir().unwrap();

    // The hand-made TIFF is read right when it does not lie.
    let good = dir.path().join("good.tif");
    let data: Vec<u8> = (0..6u16 * 4)
        .flat_map(|v| (v * 1000).to_le_bytes())
        .collect();
    fs::write(&good, tiny_tiff(6, 4, &data)).unwrap();
    let (voxels, _, dtype) = convert_export(dir.path(), &good, &["--brick", "2"]);
    assert_eq!((voxels, dtype.as_str()), (data.clone(), "u16"));

    // Huge declared dimensions with a few bytes of data.
    let huge = dir.path().join("huge.tif");
    fs::write(&huge, tiny_tiff(1 << 20, 1 << 20, &data)).unwrap();
    convert_fails(dir.path(), &huge, &[], &["huge.tif"]);

    // Declares more pixels than its strip holds.
    let short = dir.path().join("short.tif");
    fs::write(&short, tiny_tiff(60, 40, &data)).unwrap();
    convert_fails(dir.path(), &short, &[], &["short.tif"]);

    // A truncated multi-page file.
    let pages = dir.path().join("pages.tif");
    fs::copy(fixture("pages_u8_lzw.tif"), &pages).unwrap();
    truncate(&pages, 0.6);
    convert_fails(dir.path(), &pages, &[], &["pages.tif"]);

    // Not a TIFF at all.
    let text = dir.path().join("text.tif");
    fs::write(&text, b"hello, this is not a tiff").unwrap();
    convert_fails(dir.path(), &text, &[], &["text.tif", "TIFF"]);

    // A folder whose slices disagree, or one of which is truncated: the slice is named.
    let folder = dir.path().join("slices");
    copy_tree(&fixture("slices_i16"), &folder);
    let slice = folder.join("img_20.tiff");
    let original = fs::read(&slice).unwrap();
    fs::write(&slice, tiny_tiff(6, 4, &data)).unwrap();
    convert_fails(
        dir.path(),
        &folder,
        &[],
        &["img_20.tiff", "unlike the first"],
    );
    fs::write(&slice, &original).unwrap();
    truncate(&slice, 0.5);
    convert_fails(dir.path(), &folder, &[], &["img_20.tiff"]);

    // Flags for other formats.
    convert_fails(dir.path(), &good, &["--t", "1"], &["--t", "OME-Zarr"]);
    convert_fails(
        dir.path(),
        &good,
        &["--series", "1.2"],
        &["--series", "DICOM"],
    );
}

#[test]
fn hostile_dicom() {
    let dir = tempfile::tempdir().unwrap();
    let series = series_a_copy(dir.path());
    let victim = series.join("A002.dcm");
    let original = fs::read(&victim).unwrap();

    // Truncated in the pixel data, and in the header.
    truncate(&victim, 0.8);
    convert_fails(dir.path(), &series, &[], &["A002.dcm"]);
    fs::write(&victim, &original[..200]).unwrap();
    convert_fails(dir.path(), &series, &[], &["A002.dcm"]);

    // Lying Rows: the header claims more pixels than the data holds. Rows is (0028,0010)
    // US, explicit VR: tag, "US", length 2, value.
    let mut lying = original.clone();
    let at = find(&lying, &[0x28, 0x00, 0x10, 0x00, b'U', b'S', 2, 0]).unwrap() + 8;
    lying[at..at + 2].copy_from_slice(&60000u16.to_le_bytes());
    fs::write(&victim, &lying).unwrap();
    convert_fails(dir.path(), &series, &[], &["A002.dcm"]);

    // Huge declared dims in every file (so the slices agree): refused at the header,
    // before a slab of 65535² pixels is allocated.
    fs::write(&victim, &original).unwrap();
    for f in fs::read_dir(&series).unwrap() {
        let p = f.unwrap().path();
        let mut b = fs::read(&p).unwrap();
        for tag in [0x10u8, 0x11] {
            let at = find(&b, &[0x28, 0x00, tag, 0x00, b'U', b'S', 2, 0]).unwrap() + 8;
            b[at..at + 2].copy_from_slice(&65535u16.to_le_bytes());
        }
        fs::write(&p, &b).unwrap();
    }
    convert_fails(
        dir.path(),
        &series,
        &[],
        &["A00", "65535x65535", "more than"],
    );

    // An empty folder.
    let empty = dir.path().join("empty");
    fs::create_dir(&empty).unwrap();
    convert_fails(dir.path(), &empty, &[], &["empty", "no DICOM"]);
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}
