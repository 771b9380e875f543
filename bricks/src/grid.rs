//! The brick grid: which voxels and which sample positions each brick owns.

/// How a volume of `dims` voxels is cut into cubic bricks of `brick` voxels.
///
/// Brick (bx, by, bz) owns the sample positions p with bx·B ≤ p.x < (bx+1)·B on each axis
/// (in voxel units); the last brick on an axis also owns p.x = dims.x − 1. So every
/// position inside the volume's box belongs to exactly one brick, and a ray's samples are
/// split between bricks without doubles or gaps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BrickGrid {
    /// Voxels along X, Y, Z.
    pub dims: [u64; 3],
    /// Brick edge in voxels (default 16).
    pub brick: u32,
    /// Ghost voxels stored on every side of a brick (default 1).
    pub apron: u32,
    /// Bricks along X, Y, Z.
    pub counts: [u32; 3],
}

impl BrickGrid {
    /// The grid of `dims` cut into bricks of `brick` with `apron` ghost voxels.
    pub fn new(dims: [u64; 3], brick: u32, apron: u32) -> BrickGrid {
        let b = brick.max(1) as u64;
        let counts = [0, 1, 2].map(|a| dims[a].div_ceil(b) as u32);
        BrickGrid {
            dims,
            brick,
            apron,
            counts,
        }
    }

    /// Number of bricks.
    pub fn len(&self) -> usize {
        self.counts.iter().map(|&c| c as usize).product()
    }

    /// Whether the grid has no bricks (never, for a valid volume).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Edge of a stored brick including its apron on both sides.
    pub fn padded(&self) -> usize {
        (self.brick + 2 * self.apron) as usize
    }

    /// Voxels in one stored brick.
    pub fn padded_voxels(&self) -> usize {
        self.padded().pow(3)
    }

    /// Linear id of brick (x, y, z): x + nx·(y + ny·z).
    pub fn id(&self, c: [u32; 3]) -> u32 {
        c[0] + self.counts[0] * (c[1] + self.counts[1] * c[2])
    }

    /// Brick coordinates of linear id.
    pub fn coords(&self, id: u32) -> [u32; 3] {
        let nx = self.counts[0];
        let ny = self.counts[1];
        [id % nx, (id / nx) % ny, id / (nx * ny)]
    }

    /// First voxel of brick `c` (its apron starts `apron` voxels before).
    pub fn origin(&self, c: [u32; 3]) -> [u64; 3] {
        [0, 1, 2].map(|a| c[a] as u64 * self.brick as u64)
    }

    /// The voxels brick `c` holds as its own (half-open, clipped to the volume).
    pub fn voxel_range(&self, c: [u32; 3]) -> [(u64, u64); 3] {
        let o = self.origin(c);
        [0, 1, 2].map(|a| (o[a], (o[a] + self.brick as u64).min(self.dims[a])))
    }

    /// The sample positions brick `c` owns, per axis, in voxel units: `[lo, hi)`, except
    /// that `hi` is inclusive for the last brick (`hi = dims − 1`, see the type's docs).
    pub fn owned_box(&self, c: [u32; 3]) -> [(f64, f64, bool); 3] {
        [0, 1, 2].map(|a| {
            let lo = c[a] as f64 * self.brick as f64;
            let last = c[a] + 1 == self.counts[a];
            let hi = if last {
                (self.dims[a] - 1) as f64
            } else {
                lo + self.brick as f64
            };
            (lo, hi, last)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_bricks_on_far_faces() {
        let g = BrickGrid::new([40, 16, 17], 16, 1);
        assert_eq!(g.counts, [3, 1, 2]);
        assert_eq!(g.voxel_range([2, 0, 1]), [(32, 40), (0, 16), (16, 17)]);
        assert_eq!(g.owned_box([2, 0, 1])[0], (32.0, 39.0, true));
        assert_eq!(g.owned_box([0, 0, 0])[2], (0.0, 16.0, false));
        for id in 0..g.len() as u32 {
            assert_eq!(g.id(g.coords(id)), id);
        }
    }
}
