//! NRRD volumes: `.nrrd` with the data after the header, or a header (`.nhdr` or `.nrrd`)
//! naming a detached data file.
//!
//! Only what a scalar 3D volume needs is read: `type`, `dimension`, `sizes`, `spacings` or
//! `space directions`, `endian`, `encoding` (raw or gzip), `data file`, `byte skip` and
//! `line skip`. Other fields (`kinds`, `space origin`, key/value pairs, ...) are ignored,
//! since the store keeps only dims, type and spacing.

use super::raw::read_exact_or_short;
use super::{validate_info, SourceInfo, VolumeSource};
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Longest header accepted. Real headers are a few hundred bytes; the cap stops a hostile or
/// mistaken file (a binary renamed `.nrrd`) from being read whole as text.
const MAX_HEADER_BYTES: u64 = 64 * 1024;

/// Longest first line accepted: the magic is 8 bytes, so anything longer is not NRRD, and
/// saying so beats "header too long".
const MAX_MAGIC_LINE_BYTES: u64 = 64;

/// Read buffer for header and data, as for raw sources.
const BUF_BYTES: usize = 1 << 20;

/// A 3D scalar NRRD volume, streamed Z-slice by Z-slice (NRRD's first axis is the fastest,
/// as ours is).
pub(crate) struct NrrdSource {
    /// The file the voxels come from (the header itself, or its detached data file), so that
    /// a short read names the file that is short.
    data_path: PathBuf,
    info: SourceInfo,
    reader: Box<dyn Read + Send>,
    /// Whether voxels must be byte-swapped to become little-endian.
    big_endian: bool,
}

/// How the voxels are stored.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Encoding {
    Raw,
    Gzip,
}

/// `byte skip`: a count, or `-1` ("the data is the last bytes of the file", raw only).
#[derive(Clone, Copy, Debug, PartialEq)]
enum ByteSkip {
    Forward(u64),
    FromEnd,
}

/// The header fields this reader uses, as written; interpreted once the whole header is read
/// because NRRD does not fix their order.
#[derive(Default)]
struct Fields {
    dtype: Option<String>,
    dimension: Option<String>,
    sizes: Option<String>,
    spacings: Option<String>,
    space_directions: Option<String>,
    endian: Option<String>,
    encoding: Option<String>,
    data_file: Option<String>,
    byte_skip: Option<String>,
    line_skip: Option<String>,
}

impl NrrdSource {
    /// Opens the NRRD header at `path`, parses it, and positions a reader at the first voxel
    /// (in the same file or in the detached data file).
    pub(crate) fn open(path: &Path) -> Result<NrrdSource> {
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open", e))?;
        let mut header = BufReader::with_capacity(BUF_BYTES, file);
        let (fields, ended_by_blank) = read_header(&mut header, path)?;

        let dtype = parse_type(path, fields.dtype.as_deref())?;
        let dims = parse_dims(path, &fields)?;
        let spacing = parse_spacing(path, &fields)?;
        let info = SourceInfo {
            dims,
            dtype,
            spacing,
        };
        validate_info(path, &info)?;
        let big_endian = match fields.endian.as_deref().map(str::trim) {
            Some("little") => false,
            Some("big") => true,
            Some(other) => {
                return Err(StoreError::new(
                    path,
                    format!("NRRD endian '{other}' is neither 'little' nor 'big'"),
                ))
            }
            // One byte has no order; for wider types guessing would silently garble values.
            None if dtype.size() == 1 => false,
            None => {
                return Err(StoreError::new(
                    path,
                    "NRRD header has no 'endian' field, which multi-byte types need",
                ))
            }
        };
        let encoding = parse_encoding(path, fields.encoding.as_deref())?;
        let byte_skip = parse_byte_skip(path, fields.byte_skip.as_deref())?;
        if byte_skip == ByteSkip::FromEnd && encoding != Encoding::Raw {
            return Err(StoreError::new(
                path,
                "NRRD 'byte skip: -1' is only allowed with raw encoding",
            ));
        }
        let line_skip = match fields.line_skip.as_deref() {
            None => 0,
            Some(v) => v.trim().parse::<u64>().map_err(|_| {
                StoreError::new(
                    path,
                    format!("NRRD line skip '{v}' is not a non-negative integer"),
                )
            })?,
        };

        let (data_path, mut data) = match fields.data_file.as_deref() {
            Some(name) => {
                let data_path = detached_path(path, name)?;
                let file = File::open(&data_path).map_err(|e| {
                    StoreError::io(&data_path, "cannot open the NRRD header's data file", e)
                })?;
                (data_path, BufReader::with_capacity(BUF_BYTES, file))
            }
            None => {
                let is_nhdr = path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("nhdr"));
                if is_nhdr {
                    return Err(StoreError::new(
                        path,
                        "detached NRRD header (.nhdr) has no 'data file' field",
                    ));
                }
                if !ended_by_blank {
                    return Err(StoreError::new(
                        path,
                        "NRRD header ends without the blank line before the data, \
                         and names no data file",
                    ));
                }
                (path.to_path_buf(), header)
            }
        };

