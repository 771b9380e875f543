//! Jitter of each ray's first sample (`FrameSettings::jitter`): off, the rays are the
//! camera's own (rays.rs checks them bit for bit); on, every caster width and thread count
//! gives the scalar caster's image bit for bit, a frame is the same bits every time, culling
//! stays within 1 − T of no culling, the reference jitters the same way, and the rings that
//! plane-started samples draw on the phantom's forehead get measurably weaker.

mod common;

use common::binary::{ok, s};
use common::*;
use pofvol::camera::{Camera, Projection};
use pofvol::image::{compare, Image};
use pofvol::raycast::reference::{
    render_reference_clipped, render_reference_jittered, DenseVolume, ReferenceShot,
};
use pofvol::render::{CasterKind, CullMode, FrameSettings, Renderer};
use pofvol::tf::{TfFamily, WeightedFamily};
use std::path::{Path, PathBuf};

/// The synth phantom (u16, skin and skull shells; apron 2 for smooth shading), through the
/// command line.
fn phantom(dir: &Path, n: u64, brick: u32) -> PathBuf {
    let store = dir.join(format!("phantom{n}-{brick}.store"));
    let (d, b) = (n.to_string(), brick.to_string());
    ok(&[
        "synth",
        "-o",
        s(&store),
        "--dims",
        &d,
        &d,
        &d,
        "--apron",
        "2",
        "--levels",
        "0",
        "--brick",
        &b,
    ]);
    store
}

/// The demo's weights: skin and skull opaque enough to show a surface.
const K: [f64; 2] = [4.0, 4.0];

fn phantom_tf() -> TfFamily {
    TfFamily::parse(pofvol::synth::PHANTOM_TF).unwrap()
}

fn frame(caster: CasterKind, cull: CullMode, step: f64, jitter: bool) -> FrameSettings {
    FrameSettings {
        step,
        cull,
        caster,
        shade: true,
        jitter,
        ..FrameSettings::plain()
    }
}

/// From the front, head up: the demo's view.
fn front(r: &Renderer, proj: Projection, size: usize) -> Camera {
    camera(r, 90.0, -90.0, proj, size, size)
}

#[test]
fn jittered_frames_are_the_same_bits_in_every_caster_and_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path(), 48, 16);
    let tf = phantom_tf();
    let mut images: Vec<Image> = Vec::new();
    for threads in [1, 2] {
        let r = renderer(&store, &tf, None, threads);
        with_threads(threads, || {
            for (i, proj) in [Projection::Ortho, Projection::Perspective { fov: 35.0 }]
                .into_iter()
                .enumerate()
            {
                let cam = camera(&r, 70.0, -60.0, proj, 72, 64);
                let what = format!("{threads} threads, {proj:?}");
                let (img, ()) = assert_widths_match_scalar(&what, |c| {
                    (
                        render(&r, &cam, &K, &frame(c, CullMode::None, 0.7, true)),
                        (),
                    )
                });
                // The jitter is in use: the first samples moved.
                let plain = render(
                    &r,
                    &cam,
                    &K,
                    &frame(CasterKind::Simd, CullMode::None, 0.7, false),
                );
                assert!(!same_bits(&img, &plain), "{what}: jitter changed nothing");
                // The same frame again, from a warm renderer: the same bits.
                let again = render(
                    &r,
                    &cam,
                    &K,
                    &frame(CasterKind::Simd, CullMode::None, 0.7, true),
                );
                assert!(same_bits(&img, &again), "{what}: a second frame differs");
                match images.get(i) {
                    None => images.push(img),
                    Some(first) => assert!(same_bits(first, &img), "{what}: thread counts differ"),
                }
            }
        });
    }
}

#[test]
fn culling_jittered_rays_changes_no_pixel_by_more_than_one_minus_t() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path(), 64, 8);
    let tf = phantom_tf();
    let r = renderer(&store, &tf, None, 2);
    for (t, p) in [(90.0, -90.0), (40.0, 200.0)] {
        let cam = camera(&r, t, p, Projection::Ortho, 64, 64);
        let none = render(
            &r,
            &cam,
            &K,
            &frame(CasterKind::Simd, CullMode::None, 0.5, true),
        );
        for cull in [CullMode::Feedback, CullMode::Exact] {
            let (img, stats) = r
                .render(&cam, &K, &frame(CasterKind::Simd, cull, 0.5, true))
                .unwrap();
            let e = max_abs(&img, &none);
            assert!(
                e <= 0.05 + 1e-5,
                "({t},{p}) {cull:?}: max abs {e} beyond 1 − T"
            );
            assert!(
                stats.bricks_culled > 0,
                "({t},{p}) {cull:?}: nothing culled, nothing shown"
            );
        }
    }
}

