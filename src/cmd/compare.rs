//! `pofvol compare`.

use crate::cli::CompareArgs;
use crate::error::{Error, Result};
use crate::image::{compare as diff, Image};

/// `pofvol compare`.
pub fn compare(a: CompareArgs) -> Result<()> {
    let x = Image::read(&a.a)?;
    let y = Image::read(&a.b)?;
    let c = diff(&x, &y)
        .map_err(|m| Error::new(format!("{} vs {}", a.a.display(), a.b.display()), m))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&c).expect("JSON"));
    } else {
        println!(
            "rmse {:.6}  psnr {:.2} dB  max_abs {:.6}  pixels_off {} of {}",
            c.rmse, c.psnr, c.max_abs, c.pixels_off, c.pixels
        );
    }
    Ok(())
}
