//! A starting TF for a volume nobody has placed one on: two bases at the two thresholds
//! that best split its value histogram (Otsu's method, then again above the first), so a
//! first render shows the outer surface (air against tissue in a CT or an MRI) and, with
//! `--k 0,1`, the densest part (bone in a CT). A start to edit, not a diagnosis.

use super::TfFamily;
use crate::error::{Error, Result};
use crate::histogram::Histogram;

/// The bin k in [lo, hi) that best splits `counts[lo..hi]` into [lo, k) and [k, hi): the
/// largest between-class variance w₀·w₁·(μ₀ − μ₁)² (Otsu), bins weighted by their counts
/// at their indices; the middle of a run of equal best splits (empty bins between two
/// classes), so the threshold sits in the gap. `None` when no split leaves voxels on both
/// sides.
fn otsu(counts: &[u64], lo: usize, hi: usize) -> Option<usize> {
    let total: f64 = counts[lo..hi].iter().map(|&c| c as f64).sum();
    let moment: f64 = (lo..hi).map(|b| b as f64 * counts[b] as f64).sum();
    let (mut w0, mut m0) = (0.0, 0.0);
    let mut best: Option<(f64, usize, usize)> = None;
    for k in lo + 1..hi {
        w0 += counts[k - 1] as f64;
        m0 += (k - 1) as f64 * counts[k - 1] as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let d = m0 / w0 - (moment - m0) / w1;
        let v = w0 * w1 * d * d;
        match best {
            Some((b, first, _)) if v == b => best = Some((b, first, k)),
            Some((b, ..)) if v < b => {}
            _ => best = Some((v, k, k)),
        }
    }
    best.map(|(_, first, last)| (first + last) / 2)
}

/// The starting family of a volume with histogram `h` (of at least a few bins): "surface",
/// a band of opacity 0.3 per unit length from the first threshold t₁ to the second t₂, and
/// "dense", 0.8 from t₂ to the maximum, each ramping in over a twentieth of the value range.
/// Also returns (t₁, t₂). An error for a volume of one value.
pub fn starting_family(h: &Histogram, what: &str) -> Result<(TfFamily, f64, f64)> {
    let n = h.counts.len();
    let none = || {
        Error::new(
            what,
            "the volume holds one value: there is nothing to place a TF on",
        )
    };
    if h.hi <= h.lo {
        return Err(none());
    }
    let k1 = otsu(&h.counts, 0, n).ok_or_else(none)?;
    // The dense part: the split of what lies above the surface, if that holds two classes.
    let k2 = otsu(&h.counts, k1, n).unwrap_or((k1 + n) / 2).max(k1 + 1);
    let (t1, t2) = (h.edge(k1), h.edge(k2.min(n - 1)));
    let ramp = (h.hi - h.lo) / 20.0;
    // Points must increase: each ramp ends before the next point begins.
    let r1 = ramp.min((t2 - t1) / 3.0);
    let r2 = ramp
        .min((h.hi - t2) / 2.0)
        .max(f64::EPSILON * h.hi.abs().max(1.0));
    let text = format!(
        r#"{{ "bases": [
    {{ "name": "surface", "opacity": [[{a}, 0.0], [{b}, 0.3], [{c}, 0.3], [{d}, 0.0]],
      "color": [[{a}, 0.9, 0.65, 0.55], [{d}, 0.9, 0.65, 0.55]] }},
    {{ "name": "dense", "opacity": [[{c}, 0.0], [{e}, 0.8], [{f}, 0.8]],
      "color": [[{c}, 1.0, 1.0, 0.95], [{f}, 1.0, 1.0, 0.95]] }} ],
  "weights": [1.0, 1.0] }}"#,
        a = t1 - r1,
        b = t1,
        c = t2 - r1,
        d = t2,
        e = t2 + r2,
        f = h.hi.max(t2 + 2.0 * r2),
    );
    let tf = TfFamily::parse(&text).map_err(|m| Error::new(what, m))?;
    Ok((tf, t1, t2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn histogram(counts: Vec<u64>, lo: f64, hi: f64) -> Histogram {
        Histogram {
            lo,
            hi,
            voxels: counts.iter().sum(),
            counts,
            percentiles: vec![0.0; 5],
        }
    }

    /// Three classes (air, tissue, bone) give one threshold between each pair, and the
    /// family's bases sit there.
    #[test]
    fn thresholds_fall_between_the_classes() {
        let mut counts = vec![0u64; 100];
        for (centre, n) in [(5usize, 5000u64), (45, 3000), (80, 400)] {
            for d in 0..5 {
                counts[centre + d] += n / 5;
            }
        }
        let h = histogram(counts, 0.0, 1000.0);
        let (tf, t1, t2) = starting_family(&h, "test").unwrap();
        assert!(t1 > 100.0 && t1 < 450.0, "t1 {t1}");
        assert!(t2 > 500.0 && t2 < 800.0, "t2 {t2}");
        assert_eq!(tf.bases.len(), 2);
        assert!(tf.bases[0].sigma_at(600.0) > 0.0 && tf.bases[0].sigma_at(50.0) == 0.0);
        assert!(tf.bases[1].sigma_at(900.0) > 0.0 && tf.bases[1].sigma_at(450.0) == 0.0);
    }

    #[test]
    fn one_value_is_an_error_and_two_still_place_a_family() {
        assert!(starting_family(&histogram(vec![10, 0, 0], 5.0, 5.0), "t").is_err());
        let (_, t1, t2) = starting_family(&histogram(vec![10, 0, 0, 7], 0.0, 4.0), "t").unwrap();
        assert!(t1 > 0.0 && t2 > t1, "{t1} {t2}");
    }
}
