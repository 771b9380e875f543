//! `pofvol view` through the real binary: the URL line, the token on every request and on
//! the WebSocket upgrade (401 without, 403 wrong), loopback by default, frames over the
//! WebSocket, a full-quality frame the same PNG as `pofvol render`'s, hostile messages
//! answered with errors while the server goes on serving, stale requests dropped, and
//! SIGINT ending the server with exit 0; a named view of a store whose frame flips the
//! patient's handedness placed (and mirrored) as `render --view` places it.

mod common;

use common::binary::pofvol;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::{Message, WebSocket};

fn repo() -> PathBuf {
    common::repo_root()
}

/// A 40³ synthetic head (two levels) in `dir`.
fn store(dir: &Path) -> PathBuf {
    let s = dir.join("head.store");
    let o = pofvol()
        .args(["synth", "--dims", "40", "40", "40", "--brick", "8", "-o"])
        .arg(&s)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    s
}

/// A running `pofvol view`, killed when dropped.
struct Server {
    child: Child,
    port: u16,
    token: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start(store: &Path, extra: &[&str]) -> Server {
    start_with_tf(store, &repo().join("tf/phantom.json"), extra)
}

fn start_with_tf(store: &Path, tf: &Path, extra: &[&str]) -> Server {
    let mut child = pofvol()
        .arg("view")
        .arg(store)
        .arg("--tf")
        .arg(tf)
        .args(["--port", "0", "--threads", "2"])
        .args(if extra.contains(&"--size") {
            &[][..]
        } else {
            &["--size", "96x80"][..]
        })
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let line = line.trim_end();
    // The contract's first line: http://127.0.0.1:PORT/?token=TOKEN
    let rest = line
        .strip_prefix("http://127.0.0.1:")
        .unwrap_or_else(|| panic!("URL line {line:?}"));
    let (port, token) = rest.split_once("/?token=").expect("/?token=");
    assert!(
        token.len() >= 16 && token.chars().all(|c| c.is_ascii_hexdigit()),
        "{line}"
    );
    Server {
        child,
        port: port.parse().expect("a port number"),
        token: token.into(),
    }
}

/// One HTTP/1.1 GET: the status code and the body.
fn get(port: u16, target: &str) -> (u16, String) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    write!(s, "GET {target} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n").unwrap();
    let mut r = String::new();
    s.read_to_string(&mut r).unwrap();
    let code = r
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = r.split_once("\r\n\r\n").map_or("", |(_, b)| b).to_string();
    (code, body)
}

type Ws = WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

fn connect(srv: &Server) -> Ws {
    let url = format!("ws://127.0.0.1:{}/ws?token={}", srv.port, srv.token);
    let (ws, _) = tungstenite::connect(url).expect("the WebSocket opens with the token");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    }
    ws
}

/// The next JSON text but the histogram and the warming notice (which come when they are
/// done).
fn text(ws: &mut Ws) -> serde_json::Value {
    loop {
        let m: serde_json::Value = match ws.read().expect("a message") {
            Message::Text(t) => serde_json::from_str(&t).unwrap(),
            m => panic!("expected a text, got {m:?}"),
        };
        if m["type"] != "histogram" && m["type"] != "warmed" {
            return m;
        }
    }
}

/// Reads until a frame arrives: its description and PNG bytes (histogram messages and the
/// like skipped).
fn frame(ws: &mut Ws) -> (serde_json::Value, Vec<u8>) {
    loop {
        let m = text(ws);
        match m["type"].as_str() {
            Some("frame") | Some("save") => match ws.read().unwrap() {
                Message::Binary(b) => return (m, b.to_vec()),
                other => panic!("a PNG after the frame text, got {other:?}"),
            },
            Some("error") => panic!("error reply: {m}"),
            _ => continue,
        }
    }
}

/// The state of `hello` as a request of `kind` and `quality`.
fn request(state: &serde_json::Value, kind: &str, quality: &str, seq: u64) -> String {
    let mut r = state.clone();
    r["type"] = kind.into();
    r["quality"] = quality.into();
    r["seq"] = seq.into();
    r.to_string()
}

