//! Pre-integrated casters under a sharp TF (an opacity spike ~1% of the value range wide):
//! every caster and thread count the same bits, cells passed unread only where every segment
//! they hold is exactly transparent, culling within 1 − T, and images near the f64
//! pre-integrated reference and nearer the fine-step judge than post at the same step.

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::raycast::reference::{render_reference, DenseVolume};
use pofvol::raycast::reference_preint::{render_reference_preint, PreintSegments};
use pofvol::render::{CasterKind, CullMode, FrameSettings};
use pofvol::tf::WeightedFamily;
use pofvol::tf::{Classify, PreintBases, TfFamily};
use std::path::{Path, PathBuf};

/// The synth phantom (u16, bone 1600–2600), through the command line, with an apron of 2:
/// a segment's front at a brick's entry then lies in the brick's stored voxels at step ≤ 1.
fn phantom(dir: &Path) -> PathBuf {
    let store = dir.join("phantom.store");
    binary::ok(&[
        "synth",
        "-o",
        binary::s(&store),
        "--dims",
        "72",
        "72",
        "64",
        "--apron",
        "2",
    ]);
    store
}

/// An iso spike 40 values wide (20 at half maximum, ~1% of the phantom's range) inside the
/// bone, and a thin band at its boundary.
fn spike_tf() -> TfFamily {
    TfFamily::parse(
        r#"{ "bases": [
        { "name": "iso", "opacity": [[1780, 0.0], [1800, 0.9], [1820, 0.0]],
          "color": [[1780, 1.0, 1.0, 0.9], [1820, 1.0, 1.0, 0.9]] },
        { "name": "band", "opacity": [[1590, 0.0], [1600, 0.4], [1610, 0.0]],
          "color": [[1590, 0.9, 0.5, 0.4], [1610, 0.9, 0.5, 0.4]] } ],
      "weights": [1.0, 1.0] }"#,
    )
    .unwrap()
}

fn pre(step: f64, caster: CasterKind, shade: bool, cell_skipping: bool) -> FrameSettings {
    FrameSettings {
        step,
        cull: CullMode::None,
        caster,
        shade,
        cell_skipping,
        classify: Classify::Pre,
        ..FrameSettings::plain()
    }
}

#[test]
fn pre_is_the_same_bits_everywhere_and_skips_only_transparent_segments() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path());
    let tf = spike_tf();
    let views = [
        (60.0, 30.0, Projection::Ortho),
        (115.0, -70.0, Projection::Perspective { fov: 35.0 }),
    ];
    let mut first_threads: Vec<pofvol::image::Image> = Vec::new();
    let mut skipped = 0;
    for threads in [1, 2] {
        let r = renderer(&store, &tf, None, threads);
        with_threads(threads, || {
            let mut at = 0;
            for &(t, p, proj) in &views {
                let cam = camera(&r, t, p, proj, 56, 48);
                for shade in [false, true] {
                    for step in [0.5, 1.0] {
                        let what = format!("{threads}t ({t},{p}) shade {shade} step {step}");
                        let (on, counts) = assert_widths_match_scalar(&what, |caster| {
                            let (img, s) = r
                                .render(&cam, &tf.weights, &pre(step, caster, shade, true))
                                .unwrap();
                            (img, (s.samples, s.samples_skipped))
                        });
                        // Passing cells unread changes no bit: what it skips adds nothing.
                        for caster in [CasterKind::Scalar, CasterKind::Simd8] {
                            let (off, s) = r
                                .render(&cam, &tf.weights, &pre(step, caster, shade, false))
                                .unwrap();
                            assert!(
                                same_bits(&on, &off),
                                "{what} {caster:?}: skipping changed the image by {}",
                                max_abs(&on, &off)
                            );
                            assert_eq!(s.samples_skipped, 0);
                            assert_eq!(counts.0 + counts.1, s.samples, "{what}: passed samples");
                        }
                        skipped += counts.1;
                        // Pre is not post: the spike shows differently.
                        let post = FrameSettings {
                            classify: Classify::Post,
                            ..pre(step, CasterKind::Scalar, shade, true)
                        };
                        let p = render(&r, &cam, &tf.weights, &post);
                        assert!(max_abs(&on, &p) > 1e-3, "{what}: pre drew post's image");
                        if threads == 1 {
                            first_threads.push(on);
                        } else {
                            assert!(
                                same_bits(&first_threads[at], &on),
                                "{what}: thread counts differ"
                            );
                        }
                        at += 1;
                    }
                }
            }
        });
    }
    assert!(
        skipped > 0,
        "no cell was passed: the skipping was not exercised"
    );
}

