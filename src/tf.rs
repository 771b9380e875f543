//! The transfer-function family: bases of piecewise-linear opacity and colour, weights kᵢ,
//! and per-frame extinction tables at the data type's resolution.
//!
//! A basis' extinction is σᵢ(v) = −ln(1 − aᵢ(v)) per unit world length; the member with
//! weights kᵢ has σ(v) = Σ kᵢσᵢ(v) and colour Σ kᵢσᵢcᵢ / Σ kᵢσᵢ (the contract).

use crate::error::{Error, Result};
use pofvol_bricks::{Dtype, Header};
use serde::Deserialize;
use std::path::Path;

/// Most bases a family may have.
pub const MAX_BASES: usize = 8;

/// Fewest table entries over an integer volume's value range.
pub const MIN_INTEGER_ENTRIES: usize = 1024;

/// Bins of the table over a float volume's value range.
pub const F32_TABLE_BINS: usize = 4096;

/// One basis: opacity per unit length and colour, piecewise linear in the data value.
#[derive(Clone, Debug, PartialEq)]
pub struct Basis {
    /// Name from the file (for messages).
    pub name: String,
    /// (value, opacity per unit length in [0, 1)), sorted; zero outside the first and last.
    pub opacity: Vec<(f64, f64)>,
    /// (value, linear RGB in [0, 1]), sorted; clamped at the ends.
    pub color: Vec<(f64, [f64; 3])>,
}

impl Basis {
    /// Opacity per unit length at `v`: piecewise linear, zero outside the points.
    pub fn opacity_at(&self, v: f64) -> f64 {
        let p = &self.opacity;
        if p.is_empty() || v.is_nan() || v < p[0].0 || v > p[p.len() - 1].0 {
            return 0.0;
        }
        let i = p.partition_point(|q| q.0 <= v);
        if i == 0 {
            return p[0].1;
        }
        if i >= p.len() {
            return p[p.len() - 1].1;
        }
        let (a, b) = (p[i - 1], p[i]);
        if b.0 == a.0 {
            return b.1;
        }
        a.1 + (b.1 - a.1) * (v - a.0) / (b.0 - a.0)
    }

    /// Extinction per unit length at `v`: −ln(1 − a(v)).
    pub fn sigma_at(&self, v: f64) -> f64 {
        -(-self.opacity_at(v)).ln_1p()
    }

    /// Colour at `v`, clamped at the ends.
    pub fn color_at(&self, v: f64) -> [f64; 3] {
        let p = &self.color;
        if v.is_nan() || v <= p[0].0 {
            return p[0].1;
        }
        if v >= p[p.len() - 1].0 {
            return p[p.len() - 1].1;
        }
        let i = p.partition_point(|q| q.0 <= v);
        let (a, b) = (p[i - 1], p[i]);
        if b.0 == a.0 {
            return b.1;
        }
        let t = (v - a.0) / (b.0 - a.0);
        [0, 1, 2].map(|c| a.1[c] + (b.1[c] - a.1[c]) * t)
    }
}

/// A transfer-function family: its bases and the weights from the file.
#[derive(Clone, Debug, PartialEq)]
pub struct TfFamily {
    /// The bases, in file order.
    pub bases: Vec<Basis>,
    /// Weights kᵢ from the file (default 1 each).
    pub weights: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TfFile {
    bases: Vec<BasisFile>,
    #[serde(default)]
    weights: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BasisFile {
    #[serde(default)]
    name: Option<String>,
    opacity: Vec<Vec<f64>>,
    #[serde(default)]
    color: Option<Vec<Vec<f64>>>,
}

impl TfFamily {
    /// Reads and validates a TF file; every fault names the file.
    pub fn load(path: &Path) -> Result<TfFamily> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::new(path.display(), format!("cannot read TF file: {e}")))?;
        TfFamily::parse(&text).map_err(|m| Error::new(path.display(), m))
    }

