//! The explicit-SIMD packet caster: 8 rays of one pixel row per packet (`wide::f32x8`),
//! through one brick at a time.
//!
//! - Each lane's owned samples are found once per packet, exactly (`owned_ranges`), so the
//!   loop has no per-sample ownership test.
//! - Two samples per iteration (n and n + 1): their reads are independent, so the second
//!   one's gathers overlap the first one's latency.
//! - Empty-space skipping per lane by 4³ macro cells, from a 64-bit mask held in registers;
//!   an iteration whose lanes are all in cells this frame's table makes transparent takes no
//!   gathers.
//! - Voxels and table entries are gathered in pairs (x and x + 1; transmittance and red,
//!   green and blue) with 64-bit gathers where AVX-512 has them, 32-bit AVX2 gathers or
//!   loads elsewhere. The table holds each value's per-sample transmittance exp(−σΔ) and
//!   premultiplied colour, so there is no exp per sample.
//! - Lanes drop out when they leave the brick or terminate; the packet ends when every lane
//!   has.
//!
//! It takes exactly the samples the scalar caster takes, with the same operations in the
//! same order (`o + n·s`, the trilinear, the nearest entry, front-to-back compositing, all
//! separately rounded), so its images equal the scalar caster's bit for bit; the
//! conformance test in `tests/render.rs` checks that on real data.

use super::{PixelAcc, Sampler, VoxelRay, TERMINATE_BELOW};
use crate::camera::PixelRect;
use crate::render::FrameContext;
use wide::{f32x8, i32x8, CmpEq, CmpGe, CmpGt, CmpLe, CmpLt};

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
    // A brick of up to 64 macro cells (4³ for bricks of 16) keeps its mask as 64 bits.
    let bits = (block.occupied.len() <= 64).then(|| {
        let b = block
            .occupied
            .iter()
            .enumerate()
            .fold(0u64, |b, (k, &o)| b | (u64::from(o != 0) << k));
        [
            i32x8::splat(b as u32 as i32),
            i32x8::splat((b >> 32) as u32 as i32),
        ]
    });
    for j in r.y0..r.y1 {
        let mut i = r.x0;
        while i < r.x1 {
            let lanes = (r.x1 - i).min(LANES);
            let row = (j - tile.y0) * w + (i - tile.x0);
            let rays = &ctx.rays[j * ctx.camera.width + i..j * ctx.camera.width + i + lanes];
            taken += cast_packet(rays, &mut acc[row..row + lanes], block, bits, ctx);
            i += lanes;
        }
    }
    taken
}