fn hello(ws: &mut Ws) -> serde_json::Value {
    let h = text(ws);
    assert_eq!(h["type"], "hello", "{h}");
    h
}

fn png_dims(png: &[u8]) -> (u32, u32) {
    let r = png::Decoder::new(png).read_info().unwrap();
    (r.info().width, r.info().height)
}

#[test]
fn the_token_guards_every_request_and_the_page_has_one_slider_per_basis() {
    let dir = tempfile::tempdir().unwrap();
    let srv = start(&store(dir.path()), &[]);
    let t = &srv.token;
    assert_eq!(get(srv.port, "/").0, 401);
    assert_eq!(get(srv.port, "/ws").0, 401);
    assert_eq!(get(srv.port, "/?token=0123").0, 403);
    assert_eq!(get(srv.port, &format!("/?token={}0", t)).0, 403);
    assert_eq!(get(srv.port, &format!("/nothing?token={t}")).0, 404);
    let (code, page) = get(srv.port, &format!("/?token={t}"));
    assert_eq!(code, 200);
    assert_eq!(
        page.matches("<input type=range").count(),
        2,
        "one slider per basis"
    );
    let first = page.find("type=range").unwrap();
    assert!(page[first..].find("id=k0").unwrap() < page[first..].find("id=k1").unwrap());
    assert!(
        page.contains("window.pofvol") && !page.contains("http://") && !page.contains("https://")
    );
    // The WebSocket upgrade: refused without the token and with a wrong one.
    for (target, code) in [("/ws", 401), ("/ws?token=bad", 403)] {
        let url = format!("ws://127.0.0.1:{}{target}", srv.port);
        match tungstenite::connect(url) {
            Err(tungstenite::Error::Http(r)) => assert_eq!(r.status().as_u16(), code),
            other => panic!("{target}: {:?}", other.map(|_| ())),
        }
    }
    // A head past the cap is refused, and the server still serves.
    let big = format!("/?token={t}&pad={}", "x".repeat(40_000));
    assert_eq!(get(srv.port, &big).0, 431);
    assert_eq!(get(srv.port, &format!("/?token={t}")).0, 200);
}

#[test]
fn it_listens_on_loopback_unless_told_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let srv = start(&store(dir.path()), &[]);
    let tcp = std::fs::read_to_string("/proc/net/tcp").unwrap();
    let port = format!(":{:04X}", srv.port);
    // /proc/net/tcp: local address as hex IP:PORT, state 0A = LISTEN.
    let listening: Vec<&str> = tcp
        .lines()
        .filter(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            f.len() > 3 && f[1].ends_with(&port) && f[3] == "0A"
        })
        .collect();
    assert_eq!(listening.len(), 1, "{listening:?}");
    assert!(listening[0]
        .split_whitespace()
        .nth(1)
        .unwrap()
        .starts_with("0100007F:"));
    drop(srv);
    let srv = start(&store(dir.path()), &["--bind", "0.0.0.0"]);
    let tcp = std::fs::read_to_string("/proc/net/tcp").unwrap();
    assert!(
        tcp.contains(&format!("00000000:{:04X}", srv.port)),
        "--bind 0.0.0.0"
    );
}

