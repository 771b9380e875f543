//! ParaView colour-map presets (the JSON of "Export presets", and the older XML
//! `<ColorMap>` files) read as a TF family of one basis, so that POFs work with them.
//!
//! - Colour: `RGBPoints` (x, r, g, b, …) or XML `<Point x r g b>`, interpolated in the
//!   preset's `ColorSpace` (`RGB`, `HSV`, `Lab`, `Diverging`; the XML `space` attribute) and
//!   resampled into the family's linear-RGB points (16 per segment for the non-RGB spaces).
//! - Opacity: `Points` (x, opacity, midpoint, sharpness, …; midpoint and sharpness are
//!   ignored: linear) or XML `o`, taken as opacity per unit world length and capped at
//!   [`MAX_PRESET_OPACITY`]; a preset with no opacity ramps linearly from 0 at its first
//!   position to [`DEFAULT_RAMP_OPACITY`] at its last.
//! - Range: the preset's positions are data values, unless a range (`--range LO HI`) is
//!   given: then the colour points' first..last position is mapped linearly onto LO..HI.

use super::{Basis, TfFamily};

/// The highest opacity per unit length a preset point keeps (the family needs a < 1).
pub const MAX_PRESET_OPACITY: f64 = 0.99;

/// The top of the opacity ramp given to presets without opacity points.
pub const DEFAULT_RAMP_OPACITY: f64 = 0.2;

/// Points per segment when a non-RGB colour space is resampled into RGB.
const RESAMPLE: usize = 16;

/// Whether `text` looks like a ParaView preset rather than the project's TF format.
pub fn is_preset(text: &str) -> bool {
    let t = text.trim_start();
    if t.starts_with('<') {
        return true;
    }
    match serde_json::from_str::<serde_json::Value>(t) {
        Ok(serde_json::Value::Array(_)) => true,
        Ok(v) => v.get("RGBPoints").is_some(),
        Err(_) => false,
    }
}

/// Reads a preset (JSON or XML; the first colour map of a list), with an optional range.
pub fn parse_preset(text: &str, range: Option<(f64, f64)>) -> Result<TfFamily, String> {
    let p = if text.trim_start().starts_with('<') {
        from_xml(text)?
    } else {
        from_json(text)?
    };
    p.into_family(range)
}

/// A preset as read, before mapping.
struct Preset {
    name: String,
    space: String,
    /// (x, [r, g, b]).
    color: Vec<(f64, [f64; 3])>,
    /// (x, opacity), may be empty (no opacity given).
    opacity: Vec<(f64, f64)>,
}

fn from_json(text: &str) -> Result<Preset, String> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("invalid preset JSON: {e}"))?;
    let v = match v {
        serde_json::Value::Array(list) => {
            list.into_iter().next().ok_or("the preset list is empty")?
        }
        v => v,
    };
    let nums = |key: &str| -> Result<Option<Vec<f64>>, String> {
        match v.get(key) {
            None => Ok(None),
            Some(serde_json::Value::Array(a)) => a
                .iter()
                .map(|x| {
                    x.as_f64()
                        .filter(|x| x.is_finite())
                        .ok_or(format!("{key} holds a value that is not a finite number"))
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some),
            Some(_) => Err(format!("{key} is not a list of numbers")),
        }
    };
    let rgb = nums("RGBPoints")?.ok_or("no RGBPoints")?;
    if rgb.is_empty() {
        return Err("RGBPoints is empty".into());
    }
    if rgb.len() % 4 != 0 {
        return Err(format!(
            "RGBPoints holds {} numbers, not (x, r, g, b) quadruples",
            rgb.len()
        ));
    }
    let color = rgb.chunks(4).map(|c| (c[0], [c[1], c[2], c[3]])).collect();
    let opacity = match nums("Points")? {
        None => Vec::new(),
        Some(p) if p.is_empty() => return Err("Points (opacity) is empty".into()),
        Some(p) if p.len() % 4 != 0 => {
            return Err(format!(
                "Points holds {} numbers, not (x, opacity, midpoint, sharpness) quadruples",
                p.len()
            ))
        }
        Some(p) => p.chunks(4).map(|c| (c[0], c[1])).collect(),
    };
    let space = match v.get("ColorSpace") {
        None => "RGB".to_string(),
        Some(s) => s.as_str().ok_or("ColorSpace is not a string")?.to_string(),
    };
    let name = v
        .get("Name")
        .and_then(|n| n.as_str())
        .unwrap_or("preset")
        .to_string();
    Ok(Preset {
        name,
        space,
        color,
        opacity,
    })
}

