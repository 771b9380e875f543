//! Where a brick's stored voxels sit among the rays' positions, and which positions it
//! owns: one value for the frame's placed brick and the sampler over its voxels.

use crate::rays::VoxelRay;

/// A brick's place: how a position p (level-0 voxel units, as the rays give it) maps onto
/// its stored voxels, and the positions it owns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrickPlacement {
    /// Where p falls among the stored voxels: at p·`scale` − `base`. Level 0: `scale` 1
    /// and `base` the position of stored voxel (0, 0, 0); a brick of level l: `scale` 2⁻ˡ
    /// (exact) and `base` its stored voxel 0's level-l index less the level's origin
    /// (`lod::sampler_transform`).
    pub base: [f32; 3],
    /// See `base`: 1 at level 0, 2⁻ˡ at level l.
    pub scale: f32,
    /// Stored voxels before the brick's first own voxel on each axis (the store's apron):
    /// macro cell 0 starts there.
    pub apron: i32,
    /// Owned positions per axis, level-0 voxel units: lo ≤ p < hi, or ≤ hi where
    /// `hi_inclusive`. Every level's bricks are owned by their world boxes in these units,
    /// so bricks of different levels split a ray's samples without doubles or gaps
    /// (`lod::drawn_box`).
    pub lo: [f32; 3],
    /// See `lo`.
    pub hi: [f32; 3],
    /// Whether `hi` itself is owned (the last brick on an axis).
    pub hi_inclusive: [bool; 3],
}

impl BrickPlacement {
    /// A level-0 brick with no apron owning [lo, hi): stored voxel 0 at position 0.
    pub fn level0(lo: [f32; 3], hi: [f32; 3]) -> BrickPlacement {
        BrickPlacement {
            base: [0.0; 3],
            scale: 1.0,
            apron: 0,
            lo,
            hi,
            hi_inclusive: [false; 3],
        }
    }

    /// Whether the brick owns position p.
    #[inline(always)]
    pub fn owns(&self, p: [f32; 3]) -> bool {
        (0..3).all(|a| {
            p[a] >= self.lo[a]
                && (p[a] < self.hi[a] || (self.hi_inclusive[a] && p[a] <= self.hi[a]))
        })
    }

    /// The samples [n0, n1) of `ray` the brick owns, exactly. Ownership along a ray is one
    /// interval, because each coordinate of `VoxelRay::at` is monotone in n (rounding is
    /// monotone), so the widened range of `sample_range` is trimmed at both ends.
    #[inline]
    pub fn owned_samples(&self, ray: &VoxelRay) -> (u32, u32) {
        let (mut n0, mut n1) = ray.sample_range(self.lo, self.hi);
        while n0 < n1 && !self.owns(ray.at(n0 as f32)) {
            n0 += 1;
        }
        while n1 > n0 && !self.owns(ray.at((n1 - 1) as f32)) {
            n1 -= 1;
        }
        (n0, n1)
    }
}
