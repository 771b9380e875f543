//! The on-disk layout of a store (see `bricks/FORMAT.md`): header, brick index, payloads.

use crate::curve::Curve;
use crate::dtype::Dtype;
use crate::grid::BrickGrid;
use crate::source::SourceFormat;

/// First 8 bytes of every store.
pub const MAGIC: [u8; 8] = *b"PVBRICK\0";
/// The format version this build writes (it reads every version up to it). Version 2 added
/// the resolution levels; a version-1 store is a version-2 store with one level.
pub const VERSION: u32 = 2;
/// Bytes of the fixed header.
pub const HEADER_LEN: usize = 128;
/// Bytes of one index entry.
pub const ENTRY_LEN: usize = 24;
/// Largest brick edge accepted (keeps a hostile header from sizing huge buffers).
pub const MAX_BRICK: u32 = 256;
/// Largest apron accepted.
pub const MAX_APRON: u32 = 4;

/// The store's header: what the volume is and where the index and payloads lie.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// Voxels along X, Y, Z.
    pub dims: [u64; 3],
    /// World distance between voxels along X, Y, Z.
    pub spacing: [f64; 3],
    /// Voxel type.
    pub dtype: Dtype,
    /// Curve the payloads are laid out along.
    pub curve: Curve,
    /// Brick edge in voxels (default 16).
    pub brick: u32,
    /// Ghost voxels per side (default 1).
    pub apron: u32,
    /// Number of bricks (= the grid's count).
    pub brick_count: u64,
    /// Byte offset of the index (= HEADER_LEN).
    pub index_offset: u64,
    /// Byte offset of the first payload.
    pub data_offset: u64,
    /// Total file length.
    pub file_len: u64,
    /// Smallest voxel value in the volume.
    pub value_min: f32,
    /// Largest voxel value in the volume.
    pub value_max: f32,
    /// CRC-32 of every byte between the header and the payloads: the indices of all levels.
    pub index_crc: u32,
    /// Resolution levels, level 0 (full resolution) included; 1 for a store without a
    /// pyramid and for every version-1 store. See [`crate::pyramid`].
    pub levels: u32,
    /// What the volume was converted from (`Unknown` in version-1 stores).
    pub source_format: SourceFormat,
    /// Whether a source record follows the last payload (byte 67 bit 0; false in stores
    /// written before it existed). See [`crate::source_record`].
    pub source_record: bool,
}

impl Header {
    /// The brick grid this header describes (level 0).
    pub fn grid(&self) -> BrickGrid {
        BrickGrid::new(self.dims, self.brick, self.apron)
    }

    /// The brick grid of every level, level 0 first.
    pub fn level_grids(&self) -> Vec<BrickGrid> {
        crate::pyramid::level_dims(self.dims, self.levels as usize)
            .into_iter()
            .map(|d| BrickGrid::new(d, self.brick, self.apron))
            .collect()
    }

    /// Encodes the header, its CRC-32 in the last 4 bytes.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0..8].copy_from_slice(&MAGIC);
        b[8..12].copy_from_slice(&VERSION.to_le_bytes());
        b[12..16].copy_from_slice(&(HEADER_LEN as u32).to_le_bytes());
        for a in 0..3 {
            b[16 + 8 * a..24 + 8 * a].copy_from_slice(&self.dims[a].to_le_bytes());
            b[40 + 8 * a..48 + 8 * a].copy_from_slice(&self.spacing[a].to_le_bytes());
        }
        b[64] = self.dtype.code();
        b[65] = match self.curve {
            Curve::Hilbert => 0,
            Curve::Z => 1,
        };
        b[66] = self.source_format.code();
        b[67] = self.source_record as u8;
        b[68..72].copy_from_slice(&self.brick.to_le_bytes());
        b[72..76].copy_from_slice(&self.apron.to_le_bytes());
        b[76..80].copy_from_slice(&self.index_crc.to_le_bytes());
        b[80..88].copy_from_slice(&self.brick_count.to_le_bytes());
        b[88..96].copy_from_slice(&self.index_offset.to_le_bytes());
        b[96..104].copy_from_slice(&self.data_offset.to_le_bytes());
        b[104..112].copy_from_slice(&self.file_len.to_le_bytes());
        b[112..116].copy_from_slice(&self.value_min.to_le_bytes());
        b[116..120].copy_from_slice(&self.value_max.to_le_bytes());
        b[120..124].copy_from_slice(&self.levels.to_le_bytes());
        let crc = crc32fast::hash(&b[..124]);
        b[124..128].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Decodes and validates a header; `file_len` is the real length of the file.
    /// Every field that later sizes a buffer or an offset is checked here.
    pub fn decode(b: &[u8], file_len: u64) -> Result<Header, String> {
        if b.len() < 8 || b[0..8] != MAGIC {
            return Err("not a pofvol brick store (wrong magic number)".into());
        }
        if b.len() < HEADER_LEN {
            return Err(format!(
                "truncated: {} bytes, the header alone is {HEADER_LEN}",
                b.len()
            ));
        }
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        let u64_at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let f32_at = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        let version = u32_at(8);
        if version > VERSION {
            return Err(format!(
                "format version {version} is newer than this build reads ({VERSION}): upgrade pofvol"
            ));
        }
        if version == 0 {
            return Err("format version 0 is invalid".into());
        }
        if crc32fast::hash(&b[..124]) != u32_at(124) {
            return Err("header checksum mismatch (the header is corrupt)".into());
        }
        if u32_at(12) as usize != HEADER_LEN {
            return Err("header length field is wrong".into());
        }
        let dims = [u64_at(16), u64_at(24), u64_at(32)];
        let spacing = [f64_at(40), f64_at(48), f64_at(56)];
        let dtype =
            Dtype::from_code(b[64]).ok_or_else(|| format!("unknown dtype code {}", b[64]))?;
        let curve = match b[65] {
            0 => Curve::Hilbert,
            1 => Curve::Z,
            c => return Err(format!("unknown curve code {c}")),
        };
        let h = Header {
            dims,
            spacing,
            dtype,
            curve,
            brick: u32_at(68),
            apron: u32_at(72),
            index_crc: u32_at(76),
            brick_count: u64_at(80),
            index_offset: u64_at(88),
            data_offset: u64_at(96),
            file_len: u64_at(104),
            value_min: f32_at(112),
            value_max: f32_at(116),
            // Reserved (0) in version 1, whose stores have level 0 only.
            levels: if version >= 2 { u32_at(120) } else { 1 },
            source_format: SourceFormat::from_code(b[66]),
            // Reserved (0) before the record existed; other bits are a newer writer's.
            source_record: b[67] & 1 == 1,
        };
        h.validate(file_len)?;
        Ok(h)
    }

