//! The trilinear sampler over a block of voxels with its apron, and the sample positions
//! the block owns.
//!
//! Every caster samples a ray at p(n) = o + n·s (voxel units), n = 0, 1, 2, …, the contract's
//! global grid. A brick casts exactly the samples whose position it owns
//! (`BrickGrid::owned_box`), so a ray's samples split between bricks without doubles or
//! gaps, and a bricked render composites the same samples in the same order as a render of
//! the whole volume.

mod placement;

pub use placement::BrickPlacement;

use crate::rays::VoxelRay;

/// The voxels of a block, X fastest, apron included.
#[derive(Clone, Copy, Debug)]
pub enum VoxelData<'a> {
    /// f32 values.
    Wide(&'a [f32]),
    /// value = `values[i] as f32 + offset` (integer stores, see `pofvol_bricks::Voxels`).
    Narrow {
        /// The values less `offset`.
        values: &'a [u16],
        /// Added back to each value.
        offset: f32,
    },
}

impl<'a> VoxelData<'a> {
    /// The voxels of a decoded brick.
    pub fn of(v: &'a pofvol_bricks::Voxels) -> VoxelData<'a> {
        match v {
            pofvol_bricks::Voxels::Wide(v) => VoxelData::Wide(v),
            pofvol_bricks::Voxels::Narrow { values, offset } => VoxelData::Narrow {
                values,
                offset: *offset,
            },
        }
    }

    /// Voxel i.
    #[inline(always)]
    pub fn get(&self, i: usize) -> f32 {
        match *self {
            VoxelData::Wide(v) => v[i],
            VoxelData::Narrow { values, offset } => values[i] as f32 + offset,
        }
    }
}

/// log2 of `pofvol_bricks::MACRO`: a voxel index becomes a macro-cell index by a shift.
pub const MACRO_SHIFT: i32 = pofvol_bricks::MACRO.trailing_zeros() as i32;
const _: () = assert!(pofvol_bricks::MACRO.is_power_of_two());

/// A block of voxels with an apron, and the sample positions it owns.
#[derive(Clone, Copy, Debug)]
pub struct Sampler<'a> {
    /// Voxels, X fastest, apron included.
    pub data: VoxelData<'a>,
    /// Stored size along X, Y, Z (apron included).
    pub size: [usize; 3],
    /// Where the block's voxels sit among the rays' positions, and the positions it owns.
    pub place: BrickPlacement,
    /// Per macro cell of `pofvol_bricks::MACRO` voxels from `lo` (X fastest, `cells` per
    /// axis), −1 where a sample there can attenuate under this frame's table and 0 where it
    /// cannot (an `i32` mask, so that SIMD lanes gather it); empty: no skipping. Skipped
    /// samples are exact no-ops (transmittance 1, no colour).
    pub occupied: &'a [i32],
    /// Macro cells per axis.
    pub cells: usize,
}

