//! Camera paths: the views of a turntable (`--orbit N`) or of a keyframed flight
//! (`--path PATH.json`), one [`View`] per frame.
//!
//! Keyframes are interpolated per channel (θ, φ, fov, each weight kᵢ) by the monotone cubic
//! Hermite spline of Fritsch and Carlson over the keys' times: C¹, through every key, and it
//! never overshoots between two keys (a held value stays held, a field of view stays in
//! (0, 180), a weight stays ≥ 0), which Catmull–Rom does not guarantee. The file format is in
//! docs/GUIDE.md ("Camera paths").

use crate::error::{Error, Result};
use crate::setting::Setting;
use serde::Deserialize;
use std::path::Path;

/// Frames per second of a path that gives none (`--orbit`); default 30.
pub const DEFAULT_FPS: f64 = 30.0;

/// One frame's view.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Polar angle of the eye direction, degrees (the contract's `--theta`).
    pub theta: f64,
    /// Azimuth of the eye direction, degrees (`--phi`).
    pub phi: f64,
    /// Perspective vertical field of view, degrees; `None`: the command line's projection.
    pub fov: Option<f64>,
    /// Magnification (the camera's `--zoom`: 1 fits the volume's bounding sphere); `None`:
    /// the command line's.
    pub zoom: Option<f64>,
    /// TF weights kᵢ; `None`: the command line's (or the TF file's).
    pub k: Option<Vec<f64>>,
}

/// The views of a whole run, frame 0 first, and its frame rate.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraPath {
    /// One view per frame.
    pub views: Vec<View>,
    /// Frames per second (for animated PNG and MP4 output); default [`DEFAULT_FPS`].
    pub fps: f64,
}

