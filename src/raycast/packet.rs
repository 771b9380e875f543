//! The explicit-SIMD caster: packets of rays through one brick at a time, one ray per lane,
//! one sample of every ray per step, at either width: 8 `wide::f32x8` lanes (`lanes8.rs`,
//! every build) or 16 AVX-512 lanes (`lanes16.rs`, builds with `avx512f`). The set-up here
//! is written once over [`Lanes`], and so is the packet loop (`kernel.rs`, over each
//! width's `PacketLoop` primitives).
//!
//! - A packet is the next pixels still going in a strip 4 columns wide (4 × 4 pixels with
//!   16 lanes, 4 × 2 with 8 where none have stopped): neighbouring rays enter and leave a
//!   brick at nearly the same sample, so few lanes idle.
//! - Per packet, every lane's owned samples are found at once and exactly
//!   (`owned_ranges`, over the `Lanes` operations of either width), then cut to the box of
//!   occupied macro cells, so no sample needs an ownership test.
//! - Per step, a lane whose 4³ macro cell this frame's table makes transparent (a 64-bit
//!   mask in registers) reads nothing, and a step where every lane is in such cells takes
//!   no gathers.
//! - Corners and table entries are gathered. The table holds each value's per-sample
//!   transmittance exp(−σΔ) and premultiplied colour, so there is no exp per sample.
//! - The next step's reads depend only on the sample numbers, never on the compositing
//!   (which waits on the gathers), so steps overlap in the core. A lane that has stopped
//!   (early termination) reads on until its range ends but composites and counts nothing;
//!   the packet ends when no lane is going.
//!
//! Each lane does the scalar caster's operations in the scalar caster's order: the same
//! samples at the same positions (`o + n·s`), the same trilinear and table entries, the
//! same compositing and the same stop. Images are the scalar caster's, bit for bit; the
//! conformance test in `crates/cli/tests/render.rs` checks that on real data.

use super::kernel::{self, CellWalk, LaneRanges, PacketBlock, PacketLoop, PacketRays};
use crate::camera::PixelRect;
use crate::composite::PixelAcc;
use crate::frame::FrameContext;
use crate::sampler::Sampler;
use crate::simd::{Lanes, MAX_LANES};
use crate::stats::SampleCount;

/// What the caster derives from a block's macro-cell mask, once per block and frame (not
/// per tile rectangle it covers).
pub(crate) struct CastMask {
    /// The mask as 64 bits, for blocks that test cells and have at most 4 a side (bricks of
    /// up to 16): cell (x, y, z) at bit x + 4y + 16z whatever the block's cell count, so the
    /// casters find a cell's bit with shifts.
    bits: Option<u64>,
    /// The box of occupied macro cells (`occupied_box`).
    occupied: Option<([f32; 3], [f32; 3])>,
}

impl CastMask {
    pub(crate) fn new(block: &Sampler) -> CastMask {
        CastMask {
            // Coarse levels' samples can read the apron voxel before cell 0 (their boxes start
            // up to half a coarse voxel before their first own voxel): the clamped path.
            bits: (!block.occupied.is_empty() && block.cells <= 4 && block.place.scale == 1.0)
                .then(|| {
                    let c = block.cells;
                    block.occupied.iter().enumerate().fold(0u64, |b, (k, &o)| {
                        let (x, y, z) = (k % c, k / c % c, k / (c * c));
                        b | (u64::from(o != 0) << (x + 4 * y + 16 * z))
                    })
                }),
            occupied: occupied_box(block),
        }
    }
}

