//! Reading a level's bricks into the caches before a frame asks for them. An interactive
//! caller that knows the level its next full-quality frame will draw (the one its last
//! drew) fills the caches with that level's non-empty bricks in small steps while it has
//! nothing else to do, so that the frame after a camera move reads nothing: a turn brings
//! bricks into view that no frame of the old camera needed. Only free cache room is used
//! (nothing is evicted), and a frame is the same bits whatever the caches hold.

use super::paging::Pager;
use super::Renderer;
use crate::error::Result;
use rayon::prelude::*;

/// A level being read into the caches: its non-empty bricks (for the weights it was made
/// for) and how far the reading has gone.
pub struct Warming {
    level: usize,
    ids: Vec<u32>,
    next: usize,
    /// Set once a worker's cache has no room for its next brick: the rest would evict.
    full: bool,
}

impl Warming {
    /// The level.
    pub fn level(&self) -> usize {
        self.level
    }

    /// The level's non-empty bricks.
    pub fn bricks(&self) -> usize {
        self.ids.len()
    }

    /// Whether every brick was looked at, or the caches are full.
    pub fn done(&self) -> bool {
        self.full || self.next >= self.ids.len()
    }
}

impl Renderer {
    /// The warming of `level` for weights `k`: its bricks that are not empty for them.
    pub fn warming(&self, level: usize, k: &[f64]) -> Result<Warming> {
        let member = self.tables.member(k);
        let ids = crate::lod::kept_ids(&self.store, level, |index, id| {
            let e = index.entry(id);
            !member.empty(e.min, e.max)
        })?;
        Ok(Warming {
            level,
            ids,
            next: 0,
            full: false,
        })
    }

    /// Reads up to `n` more of `w`'s bricks into their workers' caches (each worker its own,
    /// in parallel), skipping those held; stops for good at the first brick a cache has no
    /// free room for. Returns the bricks read.
    pub fn warm_some(&self, w: &mut Warming, n: usize) -> Result<usize> {
        if w.done() {
            return Ok(0);
        }
        let end = (w.next + n).min(w.ids.len());
        let level = w.level as u8;
        let mut mine: Vec<Vec<u32>> = vec![Vec::new(); self.pager.workers()];
        for &id in &w.ids[w.next..end] {
            mine[self.pager.owner(level, id) as usize].push(id);
        }
        w.next = end;
        let cost = Pager::brick_cost(&self.store);
        let read: Vec<Result<(usize, bool)>> = mine
            .par_iter()
            .enumerate()
            .map(|(worker, ids)| self.pager.warm_own(worker, &self.store, w.level, ids, cost))
            .collect();
        let mut total = 0;
        for r in read {
            let (count, full) = r?;
            total += count;
            w.full |= full;
        }
        Ok(total)
    }
}
