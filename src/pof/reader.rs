//! Reading POF files: `PofStore`, checked against its store and TF family when opened, read
//! by positioned reads a chunk at a time (`chunks`).

use super::chunks::{Chunks, Run, POLY_CHUNK};
use super::format::{bf16, Encoding, HEADER_LEN, MAGIC, NO_RECORD, SLAB, VERSION};
use super::{poly, Combine, PofCursor, PofWeighting, ViewGrid, CHUNK_CACHE_BYTES, MAX_SUBDIV};
use crate::error::{Error, Result};
use crate::task::Task;
use crate::tf::TfFamily;
use glam::DVec3;
use pofvol_bricks::{Store, Wording};
use std::path::Path;

/// The POFs of a store, read by positioned reads a chunk at a time (`chunks.rs`): only
/// the views culling looks at are read, and a file that shrinks or fails under a running
/// frame gives an error, not a signal.
pub struct PofStore {
    chunks: Chunks,
    views: ViewGrid,
    encoding: Encoding,
    bases: usize,
    subdiv: usize,
    has_sets: bool,
    dir: Vec<u32>,
    records_at: usize,
    record_len: usize,
    records: usize,
}

/// Lookups in a cursor's own chunks before it lets them go (bounds its memory).
const CURSOR_CHUNKS: usize = 128;

impl PofStore {
    /// Opens the POF file `path` made for `store` and `tf`; a file for another store or
    /// another family is an error saying so. The file stays open: a POF file replaced by
    /// rename while this is open is not seen (nor mixed in).
    pub fn open(path: &Path, store: &Store, tf: &TfFamily) -> Result<PofStore> {
        PofStore::open_level(path, store, 0, tf)
    }

    /// Opens the POF file of pyramid level `level` (`precompute_level`); a file of another
    /// level is an error saying so.
    pub fn open_level(path: &Path, store: &Store, level: usize, tf: &TfFamily) -> Result<PofStore> {
        let bad = |m: &str| Error::new(path.display(), m);
        let file = std::fs::File::open(path)
            .map_err(|e| Error::new(path.display(), format!("cannot open POF file: {e}")))?;
        let file_len = file
            .metadata()
            .map_err(|e| Error::new(path.display(), format!("cannot stat POF file: {e}")))?
            .len();
        let chunks = Chunks::new(
            path.to_path_buf(),
            pofvol_bricks::PayloadReader::new(file),
            CHUNK_CACHE_BYTES,
        );
        if file_len < HEADER_LEN as u64 {
            return Err(bad("not a pofvol POF file"));
        }
        let mut head = [0u8; HEADER_LEN];
        chunks.read(&mut head, 0, "POF header")?;
        if head[0..8] != MAGIC {
            return Err(bad("not a pofvol POF file"));
        }
        let u32_at = |o: usize| u32::from_le_bytes(head[o..o + 4].try_into().unwrap());
        let u64_at = |o: usize| u64::from_le_bytes(head[o..o + 8].try_into().unwrap());
        if crc32fast::hash(&head[..124]) != u32_at(124) {
            return Err(bad("POF header checksum mismatch"));
        }
        let version = u32_at(8);
        if !(1..=VERSION).contains(&version) {
            return Err(bad("POF format version not supported by this build"));
        }
        let h = store.header();
        let same_data = match version {
            1 => u64_at(40) == h.file_len && u32_at(48) == h.index_crc,
            _ => level < store.levels() && u64_at(40) == store.level(level)?.fingerprint(),
        };
        if !same_data
            || level >= store.levels()
            || u64_at(32) != store.level_grid(level).len() as u64
            || u32_at(68) as usize != level
        {
            return Err(Error::new(
                path.display(),
                Wording::from("these POFs were computed for another store: run ")
                    .term(Task::PofsAgain)
                    .text(" again"),
            ));
        }
        if u64_at(56) != tf.bases_hash() || u32_at(24) as usize != tf.bases.len() {
            return Err(Error::new(
                path.display(),
                Wording::from("these POFs were computed for other TF bases: run ")
                    .term(Task::PofsAgain)
                    .text(" again"),
            ));
        }
        let encoding = match u32_at(12) {
            0 => Encoding::Table,
            1 => Encoding::Poly,
            _ => return Err(bad("unknown POF encoding")),
        };
        let views = ViewGrid {
            n_theta: u32_at(16) as usize,
            n_phi: u32_at(20) as usize,
        };
        if !(2..=360).contains(&views.n_theta) || !(2..=360).contains(&views.n_phi) {
            return Err(bad("absurd view grid"));
        }
        let bases = tf.bases.len();
        let subdiv = u32_at(64) as usize;
        if !(1..=MAX_SUBDIV).contains(&subdiv) {
            return Err(bad("absurd sub-footprint count"));
        }
        let has_sets = u32_at(28) != 0;
        let records = u32_at(52) as usize;
        let n = store.level_grid(level).len();
        let per = match encoding {
            Encoding::Table => views.len() * 2,
            Encoding::Poly => poly::COEFFS * 4,
        };
        let record_len = per * subdiv * subdiv * (bases + if has_sets { bases * bases } else { 0 });
        let records_at = HEADER_LEN + 4 * n;
        if file_len != (records_at + records * record_len) as u64 {
            return Err(bad("POF file is truncated or has the wrong length"));
        }
        let mut dir_bytes = vec![0u8; 4 * n];
        chunks.read(&mut dir_bytes, HEADER_LEN as u64, "POF directory")?;
        let dir: Vec<u32> = dir_bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        if dir.iter().any(|&r| r != NO_RECORD && r as usize >= records) {
            return Err(bad("POF directory points past its records"));
        }
        Ok(PofStore {
            chunks,
            views,
            encoding,
            bases,
            subdiv,
            has_sets,
            dir,
            records_at,
            record_len,
            records,
        })
    }