    /// Parses and validates TF JSON (the contract's format).
    pub fn parse(text: &str) -> std::result::Result<TfFamily, String> {
        let file: TfFile =
            serde_json::from_str(text).map_err(|e| format!("invalid TF JSON: {e}"))?;
        if file.bases.is_empty() {
            return Err("a TF needs at least one basis".into());
        }
        if file.bases.len() > MAX_BASES {
            return Err(format!("at most {MAX_BASES} bases"));
        }
        let mut bases = Vec::new();
        for (i, b) in file.bases.into_iter().enumerate() {
            let name = b.name.unwrap_or_else(|| format!("basis {i}"));
            let at = |what: &str| format!("basis '{name}': {what}");
            if b.opacity.is_empty() {
                return Err(at("opacity needs at least one point"));
            }
            let mut opacity = Vec::new();
            for p in &b.opacity {
                if p.len() != 2 || p.iter().any(|x| !x.is_finite()) {
                    return Err(at(
                        "opacity points must be [value, opacity] of finite numbers",
                    ));
                }
                if !(0.0..1.0).contains(&p[1]) {
                    return Err(at(&format!(
                        "opacity {} at value {} is outside [0, 1)",
                        p[1], p[0]
                    )));
                }
                opacity.push((p[0], p[1]));
            }
            if opacity.windows(2).any(|w| w[1].0 < w[0].0) {
                return Err(at("opacity points are not sorted by value"));
            }
            let color_pts = b
                .color
                .unwrap_or_else(|| vec![vec![opacity[0].0, 1.0, 1.0, 1.0]]);
            if color_pts.is_empty() {
                return Err(at("color needs at least one point"));
            }
            let mut color = Vec::new();
            for p in &color_pts {
                if p.len() != 4 || p.iter().any(|x| !x.is_finite()) {
                    return Err(at(
                        "color points must be [value, r, g, b] of finite numbers",
                    ));
                }
                if p[1..].iter().any(|c| !(0.0..=1.0).contains(c)) {
                    return Err(at(&format!("colour at value {} is outside [0, 1]", p[0])));
                }
                color.push((p[0], [p[1], p[2], p[3]]));
            }
            if color.windows(2).any(|w| w[1].0 < w[0].0) {
                return Err(at("color points are not sorted by value"));
            }
            bases.push(Basis {
                name,
                opacity,
                color,
            });
        }
        let weights = match file.weights {
            Some(w) => {
                check_weights(&w, bases.len())?;
                w
            }
            None => vec![1.0; bases.len()],
        };
        Ok(TfFamily { bases, weights })
    }

    /// Parses `--k k0,k1,...` against this family.
    pub fn parse_weights(&self, s: &str) -> Result<Vec<f64>> {
        let w: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| {
                Error::new(
                    "--k",
                    format!("'{s}' is not a comma-separated list of numbers"),
                )
            })?;
        check_weights(&w, self.bases.len()).map_err(|m| Error::new("--k", m))?;
        Ok(w)
    }

    /// A hash of the bases (not the weights): POFs computed for one family serve all weights.
    pub fn bases_hash(&self) -> u64 {
        // FNV-1a over the exact bits: any change of a point invalidates stored POFs.
        let mut h: u64 = 0xcbf29ce484222325;
        let mut eat = |x: u64| {
            for b in x.to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        };
        eat(self.bases.len() as u64);
        for b in &self.bases {
            eat(b.opacity.len() as u64);
            for p in &b.opacity {
                eat(p.0.to_bits());
                eat(p.1.to_bits());
            }
        }
        h
    }
}

fn check_weights(w: &[f64], bases: usize) -> std::result::Result<(), String> {
    if w.len() != bases {
        return Err(format!("{} weights given for {bases} bases", w.len()));
    }
    if let Some(k) = w.iter().find(|k| !k.is_finite() || **k < 0.0) {
        return Err(format!("weight {k} is not a finite number ≥ 0"));
    }
    Ok(())
}

/// The value axis of the tables: entry e is at value `lo + e / scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableAxis {
    /// Value of entry 0.
    pub lo: f32,
    /// Entries per unit of value.
    pub scale: f32,
    /// Number of entries (≥ 2).
    pub len: usize,
}

impl TableAxis {
    /// The axis for a store: integer types get at least `MIN_INTEGER_ENTRIES` entries over
    /// the store's value range, a whole number per value (casters read the nearest entry,
    /// so this bounds the value error by 1/(2·scale)); floats get `F32_TABLE_BINS`.
    pub fn for_store(h: &Header) -> TableAxis {
        let (lo, hi) = (h.value_min as f64, h.value_max as f64);
        match h.dtype {
            Dtype::U8 | Dtype::U16 | Dtype::I16 => {
                let range = (hi - lo).max(1.0);
                let scale = (MIN_INTEGER_ENTRIES as f64 / range).ceil().clamp(1.0, 16.0);
                TableAxis {
                    lo: lo as f32,
                    scale: scale as f32,
                    len: (range * scale) as usize + 1,
                }
            }
            Dtype::F32 => {
                let span = (hi - lo).max(f64::MIN_POSITIVE);
                let len = F32_TABLE_BINS;
                TableAxis {
                    lo: lo as f32,
                    scale: ((len - 1) as f64 / span) as f32,
                    len,
                }
            }
        }
    }

