//! An LRU cache of decoded bricks, bounded by a byte budget.

use crate::cell_ranges::window_ranges;
use crate::error::Result;
use crate::reader::Store;
use lru::LruCache;
use std::sync::{Arc, OnceLock};

/// Edge of a macro cell, in voxels: the unit of empty-space skipping inside a brick.
pub const MACRO: usize = 4;

/// A decoded brick: its values with apron (X fastest) and the value range of each macro
/// cell, which a caster uses to skip samples a TF maps to nothing without touching voxels.
///
/// Integer stores keep values as 16-bit integers (`Voxels::Narrow`): half the memory of
/// f32, and a caster reads a voxel and its X neighbour with one 32-bit load.
#[derive(Debug)]
pub struct Brick {
    /// Values, (B + 2A)³, X fastest.
    pub voxels: Voxels,
    /// Macro cells per axis: ⌈B / MACRO⌉.
    pub cells: usize,
    /// Per macro cell (X fastest), min and max of every voxel a trilinear sample in it can
    /// touch (the cell's voxels and the next one on each axis).
    pub ranges: Vec<(f32, f32)>,
    /// Where each macro cell's voxels lie among the stored ones (the window `ranges` spans).
    window: CellWindow,
    /// [`Brick::entry_ranges`] for each widening 1..=`ENTRY_WIDENINGS`, made on first use.
    entry: [OnceLock<Vec<(f32, f32)>>; ENTRY_WIDENINGS],
}

/// The widest window [`Brick::entry_ranges`] widens a cell's by (a step of up to `MACRO`
/// voxels, the longest over which a caster passes cells, and one voxel more).
pub const ENTRY_WIDENINGS: usize = MACRO + 1;

/// Where a macro cell's voxels lie among a brick's stored ones, on each axis.
#[derive(Clone, Copy, Debug)]
struct CellWindow {
    /// Stored voxels a side (the brick's edge and its apron on both sides).
    p: usize,
    apron: usize,
    /// 1 where cell 0 also covers the apron voxel before it (coarse levels), else 0.
    back: usize,
}

impl CellWindow {
    /// Cell c's window on one axis, [first, end): its voxels and the next one.
    fn span(&self, c: usize) -> (usize, usize) {
        let first = self.apron + c * MACRO - if c == 0 { self.back } else { 0 };
        (first, (self.apron + (c + 1) * MACRO + 1).min(self.p))
    }
}

/// The values of a decoded brick.
#[derive(Debug)]
pub enum Voxels {
    /// f32 values (f32 stores).
    Wide(Vec<f32>),
    /// value = `values[i] as f32 + offset`, exactly (integer stores; see
    /// `Dtype::narrow_offset`).
    Narrow {
        /// The values less `offset`.
        values: Vec<u16>,
        /// 0 for unsigned types, −32768 for i16.
        offset: f32,
    },
}

impl Voxels {
    /// Number of voxels.
    pub fn len(&self) -> usize {
        match self {
            Voxels::Wide(v) => v.len(),
            Voxels::Narrow { values, .. } => values.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        match self {
            Voxels::Wide(v) => v.len() * 4,
            Voxels::Narrow { values, .. } => values.len() * 2,
        }
    }
}

impl Brick {
    /// Wraps decoded values of a brick of edge `brick` with `apron`; with `narrow` (an
    /// integer store's `Dtype::narrow_offset`) they are held as 16-bit integers.
    pub fn new(values: Vec<f32>, brick: usize, apron: usize, narrow: Option<f32>) -> Brick {
        Brick::of_level(values, brick, apron, narrow, 0)
    }

    /// `Brick::new` for a brick of pyramid level `level`. Above level 0 a brick is drawn
    /// over a box that starts up to half a coarse voxel before its first own voxel (see
    /// `Placement`), so the first macro cell on each axis also covers the apron voxel
    /// before it.
    pub fn of_level(
        values: Vec<f32>,
        brick: usize,
        apron: usize,
        narrow: Option<f32>,
        level: usize,
    ) -> Brick {
        let window = CellWindow {
            p: brick + 2 * apron,
            apron,
            back: usize::from(level > 0 && apron > 0),
        };
        let cells = brick.div_ceil(MACRO);
        let ranges = window_ranges(|i| values[i], window.p, cells, |c| window.span(c));
        let voxels = match narrow {
            Some(offset) => Voxels::Narrow {
                // Exact: integer values within 65535 of the offset (Dtype::narrow_offset).
                values: values.iter().map(|&v| (v - offset) as u16).collect(),
                offset,
            },
            None => Voxels::Wide(values),
        };
        Brick {
            voxels,
            cells,
            ranges,
            window,
            entry: Default::default(),
        }
    }