        // Line skip counts lines of the file as stored, before any decompression (as teem).
        skip_lines(&mut data, line_skip, &data_path)?;
        let volume_bytes = info.volume_bytes().unwrap_or(u64::MAX);
        let reader: Box<dyn Read + Send> = match encoding {
            Encoding::Raw => {
                position_raw(&mut data, byte_skip, volume_bytes, &data_path)?;
                Box::new(data)
            }
            Encoding::Gzip => {
                // Byte skip counts decompressed bytes for gzip (as teem); streamed, so a large
                // skip costs time, never memory.
                let mut dec = flate2::bufread::MultiGzDecoder::new(data);
                if let ByteSkip::Forward(n) = byte_skip {
                    skip_bytes(&mut dec, n, &data_path)?;
                }
                Box::new(dec)
            }
        };
        Ok(NrrdSource {
            data_path,
            info,
            reader,
            big_endian,
        })
    }
}

impl VolumeSource for NrrdSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Nrrd
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        read_exact_or_short(&mut self.reader, buf, &self.data_path)?;
        let size = self.info.dtype.size();
        if self.big_endian && size > 1 {
            buf.chunks_exact_mut(size).for_each(<[u8]>::reverse);
        }
        Ok(())
    }
}

/// Reads the header up to its blank line (or end of file, for a detached header), leaving
/// `r` at the first byte after it. Returns the fields and whether a blank line ended it.
fn read_header(r: &mut BufReader<File>, path: &Path) -> Result<(Fields, bool)> {
    let mut line = Vec::new();
    let n = read_line(r, &mut line, MAX_MAGIC_LINE_BYTES, path)?;
    let magic = trim_newline(&line);
    let is_magic = magic.len() == 8 && magic.starts_with(b"NRRD000") && magic[7].is_ascii_digit();
    if !is_magic || !line.ends_with(b"\n") {
        return Err(StoreError::new(
            path,
            "not an NRRD file: the first line is not NRRD000X",
        ));
    }
    let mut budget = MAX_HEADER_BYTES.saturating_sub(n);
    let mut fields = Fields::default();
    let mut line_no = 1usize;
    loop {
        line_no += 1;
        if budget == 0 {
            if r.fill_buf()
                .map_err(|e| StoreError::io(path, "cannot read", e))?
                .is_empty()
            {
                return Ok((fields, false));
            }
            return Err(header_too_long(path));
        }
        let n = read_line(r, &mut line, budget, path)?;
        if n == 0 {
            return Ok((fields, false));
        }
        if !line.ends_with(b"\n") && n == budget {
            return Err(header_too_long(path));
        }
        budget -= n;
        let text = trim_newline(&line);
        if text.is_empty() {
            return Ok((fields, true));
        }
        if text.starts_with(b"#") {
            continue;
        }
        let text = std::str::from_utf8(text).map_err(|_| {
            StoreError::new(
                path,
                format!("NRRD header line {line_no} is not UTF-8 text"),
            )
        })?;
        let Some((key, value)) = text.split_once(':') else {
            return Err(StoreError::new(
                path,
                format!("NRRD header line {line_no} is not a 'field: value' line: '{text}'"),
            ));
        };
        if value.starts_with('=') {
            continue; // "key:=value" pairs carry no geometry.
        }
        // Teem accepts both "data file" and "datafile" etc.; comparing without spaces and
        // case covers all spellings.
        let norm: String = key
            .split_whitespace()
            .collect::<String>()
            .to_ascii_lowercase();
        let slot = match norm.as_str() {
            "type" => &mut fields.dtype,
            "dimension" => &mut fields.dimension,
            "sizes" => &mut fields.sizes,
            "spacings" => &mut fields.spacings,
            "spacedirections" => &mut fields.space_directions,
            "endian" => &mut fields.endian,
            "encoding" => &mut fields.encoding,
            "datafile" => &mut fields.data_file,
            "byteskip" => &mut fields.byte_skip,
            "lineskip" => &mut fields.line_skip,
            _ => continue,
        };
        if slot.is_some() {
            return Err(StoreError::new(
                path,
                format!("NRRD field '{}' appears twice", key.trim()),
            ));
        }
        *slot = Some(value.trim().to_string());
    }
}

