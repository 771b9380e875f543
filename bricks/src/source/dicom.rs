//! DICOM series: a folder of single-frame images, read through `dicom-object` (parsing) and
//! `dicom-pixeldata` (the transfer syntaxes: native, RLE, JPEG baseline/lossless, deflate).
//!
//! Slices are ordered by ImagePositionPatient along the slice normal (the cross product of
//! the ImageOrientationPatient directions), never by file name or InstanceNumber. Spacing is
//! PixelSpacing in-plane and the distance between positions across (not SliceThickness);
//! positions that are not evenly spaced (a missing or doubled slice) are an error, not a
//! stretched volume. RescaleSlope/Intercept are applied, so voxels are the modality's values
//! (HU for CT), stored as the narrowest of u8, u16, i16 that holds them exactly, else f32.

use super::{one_line, validate_info, SourceInfo, VolumeSource};
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use crate::setting::StoreSetting;
use crate::wording::Wording;
use dicom_dictionary_std::tags;
use dicom_object::{DefaultDicomObject, OpenFileOptions};
use dicom_pixeldata::PixelDecoder;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Most files accepted in one series folder.
const MAX_FILES: usize = 1 << 17;

/// Largest slice accepted, in bytes of stored pixels (1 GiB: 16384² at 16 bits fits).
const MAX_SLICE_BYTES: u64 = 1 << 30;

/// Relative tolerance on slice gaps: positions are written as decimal strings, rounded; a
/// missing slice makes a gap of 100 %.
const GAP_TOLERANCE: f64 = 0.01;

/// Absolute tolerance on slice gaps, in mm (rounding of positions to 2 decimals).
const GAP_TOLERANCE_MM: f64 = 0.01;

/// What one file's header says (pixel data not read).
#[derive(Clone, Debug)]
struct SliceHeader {
    path: PathBuf,
    series: String,
    position: [f64; 3],
    orientation: [f64; 6],
    /// Row spacing (between rows, along Y), column spacing (along X).
    pixel_spacing: [f64; 2],
    rows: u16,
    cols: u16,
    bits_allocated: u16,
    bits_stored: u16,
    signed: bool,
    slope: f64,
    intercept: f64,
}

/// A DICOM series, streamed one file (slice) at a time.
pub(crate) struct DicomSource {
    info: SourceInfo,
    origin: [f64; 3],
    /// Voxel steps in RAS+ patient space (`VolumeSource::patient_axes`).
    axes: [[f64; 3]; 3],
    /// Files in Z order.
    slices: Vec<SliceHeader>,
    next: usize,
}

