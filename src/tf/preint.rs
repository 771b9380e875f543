//! Pre-integrated classification (Engel, Kraus and Ertl 2001; 1D tables after Lum, Wilson
//! and Ma 2004): the optical depth and colour of the segment between two consecutive samples
//! of a ray, exact for data linear between them.
//!
//! The TF integrated is the piecewise-linear interpolant of the tabulated σᵢ (and σᵢcᵢ) between
//! the axis' entries. Per basis the cumulative integrals Fᵢ(u) = ∫₀ᵘ σᵢ and Gᵢ(u) = ∫₀ᵘ σᵢcᵢ
//! over the table coordinate u are tabulated once per store and family ([`PreintBases`]);
//! per frame they are re-weighted, F = Σ kᵢFᵢ and G = Σ kᵢGᵢ ([`PreintTable`]), which is
//! exact under any weights since integration is linear. A segment of length Δ whose value
//! goes linearly from u_f to u_b has optical depth τ = Δ·(F(u_b) − F(u_f)) / (u_b − u_f).
//!
//! Where u_f and u_b are close, that difference quotient cancels catastrophically. So the
//! segment is split at the entries it crosses: the whole cells between come from the
//! cumulative table (a difference over at least one whole cell), and the partial cells at
//! either end are integrated locally (σ is linear inside a cell, so its mean over a partial
//! cell is σ at the partial cell's midpoint). Equal samples, or samples inside one cell, give
//! σ at the midpoint, with no division by their difference; a step-function TF gives finite
//! values for any pair of samples.
//!
//! Colour is without self-attenuation: the segment's premultiplied colour is
//! (1 − e^(−τ))·(∫σc)/(∫σ), the σ-weighted mean colour along the segment.

use super::tables::BasisTables;

/// How samples are classified: each sample on its own (post) or each pair of consecutive
/// samples integrated (pre), or chosen per frame (auto). Default [`Classify::Post`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Classify {
    /// Each sample's value looked up in the frame's table (the casters today).
    #[default]
    Post,
    /// Per frame, `Pre` where a weighted basis has an opacity peak narrower than the value
    /// change of one step, else `Post` (`classify_choice::resolve`).
    Auto,
    /// The segment between consecutive samples pre-integrated: in the casters through the
    /// frame's f32 [`SegmentTable`](super::SegmentTable), in the f64 reference
    /// (`raycast::reference_preint`) by [`PreintTable::segment`].
    Pre,
    /// `Pre` with self-attenuation within each segment ([`PreintTable::segment_attenuated`]),
    /// for measurement in the f64 reference only (the casters would need a 2D table: they
    /// draw it as `Pre`).
    PreAttenuated,
}

/// Per-basis cumulative integrals of σᵢ and σᵢcᵢ over the table coordinate, in f64: built
/// once per store and family, O(bases × entries).
#[derive(Clone, Debug)]
pub struct PreintBases {
    /// Per basis, (σᵢ, σᵢr, σᵢg, σᵢb) per entry (f64 from the tables').
    sigma: Vec<Vec<[f64; 4]>>,
    /// Per basis, (Fᵢ, Gᵢr, Gᵢg, Gᵢb) at each entry: ∫₀ᵉ of the interpolant (trapezoids,
    /// exact for it).
    cum: Vec<Vec<[f64; 4]>>,
}

impl PreintBases {
    /// The cumulative tables of `tables`' bases.
    pub fn new(tables: &BasisTables) -> PreintBases {
        let n = tables.axis.len;
        let (mut sigma, mut cum) = (Vec::new(), Vec::new());
        for i in 0..tables.bases() {
            let s: Vec<[f64; 4]> = (0..n)
                .map(|e| {
                    let x = tables.sigma[i][e] as f64;
                    let c = tables.color[i][e].map(|c| x * c as f64);
                    [x, c[0], c[1], c[2]]
                })
                .collect();
            let mut f = vec![[0f64; 4]; n];
            for e in 1..n {
                for c in 0..4 {
                    f[e][c] = f[e - 1][c] + 0.5 * (s[e - 1][c] + s[e][c]);
                }
            }
            sigma.push(s);
            cum.push(f);
        }
        PreintBases { sigma, cum }
    }

