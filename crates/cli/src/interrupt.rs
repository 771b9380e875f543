//! SIGINT, SIGTERM and SIGHUP during a command that writes: its temporary files are removed
//! before the process exits, with 128 + the signal's number (130 for Ctrl-C), as shells do.
//! Without this, the default action would kill the process with its hidden temporaries
//! (`.NAME.tmp-PID`, up to the size of the output) left beside the outputs. Under mpirun,
//! rank 0 first says whether the job ends because a rank died (`cluster::ending_by_signal`).

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

/// Installs the handler: a thread that waits for one of the signals, removes the live
/// temporaries and exits. An error only if the signals cannot be caught.
pub fn remove_temporaries_on_signal() -> std::io::Result<()> {
    let mut signals = Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                pofvol_bricks::atomic::remove_live_temporaries();
                let status = crate::cluster::ending_by_signal().unwrap_or(128 + signal);
                std::process::exit(status);
            }
        })?;
    Ok(())
}