impl DicomSource {
    /// Reads every file's header in `dir`, picks the series (`series`, or the only one) and
    /// orders its slices.
    pub(crate) fn open(dir: &Path, series: Option<&str>) -> Result<DicomSource> {
        if !dir.is_dir() {
            return Err(StoreError::new(
                dir,
                "a DICOM series is read from its folder; give the folder",
            ));
        }
        let mut by_series: BTreeMap<String, Vec<SliceHeader>> = BTreeMap::new();
        let files = dicom_files(dir)?;
        for path in &files.images {
            let h = read_header(path)?;
            by_series.entry(h.series.clone()).or_default().push(h);
        }
        if by_series.is_empty() && !files.directories.is_empty() {
            let subs: Vec<String> = std::fs::read_dir(dir)
                .into_iter()
                .flatten()
                .filter_map(|e| e.ok())
                .filter(|e| e.path().is_dir())
                .map(|e| e.path().display().to_string())
                .collect();
            let hint = match subs.len() {
                0 => String::new(),
                _ => format!(" (its subfolders: {})", subs.join(", ")),
            };
            return Err(StoreError::new(
                &files.directories[0],
                format!(
                    "is a DICOMDIR (an index of a DICOM disc, no image): pass the folder that \
                     holds the series' image files{hint}"
                ),
            ));
        }
        if by_series.is_empty() {
            return Err(StoreError::new(
                dir,
                "folder holds no DICOM files (nor TIFF slices, nor Zarr metadata)",
            ));
        }
        let listing = || {
            by_series
                .iter()
                .map(|(uid, s)| format!("{uid} ({} files)", s.len()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let slices = match series {
            Some(uid) => by_series.get(uid).cloned().ok_or_else(|| {
                StoreError::new(
                    dir,
                    format!("no series {uid} here; the folder holds: {}", listing()),
                )
            })?,
            None if by_series.len() == 1 => by_series.into_values().next().unwrap_or_default(),
            None => {
                return Err(StoreError::new(
                    dir,
                    Wording::from(format!(
                        "folder holds {} series; pick one with ",
                        by_series.len()
                    ))
                    .term(StoreSetting::Series)
                    .text(format!(" UID: {}", listing())),
                ))
            }
        };
        Self::from_slices(dir, slices)
    }

    fn from_slices(dir: &Path, mut slices: Vec<SliceHeader>) -> Result<DicomSource> {
        let first = slices[0].clone();
        for s in &slices[1..] {
            let same = s.rows == first.rows
                && s.cols == first.cols
                && s.bits_allocated == first.bits_allocated
                && s.signed == first.signed
                && close(&s.orientation, &first.orientation, 1e-4)
                && close(&s.pixel_spacing, &first.pixel_spacing, 1e-6);
            if !same {
                return Err(StoreError::new(
                    &s.path,
                    format!(
                        "slice differs from {} in size, type, orientation or pixel spacing",
                        first.path.display()
                    ),
                ));
            }
        }
        let o = first.orientation;
        let (row_dir, col_dir) = ([o[0], o[1], o[2]], [o[3], o[4], o[5]]);
        let normal = cross(row_dir, col_dir);
        if !(dot(normal, normal) - 1.0).abs().lt(&0.01) {
            return Err(StoreError::new(
                &first.path,
                "ImageOrientationPatient is not two orthogonal unit vectors",
            ));
        }
        let dist = |s: &SliceHeader| dot(s.position, normal);
        slices.sort_by(|a, b| dist(a).total_cmp(&dist(b)));
        let gaps: Vec<f64> = slices
            .windows(2)
            .map(|w| dist(&w[1]) - dist(&w[0]))
            .collect();
        let dz = if gaps.is_empty() {
            1.0
        } else {
            let mut sorted = gaps.clone();
            sorted.sort_by(f64::total_cmp);
            sorted[sorted.len() / 2]
        };
        for (i, &g) in gaps.iter().enumerate() {
            if g.abs() <= GAP_TOLERANCE_MM {
                return Err(StoreError::new(
                    &slices[i + 1].path,
                    format!(
                        "slice is at the same position as {} (a duplicate?)",
                        slices[i].path.display()
                    ),
                ));
            }
            if (g - dz).abs() > GAP_TOLERANCE * dz + GAP_TOLERANCE_MM {
                return Err(StoreError::new(
                    &slices[i + 1].path,
                    format!(
                        "uneven slices: {g:.4} mm from {} where the series steps {dz:.4} mm \
                         (a missing or extra slice?)",
                        slices[i].path.display()
                    ),
                ));
            }
        }
        let dtype = choose_dtype(&slices)?;
        let info = SourceInfo {
            dims: [first.cols as u64, first.rows as u64, slices.len() as u64],
            dtype,
            spacing: [first.pixel_spacing[1], first.pixel_spacing[0], dz],
        };
        validate_info(dir, &info)?;
        let p = slices[0].position;
        let origin = [dot(p, row_dir), dot(p, col_dir), dot(p, normal)];
        // DICOM's patient space is LPS (+x left, +y posterior); patient_axes speaks RAS, so
        // x and y change sign. Voxel i steps along the row direction by the column spacing,
        // j along the column direction by the row spacing, k along the normal by dz.
        let steps = [row_dir, col_dir, normal];
        let sizes = info.spacing;
        let axes = [0, 1, 2].map(|r| {
            let sign = if r < 2 { -1.0 } else { 1.0 };
            [0, 1, 2].map(|c| sign * steps[c][r] * sizes[c])
        });
        Ok(DicomSource {
            info,
            origin,
            axes,
            slices,
            next: 0,
        })
    }
}

impl VolumeSource for DicomSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Dicom
    }

    fn origin(&self) -> [f64; 3] {
        self.origin
    }

    fn patient_axes(&self) -> Option<[[f64; 3]; 3]> {
        Some(self.axes)
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        let slice_bytes = self.info.slice_bytes().unwrap_or(u64::MAX) as usize;
        for out in buf.chunks_exact_mut(slice_bytes) {
            let h = self
                .slices
                .get(self.next)
                .ok_or_else(|| StoreError::new(&self.slices[0].path, "read past the last slice"))?;
            let values = modality_values(h)?;
            write_as(&values, self.info.dtype, out, &h.path)?;
            self.next += 1;
        }
        Ok(())
    }
}

/// The DICOM files of a folder: the images, and the DICOMDIR indexes set aside.
struct DicomFiles {
    images: Vec<PathBuf>,
    directories: Vec<PathBuf>,
}

/// The Media Storage SOP Class of a DICOMDIR ("Media Storage Directory Storage"), in its
/// file meta header.
const DICOMDIR_CLASS: &[u8] = b"1.2.840.10008.1.3.10";

/// The files of `dir` that start like DICOM (the `DICM` mark after the preamble), sorted by
/// name for stable messages; a DICOMDIR index (by name or by its SOP class, whatever it is
/// called) is set aside, other files (a README) are left alone.
fn dicom_files(dir: &Path) -> Result<DicomFiles> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| StoreError::io(dir, "cannot list the folder", e))?;
    let mut files = Vec::new();
    let mut directories = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| StoreError::io(dir, "cannot list the folder", e))?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().to_ascii_uppercase();
        if name.starts_with('.') || !path.is_file() {
            continue;
        }
        // The preamble, the mark, and the file meta group that names the SOP class.
        let mut head = Vec::with_capacity(1024);
        let read = std::fs::File::open(&path)
            .and_then(|f| f.take(1024).read_to_end(&mut head))
            .is_ok();
        let is_dicom = read && head.len() >= 132 && &head[128..132] == b"DICM";
        let is_directory = name == "DICOMDIR"
            || (is_dicom
                && head.windows(DICOMDIR_CLASS.len() + 1).any(|w| {
                    &w[..DICOMDIR_CLASS.len()] == DICOMDIR_CLASS
                        && !w[DICOMDIR_CLASS.len()].is_ascii_digit()
                }));
        if is_directory {
            directories.push(path);
        } else if is_dicom {
            files.push(path);
            if files.len() > MAX_FILES {
                return Err(StoreError::new(
                    dir,
                    format!("folder holds more than {MAX_FILES} DICOM files"),
                ));
            }
        }
    }
    files.sort();
    directories.sort();
    Ok(DicomFiles {
        images: files,
        directories,
    })
}

