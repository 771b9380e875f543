//! N×N rays per pixel, box-filtered: the brute-force antialiased image, and (with the f64
//! reference) the yardstick a level of detail is measured against — what the screen can
//! show is each pixel's footprint averaged.
//!
//! The frame is rendered with the same camera at N·W × N·H (the same world footprint: the
//! image plane's half-sizes do not depend on the pixel count), so sub-pixel (a, b) of pixel
//! (i, j) is the ray through (i + (a + ½)/N, j + (b + ½)/N), a regular N×N pattern; the
//! N² samples of each pixel are then averaged in linear premultiplied RGBA (alpha
//! included), which is the box filter of the pixel's footprint.

use crate::error::{Error, Result};
use crate::image::Image;
use crate::setting::Setting;
use pofvol_bricks::Wording;

/// The largest N: 16×16 = 256 rays per pixel.
pub const MAX_SUPERSAMPLE: usize = 16;

/// Checks `n` (1 ..= [`MAX_SUPERSAMPLE`]) and that the supersampled image's sides stay within
/// `max_side` pixels; returns the supersampled size. `setting` is the one errors blame.
pub fn supersampled_size(
    setting: Setting,
    n: usize,
    size: (usize, usize),
    max_side: usize,
) -> Result<(usize, usize)> {
    if !(1..=MAX_SUPERSAMPLE).contains(&n) {
        return Err(Error::setting(
            setting,
            format!("{n} is not in 1..={MAX_SUPERSAMPLE}"),
        ));
    }
    let (w, h) = (size.0 * n, size.1 * n);
    if w > max_side || h > max_side {
        return Err(Error::setting(
            setting,
            Wording::from(format!(
                "{n} makes the rendered image {w}x{h}, beyond {max_side} pixels a side; \
                 use a smaller N or "
            ))
            .term(Setting::Size),
        ));
    }
    Ok((w, h))
}

/// The N·W × N·H image `img` box-filtered down to W × H: each pixel the mean of its N×N
/// block (summed in f64, in linear premultiplied RGBA). N = 1 returns the image unchanged.
///
/// Panics if the image's sides are not multiples of `n` (`n` ≥ 1).
pub fn box_filter(img: &Image, n: usize) -> Image {
    assert!(
        n >= 1 && img.width.is_multiple_of(n) && img.height.is_multiple_of(n),
        "a {}x{} image is not {n}x{n} blocks",
        img.width,
        img.height
    );
    if n == 1 {
        return img.clone();
    }
    let (w, h) = (img.width / n, img.height / n);
    let inv = 1.0 / (n * n) as f64;
    let mut out = Image::new(w, h);
    for j in 0..h {
        for i in 0..w {
            let mut sum = [0f64; 4];
            for b in 0..n {
                let row = (j * n + b) * img.width + i * n;
                for p in &img.pixels[row..row + n] {
                    for c in 0..4 {
                        sum[c] += p[c] as f64;
                    }
                }
            }
            out.pixels[j * w + i] = sum.map(|s| (s * inv) as f32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_filter_averages_each_block_and_keeps_n_1() {
        let mut img = Image::new(4, 2);
        for (k, p) in img.pixels.iter_mut().enumerate() {
            *p = [k as f32, 2.0 * k as f32, 0.5, (k % 2) as f32];
        }
        assert_eq!(box_filter(&img, 1), img);
        let f = box_filter(&img, 2);
        assert_eq!((f.width, f.height), (2, 1));
        // Block 0 holds pixels 0, 1, 4, 5; block 1 holds 2, 3, 6, 7.
        assert_eq!(f.pixels[0], [2.5, 5.0, 0.5, 0.5]);
        assert_eq!(f.pixels[1], [4.5, 9.0, 0.5, 0.5]);
    }

    #[test]
    fn supersampled_size_is_checked() {
        assert_eq!(
            supersampled_size(Setting::Supersample, 3, (10, 20), 16384).unwrap(),
            (30, 60)
        );
        assert!(supersampled_size(Setting::Supersample, 0, (10, 20), 16384).is_err());
        assert!(
            supersampled_size(Setting::Supersample, MAX_SUPERSAMPLE + 1, (1, 1), 16384).is_err()
        );
        assert!(supersampled_size(Setting::Supersample, 4, (5000, 10), 16384).is_err());
    }
}
