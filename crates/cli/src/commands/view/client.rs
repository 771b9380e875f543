//! One WebSocket client: its reader loop. Each text message is parsed ([`message::parse`]);
//! a request goes into the queue (replacing the client's older one), anything else is
//! answered with an error and the connection goes on. Protocol faults (a frame too large,
//! bad framing) end the connection.

use super::hub::{Hub, Job, ReadHalf, WriteHalf};
use super::message::{self, Incoming, MAX_MESSAGE_BYTES};
use std::net::TcpStream;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, WebSocket};

/// How long a client may take to accept a frame before it is dropped.
const SEND_TIMEOUT: Duration = Duration::from_secs(5);

/// Serves one upgraded connection until it closes; `rest` is what arrived after the head.
pub fn run(stream: TcpStream, rest: Vec<u8>, hub: &Hub) {
    // An open viewer may sit idle for hours: no read timeout.
    let _ = stream.set_read_timeout(None);
    let _ = stream.set_write_timeout(Some(SEND_TIMEOUT));
    let Ok(write) = stream.try_clone() else {
        return;
    };
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_MESSAGE_BYTES))
        .max_frame_size(Some(MAX_MESSAGE_BYTES));
    let sender = WebSocket::from_raw_socket(WriteHalf(write), Role::Server, Some(config));
    let mut reader =
        WebSocket::from_partially_read(ReadHalf(stream), rest, Role::Server, Some(config));
    let id = hub.join(Arc::new(Mutex::new(sender)));
    loop {
        match reader.read() {
            Ok(Message::Text(t)) => match message::parse(t.as_bytes(), hub.bases) {
                Ok(Incoming::Drawn { .. }) => hub.queue.drawn(id),
                Ok(Incoming::Request(req)) => hub.queue.push(
                    id,
                    Job {
                        req,
                        arrived: Instant::now(),
                    },
                ),
                Err(e) => hub.error(id, None, &e),
            },
            Ok(Message::Binary(_)) => hub.error(id, None, "binary messages are not understood"),
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {} // ping, pong
        }
    }
    hub.leave(id);
}