#[test]
fn the_reference_jitters_its_first_segment() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path(), 32, 16);
    let tf = phantom_tf();
    let r = renderer(&store, &tf, None, 2);
    let cam = front(&r, Projection::Ortho, 48);
    let vol = DenseVolume::load(r.store(), WeightedFamily::new(&tf, &K)).unwrap();
    let shot = |step| ReferenceShot {
        vol: &vol,
        member: WeightedFamily::new(&tf, &K),
        camera: &cam,
        spacing: r.spacing(),
        step,
    };
    let reference = |step, jitter| render_reference_jittered(&shot(step), true, None, jitter);
    let plain = render_reference_clipped(&shot(0.5), true, None);
    assert!(
        same_bits(&reference(0.5, false), &plain),
        "jitter off must be the reference"
    );
    let jittered = reference(0.5, true);
    assert!(
        !same_bits(&jittered, &plain),
        "the reference's jitter changed nothing"
    );
    assert!(
        same_bits(&jittered, &reference(0.5, true)),
        "not reproducible"
    );
    // Exact clipping and midpoint segments: the phase moves samples, not the integral, so
    // at a fine step both references agree.
    let fine = compare(&reference(1.0 / 16.0, true), &reference(1.0 / 16.0, false)).unwrap();
    assert!(
        fine.psnr > 50.0,
        "fine-step references differ: {:.1} dB",
        fine.psnr
    );
}

/// The RMS, over the forehead box (the demo's: x 0.34–0.66, y 0.29–0.53 of the image), of
/// the luminance error against `truth` after a 5×5 box blur: banded error a few pixels wide
/// (rings) survives the blur; fine noise mostly averages out.
fn forehead_rings(img: &Image, truth: &Image) -> f64 {
    let (w, h) = (img.width, img.height);
    let lum = |p: [f32; 4]| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
    let e = |x: usize, y: usize| lum(img.pixels[y * w + x]) - lum(truth.pixels[y * w + x]);
    let (x0, x1) = ((0.34 * w as f64) as usize, (0.66 * w as f64) as usize);
    let (y0, y1) = ((0.29 * h as f64) as usize, (0.53 * h as f64) as usize);
    let (mut sum, mut n) = (0.0, 0.0);
    for y in y0..y1 {
        for x in x0..x1 {
            let mut b = 0.0;
            for dy in 0..5 {
                for dx in 0..5 {
                    b += e(x + dx - 2, y + dy - 2);
                }
            }
            sum += (b / 25.0).powi(2);
            n += 1.0;
        }
    }
    (sum / n).sqrt()
}

#[test]
fn jitter_weakens_the_rings_on_the_phantoms_forehead() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path(), 128, 16);
    let tf = phantom_tf();
    let r = renderer(&store, &tf, None, 2);
    let cam = front(&r, Projection::Ortho, 512);
    // The truth: a step so fine that where the samples start no longer shows.
    let truth = render(
        &r,
        &cam,
        &K,
        &frame(CasterKind::Simd, CullMode::None, 0.125, false),
    );
    let lit = truth.pixels.iter().filter(|p| p[3] > 0.5).count();
    assert!(
        lit > 512 * 512 / 8,
        "the head must fill the view ({lit} pixels)"
    );
    let plain = render(
        &r,
        &cam,
        &K,
        &frame(CasterKind::Simd, CullMode::None, 1.0, false),
    );
    let jittered = render(
        &r,
        &cam,
        &K,
        &frame(CasterKind::Simd, CullMode::None, 1.0, true),
    );
    let (rp, rj) = (
        forehead_rings(&plain, &truth),
        forehead_rings(&jittered, &truth),
    );
    eprintln!("forehead rings at step 1: {rp:.5} plane-started, {rj:.5} jittered");
    assert!(
        rj < 0.6 * rp,
        "jitter must weaken the rings: {rj:.5} against {rp:.5}"
    );
    // Noise instead of rings, not more error overall.
    let (pp, pj) = (
        compare(&plain, &truth).unwrap().psnr,
        compare(&jittered, &truth).unwrap().psnr,
    );
    assert!(
        pj > pp - 0.5,
        "jitter lost accuracy: {pj:.2} dB against {pp:.2} dB"
    );
}

#[test]
fn stats_record_the_jitter() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path(), 32, 16);
    let tf = dir.path().join("tf.json");
    std::fs::write(&tf, pofvol::synth::PHANTOM_TF).unwrap();
    for (flag, want) in [(None, false), (Some("--jitter"), true)] {
        let stats = dir.path().join("s.json");
        let png = dir.path().join("i.png");
        let mut args = vec!["render", s(&store), "--tf", s(&tf), "--size", "32x32", "-q"];
        args.extend(["-o", s(&png), "--stats", s(&stats), "--force"]);
        args.extend(flag);
        ok(&args);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        assert_eq!(v["jitter"], serde_json::Value::Bool(want), "{flag:?}");
    }
}
