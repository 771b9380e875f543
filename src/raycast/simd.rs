//! The explicit-SIMD caster: packets of rays (8 columns by 2 rows in 16 AVX-512 lanes, or
//! 8 columns of a row in `wide::f32x8` lanes) through one brick at a time, each ray sampled
//! 16 consecutive samples at a time in AVX-512 lanes (`avx512.rs`), or 8 at a time in
//! `wide` lanes for ranges of at most 8 samples and where AVX-512 is not compiled in.
//!
//! - Per packet, the rays of the pixels still going are gathered into lanes and every
//!   lane's owned samples are found at once and exactly (`owned_ranges`, over the `Lanes`
//!   operations of either width), so no sample needs an ownership test.
//! - Per ray, vectors of consecutive samples: their positions and reads are independent,
//!   they read neighbouring voxels, and a 4³ macro cell is empty or not for most of a vector
//!   at once. A vector whose samples all lie in cells this frame's table makes transparent
//!   (a 64-bit mask in registers) takes no gathers.
//! - Corners and table entries are gathered (AVX2/AVX-512 gathers; scalar loads elsewhere).
//!   The table holds each value's per-sample transmittance exp(−σΔ) and premultiplied
//!   colour, so there is no exp per sample.
//! - Compositing stays front to back: the transmittance before each sample of a vector is
//!   the ray's transmittance times an exclusive prefix product over the lanes, and the ray
//!   stops at the first sample where it is below the threshold, as in the scalar caster.
//!
//! It takes exactly the samples the scalar caster takes, at the same positions (`o + n·s`),
//! with the same trilinear and table entries. Only the grouping of the compositing products
//! and sums differs (prefix products in log₂(lanes) steps, colour summed per lane and
//! reduced once per brick), so images differ from the scalar caster's by float rounding, a
//! few ulps per sample; the conformance test in `tests/render.rs` bounds that on real data.

use super::{PixelAcc, Sampler, VoxelRay};
use super::{Shading, VoxelData, TERMINATE_BELOW};
use crate::camera::PixelRect;
use crate::render::FrameContext;
use crate::tf::FrameTable;
use wide::{f32x8, i32x8, CmpEq, CmpGe, CmpGt, CmpLe, CmpLt};

/// Lanes of the `wide` vectors: columns per packet, and samples per vector of the 8-lane
/// loop.
pub const LANES: usize = 8;

/// What the caster derives from a block's macro-cell mask, once per block and frame (not
/// per tile rectangle it covers).
pub(crate) struct CastMask {
    /// The mask as 64 bits, for blocks of up to 64 macro cells (4³ for bricks of 16).
    bits: Option<u64>,
    /// The box of occupied macro cells (`occupied_box`).
    occupied: Option<([f32; 3], [f32; 3])>,
}

impl CastMask {
    pub(crate) fn new(block: &Sampler) -> CastMask {
        CastMask {
            bits: (block.occupied.len() <= 64).then(|| {
                block
                    .occupied
                    .iter()
                    .enumerate()
                    .fold(0u64, |b, (k, &o)| b | (u64::from(o != 0) << k))
            }),
            occupied: occupied_box(block),
        }
    }
}

/// Casts the pixels of `r` (inside tile `tile`, whose accumulators are `acc`) through one
/// block (`mask` is its `CastMask`), a packet of 8 columns by `PacketLanes::N / 8` rows at
/// a time. Returns the samples taken and the pixels that stopped (early termination) on
/// this block.
pub(crate) fn cast_rect(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    block: &Sampler,
    mask: &CastMask,
) -> (u64, usize) {
    let w = tile.x1 - tile.x0;
    let lanes = BlockLanes::new(block, mask.bits, &ctx.table, ctx.shading.as_ref());
    let occupied = mask.occupied;
    let (mut taken, mut stopped) = (0, 0);
    // A packet is 8 columns of one row, or of two rows with 16 lanes; only pixels still
    // going get a lane.
    let rows = PacketLanes::N / LANES;
    let mut j = r.y0;
    while j < r.y1 {
        let nrows = (r.y1 - j).min(rows);
        let mut i = r.x0;
        while i < r.x1 {
            let ncols = (r.x1 - i).min(LANES);
            let (mut ray_at, mut acc_at) = ([0usize; MAX_LANES], [0usize; MAX_LANES]);
            let mut n = 0;
            for q in j..j + nrows {
                for c in i..i + ncols {
                    let a = (q - tile.y0) * w + (c - tile.x0);
                    if !acc[a].done() {
                        (ray_at[n], acc_at[n]) = (q * ctx.camera.width + c, a);
                        n += 1;
                    }
                }
            }
            if n > 0 {
                let packet = Packet {
                    rays: &ray_at[..n],
                    accs: &acc_at[..n],
                };
                taken += cast_packet::<PacketLanes>(
                    &ctx.rays,
                    packet,
                    acc,
                    block,
                    occupied.as_ref(),
                    &lanes,
                );
                stopped += acc_at[..n].iter().filter(|&&a| acc[a].done()).count();
            }
            i += ncols;
        }
        j += nrows;
    }
    (taken, stopped)
}