    /// Value of entry `e`.
    pub fn value(&self, e: usize) -> f64 {
        self.lo as f64 + e as f64 / self.scale as f64
    }

    /// Table coordinate of value `v` (fractional, clamped to the table).
    #[inline]
    pub fn coord(&self, v: f32) -> f32 {
        ((v - self.lo) * self.scale).clamp(0.0, (self.len - 1) as f32)
    }

    /// Entries that values in [vmin, vmax] interpolate between.
    pub fn entry_range(&self, vmin: f32, vmax: f32) -> (usize, usize) {
        let a = self.coord(vmin).floor() as usize;
        let b = (self.coord(vmax).ceil() as usize).min(self.len - 1);
        (a, b)
    }
}

/// Per-basis extinction σᵢ and colour tabulated on one axis: built once per store and family.
#[derive(Clone, Debug)]
pub struct BasisTables {
    /// The value axis.
    pub axis: TableAxis,
    /// σᵢ per entry, per basis.
    pub sigma: Vec<Vec<f32>>,
    /// Colour per entry, per basis.
    pub color: Vec<Vec<[f32; 3]>>,
    /// Per basis, prefix counts of entries with σᵢ > 0 (emptiness of a value range in O(1)).
    nonzero_prefix: Vec<Vec<u32>>,
}

impl BasisTables {
    /// Tabulates `tf` on `axis`.
    pub fn new(tf: &TfFamily, axis: TableAxis) -> BasisTables {
        let mut sigma = Vec::new();
        let mut color = Vec::new();
        let mut nonzero_prefix = Vec::new();
        for b in &tf.bases {
            let s: Vec<f32> = (0..axis.len)
                .map(|e| b.sigma_at(axis.value(e)) as f32)
                .collect();
            let c: Vec<[f32; 3]> = (0..axis.len)
                .map(|e| b.color_at(axis.value(e)).map(|x| x as f32))
                .collect();
            let mut pre = Vec::with_capacity(axis.len + 1);
            pre.push(0u32);
            for &x in &s {
                pre.push(pre.last().unwrap() + (x > 0.0) as u32);
            }
            sigma.push(s);
            color.push(c);
            nonzero_prefix.push(pre);
        }
        BasisTables {
            axis,
            sigma,
            color,
            nonzero_prefix,
        }
    }

    /// Number of bases.
    pub fn bases(&self) -> usize {
        self.sigma.len()
    }

    /// Whether basis `i` has zero extinction for every value in [vmin, vmax].
    pub fn basis_empty(&self, i: usize, vmin: f32, vmax: f32) -> bool {
        let (a, b) = self.axis.entry_range(vmin, vmax);
        let p = &self.nonzero_prefix[i];
        p[b + 1] == p[a]
    }

    /// Whether a brick of values [vmin, vmax] is empty under weights `k`.
    pub fn empty(&self, k: &[f64], vmin: f32, vmax: f32) -> bool {
        (0..self.bases()).all(|i| k[i] == 0.0 || self.basis_empty(i, vmin, vmax))
    }

