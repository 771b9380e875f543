//! Paging bricks in: per-worker caches of decoded bricks, each worker owning the bricks at
//! its ranks along a space-filling curve (the paper's 4.1), and the cutting of a frame's
//! visible list into spans that fit the caches.

use crate::error::Result;
use crate::frame::FrameContext;
use pofvol_bricks::{Brick, BrickCache, CacheCounters, Curve, DecodedBrick, Store};
use rayon::prelude::*;
use std::sync::Mutex;

/// The workers' brick caches and which worker owns each brick.
pub(crate) struct Pager {
    caches: Vec<Mutex<BrickCache>>,
    /// Worker owning each brick of each level: its rank along the level's curve mod
    /// workers. Caches are keyed by (level, id), so one cache holds bricks of any level.
    owner: Vec<Vec<u16>>,
}

impl Pager {
    /// `cache_bytes` of decoded bricks shared out over `threads` workers, the bricks of
    /// `store` dealt along `curve`.
    pub(crate) fn new(store: &Store, cache_bytes: usize, threads: usize, curve: Curve) -> Pager {
        let owner = (0..store.levels())
            .map(|l| {
                curve
                    .ranks(store.level(l).grid().counts)
                    .iter()
                    .map(|&r| (r as usize % threads) as u16)
                    .collect()
            })
            .collect();
        let caches = (0..threads)
            .map(|_| Mutex::new(BrickCache::new(cache_bytes / threads)))
            .collect();
        Pager { caches, owner }
    }

    /// Number of workers.
    pub(crate) fn workers(&self) -> usize {
        self.caches.len()
    }

    /// The worker owning brick `id` of `level`.
    pub(crate) fn owner(&self, level: u8, id: u32) -> u16 {
        self.owner[level as usize][id as usize]
    }

    /// What a cache charges for one decoded brick of `store` (`Brick::cost_for`).
    pub(crate) fn brick_cost(store: &Store) -> usize {
        let g = store.grid();
        let narrow = store.header().dtype.narrow_offset().is_some();
        Brick::cost_for(g.brick as usize, g.apron as usize, narrow)
    }

    /// The caches' budgets, summed.
    pub(crate) fn budget(&self) -> usize {
        self.caches.iter().map(|c| c.lock().unwrap().budget()).sum()
    }

    /// The bytes the caches hold, summed.
    pub(crate) fn used_bytes(&self) -> u64 {
        self.caches
            .iter()
            .map(|c| c.lock().unwrap().used_bytes() as u64)
            .sum()
    }

    /// Counters of every worker's cache, summed.
    pub(crate) fn counters(&self) -> CacheCounters {
        let mut t = CacheCounters::default();
        for c in &self.caches {
            let c = c.lock().unwrap().counters();
            t.hits += c.hits;
            t.misses += c.misses;
            t.bytes_read += c.bytes_read;
        }
        t
    }

    /// Cuts the visible list into the spans a frame pages in and casts one after another:
    /// at most `fits` bricks each (what the caches hold), and at most `chunk` bricks that
    /// must be read. Bricks already cached cost no I/O, so they do not end a span: a warm
    /// frame is one span, cast over all tiles at once (no barrier between spans, no tile
    /// idle while another works), and a cold one still checks for terminated pixels before
    /// each `chunk` of reads.
    pub(crate) fn spans<'v>(
        &self,
        ctx: &FrameContext,
        visible: &'v [usize],
        chunk: usize,
        fits: usize,
    ) -> Vec<&'v [usize]> {
        let caches: Vec<_> = self.caches.iter().map(|c| c.lock().unwrap()).collect();
        let mut spans = Vec::new();
        let (mut start, mut reads) = (0, 0);
        for (k, &b) in visible.iter().enumerate() {
            let b = &ctx.bricks[b];
            let cached = caches[b.worker as usize].contains_level(b.level as usize, b.id);
            if k - start == fits || (!cached && reads == chunk) {
                spans.push(&visible[start..k]);
                (start, reads) = (k, 0);
            }
            reads += usize::from(!cached);
        }
        if start < visible.len() {
            spans.push(&visible[start..]);
        }
        spans
    }

    /// Decodes the bricks `part` (indices into ctx.bricks) of `store`: each worker pages in
    /// its own bricks through its own cache, in parallel; no lock is shared between workers.
    /// `taken[w]` counts the bricks worker w has handed out this frame; beyond what its
    /// cache can hold, bricks are decoded without being kept (see `BrickCache::get_with`).
    pub(crate) fn page_in(
        &self,
        store: &Store,
        ctx: &FrameContext,
        part: &[usize],
        taken: &mut [usize],
    ) -> Result<Vec<DecodedBrick>> {
        let n = self.caches.len();
        let per_brick = Pager::brick_cost(store);
        let mut mine: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (slot, &b) in part.iter().enumerate() {
            mine[ctx.bricks[b].worker as usize].push(slot);
        }
        let loaded: Vec<Result<Vec<(usize, DecodedBrick)>>> = mine
            .par_iter()
            .zip(taken.par_iter_mut())
            .enumerate()
            .map(|(w, (slots, taken))| {
                let mut cache = self.caches[w].lock().unwrap();
                let fits = cache.budget() / per_brick.max(1);
                slots
                    .iter()
                    .map(|&slot| {
                        let keep = *taken < fits;
                        *taken += 1;
                        let b = &ctx.bricks[part[slot]];
                        Ok((
                            slot,
                            cache.get_level_with(store, b.level as usize, b.id, keep)?,
                        ))
                    })
                    .collect()
            })
            .collect();
        let mut out: Vec<Option<DecodedBrick>> = vec![None; part.len()];
        for l in loaded {
            for (slot, b) in l? {
                out[slot] = Some(b);
            }
        }
        Ok(out
            .into_iter()
            .map(|b| b.expect("every slot loaded"))
            .collect())
    }
}