/// Lanes of the packet set-up: 16 on AVX-512 builds (8 columns × 2 rows: half the
/// packets of 8 × 1, measured 6% of a frame), else 8.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
type PacketLanes = super::avx512::F;
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
type PacketLanes = f32x8;
/// Most lanes any `Lanes` type has.
const MAX_LANES: usize = 16;

/// The pixels of one packet: each lane's index into the frame's rays and into the tile's
/// accumulators.
#[derive(Clone, Copy)]
struct Packet<'a> {
    rays: &'a [usize],
    accs: &'a [usize],
}

/// Casts one packet (at most `L::N` pixels still going) through `block`: their owned
/// ranges at once, then each ray along its range.
fn cast_packet<L: Lanes>(
    rays: &[VoxelRay],
    packet: Packet,
    acc: &mut [PixelAcc],
    block: &Sampler,
    occupied: Option<&([f32; 3], [f32; 3])>,
    lanes: &BlockLanes,
) -> u64 {
    // The packet's rays, gathered into lanes (idle lanes read lane 0's and take nothing).
    const RAY: usize = std::mem::size_of::<VoxelRay>() / 4;
    let n = packet.rays.len();
    let mut base = [0i32; MAX_LANES];
    for (l, b) in base.iter_mut().enumerate().take(L::N) {
        *b = (packet.rays[if l < n { l } else { 0 }] * RAY) as i32;
    }
    let floats: &[f32] = bytemuck::cast_slice(rays);
    let at = |k: usize| L::gather(&floats[k..], &base[..L::N]);
    let mut live = [0f32; MAX_LANES];
    live[..n].fill(1.0);
    let (o, st, inv) = ([0, 1, 2].map(at), [3, 4, 5].map(at), [6, 7, 8].map(at));
    let want = L::from_lanes(&live[..L::N]).equal(L::splat(1.0));
    let (n_lo, n_hi) = owned_ranges(block, o, st, inv, want);
    let (starts, ends) = (n_lo.to_lanes(), n_hi.to_lanes());
    // Samples outside the box of occupied macro cells are no-ops: cast only the part of each
    // range inside it, and count the rest as taken (those before it always are; those after
    // it if the ray is still going).
    let (from, to) = match occupied {
        Some((lo, hi)) => {
            let (c0, c1) = slab_samples(o, st, inv, *lo, *hi, n_lo.less(n_hi));
            let (c0, c1) = (c0.max(n_lo), c1.min(n_hi));
            let none = c0.greater_eq(c1);
            (
                none.blend(n_hi, c0).to_lanes(),
                none.blend(n_hi, c1).to_lanes(),
            )
        }
        None => (starts, ends),
    };
    let mut count = 0;
    for l in 0..n {
        let (n0, n1) = (starts[l] as u32, ends[l] as u32);
        if n0 >= n1 {
            continue;
        }
        let (c0, c1) = (from[l] as u32, to[l] as u32);
        let acc = &mut acc[packet.accs[l]];
        count += u64::from(c0 - n0);
        if c0 < c1 {
            count += lanes.cast_ray(&rays[packet.rays[l]], c0, c1, acc);
        }
        if !acc.done() {
            count += u64::from(n1 - c1);
        }
    }
    count
}

