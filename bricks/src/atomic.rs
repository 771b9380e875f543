//! Atomic file output: write under a temporary name in the same folder, then rename.
//!
//! A process killed at any moment leaves either the old file or the complete new one under
//! the requested name, never a half-written one.

use crate::error::{Result, StoreError};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written under a temporary name; `commit` renames it into place.
///
/// Dropped without `commit` (an error, a panic), it removes the temporary file.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    file: Option<File>,
    /// Writing straight to a device or pipe (e.g. `/dev/null`): no temporary, no rename,
    /// which would replace the device node with a regular file.
    direct: bool,
}

impl AtomicFile {
    /// Creates the temporary file beside `target`. Fails if the target's folder is missing.
    pub fn create(target: &Path) -> Result<AtomicFile> {
        let special = std::fs::metadata(target).is_ok_and(|m| !m.is_file() && !m.is_dir());
        if special {
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(target)
                .map_err(|e| StoreError::io(target, "cannot open", e))?;
            return Ok(AtomicFile {
                target: target.to_path_buf(),
                temp: target.to_path_buf(),
                file: Some(file),
                direct: true,
            });
        }
        let temp = temp_name(target);
        let file = File::create(&temp).map_err(|e| StoreError::io(target, "cannot create", e))?;
        Ok(AtomicFile {
            target: target.to_path_buf(),
            temp,
            file: Some(file),
            direct: false,
        })
    }

    /// The temporary file, to write to or map.
    pub fn file(&mut self) -> &mut File {
        self.file.as_mut().expect("AtomicFile used after commit")
    }

    /// The temporary path.
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }

    /// Flushes to disk and renames the file to its target name.
    pub fn commit(mut self) -> Result<()> {
        let file = self.file.take().expect("AtomicFile committed twice");
        if self.direct {
            return Ok(());
        }
        file.sync_all()
            .map_err(|e| StoreError::io(&self.target, "cannot write", e))?;
        drop(file);
        std::fs::rename(&self.temp, &self.target)
            .map_err(|e| StoreError::io(&self.target, "cannot rename into place", e))?;
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() && !self.direct {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// A temporary name beside `target`: hidden, with the process id, so that concurrent
/// writers do not collide and a glob for the target never matches it.
pub fn temp_name(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let dir = target.parent().filter(|p| !p.as_os_str().is_empty());
    let temp = format!(".{name}.tmp-{}", std::process::id());
    match dir {
        Some(d) => d.join(temp),
        None => PathBuf::from(temp),
    }
}

/// Writes a whole file atomically through a buffered writer.
pub fn write_atomic(
    target: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let mut out = AtomicFile::create(target)?;
    {
        let mut w = BufWriter::new(out.file());
        write(&mut w).map_err(|e| StoreError::io(target, "cannot write", e))?;
        w.flush()
            .map_err(|e| StoreError::io(target, "cannot write", e))?;
    }
    out.commit()
}
