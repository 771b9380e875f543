//! Where a brick of a level is drawn (its box in level-0 voxel units) and how its sampler
//! reads it (the module note on `lod`).

use pofvol_bricks::{BrickGrid, Store};

/// The box brick `c` of `level` is drawn over, per axis in level-0 voxel units: (lo, hi,
/// hi inclusive). At level 0 it is `BrickGrid::owned_box`.
pub fn drawn_box(store: &Store, level: usize, c: [u32; 3]) -> [(f64, f64, bool); 3] {
    let g0 = store.grid();
    let counts = store.level_grid(level).counts;
    let edge = g0.brick as f64 * (1u64 << level) as f64;
    [0, 1, 2].map(|a| {
        let lo = c[a] as f64 * edge;
        let last = c[a] + 1 == counts[a];
        let hi = if last {
            (g0.dims[a] - 1) as f64
        } else {
            lo + edge
        };
        (lo, hi, last)
    })
}

/// How a sampler reads brick `c` of `level`: the stored index of level-0 voxel-unit position
/// p is p·scale − base (`Sampler::base`); returns (base, scale). Level l's voxel i lies at
/// level-0 position 2ˡ·i + (2ˡ − 1)/2 (`Placement`), and the brick's stored voxel 0 is the
/// level's voxel c·B − apron. Level 0: scale 1, base c·B − apron, as without levels.
pub fn sampler_transform(grid: &BrickGrid, level: usize, c: [u32; 3]) -> ([f32; 3], f32) {
    let f = (1u64 << level) as f64;
    let o = grid.origin(c);
    let shift = (f - 1.0) / (2.0 * f);
    let base = [0, 1, 2].map(|a| (shift + o[a] as f64 - grid.apron as f64) as f32);
    (base, (1.0 / f) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampler_transform_reads_each_level_where_its_voxels_lie() {
        let g = BrickGrid::new([64, 64, 64], 16, 1);
        // Level 0: the identity shifted by the brick's origin less the apron.
        assert_eq!(
            sampler_transform(&g, 0, [1, 0, 2]),
            ([15.0, -1.0, 31.0], 1.0)
        );
        // Level 2: voxel i at 4i + 1.5; brick 1 stores voxel 16 − 1 = 15 at index 0.
        let (base, scale) = sampler_transform(&g, 2, [1, 0, 0]);
        assert_eq!(scale, 0.25);
        let p = 4.0 * 15.0 + 1.5; // level-2 voxel 15's level-0 position
        assert_eq!(p * scale - base[0], 0.0);
        assert_eq!((4.0 * 16.0 + 1.5) * scale - base[0], 1.0);
    }
}