/// Casts one packet of up to 8 adjacent rays of a row through `block`; `bits` is the
/// block's macro-cell mask as 64 bits (low and high word, splat), where it fits.
fn cast_packet(
    rays: &[VoxelRay],
    acc: &mut [PixelAcc],
    block: &Sampler,
    bits: Option<[i32x8; 2]>,
    ctx: &FrameContext,
) -> u64 {
    let lanes = rays.len();
    let mut t = [1f32; LANES];
    let mut cr = [0f32; LANES];
    let mut cg = [0f32; LANES];
    let mut cb = [0f32; LANES];
    let mut o = [[0f32; LANES]; 3];
    let mut st = [[0f32; LANES]; 3];
    for l in 0..lanes {
        let a = &acc[l];
        t[l] = a.t;
        [cr[l], cg[l], cb[l]] = a.rgb;
        for k in 0..3 {
            o[k][l] = rays[l].o[k];
            st[k][l] = rays[l].s[k];
        }
    }
    let v = |a: [f32; LANES]| f32x8::from(a);
    let (o, st) = (o.map(v), st.map(v));
    let mut t = v(t);
    let (mut cr, mut cg, mut cb) = (v(cr), v(cg), v(cb));
    let stop = f32x8::splat(TERMINATE_BELOW);
    let lane_valid = f32x8::from(std::array::from_fn::<f32, LANES, _>(|l| {
        if l < lanes {
            1.0
        } else {
            0.0
        }
    }))
    .cmp_gt(f32x8::ZERO);
    let (n_lo, n_hi) = owned_ranges(block, o, st, lane_valid & t.cmp_ge(stop));
    let active = n_lo.cmp_lt(n_hi);
    if active.none() {
        return 0;
    }
    let (first, last) = (
        active
            .blend(n_lo, f32x8::splat(f32::MAX))
            .to_array()
            .into_iter()
            .fold(f32::MAX, f32::min) as u32,
        active
            .blend(n_hi, f32x8::ZERO)
            .to_array()
            .into_iter()
            .fold(0.0, f32::max) as u32,
    );
    let starts = n_lo.to_array();
    let [ox, oy, oz] = o;
    let [sx, sy, sz] = st;
    let light: [f32x8; 3] = match &ctx.shading {
        None => [f32x8::ZERO; 3],
        Some(sh) => {
            let l: [[f32; 3]; LANES] =
                std::array::from_fn(|i| rays.get(i).map_or([0.0; 3], |r| r.light(sh.spacing)));
            std::array::from_fn(|a| f32x8::from(l.map(|v| v[a])))
        }
    };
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
    let zero = f32x8::ZERO;
    let entries: &[f32] = bytemuck::cast_slice(&ctx.table.entries);
    let skipping = !block.occupied.is_empty();
    let all = f32x8::splat(-1.0).cmp_lt(f32x8::ZERO);
    let apron = i32x8::splat(block.apron());
    let cells_max = i32x8::splat(block.cells.max(1) as i32 - 1);
    let cell_stride = [1, block.cells as i32, (block.cells * block.cells) as i32];
    let data = block.data;
    let mut count = 0u64;
    // Where sample n of every lane reads: fractional position, voxel index of its cell's
    // lowest corner, and whether that cell can attenuate at all.
    let locate = |n: u32| {
        let nf = f32x8::splat(n as f32);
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
        let occupied = if skipping {
            // Empty-space skipping: a lane whose interpolation cell lies in a macro cell
            // this frame's table makes transparent is an exact no-op.
            let mut cell = i32x8::ZERO;
            for a in 0..3 {
                let c = ((ia[a] - apron) >> MACRO_SHIFT)
                    .max(i32x8::ZERO)
                    .min(cells_max);
                cell += c * i32x8::splat(cell_stride[a]);
            }
            match bits {
                // One bit per macro cell, in registers: a shift instead of a gather, whose
                // latency would hold up the skip test.
                Some([lo, hi]) => {
                    let word = cell.cmp_lt(i32x8::splat(32)).blend(lo, hi);
                    bytemuck::cast(((word >> cell) & i32x8::splat(1)).cmp_eq(i32x8::splat(1)))
                }
                None => bytemuck::cast(gather_i32(block.occupied, cell)),
            }
        } else {
            all
        };
        let idx = ia[0] + ia[1] * i32x8::splat(stride_y) + ia[2] * i32x8::splat(stride_z);
        (nf.cmp_ge(n_lo) & nf.cmp_lt(n_hi), fr, idx, occupied)
    };
    // The sample's (transmittance, premultiplied colour) and gradient.
    let fetch = |fr: [f32x8; 3], idx: i32x8| {
        let (y, z) = (stride_y, stride_z);
        // Corner indices lie inside the block: each axis index is clamped to [0, size − 2].
        let [(c0, c1), (c2, c3), (c4, c5), (c6, c7)] =
            [0, y, z, y + z].map(|o| gather_pair(data, idx + i32x8::splat(o)));
        // The same trilinear as the scalar caster, in lanes (the gradient is dropped by the
        // compiler when not shading).
        let (value, grad) = super::trilinear(&[c0, c1, c2, c3, c4, c5, c6, c7], fr);
        // Nearest table entry, as FrameTable::index computes it.
        let u = ((value - tlo) * tscale).max(zero).min(tmax) + f32x8::splat(0.5);
        // u is clamped to [0, len − 1] before adding ½, so every entry is inside the table.
        let ei = u.trunc_int() * i32x8::splat(4);
        let (e0, e1) = gather_pair(entries, ei);
        let (e2, e3) = gather_pair(entries, ei + i32x8::splat(2));
        ([e0, e1, e2, e3], grad)
    };
    let mut n = first;
    // Two samples per iteration, n and n + 1: their reads are independent, so the second
    // one's gathers overlap the first one's latency. Compositing stays in ray order, and a
    // lane that terminates on sample n takes no sample n + 1, as in the scalar caster.
    while n < last {
        let (in_a, fr_a, idx_a, occ_a) = locate(n);
        let (in_b, fr_b, idx_b, occ_b) = locate(n + 1);
        let alive = t.cmp_ge(stop);
        let live_a = alive & in_a;
        if (live_a | (alive & in_b)).none() {
            // Lanes whose range is over or that terminated never come back; jump to the
            // next lane that has yet to start, if any.
            let waiting = alive & f32x8::splat(n as f32).cmp_lt(n_lo);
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
        n += 2;
        let used_a = live_a & occ_a;
        if (used_a | (alive & in_b & occ_b)).none() {
            // Both samples are no-ops in every lane: t is unchanged, so sample n + 1 is
            // taken by the same lanes.
            count +=
                (live_a.move_mask().count_ones() + (alive & in_b).move_mask().count_ones()) as u64;
            continue;
        }
        let (e_a, g_a) = fetch(fr_a, idx_a);
        let (e_b, g_b) = fetch(fr_b, idx_b);
        count += live_a.move_mask().count_ones() as u64;
        composite_lanes(
            ctx,
            &mut t,
            [&mut cr, &mut cg, &mut cb],
            used_a,
            e_a,
            g_a,
            light,
        );
        let live_b = t.cmp_ge(stop) & in_b;
        count += live_b.move_mask().count_ones() as u64;
        composite_lanes(
            ctx,
            &mut t,
            [&mut cr, &mut cg, &mut cb],
            live_b & occ_b,
            e_b,
            g_b,
            light,
        );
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

/// Composites one sample `e` (transmittance, premultiplied colour; gradient `grad` for
/// shading) into the lanes of `used`; other lanes keep their state exactly.
#[inline(always)]
fn composite_lanes(
    ctx: &FrameContext,
    t: &mut f32x8,
    [cr, cg, cb]: [&mut f32x8; 3],
    used: f32x8,
    [e0, e1, e2, e3]: [f32x8; 4],
    grad: [f32x8; 3],
    light: [f32x8; 3],
) {
    let zero = f32x8::ZERO;
    match &ctx.shading {
        None => {
            *cr += used.blend(*t * e1, zero);
            *cg += used.blend(*t * e2, zero);
            *cb += used.blend(*t * e3, zero);
        }
        Some(sh) => {
            let (factor, spec) = shade_lanes(sh, grad, light);
            let hl = (f32x8::ONE - e0) * spec;
            *cr += used.blend(*t * (e1 * factor + hl), zero);
            *cg += used.blend(*t * (e2 * factor + hl), zero);
            *cb += used.blend(*t * (e3 * factor + hl), zero);
        }
    }
    *t *= used.blend(e0, f32x8::ONE);
}

/// Each lane's owned samples [n_lo, n_hi) of `block`, exactly (empty where `want` is
/// false): `Sampler::owned_samples` in lanes. The candidate range is `VoxelRay::sample_range`
/// computed with the same operations; it is then trimmed at both ends until the end samples
/// are owned, which is exact because ownership along a ray is one interval (every
/// coordinate of o + n·s is monotone in n, rounding included). So the sampling loop needs
/// no per-sample ownership test.
#[inline(always)]
fn owned_ranges(block: &Sampler, o: [f32x8; 3], s: [f32x8; 3], want: f32x8) -> (f32x8, f32x8) {
    let zero = f32x8::ZERO;
    let mut t0 = zero;
    let mut t1 = f32x8::splat(f32::MAX);
    let mut ok = want;
    for a in 0..3 {
        let (lo, hi) = (f32x8::splat(block.lo[a]), f32x8::splat(block.hi[a]));
        let flat = s[a].cmp_eq(zero);
        // A ray parallel to the slab is inside it for every n, or for none.
        ok &= !(flat & (o[a].cmp_lt(lo) | o[a].cmp_gt(hi)));
        let inv = f32x8::ONE / flat.blend(f32x8::ONE, s[a]);
        let (u, w) = ((lo - o[a]) * inv, (hi - o[a]) * inv);
        t0 = flat.blend(t0, t0.max(u.min(w)));
        t1 = flat.blend(t1, t1.min(u.max(w)));
    }
    ok &= !t0.cmp_gt(t1 + f32x8::ONE);
    let mut n0 = (t0.floor() - f32x8::ONE).max(zero);
    let mut n1 = (t1.ceil() + f32x8::splat(2.0)).min(f32x8::splat(8.0e6));
    ok &= n1.cmp_gt(n0);
    n0 = ok.blend(n0, zero);
    n1 = ok.blend(n1, zero);
    let owns = |n: f32x8| {
        let mut m = f32x8::splat(-1.0).cmp_lt(zero);
        for a in 0..3 {
            let p = o[a] + n * s[a];
            let hi = f32x8::splat(block.hi[a]);
            let upper = if block.hi_inclusive[a] {
                p.cmp_le(hi)
            } else {
                p.cmp_lt(hi)
            };
            m &= p.cmp_ge(f32x8::splat(block.lo[a])) & upper;
        }
        m
    };
    loop {
        let grow = n0.cmp_lt(n1) & !owns(n0);
        if grow.none() {
            break;
        }
        n0 += grow.blend(f32x8::ONE, zero);
    }
    loop {
        let shrink = n1.cmp_gt(n0) & !owns(n1 - f32x8::ONE);
        if shrink.none() {
            break;
        }
        n1 -= shrink.blend(f32x8::ONE, zero);
    }
    (n0, n1)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A small xorshift generator: seeded, so failures reproduce.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    #[test]
    fn lane_ranges_equal_the_scalar_owned_samples() {
        let data = vec![0f32; 18 * 18 * 18];
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for case in 0..2000 {
            let hi_inclusive = [case % 2 == 0, case % 3 == 0, case % 5 == 0];
            let block = Sampler {
                data: &data,
                size: [18; 3],
                base: [15.0; 3],
                lo: [16.0; 3],
                hi: [32.0; 3],
                hi_inclusive,
                occupied: &[],
                cells: 4,
            };
            let rays: [VoxelRay; LANES] = std::array::from_fn(|l| {
                let mut s = [0f32; 3];
                for a in 0..3 {
                    s[a] = (rng.next() - 0.5) * 1.4;
                }
                // Axis-parallel steps and rays along a face, where rounding decides.
                if l % 3 == 0 {
                    s[l % 3] = 0.0;
                }
                let mut o = [0f32; 3];
                for a in 0..3 {
                    o[a] = if l == 5 { 16.0 } else { rng.next() * 48.0 };
                }
                VoxelRay { o, s }
            });
            let o = [0, 1, 2].map(|a| f32x8::from(rays.map(|r| r.o[a])));
            let s = [0, 1, 2].map(|a| f32x8::from(rays.map(|r| r.s[a])));
            let want = f32x8::splat(-1.0).cmp_lt(f32x8::ZERO);
            let (n0, n1) = owned_ranges(&block, o, s, want);
            let (n0, n1) = (n0.to_array(), n1.to_array());
            for (l, ray) in rays.iter().enumerate() {
                let (a, b) = block.owned_samples(ray);
                let (a, b) = if a < b { (a, b) } else { (0, 0) };
                let (c, d) = (n0[l] as u32, n1[l] as u32);
                let (c, d) = if c < d { (c, d) } else { (0, 0) };
                assert_eq!((a, b), (c, d), "case {case}, lane {l}: {ray:?}");
                // And the range is exactly the owned samples around it.
                if a < b {
                    assert!((a..b).all(|n| block.owns(ray.at(n as f32))));
                    assert!(!block.owns(ray.at(b as f32)));
                    assert!(a == 0 || !block.owns(ray.at((a - 1) as f32)));
                }
            }
        }
    }
}
