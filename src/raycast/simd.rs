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
use wide::{f32x8, i32x8, CmpGe, CmpLt};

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
    // Each lane's owned samples [n_lo, n_hi), exactly: ownership along a ray is one interval
    // (every coordinate of o + n·s is monotone in n, rounding included), so the loop below
    // needs no per-sample ownership test. Idle lanes keep an empty range.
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
        let (a0, a1) = block.owned_samples(ray);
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
    let starts = n_lo;
    let v = |a: [f32; LANES]| f32x8::from(a);
    let (ox, oy, oz, sx, sy, sz) = (v(ox), v(oy), v(oz), v(sx), v(sy), v(sz));
    let (n_lo, n_hi) = (v(n_lo), v(n_hi));
    let mut t = v(t);
    let (mut cr, mut cg, mut cb) = (v(cr), v(cg), v(cb));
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
    let entries: &[f32] = bytemuck::cast_slice(&ctx.table.entries);
    let skipping = !block.occupied.is_empty();
    let apron = i32x8::splat(block.apron());
    let cells_max = i32x8::splat(block.cells.max(1) as i32 - 1);
    let cell_stride = [1, block.cells as i32, (block.cells * block.cells) as i32];
    let data = block.data;
    let mut count = 0u64;
    let mut n = first;
    while n < last {
        let nf = f32x8::splat(n as f32);
        let live = t.cmp_ge(stop) & nf.cmp_ge(n_lo) & nf.cmp_lt(n_hi);
        if live.none() {
            // Lanes whose range is over or that terminated never come back; jump to the
            // next lane that has yet to start, if any.
            let waiting = t.cmp_ge(stop) & nf.cmp_lt(n_lo);
            if waiting.none() {
                break;
            }
            let mask = waiting.move_mask();
            n = (0..LANES)
                .filter(|&l| mask & (1 << l) != 0)
                .map(|l| starts[l] as u32)
                .min()
                .unwrap_or(last);
            continue;
        }
        n += 1;
        count += live.move_mask().count_ones() as u64;
        // The same arithmetic as VoxelRay::at: o + n·s, separately rounded.
        let p = [ox + nf * sx, oy + nf * sy, oz + nf * sz];
        let mut fr = [zero; 3];
        let mut ia = [i32x8::ZERO; 3];
        for a in 0..3 {
            let l = p[a] - base[a];
            let fl = l.floor().max(zero).min(maxf[a]);
            fr[a] = l - fl;
            ia[a] = fl.trunc_int();
        }
        let mut used = live;
        if skipping {
            // Empty-space skipping: a lane whose interpolation cell lies in a macro cell this
            // frame's table makes transparent is an exact no-op; if all are, no gathers.
            let mut cell = i32x8::ZERO;
            for a in 0..3 {
                let c = ((ia[a] - apron) >> MACRO_SHIFT)
                    .max(i32x8::ZERO)
                    .min(cells_max);
                cell += c * i32x8::splat(cell_stride[a]);
            }
            let occ: f32x8 = bytemuck::cast(gather_i32(block.occupied, cell));
            used &= occ;
            if used.none() {
                continue;
            }
        }
        let idx = ia[0] + ia[1] * i32x8::splat(stride_y) + ia[2] * i32x8::splat(stride_z);
        let (y, z) = (stride_y, stride_z);
        // Corner indices lie inside the block: each axis index is clamped to [0, size − 2].
        let [(c0, c1), (c2, c3), (c4, c5), (c6, c7)] =
            [0, y, z, y + z].map(|o| gather_pair(data, idx + i32x8::splat(o)));
        let c = [c0, c1, c2, c3, c4, c5, c6, c7];
        // The same trilinear as the scalar caster, in lanes (the gradient is dropped by the
        // compiler when not shading).
        let (value, grad) = super::trilinear(&c, fr);
        // Nearest table entry, as FrameTable::index computes it.
        let u = ((value - tlo) * tscale).max(zero).min(tmax) + f32x8::splat(0.5);
        // u is clamped to [0, len − 1] before adding ½, so every entry is inside the table.
        let ei = u.trunc_int() * i32x8::splat(4);
        let (e0, e1) = gather_pair(entries, ei);
        let (e2, e3) = gather_pair(entries, ei + i32x8::splat(2));
        // Lanes that take no sample keep their state.
        let trans = used.blend(e0, one);
        match &ctx.shading {
            None => {
                cr += used.blend(t * e1, zero);
                cg += used.blend(t * e2, zero);
                cb += used.blend(t * e3, zero);
            }
            Some(sh) => {
                let (factor, spec) = shade_lanes(sh, grad, light);
                let hl = (one - e0) * spec;
                cr += used.blend(t * (e1 * factor + hl), zero);
                cg += used.blend(t * (e2 * factor + hl), zero);
                cb += used.blend(t * (e3 * factor + hl), zero);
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

/// log2 of `pofvol_bricks::MACRO`: a voxel index becomes a macro-cell index by a shift.
const MACRO_SHIFT: i32 = pofvol_bricks::MACRO.trailing_zeros() as i32;
const _: () = assert!(pofvol_bricks::MACRO.is_power_of_two());

/// `values[idx[l]]` in every lane, for 32-bit values. Callers guarantee every index is in
/// bounds; it is checked in debug builds.
#[inline(always)]
fn gather_i32(values: &[i32], idx: i32x8) -> i32x8 {
    let ids = idx.to_array();
    debug_assert!(ids.iter().all(|&i| i >= 0 && (i as usize) < values.len()));
    #[cfg(target_feature = "avx2")]
    {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 is enabled at compile time; all indices are in bounds (callers clamp
        // them), so every lane reads inside `values`.
        unsafe {
            let vi: __m256i = std::mem::transmute(idx);
            std::mem::transmute(_mm256_i32gather_epi32::<4>(values.as_ptr(), vi))
        }
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        // SAFETY: all indices are in bounds (callers clamp them).
        i32x8::from(ids.map(|i| unsafe { *values.get_unchecked(i as usize) }))
    }
}

/// `(values[idx[l]], values[idx[l] + 1])` in every lane: two neighbours per lane, with one
/// 64-bit gather where AVX-512 has it (half the gathers of two 32-bit ones). Callers
/// guarantee `idx[l] + 1` is in bounds; it is checked in debug builds.
#[inline(always)]
fn gather_pair(values: &[f32], idx: i32x8) -> (f32x8, f32x8) {
    let ids = idx.to_array();
    debug_assert!(ids
        .iter()
        .all(|&i| i >= 0 && (i as usize + 1) < values.len()));
    #[cfg(target_feature = "avx512f")]
    {
        use std::arch::x86_64::*;
        // SAFETY: AVX-512F is enabled at compile time; every lane reads 8 bytes at
        // values[idx], inside `values` (callers clamp idx to len − 2).
        unsafe {
            let vi: __m256i = std::mem::transmute(idx);
            let g = _mm512_i32gather_epi64::<4>(vi, values.as_ptr() as *const i64);
            let lo = _mm512_cvtepi64_epi32(g);
            let hi = _mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(g));
            (
                std::mem::transmute::<__m256i, f32x8>(lo),
                std::mem::transmute::<__m256i, f32x8>(hi),
            )
        }
    }
    #[cfg(not(target_feature = "avx512f"))]
    {
        (gather(values, idx), gather(values, idx + i32x8::splat(1)))
    }
}

/// `values[idx[l]]` in every lane. Callers guarantee every index is in bounds; it is checked
/// in debug builds.
#[cfg_attr(target_feature = "avx512f", allow(dead_code))]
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
            let vi: __m256i = std::mem::transmute(idx);
            std::mem::transmute(_mm256_i32gather_ps::<4>(values.as_ptr(), vi))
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
