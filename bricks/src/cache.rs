//! An LRU cache of decoded bricks, bounded by a byte budget.

use crate::error::Result;
use crate::reader::Store;
use lru::LruCache;
use std::sync::Arc;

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
        let p = brick + 2 * apron;
        let back = usize::from(level > 0 && apron > 0);
        let cells = brick.div_ceil(MACRO);
        let mut ranges = Vec::with_capacity(cells * cells * cells);
        for cz in 0..cells {
            for cy in 0..cells {
                for cx in 0..cells {
                    let span = |c: usize| {
                        let first = apron + c * MACRO - if c == 0 { back } else { 0 };
                        (first, (apron + (c + 1) * MACRO + 1).min(p))
                    };
                    let ((x0, x1), (y0, y1), (z0, z1)) = (span(cx), span(cy), span(cz));
                    let (mut mn, mut mx) = (f32::INFINITY, f32::NEG_INFINITY);
                    for z in z0..z1 {
                        for y in y0..y1 {
                            for &v in &values[(z * p + y) * p + x0..(z * p + y) * p + x1] {
                                mn = mn.min(v);
                                mx = mx.max(v);
                            }
                        }
                    }
                    ranges.push((mn, mx));
                }
            }
        }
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
        }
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
}
