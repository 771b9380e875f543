//! Culling by early ray termination alone (`--cull none`): every placed brick is a
//! candidate, and a batch drops the bricks whose every pixel had stopped when it was decided.
//! Exact (such a brick would add nothing), so its batches may follow the caches.

use super::{Culler, Fate, Prepass, Round, Schedule, Verdict};
use crate::error::Result;
use crate::render::rounds::Step;
use std::time::Instant;

/// No culling but early ray termination.
pub(crate) struct TerminationOnly;

impl Culler for TerminationOnly {
    fn prepass(&mut self, pre: &Prepass) -> Result<Vec<usize>> {
        Ok(pre.everything())
    }

    fn schedule(&self) -> Schedule {
        Schedule::CacheSpans
    }

    fn round(&mut self, round: Round) -> Vec<Verdict> {
        termination_round(round)
    }
}

/// A round whose decisions read only which pixels have stopped: each step in turn over the
/// whole image (a cast over all tiles in parallel; a decision on this thread, a brick
/// terminated when every pixel of its footprint has stopped, kept otherwise).
pub(crate) fn termination_round(round: Round) -> Vec<Verdict> {
    let Round {
        ctx,
        tiles,
        casts,
        decides,
        steps,
        stats,
    } = round;
    let mut verdicts = Vec::with_capacity(decides.len());
    for &step in steps {
        let t = Instant::now();
        match step {
            Step::Cast(c) => {
                if !casts[c].is_empty() {
                    tiles.cast_prepared(ctx, &casts[c], stats);
                }
                stats.ms_raycast += t.elapsed().as_secs_f64() * 1e3;
            }
            Step::Decide(d) => {
                let fates = decides[d]
                    .1
                    .iter()
                    .map(|&b| match tiles.all_done(ctx.bricks[b].rect) {
                        true => Fate::Terminated,
                        false => Fate::Kept,
                    })
                    .collect();
                verdicts.push(Verdict(fates));
                stats.ms_cull += t.elapsed().as_secs_f64() * 1e3;
            }
        }
    }
    verdicts
}
