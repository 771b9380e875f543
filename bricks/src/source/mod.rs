//! Source volumes the converter reads: raw, raw.gz, NRRD, NIfTI, OME-Zarr, TIFF (a folder
//! of slices or a multi-page file), DICOM series (a folder), FreeSurfer MGH/MGZ and NumPy
//! `.npy`. Formats it does not read (MINC, a single DICOM file, …) are named as such, never
//! taken for raw.
//!
//! Every source streams Z-slices in order, so that conversion memory is bounded by a few
//! brick layers of one XY plane (plus, for Zarr, one row of chunks), never by the volume.

mod dicom;
mod mgh;
mod name;
mod nifti;
mod npy;
mod nrrd;
mod raw;
mod store;
mod tiff;
mod zarr;

pub use name::parse_name;
pub use raw::RawSource;
pub use store::StoreSource;

use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use crate::setting::StoreSetting;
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
#[repr(u8)]
pub enum SourceFormat {
    /// Not recorded (version-1 stores, and sources that do not say; the default).
    #[default]
    Unknown = 0,
    /// Raw or raw.gz.
    Raw = 1,
    /// NRRD.
    Nrrd = 2,
    /// NIfTI.
    Nifti = 3,
    /// OME-Zarr or Zarr.
    Zarr = 4,
    /// TIFF slices or a multi-page TIFF.
    Tiff = 5,
    /// A DICOM series.
    Dicom = 6,
    /// `pofvol synth`'s phantom.
    Synth = 7,
    /// FreeSurfer MGH or MGZ.
    Mgh = 8,
    /// A NumPy `.npy` array.
    Npy = 9,
}

impl SourceFormat {
    const ALL: [SourceFormat; 10] = [
        SourceFormat::Unknown,
        SourceFormat::Raw,
        SourceFormat::Nrrd,
        SourceFormat::Nifti,
        SourceFormat::Zarr,
        SourceFormat::Tiff,
        SourceFormat::Dicom,
        SourceFormat::Synth,
        SourceFormat::Mgh,
        SourceFormat::Npy,
    ];

    /// The contract's spelling: raw, nrrd, nifti, zarr, tiff, dicom, synth (or unknown),
    /// and mgh, npy.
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
            SourceFormat::Mgh => "mgh",
            SourceFormat::Npy => "npy",
        }
    }

    /// The header byte: the explicit discriminant, fixed by the format (never reorder).
    pub(crate) fn code(self) -> u8 {
        self as u8
    }

    /// The format of a header byte; unknown codes (a newer writer's) read as `Unknown`.
    pub(crate) fn from_code(c: u8) -> SourceFormat {
        Self::ALL
            .into_iter()
            .find(|f| f.code() == c)
            .unwrap_or_default()
    }
}

/// One stored resolution level of a multiscale source (OME-Zarr), finest first.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceLevel {
    /// The level's name in the source (the dataset path, e.g. `s1`).
    pub name: String,
    /// Voxels along X, Y, Z.
    pub dims: [u64; 3],
    /// World distance between voxel centres along X, Y, Z.
    pub spacing: [f64; 3],
    /// World position of voxel (0, 0, 0) along X, Y, Z.
    pub origin: [f64; 3],
    /// Whether the level can stand as the pyramid level after the one before it
    /// ([`SourceLevel::halves_of`]). Always true for the finest level.
    pub halves: bool,
}

/// Relative tolerance on a stored level's spacing being twice the level before's (scales
/// are written as decimals).
const SCALE_TOLERANCE: f64 = 1e-3;

impl SourceLevel {
    /// Whether this level is what pofvol's pyramid makes of `prev` (bricks/FORMAT.md,
    /// "Levels"): ⌈d/2⌉ voxels on every axis and twice the spacing. A level that rounds odd
    /// sizes down, or scales by another factor, is not; the message says how it differs.
    pub fn halves_of(&self, prev: &SourceLevel) -> std::result::Result<(), String> {
        let want = prev.dims.map(|d| d.div_ceil(2));
        if self.dims != want {
            let [x, y, z] = self.dims;
            let [wx, wy, wz] = want;
            return Err(format!(
                "stored level {} is {x}x{y}x{z}, halving {} gives {wx}x{wy}x{wz}",
                self.name, prev.name
            ));
        }
        let doubled = (0..3)
            .all(|a| (self.spacing[a] / (2.0 * prev.spacing[a]) - 1.0).abs() <= SCALE_TOLERANCE);
        if !doubled {
            let f = |s: [f64; 3]| format!("{} {} {}", s[0], s[1], s[2]);
            return Err(format!(
                "stored level {} has spacing {}, not twice {}'s {}",
                self.name,
                f(self.spacing),
                prev.name,
                f(prev.spacing)
            ));
        }
        Ok(())
    }
}

/// The axes of a source with more than three (OME-Zarr), and the index picked on each
/// non-spatial one.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SourceAxes {
    /// Every axis's name, in the source's order (e.g. `t`, `c`, `z`, `y`, `x`).
    pub names: Vec<String>,
    /// The non-spatial axes and the index converted (e.g. `t` 0, `c` 1).
    pub picked: Vec<(String, u64)>,
}

