//! Computing one brick's POF: for every sample view, per basis and per each of S×S
//! sub-footprints (S = 1 is the paper's single minimum), the minimum over rays of the
//! brick's optical depth D = −ln(1 − α) *per unit of chord* — so that a run-time pixel,
//! whose ray crosses the brick for a chord c, is credited ρ·(c − Δ): grazing rays get
//! little, rays through the core get the most, and none gets more than it has.
//!
//! Conservative by construction (ARCHITECTURE.md, "POFs"):
//! - the field integrated is a lower bound of the renderer's extinction: per cell, the
//!   minimum of the table σᵢ over the cell's corner value range (trilinear values stay in
//!   it), and per slab of cells along the view's principal axis the minimum over the 3×3
//!   cells (transverse to the axis) centred on the cell of the segment's midpoint, which
//!   hold every cell the segment can touch in that slab — so each ray's sum bounds its
//!   exact integral from below, and also that of every ray within one cell of it;
//! - one slab's worth of the ray's largest σ is taken off, the most a sampled ray (step ≤ 1
//!   voxel) can miss at the brick's ends;
//! - a value speaks only for pixels whose ray crosses the brick for ≥ `CHORD_RUN`·L (L = the
//!   brick's smallest edge) and whose position falls in the sub-footprint; it is the minimum
//!   over a superset: rays with chord ≥ `CHORD_PRE`·L, `RAY_PITCH` (2) voxels apart (each
//!   bound covers a tube ±1 cell wide, so no line between two rays goes unbounded), within
//!   one voxel of the sub-footprint.

use super::driver::PofOptions;
use super::views::{footprint_uv, view_frame, ViewGrid};
use crate::rays::slab;
use crate::simd::wide8::gather;
use crate::tf::BasisTables;
pub use crate::tf::RangeMin;
use glam::DVec3;
use wide::{f32x8, i32x8, CmpGt};

/// Most bases a family may have (per-ray sums live on the stack).
pub const MAX_BASES: usize = crate::tf::MAX_BASES;

/// Sub-cells per voxel of the lower-bound field.
pub const FIELD_RES: usize = 1;

/// Relative spread of cell bounds below which a brick counts as homogeneous.
pub const HOMOGENEOUS: f32 = 0.02;

/// Spacing of precompute rays in the view plane, in units of the smallest voxel spacing.
/// Each ray's bound covers a tube ±1 cell wide around it (the 3×3 slab minimum), so rays
/// two cells apart leave no line unbounded between them.
pub const RAY_PITCH: f64 = 2.0;

/// Precompute rays must cross the brick for at least this fraction of its smallest edge.
pub const CHORD_PRE: f64 = 0.2;
/// Run-time pixels receive a brick's POF only if their ray crosses at least this fraction.
pub const CHORD_RUN: f64 = 0.25;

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
    /// D per basis, sub-footprint and view: `table[(basis * S² + sub) * views + view]`.
    pub table: Vec<f32>,
    /// With sets: `sets[((i * bases + j) * S² + sub) * views + view]` = basis j's depth on
    /// the ray where basis i is minimal in that sub-footprint.
    pub sets: Option<Vec<f32>>,
}