/// Most frames a path may have (an hour at 30 fps, ten times over).
pub const MAX_FRAMES: usize = 1_080_000;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PathFile {
    #[serde(default)]
    frames: Option<usize>,
    #[serde(default)]
    fps: Option<f64>,
    keys: Vec<KeyFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeyFile {
    t: f64,
    theta: f64,
    phi: f64,
    #[serde(default)]
    fov: Option<f64>,
    #[serde(default)]
    zoom: Option<f64>,
    #[serde(default)]
    k: Option<Vec<f64>>,
}

impl CameraPath {
    /// A turntable: `n` views evenly around the vertical axis (world z, i.e. φ advancing by
    /// 360°/n) from (θ, φ). Frame n would be frame 0 again, so the loop closes exactly.
    pub fn orbit(theta: f64, phi: f64, n: usize) -> Result<CameraPath> {
        if n == 0 || n > MAX_FRAMES {
            return Err(Error::setting(
                Setting::Orbit,
                format!("{n} frames: need 1..={MAX_FRAMES}"),
            ));
        }
        let views = (0..n)
            .map(|i| View {
                theta,
                phi: phi + 360.0 * i as f64 / n as f64,
                fov: None,
                zoom: None,
                k: None,
            })
            .collect();
        Ok(CameraPath {
            views,
            fps: DEFAULT_FPS,
        })
    }

    /// Reads a path file; every fault names the file.
    pub fn load(path: &Path) -> Result<CameraPath> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::new(path.display(), format!("cannot read path file: {e}")))?;
        CameraPath::parse(&text).map_err(|m| Error::new(path.display(), m))
    }

    /// Parses and samples path JSON (docs/GUIDE.md).
    pub fn parse(text: &str) -> std::result::Result<CameraPath, String> {
        let file: PathFile =
            serde_json::from_str(text).map_err(|e| format!("invalid path JSON: {e}"))?;
        let keys = &file.keys;
        if keys.is_empty() {
            return Err("a path needs at least one key".into());
        }
        for (i, k) in keys.iter().enumerate() {
            let finite = [k.t, k.theta, k.phi].iter().all(|x| x.is_finite());
            if !finite {
                return Err(format!("key {i}: t, theta and phi must be finite numbers"));
            }
            if let Some(f) = k.fov {
                if !(f > 0.0 && f < 180.0) {
                    return Err(format!("key {i}: fov {f} is not in (0, 180) degrees"));
                }
            }
            if let Some(z) = k.zoom {
                if !(z > 0.0 && z.is_finite()) {
                    return Err(format!("key {i}: zoom {z} is not a positive number"));
                }
            }
            if let Some(w) = &k.k {
                if let Some(x) = w.iter().find(|x| !x.is_finite() || **x < 0.0) {
                    return Err(format!("key {i}: weight {x} is not a finite number ≥ 0"));
                }
            }
            if i > 0 && k.t <= keys[i - 1].t {
                return Err(format!(
                    "key {i}: t = {} does not follow t = {} (times must increase)",
                    k.t,
                    keys[i - 1].t
                ));
            }
            if k.fov.is_some() != keys[0].fov.is_some() {
                return Err(format!("key {i}: give fov in every key or in none"));
            }
            if k.zoom.is_some() != keys[0].zoom.is_some() {
                return Err(format!("key {i}: give zoom in every key or in none"));
            }
            if k.k.as_ref().map(Vec::len) != keys[0].k.as_ref().map(Vec::len) {
                return Err(format!(
                    "key {i}: give k in every key or in none, always with as many weights"
                ));
            }
        }
        let (t0, t1) = (keys[0].t, keys[keys.len() - 1].t);
        let times: Vec<f64> = match (file.frames, file.fps) {
            (Some(_), Some(_)) => return Err("give frames or fps, not both".into()),
            (None, None) => return Err("give frames (a count) or fps (frames per t unit)".into()),
            (Some(n), None) => {
                if n == 0 || n > MAX_FRAMES {
                    return Err(format!("frames {n}: need 1..={MAX_FRAMES}"));
                }
                // Both ends are frames: the last frame is the last key.
                let span = (n - 1).max(1) as f64;
                (0..n).map(|i| t0 + (t1 - t0) * i as f64 / span).collect()
            }
            (None, Some(fps)) => {
                if !(fps > 0.0 && fps.is_finite()) {
                    return Err(format!("fps {fps} is not a positive number"));
                }
                let n = ((t1 - t0) * fps + 1e-9).floor() + 1.0;
                if n > MAX_FRAMES as f64 {
                    return Err(format!("{n} frames: at most {MAX_FRAMES}"));
                }
                (0..n as usize).map(|i| t0 + i as f64 / fps).collect()
            }
        };
        let t: Vec<f64> = keys.iter().map(|k| k.t).collect();
        let channel = |f: &dyn Fn(&KeyFile) -> f64| {
            MonotoneCubic::new(&t, &keys.iter().map(f).collect::<Vec<_>>())
        };
        let theta = channel(&|k| k.theta);
        let phi = channel(&|k| k.phi);
        let fov = keys[0].fov.map(|_| channel(&|k| k.fov.unwrap_or(0.0)));
        let zoom = keys[0].zoom.map(|_| channel(&|k| k.zoom.unwrap_or(1.0)));
        let weights: Option<Vec<MonotoneCubic>> = keys[0].k.as_ref().map(|w| {
            (0..w.len())
                .map(|i| channel(&|k| k.k.as_ref().map_or(0.0, |w| w[i])))
                .collect()
        });
        let views = times
            .iter()
            .map(|&x| View {
                theta: theta.at(x),
                phi: phi.at(x),
                fov: fov.as_ref().map(|c| c.at(x)),
                zoom: zoom.as_ref().map(|c| c.at(x)),
                k: weights
                    .as_ref()
                    .map(|w| w.iter().map(|c| c.at(x).max(0.0)).collect()),
            })
            .collect();
        let fps = file.fps.unwrap_or(DEFAULT_FPS);
        Ok(CameraPath { views, fps })
    }
}

/// The monotone cubic Hermite interpolant (Fritsch–Carlson) of points (tᵢ, yᵢ), tᵢ
/// increasing; constant before the first and after the last point.
#[derive(Clone, Debug)]
pub struct MonotoneCubic {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Tangents dy/dt at the points.
    m: Vec<f64>,
}

