//! Paging bricks in: per-worker caches of decoded bricks, each worker owning the bricks at
//! its ranks along a space-filling curve (the paper's 4.1), and the cutting of a frame's
//! visible list into spans that fit the caches.

use crate::error::Result;
use crate::frame::FrameContext;
use pofvol_bricks::{Brick, BrickCache, CacheCounters, Curve, DecodedBrick, Store};
use rayon::prelude::*;
use std::sync::{Mutex, OnceLock};

/// The workers' brick caches and which worker owns each brick.
pub(crate) struct Pager {
    caches: Vec<Mutex<BrickCache>>,
    /// Worker owning each brick of each level: its rank along the level's curve mod
    /// workers, computed on the level's first use (ranking level 0 of a 32 GiB volume, 4 M
    /// bricks, costs a second; a frame drawn at level 3 never needs it). Caches are keyed
    /// by (level, id), so one cache holds bricks of any level.
    owner: Vec<OnceLock<Vec<u16>>>,
    /// Brick counts per axis of each level, and the curve bricks are dealt along.
    counts: Vec<[u32; 3]>,
    curve: Curve,
    /// Each worker's cache budget, bytes (kept here so that planning a batch never waits
    /// for a cache lock that a reader holds).
    budget_each: usize,
}

impl Pager {
    /// `cache_bytes` of decoded bricks shared out over `threads` workers, the bricks of
    /// `store` dealt along `curve`.
    pub(crate) fn new(store: &Store, cache_bytes: usize, threads: usize, curve: Curve) -> Pager {
        let counts: Vec<[u32; 3]> = (0..store.levels())
            .map(|l| store.level_grid(l).counts)
            .collect();
        let owner = counts.iter().map(|_| OnceLock::new()).collect();
        let caches = (0..threads)
            .map(|_| Mutex::new(BrickCache::new(cache_bytes / threads)))
            .collect();
        Pager {
            caches,
            owner,
            counts,
            curve,
            budget_each: cache_bytes / threads,
        }
    }

    /// Number of workers.
    pub(crate) fn workers(&self) -> usize {
        self.caches.len()
    }

