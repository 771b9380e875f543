//! Single-file NIfTI volumes (`.nii`, `.nii.gz`), NIfTI-1 and NIfTI-2, either byte order.
//!
//! Only what the store keeps is read: dims, datatype, voxel spacing, where the voxels
//! start, and the orientation (the sform, else the qform: the voxel-to-patient RAS+ axes,
//! for named views). Intent is ignored, as are header extensions, which are skipped with the
//! rest of the bytes before `vox_offset`.

use super::raw::read_exact_or_short;
use super::{validate_info, SourceAxes, SourceInfo, VolumeSource};
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use crate::setting::StoreSetting;
use crate::wording::Wording;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// Header size, and the value of its first field, in NIfTI-1.
const NIFTI1_HEADER_BYTES: usize = 348;
/// Header size, and the value of its first field, in NIfTI-2.
const NIFTI2_HEADER_BYTES: usize = 540;

/// Read buffer, as for raw sources.
const BUF_BYTES: usize = 1 << 20;

/// A single-file NIfTI-1 or NIfTI-2 volume, plain or gzip-compressed, streamed Z-slice by
/// Z-slice (NIfTI's first axis is the fastest, as ours is).
///
/// Voxels come out as stored: `scl_slope` and `scl_inter` are ignored, because the store
/// keeps the file's own type and values (scaling a u16 CT to f32 would double its size and
/// lose the integer type's exact tables); a caller that needs calibrated values must apply
/// them itself.
pub(crate) struct NiftiSource {
    path: PathBuf,
    info: SourceInfo,
    reader: Box<dyn Read + Send>,
    /// Whether voxels must be byte-swapped to become little-endian.
    big_endian: bool,
    /// The voxel-to-patient linear map (rows x, y, z), if the header gives one.
    affine: Option<[[f64; 3]; 3]>,
    /// The time axis and the time point picked, for a 4-D series.
    axes: Option<SourceAxes>,
}

/// The header fields used, read from either version's layout.
struct Header {
    /// NIfTI version, 1 or 2, for messages.
    version: u8,
    /// Bytes of the fixed header (348 or 540), already consumed from the stream.
    len: u64,
    big_endian: bool,
    magic: [u8; 4],
    datatype: i16,
    dim: [i64; 8],
    pixdim: [f64; 8],
    /// `vox_offset`, clamped up to the header size as niftilib does for single files.
    vox_offset: u64,
    /// `qform_code`, `sform_code`.
    codes: [i64; 2],
    /// `quatern_b`, `quatern_c`, `quatern_d`.
    quatern: [f64; 3],
    /// `srow_x`, `srow_y`, `srow_z` without their offsets.
    srow: [[f64; 3]; 3],
}

impl Header {
    /// The voxel-to-patient linear map: the sform when its code is set, else the qform (the
    /// quaternion's rotation × pixdim, the last column × qfac), else none.
    fn affine(&self) -> Option<[[f64; 3]; 3]> {
        let m = if self.codes[1] > 0 {
            self.srow
        } else if self.codes[0] > 0 {
            let [b, c, d] = self.quatern;
            let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
            let r = [
                [
                    a * a + b * b - c * c - d * d,
                    2.0 * (b * c - a * d),
                    2.0 * (b * d + a * c),
                ],
                [
                    2.0 * (b * c + a * d),
                    a * a + c * c - b * b - d * d,
                    2.0 * (c * d - a * b),
                ],
                [
                    2.0 * (b * d - a * c),
                    2.0 * (c * d + a * b),
                    a * a + d * d - c * c - b * b,
                ],
            ];
            let qfac = if self.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
            let s = [self.pixdim[1], self.pixdim[2], self.pixdim[3] * qfac];
            r.map(|row| [row[0] * s[0], row[1] * s[1], row[2] * s[2]])
        } else {
            return None;
        };
        m.iter().flatten().all(|v| v.is_finite()).then_some(m)
    }
}

