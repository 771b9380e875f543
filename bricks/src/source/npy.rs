//! NumPy `.npy` arrays: a magic, a version, a header dict (`descr`, `fortran_order`,
//! `shape`) and the raw array. A 3-D array in C order of shape (Z, Y, X) has X fastest, as
//! the store does; in Fortran order the shape is (X, Y, Z).

use super::raw::read_exact_or_short;
use super::{validate_info, SourceInfo, VolumeSource};
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// The first six bytes of every `.npy` file.
const MAGIC: &[u8; 6] = b"\x93NUMPY";
/// Longest header read (NumPy writes a few hundred bytes).
const MAX_HEADER: usize = 1 << 16;

/// A 3-D `.npy` array of u8, u16, i16 or f32, either byte order, streamed Z-slice by slice.
pub(crate) struct NpySource {
    path: PathBuf,
    info: SourceInfo,
    reader: BufReader<File>,
    big_endian: bool,
}

impl NpySource {
    /// Opens `path` and reads its header; the array must be 3-D and of a supported type.
    pub(crate) fn open(path: &Path) -> Result<NpySource> {
        let bad = |m: String| StoreError::new(path, m);
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open", e))?;
        let file_len = file
            .metadata()
            .map_err(|e| StoreError::io(path, "cannot stat", e))?
            .len();
        let mut reader = BufReader::with_capacity(1 << 20, file);
        let mut pre = [0u8; 10];
        reader
            .read_exact(&mut pre)
            .map_err(|_| bad("too short for a .npy header".into()))?;
        if &pre[..6] != MAGIC {
            return Err(bad("not a NumPy .npy file (no \\x93NUMPY magic)".into()));
        }
        // Version 1 has a u16 header length, versions 2 and 3 a u32.
        let (hlen, used) = match pre[6] {
            1 => (u16::from_le_bytes([pre[8], pre[9]]) as usize, 10),
            2 | 3 => {
                let mut more = [0u8; 2];
                reader
                    .read_exact(&mut more)
                    .map_err(|_| bad("too short for a .npy header".into()))?;
                (
                    u32::from_le_bytes([pre[8], pre[9], more[0], more[1]]) as usize,
                    12,
                )
            }
            v => return Err(bad(format!(".npy format version {v} is not supported"))),
        };
        if hlen > MAX_HEADER {
            return Err(bad(format!(".npy header of {hlen} bytes is too long")));
        }
        let mut text = vec![0u8; hlen];
        reader
            .read_exact(&mut text)
            .map_err(|_| bad("file ends inside the .npy header".into()))?;
        let text = String::from_utf8_lossy(&text).into_owned();
        let header = Header::parse(&text).map_err(|m| bad(format!(".npy header: {m}")))?;
        let (dtype, big_endian) = dtype_of(&header.descr).ok_or_else(|| {
            bad(format!(
                ".npy dtype '{}' is not supported; supported: uint8, uint16, int16, float32",
                header.descr
            ))
        })?;
        if header.shape.len() != 3 {
            return Err(bad(format!(
                ".npy array has {} dimensions (shape {:?}); a 3-D volume is needed",
                header.shape.len(),
                header.shape
            )));
        }
        let s = &header.shape;
        let dims = if header.fortran_order {
            [s[0], s[1], s[2]]
        } else {
            [s[2], s[1], s[0]]
        };
        let info = SourceInfo {
            dims,
            dtype,
            spacing: [1.0; 3],
        };
        validate_info(path, &info)?;
        let need = info.volume_bytes().unwrap_or(u64::MAX);
        if (used + hlen) as u64 + need > file_len {
            return Err(bad(format!(
                "file is {file_len} bytes, too short for the {need} bytes its shape needs"
            )));
        }
        Ok(NpySource {
            path: path.to_path_buf(),
            info,
            reader,
            big_endian,
        })
    }
}

impl VolumeSource for NpySource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Npy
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

/// The header dict's three fields.
#[derive(Debug, PartialEq)]
struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<u64>,
}

impl Header {
    /// Parses `{'descr': '<u2', 'fortran_order': False, 'shape': (3, 4, 5), }` (a Python
    /// literal; the keys in any order).
    fn parse(text: &str) -> std::result::Result<Header, String> {
        let value_after = |key: &str| -> std::result::Result<&str, String> {
            let at = text
                .find(&format!("'{key}'"))
                .or_else(|| text.find(&format!("\"{key}\"")))
                .ok_or_else(|| format!("no '{key}'"))?;
            let rest = &text[at + key.len() + 2..];
            let colon = rest
                .find(':')
                .ok_or_else(|| format!("no value for '{key}'"))?;
            Ok(rest[colon + 1..].trim_start())
        };
        let d = value_after("descr")?;
        let quote = d.chars().next().filter(|c| *c == '\'' || *c == '"');
        let descr = quote
            .and_then(|q| d[1..].split(q).next())
            .ok_or("'descr' is not a plain type string (a structured dtype?)")?
            .to_string();
        let f = value_after("fortran_order")?;
        let fortran_order = if f.starts_with("True") {
            true
        } else if f.starts_with("False") {
            false
        } else {
            return Err("'fortran_order' is neither True nor False".into());
        };
        let s = value_after("shape")?;
        let inner = s
            .strip_prefix('(')
            .and_then(|s| s.split(')').next())
            .ok_or("'shape' is not a tuple")?;
        let shape = inner
            .split(',')
            .map(str::trim)
            .filter(|p| !p.is_empty())
            .map(|p| p.trim_end_matches('L').parse::<u64>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|_| format!("'shape' ({inner}) is not a tuple of sizes"))?;
        Ok(Header {
            descr,
            fortran_order,
            shape,
        })
    }
}

/// The store type and byte order of a NumPy type string (`<u2`, `|u1`, `>f4`, …).
fn dtype_of(descr: &str) -> Option<(Dtype, bool)> {
    let (order, code) = descr.split_at_checked(1)?;
    let big = match order {
        "<" | "|" | "=" => false,
        ">" => true,
        _ => return None,
    };
    let t = match code {
        "u1" | "b1" => Dtype::U8,
        "u2" => Dtype::U16,
        "i2" => Dtype::I16,
        "f4" => Dtype::F32,
        _ => return None,
    };
    Some((t, big))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_numpy_writes_parse() {
        let h = Header::parse("{'descr': '<u2', 'fortran_order': False, 'shape': (3, 4, 5), }")
            .unwrap();
        assert_eq!(
            h,
            Header {
                descr: "<u2".into(),
                fortran_order: false,
                shape: vec![3, 4, 5]
            }
        );
        let h = Header::parse("{'shape': (7,), 'fortran_order': True, 'descr': '>f4'}").unwrap();
        assert_eq!((h.shape, h.fortran_order), (vec![7], true));
        assert_eq!(dtype_of(">f4"), Some((Dtype::F32, true)));
        assert_eq!(dtype_of("|u1"), Some((Dtype::U8, false)));
        assert_eq!(dtype_of("<f8"), None);
        assert!(
            Header::parse("{'descr': [('a', '<u2')], 'fortran_order': False, 'shape': (2,)}")
                .is_err()
        );
    }
}