/// Casts the pixels of `r` (inside tile `tile`, whose accumulators are `acc`) through one
/// block (`mask` is its `CastMask`), a packet at a time. Returns the samples taken and
/// skipped and the pixels that stopped (early termination) on this block. Inlined into its
/// callers so that the 16-lane instance compiles inside its `#[target_feature]` entry.
#[inline(always)]
pub(crate) fn cast_rect<L: PacketLoop>(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    block: &Sampler,
    mask: &CastMask,
) -> (SampleCount, usize) {
    let w = tile.x1 - tile.x0;
    // The rays' gathers read unchecked (`cast_packet`): every pixel of `r` has a ray.
    let (floats, stride) = ctx.rays.floats();
    assert!(r.x1 <= ctx.camera.width && r.y1 * ctx.camera.width * stride <= floats.len());
    let lanes = L::block(block, mask.bits, &ctx.table, ctx.shading.as_ref());
    let (mut taken, mut stopped) = (SampleCount::default(), 0);
    let mut cast = |rays: &[usize], accs: &[usize], acc: &mut [PixelAcc]| {
        let packet = Packet { rays, accs };
        let (n, s) = cast_packet::<L>(ctx, packet, acc, block, mask.occupied.as_ref(), &lanes);
        taken += n;
        stopped += s;
    };
    let mut i = r.x0;
    while i < r.x1 {
        let ncols = (r.x1 - i).min(PACKET_COLUMNS);
        let (mut ray_at, mut acc_at) = ([0usize; MAX_LANES], [0usize; MAX_LANES]);
        let mut n = 0;
        for q in r.y0..r.y1 {
            for c in i..i + ncols {
                let a = (q - tile.y0) * w + (c - tile.x0);
                if !acc[a].done() {
                    (ray_at[n], acc_at[n]) = (q * ctx.camera.width + c, a);
                    n += 1;
                    if n == L::N {
                        cast(&ray_at[..n], &acc_at[..n], acc);
                        n = 0;
                    }
                }
            }
        }
        if n > 0 {
            cast(&ray_at[..n], &acc_at[..n], acc);
        }
        i += ncols;
    }
    (taken, stopped)
}

/// Width of the strips packets are cut from. Measured on CThead at (60°, 30°) with 16
/// lanes: 4 columns against 8, 5% faster; against 2 or 16, 3% and 14% faster.
const PACKET_COLUMNS: usize = 4;

/// The pixels of one packet: each lane's index into the frame's rays and into the tile's
/// accumulators.
#[derive(Clone, Copy)]
struct Packet<'a> {
    rays: &'a [usize],
    accs: &'a [usize],
}

/// Casts one packet (at most `L::N` pixels still going) through `block`: their owned
/// ranges at once, then the packet loop. Returns the samples taken and skipped and the
/// pixels that stopped.
#[inline(always)]
fn cast_packet<L: PacketLoop>(
    ctx: &FrameContext,
    packet: Packet,
    acc: &mut [PixelAcc],
    block: &Sampler,
    occupied: Option<&([f32; 3], [f32; 3])>,
    lanes: &L::Block<'_>,
) -> (SampleCount, usize) {
    // The packet's rays, gathered into lanes (idle lanes read lane 0's and take nothing).
    let (floats, stride) = ctx.rays.floats();
    let n = packet.rays.len();
    let mut base = [0i32; MAX_LANES];
    for (l, b) in base.iter_mut().enumerate().take(L::N) {
        *b = (packet.rays[if l < n { l } else { 0 }] * stride) as i32;
    }
    // SAFETY: lane l reads floats[base[l] + k], k < stride, inside its ray's own floats: the
    // packet's rays are pixels of `r`, which `cast_rect` checked lies inside the frame's rays.
    let at = |k: usize| unsafe { L::gather(&floats[k..], &base[..L::N]) };
    let o = [0, 1, 2].map(at);
    // Orthographic rays share one step: splat it rather than gather it.
    let (st, inv) = match ctx.rays.shared() {
        Some(r) => (r.s.map(L::splat), r.inv.map(L::splat)),
        None => ([3, 4, 5].map(at), [6, 7, 8].map(at)),
    };
    let want = L::first(n);
    let (n_lo, n_hi) = owned_ranges(block, o, st, inv, want);
    // Samples outside the box of occupied macro cells are no-ops: cast only the part of each
    // range inside it, and count the rest as taken (those before it always are; those after
    // it if the ray is still going) as skipped.
    let pre = ctx.table.pre.as_ref();
    let (from, to, resume) = match occupied {
        Some((lo, hi)) => {
            let (c0, c1) = slab_samples(o, st, inv, *lo, *hi, n_lo.less(n_hi));
            let (c0, c1) = (c0.max(n_lo), c1.min(n_hi));
            let none = c0.greater_eq(c1);
            match pre {
                None => (none.blend(n_hi, c0), none.blend(n_hi, c1), n_lo),
                // Pre-integrated, a segment attenuates only where one of its ends lies in the
                // box (consecutive samples lie in the same or touching cells, and a segment
                // between two transparent ones is transparent): the first owned sample (its
                // segment begins in the block before), then those in the box and the one
                // after it. Passing the samples between the first and the box is exact.
                Some(_) => {
                    let head = (n_lo + L::splat(1.0)).min(n_hi);
                    let end = (c1 + L::splat(1.0)).min(n_hi);
                    (n_lo, none.blend(head, end), none.blend(head, c0))
                }
            }
        }
        None => (n_lo, n_hi, n_lo),
    };
    if (from.less(to) & want).none() {
        // No lane steps (each ray misses the block's occupied cells, or the block): what the
        // packet loop would count, without entering it. Every lane is going (`cast_rect`
        // packs only pixels still going), so none stops, and each passes all it owns.
        let owned = n_lo.less(n_hi) & want;
        let skipped = L::reduce_add(owned.blend(n_hi - n_lo, L::splat(0.0))) as u64;
        return (SampleCount { taken: 0, skipped }, 0);
    }
    let ranges = LaneRanges {
        owned: (n_lo, n_hi),
        cast: (from, to),
        resume,
    };
    // Blocks that test cells leave transparent ones in one step.
    let walk = (!block.occupied.is_empty()).then(|| CellWalk {
        inv,
        base: block.place.base.map(L::splat),
        scale: L::splat(block.place.scale),
        apron: L::splat(block.place.apron as f32),
    });
    let on = PacketBlock {
        block: lanes,
        walk: walk.as_ref(),
        pre,
    };
    let rays = PacketRays { o, s: st, ranges };
    kernel::cast_packet::<L>(&on, rays, packet.accs, acc)
}

