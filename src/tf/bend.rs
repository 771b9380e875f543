//! How far a frame's classification bends over a value range: what the level of detail's
//! TF-aware refinement (`lod::refine_cut`, `--lod-tolerance`) weighs a coarse brick by.
//!
//! A coarse voxel holds the mean of the fine values under it, and a frame classifies that
//! mean; the fine image classifies each fine value. Where the classification f is linear
//! over the values' range [a, b] the two agree (the mean of f(vᵢ) is f of the mean); in
//! general, writing f as its chord over [a, b] plus a rest g with |g| ≤ D, they differ by
//! the mean of g(vᵢ) less g(mean), at most 2D. So D, the largest deviation of f from its
//! chord over [a, b], bounds the classification error of a mean: 0 where the TF is
//! constant or linear there, large where a narrow band or a kink lies inside.
//!
//! f is what one voxel of the level does to a ray: its opacity over `length` world units,
//! 1 − exp(−σ(v)·length), and its premultiplied colour; D is the largest deviation of the
//! four channels.

use super::{BasisTables, TableAxis};

/// A frame's classification of one voxel `length` long, per table entry, and the chord
/// deviation over value ranges.
#[derive(Clone, Debug)]
pub struct Bend {
    axis: TableAxis,
    /// (opacity, premultiplied r, g, b) of one voxel, per entry.
    classes: Vec<[f32; 4]>,
}

impl Bend {
    /// The classification of a voxel `length` world units long under weights `k`.
    pub fn new(tables: &BasisTables, k: &[f64], length: f64) -> Bend {
        let classes = (0..tables.axis.len)
            .map(|e| {
                let (sigma, sc) = tables.mix(k, e);
                if sigma > 0.0 && sigma.is_finite() {
                    let alpha = -(-sigma * length).exp_m1();
                    let [r, g, b] = sc.map(|x| (alpha * x / sigma) as f32);
                    [alpha as f32, r, g, b]
                } else if sigma > 0.0 {
                    [1.0, 1.0, 1.0, 1.0]
                } else {
                    [0.0; 4]
                }
            })
            .collect();
        Bend {
            axis: tables.axis,
            classes,
        }
    }

    /// The largest deviation of the classification from its chord over the table entries
    /// values in [vmin, vmax] interpolate between (0 for a range within one entry).
    pub fn over(&self, vmin: f32, vmax: f32) -> f32 {
        self.deviation(vmin, vmax, f32::INFINITY)
    }

    /// Whether [`Bend::over`] of [vmin, vmax] exceeds `tolerance` (stops at the first entry
    /// that does).
    pub fn exceeds(&self, vmin: f32, vmax: f32, tolerance: f32) -> bool {
        self.deviation(vmin, vmax, tolerance) > tolerance
    }

    /// The chord deviation over [vmin, vmax], or the first one above `stop`.
    fn deviation(&self, vmin: f32, vmax: f32, stop: f32) -> f32 {
        let (a, b) = self.axis.entry_range(vmin, vmax);
        if b <= a + 1 {
            return 0.0;
        }
        let (fa, fb) = (self.classes[a], self.classes[b]);
        let span = (b - a) as f32;
        let mut worst = 0f32;
        for (i, f) in self.classes[a + 1..b].iter().enumerate() {
            let t = (i + 1) as f32 / span;
            for c in 0..4 {
                let chord = fa[c] + (fb[c] - fa[c]) * t;
                worst = worst.max((f[c] - chord).abs());
            }
            if worst > stop {
                break;
            }
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tf::TfFamily;

    fn bend(tf: &str) -> Bend {
        let tf = TfFamily::parse(tf).unwrap();
        let axis = TableAxis {
            lo: 0.0,
            scale: 1.0,
            len: 256,
        };
        Bend::new(&BasisTables::new(&tf, axis), &tf.weights, 1.0)
    }

    /// Where the opacity is constant the classification is too: no bend at all; a band
    /// inside the range bends by about its peak opacity, one outside it not at all.
    #[test]
    fn bends_only_where_the_tf_does() {
        let flat = bend(r#"{"bases": [{"opacity": [[0, 0.3], [255, 0.3]]}]}"#);
        assert!(flat.over(10.0, 200.0) < 1e-6);
        let band = bend(r#"{"bases": [{"opacity": [[90, 0], [100, 0.5], [110, 0]]}]}"#);
        assert!(band.over(50.0, 150.0) > 0.45, "{}", band.over(50.0, 150.0));
        assert_eq!(band.over(120.0, 250.0), 0.0);
        assert_eq!(band.over(95.0, 95.5), 0.0);
    }
}
