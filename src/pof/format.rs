//! The POF file format: the header (magic, version, the level's fingerprint, the family,
//! the bases' names), the slab layout, and one brick's record (bfloat16 per view rounded
//! down, or the cubic's coefficients); what a file says of itself (`PofFileInfo`).

use super::{poly, ViewGrid};
use crate::error::{Error, Result};
use crate::tf::TfFamily;
use pofvol_bricks::Store;
use std::path::Path;

pub(super) const MAGIC: [u8; 8] = *b"PVPOF\0\0\0";
/// Version 2 identifies the level by its fingerprint (`Level::fingerprint`), which
/// `pyramid` keeps, instead of the store's length and index CRC, and records the bases'
/// names; version 1 files are still read.
pub(super) const VERSION: u32 = 2;
/// Bytes 76..124 of the header: the bases' names, comma-separated, NUL-padded.
pub(super) const NAMES: std::ops::Range<usize> = 76..124;
pub(super) const HEADER_LEN: usize = 128;
pub(super) const NO_RECORD: u32 = u32::MAX;
/// Bricks per slab of the POF file (the unit of its view-major layout).
pub(super) const SLAB: usize = 1024;

/// How a POF is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// One value per sample view (bfloat16, rounded down: conservative). The default.
    Table,
    /// The paper's cubic in (θ, φ), 10 coefficients, shifted below the table.
    Poly,
}

/// The bases' names, comma-separated, cut at a character boundary to fit the header.
pub(super) fn bases_names(tf: &TfFamily) -> String {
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
pub(super) fn bf16_down(v: f32) -> u16 {
    (v.max(0.0).to_bits() >> 16) as u16
}

pub(super) fn bf16(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// A 3×3 minimum filter over the view grid (θ clamped, φ wrapped): after it, a value bounds
/// its neighbourhood, so a polynomial below it bounds views between samples too.
pub(super) fn min_filter(table: &[f32], views: ViewGrid) -> Vec<f32> {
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
pub(super) fn encode_record(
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bf16_rounds_down() {
        for v in [0.0f32, 1e-30, 0.1, 1.0, 3.3, 1e4, 3.0e38] {
            let r = bf16(bf16_down(v));
            assert!(r <= v && r >= v * 0.99, "{v} -> {r}");
        }
    }
}
