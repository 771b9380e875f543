//! Headerless raw volumes, optionally gzip-compressed.

use super::{validate_info, SourceInfo, SourceOverrides, VolumeSource};
use crate::error::{Result, StoreError};
use crate::setting::StoreSetting;
use crate::wording::Wording;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// A raw little-endian volume, X fastest; `.gz` files are decompressed on the fly.
pub struct RawSource {
    path: PathBuf,
    info: SourceInfo,
    reader: Box<dyn Read + Send>,
}

impl RawSource {
    /// Opens `path`, taking dims and type from the flags or else from the file name.
    /// A plain raw file must be exactly as long as its dims say.
    pub fn open(path: &Path, over: &SourceOverrides) -> Result<RawSource> {
        let file_name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if path.is_dir() {
            return Err(StoreError::new(
                path,
                "is a folder, not a volume file (give a .raw, .raw.gz, .nrrd, .nii or .nii.gz file)",
            ));
        }
        let from_name = super::parse_name(&file_name);
        // A flag that contradicts the file's name is taken for a mistake: converting with
        // either could give a wrong image whose length still fits.
        if let Some((dims, dtype)) = from_name {
            if let Some(d) = over.dims.filter(|&d| d != dims) {
                return Err(StoreError::setting(
                    path,
                    StoreSetting::Dims,
                    format!(
                        "{} {} {} contradicts the file name's {}x{}x{}; rename the file or drop it",
                        d[0], d[1], d[2], dims[0], dims[1], dims[2]
                    ),
                ));
            }
            if let Some(t) = over.dtype.filter(|&t| t != dtype) {
                return Err(StoreError::setting(
                    path,
                    StoreSetting::Dtype,
                    format!("{t} contradicts the file name's {dtype}; rename the file or drop it"),
                ));
            }
        }
        let dims = over.dims.or(from_name.map(|n| n.0)).ok_or_else(|| {
            StoreError::new(
                path,
                Wording::from("dims unknown: give ")
                    .term(StoreSetting::Dims)
                    .text(" X Y Z or name the file like name_XxYxZ_uint8.raw"),
            )
        })?;
        let dtype = over.dtype.or(from_name.map(|n| n.1)).ok_or_else(|| {
            StoreError::new(
                path,
                Wording::from("dtype unknown: give ")
                    .term(StoreSetting::Dtype)
                    .text(" or name the file like name_XxYxZ_uint8.raw"),
            )
        })?;
        let info = SourceInfo {
            dims,
            dtype,
            spacing: over.spacing.unwrap_or([1.0; 3]),
        };
        validate_info(path, &info)?;
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open", e))?;
        let gz = file_name.to_ascii_lowercase().ends_with(".gz");
        if !gz {
            let len = file
                .metadata()
                .map_err(|e| StoreError::io(path, "cannot stat", e))?
                .len();
            let want = info.volume_bytes().unwrap_or(u64::MAX);
            if len != want {
                return Err(StoreError::new(
                    path,
                    format!(
                        "file is {len} bytes but {}x{}x{} {} needs {want}",
                        dims[0], dims[1], dims[2], dtype
                    ),
                ));
            }
        }
        let buffered = BufReader::with_capacity(1 << 20, file);
        let reader: Box<dyn Read + Send> = if gz {
            Box::new(BufReader::with_capacity(
                1 << 20,
                flate2::read::MultiGzDecoder::new(buffered),
            ))
        } else {
            Box::new(buffered)
        };
        Ok(RawSource {
            path: path.to_path_buf(),
            info,
            reader,
        })
    }
}

impl VolumeSource for RawSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Raw
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        read_exact_or_short(&mut self.reader, buf, &self.path)
    }
}

/// `read_exact` with an error that says the file is too short.
pub(crate) fn read_exact_or_short(r: &mut dyn Read, buf: &mut [u8], path: &Path) -> Result<()> {
    r.read_exact(buf).map_err(|e| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            StoreError::new(
                path,
                "file ends before the volume does (too short for its dims)",
            )
        } else {
            StoreError::io(path, "cannot read", e)
        }
    })
}