/// Each lane's owned samples [n_lo, n_hi) of `block`, exactly (empty where `want` is
/// false): `Sampler::owned_samples` in lanes. The candidate range comes from the same slab
/// test as `VoxelRay::sample_range`, one sample narrower on each side; it is then trimmed
/// at both ends until the end samples are owned, which is exact because ownership along a
/// ray is one interval (every coordinate of o + n·s is monotone in n, rounding included).
/// So the sampling loop needs no per-sample ownership test.
#[inline(always)]
fn owned_ranges<L: Lanes>(block: &Sampler, o: [L; 3], s: [L; 3], inv: [L; 3], want: L) -> (L, L) {
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let (mut n0, mut n1) = slab_samples(o, s, inv, block.place.lo, block.place.hi, want);
    let owns = |n: L| {
        let mut m = L::first(L::N);
        for a in 0..3 {
            let p = o[a] + n * s[a];
            let hi = L::splat(block.place.hi[a]);
            let upper = if block.place.hi_inclusive[a] {
                p.less_eq(hi)
            } else {
                p.less(hi)
            };
            m = m & (p.greater_eq(L::splat(block.place.lo[a])) & upper);
        }
        m
    };
    loop {
        let grow = n0.less(n1) & !owns(n0);
        if grow.none() {
            break;
        }
        n0 = n0 + grow.blend(one, zero);
    }
    loop {
        let shrink = n1.greater(n0) & !owns(n1 - one);
        if shrink.none() {
            break;
        }
        n1 = n1 - shrink.blend(one, zero);
    }
    (n0, n1)
}

/// Candidate samples [n0, n1) of each lane inside the box [lo, hi] (empty where `want` is
/// false or the ray misses): [⌈t0⌉ − 1, ⌊t1⌋ + 2) from the slab test. It holds every
/// sample inside the box as long as t0 and t1 are within one step of exact (they are within
/// a few ulps), and is rarely more than one sample too wide at either end.
#[inline(always)]
fn slab_samples<L: Lanes>(
    o: [L; 3],
    s: [L; 3],
    inv: [L; 3],
    lo: [f32; 3],
    hi: [f32; 3],
    want: L,
) -> (L, L) {
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let mut t0 = zero;
    let mut t1 = L::splat(f32::MAX);
    let mut ok = want;
    for a in 0..3 {
        let (lo, hi) = (L::splat(lo[a]), L::splat(hi[a]));
        let flat = s[a].equal(zero);
        // A ray parallel to the slab is inside it for every n, or for none.
        ok = ok & !(flat & (o[a].less(lo) | o[a].greater(hi)));
        let (u, w) = ((lo - o[a]) * inv[a], (hi - o[a]) * inv[a]);
        t0 = flat.blend(t0, t0.max(u.min(w)));
        t1 = flat.blend(t1, t1.min(u.max(w)));
    }
    ok = ok & !t0.greater(t1 + one);
    let n0 = (t0.ceil() - one).max(zero);
    let n1 = (t1.floor() + L::splat(2.0)).min(L::splat(8.0e6));
    ok = ok & n1.greater(n0);
    (ok.blend(n0, zero), ok.blend(n1, zero))
}

