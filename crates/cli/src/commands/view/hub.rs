//! What the server's threads share: the token and page, the render queue, and each
//! connected client's sending half. The renderer and a client's reader both send to a
//! client; its sending half is behind a lock, so a text and its PNG go out together.

use super::message::Request;
use super::queue::{ClientId, Queue};
use super::token::Token;
use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tungstenite::{Message, WebSocket};

/// A request as queued: with the moment it arrived, so that a frame can say how long it
/// waited.
pub struct Job {
    /// The request.
    pub req: Request,
    /// When its message was read.
    pub arrived: Instant,
}

/// The server's shared state.
pub struct Hub {
    /// The secret every request carries.
    pub token: Token,
    /// The page `/` serves.
    pub page: String,
    /// The `hello` message a client gets first (the TF, camera, sizes).
    pub hello: String,
    /// The TF family's basis count (what a request's weights must number).
    pub bases: usize,
    /// Each client's newest request.
    pub queue: Queue<Job>,
    /// Connections open now.
    pub connections: AtomicUsize,
    /// The `histogram` message, once computed.
    pub histogram: Mutex<Option<String>>,
    clients: Mutex<HashMap<ClientId, Sender>>,
    next_id: AtomicU64,
}

/// A client's sending half.
pub type Sender = Arc<Mutex<WebSocket<WriteHalf>>>;

impl Hub {
    /// A hub with no clients yet.
    pub fn new(token: Token, page: String, hello: String, bases: usize) -> Hub {
        Hub {
            token,
            page,
            hello,
            bases,
            queue: Queue::new(),
            connections: AtomicUsize::new(0),
            histogram: Mutex::new(None),
            clients: Mutex::new(HashMap::new()),
            next_id: AtomicU64::new(1),
        }
    }

    /// Registers a client's sending half and greets it: hello, then the histogram if known.
    pub fn join(&self, sender: Sender) -> ClientId {
        let id = self.next_id.fetch_add(1, Ordering::SeqCst);
        self.clients.lock().unwrap().insert(id, sender);
        self.send(id, &[Message::text(self.hello.clone())]);
        if let Some(h) = self.histogram.lock().unwrap().clone() {
            self.send(id, &[Message::text(h)]);
        }
        id
    }

    /// Forgets a client and its waiting request.
    pub fn leave(&self, id: ClientId) {
        self.queue.forget(id);
        if let Some(s) = self.clients.lock().unwrap().remove(&id) {
            let _ = s.lock().unwrap().close(None);
        }
    }

    /// Sends `messages` to client `id` back to back; a client that cannot take them (gone,
    /// or not reading within the write timeout) is dropped.
    pub fn send(&self, id: ClientId, messages: &[Message]) {
        let Some(sender) = self.clients.lock().unwrap().get(&id).cloned() else {
            return;
        };
        let mut ws = sender.lock().unwrap();
        let ok = messages.iter().all(|m| ws.send(m.clone()).is_ok());
        drop(ws);
        if !ok {
            self.clients.lock().unwrap().remove(&id);
            self.queue.forget(id);
        }
    }

    /// Sends a text to every client.
    pub fn broadcast(&self, text: &str) {
        let ids: Vec<ClientId> = self.clients.lock().unwrap().keys().copied().collect();
        for id in ids {
            self.send(id, &[Message::text(text.to_string())]);
        }
    }

    /// Sends an error reply.
    pub fn error(&self, id: ClientId, seq: Option<u64>, message: &str) {
        let v = serde_json::json!({"type": "error", "seq": seq, "message": message});
        self.send(id, &[Message::text(v.to_string())]);
    }
}

/// The writing side of a client's socket. tungstenite never reads through it.
pub struct WriteHalf(pub TcpStream);

impl Read for WriteHalf {
    fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
        Err(std::io::ErrorKind::Unsupported.into())
    }
}

impl Write for WriteHalf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.write(b)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// The reading side of a client's socket. What tungstenite would write back through it
/// (pongs, the close echo) is dropped: the sending half alone writes, so frames never
/// interleave; the close is sent by [`Hub::leave`].
pub struct ReadHalf(pub TcpStream);

impl Read for ReadHalf {
    fn read(&mut self, b: &mut [u8]) -> std::io::Result<usize> {
        self.0.read(b)
    }
}

impl Write for ReadHalf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}