    /// The frame's table for weights `k` (one per basis, each ≥ 0): 8 multiply-adds per
    /// basis and entry, rebuilt every frame: O(bases × entries), measured 5.2–5.7 ms for
    /// 65 536 entries (a full-range u16 store) and 2 bases on a host at load ~16, so
    /// ~0.3 ms for 4096 entries (f32 stores, and CThead's value range).
    pub fn combine(&self, k: &[f64]) -> PreintTable {
        let n = self.sigma.first().map_or(0, Vec::len);
        let mut t = PreintTable {
            sigma: vec![[0.0; 4]; n],
            cum: vec![[0.0; 4]; n],
        };
        for (i, &w) in k.iter().enumerate().take(self.sigma.len()) {
            if w == 0.0 {
                continue;
            }
            for (out, b) in t.sigma.iter_mut().zip(&self.sigma[i]) {
                for c in 0..4 {
                    out[c] += w * b[c];
                }
            }
            for (out, b) in t.cum.iter_mut().zip(&self.cum[i]) {
                for c in 0..4 {
                    out[c] += w * b[c];
                }
            }
        }
        t
    }
}

/// One frame's pre-integration table: per entry (σ, σr, σg, σb) of the weighted TF and
/// their cumulative integrals (F, G_r, G_g, G_b), in f64.
#[derive(Clone, Debug)]
pub struct PreintTable {
    pub(super) sigma: Vec<[f64; 4]>,
    pub(super) cum: Vec<[f64; 4]>,
}

impl PreintTable {
    /// Entries on the value axis.
    pub fn len(&self) -> usize {
        self.sigma.len()
    }

    /// Whether the table has no entries.
    pub fn is_empty(&self) -> bool {
        self.sigma.is_empty()
    }

    /// (σ, σr, σg, σb) of the interpolant at coordinate `u` in cell `e` (e ≤ u ≤ e + 1).
    fn at(&self, e: usize, u: f64) -> [f64; 4] {
        let a = self.sigma[e];
        let b = self.sigma[(e + 1).min(self.len() - 1)];
        let f = u - e as f64;
        [0, 1, 2, 3].map(|c| a[c] + (b[c] - a[c]) * f)
    }

    /// The mean of (σ, σr, σg, σb) over the table coordinates between `uf` and `ub`
    /// (clamped to the table; either order), for data linear between them.
    pub fn mean(&self, uf: f64, ub: f64) -> [f64; 4] {
        let top = (self.len() - 1) as f64;
        let clamp = |u: f64| if u.is_nan() { 0.0 } else { u.clamp(0.0, top) };
        let (lo, hi) = {
            let (a, b) = (clamp(uf), clamp(ub));
            (a.min(b), a.max(b))
        };
        let cell = |u: f64| (u.floor() as usize).min(self.len().saturating_sub(2));
        let (ea, eb) = (cell(lo), cell(hi));
        if ea == eb || hi - lo <= 0.0 {
            // Inside one cell σ is linear: its mean is its value at the midpoint.
            return self.at(ea, 0.5 * (lo + hi));
        }
        // Partial cells at the ends integrated locally, whole cells from the cumulative table.
        let (a1, b0) = ((ea + 1) as f64, eb as f64);
        let head = self.at(ea, 0.5 * (lo + a1));
        let tail = self.at(eb, 0.5 * (b0 + hi));
        let (wh, wt) = (a1 - lo, hi - b0);
        let d = hi - lo;
        [0, 1, 2, 3]
            .map(|c| (head[c] * wh + (self.cum[eb][c] - self.cum[ea + 1][c]) + tail[c] * wt) / d)
    }

