//! Numerical stress: extreme opacities, long rays, huge and tiny values, degenerate views,
//! extreme image sizes and steps. Each test asserts a property, not just "no panic".

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::image::{compare, Image};
use pofvol::raycast::reference::{render_reference, DenseVolume};
use pofvol::render::{CasterKind, CullMode, FrameSettings};
use pofvol::tf::TfFamily;
use pofvol::tf::WeightedFamily;
use pofvol_bricks::Store;

fn finite_and_bounded(img: &Image) -> bool {
    img.pixels.iter().all(|p| {
        p.iter()
            .all(|c| c.is_finite() && *c >= -1e-6 && *c <= 1.0 + 1e-5)
    })
}

fn frame(step: f64, caster: CasterKind) -> FrameSettings {
    FrameSettings {
        step,
        caster,
        cull: CullMode::None,
        ..FrameSettings::plain()
    }
}

#[test]
fn opacities_next_to_one_stay_finite_and_transmittance_non_negative() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [24, 20, 28], 8, blobs);
    for a in [0.999, 0.99999, 0.999999] {
        let tf = TfFamily::parse(&format!(
            r#"{{"bases": [{{"opacity": [[0, {a}], [255, {a}]]}}]}}"#
        ))
        .unwrap();
        let r = renderer(&store, &tf, None, 2);
        for k in [1e-4, 1.0, 1e4] {
            let cam = camera(&r, 33.0, 71.0, Projection::Ortho, 40, 40);
            for caster in [CasterKind::Scalar]
                .into_iter()
                .chain(CasterKind::simd_widths())
            {
                let img = render(&r, &cam, &[k], &frame(0.5, caster));
                assert!(finite_and_bounded(&img), "a {a}, k {k}, {caster:?}");
                // Alpha = 1 − T never exceeds 1, so T never went negative.
                assert!(img.pixels.iter().all(|p| p[3] <= 1.0));
                // And the volume was composited at all: with k ≥ 1 every ray through it
                // is all but opaque (a black image would pass the bounds above).
                let opaque = img.pixels.iter().filter(|p| p[3] > 0.9).count();
                let seen = img.pixels.iter().filter(|p| p[3] > 0.0).count();
                assert!(seen > 100, "a {a}, k {k}, {caster:?}: {seen} pixels show");
                if k >= 1.0 {
                    assert!(opaque > 100, "a {a}, k {k}, {caster:?}: {opaque} opaque");
                }
            }
        }
    }
}

#[test]
fn rays_of_thousands_of_samples_accumulate_like_the_f64_reference() {
    // A tall volume seen along z: 1024 voxels deep at step 1/16 → 16 000+ samples a ray,
    // with an opacity low enough that no ray terminates early.
    let dir = tempfile::tempdir().unwrap();
    let store_path = analytic_store(dir.path(), [64, 64, 1024], 16, |x, y, z| {
        100.0 + 50.0 * ((x + y) * 0.07 + z * 0.01).sin()
    });
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[0, 0.0], [255, 0.001]], "color": [[0, 1, 0.5, 0.2], [255, 0.2, 0.5, 1]]}]}"#).unwrap();
    let store = Store::open(&store_path).unwrap();
    let vol = DenseVolume::load(&store, WeightedFamily::new(&tf, &[1.0])).unwrap();
    let r = renderer(&store_path, &tf, None, 2);
    let cam = camera(&r, 0.0, 0.0, Projection::Ortho, 128, 128);
    let img = render(&r, &cam, &[1.0], &frame(1.0 / 16.0, CasterKind::Simd));
    let truth = render_reference(
        &vol,
        WeightedFamily::new(&tf, &[1.0]),
        &cam,
        r.spacing(),
        1.0 / 16.0,
        false,
    );
    let c = compare(&img, &truth).unwrap();
    let lit = truth.pixels.iter().filter(|p| p[3] > 0.2).count();
    assert!(lit > 0, "the long rays must accumulate something");
    assert!(
        c.max_abs < 5e-3,
        "f32 accumulation over 16k samples drifted by {}",
        c.max_abs
    );
}

