//! The streaming loop's rounds (`render::streaming`): which batches a round casts and which it
//! decides (`Plan`, the same for every culler), and feedback's round (`round`), casting fused
//! with deciding per decision tile.
//!
//! Batch n is decided against the image after batches ..n − 2 (`cull::feedback`), and a
//! tile's verdicts read only that tile's pixels. So once a decision tile has cast batch m it
//! can decide batch m + 2 at once, without waiting for the other tiles; and it can go on to
//! cast batch m + 1 (decided in an earlier round) and decide m + 3. Only the verdict of a
//! batch needs every tile (a brick is kept when any tile keeps it), and batch m + 2 is not
//! cast before the next round. A round is one parallel pass over the decision tiles: one
//! barrier per one or two batches instead of two per batch (a decision pass, then a cast
//! pass), which on two cores shared with other work is where a warm frame's time went.
//! The verdicts are those of deciding batch by batch over the whole image: each tile does the
//! same steps on the same pixels in the same order.

use super::culling::{Fate, Verdict};
use super::tiles::{CastBatch, TileBlock, TileSamples, Tiles, TILE};
use crate::cull::feedback::{Batch, DecisionTile, FeedbackCull, DECISION_TILE};
use crate::frame::FrameContext;
use crate::stats::FrameStats;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// One step of a round, done by every decision tile in order.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Step {
    /// Cast `casts[i]`.
    Cast(usize),
    /// Decide `decides[i]`.
    Decide(usize),
}

/// Which batches one round casts and which it decides (batch numbers, in order).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct Plan {
    /// Batches cast, in order.
    pub cast: Vec<usize>,
    /// Batches decided, in order: batch c + 2 for each cast c (the first round: 0 and 1).
    pub decide: Vec<usize>,
}

impl Plan {
    /// The first round of a frame of `batches` batches: it casts nothing and decides batches
    /// 0 and 1, against the empty image.
    pub(super) fn first(batches: usize) -> Plan {
        Plan {
            cast: Vec::new(),
            decide: (0..batches.min(2)).collect(),
        }
    }

    /// The round after this one, if any batch is left to cast: the oldest batch decided and
    /// not cast, and the one after it too if `ready` says its bricks are in hand (asked only
    /// of a batch that exists); each cast c lets the round decide batch c + 2.
    pub(super) fn next(&self, batches: usize, ready: impl FnOnce(usize) -> bool) -> Option<Plan> {
        let next = self.cast.last().map_or(0, |&c| c + 1);
        if next >= batches {
            return None;
        }
        let mut cast = vec![next];
        if next + 1 < batches && ready(next + 1) {
            cast.push(next + 1);
        }
        let decide = cast
            .iter()
            .map(|&c| c + 2)
            .filter(|&n| n < batches)
            .collect();
        Some(Plan { cast, decide })
    }

    /// What every decision tile does in this round, in order: the casts (in order), each
    /// followed by the decision it makes possible, so that a tile decides batch n on its
    /// image holding batches ..n − 1 and no later one (decisions that wait for no cast of
    /// this round first).
    pub(super) fn steps(&self) -> Vec<Step> {
        let (cast, decide) = (&self.cast, &self.decide);
        let mut steps = Vec::new();
        let mut d = 0;
        while d < decide.len() && cast.iter().all(|&c| decide[d] < c + 2) {
            steps.push(Step::Decide(d));
            d += 1;
        }
        for (ci, &c) in cast.iter().enumerate() {
            steps.push(Step::Cast(ci));
            if d < decide.len() && decide[d] == c + 2 {
                steps.push(Step::Decide(d));
                d += 1;
            }
        }
        debug_assert_eq!(d, decide.len(), "every decision has its step");
        steps
    }
}

/// A tile kept the brick.
const KEPT: u8 = 1;
/// The brick covers a pixel of the tile that has not stopped.
const LIVE: u8 = 2;

/// What one decision tile did in a round.
struct TileRound {
    samples: TileSamples,
    /// Per decided batch, per slot: `KEPT` | `LIVE`; batch d's slots from `firsts[d]`.
    flags: Vec<u8>,
    cast: Duration,
    decide: Duration,
}

