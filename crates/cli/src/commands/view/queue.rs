//! The render queue: each client's newest request and nothing older (a newer request
//! replaces the waiting one, so the queue holds at most one per client and a moving camera
//! never builds a backlog), served round-robin over the clients so that several tabs share
//! the renderer fairly. The renderer sleeps on a condition variable while nothing waits.

use std::collections::BTreeMap;
use std::sync::{Condvar, Mutex};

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
}

impl<J> Queue<J> {
    /// An empty queue.
    pub fn new() -> Queue<J> {
        Queue {
            state: Mutex::new(State {
                waiting: BTreeMap::new(),
                last: None,
                dropped: 0,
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
        self.state.lock().unwrap().waiting.remove(&client);
    }

    /// Waits for a request and takes the next client's in turn, with the number of
    /// requests dropped so far.
    pub fn next(&self) -> (ClientId, J, u64) {
        let mut s = self.state.lock().unwrap();
        loop {
            let after = s.last.map_or(0, |c| c + 1);
            let turn = s
                .waiting
                .range(after..)
                .next()
                .or_else(|| s.waiting.iter().next())
                .map(|(&c, _)| c);
            if let Some(c) = turn {
                let job = s.waiting.remove(&c).expect("the client waits");
                s.last = Some(c);
                return (c, job, s.dropped);
            }
            s = self.wake.wait(s).unwrap();
        }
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
}
