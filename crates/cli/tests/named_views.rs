//! Named views (`render --view`) show the patient as a radiologist expects whatever the
//! NIfTI affine: one head phantom written as RAS and as LAS (the same patient, its voxels
//! stored with i running the other way) gives its left, front and top markers on the image
//! sides the convention says, for all six views, through the real binary.

mod common;

use common::binary::{ok, read_pfm, s, write_nifti_u8};
use std::path::Path;

const N: usize = 24;

/// Marker values, each its own TF basis and colour: patient's left red, front (anterior)
/// green, top (superior) blue.
const LEFT: u8 = 240;
const FRONT: u8 = 160;
const TOP: u8 = 80;

/// The phantom in RAS voxel order (i towards the patient's right, j front, k top): a faint
/// head ball and three opaque markers near its left side, front and top.
fn ras_voxels() -> Vec<u8> {
    let c = (N as f64 - 1.0) / 2.0;
    let mut v = vec![0u8; N * N * N];
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let near = |x: f64, y: f64, z: f64, r: f64| {
                    (i as f64 - x).powi(2) + (j as f64 - y).powi(2) + (k as f64 - z).powi(2) < r * r
                };
                let mut val = 0;
                if near(c, c, c, 10.0) {
                    val = 30;
                }
                if near(3.5, c, c, 3.0) {
                    val = LEFT;
                }
                if near(c, N as f64 - 4.5, c, 3.0) {
                    val = FRONT;
                }
                if near(c, c, N as f64 - 4.5, 3.0) {
                    val = TOP;
                }
                v[(k * N + j) * N + i] = val;
            }
        }
    }
    v
}

/// The same voxels stored with i running towards the patient's left.
fn las_voxels(ras: &[u8]) -> Vec<u8> {
    let mut v = vec![0u8; ras.len()];
    for row in 0..N * N {
        for i in 0..N {
            v[row * N + i] = ras[row * N + (N - 1 - i)];
        }
    }
    v
}

/// The markers' TF: narrow peaks, so the interpolated edge of one marker barely shows in
/// another's colour; the head ball stays transparent.
const TF: &str = r#"{ "bases": [
    { "name": "left", "opacity": [[220, 0.0], [240, 0.9], [255, 0.9]],
      "color": [[220, 1.0, 0.0, 0.0], [255, 1.0, 0.0, 0.0]] },
    { "name": "front", "opacity": [[150, 0.0], [160, 0.9], [170, 0.0]],
      "color": [[150, 0.0, 1.0, 0.0], [170, 0.0, 1.0, 0.0]] },
    { "name": "top", "opacity": [[70, 0.0], [80, 0.9], [90, 0.0]],
      "color": [[70, 0.0, 0.0, 1.0], [90, 0.0, 0.0, 1.0]] } ] }"#;

/// Where a colour channel's light sits in an image, relative to its centre: (x, y) with
/// x > 0 towards the image's right and y > 0 towards its top, in pixels; `None` if unseen.
/// Only pixels where the channel is at least half its brightest and dominates count: a ray
/// through one marker's edge passes the values of the others (a faint tinge, which would
/// pull their centroids).
fn offset(w: usize, h: usize, px: &[[f32; 3]], channel: usize) -> Option<(f64, f64)> {
    let peak = px.iter().map(|p| p[channel]).fold(0.0f32, f32::max);
    let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
    for (n, p) in px.iter().enumerate() {
        let others = (0..3).filter(|&c| c != channel).map(|c| p[c]);
        let m = if others.fold(0.0f32, f32::max) < p[channel] && p[channel] >= 0.5 * peak {
            p[channel] as f64
        } else {
            0.0
        };
        sx += m * ((n % w) as f64 + 0.5);
        sy += m * ((n / w) as f64 + 0.5);
        sw += m;
    }
    (sw > 1e-3).then(|| (sx / sw - w as f64 / 2.0, h as f64 / 2.0 - sy / sw))
}

