//! Fuzzes the store's header + index parser: arbitrary bytes as a store file.
//!
//! `Store::open` must either refuse the file with an error or accept it; an accepted store
//! must then let every brick be read (successfully or with an error) without a panic, an
//! out-of-bounds slice, or an allocation sized by an unchecked field.
//!
//! Input layout: `flags, file bytes`. Random bytes rarely match the header's CRC-32, so
//! flag bit 0 repairs the header CRC and bit 1 the index CRC (where the header's data
//! offset lies inside the file) before the file is written: the validation behind the
//! checksums is fuzzed too.

#![no_main]

use libfuzzer_sys::fuzz_target;
use pofvol_bricks::format::HEADER_LEN;
use pofvol_bricks::Store;
use std::path::PathBuf;
use std::sync::OnceLock;

/// One scratch file per fuzzing process, rewritten for every input.
fn scratch() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        std::env::temp_dir().join(format!(
            "pofvol-fuzz-store-open-{}.store",
            std::process::id()
        ))
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&flags, file)) = data.split_first() else {
        return;
    };
    let mut b = file.to_vec();
    if b.len() >= HEADER_LEN {
        if flags & 2 != 0 {
            let data_offset = u64::from_le_bytes(b[96..104].try_into().unwrap());
            if (HEADER_LEN as u64..=b.len() as u64).contains(&data_offset) {
                let crc = crc32fast::hash(&b[HEADER_LEN..data_offset as usize]);
                b[76..80].copy_from_slice(&crc.to_le_bytes());
            }
        }
        if flags & 1 != 0 {
            let crc = crc32fast::hash(&b[..124]);
            b[124..128].copy_from_slice(&crc.to_le_bytes());
        }
    }
    let path = scratch();
    if std::fs::write(path, &b).is_err() {
        return;
    }
    if let Ok(store) = Store::open(path) {
        let mut buf = Vec::new();
        for id in 0..store.grid().len() as u32 {
            let _ = store.read_brick_bytes(0, id, &mut buf);
        }
        // One past the end must be an error, not a panic.
        let _ = store.read_brick_bytes(0, store.grid().len() as u32, &mut buf);
    }
});
