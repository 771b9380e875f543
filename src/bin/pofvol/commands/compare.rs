//! `pofvol compare`.

use crate::out::say;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::image::{compare as diff, Image};
use std::path::PathBuf;

/// `pofvol compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// First image (PNG or PFM).
    pub a: PathBuf,
    /// Second image (PNG or PFM).
    pub b: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `pofvol compare`.
pub fn compare(a: CompareArgs) -> Result<()> {
    let x = Image::read(&a.a)?;
    let y = Image::read(&a.b)?;
    let c = diff(&x, &y)
        .map_err(|m| Error::new(format!("{} vs {}", a.a.display(), a.b.display()), m))?;
    if a.json {
        say!("{}", serde_json::to_string_pretty(&c).expect("JSON"))?;
    } else {
        say!(
            "rmse {:.6}  psnr {:.2} dB  max_abs {:.6}  pixels_off {} of {}",
            c.rmse,
            c.psnr,
            c.max_abs,
            c.pixels_off,
            c.pixels
        )?;
    }
    Ok(())
}
