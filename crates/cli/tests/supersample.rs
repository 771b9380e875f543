//! `--supersample N`: N×N rays per pixel, box-filtered, for renders and the f64 reference.

mod common;

use common::*;
use pofvol::image::Image;
use pofvol::raycast::reference::{render_reference, DenseVolume};
use pofvol::scene::{RenderSettings, Scene};
use pofvol::tf::WeightedFamily;

/// The frame of `settings` as `pofvol render` makes it (the reference when asked),
/// finished by the scene (box-filtered when supersampled).
fn frame(settings: &RenderSettings) -> Image {
    let scene: Scene = settings.open().unwrap();
    let img = if settings.reference {
        let vol = DenseVolume::load(
            scene.renderer.store(),
            WeightedFamily::new(&scene.tf, &scene.k),
        )
        .unwrap();
        render_reference(
            &vol,
            WeightedFamily::new(&scene.tf, &scene.k),
            &scene.camera,
            scene.renderer.spacing(),
            scene.settings.step,
            scene.settings.shade,
        )
    } else {
        let (img, _) = scene
            .renderer
            .render(&scene.camera, &scene.k, &scene.settings)
            .unwrap();
        img
    };
    scene.finish(img)
}

/// Each pixel the mean of its n×n block, written out here without the library's filter.
fn averaged(img: &Image, n: usize) -> Image {
    let mut out = Image::new(img.width / n, img.height / n);
    for (k, p) in out.pixels.iter_mut().enumerate() {
        let (i, j) = (k % out.width, k / out.width);
        let mut sum = [0f64; 4];
        for b in 0..n {
            for a in 0..n {
                let q = img.get(i * n + a, j * n + b);
                for c in 0..4 {
                    sum[c] += q[c] as f64;
                }
            }
        }
        *p = sum.map(|s| (s / (n * n) as f64) as f32);
    }
    out
}

fn scene_settings(dir: &std::path::Path, reference: bool) -> RenderSettings {
    let store = analytic_store(dir, [40, 36, 44], 16, blobs);
    let tf = dir.join("tf.json");
    std::fs::write(&tf, BLOB_TF).unwrap();
    RenderSettings {
        theta: 63.0,
        phi: 31.0,
        size: (21, 17),
        threads: 2,
        reference,
        ..RenderSettings::new(store, tf)
    }
}

#[test]
fn supersampling_is_the_box_filter_of_the_larger_render() {
    let dir = tempfile::tempdir().unwrap();
    for reference in [false, true] {
        let base = scene_settings(dir.path(), reference);
        let one = with_threads(2, || frame(&base));
        // N = 1 is today's frame, bit for bit (the camera and image untouched).
        let explicit = RenderSettings {
            supersample: 1,
            ..base.clone()
        };
        assert!(same_bits(&one, &with_threads(2, || frame(&explicit))));
        for n in [2, 3] {
            let big = RenderSettings {
                size: (base.size.0 * n, base.size.1 * n),
                ..base.clone()
            };
            let ss = RenderSettings {
                supersample: n,
                ..base.clone()
            };
            let want = averaged(&with_threads(2, || frame(&big)), n);
            let got = with_threads(2, || frame(&ss));
            assert_eq!((got.width, got.height), base.size);
            assert!(
                same_bits(&got, &want),
                "reference {reference}, N = {n}: not the box filter of the {}x{} render",
                big.size.0,
                big.size.1
            );
            // The antialiased image is a different image (the test would pass trivially if
            // supersampling did nothing), yet close to the one-ray image.
            let d = max_abs(&got, &one);
            assert!(d > 1e-4 && d < 0.5, "reference {reference}, N = {n}: {d}");
        }
    }
}

#[test]
fn supersample_out_of_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let base = scene_settings(dir.path(), false);
    for n in [0, 17] {
        let s = RenderSettings {
            supersample: n,
            ..base.clone()
        };
        let e = s.open().err().expect("refused");
        assert_eq!(
            e.message().setting_at_fault(),
            Some(pofvol::setting::Setting::Supersample),
            "{e}"
        );
    }
    let s = RenderSettings {
        supersample: 16,
        size: (2000, 10),
        ..base
    };
    assert!(s.open().is_err());
}

#[test]
fn a_bad_supersample_exits_2_with_one_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let base = scene_settings(dir.path(), false);
    let out = dir.path().join("o.png");
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_pofvol"))
        .args(["render", base.store.to_str().unwrap(), "--tf"])
        .arg(&base.tf)
        .args(["--size", "8x8", "--supersample", "0", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("--supersample"), "{err}");
    assert!(!out.exists());
}

/// `Scene::render_frame` renders by the renderer the settings ask for (the same bits as
/// calling it directly, box-filtered) and returns complete stats: cache counts that add up
/// to the bricks cast, hits on the warm frames, and the workers' imbalance.
#[test]
fn a_scene_frame_is_its_renderer_with_complete_stats() {
    use pofvol::scene_frame::FrameReport;
    let dir = tempfile::tempdir().unwrap();
    for reference in [false, true] {
        let settings = RenderSettings {
            supersample: 2,
            ..scene_settings(dir.path(), reference)
        };
        let scene = settings.open().unwrap();
        let got = scene.render_frame(2).unwrap();
        assert!(
            same_bits(&got.image, &frame(&settings)),
            "reference {reference}"
        );
        match got.report {
            FrameReport::Reference { .. } => assert!(reference),
            FrameReport::Cast { first, warm, .. } => {
                assert!(!reference);
                assert!(first.cache_misses > 0, "{first:?}");
                assert_eq!(
                    first.cache_hits + first.cache_misses,
                    first.bricks_cast as u64
                );
                assert!(first.imbalance >= 1.0, "{first:?}");
                assert_eq!(warm.len(), 2);
                assert!(warm.iter().all(|w| w.cache_hits > 0 && w.imbalance >= 1.0));
            }
        }
    }
}
