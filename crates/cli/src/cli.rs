//! The top of the command line: the subcommands, each with the arguments its module in
//! `commands/` owns, and the dispatch. The flags keep the project contract's spellings;
//! additions are marked `[pofvol]` in their help. docs/GUIDE.md is the user's reference.

use crate::commands::{compare, demo, pof, render, store, sweep, synth, tf, view};
use clap::{Parser, Subcommand};
use pofvol::Result;

/// Out-of-core volume rendering with plenoptic-opacity-function visibility culling.
///
/// A volume is converted once into a compressed brick store; its plenoptic opacity functions
/// (POFs) are precomputed once per transfer-function family; every frame then culls occluded
/// bricks from the POFs alone before a voxel is read.
#[derive(Parser, Debug)]
#[command(
    name = "pofvol",
    version,
    about,
    long_about = None,
    arg_required_else_help = true,
    after_help = "Start with `pofvol demo`. The TF format, camera conventions, units and every \
                  stats field: docs/GUIDE.md in the repository."
)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
// Parsed once per process: the size difference between variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Convert a raw / raw.gz / NRRD / NIfTI / OME-Zarr / TIFF / DICOM volume into a brick
    /// store, streaming.
    Convert(store::ConvertArgs),
    /// Print a store's dims, type, bricks, value range and compression (and its histogram).
    Info(store::InfoArgs),
    /// Write a store's voxels (or a region) back out as raw little-endian bytes.
    Export(store::ExportArgs),
    /// Check every brick's checksum and size; exit 2 naming the bad bricks.
    Verify(store::VerifyArgs),
    /// Write a deterministic CT-like head phantom of any size, raw or straight into a store.
    Synth(synth::SynthArgs),
    /// Add resolution levels (a pyramid) to a store, atomically.
    Pyramid(store::PyramidArgs),
    /// Precompute the plenoptic opacity functions of every non-empty brick.
    Pof(pof::PofArgs),
    /// Render one image (or N warm frames) of a store.
    Render(render::RenderArgs),
    /// Compare two images (PNG or PFM): RMSE, PSNR, max abs error, pixels off.
    Compare(compare::CompareArgs),
    /// Time against error: render a grid of settings from seeded views against --reference.
    Sweep(sweep::SweepArgs),
    /// Transfer functions: `tf convert IN OUT` writes a ParaView preset in pofvol's format.
    Tf(tf::TfArgs),
    /// Synthesise a small phantom, convert, precompute POFs and render it with culling.
    Demo(demo::DemoArgs),
    /// An interactive viewer in the browser: prints a local URL and serves until Ctrl-C.
    View(view::ViewArgs),
}

impl Command {
    /// Whether the command writes files (and so has temporaries to remove on a signal).
    fn writes(&self) -> bool {
        match self {
            Command::Convert(_)
            | Command::Export(_)
            | Command::Synth(_)
            | Command::Pyramid(_)
            | Command::Pof(_)
            | Command::Render(_)
            | Command::Sweep(_)
            | Command::Tf(_)
            | Command::Demo(_) => true,
            // The viewer writes no file: a saved PNG goes to the browser.
            Command::Info(_) | Command::Verify(_) | Command::Compare(_) | Command::View(_) => false,
        }
    }
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    if crate::cluster::transport().is_some()
        && !matches!(cli.command, Command::Render(_) | Command::Pof(_))
    {
        return Err(pofvol::error::Error::new(
            "mpirun",
            "only `render` and `pof` run across MPI ranks; run this command as one process",
        ));
    }
    if cli.command.writes() {
        crate::interrupt::remove_temporaries_on_signal()
            .map_err(|e| pofvol::error::Error::new("signals", format!("cannot be caught: {e}")))?;
    }
    // The library's errors name settings; from here on they name this binary's flags.
    let done = match cli.command {
        Command::Convert(a) => store::convert(a),
        Command::Info(a) => store::info(a),
        Command::Export(a) => store::export(a),
        Command::Verify(a) => store::verify(a),
        Command::Synth(a) => synth::synth(a),
        Command::Pyramid(a) => store::pyramid(a),
        Command::Pof(a) => pof::pof(a),
        Command::Render(a) => render::render(a),
        Command::Compare(a) => compare::compare(a),
        Command::Sweep(a) => sweep::sweep(a),
        Command::Demo(a) => demo::demo(a),
        Command::Tf(a) => tf::tf(a),
        Command::View(a) => view::view(a),
    };
    done.map_err(crate::setting_flags::named)
}