/// Computes the POF of one brick from its decoded voxels, at `opts`' views, with its
/// `subdiv`² sub-footprints and (with `sets`) its POF sets.
pub fn brick_pof(
    data: &[f32],
    geo: &BrickGeometry,
    spacing: DVec3,
    tables: &BasisTables,
    mins: &[RangeMin],
    opts: &PofOptions,
) -> BrickPof {
    let PofOptions {
        views,
        subdiv,
        sets,
        ..
    } = *opts;
    let p = tables.bases();
    let nv = views.len();
    let ns = subdiv * subdiv;
    let mut table = vec![0f32; p * ns * nv];
    let mut set_vals = sets.then(|| vec![0f32; p * p * ns * nv]);
    let lo_w = DVec3::from_array(geo.lo) * spacing;
    let hi_w = DVec3::from_array(geo.hi) * spacing;
    let l = (hi_w - lo_w).min_element();
    let ds = spacing.min_element();
    if l < ds * 0.999 {
        // A brick thinner than a voxel (the last plane of a volume) speaks for nothing.
        return BrickPof {
            table,
            sets: set_vals,
        };
    }
    let field = SlabField::new(data, geo, tables, mins);
    // A brick whose cells all bound σ alike (within `HOMOGENEOUS`) needs no rays: the
    // smallest cell bound is a lower bound of any ray's depth per unit chord, and no view
    // could claim much more. Most bricks inside a body are like this.
    if field
        .range
        .iter()
        .all(|&(a, b)| a >= b * (1.0 - HOMOGENEOUS))
    {
        for k in 0..p {
            table[k * ns * nv..(k + 1) * ns * nv].fill(field.range[k].0);
        }
        if let Some(sv) = set_vals.as_mut() {
            for i in 0..p {
                for m in 0..p {
                    let at = (i * p + m) * ns * nv;
                    sv[at..at + ns * nv].fill(field.range[m].0);
                }
            }
        }
        return BrickPof {
            table,
            sets: set_vals,
        };
    }
    let center = (lo_w + hi_w) * 0.5;
    let radius = (hi_w - lo_w).length() * 0.5 + ds;
    // Per sub-footprint and basis: the minimum, and (sets) all bases on that ray.
    let mut best = vec![f32::MAX; ns * p];
    let mut best_set = vec![0f32; ns * p * p];
    let half = views.opposite(0, 0).is_some();
    for i in 0..views.n_theta {
        if half && i >= views.n_theta.div_ceil(2) {
            break;
        }
        for j in 0..views.n_phi {
            let d = views.dir(i, j);
            let (right, up) = view_frame(d);
            let [u0, u1, v0, v1] = footprint_uv(lo_w, hi_w, right, up);
            let (du, dv) = ((u1 - u0) / subdiv as f64, (v1 - v0) / subdiv as f64);
            let nu = ((u1 - u0) / (ds * RAY_PITCH)).ceil().max(1.0) as usize;
            let nvv = ((v1 - v0) / (ds * RAY_PITCH)).ceil().max(1.0) as usize;
            best.iter_mut().for_each(|b| *b = f32::MAX);
            let axis = field.principal(d, spacing);
            let fine = spacing / FIELD_RES as f64;
            // Rays are integrated 8 at a time, one per lane (`SlabField::integrate_lanes`).
            let mut batch: Vec<PendingRay> = Vec::with_capacity(LANES);
            let mut depths = [[0f32; MAX_BASES]; LANES];
            let mut credit = |batch: &mut Vec<PendingRay>,
                              depths: &mut [[f32; MAX_BASES]; LANES]| {
                field.integrate_lanes(batch, axis, depths);
                for (ray, d) in batch.iter().zip(depths.iter()) {
                    // Stored per unit length: the run-time pixel multiplies by its own chord.
                    let inv_chord = (1.0 / ray.chord) as f32;
                    let ray_d: [f32; MAX_BASES] = std::array::from_fn(|k| d[k] * inv_chord);
                    let ray_d = &ray_d[..p];
                    // Sub-footprints within one voxel of this ray.
                    let range = |x: f64, x0: f64, w: f64| {
                        let a = (((x - ds - x0) / w).floor().max(0.0) as usize).min(subdiv - 1);
                        let b = (((x + ds - x0) / w).floor().max(0.0) as usize).min(subdiv - 1);
                        a..=b
                    };
                    for sv in range(ray.v, v0, dv) {
                        for su in range(ray.u, u0, du) {
                            let s = sv * subdiv + su;
                            for k in 0..p {
                                if ray_d[k] < best[s * p + k] {
                                    best[s * p + k] = ray_d[k];
                                    if sets {
                                        best_set[(s * p + k) * p..(s * p + k + 1) * p]
                                            .copy_from_slice(ray_d);
                                    }
                                }
                            }
                        }
                    }
                }
                batch.clear();
            };
            for a in 0..nvv {
                let v = v0 + (a as f64 + 0.5) * (v1 - v0) / nvv as f64;
                for b in 0..nu {
                    let u = u0 + (b as f64 + 0.5) * (u1 - u0) / nu as f64;
                    let origin = center + right * u + up * v + d * radius;
                    let Some((t0, t1)) = slab(origin, -d, lo_w, hi_w) else {
                        continue;
                    };
                    if t1 - t0 < CHORD_PRE * l {
                        continue;
                    }
                    batch.push(PendingRay {
                        u,
                        v,
                        chord: t1 - t0,
                        segment: field.segment(origin, -d, t0, t1, fine, axis),
                    });
                    if batch.len() == LANES {
                        credit(&mut batch, &mut depths);
                    }
                }
            }
            if !batch.is_empty() {
                credit(&mut batch, &mut depths);
            }
            let out = ViewSlot {
                table: &mut table,
                sets: set_vals.as_mut(),
                ns,
                p,
                nv,
                n_phi: views.n_phi,
            };
            out.put(i, j, &best, &best_set);
            if let Some((oi, oj)) = views.opposite(i, j) {
                // The opposite view sees the same lines, mirrored left-right in its frame.
                mirror_into(
                    &mut best,
                    &mut best_set,
                    subdiv,
                    p,
                    views,
                    (i, j),
                    (oi, oj),
                    sets,
                );
                let out = ViewSlot {
                    table: &mut table,
                    sets: set_vals.as_mut(),
                    ns,
                    p,
                    nv,
                    n_phi: views.n_phi,
                };
                out.put(oi, oj, &best, &best_set);
            }
        }
    }
    BrickPof {
        table,
        sets: set_vals,
    }
}

