//! Front-to-back compositing of one pixel: its accumulator and the compositing step.

/// Transmittance below which a ray stops: its remaining contribution is < 1/256 per channel.
pub const TERMINATE_BELOW: f32 = 1.0 / 256.0;

/// A pixel being composited front to back: premultiplied colour and transmittance.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct PixelAcc {
    /// Premultiplied linear RGB so far.
    pub rgb: [f32; 3],
    /// Transmittance so far (1 − opacity).
    pub t: f32,
}

// SAFETY: repr(C), four f32s: no padding, every bit pattern valid.
unsafe impl bytemuck::Zeroable for PixelAcc {}
// SAFETY: as above.
unsafe impl bytemuck::Pod for PixelAcc {}

impl Default for PixelAcc {
    fn default() -> PixelAcc {
        PixelAcc {
            rgb: [0.0; 3],
            t: 1.0,
        }
    }
}

impl PixelAcc {
    /// Whether the ray has stopped (early termination).
    #[inline]
    pub fn done(&self) -> bool {
        self.t < TERMINATE_BELOW
    }
}

/// Composites one shaded sample: colour scaled by `factor`, plus a white highlight `spec`
/// weighted by the sample's opacity.
#[inline(always)]
pub fn composite_shaded(acc: &mut PixelAcc, e: [f32; 4], factor: f32, spec: f32) {
    let hl = (1.0 - e[0]) * spec;
    acc.rgb[0] += acc.t * (e[1] * factor + hl);
    acc.rgb[1] += acc.t * (e[2] * factor + hl);
    acc.rgb[2] += acc.t * (e[3] * factor + hl);
    acc.t *= e[0];
}

/// Composites one sample, given as (transmittance, premultiplied r, g, b).
#[inline(always)]
pub fn composite(acc: &mut PixelAcc, e: [f32; 4]) {
    acc.rgb[0] += acc.t * e[1];
    acc.rgb[1] += acc.t * e[2];
    acc.rgb[2] += acc.t * e[3];
    acc.t *= e[0];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compositing_matches_the_closed_form() {
        // n samples of constant σ: T = exp(−nσΔ), colour = c·(1 − T).
        let mut acc = PixelAcc::default();
        let trans = (-0.3f32 * 0.1).exp();
        for _ in 0..100 {
            composite(
                &mut acc,
                [trans, (1.0 - trans) * 0.5, (1.0 - trans) * 0.25, 0.0],
            );
        }
        let t = (-0.3f64 * 0.1 * 100.0).exp();
        assert!((acc.t as f64 - t).abs() < 1e-5);
        assert!((acc.rgb[0] as f64 - 0.5 * (1.0 - t)).abs() < 1e-5);
    }
}