/// Reads one line (with its `\n`, if any) into `line`, at most `limit` bytes; returns the
/// byte count, 0 at end of file.
fn read_line(r: &mut impl BufRead, line: &mut Vec<u8>, limit: u64, path: &Path) -> Result<u64> {
    line.clear();
    let n = r
        .take(limit)
        .read_until(b'\n', line)
        .map_err(|e| StoreError::io(path, "cannot read", e))?;
    Ok(n as u64)
}

/// The line without its `\n` or `\r\n`.
fn trim_newline(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    line.strip_suffix(b"\r").unwrap_or(line)
}

/// The error for a header that does not end within the cap.
fn header_too_long(path: &Path) -> StoreError {
    StoreError::new(
        path,
        format!(
            "NRRD header is longer than {} KiB (no blank line ends it)",
            MAX_HEADER_BYTES / 1024
        ),
    )
}

/// Maps the `type` field to a dtype; NRRD spells each type several ways.
fn parse_type(path: &Path, value: Option<&str>) -> Result<Dtype> {
    let value = value.ok_or_else(|| StoreError::new(path, "NRRD header has no 'type' field"))?;
    let norm = value
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_ascii_lowercase();
    Ok(match norm.as_str() {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => Dtype::U8,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => Dtype::U16,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            Dtype::I16
        }
        "float" => Dtype::F32,
        _ => {
            return Err(StoreError::new(
                path,
                format!("unsupported NRRD type {value} (supported: uchar, ushort, short, float)"),
            ))
        }
    })
}

/// `dimension` must be 3 and `sizes` must give three counts.
fn parse_dims(path: &Path, f: &Fields) -> Result<[u64; 3]> {
    let dimension = f
        .dimension
        .as_deref()
        .ok_or_else(|| StoreError::new(path, "NRRD header has no 'dimension' field"))?;
    if dimension.trim() != "3" {
        return Err(StoreError::new(
            path,
            format!("NRRD dimension {dimension} is not supported (only 3D volumes)"),
        ));
    }
    let sizes = f
        .sizes
        .as_deref()
        .ok_or_else(|| StoreError::new(path, "NRRD header has no 'sizes' field"))?;
    let bad = || StoreError::new(path, format!("NRRD sizes '{sizes}' are not three counts"));
    let mut dims = [0u64; 3];
    let mut it = sizes.split_whitespace();
    for d in &mut dims {
        *d = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
    }
    if it.next().is_some() {
        return Err(bad());
    }
    Ok(dims)
}

