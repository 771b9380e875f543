//! The viewer's message protocol, client to server: one JSON object per WebSocket text
//! message. Every message carries the whole view state, so the server only ever needs the
//! newest one. [`parse`] is the single entry point: pure (no I/O, no renderer), total (any
//! bytes give a request or an error text, never a panic), and fuzzed.
//!
//! ```json
//! {"type": "view", "seq": 7, "quality": "draft", "theta": 90, "phi": -90,
//!  "up": [0, 0, 1], "zoom": 1, "pan": [0, 0], "k": [1, 0.5],
//!  "threshold": 0.95, "step": 0.5, "clip": null, "view": null, "mirror": false}
//! ```
//!
//! `view` names a named view (`render --view`; it then places the camera, θ, φ and up are
//! its own), `mirror` mirrors the image as a named view of a store whose frame flips the
//! patient's handedness does (kept when the camera turns away from it); both may be left out.
//!
//! `type` is `view` (show this state; `quality` `draft` while the camera moves, `full` when
//! it stops) or `save` (send the full-quality PNG of this state for download). A page also
//! says when it has drawn the frames it got, `{"type": "drawn", "seq": 7}`, which paces
//! the frames sent to it (`queue`).

use pofvol::orientation::NamedView;
use serde::Deserialize;

/// The largest message accepted, bytes (a view state is a few hundred).
pub const MAX_MESSAGE_BYTES: usize = 16 * 1024;

/// A client's message.
#[derive(Clone, Debug, PartialEq)]
pub enum Incoming {
    /// A frame wanted.
    Request(Request),
    /// The frames sent so far are drawn (the newest of them numbered `seq`).
    Drawn {
        /// The newest frame drawn.
        seq: u64,
    },
}

/// What a client asks for.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// Show the state, or send it for download.
    pub purpose: Purpose,
    /// The client's sequence number, echoed in the reply.
    pub seq: u64,
    /// Draft (coarser, while moving) or full (what `pofvol render` gives).
    pub quality: Quality,
    /// The view state.
    pub state: ViewState,
}

/// Why a frame is wanted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// To be shown.
    View,
    /// To be downloaded as a PNG (always full quality).
    Save,
}

/// How good a frame must be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quality {
    /// Coarser and smaller: the camera is moving.
    Draft,
    /// The full-quality frame, the same bits as `pofvol render` for this state.
    Full,
}

/// A camera, weights and frame settings: what `pofvol render`'s flags of the same names say.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewState {
    /// `--theta`, degrees.
    pub theta: f64,
    /// `--phi`, degrees.
    pub phi: f64,
    /// `--up X Y Z`.
    pub up: [f64; 3],
    /// `--zoom`.
    pub zoom: f64,
    /// A shift of the image centre, world units along the image's right and up (no render
    /// flag: zero for a view `pofvol render` can reproduce).
    pub pan: [f64; 2],
    /// `--k`, one weight per basis.
    pub k: Vec<f64>,
    /// `--threshold`.
    pub threshold: f64,
    /// `--step`.
    pub step: f64,
    /// `--clip X0 X1 Y0 Y1 Z0 Z1`, or none (the whole volume).
    pub clip: Option<[f64; 6]>,
    /// `--view`: a named view placing the camera (θ, φ and up then its own).
    pub view: Option<NamedView>,
    /// The image mirrored as a named view of a handedness-flipping store is (no render flag:
    /// false, or a named view, for a state `pofvol render` can reproduce).
    pub mirror: bool,
}

/// Any message's type, read first.
#[derive(Deserialize)]
struct Head {
    #[serde(rename = "type")]
    kind: String,
}

/// A `drawn` message.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DrawnWire {
    #[serde(rename = "type")]
    _kind: String,
    seq: u64,
}

/// A `view` or `save` message as it arrives, before its values are checked.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Wire {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    seq: u64,
    #[serde(default)]
    quality: Option<String>,
    theta: f64,
    phi: f64,
    up: [f64; 3],
    zoom: f64,
    #[serde(default)]
    pan: [f64; 2],
    k: Vec<f64>,
    threshold: f64,
    step: f64,
    #[serde(default)]
    clip: Option<[f64; 6]>,
    #[serde(default)]
    view: Option<String>,
    #[serde(default)]
    mirror: bool,
}

/// Parses and checks one message for a TF family of `bases` bases: a request or a drawn
/// notice, or what is wrong with it (one line, for the error reply).
pub fn parse(bytes: &[u8], bases: usize) -> Result<Incoming, String> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(format!(
            "message of {} bytes; at most {MAX_MESSAGE_BYTES}",
            bytes.len()
        ));
    }
    let head: Head = serde_json::from_slice(bytes).map_err(|e| format!("bad message: {e}"))?;
    if head.kind == "drawn" {
        let d: DrawnWire =
            serde_json::from_slice(bytes).map_err(|e| format!("bad message: {e}"))?;
        return Ok(Incoming::Drawn { seq: d.seq });
    }
    request(bytes, bases).map(Incoming::Request)
}

