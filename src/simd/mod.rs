//! SIMD lanes apart from any caster: the [`Lanes`] operations the packet set-up is written
//! over, for 8 lanes (`wide::f32x8`, every build: [`wide8`]) and 16 lanes (AVX-512, every
//! x86-64 build, run only where the CPU has it: `avx512`), and the gathers the casters and the
//! POF precompute share.

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512;
pub mod wide8;

/// Whether this CPU runs the 16-lane AVX-512 loop (checked once; the answer is cached by
/// `std`). Every path into `avx512` code starts behind this check.
#[inline]
pub fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Most lanes any [`Lanes`] type has.
pub const MAX_LANES: usize = 16;

/// The lane operations of the SIMD caster's packet set-up (`owned_ranges`, `slab_samples`):
/// 8 lanes in `wide::f32x8`, 16 AVX-512 lanes in `avx512::F`. A mask is a vector whose
/// lanes are all ones or all zeros, as in `wide`.
pub trait Lanes:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::BitAnd<Output = Self>
    + std::ops::BitOr<Output = Self>
    + std::ops::Not<Output = Self>
{
    /// Lanes per vector (at most [`MAX_LANES`]).
    const N: usize;
    /// `v` in every lane.
    fn splat(v: f32) -> Self;
    /// The mask of the first `n` lanes (`n ≤ N`).
    fn first(n: usize) -> Self;
    /// The first `N` entries of `v` (for tests).
    #[cfg(test)]
    fn from_lanes(v: &[f32]) -> Self;
    /// The lanes, in the first `N` entries (for tests: the casters keep lanes in vectors).
    #[cfg(test)]
    fn to_lanes(self) -> [f32; MAX_LANES];
    /// `values[idx[l]]` in lane l.
    ///
    /// # Safety
    ///
    /// `idx` has at least `N` entries and each of the first `N` is in `0..values.len()`
    /// (checked only in debug builds: the gather reads unchecked).
    unsafe fn gather(values: &[f32], idx: &[i32]) -> Self;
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
