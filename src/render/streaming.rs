//! Stages 3 and 4 of a streamed frame, the one loop every culler runs in (`culling`): the
//! candidates cut into batches (`culling::Schedule`), each batch decided by the culler, read
//! by the reader stage (`stream`) one batch ahead, and cast in order. Round by round
//! (`rounds::Plan`): batches 0 and 1 are decided against the empty image; each round then
//! casts the next batch (and the one after it too, where the schedule allows and its bricks
//! are in hand) and decides batch c + 2 for each batch c it casts; the decided batches' kept
//! bricks are then asked of the readers. So batch n is decided once batch n − 2 is cast, and
//! read while batch n − 1 is cast.

use super::culling::{Culler, Fate, Round, Schedule, Verdict};
use super::paging::Pager;
use super::rounds::Plan;
use super::stream::BrickStream;
use super::tiles::Tiles;
use super::{ms, Renderer};
use crate::error::Result;
use crate::frame::{FrameContext, FrameSettings};
use crate::stats::FrameStats;
use std::collections::VecDeque;
use std::time::Instant;

impl Renderer {
    /// Stages 3 and 4 of a frame whose `candidates` (indices into ctx.bricks, visibility
    /// order) `culler` kept in its pre-pass: decided batch by batch by `culler`, read, cast
    /// into `tiles`; each decided brick counted into `stats` by its fate.
    pub(super) fn stream(
        &self,
        ctx: &FrameContext,
        candidates: &[usize],
        culler: &mut dyn Culler,
        s: &FrameSettings,
        tiles: &mut Tiles,
        stats: &mut FrameStats,
    ) -> Result<()> {
        let workers = self.pager.workers();
        let per_brick = Pager::brick_cost(&self.store).max(1);
        let fits = (self.pager.budget() / per_brick).max(workers).max(1);
        // Two batches are in flight at once: together they fit the caches.
        let prefetch = s.prefetch.clamp(1, (fits / 2).max(1));
        let schedule = culler.schedule();
        let batches: Vec<&[usize]> = match schedule {
            Schedule::CacheSpans => self.pager.spans(ctx, candidates, prefetch, fits),
            Schedule::FixedBatches => candidates.chunks(prefetch).collect(),
        };
        let p = self.store.grid().padded();
        let mut taken = vec![0usize; workers];
        std::thread::scope(|scope| -> Result<()> {
            let mut stream = BrickStream::start(scope, &self.pager, &self.store);
            // The kept bricks of the batches decided and asked for, not yet cast, in order.
            let mut ahead = VecDeque::new();
            // Counts batch n's verdict by cause and asks the readers for its kept bricks.
            let mut settle =
                |n: usize, v: Verdict, stream: &mut BrickStream, stats: &mut FrameStats| {
                    let t = Instant::now();
                    let mut kept = Vec::with_capacity(v.0.len());
                    for (&fate, &b) in v.0.iter().zip(batches[n]) {
                        match fate {
                            Fate::Kept => kept.push(b),
                            Fate::Terminated => stats.bricks_terminated += 1,
                            Fate::Culled => stats.bricks_culled_feedback += 1,
                        }
                    }
                    stats
                        .visible_ids
                        .extend(kept.iter().map(|&b| ctx.bricks[b].id));
                    let plan = self.pager.plan(&self.store, ctx, &kept, &mut taken);
                    stream.request(n, kept.len(), plan);
                    stats.ms_cull += ms(t);
                    kept
                };
            let mut plan = Plan::first(batches.len());
            loop {
                let Plan { cast, decide } = &plan;
                let data = cast
                    .iter()
                    .map(|&n| stream.collect(n))
                    .collect::<Result<Vec<_>>>()?;
                let parts: Vec<Vec<usize>> = cast
                    .iter()
                    .map(|_| {
                        ahead
                            .pop_front()
                            .expect("each batch asked for before it is cast")
                    })
                    .collect();
                let t_prep = Instant::now();
                let casts: Vec<_> = parts
                    .iter()
                    .zip(&data)
                    .map(|(part, d)| tiles.prepare(ctx, part, d, p, s.caster))
                    .collect();
                stats.ms_raycast += ms(t_prep);
                let decides: Vec<(usize, &[usize])> =
                    decide.iter().map(|&n| (n, batches[n])).collect();
                let steps = plan.steps();
                let verdicts = culler.round(Round {
                    ctx,
                    tiles,
                    casts: &casts,
                    decides: &decides,
                    steps: &steps,
                    stats,
                });
                debug_assert_eq!(verdicts.len(), decide.len(), "a verdict per decided batch");
                stats.bricks_cast += parts.iter().map(Vec::len).sum::<usize>();
                drop(casts);
                drop(data);
                for (&n, v) in decide.iter().zip(verdicts) {
                    ahead.push_back(settle(n, v, &mut stream, stats));
                }
                let pairs = schedule == Schedule::FixedBatches;
                match plan.next(batches.len(), |n| pairs && stream.ready(n)) {
                    Some(following) => plan = following,
                    None => break,
                }
            }
            stats.ms_io += stream.ms_read();
            stats.ms_io_wait += stream.ms_waited();
            Ok(())
        })?;
        culler.finish();
        Ok(())
    }
}