impl NiftiSource {
    /// Opens `path`, decompressing on the fly if it starts with the gzip magic (whatever its
    /// name), reads the header, and skips to the first voxel of time point `t` (default 0;
    /// a 4-D series holds several).
    pub(crate) fn open(path: &Path, t: Option<u64>) -> Result<NiftiSource> {
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open", e))?;
        let file_len = file
            .metadata()
            .map_err(|e| StoreError::io(path, "cannot stat", e))?
            .len();
        let mut buffered = BufReader::with_capacity(BUF_BYTES, file);
        // Sniffing rather than trusting the name also handles a gzipped file named `.nii`.
        let gz = buffered
            .fill_buf()
            .map_err(|e| StoreError::io(path, "cannot read", e))?
            .starts_with(&[0x1f, 0x8b]);
        let mut reader: Box<dyn Read + Send> = if gz {
            Box::new(flate2::bufread::MultiGzDecoder::new(buffered))
        } else {
            Box::new(buffered)
        };

        let h = read_header(&mut reader, path)?;
        match &h.magic {
            b"n+1\0" | b"n+2\0" => {}
            b"ni1\0" | b"ni2\0" => {
                return Err(StoreError::new(
                    path,
                    "two-file NIfTI (.hdr + .img) is not supported; convert it to a single .nii",
                ))
            }
            _ => {
                return Err(StoreError::new(
                    path,
                    format!(
                        "not a single-file NIfTI-{}: no n+{} magic (an Analyze 7.5 header?)",
                        h.version, h.version
                    ),
                ))
            }
        }
        let dtype = dtype_of(path, h.datatype)?;
        let (dims, times) = dims_of(path, &h.dim)?;
        let time = t.unwrap_or(0);
        if time >= times {
            return Err(StoreError::setting(
                path,
                StoreSetting::TimePoint,
                format!("{time}: the file has time points 0..{}", times - 1),
            ));
        }
        let spacing = [1, 2, 3].map(|i| {
            // As niftilib: a zero or non-finite spacing means "unknown", not an error; the
            // sign only flips an axis, which spacing does not carry.
            let s = h.pixdim[i].abs();
            if s.is_finite() && s > 0.0 {
                s
            } else {
                1.0
            }
        });
        let info = SourceInfo {
            dims,
            dtype,
            spacing,
        };
        validate_info(path, &info)?;
        let volume_bytes = info.volume_bytes().unwrap_or(u64::MAX);
        // The volumes of earlier time points come first.
        let before = volume_bytes.saturating_mul(time);
        // A plain file's length is known, so a short one fails now rather than after a long
        // partial conversion.
        let fits = matches!(
            h.vox_offset.checked_add(before).and_then(|o| o.checked_add(volume_bytes)),
            Some(end) if end <= file_len
        );
        if !gz && !fits {
            return Err(StoreError::new(
                path,
                format!(
                    "file is {file_len} bytes, too short for {volume_bytes} bytes of voxels \
                     starting at vox_offset {}",
                    h.vox_offset
                ),
            ));
        }
        // Read and discard rather than seek, so that gzip streams work the same way.
        let skip = (h.vox_offset - h.len).saturating_add(before);
        let skipped = io::copy(&mut (&mut reader).take(skip), &mut io::sink())
            .map_err(|e| StoreError::io(path, "cannot read", e))?;
        if skipped < skip {
            return Err(StoreError::new(
                path,
                format!("file ends before vox_offset {}", h.vox_offset),
            ));
        }
        let axes = (times > 1).then(|| SourceAxes {
            names: ["t", "z", "y", "x"].map(String::from).to_vec(),
            picked: vec![("t".into(), time)],
        });
        Ok(NiftiSource {
            path: path.to_path_buf(),
            info,
            reader,
            big_endian: h.big_endian,
            affine: h.affine(),
            axes,
        })
    }
}

