//! The one error path: every failure a user can cause ends as an `Error`, printed as one
//! line and exit status 2. Exit status 1 is left to internal bugs (panics).

use std::fmt;

/// A failure caused by input: a file, a flag, a value. Its `Display` is the whole message:
/// the file or flag first, then what is wrong.
#[derive(Debug)]
pub struct Error {
    message: String,
    /// Whether this is standard output closed by its reader (`pofvol info | head`): a
    /// normal end for a command whose output nobody reads any more, not a failure.
    stdout_closed: bool,
}

impl Error {
    /// An error about `subject` (a file path or a flag such as `--theta`).
    pub fn new(subject: impl fmt::Display, message: impl fmt::Display) -> Error {
        Error {
            message: format!("{subject}: {message}"),
            stdout_closed: false,
        }
    }

    /// An error whose message already names its subject.
    pub fn msg(message: impl Into<String>) -> Error {
        Error {
            message: message.into(),
            stdout_closed: false,
        }
    }

    /// Standard output was closed by its reader (EPIPE): the command stops, and the
    /// process ends quietly with exit status 0.
    pub fn stdout_closed() -> Error {
        Error {
            message: "stdout: closed by its reader".into(),
            stdout_closed: true,
        }
    }

    /// Whether this is [`Error::stdout_closed`].
    pub fn is_stdout_closed(&self) -> bool {
        self.stdout_closed
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

impl From<pofvol_bricks::StoreError> for Error {
    fn from(e: pofvol_bricks::StoreError) -> Error {
        Error::msg(e.to_string())
    }
}

/// Result of pofvol operations.
pub type Result<T> = std::result::Result<T, Error>;
