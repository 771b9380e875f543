//! A store's level 0 read back as a volume source, slice by slice (for `pyramid`).

use super::{SourceInfo, VolumeSource};
use crate::error::Result;
use crate::reader::Store;
use rayon::prelude::*;

/// Level 0 of an open store as Z-slices: one brick layer is decoded at a time (its bricks
/// in parallel) into a slab of B slices, from which slices are served in order.
pub struct StoreSource<'a> {
    store: &'a Store,
    info: SourceInfo,
    /// Decoded slices [slab_z0, slab_z0 + slab_n).
    slab: Vec<u8>,
    slab_z0: u64,
    slab_n: u64,
    next_z: u64,
}

impl<'a> StoreSource<'a> {
    /// Reads `store`'s level 0.
    pub fn new(store: &'a Store) -> StoreSource<'a> {
        let h = store.header();
        StoreSource {
            store,
            info: SourceInfo {
                dims: h.dims,
                dtype: h.dtype,
                spacing: h.spacing,
            },
            slab: Vec::new(),
            slab_z0: 0,
            slab_n: 0,
            next_z: 0,
        }
    }

    /// Decodes brick layer `bz` into the slab.
    fn load_layer(&mut self, bz: u32) -> Result<()> {
        let g = *self.store.grid();
        let s = self.info.dtype.size();
        let (nx, ny) = (g.dims[0] as usize, g.dims[1] as usize);
        let b = g.brick as u64;
        let z0 = bz as u64 * b;
        let n = (z0 + b).min(g.dims[2]) - z0;
        self.slab.resize(n as usize * nx * ny * s, 0);
        let p = g.padded();
        let ap = g.apron as usize;
        let store = self.store;
        let bricks: Vec<[u32; 3]> = (0..g.counts[1])
            .flat_map(|by| (0..g.counts[0]).map(move |bx| [bx, by, bz]))
            .collect();
        let decoded: Vec<Result<Vec<u8>>> = bricks
            .par_iter()
            .map(|&c| {
                let mut buf = Vec::new();
                store.read_brick_bytes(0, g.id(c), &mut buf)?;
                Ok(buf)
            })
            .collect();
        for (c, d) in bricks.iter().zip(decoded) {
            let buf = d?;
            let r = g.voxel_range(*c);
            let row = (r[0].1 - r[0].0) as usize * s;
            for z in r[2].0..r[2].1 {
                for y in r[1].0..r[1].1 {
                    let lz = (z - r[2].0) as usize + ap;
                    let ly = (y - r[1].0) as usize + ap;
                    let src = ((lz * p + ly) * p + ap) * s;
                    let dst = (((z - z0) as usize * ny + y as usize) * nx + r[0].0 as usize) * s;
                    self.slab[dst..dst + row].copy_from_slice(&buf[src..src + row]);
                }
            }
        }
        self.slab_z0 = z0;
        self.slab_n = n;
        Ok(())
    }
}

impl VolumeSource for StoreSource<'_> {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        self.store.header().source_format
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        let sb = self.info.slice_bytes().unwrap_or(0) as usize;
        for out in buf.chunks_exact_mut(sb.max(1)) {
            if self.next_z >= self.slab_z0 + self.slab_n {
                let bz = (self.next_z / self.store.grid().brick as u64) as u32;
                self.load_layer(bz)?;
            }
            let at = (self.next_z - self.slab_z0) as usize * sb;
            out.copy_from_slice(&self.slab[at..at + sb]);
            self.next_z += 1;
        }
        Ok(())
    }
}
