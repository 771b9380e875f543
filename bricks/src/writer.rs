//! The streaming converter: Z-slices in, a complete store (with its pyramid) out, in one pass.
//!
//! A reader thread reads slices a few at a time, ahead of the bricking, into a bounded
//! channel. Each slice goes into level 0's window and, halved with its partner, into level
//! 1's, and so on down the pyramid. Whenever a brick layer of any level has every slice it
//! needs, its bricks are cut, their min/max taken and compressed in parallel (one reused
//! zstd context per thread), and the payloads appended to the output in a fixed order: the
//! layers in the order they became ready (level 0 before coarser levels in one step), the
//! bricks of a layer along the 2D curve. That order depends only on the dims, never on
//! timing or the thread count, so the store's bytes are deterministic. The indices and the
//! header are written last, into the space reserved before the payloads; the file has a
//! temporary name until then (`AtomicFile`), so a convert killed at any moment leaves nothing
//! under the target name.

use crate::atomic::AtomicFile;
use crate::curve::Curve;
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use crate::format::{BrickEntry, Header, ENTRY_LEN, HEADER_LEN, MAX_APRON, MAX_BRICK};
use crate::grid::BrickGrid;
use crate::layer::{value_range, LayerView, SliceWindow};
use crate::pyramid::{auto_levels, level_dims, Halver};
use crate::reader::Store;
use crate::setting::StoreSetting;
use crate::source::VolumeSource;
use crate::source_record::SourceRecord;
use crate::stored_levels::{plan, PyramidPlan};
use crate::wording::Wording;
use rayon::prelude::*;
use std::cell::RefCell;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::sync::mpsc;
use std::time::Instant;

/// What to do with NaN and infinite voxels of a float volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NonFinite {
    /// Refuse the volume with an error naming the first bad voxel (default).
    #[default]
    Reject,
    /// Replace NaN by 0 and ±∞ by ±f32::MAX.
    Zero,
}

/// How many resolution levels to write beside level 0 (`--levels`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Levels {
    /// Halve every axis until a level fits in one brick (default).
    #[default]
    Auto,
    /// Exactly this many levels beside level 0 (0: none); at most what `Auto` writes.
    Extra(u32),
}

impl std::str::FromStr for Levels {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Levels, String> {
        match s {
            "auto" => Ok(Levels::Auto),
            n => n
                .parse()
                .map(Levels::Extra)
                .map_err(|_| format!("'{s}' is not auto or a number of levels")),
        }
    }
}

impl Levels {
    /// The levels a volume of `dims` in bricks of `brick` gets, level 0 included, or an error
    /// message when more were asked for than halving to one brick gives.
    pub fn resolve(self, dims: [u64; 3], brick: u32) -> std::result::Result<usize, String> {
        let most = auto_levels(dims, brick);
        match self {
            Levels::Auto => Ok(most),
            Levels::Extra(n) if (n as usize) < most => Ok(n as usize + 1),
            Levels::Extra(n) => Err(format!(
                "{n}: this volume halves to one brick after {} levels",
                most - 1
            )),
        }
    }
}

/// Settings of a conversion. Build with `ConvertOptions::default()` and adjust fields.
#[derive(Clone, Debug)]
pub struct ConvertOptions {
    /// Brick edge in voxels; default 16.
    pub brick: u32,
    /// Ghost voxels per side; default 1 (enough for trilinear sampling and central differences).
    pub apron: u32,
    /// zstd level; default 3.
    pub level: i32,
    /// Curve for the payload layout within a brick layer; default Hilbert.
    pub curve: Curve,
    /// Treatment of NaN/∞ in f32 volumes; default `Reject`.
    pub non_finite: NonFinite,
    /// Resolution levels beside level 0; default `Auto`.
    pub levels: Levels,
}

impl Default for ConvertOptions {
    fn default() -> ConvertOptions {
        ConvertOptions {
            brick: 16,
            apron: 1,
            level: 3,
            curve: Curve::Hilbert,
            non_finite: NonFinite::Reject,
            levels: Levels::Auto,
        }
    }
}