    /// The worker owning brick `id` of `level`.
    pub(crate) fn owner(&self, level: u8, id: u32) -> u16 {
        let l = level as usize;
        let workers = self.caches.len();
        self.owner[l].get_or_init(|| {
            self.curve
                .ranks(self.counts[l])
                .iter()
                .map(|&r| (r as usize % workers) as u16)
                .collect()
        })[id as usize]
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

    /// Whether every read of `plan` (`plan`) would be a cache hit, as far as can be told
    /// without waiting: false if a cache is locked (its reader is busy).
    pub(crate) fn cached_now(&self, plan: &[Vec<Read>]) -> bool {
        plan.iter().enumerate().all(|(w, reads)| {
            reads.is_empty()
                || self.caches[w].try_lock().is_ok_and(|c| {
                    reads
                        .iter()
                        .all(|r| c.contains_level(r.level as usize, r.id))
                })
        })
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

    /// Which worker reads which of the bricks `part` (indices into ctx.bricks): per worker,
    /// its (slot in `part`, brick id, keep) in order. `taken[w]` counts the bricks worker w
    /// has handed out this frame; beyond what its cache can hold, bricks are decoded without
    /// being kept (see `BrickCache::get_with`), so a frame never overflows the budget.
    pub(crate) fn plan(
        &self,
        store: &Store,
        ctx: &FrameContext,
        part: &[usize],
        taken: &mut [usize],
    ) -> Vec<Vec<Read>> {
        let per_brick = Pager::brick_cost(store).max(1);
        let mut mine: Vec<Vec<Read>> = vec![Vec::new(); self.caches.len()];
        for (slot, &b) in part.iter().enumerate() {
            let (id, level) = (ctx.bricks[b].id, ctx.bricks[b].level);
            let w = ctx.bricks[b].worker as usize;
            let fits = self.budget_each / per_brick;
            mine[w].push(Read {
                slot,
                level,
                id,
                keep: taken[w] < fits,
            });
            taken[w] += 1;
        }
        mine
    }

    /// Worker `w` pages in its own `reads` through its own cache (no other worker's lock).
    pub(crate) fn read_own(
        &self,
        w: usize,
        store: &Store,
        reads: &[Read],
    ) -> Result<Vec<(usize, DecodedBrick)>> {
        let mut cache = self.caches[w].lock().unwrap();
        // The misses asked of the disk at once, then decoded in order: many reads in
        // flight instead of one page fault at a time.
        for r in reads
            .iter()
            .filter(|r| !cache.contains_level(r.level as usize, r.id))
        {
            store.will_need(r.level as usize, r.id);
        }
        Pager::get_all(&mut cache, store, reads)
    }

    /// Worker `w` pages in its own `reads`, all of them cache hits when asked
    /// (`cached_now`): no misses to announce to the disk first, so one cache lookup per
    /// brick instead of two. A brick evicted since is still read, only without the hint.
    pub(crate) fn read_own_hits(
        &self,
        w: usize,
        store: &Store,
        reads: &[Read],
    ) -> Result<Vec<(usize, DecodedBrick)>> {
        Pager::get_all(&mut self.caches[w].lock().unwrap(), store, reads)
    }

    /// Worker `w` reads `ids` of `level` into its own cache while it has free room for
    /// one more brick of `cost` bytes (nothing evicted), skipping those it holds: how many it
    /// read, and whether it ran out of room.
    pub(crate) fn warm_own(
        &self,
        w: usize,
        store: &Store,
        level: usize,
        ids: &[u32],
        cost: usize,
    ) -> Result<(usize, bool)> {
        let mut cache = self.caches[w].lock().unwrap();
        let missing: Vec<u32> = ids
            .iter()
            .copied()
            .filter(|&id| !cache.contains_level(level, id))
            .collect();
        for &id in &missing {
            store.will_need(level, id);
        }
        let mut read = 0;
        for id in missing {
            if cache.used_bytes() + cost > cache.budget() {
                return Ok((read, true));
            }
            cache.get_level_with(store, level, id, true)?;
            read += 1;
        }
        Ok((read, false))
    }

    /// `reads` through `cache`, in order.
    fn get_all(
        cache: &mut BrickCache,
        store: &Store,
        reads: &[Read],
    ) -> Result<Vec<(usize, DecodedBrick)>> {
        reads
            .iter()
            .map(|r| {
                let b = cache.get_level_with(store, r.level as usize, r.id, r.keep)?;
                Ok((r.slot, b))
            })
            .collect()
    }

    /// Decodes the bricks `part` (indices into ctx.bricks) of `store` at once: each worker
    /// pages in its own bricks (`plan`, `read_own`), in parallel on the frame's threads.
    pub(crate) fn page_in(
        &self,
        store: &Store,
        ctx: &FrameContext,
        part: &[usize],
        taken: &mut [usize],
    ) -> Result<Vec<DecodedBrick>> {
        let mine = self.plan(store, ctx, part, taken);
        let loaded: Vec<Result<Vec<(usize, DecodedBrick)>>> = mine
            .par_iter()
            .enumerate()
            .map(|(w, reads)| self.read_own(w, store, reads))
            .collect();
        let mut out = Slots::new(part.len());
        for l in loaded {
            out.fill(l?);
        }
        Ok(out.finish())
    }
}

/// One brick a worker is to page in.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Read {
    /// Its place in the part being paged in.
    pub slot: usize,
    /// Its level and id in the store.
    pub level: u8,
    pub id: u32,
    /// Whether the cache keeps it (false once the worker's share of the budget is handed out).
    pub keep: bool,
}

/// The decoded bricks of a part, gathered from the workers into the part's order.
pub(crate) struct Slots(Vec<Option<DecodedBrick>>);

impl Slots {
    pub(crate) fn new(n: usize) -> Slots {
        Slots(vec![None; n])
    }

    pub(crate) fn fill(&mut self, loaded: Vec<(usize, DecodedBrick)>) {
        for (slot, b) in loaded {
            self.0[slot] = Some(b);
        }
    }

    pub(crate) fn finish(self) -> Vec<DecodedBrick> {
        self.0
            .into_iter()
            .map(|b| b.expect("every slot loaded"))
            .collect()
    }
}
