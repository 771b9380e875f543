//! Reading a store: open and validate, decode bricks of any level, verify checksums.
//!
//! Every byte comes through positioned reads of one open file (`pread`, see
//! [`PayloadReader`]), not a memory map: a file that shrinks or fails under a running frame
//! then gives an error naming the file and the brick, where a mapped page past the new end
//! would raise SIGBUS. The open descriptor keeps a store replaced by rename readable as it
//! was.

use crate::error::{Result, StoreError};
use crate::format::{BrickEntry, Header, HEADER_LEN};
use crate::grid::BrickGrid;
use crate::level::{brick_name as name, Level};
use crate::payload_reader::{read_fault, PayloadReader};
use std::cell::RefCell;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// An open store: the file open for positioned reads, header and the indices of every
/// level validated (see `crate::level`: checked at open, decoded on a level's first use).
///
/// Level 0 is the volume at full resolution; the methods without a level (`grid`, `entry`,
/// `entries`, `read_brick_bytes`, `read_brick_f32`) are level 0's. `levels()`,
/// `level_grid(l)` (no I/O) and `level(l)` (loads the index) give the pyramid (see
/// `crate::pyramid` for how levels are made and placed).
pub struct Store {
    path: PathBuf,
    reader: PayloadReader,
    header: Header,
    levels: Vec<Level>,
    bytes_read: AtomicU64,
}