impl VolumeSource for NiftiSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn patient_axes(&self) -> Option<[[f64; 3]; 3]> {
        self.affine
    }

    fn axes(&self) -> Option<&SourceAxes> {
        self.axes.as_ref()
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Nifti
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        read_exact_or_short(&mut self.reader, buf, &self.path)?;
        let size = self.info.dtype.size();
        if self.big_endian && size > 1 {
            buf.chunks_exact_mut(size).for_each(<[u8]>::reverse);
        }
        Ok(())
    }
}

/// Reads the fixed header. Its first field, the header size, is 348 (NIfTI-1) or 540
/// (NIfTI-2) in the file's byte order, so it gives both the version and the endianness.
fn read_header(r: &mut dyn Read, path: &Path) -> Result<Header> {
    let mut b = [0u8; NIFTI2_HEADER_BYTES];
    read_header_bytes(r, &mut b[..4], path)?;
    let first = [b[0], b[1], b[2], b[3]];
    let (version, big_endian) = match (i32::from_le_bytes(first), i32::from_be_bytes(first)) {
        (348, _) => (1, false),
        (_, 348) => (1, true),
        (540, _) => (2, false),
        (_, 540) => (2, true),
        (le, _) => {
            return Err(StoreError::new(
                path,
                format!("not a NIfTI file: header size field is {le}, not 348 or 540"),
            ))
        }
    };
    let len = if version == 1 {
        NIFTI1_HEADER_BYTES
    } else {
        NIFTI2_HEADER_BYTES
    };
    read_header_bytes(r, &mut b[4..len], path)?;
    let f = Fields { b: &b, big_endian };
    Ok(if version == 1 {
        // NIfTI-1 offsets: dim 40, datatype 70, pixdim 76, vox_offset 108, magic 344.
        let off = f.f32(108);
        if !off.is_finite() {
            return Err(StoreError::new(
                path,
                "NIfTI vox_offset is not a finite number",
            ));
        }
        Header {
            version,
            len: len as u64,
            big_endian,
            magic: f.bytes(344),
            datatype: f.i16(70),
            dim: std::array::from_fn(|i| i64::from(f.i16(40 + 2 * i))),
            pixdim: std::array::from_fn(|i| f64::from(f.f32(76 + 4 * i))),
            // `as` saturates (negative to 0), and the clamp then lifts it to the header size.
            vox_offset: (off as u64).max(len as u64),
            // qform_code 252, sform_code 254, quatern_b..d 256, srow_x/y/z 280/296/312.
            codes: [i64::from(f.i16(252)), i64::from(f.i16(254))],
            quatern: [0, 1, 2].map(|i| f64::from(f.f32(256 + 4 * i))),
            srow: [0, 1, 2].map(|r| [0, 1, 2].map(|c| f64::from(f.f32(280 + 16 * r + 4 * c)))),
        }
    } else {
        // NIfTI-2 offsets: magic 4, datatype 12, dim 16, pixdim 104, vox_offset 168.
        Header {
            version,
            len: len as u64,
            big_endian,
            magic: f.bytes(4),
            datatype: f.i16(12),
            dim: std::array::from_fn(|i| f.i64(16 + 8 * i)),
            pixdim: std::array::from_fn(|i| f.f64(104 + 8 * i)),
            vox_offset: u64::try_from(f.i64(168)).unwrap_or(0).max(len as u64),
            // qform_code 344, sform_code 348 (int32), quatern_b..d 352, srow_x/y/z 400/432/464.
            codes: [i64::from(f.i32(344)), i64::from(f.i32(348))],
            quatern: [0, 1, 2].map(|i| f.f64(352 + 8 * i)),
            srow: [0, 1, 2].map(|r| [0, 1, 2].map(|c| f.f64(400 + 32 * r + 8 * c))),
        }
    })
}

/// `read_exact` with an error that says the header, not the volume, is cut short.
fn read_header_bytes(r: &mut dyn Read, buf: &mut [u8], path: &Path) -> Result<()> {
    r.read_exact(buf).map_err(|e| {
        if e.kind() == io::ErrorKind::UnexpectedEof {
            StoreError::new(path, "file is too short for a NIfTI header")
        } else {
            StoreError::io(path, "cannot read", e)
        }
    })
}