/// Spacing from `space directions` (the vector lengths) or else `spacings`, default 1.
///
/// Signs only say which way an axis points, so they are dropped; NaN, `none` and 0 mean
/// "unknown" in practice, so they become 1 rather than failing the conversion.
fn parse_spacing(path: &Path, f: &Fields) -> Result<[f64; 3]> {
    let fix = |s: f64| {
        let s = s.abs();
        if s.is_finite() && s > 0.0 {
            s
        } else {
            1.0
        }
    };
    let mut out = [1.0; 3];
    if let Some(v) = f.space_directions.as_deref() {
        let norms = parse_directions(v).ok_or_else(|| {
            StoreError::new(
                path,
                format!("NRRD space directions '{v}' are not three vectors like (1,0,0) or none"),
            )
        })?;
        for (o, n) in out.iter_mut().zip(norms) {
            *o = fix(n);
        }
    } else if let Some(v) = f.spacings.as_deref() {
        let bad = || StoreError::new(path, format!("NRRD spacings '{v}' are not three numbers"));
        let mut it = v.split_whitespace();
        for o in &mut out {
            let s: f64 = it.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            *o = fix(s);
        }
        if it.next().is_some() {
            return Err(bad());
        }
    }
    Ok(out)
}

/// Lengths of the three `space directions` vectors; `none` gives NaN (fixed to 1 later).
/// `None` if the text is not exactly three entries.
fn parse_directions(v: &str) -> Option<[f64; 3]> {
    let mut out = [f64::NAN; 3];
    let mut rest = v.trim_start();
    for o in &mut out {
        if let Some(r) = rest.strip_prefix("none") {
            rest = r;
        } else {
            let (inner, after) = rest.strip_prefix('(')?.split_once(')')?;
            let mut sq = 0.0f64;
            let mut count = 0;
            for c in inner.split(',') {
                let x: f64 = c.trim().parse().ok()?;
                sq += x * x;
                count += 1;
            }
            if count == 0 {
                return None;
            }
            *o = sq.sqrt();
            rest = after;
        }
        // Entries are separated by whitespace; "(1,0,0)(0,1,0)" is tolerated too.
        rest = rest.trim_start();
    }
    rest.is_empty().then_some(out)
}

/// Maps `encoding`; text encodings (ascii, hex) and bzip2 are not worth supporting for
/// volumes big enough to need bricking.
fn parse_encoding(path: &Path, value: Option<&str>) -> Result<Encoding> {
    let value =
        value.ok_or_else(|| StoreError::new(path, "NRRD header has no 'encoding' field"))?;
    match value.trim().to_ascii_lowercase().as_str() {
        "raw" => Ok(Encoding::Raw),
        "gzip" | "gz" => Ok(Encoding::Gzip),
        _ => Err(StoreError::new(
            path,
            format!("unsupported NRRD encoding {value} (only raw and gzip are supported)"),
        )),
    }
}

/// Parses `byte skip`, default 0.
fn parse_byte_skip(path: &Path, value: Option<&str>) -> Result<ByteSkip> {
    let Some(value) = value else {
        return Ok(ByteSkip::Forward(0));
    };
    match value.trim().parse::<i64>() {
        Ok(-1) => Ok(ByteSkip::FromEnd),
        Ok(n) if n >= 0 => Ok(ByteSkip::Forward(n as u64)),
        _ => Err(StoreError::new(
            path,
            format!("NRRD byte skip '{value}' is not a non-negative integer (or -1)"),
        )),
    }
}

/// The detached data file, relative to the header's folder unless absolute.
fn detached_path(header: &Path, name: &str) -> Result<PathBuf> {
    // "LIST" and "name%03d.raw min max step" spread one volume over many files; rare, and
    // not worth the bookkeeping here.
    let multi =
        name.starts_with("LIST") || (name.contains('%') && name.split_whitespace().count() >= 4);
    if multi {
        return Err(StoreError::new(
            header,
            format!("NRRD data split over several files ('data file: {name}') is not supported"),
        ));
    }
    if name.is_empty() {
        return Err(StoreError::new(header, "NRRD 'data file' field is empty"));
    }
    Ok(match header.parent() {
        Some(dir) => dir.join(name),
        None => PathBuf::from(name),
    })
}

