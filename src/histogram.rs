//! The value histogram of a store (`pofvol info --histogram`): so a user can place a TF's
//! points. Counts every voxel once (each brick's own voxels, never its apron), reading one
//! brick at a time per thread: memory is a few bricks and a few count tables, however large
//! the volume.
//!
//! The percentiles are the data's own, not the bins': integer voxels are counted per
//! distinct value in the same pass (u8, u16 and i16 have at most 2¹⁶ values); f32 voxels
//! are ordered by their bits, counted by the high 16 bits, then — for the few high halves
//! that hold a wanted rank — by the low 16 bits in a second pass, which gives the exact
//! value at that rank.

use crate::error::Result;
use pofvol_bricks::{Dtype, Store};
use rayon::prelude::*;
use serde::Serialize;

/// The percentiles `info --histogram` reports.
pub const PERCENTILES: [f64; 5] = [1.0, 5.0, 50.0, 95.0, 99.0];

/// Entries of a count table: one per 16-bit key.
const KEYS: usize = 1 << 16;

/// A histogram of `bins` equal bins over the store's value range [`lo`, `hi`], and the
/// data's exact [`PERCENTILES`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histogram {
    /// The lowest value (the store's minimum).
    pub lo: f64,
    /// The highest value (the store's maximum).
    pub hi: f64,
    /// Voxel counts, bin b holding values in [lo + b·w, lo + (b+1)·w), the last bin closed.
    pub counts: Vec<u64>,
    /// Voxels counted (X·Y·Z).
    pub voxels: u64,
    /// The value at each of [`PERCENTILES`], in that order (see [`Histogram::percentile`]).
    pub percentiles: Vec<f64>,
}

/// A 16-bit key per value whose order is the values' order: exact for integer types; for
/// f32 the high half of the bits' order-preserving map (the low half in the second pass).
#[derive(Clone, Copy)]
enum Keys {
    /// `v − offset` (u8, u16: offset 0; i16: −32768).
    Integer { offset: f64 },
    /// The order-preserving u32 of the bits; `high`: its high 16 bits (else the low 16).
    Float { high: bool },
}

impl Keys {
    fn of(dtype: Dtype) -> Keys {
        match dtype {
            Dtype::U8 | Dtype::U16 => Keys::Integer { offset: 0.0 },
            Dtype::I16 => Keys::Integer { offset: -32768.0 },
            Dtype::F32 => Keys::Float { high: true },
        }
    }

    fn key(self, v: f32) -> usize {
        match self {
            Keys::Integer { offset } => ((v as f64 - offset) as usize).min(KEYS - 1),
            Keys::Float { high: true } => (ordered_bits(v) >> 16) as usize,
            Keys::Float { high: false } => (ordered_bits(v) & 0xffff) as usize,
        }
    }
}

/// The f32's bits mapped so that unsigned order is numeric order (negatives flipped).
fn ordered_bits(v: f32) -> u32 {
    let b = v.to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 0x8000_0000
    }
}

fn from_ordered_bits(o: u32) -> f32 {
    f32::from_bits(if o >> 31 == 1 { o & 0x7fff_ffff } else { !o })
}

/// Calls `add(acc, value, count)` for every voxel of level 0 once (a constant brick once,
/// with its voxel count), in parallel, one accumulator per rayon job, merged by `merge`.
fn fold_voxels<T: Send>(
    store: &Store,
    make: impl Fn() -> T + Sync + Send,
    add: impl Fn(&mut T, f32, u64) + Sync + Send,
    merge: impl Fn(T, T) -> T + Sync + Send,
) -> Result<T> {
    let grid = *store.grid();
    let padded = grid.padded();
    let apron = grid.apron as u64;
    (0..grid.len() as u32)
        .into_par_iter()
        .try_fold(
            || (make(), Vec::new(), Vec::new()),
            |(mut acc, mut raw, mut vals), id| -> Result<_> {
                let e = store.entry(id)?;
                let r = grid.voxel_range(grid.coords(id));
                if e.min == e.max {
                    // A constant brick needs no decoding.
                    let owned = (r[0].1 - r[0].0) * (r[1].1 - r[1].0) * (r[2].1 - r[2].0);
                    add(&mut acc, e.min, owned);
                    return Ok((acc, raw, vals));
                }
                store.read_brick_f32(0, id, &mut raw, &mut vals)?;
                let o = grid.origin(grid.coords(id));
                for z in r[2].0..r[2].1 {
                    for y in r[1].0..r[1].1 {
                        let lz = (z - o[2] + apron) as usize;
                        let ly = (y - o[1] + apron) as usize;
                        let row = (lz * padded + ly) * padded;
                        let x0 = row + (r[0].0 - o[0] + apron) as usize;
                        let x1 = x0 + (r[0].1 - r[0].0) as usize;
                        for &v in &vals[x0..x1] {
                            add(&mut acc, v, 1);
                        }
                    }
                }
                Ok((acc, raw, vals))
            },
        )
        .map(|r| r.map(|(acc, _, _)| acc))
        .try_reduce_with(|a, b| Ok(merge(a, b)))
        .unwrap_or_else(|| Ok(make()))
}

/// The 0-based rank of the order statistics that percentile `p` of `n` values interpolates
/// between (numpy's default, "linear": rank (n − 1)·p/100), and the weight of the upper one.
fn ranks(p: f64, n: u64) -> (u64, u64, f64) {
    let r = (p / 100.0).clamp(0.0, 1.0) * n.saturating_sub(1) as f64;
    let lower = r.floor() as u64;
    (lower, (lower + 1).min(n.saturating_sub(1)), r - r.floor())
}