    /// What the segment from a sample at coordinate `uf` to the next at `ub`, `delta` world
    /// units long, does to a ray: (transmittance e^(−τ), premultiplied r, g, b), colour
    /// without self-attenuation. Finite for every input; τ = ∞ gives an opaque segment.
    pub fn segment(&self, uf: f64, ub: f64, delta: f64) -> [f64; 4] {
        let m = self.mean(uf, ub);
        let tau = m[0] * delta;
        // Zero, negative zero or NaN (no extinction): a transparent segment.
        if tau.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return [1.0, 0.0, 0.0, 0.0];
        }
        let alpha = -(-tau).exp_m1();
        let trans = (-tau).exp();
        let colour = [1, 2, 3].map(|c| (m[c] / m[0]).clamp(0.0, 1.0) * alpha);
        [trans, colour[0], colour[1], colour[2]]
    }

    /// [`segment`](Self::segment) with self-attenuation: the segment's emission attenuated
    /// by the segment itself, ∫₀^Δ σc·e^(−∫₀ˢσ) ds, integrated as `pieces` sub-segments of the
    /// same linear data (each exact without self-attenuation; converging as `pieces` grows).
    /// For measurement in the f64 reference: the casters would need a 2D table.
    pub fn segment_attenuated(&self, uf: f64, ub: f64, delta: f64, pieces: usize) -> [f64; 4] {
        let n = pieces.max(1);
        let mut out = [1.0, 0.0, 0.0, 0.0];
        for j in 0..n {
            let a = uf + (ub - uf) * j as f64 / n as f64;
            let b = uf + (ub - uf) * (j + 1) as f64 / n as f64;
            let s = self.segment(a, b, delta / n as f64);
            for c in 1..4 {
                out[c] += out[0] * s[c];
            }
            out[0] *= s[0];
        }
        out
    }

    /// The least optical depth per unit length of any segment whose two samples' coordinates
    /// lie in [ua, ub]: the least σ of the entries bounding that range (the interpolant's
    /// mean over any sub-interval is at least its least node value there). The per-sample
    /// floor of culling with pre-integration.
    pub fn min_sigma(&self, ua: f64, ub: f64) -> f64 {
        let top = self.len() - 1;
        let a = (ua.max(0.0).floor() as usize).min(top);
        let b = (ub.max(0.0).ceil() as usize).min(top);
        self.sigma[a..=b]
            .iter()
            .map(|s| s[0])
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tf::{TableAxis, TfFamily};

    fn family(text: &str, len: usize) -> (PreintBases, BasisTables) {
        let tf = TfFamily::parse(text).expect("tf");
        let axis = TableAxis {
            lo: 0.0,
            scale: 1.0,
            len,
        };
        let tables = BasisTables::new(&tf, axis);
        (PreintBases::new(&tables), tables)
    }

    const RAMPS: &str = r#"{"bases":[
        {"name":"a","opacity":[[10,0],[40,0.9],[41,0.2],[70,0]],"color":[[0,1,0,0],[100,0,0,1]]},
        {"name":"b","opacity":[[50,0],[51,0.99],[90,0.99]],"color":[[0,0,1,0],[100,1,1,1]]}]}"#;

    /// The mean of the interpolant over [lo, hi] by fine midpoint integration of
    /// `PreintTable::at`, in f64 (the definition the table must meet).
    fn brute(t: &PreintTable, lo: f64, hi: f64) -> [f64; 4] {
        let n = 20_000;
        let mut acc = [0f64; 4];
        for j in 0..n {
            let u = lo + (hi - lo) * (j as f64 + 0.5) / n as f64;
            let e = (u.floor() as usize).min(t.len() - 2);
            let v = t.at(e, u);
            for c in 0..4 {
                acc[c] += v[c] / n as f64;
            }
        }
        acc
    }

    #[test]
    fn segment_depth_is_exact_for_linear_data_under_any_weights() {
        let (bases, _) = family(RAMPS, 101);
        for k in [[1.0, 1.0], [1e-4, 1e4], [1e4, 1e-4], [0.3, 0.0]] {
            let t = bases.combine(&k);
            for (lo, hi) in [
                (5.0, 95.0),
                (39.2, 41.7),
                (12.25, 12.75),
                (50.0, 51.0),
                (0.0, 100.0),
            ] {
                let (m, b) = (t.mean(lo, hi), brute(&t, lo, hi));
                for c in 0..4 {
                    let tol = 1e-6 * b[c].abs().max(1e-3);
                    assert!(
                        (m[c] - b[c]).abs() <= tol,
                        "k {k:?} [{lo}, {hi}] ch {c}: {m:?} vs {b:?}"
                    );
                }
                // Either order, the same segment.
                assert_eq!(t.mean(hi, lo), m);
            }
        }
    }

    #[test]
    fn equal_and_nearly_equal_samples_give_the_midpoint_sigma() {
        let (bases, tables) = family(RAMPS, 101);
        let t = bases.combine(&[2.0, 0.5]);
        for u in [0.0, 40.0, 40.5, 50.999_999, 100.0] {
            let m = t.mean(u, u);
            let e = (u.floor() as usize).min(99);
            assert_eq!(m, t.at(e, u), "u {u}");
            // A cell boundary crossed by a hair: the two sides' values, weighted, finite.
            let n = t.mean(u - 1e-12, u + 1e-12);
            assert!(n.iter().all(|x| x.is_finite()));
            assert!(
                (n[0] - m[0]).abs()
                    <= 1e-6 * (1.0 + m[0]) + (t.sigma[e.min(99) + 1][0] - t.sigma[e][0]).abs()
            );
        }
        // At an entry, σ is the weighted table σ.
        let want = 2.0 * tables.sigma[0][40] as f64 + 0.5 * tables.sigma[1][40] as f64;
        assert!((t.mean(40.0, 40.0)[0] - want).abs() < 1e-12);
    }

    #[test]
    fn step_function_tf_and_extreme_weights_stay_finite() {
        let step = r#"{"bases":[{"name":"s","opacity":[[0,0],[49.999,0],[50,0.999999],[100,0.999999]],
            "color":[[0,1,1,1],[100,1,1,1]]}]}"#;
        let (bases, _) = family(step, 101);
        for k in [1e-4, 1.0, 1e4] {
            let t = bases.combine(&[k]);
            for (a, b) in [
                (50.0, 50.0),
                (49.0, 51.0),
                (0.0, 0.0),
                (49.5, 49.5),
                (100.0, 100.0),
                (-5.0, 400.0),
                (f64::NAN, 3.0),
            ] {
                for delta in [1e-3, 0.5, 4.0] {
                    let s = t.segment(a, b, delta);
                    assert!(
                        s.iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= 1.0),
                        "{s:?} k {k} [{a}, {b}]"
                    );
                }
            }
            // Opaque side: a segment inside the step attenuates; one below it does not.
            assert!(t.segment(60.0, 61.0, 1.0)[0] < 1.0);
            assert_eq!(t.segment(10.0, 20.0, 1.0), [1.0, 0.0, 0.0, 0.0]);
        }
    }

    #[test]
    fn constant_data_matches_post_classification() {
        // Equal samples: the pre-integrated segment is the post-classified sample of that value.
        let (bases, tables) = family(RAMPS, 101);
        let k = [1.5, 0.25];
        let t = bases.combine(&k);
        let post = tables.member(&k).combine(0.5);
        for e in [20usize, 45, 55, 80] {
            let s = t.segment(e as f64, e as f64, 0.5);
            let p = post.entries[e];
            for c in 0..4 {
                assert!(
                    (s[c] - p[c] as f64).abs() < 1e-6,
                    "entry {e} ch {c}: {s:?} vs {p:?}"
                );
            }
        }
    }

    #[test]
    fn self_attenuation_changes_only_colour_and_converges() {
        let (bases, _) = family(RAMPS, 101);
        let t = bases.combine(&[3.0, 1.0]);
        let plain = t.segment(35.0, 60.0, 2.0);
        let fine = t.segment_attenuated(35.0, 60.0, 2.0, 4096);
        let finer = t.segment_attenuated(35.0, 60.0, 2.0, 8192);
        // The same optical depth; a different colour (the front attenuates the back).
        assert!((fine[0] - plain[0]).abs() < 1e-9, "{fine:?} {plain:?}");
        assert!(
            (1..4).any(|c| (fine[c] - plain[c]).abs() > 1e-3),
            "{fine:?} {plain:?}"
        );
        assert!((1..4).all(|c| (fine[c] - finer[c]).abs() < 1e-6));
        assert_eq!(t.segment_attenuated(35.0, 60.0, 2.0, 1), plain);
    }

    #[test]
    fn min_sigma_bounds_every_segment_in_the_range() {
        let (bases, _) = family(RAMPS, 101);
        let t = bases.combine(&[1.0, 3.0]);
        for (ua, ub) in [
            (30.0, 60.0),
            (45.5, 52.25),
            (0.0, 100.0),
            (50.0, 50.5),
            (38.5, 40.5),
        ] {
            let floor = t.min_sigma(ua, ub);
            for j in 0..=20 {
                for i in 0..=20 {
                    let a = ua + (ub - ua) * j as f64 / 20.0;
                    let b = ua + (ub - ua) * i as f64 / 20.0;
                    assert!(t.mean(a, b)[0] >= floor - 1e-12, "[{a}, {b}] below {floor}");
                }
            }
        }
    }
}
