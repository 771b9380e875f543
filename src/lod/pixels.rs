//! The level whose voxels fit a pixel budget: the coarsest a cut may draw a brick at.

use glam::DVec3;

/// The level whose voxels, `spacing` (level 0's, world) times 2ˡ on their longest axis,
/// span at most `pixels` pixels of `pixel_size` world units: the coarsest such, clamped to
/// the store's `levels`.
pub fn level_for(pixel_size: f64, spacing: DVec3, pixels: f64, levels: usize) -> usize {
    let ratio = pixels * pixel_size / spacing.max_element();
    // NaN (a degenerate camera) or below 2: level 0.
    if ratio.is_nan() || ratio < 2.0 {
        return 0;
    }
    (ratio.log2().floor() as usize).min(levels.saturating_sub(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_for_picks_the_coarsest_voxel_within_the_pixels() {
        let s = DVec3::ONE;
        assert_eq!(level_for(0.5, s, 1.0, 8), 0);
        assert_eq!(level_for(1.99, s, 1.0, 8), 0);
        assert_eq!(level_for(2.0, s, 1.0, 8), 1);
        assert_eq!(level_for(7.9, s, 1.0, 8), 2);
        assert_eq!(level_for(7.9, s, 2.0, 8), 3);
        assert_eq!(level_for(1e9, s, 1.0, 4), 3);
        assert_eq!(level_for(8.0, DVec3::new(1.0, 1.0, 2.0), 1.0, 8), 2);
    }
}
