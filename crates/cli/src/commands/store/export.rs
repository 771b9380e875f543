//! `pofvol export`: a store's voxels (or a region of them) as a raw file.

use crate::commands::output_guard::{Kind, Plan};
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol_bricks::atomic::AtomicFile;
use pofvol_bricks::Store;
use rayon::prelude::*;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

/// `pofvol export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The store.
    pub store: PathBuf,
    /// Output raw file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Half-open voxel region X0,Y0,Z0,X1,Y1,Z1 [default: the whole volume].
    #[arg(long)]
    pub region: Option<String>,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

/// `pofvol export`: one brick layer at a time, so memory stays bounded.
pub fn export(a: ExportArgs) -> Result<()> {
    Plan::new(a.force)
        .input("STORE", &a.store)
        .output("-o", &a.output, Kind::Raw)
        .check()?;
    let store = Store::open(&a.store)?;
    let h = store.header().clone();
    let g = *store.grid();
    let (lo, hi) = match &a.region {
        None => ([0; 3], h.dims),
        Some(r) => parse_region(r, h.dims)?,
    };
    let s = h.dtype.size();
    let p = g.padded();
    let ap = g.apron as u64;
    let b = g.brick as u64;
    let (rx, ry) = ((hi[0] - lo[0]) as usize, (hi[1] - lo[1]) as usize);
    let mut out = AtomicFile::create(&a.output)?;
    {
        let mut w = BufWriter::with_capacity(1 << 20, out.file());
        let bz0 = (lo[2] / b) as u32;
        let bz1 = hi[2].div_ceil(b) as u32;
        for bz in bz0..bz1 {
            let z0 = (bz as u64 * b).max(lo[2]);
            let z1 = ((bz as u64 + 1) * b).min(hi[2]);
            let len = rx
                .checked_mul(ry)
                .and_then(|v| v.checked_mul((z1 - z0) as usize * s))
                .ok_or_else(|| Error::new(a.store.display(), "the region is too large"))?;
            let mut slab = Vec::new();
            slab.try_reserve_exact(len).map_err(|_| {
                Error::new(
                    a.store.display(),
                    format!("one brick layer of the region ({len} bytes) does not fit in memory"),
                )
            })?;
            slab.resize(len, 0u8);
            let bricks: Vec<[u32; 3]> = ((lo[1] / b) as u32..hi[1].div_ceil(b) as u32)
                .flat_map(|by| {
                    ((lo[0] / b) as u32..hi[0].div_ceil(b) as u32).map(move |bx| [bx, by, bz])
                })
                .collect();
            let decoded: Vec<Result<([u32; 3], Vec<u8>)>> = bricks
                .par_iter()
                .map(|&c| {
                    let mut buf = Vec::new();
                    store.read_brick_bytes(0, g.id(c), &mut buf)?;
                    Ok((c, buf))
                })
                .collect();
            for d in decoded {
                let (c, buf) = d?;
                let o = g.origin(c);
                let xr = (o[0].max(lo[0]), (o[0] + b).min(hi[0]));
                let yr = (o[1].max(lo[1]), (o[1] + b).min(hi[1]));
                for z in z0..z1 {
                    for y in yr.0..yr.1 {
                        let lz = (z - o[2] + ap) as usize;
                        let ly = (y - o[1] + ap) as usize;
                        let lx = (xr.0 - o[0] + ap) as usize;
                        let src = ((lz * p + ly) * p + lx) * s;
                        let n = (xr.1 - xr.0) as usize * s;
                        let dst = (((z - z0) as usize * ry + (y - lo[1]) as usize) * rx
                            + (xr.0 - lo[0]) as usize)
                            * s;
                        slab[dst..dst + n].copy_from_slice(&buf[src..src + n]);
                    }
                }
            }
            w.write_all(&slab)
                .map_err(|e| Error::new(a.output.display(), format!("cannot write: {e}")))?;
        }
        w.flush()
            .map_err(|e| Error::new(a.output.display(), format!("cannot write: {e}")))?;
    }
    out.commit()?;
    Ok(())
}

fn parse_region(r: &str, dims: [u64; 3]) -> Result<([u64; 3], [u64; 3])> {
    let v: Vec<u64> = r
        .split(',')
        .map(|x| x.trim().parse::<u64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| Error::new("--region", format!("'{r}' is not X0,Y0,Z0,X1,Y1,Z1")))?;
    if v.len() != 6 {
        return Err(Error::new("--region", format!("'{r}' needs 6 numbers")));
    }
    let (lo, hi) = ([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
    for a in 0..3 {
        if lo[a] >= hi[a] || hi[a] > dims[a] {
            return Err(Error::new(
                "--region",
                format!(
                    "'{r}' is empty or outside the volume {}x{}x{}",
                    dims[0], dims[1], dims[2]
                ),
            ));
        }
    }
    Ok((lo, hi))
}
