//! The precompute driver: which bricks of a level get POFs, their records computed in
//! parallel (`precompute::brick_pof`, here or shared out over processes: `RecordShare`) and
//! the file written atomically, slab by slab.

use super::format::{
    bases_names, encode_record, Encoding, HEADER_LEN, MAGIC, NAMES, NO_RECORD, SLAB, VERSION,
};
use super::precompute::{brick_pof, BrickGeometry, RangeMin};
use super::{poly, ViewGrid};
use crate::error::{Error, Result};
use crate::setting::Setting;
use crate::tf::{BasisTables, TableAxis, TfFamily};
use glam::DVec3;
use pofvol_bricks::atomic::AtomicFile;
use pofvol_bricks::Store;
use rayon::prelude::*;
use std::io::{BufWriter, Write};
use std::path::Path;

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
    let every_basis = tables.member(&ones);
    (0..level.grid().len() as u32)
        .filter(|&id| {
            let e = level.entry(id);
            !every_basis.empty(e.min, e.max)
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
        return Err(Error::setting(
            Setting::Subdiv,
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
                    store.read_brick_f32(level, id, raw, vals)?;
                    let c = grid.coords(id);
                    let ob = crate::lod::drawn_box(store, level, c);
                    let o = grid.origin(c);
                    let geo = BrickGeometry {
                        lo: ob.map(|a| to_level(a.0)),
                        hi: ob.map(|a| to_level(a.1)),
                        base: [0, 1, 2].map(|a| o[a] as i64 - grid.apron as i64),
                        padded: grid.padded(),
                    };
                    let pof = brick_pof(vals, &geo, spacing, &tables, &mins, &opts);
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
