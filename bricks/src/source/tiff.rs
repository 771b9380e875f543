//! TIFF volumes: a folder of 2-D slices (one per Z, in natural name order) or one multi-page
//! (or BigTIFF) file (one page per Z), read through the `tiff` crate.
//!
//! Grayscale only: 8/16-bit unsigned, 16-bit signed and 32-bit float samples, in strips or
//! tiles, with any compression the crate decodes (none, deflate, LZW, PackBits, zstd). Every
//! slice must agree with the first in size and sample type; the first that does not is named.
//! Spacing comes from an ImageJ or tifffile description (`spacing` for Z, the resolution for
//! X and Y) when the file has one, else it is 1, 1, 1 (and `--spacing` overrides either).

use super::{validate_info, SourceInfo, VolumeSource};
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use std::cmp::Ordering;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use tiff::decoder::{Decoder, Limits};
use tiff::tags::Tag;
use tiff::ColorType;

/// Largest slice decoded, in bytes (a 32k × 16k 16-bit slice): larger declared sizes are
/// refused before anything is allocated.
const MAX_SLICE_BYTES: u64 = 1 << 30;

/// Most pages or files accepted in one volume; a page chain longer than this is lying.
const MAX_SLICES: u64 = 1 << 20;

type TiffDecoder = Decoder<BufReader<File>>;

/// Where the slices come from.
enum Slices {
    /// One file per slice, in Z order; `next` is the next to read.
    Folder { files: Vec<PathBuf>, next: usize },
    /// One page per slice; `decoder` stands on page `next` (unless all were read).
    Pages {
        path: PathBuf,
        decoder: Box<TiffDecoder>,
        next: u64,
    },
}

/// A TIFF stack, streamed slice by slice.
pub(crate) struct TiffSource {
    info: SourceInfo,
    slices: Slices,
}

/// What one page says about itself.
#[derive(Clone, Copy, PartialEq, Debug)]
struct PageShape {
    width: u32,
    height: u32,
    dtype: Dtype,
}

impl TiffSource {
    /// Opens a folder of slices (`path` is a directory) or a multi-page file.
    pub(crate) fn open(path: &Path) -> Result<TiffSource> {
        if path.is_dir() {
            Self::open_folder(path)
        } else {
            Self::open_pages(path)
        }
    }

    fn open_folder(dir: &Path) -> Result<TiffSource> {
        let files = tiff_files(dir)?;
        if files.is_empty() {
            return Err(StoreError::new(dir, "folder holds no .tif or .tiff files"));
        }
        if files.len() as u64 > MAX_SLICES {
            return Err(StoreError::new(
                dir,
                format!("folder holds more than {MAX_SLICES} TIFF slices"),
            ));
        }
        let mut first = open_decoder(&files[0])?;
        if first.more_images() {
            return Err(StoreError::new(
                &files[0],
                "a slice in a folder of TIFF slices has more than one page; \
                 give a multi-page TIFF as a file, not inside a folder",
            ));
        }
        let shape = page_shape(&mut first, &files[0])?;
        let spacing = file_spacing(&mut first);
        let info = SourceInfo {
            dims: [shape.width as u64, shape.height as u64, files.len() as u64],
            dtype: shape.dtype,
            spacing,
        };
        validate_info(dir, &info)?;
        Ok(TiffSource {
            info,
            slices: Slices::Folder { files, next: 0 },
        })
    }

    fn open_pages(path: &Path) -> Result<TiffSource> {
        // Count the pages first (IFDs only, no pixel data), then start over at page 0.
        let mut counter = open_decoder(path)?;
        let mut pages = 1u64;
        while counter.more_images() {
            if pages >= MAX_SLICES {
                return Err(StoreError::new(
                    path,
                    format!("TIFF has more than {MAX_SLICES} pages"),
                ));
            }
            counter
                .next_image()
                .map_err(|e| tiff_error(path, &format!("page {pages}"), e))?;
            pages += 1;
        }
        drop(counter);
        let mut decoder = open_decoder(path)?;
        let shape = page_shape(&mut decoder, path)?;
        let spacing = file_spacing(&mut decoder);
        let info = SourceInfo {
            dims: [shape.width as u64, shape.height as u64, pages],
            dtype: shape.dtype,
            spacing,
        };
        validate_info(path, &info)?;
        Ok(TiffSource {
            info,
            slices: Slices::Pages {
                path: path.to_path_buf(),
                decoder: Box::new(decoder),
                next: 0,
            },
        })
    }

