//! The classified levels' file (`STORE.pof-<family>.classes`, `pof::classes_path`), written
//! once by `compute` and read by the renderer brick by brick.
//!
//! Layout, little-endian: a header (`MAGIC`, version, bases, levels, the family's bases hash,
//! level 0's fingerprint, then per level above 0 its dims, brick edge and apron); the records,
//! one zstd frame per coarse brick some basis can see (its `channels`, `compute`'s order:
//! each channel's scale in the brick as f32, then per channel the brick's voxels as 16-bit
//! fractions of it: the means unsigned of their largest, an error ≤ 1/131070 of that value
//! in half the bytes of f32, which also compress better; the covariances signed of their
//! largest magnitude), level by level in id order; the index (per brick: offset, length, CRC-32 of the
//! frame, and per basis the largest σ̄ᵢ in the brick); a footer (the index's offset and
//! length, the CRC-32 of header and index, `END`). A brick no basis can see has length 0.
//! Keyed to the store by level 0's fingerprint (what the means come from, which `pyramid`
//! keeps) and the coarse grids, and to the family by its bases' hash (not the weights).

use super::weighted::{WeightedBrick, WeightedCache};
use super::{channels, frame_normals, CHANNELS, NORMAL_CHANNELS, VARIANCE_PATH_VOXELS};
use crate::error::{Error, Result};
use crate::task::Task;
use crate::tf::TfFamily;
use pofvol_bricks::atomic::AtomicFile;
use pofvol_bricks::{Store, Wording};
use std::collections::HashMap;
use std::io::{BufWriter, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Starts with the POF files' magic: the output guard knows it as one of them.
const MAGIC: [u8; 8] = *b"PVPOF\0CL";
const END: [u8; 8] = *b"PVCLEND\0";
/// Version 5: the means quantized to 16 bits of their brick's largest, the covariances to
/// signed 16 bits of their largest magnitude, and after each record its normals in a frame
/// of their own, signed 8 bits of their largest (version 4 had no normals; version 3 kept
/// the channels in f32).
const VERSION: u32 = 5;
const FOOTER: usize = 8 + 8 + 4 + 8;
/// zstd level of the records (the store's own default).
const ZSTD_LEVEL: i32 = 3;
/// Decoded records the renderer keeps (each `channels` × padded³ f32).
const CACHE_BYTES: usize = 512 << 20;

/// One coarse brick's record, compressed: the channels a frame draws, then the normals
/// only a shaded frame reads.
pub(crate) struct BrickRecord {
    frame: Vec<u8>,
    normals: Vec<u8>,
    max: Vec<f32>,
}

impl BrickRecord {
    /// The record of a brick's channels (`compute`'s `summed_channels`, `pv` voxels each).
    pub(crate) fn of(all: &[f32], bases: usize, pv: usize) -> BrickRecord {
        let (means, normals) = all.split_at(channels(bases) * pv);
        let tops: Vec<f32> = means
            .chunks_exact(pv)
            .map(|c| c.iter().fold(0f32, |m, &v| m.max(v)))
            .collect();
        let max: Vec<f32> = (0..bases).map(|i| tops[i * CHANNELS]).collect();
        if max.iter().all(|&m| m == 0.0) {
            return BrickRecord {
                frame: Vec::new(),
                normals: Vec::new(),
                max,
            };
        }
        let nq = CHANNELS * bases;
        // The covariances' scale: their largest magnitude (they may be negative).
        let tops: Vec<f32> = tops[..nq]
            .iter()
            .copied()
            .chain(
                means[nq * pv..]
                    .chunks_exact(pv)
                    .map(|c| c.iter().fold(0f32, |m, &v| m.max(v.abs()))),
            )
            .collect();
        let mut raw: Vec<u8> = Vec::with_capacity(record_len(bases, pv));
        for t in &tops {
            raw.extend_from_slice(&t.to_le_bytes());
        }
        for (ch, (c, &t)) in means.chunks_exact(pv).zip(&tops).enumerate() {
            if ch < nq {
                let q = if t > 0.0 { 65535.0 / t } else { 0.0 };
                for &v in c {
                    raw.extend_from_slice(
                        &(((v * q).round().clamp(0.0, 65535.0)) as u16).to_le_bytes(),
                    );
                }
            } else {
                // Signed 16-bit fractions of the largest: a small variance beside the brick's
                // largest rounds towards 0, which draws that voxel nearer its mean (measured:
                // docs/PERFORMANCE.md).
                let q = if t > 0.0 { 32767.0 / t } else { 0.0 };
                for &v in c {
                    raw.extend_from_slice(
                        &(((v * q).round().clamp(-32767.0, 32767.0)) as i16).to_le_bytes(),
                    );
                }
            }
        }
        let frame = zstd::bulk::compress(&raw, ZSTD_LEVEL).expect("zstd in memory");
        // The normals as signed 8-bit fractions of each channel's largest magnitude: only
        // their direction lights, and 16 bits of the fine gradients' noise would more than
        // double the record.
        let mut raw: Vec<u8> = Vec::with_capacity(normals_len(bases, pv));
        let tops: Vec<f32> = normals
            .chunks_exact(pv)
            .map(|c| c.iter().fold(0f32, |m, &v| m.max(v.abs())))
            .collect();
        for t in &tops {
            raw.extend_from_slice(&t.to_le_bytes());
        }
        for (c, &t) in normals.chunks_exact(pv).zip(&tops) {
            let q = if t > 0.0 { 127.0 / t } else { 0.0 };
            raw.extend(
                c.iter()
                    .map(|&v| (v * q).round().clamp(-127.0, 127.0) as i8 as u8),
            );
        }
        let normals = zstd::bulk::compress(&raw, ZSTD_LEVEL).expect("zstd in memory");
        BrickRecord {
            frame,
            normals,
            max,
        }
    }

    /// Whether no basis can see the brick.
    pub(crate) fn is_empty(&self) -> bool {
        self.frame.is_empty()
    }
}

/// Bytes of a decoded record: per channel its scale (f32), then per channel 16 bits per
/// voxel.
fn record_len(bases: usize, pv: usize) -> usize {
    channels(bases) * (4 + 2 * pv)
}

/// Bytes of a decoded normals frame: per channel its scale (f32), then 8 bits per voxel.
fn normals_len(bases: usize, pv: usize) -> usize {
    NORMAL_CHANNELS * bases * (4 + pv)
}

/// Decoded records by (level, id, whether the normals), and the bytes they hold.
type RecordCache = (HashMap<(u8, u32, bool), Arc<Vec<f32>>>, usize);

/// Per brick of the index.
#[derive(Clone, Debug)]
struct IndexEntry {
    offset: u64,
    len: u32,
    crc: u32,
    /// The normals' frame, after the record's.
    normals_len: u32,
    normals_crc: u32,
    max: Vec<f32>,
}

impl IndexEntry {
    /// (offset, length, checksum) of the record's channels or of its normals.
    fn frame(&self, normals: bool) -> (u64, u32, u32) {
        if normals {
            (
                self.offset + self.len as u64,
                self.normals_len,
                self.normals_crc,
            )
        } else {
            (self.offset, self.len, self.crc)
        }
    }
}

/// Bytes of an index entry of a family of `bases` bases.
fn entry_len(bases: usize) -> usize {
    24 + 4 * bases
}

fn header(store: &Store, tf: &TfFamily) -> Result<Vec<u8>> {
    let mut h = Vec::new();
    h.extend_from_slice(&MAGIC);
    h.extend_from_slice(&VERSION.to_le_bytes());
    h.extend_from_slice(&(tf.bases.len() as u32).to_le_bytes());
    h.extend_from_slice(&(store.levels() as u32).to_le_bytes());
    h.extend_from_slice(&tf.bases_hash().to_le_bytes());
    h.extend_from_slice(&store.level(0)?.fingerprint().to_le_bytes());
    for l in 1..store.levels() {
        let g = store.level_grid(l);
        for d in g.dims {
            h.extend_from_slice(&d.to_le_bytes());
        }
        h.extend_from_slice(&g.brick.to_le_bytes());
        h.extend_from_slice(&g.apron.to_le_bytes());
    }
    Ok(h)
}

/// Writes a classified levels' file record by record (in `compute`'s order), atomically.
pub(crate) struct ClassWriter {
    path: PathBuf,
    file: AtomicFile,
    header: Vec<u8>,
    bases: usize,
    offset: u64,
    index: Vec<IndexEntry>,
}

impl ClassWriter {
    pub(crate) fn create(path: &Path, store: &Store, tf: &TfFamily) -> Result<ClassWriter> {
        let header = header(store, tf)?;
        let mut file = AtomicFile::create(path)?;
        let io = |e: std::io::Error| Error::new(path.display(), format!("cannot write: {e}"));
        file.file().write_all(&header).map_err(io)?;
        Ok(ClassWriter {
            path: path.to_path_buf(),
            file,
            offset: header.len() as u64,
            header,
            bases: tf.bases.len(),
            index: Vec::new(),
        })
    }

    pub(crate) fn push(&mut self, r: BrickRecord) -> Result<()> {
        let io = |e: std::io::Error| Error::new(self.path.display(), format!("cannot write: {e}"));
        self.file.file().write_all(&r.frame).map_err(io)?;
        self.file.file().write_all(&r.normals).map_err(io)?;
        self.index.push(IndexEntry {
            offset: self.offset,
            len: r.frame.len() as u32,
            crc: crc32fast::hash(&r.frame),
            normals_len: r.normals.len() as u32,
            normals_crc: crc32fast::hash(&r.normals),
            max: r.max,
        });
        self.offset += (r.frame.len() + r.normals.len()) as u64;
        Ok(())
    }

    /// Writes index and footer and renames the file into place: its length.
    pub(crate) fn finish(mut self) -> Result<u64> {
        let mut index = Vec::new();
        for e in &self.index {
            index.extend_from_slice(&e.offset.to_le_bytes());
            index.extend_from_slice(&e.len.to_le_bytes());
            index.extend_from_slice(&e.crc.to_le_bytes());
            index.extend_from_slice(&e.normals_len.to_le_bytes());
            index.extend_from_slice(&e.normals_crc.to_le_bytes());
            for m in &e.max {
                index.extend_from_slice(&m.to_le_bytes());
            }
        }
        debug_assert!(self.index.iter().all(|e| e.max.len() == self.bases));
        let mut crc = crc32fast::Hasher::new();
        crc.update(&self.header);
        crc.update(&index);
        let mut footer = Vec::new();
        footer.extend_from_slice(&self.offset.to_le_bytes());
        footer.extend_from_slice(&(index.len() as u64).to_le_bytes());
        footer.extend_from_slice(&crc.finalize().to_le_bytes());
        footer.extend_from_slice(&END);
        let path = self.path.clone();
        let io = |e: std::io::Error| Error::new(path.display(), format!("cannot write: {e}"));
        let mut w = BufWriter::new(self.file.file());
        w.write_all(&index).map_err(io)?;
        w.write_all(&footer).map_err(io)?;
        w.flush().map_err(io)?;
        drop(w);
        let len = self.offset + (index.len() + footer.len()) as u64;
        self.file.commit()?;
        Ok(len)
    }
}

/// A classified levels' file opened for rendering: its index in memory, records read and
/// decoded on first use (kept up to `CACHE_BYTES`).
pub struct ClassLevels {
    path: PathBuf,
    file: std::fs::File,
    bases: usize,
    /// Per level (index 0: level 1), per brick id.
    index: Vec<Vec<IndexEntry>>,
    /// Padded voxels per brick, per level (index 0: level 1).
    voxels: Vec<usize>,
    /// Stored voxels per axis of a brick, and of them the apron before its own, per level
    /// (index 0: level 1).
    sides: Vec<(usize, usize)>,
    cache: Mutex<RecordCache>,
    /// The records combined under the last frame's weights.
    weighted: WeightedCache,
    bytes_read: AtomicU64,
    /// The first fault met while drawing (a frame reports it after casting).
    fault: Mutex<Option<Error>>,
}

impl ClassLevels {
    /// Opens the file at `path` for `store` and `tf`: an error (naming the file) unless it is
    /// whole and was computed for this store's level 0 and pyramid and this family's bases.
    pub fn open(path: &Path, store: &Store, tf: &TfFamily) -> Result<ClassLevels> {
        let bad = |m: &str| Error::new(path.display(), m);
        let file = std::fs::File::open(path)
            .map_err(|e| Error::new(path.display(), format!("cannot open: {e}")))?;
        let len = file
            .metadata()
            .map_err(|e| Error::new(path.display(), format!("cannot read: {e}")))?
            .len();
        let read = |off: u64, n: usize| -> Result<Vec<u8>> {
            let mut b = vec![0u8; n];
            file.read_exact_at(&mut b, off)
                .map_err(|e| Error::new(path.display(), format!("cannot read: {e}")))?;
            Ok(b)
        };
        if len < (MAGIC.len() + FOOTER) as u64 || read(0, 8)? != MAGIC {
            return Err(bad("not a classified levels file"));
        }
        let f = read(len - FOOTER as u64, FOOTER)?;
        let u64_at = |b: &[u8], o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let u32_at = |b: &[u8], o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        if f[20..28] != END {
            return Err(Error::new(
                path.display(),
                Wording::from("truncated (no footer): recompute it with ").term(Task::PofsAgain),
            ));
        }
        let (index_at, index_len, crc) = (u64_at(&f, 0), u64_at(&f, 8), u32_at(&f, 16));
        let want = header(store, tf)?;
        if index_at.checked_add(index_len) != Some(len - FOOTER as u64)
            || index_at < want.len() as u64
        {
            return Err(bad("damaged (index out of place)"));
        }
        let head = read(0, want.len())?;
        let index = read(index_at, index_len as usize)?;
        let mut h = crc32fast::Hasher::new();
        h.update(&head);
        h.update(&index);
        if h.finalize() != crc {
            return Err(bad("damaged (checksum of header and index)"));
        }
        if head[8..12] != want[8..12] {
            return Err(bad("of another format version"));
        }
        if head[12..16] != want[12..16] || head[20..28] != want[20..28] {
            return Err(bad("computed for another TF family"));
        }
        if head != want {
            return Err(bad("computed for another store or pyramid"));
        }
        let bases = tf.bases.len();
        let entry = entry_len(bases);
        let mut levels = Vec::new();
        let mut voxels = Vec::new();
        let mut sides = Vec::new();
        let mut at = 0;
        for l in 1..store.levels() {
            let g = store.level_grid(l);
            let n = g.len();
            if index.len() < at + n * entry {
                return Err(bad("damaged (short index)"));
            }
            let pv = g.padded_voxels();
            let full = record_len(bases, pv) as u64;
            let full_normals = normals_len(bases, pv) as u64;
            let entries: Vec<IndexEntry> = (0..n)
                .map(|i| {
                    let b = &index[at + i * entry..][..entry];
                    IndexEntry {
                        offset: u64_at(b, 0),
                        len: u32_at(b, 8),
                        crc: u32_at(b, 12),
                        normals_len: u32_at(b, 16),
                        normals_crc: u32_at(b, 20),
                        max: (0..bases)
                            .map(|j| {
                                f32::from_le_bytes(b[24 + 4 * j..28 + 4 * j].try_into().unwrap())
                            })
                            .collect(),
                    }
                })
                .collect();
            if entries.iter().any(|e| {
                e.offset + e.len as u64 + e.normals_len as u64 > index_at
                    || e.len as u64 > full + 4096
                    || e.normals_len as u64 > full_normals + 4096
            }) {
                return Err(bad("damaged (a record out of place)"));
            }
            at += n * entry;
            levels.push(entries);
            voxels.push(pv);
            sides.push((g.padded(), g.apron as usize));
        }
        if at != index.len() {
            return Err(bad("damaged (index of another length)"));
        }
        Ok(ClassLevels {
            path: path.to_path_buf(),
            file,
            bases,
            index: levels,
            voxels,
            sides,
            cache: Mutex::new((HashMap::new(), 0)),
            weighted: WeightedCache::default(),
            bytes_read: AtomicU64::new(0),
            fault: Mutex::new(None),
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether brick `id` of `level` (≥ 1) shows nothing under weights `k`: every basis of
    /// nonzero weight has σ̄ᵢ = 0 throughout it (apron included).
    pub fn empty(&self, level: usize, id: u32, k: &[f64]) -> bool {
        let e = &self.index[level - 1][id as usize];
        e.len == 0 || e.max.iter().zip(k).all(|(&m, &ki)| m == 0.0 || ki == 0.0)
    }

    /// Bytes of records read from the file so far.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read.load(Ordering::Relaxed)
    }

    /// The first fault met reading a record since the last call (records that fail are
    /// drawn as nothing; the frame then fails with this).
    pub fn take_fault(&self) -> Option<Error> {
        self.fault.lock().unwrap().take()
    }

    /// The channels (`classes::channels`) of brick `id` of `level` (≥ 1; channel-major, then
    /// voxel), or with `normals` its `NORMAL_CHANNELS` per basis, read and checked on first
    /// use; `None` for a brick no basis can see, or after a fault (kept for `take_fault`).
    pub fn channels(&self, level: usize, id: u32, normals: bool) -> Option<Arc<Vec<f32>>> {
        let e = &self.index[level - 1][id as usize];
        if e.len == 0 {
            return None;
        }
        let key = (level as u8, id, normals);
        if let Some(v) = self.cache.lock().unwrap().0.get(&key) {
            return Some(v.clone());
        }
        match self.read(level, e, normals) {
            Ok(v) => {
                let v = Arc::new(v);
                let mut c = self.cache.lock().unwrap();
                let cost = v.len() * 4;
                if c.1 + cost > CACHE_BYTES {
                    c.0.clear();
                    c.1 = 0;
                }
                c.0.insert(key, v.clone());
                c.1 += cost;
                Some(v)
            }
            Err(err) => {
                self.fault.lock().unwrap().get_or_insert(err);
                None
            }
        }
    }

    /// Brick `id` of `level` (≥ 1) as weights `k` draw it (`WeightedBrick::new`) where a
    /// level-0 voxel is `voxel` world units along a ray: the variance acts over
    /// `VARIANCE_PATH_VOXELS` of the level's voxels; with `shaded` its normals too. Made once
    /// while the weights, voxel and shading stay; `None` where nothing shows, or after a
    /// fault (kept for `take_fault`).
    pub fn weighted(
        &self,
        level: usize,
        id: u32,
        k: &[f32],
        voxel: f32,
        shaded: bool,
    ) -> Option<Arc<WeightedBrick>> {
        let key: Vec<u32> = k
            .iter()
            .chain([&voxel])
            .map(|x| x.to_bits())
            .chain([u32::from(shaded)])
            .collect();
        let (side, apron) = self.sides[level - 1];
        let length = voxel * (1u32 << level) as f32 * VARIANCE_PATH_VOXELS;
        self.weighted.get(&key, level, id, || {
            if self.index[level - 1][id as usize].len == 0 {
                return Some(None);
            }
            let stored = self.channels(level, id, false)?;
            let Some(brick) = WeightedBrick::new(&stored, side, apron, k, length) else {
                return Some(None);
            };
            if !shaded {
                return Some(Some(brick));
            }
            // Only a brick that shows something needs its normals read.
            let normals = self.channels(level, id, true)?;
            Some(Some(brick.with_normals(frame_normals(
                &normals,
                side * side * side,
                k,
            ))))
        })
    }

    /// The number of per-basis channels a frame's weights apply to.
    pub fn bases(&self) -> usize {
        self.bases
    }

    /// Padded voxels of a brick of `level` (≥ 1).
    pub fn voxels(&self, level: usize) -> usize {
        self.voxels[level - 1]
    }

    fn read(&self, level: usize, e: &IndexEntry, normals: bool) -> Result<Vec<f32>> {
        let bad = |m: String| Error::new(self.path.display(), m);
        let (offset, flen, fcrc) = e.frame(normals);
        let mut frame = vec![0u8; flen as usize];
        self.file
            .read_exact_at(&mut frame, offset)
            .map_err(|err| bad(format!("cannot read a record at byte {offset}: {err}")))?;
        self.bytes_read.fetch_add(flen as u64, Ordering::Relaxed);
        if crc32fast::hash(&frame) != fcrc {
            return Err(bad(format!("damaged record at byte {offset} (checksum)")));
        }
        let pv = self.voxels(level);
        let (nch, len) = if normals {
            (NORMAL_CHANNELS * self.bases, normals_len(self.bases, pv))
        } else {
            (channels(self.bases), record_len(self.bases, pv))
        };
        let nq = CHANNELS * self.bases;
        let bytes = zstd::bulk::decompress(&frame, len)
            .map_err(|err| bad(format!("damaged record at byte {offset}: {err}")))?;
        if bytes.len() != len {
            return Err(bad(format!("damaged record at byte {offset} (length)")));
        }
        let (tops, values) = bytes.split_at(4 * nch);
        if normals {
            let mut out = Vec::with_capacity(nch * pv);
            for (c, t) in values.chunks_exact(pv).zip(tops.chunks_exact(4)) {
                let step = f32::from_le_bytes(t.try_into().unwrap()) / 127.0;
                out.extend(c.iter().map(|&q| q as i8 as f32 * step));
            }
            return Ok(out);
        }
        let mut out = Vec::with_capacity(nch * pv);
        for (ch, (c, t)) in values
            .chunks_exact(2 * pv)
            .zip(tops.chunks_exact(4))
            .enumerate()
        {
            let top = f32::from_le_bytes(t.try_into().unwrap());
            if ch < nq {
                let step = top / 65535.0;
                out.extend(
                    c.chunks_exact(2)
                        .map(|q| u16::from_le_bytes([q[0], q[1]]) as f32 * step),
                );
            } else {
                let step = top / 32767.0;
                out.extend(
                    c.chunks_exact(2)
                        .map(|q| i16::from_le_bytes([q[0], q[1]]) as f32 * step),
                );
            }
        }
        Ok(out)
    }
}
