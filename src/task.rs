//! Work a message advises a user to have done (compute the POFs, look at the histogram), by
//! what it is: a front end says it in its own terms (the binary as its command), so the
//! library names no command.

use std::fmt;
use std::path::PathBuf;

/// A computation or a look a message advises.
#[derive(Clone, Debug, PartialEq)]
pub enum Task {
    /// Computing the POFs (and classified levels) of `store` for the TF family `tf`.
    Pofs {
        /// The store.
        store: PathBuf,
        /// The TF family's file.
        tf: PathBuf,
    },
    /// Computing again the POFs of the file the message is about (its store and TF).
    PofsAgain,
    /// Building more levels of the store the message is about.
    Levels,
    /// The value histogram of `store`, to place a TF by.
    Histogram {
        /// The store.
        store: PathBuf,
    },
}

impl Task {
    /// The task as the library says it.
    pub fn name(&self) -> String {
        match self {
            Task::Pofs { store, tf } => format!(
                "the POF precompute of {} for {}",
                store.display(),
                tf.display()
            ),
            Task::PofsAgain => "the POF precompute".to_string(),
            Task::Levels => "the pyramid build".to_string(),
            Task::Histogram { store } => format!("the value histogram of {}", store.display()),
        }
    }
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}
