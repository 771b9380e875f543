//! The one error path: every failure a user can cause ends as an `Error`, printed as one
//! line and exit status 2. Exit status 1 is left to internal bugs (panics).

use crate::setting::Setting;
use crate::task::Task;
use pofvol_bricks::Wording;
use std::fmt;

/// What a message names that a front end says in its own terms: a setting, or a task it
/// advises.
#[derive(Clone, Debug, PartialEq)]
pub enum Term {
    /// A setting ("give the dims …").
    Setting(Setting),
    /// Work to have done ("run the POF precompute …").
    Task(Task),
}

impl From<Setting> for Term {
    fn from(s: Setting) -> Term {
        Term::Setting(s)
    }
}

impl From<Task> for Term {
    fn from(t: Task) -> Term {
        Term::Task(t)
    }
}

/// How a front end says a message's terms.
pub trait Vocabulary {
    /// The setting `s` (the binary: its flag).
    fn setting(&self, s: Setting) -> String;
    /// The task `t` (the binary: its command).
    fn task(&self, t: &Task) -> String;

    /// The term `t`.
    fn term(&self, t: &Term) -> String {
        match t {
            Term::Setting(s) => self.setting(*s),
            Term::Task(t) => self.task(t),
        }
    }
}

/// The library's own words: each term by its name.
pub struct OwnNames;

impl Vocabulary for OwnNames {
    fn setting(&self, s: Setting) -> String {
        s.name().to_string()
    }

    fn task(&self, t: &Task) -> String {
        t.name()
    }
}

/// One line for a user: what it is about (a file, or a [`Setting`] with the value given),
/// then what is wrong, and what to do where the line advises it. Settings and tasks are
/// kept as [`Term`]s, not as text, so a front end says them in its own terms
/// ([`Message::line`]); `Display` says them as the library names them.
#[derive(Clone, Debug)]
pub struct Message {
    /// A file or a place ("rank 1"), said first.
    place: Option<String>,
    /// The setting at fault, and the value it was given where the line quotes it.
    setting: Option<(Setting, Option<String>)>,
    /// What is wrong (and what to do).
    detail: Wording<Term>,
}

impl Message {
    /// A line about `place` (a file path, or a thing such as "stdout").
    pub fn new(place: impl fmt::Display, detail: impl Into<Wording<Term>>) -> Message {
        Message {
            place: Some(place.to_string()),
            setting: None,
            detail: detail.into(),
        }
    }

    /// A line that already says what it is about.
    pub fn text(detail: impl Into<Wording<Term>>) -> Message {
        Message {
            place: None,
            setting: None,
            detail: detail.into(),
        }
    }

    /// A line about `setting`.
    pub fn setting(setting: Setting, detail: impl Into<Wording<Term>>) -> Message {
        Message {
            place: None,
            setting: Some((setting, None)),
            detail: detail.into(),
        }
    }

    /// A line about `place` (a file) caused by `setting`: `detail` reads on from the
    /// setting's name ("FILE: range 1 0: need …").
    pub fn setting_in(
        place: impl fmt::Display,
        setting: Setting,
        detail: impl Into<Wording<Term>>,
    ) -> Message {
        Message {
            place: Some(place.to_string()),
            setting: Some((setting, None)),
            detail: detail.into(),
        }
    }

    /// A line about `setting` given `value` ("cull pof: …").
    pub fn setting_value(
        setting: Setting,
        value: impl fmt::Display,
        detail: impl Into<Wording<Term>>,
    ) -> Message {
        Message {
            place: None,
            setting: Some((setting, Some(value.to_string()))),
            detail: detail.into(),
        }
    }

    /// The setting the line is about, if any.
    pub fn setting_at_fault(&self) -> Option<Setting> {
        self.setting.as_ref().map(|s| s.0)
    }

    /// The line, with the setting said by `name`: `SETTING: DETAIL` (`SETTING VALUE: DETAIL`
    /// with a value), or, after a file, `FILE: SETTING DETAIL` (the detail reads on from the
    /// setting).
    pub fn line(&self, words: &impl Vocabulary) -> String {
        self.worded().say(|t| words.term(t))
    }

    /// The whole line as a wording, its setting and tasks still terms (to go on with, as
    /// a warning that quotes an error and adds its fix).
    pub fn worded(&self) -> Wording<Term> {
        let place = match &self.place {
            Some(p) => Wording::from(format!("{p}: ")),
            None => Wording::from(""),
        };
        let named = match &self.setting {
            None => place,
            Some((s, v)) => {
                let named = place.term(*s);
                let named = match v {
                    Some(v) => named.text(format!(" {v}")),
                    None => named,
                };
                named.text(if self.place.is_some() { " " } else { ": " })
            }
        };
        named.then(self.detail.clone())
    }
}

impl fmt::Display for Message {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.line(&OwnNames))
    }
}

/// A failure caused by input: a file, a setting, a value. Its [`Message`] is the whole
/// line: the file or setting first, then what is wrong.
#[derive(Debug)]
pub struct Error {
    message: Message,
    /// Whether this is standard output closed by its reader (`pofvol info | head`): a
    /// normal end for a command whose output nobody reads any more, not a failure.
    stdout_closed: bool,
}

impl Error {
    /// An error about `subject` (a file path, or a thing such as "stdout").
    pub fn new(subject: impl fmt::Display, message: impl Into<Wording<Term>>) -> Error {
        Message::new(subject, message).into()
    }

    /// An error whose message already names its subject.
    pub fn msg(message: impl Into<Wording<Term>>) -> Error {
        Message::text(message).into()
    }

    /// An error caused by `setting`.
    pub fn setting(setting: Setting, message: impl Into<Wording<Term>>) -> Error {
        Message::setting(setting, message).into()
    }

    /// An error about `place` (a file) caused by `setting` ([`Message::setting_in`]).
    pub fn setting_in(
        place: impl fmt::Display,
        setting: Setting,
        message: impl Into<Wording<Term>>,
    ) -> Error {
        Message::setting_in(place, setting, message).into()
    }

    /// An error caused by `setting` given `value` ("cull pof: …").
    pub fn setting_value(
        setting: Setting,
        value: impl fmt::Display,
        message: impl Into<Wording<Term>>,
    ) -> Error {
        Message::setting_value(setting, value, message).into()
    }

    /// Standard output was closed by its reader (EPIPE): the command stops, and the
    /// process ends quietly with exit status 0.
    pub fn stdout_closed() -> Error {
        Error {
            message: Message::text("stdout: closed by its reader"),
            stdout_closed: true,
        }
    }

    /// Whether this is [`Error::stdout_closed`].
    pub fn is_stdout_closed(&self) -> bool {
        self.stdout_closed
    }

    /// The error's line.
    pub fn message(&self) -> &Message {
        &self.message
    }

    /// This error with its terms said in `words` (a front end's) and kept as text from
    /// here on.
    pub fn named(self, words: &impl Vocabulary) -> Error {
        Error {
            message: Message::text(self.message.line(words)),
            ..self
        }
    }
}

impl From<Message> for Error {
    fn from(message: Message) -> Error {
        Error {
            message,
            stdout_closed: false,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.message.fmt(f)
    }
}

impl std::error::Error for Error {}

impl From<pofvol_bricks::StoreError> for Error {
    fn from(e: pofvol_bricks::StoreError) -> Error {
        Message {
            place: Some(e.path.display().to_string()),
            setting: e.setting.map(|s| (Setting::Store(s), None)),
            detail: e.message.map(|s| Term::Setting(Setting::Store(s))),
        }
        .into()
    }
}

/// Result of pofvol operations.
pub type Result<T> = std::result::Result<T, Error>;
