//! Source volumes the converter reads: raw, raw.gz, NRRD, NIfTI, and a store's own level 0.
//!
//! Every source streams Z-slices in order, so that conversion memory is bounded by a few
//! brick layers of one XY plane, never by the volume.

mod name;
mod nifti;
mod nrrd;
mod raw;
mod store;

pub use name::parse_name;
pub use raw::RawSource;
pub use store::StoreSource;

use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use std::path::Path;

/// What a source says about its volume.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceInfo {
    /// Voxels along X, Y, Z (X fastest).
    pub dims: [u64; 3],
    /// Voxel type.
    pub dtype: Dtype,
    /// World distance between voxel centres along X, Y, Z; default 1, 1, 1.
    pub spacing: [f64; 3],
}

impl SourceInfo {
    /// Bytes in one Z-slice, checked for overflow.
    pub fn slice_bytes(&self) -> Option<u64> {
        self.dims[0]
            .checked_mul(self.dims[1])?
            .checked_mul(self.dtype.size() as u64)
    }

    /// Bytes in the whole volume, checked for overflow.
    pub fn volume_bytes(&self) -> Option<u64> {
        self.slice_bytes()?.checked_mul(self.dims[2])
    }
}

/// The kind of input a store was made from, recorded in its header (`info`'s
/// `source_format`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SourceFormat {
    /// Not recorded (version-1 stores, and sources that do not say; the default).
    #[default]
    Unknown,
    /// Raw or raw.gz.
    Raw,
    /// NRRD.
    Nrrd,
    /// NIfTI.
    Nifti,
    /// OME-Zarr or Zarr.
    Zarr,
    /// TIFF slices or a multi-page TIFF.
    Tiff,
    /// A DICOM series.
    Dicom,
    /// `pofvol synth`'s phantom.
    Synth,
}

impl SourceFormat {
    const ALL: [SourceFormat; 8] = [
        SourceFormat::Unknown,
        SourceFormat::Raw,
        SourceFormat::Nrrd,
        SourceFormat::Nifti,
        SourceFormat::Zarr,
        SourceFormat::Tiff,
        SourceFormat::Dicom,
        SourceFormat::Synth,
    ];

    /// The contract's spelling: raw, nrrd, nifti, zarr, tiff, dicom, synth (or unknown).
    pub fn name(self) -> &'static str {
        match self {
            SourceFormat::Unknown => "unknown",
            SourceFormat::Raw => "raw",
            SourceFormat::Nrrd => "nrrd",
            SourceFormat::Nifti => "nifti",
            SourceFormat::Zarr => "zarr",
            SourceFormat::Tiff => "tiff",
            SourceFormat::Dicom => "dicom",
            SourceFormat::Synth => "synth",
        }
    }

    /// The header byte.
    pub(crate) fn code(self) -> u8 {
        Self::ALL.iter().position(|&f| f == self).unwrap_or(0) as u8
    }

    /// The format of a header byte; unknown codes (a newer writer's) read as `Unknown`.
    pub(crate) fn from_code(c: u8) -> SourceFormat {
        Self::ALL.get(c as usize).copied().unwrap_or_default()
    }
}

/// A volume read slice by slice, front (z = 0) to back.
pub trait VolumeSource: Send {
    /// Dims, type and spacing.
    fn info(&self) -> &SourceInfo;

    /// What kind of input this is, recorded in the store; default `Unknown`.
    fn format(&self) -> SourceFormat {
        SourceFormat::Unknown
    }

    /// Reads the next `buf.len() / slice_bytes` Z-slices into `buf` as little-endian voxels
    /// of `info().dtype`. A source that ends early is an error naming the file.
    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()>;
}

/// What the user said on the command line, overriding or completing the file's own header.
#[derive(Clone, Debug, Default)]
pub struct SourceOverrides {
    /// `--dims`.
    pub dims: Option<[u64; 3]>,
    /// `--dtype`.
    pub dtype: Option<Dtype>,
    /// `--spacing`.
    pub spacing: Option<[f64; 3]>,
}

/// Opens `path` by its extension: `.nrrd`/`.nhdr`, `.nii`/`.nii.gz`, else raw (`.gz` is
/// decompressed on the fly).
pub fn open_source(path: &Path, over: &SourceOverrides) -> Result<Box<dyn VolumeSource>> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let mut src: Box<dyn VolumeSource> = if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
        Box::new(nrrd::NrrdSource::open(path)?)
    } else if name.ends_with(".nii") || name.ends_with(".nii.gz") {
        Box::new(nifti::NiftiSource::open(path)?)
    } else {
        return Ok(Box::new(RawSource::open(path, over)?));
    };
    // Headers carry dims and type; a flag that disagrees is an impossible combination.
    let info = src.info().clone();
    if let Some(d) = over.dims {
        if d != info.dims {
            return Err(StoreError::new(
                path,
                format!(
                    "--dims {}x{}x{} disagree with the header's {}x{}x{}",
                    d[0], d[1], d[2], info.dims[0], info.dims[1], info.dims[2]
                ),
            ));
        }
    }
    if let Some(t) = over.dtype {
        if t != info.dtype {
            return Err(StoreError::new(
                path,
                format!("--dtype {t} disagrees with the header's {}", info.dtype),
            ));
        }
    }
    if let Some(s) = over.spacing {
        src = Box::new(WithSpacing {
            inner: src,
            info: SourceInfo { spacing: s, ..info },
        });
    }
    Ok(src)
}

/// A source whose spacing the user replaced.
struct WithSpacing {
    inner: Box<dyn VolumeSource>,
    info: SourceInfo,
}

impl VolumeSource for WithSpacing {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn format(&self) -> SourceFormat {
        self.inner.format()
    }
    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        self.inner.read_slices(buf)
    }
}

/// Checks dims and spacing a header or flag gave: nonzero, finite, no overflow.
pub(crate) fn validate_info(path: &Path, info: &SourceInfo) -> Result<()> {
    if info.dims.contains(&0) {
        return Err(StoreError::new(path, "dims must all be at least 1"));
    }
    if info.volume_bytes().is_none() || info.dims.iter().any(|&d| d > (1 << 40)) {
        return Err(StoreError::new(
            path,
            "dims overflow: the volume's size does not fit in 64 bits",
        ));
    }
    if info.spacing.iter().any(|s| !s.is_finite() || *s <= 0.0) {
        return Err(StoreError::new(path, "spacing must be finite and positive"));
    }
    Ok(())
}
