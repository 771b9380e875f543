//! Reading a store through memmap2: open and validate, decode bricks, verify checksums.

use crate::error::{Result, StoreError};
use crate::format::{BrickEntry, Header, ENTRY_LEN, HEADER_LEN};
use crate::grid::BrickGrid;
use std::cell::RefCell;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// An open store: the file mapped, header and index validated.
pub struct Store {
    path: PathBuf,
    map: memmap2::Mmap,
    header: Header,
    grid: BrickGrid,
    index: Vec<BrickEntry>,
    bytes_read: AtomicU64,
}

thread_local! {
    static DECOMPRESSOR: RefCell<Option<zstd::bulk::Decompressor<'static>>> = const { RefCell::new(None) };
}

impl Store {
    /// Opens and validates `path`: magic, version, header checksum, index checksum, and
    /// that every payload lies inside the data area without overlapping another.
    pub fn open(path: &Path) -> Result<Store> {
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open store", e))?;
        let len = file
            .metadata()
            .map_err(|e| StoreError::io(path, "cannot stat store", e))?
            .len();
        if len < HEADER_LEN as u64 {
            let mut head = vec![0u8; len as usize];
            use std::io::Read;
            let _ = (&file).read(&mut head);
            return Err(StoreError::new(
                path,
                Header::decode(&head, len)
                    .err()
                    .unwrap_or_else(|| "truncated".into()),
            ));
        }
        // SAFETY: stores are written once, atomically, and never modified in place; a store
        // replaced by rename keeps this mapping's inode alive.
        let map = unsafe { memmap2::Mmap::map(&file) }
            .map_err(|e| StoreError::io(path, "cannot map store", e))?;
        // Culling decides which payloads are read; readahead would read the culled ones too.
        let _ = map.advise(memmap2::Advice::Random);
        let header =
            Header::decode(&map[..HEADER_LEN], len).map_err(|m| StoreError::new(path, m))?;
        let index_bytes = &map[header.index_offset as usize..header.data_offset as usize];
        if crc32fast::hash(index_bytes) != header.index_crc {
            return Err(StoreError::new(
                path,
                "brick index checksum mismatch (the index is corrupt)",
            ));
        }
        let index: Vec<BrickEntry> = index_bytes
            .chunks_exact(ENTRY_LEN)
            .map(BrickEntry::decode)
            .collect();
        let grid = header.grid();
        let raw_len = grid.padded_voxels() * header.dtype.size();
        let bound = zstd::zstd_safe::compress_bound(raw_len) as u64;
        let mut spans: Vec<(u64, u64, usize)> = Vec::with_capacity(index.len());
        for (id, e) in index.iter().enumerate() {
            let end = e.offset.checked_add(e.len as u64);
            if e.offset < header.data_offset || end.is_none_or(|x| x > len) {
                return Err(StoreError::new(
                    path,
                    format!("brick {id}: payload offset points outside the file"),
                ));
            }
            if e.len as u64 > bound || e.len == 0 {
                return Err(StoreError::new(
                    path,
                    format!("brick {id}: absurd payload length {}", e.len),
                ));
            }
            // Every brick's values (apron included) are voxels of the volume, so its range
            // lies inside the header's; this also refuses NaN and infinite bounds.
            if !(e.min <= e.max && e.min >= header.value_min && e.max <= header.value_max) {
                return Err(StoreError::new(
                    path,
                    format!(
                        "brick {id}: invalid value range {} .. {} (the volume's is {} .. {})",
                        e.min, e.max, header.value_min, header.value_max
                    ),
                ));
            }
            spans.push((e.offset, e.offset + e.len as u64, id));
        }
        spans.sort_unstable();
        for w in spans.windows(2) {
            if w[1].0 < w[0].1 {
                return Err(StoreError::new(
                    path,
                    format!("bricks {} and {} have overlapping payloads", w[0].2, w[1].2),
                ));
            }
        }
        Ok(Store {
            path: path.to_path_buf(),
            map,
            header,
            grid,
            index,
            bytes_read: AtomicU64::new(0),
        })
    }