/// The attributes of every `<tag …>` element in `text`, in order (a small reader for the
/// flat, attribute-only XML ParaView writes; no entities beyond the five predefined).
fn elements<'a>(text: &'a str, tag: &str) -> Vec<Vec<(&'a str, String)>> {
    let open = format!("<{tag}");
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find(&open) {
        let after = &rest[i + open.len()..];
        // `<ColorMapX` is another tag.
        if !after.starts_with(|c: char| c.is_whitespace() || c == '>' || c == '/') {
            rest = after;
            continue;
        }
        let end = after.find('>').unwrap_or(after.len());
        let mut attrs = Vec::new();
        let mut a = &after[..end];
        while let Some(eq) = a.find('=') {
            let key = a[..eq].trim();
            let val = a[eq + 1..].trim_start();
            let Some(q) = val.chars().next().filter(|c| *c == '"' || *c == '\'') else {
                break;
            };
            let Some(close) = val[1..].find(q) else { break };
            let raw = &val[1..1 + close];
            let unescaped = raw
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&quot;", "\"")
                .replace("&apos;", "'")
                .replace("&amp;", "&");
            attrs.push((key, unescaped));
            a = &val[close + 2..];
        }
        out.push(attrs);
        rest = &after[end..];
    }
    out
}

fn from_xml(text: &str) -> Result<Preset, String> {
    let maps = elements(text, "ColorMap");
    let map = maps.first().ok_or("no <ColorMap> element")?;
    let attr = |el: &[(&str, String)], key: &str| {
        el.iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v.clone())
    };
    // Only the first colour map's points.
    let start = text.find("<ColorMap").unwrap_or(0);
    let body = &text[start..];
    let body = &body[..body.find("</ColorMap>").unwrap_or(body.len())];
    let points = elements(body, "Point");
    if points.is_empty() {
        return Err("the <ColorMap> has no <Point> elements".into());
    }
    let mut color = Vec::new();
    let mut opacity = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let num = |key: &str| -> Result<Option<f64>, String> {
            attr(p, key)
                .map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or(format!("<Point> {i}: {key}=\"{v}\" is not a finite number"))
                })
                .transpose()
        };
        let need = |key: &str| num(key)?.ok_or(format!("<Point> {i} has no {key}"));
        let x = need("x")?;
        color.push((x, [need("r")?, need("g")?, need("b")?]));
        if let Some(o) = num("o")? {
            opacity.push((x, o));
        }
    }
    if !opacity.is_empty() && opacity.len() != color.len() {
        return Err("some <Point> elements have an opacity (o) and some do not".into());
    }
    Ok(Preset {
        name: attr(map, "name").unwrap_or_else(|| "preset".into()),
        space: attr(map, "space").unwrap_or_else(|| "RGB".into()),
        color,
        opacity,
    })
}

impl Preset {
    fn into_family(self, range: Option<(f64, f64)>) -> Result<TfFamily, String> {
        let space = Space::parse(&self.space)?;
        let sorted = |xs: &mut dyn Iterator<Item = f64>, what: &str| -> Result<(), String> {
            let xs: Vec<f64> = xs.collect();
            match xs.windows(2).position(|w| w[1] < w[0]) {
                Some(i) => Err(format!(
                    "{what} positions are not monotonic: {} follows {}",
                    xs[i + 1],
                    xs[i]
                )),
                None => Ok(()),
            }
        };
        sorted(&mut self.color.iter().map(|p| p.0), "colour")?;
        sorted(&mut self.opacity.iter().map(|p| p.0), "opacity")?;
        if let Some((i, c)) = self
            .color
            .iter()
            .enumerate()
            .find(|(_, c)| c.1.iter().any(|v| !(0.0..=1.0).contains(v)))
        {
            return Err(format!("colour point {i} at {} is outside [0, 1]", c.0));
        }
        if let Some((x, o)) = self.opacity.iter().find(|p| !(0.0..=1.0).contains(&p.1)) {
            return Err(format!("opacity {o} at {x} is outside [0, 1]"));
        }
        let (x0, x1) = (self.color[0].0, self.color[self.color.len() - 1].0);
        let map: Box<dyn Fn(f64) -> f64> = match range {
            None => Box::new(|x| x),
            Some((lo, hi)) => {
                // `lo < hi`, both finite: `TfFamily::load_with_range` checked.
                if x1 <= x0 {
                    return Err("the preset's positions span nothing: cannot map a range".into());
                }
                Box::new(move |x| lo + (x - x0) / (x1 - x0) * (hi - lo))
            }
        };
        let mut color: Vec<(f64, [f64; 3])> = Vec::new();
        for w in self.color.windows(2) {
            let n = if space == Space::Rgb { 1 } else { RESAMPLE };
            for s in 0..n {
                let t = s as f64 / n as f64;
                color.push((
                    map(w[0].0 + (w[1].0 - w[0].0) * t),
                    space.mix(w[0].1, w[1].1, t),
                ));
            }
        }
        let last = self.color[self.color.len() - 1];
        color.push((map(last.0), last.1));
        let opacity: Vec<(f64, f64)> = if self.opacity.is_empty() {
            vec![(map(x0), 0.0), (map(x1), DEFAULT_RAMP_OPACITY)]
        } else {
            self.opacity
                .iter()
                .map(|&(x, o)| (map(x), o.min(MAX_PRESET_OPACITY)))
                .collect()
        };
        Ok(TfFamily {
            bases: vec![Basis {
                name: self.name,
                opacity,
                color,
            }],
            weights: vec![1.0],
        })
    }
}

