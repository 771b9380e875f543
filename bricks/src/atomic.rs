//! Atomic file output: write under a temporary name in the same folder, then rename.
//!
//! A process killed at any moment leaves either the old file or the complete new one under
//! the requested name, never a half-written one. The temporaries themselves are kept in a
//! registry of this process's live ones, which a signal handler removes before exiting
//! (`remove_live_temporaries`); those of processes killed outright (SIGKILL, power loss)
//! are removed by the next writer of the same file, or listed by `stale_temporaries`.

use crate::error::{Result, StoreError};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// The temporaries this process has created and not yet renamed into place or removed.
/// Creating, committing and dropping an `AtomicFile` hold the lock across the file operation
/// and the registry update, so a signal handler that takes it sees every temporary on disk.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    // A panic while holding the lock leaves the list itself whole.
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes every temporary this process is writing, and keeps the registry locked for the
/// rest of the process's life: any thread that would create or rename an `AtomicFile`
/// afterwards blocks, so nothing appears under a requested name once this has run. For a
/// signal handler that exits next.
pub fn remove_live_temporaries() {
    let guard = live();
    for p in guard.iter() {
        let _ = std::fs::remove_file(p);
    }
    std::mem::forget(guard);
}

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
    /// Committed: the temporary is the target now.
    renamed: bool,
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
                renamed: false,
            });
        }
        remove_stale_temporaries(target);
        let temp = temp_name(target);
        let mut registry = live();
        let file = File::create(&temp).map_err(|e| StoreError::io(target, "cannot create", e))?;
        registry.push(temp.clone());
        drop(registry);
        Ok(AtomicFile {
            target: target.to_path_buf(),
            temp,
            file: Some(file),
            direct: false,
            renamed: false,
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
        let mut registry = live();
        std::fs::rename(&self.temp, &self.target)
            .map_err(|e| StoreError::io(&self.target, "cannot rename into place", e))?;
        forget(&mut registry, &self.temp);
        self.renamed = true;
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Not renamed into place (an error, a panic, a failed commit): remove the temporary.
        if !self.renamed && !self.direct {
            let mut registry = live();
            let _ = std::fs::remove_file(&self.temp);
            forget(&mut registry, &self.temp);
        }
    }
}

/// Takes `temp` off the registry.
fn forget(registry: &mut Vec<PathBuf>, temp: &Path) {
    if let Some(i) = registry.iter().position(|p| p == temp) {
        registry.swap_remove(i);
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

/// Temporaries (`.NAME.tmp-PID`) in `dir` whose NAME starts with `prefix` and whose writer
/// is no longer running: what a killed process left. A live process's temporaries, and
/// names that are not pofvol's pattern, are never listed.
pub fn stale_temporaries(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| {
            let name = e.file_name();
            let Some(name) = name.to_str() else {
                return false;
            };
            let Some((stem, pid)) = name.rsplit_once(".tmp-") else {
                return false;
            };
            let pid_dead = pid
                .parse::<u32>()
                .is_ok_and(|pid| pid != std::process::id() && !process_alive(pid));
            stem.strip_prefix('.')
                .is_some_and(|n| n.starts_with(prefix) && !n.is_empty())
                && pid_dead
                && e.file_type().is_ok_and(|t| t.is_file())
        })
        .map(|e| e.path())
        .collect();
    found.sort();
    found
}

/// Removes the temporaries of `target` left by dead processes (a writer killed outright):
/// the next writer of the same file cleans up after the last.
fn remove_stale_temporaries(target: &Path) {
    let Some(name) = target.file_name().and_then(|n| n.to_str()) else {
        return;
    };
    let dir = target.parent().unwrap_or(Path::new(""));
    let exact = format!(".{name}.tmp-");
    for p in stale_temporaries(dir, name) {
        let own = p
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(&exact));
        if own {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Whether process `pid` exists (a PID reused by another process counts as alive: its
/// temporaries are then kept, never wrongly removed).
#[cfg(not(unix))]
fn process_alive(_pid: u32) -> bool {
    true
}

/// Whether process `pid` exists (a PID reused by another process counts as alive: its
/// temporaries are then kept, never wrongly removed).
#[cfg(unix)]
fn process_alive(pid: u32) -> bool {
    // 0 and 1 are never a writer of ours; kill(0, ..) would address the process group.
    let Ok(pid) = i32::try_from(pid) else {
        return false;
    };
    if pid <= 1 {
        return true;
    }
    // SAFETY: kill with signal 0 sends nothing; it only checks that the process exists
    // (and may be signalled). It reads no memory of ours.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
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
