//! A classified coarse brick as frames of one set of weights draw it (`WeightedBrick`), and
//! the cache that keeps those bricks while the weights stay (`WeightedCache`): combining a
//! record's per-basis channels (`frame_channels`) is done once per brick and set of
//! weights, not once per frame, and a change of weights drops them all.

use super::frame_channels;
use pofvol_bricks::MACRO;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// One coarse brick under one frame's weights: per stored voxel (X fastest, apron
/// included) the drawn extinction σ and the three colour channels, interleaved so that one
/// load fetches a corner's four; and per macro cell whether a sample there can attenuate.
pub struct WeightedBrick {
    /// (σ, σr, σg, σb) per stored voxel (`frame_channels`' first four channels).
    pub voxels: Vec<[f32; 4]>,
    /// The shading normal per stored voxel (`frame_normals`; three components and a 0, so
    /// that one load fetches a corner's); empty unless made for a shaded frame.
    pub normals: Vec<[f32; 4]>,
    /// Per macro cell (`Sampler::occupied`'s layout and meaning): −1 where some voxel a
    /// sample there interpolates has σ > 0, else 0 (every such sample is exactly σ = 0).
    pub occupied: Vec<i32>,
    /// Macro cells per axis.
    pub cells: usize,
}

impl WeightedBrick {
    /// The brick drawn from record `stored` (`channels` channel-major, `side`³ voxels with
    /// `apron` of them before the brick's own on each axis) under weights `k` and variance
    /// path `length` (`frame_channels`); `None` where σ is 0 throughout.
    pub fn new(
        stored: &[f32],
        side: usize,
        apron: usize,
        k: &[f32],
        length: f32,
    ) -> Option<WeightedBrick> {
        let n = side * side * side;
        let ch = frame_channels(stored, n, k, length);
        if ch[..n].iter().all(|&s| s <= 0.0) {
            return None;
        }
        let voxels = (0..n)
            .map(|v| [ch[v], ch[n + v], ch[2 * n + v], ch[3 * n + v]])
            .collect();
        let cells = (side - 2 * apron).div_ceil(MACRO);
        // The stored voxels the samples of macro cell m read on one axis: a sample reads
        // cell i (its lowest corner) and i + 1, and `Sampler::occupied_cell` puts cell i in
        // macro cell (i − apron) / MACRO, clamped into [0, cells − 1].
        let span = |m: usize| {
            let lo = if m == 0 { 0 } else { apron + m * MACRO };
            let hi = if m + 1 == cells {
                side - 1
            } else {
                apron + (m + 1) * MACRO
            };
            lo..=hi
        };
        let mut occupied = Vec::with_capacity(cells * cells * cells);
        for mz in 0..cells {
            for my in 0..cells {
                for mx in 0..cells {
                    let any = span(mz).any(|z| {
                        span(my).any(|y| span(mx).any(|x| ch[(z * side + y) * side + x] > 0.0))
                    });
                    occupied.push(-i32::from(any));
                }
            }
        }
        Some(WeightedBrick {
            voxels,
            normals: Vec::new(),
            occupied,
            cells,
        })
    }

    /// This brick with its shading normals (`frame_normals`, one per stored voxel).
    pub fn with_normals(self, normals: Vec<[f32; 4]>) -> WeightedBrick {
        debug_assert_eq!(normals.len(), self.voxels.len());
        WeightedBrick { normals, ..self }
    }

    fn bytes(&self) -> usize {
        (self.voxels.len() + self.normals.len()) * 16 + self.occupied.len() * 4
    }
}

/// Bytes of weighted bricks kept (beside the decoded records they come from).
const CACHE_BYTES: usize = 512 << 20;

/// The weighted bricks of the last set of weights, by (level, id).
#[derive(Default)]
pub struct WeightedCache {
    state: Mutex<CacheState>,
}

#[derive(Default)]
struct CacheState {
    /// The bits of the weights and path length the bricks were made for.
    key: Vec<u32>,
    bricks: HashMap<(u8, u32), Option<Arc<WeightedBrick>>>,
    bytes: usize,
}

