//! Computing the classified coarse levels from level 0: each coarse brick (apron included)
//! from the level-0 voxels under it, one brick per task, so memory holds a task's sums and a
//! small cache of decoded level-0 bricks per thread whatever the store's size.

use super::file::{BrickRecord, ClassWriter};
use super::{channels, CHANNELS};
use crate::error::Result;
use crate::sampler::VoxelData;
use crate::tf::{BasisTables, TableAxis, TfFamily};
use pofvol_bricks::{BrickCache, Store};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// Coarse bricks computed per round (their records are written in order between rounds).
const ROUND: usize = 256;
/// Points per axis at which each level-0 voxel's cell is classified: the casters classify
/// the trilinear interpolant, not the voxels, and a narrow TF band crossed between two
/// voxels is a thin shell of the interpolant that no voxel value falls in (or a voxel
/// falls in the band and the whole voxel would count). 2 points a side (8 per voxel) take
/// the shell's thickness to within a quarter voxel.
pub const SUBSAMPLES: usize = 2;

/// Decoded level-0 bricks each thread keeps: neighbouring coarse bricks share the level-0
/// bricks under their aprons.
const CACHE_BYTES_PER_THREAD: usize = 64 << 20;

/// What `compute` did (the `pof` command's report).
#[derive(Clone, Debug, Serialize)]
pub struct ClassSummary {
    /// The file written.
    pub path: String,
    /// Coarse bricks over every level above 0.
    pub bricks: usize,
    /// Of those, the ones some basis can see (stored; the rest are empty records).
    pub nonempty: usize,
    /// Bytes of the file.
    pub bytes: u64,
    /// Wall time.
    pub seconds: f64,
}

