//! `pofvol pyramid`: a store rewritten with its levels.

use super::convert::parse_levels;
use crate::commands::util::progress_bar;
use crate::out::say;
use clap::Args;
use pofvol::error::Result;
use pofvol_bricks::Store;
use std::path::PathBuf;

/// `pofvol pyramid`.
#[derive(Args, Debug)]
pub struct PyramidArgs {
    /// The store (rewritten in place, atomically).
    pub store: PathBuf,
    /// Resolution levels beside level 0: auto (halve until one brick holds a level) or N.
    #[arg(long, default_value = "auto")]
    pub levels: String,
    /// zstd compression level (1–22) of the new levels.
    #[arg(long, default_value_t = 3)]
    pub level: i32,
}

/// `pofvol pyramid`: the store rewritten with its levels, level 0's payloads kept.
pub fn pyramid(a: PyramidArgs) -> Result<()> {
    let levels = parse_levels(&a.levels)?;
    let dims = Store::open(&a.store)?.header().dims;
    let bar = progress_bar(dims[2], "pyramid");
    let report =
        pofvol_bricks::add_levels(&a.store, levels, a.level, &|done, _| bar.set_position(done))?;
    bar.finish_and_clear();
    let l0 = report.level_payload_bytes[0].max(1) as f64;
    let above: u64 = report.level_payload_bytes[1..].iter().sum();
    say!(
        "{}: {} levels, {:.1} MB of levels above 0 ({:.1}% of level 0)",
        a.store.display(),
        report.header.levels,
        above as f64 / 1e6,
        100.0 * above as f64 / l0
    )?;
    Ok(())
}
