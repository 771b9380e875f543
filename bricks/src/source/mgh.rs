//! FreeSurfer MGH volumes (`.mgh`, and `.mgz`, the same gzip-compressed): a 284-byte
//! big-endian header (version 1, width, height, depth, frames, type, dof, the RAS-good
//! flag, spacing, the direction cosines and centre), then the voxels, big-endian, width
//! fastest, frame after frame. A file of several frames takes `--t` as OME-Zarr does.

use super::raw::read_exact_or_short;
use super::{validate_info, SourceAxes, SourceInfo, VolumeSource};
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use crate::setting::StoreSetting;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// Bytes of the header before the voxels.
const HEADER_BYTES: usize = 284;

/// An MGH volume, plain or gzip-compressed, streamed Z-slice by Z-slice.
pub(crate) struct MghSource {
    path: PathBuf,
    info: SourceInfo,
    reader: Box<dyn Read + Send>,
    /// The voxel-to-patient (RAS) map when the header says its directions are good.
    affine: Option<[[f64; 3]; 3]>,
    /// The frame axis and the frame picked, for a file of several.
    axes: Option<SourceAxes>,
}

impl MghSource {
    /// Opens `path` (gzip sniffed, whatever its name) and skips to frame `t` (default 0).
    pub(crate) fn open(path: &Path, t: Option<u64>) -> Result<MghSource> {
        let bad = |m: String| StoreError::new(path, m);
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open", e))?;
        let mut buffered = BufReader::with_capacity(1 << 20, file);
        let gz = buffered
            .fill_buf()
            .map_err(|e| StoreError::io(path, "cannot read", e))?
            .starts_with(&[0x1f, 0x8b]);
        let mut reader: Box<dyn Read + Send> = if gz {
            Box::new(flate2::bufread::MultiGzDecoder::new(buffered))
        } else {
            Box::new(buffered)
        };
        let mut h = [0u8; HEADER_BYTES];
        reader
            .read_exact(&mut h)
            .map_err(|_| bad("too short for an MGH header (284 bytes)".into()))?;
        let i32_at = |o: usize| i32::from_be_bytes(h[o..o + 4].try_into().unwrap());
        let f32_at = |o: usize| f64::from(f32::from_be_bytes(h[o..o + 4].try_into().unwrap()));
        if i32_at(0) != 1 {
            return Err(bad(format!(
                "not an MGH volume: version field is {}, not 1",
                i32_at(0)
            )));
        }
        let size = |o: usize, what: &str| {
            u64::try_from(i32_at(o)).map_err(|_| bad(format!("MGH {what} is negative")))
        };
        let dims = [size(4, "width")?, size(8, "height")?, size(12, "depth")?];
        let frames = size(16, "frame count")?.max(1);
        let dtype = match i32_at(20) {
            0 => Dtype::U8,
            3 => Dtype::F32,
            4 => Dtype::I16,
            1 => {
                return Err(bad(
                    "MGH type int32 is not supported; supported: uchar, short, float".into(),
                ))
            }
            c => {
                return Err(bad(format!(
                    "MGH type {c} is not supported; supported: uchar, short, float"
                )))
            }
        };
        let ras_good = i16::from_be_bytes([h[28], h[29]]) != 0;
        let spacing = [0, 1, 2].map(|i| {
            let s = f32_at(30 + 4 * i).abs();
            if s.is_finite() && s > 0.0 {
                s
            } else {
                1.0
            }
        });
        // Direction cosines: column c (x, y, z) holds axis c's (r, a, s) at 42 + 12c.
        let mdc = [0, 1, 2].map(|c| [0, 1, 2].map(|r| f32_at(42 + 12 * c + 4 * r)));
        let affine = ras_good
            .then(|| [0, 1, 2].map(|r| [0, 1, 2].map(|c| mdc[c][r] * spacing[c])))
            .filter(|m| m.iter().flatten().all(|v| v.is_finite()));
        let info = SourceInfo {
            dims,
            dtype,
            spacing,
        };
        validate_info(path, &info)?;
        let frame = t.unwrap_or(0);
        if frame >= frames {
            return Err(StoreError::setting(
                path,
                StoreSetting::TimePoint,
                format!("{frame}: the file has frames 0..{}", frames - 1),
            ));
        }
        let volume = info.volume_bytes().unwrap_or(u64::MAX);
        let skip = volume.saturating_mul(frame);
        let skipped = io::copy(&mut (&mut reader).take(skip), &mut io::sink())
            .map_err(|e| StoreError::io(path, "cannot read", e))?;
        if skipped < skip {
            return Err(bad(format!("file ends before frame {frame}")));
        }
        let axes = (frames > 1).then(|| SourceAxes {
            names: ["t", "z", "y", "x"].map(String::from).to_vec(),
            picked: vec![("t".into(), frame)],
        });
        Ok(MghSource {
            path: path.to_path_buf(),
            info,
            reader,
            affine,
            axes,
        })
    }
}

impl VolumeSource for MghSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Mgh
    }

    fn axes(&self) -> Option<&SourceAxes> {
        self.axes.as_ref()
    }

    fn patient_axes(&self) -> Option<[[f64; 3]; 3]> {
        self.affine
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        read_exact_or_short(&mut self.reader, buf, &self.path)?;
        let size = self.info.dtype.size();
        if size > 1 {
            buf.chunks_exact_mut(size).for_each(<[u8]>::reverse);
        }
        Ok(())
    }
}
