//! `pofvol tf convert IN OUT`: a ParaView colour-map preset (or a pofvol TF) written in
//! the project's TF format, and `--range LO HI`, the flag every `--tf` reader shares.

use super::output_guard::{Kind, Plan};
use clap::{Args, Subcommand};
use pofvol::error::{Error, Result};
use pofvol::tf::TfFamily;
use std::path::PathBuf;

/// `pofvol tf`.
#[derive(Args, Debug)]
pub struct TfArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: TfCommand,
}

/// The `tf` subcommands.
#[derive(Subcommand, Debug)]
pub enum TfCommand {
    /// Write a TF (a ParaView JSON or XML preset, or a pofvol TF) in pofvol's TF format.
    Convert(TfConvertArgs),
}

/// `pofvol tf convert`.
#[derive(Args, Debug)]
pub struct TfConvertArgs {
    /// The TF or preset to read.
    pub input: PathBuf,
    /// The pofvol TF file to write.
    pub output: PathBuf,
    /// Map a preset's first..last colour position onto LO..HI (data values).
    #[arg(long, num_args = 2, value_names = ["LO", "HI"], allow_negative_numbers = true)]
    pub range: Option<Vec<f64>>,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

/// `--range LO HI` as a pair.
pub fn range_pair(range: &Option<Vec<f64>>) -> Option<(f64, f64)> {
    range.as_ref().map(|r| (r[0], r[1]))
}

/// `pofvol tf`.
pub fn tf(a: TfArgs) -> Result<()> {
    match a.command {
        TfCommand::Convert(c) => {
            Plan::new(c.force)
                .input("IN", &c.input)
                .output("OUT", &c.output, Kind::Tf)
                .check()?;
            let tf = TfFamily::load_with_range(&c.input, range_pair(&c.range))?;
            // What is written must read back as the same family.
            let text = tf.to_json();
            TfFamily::parse(&text).map_err(|m| Error::new(c.output.display(), m))?;
            pofvol_bricks::atomic::write_atomic(&c.output, |w| writeln!(w, "{text}"))?;
            Ok(())
        }
    }
}