/// The box of a block's macro cells that can attenuate, in voxel-unit positions, widened by
/// half a voxel (so rounding in the slab test cannot cut an occupied sample off); `None`
/// when the block does no skipping or the box is the whole block.
fn occupied_box(block: &Sampler) -> Option<([f32; 3], [f32; 3])> {
    if block.occupied.is_empty() {
        return None;
    }
    let c = block.cells;
    let (mut c0, mut c1) = ([usize::MAX; 3], [0usize; 3]);
    for (k, _) in block.occupied.iter().enumerate().filter(|(_, &o)| o != 0) {
        let at = [k % c, (k / c) % c, k / (c * c)];
        for a in 0..3 {
            c0[a] = c0[a].min(at[a]);
            c1[a] = c1[a].max(at[a]);
        }
    }
    if c0[0] == usize::MAX {
        // Nothing can attenuate: an empty box.
        return Some(([0.0; 3], [-1.0; 3]));
    }
    if (0..3).all(|a| c0[a] == 0 && c1[a] == c - 1) {
        // The box is the whole brick: clipping to it would change nothing.
        return None;
    }
    // Cell k holds the samples whose lowest interpolation corner is voxel o + 4k … o + 4k + 3,
    // o = base + apron the brick's first own voxel (not `lo`, which a clip box may move).
    let m = pofvol_bricks::MACRO as f32;
    let ap = block.place.apron as f32;
    if block.place.scale == 1.0 {
        return Some((
            [0, 1, 2].map(|a| block.place.base[a] + ap + m * c0[a] as f32 - 0.5),
            [0, 1, 2].map(|a| block.place.base[a] + ap + m * (c1[a] + 1) as f32 + 0.5),
        ));
    }
    // A coarse level: stored index q = p·scale − base, so p = (q + base) / scale; cell 0
    // also holds the samples reading the apron voxel before it (clamped cell index).
    let first = |a: usize| if c0[a] == 0 { 1.0 } else { 0.0 };
    Some((
        [0, 1, 2].map(|a| {
            (block.place.base[a] + ap + m * c0[a] as f32 - 0.5 - first(a)) / block.place.scale
        }),
        [0, 1, 2]
            .map(|a| (block.place.base[a] + ap + m * (c1[a] + 1) as f32 + 0.5) / block.place.scale),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rays::VoxelRay;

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
        check_lane_ranges::<wide::f32x8>();
        #[cfg(target_arch = "x86_64")]
        if crate::simd::has_avx512() {
            check_lane_ranges::<crate::simd::avx512::F>();
        } else {
            eprintln!("this CPU has no AVX-512F: the 16-lane ranges are not checked here");
        }
    }

    /// `owned_ranges` in `L`'s lanes against `Sampler::owned_samples`, on seeded rays.
    fn check_lane_ranges<L: Lanes>() {
        let data = vec![0f32; 18 * 18 * 18];
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for case in 0..2000 {
            let hi_inclusive = [case % 2 == 0, case % 3 == 0, case % 5 == 0];
            let block = Sampler {
                data: crate::sampler::VoxelData::Wide(&data),
                size: [18; 3],
                place: crate::sampler::BrickPlacement {
                    base: [15.0; 3],
                    scale: 1.0,
                    apron: 1,
                    lo: [16.0; 3],
                    hi: [32.0; 3],
                    hi_inclusive,
                },
                occupied: &[],
                cells: 4,
            };
            let rays: Vec<VoxelRay> = (0..L::N)
                .map(|l| {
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
                    VoxelRay::from_parts(o, s)
                })
                .collect();
            let field = |f: &dyn Fn(&VoxelRay) -> f32| {
                L::from_lanes(&rays.iter().map(f).collect::<Vec<f32>>())
            };
            let o = [0, 1, 2].map(|a| field(&|r| r.o[a]));
            let s = [0, 1, 2].map(|a| field(&|r| r.s[a]));
            let inv = [0, 1, 2].map(|a| field(&|r| r.inv[a]));
            let want = L::splat(-1.0).less(L::splat(0.0));
            let (n0, n1) = owned_ranges(&block, o, s, inv, want);
            let (n0, n1) = (n0.to_lanes(), n1.to_lanes());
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
