//! PNG, 8-bit, for looking at: written as the values are (linear, no gamma chunk), read
//! from any PNG kind, untrusted (sizes checked against the file before anything is sized).

use super::{checked_pixels, Image, MAX_PIXELS, OPAQUE_BLACK};
use pofvol_bricks::atomic::write_atomic;
use pofvol_bricks::StoreError;
use std::io;
use std::path::Path;

/// The PNG file signature.
pub(super) const PNG_MAGIC: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// The most a deflate stream can expand: a 258-byte match coded in 2 bits.
///
/// Bounds how much pixel data a PNG of a given length can really hold, so that a header
/// claiming a huge image in a small (truncated or forged) file is refused before allocation.
const DEFLATE_MAX_RATIO: u64 = 1032;

impl Image {
    /// Writes the image as an 8-bit RGB PNG, atomically: the image over black, which is
    /// [`Image::write_png_over`] with [`OPAQUE_BLACK`].
    pub fn write_png(&self, path: &Path) -> Result<(), StoreError> {
        self.write_png_over(path, OPAQUE_BLACK)
    }

    /// Writes the image composited over `background` (linear RGBA, straight, each in [0, 1])
    /// as an 8-bit PNG, atomically.
    ///
    /// The colour is premultiplied, so over an opaque background B the result is
    /// c + (1 − α)·B, written as RGB (over black: the colour itself). With a background alpha
    /// A < 1 the result is the premultiplied c + (1 − α)·A·B with alpha α + (1 − α)·A,
    /// written as RGBA with straight colour (divided by that alpha); A = 0 gives the image's
    /// own alpha, transparent where no ray met anything. Each channel is clamped to [0, 1] and
    /// rounded to the nearest of the 256 levels; NaN becomes 0. No gamma is applied (see the
    /// module notes).
    pub fn write_png_over(&self, path: &Path, background: [f32; 4]) -> Result<(), StoreError> {
        let (w, h) = self.checked_dims(path)?;
        let [br, bg, bb, ba] = background;
        let opaque = ba >= 1.0;
        let mut data = Vec::with_capacity(self.pixels.len() * if opaque { 3 } else { 4 });
        for p in &self.pixels {
            let t = 1.0 - p[3].clamp(0.0, 1.0);
            let rgb = [p[0] + t * ba * br, p[1] + t * ba * bg, p[2] + t * ba * bb];
            if opaque {
                data.extend(rgb.iter().map(|&v| to_u8(v)));
            } else {
                let alpha = p[3].clamp(0.0, 1.0) + t * ba;
                let inv = if alpha > 0.0 { 1.0 / alpha } else { 0.0 };
                data.extend(rgb.iter().map(|&v| to_u8(v * inv)));
                data.push(to_u8(alpha));
            }
        }
        write_atomic(path, |out| {
            let mut encoder = png::Encoder::new(out, w, h);
            encoder.set_color(if opaque {
                png::ColorType::Rgb
            } else {
                png::ColorType::Rgba
            });
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().map_err(png_to_io)?;
            writer.write_image_data(&data).map_err(png_to_io)?;
            writer.finish().map_err(png_to_io)
        })
    }

    /// The 8-bit RGB bytes the PNG holds, row by row from the top: each channel clamped to
    /// [0, 1] and rounded to the nearest of 256 levels, NaN as 0, alpha dropped.
    pub fn rgb8(&self) -> Vec<u8> {
        let mut data = Vec::with_capacity(self.pixels.len() * 3);
        for p in &self.pixels {
            data.extend(p[..3].iter().map(|&v| to_u8(v)));
        }
        data
    }
}

/// One channel as an 8-bit level: clamped to [0, 1], rounded to nearest.
fn to_u8(v: f32) -> u8 {
    // `as` saturates and maps NaN to 0, so NaN needs no special case.
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Turns a PNG encoder error into the I/O error `write_atomic` expects, keeping a real I/O
/// error as it is so that its kind survives.
fn png_to_io(e: png::EncodingError) -> io::Error {
    match e {
        png::EncodingError::IoError(e) => e,
        other => io::Error::other(other.to_string()),
    }
}

/// Decodes a whole PNG file held in memory; errors are the fault alone, without the path.
pub(super) fn read_png(bytes: &[u8]) -> Result<Image, String> {
    // The decoder's own limit covers its chunk and row buffers (not the frame, which is
    // checked below). Chunk buffers only grow with data really present; the default 64 MiB
    // would refuse a row of a wide but accepted image, so allow one of the widest.
    let limits = png::Limits {
        bytes: MAX_PIXELS as usize * 8,
    };
    let mut decoder = png::Decoder::new_with_limits(bytes, limits);
    // Text and ICC chunks are ignored anyway; skipping them avoids inflating their
    // compressed payloads for nothing.
    decoder.set_ignore_text_chunk(true);
    decoder.set_ignore_iccp_chunk(true);
    // EXPAND turns palettes into RGB and sub-byte grey into 8-bit levels scaled to full range;
    // 16-bit samples stay 16-bit so that no precision is lost.
    decoder.set_transformations(png::Transformations::EXPAND);

    let header = decoder.read_header_info().map_err(|e| e.to_string())?;
    let (width, height) = (header.width, header.height);
    let n = checked_pixels(width.into(), height.into())?;
    // The size of the (filtered, uncompressed) pixel data the header promises, without
    // interlacing, which only adds to it: more than the file could inflate to means the file
    // is truncated or lying, and is refused before the frame buffer is allocated.
    let bits = u64::from(header.color_type.samples() as u8) * u64::from(header.bit_depth as u8);
    let row_bytes = 1 + (u64::from(width) * bits).div_ceil(8);
    let promised = row_bytes * u64::from(height);
    if promised > (bytes.len() as u64).saturating_mul(DEFLATE_MAX_RATIO) {
        return Err(format!(
            "header claims a {width}x{height} image, more than the file's {} bytes can hold",
            bytes.len()
        ));
    }

    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let channels = frame.color_type.samples();
    let sixteen = match frame.bit_depth {
        png::BitDepth::Eight => false,
        png::BitDepth::Sixteen => true,
        // EXPAND promises 8 or 16 bits; anything else would be a decoder change to report
        // rather than misread.
        d => return Err(format!("unexpected decoded bit depth {d:?}")),
    };
    let sample_bytes = if sixteen { 2 } else { 1 };
    let (w, h) = (width as usize, height as usize);
    if frame.width as usize != w
        || frame.height as usize != h
        || frame.line_size < w * channels * sample_bytes
        || buf.len() < frame.line_size * h
    {
        return Err("decoded frame does not match the header".into());
    }

    let mut pixels = Vec::with_capacity(n);
    for row in buf.chunks_exact(frame.line_size).take(h) {
        for px in row[..w * channels * sample_bytes].chunks_exact(channels * sample_bytes) {
            let sample = |i: usize| -> f32 {
                if sixteen {
                    f32::from(u16::from_be_bytes([px[2 * i], px[2 * i + 1]])) / 65535.0
                } else {
                    f32::from(px[i]) / 255.0
                }
            };
            // Grey (with or without alpha) has one colour sample; RGB(A) has three. Alpha, the
            // last sample when present, is ignored.
            let rgb = if channels < 3 {
                let g = sample(0);
                [g, g, g]
            } else {
                [sample(0), sample(1), sample(2)]
            };
            pixels.push([rgb[0], rgb[1], rgb[2], 1.0]);
        }
    }
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}
