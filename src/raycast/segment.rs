//! A pre-integrated segment through the frame's [`SegmentTable`], written once over
//! [`SegmentMath`] for the scalar caster (`f32`) and every SIMD width (`PacketLoop` lanes):
//! each operation one separately rounded IEEE operation, in one order, so every caster gets
//! the same bits. What a segment does to a ray comes back as a table entry does
//! (transmittance, premultiplied r, g, b), so compositing and shading are post's.

use super::kernel::PacketLoop;
use crate::tf::SegmentTable;
use std::ops::{Add, Div, Mul, Sub};

/// The arithmetic a segment needs, in `f32` or in lanes.
pub(crate) trait SegmentMath:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// `v` in every lane.
    fn splat(v: f32) -> Self;
    /// Rounded down to an integer.
    fn floor(self) -> Self;
    /// `self` where `self > o`, else `o` (inputs are never NaN here): the bare max
    /// instruction's rule, so even which zero comes out is the same in every caster.
    fn max(self, o: Self) -> Self;
    /// `self` where `self < o`, else `o` (as `max`).
    fn min(self, o: Self) -> Self;
    /// `t` where `a < b`, else `f`.
    fn pick_lt(a: Self, b: Self, t: Self, f: Self) -> Self;
    /// 2^k for integer `k` in [−126, 0], exact (from the bits).
    fn pow2(k: Self) -> Self;
}

