//! Occlusion feedback culling (`--cull feedback`, `cull::feedback`): POF culling first where
//! POFs exist, then each batch decided against the image composited so far plus the POF
//! bounds of the bricks decided but not yet cast, in rounds fused with casting
//! (`render::rounds`). Batches 0 and 1 are decided against the empty image; each round then
//! casts the next batch, and the one after it too if its bricks are in hand, each tile
//! deciding batch m + 2 as soon as it has cast batch m. Which batches share a round depends on
//! timing; the verdicts never do.

use super::{Culler, Prepass, Round, Schedule, Verdict};
use crate::cull::feedback::{FeedbackCull, PendingBounds};
use crate::error::Result;
use crate::pof::BrickBound;
use crate::render::rounds;
use glam::DVec3;
use std::sync::Mutex;

/// The feedback culler of one frame.
pub(crate) struct Feedback<'r> {
    /// Where the last frame's decision tiles wait for this frame's (the renderer's).
    spare: &'r Mutex<Option<FeedbackCull>>,
    threshold: f64,
    spacing: DVec3,
    /// Every placed brick's POF bound, where POFs exist (the pre-pass's).
    bounds: Option<Vec<BrickBound>>,
    /// The decision tiles, from the first round on.
    tiles: Option<FeedbackCull>,
}

impl<'r> Feedback<'r> {
    /// A culler at opacity `threshold`, world spacing `spacing`, reusing the decision tiles
    /// in `spare` and leaving its own there.
    pub(crate) fn new(
        spare: &'r Mutex<Option<FeedbackCull>>,
        threshold: f64,
        spacing: DVec3,
    ) -> Feedback<'r> {
        Feedback {
            spare,
            threshold,
            spacing,
            bounds: None,
            tiles: None,
        }
    }
}

impl Culler for Feedback<'_> {
    fn prepass(&mut self, pre: &Prepass) -> Result<Vec<usize>> {
        self.bounds = pre.bounds()?;
        Ok(match &self.bounds {
            Some(bounds) => pre.pof_cull(bounds),
            None => pre.everything(),
        })
    }

    fn schedule(&self) -> Schedule {
        Schedule::FixedBatches
    }

    fn round(&mut self, round: Round) -> Vec<Verdict> {
        let Feedback {
            spare,
            threshold,
            spacing,
            bounds,
            tiles,
        } = self;
        let (w, h) = (round.ctx.camera.width, round.ctx.camera.height);
        let cull = tiles.get_or_insert_with(|| {
            FeedbackCull::reuse(spare.lock().unwrap().take(), w, h, *threshold)
        });
        let pending = bounds.as_deref().map(|bounds| PendingBounds {
            bounds,
            spacing: *spacing,
        });
        let batches: Vec<_> = round
            .decides
            .iter()
            .map(|&(n, bricks)| cull.batch(n, bricks, pending.as_ref()))
            .collect();
        rounds::round(
            round.ctx,
            round.tiles,
            cull,
            round.casts,
            &batches,
            round.steps,
            round.stats,
        )
    }

    fn finish(&mut self) {
        if let Some(tiles) = self.tiles.take() {
            *self.spare.lock().unwrap() = Some(tiles);
        }
    }
}