/// The side a marker must land on: the sign of x (or y) and which coordinate.
#[derive(Clone, Copy, Debug)]
enum Side {
    Right,
    Left,
    Up,
}

/// Each named view and the convention: (view, [(channel, side)]).
const EXPECTED: [(&str, &[(usize, Side)]); 6] = [
    // Facing the patient: their left on the viewer's right, head up.
    ("anterior", &[(0, Side::Right), (2, Side::Up)]),
    // From behind: their left on the viewer's left.
    ("posterior", &[(0, Side::Left), (2, Side::Up)]),
    // From the patient's left side: the face on the viewer's left.
    ("left", &[(1, Side::Left), (2, Side::Up)]),
    // From the patient's right side: the face on the viewer's right.
    ("right", &[(1, Side::Right), (2, Side::Up)]),
    // From above, face up: the patient's left on the viewer's left.
    ("superior", &[(0, Side::Left), (1, Side::Up)]),
    // From the feet (radiological axial), face up: the patient's left on the viewer's right.
    ("inferior", &[(0, Side::Right), (1, Side::Up)]),
];

fn render(dir: &Path, store: &Path, tf: &Path, view: &str) -> (usize, usize, Vec<[f32; 3]>) {
    let out = dir.join(format!(
        "{}-{view}.pfm",
        store.file_stem().unwrap().to_str().unwrap()
    ));
    ok(&[
        "render",
        s(store),
        "--tf",
        s(tf),
        "--view",
        view,
        "--size",
        "32x32",
        "--cull",
        "none",
        "-o",
        s(&out),
    ]);
    read_pfm(&out)
}

#[test]
fn named_views_put_the_patient_the_same_way_round_for_ras_and_las() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ras = ras_voxels();
    let far = (N - 1) as f32;
    let files = [
        (
            "ras",
            ras.clone(),
            [
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
        ),
        // i towards the left: x_RAS = (N − 1) − i, the determinant negative.
        (
            "las",
            las_voxels(&ras),
            [
                [-1.0, 0.0, 0.0, far],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
        ),
    ];
    let tf = d.join("markers.json");
    std::fs::write(&tf, TF).unwrap();
    let mut stores = Vec::new();
    for (name, voxels, srow) in files {
        let nii = d.join(format!("{name}.nii"));
        write_nifti_u8(&nii, [N; 3], &voxels, srow);
        let store = d.join(format!("{name}.store"));
        ok(&["convert", s(&nii), "-o", s(&store), "--brick", "8"]);
        stores.push(store);
    }
    for (view, sides) in EXPECTED {
        let offsets: Vec<Vec<(f64, f64)>> = stores
            .iter()
            .map(|store| {
                let (w, h, px) = render(d, store, &tf, view);
                sides
                    .iter()
                    .map(|&(ch, _)| {
                        offset(w, h, &px, ch).unwrap_or_else(|| {
                            panic!("{view} of {}: channel {ch} unseen", store.display())
                        })
                    })
                    .collect()
            })
            .collect();
        for (store, offs) in stores.iter().zip(&offsets) {
            for (&(ch, side), &(x, y)) in sides.iter().zip(offs) {
                let holds = match side {
                    Side::Right => x > 3.0,
                    Side::Left => x < -3.0,
                    Side::Up => y > 3.0,
                };
                assert!(
                    holds,
                    "--view {view} of {}: channel {ch} should be {side:?}, at ({x:.1}, {y:.1})",
                    store.display()
                );
            }
        }
        // The same patient: the same picture, whichever way the voxels were stored.
        for (a, b) in offsets[0].iter().zip(&offsets[1]) {
            assert!(
                (a.0 - b.0).abs() < 0.5 && (a.1 - b.1).abs() < 0.5,
                "--view {view}: RAS {a:?} against LAS {b:?}"
            );
        }
    }
}