/// Where a view's minima go in the brick's POF arrays.
struct ViewSlot<'a> {
    table: &'a mut [f32],
    sets: Option<&'a mut Vec<f32>>,
    ns: usize,
    p: usize,
    nv: usize,
    n_phi: usize,
}

impl ViewSlot<'_> {
    fn put(self, i: usize, j: usize, best: &[f32], best_set: &[f32]) {
        let (ns, p, nv) = (self.ns, self.p, self.nv);
        let view = i * self.n_phi + j;
        let mut sets = self.sets;
        for s in 0..ns {
            for k in 0..p {
                let v = best[s * p + k];
                self.table[(k * ns + s) * nv + view] = if v == f32::MAX { 0.0 } else { v };
                if let Some(sv) = sets.as_mut() {
                    for m in 0..p {
                        let x = if v == f32::MAX {
                            0.0
                        } else {
                            best_set[(s * p + k) * p + m]
                        };
                        sv[((k * p + m) * ns + s) * nv + view] = x;
                    }
                }
            }
        }
    }
}

/// Re-indexes sub-footprints from view (i, j) to its opposite: a line at (u, v) in one
/// frame is at (u', v') in the other, found by mapping each sub-footprint's centre.
#[allow(clippy::too_many_arguments)]
fn mirror_into(
    best: &mut [f32],
    best_set: &mut [f32],
    subdiv: usize,
    p: usize,
    views: ViewGrid,
    from: (usize, usize),
    to: (usize, usize),
    sets: bool,
) {
    if subdiv == 1 {
        return;
    }
    let (r0, u0) = view_frame(views.dir(from.0, from.1));
    let (r1, u1) = view_frame(views.dir(to.0, to.1));
    let old = best.to_vec();
    let old_set = best_set.to_vec();
    for sv in 0..subdiv {
        for su in 0..subdiv {
            // Centre of target sub-footprint in the normalised [-1, 1]² frame of `to`, as a
            // direction in the plane, expressed in the frame of `from`. The footprint of a
            // box is symmetric, so normalised coordinates carry over.
            let x = (su as f64 + 0.5) / subdiv as f64 * 2.0 - 1.0;
            let y = (sv as f64 + 0.5) / subdiv as f64 * 2.0 - 1.0;
            let w = r1 * x + u1 * y;
            let (fx, fy) = (w.dot(r0), w.dot(u0));
            let fu = (((fx + 1.0) * 0.5 * subdiv as f64).floor().max(0.0) as usize).min(subdiv - 1);
            let fv = (((fy + 1.0) * 0.5 * subdiv as f64).floor().max(0.0) as usize).min(subdiv - 1);
            let (s_to, s_from) = (sv * subdiv + su, fv * subdiv + fu);
            best[s_to * p..(s_to + 1) * p].copy_from_slice(&old[s_from * p..(s_from + 1) * p]);
            if sets {
                best_set[s_to * p * p..(s_to + 1) * p * p]
                    .copy_from_slice(&old_set[s_from * p * p..(s_from + 1) * p * p]);
            }
        }
    }
}