    fn validate(&self, file_len: u64) -> Result<(), String> {
        if self.dims.iter().any(|&d| d == 0 || d > 1 << 32) {
            return Err(format!("absurd dims {:?}", self.dims));
        }
        let voxels = self.dims[0]
            .checked_mul(self.dims[1])
            .and_then(|v| v.checked_mul(self.dims[2]))
            .and_then(|v| v.checked_mul(self.dtype.size() as u64));
        if voxels.is_none() {
            return Err("dims overflow 64 bits".into());
        }
        if self.spacing.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(format!("invalid spacing {:?}", self.spacing));
        }
        if self.brick < 2 || self.brick > MAX_BRICK {
            return Err(format!("brick size {} outside 2..={MAX_BRICK}", self.brick));
        }
        if self.apron > MAX_APRON {
            return Err(format!("apron {} above {MAX_APRON}", self.apron));
        }
        let grid = self.grid();
        if self.brick_count != grid.len() as u64 || grid.len() > u32::MAX as usize {
            return Err(format!(
                "brick count {} does not match the grid ({} bricks)",
                self.brick_count,
                grid.len()
            ));
        }
        let most = crate::pyramid::auto_levels(self.dims, self.brick);
        if self.levels == 0 || self.levels as usize > most {
            return Err(format!(
                "{} levels declared, but this volume has 1 to {most}",
                self.levels
            ));
        }
        if self.file_len != file_len {
            return Err(format!(
                "truncated or extended: the header says {} bytes, the file has {file_len}",
                self.file_len
            ));
        }
        // The levels' indices follow each other; their sizes are bounded by level 0's.
        let entries: u64 = self.level_grids().iter().map(|g| g.len() as u64).sum();
        let index_end = entries
            .checked_mul(ENTRY_LEN as u64)
            .and_then(|n| n.checked_add(self.index_offset));
        if self.index_offset != HEADER_LEN as u64 || index_end != Some(self.data_offset) {
            return Err("index offsets are inconsistent".into());
        }
        if self.data_offset > file_len {
            return Err("the index runs past the end of the file".into());
        }
        if !self.value_min.is_finite()
            || !self.value_max.is_finite()
            || self.value_min > self.value_max
        {
            return Err("value range is invalid".into());
        }
        // The range sizes per-store tables over integer values: it must lie within what
        // the type can hold, or a hostile header could ask for a table of 10¹² entries.
        if let Some((lo, hi)) = integer_limits(self.dtype) {
            if self.value_min < lo || self.value_max > hi {
                return Err(format!(
                    "value range {} .. {} is outside what {} holds",
                    self.value_min, self.value_max, self.dtype
                ));
            }
        }
        Ok(())
    }
}

/// The smallest and largest value an integer type holds (`None` for floats).
fn integer_limits(dtype: Dtype) -> Option<(f32, f32)> {
    match dtype {
        Dtype::U8 => Some((0.0, u8::MAX as f32)),
        Dtype::U16 => Some((0.0, u16::MAX as f32)),
        Dtype::I16 => Some((i16::MIN as f32, i16::MAX as f32)),
        Dtype::F32 => None,
    }
}

/// Where one brick's payload lies and what values it holds.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BrickEntry {
    /// Byte offset of the zstd payload in the file.
    pub offset: u64,
    /// Compressed length in bytes.
    pub len: u32,
    /// CRC-32 of the compressed payload.
    pub crc: u32,
    /// Smallest value in the stored brick, apron included.
    pub min: f32,
    /// Largest value in the stored brick, apron included.
    pub max: f32,
}

impl BrickEntry {
    /// Encodes one index entry.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.offset.to_le_bytes());
        out.extend_from_slice(&self.len.to_le_bytes());
        out.extend_from_slice(&self.crc.to_le_bytes());
        out.extend_from_slice(&self.min.to_le_bytes());
        out.extend_from_slice(&self.max.to_le_bytes());
    }

    /// Decodes one index entry from exactly `ENTRY_LEN` bytes.
    pub fn decode(b: &[u8]) -> BrickEntry {
        BrickEntry {
            offset: u64::from_le_bytes(b[0..8].try_into().unwrap()),
            len: u32::from_le_bytes(b[8..12].try_into().unwrap()),
            crc: u32::from_le_bytes(b[12..16].try_into().unwrap()),
            min: f32::from_le_bytes(b[16..20].try_into().unwrap()),
            max: f32::from_le_bytes(b[20..24].try_into().unwrap()),
        }
    }
}
