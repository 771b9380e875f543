//! How far apart two images are: RMSE, PSNR, the largest difference, pixels off.

use super::Image;

/// The PSNR reported for identical images, and the most ever reported.
///
/// Identical images have an infinite PSNR, which JSON cannot hold; capping it keeps the
/// `compare` output valid JSON, and no real difference comes near it (999 dB is an RMSE of
/// 1e-50, far below `f32` resolution).
pub const PSNR_CAP: f64 = 999.0;

/// Differences of two images' RGB (alpha ignored), as the CLI's `compare` prints them.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Comparison {
    /// Root mean square difference over all RGB channel values.
    pub rmse: f64,
    /// Peak signal-to-noise ratio in dB for a peak of 1.0: `20 log10(1 / rmse)`, at most
    /// [`PSNR_CAP`] (which identical images get).
    pub psnr: f64,
    /// The largest absolute difference of any one channel value.
    pub max_abs: f64,
    /// Pixels with any channel differing by more than 1/255 (one 8-bit level).
    pub pixels_off: u64,
    /// Pixels compared: the pixel count of either image.
    pub pixels: u64,
}

/// Compares the RGB of two images of the same size; alpha is ignored.
///
/// RMSE is over all RGB channel values; PSNR is `20 log10(1 / rmse)` (peak 1.0), capped at
/// [`PSNR_CAP`] so that identical images give a finite number; `max_abs` is over channels;
/// `pixels_off` counts pixels where any channel differs by more than 1/255. Empty images
/// compare as identical. A NaN in either image makes the statistics NaN (and counts its
/// pixel as off) rather than hiding it. Fails if the sizes differ, naming both.
pub fn compare(a: &Image, b: &Image) -> Result<Comparison, String> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(format!(
            "image sizes differ: {}x{} vs {}x{}",
            a.width, a.height, b.width, b.height
        ));
    }
    for img in [a, b] {
        if img.width.checked_mul(img.height) != Some(img.pixels.len()) {
            return Err(format!(
                "a {}x{} image holds {} pixels",
                img.width,
                img.height,
                img.pixels.len()
            ));
        }
    }
    // Slightly above one level, so that two 8-bit images one level apart (whose f32 values
    // differ by 1/255 give or take rounding) do not count as off.
    let threshold = 1.0 / 255.0 + 1e-6;
    let mut sum_sq = 0.0f64;
    let mut max_abs = 0.0f64;
    let mut pixels_off = 0u64;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        let mut off = false;
        for c in 0..3 {
            let d = (f64::from(p[c]) - f64::from(q[c])).abs();
            sum_sq += d * d;
            // `f64::max` drops NaN; keep it, so a broken image cannot look like a match.
            max_abs = if d.is_nan() || max_abs.is_nan() {
                f64::NAN
            } else {
                max_abs.max(d)
            };
            off |= d > threshold || d.is_nan();
        }
        pixels_off += u64::from(off);
    }
    let pixels = a.pixels.len() as u64;
    let rmse = if pixels == 0 {
        0.0
    } else {
        (sum_sq / (3 * pixels) as f64).sqrt()
    };
    // `f64::min` would turn a NaN into the cap, reporting a broken image as identical.
    let psnr = if rmse.is_nan() {
        f64::NAN
    } else {
        (20.0 * (1.0 / rmse).log10()).min(PSNR_CAP)
    };
    Ok(Comparison {
        rmse,
        psnr,
        max_abs,
        pixels_off,
        pixels,
    })
}
