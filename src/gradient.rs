//! The gradient `--shade` lights by, and the wider filter that keeps integer data from
//! terracing.
//!
//! The derivative of the trilinear interpolant inside one cell uses that cell's 8 voxels
//! only: it jumps at every cell face, and on integer data its direction follows the
//! quantisation steps of the values, so smooth surfaces show concentric terraces (in the
//! reference too: they are in the gradient, not in the sampling). Central differences at the
//! cell's 8 corners, interpolated trilinearly, form a continuous gradient field over a
//! 4-voxel stencil per axis, which smooths the steps away. The stencil reaches one voxel
//! beyond the cell on each side, so a brick must be stored with an apron of 2 voxels
//! (`convert --apron 2`) for it: stores with an apron of 1 keep the cell gradient, and their
//! images do not change.
//!
//! The arithmetic is [`central`], written once over any number type: the scalar caster, the
//! SIMD packet loop (in lanes) and the f64 reference all call it, so the casters agree bit
//! for bit. Each caster only reads the stencil's 24 voxels beyond the cell ([`Stencil`]).

use crate::sampler::{trilinear, Sampler};
use std::ops::{Add, Mul, Sub};

/// Which gradient a frame shades with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradientFilter {
    /// The derivative of the cell's trilinear interpolant (2 voxels per axis).
    Cell,
    /// Central differences at the cell's corners, interpolated trilinearly (4 voxels per
    /// axis); needs an apron of 2.
    Central,
}

impl GradientFilter {
    /// The filter a store of `apron` voxels of apron allows: `Central` from 2 on, else `Cell`.
    pub fn for_apron(apron: u32) -> GradientFilter {
        if apron >= 2 {
            GradientFilter::Central
        } else {
            GradientFilter::Cell
        }
    }
}

/// The voxels of the central-difference stencil beyond a cell's 8 corners: for each axis a
/// and each of the 4 corners k with bit a clear (in increasing k), `lo[a][j]` is the voxel
/// one step below corner k along a, `hi[a][j]` the voxel one step above corner k + bit a
/// (two above k). Coordinates beyond the block clamp to its faces.
#[derive(Clone, Copy, Debug)]
pub struct Stencil<T> {
    /// One below the cell, per axis and face corner.
    pub lo: [[T; 4]; 3],
    /// One above the cell, per axis and face corner.
    pub hi: [[T; 4]; 3],
}

/// The corners k (X fastest, bit a = axis a) with bit `a` clear, in increasing order.
#[inline(always)]
pub const fn face_corners(a: usize) -> [usize; 4] {
    match a {
        0 => [0, 2, 4, 6],
        1 => [0, 1, 4, 5],
        _ => [0, 1, 2, 3],
    }
}

/// The central-difference gradient at fraction `f` of the cell whose corners are `c` (X
/// fastest) and whose stencil is `s`: at each corner v₊ − v₋ per axis (twice the usual
/// central difference: lighting normalises it), interpolated trilinearly. Voxel units.
#[inline(always)]
pub fn central<T>(c: &[T; 8], s: &Stencil<T>, f: [T; 3]) -> [T; 3]
where
    T: Copy + Add<Output = T> + Sub<Output = T> + Mul<Output = T>,
{
    let axis = |a: usize| {
        let bit = 1 << a;
        let mut g = *c;
        for (j, k) in face_corners(a).into_iter().enumerate() {
            g[k] = c[k | bit] - s.lo[a][j];
            g[k | bit] = s.hi[a][j] - c[k];
        }
        trilinear(&g, f).0
    };
    [axis(0), axis(1), axis(2)]
}

/// The stencil of stored cell `i` of `block` (the scalar caster's reads), each coordinate
/// clamped to the block.
#[inline(always)]
pub fn stencil_in(block: &Sampler, i: [usize; 3]) -> Stencil<f32> {
    let last = block.size.map(|s| s as i64 - 1);
    let (sy, sz) = (block.size[0], block.size[0] * block.size[1]);
    let at = |p: [i64; 3]| {
        let [x, y, z] = [0, 1, 2].map(|a| p[a].clamp(0, last[a]) as usize);
        block.data.get(x + y * sy + z * sz)
    };
    stencil_of(i.map(|x| x as i64), at)
}

/// The stencil of the cell whose lowest corner is `i`, reading voxel (x, y, z) through `at`
/// (which clamps as its volume's edges require).
#[inline(always)]
pub fn stencil_of<T>(i: [i64; 3], at: impl Fn([i64; 3]) -> T) -> Stencil<T> {
    let corner = |k: usize| [0, 1, 2].map(|a| i[a] + ((k >> a) & 1) as i64);
    let side = |a: usize, d: i64| {
        face_corners(a).map(|k| {
            let mut p = corner(k);
            p[a] += d;
            at(p)
        })
    };
    Stencil {
        lo: [side(0, -1), side(1, -1), side(2, -1)],
        hi: [side(0, 2), side(1, 2), side(2, 2)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn central_differences_are_exact_for_quadratics_at_corners_and_continuous() {
        // v = x² + 3y − z: central differences (×2) at a corner are 4x, 6, −2 exactly.
        let v = |p: [i64; 3]| (p[0] * p[0] + 3 * p[1] - p[2]) as f64;
        let cell = |i: [i64; 3]| -> [f64; 8] {
            std::array::from_fn(|k| v([0, 1, 2].map(|a| i[a] + ((k >> a) & 1) as i64)))
        };
        let g = |i: [i64; 3], f: [f64; 3]| central(&cell(i), &stencil_of(i, v), f);
        assert_eq!(g([4, 5, 6], [0.0, 0.0, 0.0]), [16.0, 6.0, -2.0]);
        assert_eq!(g([4, 5, 6], [1.0, 1.0, 1.0]), [20.0, 6.0, -2.0]);
        // Approaching the next cell's face from both sides gives the same gradient (the
        // cell derivative of x² jumps there: 9 on one side, 11 on the other).
        let left = g([4, 5, 6], [1.0, 0.3, 0.7]);
        let right = g([5, 5, 6], [0.0, 0.3, 0.7]);
        assert!((left[0] - right[0]).abs() < 1e-12 && left[0] == 20.0);
        assert_eq!(GradientFilter::for_apron(1), GradientFilter::Cell);
        assert_eq!(GradientFilter::for_apron(2), GradientFilter::Central);
    }
}
