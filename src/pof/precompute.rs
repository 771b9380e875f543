//! Computing one brick's POF: for every sample view, the brick's minimum optical depth
//! D = −ln(1 − α) per basis over the rays it speaks for.
//!
//! Conservative by construction (see ARCHITECTURE.md, "POFs"):
//! - the field integrated is a lower bound of the renderer's extinction: per cell, the
//!   minimum of the table σᵢ over the cell's corner value range (trilinear values stay in it);
//! - it is integrated exactly along each ray (3D DDA through the cells), and one voxel's
//!   worth of the ray's largest σ is taken off, the most a sampled ray with step ≤ 1 can miss;
//! - a value speaks only for rays whose chord through the brick is ≥ `CHORD_RUN`·L (L = the
//!   brick's smallest edge); it is the minimum over a superset of those, rays with chord
//!   ≥ `CHORD_PRE`·L, on a grid of one ray per voxel, so slightly different views and ray
//!   positions at run time are still bounded.

use super::views::ViewGrid;
use crate::tf::BasisTables;
use glam::DVec3;

/// Precompute rays must cross the brick for at least this fraction of its smallest edge.
pub const CHORD_PRE: f64 = 0.75;
/// Run-time pixels receive a brick's POF only if their ray crosses at least this fraction.
pub const CHORD_RUN: f64 = 0.95;

/// Range minima of one basis' σ table in O(1) (a sparse table).
pub struct RangeMin {
    levels: Vec<Vec<f32>>,
}

impl RangeMin {
    /// Builds the sparse table of `values`.
    pub fn new(values: &[f32]) -> RangeMin {
        let mut levels = vec![values.to_vec()];
        let mut w = 1;
        while 2 * w <= values.len() {
            let prev = levels.last().unwrap();
            let next: Vec<f32> = (0..=values.len() - 2 * w)
                .map(|i| prev[i].min(prev[i + w]))
                .collect();
            levels.push(next);
            w *= 2;
        }
        RangeMin { levels }
    }

    /// min of values[a..=b].
    pub fn min(&self, a: usize, b: usize) -> f32 {
        let len = b - a + 1;
        let k = (usize::BITS - 1 - len.leading_zeros()) as usize;
        let l = &self.levels[k];
        l[a].min(l[b + 1 - (1 << k)])
    }
}

/// Where a brick lies: its owned box in voxel units and its stored block.
#[derive(Clone, Copy, Debug)]
pub struct BrickGeometry {
    /// Owned box, voxel units.
    pub lo: [f64; 3],
    /// See `lo`.
    pub hi: [f64; 3],
    /// Voxel position of stored voxel (0, 0, 0).
    pub base: [i64; 3],
    /// Stored edge (brick + 2·apron).
    pub padded: usize,
}

/// One brick's POF before encoding.
pub struct BrickPof {
    /// D per basis per view: `table[basis * views + view]`.
    pub table: Vec<f32>,
    /// With sets: `sets[(i * bases + j) * views + view]` = basis j's depth on the ray where
    /// basis i is minimal.
    pub sets: Option<Vec<f32>>,
}

