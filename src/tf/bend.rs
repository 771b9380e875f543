//! What one voxel of a level does to a ray under a frame's TF, per table entry, and how far
//! apart that can be over a value range: the level of detail's error estimate
//! (`lod::refine_by_error`) weighs a coarse brick by it.
//!
//! A coarse voxel stands for the fine values under it (their mean, or the classified means
//! of their extinction and colour); whatever it draws, and whatever each fine voxel draws,
//! lies between the smallest and the largest classification of the values in the brick's
//! range. So the spread of the classification over that range bounds what a coarse voxel
//! can be wrong by: 0 where the TF is constant there (the coarse level loses nothing),
//! about a band's peak where a band lies inside.
//!
//! The classification is what one voxel of the level does to a ray: its opacity over
//! `length` world units, 1 − exp(−σ(v)·length), and its premultiplied colour; the spread is
//! the largest of the four channels'.

use super::{Member, TableAxis};

/// A frame's classification of one voxel `length` long, per table entry, and its spread
/// over value ranges.
#[derive(Clone, Debug)]
pub struct Bend {
    axis: TableAxis,
    /// (opacity, premultiplied r, g, b) of one voxel, per entry.
    classes: Vec<[f32; 4]>,
}

impl Bend {
    /// The classification of a voxel `length` world units long under `member`.
    pub fn new(member: Member, length: f64) -> Bend {
        let axis = member.tables.axis;
        let classes = (0..axis.len)
            .map(|e| {
                let (sigma, sc) = member.mix(e);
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
        Bend { axis, classes }
    }

    /// How far apart the classifications of values in [vmin, vmax] can be: per channel the
    /// largest less the smallest over the table entries those values interpolate between,
    /// the largest of the four channels (0 where the TF is constant over the range).
    pub fn spread(&self, vmin: f32, vmax: f32) -> f32 {
        let (a, b) = self.axis.entry_range(vmin, vmax);
        let a = a.min(b);
        let mut lo = [f32::INFINITY; 4];
        let mut hi = [f32::NEG_INFINITY; 4];
        for f in &self.classes[a..=b] {
            for c in 0..4 {
                lo[c] = lo[c].min(f[c]);
                hi[c] = hi[c].max(f[c]);
            }
        }
        (0..4).map(|c| hi[c] - lo[c]).fold(0f32, f32::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tf::{BasisTables, TfFamily};

    fn bend(tf: &str) -> Bend {
        let tf = TfFamily::parse(tf).unwrap();
        let axis = TableAxis {
            lo: 0.0,
            scale: 1.0,
            len: 256,
        };
        Bend::new(BasisTables::new(&tf, axis).member(&tf.weights), 1.0)
    }

    /// Where the opacity is constant the classification is too: no spread at all; a band
    /// inside the range spreads by its peak opacity, one outside it not at all.
    #[test]
    fn spreads_only_where_the_tf_changes() {
        let flat = bend(r#"{"bases": [{"opacity": [[0, 0.3], [255, 0.3]]}]}"#);
        assert!(flat.spread(10.0, 200.0) < 1e-6);
        let band = bend(r#"{"bases": [{"opacity": [[90, 0], [100, 0.5], [110, 0]]}]}"#);
        let s = band.spread(50.0, 150.0);
        assert!(s > 0.45 && s <= 1.0, "{s}");
        assert_eq!(band.spread(120.0, 250.0), 0.0);
        assert!(band.spread(95.0, 96.0) > 0.0);
    }
}