    fn expected(&self) -> PageShape {
        PageShape {
            width: self.info.dims[0] as u32,
            height: self.info.dims[1] as u32,
            dtype: self.info.dtype,
        }
    }
}

impl VolumeSource for TiffSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Tiff
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        let slice_bytes = self.info.slice_bytes().unwrap_or(u64::MAX) as usize;
        let want = self.expected();
        for out in buf.chunks_exact_mut(slice_bytes) {
            match &mut self.slices {
                Slices::Folder { files, next } => {
                    let file = files.get(*next).ok_or_else(|| {
                        StoreError::new(&files[files.len() - 1], "read past the last slice")
                    })?;
                    let mut dec = open_decoder(file)?;
                    check_shape(&mut dec, file, "", want)?;
                    dec.read_image_bytes(out)
                        .map_err(|e| tiff_error(file, "", e))?;
                    *next += 1;
                }
                Slices::Pages {
                    path,
                    decoder,
                    next,
                } => {
                    let page = format!("page {next}");
                    if *next > 0 {
                        decoder
                            .next_image()
                            .map_err(|e| tiff_error(path, &page, e))?;
                    }
                    check_shape(decoder, path, &page, want)?;
                    decoder
                        .read_image_bytes(out)
                        .map_err(|e| tiff_error(path, &page, e))?;
                    *next += 1;
                }
            }
            to_little_endian(out, want.dtype);
        }
        Ok(())
    }
}

/// The `tiff` crate decodes into native byte order; the store wants little-endian.
fn to_little_endian(out: &mut [u8], dtype: Dtype) {
    if cfg!(target_endian = "big") && dtype.size() > 1 {
        out.chunks_exact_mut(dtype.size()).for_each(<[u8]>::reverse);
    }
}

/// The `.tif`/`.tiff` files in `dir` (hidden files skipped), in natural name order.
fn tiff_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| StoreError::io(dir, "cannot list the folder", e))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| StoreError::io(dir, "cannot list the folder", e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.starts_with('.') && is_tiff_name(&name) {
            files.push((name, entry.path()));
        }
    }
    files.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    Ok(files.into_iter().map(|(_, p)| p).collect())
}

/// Whether a file name ends in `.tif` or `.tiff` (any case).
pub(crate) fn is_tiff_name(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    lower.ends_with(".tif") || lower.ends_with(".tiff")
}

/// Natural order: runs of digits compare as numbers (`slice_2` before `slice_10`), the rest
/// byte-wise; equal numbers with more leading zeros sort first so that the order is total.
pub(crate) fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return Ordering::Equal,
            (None, Some(_)) => return Ordering::Less,
            (Some(_), None) => return Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let (da, ra) = split_digits(a);
                let (db, rb) = split_digits(b);
                let (ta, tb) = (trim_zeros(da), trim_zeros(db));
                let ord = ta
                    .len()
                    .cmp(&tb.len())
                    .then_with(|| ta.cmp(tb))
                    .then_with(|| db.len().cmp(&da.len()));
                if ord != Ordering::Equal {
                    return ord;
                }
                (a, b) = (ra, rb);
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                (a, b) = (&a[1..], &b[1..]);
            }
        }
    }
}

fn split_digits(s: &[u8]) -> (&[u8], &[u8]) {
    let n = s.iter().take_while(|c| c.is_ascii_digit()).count();
    s.split_at(n)
}

fn trim_zeros(s: &[u8]) -> &[u8] {
    let n = s.iter().take_while(|&&c| c == b'0').count();
    &s[n..]
}

fn open_decoder(path: &Path) -> Result<TiffDecoder> {
    let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open", e))?;
    let mut limits = Limits::default();
    limits.decoding_buffer_size = MAX_SLICE_BYTES as usize;
    Decoder::new(BufReader::with_capacity(1 << 16, file))
        .map(|d| d.with_limits(limits))
        .map_err(|e| tiff_error(path, "", e))
}

/// A decoder error as one line naming the file (and page, when there are several).
fn tiff_error(path: &Path, page: &str, e: tiff::TiffError) -> StoreError {
    let at = if page.is_empty() {
        String::new()
    } else {
        format!("{page}: ")
    };
    StoreError::new(path, format!("{at}cannot read TIFF: {e}"))
}