/// A `view` or `save` message, checked.
fn request(bytes: &[u8], bases: usize) -> Result<Request, String> {
    let w: Wire = serde_json::from_slice(bytes).map_err(|e| format!("bad message: {e}"))?;
    let purpose = match w.kind.as_str() {
        "view" => Purpose::View,
        "save" => Purpose::Save,
        other => return Err(format!("unknown message type {:?}", short(other))),
    };
    let quality = match (purpose, w.quality.as_deref()) {
        (Purpose::Save, _) | (_, None | Some("full")) => Quality::Full,
        (_, Some("draft")) => Quality::Draft,
        (_, Some(q)) => return Err(format!("quality {:?} is not draft or full", short(q))),
    };
    let finite = |name: &str, v: f64| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("{name} is not a finite number"))
        }
    };
    finite("theta", w.theta)?;
    finite("phi", w.phi)?;
    for (i, &u) in w.up.iter().enumerate() {
        finite(&format!("up[{i}]"), u)?;
    }
    if w.up.iter().map(|u| u * u).sum::<f64>().sqrt() < 1e-9 {
        return Err("up is not a direction".into());
    }
    if !(w.zoom > 0.0 && w.zoom <= 1e6) {
        return Err(format!("zoom {} is not in (0, 1e6]", w.zoom));
    }
    for (i, &p) in w.pan.iter().enumerate() {
        if !(p.is_finite() && p.abs() <= 1e12) {
            return Err(format!("pan[{i}] is not a finite shift"));
        }
    }
    if w.k.len() != bases {
        return Err(format!(
            "k has {} weights; the TF family has {bases} bases",
            w.k.len()
        ));
    }
    for (i, &k) in w.k.iter().enumerate() {
        if !(0.0..=1e6).contains(&k) {
            return Err(format!("k[{i}] = {k} is not in [0, 1e6]"));
        }
    }
    if !(w.threshold > 0.0 && w.threshold < 1.0) {
        return Err(format!("threshold {} is not in (0, 1)", w.threshold));
    }
    // The frame's own bounds (`FrameSettings::check`), refused here as a bad message.
    let (lo, hi) = (pofvol::frame::MIN_STEP, pofvol::frame::MAX_STEP);
    if !(w.step >= lo && w.step <= hi) {
        return Err(format!("step {} is not in [{lo}, {hi}]", w.step));
    }
    if let Some(c) = &w.clip {
        if c.iter().any(|v| !v.is_finite()) {
            return Err("clip has a value that is not finite".into());
        }
        if !(c[0] < c[1] && c[2] < c[3] && c[4] < c[5]) {
            return Err("clip must have X0 < X1, Y0 < Y1 and Z0 < Z1".into());
        }
    }
    let view = match w.view.as_deref() {
        None => None,
        Some(name) => Some(NamedView::from_name(name).ok_or_else(|| {
            format!(
                "view {:?} is not anterior, posterior, left, right, superior or inferior",
                short(name)
            )
        })?),
    };
    Ok(Request {
        purpose,
        seq: w.seq,
        quality,
        state: ViewState {
            theta: w.theta,
            phi: w.phi,
            up: w.up,
            zoom: w.zoom,
            pan: w.pan,
            k: w.k,
            threshold: w.threshold,
            step: w.step,
            clip: w.clip,
            view,
            mirror: w.mirror,
        },
    })
}

