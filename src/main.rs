//! The `pofvol` command line: parses flags and hands over to the library.

use clap::Parser;

fn main() {
    // A panic is a bug in pofvol, not bad input: say so and exit 1, never 2.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("pofvol: internal error (a bug, please report it): {info}");
        std::process::exit(1);
    }));
    let cli = pofvol::cli::Cli::parse();
    if let Err(e) = pofvol::cli::run(cli) {
        eprintln!("pofvol: {e}");
        std::process::exit(2);
    }
}