/// What a conversion produced.
#[derive(Clone, Debug)]
pub struct ConvertReport {
    /// The header written.
    pub header: Header,
    /// Bytes of voxels read from the source.
    pub bytes_in: u64,
    /// Bytes of the store.
    pub bytes_out: u64,
    /// Compressed payload bytes of each level, level 0 first.
    pub level_payload_bytes: Vec<u64>,
    /// Which levels are the source's stored levels and which were built by halving.
    pub pyramid: PyramidPlan,
    /// What the store records of its source (written after the payloads unless empty).
    pub record: SourceRecord,
    /// Where the wall-clock time went.
    pub timings: ConvertTimings,
}

/// Wall-clock seconds of the converter's phases, as the bricking thread saw them (the
/// reader thread reads in parallel with all of them).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ConvertTimings {
    /// Waiting for the reader's next slices, which it also halves down the pyramid
    /// (reading and halving are the bottleneck while this grows).
    pub wait_read: f64,
    /// Cutting bricks with aprons, min/max, compressing, checksums (in parallel).
    pub pack: f64,
    /// Appending payloads to the output (into the page cache), on the writer thread, in
    /// parallel with the bricking.
    pub write: f64,
    /// Indices, header, fsync and rename.
    pub finish: f64,
}

/// Converts `src` into a store at `target`. `progress(done, total)` is called as slices
/// are bricked, in slices of level 0.
pub fn convert(
    src: &mut dyn VolumeSource,
    src_path: &Path,
    target: &Path,
    opts: &ConvertOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ConvertReport> {
    write_store(src, src_path, target, opts, None, None, progress)
}

/// Rewrites the store at `path` with `levels` resolution levels (recomputed from its level
/// 0), atomically: the store is unchanged if this fails. Level 0's payloads are copied as
/// they are; the new levels are compressed at zstd `level` (the CLI's default is 3). Brick
/// size, apron, curve, spacing and value range are the store's.
pub fn add_levels(
    path: &Path,
    levels: Levels,
    level: i32,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ConvertReport> {
    let store = Store::open(path)?;
    let h = store.header();
    let opts = ConvertOptions {
        brick: h.brick,
        apron: h.apron,
        level,
        curve: h.curve,
        non_finite: NonFinite::Reject,
        levels,
    };
    // The store's record stays, but its levels above 0 are now all built by halving.
    let mut record = SourceRecord::read(path, h)?.unwrap_or_default();
    record.levels.truncate(1);
    let mut src = crate::source::StoreSource::new(&store);
    write_store(
        &mut src,
        path,
        path,
        &opts,
        Some(&store),
        Some(record),
        progress,
    )
}

/// Writes `target` from `src`; with `level0`, a store holding the same volume as `src`,
/// level 0's payloads are copied from it instead of cut and compressed again (`pyramid`).
/// The store records `record`, else what `src` says of itself.
pub(crate) fn write_store(
    src: &mut dyn VolumeSource,
    src_path: &Path,
    target: &Path,
    opts: &ConvertOptions,
    level0: Option<&Store>,
    record: Option<SourceRecord>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ConvertReport> {
    if opts.brick < 2 || opts.brick > MAX_BRICK {
        return Err(StoreError::setting(
            target,
            StoreSetting::BrickEdge,
            format!("must be in 2..={MAX_BRICK}"),
        ));
    }
    if opts.apron > MAX_APRON || opts.apron >= opts.brick {
        return Err(StoreError::new(
            target,
            format!("apron must be at most {MAX_APRON} and below the brick size"),
        ));
    }
    if !(1..=22).contains(&opts.level) {
        return Err(StoreError::setting(
            target,
            StoreSetting::ZstdLevel,
            "must be in 1..=22",
        ));
    }
    let info = src.info().clone();
    let source_format = src.format();
    let grid = BrickGrid::new(info.dims, opts.brick, opts.apron);
    if grid.len() > u32::MAX as usize {
        return Err(StoreError::new(src_path, "too many bricks for one store"));
    }
    let slice_bytes = info
        .slice_bytes()
        .ok_or_else(|| StoreError::new(src_path, "an XY slice overflows 64 bits"))?
        as usize;
    let n_levels = opts
        .levels
        .resolve(info.dims, opts.brick)
        .map_err(|m| StoreError::setting(target, StoreSetting::Levels, m))?;
    let dims_of_levels = level_dims(info.dims, n_levels);
    let pyramid = plan(src.levels(), n_levels);
    // Levels 1..=stored stream from the source's own levels; the rest are halved.
    let mut feeds: Vec<LevelFeed> = Vec::with_capacity(n_levels - 1);
    for l in 1..n_levels {
        let d = dims_of_levels[l];
        if l <= pyramid.stored() {
            let stored = src.stored_level(l)?.ok_or_else(|| {
                StoreError::new(src_path, format!("stored level {l} cannot be opened"))
            })?;
            if stored.info().dims != d || stored.info().dtype != info.dtype {
                return Err(StoreError::new(
                    src_path,
                    format!("stored level {} does not read as its metadata says", l),
                ));
            }
            let name = src_path.join(&src.levels()[l].name);
            feeds.push(LevelFeed::Stored(stored, name));
        } else {
            feeds.push(LevelFeed::Halve(Halver::new(
                dims_of_levels[l - 1],
                info.dtype,
            )));
        }
    }
    let record = record.unwrap_or_else(|| SourceRecord {
        axes: src.axes().cloned(),
        origin: src.origin(),
        levels: pyramid.taken.clone(),
        patient_axes: src.patient_axes(),
    });
    let mut levels: Vec<LevelState> = level_dims(info.dims, n_levels)
        .into_iter()
        .map(|d| {
            LevelState::new(
                BrickGrid::new(d, opts.brick, opts.apron),
                info.dtype,
                opts.curve,
            )
        })
        .collect();
    let entries_total: usize = levels.iter().map(|l| l.grid.len()).sum();
    let data_offset = (HEADER_LEN + ENTRY_LEN * entries_total) as u64;

    let dz = info.dims[2];
    // Chunks of about 4 MiB, at most a brick layer: the reader runs up to a layer ahead.
    let chunk = ((4usize << 20) / slice_bytes.max(1)).clamp(1, opts.brick as usize) as u64;
    let ahead = (opts.brick as u64).div_ceil(chunk) as usize;
    let mut out = AtomicFile::create(target)?;
    let werr = |e| StoreError::io(target, "cannot write", e);
    let file = out.file();
    file.seek(SeekFrom::Start(data_offset)).map_err(werr)?;
    let w = BufWriter::with_capacity(4 << 20, &*file);
    let mut at = data_offset;
    let zlevel = opts.level;
    let mut timings = ConvertTimings::default();
    // Grown as payloads are written, so memory follows the data read, not what a header
    // claims (a .gz source cannot be length-checked up front).
    let mut entries: Vec<Vec<BrickEntry>> = vec![Vec::new(); levels.len()];

    std::thread::scope(|scope| -> Result<()> {
        // Each message: the next slices of every level (None: none this time), level 0 first.
        let (tx, rx) = mpsc::sync_channel::<Result<Vec<Option<Vec<u8>>>>>(ahead);
        let mut feeds = feeds;
        let level_dims = dims_of_levels.clone();
        let (give_back, reuse) = mpsc::channel::<Vec<u8>>();
        let non_finite = opts.non_finite;
        let dtype = info.dtype;
        let dims = info.dims;
        scope.spawn(move || {
            let mut z = 0u64;
            // Slices of each level handed on so far.
            let mut made = vec![0u64; level_dims.len()];
            while z < dz {
                let n = chunk.min(dz - z);
                let len = n as usize * slice_bytes;
                let mut buf = reuse.try_recv().unwrap_or_default();
                buf.clear();
                let read = match buf.try_reserve_exact(len) {
                    Err(_) => Err(StoreError::new(
                        src_path,
                        format!(
                            "{n} XY slices of {}x{} {} ({:.1} GB) do not fit in memory",
                            dims[0],
                            dims[1],
                            dtype,
                            len as f64 / 1e9
                        ),
                    )),
                    Ok(()) => {
                        buf.resize(len, 0);
                        src.read_slices(&mut buf).and_then(|()| {
                            if dtype == Dtype::F32 {
                                check_finite(&mut buf, src_path, z, dims, non_finite)
                            } else {
                                Ok(())
                            }
                        })
                    }
                };
                // Down the pyramid: each level's feed gives the next level's slices that
                // are complete now (halved pairs, or read from the stored level).
                let step = read.and_then(|()| {
                    let mut step = vec![Some(buf)];
                    made[0] += n;
                    for (l, feed) in feeds.iter_mut().enumerate() {
                        let next = feed.next(
                            step.last().and_then(|c| c.as_deref()),
                            (made[l], level_dims[l][2]),
                            made[l + 1],
                            non_finite,
                        )?;
                        if let Some(s) = &next {
                            let sb = (level_dims[l + 1][0] * level_dims[l + 1][1]) as usize
                                * dtype.size();
                            made[l + 1] += (s.len() / sb.max(1)) as u64;
                        }
                        step.push(next);
                    }
                    Ok(step)
                });
                let failed = step.is_err();
                if tx.send(step).is_err() || failed {
                    return;
                }
                z += n;
            }
        });

        // The writer thread appends each step's payloads while the next step is bricked.
        let (to_writer, batches) = mpsc::sync_channel::<Vec<((usize, u32), Packed)>>(1);
        let (entries, at) = (&mut entries, &mut at);
        let writer = scope.spawn(move || -> Result<f64> {
            let mut w = w;
            let mut busy = 0.0;
            for batch in batches {
                let t = Instant::now();
                for ((l, id), p) in batch {
                    w.write_all(&p.payload).map_err(werr)?;
                    if entries[l].len() <= id as usize {
                        entries[l].resize(id as usize + 1, BrickEntry::default());
                    }
                    entries[l][id as usize] = BrickEntry {
                        offset: *at,
                        len: p.payload.len() as u32,
                        crc: p.crc,
                        min: p.min,
                        max: p.max,
                    };
                    *at += p.payload.len() as u64;
                }
                busy += t.elapsed().as_secs_f64();
            }
            w.flush().map_err(werr)?;
            Ok(busy)
        });

        let mut done = 0u64;
        while done < dz {
            let t = Instant::now();
            let step = rx
                .recv()
                .map_err(|_| StoreError::new(src_path, "the reader stopped"))??;
            timings.wait_read += t.elapsed().as_secs_f64();
            let t = Instant::now();
            for (l, (level, data)) in levels.iter_mut().zip(step).enumerate() {
                if let Some(data) = data {
                    if l == 0 {
                        done += (data.len() / slice_bytes.max(1)) as u64;
                    }
                    level.accept(data);
                }
            }
            // Every layer that is complete now, in level order, its bricks along the curve.
            let mut jobs: Vec<(usize, u32)> = Vec::new();
            for (l, level) in levels.iter().enumerate() {
                for bz in level.ready_layers() {
                    jobs.extend(level.layer_ids(bz).map(|id| (l, id)));
                }
            }
            let packed: Vec<Result<Packed>> = {
                let levels = &levels;
                jobs.par_iter()
                    .map_init(Vec::new, |raw, &(l, id)| {
                        let level = &levels[l];
                        match (l, level0) {
                            (0, Some(store)) => copy_payload(store, id),
                            _ => Ok(level.pack(id, raw, zlevel)),
                        }
                    })
                    .collect()
            };
            timings.pack += t.elapsed().as_secs_f64();
            for ((l, id), p) in jobs.into_iter().zip(packed) {
                levels[l].pending.push((id, p?));
            }
            // Each group of layers complete now goes out, its bricks along the 3D curve.
            let mut batch = Vec::new();
            for (l, level) in levels.iter_mut().enumerate() {
                for bz in level.ready_layers() {
                    if (bz + 1) % level.group == 0 || bz + 1 == level.grid.counts[2] {
                        let group = level.take_group(bz + 1);
                        batch.extend(group.into_iter().map(|(id, p)| ((l, id), p)));
                    }
                }
            }
            if !batch.is_empty() && to_writer.send(batch).is_err() {
                break; // the writer failed: its error is returned below
            }
            for (l, level) in levels.iter_mut().enumerate() {
                level.finish_ready(&mut |buf| {
                    if l == 0 {
                        let _ = give_back.send(buf);
                    }
                });
            }
            progress(done, dz);
        }
        drop(to_writer);
        timings.write = writer.join().expect("the writer thread does not panic")?;
        Ok(())
    })?;
    let t = Instant::now();

    debug_assert!(entries
        .iter()
        .zip(&levels)
        .all(|(e, l)| e.len() == l.grid.len()));
    let mut index = Vec::with_capacity(ENTRY_LEN * entries_total);
    for e in entries.iter().flatten() {
        e.encode(&mut index);
    }
    // Over every level: a stored level need not lie inside level 0's range as a halved
    // one does, and every level's values must lie inside the header's.
    let (mut vmin, mut vmax) = (f32::INFINITY, f32::NEG_INFINITY);
    for e in entries.iter().flatten() {
        vmin = vmin.min(e.min);
        vmax = vmax.max(e.max);
    }
    let header = Header {
        dims: info.dims,
        spacing: info.spacing,
        dtype: info.dtype,
        curve: opts.curve,
        brick: opts.brick,
        apron: opts.apron,
        brick_count: grid.len() as u64,
        index_offset: HEADER_LEN as u64,
        data_offset,
        file_len: at,
        value_min: vmin,
        value_max: vmax,
        index_crc: crc32fast::hash(&index),
        levels: n_levels as u32,
        source_format,
        source_record: !record.is_empty(),
    };
    let file = out.file();
    if header.source_record {
        let trailer = record.encode();
        file.write_all_at(&trailer, at).map_err(werr)?;
        at += trailer.len() as u64;
    }
    let header = Header {
        file_len: at,
        ..header
    };
    file.write_all_at(&index, HEADER_LEN as u64).map_err(werr)?;
    file.write_all_at(&header.encode(), 0).map_err(werr)?;
    out.commit()?;
    timings.finish = t.elapsed().as_secs_f64();
    Ok(ConvertReport {
        header,
        bytes_in: info.volume_bytes().unwrap_or(0),
        bytes_out: at,
        level_payload_bytes: entries
            .iter()
            .map(|l| l.iter().map(|e| e.len as u64).sum())
            .collect(),
        pyramid,
        record,
        timings,
    })
}

/// Where a level above 0 gets its slices.
enum LevelFeed {
    /// Halved from the level before, as its slices arrive.
    Halve(Halver),
    /// Read from the source's own stored level (at the path given, for messages).
    Stored(Box<dyn VolumeSource>, std::path::PathBuf),
}

impl LevelFeed {
    /// The level's slices complete once the level before has handed on `prev_made` of its
    /// `prev_depth` slices (`prev`: the ones it handed on just now), the level having handed
    /// on `made` so far: as many as halving would have paired by then (⌊prev_made/2⌋, all of
    /// them once the level before is complete), so stored and halved levels advance alike.
    fn next(
        &mut self,
        prev: Option<&[u8]>,
        (prev_made, prev_depth): (u64, u64),
        made: u64,
        non_finite: NonFinite,
    ) -> Result<Option<Vec<u8>>> {
        match self {
            LevelFeed::Halve(h) => Ok(prev.and_then(|c| h.push(c))),
            LevelFeed::Stored(src, path) => {
                let info = src.info().clone();
                let due = if prev_made >= prev_depth {
                    info.dims[2]
                } else {
                    prev_made / 2
                };
                if due <= made {
                    return Ok(None);
                }
                let sb = info.slice_bytes().unwrap_or(u64::MAX) as usize;
                let mut buf = vec![0u8; (due - made) as usize * sb];
                src.read_slices(&mut buf)?;
                if info.dtype == Dtype::F32 {
                    check_finite(&mut buf, path, made, info.dims, non_finite)?;
                }
                Ok(Some(buf))
            }
        }
    }
}

/// Bound of the decoded bytes of one layout group's bricks (64 MiB).
const GROUP_BYTES: u64 = 64 << 20;

/// Layers per layout group of a level: the largest power of two ≤ 16 whose bricks, decoded,
/// take at most `GROUP_BYTES` (at least 1).
fn layout_group(grid: &BrickGrid, dtype: Dtype) -> u32 {
    let layer = (grid.counts[0] as u64 * grid.counts[1] as u64)
        * (grid.padded_voxels() * dtype.size()) as u64;
    let mut k = 16u32;
    while k > 1 && k as u64 * layer > GROUP_BYTES {
        k /= 2;
    }
    k
}

/// One compressed brick and what its index entry says about it.
struct Packed {
    payload: Vec<u8>,
    crc: u32,
    min: f32,
    max: f32,
}

/// Level 0's payload of brick `id` as `store` holds it (checksum verified).
fn copy_payload(store: &Store, id: u32) -> Result<Packed> {
    let e = *store.entry(id)?;
    let mut payload = Vec::new();
    store.read_payload(0, id, &mut payload)?;
    Ok(Packed {
        payload,
        crc: e.crc,
        min: e.min,
        max: e.max,
    })
}

thread_local! {
    /// One zstd context per thread and level, reused for every brick (creating a context
    /// per brick cost 11% of a convert).
    static COMPRESSOR: RefCell<Option<(i32, zstd::bulk::Compressor<'static>)>> =
        const { RefCell::new(None) };
}

/// Compresses `raw` at zstd `level` with this thread's context.
fn compress(raw: &[u8], level: i32) -> Vec<u8> {
    COMPRESSOR.with(|c| {
        let mut c = c.borrow_mut();
        if c.as_ref().is_none_or(|(l, _)| *l != level) {
            let z = zstd::bulk::Compressor::new(level).expect("a zstd context");
            *c = Some((level, z));
        }
        let (_, z) = c.as_mut().expect("set above");
        z.compress(raw)
            .expect("zstd compression of memory cannot fail")
    })
}

/// One level being written: its window of slices, the next layer to cut, its index.
struct LevelState {
    grid: BrickGrid,
    dtype: Dtype,
    window: SliceWindow,
    /// The next brick layer to cut.
    next_layer: u32,
    curve: Curve,
    /// Layers per layout group: a power of two ≤ 16 whose decoded bricks fit in
    /// `GROUP_BYTES` (so the bricks held for ordering are bounded whatever they compress to).
    group: u32,
    /// First layer of the group being collected.
    group_start: u32,
    /// Compressed bricks of the group being collected, in layer order.
    pending: Vec<(u32, Packed)>,
}

impl LevelState {
    fn new(grid: BrickGrid, dtype: Dtype, curve: Curve) -> LevelState {
        let slice_bytes = (grid.dims[0] * grid.dims[1]) as usize * dtype.size();
        LevelState {
            grid,
            dtype,
            window: SliceWindow::new(slice_bytes),
            next_layer: 0,
            curve,
            group: layout_group(&grid, dtype),
            group_start: 0,
            pending: Vec::new(),
        }
    }

    /// Takes the next slices of the level.
    fn accept(&mut self, data: Vec<u8>) {
        self.window.push(data);
    }

    /// The layers whose slices (aprons included) have all arrived and are not cut yet.
    fn ready_layers(&self) -> std::ops::Range<u32> {
        let (b, a) = (self.grid.brick as u64, self.grid.apron as u64);
        let dz = self.grid.dims[2];
        let mut end = self.next_layer;
        while end < self.grid.counts[2] && self.window.end() >= ((end as u64 + 1) * b + a).min(dz) {
            end += 1;
        }
        self.next_layer..end
    }

    /// Brick ids of layer `bz`.
    fn layer_ids(&self, bz: u32) -> std::ops::Range<u32> {
        let n = self.grid.counts[0] * self.grid.counts[1];
        n * bz..n * (bz + 1)
    }

    /// The collected bricks of layers [group_start, end), ordered along the curve over the
    /// group's nx × ny × (end − group_start) bricks (the 2D curve for a single layer).
    fn take_group(&mut self, end: u32) -> Vec<(u32, Packed)> {
        let [nx, ny, _] = self.grid.counts;
        let count = ((end - self.group_start) * nx * ny) as usize;
        let mut group: Vec<(u32, Packed)> = self.pending.drain(..count).collect();
        let depth = end - self.group_start;
        let z0 = self.group_start;
        let g = self.grid;
        let curve = self.curve;
        let side = nx.max(ny).max(depth).max(1);
        let bits = 32 - (side - 1).leading_zeros();
        if depth == 1 {
            let rank = curve.ranks_layer(nx, ny);
            group.sort_by_key(|(id, _)| rank[(id % (nx * ny)) as usize]);
        } else {
            group.sort_by_cached_key(|(id, _)| {
                let c = g.coords(*id);
                curve.index([c[0], c[1], c[2] - z0], bits)
            });
        }
        self.group_start = end;
        group
    }

    /// Cuts, measures and compresses brick `id` (its layer's slices are held).
    fn pack(&self, id: u32, raw: &mut Vec<u8>, level: i32) -> Packed {
        let view = LayerView {
            window: &self.window,
            grid: &self.grid,
            dtype: self.dtype,
        };
        view.extract(self.grid.coords(id), raw);
        let (min, max) = value_range(self.dtype, raw);
        let mut payload = compress(raw, level);
        // Held until its layout group is complete: keep its bytes, not zstd's bound.
        payload.shrink_to_fit();
        Packed {
            crc: crc32fast::hash(&payload),
            payload,
            min,
            max,
        }
    }

    /// Marks the ready layers cut and drops the slices no later layer needs.
    fn finish_ready(&mut self, recycle: &mut impl FnMut(Vec<u8>)) {
        self.next_layer = self.ready_layers().end;
        let lo = (self.next_layer as u64 * self.grid.brick as u64)
            .saturating_sub(self.grid.apron as u64);
        self.window.drop_below(lo, recycle);
    }
}

fn check_finite(
    buf: &mut [u8],
    path: &Path,
    z0: u64,
    dims: [u64; 3],
    how: NonFinite,
) -> Result<()> {
    for (i, c) in buf.chunks_exact_mut(4).enumerate() {
        let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        if v.is_finite() {
            continue;
        }
        match how {
            NonFinite::Reject => {
                let i = i as u64;
                let (x, y, z) = (
                    i % dims[0],
                    (i / dims[0]) % dims[1],
                    z0 + i / (dims[0] * dims[1]),
                );
                return Err(StoreError::new(
                    path,
                    Wording::from(format!(
                        "voxel ({x}, {y}, {z}) is {v}: float volumes must be finite ("
                    ))
                    .term(StoreSetting::NonFinite)
                    .text(" zero replaces NaN by 0 and ±inf by ±max)"),
                ));
            }
            NonFinite::Zero => {
                let r = if v.is_nan() {
                    0.0
                } else {
                    f32::MAX.copysign(v)
                };
                c.copy_from_slice(&r.to_le_bytes());
            }
        }
    }
    Ok(())
}
