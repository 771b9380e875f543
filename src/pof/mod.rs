//! Plenoptic opacity functions (the paper's section 3): per non-empty brick and per basis,
//! the brick's minimum optical depth D = −ln(1 − α) over the rays it speaks for, from every
//! sample view. Stored once per store and TF family, reused for every weighting kᵢ, since
//! D' = Σ kᵢDᵢ is exact (equation 3 in optical depth).
//!
//! The one function culling calls is [`PofStore::bound`] (which combines the
//! sub-footprint bounds of [`PofStore::depths`]).

mod chunks;
mod files;
pub mod poly;
pub mod precompute;
pub mod views;

use crate::error::{Error, Result};
use crate::tf::{BasisTables, TableAxis, TfFamily};
use chunks::{Chunks, Run, POLY_CHUNK};
pub use chunks::{PofCursor, CHUNK_CACHE_BYTES};
pub use files::{beside, classes_path, family_path, find, legacy_path, level_path};
use glam::DVec3;
use pofvol_bricks::atomic::AtomicFile;
use pofvol_bricks::Store;
use precompute::{brick_pof, BrickGeometry, RangeMin};
use rayon::prelude::*;
use std::io::{BufWriter, Write};
use std::path::Path;
pub use views::ViewGrid;
use wide::{f32x8, CmpLt};

const MAGIC: [u8; 8] = *b"PVPOF\0\0\0";
/// Version 2 identifies the level by its fingerprint (`Level::fingerprint`), which
/// `pyramid` keeps, instead of the store's length and index CRC, and records the bases'
/// names; version 1 files are still read.
const VERSION: u32 = 2;
/// Bytes 76..124 of the header: the bases' names, comma-separated, NUL-padded.
const NAMES: std::ops::Range<usize> = 76..124;
const HEADER_LEN: usize = 128;
const NO_RECORD: u32 = u32::MAX;
/// Bricks per slab of the POF file (the unit of its view-major layout).
const SLAB: usize = 1024;

/// How a POF is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// One value per sample view (bfloat16, rounded down: conservative). The default.
    Table,
    /// The paper's cubic in (θ, φ), 10 coefficients, shifted below the table.
    Poly,
}

/// How culling combines the bases' POFs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Combine {
    /// Σ kᵢ·min Dᵢ: conservative (the default).
    Bound,
    /// The paper's POF sets: min over i of Σⱼ kⱼ·Dⱼ at basis i's minimal ray. Aggressive.
    Sets,
}

/// Settings of a precompute.
#[derive(Clone, Copy, Debug)]
pub struct PofOptions {
    /// Sample views; default 36×36.
    pub views: ViewGrid,
    /// Encoding; default `Table`.
    pub encoding: Encoding,
    /// Also store POF sets; default false.
    pub sets: bool,
    /// Sub-footprints per side (S×S minima per view; 1 = the paper's); default 2, at most
    /// [`MAX_SUBDIV`].
    pub subdiv: usize,
}

/// The most sub-footprints per side: 8×8 minima per view already make the file 16 times
/// the default's, and the culling gains little past 4.
pub const MAX_SUBDIV: usize = 8;

/// What a precompute did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PofSummary {
    /// Bricks with a POF.
    pub bricks: usize,
    /// Sample views per brick.
    pub views: usize,
    /// Bases.
    pub bases: usize,
    /// Wall time.
    pub seconds: f64,
    /// Bytes of the POF file.
    pub bytes: u64,
    /// Brick-views computed per second (all bases at once; the symmetric half counted too).
    pub brick_views_per_s: f64,
    /// Where it was written.
    pub path: String,
}

/// The bricks of one level that get POFs: those *non-empty* under some basis of the family (a brick is
/// empty under a basis when the basis' opacity is zero over the brick's whole value range).
/// `pofvol info STORE --tf TF` counts the same bricks.
pub fn nonempty_bricks(level: &pofvol_bricks::Level, tables: &BasisTables) -> Vec<u32> {
    let ones = vec![1.0; tables.bases()];
    (0..level.grid().len() as u32)
        .filter(|&id| {
            let e = level.entry(id);
            !tables.empty(&ones, e.min, e.max)
        })
        .collect()
}

