//! The casters' pre-integration table: one frame's [`PreintTable`] (the f64 cumulative
//! integrals, re-weighted by the frame's `k`) scaled by the step and rounded to f32 once per
//! frame, so a segment costs two record pairs and one exponential (`raycast::segment`).
//!
//! Per entry e two records of (σ, σr, σg, σb)-channels, already times the step Δ:
//! `F[e]`, the cumulative integral from entry 0 to e (exact in f64, then rounded), and `S[e]`
//! = F[e + 1] − F[e], the cell's integral. Between entries the cumulative is taken linear
//! (`F[e] + S[e]·f`), as if σ were its mean over each cell: exact at the entries, and off
//! inside a cell by at most a quarter of the change of σ across it (CThead and u16 stores have
//! one entry per value, so a cell is one data unit wide). A segment from coordinate u_f to
//! u_b then has optical depth (I(u_b) − I(u_f)) / (u_b − u_f), and colour the ratio of the
//! colour channels' integrals to σ's (no self-attenuation inside a segment: measured ≤ 0.5 dB
//! in the f64 reference, docs/PERFORMANCE.md). Where |u_b − u_f| < 1 the difference quotient
//! would cancel in f32, so the depth there is the mean of the two ends' cell integrals.
//!
//! Where σ is zero over a run of cells, F is the same f32 over it and S is 0: a segment whose
//! two ends lie in such a run has depth exactly 0, transmittance exactly 1 and no colour,
//! which is what lets the casters pass it unread (`transparent`).

use super::{PreintTable, TableAxis};

/// Largest channel value kept (f64 sums of huge weights are capped: a segment with more
/// optical depth than this is opaque either way, and differences stay finite in f32).
const CAP: f64 = 1e30;

/// One frame's f32 pre-integration table (see the module's note).
#[derive(Clone, Debug)]
pub struct SegmentTable {
    /// The value axis (the frame table's).
    pub axis: TableAxis,
    /// Record 2e is `F[e]`, record 2e + 1 is `S[e]`, each (σ, σr, σg, σb) times Δ.
    pub records: Vec<[f32; 4]>,
    /// Prefix counts of entries whose S[e] is not 0.
    nonzero_prefix: Vec<u32>,
}

impl SegmentTable {
    /// The table for segments `delta` world units long under the frame's f64 integrals `t`
    /// on `axis` (the frame table's).
    pub fn new(t: &PreintTable, axis: TableAxis, delta: f64) -> SegmentTable {
        let n = t.len();
        let scaled = |v: f64| (v * delta).clamp(0.0, CAP) as f32;
        let mut records = Vec::with_capacity(2 * n);
        for e in 0..n {
            let f = t.cum[e];
            // Past the last entry the TF is constant: that entry's σ over a cell.
            let s: [f64; 4] = match t.cum.get(e + 1) {
                Some(next) => [0, 1, 2, 3].map(|c| next[c] - f[c]),
                None => t.sigma[e],
            };
            records.push(f.map(scaled));
            records.push(s.map(scaled));
        }
        let mut nonzero_prefix = Vec::with_capacity(n + 1);
        nonzero_prefix.push(0u32);
        for e in 0..n {
            let last = *nonzero_prefix.last().unwrap();
            nonzero_prefix.push(last + u32::from(records[2 * e + 1][0] != 0.0));
        }
        SegmentTable {
            axis,
            records,
            nonzero_prefix,
        }
    }

    /// Whether every segment whose two ends have values in [vmin, vmax] is transparent
    /// (depth exactly 0): the cells its ends' coordinates fall in, and those between, have
    /// S = 0. The casters' coordinate is `axis.coord`'s, whose floor is the cell.
    pub fn transparent(&self, vmin: f32, vmax: f32) -> bool {
        let a = self.axis.coord(vmin).floor() as usize;
        let b = self.axis.coord(vmax).floor() as usize;
        self.nonzero_prefix[b + 1] == self.nonzero_prefix[a]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tf::{BasisTables, PreintBases, TfFamily};

    fn table(k: &[f64], delta: f64) -> (SegmentTable, PreintTable) {
        let tf = TfFamily::parse(
            r#"{"bases":[
            {"name":"spike","opacity":[[0,0],[40,0],[42,0.9],[44,0],[100,0]],"color":[[0,1,0,0],[100,0,0,1]]},
            {"name":"high","opacity":[[0,0],[80,0],[81,0.5],[100,0.5]],"color":[[0,1,1,1],[100,1,1,1]]}]}"#,
        )
        .unwrap();
        let axis = TableAxis {
            lo: 0.0,
            scale: 1.0,
            len: 101,
        };
        let f64t = PreintBases::new(&BasisTables::new(&tf, axis)).combine(k);
        (SegmentTable::new(&f64t, axis, delta), f64t)
    }

    #[test]
    fn records_are_the_f64_integrals_times_the_step() {
        let (t, f) = table(&[2.0, 0.5], 0.5);
        for e in [0usize, 41, 42, 43, 60, 99] {
            for c in 0..4 {
                let want = (f.cum[e][c] * 0.5) as f32;
                assert_eq!(t.records[2 * e][c], want, "F[{e}] ch {c}");
                let s = ((f.cum[e + 1][c] - f.cum[e][c]) * 0.5) as f32;
                assert_eq!(t.records[2 * e + 1][c], s, "S[{e}] ch {c}");
            }
        }
    }

    #[test]
    fn transparency_covers_exactly_the_cells_with_zero_integral() {
        let (t, _) = table(&[1.0, 1.0], 1.0);
        // σ > 0 from entry 41 to 43 (cells 40..=43 have an integral), and from 81 on (cell
        // 80 spans entries 80 and 81).
        assert!(t.transparent(0.0, 39.9));
        assert!(!t.transparent(0.0, 40.0));
        assert!(!t.transparent(43.5, 43.9));
        assert!(t.transparent(44.0, 79.9));
        assert!(!t.transparent(44.0, 80.0));
        // F is one f32 over a transparent run: a segment there has no depth.
        let f = t.records[2 * 50];
        for e in 44..=79 {
            assert_eq!(t.records[2 * e], f);
            assert_eq!(t.records[2 * e + 1], [0.0; 4]);
        }
        // With the spike's weight at 0, only the high basis shows.
        let (t, _) = table(&[0.0, 1.0], 1.0);
        assert!(t.transparent(0.0, 79.9));
    }
}
