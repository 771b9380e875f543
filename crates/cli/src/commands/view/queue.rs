//! The render queue: each client's newest request and nothing older (a newer request
//! replaces the waiting one, so the queue holds at most one per client and a moving camera
//! never builds a backlog), served round-robin over the clients so that several tabs share
//! the renderer fairly. A client that says when it has drawn a frame (`drawn`) is paced:
//! none of its requests is taken while [`MAX_UNDRAWN`] frames sent to it are not drawn (each
//! for up to [`DRAW_TIMEOUT`]), so frames never pile up in front of a page that draws slower
//! than the renderer renders, and the renderer leaves the page's cores alone meanwhile;
//! two in flight let the next frame render while the last one travels. The renderer sleeps
//! on a condition variable while nothing can be taken.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// How long a paced client's undrawn frame holds its next request back, at most (a page
/// that stopped drawing, a lost acknowledgement).
pub const DRAW_TIMEOUT: Duration = Duration::from_millis(500);

/// Frames a paced client may have undrawn before its next request waits.
pub const MAX_UNDRAWN: usize = 2;

/// A client's id, unique for the server's life.
pub type ClientId = u64;

/// Newest-per-client requests, served round-robin.
pub struct Queue<J> {
    state: Mutex<State<J>>,
    wake: Condvar,
}

struct State<J> {
    waiting: BTreeMap<ClientId, J>,
    /// The client served last: the next turn goes to the first waiting client after it.
    last: Option<ClientId>,
    /// Requests replaced before they were rendered.
    dropped: u64,
    /// The paced clients, each with when its undrawn frames were sent, oldest first.
    paced: HashMap<ClientId, VecDeque<Instant>>,
}

impl<J> Queue<J> {
    /// An empty queue.
    pub fn new() -> Queue<J> {
        Queue {
            state: Mutex::new(State {
                waiting: BTreeMap::new(),
                last: None,
                dropped: 0,
                paced: HashMap::new(),
            }),
            wake: Condvar::new(),
        }
    }

    /// Puts `job` as `client`'s request, replacing (dropping) the one it had waiting.
    pub fn push(&self, client: ClientId, job: J) {
        let mut s = self.state.lock().unwrap();
        if s.waiting.insert(client, job).is_some() {
            s.dropped += 1;
        }
        self.wake.notify_one();
    }

    /// Forgets `client`'s waiting request (it went away).
    pub fn forget(&self, client: ClientId) {
        let mut s = self.state.lock().unwrap();
        s.waiting.remove(&client);
        s.paced.remove(&client);
    }

    /// A frame went to `client`: if it is paced, it counts as undrawn until `drawn`.
    pub fn sent(&self, client: ClientId) {
        if let Some(undrawn) = self.state.lock().unwrap().paced.get_mut(&client) {
            // One whose notice never came stops counting.
            undrawn.retain(|t| t.elapsed() < DRAW_TIMEOUT);
            undrawn.push_back(Instant::now());
        }
    }

    /// `client` has drawn a frame sent to it (and is paced from now on).
    pub fn drawn(&self, client: ClientId) {
        self.state
            .lock()
            .unwrap()
            .paced
            .entry(client)
            .or_default()
            .pop_front();
        self.wake.notify_one();
    }

    /// Waits for a request and takes the next client's in turn, with the number of
    /// requests dropped so far.
    pub fn next(&self) -> (ClientId, J, u64) {
        let mut s = self.state.lock().unwrap();
        loop {
            if let Some(turn) = s.take_turn() {
                return turn;
            }
            s = match s.held_until_any() {
                // Requests wait behind undrawn frames: until the first may go.
                Some(t) => {
                    let wait = t.saturating_duration_since(Instant::now());
                    self.wake.wait_timeout(s, wait).unwrap().0
                }
                None => self.wake.wait(s).unwrap(),
            };
        }
    }

    /// The next client's request in turn if one can be taken now, without waiting.
    pub fn try_next(&self) -> Option<(ClientId, J, u64)> {
        self.state.lock().unwrap().take_turn()
    }
}

