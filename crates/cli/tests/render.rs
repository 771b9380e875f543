//! The renderer's invariants: bricked = whole volume, any thread count = same bits,
//! SIMD = scalar bit for bit, and accuracy against the f64 reference.

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::image::compare;
use pofvol::raycast::reference::{render_reference, DenseVolume, REFERENCE_STEP};
use pofvol::raycast::{cast_scalar, pixel_rays, PixelAcc, Sampler, VoxelData};
use pofvol::render::{CasterKind, CullMode, FrameSettings};
use pofvol::tf::WeightedFamily;
use pofvol::tf::{BasisTables, TableAxis, TfFamily};
use pofvol_bricks::Store;

/// Renders the volume held whole — one block with a clamped apron — on the same global
/// sample grid, with no bricks at all.
fn whole_volume_image(
    store: &Store,
    tf: &TfFamily,
    k: &[f64],
    cam: &pofvol::camera::Camera,
    step: f64,
    jitter: bool,
) -> pofvol::image::Image {
    let g = *store.grid();
    let d = g.dims.map(|v| v as usize);
    let size = [d[0] + 2, d[1] + 2, d[2] + 2];
    // Dense values from an export of every brick's own voxels.
    let mut dense = vec![0f32; d[0] * d[1] * d[2]];
    let (mut raw, mut vals) = (Vec::new(), Vec::new());
    let p = g.padded();
    for id in 0..g.len() as u32 {
        let c = g.coords(id);
        let r = g.voxel_range(c);
        store.read_brick_f32(0, id, &mut raw, &mut vals).unwrap();
        let o = g.origin(c);
        for z in r[2].0..r[2].1 {
            for y in r[1].0..r[1].1 {
                for x in r[0].0..r[0].1 {
                    let l = (((z - o[2] + 1) as usize * p + (y - o[1] + 1) as usize) * p)
                        + (x - o[0] + 1) as usize;
                    dense[(z as usize * d[1] + y as usize) * d[0] + x as usize] = vals[l];
                }
            }
        }
    }
    let mut padded = vec![0f32; size[0] * size[1] * size[2]];
    for z in 0..size[2] {
        for y in 0..size[1] {
            for x in 0..size[0] {
                let q = [x, y, z].map(|v| v as i64 - 1);
                let c = [0, 1, 2].map(|a| q[a].clamp(0, d[a] as i64 - 1) as usize);
                padded[(z * size[1] + y) * size[0] + x] = dense[(c[2] * d[1] + c[1]) * d[0] + c[0]];
            }
        }
    }
    let block = Sampler {
        data: VoxelData::Wide(&padded),
        size,
        place: pofvol::sampler::BrickPlacement {
            base: [-1.0; 3],
            scale: 1.0,
            apron: 1,
            lo: [0.0; 3],
            hi: [0, 1, 2].map(|a| (d[a] - 1) as f32),
            hi_inclusive: [true; 3],
        },
        occupied: &[],
        cells: 1,
    };
    let spacing = glam::DVec3::from_array(store.header().spacing);
    let delta = step * spacing.min_element();
    let table = BasisTables::new(tf, TableAxis::for_store(store.header()))
        .member(k)
        .combine(delta);
    let rays = pixel_rays(cam, spacing, delta, jitter);
    let mut img = pofvol::image::Image::new(cam.width, cam.height);
    for (px, ray) in img.pixels.iter_mut().zip(&rays) {
        let mut acc = PixelAcc::default();
        let (n0, n1) = ray.sample_range(block.place.lo, block.place.hi);
        cast_scalar(ray, n0, n1, &block, &table, None, &mut acc);
        *px = [acc.rgb[0], acc.rgb[1], acc.rgb[2], 1.0 - acc.t];
    }
    img
}

fn settings(caster: CasterKind, cull: CullMode, step: f64) -> FrameSettings {
    FrameSettings {
        step,
        cull,
        caster,
        ..FrameSettings::plain()
    }
}

