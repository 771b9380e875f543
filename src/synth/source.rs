//! The phantom as a volume source (`pofvol_bricks::VolumeSource`), for `convert` and the
//! benches.

use super::Phantom;
use crate::error::{Error, Result};
use crate::setting::Setting;
use pofvol_bricks::StoreSetting;
use pofvol_bricks::{Dtype, SourceFormat, SourceInfo, VolumeSource};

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
            return Err(Error::setting(
                Setting::Store(StoreSetting::Dtype),
                "synth writes u8 or u16",
            ));
        }
        if dims.iter().any(|&d| d == 0 || d > 1 << 20) {
            return Err(Error::setting(
                Setting::Store(StoreSetting::Dims),
                "each dim must be in 1..=1048576",
            ));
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
