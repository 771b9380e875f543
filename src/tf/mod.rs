//! The transfer-function family: bases of piecewise-linear opacity and colour, weights kᵢ
//! (this file); the per-basis tables at the data type's resolution (`tables.rs`); the table
//! one frame samples (`frame_table.rs`); a member, the tables with a frame's weights
//! (`member.rs`); pre-integration's cumulative tables (`preint.rs`);
//! ParaView colour-map presets read as a family of one basis (`paraview.rs`); how far the
//! classification bends over a value range, for the level of detail (`bend.rs`); what
//! `Classify::Auto` chooses per basis and frame (`classify_choice.rs`); a starting family
//! placed on a volume's histogram (`starting.rs`).
//!
//! A basis' extinction is σᵢ(v) = −ln(1 − aᵢ(v)) per unit world length; the member with
//! weights kᵢ has σ(v) = Σ kᵢσᵢ(v) and colour Σ kᵢσᵢcᵢ / Σ kᵢσᵢ (the contract).

use crate::error::{Error, Result};
use crate::setting::Setting;
use serde::Deserialize;
use std::path::Path;

mod bend;
pub mod classify_choice;
mod frame_table;
mod member;
pub mod paraview;
mod preint;
mod segment_table;
mod starting;
mod tables;
mod weighted_family;

pub use bend::Bend;
pub use frame_table::FrameTable;
pub use member::Member;
pub use preint::{Classify, PreintBases, PreintTable};
pub use segment_table::SegmentTable;
pub use starting::starting_family;
pub use tables::{BasisTables, RangeMin, TableAxis, F32_TABLE_BINS, MIN_INTEGER_ENTRIES};
pub use weighted_family::WeightedFamily;

/// Most bases a family may have.
pub const MAX_BASES: usize = 8;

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
    /// Reads and validates a TF file (the project's format, or a ParaView preset at its
    /// own range); every fault names the file.
    pub fn load(path: &Path) -> Result<TfFamily> {
        TfFamily::load_with_range(path, None)
    }

    /// As [`TfFamily::load`]; a ParaView preset's positions are mapped onto `range` when one
    /// is given (default `None`: the preset's own). The project's format takes no range.
    pub fn load_with_range(path: &Path, range: Option<(f64, f64)>) -> Result<TfFamily> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::new(path.display(), format!("cannot read TF file: {e}")))?;
        if let Some((lo, hi)) = range {
            if !paraview::is_preset(&text) {
                return Err(Error::setting_in(
                    path.display(),
                    Setting::TfRange,
                    "applies to ParaView presets; this is a pofvol TF file",
                ));
            }
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(Error::setting_in(
                    path.display(),
                    Setting::TfRange,
                    format!("{lo} {hi}: need finite LO < HI"),
                ));
            }
        }
        let tf = if paraview::is_preset(&text) {
            paraview::parse_preset(&text, range)
        } else {
            TfFamily::parse(&text)
        };
        tf.map_err(|m| Error::new(path.display(), m))
    }

    /// The family in the project's TF JSON (what [`TfFamily::parse`] reads back).
    pub fn to_json(&self) -> String {
        let bases: Vec<serde_json::Value> = self
            .bases
            .iter()
            .map(|b| {
                serde_json::json!({
                    "name": b.name,
                    "opacity": b.opacity.iter().map(|&(x, a)| [x, a]).collect::<Vec<_>>(),
                    "color": b.color.iter().map(|&(x, c)| [x, c[0], c[1], c[2]]).collect::<Vec<_>>(),
                })
            })
            .collect();
        let v = serde_json::json!({ "bases": bases, "weights": self.weights });
        serde_json::to_string_pretty(&v).expect("JSON values serialise")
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
                Error::setting(
                    Setting::Weights,
                    format!("'{s}' is not a comma-separated list of numbers"),
                )
            })?;
        check_weights(&w, self.bases.len()).map_err(|m| Error::setting(Setting::Weights, m))?;
        Ok(w)
    }

    /// Checks weights `k` against this family: one per basis, each finite and ≥ 0.
    pub fn check_weights(&self, k: &[f64]) -> std::result::Result<(), String> {
        check_weights(k, self.bases.len())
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
        assert!(t.member(&[1.0, 1.0]).empty(0.0, 899.0));
        assert!(!t.member(&[1.0, 1.0]).empty(0.0, 950.0));
        assert!(t.member(&[0.0, 1.0]).empty(950.0, 1100.0));
        let ft = t.member(&[2.0, 0.5]).combine(0.5);
        let e = ft.lookup(1100.0);
        let sigma = 2.0 * tf.bases[0].sigma_at(1100.0);
        assert!((e[0] as f64 - (-sigma * 0.5).exp()).abs() < 1e-6);
        assert!((e[1] as f64 - (1.0 - (-sigma * 0.5).exp()) * 0.9).abs() < 1e-6);
        // Extreme weights stay finite: opaque, or transparent.
        let hard = t.member(&[1e30, 1e30]).combine(0.5).lookup(2500.0);
        assert!(hard.iter().all(|x| x.is_finite()) && hard[0] == 0.0);
        let soft = t.member(&[1e-4, 1e-4]).combine(0.5).lookup(1100.0);
        assert!(soft[0] < 1.0 && soft[0] > 0.99999);
    }
}