/// Every ray's samples lie on one lattice through the bricks (none twice, none missed at a
/// brick face), also when the first sample's phase is jittered per pixel.
#[test]
fn bricked_image_equals_whole_volume_image() {
    let dir = tempfile::tempdir().unwrap();
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    // Dims that are not multiples of the brick: partial bricks on every far face.
    for brick in [8, 16] {
        let store_path = analytic_store(dir.path(), [37, 29, 45], brick, blobs);
        let store = Store::open(&store_path).unwrap();
        let r = renderer(&store_path, &tf, None, 2);
        for (t, p, proj) in [
            (63.0, 21.0, Projection::Ortho),
            (90.0, 0.0, Projection::Ortho), // along an axis: rays on brick boundaries
            (140.0, -100.0, Projection::Perspective { fov: 35.0 }),
        ] {
            let cam = camera(&r, t, p, proj, 64, 48);
            for jitter in [false, true] {
                let whole = whole_volume_image(&store, &tf, &tf.weights, &cam, 0.5, jitter);
                let lit = whole.pixels.iter().filter(|p| p[3] > 0.2).count();
                assert!(lit > 200, "the scene must show something ({lit} pixels)");
                for caster in [CasterKind::Scalar]
                    .into_iter()
                    .chain(CasterKind::simd_widths())
                {
                    let s = FrameSettings {
                        jitter,
                        ..settings(caster, CullMode::None, 0.5)
                    };
                    let img = render(&r, &cam, &tf.weights, &s);
                    let e = max_abs(&img, &whole);
                    // Same samples, same order: only the local-coordinate rounding differs.
                    assert!(
                        e < 2e-4,
                        "brick {brick}, view ({t},{p}) {proj:?}, {caster:?}, jitter {jitter}: \
                         max abs {e}"
                    );
                }
            }
        }
    }
}

#[test]
fn any_thread_count_gives_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = match cthead(dir.path()) {
        Some(s) => (s, cthead_tf()),
        None => (
            analytic_store(dir.path(), [37, 29, 45], 8, blobs),
            TfFamily::parse(BLOB_TF).unwrap(),
        ),
    };
    let mut reference: Option<Vec<[f32; 4]>> = None;
    for n in [1, 2, 3, 7] {
        let r = renderer(&store, &tf, None, n);
        let img = with_threads(n, || {
            let cam = camera(&r, 70.0, -50.0, Projection::Ortho, 96, 80);
            let a = render(
                &r,
                &cam,
                &tf.weights,
                &settings(CasterKind::Simd, CullMode::None, 0.5),
            );
            let b = render(
                &r,
                &cam,
                &tf.weights,
                &settings(CasterKind::Simd, CullMode::Exact, 0.5),
            );
            [a.pixels, b.pixels].concat()
        });
        match &reference {
            None => reference = Some(img),
            Some(want) => {
                let same = want
                    .iter()
                    .zip(&img)
                    .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits));
                assert!(same, "{n} threads changed the image");
            }
        }
    }
}

#[test]
fn simd_caster_matches_scalar_on_real_data() {
    let dir = tempfile::tempdir().unwrap();
    let Some(store) = cthead(dir.path()) else {
        return;
    };
    let tf = cthead_tf();
    let r = renderer(&store, &tf, None, 2);
    let mut rng = Rng(7);
    for proj in [
        Projection::Ortho,
        Projection::Ortho,
        Projection::Perspective { fov: 35.0 },
    ] {
        let (t, p) = rng.view();
        let cam = camera(&r, t, p, proj, 128, 128);
        // Each SIMD lane does the scalar caster's operations in its order: the same bits,
        // and the same samples (those the SIMD caster skips, outside the occupied box or in
        // transparent cells, count as skipped exactly where the scalar caster skips them).
        assert_widths_match_scalar(&format!("{proj:?} ({t:.1}, {p:.1})"), |caster| {
            let (img, s) = r
                .render(&cam, &tf.weights, &settings(caster, CullMode::None, 0.5))
                .unwrap();
            (img, (s.samples, s.samples_skipped))
        });
    }
}

