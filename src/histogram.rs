//! The value histogram of a store (`pofvol info --histogram`): so a user can place a TF's
//! points. Counts every voxel once (each brick's own voxels, never its apron), reading one
//! brick at a time per thread: memory is a few bricks, however large the volume.

use crate::error::Result;
use pofvol_bricks::Store;
use rayon::prelude::*;
use serde::Serialize;

/// The percentiles `info --histogram` reports.
pub const PERCENTILES: [f64; 5] = [1.0, 5.0, 50.0, 95.0, 99.0];

/// A histogram of `bins` equal bins over the store's value range [`lo`, `hi`].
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
}

impl Histogram {
    /// The histogram of `store` in `bins` bins (at least 1).
    pub fn of_store(store: &Store, bins: usize) -> Result<Histogram> {
        let bins = bins.max(1);
        let h = store.header();
        let (lo, hi) = (h.value_min as f64, h.value_max as f64);
        let grid = *store.grid();
        let padded = grid.padded();
        let apron = grid.apron as u64;
        let width = (hi - lo) / bins as f64;
        let bin_of = |v: f32| -> usize {
            if width > 0.0 {
                (((v as f64 - lo) / width) as usize).min(bins - 1)
            } else {
                0
            }
        };
        let counts = (0..grid.len() as u32)
            .into_par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(raw, vals), id| -> Result<Vec<u64>> {
                    let mut c = vec![0u64; bins];
                    let e = store.entry(id)?;
                    let r = grid.voxel_range(grid.coords(id));
                    let owned = (r[0].1 - r[0].0) * (r[1].1 - r[1].0) * (r[2].1 - r[2].0);
                    if e.min == e.max {
                        // A constant brick needs no decoding.
                        c[bin_of(e.min)] += owned;
                        return Ok(c);
                    }
                    store.read_brick_f32(id, raw, vals)?;
                    let o = grid.origin(grid.coords(id));
                    for z in r[2].0..r[2].1 {
                        for y in r[1].0..r[1].1 {
                            let lz = (z - o[2] + apron) as usize;
                            let ly = (y - o[1] + apron) as usize;
                            let row = (lz * padded + ly) * padded;
                            let x0 = row + (r[0].0 - o[0] + apron) as usize;
                            let x1 = x0 + (r[0].1 - r[0].0) as usize;
                            for &v in &vals[x0..x1] {
                                c[bin_of(v)] += 1;
                            }
                        }
                    }
                    Ok(c)
                },
            )
            .try_reduce(
                || vec![0u64; bins],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                    Ok(a)
                },
            )?;
        let voxels = counts.iter().sum();
        Ok(Histogram {
            lo,
            hi,
            counts,
            voxels,
        })
    }

    /// The lower edge of bin `b`.
    pub fn edge(&self, b: usize) -> f64 {
        self.lo + (self.hi - self.lo) * b as f64 / self.counts.len() as f64
    }

    /// The value below which `p` percent of the voxels lie, to the resolution of a bin
    /// (interpolated linearly inside the bin that holds it).
    pub fn percentile(&self, p: f64) -> f64 {
        let target = (p / 100.0).clamp(0.0, 1.0) * self.voxels as f64;
        let mut below = 0.0;
        for (b, &c) in self.counts.iter().enumerate() {
            let c = c as f64;
            if c > 0.0 && below + c >= target {
                let f = ((target - below) / c).clamp(0.0, 1.0);
                return self.edge(b) + f * (self.edge(b + 1) - self.edge(b));
            }
            below += c;
        }
        self.hi
    }
}