/// The lane operations of the packet set-up (`cast_packet`, `owned_ranges`,
/// `slab_samples`): `wide::f32x8`, and 16 AVX-512 lanes (`avx512::F`). A mask is a vector
/// whose lanes are all ones or all zeros, as in `wide`.
pub(crate) trait Lanes:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::BitAnd<Output = Self>
    + std::ops::BitOr<Output = Self>
    + std::ops::Not<Output = Self>
{
    /// Lanes per vector (at most `MAX_LANES`).
    const N: usize;
    /// `v` in every lane.
    fn splat(v: f32) -> Self;
    /// The first `N` entries of `v`.
    fn from_lanes(v: &[f32]) -> Self;
    /// The lanes, in the first `N` entries.
    fn to_lanes(self) -> [f32; MAX_LANES];
    /// `values[idx[l]]` in lane l; `idx` has `N` entries, each in bounds.
    fn gather(values: &[f32], idx: &[i32]) -> Self;
    /// The mask of lanes where `self < o` (ordered: false for NaN), as are the other
    /// comparisons.
    fn less(self, o: Self) -> Self;
    /// `self <= o`.
    fn less_eq(self, o: Self) -> Self;
    /// `self >= o`.
    fn greater_eq(self, o: Self) -> Self;
    /// `self > o`.
    fn greater(self, o: Self) -> Self;
    /// `self == o`.
    fn equal(self, o: Self) -> Self;
    /// `t` where this mask is set, else `f`.
    fn blend(self, t: Self, f: Self) -> Self;
    /// Lane-wise maximum. Which operand a NaN lane yields may differ between the widths;
    /// no caller keeps such a lane (`slab_samples` blends flat rays' NaNs out).
    fn max(self, o: Self) -> Self;
    /// Lane-wise minimum.
    fn min(self, o: Self) -> Self;
    /// Rounded up to an integer.
    fn ceil(self) -> Self;
    /// Rounded down to an integer.
    fn floor(self) -> Self;
    /// Whether no lane of this mask is set.
    fn none(self) -> bool;
}

impl Lanes for f32x8 {
    const N: usize = LANES;
    #[inline(always)]
    fn splat(v: f32) -> f32x8 {
        f32x8::splat(v)
    }
    #[inline(always)]
    fn from_lanes(v: &[f32]) -> f32x8 {
        f32x8::from(<[f32; LANES]>::try_from(&v[..LANES]).expect("8 lanes"))
    }
    #[inline(always)]
    fn to_lanes(self) -> [f32; MAX_LANES] {
        let mut out = [0f32; MAX_LANES];
        out[..LANES].copy_from_slice(&self.to_array());
        out
    }
    #[inline(always)]
    fn gather(values: &[f32], idx: &[i32]) -> f32x8 {
        gather(
            values,
            i32x8::from(<[i32; LANES]>::try_from(&idx[..LANES]).expect("8 lanes")),
        )
    }
    #[inline(always)]
    fn less(self, o: f32x8) -> f32x8 {
        CmpLt::cmp_lt(self, o)
    }
    #[inline(always)]
    fn less_eq(self, o: f32x8) -> f32x8 {
        CmpLe::cmp_le(self, o)
    }
    #[inline(always)]
    fn greater_eq(self, o: f32x8) -> f32x8 {
        CmpGe::cmp_ge(self, o)
    }
    #[inline(always)]
    fn greater(self, o: f32x8) -> f32x8 {
        CmpGt::cmp_gt(self, o)
    }
    #[inline(always)]
    fn equal(self, o: f32x8) -> f32x8 {
        CmpEq::cmp_eq(self, o)
    }
    #[inline(always)]
    fn blend(self, t: f32x8, f: f32x8) -> f32x8 {
        f32x8::blend(self, t, f)
    }
    #[inline(always)]
    fn max(self, o: f32x8) -> f32x8 {
        f32x8::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: f32x8) -> f32x8 {
        f32x8::min(self, o)
    }
    #[inline(always)]
    fn ceil(self) -> f32x8 {
        f32x8::ceil(self)
    }
    #[inline(always)]
    fn floor(self) -> f32x8 {
        f32x8::floor(self)
    }
    #[inline(always)]
    fn none(self) -> bool {
        f32x8::none(self)
    }
}

/// The per-ray loops for one block: 8 `wide` lanes, and on AVX-512 builds 16 lanes for
/// owned ranges longer than 8 samples. Measured faster than 16 lanes for every range, but
/// as fast as that with the 8-lane loop merely compiled in, and removing it is 5–9%
/// slower: what pays is how the compiler lays the code out, not the 8-lane gathers
/// (ARCHITECTURE.md).
pub(crate) struct BlockLanes<'a> {
    lanes8: BlockLanes8<'a>,
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    lanes16: super::avx512::BlockLanes16<'a>,
}

