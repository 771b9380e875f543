//! Standard output that cannot panic: `println!` panics on a closed pipe
//! (`pofvol info STORE | head -0`) or a full disk (`> /dev/full`). Writes here return an
//! error instead, which `main` turns into exit 2 and one line.

use pofvol::error::{Error, Result};
use std::io::Write;

/// Writes `text` and a newline to stdout and flushes it; a failed write is an error naming
/// stdout ("Broken pipe", "No space left on device").
pub fn line(text: impl std::fmt::Display) -> Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(o, "{text}")
        .and_then(|_| o.flush())
        .map_err(|e| Error::new("stdout", format!("cannot write: {e}")))
}

/// `println!` that returns a `Result` (see [`line`]).
macro_rules! say {
    ($($t:tt)*) => {
        $crate::out::line(format_args!($($t)*))
    };
}
pub(crate) use say;
