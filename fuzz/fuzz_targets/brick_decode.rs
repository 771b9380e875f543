//! Fuzzes the brick decoder: a valid small store whose index and payload bytes are mutated.
//!
//! Random bytes rarely get past the header checksum, so this target starts from a real store
//! (built once per process with `pofvol_bricks::convert`) and applies the input as a list of
//! byte edits to the index or the payload area. The first input byte says whether to repair
//! the checksums afterwards (index CRC + header CRC, and/or each brick's payload CRC), so
//! that the zstd decoder and the size checks behind the checksums are reached too.
//!
//! Input layout: `flags, then (region, pos_lo, pos_hi, value)*` where region bit 0 selects
//! index (0) or payloads (1), bit 1 selects xor (0) or overwrite (1).

#![no_main]

use libfuzzer_sys::fuzz_target;
use pofvol_bricks::format::{ENTRY_LEN, HEADER_LEN};
use pofvol_bricks::{ConvertOptions, Dtype, SourceInfo, Store, VolumeSource};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A tiny volume held in memory, served slice by slice.
struct MemSource {
    info: SourceInfo,
    bytes: Vec<u8>,
    at: usize,
}

impl VolumeSource for MemSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn read_slices(&mut self, buf: &mut [u8]) -> pofvol_bricks::Result<()> {
        buf.copy_from_slice(&self.bytes[self.at..self.at + buf.len()]);
        self.at += buf.len();
        Ok(())
    }
}

struct Fixture {
    /// The valid store's bytes.
    bytes: Vec<u8>,
    /// Where the index starts and the payloads start.
    data_offset: usize,
    /// The scratch file inputs are written to.
    path: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = std::env::temp_dir();
        let pid = std::process::id();
        let valid = dir.join(format!("pofvol-fuzz-brick-decode-{pid}.valid"));
        // 20x9x18 u16 with brick 8: 3x2x3 = 18 bricks, partial on every far face.
        let dims = [20u64, 9, 18];
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut bytes = Vec::with_capacity(2 * n);
        for i in 0..n {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            // Smooth part + a little noise, so payloads are compressible but not trivial.
            let v = ((i % 97) as u64 * 11 + (x % 7)) as u16;
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        let mut src = MemSource {
            info: SourceInfo {
                dims,
                dtype: Dtype::U16,
                spacing: [1.0; 3],
            },
            bytes,
            at: 0,
        };
        let opts = ConvertOptions {
            brick: 8,
            ..ConvertOptions::default()
        };
        pofvol_bricks::convert(&mut src, Path::new("mem"), &valid, &opts, &|_, _| {})
            .expect("the fixture store converts");
        let bytes = std::fs::read(&valid).expect("the fixture store reads back");
        let _ = std::fs::remove_file(&valid);
        let store_len = bytes.len();
        let count = u64::from_le_bytes(bytes[80..88].try_into().unwrap()) as usize;
        let data_offset = HEADER_LEN + ENTRY_LEN * count;
        assert!(data_offset < store_len);
        Fixture {
            bytes,
            data_offset,
            path: dir.join(format!("pofvol-fuzz-brick-decode-{pid}.store")),
        }
    })
}

/// Recomputes the header's CRC-32 (over its first 124 bytes).
fn fix_header_crc(b: &mut [u8]) {
    let crc = crc32fast::hash(&b[..124]);
    b[124..128].copy_from_slice(&crc.to_le_bytes());
}

fuzz_target!(|data: &[u8]| {
    let f = fixture();
    let Some((&flags, edits)) = data.split_first() else {
        return;
    };
    let mut b = f.bytes.clone();
    let index_len = f.data_offset - HEADER_LEN;
    let payload_len = b.len() - f.data_offset;
    for e in edits.chunks_exact(4) {
        let pos = u16::from_le_bytes([e[1], e[2]]) as usize;
        let at = if e[0] & 1 == 0 {
            HEADER_LEN + pos % index_len
        } else {
            f.data_offset + pos % payload_len
        };
        if e[0] & 2 == 0 {
            b[at] ^= e[3];
        } else {
            b[at] = e[3];
        }
    }
    if flags & 2 != 0 {
        // Repair each brick's payload CRC where its (possibly mutated) span is in the file.
        for i in 0..index_len / ENTRY_LEN {
            let o = HEADER_LEN + i * ENTRY_LEN;
            let off = u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
            let len = u32::from_le_bytes(b[o + 8..o + 12].try_into().unwrap()) as u64;
            if let Some(end) = off.checked_add(len) {
                if end <= b.len() as u64 {
                    let crc = crc32fast::hash(&b[off as usize..end as usize]);
                    b[o + 12..o + 16].copy_from_slice(&crc.to_le_bytes());
                }
            }
        }
    }
    if flags & 1 != 0 {
        let crc = crc32fast::hash(&b[HEADER_LEN..f.data_offset]);
        b[76..80].copy_from_slice(&crc.to_le_bytes());
        fix_header_crc(&mut b);
    }
    if std::fs::write(&f.path, &b).is_err() {
        return;
    }
    if let Ok(store) = Store::open(&f.path) {
        let mut buf = Vec::new();
        let mut vals = Vec::new();
        for id in 0..store.grid().len() as u32 {
            if store.read_brick_f32(0, id, &mut buf, &mut vals).is_ok() {
                // A brick that decodes must have exactly the stored size.
                assert_eq!(buf.len(), store.brick_bytes());
            }
        }
        let _ = store.verify();
    }
});
