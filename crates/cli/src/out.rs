//! Standard output that cannot panic: `println!` panics on a closed pipe
//! (`pofvol info STORE | head`) or a full disk (`> /dev/full`). Writes here return an
//! error instead: a closed pipe is a normal end (`main` exits 0 quietly, as `cat` would
//! under SIGPIPE), any other fault exit 2 and one line.

use pofvol::error::{Error, Result};
use std::io::Write;

/// Writes `text` and a newline to stdout and flushes it; a failed write is an error naming
/// stdout ("No space left on device"), or [`Error::stdout_closed`] when the reader has gone.
pub fn line(text: impl std::fmt::Display) -> Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(o, "{text}")
        .and_then(|_| o.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => Error::stdout_closed(),
            _ => Error::new("stdout", format!("cannot write: {e}")),
        })
}

/// `println!` that returns a `Result` (see [`line`]).
macro_rules! say {
    ($($t:tt)*) => {
        $crate::out::line(format_args!($($t)*))
    };
}
pub(crate) use say;
