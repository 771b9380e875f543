//! Float RGBA images: what the renderer produces, and how they go to and come from disk
//! (`png_file`, `pfm_file`) and compare (`metrics`).
//!
//! Two formats, chosen for two jobs:
//!
//! * PNG, 8-bit RGB, for looking at. Values are written as they are (linear, no transfer
//!   curve, no gamma chunk), so that reading a PNG back gives the values that were written
//!   within half a step, and reference images compare without a colour-space guess.
//! * PFM, 32-bit float RGB, for exact references: a PFM round trip keeps every bit.
//!
//! Reading accepts either format, told apart by the file's first bytes rather than its name,
//! and treats every input as untrusted: a malformed file is an error naming the file and the
//! fault, never a panic, and no buffer is sized from a header before the header has been
//! checked against the file's length.

mod metrics;
mod pfm_file;
mod png_file;

pub use metrics::{compare, Comparison, PSNR_CAP};
use pfm_file::read_pfm;
use png_file::{read_png, PNG_MAGIC};
use pofvol_bricks::StoreError;
use std::path::Path;

/// The most pixels an image read from disk may have (2^28, 4 GiB of `[f32; 4]`).
///
/// Bigger than any image this renderer makes, small enough that a header claiming more is
/// refused before anything is allocated for it.
pub const MAX_PIXELS: u64 = 1 << 28;

/// The default PNG background: opaque black (the contract's "over black").
pub const OPAQUE_BLACK: [f32; 4] = [0.0, 0.0, 0.0, 1.0];

/// A float RGBA image: linear, premultiplied colour, alpha = accumulated opacity; top row first.
///
/// `pixels` holds `width * height` entries, row by row; the functions that write or compare
/// images check this, since the fields are public.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Pixels per row.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
    /// `[r, g, b, a]` per pixel, top row first, each row left to right.
    pub pixels: Vec<[f32; 4]>,
}

impl Image {
    /// An image of `width` by `height` pixels, all zeros (black, transparent).
    ///
    /// Panics if `width * height` overflows `usize`, like any allocation that large would.
    pub fn new(width: usize, height: usize) -> Image {
        let n = width
            .checked_mul(height)
            .expect("image size overflows usize");
        Image {
            width,
            height,
            pixels: vec![[0.0; 4]; n],
        }
    }

    /// Whether every channel of every pixel is finite (a NaN or ∞ is a numerical fault).
    pub fn all_finite(&self) -> bool {
        self.pixels.iter().flatten().all(|c| c.is_finite())
    }

    /// The pixel at column `x`, row `y` (row 0 is the top).
    ///
    /// Panics if `x` or `y` is outside the image: checking `x` separately matters, since an
    /// `x` past the row's end would otherwise silently read the next row.
    pub fn get(&self, x: usize, y: usize) -> [f32; 4] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside a {}x{} image",
            self.width,
            self.height
        );
        self.pixels[y * self.width + x]
    }

    /// Reads a PNG or PFM image, telling them apart by the file's first bytes, not its name.
    ///
    /// * PNG: 1- to 16-bit grey, grey + alpha, RGB, RGBA or palette. A sample of bit depth `d`
    ///   reads as `value / (2^d - 1)`, so an 8-bit value reads as `value / 255`; grey fills all
    ///   three channels. Alpha in the file is ignored, gamma and colour chunks too.
    /// * PFM: `PF` (RGB) or `Pf` (grey), either byte order as the sign of the scale says
    ///   (negative: little-endian). Values are taken as stored, the scale's magnitude ignored.
    ///
    /// The result is opaque (alpha 1.0 everywhere): the file holds a finished picture, not
    /// accumulated opacity. A malformed, truncated or oversized file (more than [`MAX_PIXELS`])
    /// is an error naming the file and the fault.
    pub fn read(path: &Path) -> Result<Image, StoreError> {
        let bytes = std::fs::read(path).map_err(|e| StoreError::io(path, "cannot read", e))?;
        if bytes.starts_with(PNG_MAGIC) {
            read_png(&bytes).map_err(|m| StoreError::new(path, format!("invalid PNG: {m}")))
        } else if bytes.len() >= 3
            && bytes[0] == b'P'
            && matches!(bytes[1], b'F' | b'f')
            && bytes[2].is_ascii_whitespace()
        {
            read_pfm(&bytes).map_err(|m| StoreError::new(path, format!("invalid PFM: {m}")))
        } else {
            Err(StoreError::new(
                path,
                "not a PNG or PFM image (unrecognised first bytes)",
            ))
        }
    }

    /// Checks the image can be written: non-empty, pixel count matching the size, and a size
    /// both formats can hold. Returns the size as PNG wants it.
    fn checked_dims(&self, path: &Path) -> Result<(u32, u32), StoreError> {
        // Neither format can hold an empty image; refusing here beats writing a PFM that
        // `read` then rejects.
        if self.width == 0 || self.height == 0 {
            return Err(StoreError::new(
                path,
                format!("cannot write an empty {}x{} image", self.width, self.height),
            ));
        }
        if self.width.checked_mul(self.height) != Some(self.pixels.len()) {
            return Err(StoreError::new(
                path,
                format!(
                    "cannot write: a {}x{} image holds {} pixels",
                    self.width,
                    self.height,
                    self.pixels.len()
                ),
            ));
        }
        match (u32::try_from(self.width), u32::try_from(self.height)) {
            (Ok(w), Ok(h)) => Ok((w, h)),
            _ => Err(StoreError::new(
                path,
                format!("cannot write a {}x{} image", self.width, self.height),
            )),
        }
    }
}

