//! Ending the server: SIGINT (Ctrl-C), SIGTERM and SIGHUP exit 0. The viewer writes no
//! files, so there is nothing to clean up; the signals are blocked in every thread and
//! taken by one thread with `sigwait`, which is ordinary code (no handler, no
//! async-signal-safety limits).

use pofvol::error::{Error, Result};

/// Blocks the ending signals in this thread (and so in every thread it spawns from now
/// on) and starts the thread that exits 0 when one comes. Call before spawning threads.
pub fn exit_zero_on_signals() -> Result<()> {
    // SAFETY: `sigset_t` is plain data that `sigemptyset` initialises; the set and the
    // pointers passed are valid for the calls; a null old-mask pointer is allowed.
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, s);
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return Err(Error::new("view", "cannot block the ending signals"));
        }
        set
    };
    std::thread::Builder::new()
        .name("view-signals".into())
        .spawn(move || loop {
            let mut sig = 0;
            // SAFETY: `set` is an initialised signal set and `sig` a valid out-pointer.
            if unsafe { libc::sigwait(&set, &mut sig) } == 0 {
                std::process::exit(0);
            }
        })
        .map_err(|e| Error::new("view", format!("cannot start a thread: {e}")))?;
    Ok(())
}
