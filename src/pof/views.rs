//! The sample views of a POF: θ in (0°, 180°) at cell centres, φ in [0°, 360°).

use glam::DVec3;

/// A grid of `n_theta` × `n_phi` sample view directions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ViewGrid {
    /// Samples of θ: θᵢ = (i + ½)·180°/nθ.
    pub n_theta: usize,
    /// Samples of φ: φⱼ = j·360°/nφ.
    pub n_phi: usize,
}

impl ViewGrid {
    /// Parses `THETAxPHI` (each in 2..=360).
    pub fn parse(s: &str) -> Option<ViewGrid> {
        let (a, b) = s.split_once(['x', 'X'])?;
        let (t, p) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
        ((2..=360).contains(&t) && (2..=360).contains(&p)).then_some(ViewGrid {
            n_theta: t,
            n_phi: p,
        })
    }

    /// Number of views.
    pub fn len(&self) -> usize {
        self.n_theta * self.n_phi
    }

    /// Whether there are no views (never for a parsed grid).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Unit direction of view (i, j).
    pub fn dir(&self, i: usize, j: usize) -> DVec3 {
        let t = ((i as f64 + 0.5) * 180.0 / self.n_theta as f64).to_radians();
        let p = (j as f64 * 360.0 / self.n_phi as f64).to_radians();
        DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    }

    /// The view opposite (i, j), if it is on the grid (both counts even): an orthographic
    /// line has the same opacity either way, so only half the views need computing.
    pub fn opposite(&self, i: usize, j: usize) -> Option<(usize, usize)> {
        self.n_phi
            .is_multiple_of(2)
            .then(|| (self.n_theta - 1 - i, (j + self.n_phi / 2) % self.n_phi))
    }

    /// (θ, φ) in degrees of a unit direction.
    pub fn angles(d: DVec3) -> (f64, f64) {
        let t = d.z.clamp(-1.0, 1.0).acos().to_degrees();
        let mut p = d.y.atan2(d.x).to_degrees();
        if p < 0.0 {
            p += 360.0;
        }
        (t, p)
    }

    /// The sample views around direction `d` that bound it: the 2×2 cell containing it,
    /// or, near a pole, the whole first/last θ ring (φ means nothing there).
    pub fn neighbours(&self, d: DVec3, out: &mut Vec<(usize, usize)>) {
        out.clear();
        let (t, p) = Self::angles(d);
        let u = t / (180.0 / self.n_theta as f64) - 0.5;
        let v = p / (360.0 / self.n_phi as f64);
        let j0 = (v.floor() as usize) % self.n_phi;
        let j1 = (j0 + 1) % self.n_phi;
        if u < 0.0 || u > (self.n_theta - 1) as f64 {
            let i = if u < 0.0 { 0 } else { self.n_theta - 1 };
            out.extend((0..self.n_phi).map(|j| (i, j)));
            return;
        }
        let i0 = u.floor() as usize;
        let i1 = (i0 + 1).min(self.n_theta - 1);
        out.extend([(i0, j0), (i0, j1), (i1, j0), (i1, j1)]);
    }
}

/// The image frame (right, up) of view direction `d`, by the contract's view-up rule; both
/// the precompute and the run-time lookup place sub-footprints in it.
pub fn view_frame(d: DVec3) -> (DVec3, DVec3) {
    let world_up = if d.z.abs() > 0.999 {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let up = (world_up - world_up.dot(d) * d).normalize();
    (up.cross(d).normalize(), up)
}

/// Where a box lies in the frame (right, up) around its centre: (u0, u1, v0, v1).
pub fn footprint_uv(lo: DVec3, hi: DVec3, right: DVec3, up: DVec3) -> [f64; 4] {
    let h = (hi - lo) * 0.5;
    // The projection of a box onto an axis is centred, with half-width Σ |hₐ·axisₐ|.
    let ru = h.x * right.x.abs() + h.y * right.y.abs() + h.z * right.z.abs();
    let rv = h.x * up.x.abs() + h.y * up.y.abs() + h.z * up.z.abs();
    [-ru, ru, -rv, rv]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opposite_is_the_negated_direction() {
        let g = ViewGrid {
            n_theta: 36,
            n_phi: 36,
        };
        for (i, j) in [(0, 0), (5, 17), (35, 35), (17, 3)] {
            let (a, b) = g.opposite(i, j).unwrap();
            assert!((g.dir(i, j) + g.dir(a, b)).length() < 1e-12);
        }
    }

    #[test]
    fn neighbours_surround_the_direction() {
        let g = ViewGrid {
            n_theta: 36,
            n_phi: 36,
        };
        let mut out = Vec::new();
        let d = g.dir(10, 35).lerp(g.dir(11, 0), 0.5).normalize();
        g.neighbours(d, &mut out);
        assert!(out.contains(&(10, 35)) && out.contains(&(11, 0)));
        g.neighbours(DVec3::Z, &mut out);
        assert_eq!(out.len(), 36);
    }
}