/// The lower-bound field of a brick, ready for slab-wise integration along each axis.
struct SlabField {
    /// First cell (voxel units).
    c0: [i64; 3],
    /// Cells per axis.
    n: [usize; 3],
    bases: usize,
    /// Per principal axis a: per cell, per basis, the min of σ_lb over the 3×3 cells
    /// (transverse to a) centred on that cell: `min2[a][cell * bases + basis]`.
    min2: [Vec<f32>; 3],
    /// Per basis, the smallest and largest cell σ_lb of the brick.
    range: Vec<(f32, f32)>,
}

impl SlabField {
    /// Builds the field on sub-cells of 1/`FIELD_RES` voxel. The renderer's trilinear
    /// interpolant is multilinear on every sub-cell too, so its range there is the range of
    /// the sub-cell's 8 corner values: finer sub-cells give tighter bounds at material
    /// boundaries, where a whole voxel cell straddles a gap in the TF.
    fn new(
        data: &[f32],
        geo: &BrickGeometry,
        tables: &BasisTables,
        mins: &[RangeMin],
    ) -> SlabField {
        let r = FIELD_RES as i64;
        let c0 = [0, 1, 2].map(|a| geo.lo[a].floor() as i64 * r);
        let n = [0, 1, 2].map(|a| ((geo.hi[a].ceil() as i64 * r - c0[a]).max(1)) as usize);
        let bases = tables.bases();
        let pd = geo.padded;
        let cells = n[0] * n[1] * n[2];
        // Interpolated values at the sub-cell corners.
        let (gx, gy) = (n[0] + 1, n[1] + 1);
        let mut corner = vec![0f32; gx * gy * (n[2] + 1)];
        let at_voxel = |x: i64, y: i64, z: i64| {
            let q = [x, y, z];
            let q = [0, 1, 2].map(|a| (q[a] - geo.base[a]).clamp(0, pd as i64 - 1) as usize);
            data[(q[2] * pd + q[1]) * pd + q[0]]
        };
        for k in 0..=n[2] {
            for j in 0..=n[1] {
                for i in 0..=n[0] {
                    let g = [i, j, k].map(|v| v as i64);
                    let v0 = [0, 1, 2].map(|a| (c0[a] + g[a]).div_euclid(r));
                    let f = [0, 1, 2].map(|a| (c0[a] + g[a]).rem_euclid(r) as f32 / r as f32);
                    let mut v = 0f32;
                    for c in 0..8 {
                        let d = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
                        let w: f32 = (0..3)
                            .map(|a| if d[a] == 1 { f[a] } else { 1.0 - f[a] })
                            .product();
                        if w > 0.0 {
                            v += w * at_voxel(v0[0] + d[0], v0[1] + d[1], v0[2] + d[2]);
                        }
                    }
                    corner[(k * gy + j) * gx + i] = v;
                }
            }
        }
        let mut sigma = Vec::with_capacity(cells * bases);
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let (mut mn, mut mx) = (f32::MAX, f32::MIN);
                    for c in 0..8 {
                        let v = corner
                            [((z + ((c >> 2) & 1)) * gy + y + ((c >> 1) & 1)) * gx + x + (c & 1)];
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
        let at = |c: [usize; 3], k: usize| sigma[((c[2] * n[1] + c[1]) * n[0] + c[0]) * bases + k];
        let min2 = [0, 1, 2].map(|a| {
            let (b, c) = ((a + 1) % 3, (a + 2) % 3);
            let mut out = vec![0f32; cells * bases];
            for z in 0..n[2] {
                for y in 0..n[1] {
                    for x in 0..n[0] {
                        let cell = [x, y, z];
                        for k in 0..bases {
                            let mut m = f32::MAX;
                            for db in -1i64..=1 {
                                for dc in -1i64..=1 {
                                    let mut q = cell;
                                    q[b] = (q[b] as i64 + db).clamp(0, n[b] as i64 - 1) as usize;
                                    q[c] = (q[c] as i64 + dc).clamp(0, n[c] as i64 - 1) as usize;
                                    m = m.min(at(q, k));
                                }
                            }
                            out[((z * n[1] + y) * n[0] + x) * bases + k] = m;
                        }
                    }
                }
            }
            out
        });
        let range = (0..bases)
            .map(|k| {
                sigma[k..]
                    .iter()
                    .step_by(bases)
                    .fold((f32::MAX, 0f32), |(a, b), &x| (a.min(x), b.max(x)))
            })
            .collect();
        SlabField {
            c0,
            n,
            bases,
            min2,
            range,
        }
    }

    /// The axis along which the ray advances fastest in voxel units: per slab of cells along
    /// it the ray moves at most one cell sideways, so it touches at most 2×2 cells.
    fn principal(&self, d: DVec3, spacing: DVec3) -> usize {
        let r = d.abs() / spacing;
        if r.x >= r.y && r.x >= r.z {
            0
        } else if r.y >= r.z {
            1
        } else {
            2
        }
    }

    /// The segment of the ray `origin + t·dir`, t in [t0, t1], in cell units along the
    /// principal axis `a` (`spacing` is the field's cell size in world units).
    fn segment(
        &self,
        origin: DVec3,
        dir: DVec3,
        t0: f64,
        t1: f64,
        spacing: DVec3,
        a: usize,
    ) -> Segment {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let p0 = (origin + dir * t0) / spacing;
        let p1 = (origin + dir * t1) / spacing;
        let (qs, qe) = if p0[a] <= p1[a] { (p0, p1) } else { (p1, p0) };
        let span = (qe[a] - qs[a]).max(1e-12);
        // Cell-relative coordinates in f32: a brick spans a few dozen cells.
        let sa = (qs[a] - self.c0[a] as f64) as f32;
        let ea = (qe[a] - self.c0[a] as f64) as f32;
        Segment {
            sa,
            sb: (qs[b] - self.c0[b] as f64) as f32,
            sc: (qs[c] - self.c0[c] as f64) as f32,
            ea,
            len_per_a: ((t1 - t0) / span) as f32,
            gb: ((qe[b] - qs[b]) / span) as f32,
            gc: ((qe[c] - qs[c]) / span) as f32,
            k0: (sa.floor() as i64).max(0) as i32,
            k1: (ea.ceil() as i64).clamp(0, self.n[a] as i64) as i32,
        }
    }

    /// Lower bound of each basis' optical depth along each ray of `rays` (at most 8, one
    /// per lane) into `out`: per slab of cells along axis `a`, the segment's length times
    /// the 3×3 minimum around the cell of its midpoint (the segment moves at most ½ cell
    /// sideways from it each way). Lanes step through the union of their slabs; a lane
    /// outside its own adds exactly 0, so each lane's sum is `integrate_one`'s, bit for bit.
    fn integrate_lanes(&self, rays: &[PendingRay], a: usize, out: &mut [[f32; MAX_BASES]; LANES]) {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let lane = |f: fn(&Segment) -> f32| {
            f32x8::from(std::array::from_fn::<f32, LANES, _>(|l| {
                rays.get(l).map_or(0.0, |r| f(&r.segment))
            }))
        };
        let (sa, sb, sc, ea) = (
            lane(|s| s.sa),
            lane(|s| s.sb),
            lane(|s| s.sc),
            lane(|s| s.ea),
        );
        let (len_per_a, gb, gc) = (lane(|s| s.len_per_a), lane(|s| s.gb), lane(|s| s.gc));
        let ks = |f: fn(&Segment) -> i32| {
            i32x8::from(std::array::from_fn::<i32, LANES, _>(|l| {
                rays.get(l).map_or(0, |r| f(&r.segment))
            }))
        };
        let (k0, k1) = (ks(|s| s.k0), ks(|s| s.k1));
        let first = rays.iter().map(|r| r.segment.k0).min().unwrap_or(0);
        let last = rays.iter().map(|r| r.segment.k1).max().unwrap_or(0);
        let m2 = &self.min2[a];
        let stride = [1, self.n[0] as i32, (self.n[0] * self.n[1]) as i32];
        let (nb, nc) = (
            f32x8::splat((self.n[b] - 1) as f32),
            f32x8::splat((self.n[c] - 1) as f32),
        );
        let bases = self.bases;
        assert!(
            m2.len() >= self.n.iter().product::<usize>() * bases && self.n.iter().all(|&n| n > 0)
        );
        let mut acc = [f32x8::ZERO; MAX_BASES];
        for k in first..last {
            let kf = f32x8::splat(k as f32);
            let (x0, x1) = (kf.max(sa), (kf + f32x8::ONE).min(ea));
            let ki = i32x8::splat(k);
            let in_slab: f32x8 = bytemuck::cast(!k0.cmp_gt(ki) & k1.cmp_gt(ki));
            let live = in_slab & x1.cmp_gt(x0);
            if live.none() {
                continue;
            }
            let mid = f32x8::splat(0.5) * (x0 + x1) - sa;
            let cb = (sb + gb * mid).floor().max(f32x8::ZERO).min(nb).round_int();
            let cc = (sc + gc * mid).floor().max(f32x8::ZERO).min(nc).round_int();
            // Every axis' cell clamped into the grid (k already is, inside the slab; the clamp
            // makes the unchecked gather below sound whatever the segments say).
            let ka = ki.max(i32x8::ZERO).min(i32x8::splat(self.n[a] as i32 - 1));
            let ci = ka * i32x8::splat(stride[a])
                + cb * i32x8::splat(stride[b])
                + cc * i32x8::splat(stride[c]);
            // Idle lanes read cell 0 and add 0.
            let ci = (ci & bytemuck::cast::<f32x8, i32x8>(live)) * i32x8::splat(bases as i32);
            let w = live.blend((x1 - x0) * len_per_a, f32x8::ZERO);
            for (j, acc) in acc.iter_mut().enumerate().take(bases) {
                // SAFETY: the cell is clamped into the grid on every axis and j < bases, so the
                // index is below n0·n1·n2·bases, the length of `m2` (asserted above the loop).
                let s = unsafe { gather(m2, ci + i32x8::splat(j as i32)) };
                *acc += s * w;
            }
        }
        let lanes = acc.map(|v| v.to_array());
        for (l, o) in out.iter_mut().enumerate().take(rays.len()) {
            for (j, v) in o.iter_mut().enumerate().take(bases) {
                *v = lanes[j][l];
            }
        }
    }

    /// `integrate_lanes` for one segment, plainly: the reference its lanes must equal.
    #[cfg(test)]
    fn integrate_one(&self, seg: &Segment, a: usize) -> [f32; MAX_BASES] {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let mut acc = [0f32; MAX_BASES];
        let m2 = &self.min2[a];
        let stride = [1, self.n[0], self.n[0] * self.n[1]];
        let (nb, nc) = ((self.n[b] - 1) as f32, (self.n[c] - 1) as f32);
        for k in seg.k0..seg.k1 {
            let kf = k as f32;
            let (x0, x1) = (kf.max(seg.sa), (kf + 1.0).min(seg.ea));
            if x1 <= x0 {
                continue;
            }
            let mid = 0.5 * (x0 + x1) - seg.sa;
            let cb = (seg.sb + seg.gb * mid).floor().clamp(0.0, nb) as usize;
            let cc = (seg.sc + seg.gc * mid).floor().clamp(0.0, nc) as usize;
            let ci = k as usize * stride[a] + cb * stride[b] + cc * stride[c];
            let w = (x1 - x0) * seg.len_per_a;
            for (acc, &s) in acc
                .iter_mut()
                .zip(&m2[ci * self.bases..(ci + 1) * self.bases])
            {
                *acc += s * w;
            }
        }
        acc
    }
}

/// Lanes of `SlabField::integrate_lanes`.
const LANES: usize = 8;

/// A ray's segment through the field: start and end along the principal axis a, start
/// across it (b, c), slopes across per cell along a, length per cell along a, and the
/// slabs [k0, k1) it may touch.
#[derive(Clone, Copy, Debug)]
struct Segment {
    sa: f32,
    sb: f32,
    sc: f32,
    ea: f32,
    len_per_a: f32,
    gb: f32,
    gc: f32,
    k0: i32,
    k1: i32,
}

/// A precompute ray waiting for its batch: where it is in the view plane, its chord, and
/// its segment.
struct PendingRay {
    u: f64,
    v: f64,
    chord: f64,
    segment: Segment,
}

/// Tables of the family `json` on a byte axis (one entry per value 0 … 255), and their
/// range minima: the set-up of the tests below.
#[cfg(test)]
fn byte_tables(json: &str) -> (BasisTables, Vec<RangeMin>) {
    let tf = crate::tf::TfFamily::parse(json).unwrap();
    let tables = BasisTables::new(
        &tf,
        crate::tf::TableAxis {
            lo: 0.0,
            scale: 1.0,
            len: 256,
        },
    );
    let mins = tables.sigma.iter().map(|s| RangeMin::new(s)).collect();
    (tables, mins)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeded: random rays through a random brick, in batches of 1 to 8, integrated in
    /// lanes and one by one, agree bit for bit (the POF files do not depend on batching).
    #[test]
    fn lanes_integrate_as_the_scalar_reference() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (tables, mins) = byte_tables(
            r#"{"bases": [{"opacity": [[20, 0.0], [90, 0.3], [140, 0.05]]},
                          {"opacity": [[120, 0.0], [200, 0.9], [255, 0.9]]}]}"#,
        );
        // Smooth material with noise: cells with a positive bound, and boundaries.
        let data: Vec<f32> = (0..18 * 18 * 18)
            .map(|i| {
                let (x, y, z) = ((i % 18) as f64, ((i / 18) % 18) as f64, (i / 324) as f64);
                let v = 150.0 + 70.0 * (x / 3.0).sin() * (y / 4.0 + z / 5.0).cos();
                (v + 4.0 * next()).floor() as f32
            })
            .collect();
        let geo = BrickGeometry {
            lo: [16.0; 3],
            hi: [32.0, 32.0, 28.0],
            base: [15; 3],
            padded: 18,
        };
        let field = SlabField::new(&data, &geo, &tables, &mins);
        let spacing = DVec3::new(1.0, 0.8, 1.5);
        let (lo, hi) = (
            DVec3::from_array(geo.lo) * spacing,
            DVec3::from_array(geo.hi) * spacing,
        );
        let mut checked = 0;
        for _ in 0..300 {
            let d = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
            let axis = field.principal(d, spacing);
            let n = 1 + (next() * 8.0) as usize % 8;
            let rays: Vec<PendingRay> = (0..n)
                .filter_map(|_| {
                    let target = lo + (hi - lo) * DVec3::new(next(), next(), next());
                    let origin = target - d * 40.0;
                    let (t0, t1) = slab(origin, d, lo, hi)?;
                    Some(PendingRay {
                        u: 0.0,
                        v: 0.0,
                        chord: t1 - t0,
                        segment: field.segment(origin, d, t0, t1, spacing, axis),
                    })
                })
                .collect();
            let mut out = [[0f32; MAX_BASES]; LANES];
            field.integrate_lanes(&rays, axis, &mut out);
            for (r, got) in rays.iter().zip(&out) {
                let want = field.integrate_one(&r.segment, axis);
                assert_eq!(
                    got.map(f32::to_bits),
                    want.map(f32::to_bits),
                    "{:?}",
                    r.segment
                );
                checked += usize::from(want[0] > 0.0 || want[1] > 0.0);
            }
        }
        assert!(checked > 500, "only {checked} rays with depth");
    }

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