impl<'a> BlockLanes<'a> {
    /// The constants for `block`; `bits` is its macro-cell mask, where it fits in 64 bits.
    pub(crate) fn new(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes<'a> {
        BlockLanes {
            lanes8: BlockLanes8::new(block, bits, table, shading),
            #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
            lanes16: super::avx512::BlockLanes16::new(block, bits, table, shading),
        }
    }

    /// Composites the samples [n0, n1) of `ray` (its owned range in this block) into `acc`,
    /// stopping where the scalar caster stops. Returns the samples taken.
    #[inline(always)]
    pub(crate) fn cast_ray(&self, ray: &VoxelRay, n0: u32, n1: u32, acc: &mut PixelAcc) -> u64 {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
        if n1 - n0 > LANES as u32 {
            return self.lanes16.cast_ray(ray, n0, n1, acc);
        }
        self.lanes8.cast_ray(ray, n0, n1, acc)
    }
}

/// What every ray through one block needs, splat once per block, for 8 lanes.
pub(crate) struct BlockLanes8<'a> {
    block: &'a Sampler<'a>,
    table: &'a FrameTable,
    shading: Option<&'a Shading>,
    base: [f32x8; 3],
    maxf: [f32x8; 3],
    strides: [i32; 2],
    table_axis: [f32x8; 3],
    apron: i32x8,
    cells_max: i32x8,
    cell_stride: [i32; 3],
    /// The macro-cell mask as two 32-bit words, where it fits in 64 bits.
    words: Option<[i32x8; 2]>,
    iota: f32x8,
    bit_of_lane: i32x8,
}

impl<'a> BlockLanes8<'a> {
    /// The constants for `block`; `bits` is its macro-cell mask, where it fits in 64 bits.
    pub(crate) fn new(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes8<'a> {
        let axis = table.axis;
        BlockLanes8 {
            block,
            table,
            shading,
            base: block.base.map(f32x8::splat),
            maxf: block.size.map(|s| f32x8::splat((s - 2) as f32)),
            strides: [block.size[0] as i32, (block.size[0] * block.size[1]) as i32],
            table_axis: [
                f32x8::splat(axis.lo),
                f32x8::splat(axis.scale),
                f32x8::splat((axis.len - 1) as f32),
            ],
            apron: i32x8::splat(block.apron()),
            cells_max: i32x8::splat(block.cells.max(1) as i32 - 1),
            cell_stride: [1, block.cells as i32, (block.cells * block.cells) as i32],
            words: bits.map(|b| {
                [
                    i32x8::splat(b as u32 as i32),
                    i32x8::splat((b >> 32) as u32 as i32),
                ]
            }),
            iota: f32x8::from(std::array::from_fn::<f32, LANES, _>(|k| k as f32)),
            bit_of_lane: i32x8::from(std::array::from_fn::<i32, LANES, _>(|k| 1 << k)),
        }
    }

    /// The lanes set in bit mask `m`, as a lane mask.
    #[inline(always)]
    fn lanes_of(&self, m: u32) -> f32x8 {
        bytemuck::cast(!(i32x8::splat(m as i32) & self.bit_of_lane).cmp_eq(i32x8::ZERO))
    }

