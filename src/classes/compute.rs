//! Computing the classified coarse levels from level 0 in one streamed pass: level 0 is read
//! once, brick row by brick row along Z; each level-0 voxel's cell is classified at
//! `SUBSAMPLES`³ points into the sums of the level-1 voxel whose footprint holds it; each
//! coarser level's sums are its 2×2×2 children's (a footprint is the union of its
//! children's); and a level's brick row is written once the planes under it and its aprons
//! are complete. Memory holds, per level, the Z-planes of sums its next brick row and the
//! level above still need (a brick row's worth, whatever the volume's depth), and the
//! records of the levels above 1 until level 1's are written (the file is level by level).

use super::file::{BrickRecord, ClassWriter};
use super::{normal_channel, summed_channels, CHANNELS, NORMAL_CHANNELS};
use crate::error::Result;
use crate::sampler::VoxelData;
use crate::tf::{BasisTables, TableAxis, TfFamily};
use pofvol_bricks::{BrickCache, BrickGrid, Store};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::VecDeque;
use std::path::Path;

/// Points per axis at which each level-0 voxel's cell is classified: the casters classify
/// the trilinear interpolant, not the voxels, and a narrow TF band crossed between two
/// voxels is a thin shell of the interpolant that no voxel value falls in (or a voxel
/// falls in the band and the whole voxel would count). 2 points a side (8 per voxel) take
/// the shell's thickness to within a quarter voxel.
pub const SUBSAMPLES: usize = 2;

const SUB3: usize = SUBSAMPLES * SUBSAMPLES * SUBSAMPLES;

