//! The one error type of the store: what went wrong, and with which file.

use crate::setting::StoreSetting;
use crate::wording::Wording;
use std::fmt;
use std::path::{Path, PathBuf};

/// An error from reading, writing or validating a store or a source volume.
///
/// Its `Display` is one line: the file, then the fault, so that the CLI can print it as is.
#[derive(Debug)]
pub struct StoreError {
    /// The file the fault is in (the store, the source volume, or an output).
    pub path: PathBuf,
    /// The setting at fault, if one is (said before `message`, which then reads on from it).
    pub setting: Option<StoreSetting>,
    /// What is wrong, in words a user can act on (the settings it advises said by whoever
    /// prints it).
    pub message: Wording<StoreSetting>,
}

impl StoreError {
    /// Makes an error about `path`.
    pub fn new(path: impl AsRef<Path>, message: impl Into<Wording<StoreSetting>>) -> StoreError {
        StoreError {
            path: path.as_ref().to_path_buf(),
            setting: None,
            message: message.into(),
        }
    }

    /// Makes an error about `path` caused by `setting`: `message` reads on from the
    /// setting's name ("dims 1x2x3 disagree with the header's …").
    pub fn setting(
        path: impl AsRef<Path>,
        setting: StoreSetting,
        message: impl Into<Wording<StoreSetting>>,
    ) -> StoreError {
        StoreError {
            setting: Some(setting),
            ..StoreError::new(path, message)
        }
    }

    /// The error's line with each setting said by `name` (a front end's own term for it).
    pub fn line(&self, name: impl Fn(StoreSetting) -> String) -> String {
        let message = self.message.say(|s| name(*s));
        match self.setting {
            Some(s) => format!("{}: {} {message}", self.path.display(), name(s)),
            None => format!("{}: {message}", self.path.display()),
        }
    }

    /// Makes an error about `path` from an I/O error, with what was being done.
    pub fn io(path: impl AsRef<Path>, doing: &str, err: std::io::Error) -> StoreError {
        StoreError::new(path, format!("{doing}: {err}"))
    }
}

impl fmt::Display for StoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.line(|s| s.name().to_string()))
    }
}

impl std::error::Error for StoreError {}

/// Result of store operations.
pub type Result<T> = std::result::Result<T, StoreError>;