    /// The table one frame samples: weights `k`, samples `delta` world units apart.
    ///
    /// Each entry holds what one sample of that value does to a ray — its transmittance
    /// exp(−σΔ) and its premultiplied colour (1 − exp(−σΔ))·c — computed in f64, so the
    /// casters need no exp and no division per sample (VTK tabulates the same way). For
    /// huge kᵢ the exponent saturates to an opaque sample, never ∞ or NaN.
    pub fn combine(&self, k: &[f64], delta: f64) -> FrameTable {
        let n = self.axis.len;
        let mut entries = vec![[1f32, 0.0, 0.0, 0.0]; n];
        for (e, out) in entries.iter_mut().enumerate() {
            let mut sigma = 0f64;
            let mut sc = [0f64; 3];
            for i in 0..self.bases() {
                let s = k[i] * self.sigma[i][e] as f64;
                sigma += s;
                for c in 0..3 {
                    sc[c] += s * self.color[i][e][c] as f64;
                }
            }
            if sigma > 0.0 && sigma.is_finite() {
                let trans = (-sigma * delta).exp();
                let alpha = -(-sigma * delta).exp_m1();
                *out = [
                    trans as f32,
                    (alpha * sc[0] / sigma) as f32,
                    (alpha * sc[1] / sigma) as f32,
                    (alpha * sc[2] / sigma) as f32,
                ];
            } else if sigma > 0.0 {
                // σ overflowed f64: an opaque sample of the bases' mean colour.
                let w: f64 = (0..self.bases())
                    .filter(|&i| self.sigma[i][e] > 0.0)
                    .count()
                    .max(1) as f64;
                let mut c = [0f64; 3];
                for i in (0..self.bases()).filter(|&i| self.sigma[i][e] > 0.0) {
                    for ch in 0..3 {
                        c[ch] += self.color[i][e][ch] as f64 / w;
                    }
                }
                *out = [0.0, c[0] as f32, c[1] as f32, c[2] as f32];
            }
        }
        let mut opaque_prefix = Vec::with_capacity(n + 1);
        opaque_prefix.push(0u32);
        for e in &entries {
            opaque_prefix.push(opaque_prefix.last().unwrap() + (e[0] < 1.0) as u32);
        }
        FrameTable {
            axis: self.axis,
            entries,
            opaque_prefix,
            depth: std::sync::OnceLock::new(),
        }
    }
}

/// Range minima of a table in O(1) (a sparse table): per-basis σ for the POF precompute,
/// per-sample optical depth for the culling pass.
#[derive(Clone, Debug)]
pub struct RangeMin {
    levels: Vec<Vec<f32>>,
}

impl RangeMin {
    /// Builds the sparse table of `values`.
    pub fn new(values: &[f32]) -> RangeMin {
        let mut levels = vec![values.to_vec()];
        let mut w = 1;
        while 2 * w <= values.len() {
            let prev = levels.last().unwrap();
            let next: Vec<f32> = (0..=values.len() - 2 * w)
                .map(|i| prev[i].min(prev[i + w]))
                .collect();
            levels.push(next);
            w *= 2;
        }
        RangeMin { levels }
    }

    /// min of values[a..=b].
    pub fn min(&self, a: usize, b: usize) -> f32 {
        let len = b - a + 1;
        let k = (usize::BITS - 1 - len.leading_zeros()) as usize;
        let l = &self.levels[k];
        l[a].min(l[b + 1 - (1 << k)])
    }
}

/// The table one frame samples: per entry (transmittance, premultiplied r, g, b) of one
/// sample, for the frame's weights and step.
#[derive(Clone, Debug)]
pub struct FrameTable {
    /// The value axis.
    pub axis: TableAxis,
    /// (exp(−σΔ), αr, αg, αb) per entry.
    pub entries: Vec<[f32; 4]>,
    /// Prefix counts of entries that attenuate (transmittance < 1).
    opaque_prefix: Vec<u32>,
    /// Range minima of each entry's optical depth per sample, as the renderer accumulates
    /// it, less a margin for float rounding (`min_sample_depth`). Built on first use: only
    /// POF culling asks, and a frame without it need not pay for a log and a sparse table.
    depth: std::sync::OnceLock<RangeMin>,
}

impl FrameTable {
    /// The entry nearest value `v`.
    #[inline]
    pub fn lookup(&self, v: f32) -> [f32; 4] {
        self.entries[self.index(v)]
    }

    /// Index of the entry nearest value `v` (the SIMD caster computes the same in lanes).
    #[inline]
    pub fn index(&self, v: f32) -> usize {
        (self.axis.coord(v) + 0.5) as usize
    }

    /// A lower bound of the optical depth any one sample with a value in [vmin, vmax] adds
    /// to a ray: the least −ln(transmittance) over the entries such values can take, less
    /// 3·10⁻⁷ for the rounding of the f32 products the casters accumulate (each loses at
    /// most ~6·10⁻⁸ of depth). Saturated entries count as 10⁶.
    pub fn min_sample_depth(&self, vmin: f32, vmax: f32) -> f32 {
        let (a, b) = self.axis.entry_range(vmin, vmax);
        let depth = self.depth.get_or_init(|| {
            let d: Vec<f32> = self
                .entries
                .iter()
                .map(|e| {
                    if e[0] <= 0.0 {
                        1e6
                    } else {
                        ((-(e[0] as f64).ln() - 3e-7).max(0.0) as f32).min(1e6)
                    }
                })
                .collect();
            RangeMin::new(&d)
        });
        depth.min(a, b)
    }

