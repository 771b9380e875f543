//! 8 lanes in `wide::f32x8` (AVX2 where compiled in, else SSE or scalar code paths): the
//! [`Lanes`] operations and the gathers, compiled on every build.

use super::Lanes;
#[cfg(test)]
use super::MAX_LANES;
use wide::{f32x8, i32x8, CmpEq, CmpGe, CmpGt, CmpLe, CmpLt};

/// Lanes of the `wide` vectors.
pub const LANES: usize = 8;

impl Lanes for f32x8 {
    const N: usize = LANES;
    #[inline(always)]
    fn splat(v: f32) -> f32x8 {
        f32x8::splat(v)
    }
    #[inline(always)]
    fn first(n: usize) -> f32x8 {
        let iota = f32x8::from([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        iota.cmp_lt(f32x8::splat(n as f32))
    }
    #[cfg(test)]
    #[inline(always)]
    fn from_lanes(v: &[f32]) -> f32x8 {
        f32x8::from(<[f32; LANES]>::try_from(&v[..LANES]).expect("8 lanes"))
    }
    #[cfg(test)]
    #[inline(always)]
    fn to_lanes(self) -> [f32; MAX_LANES] {
        let mut out = [0f32; MAX_LANES];
        out[..LANES].copy_from_slice(&self.to_array());
        out
    }
    #[inline(always)]
    unsafe fn gather(values: &[f32], idx: &[i32]) -> f32x8 {
        let idx = i32x8::from(<[i32; LANES]>::try_from(&idx[..LANES]).expect("8 lanes"));
        // SAFETY: the caller keeps the first 8 indices in bounds (the trait's contract).
        unsafe { gather(values, idx) }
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

/// `values[idx[l]]` in every lane.
///
/// # Safety
///
/// Every lane of `idx` is in `0..values.len()` (checked only in debug builds: the gather
/// reads unchecked).
#[inline(always)]
pub unsafe fn gather(values: &[f32], idx: i32x8) -> f32x8 {
    let ids = idx.to_array();
    debug_assert!(ids.iter().all(|&i| i >= 0 && (i as usize) < values.len()));
    #[cfg(target_feature = "avx2")]
    {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 is enabled at compile time; all indices are in bounds (this fn's
        // contract), so every lane reads inside `values`.
        unsafe {
            let vi: __m256i = std::mem::transmute(idx);
            std::mem::transmute(_mm256_i32gather_ps::<4>(values.as_ptr(), vi))
        }
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        // SAFETY: all indices are in bounds (this fn's contract).
        f32x8::from(ids.map(|i| unsafe { *values.get_unchecked(i as usize) }))
    }
}

/// `values[idx[l]]` in every lane, for 32-bit integers: `gather` on their bits (a gather
/// moves bits, it does no arithmetic).
///
/// # Safety
///
/// As [`gather`]: every lane of `idx` is in `0..values.len()`.
#[inline(always)]
pub(crate) unsafe fn gather_i32(values: &[i32], idx: i32x8) -> i32x8 {
    // SAFETY: the same indices into the same number of 32-bit words (this fn's contract).
    bytemuck::cast(unsafe { gather(bytemuck::cast_slice(values), idx) })
}

/// `(values[idx[l]], values[idx[l] + 1])` as floats in every lane, for 16-bit values: one
/// 32-bit load per lane.
///
/// # Safety
///
/// Every lane has `0 <= idx[l]` and `idx[l] + 1 < values.len()` (checked only in debug
/// builds).
#[inline(always)]
pub(crate) unsafe fn gather_pair_u16(values: &[u16], idx: i32x8) -> (f32x8, f32x8) {
    let ids = idx.to_array();
    debug_assert!(ids
        .iter()
        .all(|&i| i >= 0 && (i as usize + 1) < values.len()));
    #[cfg(target_feature = "avx2")]
    let w: i32x8 = {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 is enabled at compile time; every lane reads 4 bytes at values[idx],
        // inside `values` (idx + 1 is in bounds: this fn's contract). Gathers need no
        // alignment.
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

/// Four channels of eight lanes from eight quads, `at(l)` pointing at lane l's: one 16-byte
/// load per lane (lanes l and l + 4 share a register), then a 4×4 transpose within each
/// 128-bit half.
///
/// # Safety
///
/// AVX2 is enabled at compile time (the caller's `cfg`), and each `at(l)`, l < 8, points at
/// 16 readable bytes.
#[cfg(target_feature = "avx2")]
#[inline(always)]
unsafe fn transposed_quads(at: impl Fn(usize) -> *const f32) -> [f32x8; 4] {
    use std::arch::x86_64::*;
    // SAFETY: AVX2 is enabled and every pointer is readable for 16 bytes (this fn's
    // contract). Unaligned loads.
    unsafe {
        // Row l: lane l's quad in the low half, lane l + 4's in the high half.
        // (Written out: `array::map` here was left an out-of-line call.)
        let row = |l: usize| {
            _mm256_insertf128_ps::<1>(
                _mm256_castps128_ps256(_mm_loadu_ps(at(l))),
                _mm_loadu_ps(at(l + 4)),
            )
        };
        transpose_halves([row(0), row(1), row(2), row(3)])
            .map(|x| std::mem::transmute::<__m256, f32x8>(x))
    }
}

/// The 4×4 transpose within each 128-bit half of four rows: element k of row l becomes
/// element l of row k, in both halves at once.
#[cfg(target_feature = "avx2")]
#[inline(always)]
fn transpose_halves(
    [r0, r1, r2, r3]: [std::arch::x86_64::__m256; 4],
) -> [std::arch::x86_64::__m256; 4] {
    use std::arch::x86_64::*;
    // SAFETY: AVX2 (hence AVX's unpacks and shuffles) is enabled at compile time (the cfg).
    unsafe {
        let t0 = _mm256_unpacklo_ps(r0, r1);
        let t1 = _mm256_unpackhi_ps(r0, r1);
        let t2 = _mm256_unpacklo_ps(r2, r3);
        let t3 = _mm256_unpackhi_ps(r2, r3);
        [
            _mm256_shuffle_ps::<0b01_00_01_00>(t0, t2),
            _mm256_shuffle_ps::<0b11_10_11_10>(t0, t2),
            _mm256_shuffle_ps::<0b01_00_01_00>(t1, t3),
            _mm256_shuffle_ps::<0b11_10_11_10>(t1, t3),
        ]
    }
}

/// [`gather_pair_u16`] at `idx + offsets[k]` for k = 0..4 (a voxel cell's four X pairs) in
/// every lane: with AVX2 one 32-bit load per lane and pair, then a 4×4 transpose per
/// 128-bit half, as [`gather_quad_pairs`] (measured on AMD: ~10% of a frame cheaper than
/// four 32-bit gathers, the same values).
///
/// # Safety
///
/// Every lane has `0 <= idx[l] + offsets[k]` and `idx[l] + offsets[k] + 1 < values.len()`
/// for every k (checked only in debug builds).
#[inline(always)]
pub(crate) unsafe fn gather_pair_rows_u16(
    values: &[u16],
    idx: i32x8,
    offsets: [i32; 4],
) -> [(f32x8, f32x8); 4] {
    let ids = idx.to_array();
    debug_assert!(ids.iter().all(|&i| offsets
        .iter()
        .all(|&o| i + o >= 0 && ((i + o) as usize + 1) < values.len())));
    let split = |w: i32x8| {
        let x0 = (w & i32x8::splat(0xFFFF)).round_float();
        let x1 = ((w >> 16_i32) & i32x8::splat(0xFFFF)).round_float();
        (x0, x1)
    };
    #[cfg(target_feature = "avx2")]
    {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 is enabled at compile time; every lane reads the 4 bytes at
        // values[idx + offsets[k]], inside `values` (this fn's contract). Unaligned loads.
        unsafe {
            let base = values.as_ptr();
            let word = |i: i32| {
                _mm_cvtsi32_si128(std::ptr::read_unaligned(
                    base.offset(i as isize) as *const i32
                ))
            };
            // Lane l's four pairs, in order, in one 128-bit register.
            let lane = |l: usize| {
                let [a, b, c, d] = offsets.map(|o| word(ids[l] + o));
                _mm_unpacklo_epi64(_mm_unpacklo_epi32(a, b), _mm_unpacklo_epi32(c, d))
            };
            // Row l: lane l's pairs in the low half, lane l + 4's in the high half.
            let row = |l: usize| {
                _mm256_castsi256_ps(_mm256_inserti128_si256::<1>(
                    _mm256_castsi128_si256(lane(l)),
                    lane(l + 4),
                ))
            };
            transpose_halves([row(0), row(1), row(2), row(3)])
                .map(|v| split(std::mem::transmute::<__m256, i32x8>(v)))
        }
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        offsets.map(|o| {
            split(i32x8::from(ids.map(|i| {
                let i = (i + o) as usize;
                values[i] as i32 | (values[i + 1] as i32) << 16
            })))
        })
    }
}

/// The two quads `quads[2p[l]]` and `quads[2p[l] + 1]` of every lane as eight channels (the
/// first quad's four, then the second's): one pair is 32 contiguous bytes, so with AVX one
/// 16-byte load and one 16-byte insert per quad and lane pair, then an in-lane 4×4 transpose
/// per quad (`transposed_quads`; measured on AMD: cheaper than the 64-bit gathers
/// `gather_entries` used to take).
///
/// # Safety
///
/// Every lane of `p` is in `0..quads.len() / 2` (checked only in debug builds).
#[inline(always)]
pub(crate) unsafe fn gather_quad_pairs(quads: &[[f32; 4]], p: i32x8) -> [f32x8; 8] {
    let ids = p.to_array();
    debug_assert!(ids
        .iter()
        .all(|&i| i >= 0 && (2 * i as usize + 1) < quads.len()));
    #[cfg(target_feature = "avx2")]
    {
        let base = quads.as_ptr() as *const f32;
        // SAFETY: AVX2 is enabled at compile time; every lane reads the 32 bytes of
        // quads[2p..2p + 2], inside `quads` (this fn's contract).
        let quad =
            |q: usize| unsafe { transposed_quads(|l| base.add(8 * ids[l] as usize + 4 * q)) };
        let ([a0, a1, a2, a3], [b0, b1, b2, b3]) = (quad(0), quad(1));
        [a0, a1, a2, a3, b0, b1, b2, b3]
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        let at = |l: usize, k: usize| quads[2 * ids[l] as usize + k / 4][k % 4];
        std::array::from_fn(|k| f32x8::from(std::array::from_fn::<f32, LANES, _>(|l| at(l, k))))
    }
}

/// The table entries `entries[ei[l]]` (transmittance, r, g, b) as four channels: with AVX2,
/// one 16-byte load per lane and a transpose (`transposed_quads`), half the loads of
/// 64-bit gathers of (t, r) and (g, b) (measured on AMD's Zen 2: fewer instructions and
/// faster, `docs/PERFORMANCE.md`).
///
/// # Safety
///
/// Every lane of `ei` is in `0..entries.len()` (checked only in debug builds).
#[inline(always)]
pub(crate) unsafe fn gather_entries(entries: &[[f32; 4]], ei: i32x8) -> [f32x8; 4] {
    let ids = ei.to_array();
    debug_assert!(ids.iter().all(|&i| i >= 0 && (i as usize) < entries.len()));
    #[cfg(target_feature = "avx2")]
    {
        let base = entries.as_ptr() as *const f32;
        // SAFETY: AVX2 is enabled at compile time; every lane reads the 16 bytes of
        // entries[ei], inside `entries` (this fn's contract).
        unsafe { transposed_quads(|l| base.add(4 * ids[l] as usize)) }
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        let e = ids.map(|i| entries[i as usize]);
        [0, 1, 2, 3].map(|ch| f32x8::from(std::array::from_fn::<f32, LANES, _>(|l| e[l][ch])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_rows_are_the_pair_gathers() {
        let values: Vec<u16> = (0..4000u32)
            .map(|i| (i.wrapping_mul(40503) >> 3) as u16)
            .collect();
        let offsets = [0, 17, 289, 306];
        for start in [0, 5, 911, 3000] {
            let idx = i32x8::from([0, 3, 1, 7, 2, 11, 5, 9].map(|k| start + 37 * k));
            // SAFETY: the largest index, 3000 + 37·11 + 306 + 1, is inside `values`.
            let rows = unsafe { gather_pair_rows_u16(&values, idx, offsets) };
            for (k, &o) in offsets.iter().enumerate() {
                // SAFETY: as above.
                let (x0, x1) = unsafe { gather_pair_u16(&values, idx + i32x8::splat(o)) };
                assert_eq!(
                    rows[k].0.to_array(),
                    x0.to_array(),
                    "start {start}, row {k}"
                );
                assert_eq!(
                    rows[k].1.to_array(),
                    x1.to_array(),
                    "start {start}, row {k}"
                );
            }
        }
    }
}