    /// Composites the samples [n0, n1) of `ray` (its owned range in this block) into `acc`,
    /// stopping where the scalar caster stops. Returns the samples taken.
    #[inline(always)]
    pub(crate) fn cast_ray(&self, ray: &VoxelRay, n0: u32, n1: u32, acc: &mut PixelAcc) -> u64 {
        let zero = f32x8::ZERO;
        let block = self.block;
        let o = ray.o.map(f32x8::splat);
        let s = ray.s.map(f32x8::splat);
        let light = self
            .shading
            .map(|sh| ray.light(sh.spacing).map(f32x8::splat));
        let stop = f32x8::splat(TERMINATE_BELOW);
        let [sy, sz] = self.strides;
        let mut a = *acc;
        // Colour is summed per lane and reduced once per ray and brick.
        let mut sum = [zero; 3];
        let mut count = 0u64;
        let mut n = n0;
        while n < n1 && !a.done() {
            let k = (n1 - n).min(LANES as u32);
            // n + k < 2^24, so these are the exact f32 values the scalar caster computes.
            let nf = f32x8::splat(n as f32) + self.iota;
            // The same arithmetic as VoxelRay::at: o + n·s, separately rounded.
            let p = [o[0] + nf * s[0], o[1] + nf * s[1], o[2] + nf * s[2]];
            let mut fr = [zero; 3];
            let mut ia = [i32x8::ZERO; 3];
            for ax in 0..3 {
                let l = p[ax] - self.base[ax];
                let fl = l.floor().max(zero).min(self.maxf[ax]);
                fr[ax] = l - fl;
                ia[ax] = fl.trunc_int();
            }
            let valid = self.iota.cmp_lt(f32x8::splat(k as f32));
            let occupied: f32x8 = if block.occupied.is_empty() {
                valid
            } else {
                // The macro cell of the voxels each sample reads (Sampler::occupied_cell).
                let mut cell = i32x8::ZERO;
                for ax in 0..3 {
                    let c = ((ia[ax] - self.apron) >> MACRO_SHIFT)
                        .max(i32x8::ZERO)
                        .min(self.cells_max);
                    cell += c * i32x8::splat(self.cell_stride[ax]);
                }
                let m: f32x8 = match self.words {
                    // One bit per cell in registers: a shift, not a gather.
                    Some([lo, hi]) => {
                        let word = cell.cmp_lt(i32x8::splat(32)).blend(lo, hi);
                        bytemuck::cast(((word >> cell) & i32x8::splat(1)).cmp_eq(i32x8::splat(1)))
                    }
                    None => bytemuck::cast(gather_i32(block.occupied, cell)),
                };
                m & valid
            };
            let occ = occupied.move_mask() as u32;
            if occ == 0 {
                count += u64::from(k);
                n += k;
                continue;
            }
            let idx = ia[0] + ia[1] * i32x8::splat(sy) + ia[2] * i32x8::splat(sz);
            // Each axis index is clamped to [0, size − 2], so every corner is in the block.
            let at = |off: i32| idx + i32x8::splat(off);
            let c = match block.data {
                VoxelData::Wide(d) => [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1]
                    .map(|off| gather(d, at(off))),
                VoxelData::Narrow { values, offset } => {
                    let mut c = [zero; 8];
                    for (k, o) in [0, sy, sz, sy + sz].into_iter().enumerate() {
                        // A voxel and its X neighbour (x ≤ size − 2), as VoxelData::get.
                        let (x0, x1) = gather_pair_u16(values, at(o));
                        c[2 * k] = x0 + f32x8::splat(offset);
                        c[2 * k + 1] = x1 + f32x8::splat(offset);
                    }
                    c
                }
            };
            // The same trilinear as the scalar caster, in lanes (the gradient is dropped by
            // the compiler when not shading).
            let (value, grad) = super::trilinear(&c, fr);
            // Nearest table entry, as FrameTable::index; clamped to [0, len − 1] first.
            let [tlo, tscale, tmax] = self.table_axis;
            let u = ((value - tlo) * tscale).max(zero).min(tmax) + f32x8::splat(0.5);
            let ei = u.trunc_int();
            let e = [0, 1, 2, 3].map(|ch| gather(&self.table.channels[ch], ei));
            let rgb = match (self.shading, light) {
                (Some(sh), Some(light)) => {
                    let (f, sp) = shade_lanes(sh, grad, light);
                    let hl = (f32x8::ONE - e[0]) * sp;
                    [e[1] * f + hl, e[2] * f + hl, e[3] * f + hl]
                }
                _ => [e[1], e[2], e[3]],
            };
            let occupied = self.lanes_of(occ);
            // Skipped samples are exact no-ops: transmittance 1, no colour.
            let incl = prefix_product(occupied.blend(e[0], f32x8::ONE));
            // Transmittance before each sample.
            let before = f32x8::splat(a.t) * shift_in(incl, 1, 1.0);
            // The ray takes samples until the transmittance before one is below the
            // threshold (or the vector ends); the rest are dropped.
            let stopped = (before.cmp_lt(stop) | !valid).move_mask() as u32 | 1 << LANES;
            let taken = stopped.trailing_zeros();
            count += u64::from(taken);
            let w = (self.lanes_of((1 << taken) - 1) & occupied).blend(before, zero);
            for ch in 0..3 {
                sum[ch] += w * rgb[ch];
            }
            if taken > 0 {
                a.t *= incl.to_array()[taken as usize - 1];
            }
            if taken < k {
                break;
            }
            n += k;
        }
        for ch in 0..3 {
            a.rgb[ch] += sum[ch].reduce_add();
        }
        *acc = a;
        count
    }
}

/// Inclusive prefix product over lanes: lane j holds v₀·v₁·…·v_j (in log₂ 8 = 3 steps).
#[inline(always)]
fn prefix_product(v: f32x8) -> f32x8 {
    let v = v * shift_in(v, 1, 1.0);
    let v = v * shift_in(v, 2, 1.0);
    v * shift_in(v, 4, 1.0)
}

