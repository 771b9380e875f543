//! The viewer's HTTP side, on a plain `TcpListener`: one thread a connection, one request a
//! connection (`Connection: close`). The head is read under a size cap and a timeout and
//! parsed by `httparse`; the token is checked before anything else; `/` serves the page,
//! `/ws` upgrades to the WebSocket (the handshake answered here, the frames handled by
//! `tungstenite` in `client`). Nothing a request says names a file.

use super::client;
use super::hub::Hub;
use super::token::Access;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

/// The largest request head read, bytes.
const MAX_HEAD: usize = 16 * 1024;
/// How long a connection may take to send its head (and to take a reply).
const IO_TIMEOUT: Duration = Duration::from_secs(10);
/// Connections served at once (page loads and WebSockets); more are refused with 503.
const MAX_CONNECTIONS: usize = 64;

/// Accepts connections for ever, each on a thread of its own.
pub fn serve(listener: TcpListener, hub: Arc<Hub>) {
    for stream in listener.incoming() {
        let Ok(mut stream) = stream else {
            // Out of file descriptors or the like: let the others finish before retrying.
            std::thread::sleep(Duration::from_millis(50));
            continue;
        };
        if hub.connections.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            hub.connections.fetch_sub(1, Ordering::SeqCst);
            let _ = stream.set_write_timeout(Some(IO_TIMEOUT));
            let _ = respond(&mut stream, 503, "text/plain", b"too many connections\n");
            continue;
        }
        let hub = hub.clone();
        let spawned = std::thread::Builder::new()
            .name("view-conn".into())
            .spawn(move || {
                handle(stream, &hub);
                hub.connections.fetch_sub(1, Ordering::SeqCst);
            });
        if spawned.is_err() {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// One connection: read and check the request, answer it.
fn handle(mut stream: TcpStream, hub: &Hub) {
    let _ = stream.set_read_timeout(Some(IO_TIMEOUT));
    let _ = stream.set_write_timeout(Some(IO_TIMEOUT));
    let _ = stream.set_nodelay(true);
    let (head, rest) = match read_head(&mut stream) {
        Ok(h) => h,
        Err(Some(code)) => {
            let _ = respond(&mut stream, code, "text/plain", b"bad request\n");
            return;
        }
        Err(None) => return,
    };
    let mut headers = [httparse::EMPTY_HEADER; 64];
    let mut req = httparse::Request::new(&mut headers);
    if !matches!(req.parse(&head), Ok(httparse::Status::Complete(_))) {
        let _ = respond(&mut stream, 400, "text/plain", b"bad request\n");
        return;
    }
    let target = req.path.unwrap_or("/");
    match hub.token.check(target) {
        Access::Granted => {}
        Access::Missing => {
            let _ = respond(
                &mut stream,
                401,
                "text/plain",
                b"token required: open the URL pofvol view printed\n",
            );
            return;
        }
        Access::Wrong => {
            let _ = respond(&mut stream, 403, "text/plain", b"wrong token\n");
            return;
        }
    }
    if req.method != Some("GET") {
        let _ = respond(&mut stream, 405, "text/plain", b"only GET\n");
        return;
    }
    let header = |name: &str| {
        req.headers
            .iter()
            .find(|h| h.name.eq_ignore_ascii_case(name))
            .and_then(|h| std::str::from_utf8(h.value).ok())
    };
    match target.split('?').next().unwrap_or("/") {
        "/" => {
            let _ = respond(
                &mut stream,
                200,
                "text/html; charset=utf-8",
                hub.page.as_bytes(),
            );
        }
        "/ws" => {
            let upgrade = header("upgrade").is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
            let (Some(key), true, Some("13")) = (
                header("sec-websocket-key"),
                upgrade,
                header("sec-websocket-version").map(str::trim),
            ) else {
                let _ = respond(
                    &mut stream,
                    400,
                    "text/plain",
                    b"a WebSocket upgrade (version 13) is expected\n",
                );
                return;
            };
            let accept = tungstenite::handshake::derive_accept_key(key.trim().as_bytes());
            let reply = format!(
                "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
                 Sec-WebSocket-Accept: {accept}\r\n\r\n"
            );
            if stream.write_all(reply.as_bytes()).is_ok() {
                client::run(stream, rest, hub);
            }
        }
        _ => {
            let _ = respond(&mut stream, 404, "text/plain", b"not found\n");
        }
    }
}

/// Reads up to the end of the head: the head and whatever came after it. `Err(Some(code))`
/// for a head to refuse, `Err(None)` for a connection that closed or timed out.
fn read_head(stream: &mut TcpStream) -> Result<(Vec<u8>, Vec<u8>), Option<u16>> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        let n = stream.read(&mut chunk).map_err(|_| None)?;
        if n == 0 {
            return Err(None);
        }
        let from = buf.len().saturating_sub(3);
        buf.extend_from_slice(&chunk[..n]);
        if let Some(i) = buf[from..].windows(4).position(|w| w == b"\r\n\r\n") {
            let end = from + i + 4;
            let rest = buf.split_off(end);
            return Ok((buf, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(Some(431));
        }
    }
}

/// Writes a whole response and closes the exchange.
fn respond(stream: &mut TcpStream, code: u16, kind: &str, body: &[u8]) -> std::io::Result<()> {
    let reason = match code {
        200 => "OK",
        400 => "Bad Request",
        401 => "Unauthorized",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        431 => "Request Header Fields Too Large",
        _ => "Service Unavailable",
    };
    let head = format!(
        "HTTP/1.1 {code} {reason}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\n\
         Connection: close\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n\
         Referrer-Policy: no-referrer\r\nX-Frame-Options: DENY\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(body)?;
    stream.flush()?;
    // Take (a bounded amount of) what the client is still sending before closing: closing
    // with unread input would reset the connection and lose the reply on its way.
    stream.shutdown(std::net::Shutdown::Write)?;
    stream.set_read_timeout(Some(Duration::from_secs(1)))?;
    let mut sink = [0u8; 4096];
    let mut left = 4 * MAX_HEAD;
    while left > 0 {
        match stream.read(&mut sink) {
            Ok(0) | Err(_) => break,
            Ok(n) => left = left.saturating_sub(n),
        }
    }
    Ok(())
}