impl MonotoneCubic {
    /// The interpolant of `y` at times `t` (same length ≥ 1, `t` strictly increasing).
    pub fn new(t: &[f64], y: &[f64]) -> MonotoneCubic {
        assert!(!t.is_empty() && t.len() == y.len(), "one value per time");
        let n = t.len();
        let d: Vec<f64> = (0..n.saturating_sub(1))
            .map(|i| (y[i + 1] - y[i]) / (t[i + 1] - t[i]))
            .collect();
        let mut m = vec![0.0; n];
        if n >= 2 {
            m[0] = d[0];
            m[n - 1] = d[n - 2];
            for i in 1..n - 1 {
                // A local extremum (or a flat side) gets a flat tangent: no overshoot.
                m[i] = if d[i - 1] * d[i] > 0.0 {
                    (d[i - 1] + d[i]) * 0.5
                } else {
                    0.0
                };
            }
            for i in 0..n - 1 {
                if d[i] == 0.0 {
                    m[i] = 0.0;
                    m[i + 1] = 0.0;
                    continue;
                }
                let (a, b) = (m[i] / d[i], m[i + 1] / d[i]);
                let r = a * a + b * b;
                if r > 9.0 {
                    let tau = 3.0 / r.sqrt();
                    m[i] = tau * a * d[i];
                    m[i + 1] = tau * b * d[i];
                }
            }
        }
        MonotoneCubic {
            t: t.to_vec(),
            y: y.to_vec(),
            m,
        }
    }

    /// The value at time `x`.
    pub fn at(&self, x: f64) -> f64 {
        let (t, y, m) = (&self.t, &self.y, &self.m);
        let n = t.len();
        if x <= t[0] {
            return y[0];
        }
        if x >= t[n - 1] {
            return y[n - 1];
        }
        let i = t.partition_point(|&ti| ti <= x) - 1;
        let h = t[i + 1] - t[i];
        let s = (x - t[i]) / h;
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        h00 * y[i] + h10 * h * m[i] + h01 * y[i + 1] + h11 * h * m[i + 1]
    }
}