/// Size and voxel type of the decoder's current page.
fn page_shape(dec: &mut TiffDecoder, path: &Path) -> Result<PageShape> {
    let bad = |e| tiff_error(path, "", e);
    let (width, height) = dec.dimensions().map_err(bad)?;
    let color = dec.colortype().map_err(bad)?;
    // SampleFormat: 1 unsigned integer (the default), 2 signed integer, 3 IEEE float.
    let format = dec
        .find_tag_unsigned::<u16>(Tag::SampleFormat)
        .ok()
        .flatten()
        .unwrap_or(1);
    let dtype = match (color, format) {
        (ColorType::Gray(8), 1) => Dtype::U8,
        (ColorType::Gray(16), 1) => Dtype::U16,
        (ColorType::Gray(16), 2) => Dtype::I16,
        (ColorType::Gray(32), 3) => Dtype::F32,
        (ColorType::Gray(bits), f) => {
            let kind = match f {
                1 => "unsigned",
                2 => "signed",
                3 => "float",
                _ => "unknown-format",
            };
            return Err(StoreError::new(
                path,
                format!(
                    "TIFF samples are {bits}-bit {kind}; supported: 8/16-bit unsigned, \
                     16-bit signed, 32-bit float"
                ),
            ));
        }
        (other, _) => {
            return Err(StoreError::new(
                path,
                format!("TIFF is {other:?}, not one grayscale sample per pixel"),
            ))
        }
    };
    let bytes = width as u64 * height as u64 * dtype.size() as u64;
    if bytes > MAX_SLICE_BYTES {
        return Err(StoreError::new(
            path,
            format!(
                "TIFF slice of {width}x{height} {dtype} is {bytes} bytes, \
                 more than the {MAX_SLICE_BYTES} accepted"
            ),
        ));
    }
    Ok(PageShape {
        width,
        height,
        dtype,
    })
}

/// Checks that the decoder's current page matches the first.
fn check_shape(dec: &mut TiffDecoder, path: &Path, page: &str, want: PageShape) -> Result<()> {
    let got = page_shape(dec, path)?;
    if got != want {
        let at = if page.is_empty() {
            String::new()
        } else {
            format!("{page} ")
        };
        return Err(StoreError::new(
            path,
            format!(
                "{at}is {}x{} {}, unlike the first slice's {}x{} {}",
                got.width, got.height, got.dtype, want.width, want.height, want.dtype
            ),
        ));
    }
    Ok(())
}

/// Spacing a file states: an ImageJ description (`spacing=` and `unit=` lines) or a tifffile
/// JSON description (`"spacing"`, `"unit"`) gives Z, and then the resolution (pixels per
/// unit) gives X and Y. A file without either says nothing (its resolution is typically a
/// 72 dpi default): 1, 1, 1.
fn file_spacing(dec: &mut TiffDecoder) -> [f64; 3] {
    let mut spacing = [1.0; 3];
    let desc = dec
        .get_tag_ascii_string(Tag::ImageDescription)
        .unwrap_or_default();
    let z = if desc.starts_with("ImageJ=") {
        let z = desc
            .lines()
            .find_map(|l| l.strip_prefix("spacing="))
            .and_then(|v| v.trim().parse::<f64>().ok());
        let has_unit = desc.lines().any(|l| l.starts_with("unit="));
        if z.is_none() && !has_unit {
            return spacing;
        }
        z
    } else if let Ok(serde_json::Value::Object(o)) =
        serde_json::from_str::<serde_json::Value>(desc.trim_end_matches('\0'))
    {
        if !o.contains_key("spacing") && !o.contains_key("unit") {
            return spacing;
        }
        o.get("spacing").and_then(serde_json::Value::as_f64)
    } else {
        return spacing;
    };
    if let Some(z) = z.filter(|z| z.is_finite() && *z > 0.0) {
        spacing[2] = z;
    }
    for (i, tag) in [Tag::XResolution, Tag::YResolution].into_iter().enumerate() {
        if let Ok(Some(tiff::decoder::ifd::Value::Rational(n, d))) = dec.find_tag(tag) {
            if n > 0 && d > 0 {
                spacing[i] = d as f64 / n as f64;
            }
        }
    }
    spacing
}

#[cfg(test)]
mod tests {
    use super::natural_cmp;

    #[test]
    fn natural_order_compares_numbers_by_value() {
        let mut names = vec!["slice_10.tif", "slice_2.tif", "slice_1.tif", "slice_02.tif"];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            names,
            ["slice_1.tif", "slice_02.tif", "slice_2.tif", "slice_10.tif"]
        );
        assert!(natural_cmp("a9b", "a10a").is_lt());
        assert!(natural_cmp("img", "img1").is_lt());
    }
}
