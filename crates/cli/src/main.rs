//! The `pofvol` command line: parses flags and hands over to the library. The CLI is
//! private to this binary: `cli.rs` (the subcommands), `commands/` (one file per command,
//! each owning its arguments), `values.rs` (the enumeration flags).

// The "[pofvol]" that marks an addition in `--help` is text, not a rustdoc link.
#![allow(rustdoc::broken_intra_doc_links)]

mod clap_error;
mod cli;
mod cluster;
mod commands;
mod interrupt;
#[cfg(feature = "mpi")]
mod mpi_transport;
mod out;
mod peers;
mod setting_flags;
mod values;

use clap::Parser;

fn main() {
    // A panic is a bug in pofvol, not bad input: say so and exit 1, never 2.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("pofvol: internal error (a bug, please report it): {info}");
        std::process::exit(1);
    }));
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version: print and exit 0
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // `pofvol` alone: the command list, on stderr, and exit 2 (nothing was done).
            let _ = e.print();
            std::process::exit(2);
        }
        Err(e) => {
            if cluster::prints_early() {
                eprintln!("pofvol: {}", clap_error::brief(&e.render().to_string()));
            }
            std::process::exit(2);
        }
    };
    // Under mpirun: MPI started after the flags parsed (a bad flag fails on every rank
    // alike, before any rank waits for another).
    let mpi = match cluster::start() {
        Ok(mpi) => mpi,
        Err(e) => {
            if cluster::prints_early() {
                eprintln!("pofvol: {e}");
            }
            std::process::exit(2);
        }
    };
    if let Err(e) = cli::run(cli) {
        if e.is_stdout_closed() && cluster::transport().is_none() {
            // `pofvol info STORE | head`: the reader has what it wanted.
            std::process::exit(0);
        }
        // Rank 0 prints before MPI ends: once a rank has left MPI and exited 2, mpirun may
        // end the job (SIGTERM) at any moment, and the line must be out by then.
        if let Some(line) = cluster::ending(e) {
            cluster::print_line(&format!("pofvol: {line}"));
        }
        drop(mpi);
        std::process::exit(2);
    }
    drop(mpi);
}
