//! `pofvol synth`: the phantom, streamed to a raw file or bricked straight into a store.

use super::util::{check_output, progress_bar};
use crate::cli::SynthArgs;
use crate::error::{Error, Result};
use crate::synth::Phantom;
use pofvol_bricks::atomic::AtomicFile;
use pofvol_bricks::{ConvertOptions, Dtype, SourceFormat, SourceInfo, VolumeSource};
use std::io::{BufWriter, Write};
use std::path::Path;

/// The phantom as a volume source: slices generated on demand, in parallel rows.
pub struct PhantomSource {
    phantom: Phantom,
    info: SourceInfo,
    next_z: u64,
    row: Vec<u16>,
}

impl PhantomSource {
    /// A phantom of `dims` in `dtype` (u16, or u8 = u16 / 16).
    pub fn new(dims: [u64; 3], dtype: Dtype, seed: u64) -> Result<PhantomSource> {
        if !matches!(dtype, Dtype::U8 | Dtype::U16) {
            return Err(Error::new("--dtype", "synth writes u8 or u16"));
        }
        if dims.iter().any(|&d| d == 0 || d > 1 << 20) {
            return Err(Error::new("--dims", "each dim must be in 1..=1048576"));
        }
        Ok(PhantomSource {
            phantom: Phantom::new(dims, seed),
            info: SourceInfo {
                dims,
                dtype,
                spacing: [1.0; 3],
            },
            next_z: 0,
            row: Vec::new(),
        })
    }
}

impl VolumeSource for PhantomSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> SourceFormat {
        SourceFormat::Synth
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> pofvol_bricks::Result<()> {
        use rayon::prelude::*;
        let plane = (self.info.dims[0] * self.info.dims[1]) as usize;
        let sb = plane * self.info.dtype.size();
        let z0 = self.next_z;
        let phantom = &self.phantom;
        let dtype = self.info.dtype;
        let dz = self.info.dims[2];
        buf.par_chunks_mut(sb).enumerate().for_each_init(
            Vec::new,
            |row: &mut Vec<u16>, (i, out)| {
                row.resize(plane, 0);
                // Slices go top of the head last, so the contract's +z view-up shows it upright.
                phantom.fill_slice_u16(dz - 1 - (z0 + i as u64), row);
                match dtype {
                    Dtype::U8 => out
                        .iter_mut()
                        .zip(row.iter())
                        .for_each(|(o, &v)| *o = (v / 16).min(255) as u8),
                    _ => out
                        .chunks_exact_mut(2)
                        .zip(row.iter())
                        .for_each(|(o, &v)| o.copy_from_slice(&v.to_le_bytes())),
                }
            },
        );
        self.row.clear();
        self.next_z += (buf.len() / sb) as u64;
        Ok(())
    }
}

/// `pofvol synth`.
pub fn synth(a: SynthArgs) -> Result<()> {
    check_output("-o", &a.output)?;
    let dtype: Dtype = a.dtype.parse().map_err(|e| Error::new("--dtype", e))?;
    let dims = [a.dims[0], a.dims[1], a.dims[2]];
    let mut src = PhantomSource::new(dims, dtype, a.seed)?;
    let is_raw = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    let bar = progress_bar(dims[2], "synth");
    if is_raw {
        write_raw(&mut src, &a.output, &|z| bar.set_position(z))?;
    } else {
        let opts = ConvertOptions {
            brick: a.brick,
            levels: super::store::parse_levels(&a.levels)?,
            ..ConvertOptions::default()
        };
        let report =
            pofvol_bricks::convert(&mut src, Path::new("synth"), &a.output, &opts, &|z, _| {
                bar.set_position(z)
            })?;
        bar.finish_and_clear();
        super::store::print_levels_and_times(&report);
    }
    bar.finish_and_clear();
    println!(
        "{}: {}x{}x{} {} phantom (seed {})",
        a.output.display(),
        dims[0],
        dims[1],
        dims[2],
        dtype,
        a.seed
    );
    Ok(())
}

/// Streams the phantom to a raw file, a few slices at a time, atomically.
fn write_raw(src: &mut PhantomSource, path: &Path, progress: &dyn Fn(u64)) -> Result<()> {
    let sb = src.info.slice_bytes().unwrap_or(0) as usize;
    let dz = src.info.dims[2];
    let batch = (64usize << 20).div_ceil(sb.max(1)).clamp(1, dz as usize) as u64;
    let mut out = AtomicFile::create(path)?;
    {
        let mut w = BufWriter::with_capacity(1 << 20, out.file());
        let mut buf = Vec::new();
        let mut z = 0;
        while z < dz {
            let n = batch.min(dz - z);
            buf.resize(n as usize * sb, 0);
            src.read_slices(&mut buf)?;
            w.write_all(&buf)
                .map_err(|e| Error::new(path.display(), format!("cannot write: {e}")))?;
            z += n;
            progress(z);
        }
        w.flush()
            .map_err(|e| Error::new(path.display(), format!("cannot write: {e}")))?;
    }
    out.commit()?;
    Ok(())
}
