//! Small pieces the commands share: progress bars, output checks, flag parsing.

use crate::out::say;
use indicatif::{ProgressBar, ProgressStyle};
use pofvol::error::{Error, Result};
use std::path::Path;

/// A progress bar on stderr, drawn only when stderr is a terminal.
pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} ({eta} left)")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// Checks that `path` can be written: its folder exists.
pub fn check_output(flag: &str, path: &Path) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(d) = dir {
        if !d.is_dir() {
            return Err(Error::new(
                path.display(),
                format!("{flag}: folder {} does not exist", d.display()),
            ));
        }
    }
    if path.is_dir() {
        return Err(Error::new(path.display(), format!("{flag}: is a folder")));
    }
    Ok(())
}

/// Parses `WxH` (both ≥ 1, at most 16384).
pub fn parse_size(flag: &str, s: &str) -> Result<(usize, usize)> {
    let bad = || Error::new(flag, format!("'{s}' is not WxH with W, H in 1..=16384"));
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// Runs `f` in a rayon pool of `n` threads.
pub fn in_pool<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> Result<T> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| Error::new("--threads", e.to_string()))?;
    Ok(pool.install(f))
}

/// Writes a JSON value atomically to `path`, or to stdout when `path` is `-`.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(value).expect("JSON values serialise");
    if path == Path::new("-") {
        say!("{text}")?;
        return Ok(());
    }
    pofvol_bricks::atomic::write_atomic(path, |w| writeln!(w, "{text}"))?;
    Ok(())
}