    /// The file this store was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The validated header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The brick grid.
    pub fn grid(&self) -> &BrickGrid {
        &self.grid
    }

    /// Index entry of brick `id`.
    pub fn entry(&self, id: u32) -> &BrickEntry {
        &self.index[id as usize]
    }

    /// All index entries, by linear brick id.
    pub fn entries(&self) -> &[BrickEntry] {
        &self.index
    }

    /// Payload bytes read (checksummed and decoded) since the store was opened.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read.load(Ordering::Relaxed)
    }

    /// Bytes of one decoded brick in the stored type.
    pub fn brick_bytes(&self) -> usize {
        self.grid.padded_voxels() * self.header.dtype.size()
    }

    /// Asks the kernel to start reading brick `id`'s payload (`madvise(WILLNEED)`) and
    /// returns at once: a reader that hints a batch before decoding it keeps many reads in
    /// flight instead of one page fault at a time (the map is `Random`: no readahead). A
    /// hint only; an unknown id or a refusal is ignored.
    pub fn will_need(&self, id: u32) {
        if let Some(e) = self.index.get(id as usize) {
            let _ =
                self.map
                    .advise_range(memmap2::Advice::WillNeed, e.offset as usize, e.len as usize);
        }
    }

    /// Decodes brick `id` into `out` as little-endian voxels of the stored type, apron
    /// included (X fastest), after checking its checksum and decoded size.
    pub fn read_brick_bytes(&self, id: u32, out: &mut Vec<u8>) -> Result<()> {
        let e = *self
            .index
            .get(id as usize)
            .ok_or_else(|| StoreError::new(&self.path, format!("brick {id} does not exist")))?;
        let payload = &self.map[e.offset as usize..e.offset as usize + e.len as usize];
        self.bytes_read.fetch_add(e.len as u64, Ordering::Relaxed);
        if crc32fast::hash(payload) != e.crc {
            return Err(StoreError::new(
                &self.path,
                format!("brick {id}: checksum mismatch (corrupt payload)"),
            ));
        }
        let want = self.brick_bytes();
        out.clear();
        out.reserve(want);
        let n = DECOMPRESSOR.with(|d| {
            let mut d = d.borrow_mut();
            if d.is_none() {
                *d = zstd::bulk::Decompressor::new().ok();
            }
            match d.as_mut() {
                Some(d) => d.decompress_to_buffer(payload, out),
                None => Err(std::io::Error::other("cannot create a zstd context")),
            }
        });
        match n {
            Ok(n) if n == want => Ok(()),
            Ok(n) => Err(StoreError::new(
                &self.path,
                format!("brick {id}: payload decodes to {n} bytes, expected {want}"),
            )),
            Err(err) => Err(StoreError::new(
                &self.path,
                format!("brick {id}: corrupt payload ({err})"),
            )),
        }
    }

    /// Decodes brick `id` as f32 values (exact for every stored type).
    pub fn read_brick_f32(&self, id: u32, scratch: &mut Vec<u8>, out: &mut Vec<f32>) -> Result<()> {
        self.read_brick_bytes(id, scratch)?;
        self.header.dtype.to_f32(scratch, out);
        Ok(())
    }

    /// Checks every brick's checksum and decoded size; returns the faults found.
    pub fn verify(&self) -> Vec<StoreError> {
        use rayon::prelude::*;
        (0..self.index.len() as u32)
            .into_par_iter()
            .map_init(Vec::new, |buf, id| self.read_brick_bytes(id, buf).err())
            .flatten()
            .collect()
    }

    /// Compressed bytes of all payloads.
    pub fn payload_bytes(&self) -> u64 {
        self.index.iter().map(|e| e.len as u64).sum()
    }
}
