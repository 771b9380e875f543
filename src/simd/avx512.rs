//! 16 lanes in AVX-512 registers: the [`Lanes`] operations for [`F`], compiled on every
//! x86-64 build. Its operations execute AVX-512F instructions, so the module is private to
//! the crate and reached only from the 16-lane caster's `#[target_feature(enable =
//! "avx512f")]` entry (`raycast::lanes16::cast_rect16`), which is entered after
//! [`super::has_avx512`], and from tests behind the same check. That is the "AVX-512F is
//! available" every SAFETY comment here relies on.

use super::Lanes;
use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Not, Sub};

/// 16 floats, with the arithmetic `trilinear` needs (each operation separately rounded)
/// and the lane operations of the packet set-up ([`Lanes`]).
#[derive(Clone, Copy)]
pub struct F(pub(crate) __m512);

impl Add for F {
    type Output = F;
    #[inline(always)]
    fn add(self, o: F) -> F {
        // SAFETY: AVX-512F is available (the module's note).
        F(unsafe { _mm512_add_ps(self.0, o.0) })
    }
}

impl Sub for F {
    type Output = F;
    #[inline(always)]
    fn sub(self, o: F) -> F {
        // SAFETY: as above.
        F(unsafe { _mm512_sub_ps(self.0, o.0) })
    }
}

impl Mul for F {
    type Output = F;
    #[inline(always)]
    fn mul(self, o: F) -> F {
        // SAFETY: as above.
        F(unsafe { _mm512_mul_ps(self.0, o.0) })
    }
}

impl Div for F {
    type Output = F;
    #[inline(always)]
    fn div(self, o: F) -> F {
        // SAFETY: as above.
        F(unsafe { _mm512_div_ps(self.0, o.0) })
    }
}

impl BitAnd for F {
    type Output = F;
    #[inline(always)]
    fn bitand(self, o: F) -> F {
        // SAFETY: as above.
        F(unsafe { bits(_mm512_and_si512(int(self), int(o))) })
    }
}

impl BitOr for F {
    type Output = F;
    #[inline(always)]
    fn bitor(self, o: F) -> F {
        // SAFETY: as above.
        F(unsafe { bits(_mm512_or_si512(int(self), int(o))) })
    }
}

impl Not for F {
    type Output = F;
    #[inline(always)]
    fn not(self) -> F {
        // SAFETY: as above.
        F(unsafe { bits(_mm512_xor_si512(int(self), _mm512_set1_epi32(-1))) })
    }
}

/// The bits of `v` as integers, and back.
///
/// # Safety
///
/// AVX-512F is available.
#[inline(always)]
pub(crate) unsafe fn int(v: F) -> __m512i {
    // SAFETY: AVX-512F is available (the module's note).
    unsafe { _mm512_castps_si512(v.0) }
}
///
/// # Safety
///
/// AVX-512F is available.
#[inline(always)]
pub(crate) unsafe fn bits(v: __m512i) -> __m512 {
    // SAFETY: AVX-512F is available (the module's note).
    unsafe { _mm512_castsi512_ps(v) }
}

/// A lane mask as a vector: all ones where set.
///
/// # Safety
///
/// AVX-512F is available.
#[inline(always)]
pub(crate) unsafe fn from_mask(m: __mmask16) -> F {
    // SAFETY: AVX-512F is available (the module's note).
    unsafe { F(bits(_mm512_maskz_mov_epi32(m, _mm512_set1_epi32(-1)))) }
}

/// A vector mask (all-ones lanes) as a lane mask.
///
/// # Safety
///
/// AVX-512F is available.
#[inline(always)]
pub(crate) unsafe fn to_mask(v: F) -> __mmask16 {
    // SAFETY: AVX-512F is available (the module's note).
    unsafe { _mm512_test_epi32_mask(int(v), int(v)) }
}

impl Lanes for F {
    const N: usize = 16;
    #[inline(always)]
    fn splat(v: f32) -> F {
        // SAFETY: as above.
        F(unsafe { _mm512_set1_ps(v) })
    }
    #[inline(always)]
    fn first(n: usize) -> F {
        debug_assert!(n <= 16);
        // SAFETY: as above.
        unsafe { from_mask(((1u32 << n) - 1) as __mmask16) }
    }
    #[cfg(test)]
    #[inline(always)]
    fn from_lanes(v: &[f32]) -> F {
        let v: &[f32; 16] = v[..16].try_into().expect("16 lanes");
        // SAFETY: as above; 16 floats are read from `v`.
        F(unsafe { _mm512_loadu_ps(v.as_ptr()) })
    }
    #[cfg(test)]
    #[inline(always)]
    fn to_lanes(self) -> [f32; 16] {
        let mut out = [0f32; 16];
        // SAFETY: as above; 16 floats are written to `out`.
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), self.0) };
        out
    }
    #[inline(always)]
    unsafe fn gather(values: &[f32], idx: &[i32]) -> F {
        {
            let idx: &[i32; 16] = idx[..16].try_into().expect("16 lanes");
            debug_assert!(idx.iter().all(|&i| i >= 0 && (i as usize) < values.len()));
            // SAFETY: AVX-512F is available; the caller keeps every index in bounds (this fn's
            // contract), so each lane reads inside `values`.
            F(unsafe {
                _mm512_i32gather_ps::<4>(
                    _mm512_loadu_si512(idx.as_ptr() as *const _),
                    values.as_ptr(),
                )
            })
        }
    }
    #[inline(always)]
    fn less(self, o: F) -> F {
        // SAFETY: as above.
        unsafe { from_mask(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn less_eq(self, o: F) -> F {
        // SAFETY: as above.
        unsafe { from_mask(_mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn greater_eq(self, o: F) -> F {
        // SAFETY: as above.
        unsafe { from_mask(_mm512_cmp_ps_mask::<_CMP_GE_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn greater(self, o: F) -> F {
        // SAFETY: as above.
        unsafe { from_mask(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn equal(self, o: F) -> F {
        // SAFETY: as above.
        unsafe { from_mask(_mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn blend(self, t: F, f: F) -> F {
        // SAFETY: as above.
        F(unsafe { _mm512_mask_blend_ps(to_mask(self), f.0, t.0) })
    }
    #[inline(always)]
    fn max(self, o: F) -> F {
        // SAFETY: as above.
        F(unsafe { _mm512_max_ps(self.0, o.0) })
    }
    #[inline(always)]
    fn min(self, o: F) -> F {
        // SAFETY: as above.
        F(unsafe { _mm512_min_ps(self.0, o.0) })
    }
    #[inline(always)]
    fn ceil(self) -> F {
        // SAFETY: as above.
        F(
            // SAFETY: AVX-512F is available (the module's note).
            unsafe {
                _mm512_roundscale_ps::<{ _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC }>(self.0)
            },
        )
    }
    #[inline(always)]
    fn floor(self) -> F {
        // SAFETY: as above.
        F(
            // SAFETY: AVX-512F is available (the module's note).
            unsafe {
                _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(self.0)
            },
        )
    }
    #[inline(always)]
    fn none(self) -> bool {
        // SAFETY: as above.
        unsafe { to_mask(self) == 0 }
    }
}