/// Checks that a `width` x `height` image is within [`MAX_PIXELS`]; returns the pixel count.
pub(super) fn checked_pixels(width: u64, height: u64) -> Result<usize, String> {
    if width == 0 || height == 0 {
        return Err(format!("empty {width}x{height} image"));
    }
    match width.checked_mul(height) {
        Some(n) if n <= MAX_PIXELS => Ok(n as usize),
        _ => Err(format!(
            "{width}x{height} image is larger than the limit of {MAX_PIXELS} pixels"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// A small image whose every pixel differs, so that flips and transpositions show.
    fn gradient(width: usize, height: usize) -> Image {
        let mut img = Image::new(width, height);
        for y in 0..height {
            for x in 0..width {
                let i = (y * width + x) as f32;
                img.pixels[y * width + x] = [i / 20.0, x as f32 * 0.1, y as f32 * 0.3, 0.5];
            }
        }
        img
    }

    fn write_bytes(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    /// A PFM file built by hand, for the reader's side of the format.
    fn pfm_bytes(magic: &str, w: usize, h: usize, scale: &str, values: &[f32]) -> Vec<u8> {
        let mut out = format!("{magic}\n{w} {h}\n{scale}\n").into_bytes();
        for v in values {
            if scale.starts_with('-') {
                out.extend_from_slice(&v.to_le_bytes());
            } else {
                out.extend_from_slice(&v.to_be_bytes());
            }
        }
        out
    }

    #[test]
    fn new_is_black_and_transparent() {
        let img = Image::new(3, 2);
        assert_eq!(img.pixels.len(), 6);
        assert!(img.pixels.iter().all(|p| *p == [0.0; 4]));
    }

    #[test]
    fn get_is_row_major_top_first() {
        let img = gradient(4, 3);
        assert_eq!(img.get(1, 2), img.pixels[2 * 4 + 1]);
    }

    #[test]
    #[should_panic(expected = "outside")]
    fn get_refuses_x_past_the_row() {
        gradient(4, 3).get(4, 0);
    }

    #[test]
    fn pfm_round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("img.pfm");
        let mut img = gradient(5, 3);
        // Values 8 bits would lose: negative, tiny, subnormal, huge.
        img.pixels[0] = [-3.5, 1e-30, f32::from_bits(1), 1.0];
        img.pixels[14] = [f32::MAX, 0.1, 123456.78, 1.0];
        img.write_pfm(&path).unwrap();
        let back = Image::read(&path).unwrap();
        assert_eq!((back.width, back.height), (5, 3));
        for (p, q) in img.pixels.iter().zip(&back.pixels) {
            for c in 0..3 {
                assert_eq!(p[c].to_bits(), q[c].to_bits());
            }
            assert_eq!(q[3], 1.0, "read images are opaque");
        }
    }

    #[test]
    fn pfm_is_written_bottom_row_first() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("img.pfm");
        // 2x2, every pixel different, so a flip in either axis shows.
        let mut img = Image::new(2, 2);
        img.pixels = vec![
            [1.0, 2.0, 3.0, 1.0],
            [4.0, 5.0, 6.0, 1.0],
            [7.0, 8.0, 9.0, 1.0],
            [10.0, 11.0, 12.0, 1.0],
        ];
        img.write_pfm(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let header = b"PF\n2 2\n-1.0\n";
        assert_eq!(&bytes[..header.len()], header);
        let values: Vec<f32> = bytes[header.len()..]
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let expected = [
            7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0,
        ];
        assert_eq!(values, expected);
    }

    #[test]
    fn pfm_big_endian_and_grey_are_read() {
        let dir = tempfile::tempdir().unwrap();
        // Big-endian colour (positive scale), 1x2: bottom row first in the file.
        let path = write_bytes(
            &dir,
            "be.pfm",
            &pfm_bytes("PF", 1, 2, "1.0", &[0.25, 0.5, 0.75, 1.0, 2.0, 3.0]),
        );
        let img = Image::read(&path).unwrap();
        assert_eq!(img.get(0, 0), [1.0, 2.0, 3.0, 1.0]);
        assert_eq!(img.get(0, 1), [0.25, 0.5, 0.75, 1.0]);

        let path = write_bytes(&dir, "grey.pfm", &pfm_bytes("Pf", 2, 1, "-1", &[0.5, 2.0]));
        let img = Image::read(&path).unwrap();
        assert_eq!(img.pixels, vec![[0.5, 0.5, 0.5, 1.0], [2.0, 2.0, 2.0, 1.0]]);
    }

    #[test]
    fn png_round_trip_within_half_a_level() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("img.png");
        let mut img = gradient(7, 5);
        for p in &mut img.pixels {
            for v in &mut p[..3] {
                *v = v.fract();
            }
        }
        img.write_png(&path).unwrap();
        let back = Image::read(&path).unwrap();
        assert_eq!((back.width, back.height), (7, 5));
        for (p, q) in img.pixels.iter().zip(&back.pixels) {
            for c in 0..3 {
                assert!((p[c] - q[c]).abs() <= 0.5 / 255.0 + 1e-6, "{p:?} vs {q:?}");
            }
            assert_eq!(q[3], 1.0);
        }
    }

    #[test]
    fn png_clamps_out_of_range_values() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("img.png");
        let mut img = Image::new(2, 1);
        img.pixels = vec![[-0.5, 1.5, 100.0, 1.0], [f32::NAN, f32::INFINITY, 0.5, 0.0]];
        img.write_png(&path).unwrap();
        let back = Image::read(&path).unwrap();
        assert_eq!(back.pixels[0], [0.0, 1.0, 1.0, 1.0]);
        assert_eq!(back.pixels[1], [0.0, 1.0, 128.0 / 255.0, 1.0]);
    }

    #[test]
    fn png_16_bit_grey_alpha_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g16.png");
        let mut file = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut file, 2, 1);
            enc.set_color(png::ColorType::GrayscaleAlpha);
            enc.set_depth(png::BitDepth::Sixteen);
            let mut w = enc.write_header().unwrap();
            // Grey 65535 then 0, alpha 0 on the first: alpha must not matter.
            w.write_image_data(&[0xff, 0xff, 0, 0, 0, 0, 0xff, 0xff])
                .unwrap();
        }
        std::fs::write(&path, &file).unwrap();
        let img = Image::read(&path).unwrap();
        assert_eq!(img.pixels, vec![[1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 1.0]]);
    }

    #[test]
    fn format_is_told_by_content_not_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("actually-a-pfm.png");
        let img = gradient(3, 2);
        img.write_pfm(&path).unwrap();
        assert_eq!(Image::read(&path).unwrap().pixels[4][0], img.pixels[4][0]);
    }

    #[test]
    fn malformed_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let good = pfm_bytes("PF", 3, 2, "-1.0", &[0.5; 18]);
        let mut png_file = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut png_file, 64, 64);
            enc.set_color(png::ColorType::Rgb);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[7u8; 64 * 64 * 3]).unwrap();
        }
        let cases: Vec<(&str, Vec<u8>, &str)> = vec![
            (
                "garbage.pfm",
                b"hello, world\n".to_vec(),
                "not a PNG or PFM",
            ),
            ("empty.png", Vec::new(), "not a PNG or PFM"),
            (
                "truncated.pfm",
                good[..good.len() - 5].to_vec(),
                "truncated",
            ),
            (
                "long.pfm",
                [&good[..], b"xx"].concat(),
                "after the pixel data",
            ),
            ("header.pfm", b"PF\n3".to_vec(), "before the height"),
            ("words.pfm", b"PF\nthree 2\n-1\n".to_vec(), "width"),
            ("zero-scale.pfm", b"PF\n1 1\n0\n\0\0\0\0".to_vec(), "scale"),
            ("empty-image.pfm", b"PF\n0 1\n-1\n".to_vec(), "empty"),
            // Would be 2^40 pixels: refused from the header, nothing allocated.
            ("huge.pfm", b"PF\n1048576 1048576\n-1\n".to_vec(), "limit"),
            (
                "huge-fits-u64.pfm",
                b"PF\n18446744073709551615 2\n-1\n".to_vec(),
                "limit",
            ),
            (
                "truncated.png",
                png_file[..png_file.len() / 2].to_vec(),
                "invalid PNG",
            ),
            ("sig-only.png", PNG_MAGIC.to_vec(), "invalid PNG"),
        ];
        for (name, bytes, fault) in cases {
            let path = write_bytes(&dir, name, &bytes);
            let err = Image::read(&path).expect_err(name);
            assert_eq!(err.path, path);
            let shown = err.to_string();
            assert!(shown.contains(name), "{shown}");
            assert!(shown.contains(fault), "{name}: {shown}");
        }
        let missing = dir.path().join("missing.pfm");
        assert!(Image::read(&missing)
            .unwrap_err()
            .to_string()
            .contains("cannot read"));
    }

    #[test]
    fn png_header_claiming_more_than_the_file_holds_is_refused() {
        // A valid 1x1 PNG with its IHDR rewritten to 16384x16384 (and the CRC fixed): the
        // decoder would otherwise size a 768 MiB buffer from it.
        let mut file = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut file, 1, 1);
            enc.set_color(png::ColorType::Rgb);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[1, 2, 3]).unwrap();
        }
        // IHDR data starts after the signature (8), length (4) and type (4).
        file[16..20].copy_from_slice(&16384u32.to_be_bytes());
        file[20..24].copy_from_slice(&16384u32.to_be_bytes());
        let crc = crc32(&file[12..29]);
        file[29..33].copy_from_slice(&crc.to_be_bytes());
        let dir = tempfile::tempdir().unwrap();
        let path = write_bytes(&dir, "forged.png", &file);
        let err = Image::read(&path).unwrap_err();
        assert!(err.to_string().contains("more than the file"), "{err}");
    }

    /// The CRC-32 PNG chunks carry, bit by bit: tests only need it for one chunk.
    fn crc32(data: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in data {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    #[test]
    fn writing_an_empty_or_inconsistent_image_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.pfm");
        assert!(Image::new(0, 3).write_pfm(&path).is_err());
        assert!(Image::new(3, 0).write_png(&path).is_err());
        let mut img = Image::new(2, 2);
        img.pixels.pop();
        assert!(img
            .write_pfm(&path)
            .unwrap_err()
            .to_string()
            .contains("holds 3"));
        assert!(!path.exists());
    }

    #[test]
    fn compare_identical_images() {
        let img = gradient(4, 3);
        let c = compare(&img, &img.clone()).unwrap();
        assert_eq!(c.rmse, 0.0);
        assert_eq!(c.psnr, PSNR_CAP);
        assert_eq!(c.max_abs, 0.0);
        assert_eq!(c.pixels_off, 0);
        assert_eq!(c.pixels, 12);
        // The cap is what keeps the JSON valid.
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.contains("\"psnr\":999.0"), "{json}");
    }

    #[test]
    fn compare_known_difference() {
        let a = Image::new(2, 2);
        let mut b = Image::new(2, 2);
        b.pixels[1] = [0.5, 0.0, 0.0, 0.7]; // alpha differences are ignored
        b.pixels[2] = [0.0, 0.0, 1.0 / 255.0, 1.0]; // one level: not "off"
        b.pixels[3] = [0.0, 0.0, 0.0, 1.0]; // alpha only
        let c = compare(&a, &b).unwrap();
        let d = 1.0 / 255.0f32;
        let sum_sq = 0.25 + f64::from(d) * f64::from(d);
        let rmse = (sum_sq / 12.0).sqrt();
        assert!((c.rmse - rmse).abs() < 1e-12, "{c:?}");
        assert!((c.rmse - 0.144_3).abs() < 1e-4, "{c:?}");
        assert!((c.psnr - 20.0 * (1.0 / rmse).log10()).abs() < 1e-9, "{c:?}");
        assert!((c.psnr - 16.81).abs() < 0.01, "{c:?}");
        assert_eq!(c.max_abs, 0.5);
        assert_eq!(c.pixels_off, 1);
        assert_eq!(c.pixels, 4);
    }

    #[test]
    fn compare_two_png_levels_apart_counts_off() {
        let a = Image::new(1, 1);
        let mut b = Image::new(1, 1);
        b.pixels[0][1] = 2.0 / 255.0;
        assert_eq!(compare(&a, &b).unwrap().pixels_off, 1);
    }

    #[test]
    fn compare_does_not_hide_nan() {
        let a = Image::new(2, 1);
        let mut b = Image::new(2, 1);
        b.pixels[0][0] = f32::NAN;
        let c = compare(&a, &b).unwrap();
        assert!(c.rmse.is_nan() && c.psnr.is_nan() && c.max_abs.is_nan());
        assert_eq!(c.pixels_off, 1);
    }

    #[test]
    fn compare_refuses_different_sizes() {
        let err = compare(&Image::new(4, 3), &Image::new(3, 4)).unwrap_err();
        assert!(err.contains("4x3") && err.contains("3x4"), "{err}");
    }
}