    /// Whether every value in [vmin, vmax] is a transparent sample (skippable).
    pub fn transparent(&self, vmin: f32, vmax: f32) -> bool {
        let a = self.index(vmin);
        let b = self.index(vmax);
        self.opaque_prefix[b + 1] == self.opaque_prefix[a]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CTHEAD: &str = r#"{ "bases": [
        { "name": "skin", "opacity": [[900, 0.0], [1000, 0.05], [1200, 0.05], [1300, 0.0]],
          "color": [[900, 0.9, 0.6, 0.5], [1300, 0.9, 0.6, 0.5]] },
        { "name": "bone", "opacity": [[1400, 0.0], [2000, 0.8], [3272, 0.8]],
          "color": [[1400, 1.0, 1.0, 0.95], [3272, 1.0, 1.0, 0.95]] } ],
      "weights": [1.0, 1.0] }"#;

    #[test]
    fn parses_the_contract_example_and_evaluates() {
        let tf = TfFamily::parse(CTHEAD).unwrap();
        assert_eq!(tf.bases.len(), 2);
        let skin = &tf.bases[0];
        assert_eq!(skin.opacity_at(899.0), 0.0);
        assert!((skin.opacity_at(950.0) - 0.025).abs() < 1e-12);
        assert_eq!(skin.opacity_at(1301.0), 0.0);
        assert!((skin.sigma_at(1100.0) - (-(0.95f64).ln())).abs() < 1e-12);
        assert_eq!(tf.bases[1].color_at(5000.0), [1.0, 1.0, 0.95]);
    }

    #[test]
    fn rejects_bad_files_with_a_reason() {
        for (bad, why) in [
            (r#"{"bases": []}"#, "at least one"),
            (
                r#"{"bases": [{"opacity": [[10, 0.1], [5, 0.2]]}]}"#,
                "not sorted",
            ),
            (r#"{"bases": [{"opacity": [[10, 1.0]]}]}"#, "outside [0, 1)"),
            (
                r#"{"bases": [{"opacity": [[10, 0.5]], "color": [[0, 2, 0, 0]]}]}"#,
                "outside [0, 1]",
            ),
            (
                r#"{"bases": [{"opacity": [[10, 0.5]]}], "weights": [1, 2]}"#,
                "2 weights",
            ),
            (
                r#"{"bases": [{"opacity": [[10, 0.5]]}], "weights": [-1]}"#,
                "≥ 0",
            ),
            (r#"{"bases": [{"opacity": [[10, 0.5]]}"#, "invalid TF JSON"),
        ] {
            let e = TfFamily::parse(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn table_emptiness_and_combination() {
        let tf = TfFamily::parse(CTHEAD).unwrap();
        let axis = TableAxis {
            lo: 0.0,
            scale: 1.0,
            len: 3273,
        };
        let t = BasisTables::new(&tf, axis);
        assert!(t.empty(&[1.0, 1.0], 0.0, 899.0));
        assert!(!t.empty(&[1.0, 1.0], 0.0, 950.0));
        assert!(t.empty(&[0.0, 1.0], 950.0, 1100.0));
        let ft = t.combine(&[2.0, 0.5], 0.5);
        let e = ft.lookup(1100.0);
        let sigma = 2.0 * tf.bases[0].sigma_at(1100.0);
        assert!((e[0] as f64 - (-sigma * 0.5).exp()).abs() < 1e-6);
        assert!((e[1] as f64 - (1.0 - (-sigma * 0.5).exp()) * 0.9).abs() < 1e-6);
        // Extreme weights stay finite: opaque, or transparent.
        let hard = t.combine(&[1e30, 1e30], 0.5).lookup(2500.0);
        assert!(hard.iter().all(|x| x.is_finite()) && hard[0] == 0.0);
        let soft = t.combine(&[1e-4, 1e-4], 0.5).lookup(1100.0);
        assert!(soft[0] < 1.0 && soft[0] > 0.99999);
    }
}