#[test]
fn pre_is_near_the_f64_pre_reference_and_nearer_the_judge_than_post() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path());
    let tf = spike_tf();
    let r = renderer(&store, &tf, None, 2);
    let vol = DenseVolume::load(r.store(), WeightedFamily::new(&tf, &tf.weights)).unwrap();
    let axis = r.tables().axis;
    let table = PreintBases::new(r.tables()).combine(&tf.weights);
    for (t, p) in [(60.0, 30.0), (115.0, -70.0)] {
        let cam = camera(&r, t, p, Projection::Ortho, 64, 64);
        let judge = render_reference(
            &vol,
            WeightedFamily::new(&tf, &tf.weights),
            &cam,
            r.spacing(),
            1.0 / 16.0,
            false,
        );
        for step in [1.0, 2.0] {
            let what = format!("({t},{p}) step {step}");
            let reference = render_reference_preint(
                &vol,
                &table,
                axis,
                &cam,
                r.spacing(),
                step,
                PreintSegments::FromEntry {
                    attenuated: false,
                    jitter: false,
                },
            );
            let planes = render_reference_preint(
                &vol,
                &table,
                axis,
                &cam,
                r.spacing(),
                step,
                PreintSegments::CasterPlanes,
            );
            let cast = render(
                &r,
                &cam,
                &tf.weights,
                &pre(step, CasterKind::Simd, false, true),
            );
            let post = FrameSettings {
                classify: Classify::Post,
                ..pre(step, CasterKind::Simd, false, true)
            };
            let post = render(&r, &cam, &tf.weights, &post);
            let (e_pre, e_post) = (rmse(&cast, &judge), rmse(&post, &judge));
            let to_reference = rmse(&cast, &reference);
            let (to_planes, planes_max) = (rmse(&cast, &planes), max_abs(&cast, &planes));
            eprintln!(
                "{what}: pre {e_pre:.4} post {e_post:.4} against the judge; against the f64 \
                 pre {to_reference:.4}, on the casters' planes {to_planes:.5} (max {planes_max:.4})"
            );
            // Nearer the judge than post at the same step, by a clear margin (measured:
            // 0.48–0.49× post's RMSE).
            assert!(
                e_pre < 0.7 * e_post,
                "{what}: pre {e_pre} not below post {e_post}"
            );
            // The f64 pre reference from each ray's entry differs from the casters by the
            // phase of its samples (up to a step: the spike's thin shells move with it).
            assert!(
                to_reference < 0.5 * e_post,
                "{what}: {to_reference} from the f64 pre"
            );
            if step <= 1.0 {
                // On the casters' own planes, only the f32 table (linear inside a value
                // cell), f32 compositing and early termination (< 1/256 left) differ:
                // measured RMSE ≤ 1.5e-4, max 0.011.
                assert!(
                    to_planes < 1e-3,
                    "{what}: RMSE {to_planes} from the f64 planes"
                );
                assert!(
                    planes_max < 0.03,
                    "{what}: max {planes_max} from the f64 planes"
                );
            }
        }
    }
}

#[test]
fn pre_culling_stays_within_one_minus_t() {
    let dir = tempfile::tempdir().unwrap();
    let store = phantom(dir.path());
    let tf = spike_tf();
    let r = renderer(&store, &tf, None, 2);
    let cam = camera(&r, 60.0, 30.0, Projection::Ortho, 64, 64);
    let none = render(
        &r,
        &cam,
        &tf.weights,
        &pre(1.0, CasterKind::Simd, false, true),
    );
    for cull in [CullMode::Feedback, CullMode::Exact] {
        let threshold = 0.9;
        let s = FrameSettings {
            cull,
            threshold,
            ..pre(1.0, CasterKind::Simd, false, true)
        };
        let culled = render(&r, &cam, &tf.weights, &s);
        let d = max_abs(&culled, &none);
        assert!(d <= (1.0 - threshold) as f32 + 1e-5, "{cull:?}: {d}");
    }
}