impl SegmentMath for f32 {
    #[inline(always)]
    fn splat(v: f32) -> f32 {
        v
    }
    #[inline(always)]
    fn floor(self) -> f32 {
        f32::floor(self)
    }
    #[inline(always)]
    fn max(self, o: f32) -> f32 {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn min(self, o: f32) -> f32 {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn pick_lt(a: f32, b: f32, t: f32, f: f32) -> f32 {
        if a < b {
            t
        } else {
            f
        }
    }
    #[inline(always)]
    fn pow2(k: f32) -> f32 {
        f32::from_bits(((k as i32 + 127) as u32) << 23)
    }
}

impl<L: PacketLoop> SegmentMath for L {
    #[inline(always)]
    fn splat(v: f32) -> L {
        <L as crate::simd::Lanes>::splat(v)
    }
    #[inline(always)]
    fn floor(self) -> L {
        crate::simd::Lanes::floor(self)
    }
    #[inline(always)]
    fn max(self, o: L) -> L {
        L::max_plain(self, o)
    }
    #[inline(always)]
    fn min(self, o: L) -> L {
        L::min_plain(self, o)
    }
    #[inline(always)]
    fn pick_lt(a: L, b: L, t: L, f: L) -> L {
        L::select(L::lt(a, b), t, f)
    }
    #[inline(always)]
    fn pow2(k: L) -> L {
        <L as PacketLoop>::pow2(k)
    }
}

/// One end of a segment: its table coordinate and, per channel, the cumulative integral up
/// to it (`I(u) = F[e] + S[e]·f`) and its cell's integral `S[e]`.
#[derive(Clone, Copy)]
pub(crate) struct End<M> {
    pub(crate) u: M,
    pub(crate) cum: [M; 4],
    pub(crate) cell: [M; 4],
}

impl<M: SegmentMath> End<M> {
    /// The end at value `v`; `pair(e)` reads `SegmentTable::records[2e]` and `[2e + 1]`
    /// (e an entry in range, as a float).
    #[inline(always)]
    pub(crate) fn at(table: &SegmentTable, v: M, pair: impl Fn(M) -> [[M; 4]; 2]) -> End<M> {
        let axis = table.axis;
        let top = M::splat((axis.len - 1) as f32);
        // TableAxis::coord in this arithmetic (clamped to [0, len − 1]).
        let u = ((v - M::splat(axis.lo)) * M::splat(axis.scale))
            .max(M::splat(0.0))
            .min(top);
        let e = u.floor();
        let f = u - e;
        let [fe, se] = pair(e);
        End {
            u,
            cum: each4(|c| fe[c] + se[c] * f),
            cell: se,
        }
    }
}

/// `[f(0), f(1), f(2), f(3)]`, written out: measured, `array::map` over lanes in this hot
/// path was left an out-of-line call (`try_map`, ~6% of a pre-integrated frame).
#[inline(always)]
pub(crate) fn each4<T>(f: impl Fn(usize) -> T) -> [T; 4] {
    [f(0), f(1), f(2), f(3)]
}

/// What the segment from `front` to `back` does to a ray: (transmittance, premultiplied
/// r, g, b), as a post-classified table entry. Depth exactly 0 (transmittance exactly 1, no
/// colour) where both ends lie in a run of cells whose integrals are 0.
#[inline(always)]
pub(crate) fn segment<M: SegmentMath>(front: &End<M>, back: &End<M>) -> [M; 4] {
    let (zero, one) = (M::splat(0.0), M::splat(1.0));
    let d = back.u - front.u;
    let ad = d.max(zero - d);
    // |d| ≥ 1: the difference quotient of the cumulative; closer, the ends' cell means.
    let inv = one / M::pick_lt(ad, one, one, d);
    let half = M::splat(0.5);
    let mean = each4(|c| {
        let quotient = (back.cum[c] - front.cum[c]) * inv;
        let near = half * (front.cell[c] + back.cell[c]);
        M::pick_lt(ad, one, near, quotient).max(zero)
    });
    let tau = mean[0];
    let trans = exp_neg(tau);
    let alpha = one - trans;
    // σ-weighted mean colour; none where there is no depth.
    let per_depth = alpha / tau.max(M::splat(f32::MIN_POSITIVE));
    let shows = |c: usize| {
        let colour = (mean[c] * per_depth).min(alpha);
        M::pick_lt(zero, tau, colour, zero)
    };
    [trans, shows(1), shows(2), shows(3)]
}

/// e^(−x) for x ≥ 0 in separately rounded operations (relative error < 10⁻⁶), exactly 1 at
/// x = 0: 2^(−y), y = x·log₂e, as 2^(−k) from the bits, k = ⌊y⌋ capped at 126 (a normal
/// float), times a degree-6 Taylor polynomial of 2^(−f) about f = ½ (Horner's rule on the
/// coefficients 1/n!, two operations a degree).
#[inline(always)]
pub(crate) fn exp_neg<M: SegmentMath>(x: M) -> M {
    let (zero, one) = (M::splat(0.0), M::splat(1.0));
    let y = (x * M::splat(std::f32::consts::LOG2_E)).min(M::splat(126.0));
    let k = y.floor();
    // 2^(−(f − ½)) = e^(a), a = −(f − ½)·ln 2, |a| ≤ 0.347.
    let a = (y - k - M::splat(0.5)) * M::splat(-std::f32::consts::LN_2);
    const INV_FACTORIAL: [f32; 7] = [
        1.0,
        1.0,
        0.5,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
    ];
    let mut p = M::splat(INV_FACTORIAL[6]);
    for c in INV_FACTORIAL[..6].iter().rev() {
        p = p * a + M::splat(*c);
    }
    p = p * M::splat(std::f32::consts::FRAC_1_SQRT_2);
    M::pick_lt(zero, x, (p * M::pow2(zero - k)).min(one), one)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_neg_is_close_to_exp_and_exactly_one_at_zero() {
        assert_eq!(exp_neg(0.0f32), 1.0);
        // Relative error where a ray still shows (the rounding of x·log₂e grows with x),
        // absolute error everywhere up to the cap at 2^(−126).
        let (mut rel, mut abs) = (0f64, 0f64);
        for i in 0..17_000 {
            let x = i as f32 * 0.005;
            let got = exp_neg(x) as f64;
            let want = (-(x as f64)).exp();
            abs = abs.max((got - want).abs());
            if x <= 6.0 {
                rel = rel.max((got - want).abs() / want);
            }
        }
        assert!(rel < 1e-6, "worst relative error {rel}");
        assert!(abs < 2e-7, "worst absolute error {abs}");
        // Large depths: tiny, never negative, never NaN.
        for x in [88.0f32, 200.0, 1e10, 1e30] {
            let v = exp_neg(x);
            assert!((0.0..1e-37).contains(&v), "{x}: {v}");
        }
    }

    #[test]
    fn widths_compute_the_scalar_bits() {
        use crate::simd::Lanes;
        let xs: Vec<f32> = (0..8).map(|i| i as f32 * 1.37 + 0.01).collect();
        let lanes = wide::f32x8::from_lanes(&xs).to_lanes();
        let got = exp_neg(wide::f32x8::from_lanes(&xs)).to_lanes();
        for l in 0..8 {
            assert_eq!(got[l].to_bits(), exp_neg(lanes[l]).to_bits(), "lane {l}");
        }
    }
}
