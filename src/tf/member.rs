//! One member of a family as a frame draws it: the family's per-basis tables on a store's
//! axis and the frame's weights kᵢ, the pair every question about the frame's TF needs.

use super::{BasisTables, FrameTable};

/// The member with weights `weights` of the family tabulated in `tables`: σ = Σ kᵢσᵢ and
/// colour Σ kᵢσᵢcᵢ / Σ kᵢσᵢ per table entry (the contract). A borrowed pair, cheap to copy.
#[derive(Clone, Copy, Debug)]
pub struct Member<'a> {
    /// The family's per-basis tables.
    pub tables: &'a BasisTables,
    /// Weights kᵢ, one per basis.
    pub weights: &'a [f64],
}

impl<'a> Member<'a> {
    /// The member of `tables`' family with weights `weights` (one per basis).
    pub fn new(tables: &'a BasisTables, weights: &'a [f64]) -> Member<'a> {
        Member { tables, weights }
    }

    /// Whether a brick of values [vmin, vmax] is empty: every basis of nonzero weight has
    /// zero extinction over the range.
    pub fn empty(&self, vmin: f32, vmax: f32) -> bool {
        let t = self.tables;
        (0..t.bases()).all(|i| self.weights[i] == 0.0 || t.basis_empty(i, vmin, vmax))
    }

    /// Entry `e` in f64: the extinction Σ kᵢσᵢ and the extinction-weighted colour Σ kᵢσᵢcᵢ
    /// (divide by the first for the mixed colour).
    pub(crate) fn mix(&self, e: usize) -> (f64, [f64; 3]) {
        let (t, k) = (self.tables, self.weights);
        let mut sigma = 0f64;
        let mut sc = [0f64; 3];
        for i in 0..t.bases() {
            let s = k[i] * t.sigma[i][e] as f64;
            sigma += s;
            for c in 0..3 {
                sc[c] += s * t.color[i][e][c] as f64;
            }
        }
        (sigma, sc)
    }

    /// The table one frame samples, samples `delta` world units apart.
    ///
    /// Each entry holds what one sample of that value does to a ray — its transmittance
    /// exp(−σΔ) and its premultiplied colour (1 − exp(−σΔ))·c — computed in f64, so the
    /// casters need no exp and no division per sample (VTK tabulates the same way). For
    /// huge kᵢ the exponent saturates to an opaque sample, never ∞ or NaN.
    pub fn combine(&self, delta: f64) -> FrameTable {
        let t = self.tables;
        let n = t.axis.len;
        let mut entries = vec![[1f32, 0.0, 0.0, 0.0]; n];
        for (e, out) in entries.iter_mut().enumerate() {
            let (sigma, sc) = self.mix(e);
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
                let w: f64 = (0..t.bases())
                    .filter(|&i| t.sigma[i][e] > 0.0)
                    .count()
                    .max(1) as f64;
                let mut c = [0f64; 3];
                for i in (0..t.bases()).filter(|&i| t.sigma[i][e] > 0.0) {
                    for ch in 0..3 {
                        c[ch] += t.color[i][e][ch] as f64 / w;
                    }
                }
                *out = [0.0, c[0] as f32, c[1] as f32, c[2] as f32];
            }
        }
        FrameTable::from_entries(t.axis, entries)
    }
}
