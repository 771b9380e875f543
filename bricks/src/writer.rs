//! The streaming converter: Z-slices in, a complete store out.
//!
//! It holds one brick layer of slices (B + 2·apron XY planes) at a time, compresses the
//! layer's bricks in parallel, appends the payloads to a temporary data file, and at the end
//! writes header, index and payloads — re-ordered along the Hilbert curve — under a second
//! temporary name that is renamed into place. A convert killed at any moment leaves nothing
//! under the target name.

use crate::atomic::{temp_name, AtomicFile};
use crate::curve::Curve;
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use crate::format::{BrickEntry, Header, ENTRY_LEN, HEADER_LEN, MAX_APRON, MAX_BRICK};
use crate::grid::BrickGrid;
use crate::source::VolumeSource;
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What to do with NaN and infinite voxels of a float volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NonFinite {
    /// Refuse the volume with an error naming the first bad voxel (default).
    #[default]
    Reject,
    /// Replace NaN by 0 and ±∞ by ±f32::MAX.
    Zero,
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
    /// Curve for the payload layout; default Hilbert.
    pub curve: Curve,
    /// Treatment of NaN/∞ in f32 volumes; default `Reject`.
    pub non_finite: NonFinite,
}

impl Default for ConvertOptions {
    fn default() -> ConvertOptions {
        ConvertOptions {
            brick: 16,
            apron: 1,
            level: 3,
            curve: Curve::Hilbert,
            non_finite: NonFinite::Reject,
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
}

/// Converts `src` into a store at `target`. `progress(done, total)` is called after each
/// brick layer, in slices.
pub fn convert(
    src: &mut dyn VolumeSource,
    src_path: &Path,
    target: &Path,
    opts: &ConvertOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ConvertReport> {
    if opts.brick < 2 || opts.brick > MAX_BRICK {
        return Err(StoreError::new(
            target,
            format!("--brick must be in 2..={MAX_BRICK}"),
        ));
    }
    if opts.apron > MAX_APRON || opts.apron >= opts.brick {
        return Err(StoreError::new(
            target,
            format!("apron must be at most {MAX_APRON} and below the brick size"),
        ));
    }
    if !(1..=22).contains(&opts.level) {
        return Err(StoreError::new(target, "--level must be in 1..=22"));
    }
    let info = src.info().clone();
    let grid = BrickGrid::new(info.dims, opts.brick, opts.apron);
    if grid.len() > u32::MAX as usize {
        return Err(StoreError::new(src_path, "too many bricks for one store"));
    }
    let slice_bytes = info
        .slice_bytes()
        .ok_or_else(|| StoreError::new(src_path, "an XY slice overflows 64 bits"))?
        as usize;
    let b = opts.brick as u64;
    let a = opts.apron as u64;
    let dz = info.dims[2];

    // Payloads go first to a temporary data file in slab order.
    let data_path = PathBuf::from(format!("{}-data", temp_name(target).display()));
    let data_guard = RemoveOnDrop(data_path.clone());
    let data_file =
        File::create(&data_path).map_err(|e| StoreError::io(target, "cannot create", e))?;
    let mut data = BufWriter::with_capacity(1 << 20, data_file);
    let mut data_len = 0u64;
    // Filled layer by layer in id order (a layer's ids are consecutive), so that its size
    // follows the data actually read, never the dims a header claims.
    let mut entries: Vec<BrickEntry> = Vec::new();

    // window holds slices [win_z0, win_z0 + win_n).
    let max_win = (b + 2 * a).min(dz) as usize;
    let window_bytes = max_win.checked_mul(slice_bytes);
    let mut window = window_bytes.and_then(zeroed_bytes).ok_or_else(|| {
        StoreError::new(
            src_path,
            format!(
                "a brick layer of {max_win} XY slices of {}x{} {} ({:.1} GB) does not fit in memory",
                info.dims[0],
                info.dims[1],
                info.dtype,
                max_win as f64 * slice_bytes as f64 / 1e9
            ),
        )
    })?;
    let mut win_z0 = 0u64;
    let mut win_n = 0u64;
    let mut next_z = 0u64; // next slice to read from the source
    let (mut vmin, mut vmax) = (f32::INFINITY, f32::NEG_INFINITY);

    for bz in 0..grid.counts[2] {
        let lo = (bz as u64 * b).saturating_sub(a);
        let hi = ((bz as u64 + 1) * b + a).min(dz); // exclusive
                                                    // Drop slices below lo, keep the overlap, read up to hi.
        let keep_from = lo.max(win_z0);
        let keep = (win_z0 + win_n).saturating_sub(keep_from);
        if keep > 0 && keep_from > win_z0 {
            let s = ((keep_from - win_z0) as usize) * slice_bytes;
            window.copy_within(s..s + keep as usize * slice_bytes, 0);
        }
        win_z0 = lo;
        win_n = keep;
        let need = hi - next_z;
        if need > 0 {
            let start = (next_z - win_z0) as usize * slice_bytes;
            let buf = &mut window[start..start + need as usize * slice_bytes];
            src.read_slices(buf)?;
            if info.dtype == Dtype::F32 {
                check_finite(buf, src_path, next_z, info.dims, opts.non_finite)?;
            }
            next_z = hi;
            win_n = hi - win_z0;
        }
        let layer = Layer {
            window: &window[..win_n as usize * slice_bytes],
            z0: win_z0,
            grid: &grid,
            dtype: info.dtype,
        };
        let ids: Vec<u32> = (0..grid.counts[1])
            .flat_map(|by| (0..grid.counts[0]).map(move |bx| grid.id([bx, by, bz])))
            .collect();
        let level = opts.level;
        let packed: Vec<(Vec<u8>, f32, f32)> = ids
            .par_iter()
            .map_init(Vec::new, |raw, &id| {
                layer.extract(grid.coords(id), raw);
                let (mn, mx) = value_range(info.dtype, raw);
                let z = zstd::bulk::compress(raw, level)
                    .expect("zstd compression of memory cannot fail");
                (z, mn, mx)
            })
            .collect();
        for (&id, (z, mn, mx)) in ids.iter().zip(packed) {
            vmin = vmin.min(mn);
            vmax = vmax.max(mx);
            debug_assert_eq!(id as usize, entries.len());
            entries.push(BrickEntry {
                offset: data_len,
                len: z.len() as u32,
                crc: crc32fast::hash(&z),
                min: mn,
                max: mx,
            });
            data.write_all(&z)
                .map_err(|e| StoreError::io(target, "cannot write", e))?;
            data_len += z.len() as u64;
        }
        progress(next_z, dz);
    }
    data.flush()
        .map_err(|e| StoreError::io(target, "cannot write", e))?;
    drop(data);

    // Lay payloads out along the curve: offsets first, then copy.
    let order = opts.curve.order(grid.counts);
    let data_offset = (HEADER_LEN + ENTRY_LEN * grid.len()) as u64;
    let mut final_entries = entries.clone();
    let mut at = data_offset;
    for &id in &order {
        final_entries[id as usize].offset = at;
        at += entries[id as usize].len as u64;
    }
    let mut index = Vec::with_capacity(ENTRY_LEN * grid.len());
    for e in &final_entries {
        e.encode(&mut index);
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
    };
    let mut out = AtomicFile::create(target)?;
    {
        let temp_data = File::open(&data_path)
            .map_err(|e| StoreError::io(target, "cannot reopen temporary data", e))?;
        // SAFETY: the temporary data file is ours alone and not modified while mapped.
        let map = unsafe { memmap2::Mmap::map(&temp_data) }
            .map_err(|e| StoreError::io(target, "cannot map temporary data", e))?;
        let mut w = BufWriter::with_capacity(1 << 20, out.file());
        let werr = |e| StoreError::io(target, "cannot write", e);
        w.write_all(&header.encode()).map_err(werr)?;
        w.write_all(&index).map_err(werr)?;
        for &id in &order {
            let e = entries[id as usize];
            w.write_all(&map[e.offset as usize..e.offset as usize + e.len as usize])
                .map_err(werr)?;
        }
        w.flush().map_err(werr)?;
    }
    out.commit()?;
    drop(data_guard);
    Ok(ConvertReport {
        header,
        bytes_in: info.volume_bytes().unwrap_or(0),
        bytes_out: at,
    })
}

/// `n` zero bytes, or `None` if they cannot be allocated: an absurd size from a source's
/// header is an error, not an abort. The allocation is zeroed lazily by the system (as
/// `vec![0u8; n]` is), so pages are only touched as slices are read into them.
fn zeroed_bytes(n: usize) -> Option<Vec<u8>> {
    if n == 0 {
        return Some(Vec::new());
    }
    let layout = std::alloc::Layout::array::<u8>(n).ok()?;
    // SAFETY: `layout` has a non-zero size; a null result is handled; otherwise the block
    // is `n` initialised (zero) bytes of alignment 1 from the global allocator, which is
    // exactly what `Vec<u8>` with length and capacity `n` owns and frees.
    unsafe {
        let ptr = std::alloc::alloc_zeroed(layout);
        if ptr.is_null() {
            return None;
        }
        Some(Vec::from_raw_parts(ptr, n, n))
    }
}

/// Deletes a temporary file when dropped.
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// One brick layer of slices in memory.
struct Layer<'a> {
    window: &'a [u8],
    z0: u64,
    grid: &'a BrickGrid,
    dtype: Dtype,
}

impl Layer<'_> {
    /// Copies brick `c` with its apron into `out` (X fastest); voxels beyond the volume
    /// repeat the nearest face voxel.
    fn extract(&self, c: [u32; 3], out: &mut Vec<u8>) {
        let g = self.grid;
        let p = g.padded();
        let s = self.dtype.size();
        let o = g.origin(c);
        let a = g.apron as i64;
        let clamp = |v: i64, n: u64| v.clamp(0, n as i64 - 1) as u64;
        let xs: Vec<u64> = (0..p)
            .map(|l| clamp(o[0] as i64 - a + l as i64, g.dims[0]))
            .collect();
        out.clear();
        out.reserve(p * p * p * s);
        let row = g.dims[0] as usize * s;
        let slice = row * g.dims[1] as usize;
        for lz in 0..p {
            let z = clamp(o[2] as i64 - a + lz as i64, g.dims[2]);
            let zoff = (z - self.z0) as usize * slice;
            for ly in 0..p {
                let y = clamp(o[1] as i64 - a + ly as i64, g.dims[1]);
                let r = &self.window[zoff + y as usize * row..zoff + (y as usize + 1) * row];
                // Interior run in one copy, then the clamped ends.
                let first = xs[0] as usize;
                let contiguous = xs.windows(2).all(|w| w[1] == w[0] + 1);
                if contiguous {
                    out.extend_from_slice(&r[first * s..(first + p) * s]);
                } else {
                    for &x in &xs {
                        out.extend_from_slice(&r[x as usize * s..(x as usize + 1) * s]);
                    }
                }
            }
        }
    }
}

fn value_range(dtype: Dtype, raw: &[u8]) -> (f32, f32) {
    let mut mn = f32::INFINITY;
    let mut mx = f32::NEG_INFINITY;
    match dtype {
        Dtype::U8 => {
            let (a, b) = raw
                .iter()
                .fold((u8::MAX, 0u8), |(a, b), &v| (a.min(v), b.max(v)));
            return (a as f32, b as f32);
        }
        _ => {
            for i in 0..raw.len() / dtype.size() {
                let v = dtype.read_f32(raw, i);
                mn = mn.min(v);
                mx = mx.max(v);
            }
        }
    }
    (mn, mx)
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
                    format!(
                        "voxel ({x}, {y}, {z}) is {v}: float volumes must be finite (--non-finite zero replaces NaN by 0 and ±inf by ±max)"
                    ),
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