/// Level-0 bricks classified per parallel batch (their level-1 sums are held until merged).
const BATCH: usize = 256;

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
    let nch = summed_channels(tables.bases());
    let mut writer = ClassWriter::create(out, store, tf)?;
    let total: usize = (1..store.levels()).map(|l| store.level_grid(l).len()).sum();
    let (mut done, mut nonempty) = (0usize, 0usize);
    // sums[l − 1]: level l's planes.
    let mut sums: Vec<LevelSums> = (1..store.levels())
        .map(|l| LevelSums::new(*store.level_grid(l), nch))
        .collect();
    // The records of levels above 1, written after level 1's.
    let mut held: Vec<Vec<BrickRecord>> = (1..store.levels()).map(|_| Vec::new()).collect();
    let g0 = *store.grid();
    for row in 0..g0.counts[2] {
        if let Some(first) = sums.first_mut() {
            first.add_level0_row(store, &tables, row)?;
        }
        for l in 1..sums.len() {
            let (finer, coarser) = sums.split_at_mut(l);
            coarser[0].add_from_children(&finer[l - 1]);
        }
        for (i, level) in sums.iter_mut().enumerate() {
            while let Some(r) = level.ready_row() {
                let records = level.row_records(r, tables.bases());
                done += records.len();
                nonempty += records.iter().filter(|r| !r.is_empty()).count();
                if i == 0 {
                    for rec in records {
                        writer.push(rec)?;
                    }
                } else {
                    held[i].extend(records);
                }
                level.next_row += 1;
                progress(done as u64, total as u64);
            }
        }
        // Planes no brick row and no coarser level needs any more.
        for l in 0..sums.len() {
            let coarser_done = sums.get(l + 1).map(|c| 2 * c.done);
            sums[l].drop_before(coarser_done);
        }
    }
    for records in held.into_iter().skip(1) {
        for rec in records {
            writer.push(rec)?;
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

/// One Z-plane of a level's footprint sums: per voxel (X fastest) the `channels` sums
/// (means before dividing by `counts`) and the number of sub-points summed.
struct Plane {
    sums: Vec<f64>,
    counts: Vec<u32>,
}

/// The planes of one coarse level's sums still needed: `planes[i]` is plane `first + i`;
/// planes below `done` are complete.
struct LevelSums {
    grid: BrickGrid,
    nch: usize,
    planes: VecDeque<Plane>,
    first: usize,
    done: usize,
    /// The next brick row (Z) to write.
    next_row: u32,
}

impl LevelSums {
    fn new(grid: BrickGrid, nch: usize) -> LevelSums {
        LevelSums {
            grid,
            nch,
            planes: VecDeque::new(),
            first: 0,
            done: 0,
            next_row: 0,
        }
    }

    fn dims(&self) -> [usize; 3] {
        self.grid.dims.map(|d| d as usize)
    }

    /// Plane `z`, made (zero) with those before it if missing.
    fn plane_mut(&mut self, z: usize) -> &mut Plane {
        let [nx, ny, _] = self.dims();
        while self.first + self.planes.len() <= z {
            self.planes.push_back(Plane {
                sums: vec![0.0; nx * ny * self.nch],
                counts: vec![0; nx * ny],
            });
        }
        &mut self.planes[z - self.first]
    }

    fn plane(&self, z: usize) -> &Plane {
        &self.planes[z - self.first]
    }

    /// The sums of level-0 brick row `row` added into this level (level 1); the planes
    /// whose footprints are then wholly read become complete.
    fn add_level0_row(&mut self, store: &Store, tables: &BasisTables, row: u32) -> Result<()> {
        let g0 = *store.grid();
        let nx = self.dims()[0];
        let nch = self.nch;
        let ids: Vec<u32> = (0..g0.counts[1])
            .flat_map(|y| (0..g0.counts[0]).map(move |x| g0.id([x, y, row])))
            .collect();
        for batch in ids.chunks(BATCH) {
            let blocks: Vec<Result<Block>> = batch
                .par_iter()
                .with_max_len(1)
                .map_init(
                    || BrickCache::new(4 << 20),
                    |cache, &id| level1_block(store, tables, id, cache),
                )
                .collect();
            for b in blocks {
                let b = b?;
                let w = [0, 1, 2].map(|a| b.hi[a] - b.lo[a]);
                for z in 0..w[2] {
                    let plane = self.plane_mut(b.lo[2] + z);
                    for y in 0..w[1] {
                        for x in 0..w[0] {
                            let s = (z * w[1] + y) * w[0] + x;
                            let v = (b.lo[1] + y) * nx + b.lo[0] + x;
                            plane.counts[v] += b.counts[s];
                            let to = &mut plane.sums[v * nch..(v + 1) * nch];
                            for (t, &f) in to.iter_mut().zip(&b.sums[s * nch..(s + 1) * nch]) {
                                *t += f;
                            }
                        }
                    }
                }
            }
        }
        let read = (((row + 1) * g0.brick) as u64).min(g0.dims[2]);
        self.done = if read == g0.dims[2] {
            self.dims()[2]
        } else {
            (read / 2) as usize
        };
        Ok(())
    }

    /// The planes of this level whose children (level `finer`) are now complete: each
    /// voxel's sums are its 2×2×2 children's (those inside the finer level).
    fn add_from_children(&mut self, finer: &LevelSums) {
        let d = self.dims();
        let fd = finer.dims();
        let target = if finer.done == fd[2] {
            d[2]
        } else {
            finer.done / 2
        };
        let nch = self.nch;
        for z in self.done..target {
            let children: Vec<&Plane> = (2 * z..(2 * z + 2).min(fd[2]))
                .map(|cz| finer.plane(cz))
                .collect();
            let plane = self.plane_mut(z);
            plane
                .sums
                .par_chunks_mut(d[0] * nch)
                .zip(plane.counts.par_chunks_mut(d[0]))
                .enumerate()
                .for_each(|(y, (sums, counts))| {
                    for x in 0..d[0] {
                        for c in &children {
                            for cy in 2 * y..(2 * y + 2).min(fd[1]) {
                                for cx in 2 * x..(2 * x + 2).min(fd[0]) {
                                    let v = cy * fd[0] + cx;
                                    counts[x] += c.counts[v];
                                    let from = &c.sums[v * nch..(v + 1) * nch];
                                    for (t, &f) in sums[x * nch..(x + 1) * nch].iter_mut().zip(from)
                                    {
                                        *t += f;
                                    }
                                }
                            }
                        }
                    }
                });
        }
        self.done = self.done.max(target);
    }

    /// The next brick row, once the planes under it and its aprons are complete.
    fn ready_row(&self) -> Option<u32> {
        let g = &self.grid;
        let r = self.next_row;
        let needs = ((r + 1) * g.brick + g.apron) as usize;
        (r < g.counts[2] && self.done >= needs.min(self.dims()[2])).then_some(r)
    }

    /// The records of brick row `r`, in id order.
    fn row_records(&self, r: u32, bases: usize) -> Vec<BrickRecord> {
        let g = self.grid;
        let per_row = g.counts[0] * g.counts[1];
        (r * per_row..(r + 1) * per_row)
            .into_par_iter()
            .with_max_len(1)
            .map(|id| {
                BrickRecord::of(
                    &self.brick_channels(g.coords(id), bases),
                    bases,
                    g.padded_voxels(),
                )
            })
            .collect()
    }

    /// The channels (`super::channels`) of brick `c`, every stored voxel (apron included,
    /// channel-major, then voxel X fastest): the footprint means of σᵢ, σᵢcᵢ, the
    /// covariances (σᵢσⱼ)‾ − σ̄ᵢσ̄ⱼ and the means of σᵢ∇v; apron voxels beyond the level repeat the edge voxel's,
    /// as the store's aprons do.
    fn brick_channels(&self, c: [u32; 3], nb: usize) -> Vec<f32> {
        let g = &self.grid;
        let p = g.padded();
        let pv = g.padded_voxels();
        let d = self.dims();
        let nch = self.nch;
        let o = g.origin(c);
        let at = |a: usize, l: usize| {
            (o[a] as i64 - g.apron as i64 + l as i64).clamp(0, d[a] as i64 - 1) as usize
        };
        let mut out = vec![0f32; nch * pv];
        for lz in 0..p {
            let plane = self.plane(at(2, lz));
            for ly in 0..p {
                for lx in 0..p {
                    let s = (lz * p + ly) * p + lx;
                    let v = at(1, ly) * d[0] + at(0, lx);
                    let n = plane.counts[v].max(1) as f64;
                    let sums = &plane.sums[v * nch..(v + 1) * nch];
                    let mean = |ch: usize| sums[ch] / n;
                    for ch in 0..CHANNELS * nb {
                        out[ch * pv + s] = mean(ch) as f32;
                    }
                    for ch in normal_channel(nb, 0)..nch {
                        out[ch * pv + s] = mean(ch) as f32;
                    }
                    // The moments kept as covariances (σᵢσⱼ)‾ − σ̄ᵢσ̄ⱼ, in f64 here: the
                    // frame's variance is then their weighted sum, with no difference of
                    // near equals.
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
        out
    }

    /// Drops the planes below both the next brick row's lowest apron plane and `coarser`
    /// (the first plane the next coarser level still reads, if any).
    fn drop_before(&mut self, coarser: Option<usize>) {
        let g = &self.grid;
        let row = (self.next_row * g.brick).saturating_sub(g.apron) as usize;
        let keep = row.min(coarser.unwrap_or(usize::MAX)).min(self.done);
        while self.first < keep && !self.planes.is_empty() {
            self.planes.pop_front();
            self.first += 1;
        }
    }
}

/// The level-1 sums one level-0 brick's own voxels contribute: the level-1 voxels
/// [lo, hi) and, per voxel (X fastest), the `channels` sums and the sub-points summed.
struct Block {
    lo: [usize; 3],
    hi: [usize; 3],
    sums: Vec<f64>,
    counts: Vec<u32>,
}

/// Level-0 brick `id`'s own voxels, each cell classified at `SUBSAMPLES`³ points (level-0
/// position i − ½ + (j + ½)/S per axis, v the trilinear value there, classified at the table
/// entry nearest it, as the casters classify), summed per level-1 voxel (footprint [2g,
/// 2g + 2)) as σᵢ(v), σᵢ(v)cᵢ(v), σᵢ(v)σⱼ(v) and σᵢ(v)∇v (the trilinear interpolant's
/// gradient there, level-0 voxel units), voxels in Z, Y, X order.
fn level1_block(
    store: &Store,
    tables: &BasisTables,
    id: u32,
    cache: &mut BrickCache,
) -> Result<Block> {
    let g0 = *store.grid();
    let nb = tables.bases();
    let nch = summed_channels(nb);
    let c0 = g0.coords(id);
    let r = g0.voxel_range(c0).map(|(a, b)| (a as usize, b as usize));
    let lo = r.map(|(a, _)| a / 2);
    let hi = r.map(|(_, b)| (b - 1) / 2 + 1);
    let w = [0, 1, 2].map(|a| hi[a] - lo[a]);
    let mut sums = vec![0f64; nch * w[0] * w[1] * w[2]];
    let mut counts = vec![0u32; w[0] * w[1] * w[2]];
    let brick = cache.get_level(store, 0, id)?;
    // The values once as f32 (as `VoxelData::get` gives them): the loop below then reads a
    // plain slice, not a dtype match per corner.
    let data = VoxelData::of(&brick.voxels);
    let values: Vec<f32> = (0..brick.voxels.len()).map(|i| data.get(i)).collect();
    let p0 = g0.padded();
    let a0 = g0.apron as usize;
    // The sub-points of a voxel's cell (`SubPoint`), offsets from the voxel. The apron
    // (≥ 1) holds every corner: a point lies within half a voxel of its own voxel.
    let (sy, sz) = (p0 as isize, (p0 * p0) as isize);
    let weights: Vec<SubPoint> = sub_points()
        .map(|off| {
            let lo = off.map(|o| o.floor());
            let fr = [0, 1, 2].map(|a| off[a] - lo[a]);
            let base = lo[0] as isize + lo[1] as isize * sy + lo[2] as isize * sz;
            let mut corner = [0usize; 8];
            let mut w = [0f32; 8];
            let mut dw = [[0f32; 8]; 3];
            for q in 0..8 {
                let b = [q & 1, (q >> 1) & 1, (q >> 2) & 1];
                // Negative offsets wrap: added to the voxel's index with wrapping_add.
                corner[q] =
                    (base + b[0] as isize + b[1] as isize * sy + b[2] as isize * sz) as usize;
                let along = |a: usize| if b[a] == 1 { fr[a] } else { 1.0 - fr[a] };
                w[q] = (0..3).map(along).product();
                for (d, dwd) in dw.iter_mut().enumerate() {
                    let sign = if b[d] == 1 { 1.0 } else { -1.0 };
                    dwd[q] = sign * (0..3).filter(|&a| a != d).map(along).product::<f32>();
                }
            }
            SubPoint { corner, w, dw }
        })
        .collect();
    let mut sig = vec![0f64; nb];
    let o0 = g0.origin(c0).map(|v| v as usize);
    for z in r[2].0..r[2].1 {
        let dz = (z - o0[2] + a0) * p0 * p0;
        let bz = (z / 2 - lo[2]) * w[1];
        for y in r[1].0..r[1].1 {
            let dy = dz + (y - o0[1] + a0) * p0;
            let by = (bz + y / 2 - lo[1]) * w[0];
            for x in r[0].0..r[0].1 {
                let s = by + x / 2 - lo[0];
                let d = dy + x - o0[0] + a0;
                counts[s] += SUB3 as u32;
                let at = &mut sums[s * nch..(s + 1) * nch];
                for SubPoint { corner, w, dw } in &weights {
                    let vals: [f32; 8] = std::array::from_fn(|q| values[d.wrapping_add(corner[q])]);
                    let v = (0..8).map(|q| w[q] * vals[q]).sum::<f32>();
                    let e = (tables.axis.coord(v) + 0.5) as usize;
                    let mut any = false;
                    for i in 0..nb {
                        let sigma = tables.sigma[i][e] as f64;
                        sig[i] = sigma;
                        if sigma > 0.0 {
                            any = true;
                            let c = tables.color[i][e];
                            at[i * CHANNELS] += sigma;
                            for ch in 0..3 {
                                at[i * CHANNELS + ch + 1] += sigma * c[ch] as f64;
                            }
                        }
                    }
                    if any {
                        let mut m = CHANNELS * nb;
                        for i in 0..nb {
                            for j in i..nb {
                                at[m] += sig[i] * sig[j];
                                m += 1;
                            }
                        }
                        let grad = dw.map(|g| (0..8).map(|q| g[q] * vals[q]).sum::<f32>() as f64);
                        for (i, &sigma) in sig.iter().enumerate() {
                            if sigma > 0.0 {
                                let n = normal_channel(nb, i);
                                for a in 0..NORMAL_CHANNELS {
                                    at[n + a] += sigma * grad[a];
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(Block {
        lo,
        hi,
        sums,
        counts,
    })
}

/// One sub-point of a voxel's cell: the stored voxel offsets of the 8 corners it
/// interpolates, their trilinear weights, and per axis the weights of the interpolant's
/// derivative there (∂/∂fᵃ of the trilinear weights).
struct SubPoint {
    corner: [usize; 8],
    w: [f32; 8],
    dw: [[f32; 8]; 3],
}

/// The `SUBSAMPLES`³ points of a voxel's cell as offsets from the voxel: −½ + (j + ½)/S per
/// axis, X fastest.
fn sub_points() -> impl Iterator<Item = [f32; 3]> {
    let at = |j: usize| -0.5 + (j as f32 + 0.5) / SUBSAMPLES as f32;
    (0..SUB3).map(move |q| {
        let s = SUBSAMPLES;
        [at(q % s), at((q / s) % s), at(q / (s * s))]
    })
}
