//! `pofvol verify`: every brick of a store decoded and its checksum checked.

use super::stale_temporaries::warn_of_stale_temporaries;
use crate::out::say;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol_bricks::{SourceRecord, Store};
use std::path::PathBuf;

/// `pofvol verify`.
#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// The store.
    pub store: PathBuf,
}

/// `pofvol verify`.
pub fn verify(a: VerifyArgs) -> Result<()> {
    let store = Store::open(&a.store)?;
    warn_of_stale_temporaries(&a.store);
    let bad = store.verify();
    // The source record and the orientation: read as `info` and `--view` read them.
    SourceRecord::read(&a.store, store.header())?;
    pofvol::orientation::recorded(&a.store)?;
    if bad.is_empty() {
        say!(
            "{}: all {} bricks verified",
            a.store.display(),
            store.grid().len()
        )?;
        return Ok(());
    }
    eprintln!("pofvol: {}", bad[0]);
    Err(Error::new(
        a.store.display(),
        format!(
            "{} of {} bricks are corrupt (the first is shown above)",
            bad.len(),
            store.grid().len()
        ),
    ))
}