#[test]
fn step_half_is_within_40_db_of_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let Some(store_path) = cthead(dir.path()) else {
        return;
    };
    let tf = cthead_tf();
    let store = Store::open(&store_path).unwrap();
    let vol = DenseVolume::load(&store, WeightedFamily::new(&tf, &tf.weights)).unwrap();
    let r = renderer(&store_path, &tf, None, 2);
    let mut rng = Rng(11);
    for proj in [Projection::Ortho, Projection::Perspective { fov: 30.0 }] {
        let (t, p) = rng.view();
        let cam = camera(&r, t, p, proj, 96, 96);
        let img = render(
            &r,
            &cam,
            &tf.weights,
            &settings(CasterKind::Simd, CullMode::None, 0.5),
        );
        let truth = render_reference(
            &vol,
            WeightedFamily::new(&tf, &tf.weights),
            &cam,
            r.spacing(),
            REFERENCE_STEP,
            false,
        );
        let c = compare(&img, &truth).unwrap();
        assert!(
            c.psnr >= 40.0,
            "{proj:?} ({t:.1}, {p:.1}): PSNR {:.2} dB",
            c.psnr
        );
    }
}

/// Bricks of 32 have 8³ macro cells: the casters test cells through the clamped gather
/// path, not the 64-bit mask; bricks of 8 and 16 (above) take the mask. Both must give the
/// scalar caster's bits, edge bricks included (dims not multiples of 32).
#[test]
fn simd_matches_scalar_with_bricks_of_32() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [70, 45, 66], 32, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let r = renderer(&store, &tf, None, 2);
    for proj in [Projection::Ortho, Projection::Perspective { fov: 40.0 }] {
        let cam = camera(&r, 65.0, 140.0, proj, 64, 48);
        let run = |caster| {
            r.render(&cam, &tf.weights, &settings(caster, CullMode::None, 0.5))
                .unwrap()
        };
        let (a, _) = assert_widths_match_scalar(&format!("{proj:?}"), |c| {
            let (img, st) = run(c);
            (img, st.samples)
        });
        assert!(
            a.pixels.iter().any(|p| p[3] > 0.1),
            "{proj:?}: the blobs must show"
        );
    }
}

#[test]
fn shading_simd_matches_scalar_and_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let store_path = analytic_store(dir.path(), [37, 29, 45], 16, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let store = Store::open(&store_path).unwrap();
    let r = renderer(&store_path, &tf, None, 2);
    let vol = DenseVolume::load(&store, WeightedFamily::new(&tf, &tf.weights)).unwrap();
    for proj in [Projection::Ortho, Projection::Perspective { fov: 40.0 }] {
        let cam = camera(&r, 55.0, 130.0, proj, 64, 64);
        let shaded = |caster| FrameSettings {
            shade: true,
            ..settings(caster, CullMode::None, 0.25)
        };
        let (a, ()) = assert_widths_match_scalar(&format!("{proj:?} shaded"), |c| {
            (render(&r, &cam, &tf.weights, &shaded(c)), ())
        });
        let plain = render(
            &r,
            &cam,
            &tf.weights,
            &settings(CasterKind::Simd, CullMode::None, 0.25),
        );
        assert!(max_abs(&a, &plain) > 0.01, "shading must change the image");
        let truth = render_reference(
            &vol,
            WeightedFamily::new(&tf, &tf.weights),
            &cam,
            r.spacing(),
            REFERENCE_STEP,
            true,
        );
        let c = compare(&a, &truth).unwrap();
        assert!(c.psnr >= 35.0, "{proj:?}: shaded PSNR {:.1}", c.psnr);
    }
}