impl WeightedCache {
    /// Brick (`level`, `id`) under the weights and path length whose bits are `key`: kept,
    /// or made by `make` (outside the lock, so tiles make different bricks at once) and
    /// kept. `make` gives `None` where nothing can be kept (a record that failed to read:
    /// the next frame tries again), `Some(None)` for a brick σ = 0 throughout.
    pub fn get(
        &self,
        key: &[u32],
        level: usize,
        id: u32,
        make: impl FnOnce() -> Option<Option<WeightedBrick>>,
    ) -> Option<Arc<WeightedBrick>> {
        let at = (level as u8, id);
        {
            let mut s = self.state.lock().unwrap();
            if s.key != key {
                // New weights: every brick kept was drawn for others.
                s.bricks.clear();
                s.bytes = 0;
                s.key = key.to_vec();
            }
            if let Some(b) = s.bricks.get(&at) {
                return b.clone();
            }
        }
        let made = make()?.map(Arc::new);
        let mut s = self.state.lock().unwrap();
        if s.key == key {
            let cost = made.as_ref().map_or(0, |b| b.bytes()) + 64;
            if s.bytes + cost > CACHE_BYTES {
                s.bricks.clear();
                s.bytes = 0;
            }
            s.bricks.insert(at, made.clone());
            s.bytes += cost;
        }
        made
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classes::channels;

    /// A one-basis record of `side`³ voxels with σ̄ = `sigma(x, y, z)`, colour σ̄·(1, 2, 3)
    /// and no variance.
    fn record(side: usize, sigma: impl Fn(usize, usize, usize) -> f32) -> Vec<f32> {
        let n = side * side * side;
        let mut r = vec![0f32; channels(1) * n];
        for z in 0..side {
            for y in 0..side {
                for x in 0..side {
                    let v = (z * side + y) * side + x;
                    let s = sigma(x, y, z);
                    for c in 0..4 {
                        r[c * n + v] = s * c.max(1) as f32;
                    }
                }
            }
        }
        r
    }

    #[test]
    fn occupancy_covers_every_voxel_a_cell_reads() {
        // Brick of 8 own voxels with an apron of 1: side 10, 2 macro cells per axis. One
        // voxel on the boundary between cells (stored x = 5, the last cell 0 reads) marks
        // both cells it is read by and no other.
        let side = 10;
        let r = record(side, |x, y, z| f32::from(x == 5 && y == 2 && z == 2));
        let b = WeightedBrick::new(&r, side, 1, &[1.0], 0.0).unwrap();
        assert_eq!(b.cells, 2);
        let on: Vec<usize> = (0..8).filter(|&m| b.occupied[m] != 0).collect();
        assert_eq!(on, vec![0, 1]);
        // The last apron voxel is read by the last cell.
        let r = record(side, |x, y, z| f32::from(x == 9 && y == 9 && z == 9));
        let b = WeightedBrick::new(&r, side, 1, &[1.0], 0.0).unwrap();
        let on: Vec<usize> = (0..8).filter(|&m| b.occupied[m] != 0).collect();
        assert_eq!(on, vec![7]);
        assert_eq!(b.voxels[999], [1.0, 1.0, 2.0, 3.0]);
        // Nothing visible: no brick.
        assert!(WeightedBrick::new(&record(side, |_, _, _| 0.0), side, 1, &[1.0], 0.0).is_none());
    }

    #[test]
    fn cache_keeps_bricks_until_the_weights_change() {
        let side = 4;
        let r = record(side, |_, _, _| 1.0);
        let cache = WeightedCache::default();
        let made = std::cell::Cell::new(0);
        let get = |k: f32| {
            cache.get(&[k.to_bits()], 1, 7, || {
                made.set(made.get() + 1);
                Some(WeightedBrick::new(&r, side, 1, &[k], 0.0))
            })
        };
        assert_eq!(get(1.0).unwrap().voxels[0][0], 1.0);
        assert_eq!(get(1.0).unwrap().voxels[0][0], 1.0);
        assert_eq!(made.get(), 1);
        assert_eq!(get(2.0).unwrap().voxels[0][0], 2.0);
        assert_eq!(made.get(), 2);
        // A failed read is not kept.
        assert!(cache.get(&[0], 1, 8, || None).is_none());
        assert!(cache.get(&[0], 1, 8, || Some(None)).is_none());
        assert_eq!(cache.state.lock().unwrap().bricks.len(), 1);
    }
}