impl std::fmt::Display for SourceAxes {
    /// `t,c,z,y,x (t=0, c=1)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.names.join(","))?;
        if !self.picked.is_empty() {
            let p: Vec<String> = self
                .picked
                .iter()
                .map(|(a, i)| format!("{a}={i}"))
                .collect();
            write!(f, " ({})", p.join(", "))?;
        }
        Ok(())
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

    /// World position of voxel (0, 0, 0) along X, Y, Z; default 0, 0, 0 (formats that do not
    /// say, or whose origin the store does not keep).
    fn origin(&self) -> [f64; 3] {
        [0.0; 3]
    }

    /// The source's own resolution levels, finest (the one read) first; default none (the
    /// source has one level).
    fn levels(&self) -> &[SourceLevel] {
        &[]
    }

    /// The source's axes and the volume picked from them; default none (a plain 3-D volume).
    fn axes(&self) -> Option<&SourceAxes> {
        None
    }

    /// Stored level `k` of `levels()` (k ≥ 1) as a source of its own, streamed like this one
    /// (for the converter to take as a pyramid level); default none (nothing stored).
    fn stored_level(&self, _k: usize) -> Result<Option<Box<dyn VolumeSource>>> {
        Ok(None)
    }

    /// Reads the next `buf.len() / slice_bytes` Z-slices into `buf` as little-endian voxels
    /// of `info().dtype`. A source that ends early is an error naming the file.
    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()>;

    /// The voxel-to-patient (RAS+: +x right, +y anterior, +z superior) linear map, rows x,
    /// y, z: row r holds the patient-space r-coordinate's step per voxel along i, j, k.
    /// Default `None` (raw, NRRD, TIFF, Zarr); NIfTI gives its sform or qform, DICOM its
    /// ImageOrientationPatient and spacing.
    fn patient_axes(&self) -> Option<[[f64; 3]; 3]> {
        None
    }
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
    /// `--t`: the time point of an OME-Zarr image with a time axis; default 0.
    pub t: Option<u64>,
    /// `--c`: the channel of an OME-Zarr image with a channel axis; default 0.
    pub c: Option<u64>,
    /// `--series`: the SeriesInstanceUID to read from a DICOM folder holding several;
    /// default: the only series.
    pub series: Option<String>,
}

