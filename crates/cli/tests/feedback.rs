//! Feedback culling and the streaming frame: the same bits for any thread count and on every
//! frame at a given lookahead, stats that add up, and no pixel moved beyond 1 − T without
//! POFs (with POFs: `tests/pof.rs`, `culling_error`).

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::render::{CasterKind, CullMode, FrameSettings, Renderer};
use pofvol::stats::FrameStats;
use pofvol::tf::TfFamily;
use pofvol_bricks::{Curve, Store};
use std::sync::Arc;

fn feedback(prefetch: usize, threshold: f64) -> FrameSettings {
    FrameSettings {
        cull: CullMode::Feedback,
        caster: CasterKind::Simd,
        threshold,
        prefetch,
        ..FrameSettings::plain()
    }
}

/// The store's counts add up, and every brick cast was paged exactly once.
fn check_counts(st: &FrameStats, paged: u64) {
    assert_eq!(
        st.bricks_total,
        st.bricks_empty + st.bricks_offscreen + st.bricks_visible + st.bricks_culled
    );
    assert_eq!(
        st.bricks_culled,
        st.bricks_culled_pof + st.bricks_culled_feedback + st.bricks_terminated
    );
    assert_eq!(st.bricks_visible, st.bricks_cast);
    assert_eq!(paged, st.bricks_cast as u64, "bricks paged vs cast");
}

#[test]
fn feedback_frames_are_the_same_bits_for_any_thread_count_and_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let Some(store) = cthead(dir.path()) else {
        assert!(std::env::var("CI").is_err(), "CI needs ../shared/data");
        return;
    };
    let tf = cthead_tf();
    for prefetch in [3, 40] {
        let mut want: Option<(Vec<[f32; 4]>, usize, usize)> = None;
        // A budget of a third of the visible bricks: later frames are part warm, part cold,
        // and the cold part is read in other batches than in the first frame. A budget that
        // holds everything: later frames are warm (no reader stage at all).
        for (n, budget) in [(1, 3 << 20), (2, 3 << 20), (3, 3 << 20), (2, 256 << 20)] {
            let s = Arc::new(Store::open(&store).unwrap());
            let r = Renderer::new(s, &tf, None, budget, n, Curve::Hilbert);
            with_threads(n, || {
                let cam = camera(&r, 70.0, -50.0, Projection::Ortho, 96, 80);
                for frame in 0..3 {
                    let before = r.cache_counters();
                    let (img, st) = r
                        .render(&cam, &tf.weights, &feedback(prefetch, 0.9))
                        .unwrap();
                    let after = r.cache_counters();
                    check_counts(&st, after.hits + after.misses - before.hits - before.misses);
                    assert!(st.bricks_culled_feedback > 0, "feedback culled nothing");
                    let got = (img.pixels, st.bricks_cast, st.bricks_culled_feedback);
                    match &want {
                        None => want = Some(got),
                        Some(w) => {
                            let same = w.0.len() == got.0.len()
                                && w.0
                                    .iter()
                                    .zip(&got.0)
                                    .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits));
                            assert!(
                                same,
                                "prefetch {prefetch}, {n} threads, frame {frame}: other bits"
                            );
                            assert_eq!((w.1, w.2), (got.1, got.2), "other bricks cast");
                        }
                    }
                }
            });
        }
    }
}

#[test]
fn feedback_without_pofs_changes_no_pixel_beyond_the_threshold() {
    let dir = tempfile::tempdir().unwrap();
    let Some(store) = cthead(dir.path()) else {
        assert!(std::env::var("CI").is_err(), "CI needs ../shared/data");
        return;
    };
    let tf = cthead_tf();
    let r = renderer(&store, &tf, None, 2);
    let mut rng = Rng(17);
    let (mut excess, mut culled, mut terminated) = (f32::MIN, 0, 0);
    for v in 0..6 {
        let (theta, phi) = rng.view();
        let proj = if v % 2 == 0 {
            Projection::Ortho
        } else {
            Projection::Perspective { fov: 30.0 }
        };
        let cam = camera(&r, theta, phi, proj, 112, 112);
        let k = vec![0.2 + 3.0 * rng.f64(), 0.2 + 3.0 * rng.f64()];
        let threshold = 0.5 + 0.49 * rng.f64();
        let prefetch = 1 + (rng.f64() * 60.0) as usize;
        let none = FrameSettings {
            cull: CullMode::None,
            ..feedback(prefetch, threshold)
        };
        let (full, _) = r.render(&cam, &k, &none).unwrap();
        let (img, st) = r.render(&cam, &k, &feedback(prefetch, threshold)).unwrap();
        assert_eq!(st.bricks_culled_pof, 0, "no POFs, no POF culling");
        excess = excess.max(max_abs(&full, &img) - (1.0 - threshold as f32));
        culled += st.bricks_culled_feedback;
        terminated += st.bricks_terminated;
    }
    eprintln!("beyond 1 − T: {excess:.4}; culled by feedback {culled}, terminated {terminated}");
    assert!(excess <= 2.0 / 255.0, "a pixel moved {excess} beyond 1 − T");
    assert!(culled > 0, "feedback culled nothing");
}

#[test]
fn feedback_on_an_opaque_block_reads_what_the_oracle_reads() {
    // A solid slab in front of more material: after the first batches are cast, the real
    // image is opaque everywhere the slab covers, so one batch of lag is all that is read
    // beyond the oracle.
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [48, 48, 48], 8, |_, _, z| {
        if z < 12.0 {
            200.0
        } else {
            120.0
        }
    });
    let tf = TfFamily::parse(
        r#"{"bases": [{"opacity": [[100, 0.05], [150, 0.05], [190, 0.9], [255, 0.9]]}]}"#,
    )
    .unwrap();
    let r = renderer(&store, &tf, None, 2);
    let cam = camera(&r, 180.0, 0.0, Projection::Ortho, 64, 64);
    let s = |cull, prefetch| FrameSettings {
        cull,
        prefetch,
        ..FrameSettings::plain()
    };
    let (_, ex) = r.render(&cam, &[1.0], &s(CullMode::Exact, 1)).unwrap();
    let (_, none) = r.render(&cam, &[1.0], &s(CullMode::None, 1)).unwrap();
    for prefetch in [1, 8, 36] {
        let (_, fb) = r
            .render(&cam, &[1.0], &s(CullMode::Feedback, prefetch))
            .unwrap();
        eprintln!(
            "prefetch {prefetch}: cast {} (oracle {}, none {})",
            fb.bricks_cast, ex.bricks_cast, none.bricks_cast
        );
        assert!(
            fb.bricks_cast <= ex.bricks_cast + 2 * prefetch,
            "prefetch {prefetch}: feedback cast {} vs the oracle's {}",
            fb.bricks_cast,
            ex.bricks_cast
        );
    }
    assert!(
        none.bricks_cast > ex.bricks_cast + 72,
        "the slab must hide bricks"
    );
}