/// Discards `n` lines. Streams through the buffer, so a "line" of gigabytes costs no memory.
fn skip_lines(r: &mut impl BufRead, n: u64, path: &Path) -> Result<()> {
    for _ in 0..n {
        loop {
            let buf = r
                .fill_buf()
                .map_err(|e| StoreError::io(path, "cannot read", e))?;
            if buf.is_empty() {
                return Err(StoreError::new(path, "file ends within the NRRD line skip"));
            }
            if let Some(i) = buf.iter().position(|&b| b == b'\n') {
                r.consume(i + 1);
                break;
            }
            let len = buf.len();
            r.consume(len);
        }
    }
    Ok(())
}

/// Discards `n` bytes of a stream, failing if it ends first.
fn skip_bytes(r: &mut impl Read, n: u64, path: &Path) -> Result<()> {
    let skipped = io::copy(&mut r.take(n), &mut io::sink())
        .map_err(|e| StoreError::io(path, "cannot read", e))?;
    if skipped < n {
        return Err(StoreError::new(path, "file ends within the NRRD byte skip"));
    }
    Ok(())
}

/// Seeks a raw data file to its first voxel and checks that the whole volume follows, so
/// a short file fails at open rather than after a long partial conversion.
fn position_raw(
    r: &mut BufReader<File>,
    skip: ByteSkip,
    volume_bytes: u64,
    path: &Path,
) -> Result<()> {
    let len = r
        .get_ref()
        .metadata()
        .map_err(|e| StoreError::io(path, "cannot stat", e))?
        .len();
    let here = r
        .stream_position()
        .map_err(|e| StoreError::io(path, "cannot seek", e))?;
    let start = match skip {
        ByteSkip::Forward(n) => here.checked_add(n),
        ByteSkip::FromEnd => len.checked_sub(volume_bytes).filter(|&s| s >= here),
    };
    let fits = start
        .and_then(|s| s.checked_add(volume_bytes))
        .is_some_and(|e| e <= len);
    let Some(start) = start.filter(|_| fits) else {
        return Err(StoreError::new(
            path,
            format!(
                "file is {len} bytes, too short for the {volume_bytes} bytes of voxels \
                 its NRRD header describes"
            ),
        ));
    };
    r.seek(SeekFrom::Start(start))
        .map_err(|e| StoreError::io(path, "cannot seek", e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// Voxels 0, 1, 2, ... of `dtype`, as (little-endian, stored-order) byte buffers.
    fn voxels(dtype: Dtype, count: usize, big: bool) -> (Vec<u8>, Vec<u8>) {
        let mut le = Vec::new();
        for i in 0..count {
            match dtype {
                Dtype::U8 => le.push(i as u8),
                Dtype::U16 => le.extend((1000 + i as u16).to_le_bytes()),
                Dtype::I16 => le.extend((-(i as i16) * 300).to_le_bytes()),
                Dtype::F32 => le.extend((i as f32 * 0.5 - 3.25).to_le_bytes()),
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

    fn read_all(src: &mut NrrdSource) -> Result<Vec<u8>> {
        let mut buf = vec![0u8; src.info().volume_bytes().unwrap() as usize];
        src.read_slices(&mut buf)?;
        Ok(buf)
    }

    #[test]
    fn reads_every_type_both_endians_raw_and_gzip() {
        let dir = tempfile::tempdir().unwrap();
        let dims = [3u64, 4, 5];
        let n = 60;
        for (ty, dtype) in [
            ("uchar", Dtype::U8),
            ("unsigned short", Dtype::U16),
            ("int16_t", Dtype::I16),
            ("float", Dtype::F32),
        ] {
            for big in [false, true] {
                for gz in [false, true] {
                    let (le, stored) = voxels(dtype, n, big);
                    let header = format!(
                        "NRRD0004\n# comment\ntype: {ty}\ndimension: 3\nsizes: 3 4 5\n\
                         spacings: 0.5 -2 nan\nendian: {}\nencoding: {}\nkind:=whatever\n\n",
                        if big { "big" } else { "little" },
                        if gz { "gzip" } else { "raw" },
                    );
                    let mut file = header.into_bytes();
                    file.extend(if gz { gzip(&stored) } else { stored });
                    let p = write(dir.path(), "v.nrrd", &file);
                    let mut src = NrrdSource::open(&p).unwrap();
                    assert_eq!(src.info().dims, dims);
                    assert_eq!(src.info().dtype, dtype);
                    assert_eq!(src.info().spacing, [0.5, 2.0, 1.0]);
                    // Two reads of 2 and 3 slices, as the converter does.
                    let sb = src.info().slice_bytes().unwrap() as usize;
                    let mut got = vec![0u8; 5 * sb];
                    src.read_slices(&mut got[..2 * sb]).unwrap();
                    src.read_slices(&mut got[2 * sb..]).unwrap();
                    assert_eq!(got, le, "{ty} big={big} gz={gz}");
                }
            }
        }
    }

    #[test]
    fn detached_header_with_skips_and_space_directions() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("data")).unwrap();
        let (le, stored) = voxels(Dtype::U16, 8, true);
        for gz in [false, true] {
            let payload = if gz {
                // Line skip is before decompression, byte skip after (as teem).
                let mut inner = vec![7u8; 5];
                inner.extend(&stored);
                let mut f = b"junk line\r\nmore\n".to_vec();
                f.extend(gzip(&inner));
                f
            } else {
                let mut f = b"junk line\r\nmore\n".to_vec();
                f.extend([7u8; 5]);
                f.extend(&stored);
                f
            };
            write(&dir.path().join("data"), "d.bin", &payload);
            let header = format!(
                "NRRD0005\ntype: ushort\ndimension: 3\nsizes: 2 2 2\n\
                 space directions: (0,0,3) ( -4, 0 ,0 ) none\nendian: big\n\
                 encoding: {}\ndata file: data/d.bin\nline skip: 2\nbyte skip: 5\n",
                if gz { "gz" } else { "raw" }
            );
            // No blank line at the end: fine for a detached header.
            let p = write(dir.path(), "v.nhdr", header.as_bytes());
            let mut src = NrrdSource::open(&p).unwrap();
            assert_eq!(src.info().spacing, [3.0, 4.0, 1.0]);
            assert_eq!(read_all(&mut src).unwrap(), le, "gz={gz}");
        }
    }

    #[test]
    fn byte_skip_minus_one_takes_the_tail() {
        let dir = tempfile::tempdir().unwrap();
        let (le, stored) = voxels(Dtype::U8, 8, false);
        let mut file = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\
                         byte skip: -1\n\nextra stuff before the data"
            .to_vec();
        file.extend(&stored);
        let p = write(dir.path(), "v.nrrd", &file);
        let mut src = NrrdSource::open(&p).unwrap();
        assert_eq!(read_all(&mut src).unwrap(), le);
    }

    #[test]
    fn truncated_data_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let (_, stored) = voxels(Dtype::I16, 8, false);
        let header = "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nendian: little\n";
        // Raw: caught at open.
        let mut file = format!("{header}encoding: raw\n\n").into_bytes();
        file.extend(&stored[..15]);
        let p = write(dir.path(), "a.nrrd", &file);
        let e = NrrdSource::open(&p).err().unwrap();
        assert!(e.to_string().contains("too short"), "{e}");
        // Gzip: caught at read, with the file's name.
        let mut file = format!("{header}encoding: gzip\n\n").into_bytes();
        file.extend(gzip(&stored[..15]));
        let p = write(dir.path(), "b.nrrd", &file);
        let mut src = NrrdSource::open(&p).unwrap();
        let e = read_all(&mut src).unwrap_err();
        assert_eq!(e.path, p);
        // Gzip stream cut mid-way.
        let mut file = format!("{header}encoding: gzip\n\n").into_bytes();
        let z = gzip(&stored);
        file.extend(&z[..z.len() / 2]);
        let p = write(dir.path(), "c.nrrd", &file);
        let mut src = NrrdSource::open(&p).unwrap();
        assert!(read_all(&mut src).is_err());
    }

    #[test]
    fn bad_headers_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let ok = "type: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (b"\x00\x01garbage\xff\n\n".to_vec(), "not an NRRD"),
            (vec![b'x'; 100_000], "not an NRRD"),
            (b"NRRD0004".to_vec(), "not an NRRD"),
            (format!("NRRD0004\n{ok}").into_bytes(), "blank line"),
            (
                format!("NRRD0004\n{}\n", "# pad\n".repeat(20_000)).into_bytes(),
                "longer than",
            ),
            (
                format!("NRRD0004\n{}", "#".repeat(100_000)).into_bytes(),
                "longer than",
            ),
            (
                b"NRRD0004\ntype: double\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n".to_vec(),
                "unsupported NRRD type double",
            ),
            (
                b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2\n\n".to_vec(),
                "unsupported NRRD encoding bzip2",
            ),
            (
                b"NRRD0004\ntype: uchar\ndimension: 4\nsizes: 1 2 2 2\nencoding: raw\n\n".to_vec(),
                "dimension 4",
            ),
            (
                b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2\nencoding: raw\n\n".to_vec(),
                "sizes",
            ),
            (
                b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 0 2\nencoding: raw\n\n".to_vec(),
                "at least 1",
            ),
            (
                b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 99999999999 99999999999 9\n\
                  encoding: raw\n\n"
                    .to_vec(),
                "overflow",
            ),
            (
                b"NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n".to_vec(),
                "endian",
            ),
            (
                format!("NRRD0004\n{ok}byte skip: -5\n\n").into_bytes(),
                "byte skip",
            ),
            (
                format!("NRRD0004\n{ok}type: uchar\n\n").into_bytes(),
                "twice",
            ),
            (
                format!("NRRD0004\n{ok}no colon here\n\n").into_bytes(),
                "field: value",
            ),
            (
                format!("NRRD0004\n{ok}spacings: 1 x 1\n\n").into_bytes(),
                "spacings",
            ),
            (
                format!("NRRD0004\n{ok}space directions: (1,0,0) (0,1,0)\n\n").into_bytes(),
                "space directions",
            ),
            (
                format!("NRRD0004\n{ok}data file: LIST\n").into_bytes(),
                "several files",
            ),
            (
                format!("NRRD0004\n{ok}data file: missing.raw\n").into_bytes(),
                "cannot open",
            ),
        ];
        for (i, (bytes, want)) in cases.iter().enumerate() {
            let p = write(dir.path(), &format!("bad{i}.nrrd"), bytes);
            match NrrdSource::open(&p) {
                Ok(_) => panic!("case {i} opened"),
                Err(e) => assert!(e.to_string().contains(want), "case {i}: {e}"),
            }
        }
        let p = write(dir.path(), "x.nhdr", format!("NRRD0004\n{ok}\n").as_bytes());
        assert!(NrrdSource::open(&p).is_err());
    }

    /// Every prefix and many corruptions of a valid file: errors, never panics.
    #[test]
    fn never_panics_on_damaged_files() {
        let dir = tempfile::tempdir().unwrap();
        let (_, stored) = voxels(Dtype::U16, 8, true);
        let mut good = b"NRRD0004\ntype: ushort\ndimension: 3\nsizes: 2 2 2\n\
                         space directions: (1,0,0) (0,1,0) (0,0,1)\nendian: big\nencoding: gzip\n\n"
            .to_vec();
        good.extend(gzip(&stored));
        let p = dir.path().join("f.nrrd");
        let try_open = |bytes: &[u8]| {
            std::fs::write(&p, bytes).unwrap();
            if let Ok(mut src) = NrrdSource::open(&p) {
                if let Some(n) = src.info().volume_bytes().filter(|&n| n <= 1 << 16) {
                    let _ = src.read_slices(&mut vec![0; n as usize]);
                }
            }
        };
        for len in 0..good.len() {
            try_open(&good[..len]);
        }
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..3000 {
            let mut bytes = good.clone();
            for _ in 0..3 {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                let i = (seed % bytes.len() as u64) as usize;
                bytes[i] = (seed >> 32) as u8;
            }
            try_open(&bytes);
        }
    }
}
