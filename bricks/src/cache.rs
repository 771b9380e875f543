//! An LRU cache of decoded bricks, bounded by a byte budget.

use crate::error::Result;
use crate::reader::Store;
use lru::LruCache;
use std::sync::Arc;

/// A decoded brick: f32 values with apron, X fastest.
pub type DecodedBrick = Arc<Vec<f32>>;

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

/// Decoded bricks, least recently used evicted first, never more than `budget` bytes held.
///
/// A brick larger than the whole budget is decoded and returned but not kept.
pub struct BrickCache {
    lru: LruCache<u32, DecodedBrick>,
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

    /// Decoded bytes of one brick as held here.
    fn cost(b: &DecodedBrick) -> usize {
        b.len() * std::mem::size_of::<f32>()
    }

    /// Brick `id`, from memory or decoded from `store`.
    pub fn get(&mut self, store: &Store, id: u32) -> Result<DecodedBrick> {
        if let Some(b) = self.lru.get(&id) {
            self.counters.hits += 1;
            return Ok(b.clone());
        }
        self.counters.misses += 1;
        self.counters.bytes_read += store.entry(id).len as u64;
        let mut values = Vec::new();
        store.read_brick_f32(id, &mut self.scratch, &mut values)?;
        let brick = Arc::new(values);
        let cost = Self::cost(&brick);
        if cost <= self.budget {
            while self.used + cost > self.budget {
                match self.lru.pop_lru() {
                    Some((_, old)) => self.used -= Self::cost(&old),
                    None => break,
                }
            }
            self.used += cost;
            self.lru.put(id, brick.clone());
        }
        Ok(brick)
    }

    /// Whether brick `id` is held.
    pub fn contains(&self, id: u32) -> bool {
        self.lru.contains(&id)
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