    /// Series per record (bases × sub-footprints, and the sets').
    fn series(&self) -> usize {
        match self.encoding {
            Encoding::Table => self.record_len / (self.views.len() * 2),
            Encoding::Poly => self.record_len / (poly::COEFFS * 4),
        }
    }

    /// Where chunk `key` lies in the file. Table view v: in each slab (view-major), the
    /// run of view v across the slab's bricks; concatenated, brick record r's series of
    /// that view sit at r·series·2. Polynomials: all records, one run.
    fn runs(&self, key: usize) -> Vec<Run> {
        if key == POLY_CHUNK {
            return vec![(self.records_at as u64, self.records * self.record_len)];
        }
        let row = self.series() * 2;
        (0..self.records.div_ceil(SLAB))
            .map(|slab| {
                let in_slab = SLAB.min(self.records - slab * SLAB);
                let at = self.records_at + slab * SLAB * self.record_len + key * in_slab * row;
                (at as u64, in_slab * row)
            })
            .collect()
    }

    /// Makes `cur` hold the chunks brick `id` needs at the views in `cur.near`.
    fn fetch(&self, id: u32, cur: &mut PofCursor) -> Result<()> {
        if cur.mine.len() + cur.near.len() > CURSOR_CHUNKS {
            cur.mine.clear();
        }
        cur.near_chunks.clear();
        for n in 0..cur.near.len() {
            let key = match self.encoding {
                Encoding::Table => cur.near[n].0 * self.views.n_phi + cur.near[n].1,
                Encoding::Poly => POLY_CHUNK,
            };
            let c = cur.chunk(key, || self.chunks.get(key, &self.runs(key), id))?;
            cur.near_chunks.push(c);
            if self.encoding == Encoding::Poly {
                break;
            }
        }
        Ok(())
    }

    /// The sample views.
    pub fn views(&self) -> ViewGrid {
        self.views
    }

    /// The encoding.
    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// Whether POF sets are stored.
    pub fn has_sets(&self) -> bool {
        self.has_sets
    }

    /// Value of series `slot` of brick record `rec` from the chunks `cur` holds (`fetch`):
    /// a table's minimum over the near views, or the polynomial at normalised angles `xy`.
    fn value(&self, rec: usize, slot: usize, cur: &PofCursor, xy: (f64, f64)) -> f32 {
        let series = self.series();
        match self.encoding {
            Encoding::Table => cur
                .near_chunks
                .iter()
                .map(|&c| {
                    let o = (rec * series + slot) * 2;
                    let chunk = &cur.mine[c].1;
                    bf16(u16::from_le_bytes([chunk[o], chunk[o + 1]]))
                })
                .fold(f32::MAX, f32::min),
            Encoding::Poly => {
                let chunk = &cur.mine[cur.near_chunks[0]].1;
                let at = rec * self.record_len + slot * poly::COEFFS * 4;
                let mut c = [0f32; poly::COEFFS];
                for (m, v) in c.iter_mut().enumerate() {
                    let o = at + m * 4;
                    *v = f32::from_le_bytes(chunk[o..o + 4].try_into().unwrap());
                }
                poly::eval(&c, xy)
            }
        }
    }

    /// Sub-footprints per side.
    pub fn subdiv(&self) -> usize {
        self.subdiv
    }

    /// The lookup [`PofStore::bound`] is built on: lower bounds of brick `id`'s optical depth
    /// under the weighting `w`, seen along unit direction `dir` (toward the eye), one per sub-footprint (row-major
    /// S×S over the box's footprint in `views::view_frame(dir)`), each speaking for the
    /// pixels whose ray lies in it and crosses the brick for at least
    /// `precompute::CHORD_RUN` of its smallest edge. Bricks without a record (empty under
    /// every basis) give zeros. `cur` is the calling thread's cursor. A record that cannot
    /// be read (the file shrank or failed) is an error naming the file and the brick.
    pub fn depths(
        &self,
        id: u32,
        w: PofWeighting,
        dir: DVec3,
        cur: &mut PofCursor,
        out: &mut Vec<f64>,
    ) -> Result<()> {
        let PofWeighting { k, combine } = w;
        let ns = self.subdiv * self.subdiv;
        out.clear();
        out.resize(ns, 0.0);
        let rec = self.dir[id as usize];
        if rec == NO_RECORD {
            return Ok(());
        }
        let rec = rec as usize;
        let bits = dir.to_array().map(f64::to_bits);
        if cur.near_dir != Some(bits) {
            cur.near_dir = None;
            self.views.neighbours(dir, &mut cur.near);
            self.fetch(id, cur)?;
            let (t, p) = ViewGrid::angles(dir);
            cur.near_xy = (t / 180.0, p / 360.0);
            cur.near_dir = Some(bits);
        }
        let xy = cur.near_xy;
        let pb = self.bases;
        for (s, o) in out.iter_mut().enumerate() {
            *o = match combine {
                Combine::Sets if self.has_sets => (0..pb)
                    .map(|i| {
                        (0..pb)
                            .filter(|&j| k[j] > 0.0)
                            .map(|j| {
                                k[j] * self.value(rec, pb * ns + (i * pb + j) * ns + s, cur, xy)
                                    as f64
                            })
                            .sum::<f64>()
                    })
                    .fold(f64::MAX, f64::min),
                // kᵢ = 0 must not multiply an infinite depth into NaN.
                _ => (0..pb)
                    .filter(|&i| k[i] > 0.0)
                    .map(|i| k[i] * self.value(rec, i * ns + s, cur, xy) as f64)
                    .sum(),
            };
        }
        Ok(())
    }
}
