//! How POF values are fetched from the file: by positioned reads (`pread`) of whole
//! *chunks* — a table's one view across every brick, or all polynomial records — held in a
//! small shared cache, never through a memory map.
//!
//! Why chunks and not a map: a frame's culling reads the same few sample views of every
//! brick. In the table layout (slabs, view-major) one view of a slab is one contiguous run,
//! so a view costs one read per slab (dozens per frame), and the values then come from
//! memory. A map would touch the same pages, but a page the file no longer has (truncated,
//! unreadable) is a SIGBUS; a read is an error naming the file and the brick.

use crate::error::{Error, Result};
use pofvol_bricks::payload_reader::read_fault;
use pofvol_bricks::PayloadReader;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// Bytes of chunks a POF file keeps between frames (default 64 MiB; the chunks a frame is
/// using stay alive beyond it until the frame ends).
pub const CHUNK_CACHE_BYTES: usize = 64 << 20;

/// Which chunk: a table's sample view (θ-major index) or all polynomial records.
pub(crate) type ChunkKey = usize;

/// The key of the polynomial records' one chunk.
pub(crate) const POLY_CHUNK: ChunkKey = usize::MAX;

/// One contiguous run of the file to read into a chunk: (file offset, bytes).
pub(crate) type Run = (u64, usize);

/// The open POF file and the chunks read from it, least recently used first.
pub(crate) struct Chunks {
    path: PathBuf,
    reader: PayloadReader,
    held: Mutex<Vec<(ChunkKey, Arc<[u8]>)>>,
    budget: usize,
}

impl Chunks {
    /// Reads from `reader` (the file `path`), keeping at most `budget` bytes of chunks.
    pub(crate) fn new(path: PathBuf, reader: PayloadReader, budget: usize) -> Chunks {
        Chunks {
            path,
            reader,
            held: Mutex::new(Vec::new()),
            budget,
        }
    }

    /// Reads `buf.len()` bytes at `offset` (the header and directory at open); `what` names
    /// the part for the error.
    pub(crate) fn read(&self, buf: &mut [u8], offset: u64, what: &str) -> Result<()> {
        self.reader
            .read_at(buf, offset)
            .map_err(|e| Error::new(self.path.display(), read_fault(what, offset, buf.len(), &e)))
    }

    /// Chunk `key`, from memory or read from `runs` (concatenated in order). A failed read
    /// names `brick`, the brick whose lookup needed it.
    pub(crate) fn get(&self, key: ChunkKey, runs: &[Run], brick: u32) -> Result<Arc<[u8]>> {
        {
            let mut held = self.held.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(i) = held.iter().position(|(k, _)| *k == key) {
                let c = held.remove(i);
                let data = c.1.clone();
                held.push(c);
                return Ok(data);
            }
        }
        let total = runs.iter().map(|r| r.1).sum();
        let mut data = vec![0u8; total];
        let mut at = 0;
        for &(offset, len) in runs {
            let what = match key {
                POLY_CHUNK => format!("brick {brick}: POF records"),
                v => format!("brick {brick}: POF records of sample view {v}"),
            };
            self.read(&mut data[at..at + len], offset, &what)?;
            at += len;
        }
        let data: Arc<[u8]> = data.into();
        let mut held = self.held.lock().unwrap_or_else(|p| p.into_inner());
        if !held.iter().any(|(k, _)| *k == key) {
            held.push((key, data.clone()));
            let mut used: usize = held.iter().map(|c| c.1.len()).sum();
            while used > self.budget && held.len() > 1 {
                used -= held.remove(0).1.len();
            }
        }
        Ok(data)
    }
}

/// Per-thread state of POF lookups: the sample views near the direction being looked up
/// and the chunks this thread already holds, so that a frame takes the shared cache's lock
/// once per chunk and thread, not once per brick. Default: empty.
#[derive(Default)]
pub struct PofCursor {
    pub(crate) near: Vec<(usize, usize)>,
    pub(crate) mine: Vec<(ChunkKey, Arc<[u8]>)>,
    /// Per entry of `near`, its chunk in `mine`.
    pub(crate) near_chunks: Vec<usize>,
    /// The direction (its bits) `near` and `near_chunks` were found for, once found: the
    /// next lookup along the same direction (every brick of an orthographic frame) skips
    /// finding them again.
    pub(crate) near_dir: Option<[u64; 3]>,
    /// `near_dir`'s normalised angles (θ/180°, φ/360°), for polynomials.
    pub(crate) near_xy: (f64, f64),
    /// A direction (its bits) and its view frame (`views::view_frame`), as `near_dir`.
    pub(crate) frame: Option<([u64; 3], glam::DVec3, glam::DVec3)>,
    /// Scratch of `PofStore::bound`'s depths.
    pub(crate) depths: Vec<f64>,
}

impl PofCursor {
    /// The position in `mine` of chunk `key`, fetched through `fetch` if not held.
    pub(crate) fn chunk(
        &mut self,
        key: ChunkKey,
        fetch: impl FnOnce() -> Result<Arc<[u8]>>,
    ) -> Result<usize> {
        if let Some(i) = self.mine.iter().position(|(k, _)| *k == key) {
            return Ok(i);
        }
        self.mine.push((key, fetch()?));
        Ok(self.mine.len() - 1)
    }
}