thread_local! {
    static DECOMPRESSOR: RefCell<Option<zstd::bulk::Decompressor<'static>>> = const { RefCell::new(None) };
    /// The compressed bytes of the payload being decoded (reused: no allocation per brick).
    static PAYLOAD: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

impl Store {
    /// Opens and validates `path`: magic, version, header checksum, index checksum, and
    /// that every payload of every level lies inside the data area (one sequential read of
    /// the indices; a level's index is decoded, and its payloads checked not to overlap, on
    /// its first use: [`Store::level`]).
    pub fn open(path: &Path) -> Result<Store> {
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open store", e))?;
        let meta = file
            .metadata()
            .map_err(|e| StoreError::io(path, "cannot stat store", e))?;
        if meta.is_dir() {
            return Err(StoreError::new(path, "is a folder, not a store file"));
        }
        let len = meta.len();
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
        let reader = PayloadReader::new(file);
        let read = |at: u64, n: usize, what: &str| -> Result<Vec<u8>> {
            let mut buf = vec![0u8; n];
            reader
                .read_at(&mut buf, at)
                .map_err(|e| StoreError::new(path, read_fault(what, at, n, &e)))?;
            Ok(buf)
        };
        let head = read(0, HEADER_LEN, "header")?;
        let header = Header::decode(&head, len).map_err(|m| StoreError::new(path, m))?;
        let levels = crate::level::scan(&reader, &header).map_err(|m| StoreError::new(path, m))?;
        Ok(Store {
            path: path.to_path_buf(),
            reader,
            header,
            levels,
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

    /// The brick grid of level 0.
    pub fn grid(&self) -> &BrickGrid {
        self.levels[0].grid()
    }

    /// Index entry of brick `id` of level 0 (loading level 0's index on first use).
    pub fn entry(&self, id: u32) -> Result<&BrickEntry> {
        self.level(0)?.entries().get(id as usize).ok_or_else(|| {
            StoreError::new(
                &self.path,
                format!("{} does not exist", name(0, id as usize)),
            )
        })
    }

    /// All index entries of level 0, by linear brick id (loading its index on first use).
    pub fn entries(&self) -> Result<&[BrickEntry]> {
        Ok(self.level(0)?.entries())
    }

    /// Number of resolution levels, level 0 included (1 for a store without a pyramid).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// The brick grid of level `l`, without touching its index. Panics if
    /// `l >= self.levels()`.
    pub fn level_grid(&self, l: usize) -> &BrickGrid {
        self.levels[l].grid()
    }

    /// Level `l` (0 = full resolution) with its index, read and checked on the first call
    /// (a fault then, and on every later call: an error naming the store). Panics if
    /// `l >= self.levels()`.
    pub fn level(&self, l: usize) -> Result<&Level> {
        let level = &self.levels[l];
        level
            .load(&self.reader)
            .map_err(|m| StoreError::new(&self.path, m))?;
        Ok(level)
    }

    /// Payload bytes read (checksummed and decoded) since the store was opened.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read.load(Ordering::Relaxed)
    }

    /// Bytes of one decoded brick in the stored type (the same at every level).
    pub fn brick_bytes(&self) -> usize {
        self.header.grid().padded_voxels() * self.header.dtype.size()
    }

    /// Asks the kernel to start reading brick `id`'s payload (level 0) and returns at once
    /// (`posix_fadvise(WILLNEED)`): a reader that hints a batch before reading it keeps many
    /// reads in flight instead of one `pread` at a time (the file is advised `RANDOM`: no
    /// readahead). A hint only; an unknown id or a refusal is ignored.
    pub fn will_need(&self, level: usize, id: u32) {
        if let Some(e) = self
            .levels
            .get(level)
            .and_then(Level::loaded)
            .and_then(|index| index.get(id as usize))
        {
            self.reader.will_need(e.offset, e.len as usize);
        }
    }

    /// The checksum-verified compressed payload of brick `id` of `level`, without decoding.
    pub fn read_payload(&self, level: usize, id: u32, out: &mut Vec<u8>) -> Result<()> {
        self.with_payload(level, id, |payload| {
            out.clear();
            out.extend_from_slice(payload);
            Ok(())
        })
    }

    /// Calls `use_payload` with brick `id` of `level`'s payload bytes, read by `pread`,
    /// counted as read and checksum-verified.
    fn with_payload<R>(
        &self,
        level: usize,
        id: u32,
        use_payload: impl FnOnce(&[u8]) -> Result<R>,
    ) -> Result<R> {
        if level >= self.levels.len() {
            return Err(StoreError::new(
                &self.path,
                format!("{} does not exist", name(level, id as usize)),
            ));
        }
        let e = *self
            .level(level)?
            .entries()
            .get(id as usize)
            .ok_or_else(|| {
                StoreError::new(
                    &self.path,
                    format!("{} does not exist", name(level, id as usize)),
                )
            })?;
        self.bytes_read.fetch_add(e.len as u64, Ordering::Relaxed);
        PAYLOAD.with(|p| {
            let mut payload = p.borrow_mut();
            payload.resize(e.len as usize, 0);
            let brick = name(level, id as usize);
            self.reader.read_at(&mut payload, e.offset).map_err(|err| {
                StoreError::new(
                    &self.path,
                    read_fault(&brick, e.offset, e.len as usize, &err),
                )
            })?;
            if crc32fast::hash(&payload) != e.crc {
                return Err(StoreError::new(
                    &self.path,
                    format!("{brick}: checksum mismatch (corrupt payload)"),
                ));
            }
            use_payload(&payload)
        })
    }

    /// Decodes brick `id` of `level` into `out` as little-endian voxels of the stored type,
    /// apron included (X fastest), after checking its checksum and decoded size.
    pub fn read_brick_bytes(&self, level: usize, id: u32, out: &mut Vec<u8>) -> Result<()> {
        self.with_payload(level, id, |payload| self.decode(level, id, payload, out))
    }

    /// Decodes `payload` of brick `id` of `level` into `out`, checking its decoded size.
    fn decode(&self, level: usize, id: u32, payload: &[u8], out: &mut Vec<u8>) -> Result<()> {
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
        let brick = name(level, id as usize);
        match n {
            Ok(n) if n == want => Ok(()),
            Ok(n) => Err(StoreError::new(
                &self.path,
                format!("{brick}: payload decodes to {n} bytes, expected {want}"),
            )),
            Err(err) => Err(StoreError::new(
                &self.path,
                format!("{brick}: corrupt payload ({err})"),
            )),
        }
    }

    /// Decodes brick `id` of `level` as f32 values (exact for every stored type).
    pub fn read_brick_f32(
        &self,
        level: usize,
        id: u32,
        scratch: &mut Vec<u8>,
        out: &mut Vec<f32>,
    ) -> Result<()> {
        self.read_brick_bytes(level, id, scratch)?;
        self.header.dtype.to_f32(scratch, out);
        Ok(())
    }

    /// Checks every brick's checksum and decoded size, at every level; returns the faults
    /// found.
    pub fn verify(&self) -> Vec<StoreError> {
        use rayon::prelude::*;
        let mut faults = Vec::new();
        let mut all: Vec<(usize, u32)> = Vec::new();
        for l in 0..self.levels() {
            match self.level(l) {
                Ok(level) => all.extend((0..level.grid().len() as u32).map(|id| (l, id))),
                Err(e) => faults.push(e),
            }
        }
        faults.extend(
            all.into_par_iter()
                .map_init(Vec::new, |buf, (l, id)| {
                    self.read_brick_bytes(l, id, buf).err()
                })
                .flatten()
                .collect::<Vec<_>>(),
        );
        faults
    }

    /// Compressed bytes of all payloads, every level (loading every level's index).
    pub fn payload_bytes(&self) -> Result<u64> {
        (0..self.levels()).try_fold(0, |sum, l| Ok(sum + self.level(l)?.payload_bytes()))
    }
}