/// At most 40 characters of a client's text, for an error line.
fn short(s: &str) -> String {
    s.chars().take(40).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The request a message parses to.
    fn parse_request(bytes: &[u8], bases: usize) -> Result<Request, String> {
        match parse(bytes, bases)? {
            Incoming::Request(r) => Ok(r),
            other => Err(format!("not a request: {other:?}")),
        }
    }

    #[test]
    fn a_drawn_notice_parses_and_is_checked() {
        let d = parse(br#"{"type":"drawn","seq":12}"#, 2).unwrap();
        assert_eq!(d, Incoming::Drawn { seq: 12 });
        assert!(parse(br#"{"type":"drawn"}"#, 2).is_err());
        assert!(parse(br#"{"type":"drawn","seq":1,"path":"/"}"#, 2).is_err());
        assert!(parse(br#"{"type":"drawn","seq":-1}"#, 2).is_err());
    }

    const GOOD: &str = r#"{"type":"view","seq":3,"quality":"draft","theta":90,"phi":-90,
        "up":[0,0,1],"zoom":1.5,"pan":[0,0],"k":[1,0.5],"threshold":0.95,"step":0.5,
        "clip":[0,10,0,10,0,10]}"#;

    #[test]
    fn a_good_message_parses_to_its_values() {
        let r = parse_request(GOOD.as_bytes(), 2).unwrap();
        assert_eq!(r.purpose, Purpose::View);
        assert_eq!(r.quality, Quality::Draft);
        assert_eq!(r.seq, 3);
        assert_eq!(r.state.k, vec![1.0, 0.5]);
        assert_eq!(r.state.zoom, 1.5);
        assert_eq!(r.state.clip, Some([0.0, 10.0, 0.0, 10.0, 0.0, 10.0]));
        assert_eq!((r.state.view, r.state.mirror), (None, false));
        let named = GOOD.replace("\"seq\":3", "\"seq\":3,\"view\":\"left\",\"mirror\":true");
        let r = parse_request(named.as_bytes(), 2).unwrap();
        assert_eq!(
            (r.state.view, r.state.mirror),
            (Some(NamedView::Left), true)
        );
    }

    #[test]
    fn a_save_is_always_full_quality() {
        let m = GOOD.replace("\"view\"", "\"save\"");
        let r = parse_request(m.as_bytes(), 2).unwrap();
        assert_eq!((r.purpose, r.quality), (Purpose::Save, Quality::Full));
    }

    #[test]
    fn bad_values_are_refused_with_a_reason() {
        let cases = [
            ("\"zoom\":1.5", "\"zoom\":0", "zoom"),
            ("\"threshold\":0.95", "\"threshold\":1", "threshold"),
            ("\"step\":0.5", "\"step\":-1", "step"),
            ("\"k\":[1,0.5]", "\"k\":[1]", "weights"),
            ("\"k\":[1,0.5]", "\"k\":[1,-2]", "k[1]"),
            ("\"up\":[0,0,1]", "\"up\":[0,0,0]", "up"),
            (
                "\"clip\":[0,10,0,10,0,10]",
                "\"clip\":[5,1,0,10,0,10]",
                "clip",
            ),
            ("\"theta\":90", "\"theta\":1e999", "bad message"),
            ("\"type\":\"view\"", "\"type\":\"open\"", "unknown"),
            ("\"quality\":\"draft\"", "\"quality\":\"best\"", "quality"),
            ("\"seq\":3", "\"seq\":3,\"view\":\"/etc\"", "view"),
            ("\"seq\":3", "\"seq\":3,\"mirror\":1", "bad message"),
            (
                "\"seq\":3",
                "\"seq\":3,\"path\":\"/etc/passwd\"",
                "unknown field",
            ),
        ];
        for (from, to, says) in cases {
            let m = GOOD.replace(from, to);
            assert_ne!(m, GOOD, "{from} not in the message");
            let e = parse(m.as_bytes(), 2).unwrap_err();
            assert!(e.contains(says), "{to}: {e}");
        }
    }

    #[test]
    fn oversized_and_non_json_input_is_refused() {
        assert!(parse(&vec![b' '; MAX_MESSAGE_BYTES + 1], 2).is_err());
        assert!(parse(b"\xff\xfe", 2).is_err());
        assert!(parse(&[b'['; 10_000], 2).is_err());
    }

    /// Deterministic random bytes, and random edits of a good message: every input gives a
    /// request or an error, never a panic; every accepted request holds checked values.
    #[test]
    fn random_bytes_and_edits_never_panic() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let alphabet = b"{}[]\":,.-+0123456789eE truefalsnul\\uviewsaveklip";
        let mut accepted = 0;
        for round in 0..20_000 {
            let bytes: Vec<u8> = if round % 2 == 0 {
                let n = (next() % 200) as usize;
                (0..n).map(|_| next() as u8).collect()
            } else {
                let mut b = GOOD.as_bytes().to_vec();
                for _ in 0..(next() % 4 + 1) {
                    let at = (next() as usize) % b.len();
                    match next() % 3 {
                        0 => b[at] = alphabet[(next() as usize) % alphabet.len()],
                        1 => {
                            b.remove(at);
                        }
                        _ => b.insert(at, alphabet[(next() as usize) % alphabet.len()]),
                    }
                }
                b
            };
            if let Ok(r) = parse_request(&bytes, 2) {
                accepted += 1;
                let s = &r.state;
                assert!(s.zoom > 0.0 && s.threshold > 0.0 && s.threshold < 1.0);
                assert!(s.step > 0.0 && s.k.len() == 2 && s.k.iter().all(|k| *k >= 0.0));
            }
        }
        // The edits must reach the checks behind a successful parse now and then.
        assert!(accepted > 100, "only {accepted} edited messages parsed");
    }
}
