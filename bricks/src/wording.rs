//! A message's text with terms in it (a setting, a command to run) that whoever prints it
//! says in its own words: the library by the terms' names, the binary as its flags and
//! commands. So advice ("give the dims …") names no command line.

use std::fmt;

/// Text and terms `T`, in reading order.
#[derive(Clone, Debug, PartialEq)]
pub struct Wording<T> {
    parts: Vec<Part<T>>,
}

#[derive(Clone, Debug, PartialEq)]
enum Part<T> {
    Text(String),
    Term(T),
}

impl<T> Wording<T> {
    /// This wording followed by `text`.
    pub fn text(mut self, text: impl Into<String>) -> Wording<T> {
        self.parts.push(Part::Text(text.into()));
        self
    }

    /// This wording followed by the term `term`.
    pub fn term(mut self, term: impl Into<T>) -> Wording<T> {
        self.parts.push(Part::Term(term.into()));
        self
    }

    /// This wording followed by `more`.
    pub fn then(mut self, more: Wording<T>) -> Wording<T> {
        self.parts.extend(more.parts);
        self
    }

    /// The text, each term said by `name`.
    pub fn say(&self, name: impl Fn(&T) -> String) -> String {
        self.parts
            .iter()
            .map(|p| match p {
                Part::Text(t) => t.clone(),
                Part::Term(t) => name(t),
            })
            .collect()
    }

    /// The same wording with each term made a `U` (a wider vocabulary's).
    pub fn map<U>(self, f: impl Fn(T) -> U) -> Wording<U> {
        Wording {
            parts: self
                .parts
                .into_iter()
                .map(|p| match p {
                    Part::Text(t) => Part::Text(t),
                    Part::Term(t) => Part::Term(f(t)),
                })
                .collect(),
        }
    }
}

impl<T> From<String> for Wording<T> {
    fn from(text: String) -> Wording<T> {
        Wording {
            parts: vec![Part::Text(text)],
        }
    }
}

impl<T> From<&str> for Wording<T> {
    fn from(text: &str) -> Wording<T> {
        text.to_string().into()
    }
}

impl<T> From<&String> for Wording<T> {
    fn from(text: &String) -> Wording<T> {
        text.clone().into()
    }
}

impl<T> From<fmt::Arguments<'_>> for Wording<T> {
    fn from(text: fmt::Arguments<'_>) -> Wording<T> {
        text.to_string().into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_are_said_where_they_stand() {
        let w = Wording::<u8>::from("give ").term(3).text(" or not");
        assert_eq!(w.say(|t| format!("<{t}>")), "give <3> or not");
        assert_eq!(w.map(|t| t * 2).say(|t| t.to_string()), "give 6 or not");
    }
}
