//! Whether this process is one of several launched by `mpirun` (builds with the `mpi`
//! feature), and what the commands need to run as one of them: the transport of the
//! library's rounds, and how an error ends the job (printed once, by rank 0, exit 2 on
//! every rank, no rank left waiting).

use pofvol::distributed::exchange::{round, RoundError, Transport};
use pofvol::error::Error;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

/// Where every rank runs (rank 0 only), gathered once MPI is started.
static PLACES: OnceLock<Vec<crate::peers::Place>> = OnceLock::new();
/// The transport, once MPI is started.
static TRANSPORT: OnceLock<Box<dyn Transport + Send + Sync>> = OnceLock::new();
/// Whether the error being returned is already known to every rank (it came out of a
/// round), or the command has done its last round: then no rank waits for another.
static SETTLED: AtomicBool = AtomicBool::new(false);

/// The ranks' transport, when launched by `mpirun` (None: one process, as without MPI).
pub fn transport() -> Option<&'static (dyn Transport + Sync)> {
    TRANSPORT.get().map(|t| &**t as &(dyn Transport + Sync))
}

/// Whether this process writes outputs and prints: rank 0, or the only process.
pub fn is_root() -> bool {
    transport().is_none_or(|t| t.rank() == 0)
}

/// A round's error as the command returns it: every rank has it, so none waits for more.
pub fn settled(e: RoundError) -> Error {
    SETTLED.store(true, Ordering::SeqCst);
    e.line()
}

/// Marks the command's last round done: a later error (rank 0 writing its outputs) ends
/// only this rank.
pub fn rounds_done() {
    SETTLED.store(true, Ordering::SeqCst);
}

/// How a failed command ends on this rank: the line to print (rank 0 only, None on the
/// others). An error the other ranks do not know yet is first handed to them in a round
/// (the one they are in, or wait at next), so all stop together.
pub fn ending(e: Error) -> Option<Error> {
    let Some(t) = transport() else {
        return Some(e);
    };
    let e = crate::setting_flags::named(e);
    let e = if SETTLED.load(Ordering::SeqCst) {
        e
    } else {
        match round(t, Err(e), |_| Ok(Vec::new())) {
            Err(agreed) => agreed.line(),
            Ok(_) => Error::msg("internal error: a failed round passed"),
        }
    };
    (t.rank() == 0).then_some(e)
}

/// This process's rank and the job's size as an MPI launcher set them in the environment
/// (Open MPI, MPICH's Hydra, PMIx), before MPI starts; None when not launched by one.
pub fn launched() -> Option<(usize, usize)> {
    let var = |names: &[&str]| {
        names
            .iter()
            .find_map(|v| std::env::var(v).ok()?.parse::<usize>().ok())
    };
    let rank = var(&["OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"])?;
    let size = var(&["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]).unwrap_or(1);
    Some((rank, size))
}

/// Whether this process prints errors found before MPI starts (bad flags, every rank
/// alike): rank 0, or the only process.
pub fn prints_early() -> bool {
    launched().is_none_or(|(rank, _)| rank == 0)
}

/// Starts MPI when this process was launched by an MPI launcher (its environment says so)
/// and the build has MPI; MPI ends when the guard is dropped.
pub fn start() -> Result<Option<Guard>, Error> {
    let Some((_, size)) = launched() else {
        return Ok(None);
    };
    #[cfg(feature = "mpi")]
    {
        let _ = size;
        let (universe, t) = crate::mpi_transport::start()
            .ok_or_else(|| Error::new("mpirun", "MPI did not start"))?;
        let _ = TRANSPORT.set(Box::new(t));
        record_places();
        Ok(Some(Guard(Box::new(universe))))
    }
    #[cfg(not(feature = "mpi"))]
    {
        if size > 1 {
            return Err(Error::new(
                "mpirun",
                format!(
                    "{size} ranks, but this pofvol is built without MPI \
                     (cargo build --release --features mpi)"
                ),
            ));
        }
        Ok(None)
    }
}

/// Gathers every rank's place (host, pid) on rank 0: what it looks at when the job is ended.
#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
fn record_places() {
    let Some(t) = transport() else { return };
    let all = t.gather(&crate::peers::here());
    if t.rank() == 0 {
        if let Some(places) = crate::peers::decode(&all) {
            let _ = PLACES.set(places);
        }
    }
}

/// How this rank ends on a terminating signal (the launcher's, when a rank died, or the
/// user's), once its temporaries are removed: the exit status, or None for 128 + signal.
///
/// Rank 0 looks for a peer of its host whose process is gone: when one is, the job ends
/// because it died, and rank 0 prints one line naming it and exits 2 (peers on other hosts
/// it cannot look at: it says so, and exits as for the signal). The other ranks wait
/// a moment before they exit (the launcher kills them a second after its SIGTERM anyway),
/// so that rank 0, signalled at the same time, does not see a living peer just leaving.
pub fn ending_by_signal() -> Option<i32> {
    let t = transport()?;
    if t.rank() != 0 {
        std::thread::sleep(std::time::Duration::from_millis(500));
        return None;
    }
    let places = PLACES.get()?;
    let survey = crate::peers::survey(places, crate::peers::alive);
    match survey.line(places) {
        Some(line) => {
            print_line(&format!("pofvol: {line}"));
            Some(2)
        }
        None if !survey.unseen_hosts.is_empty() => {
            // A user's signal or a death elsewhere: which, this host cannot tell.
            print_line(&format!(
                "pofvol: mpirun: the job was ended; no rank on this host died (ranks on {} \
                 cannot be seen from here)",
                survey.unseen_hosts.join(", ")
            ));
            None
        }
        None => None,
    }
}

/// Prints `line` and its newline on stderr in one write: under mpirun, stderr reaches the
/// terminal through the launcher, which may print its own report between two writes of a
/// line (seen in tests/mpi.sh: `eprintln!` writes a formatted line in pieces).
pub fn print_line(line: &str) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{line}\n").as_bytes());
}

/// Holds MPI open (`start`).
pub struct Guard(#[allow(dead_code)] Box<dyn std::any::Any>);