#[test]
fn the_cache_budget_holds_over_many_frames() {
    let dir = tempfile::tempdir().unwrap();
    let store_path = analytic_store(dir.path(), [64, 64, 64], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let store = std::sync::Arc::new(Store::open(&store_path).unwrap());
    // Room for 20 of the bricks a frame needs (what a cache charges per decoded brick: u8
    // voxels are held as 16-bit integers): every frame must evict and re-read.
    let g = store.grid();
    let narrow = store.header().dtype.narrow_offset().is_some();
    let per_brick = pofvol_bricks::Brick::cost_for(g.brick as usize, g.apron as usize, narrow);
    let budget = 20 * per_brick;
    let r = pofvol::render::Renderer::new(
        store.clone(),
        &tf,
        None,
        budget,
        2,
        pofvol_bricks::Curve::Hilbert,
    );
    let mut rng = Rng(21);
    let mut misses = 0;
    for _ in 0..12 {
        let (t, p) = rng.view();
        let cam = camera(&r, t, p, Projection::Ortho, 48, 48);
        let before = r.cache_counters();
        let (_, st) = r
            .render(
                &cam,
                &tf.weights,
                &settings(CasterKind::Simd, CullMode::None, 1.0),
            )
            .unwrap();
        let after = r.cache_counters();
        assert!(
            st.cache_used_bytes as usize <= budget,
            "caches hold {} > budget {budget}",
            st.cache_used_bytes
        );
        assert!(
            st.bricks_visible > budget / per_brick,
            "the frame must need more bricks than fit ({} visible)",
            st.bricks_visible
        );
        assert_eq!(
            after.misses - before.misses + after.hits - before.hits,
            st.bricks_visible as u64
        );
        misses += after.misses - before.misses;
        assert_eq!(after.bytes_read - before.bytes_read, st.bytes_read);
    }
    assert!(misses > 12 * 20, "a budget this small must keep missing");
}

/// The pre-integrated f64 reference integrates the same TF: at a fine step it agrees with the
/// post-classified judge, and more closely as the step shrinks (so its segments, partial
/// cells and cumulative tables add no bias of their own).
#[test]
fn preintegrated_reference_converges_to_the_post_reference() {
    use pofvol::raycast::reference_preint::{render_reference_preint, PreintSegments};
    use pofvol::tf::PreintBases;
    let dir = tempfile::tempdir().unwrap();
    let store_path = analytic_store(dir.path(), [40, 40, 48], 16, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let store = Store::open(&store_path).unwrap();
    let vol = DenseVolume::load(&store, WeightedFamily::new(&tf, &tf.weights)).unwrap();
    let r = renderer(&store_path, &tf, None, 2);
    let cam = camera(&r, 60.0, 30.0, Projection::Ortho, 48, 48);
    let truth = render_reference(
        &vol,
        WeightedFamily::new(&tf, &tf.weights),
        &cam,
        r.spacing(),
        REFERENCE_STEP,
        false,
    );
    let axis = TableAxis::for_store(store.header());
    let table = PreintBases::new(&BasisTables::new(&tf, axis)).combine(&tf.weights);
    let psnr = |step: f64, attenuated: bool| {
        let img = render_reference_preint(
            &vol,
            &table,
            axis,
            &cam,
            r.spacing(),
            step,
            PreintSegments::FromEntry {
                attenuated,
                jitter: false,
            },
        );
        compare(&img, &truth).unwrap().psnr
    };
    let (coarse, fine) = (psnr(0.5, false), psnr(1.0 / 16.0, false));
    assert!(fine >= 70.0, "pre at step 1/16: {fine:.1} dB");
    assert!(
        fine > coarse + 10.0,
        "pre: {coarse:.1} dB at 1/2, {fine:.1} at 1/16"
    );
    let attenuated = psnr(1.0 / 16.0, true);
    assert!(
        attenuated >= 70.0,
        "pre with self-attenuation at 1/16: {attenuated:.1} dB"
    );
}

/// A scene of `a_frame_is_the_same_whatever_frame_came_before`: name, view (θ, φ,
/// projection, width, height), weights, settings.
type Scene = (
    &'static str,
    (f64, f64, Projection, usize, usize),
    Vec<f64>,
    FrameSettings,
);

/// A renderer keeps some of a frame's results for the next (`render::reuse`): whatever
/// frame came before, a frame must be bit for bit the first frame of a fresh renderer, with
/// the same counts, as the view, the weights, the step, the clip box and the size change
/// (each scene is rendered twice in a row, so that a repeat reuses everything).
#[test]
fn a_frame_is_the_same_whatever_frame_came_before() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [37, 29, 45], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let warm = renderer(&store, &tf, None, 2);
    let clip = pofvol::clip::ClipBox::from_bounds(&[3.0, 30.0, 0.0, 20.0, 5.0, 40.0]).unwrap();
    let base = settings(CasterKind::Simd, CullMode::None, 0.5);
    let scenes: Vec<Scene> = vec![
        (
            "base",
            (63.0, 21.0, Projection::Ortho, 64, 48),
            tf.weights.clone(),
            base.clone(),
        ),
        // The soft basis off: bricks only it shows are empty now.
        (
            "weights",
            (63.0, 21.0, Projection::Ortho, 64, 48),
            vec![0.0, 1.0],
            base.clone(),
        ),
        (
            "step",
            (63.0, 21.0, Projection::Ortho, 64, 48),
            tf.weights.clone(),
            FrameSettings {
                step: 0.25,
                ..base.clone()
            },
        ),
        (
            "view",
            (140.0, -100.0, Projection::Perspective { fov: 35.0 }, 64, 48),
            tf.weights.clone(),
            base.clone(),
        ),
        (
            "clip",
            (140.0, -100.0, Projection::Perspective { fov: 35.0 }, 64, 48),
            tf.weights.clone(),
            FrameSettings {
                clip: Some(clip),
                ..base.clone()
            },
        ),
        (
            "size",
            (140.0, -100.0, Projection::Perspective { fov: 35.0 }, 48, 64),
            tf.weights.clone(),
            FrameSettings {
                clip: Some(clip),
                ..base.clone()
            },
        ),
        (
            "base again",
            (63.0, 21.0, Projection::Ortho, 64, 48),
            tf.weights.clone(),
            base.clone(),
        ),
        // A moving camera: the non-empty bricks of the last frame's level are kept for
        // the next, then its weights change and must empty bricks again.
        (
            "moved",
            (80.0, 35.0, Projection::Ortho, 64, 48),
            tf.weights.clone(),
            base.clone(),
        ),
        (
            "moved, weights",
            (97.0, 49.0, Projection::Ortho, 64, 48),
            vec![0.0, 1.0],
            base.clone(),
        ),
    ];
    let counts = |s: &pofvol::stats::FrameStats| {
        (
            s.bricks_empty,
            s.bricks_clipped,
            s.bricks_offscreen,
            s.bricks_cast,
            s.samples,
        )
    };
    let mut empty_at_base = None;
    for (name, (t, p, proj, w, h), k, s) in &scenes {
        let cam = camera(&warm, *t, *p, *proj, *w, *h);
        let fresh = renderer(&store, &tf, None, 2);
        let (want, want_stats) = fresh.render(&cam, k, s).unwrap();
        assert!(
            want.pixels.iter().filter(|p| p[3] > 0.1).count() > 100,
            "{name}: the scene must show something"
        );
        // The changes reach the order stage: the weights empty more bricks, the clip box
        // drops some.
        let empty = *empty_at_base.get_or_insert(want_stats.bricks_empty);
        if name.ends_with("weights") {
            assert!(
                want_stats.bricks_empty > empty,
                "the weights must empty bricks"
            );
        }
        assert_eq!(
            s.clip.is_some(),
            want_stats.bricks_clipped > 0,
            "{name}: clipped"
        );
        for repeat in 0..2 {
            let (got, got_stats) = warm.render(&cam, k, s).unwrap();
            assert!(
                same_bits(&got, &want),
                "{name} (repeat {repeat}): the image changed"
            );
            assert_eq!(
                counts(&got_stats),
                counts(&want_stats),
                "{name} (repeat {repeat}): the counts changed"
            );
        }
    }
}