fn read_header(path: &Path) -> Result<SliceHeader> {
    let obj = OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
        .map_err(|e| StoreError::new(path, one_line(&format!("cannot read DICOM: {e}"))))?;
    let missing = |what: &str| StoreError::new(path, format!("DICOM file has no valid {what}"));
    let text = |tag, what: &str| -> Result<String> {
        obj.element(tag)
            .ok()
            .and_then(|e| e.to_str().ok())
            .map(|s| {
                s.trim_matches(|c: char| c == '\0' || c.is_whitespace())
                    .to_string()
            })
            .ok_or_else(|| missing(what))
    };
    let floats = |tag, what: &str, n: usize| -> Result<Vec<f64>> {
        obj.element(tag)
            .ok()
            .and_then(|e| e.to_multi_float64().ok())
            .filter(|v| v.len() == n && v.iter().all(|x| x.is_finite()))
            .ok_or_else(|| missing(what))
    };
    let uint = |tag, what: &str| -> Result<u16> {
        obj.element(tag)
            .ok()
            .and_then(|e| e.to_int::<u16>().ok())
            .ok_or_else(|| missing(what))
    };
    let opt_float = |tag, default: f64, what: &str| -> Result<f64> {
        match obj.element_opt(tag).ok().flatten() {
            None => Ok(default),
            Some(e) => e
                .to_float64()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| missing(what)),
        }
    };
    let frames = match obj.element_opt(tags::NUMBER_OF_FRAMES).ok().flatten() {
        None => 1,
        Some(e) => e.to_int::<u32>().map_err(|_| missing("NumberOfFrames"))?,
    };
    if frames != 1 {
        return Err(StoreError::new(
            path,
            format!("DICOM file holds {frames} frames; only single-frame series are read"),
        ));
    }
    let samples = match obj.element_opt(tags::SAMPLES_PER_PIXEL).ok().flatten() {
        None => 1,
        Some(e) => e.to_int::<u16>().map_err(|_| missing("SamplesPerPixel"))?,
    };
    if samples != 1 {
        return Err(StoreError::new(
            path,
            format!("DICOM image has {samples} samples per pixel, not one (grayscale)"),
        ));
    }
    let pos = floats(tags::IMAGE_POSITION_PATIENT, "ImagePositionPatient", 3)?;
    let ori = floats(
        tags::IMAGE_ORIENTATION_PATIENT,
        "ImageOrientationPatient",
        6,
    )?;
    let ps = floats(tags::PIXEL_SPACING, "PixelSpacing", 2)?;
    if ps.iter().any(|&s| s <= 0.0) {
        return Err(missing("PixelSpacing (positive)"));
    }
    let bits_allocated = uint(tags::BITS_ALLOCATED, "BitsAllocated")?;
    let bits_stored = match obj.element_opt(tags::BITS_STORED).ok().flatten() {
        None => bits_allocated,
        Some(e) => e.to_int::<u16>().map_err(|_| missing("BitsStored"))?,
    };
    if !matches!(bits_allocated, 8 | 16) || bits_stored == 0 || bits_stored > bits_allocated {
        return Err(StoreError::new(
            path,
            format!(
                "DICOM BitsAllocated {bits_allocated} / BitsStored {bits_stored}: \
                 only 8- or 16-bit pixels are read"
            ),
        ));
    }
    let header = SliceHeader {
        path: path.to_path_buf(),
        series: text(tags::SERIES_INSTANCE_UID, "SeriesInstanceUID")?,
        position: [pos[0], pos[1], pos[2]],
        orientation: [ori[0], ori[1], ori[2], ori[3], ori[4], ori[5]],
        pixel_spacing: [ps[0], ps[1]],
        rows: uint(tags::ROWS, "Rows")?,
        cols: uint(tags::COLUMNS, "Columns")?,
        bits_allocated,
        bits_stored,
        signed: uint(tags::PIXEL_REPRESENTATION, "PixelRepresentation")? == 1,
        slope: opt_float(tags::RESCALE_SLOPE, 1.0, "RescaleSlope")?,
        intercept: opt_float(tags::RESCALE_INTERCEPT, 0.0, "RescaleIntercept")?,
    };
    if header.rows == 0 || header.cols == 0 {
        return Err(missing("Rows and Columns (nonzero)"));
    }
    // The converter holds a slab of slices: a lying Rows × Columns must not size it.
    let bytes = header.rows as u64 * header.cols as u64 * (bits_allocated as u64 / 8);
    if bytes > MAX_SLICE_BYTES {
        return Err(StoreError::new(
            path,
            format!(
                "DICOM image declares {}x{} pixels of {bits_allocated} bits ({bytes} bytes), \
                 more than the {MAX_SLICE_BYTES} a slice may have",
                header.cols, header.rows
            ),
        ));
    }
    Ok(header)
}

