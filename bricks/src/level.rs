//! A store's resolution levels and their brick indices, read in two steps so that opening a
//! store with a big pyramid costs one sequential read and no allocation per brick:
//!
//! 1. **At open** (`scan`): every level's index bytes are streamed once, in chunks, through
//!    the index checksum (the header's CRC of all of them, kept per level too) and the
//!    per-entry checks (payload inside the data area, plausible length, value range inside
//!    the volume's). Nothing is kept but the per-level CRCs: a bad index is refused before
//!    anything is drawn, whichever level is bad.
//! 2. **On first use of a level** ([`Level::entries`] via `Store::level`): that level's
//!    bytes are read again, must match the CRC taken at open, and are decoded; payloads of
//!    the level must not overlap each other. A frame at a coarse level of a 32 GiB volume
//!    thus never decodes or sorts the 4 M entries of level 0.

use crate::format::{BrickEntry, Header, ENTRY_LEN};
use crate::grid::BrickGrid;
use crate::payload_reader::{read_fault, PayloadReader};
use crate::pyramid::Placement;
use std::sync::OnceLock;

/// One resolution level of a store: its brick grid, world placement and (loaded on first
/// use) its index.
///
/// Bricks of every level have the store's brick edge and apron, so a decoded brick of any
/// level has the same size and layout as one of level 0.
#[derive(Debug)]
pub struct Level {
    number: usize,
    grid: BrickGrid,
    placement: Placement,
    /// Byte offset of the level's index in the file.
    index_at: u64,
    /// CRC-32 of the level's index bytes as read at open.
    index_crc: u32,
    /// The decoded index, or the fault met loading it (kept: every later use fails alike).
    index: OnceLock<std::result::Result<Vec<BrickEntry>, String>>,
}

impl Level {
    /// The level's number: 0 is full resolution, each next one halves every axis.
    pub fn number(&self) -> usize {
        self.number
    }

    /// The level's brick grid (its `dims` are the level's voxels).
    pub fn grid(&self) -> &BrickGrid {
        &self.grid
    }

    /// The level's voxels along X, Y, Z.
    pub fn dims(&self) -> [u64; 3] {
        self.grid.dims
    }

    /// Index entry of brick `id` of this level (payload, checksum, min/max, apron included).
    /// Panics if `id` is not a brick of the level.
    pub fn entry(&self, id: u32) -> &BrickEntry {
        &self.entries()[id as usize]
    }

    /// All index entries of this level, by linear brick id.
    pub fn entries(&self) -> &[BrickEntry] {
        match self.index.get() {
            Some(Ok(index)) => index,
            // `Store::level` hands out only levels whose index loaded.
            _ => unreachable!("level {} used before its index was loaded", self.number),
        }
    }

    /// Where the level's voxels lie in the world (origin of voxel 0, spacing).
    pub fn placement(&self) -> Placement {
        self.placement
    }

    /// A 64-bit fingerprint of what the level holds, independent of where its payloads lie
    /// in the file: its dims, brick edge and apron, and every brick's payload length,
    /// checksum and value range. `pyramid` copies level 0's payloads as they are, so level
    /// 0's fingerprint (and whatever was computed from it, such as POFs) survives it, while
    /// any change of a brick's bytes changes it.
    pub fn fingerprint(&self) -> u64 {
        // FNV-1a over 64-bit words: a fingerprint, not a defence against forgery.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |x: u64| {
            h ^= x;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        };
        for d in self.grid.dims {
            eat(d);
        }
        eat(((self.grid.brick as u64) << 32) | self.grid.apron as u64);
        for e in self.entries() {
            eat(((e.len as u64) << 32) | e.crc as u64);
            eat(((e.min.to_bits() as u64) << 32) | e.max.to_bits() as u64);
        }
        h
    }

    /// Compressed bytes of this level's payloads.
    pub fn payload_bytes(&self) -> u64 {
        self.entries().iter().map(|e| e.len as u64).sum()
    }

    /// The index if already loaded (no I/O).
    pub(crate) fn loaded(&self) -> Option<&[BrickEntry]> {
        match self.index.get() {
            Some(Ok(index)) => Some(index),
            _ => None,
        }
    }

    /// Loads the index on first call (read, checked against the CRC taken at open, decoded,
    /// overlaps refused); later calls return the first outcome. `Err` is the fault, in words.
    pub(crate) fn load(&self, reader: &PayloadReader) -> std::result::Result<(), String> {
        let outcome = self.index.get_or_init(|| {
            let n = self.grid.len();
            let mut bytes = vec![0u8; n * ENTRY_LEN];
            reader
                .read_at(&mut bytes, self.index_at)
                .map_err(|e| read_fault("brick index", self.index_at, bytes.len(), &e))?;
            if crc32fast::hash(&bytes) != self.index_crc {
                return Err(format!(
                    "{}: brick index changed since the store was opened (checksum mismatch)",
                    level_name(self.number)
                ));
            }
            let index: Vec<BrickEntry> = bytes
                .chunks_exact(ENTRY_LEN)
                .map(BrickEntry::decode)
                .collect();
            // The per-entry checks were made on these very bytes at open (same CRC); what
            // is left is the one check that needs the whole level: no two payloads overlap.
            let mut spans: Vec<(u64, u64, u32)> = index
                .iter()
                .enumerate()
                .map(|(id, e)| (e.offset, e.offset + e.len as u64, id as u32))
                .collect();
            spans.sort_unstable();
            if let Some(w) = spans.windows(2).find(|w| w[1].0 < w[0].1) {
                let (a, b) = (w[0].2, w[1].2);
                return Err(if self.number == 0 {
                    format!("bricks {a} and {b} have overlapping payloads")
                } else {
                    format!(
                        "{} and {} have overlapping payloads",
                        brick_name(self.number, a as usize),
                        brick_name(self.number, b as usize)
                    )
                });
            }
            Ok(index)
        });
        outcome.as_ref().map(|_| ()).map_err(Clone::clone)
    }
}