/// Fixed-offset numbers of a header buffer in its byte order. Offsets are constants within
/// the buffer, so indexing cannot fail.
struct Fields<'a> {
    b: &'a [u8; NIFTI2_HEADER_BYTES],
    big_endian: bool,
}

impl Fields<'_> {
    fn bytes<const N: usize>(&self, off: usize) -> [u8; N] {
        std::array::from_fn(|i| self.b[off + i])
    }

    fn ordered<const N: usize>(&self, off: usize) -> [u8; N] {
        let mut a = self.bytes::<N>(off);
        if self.big_endian {
            a.reverse();
        }
        a
    }

    fn i16(&self, off: usize) -> i16 {
        i16::from_le_bytes(self.ordered(off))
    }

    fn i32(&self, off: usize) -> i32 {
        i32::from_le_bytes(self.ordered(off))
    }

    fn i64(&self, off: usize) -> i64 {
        i64::from_le_bytes(self.ordered(off))
    }

    fn f32(&self, off: usize) -> f32 {
        f32::from_le_bytes(self.ordered(off))
    }

    fn f64(&self, off: usize) -> f64 {
        f64::from_le_bytes(self.ordered(off))
    }
}

/// Maps the NIfTI datatype code to ours.
fn dtype_of(path: &Path, code: i16) -> Result<Dtype> {
    Ok(match code {
        2 => Dtype::U8,
        4 => Dtype::I16,
        512 => Dtype::U16,
        16 => Dtype::F32,
        _ => {
            let name = match code {
                1 => "binary",
                8 => "int32",
                32 => "complex64",
                64 => "float64",
                128 => "rgb24",
                256 => "int8",
                768 => "uint32",
                1024 => "int64",
                1280 => "uint64",
                1536 => "float128",
                1792 => "complex128",
                2048 => "complex256",
                2304 => "rgba32",
                _ => "unknown",
            };
            return Err(StoreError::new(
                path,
                format!(
                    "unsupported NIfTI datatype {code} ({name}); supported: uint8, int16, \
                     uint16, float32"
                ),
            ));
        }
    })
}

