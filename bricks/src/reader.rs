//! Reading a store: open and validate, decode bricks of any level, verify checksums.
//!
//! Every byte comes through positioned reads of one open file (`pread`, see
//! [`PayloadReader`]), not a memory map: a file that shrinks or fails under a running frame
//! then gives an error naming the file and the brick, where a mapped page past the new end
//! would raise SIGBUS. The open descriptor keeps a store replaced by rename readable as it
//! was.

use crate::error::{Result, StoreError};
use crate::format::{BrickEntry, Header, ENTRY_LEN, HEADER_LEN};
use crate::grid::BrickGrid;
use crate::pyramid::Placement;
use std::cell::RefCell;
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Positioned reads of an open file: the one way the store's bytes are fetched.
///
/// Why not a map: payloads are small (a few KB) and each is read once into a decoder, so a
/// copy costs nothing beside zstd, while a mapped read of a page the file no longer has (a
/// truncation, a device error) is a signal, not an error. One `pread` per payload is also
/// one I/O request on a cold cache where a map faults page by page.
#[derive(Debug)]
pub struct PayloadReader {
    file: File,
}

impl PayloadReader {
    /// Reads through `file`, which stays open (and its inode alive) as long as the reader.
    pub fn new(file: File) -> PayloadReader {
        // Culling decides which payloads are read; readahead would read the culled ones too.
        // SAFETY: a hint on a descriptor this reader owns; failure changes nothing.
        unsafe {
            use std::os::fd::AsRawFd;
            libc::posix_fadvise(file.as_raw_fd(), 0, 0, libc::POSIX_FADV_RANDOM);
        }
        PayloadReader { file }
    }

    /// Asks the kernel to start reading `len` bytes at `offset`; returns at once (a hint).
    pub fn will_need(&self, offset: u64, len: usize) {
        // SAFETY: a hint on a descriptor this reader owns; failure changes nothing.
        unsafe {
            use std::os::fd::AsRawFd;
            libc::posix_fadvise(
                self.file.as_raw_fd(),
                offset as libc::off_t,
                len as libc::off_t,
                libc::POSIX_FADV_WILLNEED,
            );
        }
    }

    /// Reads `buf.len()` bytes at `offset`; a short file is `UnexpectedEof`.
    pub fn read_at(&self, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
        self.file.read_exact_at(buf, offset)
    }
}

/// What a failed read of `what` at `offset` means, in words: a file shorter than it was at
/// open was truncated while in use.
pub fn read_fault(what: &str, offset: u64, len: usize, err: &std::io::Error) -> String {
    if err.kind() == std::io::ErrorKind::UnexpectedEof {
        format!(
            "{what}: cannot read {len} bytes at byte {offset}: the file is shorter than when \
             it was opened (truncated while in use)"
        )
    } else {
        format!("{what}: cannot read {len} bytes at byte {offset}: {err}")
    }
}

/// An open store: the file open for positioned reads, header and the indices of every
/// level validated.
///
/// Level 0 is the volume at full resolution; the methods without a level (`grid`, `entry`,
/// `entries`, `read_brick_bytes`, `read_brick_f32`) are level 0's. `levels()` and
/// `level(l)` give the pyramid (see `crate::pyramid` for how levels are made and placed).
pub struct Store {
    path: PathBuf,
    reader: PayloadReader,
    header: Header,
    levels: Vec<Level>,
    bytes_read: AtomicU64,
}

/// One resolution level of a store: its brick grid, index and world placement.
///
/// Bricks of every level have the store's brick edge and apron, so a decoded brick of any
/// level has the same size and layout as one of level 0.
#[derive(Clone, Debug)]
pub struct Level {
    number: usize,
    grid: BrickGrid,
    index: Vec<BrickEntry>,
    placement: Placement,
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
    pub fn entry(&self, id: u32) -> &BrickEntry {
        &self.index[id as usize]
    }

    /// All index entries of this level, by linear brick id.
    pub fn entries(&self) -> &[BrickEntry] {
        &self.index
    }

    /// Where the level's voxels lie in the world (origin of voxel 0, spacing).
    pub fn placement(&self) -> Placement {
        self.placement
    }

    /// Compressed bytes of this level's payloads.
    pub fn payload_bytes(&self) -> u64 {
        self.index.iter().map(|e| e.len as u64).sum()
    }
}