/// Opens `path`. A folder is OME-Zarr when it holds Zarr metadata (`zarr.json`, `.zgroup`,
/// `.zattrs`, `.zarray`) or is named `*.zarr`, a TIFF stack when it holds `.tif`/`.tiff`
/// files, else a DICOM series. A file is taken by its extension: `.tif`/`.tiff` (multi-page
/// TIFF), `.nrrd`/`.nhdr`, `.nii`/`.nii.gz`, `.mgh`/`.mgz`, `.npy`; formats not read (a
/// single DICOM file, MINC, `.npz`, HDF5, two-file Analyze) are an error saying so; else
/// raw (`.gz` is decompressed on the fly).
pub fn open_source(path: &Path, over: &SourceOverrides) -> Result<Box<dyn VolumeSource>> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let kind = InputKind::of(path, &name);
    check_flags_apply(path, kind, over)?;
    let mut src: Box<dyn VolumeSource> = match kind {
        InputKind::Zarr => Box::new(zarr::ZarrSource::open(path, over.t, over.c)?),
        InputKind::TiffFolder | InputKind::TiffFile => Box::new(tiff::TiffSource::open(path)?),
        InputKind::Dicom => Box::new(dicom::DicomSource::open(path, over.series.as_deref())?),
        InputKind::Nrrd => Box::new(nrrd::NrrdSource::open(path)?),
        InputKind::Nifti => Box::new(nifti::NiftiSource::open(path, over.t)?),
        InputKind::Mgh => Box::new(mgh::MghSource::open(path, over.t)?),
        InputKind::Npy => Box::new(npy::NpySource::open(path)?),
        InputKind::DicomFile => {
            let dir = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            return Err(StoreError::new(
                path,
                format!(
                    "is one DICOM file; a series is read from the folder holding all its \
                     slices: pass the folder ({})",
                    dir.display()
                ),
            ));
        }
        InputKind::Unsupported(what) => {
            return Err(StoreError::new(
                path,
                format!("{what} is not a format pofvol reads; {}", SUPPORTED_INPUTS),
            ))
        }
        InputKind::Raw => return Ok(Box::new(RawSource::open(path, over)?)),
    };
    // Headers carry dims and type; a flag that disagrees is an impossible combination.
    let info = src.info().clone();
    if let Some(d) = over.dims {
        if d != info.dims {
            return Err(StoreError::setting(
                path,
                StoreSetting::Dims,
                format!(
                    "{}x{}x{} disagree with the header's {}x{}x{}",
                    d[0], d[1], d[2], info.dims[0], info.dims[1], info.dims[2]
                ),
            ));
        }
    }
    if let Some(t) = over.dtype {
        if t != info.dtype {
            return Err(StoreError::new(
                path,
                format!("{t} disagrees with the header's {}", info.dtype),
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

/// What the converter reads, for the message about a format it does not.
const SUPPORTED_INPUTS: &str = "convert it to NIfTI (.nii), NRRD or raw first; read are raw, \
    NRRD, NIfTI, MGH/MGZ, .npy, OME-Zarr, TIFF, and DICOM folders";

/// What kind of input a path is, by what it holds or how it is named.
#[derive(Clone, Copy, Debug, PartialEq)]
enum InputKind {
    Zarr,
    TiffFolder,
    TiffFile,
    Dicom,
    Nrrd,
    Nifti,
    Mgh,
    Npy,
    /// One file of a DICOM series, where the folder is wanted.
    DicomFile,
    /// A known format that is not read, by name.
    Unsupported(&'static str),
    Raw,
}

impl InputKind {
    fn of(path: &Path, lower_name: &str) -> InputKind {
        if path.is_dir() {
            let has = |f: &str| path.join(f).exists();
            if lower_name.ends_with(".zarr")
                || ["zarr.json", ".zgroup", ".zattrs", ".zarray"]
                    .iter()
                    .any(|f| has(f))
            {
                return InputKind::Zarr;
            }
            let holds_tiff = std::fs::read_dir(path).is_ok_and(|mut d| {
                d.any(|e| e.is_ok_and(|e| tiff::is_tiff_name(&e.file_name().to_string_lossy())))
            });
            return if holds_tiff {
                InputKind::TiffFolder
            } else {
                InputKind::Dicom
            };
        }
        if tiff::is_tiff_name(lower_name) {
            InputKind::TiffFile
        } else if lower_name.ends_with(".nrrd") || lower_name.ends_with(".nhdr") {
            InputKind::Nrrd
        } else if lower_name.ends_with(".nii") || lower_name.ends_with(".nii.gz") {
            InputKind::Nifti
        } else if lower_name.ends_with(".mgz") || lower_name.ends_with(".mgh") {
            InputKind::Mgh
        } else if lower_name.ends_with(".npy") {
            InputKind::Npy
        } else if lower_name.ends_with(".dcm")
            || lower_name.ends_with(".dicom")
            || is_dicom_file(path)
        {
            InputKind::DicomFile
        } else if let Some(what) = unsupported_name(lower_name) {
            InputKind::Unsupported(what)
        } else {
            InputKind::Raw
        }
    }
}

/// Whether `path` starts like a DICOM file (`DICM` after the 128-byte preamble).
fn is_dicom_file(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 132];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head[128..] == b"DICM"
}

/// The name of a format pofvol knows of but does not read, by a lower-case file name.
fn unsupported_name(lower_name: &str) -> Option<&'static str> {
    [
        (".mnc", "MINC"),
        (".mnc2", "MINC 2"),
        (".npz", "a NumPy .npz archive"),
        (".h5", "HDF5"),
        (".hdf5", "HDF5"),
        (".hdr", "a two-file Analyze/NIfTI header"),
        (".mha", "MetaImage"),
        (".mhd", "MetaImage"),
        (".vti", "a VTK image"),
    ]
    .iter()
    .find(|(ext, _)| lower_name.ends_with(ext))
    .map(|&(_, what)| what)
}

/// `--t`/`--c` pick a volume of an OME-Zarr image and `--series` one of a DICOM folder;
/// given for another input they would silently do nothing, so they are refused.
fn check_flags_apply(path: &Path, kind: InputKind, over: &SourceOverrides) -> Result<()> {
    let takes_t = matches!(kind, InputKind::Zarr | InputKind::Nifti | InputKind::Mgh);
    if !takes_t && over.t.is_some() {
        return Err(StoreError::setting(
            path,
            StoreSetting::TimePoint,
            "applies to OME-Zarr, NIfTI and MGH input only",
        ));
    }
    if kind != InputKind::Zarr && over.c.is_some() {
        return Err(StoreError::setting(
            path,
            StoreSetting::Channel,
            "applies to OME-Zarr input only",
        ));
    }
    if kind != InputKind::Dicom && over.series.is_some() {
        return Err(StoreError::setting(
            path,
            StoreSetting::Series,
            "applies to a folder of DICOM files only",
        ));
    }
    Ok(())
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
    fn origin(&self) -> [f64; 3] {
        self.inner.origin()
    }
    fn levels(&self) -> &[SourceLevel] {
        self.inner.levels()
    }
    fn axes(&self) -> Option<&SourceAxes> {
        self.inner.axes()
    }
    fn stored_level(&self, k: usize) -> Result<Option<Box<dyn VolumeSource>>> {
        self.inner.stored_level(k)
    }
    fn patient_axes(&self) -> Option<[[f64; 3]; 3]> {
        self.inner.patient_axes()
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

/// Messages from the format crates may span lines; the CLI prints one.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
