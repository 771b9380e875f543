//! `pofvol compare`.

use crate::out::say;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::image::{compare as diff, Image};
use serde_json::json;
use std::path::PathBuf;

/// `pofvol compare`: RMSE, PSNR (peak 1.0; "inf" for identical images), the largest
/// channel difference, and the pixels with any channel off by more than 1/255 (one 8-bit
/// level).
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// First image (PNG or PFM).
    pub a: PathBuf,
    /// Second image (PNG or PFM).
    pub b: PathBuf,
    /// Print one JSON object: rmse, psnr (a number, or the string "inf" for identical
    /// images: JSON has no infinity), max_abs, pixels_off, pixels_off_threshold (1/255),
    /// pixels.
    #[arg(long)]
    pub json: bool,
}

/// `pofvol compare`.
pub fn compare(a: CompareArgs) -> Result<()> {
    let x = Image::read(&a.a)?;
    let y = Image::read(&a.b)?;
    let c = diff(&x, &y)
        .map_err(|m| Error::new(format!("{} vs {}", a.a.display(), a.b.display()), m))?;
    // Identical images have an infinite PSNR; the library's capped figure is for plots.
    let identical = c.rmse == 0.0;
    if a.json {
        let psnr = if identical {
            json!("inf")
        } else {
            json!(c.psnr)
        };
        let v = json!({
            "rmse": c.rmse,
            "psnr": psnr,
            "max_abs": c.max_abs,
            "pixels_off": c.pixels_off,
            "pixels_off_threshold": 1.0 / 255.0,
            "pixels": c.pixels,
        });
        say!("{}", serde_json::to_string_pretty(&v).expect("JSON"))?;
    } else {
        let psnr = if identical {
            "inf".to_string()
        } else {
            format!("{:.2}", c.psnr)
        };
        say!(
            "rmse {:.6}  psnr {psnr} dB  max_abs {:.6}  pixels_off {} of {} (a channel off by more than 1/255)",
            c.rmse,
            c.max_abs,
            c.pixels_off,
            c.pixels
        )?;
    }
    Ok(())
}