impl Sampler<'_> {
    /// Panics unless the block's layout is what the SIMD casters' unchecked gathers rely on:
    /// at least 2 stored voxels per axis, `data` holding all of them, and `occupied` empty
    /// or one entry per macro cell. Checked once per block (the fields are public), so the
    /// gathers, whose indices are clamped into `size`, read inside `data` and `occupied`.
    pub fn assert_layout(&self) {
        let n = self.size.iter().product::<usize>();
        let len = match self.data {
            VoxelData::Wide(v) => v.len(),
            VoxelData::Narrow { values, .. } => values.len(),
        };
        assert!(
            self.size.iter().all(|&s| s >= 2) && len >= n,
            "sampler of {:?} voxels over {len} values",
            self.size
        );
        assert!(
            self.occupied.is_empty() || self.occupied.len() >= self.cells.pow(3),
            "occupancy of {} entries for {} cells per axis",
            self.occupied.len(),
            self.cells
        );
    }

    /// Stored voxels before `lo` on each axis (the apron): macro cell 0 starts there.
    #[inline(always)]
    pub fn apron(&self) -> i32 {
        self.place.apron
    }

    /// Whether a sample interpolating from stored cell `i` (the index of its lowest corner)
    /// lies in a macro cell that can attenuate. The macro cell is found from the voxels
    /// the sample reads, not from its position, so that it is exactly the cell whose value
    /// range covers them; the SIMD caster computes the same in lanes.
    #[inline(always)]
    pub fn occupied_cell(&self, i: [usize; 3]) -> bool {
        if self.occupied.is_empty() {
            return true;
        }
        let c = self.cells;
        let a = self.apron() as usize;
        let m = |k: usize| ((i[k].saturating_sub(a)) / pofvol_bricks::MACRO).min(c - 1);
        self.occupied[(m(2) * c + m(1)) * c + m(0)] != 0
    }

    /// The samples [n0, n1) of `ray` this block owns ([`BrickPlacement::owned_samples`]).
    #[inline]
    pub fn owned_samples(&self, ray: &VoxelRay) -> (u32, u32) {
        self.place.owned_samples(ray)
    }

    /// Whether this block owns position p.
    #[inline(always)]
    pub fn owns(&self, p: [f32; 3]) -> bool {
        self.place.owns(p)
    }

    /// The stored cell holding p: its lowest corner (clamped inside the block) and p's
    /// position in it.
    #[inline(always)]
    pub fn locate(&self, p: [f32; 3]) -> ([usize; 3], [f32; 3]) {
        let mut i = [0usize; 3];
        let mut f = [0f32; 3];
        for a in 0..3 {
            // × 1.0 at level 0 is exact: level 0 samples where it always did, bit for bit.
            let l = p[a] * self.place.scale - self.place.base[a];
            let fl = l.floor().clamp(0.0, (self.size[a] - 2) as f32);
            i[a] = fl as usize;
            f[a] = l - fl;
        }
        (i, f)
    }

    /// The 8 corner values of stored cell `i` (X fastest).
    #[inline(always)]
    pub(crate) fn corners(&self, i: [usize; 3]) -> [f32; 8] {
        let sy = self.size[0];
        let sz = self.size[0] * self.size[1];
        let b = i[0] + i[1] * sy + i[2] * sz;
        [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1].map(|o| self.data.get(b + o))
    }

    /// Trilinear value and its gradient (voxel units, the interpolant's own derivative, so
    /// it needs no voxel beyond the cell) at an owned position p.
    #[inline(always)]
    pub fn sample_gradient(&self, p: [f32; 3]) -> (f32, [f32; 3]) {
        let (i, f) = self.locate(p);
        trilinear(&self.corners(i), f)
    }

    /// Trilinear value at an owned position p.
    #[inline(always)]
    pub fn sample(&self, p: [f32; 3]) -> f32 {
        let (i, f) = self.locate(p);
        trilinear(&self.corners(i), f).0
    }
}

/// Trilinear interpolation of 8 corners (X fastest) at `f`, and its gradient.
#[inline(always)]
pub fn trilinear<T>(c: &[T; 8], f: [T; 3]) -> (T, [T; 3])
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>,
{
    let lerp = |a: T, b: T, t: T| a + (b - a) * t;
    let c00 = lerp(c[0], c[1], f[0]);
    let c10 = lerp(c[2], c[3], f[0]);
    let c01 = lerp(c[4], c[5], f[0]);
    let c11 = lerp(c[6], c[7], f[0]);
    let (y0, y1) = (lerp(c00, c10, f[1]), lerp(c01, c11, f[1]));
    let gx = lerp(
        lerp(c[1] - c[0], c[3] - c[2], f[1]),
        lerp(c[5] - c[4], c[7] - c[6], f[1]),
        f[2],
    );
    let gy = lerp(c10 - c00, c11 - c01, f[2]);
    (lerp(y0, y1, f[2]), [gx, gy, y1 - y0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampler_is_trilinear_and_exact_at_voxels() {
        // A 3×3×3 block of v = x + 10y + 100z is reproduced exactly by trilinear sampling.
        let data: Vec<f32> = (0..27)
            .map(|i| (i % 3 + 10 * ((i / 3) % 3) + 100 * (i / 9)) as f32)
            .collect();
        let s = Sampler {
            data: VoxelData::Wide(&data),
            size: [3, 3, 3],
            place: BrickPlacement {
                base: [5.0, 5.0, 5.0],
                scale: 1.0,
                apron: 0,
                lo: [5.0; 3],
                hi: [7.0; 3],
                hi_inclusive: [true; 3],
            },
            occupied: &[],
            cells: 1,
        };
        assert_eq!(s.sample([5.0, 5.0, 5.0]), 0.0);
        assert_eq!(s.sample([7.0, 7.0, 7.0]), 222.0);
        assert!((s.sample([5.5, 6.25, 6.75]) - (0.5 + 12.5 + 175.0)).abs() < 1e-4);
        assert!(s.owns([7.0, 5.0, 5.0]) && !s.owns([7.01, 5.0, 5.0]) && !s.owns([4.99, 6.0, 6.0]));
    }
}
