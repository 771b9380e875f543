//! How the processes of a sort-last frame talk: one collective, the *round*. Every process
//! hands in its bytes or its error; process 0 sees them all and answers every process with
//! one reply, or with the first error (named by its process) — which every process then
//! returns, so that all stop together and none waits for a process that left.
//!
//! The transport is a trait: MPI in the command line, threads in the tests.

use crate::error::{Error, Result};

/// The two raw collectives a transport provides, over processes `0..size()`.
pub trait Transport {
    /// This process's number.
    fn rank(&self) -> usize;
    /// Number of processes.
    fn size(&self) -> usize;
    /// Every process's `mine`, on process 0 (in process order); empty elsewhere.
    fn gather(&self, mine: &[u8]) -> Vec<Vec<u8>>;
    /// Process 0's `root` bytes, on every process (others' `root` is ignored).
    fn broadcast(&self, root: &[u8]) -> Vec<u8>;
}

/// An error every process of a round returns: raised by `rank`, or by the reply.
#[derive(Debug)]
pub struct RoundError {
    /// The process whose error it is.
    pub rank: usize,
    /// Its error, as that process would print it.
    pub error: Error,
}

impl RoundError {
    /// The one line to print: the error, naming its process unless it is process 0.
    pub fn line(&self) -> Error {
        if self.rank == 0 {
            Error::msg(self.error.to_string())
        } else {
            Error::new(format_args!("rank {}", self.rank), self.error.to_string())
        }
    }
}

/// One round: every process's `mine` (or error) to process 0, which turns them into one
/// `reply` for all (process 0 sees them in process order); every process returns the
/// reply, or the first error of the lowest process (an error of `reply` counts as process
/// 0's).
pub fn round(
    t: &dyn Transport,
    mine: Result<Vec<u8>>,
    reply: impl FnOnce(Vec<Vec<u8>>) -> Result<Vec<u8>>,
) -> std::result::Result<Vec<u8>, RoundError> {
    let sent = match &mine {
        Ok(b) => [&[0u8][..], b].concat(),
        Err(e) => [&[1u8][..], e.to_string().as_bytes()].concat(),
    };
    let all = t.gather(&sent);
    let answer = if t.rank() == 0 {
        let first_error = all.iter().enumerate().find_map(|(r, b)| match b.first() {
            Some(0) => None,
            Some(_) => Some((r, String::from_utf8_lossy(&b[1..]).into_owned())),
            None => Some((r, "sent nothing".to_string())),
        });
        match first_error {
            Some((r, m)) => encode_error(r, &m),
            None => match reply(all.into_iter().map(|b| b[1..].to_vec()).collect()) {
                Ok(b) => [&[0u8][..], &b].concat(),
                Err(e) => encode_error(0, &e.to_string()),
            },
        }
    } else {
        Vec::new()
    };
    let got = t.broadcast(&answer);
    match got.first() {
        Some(0) => Ok(got[1..].to_vec()),
        Some(1) if got.len() >= 9 => Err(RoundError {
            rank: u64::from_le_bytes(got[1..9].try_into().unwrap()) as usize,
            error: Error::msg(String::from_utf8_lossy(&got[9..]).into_owned()),
        }),
        _ => Err(RoundError {
            rank: 0,
            error: Error::msg("malformed reply of process 0"),
        }),
    }
}

fn encode_error(rank: usize, message: &str) -> Vec<u8> {
    [&[1u8][..], &(rank as u64).to_le_bytes(), message.as_bytes()].concat()
}

/// A transport of one process: what a frame without MPI would use.
pub struct Alone;

impl Transport for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        vec![mine.to_vec()]
    }
    fn broadcast(&self, root: &[u8]) -> Vec<u8> {
        root.to_vec()
    }
}