/// The key holding the value of 0-based rank `rank` in a count table, and the count of
/// values before that key.
fn key_at(counts: &[u64], rank: u64) -> (usize, u64) {
    let mut below = 0;
    for (k, &c) in counts.iter().enumerate() {
        if below + c > rank {
            return (k, below);
        }
        below += c;
    }
    (counts.len() - 1, below)
}

impl Histogram {
    /// The histogram of `store` in `bins` bins (at least 1), with the exact percentiles.
    pub fn of_store(store: &Store, bins: usize) -> Result<Histogram> {
        let bins = bins.max(1);
        let h = store.header();
        let (lo, hi) = (h.value_min as f64, h.value_max as f64);
        let width = (hi - lo) / bins as f64;
        let bin_of = |v: f32| -> usize {
            if width > 0.0 {
                (((v as f64 - lo) / width) as usize).min(bins - 1)
            } else {
                0
            }
        };
        let keys = Keys::of(h.dtype);
        let add_counts = |mut a: Vec<u64>, b: Vec<u64>| {
            a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
            a
        };
        let (counts, by_key) = fold_voxels(
            store,
            || (vec![0u64; bins], vec![0u64; KEYS]),
            |(c, k), v, n| {
                c[bin_of(v)] += n;
                k[keys.key(v)] += n;
            },
            |a, b| (add_counts(a.0, b.0), add_counts(a.1, b.1)),
        )?;
        let voxels: u64 = counts.iter().sum();
        // The order statistics every percentile needs: (rank, its value).
        let mut wanted: Vec<u64> = PERCENTILES
            .iter()
            .flat_map(|&p| {
                let (a, b, _) = ranks(p, voxels);
                [a, b]
            })
            .collect();
        wanted.sort_unstable();
        wanted.dedup();
        let value_at: Vec<(u64, f64)> = match keys {
            Keys::Integer { offset } => wanted
                .iter()
                .map(|&r| (r, key_at(&by_key, r).0 as f64 + offset))
                .collect(),
            Keys::Float { .. } => {
                // Second pass: the low halves' counts inside each high half that holds a
                // wanted rank.
                let mut highs: Vec<usize> = wanted.iter().map(|&r| key_at(&by_key, r).0).collect();
                highs.dedup();
                let low = Keys::Float { high: false };
                let high = Keys::Float { high: true };
                let slot = |v: f32| highs.iter().position(|&k| k == high.key(v));
                let by_low = fold_voxels(
                    store,
                    || vec![0u64; KEYS * highs.len()],
                    |c, v, n| {
                        if let Some(s) = slot(v) {
                            c[s * KEYS + low.key(v)] += n;
                        }
                    },
                    add_counts,
                )?;
                wanted
                    .iter()
                    .map(|&r| {
                        let (k, below) = key_at(&by_key, r);
                        let s = highs.iter().position(|&x| x == k).expect("a wanted half");
                        let (l, _) = key_at(&by_low[s * KEYS..(s + 1) * KEYS], r - below);
                        let bits = ((k as u32) << 16) | l as u32;
                        (r, from_ordered_bits(bits) as f64)
                    })
                    .collect()
            }
        };
        let at = |r: u64| {
            value_at
                .iter()
                .find(|(x, _)| *x == r)
                .map_or(lo, |&(_, v)| v)
        };
        let percentiles = PERCENTILES
            .iter()
            .map(|&p| {
                if voxels == 0 {
                    return lo;
                }
                let (a, b, f) = ranks(p, voxels);
                at(a) + f * (at(b) - at(a))
            })
            .collect();
        Ok(Histogram {
            lo,
            hi,
            counts,
            voxels,
            percentiles,
        })
    }

    /// The lower edge of bin `b`.
    pub fn edge(&self, b: usize) -> f64 {
        self.lo + (self.hi - self.lo) * b as f64 / self.counts.len() as f64
    }

    /// The data's `p`-th percentile, `p` one of [`PERCENTILES`] (`None` otherwise): the
    /// voxel values sorted, the value at rank (n − 1)·p/100, interpolated linearly between
    /// the two voxels around it (numpy's default), so a median of a volume of mostly zeros
    /// is 0, whatever the bins.
    pub fn percentile(&self, p: f64) -> Option<f64> {
        PERCENTILES
            .iter()
            .position(|&q| q == p)
            .map(|i| self.percentiles[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordered_bits_keep_the_order_and_invert() {
        let vals = [-1e30f32, -2.5, -1e-30, -0.0, 0.0, 1e-30, 1.0, 2.5, 1e30];
        for w in vals.windows(2) {
            assert!(ordered_bits(w[0]) <= ordered_bits(w[1]), "{w:?}");
        }
        for v in vals {
            assert_eq!(from_ordered_bits(ordered_bits(v)).to_bits(), v.to_bits());
        }
    }

    #[test]
    fn ranks_follow_numpys_linear_rule() {
        // numpy.percentile(range(10), 50) = 4.5: ranks 4 and 5, half way.
        assert_eq!(ranks(50.0, 10), (4, 5, 0.5));
        assert_eq!(ranks(100.0, 10), (9, 9, 0.0));
        assert_eq!(ranks(0.0, 1), (0, 0, 0.0));
        assert_eq!(key_at(&[3, 0, 2], 3), (2, 3));
        assert_eq!(key_at(&[3, 0, 2], 2), (0, 0));
    }
}