    /// Per macro cell (as `ranges`), min and max of the stored voxels within `widen` of the
    /// cell's window on each axis (clamped to the stored block): with `widen` one more than
    /// the voxels a step moves along an axis, every voxel that the sample one step before a
    /// sample in the cell reads, even from outside the brick, clamped to its stored voxels
    /// as a caster reads it. What a pre-integrated segment entering the brick can span.
    /// Made on first use for each widening (1..=`ENTRY_WIDENINGS`) and kept; not charged in
    /// `cost` (8 bytes a cell against its 64 voxels: at most 1/16 of the brick's bytes for
    /// each widening used).
    pub fn entry_ranges(&self, widen: usize) -> &[(f32, f32)] {
        assert!((1..=ENTRY_WIDENINGS).contains(&widen), "widening {widen}");
        self.entry[widen - 1].get_or_init(|| {
            let w = self.window;
            let span = |c: usize| {
                let (first, end) = w.span(c);
                (first.saturating_sub(widen), (end + widen).min(w.p))
            };
            match &self.voxels {
                Voxels::Wide(v) => window_ranges(|i| v[i], w.p, self.cells, span),
                // value = stored + offset is monotone in the stored integer: the same min
                // and max as over the values.
                Voxels::Narrow { values, offset } => {
                    window_ranges(|i| values[i] as f32 + offset, w.p, self.cells, span)
                }
            }
        })
    }

    /// Bytes a cache holding this brick charges for it.
    pub fn cost(&self) -> usize {
        self.voxels.bytes() + self.ranges.len() * 8
    }

    /// What `cost` is for a brick of edge `brick` with `apron` (`narrow`: held as 16-bit
    /// integers), before decoding it.
    pub fn cost_for(brick: usize, apron: usize, narrow: bool) -> usize {
        let voxels = (brick + 2 * apron).pow(3);
        voxels * if narrow { 2 } else { 4 } + brick.div_ceil(MACRO).pow(3) * 8
    }
}

/// A decoded brick as the cache hands it out.
pub type DecodedBrick = Arc<Brick>;

/// Counters of one cache.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheCounters {
    /// Lookups served from memory.
    pub hits: u64,
    /// Lookups that read and decoded the brick.
    pub misses: u64,
    /// Payload bytes read from the store on misses.
    pub bytes_read: u64,
}

/// Which brick a cache entry is: (level, linear id within that level's grid).
pub type BrickKey = (u32, u32);

/// Decoded bricks of any level, least recently used evicted first, never more than `budget`
/// bytes held.
///
/// A brick larger than the whole budget is decoded and returned but not kept. The methods
/// without a level are level 0's.
pub struct BrickCache {
    lru: LruCache<BrickKey, DecodedBrick>,
    budget: usize,
    used: usize,
    counters: CacheCounters,
    scratch: Vec<u8>,
}

impl BrickCache {
    /// An empty cache holding at most `budget` bytes of decoded voxels.
    pub fn new(budget: usize) -> BrickCache {
        BrickCache {
            lru: LruCache::unbounded(),
            budget,
            used: 0,
            counters: CacheCounters::default(),
            scratch: Vec::new(),
        }
    }

    /// Brick `id`, from memory or decoded from `store` (and kept).
    pub fn get(&mut self, store: &Store, id: u32) -> Result<DecodedBrick> {
        self.get_with(store, id, true)
    }

    /// Brick `id`, from memory or decoded from `store`; a decoded brick is kept only if
    /// `keep`. A caller that cycles through more bricks than fit passes `keep = false` for
    /// those beyond the budget: LRU would otherwise evict each brick just before it is
    /// needed again and never hit.
    pub fn get_with(&mut self, store: &Store, id: u32, keep: bool) -> Result<DecodedBrick> {
        self.get_level_with(store, 0, id, keep)
    }

    /// Brick `id` of level `level`, from memory or decoded from `store` (and kept).
    pub fn get_level(&mut self, store: &Store, level: usize, id: u32) -> Result<DecodedBrick> {
        self.get_level_with(store, level, id, true)
    }