/// Lanes moved up by `k`: lane j holds v[j − k], and `fill` for j < k.
#[inline(always)]
fn shift_in(v: f32x8, k: usize, fill: f32) -> f32x8 {
    let a = v.to_array();
    f32x8::from(std::array::from_fn::<f32, LANES, _>(|j| {
        if j >= k {
            a[j - k]
        } else {
            fill
        }
    }))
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
    let (mut n0, mut n1) = slab_samples(o, s, inv, block.lo, block.hi, want);
    let owns = |n: L| {
        let mut m = L::splat(-1.0).less(zero);
        for a in 0..3 {
            let p = o[a] + n * s[a];
            let hi = L::splat(block.hi[a]);
            let upper = if block.hi_inclusive[a] {
                p.less_eq(hi)
            } else {
                p.less(hi)
            };
            m = m & (p.greater_eq(L::splat(block.lo[a])) & upper);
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
    // Cell k holds the samples whose lowest interpolation corner is voxel lo + 4k … lo + 4k + 3.
    let m = pofvol_bricks::MACRO as f32;
    Some((
        [0, 1, 2].map(|a| block.lo[a] + m * c0[a] as f32 - 0.5),
        [0, 1, 2].map(|a| block.lo[a] + m * (c1[a] + 1) as f32 + 0.5),
    ))
}

/// log2 of `pofvol_bricks::MACRO`: a voxel index becomes a macro-cell index by a shift.
pub(crate) const MACRO_SHIFT: i32 = pofvol_bricks::MACRO.trailing_zeros() as i32;
const _: () = assert!(pofvol_bricks::MACRO.is_power_of_two());

/// `values[idx[l]]` in every lane, for 32-bit integers: `gather` on their bits (a gather
/// moves bits, it does no arithmetic).
#[inline(always)]
fn gather_i32(values: &[i32], idx: i32x8) -> i32x8 {
    bytemuck::cast(gather(bytemuck::cast_slice(values), idx))
}

/// `(values[idx[l]], values[idx[l] + 1])` as floats in every lane, for 16-bit values: one
/// 32-bit load per lane. Callers guarantee `idx[l] + 1` is in bounds; it is checked in debug
/// builds.
#[inline(always)]
fn gather_pair_u16(values: &[u16], idx: i32x8) -> (f32x8, f32x8) {
    let ids = idx.to_array();
    debug_assert!(ids
        .iter()
        .all(|&i| i >= 0 && (i as usize + 1) < values.len()));
    #[cfg(target_feature = "avx2")]
    let w: i32x8 = {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 is enabled at compile time; every lane reads 4 bytes at values[idx],
        // inside `values` (callers keep idx + 1 in bounds). Gathers need no alignment.
        unsafe {
            let vi: __m256i = std::mem::transmute(idx);
            std::mem::transmute::<__m256i, i32x8>(_mm256_i32gather_epi32::<2>(
                values.as_ptr() as *const i32,
                vi,
            ))
        }
    };
    #[cfg(not(target_feature = "avx2"))]
    let w = i32x8::from(ids.map(|i| {
        let i = i as usize;
        values[i] as i32 | (values[i + 1] as i32) << 16
    }));
    let x0 = (w & i32x8::splat(0xFFFF)).round_float();
    let x1 = ((w >> 16_i32) & i32x8::splat(0xFFFF)).round_float();
    (x0, x1)
}

/// `values[idx[l]]` in every lane. Callers guarantee every index is in bounds; it is checked
/// in debug builds.
#[inline(always)]
pub(crate) fn gather(values: &[f32], idx: i32x8) -> f32x8 {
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
        check_lane_ranges::<f32x8>();
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
        check_lane_ranges::<super::super::avx512::F>();
    }

    /// `owned_ranges` in `L`'s lanes against `Sampler::owned_samples`, on seeded rays.
    fn check_lane_ranges<L: Lanes>() {
        let data = vec![0f32; 18 * 18 * 18];
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for case in 0..2000 {
            let hi_inclusive = [case % 2 == 0, case % 3 == 0, case % 5 == 0];
            let block = Sampler {
                data: super::super::VoxelData::Wide(&data),
                size: [18; 3],
                base: [15.0; 3],
                lo: [16.0; 3],
                hi: [32.0; 3],
                hi_inclusive,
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
