//! The reader stage of a streaming frame: one reader thread per worker pages in that worker's
//! own bricks (static curve ownership, its own cache: `paging`) while the frame's threads cast
//! the batch before. The frame hands it batches in visibility order (`request`) and takes
//! them back, decoded, in the same order (`collect`); it never asks for more than two batches
//! at once, so the lookahead is bounded by the batch size.
//!
//! Why threads of its own and crossbeam channels rather than rayon tasks: reading from the
//! store's map blocks on page faults, and a blocked rayon thread is a caster lost; the
//! readers sit outside the pool, so the casters keep both cores while the disk works, and the
//! decoding competes for CPU only when there is CPU to take. What is read, and into which
//! cache, is decided before a batch is requested, so nothing about the image depends on when
//! a reader finishes.
//!
//! A batch whose every brick is already cached (every batch of a warm frame) skips the
//! readers: it is paged in (cache hits only) on the frame's thread when it is requested. The
//! batches and their decisions are the same either way; what is saved is two thread
//! hand-offs per batch, which on a loaded host wait for the scheduler.

use super::paging::{Pager, Read, Slots};
use crate::error::{Error, Result};
use crossbeam::channel::{bounded, unbounded, Receiver, Sender};
use pofvol_bricks::{DecodedBrick, Store};
use rayon::prelude::*;
use std::collections::HashMap;
use std::thread::Scope;
use std::time::Instant;

/// Batches a reader may hold queued: the one being read and the next.
const QUEUED: usize = 2;

struct Request {
    batch: usize,
    reads: Vec<Read>,
}

struct Reply {
    batch: usize,
    loaded: Result<Vec<(usize, DecodedBrick)>>,
    /// When the reader started and ended the request.
    span: (Instant, Instant),
}

/// The reader threads of one frame and the batches in flight.
pub(crate) struct BrickStream<'e> {
    /// Per worker, its reader's queue.
    requests: Vec<Sender<Request>>,
    /// For batches already cached: paged in when requested, on this thread.
    pager: &'e Pager,
    store: &'e Store,
    replies: Receiver<Reply>,
    /// Per batch in flight: its bricks so far, the worker replies still missing, and the
    /// first fault a reader met in it.
    open: HashMap<usize, (Slots, usize, Option<Error>)>,
    /// When some reader was busy this frame.
    busy: Vec<(Instant, Instant)>,
    /// Time the frame waited in `collect`, ms.
    waited: f64,
}

impl<'e> BrickStream<'e> {
    /// Starts one reader per worker of `pager` inside `scope`; they end when the stream is
    /// dropped.
    pub(crate) fn start<'s>(
        scope: &'s Scope<'s, 'e>,
        pager: &'e Pager,
        store: &'e Store,
    ) -> BrickStream<'e>
    where
        'e: 's,
    {
        let (reply_tx, replies) = unbounded();
        let requests = (0..pager.workers())
            .map(|w| {
                let (tx, rx) = bounded::<Request>(QUEUED);
                let reply_tx = reply_tx.clone();
                scope.spawn(move || {
                    for req in rx {
                        let t = Instant::now();
                        let loaded = pager.read_own(w, store, &req.reads);
                        let span = (t, Instant::now());
                        let reply = Reply {
                            batch: req.batch,
                            loaded,
                            span,
                        };
                        if reply_tx.send(reply).is_err() {
                            return;
                        }
                    }
                });
                tx
            })
            .collect();
        BrickStream {
            requests,
            pager,
            store,
            replies,
            busy: Vec::new(),
            open: HashMap::new(),
            waited: 0.0,
        }
    }

    /// Asks the readers for batch `batch` of `len` bricks, `plan` saying which worker reads
    /// which (`Pager::plan`); a batch already cached is paged in here and now. At most two
    /// batches may be open at once.
    pub(crate) fn request(&mut self, batch: usize, len: usize, plan: Vec<Vec<Read>>) {
        debug_assert!(self.open.len() < QUEUED, "the lookahead is two batches");
        if self.pager.cached_now(&plan) {
            let (pager, store) = (self.pager, self.store);
            let t = Instant::now();
            let mut slots = Slots::new(len);
            let mut fault = None;
            // Each worker's hits from its own cache, in parallel (as `Pager::page_in`).
            let loaded: Vec<_> = plan
                .par_iter()
                .enumerate()
                .filter(|(_, r)| !r.is_empty())
                .map(|(w, reads)| pager.read_own_hits(w, store, reads))
                .collect();
            for l in loaded {
                match l {
                    Ok(l) => slots.fill(l),
                    Err(e) => fault = fault.or(Some(e)),
                }
            }
            self.busy.push((t, Instant::now()));
            self.open.insert(batch, (slots, 0, fault));
            return;
        }
        let mut asked = 0;
        for (w, reads) in plan.into_iter().enumerate() {
            if reads.is_empty() {
                continue;
            }
            asked += 1;
            // A reader only stops when the stream is dropped, so the send succeeds.
            self.requests[w]
                .send(Request { batch, reads })
                .expect("reader alive");
        }
        self.open.insert(batch, (Slots::new(len), asked, None));
    }

    /// Whether batch `batch` (open) is in hand: `collect` would not wait.
    pub(crate) fn ready(&mut self, batch: usize) -> bool {
        while let Ok(reply) = self.replies.try_recv() {
            self.take(reply);
        }
        self.open[&batch].1 == 0
    }

    /// Files one reader's reply with its batch.
    fn take(&mut self, reply: Reply) {
        let entry = self.open.get_mut(&reply.batch).expect("an open batch");
        entry.1 -= 1;
        match reply.loaded {
            Ok(l) => entry.0.fill(l),
            Err(e) => entry.2 = entry.2.take().or(Some(e)),
        }
        self.busy.push(reply.span);
    }

    /// Waits for batch `batch` and returns its bricks in the order they were requested.
    pub(crate) fn collect(&mut self, batch: usize) -> Result<Vec<DecodedBrick>> {
        let t = Instant::now();
        while self.open[&batch].1 > 0 {
            let reply = self
                .replies
                .recv()
                .expect("readers alive while the stream is");
            self.take(reply);
        }
        self.waited += t.elapsed().as_secs_f64() * 1e3;
        let (slots, _, fault) = self.open.remove(&batch).expect("an open batch");
        match fault {
            Some(e) => Err(e),
            None => Ok(slots.finish()),
        }
    }

    /// Wall time of the reader stage so far, ms: how long at least one reader was busy.
    pub(crate) fn ms_read(&self) -> f64 {
        let mut spans = self.busy.clone();
        spans.sort_by_key(|s| s.0);
        let mut total = std::time::Duration::ZERO;
        let mut open: Option<(Instant, Instant)> = None;
        for (a, b) in spans {
            open = match open {
                Some((s, e)) if a <= e => Some((s, e.max(b))),
                Some((s, e)) => {
                    total += e - s;
                    Some((a, b))
                }
                None => Some((a, b)),
            };
        }
        if let Some((s, e)) = open {
            total += e - s;
        }
        total.as_secs_f64() * 1e3
    }

    /// Time the frame waited for the readers, ms.
    pub(crate) fn ms_waited(&self) -> f64 {
        self.waited
    }
}