/// A colour space colours are interpolated in.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Space {
    Rgb,
    Hsv,
    Lab,
    /// Moreland's diverging interpolation through Msh (ParaView's "Diverging").
    Diverging,
}

impl Space {
    fn parse(s: &str) -> Result<Space, String> {
        match s.to_ascii_lowercase().as_str() {
            "rgb" => Ok(Space::Rgb),
            "hsv" => Ok(Space::Hsv),
            "lab" | "cielab" => Ok(Space::Lab),
            "diverging" => Ok(Space::Diverging),
            _ => Err(format!(
                "unknown colour space '{s}' (RGB, HSV, Lab and Diverging are read)"
            )),
        }
    }

    /// The colour at `t` ∈ [0, 1) between `a` and `b`.
    fn mix(self, a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
        let lerp = |p: [f64; 3], q: [f64; 3]| [0, 1, 2].map(|i| p[i] + (q[i] - p[i]) * t);
        let out = match self {
            Space::Rgb => lerp(a, b),
            Space::Hsv => {
                let (mut p, q) = (rgb_to_hsv(a), rgb_to_hsv(b));
                // The shorter way round the hue circle, as ParaView does.
                if (q[0] - p[0]).abs() > 0.5 {
                    p[0] += if q[0] > p[0] { 1.0 } else { -1.0 };
                }
                let mut h = lerp(p, q);
                h[0] = h[0].rem_euclid(1.0);
                hsv_to_rgb(h)
            }
            Space::Lab => lab_to_rgb(lerp(rgb_to_lab(a), rgb_to_lab(b))),
            Space::Diverging => diverging(a, b, t),
        };
        out.map(|v| v.clamp(0.0, 1.0))
    }
}

fn rgb_to_hsv([r, g, b]: [f64; 3]) -> [f64; 3] {
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    let d = max - min;
    let h = if d == 0.0 {
        0.0
    } else if max == r {
        ((g - b) / d).rem_euclid(6.0) / 6.0
    } else if max == g {
        ((b - r) / d + 2.0) / 6.0
    } else {
        ((r - g) / d + 4.0) / 6.0
    };
    let s = if max == 0.0 { 0.0 } else { d / max };
    [h, s, max]
}

fn hsv_to_rgb([h, s, v]: [f64; 3]) -> [f64; 3] {
    let h6 = h * 6.0;
    let i = h6.floor();
    let f = h6 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    match i as i64 % 6 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    }
}

// CIELAB with the D65 white, from sRGB (as vtkMath's RGBToLab).
const WHITE: [f64; 3] = [0.9505, 1.0, 1.089];

fn rgb_to_lab(c: [f64; 3]) -> [f64; 3] {
    let lin = c.map(|v| {
        if v > 0.04045 {
            ((v + 0.055) / 1.055).powf(2.4)
        } else {
            v / 12.92
        }
    });
    let xyz = [
        0.4124 * lin[0] + 0.3576 * lin[1] + 0.1805 * lin[2],
        0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2],
        0.0193 * lin[0] + 0.1192 * lin[1] + 0.9505 * lin[2],
    ];
    let f = |t: f64| {
        if t > 0.008856 {
            t.cbrt()
        } else {
            7.787 * t + 16.0 / 116.0
        }
    };
    let [fx, fy, fz] = [0, 1, 2].map(|i| f(xyz[i] / WHITE[i]));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