/// Bytes of index read per chunk at open (a whole number of entries, ~8 MiB).
const SCAN_CHUNK: usize = ENTRY_LEN * 349_525;

/// Streams every level's index once (see the module doc): checks the header's index CRC
/// and every entry, and returns the levels with their indices not yet loaded. `Err` is the
/// fault, in words.
pub(crate) fn scan(
    reader: &PayloadReader,
    header: &Header,
) -> std::result::Result<Vec<Level>, String> {
    let grids = header.level_grids();
    let total = header.data_offset - header.index_offset;
    // Ask for the whole index at once: the file is advised RANDOM (no readahead), and this
    // is the one place that reads it in sequence.
    reader.will_need(header.index_offset, total as usize);
    let raw_len = header.grid().padded_voxels() * header.dtype.size();
    let bound = zstd::zstd_safe::compress_bound(raw_len) as u64;
    let mut whole = crc32fast::Hasher::new();
    let mut levels = Vec::with_capacity(grids.len());
    let mut at = header.index_offset;
    let mut chunk = Vec::new();
    // The first bad entry; reported only if the CRC holds (a corrupt index is named so).
    let mut fault: Option<String> = None;
    for (number, grid) in grids.into_iter().enumerate() {
        let index_at = at;
        let mut crc = crc32fast::Hasher::new();
        let mut id = 0usize;
        let mut left = grid.len() * ENTRY_LEN;
        while left > 0 {
            let n = left.min(SCAN_CHUNK);
            chunk.resize(n, 0);
            reader
                .read_at(&mut chunk, at)
                .map_err(|e| read_fault("brick index", at, n, &e))?;
            crc.update(&chunk);
            if fault.is_none() {
                for bytes in chunk.chunks_exact(ENTRY_LEN) {
                    if let Err(m) = check_entry(&BrickEntry::decode(bytes), header, bound) {
                        fault = Some(format!("{}: {m}", brick_name(number, id)));
                        break;
                    }
                    id += 1;
                }
            }
            at += n as u64;
            left -= n;
        }
        whole.combine(&crc);
        levels.push(Level {
            number,
            grid,
            placement: Placement::of_level(number, header.spacing),
            index_at,
            index_crc: crc.finalize(),
            index: OnceLock::new(),
        });
    }
    if whole.finalize() != header.index_crc {
        return Err("brick index checksum mismatch (the index is corrupt)".into());
    }
    fault.map_or(Ok(levels), Err)
}

/// What is wrong with index entry `e` by itself, if anything: its payload must lie in the
/// data area with a length no larger than zstd's bound for a brick, and its value range
/// inside the volume's.
fn check_entry(e: &BrickEntry, h: &Header, bound: u64) -> std::result::Result<(), String> {
    let end = e.offset.checked_add(e.len as u64);
    if e.offset < h.data_offset || end.is_none_or(|x| x > h.file_len) {
        return Err("payload offset points outside the file".into());
    }
    if e.len as u64 > bound || e.len == 0 {
        return Err(format!("absurd payload length {}", e.len));
    }
    // Every brick's values (apron included) are voxels of the volume or means of them, so
    // its range lies inside the header's; this also refuses NaN and infinite bounds.
    if !(e.min <= e.max && e.min >= h.value_min && e.max <= h.value_max) {
        return Err(format!(
            "invalid value range {} .. {} (the volume's is {} .. {})",
            e.min, e.max, h.value_min, h.value_max
        ));
    }
    Ok(())
}

/// How errors name a level: "level 2" (level 0: "level 0").
fn level_name(level: usize) -> String {
    format!("level {level}")
}

/// How errors name a brick: "brick 7" at level 0 (as before levels existed), "level 2
/// brick 7" above.
pub(crate) fn brick_name(level: usize, id: usize) -> String {
    if level == 0 {
        format!("brick {id}")
    } else {
        format!("level {level} brick {id}")
    }
}