/// Computes the POF of one brick from its decoded voxels.
pub fn brick_pof(
    data: &[f32],
    geo: &BrickGeometry,
    spacing: DVec3,
    tables: &BasisTables,
    mins: &[RangeMin],
    views: ViewGrid,
    sets: bool,
) -> BrickPof {
    let p = tables.bases();
    let nv = views.len();
    let mut table = vec![f32::MAX; p * nv];
    let mut set_vals = sets.then(|| vec![0f32; p * p * nv]);
    let extent: [f64; 3] = [0, 1, 2].map(|a| (geo.hi[a] - geo.lo[a]) * spacing[a]);
    let l = extent.iter().cloned().fold(f64::MAX, f64::min);
    if l < spacing.min_element() * 0.999 {
        // A brick thinner than a voxel (the last plane of a volume) speaks for nothing.
        table.iter_mut().for_each(|v| *v = 0.0);
        return BrickPof {
            table,
            sets: set_vals,
        };
    }
    let field = CellField::new(data, geo, tables, mins);
    let ds = spacing.min_element();
    let lo_w = DVec3::from_array(geo.lo) * spacing;
    let hi_w = DVec3::from_array(geo.hi) * spacing;
    let center = (lo_w + hi_w) * 0.5;
    let radius = (hi_w - lo_w).length() * 0.5 + ds;
    let mut acc = vec![0f64; p];
    let mut peak = vec![0f32; p];
    let mut best_ray: Vec<Vec<f32>> = vec![vec![0.0; p]; p];
    let half = views.opposite(0, 0).is_some();
    for i in 0..views.n_theta {
        if half && i >= views.n_theta.div_ceil(2) {
            break;
        }
        for j in 0..views.n_phi {
            let d = views.dir(i, j);
            let world_up = if d.z.abs() > 0.999 {
                DVec3::Y
            } else {
                DVec3::Z
            };
            let up = (world_up - world_up.dot(d) * d).normalize();
            let right = up.cross(d).normalize();
            let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for c in 0..8 {
                let q = DVec3::new(
                    if c & 1 == 0 { lo_w.x } else { hi_w.x },
                    if c & 2 == 0 { lo_w.y } else { hi_w.y },
                    if c & 4 == 0 { lo_w.z } else { hi_w.z },
                ) - center;
                u0 = u0.min(q.dot(right));
                u1 = u1.max(q.dot(right));
                v0 = v0.min(q.dot(up));
                v1 = v1.max(q.dot(up));
            }
            let nu = ((u1 - u0) / ds).ceil().max(1.0) as usize;
            let nvv = ((v1 - v0) / ds).ceil().max(1.0) as usize;
            let mut view_min = vec![f32::MAX; p];
            for a in 0..nvv {
                for b in 0..nu {
                    let u = u0 + (b as f64 + 0.5) * (u1 - u0) / nu as f64;
                    let v = v0 + (a as f64 + 0.5) * (v1 - v0) / nvv as f64;
                    let origin = center + right * u + up * v + d * radius;
                    let dir = -d;
                    let Some((t0, t1)) = slab(origin, dir, lo_w, hi_w) else {
                        continue;
                    };
                    if t1 - t0 < CHORD_PRE * l {
                        continue;
                    }
                    acc.iter_mut().for_each(|x| *x = 0.0);
                    peak.iter_mut().for_each(|x| *x = 0.0);
                    field.integrate(origin, dir, t0, t1, spacing, &mut acc, &mut peak);
                    for k in 0..p {
                        let dk = (acc[k] - peak[k] as f64 * ds).max(0.0) as f32;
                        if dk < view_min[k] {
                            view_min[k] = dk;
                            if sets {
                                for m in 0..p {
                                    best_ray[k][m] = (acc[m] - peak[m] as f64 * ds).max(0.0) as f32;
                                }
                            }
                        }
                    }
                }
            }
            let mut put = |i: usize, j: usize| {
                let view = i * views.n_phi + j;
                for k in 0..p {
                    table[k * nv + view] = if view_min[k] == f32::MAX {
                        0.0
                    } else {
                        view_min[k]
                    };
                    if let Some(s) = set_vals.as_mut() {
                        for m in 0..p {
                            s[(k * p + m) * nv + view] = best_ray[k][m];
                        }
                    }
                }
            };
            put(i, j);
            if let Some((oi, oj)) = views.opposite(i, j) {
                put(oi, oj);
            }
        }
    }
    BrickPof {
        table,
        sets: set_vals,
    }
}