/// Computes the classified levels of `store` (every level above 0) for `tf` and writes them
/// atomically to `out`; `progress(done, total)` over coarse bricks.
pub fn compute(
    store: &Store,
    tf: &TfFamily,
    out: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ClassSummary> {
    let started = std::time::Instant::now();
    let tables = BasisTables::new(tf, TableAxis::for_store(store.header()));
    let mut writer = ClassWriter::create(out, store, tf)?;
    let total: usize = (1..store.levels()).map(|l| store.level_grid(l).len()).sum();
    let (mut done, mut nonempty) = (0usize, 0usize);
    for level in 1..store.levels() {
        let n = store.level_grid(level).len() as u32;
        let ids: Vec<u32> = (0..n).collect();
        for round in ids.chunks(ROUND) {
            let records: Vec<Result<BrickRecord>> = round
                .par_iter()
                .with_max_len(1)
                .map_init(
                    || BrickCache::new(CACHE_BYTES_PER_THREAD),
                    |cache, &id| {
                        let means = brick_means(store, &tables, level, id, cache)?;
                        Ok(BrickRecord::of(&means, tables.bases(), pv(store, level)))
                    },
                )
                .collect();
            for r in records {
                let r = r?;
                nonempty += usize::from(!r.is_empty());
                writer.push(r)?;
            }
            done += round.len();
            progress(done as u64, total as u64);
        }
    }
    let bytes = writer.finish()?;
    Ok(ClassSummary {
        path: out.display().to_string(),
        bricks: total,
        nonempty,
        bytes,
        seconds: started.elapsed().as_secs_f64(),
    })
}

fn pv(store: &Store, level: usize) -> usize {
    store.level_grid(level).padded_voxels()
}

/// The channels (`super::channels`) of coarse brick `id` of `level`, every stored voxel
/// (apron included, channel-major, then voxel X fastest): the means over the voxel's
/// level-0 footprint, the cells of level-0 voxels [2ˡg, 2ˡ(g + 1)) (clipped to the volume),
/// of σᵢ(v), σᵢ(v)cᵢ(v) and σᵢ(v)σⱼ(v) at `SUBSAMPLES`³ points per cell (level-0 position
/// i − ½ + (j + ½)/S per axis, v the trilinear value there), each
/// level-0 value classified at the table entry nearest it, as the casters classify. Apron
/// voxels beyond the volume repeat the edge voxel, as the store's aprons do.
pub(crate) fn brick_means(
    store: &Store,
    tables: &BasisTables,
    level: usize,
    id: u32,
    cache: &mut BrickCache,
) -> Result<Vec<f32>> {
    let grid = *store.level_grid(level);
    let g0 = *store.grid();
    let f = 1i64 << level;
    let p = grid.padded() as i64;
    let pv = grid.padded_voxels();
    let nb = tables.bases();
    let origin = grid.origin(grid.coords(id));
    // The level-l index of stored voxel 0, and the stored voxels inside the level.
    let start: [i64; 3] = [0, 1, 2].map(|a| origin[a] as i64 - grid.apron as i64);
    let lo: [i64; 3] = [0, 1, 2].map(|a| start[a].max(0));
    let hi: [i64; 3] = [0, 1, 2].map(|a| (start[a] + p).min(grid.dims[a] as i64));
    // Their level-0 footprint, and the level-0 bricks holding it.
    let lo0: [i64; 3] = [0, 1, 2].map(|a| lo[a] * f);
    let hi0: [i64; 3] = [0, 1, 2].map(|a| (hi[a] * f).min(g0.dims[a] as i64));
    let b0 = g0.brick as i64;
    let nch = channels(nb);
    let mut sums = vec![0f64; nch * pv];
    let mut sig = vec![0f64; nb];
    let mut counts = vec![0u32; pv];
    let p0 = g0.padded() as i64;
    let a0 = g0.apron as i64;
    // The sub-points of a voxel's cell: the stored voxel offsets (from the voxel) of the 8
    // corners each interpolates, and their trilinear weights. The apron (≥ 1) holds every
    // corner: a point lies within half a voxel of its own voxel.
    let (sy, sz) = (p0 as isize, (p0 * p0) as isize);
    let weights: Vec<([usize; 8], [f32; 8])> = sub_points()
        .map(|off| {
            let lo = off.map(|o| o.floor());
            let fr = [0, 1, 2].map(|a| off[a] - lo[a]);
            let base = lo[0] as isize + lo[1] as isize * sy + lo[2] as isize * sz;
            let mut corner = [0usize; 8];
            let mut w = [0f32; 8];
            for q in 0..8 {
                let b = [q & 1, (q >> 1) & 1, (q >> 2) & 1];
                // Negative offsets wrap: added to the voxel's index with wrapping_add.
                corner[q] =
                    (base + b[0] as isize + b[1] as isize * sy + b[2] as isize * sz) as usize;
                w[q] = (0..3)
                    .map(|a| if b[a] == 1 { fr[a] } else { 1.0 - fr[a] })
                    .product();
            }
            (corner, w)
        })
        .collect();
    for bz in lo0[2] / b0..=(hi0[2] - 1) / b0 {
        for by in lo0[1] / b0..=(hi0[1] - 1) / b0 {
            for bx in lo0[0] / b0..=(hi0[0] - 1) / b0 {
                let c0 = [bx as u32, by as u32, bz as u32];
                let brick = cache.get_level(store, 0, g0.id(c0))?;
                let data = VoxelData::of(&brick.voxels);
                let o0 = g0.origin(c0).map(|v| v as i64);
                let r: [(i64, i64); 3] =
                    [0, 1, 2].map(|a| (lo0[a].max(o0[a]), hi0[a].min(o0[a] + b0)));
                for z in r[2].0..r[2].1 {
                    let sz = (z / f - start[2]) * p * p;
                    let dz = (z - o0[2] + a0) * p0 * p0;
                    for y in r[1].0..r[1].1 {
                        let sy = sz + (y / f - start[1]) * p;
                        let dy = dz + (y - o0[1] + a0) * p0;
                        for x in r[0].0..r[0].1 {
                            let s = (sy + x / f - start[0]) as usize;
                            let d = (dy + x - o0[0] + a0) as usize;
                            counts[s] += SUB3 as u32;
                            for &(corner, w) in &weights {
                                let v = (0..8)
                                    .map(|q| w[q] * data.get(d.wrapping_add(corner[q])))
                                    .sum::<f32>();
                                let e = (tables.axis.coord(v) + 0.5) as usize;
                                let mut any = false;
                                for i in 0..nb {
                                    let sigma = tables.sigma[i][e] as f64;
                                    sig[i] = sigma;
                                    if sigma > 0.0 {
                                        any = true;
                                        let c = tables.color[i][e];
                                        let at = |ch: usize| (i * CHANNELS + ch) * pv + s;
                                        sums[at(0)] += sigma;
                                        for ch in 0..3 {
                                            sums[at(ch + 1)] += sigma * c[ch] as f64;
                                        }
                                    }
                                }
                                if any {
                                    let mut m = CHANNELS * nb;
                                    for i in 0..nb {
                                        for j in i..nb {
                                            sums[m * pv + s] += sig[i] * sig[j];
                                            m += 1;
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    // Means of the stored voxels inside the level; those beyond it take the edge voxel's.
    let mut out = vec![0f32; nch * pv];
    let clamp = |a: usize, l: i64| (start[a] + l).clamp(lo[a], hi[a] - 1) - start[a];
    for lz in 0..p {
        for ly in 0..p {
            for lx in 0..p {
                let s = ((lz * p + ly) * p + lx) as usize;
                let from = ((clamp(2, lz) * p + clamp(1, ly)) * p + clamp(0, lx)) as usize;
                let n = counts[from].max(1) as f64;
                let mean = |ch: usize| sums[ch * pv + from] / n;
                for ch in 0..CHANNELS * nb {
                    out[ch * pv + s] = mean(ch) as f32;
                }
                // The moments kept as covariances (σᵢσⱼ)‾ − σ̄ᵢσ̄ⱼ, in f64 here: the frame's
                // variance is then their weighted sum, with no difference of near equals.
                let mut m = CHANNELS * nb;
                for i in 0..nb {
                    for j in i..nb {
                        let c = mean(m) - mean(i * CHANNELS) * mean(j * CHANNELS);
                        out[m * pv + s] = if i == j { c.max(0.0) } else { c } as f32;
                        m += 1;
                    }
                }
            }
        }
    }
    Ok(out)
}

const SUB3: usize = SUBSAMPLES * SUBSAMPLES * SUBSAMPLES;

/// The `SUBSAMPLES`³ points of a voxel's cell as offsets from the voxel: −½ + (j + ½)/S per
/// axis, X fastest.
fn sub_points() -> impl Iterator<Item = [f32; 3]> {
    let at = |j: usize| -0.5 + (j as f32 + 0.5) / SUBSAMPLES as f32;
    (0..SUB3).map(move |q| {
        let s = SUBSAMPLES;
        [at(q % s), at((q / s) % s), at(q / (s * s))]
    })
}