/// Computes the POFs of every brick non-empty under some basis and writes them atomically.
pub fn precompute(
    store: &Store,
    tf: &TfFamily,
    opts: PofOptions,
    out: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<PofSummary> {
    precompute_level(store, 0, tf, opts, out, progress)
}

/// `precompute` for the bricks of pyramid level `level`, each over the box it is drawn
/// over (`lod::drawn_box`, in the level's own voxel units) with the level's spacing: the
/// POFs culling uses for bricks drawn at that level.
pub fn precompute_level(
    store: &Store,
    level: usize,
    tf: &TfFamily,
    opts: PofOptions,
    out: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<PofSummary> {
    precompute_level_shared(store, level, tf, opts, out, progress, &AllHere)
}

/// Who computes which records of a POF file, and who writes it: this process alone
/// ([`AllHere`]), or several processes each computing its own bricks' records, one writing
/// the file from them all (the same bytes).
pub trait RecordShare: Sync {
    /// Whether this process computes the record of brick `id` (of the level being computed).
    fn computes(&self, id: u32) -> bool;
    /// Whether this process writes the file.
    fn writes(&self) -> bool;
    /// Every record of a slab, in the slab's order, from this process's own (`mine`: its
    /// bricks' places in the slab and their records, or its error): on the writer, all of
    /// them; elsewhere, nothing. An error of any process is every process's.
    fn gather(&self, mine: Result<Vec<(u32, Vec<u8>)>>, slab_len: usize) -> Result<Vec<Vec<u8>>>;
}

/// Every record computed, and the file written, by this process.
pub struct AllHere;

impl RecordShare for AllHere {
    fn computes(&self, _: u32) -> bool {
        true
    }
    fn writes(&self) -> bool {
        true
    }
    fn gather(&self, mine: Result<Vec<(u32, Vec<u8>)>>, _: usize) -> Result<Vec<Vec<u8>>> {
        Ok(mine?.into_iter().map(|(_, r)| r).collect())
    }
}

/// `precompute_level` with the records computed and the file written as `share` says.
pub fn precompute_level_shared(
    store: &Store,
    level: usize,
    tf: &TfFamily,
    opts: PofOptions,
    out: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
    share: &dyn RecordShare,
) -> Result<PofSummary> {
    if !(1..=MAX_SUBDIV).contains(&opts.subdiv) {
        return Err(Error::new(
            "--subdiv",
            format!(
                "{} is not in 1..={MAX_SUBDIV} (sub-footprints per side)",
                opts.subdiv
            ),
        ));
    }
    let started = std::time::Instant::now();
    let h = store.header();
    let index = store.level(level)?;
    let grid = *index.grid();
    let f = (1u64 << level) as f64;
    // Level-0 voxel units to the level's own: voxel i of level l lies at 2ˡ·i + (2ˡ − 1)/2.
    let to_level = |x: f64| (x - (f - 1.0) / 2.0) / f;
    let tables = BasisTables::new(tf, TableAxis::for_store(h));
    let mins: Vec<RangeMin> = tables.sigma.iter().map(|s| RangeMin::new(s)).collect();
    let ids = nonempty_bricks(index, &tables);
    let spacing = DVec3::from_array(h.spacing) * f;
    let p = tables.bases();
    let nv = opts.views.len();
    let fitter = (opts.encoding == Encoding::Poly).then(|| poly::PolyFitter::new(opts.views));
    let done = std::sync::atomic::AtomicU64::new(0);
    // Records are computed a slab of bricks at a time and written as they come, so memory
    // holds one slab of records, not the whole file.
    let compute = |slab: &[u32]| -> Vec<Result<Vec<u8>>> {
        let own: Vec<u32> = slab
            .iter()
            .copied()
            .filter(|&id| share.computes(id))
            .collect();
        own.par_iter()
            // One task per brick: a homogeneous brick costs nothing and a detailed one
            // much, and rayon's default halving would leave one thread the heavy half.
            .with_max_len(1)
            .map_init(
                || (Vec::new(), Vec::new()),
                |(raw, vals), &id| {
                    store.read_level_brick_f32(level, id, raw, vals)?;
                    let c = grid.coords(id);
                    let ob = crate::lod::drawn_box(store, level, c);
                    let o = grid.origin(c);
                    let geo = BrickGeometry {
                        lo: ob.map(|a| to_level(a.0)),
                        hi: ob.map(|a| to_level(a.1)),
                        base: [0, 1, 2].map(|a| o[a] as i64 - grid.apron as i64),
                        padded: grid.padded(),
                    };
                    let pof = brick_pof(
                        vals,
                        &geo,
                        spacing,
                        &tables,
                        &mins,
                        opts.views,
                        opts.subdiv,
                        opts.sets,
                    );
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if n.is_multiple_of(64) {
                        progress(n, ids.len() as u64);
                    }
                    Ok(encode_record(
                        &pof.table,
                        pof.sets.as_deref(),
                        p * opts.subdiv * opts.subdiv,
                        opts.views,
                        fitter.as_ref(),
                    ))
                },
            )
            .collect()
    };
    // Only the writer creates the file; the others compute their records and hand them on.
    let mut file = if share.writes() {
        Some(AtomicFile::create(out)?)
    } else {
        None
    };
    {
        let werr = |e| Error::new(out.display(), format!("cannot write: {e}"));
        let mut sink = std::io::sink();
        let mut w = BufWriter::with_capacity(
            1 << 20,
            match file.as_mut() {
                Some(f) => f.file() as &mut dyn Write,
                None => &mut sink as &mut dyn Write,
            },
        );
        let mut dir = vec![NO_RECORD; grid.len()];
        for (r, &id) in ids.iter().enumerate() {
            dir[id as usize] = r as u32;
        }
        let mut head = [0u8; HEADER_LEN];
        head[0..8].copy_from_slice(&MAGIC);
        head[8..12].copy_from_slice(&VERSION.to_le_bytes());
        head[12..16].copy_from_slice(&(opts.encoding as u32).to_le_bytes());
        head[16..20].copy_from_slice(&(opts.views.n_theta as u32).to_le_bytes());
        head[20..24].copy_from_slice(&(opts.views.n_phi as u32).to_le_bytes());
        head[24..28].copy_from_slice(&(p as u32).to_le_bytes());
        head[28..32].copy_from_slice(&(opts.sets as u32).to_le_bytes());
        head[32..40].copy_from_slice(&(grid.len() as u64).to_le_bytes());
        head[40..48].copy_from_slice(&index.fingerprint().to_le_bytes());
        head[52..56].copy_from_slice(&(ids.len() as u32).to_le_bytes());
        head[56..64].copy_from_slice(&tf.bases_hash().to_le_bytes());
        head[64..68].copy_from_slice(&(opts.subdiv as u32).to_le_bytes());
        head[68..72].copy_from_slice(&(level as u32).to_le_bytes());
        let names = bases_names(tf);
        head[NAMES.start..NAMES.start + names.len()].copy_from_slice(names.as_bytes());
        let crc = crc32fast::hash(&head[..124]);
        head[124..128].copy_from_slice(&crc.to_le_bytes());
        w.write_all(&head).map_err(werr)?;
        for d in &dir {
            w.write_all(&d.to_le_bytes()).map_err(werr)?;
        }
        for slab in ids.chunks(SLAB) {
            let places = (0..slab.len() as u32).filter(|&i| share.computes(slab[i as usize]));
            let mine = compute(slab)
                .into_iter()
                .collect::<Result<Vec<_>>>()
                .map(|recs| places.zip(recs).collect());
            let recs = share.gather(mine, slab.len())?;
            if recs.is_empty() {
                continue;
            }
            if opts.encoding == Encoding::Table {
                // Within a slab, view-major across bricks: a frame's culling, which reads
                // the same few views of every brick, touches a few KB per slab.
                let per_view = recs[0].len() / nv;
                for v in 0..nv {
                    for r in &recs {
                        w.write_all(&r[v * per_view..(v + 1) * per_view])
                            .map_err(werr)?;
                    }
                }
            } else {
                for r in &recs {
                    w.write_all(r).map_err(werr)?;
                }
            }
        }
        w.flush().map_err(werr)?;
    }
    if let Some(file) = file {
        file.commit()?;
    }
    let seconds = started.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    Ok(PofSummary {
        bricks: ids.len(),
        views: nv,
        bases: p,
        seconds,
        bytes,
        brick_views_per_s: (ids.len() * nv) as f64 / seconds.max(1e-9),
        path: out.display().to_string(),
    })
}

/// The bases' names, comma-separated, cut at a character boundary to fit the header.
fn bases_names(tf: &TfFamily) -> String {
    let all: Vec<&str> = tf.bases.iter().map(|b| b.name.as_str()).collect();
    let mut s = all.join(",");
    while s.len() > NAMES.len() {
        s.pop();
    }
    s
}

/// What a POF file's header says of itself, read without its store or TF: what
/// `pofvol info` lists.
#[derive(Clone, Debug, PartialEq)]
pub struct PofFileInfo {
    /// The pyramid level its bricks are of.
    pub level: usize,
    /// Bases of the family.
    pub bases: usize,
    /// The family's bases hash (`TfFamily::bases_hash`, the key of its file name).
    pub family: u64,
    /// The bases' names (version 2 files; empty in version 1).
    pub names: String,
    /// Sample views (θ × φ).
    pub views: ViewGrid,
    /// Bricks with a POF.
    pub records: usize,
    version: u32,
    data: u64,
    index_crc: u32,
}

impl PofFileInfo {
    /// Reads the header of the POF file at `path`; an error for a file that is not one.
    pub fn read(path: &Path) -> Result<PofFileInfo> {
        let bad = |m: &str| Error::new(path.display(), m);
        let mut head = [0u8; HEADER_LEN];
        let mut f = std::fs::File::open(path)
            .map_err(|e| Error::new(path.display(), format!("cannot open POF file: {e}")))?;
        std::io::Read::read_exact(&mut f, &mut head).map_err(|_| bad("not a pofvol POF file"))?;
        let u32_at = |o: usize| u32::from_le_bytes(head[o..o + 4].try_into().unwrap());
        let u64_at = |o: usize| u64::from_le_bytes(head[o..o + 8].try_into().unwrap());
        if head[0..8] != MAGIC || crc32fast::hash(&head[..124]) != u32_at(124) {
            return Err(bad("not a pofvol POF file, or its header is damaged"));
        }
        let version = u32_at(8);
        let names = if version >= 2 {
            let n = &head[NAMES];
            let end = n.iter().position(|&b| b == 0).unwrap_or(n.len());
            String::from_utf8_lossy(&n[..end]).into_owned()
        } else {
            String::new()
        };
        Ok(PofFileInfo {
            level: u32_at(68) as usize,
            bases: u32_at(24) as usize,
            family: u64_at(56),
            names,
            views: ViewGrid {
                n_theta: u32_at(16) as usize,
                n_phi: u32_at(20) as usize,
            },
            records: u32_at(52) as usize,
            version,
            data: u64_at(40),
            index_crc: u32_at(48),
        })
    }

    /// Whether the file was computed from `store`'s data as it is now (its level's
    /// fingerprint; version 1: the store's length and index CRC).
    pub fn fits_store(&self, store: &Store) -> bool {
        let h = store.header();
        match self.version {
            1 => self.data == h.file_len && self.index_crc == h.index_crc,
            _ => {
                self.level < store.levels()
                    && store
                        .level(self.level)
                        .is_ok_and(|l| l.fingerprint() == self.data)
            }
        }
    }

    /// Whether the file was computed for TF family `tf` (its bases, whatever the weights).
    pub fn fits_tf(&self, tf: &TfFamily) -> bool {
        self.family == tf.bases_hash() && self.bases == tf.bases.len()
    }
}

/// Rounds a non-negative f32 down to bfloat16 (truncation: never above the value).
fn bf16_down(v: f32) -> u16 {
    (v.max(0.0).to_bits() >> 16) as u16
}

fn bf16(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// A 3×3 minimum filter over the view grid (θ clamped, φ wrapped): after it, a value bounds
/// its neighbourhood, so a polynomial below it bounds views between samples too.
fn min_filter(table: &[f32], views: ViewGrid) -> Vec<f32> {
    let (nt, np) = (views.n_theta, views.n_phi);
    let mut out = vec![0f32; table.len()];
    for i in 0..nt {
        for j in 0..np {
            let mut m = f32::MAX;
            for di in [-1i64, 0, 1] {
                let ii = (i as i64 + di).clamp(0, nt as i64 - 1) as usize;
                for dj in [np - 1, 0, 1] {
                    m = m.min(table[ii * np + (j + dj) % np]);
                }
            }
            out[i * np + j] = m;
        }
    }
    out
}

/// Encodes one brick: `series` value series of one value per view (bases × sub-footprints),
/// then, with sets, `series`·bases more.
fn encode_record(
    table: &[f32],
    sets: Option<&[f32]>,
    series: usize,
    views: ViewGrid,
    fitter: Option<&poly::PolyFitter>,
) -> Vec<u8> {
    let nv = views.len();
    let all: Vec<&[f32]> = (0..series)
        .map(|k| &table[k * nv..(k + 1) * nv])
        .chain(
            sets.into_iter()
                .flat_map(|s| (0..s.len() / nv).map(move |k| &s[k * nv..(k + 1) * nv])),
        )
        .collect();
    let mut out = Vec::new();
    match fitter {
        // View-major: the few views a lookup reads sit together (one page per brick).
        None => {
            for v in 0..nv {
                for vals in &all {
                    out.extend_from_slice(&bf16_down(vals[v]).to_le_bytes());
                }
            }
        }
        Some(f) => {
            for vals in &all {
                for c in f.fit(&min_filter(vals, views)) {
                    out.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
    }
    out
}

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
            return Err(bad(
                "these POFs were computed for another store: run `pofvol pof` again",
            ));
        }
        if u64_at(56) != tf.bases_hash() || u32_at(24) as usize != tf.bases.len() {
            return Err(bad(
                "these POFs were computed for other TF bases: run `pofvol pof` again",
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

    /// The lookup [`PofStore::bound`] is built on: lower bounds of brick `id`'s optical depth under weights
    /// `k`, seen along unit direction `dir` (toward the eye), one per sub-footprint (row-major
    /// S×S over the box's footprint in `views::view_frame(dir)`), each speaking for the
    /// pixels whose ray lies in it and crosses the brick for at least
    /// `precompute::CHORD_RUN` of its smallest edge. Bricks without a record (empty under
    /// every basis) give zeros. `cur` is the calling thread's cursor. A record that cannot
    /// be read (the file shrank or failed) is an error naming the file and the brick.
    pub fn depths(
        &self,
        id: u32,
        k: &[f64],
        dir: DVec3,
        combine: Combine,
        cur: &mut PofCursor,
        out: &mut Vec<f64>,
    ) -> Result<()> {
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

impl PofStore {
    /// **The lookup culling uses**: brick `id`'s POF under weights `k`, seen along unit
    /// direction `dir` (toward the eye), for its world box [lo, hi], ready to credit pixels.
    /// Errors as `depths`.
    #[allow(clippy::too_many_arguments)]
    pub fn bound(
        &self,
        id: u32,
        k: &[f64],
        dir: DVec3,
        combine: Combine,
        lo: DVec3,
        hi: DVec3,
        cur: &mut PofCursor,
    ) -> Result<BrickBound> {
        let mut out = std::mem::take(&mut cur.depths);
        let found = self.depths(id, k, dir, combine, cur, &mut out);
        let rho = Rho::new(out.iter().map(|&d| d.min(f32::MAX as f64) as f32));
        cur.depths = out;
        found?;
        let bits = dir.to_array().map(f64::to_bits);
        let (right, up) = match cur.frame {
            Some((b, right, up)) if b == bits => (right, up),
            _ => {
                let (right, up) = views::view_frame(dir);
                cur.frame = Some((bits, right, up));
                (right, up)
            }
        };
        let [u0, u1, v0, v1] = views::footprint_uv(lo, hi, right, up);
        let n = self.subdiv as f64;
        Ok(BrickBound {
            rho,
            subdiv: self.subdiv,
            center: ((lo + hi) * 0.5).as_vec3(),
            right: right.as_vec3(),
            up: up.as_vec3(),
            uv0: [u0 as f32, v0 as f32],
            inv: [
                (n / (u1 - u0).max(1e-12)) as f32,
                (n / (v1 - v0).max(1e-12)) as f32,
            ],
            need: (precompute::CHORD_RUN * (hi - lo).min_element()) as f32,
            floor: 0.0,
        })
    }
}

/// One brick's POF for one frame: optical depth per unit chord for each sub-footprint, and
/// where the sub-footprints lie.
#[derive(Clone, Debug)]
pub struct BrickBound {
    rho: Rho,
    subdiv: usize,
    center: glam::Vec3,
    right: glam::Vec3,
    up: glam::Vec3,
    uv0: [f32; 2],
    inv: [f32; 2],
    need: f32,
    /// Optical depth per unit chord that every sample in the brick adds at least, from its
    /// value range alone (`with_floor`); 0 until set.
    floor: f32,
}

/// A bound's depths per unit chord, row-major over its sub-footprints: up to `Rho::INLINE`
/// (subdiv 2, the default) in place, more on the heap, so that a frame's 10⁵ bounds are not
/// as many allocations.
#[derive(Clone, Debug)]
enum Rho {
    Inline([f32; Rho::INLINE], u8),
    Heap(Box<[f32]>),
}

impl Rho {
    /// Values held in place.
    const INLINE: usize = 4;

    /// The values `v`.
    fn new(v: impl ExactSizeIterator<Item = f32>) -> Rho {
        if v.len() <= Rho::INLINE {
            let mut a = [0f32; Rho::INLINE];
            let n = v.len() as u8;
            for (a, v) in a.iter_mut().zip(v) {
                *a = v;
            }
            Rho::Inline(a, n)
        } else {
            Rho::Heap(v.collect())
        }
    }

    /// The values.
    #[inline]
    fn get(&self) -> &[f32] {
        match self {
            Rho::Inline(a, n) => &a[..*n as usize],
            Rho::Heap(v) => v,
        }
    }
}

impl BrickBound {
    /// A bound with no POF for the world box [lo, hi]: it claims nothing until given a
    /// floor (`with_floor`).
    pub fn floor_only(lo: DVec3, hi: DVec3) -> BrickBound {
        BrickBound {
            rho: Rho::new([0.0].into_iter()),
            subdiv: 1,
            center: ((lo + hi) * 0.5).as_vec3(),
            right: glam::Vec3::X,
            up: glam::Vec3::Y,
            uv0: [0.0; 2],
            inv: [1.0; 2],
            need: f32::INFINITY,
            floor: 0.0,
        }
    }

    /// Whether the brick claims no opacity anywhere.
    pub fn is_zero(&self) -> bool {
        self.floor <= 0.0 && self.rho.get().iter().all(|&r| r <= 0.0)
    }

    /// The bound with a floor: `sample_depth` (`FrameTable::min_sample_depth` of the
    /// brick's value range, apron included) is the least optical depth any of its samples
    /// adds, so every ray, grazing or not and in any sub-footprint, gets at least
    /// (sample_depth / Δ)·(chord − Δ). This is what lets pixels near brick edges, whose
    /// chords are too short for the POF itself, accumulate opacity inside solid material.
    pub fn with_floor(mut self, sample_depth: f32, delta: f32) -> BrickBound {
        self.floor = (sample_depth / delta).max(0.0);
        self
    }

    /// A lower bound of the optical depth the renderer accumulates in this brick along a
    /// ray from world point `origin` in direction `dir` (any length) whose chord through the
    /// brick is `chord`, sampled `delta` apart: ρ·(chord − Δ), since at least chord/Δ − 1
    /// samples fall on it; 0 for chords below `CHORD_RUN` of the smallest edge. Never less
    /// than the floor (`with_floor`) for that chord.
    pub fn credit(&self, origin: glam::Vec3, dir: glam::Vec3, chord: f32, delta: f32) -> f32 {
        let floor = self.floor * (chord - delta).max(0.0);
        if chord < self.need {
            return floor;
        }
        let rho = if self.subdiv == 1 {
            self.rho.get()[0]
        } else {
            // The ray's point nearest the brick's centre, in the brick's view frame.
            let t = (self.center - origin).dot(dir) / dir.length_squared();
            let q = origin + dir * t - self.center;
            let s = self.subdiv;
            let cell =
                |x: f32, x0: f32, inv: f32| (((x - x0) * inv).floor().max(0.0) as usize).min(s - 1);
            let su = cell(q.dot(self.right), self.uv0[0], self.inv[0]);
            let sv = cell(q.dot(self.up), self.uv0[1], self.inv[1]);
            self.rho.get()[sv * s + su]
        };
        (rho * (chord - delta).max(0.0)).max(floor)
    }

    /// `credit` of 8 rays at once (lane l: ray l's origin, direction and chord), bit for
    /// bit: the same operations in the same order per lane (`wide`'s max and min return the
    /// operand that is not NaN, as `f32::max` and `f32::min` do; the sub-footprint cell is
    /// clamped before it becomes an integer, which gives `as usize`'s saturation).
    #[inline(always)]
    pub(crate) fn credit_lanes(
        &self,
        origin: [f32x8; 3],
        dir: [f32x8; 3],
        chord: f32x8,
        delta: f32,
    ) -> f32x8 {
        let zero = f32x8::splat(0.0);
        let run = (chord - f32x8::splat(delta)).max(zero);
        let floor = f32x8::splat(self.floor) * run;
        let rho = if self.subdiv == 1 {
            f32x8::splat(self.rho.get()[0])
        } else {
            let dot = |a: [f32x8; 3], b: [f32x8; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            let splat = |v: glam::Vec3| v.to_array().map(f32x8::splat);
            let c = splat(self.center);
            let t = dot([0, 1, 2].map(|a| c[a] - origin[a]), dir) / dot(dir, dir);
            let q = [0, 1, 2].map(|a| origin[a] + dir[a] * t - c[a]);
            let s = self.subdiv;
            let last = f32x8::splat((s - 1) as f32);
            let cell = |x: f32x8, x0: f32, inv: f32| {
                ((x - f32x8::splat(x0)) * f32x8::splat(inv))
                    .floor()
                    .max(zero)
                    .min(last)
            };
            let su = cell(dot(q, splat(self.right)), self.uv0[0], self.inv[0]);
            let sv = cell(dot(q, splat(self.up)), self.uv0[1], self.inv[1]);
            // Small whole numbers: exact in f32 and in the conversion.
            let at = (sv * f32x8::splat(s as f32) + su).fast_trunc_int();
            let rho = self.rho.get();
            assert!(rho.len() >= s * s);
            // SAFETY: su and sv are whole numbers clamped to [0, s − 1], so at < s² ≤ rho.len().
            unsafe { crate::simd::wide8::gather(rho, at) }
        };
        chord
            .cmp_lt(f32x8::splat(self.need))
            .blend(floor, (rho * run).max(floor))
    }
}

#[cfg(test)]
impl BrickBound {
    /// A bound of `subdiv`² sub-footprints with depths per unit chord `rho` (row-major),
    /// centred at `center` in the view frame (`right`, `up`), its cells from `uv0` on,
    /// `inv` per unit of u and v, crediting chords from `need` on: for tests of culling.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn of_cells(
        rho: &[f32],
        subdiv: usize,
        center: glam::Vec3,
        right: glam::Vec3,
        up: glam::Vec3,
        uv0: [f32; 2],
        inv: [f32; 2],
        need: f32,
    ) -> BrickBound {
        assert_eq!(rho.len(), subdiv * subdiv);
        BrickBound {
            rho: Rho::new(rho.iter().copied()),
            subdiv,
            center,
            right,
            up,
            uv0,
            inv,
            need,
            floor: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `credit_lanes` is `credit` bit for bit, lane by lane: 1, 2×2 (in place) and 3×3 (on
    /// the heap) sub-footprints, chords of 0, below Δ, below `need` and long, directions
    /// along an axis and zero, rays far outside the footprint (clamped cells).
    #[test]
    fn credit_lanes_are_the_scalar_credits() {
        use glam::Vec3;
        let seed = std::cell::Cell::new(11u64);
        let next = || {
            let v = seed
                .get()
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            seed.set(v);
            (v >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut cells, mut floors) = (std::collections::HashSet::new(), 0);
        for case in 0..3000 {
            let subdiv = [1, 2, 2, 3][case % 4];
            let v3 = |scale: f32| Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * scale;
            let (center, right, up) = (v3(40.0), v3(2.0).normalize(), v3(2.0).normalize());
            let rho: Vec<f32> = (0..subdiv * subdiv)
                .map(|i| i as f32 * 0.25 + 0.1)
                .collect();
            let mut bound = BrickBound {
                rho: Rho::new(rho.iter().copied()),
                subdiv,
                center,
                right,
                up,
                uv0: [-(next() * 9.0), -(next() * 9.0)],
                inv: [next() * 0.5, next() * 0.5],
                need: if case % 7 == 0 {
                    f32::INFINITY
                } else {
                    next() * 4.0
                },
                floor: if case % 3 == 0 { 0.0 } else { next() },
            };
            let mut dir = v3(2.0);
            match case % 5 {
                0 => dir = Vec3::new(0.0, 0.0, dir.z),
                1 => dir = Vec3::new(dir.x, 0.0, 0.0),
                2 if case % 25 == 2 => dir = Vec3::ZERO,
                _ => {}
            }
            let delta = 0.5;
            let lanes: Vec<(Vec3, f32)> = (0..8)
                .map(|l| {
                    let o = center + v3(if l % 3 == 0 { 200.0 } else { 20.0 });
                    let chord = [0.0, 0.3, next() * 8.0, next() * 30.0][(l + case) % 4];
                    (o, chord)
                })
                .collect();
            if case % 6 == 5 && dir != Vec3::ZERO {
                // Cells 10⁻⁵ wide around lane 0's point: one rounding of the nearest point
                // apart moves it to another cell.
                let (o, _) = lanes[0];
                let t = (center - o).dot(dir) / dir.length_squared();
                let q = o + dir * t - center;
                bound.inv = [1e5; 2];
                bound.uv0 = [q.dot(right) - 1.5e-5, q.dot(up) - 1.5e-5];
            }
            let axis = |f: &dyn Fn(usize) -> f32| f32x8::from(std::array::from_fn::<f32, 8, _>(f));
            let o = [0, 1, 2].map(|a| axis(&|l| lanes[l].0[a]));
            let d = [0, 1, 2].map(|a| f32x8::splat(dir[a]));
            let got = bound
                .credit_lanes(o, d, axis(&|l| lanes[l].1), delta)
                .to_array();
            for (l, &(o, chord)) in lanes.iter().enumerate() {
                let want = bound.credit(o, dir, chord, delta);
                assert_eq!(got[l].to_bits(), want.to_bits(), "case {case} lane {l}");
                if chord >= bound.need && subdiv > 1 {
                    cells.insert((
                        subdiv,
                        rho.iter().position(|&r| r * (chord - delta) == want),
                    ));
                } else if want > 0.0 {
                    floors += 1;
                }
            }
        }
        // Every cell of both grids was credited from, and some pixels had the floor alone.
        assert!(
            cells.len() >= 4 + 9 && floors > 100,
            "{} cells, {floors} floors",
            cells.len()
        );
    }

    #[test]
    fn bf16_rounds_down() {
        for v in [0.0f32, 1e-30, 0.1, 1.0, 3.3, 1e4, 3.0e38] {
            let r = bf16(bf16_down(v));
            assert!(r <= v && r >= v * 0.99, "{v} -> {r}");
        }
    }
}