/// Ray–box intersection in world units; `None` if the ray misses.
pub fn slab(origin: DVec3, dir: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, f64)> {
    let mut t0 = f64::MIN;
    let mut t1 = f64::MAX;
    for a in 0..3 {
        if dir[a].abs() < 1e-300 {
            if origin[a] < lo[a] || origin[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (mut u, mut v) = ((lo[a] - origin[a]) / dir[a], (hi[a] - origin[a]) / dir[a]);
        if u > v {
            std::mem::swap(&mut u, &mut v);
        }
        t0 = t0.max(u);
        t1 = t1.min(v);
    }
    (t1 > t0).then_some((t0, t1))
}

/// Per cell of the owned box, per basis, a lower bound of σ anywhere in the cell.
struct CellField {
    /// First cell (voxel units).
    c0: [i64; 3],
    /// Cells per axis.
    n: [usize; 3],
    bases: usize,
    /// `sigma[cell * bases + basis]`.
    sigma: Vec<f32>,
}

impl CellField {
    fn new(
        data: &[f32],
        geo: &BrickGeometry,
        tables: &BasisTables,
        mins: &[RangeMin],
    ) -> CellField {
        let c0 = [0, 1, 2].map(|a| geo.lo[a].floor() as i64);
        let n = [0, 1, 2].map(|a| ((geo.hi[a].ceil() as i64 - c0[a]).max(1)) as usize);
        let bases = tables.bases();
        let pd = geo.padded;
        let mut sigma = Vec::with_capacity(n[0] * n[1] * n[2] * bases);
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let l = [x, y, z].map(|v| v as i64);
                    let idx = |dx: i64, dy: i64, dz: i64| {
                        let q = [0, 1, 2].map(|a| {
                            let d = [dx, dy, dz][a];
                            (c0[a] + l[a] + d - geo.base[a]).clamp(0, pd as i64 - 1) as usize
                        });
                        (q[2] * pd + q[1]) * pd + q[0]
                    };
                    let (mut mn, mut mx) = (f32::MAX, f32::MIN);
                    for c in 0..8 {
                        let v = data[idx(c & 1, (c >> 1) & 1, (c >> 2) & 1)];
                        mn = mn.min(v);
                        mx = mx.max(v);
                    }
                    let (a, b) = tables.axis.entry_range(mn, mx);
                    for m in mins {
                        sigma.push(m.min(a, b));
                    }
                }
            }
        }
        CellField {
            c0,
            n,
            bases,
            sigma,
        }
    }

    /// Adds ∫ σ_lb dt over [t0, t1] of the ray to `acc` per basis, and the largest cell
    /// σ met to `peak`.
    #[allow(clippy::too_many_arguments)]
    fn integrate(
        &self,
        origin: DVec3,
        dir: DVec3,
        t0: f64,
        t1: f64,
        spacing: DVec3,
        acc: &mut [f64],
        peak: &mut [f32],
    ) {
        let tm = 0.5 * (t0 + t1);
        let q = (origin + dir * t0) / spacing;
        let qm = (origin + dir * tm) / spacing;
        let mut cell = [0i64; 3];
        let mut step = [0i64; 3];
        let mut t_max = [f64::MAX; 3];
        let mut t_delta = [f64::MAX; 3];
        for a in 0..3 {
            // Start cell from a point just inside the segment, to avoid face ambiguity.
            let start = q[a] + (qm[a] - q[a]) * 1e-9;
            cell[a] = (start.floor() as i64 - self.c0[a]).clamp(0, self.n[a] as i64 - 1);
            if dir[a] > 0.0 {
                step[a] = 1;
                let next = (self.c0[a] + cell[a] + 1) as f64;
                t_max[a] = t0 + (next - q[a]) * spacing[a] / dir[a];
                t_delta[a] = spacing[a] / dir[a];
            } else if dir[a] < 0.0 {
                step[a] = -1;
                let next = (self.c0[a] + cell[a]) as f64;
                t_max[a] = t0 + (next - q[a]) * spacing[a] / dir[a];
                t_delta[a] = -spacing[a] / dir[a];
            }
        }
        let mut t = t0;
        loop {
            let a = if t_max[0] < t_max[1] {
                if t_max[0] < t_max[2] {
                    0
                } else {
                    2
                }
            } else if t_max[1] < t_max[2] {
                1
            } else {
                2
            };
            let t_next = t_max[a].min(t1);
            let len = (t_next - t).max(0.0);
            let ci =
                (cell[2] as usize * self.n[1] + cell[1] as usize) * self.n[0] + cell[0] as usize;
            let s = &self.sigma[ci * self.bases..(ci + 1) * self.bases];
            for k in 0..self.bases {
                acc[k] += s[k] as f64 * len;
                peak[k] = peak[k].max(s[k]);
            }
            if t_next >= t1 {
                break;
            }
            t = t_next;
            cell[a] += step[a];
            if cell[a] < 0 || cell[a] >= self.n[a] as i64 {
                break;
            }
            t_max[a] += t_delta[a];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_min_matches_brute_force() {
        let v: Vec<f32> = (0..37).map(|i| ((i * 7919) % 23) as f32).collect();
        let r = RangeMin::new(&v);
        for a in 0..37 {
            for b in a..37 {
                let m = v[a..=b].iter().cloned().fold(f32::MAX, f32::min);
                assert_eq!(r.min(a, b), m);
            }
        }
    }
}
