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
    let tmax_i = f32x8::splat((axis.len - 2) as f32);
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
    let entries = &ctx.table.entries;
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
        let ids = idx.to_array();
        let mut c = [[0f32; LANES]; 8];
        let (y, z) = (stride_y as usize, stride_z as usize);
        for l in 0..LANES {
            let b = ids[l] as usize;
            // Every lane gathers, active or not: indices are clamped per axis to
            // [0, size − 2], so all eight corners lie inside the block, and a branch-free
            // loop is faster than skipping idle lanes.
            debug_assert!(b + y + z + 1 < data.len());
            // SAFETY: see above; the block is size[0]·size[1]·size[2] voxels.
            unsafe {
                c[0][l] = *data.get_unchecked(b);
                c[1][l] = *data.get_unchecked(b + 1);
                c[2][l] = *data.get_unchecked(b + y);
                c[3][l] = *data.get_unchecked(b + y + 1);
                c[4][l] = *data.get_unchecked(b + z);
                c[5][l] = *data.get_unchecked(b + z + 1);
                c[6][l] = *data.get_unchecked(b + y + z);
                c[7][l] = *data.get_unchecked(b + y + z + 1);
            }
        }
        let c = c.map(f32x8::from);
        let lerp = |a: f32x8, b: f32x8, t: f32x8| a + (b - a) * t;
        let c00 = lerp(c[0], c[1], fr[0]);
        let c10 = lerp(c[2], c[3], fr[0]);
        let c01 = lerp(c[4], c[5], fr[0]);
        let c11 = lerp(c[6], c[7], fr[0]);
        let value = lerp(lerp(c00, c10, fr[1]), lerp(c01, c11, fr[1]), fr[2]);
        // Table coordinate, as TableAxis::coord and FrameTable::lookup do it.
        let u = ((value - tlo) * tscale).max(zero).min(tmax);
        let ui = u.floor().min(tmax_i);
        let f = u - ui;
        let ei = ui.trunc_int().to_array();
        let mut e0 = [[0f32; LANES]; 4];
        let mut e1 = [[0f32; LANES]; 4];
        for l in 0..LANES {
            let i = ei[l] as usize;
            debug_assert!(i + 1 < entries.len());
            // SAFETY: u is clamped to [0, len − 1] and its floor to len − 2, so i + 1 < len.
            let (a, b) = unsafe { (*entries.get_unchecked(i), *entries.get_unchecked(i + 1)) };
            for ch in 0..4 {
                e0[ch][l] = a[ch];
                e1[ch][l] = b[ch];
            }
        }
        let e = [0, 1, 2, 3].map(|ch| lerp(f32x8::from(e0[ch]), f32x8::from(e1[ch]), f));
        // Lanes that are not owned keep their state: a transparent sample.
        let trans = owned.blend(e[0], one);
        cr += owned.blend(t * e[1], zero);
        cg += owned.blend(t * e[2], zero);
        cb += owned.blend(t * e[3], zero);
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
