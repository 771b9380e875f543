//! What every process of a sort-last frame must agree it opened: the same store (its
//! header's and indices' checksums, not only its name: a node may hold another file under
//! the same path) and the same POFs.

use crate::error::{Error, Result};
use pofvol_bricks::Store;

/// The identity of `store` and of the POF files a process loaded for it (`pofs`, their
/// length per level, 0 where none): bytes to compare across processes.
pub fn identity(store: &Store, pofs: &[u64]) -> Vec<u8> {
    let h = store.header();
    let mut b = Vec::new();
    b.extend_from_slice(&h.file_len.to_le_bytes());
    b.extend_from_slice(&h.index_crc.to_le_bytes());
    for a in 0..3 {
        b.extend_from_slice(&h.dims[a].to_le_bytes());
        b.extend_from_slice(&h.spacing[a].to_le_bytes());
    }
    b.extend_from_slice(&h.brick.to_le_bytes());
    b.extend_from_slice(&h.apron.to_le_bytes());
    b.extend_from_slice(&h.levels.to_le_bytes());
    b.extend_from_slice(&h.value_min.to_le_bytes());
    b.extend_from_slice(&h.value_max.to_le_bytes());
    b.push(0xff);
    for p in pofs {
        b.extend_from_slice(&p.to_le_bytes());
    }
    b
}

/// Refuses processes (by number, in order) whose identity differs from process 0's.
pub fn check_same(all: &[Vec<u8>], store: &std::path::Path) -> Result<()> {
    for (rank, id) in all.iter().enumerate().skip(1) {
        if id != &all[0] {
            let split = all[0].iter().position(|&b| b == 0xff);
            let what = if split.is_some_and(|s| id.get(..s) == all[0].get(..s)) {
                "other POF files than rank 0's"
            } else {
                "another store than rank 0's under this name (header or index checksums differ)"
            };
            return Err(Error::new(
                format_args!("rank {rank}"),
                format_args!("{}: {what}", store.display()),
            ));
        }
    }
    Ok(())
}
