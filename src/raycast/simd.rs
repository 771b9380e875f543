//! The explicit-SIMD packet caster: 8 rays of one pixel row per packet (`wide::f32x8`),
//! through one brick at a time. Positions, ownership, trilinear weights, table
//! interpolation and compositing run in lanes (the table holds each value's per-sample
//! transmittance and colour, so there is no exp per sample); the 8 voxel corners and 2 table entries
//! per lane are gathered with scalar loads (`wide` has no gather, and on this machine
//! hardware gathers are no faster than loads). Lanes drop out when they leave the brick or
//! terminate; the packet ends when every lane has.
//!
//! It samples exactly the positions the scalar caster samples (same `o + n·s` in f32);
//! results differ only by floating-point contraction, bounded by the
//! conformance test in `tests/render.rs`.

use super::{PixelAcc, Sampler, VoxelRay, TERMINATE_BELOW};
use crate::camera::PixelRect;
use crate::render::FrameContext;
use wide::{f32x8, i32x8, CmpGe, CmpGt, CmpLe, CmpLt};

/// Lanes per packet.
pub const LANES: usize = 8;

/// Casts the pixels of `r` (inside tile `tile`, whose accumulators are `acc`) through one
/// block, 8 pixels of a row at a time. Returns the samples taken.
pub(crate) fn cast_rect(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    block: &Sampler,
) -> u64 {
    let w = tile.x1 - tile.x0;
    let mut taken = 0;
    for j in r.y0..r.y1 {
        let mut i = r.x0;
        while i < r.x1 {
            let lanes = (r.x1 - i).min(LANES);
            let row = (j - tile.y0) * w + (i - tile.x0);
            let rays = &ctx.rays[j * ctx.camera.width + i..j * ctx.camera.width + i + lanes];
            taken += cast_packet(rays, &mut acc[row..row + lanes], block, ctx);
            i += lanes;
        }
    }
    taken
}

fn cast_packet(
    rays: &[VoxelRay],
    acc: &mut [PixelAcc],
    block: &Sampler,
    ctx: &FrameContext,
) -> u64 {
    let lanes = rays.len();
    let mut n_lo = [0f32; LANES];
    let mut n_hi = [0f32; LANES];
    let (mut first, mut last) = (u32::MAX, 0u32);
    let mut ox = [0f32; LANES];
    let mut oy = [0f32; LANES];
    let mut oz = [0f32; LANES];
    let mut sx = [0f32; LANES];
    let mut sy = [0f32; LANES];
    let mut sz = [0f32; LANES];
    let mut t = [0f32; LANES];
    let mut cr = [0f32; LANES];
    let mut cg = [0f32; LANES];
    let mut cb = [0f32; LANES];
    for l in 0..lanes {
        let a = &acc[l];
        t[l] = a.t;
        [cr[l], cg[l], cb[l]] = a.rgb;
        if a.done() {
            continue;
        }
        let ray = &rays[l];
        let (a0, a1) = ray.sample_range(block.lo, block.hi);
        if a0 >= a1 {
            continue;
        }
        n_lo[l] = a0 as f32;
        n_hi[l] = a1 as f32;
        first = first.min(a0);
        last = last.max(a1);
        [ox[l], oy[l], oz[l]] = ray.o;
        [sx[l], sy[l], sz[l]] = ray.s;
    }
    if first >= last {
        return 0;
    }
    let light: [f32x8; 3] = match &ctx.shading {
        None => [f32x8::ZERO; 3],
        Some(sh) => {
            let l: [[f32; 3]; LANES] =
                std::array::from_fn(|i| rays.get(i).map_or([0.0; 3], |r| r.light(sh.spacing)));
            std::array::from_fn(|a| f32x8::from(l.map(|v| v[a])))
        }
    };
    let v = |a: [f32; LANES]| f32x8::from(a);
    let (ox, oy, oz, sx, sy, sz) = (v(ox), v(oy), v(oz), v(sx), v(sy), v(sz));
    let (n_lo, n_hi) = (v(n_lo), v(n_hi));
    let mut t = v(t);
    let (mut cr, mut cg, mut cb) = (v(cr), v(cg), v(cb));
    let lo = block.lo.map(f32x8::splat);
    let hi = block.hi.map(f32x8::splat);
    let base = block.base.map(f32x8::splat);
    let maxf = block.size.map(|s| f32x8::splat((s - 2) as f32));
    let stride_y = block.size[0] as i32;
    let stride_z = (block.size[0] * block.size[1]) as i32;
    let axis = ctx.table.axis;
    let (tlo, tscale, tmax) = (
        f32x8::splat(axis.lo),
        f32x8::splat(axis.scale),
        f32x8::splat((axis.len - 1) as f32),
    );
    let stop = f32x8::splat(TERMINATE_BELOW);
    let zero = f32x8::ZERO;
    let one = f32x8::ONE;
    let lane_valid = f32x8::from(std::array::from_fn::<f32, LANES, _>(|l| {
        if l < lanes {
            1.0
        } else {
            0.0
        }
    }))
    .cmp_gt(zero);
    let channels = &ctx.table.channels;
    let macro_inv = f32x8::splat(1.0 / pofvol_bricks::MACRO as f32);
    let cells_max = f32x8::splat(block.cells.max(1) as f32 - 1.0);
    let cell_stride = [1, block.cells as i32, (block.cells * block.cells) as i32];
    let data = block.data;
    let mut count = 0u64;
    let mut n = first;
    while n < last {
        let nf = f32x8::splat(n as f32);
        let live = lane_valid & t.cmp_ge(stop) & nf.cmp_ge(n_lo) & nf.cmp_lt(n_hi);
        if live.none() {
            // Lanes whose range is over or that terminated never come back; lanes not yet
            // started do, so only stop when no lane has samples ahead.
            if (lane_valid & t.cmp_ge(stop) & nf.cmp_lt(n_hi)).none() {
                break;
            }
            n += 1;
            continue;
        }
        // The same arithmetic as VoxelRay::at: o + n·s, separately rounded.
        let p = [ox + nf * sx, oy + nf * sy, oz + nf * sz];
        let mut owned = live;
        for a in 0..3 {
            let upper = if block.hi_inclusive[a] {
                p[a].cmp_le(hi[a])
            } else {
                p[a].cmp_lt(hi[a])
            };
            owned = owned & p[a].cmp_ge(lo[a]) & upper;
        }
        n += 1;
        if owned.none() {
            continue;
        }
        count += owned.move_mask().count_ones() as u64;
        if !block.occupied.is_empty() {
            // Empty-space skipping: lanes in macro cells this frame's table makes
            // transparent are no-ops; if all are, skip the gathers.
            let mut cell = i32x8::ZERO;
            for a in 0..3 {
                let ci = ((p[a] - lo[a]) * macro_inv)
                    .max(zero)
                    .min(cells_max)
                    .trunc_int();
                cell += ci * i32x8::splat(cell_stride[a]);
            }
            let cell = cell.to_array();
            let keep: [f32; LANES] = std::array::from_fn(|l| {
                if block.occupied[cell[l] as usize] {
                    1.0
                } else {
                    0.0
                }
            });
            owned &= f32x8::from(keep).cmp_gt(zero);
            if owned.none() {
                continue;
            }
        }
        let mut fr = [zero; 3];
        let mut idx = i32x8::ZERO;
        for a in 0..3 {
            let l = p[a] - base[a];
            let fl = l.floor().max(zero).min(maxf[a]);
            fr[a] = l - fl;
            let ia = fl.trunc_int();
            idx += match a {
                0 => ia,
                1 => ia * i32x8::splat(stride_y),
                _ => ia * i32x8::splat(stride_z),
            };
        }
        let (y, z) = (stride_y, stride_z);
        // Corner indices lie inside the block: each axis index is clamped to [0, size − 2].
        let c = [0, 1, y, y + 1, z, z + 1, y + z, y + z + 1]
            .map(|o| gather(data, idx + i32x8::splat(o)));
        // The same trilinear as the scalar caster, in lanes (the gradient is dropped by the
        // compiler when not shading).
        let (value, grad) = super::trilinear(&c, fr);
        // Nearest table entry, as FrameTable::index computes it.
        let u = ((value - tlo) * tscale).max(zero).min(tmax) + f32x8::splat(0.5);
        let ei = u.trunc_int();
        // u is clamped to [0, len − 1] before adding ½, so every index is inside the table.
        let e = [0, 1, 2, 3].map(|ch| gather(&channels[ch], ei));
        // Lanes that are not owned keep their state: a transparent sample.
        let trans = owned.blend(e[0], one);
        match &ctx.shading {
            None => {
                cr += owned.blend(t * e[1], zero);
                cg += owned.blend(t * e[2], zero);
                cb += owned.blend(t * e[3], zero);
            }
            Some(sh) => {
                let (factor, spec) = shade_lanes(sh, grad, light);
                let hl = (one - e[0]) * spec;
                cr += owned.blend(t * (e[1] * factor + hl), zero);
                cg += owned.blend(t * (e[2] * factor + hl), zero);
                cb += owned.blend(t * (e[3] * factor + hl), zero);
            }
        }
        t *= trans;
    }
    let (t, cr, cg, cb) = (t.to_array(), cr.to_array(), cg.to_array(), cb.to_array());
    for l in 0..lanes {
        acc[l] = PixelAcc {
            rgb: [cr[l], cg[l], cb[l]],
            t: t[l],
        };
    }
    count
}