#[test]
fn a_full_frame_is_the_png_render_writes_and_drafts_are_smaller() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(dir.path());
    let srv = start(&s, &[]);
    let mut ws = connect(&srv);
    let h = hello(&mut ws);
    assert_eq!(h["bases"].as_array().unwrap().len(), 2);
    let mut state = h["state"].clone();
    state["theta"] = 63.5.into();
    state["phi"] = (-20.25).into();
    state["up"] = serde_json::json!([0.1, 0.2, 1.0]);
    state["zoom"] = 1.3.into();
    state["k"] = serde_json::json!([0.9, 0.4]);
    state["threshold"] = 0.9.into();
    state["step"] = 0.75.into();
    state["clip"] = serde_json::json!([2.0, 30.0, 0.0, 39.0, 5.0, 35.0]);
    ws.send(Message::text(request(&state, "view", "full", 1)))
        .unwrap();
    let (meta, png) = frame(&mut ws);
    assert_eq!(
        (meta["seq"].as_u64(), meta["quality"].as_str()),
        (Some(1), Some("full"))
    );
    assert_eq!(png_dims(&png), (96, 80));
    let out = dir.path().join("render.png");
    let o = pofvol()
        .arg("render")
        .arg(&s)
        .arg("--tf")
        .arg(repo().join("tf/phantom.json"))
        .args([
            "--size",
            "96x80",
            "--threads",
            "2",
            "--theta",
            "63.5",
            "--phi",
            "-20.25",
        ])
        .args(["--up", "0.1", "0.2", "1", "--zoom", "1.3", "--k", "0.9,0.4"])
        .args(["--threshold", "0.9", "--step", "0.75"])
        .args(["--clip", "2", "30", "0", "39", "5", "35", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rendered = std::fs::read(&out).unwrap();
    assert!(
        png == rendered,
        "the full frame's PNG differs from pofvol render's"
    );
    // Another weight gives another image; a draft is smaller than the full size.
    state["k"] = serde_json::json!([0.0, 1.5]);
    ws.send(Message::text(request(&state, "view", "draft", 2)))
        .unwrap();
    let (meta, draft) = frame(&mut ws);
    assert_eq!(
        (&meta["quality"], &meta["format"]),
        (&"draft".into(), &"rgba".into())
    );
    let (w, hgt) = (
        meta["width"].as_u64().unwrap(),
        meta["height"].as_u64().unwrap(),
    );
    assert!(w < 96 && hgt < 80, "draft {w}x{hgt}");
    // Raw opaque RGBA rows: what the page puts on its canvas.
    assert_eq!(draft.len() as u64, w * hgt * 4);
    assert!(draft.chunks(4).all(|p| p[3] == 255));
    assert!(
        draft.chunks(4).any(|p| p[..3] != [0, 0, 0]),
        "a blank draft"
    );
    ws.send(Message::text(request(&state, "view", "full", 3)))
        .unwrap();
    let (_, other) = frame(&mut ws);
    assert!(other != png, "new weights, new image");
    // A save request answers with the full-quality PNG, marked as a save.
    ws.send(Message::text(request(&state, "save", "full", 4)))
        .unwrap();
    let (meta, saved) = frame(&mut ws);
    assert_eq!(meta["type"], "save");
    assert!(saved == other);
}

#[test]
fn hostile_messages_get_error_replies_and_the_server_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let srv = start(&store(dir.path()), &[]);
    let mut ws = connect(&srv);
    let state = hello(&mut ws)["state"].clone();
    let mut bad: Vec<String> = vec![
        "".into(),
        "not json".into(),
        "[]".into(),
        "{}".into(),
        "{\"type\":\"view\"}".into(),
        "\u{0}\u{1}\u{2}".into(),
        "[".repeat(5000),
        r#"{"type":"open","path":"/etc/passwd"}"#.into(),
    ];
    for (field, value) in [
        ("k", serde_json::json!([1.0])),
        ("k", serde_json::json!([-1.0, 1.0])),
        ("zoom", serde_json::json!(0)),
        ("threshold", serde_json::json!(2)),
        ("step", serde_json::json!(-0.5)),
        ("up", serde_json::json!([0, 0, 0])),
        ("clip", serde_json::json!([9, 1, 0, 1, 0, 1])),
        ("theta", serde_json::json!("ninety")),
        ("file", serde_json::json!("/etc/passwd")),
    ] {
        let mut m = state.clone();
        m[field] = value;
        bad.push(request(&m, "view", "full", 9));
    }
    for b in &bad {
        ws.send(Message::text(b.clone())).unwrap();
        let r = text(&mut ws);
        assert_eq!(r["type"], "error", "{b:.60}: {r}");
        assert!(!r["message"].as_str().unwrap().is_empty());
    }
    ws.send(Message::binary(vec![0u8; 100])).unwrap();
    assert_eq!(text(&mut ws)["type"], "error");
    // Up along the view direction parses but cannot make a camera: an error, not a crash.
    let mut m = state.clone();
    m["theta"] = 0.0.into();
    m["up"] = serde_json::json!([0, 0, 1]);
    ws.send(Message::text(request(&m, "view", "full", 10)))
        .unwrap();
    let r = text(&mut ws);
    assert_eq!(
        (r["type"].as_str(), r["seq"].as_u64()),
        (Some("error"), Some(10)),
        "{r}"
    );
    // The same connection still gets frames.
    ws.send(Message::text(request(&state, "view", "full", 11)))
        .unwrap();
    assert_eq!(frame(&mut ws).0["seq"], 11);
    // A message over the size cap ends that connection only.
    let _ = ws.send(Message::text("x".repeat(1 << 20)));
    let mut ws2 = connect(&srv);
    let st2 = hello(&mut ws2)["state"].clone();
    ws2.send(Message::text(request(&st2, "view", "full", 1)))
        .unwrap();
    assert_eq!(frame(&mut ws2).0["seq"], 1);
    // A flood of random bytes as text and binary messages.
    let mut x: u64 = 12345;
    for _ in 0..200 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let n = (x % 300) as usize;
        let bytes: Vec<u8> = (0..n).map(|i| (x >> (i % 56)) as u8).collect();
        let m = match String::from_utf8(bytes.clone()) {
            Ok(s) => Message::text(s),
            Err(_) => Message::binary(bytes),
        };
        ws2.send(m).unwrap();
        assert_eq!(text(&mut ws2)["type"], "error");
    }
    ws2.send(Message::text(request(&st2, "view", "full", 2)))
        .unwrap();
    assert_eq!(frame(&mut ws2).0["seq"], 2);
}