impl<J> State<J> {
    /// Until when `client`'s requests wait for its frames to be drawn, if they do: while
    /// [`MAX_UNDRAWN`] frames sent within [`DRAW_TIMEOUT`] are undrawn.
    fn held_until(&self, client: ClientId) -> Option<Instant> {
        let undrawn = self.paced.get(&client)?;
        let recent: Vec<&Instant> = undrawn
            .iter()
            .filter(|t| t.elapsed() < DRAW_TIMEOUT)
            .collect();
        let oldest = recent.len().checked_sub(MAX_UNDRAWN).map(|i| recent[i])?;
        Some(*oldest + DRAW_TIMEOUT)
    }

    /// Whether `client`'s requests wait for its frames to be drawn.
    fn held(&self, client: ClientId) -> bool {
        self.held_until(client).is_some()
    }

    /// When the first held request may go, if any is held.
    fn held_until_any(&self) -> Option<Instant> {
        self.waiting
            .keys()
            .filter_map(|&c| self.held_until(c))
            .min()
    }

    /// Takes the request of the first waiting client after the one served last that is not
    /// held.
    fn take_turn(&mut self) -> Option<(ClientId, J, u64)> {
        let after = self.last.map_or(0, |c| c + 1);
        let c = self
            .waiting
            .range(after..)
            .chain(self.waiting.range(..after))
            .map(|(&c, _)| c)
            .find(|&c| !self.held(c))?;
        let job = self.waiting.remove(&c).expect("the client waits");
        self.last = Some(c);
        Some((c, job, self.dropped))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_newer_request_replaces_the_waiting_one() {
        let q = Queue::new();
        q.push(1, "a");
        q.push(1, "b");
        assert_eq!(q.next(), (1, "b", 1));
    }

    #[test]
    fn clients_take_turns() {
        let q = Queue::new();
        q.push(1, "1a");
        q.push(2, "2a");
        q.push(3, "3a");
        assert_eq!(q.next().0, 1);
        // Client 1 asks again at once: 2 and 3 still go first.
        q.push(1, "1b");
        assert_eq!(q.next().0, 2);
        q.push(2, "2b");
        assert_eq!(q.next().0, 3);
        assert_eq!(q.next().1, "1b");
        assert_eq!(q.next().1, "2b");
    }

    #[test]
    fn the_renderer_sleeps_until_a_request_comes() {
        let q = std::sync::Arc::new(Queue::new());
        let q2 = q.clone();
        let t = std::thread::spawn(move || q2.next());
        std::thread::sleep(std::time::Duration::from_millis(50));
        assert!(!t.is_finished());
        q.push(7, 42);
        assert_eq!(t.join().unwrap(), (7, 42, 0));
        q.push(8, 1);
        q.forget(8);
        q.push(9, 2);
        assert_eq!(q.next().0, 9);
    }

    #[test]
    fn a_paced_client_waits_until_its_frame_is_drawn() {
        let q = Queue::new();
        q.drawn(1);
        for _ in 0..MAX_UNDRAWN {
            q.push(1, "a");
            assert_eq!(q.try_next().map(|t| t.1), Some("a"));
            q.sent(1);
        }
        q.push(1, "b");
        q.push(2, "x");
        // 1 is held behind its undrawn frames; 2 (not paced) goes.
        assert_eq!(q.try_next().map(|t| t.1), Some("x"));
        q.sent(2);
        assert_eq!(q.try_next(), None);
        q.drawn(1);
        assert_eq!(q.try_next().map(|t| t.1), Some("b"));
        // Notices that never come hold a request for DRAW_TIMEOUT only.
        q.sent(1);
        q.push(1, "c");
        let t = std::time::Instant::now();
        assert_eq!(q.next().1, "c");
        assert!(t.elapsed() >= DRAW_TIMEOUT / 2, "{:?}", t.elapsed());
    }

    #[test]
    fn try_next_takes_a_waiting_request_and_never_waits() {
        let q = Queue::new();
        assert_eq!(q.try_next(), None);
        q.push(4, "a");
        q.push(4, "b");
        assert_eq!(q.try_next(), Some((4, "b", 1)));
        assert_eq!(q.try_next(), None);
    }
}