#[test]
fn float_volumes_with_huge_and_tiny_values_render() {
    let dir = tempfile::tempdir().unwrap();
    let (x, y, z) = (20usize, 18, 22);
    let mut bytes = Vec::new();
    for k in 0..z {
        for j in 0..y {
            for i in 0..x {
                let v = if (i + j + k) % 3 == 0 {
                    1e30f32
                } else if (i * j) % 5 == 0 {
                    -1e30
                } else {
                    1e-30
                };
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    let raw = dir.path().join(format!("f_{x}x{y}x{z}_float32.raw"));
    std::fs::write(&raw, &bytes).unwrap();
    let store = dir.path().join("f.store");
    convert(&raw, &store, 16, None);
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[-1e30, 0.0], [0, 0.5], [1e30, 0.2]]}]}"#)
        .unwrap();
    let r = renderer(&store, &tf, None, 2);
    let cam = camera(
        &r,
        60.0,
        20.0,
        Projection::Perspective { fov: 40.0 },
        32,
        32,
    );
    let img = render(&r, &cam, &[1.0], &frame(0.5, CasterKind::Simd));
    assert!(finite_and_bounded(&img));
    // f32 bricks take the casters' wide path (integer stores the 16-bit one): the same
    // bits as the scalar caster.
    assert_widths_match_scalar("f32 bricks", |c| {
        (render(&r, &cam, &[1.0], &frame(0.5, c)), ())
    });
    assert!(
        img.pixels.iter().any(|p| p[3] > 0.01),
        "1e-30 values sit at opacity 0.5 and must show"
    );
}

#[test]
fn axis_views_poles_and_brick_boundaries_match_the_scalar_caster_and_stay_finite() {
    let dir = tempfile::tempdir().unwrap();
    // 33 voxels: samples land exactly on brick boundaries (x = 16, 32) for axis views.
    let store = analytic_store(dir.path(), [33, 33, 33], 16, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let r = renderer(&store, &tf, None, 2);
    for (t, p) in [
        (0.0, 0.0),
        (180.0, 0.0),
        (90.0, 0.0),
        (90.0, 90.0),
        (90.0, 180.0),
        (90.0, 270.0),
        (0.0, 123.0),
        (45.0, 45.0),
    ] {
        for proj in [Projection::Ortho, Projection::Perspective { fov: 50.0 }] {
            // 33 px over the box: pixel rays fall on voxel and brick planes.
            let cam = camera(&r, t, p, proj, 33, 33);
            let a = render(&r, &cam, &tf.weights, &frame(1.0, CasterKind::Simd));
            let (b, ()) = assert_widths_match_scalar(&format!("({t},{p}) {proj:?}"), |c| {
                (render(&r, &cam, &tf.weights, &frame(1.0, c)), ())
            });
            assert!(finite_and_bounded(&b), "({t},{p}) {proj:?}");
            assert!(
                a.pixels.iter().any(|q| q[3] > 0.05),
                "({t},{p}) {proj:?}: blank image"
            );
        }
    }
}

#[test]
fn one_pixel_and_4096_squared_images_and_steps_beyond_a_brick() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [20, 20, 20], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let r = renderer(&store, &tf, None, 2);
    let one = render(
        &r,
        &camera(&r, 50.0, 10.0, Projection::Ortho, 1, 1),
        &tf.weights,
        &frame(0.5, CasterKind::Simd),
    );
    assert_eq!(one.pixels.len(), 1);
    assert!(finite_and_bounded(&one));
    let big = render(
        &r,
        &camera(&r, 50.0, 10.0, Projection::Ortho, 4096, 4096),
        &tf.weights,
        &frame(2.0, CasterKind::Simd),
    );
    assert!(finite_and_bounded(&big) && big.pixels.iter().any(|p| p[3] > 0.05));
    // A step of 20 voxels (beyond the 8-voxel brick): most bricks get no sample, none twice.
    for step in [9.0, 20.0] {
        let img = render(
            &r,
            &camera(&r, 50.0, 10.0, Projection::Ortho, 64, 64),
            &tf.weights,
            &frame(step, CasterKind::Simd),
        );
        let scalar = render(
            &r,
            &camera(&r, 50.0, 10.0, Projection::Ortho, 64, 64),
            &tf.weights,
            &frame(step, CasterKind::Scalar),
        );
        assert!(finite_and_bounded(&img));
        assert!(max_abs(&img, &scalar) < 1e-5);
    }
}