#[cfg(test)]
mod uniform_tests {
    use super::*;

    /// A uniform brick of σ = −ln(0.5) seen from anywhere: every sub-footprint's minimum is
    /// σ·(shortest admitted chord) less one voxel's worth, never more than σ times any chord.
    #[test]
    fn uniform_brick_depth_is_sigma_times_chord() {
        let (tables, mins) = byte_tables(r#"{"bases": [{"opacity": [[0, 0.5], [255, 0.5]]}]}"#);
        let data = vec![100f32; 18 * 18 * 18];
        let geo = BrickGeometry {
            lo: [16.0; 3],
            hi: [32.0; 3],
            base: [15; 3],
            padded: 18,
        };
        let views = ViewGrid {
            n_theta: 8,
            n_phi: 8,
        };
        let sigma = -(0.5f64).ln();
        for subdiv in [1, 4] {
            let opts = PofOptions {
                views,
                encoding: crate::pof::Encoding::Table,
                sets: false,
                subdiv,
            };
            let pof = brick_pof(&data, &geo, DVec3::ONE, &tables, &mins, &opts);
            let (lo, hi) = pof
                .table
                .iter()
                .fold((f32::MAX, 0f32), |(a, b), &v| (a.min(v), b.max(v)));
            // Per unit chord: exactly σ wherever a ray was admitted, 0 where none was.
            assert!(hi as f64 <= sigma * 1.0001, "subdiv {subdiv}: max {hi}");
            if subdiv == 1 {
                assert!(lo as f64 >= sigma * 0.9999, "subdiv {subdiv}: min {lo}");
            }
        }
    }
}
