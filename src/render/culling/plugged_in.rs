//! A culling mode is one file: cullers written here, outside the loop and outside `driver`,
//! run in the frame's one streaming loop (`Renderer::stream`) untouched, and the loop counts
//! what they cull by cause. The throwaway mode culls every other placed brick, in its
//! pre-pass or in each batch's decision.

use super::termination::termination_round;
use super::{Culler, Driver, Fate, Prepass, Round, Schedule, Verdict};
use crate::camera::{Camera, Projection};
use crate::error::Result;
use crate::frame::FrameSettings;
use crate::image::Image;
use crate::render::Renderer;
use crate::stats::FrameStats;
use crate::synth::PhantomSource;
use crate::tf::TfFamily;
use pofvol_bricks::{ConvertOptions, Curve, Dtype, Store};
use std::path::Path;
use std::sync::Arc;

/// Culls the bricks at odd places of the frame's placed list: in the pre-pass, or else in
/// each batch's decision whatever early termination says; the rest as `--cull none`.
struct EveryOther {
    in_prepass: bool,
    schedule: Schedule,
}

impl Culler for EveryOther {
    fn prepass(&mut self, pre: &Prepass) -> Result<Vec<usize>> {
        let all = pre.everything();
        Ok(match self.in_prepass {
            true => all.into_iter().filter(|b| b % 2 == 0).collect(),
            false => all,
        })
    }

    fn schedule(&self) -> Schedule {
        self.schedule
    }

    fn round(&mut self, round: Round) -> Vec<Verdict> {
        let decides = round.decides;
        let mut verdicts = termination_round(round);
        if !self.in_prepass {
            for (v, &(_, bricks)) in verdicts.iter_mut().zip(decides) {
                for (fate, &b) in v.0.iter_mut().zip(bricks) {
                    if b % 2 == 1 {
                        *fate = Fate::Culled;
                    }
                }
            }
        }
        verdicts
    }
}

/// The frame's counts add up (`crates/cli/tests/feedback.rs`'s identities).
fn check_counts(st: &FrameStats) {
    assert_eq!(
        st.bricks_total,
        st.bricks_empty
            + st.bricks_offscreen
            + st.bricks_clipped
            + st.bricks_visible
            + st.bricks_culled
    );
    assert_eq!(
        st.bricks_culled,
        st.bricks_culled_pof + st.bricks_culled_feedback + st.bricks_terminated
    );
    assert_eq!(st.bricks_visible, st.bricks_cast);
    assert_eq!(st.visible_ids.len(), st.bricks_cast);
}

/// Culling a brick in the pre-pass or in a batch's decision, batched by the caches or in
/// fixed batches, gives the same image and samples; the loop counts the culled bricks under
/// the cause the culler gave (`bricks_culled_pof`, `bricks_culled_feedback`), exactly half of
/// the placed ones; and the throwaway mode really culls (its image is not `none`'s).
#[test]
fn a_culler_written_outside_the_loop_plugs_into_it() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("phantom.store");
    let mut src = PhantomSource::new([64, 64, 64], Dtype::U16, 1).unwrap();
    let opts = ConvertOptions {
        brick: 8,
        ..ConvertOptions::default()
    };
    pofvol_bricks::convert(&mut src, Path::new("phantom"), &store, &opts, &|_, _| {}).unwrap();
    let tf = TfFamily::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tf/cthead.json")).unwrap();
    let store = Arc::new(Store::open(&store).unwrap());
    let r = Renderer::new(store, &tf, None, 64 << 20, 2, Curve::Hilbert);
    let cam = Camera::new(60.0, -40.0, Projection::Ortho, r.extent(), 96, 80).unwrap();
    // `--cull none`, small batches: several rounds per frame.
    let s = FrameSettings {
        prefetch: 4,
        ..FrameSettings::plain()
    };
    let k = &tf.weights;
    let frame = |culler: EveryOther| -> (Image, FrameStats) {
        r.render_driven(&cam, k, &s, Driver::Streamed(Box::new(culler)))
            .unwrap()
    };
    let (none_img, none) = r.render(&cam, k, &s).unwrap();
    let placed =
        none.bricks_total - none.bricks_empty - none.bricks_offscreen - none.bricks_clipped;
    assert!(placed > 40, "{placed} bricks placed: too few to cull");
    let (pre_img, pre) = frame(EveryOther {
        in_prepass: true,
        schedule: Schedule::CacheSpans,
    });
    let (dec_img, dec) = frame(EveryOther {
        in_prepass: false,
        schedule: Schedule::FixedBatches,
    });
    for st in [&none, &pre, &dec] {
        check_counts(st);
    }
    assert_eq!(
        (pre.bricks_culled_pof, pre.bricks_culled_feedback),
        (placed / 2, 0)
    );
    assert_eq!(
        (dec.bricks_culled_pof, dec.bricks_culled_feedback),
        (0, placed / 2)
    );
    assert!(
        pre_img.pixels == dec_img.pixels,
        "culled before or in a batch: one image"
    );
    assert_eq!(pre.samples, dec.samples);
    assert!(
        pre_img.pixels != none_img.pixels,
        "the throwaway mode culls nothing visible"
    );
    assert!(pre.samples < none.samples);
}
