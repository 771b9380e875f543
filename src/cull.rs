//! POF culling (the paper's 3.3 and 4.2.1): bricks front to back against a buffer of
//! accumulated optical depth; a brick is culled when every pixel its box covers is already
//! beyond the threshold; otherwise its POF lower bounds are added to the pixels they speak
//! for. It reads POFs only: no voxel, no payload is touched. Screen tiles run in parallel;
//! each pixel's decisions depend only on that pixel, so the result equals the sequential pass.

use crate::pof::precompute::CHORD_RUN;
use crate::pof::views::{footprint_uv, view_frame};
pub use crate::pof::Combine;
use crate::pof::PofStore;
use crate::raycast::VoxelRay;
use crate::render::{FrameContext, PlacedBrick};
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// Tile edge of the culling pass.
const CULL_TILE: usize = 64;

/// The world length of `ray`'s chord through brick `b`'s owned box (0 if it misses).
fn chord(ray: &VoxelRay, b: &PlacedBrick, delta: f32) -> f32 {
    let mut t0 = f32::MIN;
    let mut t1 = f32::MAX;
    for a in 0..3 {
        let (o, s) = (ray.o[a], ray.s[a]);
        if s == 0.0 {
            if o < b.lo[a] || o > b.hi[a] {
                return 0.0;
            }
            continue;
        }
        let inv = 1.0 / s;
        let (u, v) = ((b.lo[a] - o) * inv, (b.hi[a] - o) * inv);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    ((t1 - t0) * delta).max(0.0)
}

/// The pixels whose ray crosses brick `b` (its footprint, tight).
pub(crate) fn covered_pixels(ctx: &FrameContext, b: &PlacedBrick) -> Vec<(usize, usize)> {
    let w = ctx.camera.width;
    let mut out = Vec::new();
    for j in b.rect.y0..b.rect.y1 {
        for i in b.rect.x0..b.rect.x1 {
            if chord(&ctx.rays[j * w + i], b, ctx.delta) > 0.0 {
                out.push((i, j));
            }
        }
    }
    out
}

/// One brick's POF for this frame: sub-footprint values and where they lie on screen.
struct BrickDepths {
    /// Optical depth per unit chord, per sub-footprint (row-major S×S).
    rho: Vec<f32>,
    subdiv: usize,
    center: Vec3,
    right: Vec3,
    up: Vec3,
    /// u0, v0 of the footprint, and sub-footprints per unit of u and v.
    uv0: [f32; 2],
    inv: [f32; 2],
    /// Chord a pixel's ray needs for the POF to speak for it.
    need: f32,
}

impl BrickDepths {
    /// The value for a pixel ray (voxel units; `spacing` converts to world).
    fn at(&self, ray: &VoxelRay, spacing: Vec3) -> f32 {
        if self.subdiv == 1 {
            return self.rho[0];
        }
        let o = Vec3::from_array(ray.o) * spacing;
        let d = Vec3::from_array(ray.s) * spacing;
        // The ray's point nearest the brick's centre, in the brick's view frame.
        let t = (self.center - o).dot(d) / d.length_squared();
        let q = o + d * t - self.center;
        let s = self.subdiv;
        let cell =
            |x: f32, x0: f32, inv: f32| (((x - x0) * inv).floor().max(0.0) as usize).min(s - 1);
        let su = cell(q.dot(self.right), self.uv0[0], self.inv[0]);
        let sv = cell(q.dot(self.up), self.uv0[1], self.inv[1]);
        self.rho[sv * s + su]
    }
}

/// Indices (into `ctx.bricks`) of the bricks POF culling keeps, in visibility order.
pub(crate) fn pof_cull(
    ctx: &FrameContext,
    pofs: &PofStore,
    k: &[f64],
    threshold: f64,
    combine: Combine,
    spacing: &DVec3,
) -> Vec<usize> {
    let opaque = (-(1.0 - threshold).ln()) as f32;
    let subdiv = pofs.subdiv();
    // POF values once per brick (the same for every tile).
    let per_brick: Vec<BrickDepths> = ctx
        .bricks
        .par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(near, out), b| {
                let lo = DVec3::from_array(b.lo.map(|v| v as f64)) * *spacing;
                let hi = DVec3::from_array(b.hi.map(|v| v as f64)) * *spacing;
                let c = (lo + hi) * 0.5;
                let dir = ctx.camera.view_dir_at(c);
                pofs.depths(b.id, k, dir, combine, near, out);
                let (right, up) = view_frame(dir);
                let [u0, u1, v0, v1] = footprint_uv(lo, hi, right, up);
                let n = subdiv as f64;
                BrickDepths {
                    rho: out.iter().map(|&d| d.min(f32::MAX as f64) as f32).collect(),
                    subdiv,
                    center: c.as_vec3(),
                    right: right.as_vec3(),
                    up: up.as_vec3(),
                    uv0: [u0 as f32, v0 as f32],
                    inv: [
                        (n / (u1 - u0).max(1e-12)) as f32,
                        (n / (v1 - v0).max(1e-12)) as f32,
                    ],
                    need: (CHORD_RUN * (hi - lo).min_element()) as f32,
                }
            },
        )
        .collect();
    let sp = spacing.as_vec3();
    let (w, h) = (ctx.camera.width, ctx.camera.height);
    let tiles: Vec<(usize, usize)> = (0..h.div_ceil(CULL_TILE))
        .flat_map(|ty| (0..w.div_ceil(CULL_TILE)).map(move |tx| (tx, ty)))
        .collect();
    let flags: Vec<Vec<bool>> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let (x0, y0) = (tx * CULL_TILE, ty * CULL_TILE);
            let (x1, y1) = ((x0 + CULL_TILE).min(w), (y0 + CULL_TILE).min(h));
            let tw = x1 - x0;
            let mut buf = vec![0f32; tw * (y1 - y0)];
            let mut visible = vec![false; ctx.bricks.len()];
            for (bi, b) in ctx.bricks.iter().enumerate() {
                let (bx0, by0) = (b.rect.x0.max(x0), b.rect.y0.max(y0));
                let (bx1, by1) = (b.rect.x1.min(x1), b.rect.y1.min(y1));
                if bx0 >= bx1 || by0 >= by1 {
                    continue;
                }
                // Visible as soon as one covered pixel is not yet opaque.
                let mut seen = false;
                'scan: for j in by0..by1 {
                    for i in bx0..bx1 {
                        if buf[(j - y0) * tw + (i - x0)] < opaque
                            && chord(&ctx.rays[j * w + i], b, ctx.delta) > 0.0
                        {
                            seen = true;
                            break 'scan;
                        }
                    }
                }
                if !seen {
                    continue;
                }
                visible[bi] = true;
                let d = &per_brick[bi];
                if d.rho.iter().all(|&x| x <= 0.0) {
                    continue;
                }
                for j in by0..by1 {
                    for i in bx0..bx1 {
                        let px = &mut buf[(j - y0) * tw + (i - x0)];
                        if *px >= opaque {
                            continue;
                        }
                        let ray = &ctx.rays[j * w + i];
                        let c = chord(ray, b, ctx.delta);
                        if c >= d.need {
                            // The renderer puts at least c/Δ − 1 samples on a chord c.
                            *px += d.at(ray, sp) * (c - ctx.delta).max(0.0);
                        }
                    }
                }
            }
            visible
        })
        .collect();
    (0..ctx.bricks.len())
        .filter(|&bi| flags.iter().any(|f| f[bi]))
        .collect()
}