fn lab_to_rgb([l, a, b]: [f64; 3]) -> [f64; 3] {
    let fy = (l + 16.0) / 116.0;
    let fs = [fy + a / 500.0, fy, fy - b / 200.0];
    let xyz = [0, 1, 2].map(|i| {
        let f = fs[i];
        let t = if f.powi(3) > 0.008856 {
            f.powi(3)
        } else {
            (f - 16.0 / 116.0) / 7.787
        };
        t * WHITE[i]
    });
    let lin = [
        3.2406 * xyz[0] - 1.5372 * xyz[1] - 0.4986 * xyz[2],
        -0.9689 * xyz[0] + 1.8758 * xyz[1] + 0.0415 * xyz[2],
        0.0557 * xyz[0] - 0.2040 * xyz[1] + 1.0570 * xyz[2],
    ];
    lin.map(|v| {
        if v > 0.0031308 {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        } else {
            12.92 * v
        }
    })
}

fn lab_to_msh([l, a, b]: [f64; 3]) -> [f64; 3] {
    let m = (l * l + a * a + b * b).sqrt();
    let s = if m > 0.001 {
        (l / m).clamp(-1.0, 1.0).acos()
    } else {
        0.0
    };
    let h = if s > 0.001 { b.atan2(a) } else { 0.0 };
    [m, s, h]
}

fn msh_to_lab([m, s, h]: [f64; 3]) -> [f64; 3] {
    [m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()]
}

/// The hue an unsaturated end takes toward a saturated colour (Moreland 2009).
fn adjust_hue([m, s, h]: [f64; 3], m_unsat: f64) -> f64 {
    if m >= m_unsat - 0.1 {
        return h;
    }
    let spin = s * (m_unsat * m_unsat - m * m).sqrt() / (m * s.sin());
    if h > -std::f64::consts::FRAC_PI_3 {
        h + spin
    } else {
        h - spin
    }
}

/// Moreland's diverging interpolation from `a` to `b` at `t`, as ParaView's "Diverging".
fn diverging(a: [f64; 3], b: [f64; 3], mut t: f64) -> [f64; 3] {
    let (mut p, mut q) = (lab_to_msh(rgb_to_lab(a)), lab_to_msh(rgb_to_lab(b)));
    let mut dh = (p[2] - q[2]).abs();
    if dh > std::f64::consts::PI {
        dh = 2.0 * std::f64::consts::PI - dh;
    }
    // Two saturated, distinct hues pass through white in the middle.
    if p[1] > 0.05 && q[1] > 0.05 && dh > std::f64::consts::FRAC_PI_3 {
        let mid = p[0].max(q[0]).max(88.0);
        if t < 0.5 {
            q = [mid, 0.0, 0.0];
            t *= 2.0;
        } else {
            p = [mid, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if p[1] < 0.05 && q[1] > 0.05 {
        p[2] = adjust_hue(q, p[0]);
    } else if q[1] < 0.05 && p[1] > 0.05 {
        q[2] = adjust_hue(p, q[0]);
    }
    let msh = [0, 1, 2].map(|i| p[i] + (q[i] - p[i]) * t);
    lab_to_rgb(msh_to_lab(msh))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lab_round_trips() {
        for c in [[0.2, 0.4, 0.9], [1.0, 1.0, 1.0], [0.7, 0.1, 0.05]] {
            let back = lab_to_rgb(rgb_to_lab(c));
            assert!(
                (0..3).all(|i| (back[i] - c[i]).abs() < 2e-3),
                "{c:?} {back:?}"
            );
            let hsv = hsv_to_rgb(rgb_to_hsv(c));
            assert!(
                (0..3).all(|i| (hsv[i] - c[i]).abs() < 1e-12),
                "{c:?} {hsv:?}"
            );
        }
    }

    #[test]
    fn diverging_passes_through_near_white() {
        // ParaView's Cool to Warm ends.
        let (cool, warm) = ([0.23, 0.299, 0.754], [0.706, 0.016, 0.15]);
        let mid = diverging(cool, warm, 0.5);
        assert!(mid.iter().all(|&v| v > 0.8), "{mid:?}");
        let end = diverging(cool, warm, 0.0);
        assert!((0..3).all(|i| (end[i] - cool[i]).abs() < 2e-3), "{end:?}");
    }
}