/// `A..B` (half-open) of a run of `n` frames; `None` is the whole run. B may be omitted
/// (`A..`: to the end).
pub fn parse_frame_range(s: Option<&str>, n: usize) -> Result<std::ops::Range<usize>> {
    let Some(s) = s else { return Ok(0..n) };
    let bad = |why: &str| Error::setting(Setting::FrameRange, format!("'{s}': {why}"));
    let (a, b) = s.split_once("..").ok_or_else(|| bad("not A..B"))?;
    let a: usize = a
        .trim()
        .parse()
        .map_err(|_| bad("A is not a frame number"))?;
    let b: usize = match b.trim() {
        "" => n,
        b => b.parse().map_err(|_| bad("B is not a frame number"))?,
    };
    if a >= b {
        return Err(bad("empty: A must be less than B"));
    }
    if b > n {
        return Err(bad(&format!("the run has {n} frames")));
    }
    Ok(a..b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_closes_the_loop_exactly() {
        let p = CameraPath::orbit(70.0, -90.0, 36).unwrap();
        assert_eq!(p.views.len(), 36);
        assert_eq!(p.views[0].phi, -90.0);
        assert!((p.views[9].phi - 0.0).abs() < 1e-12);
        // The step between frames is the same, and frame 36 would be frame 0 + 360°.
        let step = p.views[1].phi - p.views[0].phi;
        assert!((step - 10.0).abs() < 1e-12);
        assert!((p.views[35].phi + step - (p.views[0].phi + 360.0)).abs() < 1e-12);
        assert!(p.views.iter().all(|v| v.theta == 70.0));
        assert!(CameraPath::orbit(0.0, 0.0, 0).is_err());
    }

    #[test]
    fn spline_passes_through_keys_and_never_overshoots() {
        let t = [0.0, 1.0, 2.0, 4.0, 5.0];
        let y = [0.0, 10.0, 10.0, 3.0, 30.0];
        let c = MonotoneCubic::new(&t, &y);
        for (ti, yi) in t.iter().zip(y) {
            assert!((c.at(*ti) - yi).abs() < 1e-12);
        }
        // Between two keys the value stays between them (monotone), and a held value holds.
        for i in 0..t.len() - 1 {
            let (lo, hi) = (y[i].min(y[i + 1]), y[i].max(y[i + 1]));
            for s in 1..100 {
                let x = t[i] + (t[i + 1] - t[i]) * s as f64 / 100.0;
                let v = c.at(x);
                assert!(
                    v >= lo - 1e-12 && v <= hi + 1e-12,
                    "{x}: {v} outside [{lo}, {hi}]"
                );
            }
        }
        assert_eq!(c.at(1.5), 10.0);
        // Smooth: no jump in slope at an inner key.
        let e = 1e-6;
        let left = (c.at(4.0) - c.at(4.0 - e)) / e;
        let right = (c.at(4.0 + e) - c.at(4.0)) / e;
        assert!(
            (left - right).abs() < 1e-3 * left.abs().max(1.0),
            "{left} {right}"
        );
    }

    #[test]
    fn path_file_frames_and_fps() {
        let text = r#"{ "frames": 5, "keys": [
            {"t": 0, "theta": 90, "phi": 0, "fov": 30, "zoom": 1, "k": [1, 0]},
            {"t": 2, "theta": 60, "phi": 180, "fov": 40, "zoom": 3, "k": [0, 2]} ] }"#;
        let p = CameraPath::parse(text).unwrap();
        assert_eq!(p.views.len(), 5);
        assert_eq!(p.views[0].theta, 90.0);
        assert_eq!(p.views[4].phi, 180.0);
        assert_eq!(p.views[4].fov, Some(40.0));
        assert_eq!(p.views[2].zoom, Some(2.0));
        assert_eq!(p.views[4].zoom, Some(3.0));
        assert_eq!(p.views[2].k.as_ref().unwrap(), &vec![0.5, 1.0]);
        let q = CameraPath::parse(&text.replace("\"frames\": 5", "\"fps\": 10")).unwrap();
        assert_eq!(q.views.len(), 21);
        assert_eq!(q.fps, 10.0);
    }

    #[test]
    fn bad_path_files_say_why() {
        for (bad, why) in [
            (r#"{"frames": 3, "keys": []}"#, "at least one key"),
            (
                r#"{"frames": 3, "keys": [{"t": 1, "theta": 0, "phi": 0}, {"t": 1, "theta": 0, "phi": 0}]}"#,
                "times must increase",
            ),
            (
                r#"{"frames": 3, "keys": [{"t": 0, "theta": 0, "phi": 0, "fov": 30}, {"t": 1, "theta": 0, "phi": 0}]}"#,
                "fov in every key",
            ),
            (
                r#"{"keys": [{"t": 0, "theta": 0, "phi": 0}]}"#,
                "give frames",
            ),
            (
                r#"{"frames": 2, "keys": [{"t": 0, "theta": 0, "phi": 0, "distance": 2}]}"#,
                "unknown field",
            ),
            (
                r#"{"frames": 2, "keys": [{"t": 0, "theta": 0, "phi": 0, "zoom": 0}]}"#,
                "zoom 0 is not a positive number",
            ),
            (
                r#"{"frames": 3, "keys": [{"t": 0, "theta": 0, "phi": 0, "zoom": 2}, {"t": 1, "theta": 0, "phi": 0}]}"#,
                "zoom in every key",
            ),
            (
                r#"{"frames": 2, "keys": [{"t": 0, "theta": 0, "phi": 0, "k": [-1]}]}"#,
                "≥ 0",
            ),
        ] {
            let e = CameraPath::parse(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn frame_ranges() {
        assert_eq!(parse_frame_range(None, 10).unwrap(), 0..10);
        assert_eq!(parse_frame_range(Some("2..5"), 10).unwrap(), 2..5);
        assert_eq!(parse_frame_range(Some("7.."), 10).unwrap(), 7..10);
        for bad in ["5..5", "3..11", "x..2", "4"] {
            assert!(parse_frame_range(Some(bad), 10).is_err(), "{bad}");
        }
    }
}