#[test]
fn only_the_newest_request_is_rendered_and_clients_take_turns() {
    let dir = tempfile::tempdir().unwrap();
    let srv = start(&store(dir.path()), &["--size", "256x256"]);
    let mut a = connect(&srv);
    let mut b = connect(&srv);
    let sa = hello(&mut a)["state"].clone();
    let sb = hello(&mut b)["state"].clone();
    // 40 requests at once from a: far fewer frames come back, the last the newest.
    for i in 1..=40 {
        let mut s = sa.clone();
        s["phi"] = (i as f64 * 3.0).into();
        a.send(Message::text(request(&s, "view", "full", i)))
            .unwrap();
    }
    b.send(Message::text(request(&sb, "view", "full", 1)))
        .unwrap();
    // b is served while a's backlog would still be rendering, were there one.
    assert_eq!(frame(&mut b).0["seq"], 1);
    let mut seqs = Vec::new();
    while seqs.last() != Some(&40) {
        seqs.push(frame(&mut a).0["seq"].as_u64().unwrap());
    }
    assert!(seqs.len() < 40, "stale requests were rendered: {seqs:?}");
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");
}

#[test]
fn sigint_ends_the_server_with_exit_0_and_an_idle_server_sleeps() {
    let dir = tempfile::tempdir().unwrap();
    let mut srv = start(&store(dir.path()), &[]);
    let mut ws = connect(&srv);
    let st = hello(&mut ws)["state"].clone();
    ws.send(Message::text(request(&st, "view", "full", 1)))
        .unwrap();
    frame(&mut ws);
    // Idle with a client connected: no CPU time spent (utime + stime from /proc).
    let ticks = |pid: u32| -> u64 {
        let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
        let f: Vec<&str> = s.rsplit_once(')').unwrap().1.split_whitespace().collect();
        f[11].parse::<u64>().unwrap() + f[12].parse::<u64>().unwrap()
    };
    let pid = srv.child.id();
    let before = ticks(pid);
    std::thread::sleep(Duration::from_millis(1500));
    let spent = ticks(pid) - before;
    assert!(
        spent <= 2,
        "an idle server used {spent} clock ticks in 1.5 s"
    );
    let k = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let t = Instant::now();
    let status = loop {
        if let Some(s) = srv.child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "still running after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(0), "{status:?}");
}

#[test]
fn bad_flags_fail_before_the_url_is_printed() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(dir.path());
    let tf = repo().join("tf/phantom.json");
    let run = |extra: &[&str]| {
        pofvol()
            .arg("view")
            .arg(&s)
            .arg("--tf")
            .arg(&tf)
            .args(extra)
            .output()
            .unwrap()
    };
    for (extra, says) in [
        (&["--port", "0", "--size", "0x5"][..], "--size"),
        (&["--port", "0", "--threshold", "1.5"][..], "--threshold"),
        (&["--port", "0", "--k", "1"][..], "weight"),
        (&["--bind", "not-an-address"][..], "--bind"),
        // render's own checks, through the one declaration of the scene flags.
        (
            &["--port", "0", "--lod", "2", "--lod-tolerance", "0.1"][..],
            "--lod-tolerance",
        ),
        (
            &["--port", "0", "--theta", "10", "--view", "left"][..],
            "--view",
        ),
    ] {
        let o = run(extra);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {e}");
        assert!(o.stdout.is_empty(), "{extra:?}");
        assert!(e.contains(says) && e.lines().count() == 1, "{extra:?}: {e}");
    }
    // A port in use.
    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = held.local_addr().unwrap().port().to_string();
    let o = run(&["--port", &port]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--port"));
}

/// A lopsided ball stored LAS (i towards the patient's left): its named views are mirrored
/// by `render --view`, and the viewer's must be the same frames.
#[test]
fn a_named_view_is_placed_and_mirrored_as_render_view_places_it() {
    use common::binary::{ok, s, write_nifti_u8};
    const N: usize = 20;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut voxels = vec![0u8; N * N * N];
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let r2 = |x: f64, y: f64, z: f64| {
                    (i as f64 - x).powi(2) + (j as f64 - y).powi(2) + (k as f64 - z).powi(2)
                };
                // A ball, and a bright lump off its centre on every axis: no view is symmetric.
                if r2(9.5, 9.5, 9.5) < 49.0 {
                    voxels[(k * N + j) * N + i] = 60;
                }
                if r2(4.0, 6.0, 13.0) < 9.0 {
                    voxels[(k * N + j) * N + i] = 200;
                }
            }
        }
    }
    let far = (N - 1) as f32;
    let nii = d.join("las.nii");
    write_nifti_u8(
        &nii,
        [N; 3],
        &voxels,
        [
            [-1.0, 0.0, 0.0, far],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
    );
    let store = d.join("las.store");
    ok(&["convert", s(&nii), "-o", s(&store), "--brick", "8"]);
    let tf = d.join("tf.json");
    std::fs::write(
        &tf,
        r#"{ "bases": [
            { "name": "ball", "opacity": [[40, 0.0], [60, 0.2], [80, 0.0]],
              "color": [[40, 0.2, 0.5, 0.9], [80, 0.2, 0.5, 0.9]] },
            { "name": "lump", "opacity": [[150, 0.0], [200, 0.9], [255, 0.9]],
              "color": [[150, 1.0, 0.8, 0.3], [255, 1.0, 0.8, 0.3]] } ] }"#,
    )
    .unwrap();
    let srv = start_with_tf(&store, &tf, &["--size", "40x32"]);
    let mut ws = connect(&srv);
    let h = hello(&mut ws);
    for view in ["anterior", "left", "superior"] {
        let v = &h["views"][view];
        assert_eq!(v["mirror"], true, "{view} of a LAS store: {v}");
        // What the page sends for the key: the view's name, angles, up and mirror.
        let mut state = h["state"].clone();
        for key in ["theta", "phi", "up", "mirror"] {
            state[key] = v[key].clone();
        }
        state["view"] = view.into();
        ws.send(Message::text(request(&state, "view", "full", 1)))
            .unwrap();
        let (meta, png) = frame(&mut ws);
        assert_eq!(
            (&meta["view"], &meta["mirror"]),
            (&view.into(), &true.into())
        );
        let out = d.join(format!("{view}.png"));
        ok(&[
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--view",
            view,
            "--size",
            "40x32",
            "--threads",
            "2",
            "-o",
            s(&out),
        ]);
        assert!(
            png == std::fs::read(&out).unwrap(),
            "the viewer's {view} view differs from render --view {view}"
        );
        // The mirror is what makes it render's: the same angles unmirrored differ.
        state["view"] = serde_json::Value::Null;
        state["mirror"] = false.into();
        ws.send(Message::text(request(&state, "view", "full", 2)))
            .unwrap();
        let (_, plain) = frame(&mut ws);
        assert!(plain != png, "{view}: the mirror changed nothing");
    }
}