/// `values[idx[l]]` in every lane. Callers guarantee every index is in bounds; it is checked
/// in debug builds.
#[inline(always)]
fn gather(values: &[f32], idx: i32x8) -> f32x8 {
    let ids = idx.to_array();
    debug_assert!(ids.iter().all(|&i| i >= 0 && (i as usize) < values.len()));
    #[cfg(target_feature = "avx2")]
    {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 is enabled at compile time; all indices are in bounds (callers clamp
        // them), so every lane reads inside `values`.
        unsafe {
            let vi = _mm256_loadu_si256(ids.as_ptr() as *const __m256i);
            let g = _mm256_i32gather_ps::<4>(values.as_ptr(), vi);
            let mut out = [0f32; LANES];
            _mm256_storeu_ps(out.as_mut_ptr(), g);
            f32x8::from(out)
        }
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        // SAFETY: all indices are in bounds (callers clamp them).
        f32x8::from(ids.map(|i| unsafe { *values.get_unchecked(i as usize) }))
    }
}

/// `Shading::light` in lanes: (colour factor, specular term).
#[inline(always)]
fn shade_lanes(sh: &super::Shading, g: [f32x8; 3], l: [f32x8; 3]) -> (f32x8, f32x8) {
    let n = [0, 1, 2].map(|a| g[a] * f32x8::splat(sh.inv_spacing[a]));
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let flat = len.cmp_lt(f32x8::splat(1e-12));
    let ndl = ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len.max(f32x8::splat(1e-12)))
        .abs()
        .min(f32x8::ONE);
    let mut p = f32x8::ONE;
    for _ in 0..sh.power {
        p *= ndl;
    }
    let factor = flat.blend(
        f32x8::splat(sh.ambient + sh.diffuse),
        f32x8::splat(sh.ambient) + f32x8::splat(sh.diffuse) * ndl,
    );
    let spec = flat.blend(f32x8::ZERO, f32x8::splat(sh.specular) * p);
    (factor, spec)
}
