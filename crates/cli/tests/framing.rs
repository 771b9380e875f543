//! `render --fit` frames the camera on the bricks the TF leaves non-empty, so data that
//! fills a small part of its volume fills the image; without it the camera is the
//! contract's (the whole volume's bounding sphere), unchanged.

mod common;

use common::binary::{fails, ok, read_pfm, s};
use common::*;
use pofvol::camera::{Camera, Projection};
use pofvol::scene::RenderSettings;
use std::path::{Path, PathBuf};

/// A 64³ volume holding one hard ball (value 200, radius 7.5) around (20, 20, 44), off
/// centre: with bricks of 8 the bricks it touches span [8, 32]² × [32, 56] (a brick's
/// value range includes its apron, so no neighbour counts).
fn corner_ball(dir: &Path) -> (PathBuf, PathBuf) {
    let store = analytic_store(dir, [64, 64, 64], 8, |x, y, z| {
        let r = ((x - 20.0).powi(2) + (y - 20.0).powi(2) + (z - 44.0).powi(2)).sqrt();
        if r < 7.5 {
            200.0
        } else {
            0.0
        }
    });
    let tf = dir.join("tf.json");
    std::fs::write(&tf, BLOB_TF).unwrap();
    (store, tf)
}

/// The box of pixels with any colour, as fractions of the image: (x0, y0, x1, y1).
fn lit_box(pfm: &Path) -> (f64, f64, f64, f64) {
    let (w, h, px) = read_pfm(pfm);
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if px[y * w + x].iter().any(|&c| c > 0.01) {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
            }
        }
    }
    assert!(x1 > x0, "{}: nothing drawn", pfm.display());
    let (w, h) = (w as f64, h as f64);
    (x0 as f64 / w, y0 as f64 / h, x1 as f64 / w, y1 as f64 / h)
}

#[test]
fn fit_frames_the_data_the_tf_shows() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = corner_ball(dir.path());
    let render = |extra: &[&str], name: &str| {
        let out = dir.path().join(name);
        let mut args = vec!["render", s(&store), "--tf", s(&tf), "--size", "96x64", "-q"];
        args.extend(["--cull", "none", "-o", s(&out)]);
        args.extend(extra);
        ok(&args);
        lit_box(&out)
    };
    let (x0, y0, x1, y1) = render(&[], "sphere.pfm");
    assert!(
        y1 - y0 < 0.3,
        "without --fit the ball is small: {y0:.2}..{y1:.2}"
    );
    for (extra, most) in [
        // The ball spans 15 of the bricks' 24 (and of 109 without --fit); seen obliquely,
        // their box's shadow is wider.
        (&["--fit"][..], 0.55),
        (&["--fit", "--fov", "30"][..], 0.5),
        (&["--fit", "--theta", "40", "--phi", "200"][..], 0.3),
    ] {
        let (x0, y0, x1, y1) = render(extra, "fit.pfm");
        let fill = (y1 - y0).max((x1 - x0) * 96.0 / 64.0);
        assert!(
            fill > most,
            "{extra:?}: fills {fill:.2} ({x0:.2}, {y0:.2})..({x1:.2}, {y1:.2})"
        );
        // The whole ball, centred.
        assert!(
            x0 > 0.0 && y0 > 0.0 && x1 < 1.0 && y1 < 1.0,
            "{extra:?}: cut off"
        );
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        assert!(
            (cx - 0.5).abs() < 0.1 && (cy - 0.5).abs() < 0.1,
            "{extra:?}: off centre"
        );
    }
    // --zoom magnifies the fitted view.
    let (z0, _, z1, _) = render(&["--fit", "--zoom", "0.5"], "fit-half.pfm");
    let (f0, _, f1, _) = render(&["--fit"], "fit.pfm");
    assert!((z1 - z0) < 0.6 * (f1 - f0), "--zoom 0.5 with --fit");
    let _ = (x0, x1);
    // A turntable would have to refit every frame; said before any work.
    let png = dir.path().join("o.png");
    fails(
        &[
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--fit",
            "--orbit",
            "4",
            "-o",
            s(&png),
        ],
        &["--fit"],
    );
}

#[test]
fn without_fit_the_camera_is_the_contracts() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = corner_ball(dir.path());
    let scene = RenderSettings::new(&store, &tf).open().unwrap();
    let want = Camera::new(
        90.0,
        -90.0,
        Projection::Ortho,
        scene.renderer.extent(),
        512,
        512,
    )
    .unwrap();
    assert_eq!(format!("{:?}", scene.camera), format!("{want:?}"));
    let fitted = RenderSettings {
        fit: true,
        ..RenderSettings::new(&store, &tf)
    }
    .open()
    .unwrap();
    // Centred on the ball's bricks, their half-diagonal the radius (not the volume's 54.6).
    let (c, r) = (fitted.camera.center, fitted.camera.radius);
    assert!(
        (c - glam::DVec3::new(20.0, 20.0, 44.0)).length() < 1e-9,
        "{c}"
    );
    assert!((r - 12.0 * 3f64.sqrt()).abs() < 1e-9, "radius {r}");
}