/// Dims from `dim[1..=3]` and the time points along `dim[4]` (1 for a 3-D file). `dim[0]`
/// must be 3, or up to 7 with every axis after the fourth of size 1.
fn dims_of(path: &Path, dim: &[i64; 8]) -> Result<([u64; 3], u64)> {
    let rank = dim[0];
    let extra_ok = (3..=7).contains(&rank)
        && (rank < 5 || dim[5..=rank as usize].iter().all(|&d| d == 1))
        && (rank < 4 || dim[4] >= 1);
    if !extra_ok {
        let shown: Vec<String> = dim[1..=rank.clamp(0, 7) as usize]
            .iter()
            .map(i64::to_string)
            .collect();
        return Err(StoreError::new(
            path,
            Wording::from(format!(
                "NIfTI image has {rank} dimensions (sizes {}); \
                 a 3-D volume or a 4-D series of them (pick one with ",
                shown.join("x")
            ))
            .term(StoreSetting::TimePoint)
            .text(" N) is supported"),
        ));
    }
    let mut out = [0u64; 3];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u64::try_from(dim[i + 1]).map_err(|_| {
            StoreError::new(
                path,
                format!("NIfTI dim[{}] is negative ({})", i + 1, dim[i + 1]),
            )
        })?;
    }
    let times = if rank >= 4 { dim[4] as u64 } else { 1 };
    Ok((out, times))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// What a test file declares.
    struct Spec {
        version: u8,
        big: bool,
        datatype: i16,
        dim: [i64; 8],
        pixdim: [f64; 8],
        vox_offset: i64,
        magic: [u8; 4],
    }

    impl Spec {
        fn new(version: u8, big: bool, datatype: i16) -> Spec {
            Spec {
                version,
                big,
                datatype,
                dim: [3, 3, 4, 5, 1, 1, 1, 1],
                pixdim: [1.0, 0.5, -2.0, 0.0, 1.0, 1.0, 1.0, 1.0],
                vox_offset: 352 + 192 * i64::from(version - 1),
                magic: if version == 1 { *b"n+1\0" } else { *b"n+2\0" },
            }
        }

        /// The header, its 4-byte extension flag, padding up to `vox_offset`, then `data`.
        fn file(&self, data: &[u8]) -> Vec<u8> {
            let mut h = vec![0u8; if self.version == 1 { 348 } else { 540 }];
            let big = self.big;
            let put = |h: &mut [u8], off: usize, le: &[u8]| {
                let mut v = le.to_vec();
                if big {
                    v.reverse();
                }
                h[off..off + v.len()].copy_from_slice(&v);
            };
            if self.version == 1 {
                put(&mut h, 0, &348i32.to_le_bytes());
                put(&mut h, 70, &self.datatype.to_le_bytes());
                for i in 0..8 {
                    put(&mut h, 40 + 2 * i, &(self.dim[i] as i16).to_le_bytes());
                    put(&mut h, 76 + 4 * i, &(self.pixdim[i] as f32).to_le_bytes());
                }
                put(&mut h, 108, &(self.vox_offset as f32).to_le_bytes());
                put(&mut h, 112, &2.0f32.to_le_bytes()); // scl_slope, which must be ignored
                h[344..348].copy_from_slice(&self.magic);
            } else {
                put(&mut h, 0, &540i32.to_le_bytes());
                h[4..8].copy_from_slice(&self.magic);
                h[8..12].copy_from_slice(b"\r\n\x1a\n");
                put(&mut h, 12, &self.datatype.to_le_bytes());
                for i in 0..8 {
                    put(&mut h, 16 + 8 * i, &self.dim[i].to_le_bytes());
                    put(&mut h, 104 + 8 * i, &self.pixdim[i].to_le_bytes());
                }
                put(&mut h, 168, &self.vox_offset.to_le_bytes());
            }
            let start = (self.vox_offset.max(h.len() as i64)) as usize;
            h.resize(start, 0);
            h.extend(data);
            h
        }
    }

    /// Voxels of `dtype` as (little-endian, stored-order) bytes.
    fn voxels(dtype: Dtype, count: usize, big: bool) -> (Vec<u8>, Vec<u8>) {
        let mut le = Vec::new();
        for i in 0..count {
            match dtype {
                Dtype::U8 => le.push(i as u8 ^ 0xa5),
                Dtype::U16 => le.extend((60_000 - i as u16).to_le_bytes()),
                Dtype::I16 => le.extend((i as i16 * 257 - 5000).to_le_bytes()),
                Dtype::F32 => le.extend((i as f32 * -1.25 + 0.1).to_le_bytes()),
            }
        }
        let mut stored = le.clone();
        if big {
            stored
                .chunks_exact_mut(dtype.size())
                .for_each(<[u8]>::reverse);
        }
        (le, stored)
    }

    fn gzip(data: &[u8]) -> Vec<u8> {
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        enc.write_all(data).unwrap();
        enc.finish().unwrap()
    }

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    fn read_all(src: &mut NiftiSource) -> Result<Vec<u8>> {
        let mut buf = vec![0u8; src.info().volume_bytes().unwrap() as usize];
        src.read_slices(&mut buf)?;
        Ok(buf)
    }

    #[test]
    fn reads_both_versions_endians_types_plain_and_gzip() {
        let dir = tempfile::tempdir().unwrap();
        for (code, dtype) in [
            (2, Dtype::U8),
            (4, Dtype::I16),
            (512, Dtype::U16),
            (16, Dtype::F32),
        ] {
            for version in [1, 2] {
                for big in [false, true] {
                    for gz in [false, true] {
                        let (le, stored) = voxels(dtype, 60, big);
                        let spec = Spec::new(version, big, code);
                        let mut file = spec.file(&stored);
                        let name = if gz {
                            file = gzip(&file);
                            "v.nii.gz"
                        } else {
                            "v.nii"
                        };
                        let p = write(dir.path(), name, &file);
                        let mut src = NiftiSource::open(&p, None).unwrap();
                        assert_eq!(src.info().dims, [3, 4, 5]);
                        assert_eq!(src.info().dtype, dtype);
                        assert_eq!(src.info().spacing, [0.5, 2.0, 1.0]);
                        let sb = src.info().slice_bytes().unwrap() as usize;
                        let mut got = vec![0u8; 5 * sb];
                        src.read_slices(&mut got[..sb]).unwrap();
                        src.read_slices(&mut got[sb..]).unwrap();
                        assert_eq!(got, le, "v{version} {dtype} big={big} gz={gz}");
                    }
                }
            }
        }
    }

    #[test]
    fn honours_vox_offset_and_single_time_point() {
        let dir = tempfile::tempdir().unwrap();
        let (le, stored) = voxels(Dtype::U8, 60, false);
        // An extension block between header and voxels is skipped.
        let mut spec = Spec::new(1, false, 2);
        spec.vox_offset = 1024;
        spec.dim = [4, 3, 4, 5, 1, 7, 7, 7];
        spec.pixdim[1] = f64::NAN;
        let p = write(dir.path(), "a.nii", &spec.file(&stored));
        let mut src = NiftiSource::open(&p, None).unwrap();
        assert_eq!(src.info().spacing, [1.0, 2.0, 1.0]);
        assert_eq!(read_all(&mut src).unwrap(), le);
        // vox_offset 0 means "right after the header", as in niftilib.
        let mut spec = Spec::new(2, true, 2);
        spec.vox_offset = 0;
        let p = write(dir.path(), "b.nii.gz", &gzip(&spec.file(&stored)));
        let mut src = NiftiSource::open(&p, None).unwrap();
        assert_eq!(read_all(&mut src).unwrap(), le);
    }

    #[test]
    fn truncated_data_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let (_, stored) = voxels(Dtype::I16, 60, true);
        let file = Spec::new(1, true, 4).file(&stored[..stored.len() - 1]);
        let p = write(dir.path(), "a.nii", &file);
        let e = NiftiSource::open(&p, None).err().unwrap();
        assert!(e.to_string().contains("too short"), "{e}");
        let p = write(dir.path(), "b.nii.gz", &gzip(&file));
        let mut src = NiftiSource::open(&p, None).unwrap();
        let e = read_all(&mut src).unwrap_err();
        assert_eq!(e.path, p);
        let z = gzip(&Spec::new(1, true, 4).file(&stored));
        let p = write(dir.path(), "c.nii.gz", &z[..z.len() / 2]);
        let mut src = NiftiSource::open(&p, None).unwrap();
        assert!(read_all(&mut src).is_err());
    }

    #[test]
    fn bad_headers_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let data = [0u8; 120];
        let with = |f: &dyn Fn(&mut Spec)| {
            let mut s = Spec::new(1, false, 2);
            f(&mut s);
            s.file(&data)
        };
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (b"garbage, not a header at all".to_vec(), "not a NIfTI"),
            (
                b"\x5c\x01\x00\x00 cut".to_vec(),
                "too short for a NIfTI header",
            ),
            (Vec::new(), "too short for a NIfTI header"),
            (vec![0x5a; 2000], "not a NIfTI"),
            (with(&|s| s.datatype = 64), "float64"),
            (with(&|s| s.datatype = 0), "datatype 0"),
            (with(&|s| s.magic = *b"ni1\0"), "two-file"),
            (with(&|s| s.magic = *b"abcd"), "magic"),
            (with(&|s| s.dim[0] = 2), "2 dimensions"),
            (with(&|s| s.dim[0] = 9), "9 dimensions"),
            (with(&|s| s.dim[0] = -1), "-1 dimensions"),
            (with(&|s| s.dim = [5, 3, 4, 5, 1, 2, 1, 1]), "5 dimensions"),
            (with(&|s| s.dim = [4, 3, 4, 5, 0, 1, 1, 1]), "4 dimensions"),
            (with(&|s| s.dim[2] = -4), "negative"),
            (with(&|s| s.dim[2] = 0), "at least 1"),
            (
                {
                    let mut s = Spec::new(2, false, 2);
                    s.dim = [3, 1 << 40, 1 << 40, 1 << 40, 1, 1, 1, 1];
                    s.file(&data)
                },
                "overflow",
            ),
            (
                {
                    // Patched after building, so the test does not pad to 1 PiB itself.
                    let mut f = Spec::new(2, true, 2).file(&data);
                    f[168..176].copy_from_slice(&(1i64 << 50).to_be_bytes());
                    f
                },
                "too short",
            ),
        ];
        for (i, (bytes, want)) in cases.iter().enumerate() {
            let p = write(dir.path(), &format!("bad{i}.nii"), bytes);
            match NiftiSource::open(&p, None) {
                Ok(_) => panic!("case {i} opened"),
                Err(e) => assert!(e.to_string().contains(want), "case {i}: {e}"),
            }
        }
        // Not gzip after all, though it starts like it.
        let p = write(dir.path(), "fake.nii.gz", &[0x1f, 0x8b, 1, 2, 3]);
        assert!(NiftiSource::open(&p, None).is_err());
    }

    /// A 4-D series: `--t` picks the time point, past the last is an error naming the range.
    #[test]
    fn a_time_series_gives_the_volume_picked() {
        let dir = tempfile::tempdir().unwrap();
        let data: Vec<u8> = (0..120).collect();
        let mut spec = Spec::new(1, false, 2);
        spec.dim = [4, 3, 4, 5, 2, 1, 1, 1];
        let p = write(dir.path(), "t.nii", &spec.file(&data));
        for (t, want) in [(None, &data[..60]), (Some(1), &data[60..])] {
            let mut src = NiftiSource::open(&p, t).unwrap();
            assert_eq!(src.info().dims, [3, 4, 5]);
            assert_eq!(read_all(&mut src).unwrap(), want, "t {t:?}");
            assert_eq!(
                src.axes().unwrap().picked,
                vec![("t".into(), t.unwrap_or(0))]
            );
        }
        let e = NiftiSource::open(&p, Some(2)).err().unwrap();
        assert!(e.to_string().contains("0..1"), "{e}");
    }

    /// Every prefix and many corruptions of valid files: errors, never panics.
    #[test]
    fn never_panics_on_damaged_files() {
        let dir = tempfile::tempdir().unwrap();
        let (_, stored) = voxels(Dtype::U16, 60, true);
        let p = dir.path().join("f.nii");
        let try_open = |bytes: &[u8]| {
            std::fs::write(&p, bytes).unwrap();
            if let Ok(mut src) = NiftiSource::open(&p, None) {
                if let Some(n) = src.info().volume_bytes().filter(|&n| n <= 1 << 16) {
                    let _ = src.read_slices(&mut vec![0; n as usize]);
                }
            }
        };
        for version in [1, 2] {
            let plain = Spec::new(version, true, 512).file(&stored);
            let packed = gzip(&plain);
            for good in [&plain, &packed] {
                for len in 0..good.len() {
                    try_open(&good[..len]);
                }
                let mut seed = 0x9e37_79b9_7f4a_7c15u64;
                for _ in 0..1500 {
                    let mut bytes = good.clone();
                    for _ in 0..3 {
                        seed ^= seed << 13;
                        seed ^= seed >> 7;
                        seed ^= seed << 17;
                        // Most damage lands in the header, where the parsing is.
                        let span = if seed & 1 == 0 {
                            bytes.len()
                        } else {
                            560.min(bytes.len())
                        };
                        let i = (seed % span as u64) as usize;
                        bytes[i] = (seed >> 32) as u8;
                    }
                    try_open(&bytes);
                }
            }
        }
    }
}
