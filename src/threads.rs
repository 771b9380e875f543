//! How many worker threads a computation runs on: the default (every core) and the bound,
//! written once for the renderer, `pof` and `sweep` alike.

use crate::error::{Error, Result};
use crate::setting::Setting;

/// The most worker threads a computation takes.
pub const MAX_THREADS: usize = 1024;

/// The default thread count: every core the process may use.
pub fn all_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `n` threads checked (1 ..= [`MAX_THREADS`]), or [`all_cores`] when `None`.
pub fn worker_threads(n: Option<usize>) -> Result<usize> {
    match n {
        Some(0) => Err(Error::setting(Setting::Threads, "must be at least 1")),
        Some(n) if n > MAX_THREADS => Err(Error::setting(
            Setting::Threads,
            format!("at most {MAX_THREADS}"),
        )),
        Some(n) => Ok(n),
        None => Ok(all_cores()),
    }
}