/// The narrowest store type holding every modality value exactly: from the stored bit range
/// when that settles it, else from the values themselves (one extra pass over the pixels).
fn choose_dtype(slices: &[SliceHeader]) -> Result<Dtype> {
    let integral = |x: f64| x.fract() == 0.0 && x.abs() < 1e9;
    if slices
        .iter()
        .any(|s| !integral(s.slope) || !integral(s.intercept))
    {
        return Ok(Dtype::F32);
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in slices {
        let (smin, smax) = if s.signed {
            (
                -(2f64.powi(s.bits_stored as i32 - 1)),
                2f64.powi(s.bits_stored as i32 - 1) - 1.0,
            )
        } else {
            (0.0, 2f64.powi(s.bits_stored as i32) - 1.0)
        };
        for v in [smin * s.slope + s.intercept, smax * s.slope + s.intercept] {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    let byte = slices[0].bits_allocated == 8;
    if let Some(t) = fitting(lo, hi, byte) {
        return Ok(t);
    }
    // The bit range does not settle it (16 bits stored, shifted by an intercept): look at
    // the values.
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for s in slices {
        for v in modality_values(s)? {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    Ok(fitting(lo as f64, hi as f64, byte).unwrap_or(Dtype::F32))
}

/// The integer type holding [lo, hi], if any (u8 only for 8-bit pixels).
fn fitting(lo: f64, hi: f64, byte: bool) -> Option<Dtype> {
    if byte && lo >= 0.0 && hi <= 255.0 {
        Some(Dtype::U8)
    } else if lo >= 0.0 && hi <= 65535.0 {
        Some(Dtype::U16)
    } else if lo >= -32768.0 && hi <= 32767.0 {
        Some(Dtype::I16)
    } else {
        None
    }
}

/// Decodes one file's pixels and applies its rescale: the modality values, row by row.
fn modality_values(h: &SliceHeader) -> Result<Vec<f32>> {
    let bad = |m: String| StoreError::new(&h.path, one_line(&m));
    let obj: DefaultDicomObject = OpenFileOptions::new()
        .open_file(&h.path)
        .map_err(|e| bad(format!("cannot read DICOM: {e}")))?;
    let decoded = obj
        .decode_pixel_data()
        .map_err(|e| bad(format!("cannot decode the pixel data: {e}")))?;
    if decoded.rows() != h.rows as u32 || decoded.columns() != h.cols as u32 {
        return Err(bad(format!(
            "pixel data is {}x{}, the header says {}x{}",
            decoded.columns(),
            decoded.rows(),
            h.cols,
            h.rows
        )));
    }
    let need = h.rows as usize * h.cols as usize * (h.bits_allocated as usize / 8);
    if decoded.data().len() < need {
        return Err(bad(format!(
            "pixel data holds {} bytes; {}x{} pixels of {} bits need {need}",
            decoded.data().len(),
            h.cols,
            h.rows,
            h.bits_allocated
        )));
    }
    decoded
        .to_vec_frame::<f32>(0)
        .map_err(|e| bad(format!("cannot convert the pixel data: {e}")))
}

/// Writes modality values as little-endian `dtype`; a value the type cannot hold exactly
/// means the header lied about the pixels' range.
fn write_as(values: &[f32], dtype: Dtype, out: &mut [u8], path: &Path) -> Result<()> {
    let size = dtype.size();
    if values.len() * size != out.len() {
        return Err(StoreError::new(
            path,
            format!(
                "decoded {} pixels, the series' slices have {}",
                values.len(),
                out.len() / size
            ),
        ));
    }
    let (lo, hi) = match dtype {
        Dtype::U8 => (0.0, 255.0),
        Dtype::U16 => (0.0, 65535.0),
        Dtype::I16 => (-32768.0, 32767.0),
        Dtype::F32 => (f32::MIN, f32::MAX),
    };
    for (&v, o) in values.iter().zip(out.chunks_exact_mut(size)) {
        if !(lo..=hi).contains(&v) {
            return Err(StoreError::new(
                path,
                format!("pixel value {v} lies outside the series' range for {dtype}"),
            ));
        }
        match dtype {
            Dtype::U8 => o[0] = v as u8,
            Dtype::U16 => o.copy_from_slice(&(v as u16).to_le_bytes()),
            Dtype::I16 => o.copy_from_slice(&(v as i16).to_le_bytes()),
            Dtype::F32 => o.copy_from_slice(&v.to_le_bytes()),
        }
    }
    Ok(())
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