thread_local! {
    static DECOMPRESSOR: RefCell<Option<zstd::bulk::Decompressor<'static>>> = const { RefCell::new(None) };
    /// The compressed bytes of the payload being decoded (reused: no allocation per brick).
    static PAYLOAD: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

impl Store {
    /// Opens and validates `path`: magic, version, header checksum, index checksum, and
    /// that every payload of every level lies inside the data area without overlapping
    /// another.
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
        let index_bytes = read(
            header.index_offset,
            (header.data_offset - header.index_offset) as usize,
            "brick index",
        )?;
        if crc32fast::hash(&index_bytes) != header.index_crc {
            return Err(StoreError::new(
                path,
                "brick index checksum mismatch (the index is corrupt)",
            ));
        }
        let mut entries = index_bytes.chunks_exact(ENTRY_LEN).map(BrickEntry::decode);
        let levels: Vec<Level> = header
            .level_grids()
            .into_iter()
            .enumerate()
            .map(|(number, grid)| Level {
                number,
                grid,
                index: entries.by_ref().take(grid.len()).collect(),
                placement: Placement::of_level(number, header.spacing),
            })
            .collect();
        let raw_len = header.grid().padded_voxels() * header.dtype.size();
        let bound = zstd::zstd_safe::compress_bound(raw_len) as u64;
        let mut spans: Vec<(u64, u64, usize, usize)> = Vec::new();
        for level in &levels {
            let l = level.number;
            for (id, e) in level.index.iter().enumerate() {
                let end = e.offset.checked_add(e.len as u64);
                if e.offset < header.data_offset || end.is_none_or(|x| x > len) {
                    return Err(StoreError::new(
                        path,
                        format!("{}: payload offset points outside the file", name(l, id)),
                    ));
                }
                if e.len as u64 > bound || e.len == 0 {
                    return Err(StoreError::new(
                        path,
                        format!("{}: absurd payload length {}", name(l, id), e.len),
                    ));
                }
                // Every brick's values (apron included) are voxels of the volume or means of
                // them, so its range lies inside the header's; this also refuses NaN and
                // infinite bounds.
                if !(e.min <= e.max && e.min >= header.value_min && e.max <= header.value_max) {
                    return Err(StoreError::new(
                        path,
                        format!(
                            "{}: invalid value range {} .. {} (the volume's is {} .. {})",
                            name(l, id),
                            e.min,
                            e.max,
                            header.value_min,
                            header.value_max
                        ),
                    ));
                }
                spans.push((e.offset, e.offset + e.len as u64, l, id));
            }
        }
        spans.sort_unstable();
        for w in spans.windows(2) {
            if w[1].0 < w[0].1 {
                let (a, b) = (name(w[0].2, w[0].3), name(w[1].2, w[1].3));
                let msg = if w[0].2 == 0 && w[1].2 == 0 {
                    format!("bricks {} and {} have overlapping payloads", w[0].3, w[1].3)
                } else {
                    format!("{a} and {b} have overlapping payloads")
                };
                return Err(StoreError::new(path, msg));
            }
        }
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
        &self.levels[0].grid
    }

    /// Index entry of brick `id` of level 0.
    pub fn entry(&self, id: u32) -> &BrickEntry {
        &self.levels[0].index[id as usize]
    }

    /// All index entries of level 0, by linear brick id.
    pub fn entries(&self) -> &[BrickEntry] {
        &self.levels[0].index
    }

    /// Number of resolution levels, level 0 included (1 for a store without a pyramid).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Level `l` (0 = full resolution). Panics if `l >= self.levels()`.
    pub fn level(&self, l: usize) -> &Level {
        &self.levels[l]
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
            .and_then(|l| l.index.get(id as usize))
        {
            self.reader.will_need(e.offset, e.len as usize);
        }
    }

    /// Decodes brick `id` of level 0 into `out` as little-endian voxels of the stored type,
    /// apron included (X fastest), after checking its checksum and decoded size.
    pub fn read_brick_bytes(&self, id: u32, out: &mut Vec<u8>) -> Result<()> {
        self.read_level_brick_bytes(0, id, out)
    }

    /// Decodes brick `id` of level 0 as f32 values (exact for every stored type).
    pub fn read_brick_f32(&self, id: u32, scratch: &mut Vec<u8>, out: &mut Vec<f32>) -> Result<()> {
        self.read_level_brick_f32(0, id, scratch, out)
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
        let e = *self
            .levels
            .get(level)
            .and_then(|l| l.index.get(id as usize))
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
    pub fn read_level_brick_bytes(&self, level: usize, id: u32, out: &mut Vec<u8>) -> Result<()> {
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
    pub fn read_level_brick_f32(
        &self,
        level: usize,
        id: u32,
        scratch: &mut Vec<u8>,
        out: &mut Vec<f32>,
    ) -> Result<()> {
        self.read_level_brick_bytes(level, id, scratch)?;
        self.header.dtype.to_f32(scratch, out);
        Ok(())
    }

    /// Checks every brick's checksum and decoded size, at every level; returns the faults
    /// found.
    pub fn verify(&self) -> Vec<StoreError> {
        use rayon::prelude::*;
        let all: Vec<(usize, u32)> = self
            .levels
            .iter()
            .flat_map(|l| (0..l.index.len() as u32).map(move |id| (l.number, id)))
            .collect();
        all.into_par_iter()
            .map_init(Vec::new, |buf, (l, id)| {
                self.read_level_brick_bytes(l, id, buf).err()
            })
            .flatten()
            .collect()
    }

    /// Compressed bytes of all payloads, every level.
    pub fn payload_bytes(&self) -> u64 {
        self.levels.iter().map(Level::payload_bytes).sum()
    }
}

/// How errors name a brick: "brick 7" at level 0 (as before levels existed), "level 2
/// brick 7" above.
fn name(level: usize, id: usize) -> String {
    if level == 0 {
        format!("brick {id}")
    } else {
        format!("level {level} brick {id}")
    }
}
