//! PFM, 32-bit float RGB, for exact references: a round trip keeps every bit.

use super::{checked_pixels, Image};
use pofvol_bricks::atomic::write_atomic;
use pofvol_bricks::StoreError;
use std::path::Path;

impl Image {
    /// Writes the image as a colour PFM, atomically: exact `f32` RGB, alpha dropped.
    ///
    /// The layout is `"PF\n{w} {h}\n-1.0\n"` then little-endian `f32` RGB triples, bottom row
    /// first, as the format requires (the negative scale marks little-endian).
    pub fn write_pfm(&self, path: &Path) -> Result<(), StoreError> {
        self.checked_dims(path)?;
        write_atomic(path, |out| {
            write!(out, "PF\n{} {}\n-1.0\n", self.width, self.height)?;
            let mut row = Vec::with_capacity(self.width * 12);
            for y in (0..self.height).rev() {
                row.clear();
                for p in &self.pixels[y * self.width..(y + 1) * self.width] {
                    for v in &p[..3] {
                        row.extend_from_slice(&v.to_le_bytes());
                    }
                }
                out.write_all(&row)?;
            }
            Ok(())
        })
    }
}

/// Decodes a whole PFM file held in memory (its magic already checked); errors are the fault
/// alone, without the path.
pub(super) fn read_pfm(bytes: &[u8]) -> Result<Image, String> {
    let channels = if bytes[1] == b'F' { 3 } else { 1 };
    let mut pos = 2;
    let width = header_token(bytes, &mut pos, "width")?;
    let height = header_token(bytes, &mut pos, "height")?;
    let scale = header_token(bytes, &mut pos, "scale")?;
    let parse_dim = |s: &str, what: &str| {
        s.parse::<u64>()
            .map_err(|_| format!("{what} '{s}' is not a whole number"))
    };
    let (width, height) = (parse_dim(&width, "width")?, parse_dim(&height, "height")?);
    let scale = scale
        .parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && *s != 0.0)
        .ok_or_else(|| format!("scale '{scale}' is not a non-zero number"))?;
    let little_endian = scale < 0.0;
    let n = checked_pixels(width, height)?;

    // Exactly one whitespace byte ends the header; the data may start with any byte.
    match bytes.get(pos) {
        Some(c) if c.is_ascii_whitespace() => pos += 1,
        _ => return Err("header ends without the whitespace before the pixel data".into()),
    }
    let needed = n * channels * 4;
    let mut data = &bytes[pos..];
    // Tolerate a CRLF header (a text-mode writer on Windows): the LF would otherwise be taken
    // for the first data byte and the file rejected as one byte too long.
    if data.len() == needed + 1 && bytes[pos - 1] == b'\r' && data[0] == b'\n' {
        data = &data[1..];
    }
    if data.len() < needed {
        return Err(format!(
            "truncated: a {width}x{height} image needs {needed} bytes of pixel data, the file has {}",
            data.len()
        ));
    }
    if data.len() > needed {
        return Err(format!(
            "{} bytes after the pixel data of a {width}x{height} image",
            data.len() - needed
        ));
    }

    let value = |b: &[u8]| {
        let b = [b[0], b[1], b[2], b[3]];
        if little_endian {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    let (w, h) = (width as usize, height as usize);
    let mut pixels = vec![[0.0, 0.0, 0.0, 1.0]; n];
    // The file's first row is the image's bottom row.
    for (file_row, row) in data.chunks_exact(w * channels * 4).enumerate() {
        let y = h - 1 - file_row;
        for (x, px) in row.chunks_exact(channels * 4).enumerate() {
            let out = &mut pixels[y * w + x];
            if channels == 3 {
                *out = [value(&px[0..4]), value(&px[4..8]), value(&px[8..12]), 1.0];
            } else {
                let g = value(px);
                *out = [g, g, g, 1.0];
            }
        }
    }
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}

/// Reads the next whitespace-separated PFM header token at `*pos`, moving `*pos` past it.
fn header_token(bytes: &[u8], pos: &mut usize, what: &str) -> Result<String, String> {
    // A real token is a few characters; the bound keeps an error message about a garbage
    // file from quoting megabytes of it.
    const MAX_TOKEN: usize = 64;
    while bytes.get(*pos).is_some_and(|c| c.is_ascii_whitespace()) {
        *pos += 1;
    }
    let start = *pos;
    while bytes.get(*pos).is_some_and(|c| !c.is_ascii_whitespace()) {
        *pos += 1;
        if *pos - start > MAX_TOKEN {
            return Err(format!("header {what} is not a number (too long)"));
        }
    }
    if start == *pos {
        return Err(format!("header ends before the {what}"));
    }
    Ok(String::from_utf8_lossy(&bytes[start..*pos]).into_owned())
}
