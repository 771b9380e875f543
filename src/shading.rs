//! Gradient shading with a headlight.

use crate::gradient::GradientFilter;
use glam::DVec3;

/// Gradient shading with a headlight (`--shade`): colour × (ambient + diffuse·|n·l|) +
/// specular·|n·l|^power, n the normalised gradient (world units: the trilinear
/// interpolant's, or the central-difference one of [`crate::gradient`]), l the direction to
/// the eye. Off by default: then images depend only on the TF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Ambient weight; 0.3.
    pub ambient: f32,
    /// Diffuse weight; 0.7.
    pub diffuse: f32,
    /// Specular weight (white); 0.2.
    pub specular: f32,
    /// Specular power; 10 (VTK's default).
    pub power: i32,
    /// 1 / spacing, to turn voxel-unit gradients into world units.
    pub inv_spacing: [f32; 3],
    /// Spacing, to turn voxel-unit ray steps into world directions.
    pub spacing: [f32; 3],
    /// The gradient filter; `Cell` (see [`GradientFilter::for_apron`]).
    pub filter: GradientFilter,
}

impl Shading {
    /// The default lighting for a volume of `spacing`.
    pub fn new(spacing: DVec3) -> Shading {
        Shading {
            ambient: 0.3,
            diffuse: 0.7,
            specular: 0.2,
            power: 10,
            inv_spacing: [
                (1.0 / spacing.x) as f32,
                (1.0 / spacing.y) as f32,
                (1.0 / spacing.z) as f32,
            ],
            spacing: [spacing.x as f32, spacing.y as f32, spacing.z as f32],
            filter: GradientFilter::Cell,
        }
    }

    /// This lighting with gradient `filter`.
    pub fn with_filter(self, filter: GradientFilter) -> Shading {
        Shading { filter, ..self }
    }

    /// (colour factor, specular term) for voxel-unit gradient `g` and unit light `l`.
    #[inline(always)]
    pub fn light(&self, g: [f32; 3], l: [f32; 3]) -> (f32, f32) {
        let n = [
            g[0] * self.inv_spacing[0],
            g[1] * self.inv_spacing[1],
            g[2] * self.inv_spacing[2],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len < 1e-12 {
            // No surface: ambient + diffuse, as if lit head-on, without highlight.
            return (self.ambient + self.diffuse, 0.0);
        }
        let ndl = ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len)
            .abs()
            .min(1.0);
        // Repeated multiplication, exactly as the SIMD caster does it.
        let mut p = 1f32;
        for _ in 0..self.power {
            p *= ndl;
        }
        (self.ambient + self.diffuse * ndl, self.specular * p)
    }
}