    /// Brick `id` of level `level`, kept only if `keep` (see `get_with`).
    pub fn get_level_with(
        &mut self,
        store: &Store,
        level: usize,
        id: u32,
        keep: bool,
    ) -> Result<DecodedBrick> {
        let key = (level as u32, id);
        if let Some(b) = self.lru.get(&key) {
            self.counters.hits += 1;
            return Ok(b.clone());
        }
        self.counters.misses += 1;
        if let Some(e) = (level < store.levels())
            .then(|| store.level(level).ok()?.entries().get(id as usize))
            .flatten()
        {
            self.counters.bytes_read += e.len as u64;
        }
        let mut values = Vec::new();
        store.read_brick_f32(level, id, &mut self.scratch, &mut values)?;
        let g = store.grid();
        let narrow = store.header().dtype.narrow_offset();
        let brick = Arc::new(Brick::of_level(
            values,
            g.brick as usize,
            g.apron as usize,
            narrow,
            level,
        ));
        let cost = brick.cost();
        if keep && cost <= self.budget {
            while self.used + cost > self.budget {
                match self.lru.pop_lru() {
                    Some((_, old)) => self.used -= old.cost(),
                    None => break,
                }
            }
            self.used += cost;
            self.lru.put(key, brick.clone());
        }
        Ok(brick)
    }

    /// Whether brick `id` of level 0 is held.
    pub fn contains(&self, id: u32) -> bool {
        self.lru.contains(&(0, id))
    }

    /// Whether brick `id` of level `level` is held.
    pub fn contains_level(&self, level: usize, id: u32) -> bool {
        self.lru.contains(&(level as u32, id))
    }

    /// Decoded bytes held now (≤ budget).
    pub fn used_bytes(&self) -> usize {
        self.used
    }

    /// The byte budget.
    pub fn budget(&self) -> usize {
        self.budget
    }

    /// Hits, misses and bytes read so far.
    pub fn counters(&self) -> CacheCounters {
        self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_before_decoding_is_the_cost_after() {
        for (brick, apron) in [(16, 1), (8, 1), (5, 2)] {
            let p = brick + 2 * apron;
            let values: Vec<f32> = (0..p * p * p).map(|i| (i % 251) as f32).collect();
            for narrow in [None, Some(0.0)] {
                let b = Brick::new(values.clone(), brick, apron, narrow);
                assert_eq!(
                    b.cost(),
                    Brick::cost_for(brick, apron, narrow.is_some()),
                    "brick {brick}, apron {apron}, narrow {narrow:?}"
                );
            }
        }
    }

    #[test]
    fn entry_ranges_reach_the_apron_a_step_before_the_cell() {
        // A 8³ brick with an apron of 2 (12 stored a side, 2 cells): 0 everywhere but one
        // voxel, at stored (0, 5, 5), in the outer apron layer before cell x = 0.
        let (brick, apron, p) = (8, 2, 12);
        let mut values = vec![0.0f32; p * p * p];
        values[(5 * p + 5) * p] = 7.0;
        for narrow in [None, Some(0.0)] {
            let b = Brick::new(values.clone(), brick, apron, narrow);
            let cell = |x: usize, y: usize, z: usize| (z * 2 + y) * 2 + x;
            // The cells' own windows start at stored 2: the voxel is in no range.
            assert!(b.ranges.iter().all(|&r| r == (0.0, 0.0)));
            // Widened by 1 they reach stored 1, not 0; by 2, stored 0, in cells x = 0 whose
            // windows (stored 2..=6 on y and z) widened reach 5.
            assert!(b.entry_ranges(1).iter().all(|&r| r == (0.0, 0.0)));
            let e = b.entry_ranges(2);
            for (x, y, z) in [(0, 0, 0), (0, 1, 0), (0, 0, 1), (0, 1, 1)] {
                assert_eq!(e[cell(x, y, z)], (0.0, 7.0), "cell ({x}, {y}, {z})");
            }
            for (y, z) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                assert_eq!(e[cell(1, y, z)], (0.0, 0.0), "cell (1, {y}, {z})");
            }
            // Kept: asked again, the same ranges.
            assert!(std::ptr::eq(e, b.entry_ranges(2)));
        }
    }
}
