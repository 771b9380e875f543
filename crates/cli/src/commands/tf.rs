//! `pofvol tf convert IN OUT`: a ParaView colour-map preset (or a pofvol TF) written in
//! the project's TF format; `pofvol tf suggest STORE -o TF`: a starting TF placed on a
//! store's values; and `--range LO HI`, the flag every `--tf` reader shares.

use super::output_guard::{Kind, Plan};
use crate::out::say;
use clap::{Args, Subcommand};
use pofvol::error::{Error, Result};
use pofvol::tf::{starting_family, TfFamily};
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
    /// Write a starting TF for a store: a surface band and a dense part at the two
    /// thresholds that best split its value histogram (Otsu), to render at once and edit.
    Suggest(TfSuggestArgs),
}

/// `pofvol tf suggest`.
#[derive(Args, Debug)]
pub struct TfSuggestArgs {
    /// The store to place the TF on.
    pub store: PathBuf,
    /// The pofvol TF file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

/// Bins of the histogram the thresholds are chosen on.
const SUGGEST_BINS: usize = 256;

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
        TfCommand::Suggest(c) => {
            Plan::new(c.force)
                .input("STORE", &c.store)
                .output("-o", &c.output, Kind::Tf)
                .check()?;
            let store = pofvol_bricks::Store::open(&c.store)?;
            let h = pofvol::histogram::Histogram::of_store(&store, SUGGEST_BINS)?;
            let (tf, t1, t2) = starting_family(&h, &c.store.display().to_string())?;
            let text = tf.to_json();
            pofvol_bricks::atomic::write_atomic(&c.output, |w| writeln!(w, "{text}"))?;
            say!(
                "{}: surface from {t1:.4} to {t2:.4}, dense from {t2:.4} (the values {} .. {}); \
                 --k 0,1 shows the dense part alone; edit the points to taste (docs/GUIDE.md)",
                c.output.display(),
                h.lo,
                h.hi
            )?;
            Ok(())
        }
    }
}