/// Runs `steps` over every decision tile of the frame in parallel and returns the verdicts
/// of `decides`, in order; samples go to `stats`, and the round's wall time to `ms_raycast`
/// and `ms_cull` in proportion to the time the tiles spent casting and deciding.
pub(crate) fn round(
    ctx: &FrameContext,
    tiles: &mut Tiles,
    feedback: &mut FeedbackCull,
    casts: &[CastBatch],
    decides: &[Batch],
    steps: &[Step],
    stats: &mut FrameStats,
) -> Vec<Verdict> {
    const _: () = assert!(
        DECISION_TILE.is_multiple_of(TILE),
        "a decision tile is whole cast tiles"
    );
    let t0 = Instant::now();
    let workers = stats.worker_samples.len();
    let blocks = tiles.blocks_mut(DECISION_TILE);
    let dtiles = feedback.tiles_mut();
    assert_eq!(blocks.len(), dtiles.len(), "the same squares");
    // Largest first, pulled by the pool's threads one at a time: a batch's bricks lie close
    // together on screen, so one block may hold half of a round's work, and it must not be
    // the last to start (rayon's halving of the range would start it anywhere).
    let work: Vec<usize> = blocks
        .iter()
        .map(|b| casts.iter().map(|c| b.bricks_in(c)).sum())
        .collect();
    let mut order: Vec<usize> = (0..blocks.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(work[k]));
    let jobs: Vec<Mutex<Option<_>>> = blocks
        .into_iter()
        .zip(dtiles.iter_mut())
        .map(|job| Mutex::new(Some(job)))
        .collect();
    let results: Vec<Mutex<Option<TileRound>>> = jobs.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    // Where each decided batch's slots start in a tile's flags: one allocation per tile and
    // round, not two per tile and batch.
    let mut firsts = Vec::with_capacity(decides.len() + 1);
    firsts.push(0);
    for batch in decides {
        firsts.push(firsts[firsts.len() - 1] + batch.bricks().len());
    }
    let slots = firsts[decides.len()];
    let widest = decides.iter().map(|b| b.bricks().len()).max().unwrap_or(0);
    let run = |(mut block, dtile): (TileBlock, &mut DecisionTile)| {
        debug_assert_eq!(block.origin(), dtile.origin());
        let mut out = TileRound {
            samples: TileSamples::new(workers),
            flags: vec![0; slots],
            cast: Duration::ZERO,
            decide: Duration::ZERO,
        };
        let mut keep = vec![false; widest];
        for &step in steps {
            let t = Instant::now();
            match step {
                Step::Cast(c) => {
                    block.cast(ctx, &casts[c], &mut out.samples);
                    out.cast += t.elapsed();
                }
                Step::Decide(d) => {
                    let batch = &decides[d];
                    let keep = &mut keep[..batch.bricks().len()];
                    keep.fill(false);
                    dtile.decide(ctx, batch, &block, keep);
                    let area = block.rect();
                    let flags = &mut out.flags[firsts[d]..firsts[d + 1]];
                    for ((f, &k), &bi) in flags.iter_mut().zip(keep.iter()).zip(batch.bricks()) {
                        let r = ctx.bricks[bi].rect;
                        *f = if k {
                            KEPT
                        } else if r.intersect(&area).is_none() || block.all_done(r) {
                            0
                        } else {
                            LIVE
                        };
                    }
                    out.decide += t.elapsed();
                }
            }
        }
        out
    };
    rayon::scope(|scope| {
        for _ in 0..rayon::current_num_threads() {
            scope.spawn(|_| {
                while let Some(&k) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let job = jobs[k].lock().unwrap().take().expect("each block once");
                    *results[k].lock().unwrap() = Some(run(job));
                }
            });
        }
    });
    let done: Vec<TileRound> = results
        .into_iter()
        .map(|r| r.into_inner().unwrap().expect("every block ran"))
        .collect();
    let (mut cast, mut decide) = (Duration::ZERO, Duration::ZERO);
    for d in &done {
        d.samples.add_to(stats);
        cast += d.cast;
        decide += d.decide;
    }
    // Per slot, what any tile said.
    let mut any = vec![0u8; slots];
    for d in &done {
        for (a, &f) in any.iter_mut().zip(&d.flags) {
            *a |= f;
        }
    }
    let verdicts = (0..decides.len())
        .map(|k| {
            // Kept where some tile keeps it; terminated where every pixel it covers had
            // stopped when it was decided; culled by the image otherwise.
            let said = &any[firsts[k]..firsts[k + 1]];
            let fate = |&f: &u8| match f {
                _ if f & KEPT != 0 => Fate::Kept,
                _ if f & LIVE == 0 => Fate::Terminated,
                _ => Fate::Culled,
            };
            Verdict(said.iter().map(fate).collect())
        })
        .collect();
    let wall = t0.elapsed().as_secs_f64() * 1e3;
    let busy = (cast + decide).as_secs_f64().max(1e-12);
    let cast_share = cast.as_secs_f64() / busy;
    stats.ms_raycast += wall * cast_share;
    stats.ms_cull += wall * (1.0 - cast_share);
    verdicts
}
