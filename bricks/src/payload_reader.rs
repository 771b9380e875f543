//! The pread primitive every byte of a store (and of a POF file) is read through: positioned
//! reads of one open file, and what a failed read means in words.

use std::fs::File;
use std::os::unix::fs::FileExt;

/// Positioned reads of an open file: the one way the store's bytes are fetched.
///
/// Why not a map: payloads are small (a few KB) and each is read once into a decoder, so a
/// copy costs nothing beside zstd, while a mapped read of a page the file no longer has (a
/// truncation, a device error) is a signal, not an error. One `pread` per payload is also
/// one I/O request on a cold cache where a map faults page by page.
#[derive(Debug)]
pub struct PayloadReader {
    file: File,
}

impl PayloadReader {
    /// Reads through `file`, which stays open (and its inode alive) as long as the reader.
    pub fn new(file: File) -> PayloadReader {
        // Culling decides which payloads are read; readahead would read the culled ones too.
        // SAFETY: a hint on a descriptor this reader owns; failure changes nothing.
        unsafe {
            use std::os::fd::AsRawFd;
            libc::posix_fadvise(file.as_raw_fd(), 0, 0, libc::POSIX_FADV_RANDOM);
        }
        PayloadReader { file }
    }

    /// Asks the kernel to start reading `len` bytes at `offset`; returns at once (a hint).
    pub fn will_need(&self, offset: u64, len: usize) {
        // SAFETY: a hint on a descriptor this reader owns; failure changes nothing.
        unsafe {
            use std::os::fd::AsRawFd;
            libc::posix_fadvise(
                self.file.as_raw_fd(),
                offset as libc::off_t,
                len as libc::off_t,
                libc::POSIX_FADV_WILLNEED,
            );
        }
    }

    /// Reads `buf.len()` bytes at `offset`; a short file is `UnexpectedEof`.
    pub fn read_at(&self, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
        self.file.read_exact_at(buf, offset)
    }
}

/// What a failed read of `what` at `offset` means, in words: a file shorter than it was at
/// open was truncated while in use.
pub fn read_fault(what: &str, offset: u64, len: usize, err: &std::io::Error) -> String {
    if err.kind() == std::io::ErrorKind::UnexpectedEof {
        format!(
            "{what}: cannot read {len} bytes at byte {offset}: the file is shorter than when \
             it was opened (truncated while in use)"
        )
    } else {
        format!("{what}: cannot read {len} bytes at byte {offset}: {err}")
    }
}
