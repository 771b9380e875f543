//! The bound maths: a brick's POF for one frame (`BrickBound`, from `PofStore::bound`), its
//! optical depth per unit chord per sub-footprint, and what it credits a pixel's ray.

use super::{precompute, views, PofCursor, PofStore, PofWeighting};
use crate::error::Result;
use glam::DVec3;
use wide::{f32x8, CmpLt};

impl PofStore {
    /// **The lookup culling uses**: brick `id`'s POF under the weighting `w`, seen along unit
    /// direction `dir` (toward the eye), for its world box [lo, hi], ready to credit pixels.
    /// Errors as `depths`.
    pub fn bound(
        &self,
        id: u32,
        w: PofWeighting,
        dir: DVec3,
        lo: DVec3,
        hi: DVec3,
        cur: &mut PofCursor,
    ) -> Result<BrickBound> {
        let mut out = std::mem::take(&mut cur.depths);
        let found = self.depths(id, w, dir, cur, &mut out);
        let rho = Rho::new(out.iter().map(|&d| d.min(f32::MAX as f64) as f32));
        cur.depths = out;
        found?;
        let bits = dir.to_array().map(f64::to_bits);
        let (right, up) = match cur.frame {
            Some((b, right, up)) if b == bits => (right, up),
            _ => {
                let (right, up) = views::view_frame(dir);
                cur.frame = Some((bits, right, up));
                (right, up)
            }
        };
        let [u0, u1, v0, v1] = views::footprint_uv(lo, hi, right, up);
        let n = self.subdiv() as f64;
        Ok(BrickBound {
            rho,
            subdiv: self.subdiv(),
            center: ((lo + hi) * 0.5).as_vec3(),
            right: right.as_vec3(),
            up: up.as_vec3(),
            uv0: [u0 as f32, v0 as f32],
            inv: [
                (n / (u1 - u0).max(1e-12)) as f32,
                (n / (v1 - v0).max(1e-12)) as f32,
            ],
            need: (precompute::CHORD_RUN * (hi - lo).min_element()) as f32,
            floor: 0.0,
        })
    }
}

/// One brick's POF for one frame: optical depth per unit chord for each sub-footprint, and
/// where the sub-footprints lie.
#[derive(Clone, Debug)]
pub struct BrickBound {
    rho: Rho,
    subdiv: usize,
    center: glam::Vec3,
    right: glam::Vec3,
    up: glam::Vec3,
    uv0: [f32; 2],
    inv: [f32; 2],
    need: f32,
    /// Optical depth per unit chord that every sample in the brick adds at least, from its
    /// value range alone (`with_floor`); 0 until set.
    floor: f32,
}

/// A bound's depths per unit chord, row-major over its sub-footprints: up to `Rho::INLINE`
/// (subdiv 2, the default) in place, more on the heap, so that a frame's 10⁵ bounds are not
/// as many allocations.
#[derive(Clone, Debug)]
enum Rho {
    Inline([f32; Rho::INLINE], u8),
    Heap(Box<[f32]>),
}

impl Rho {
    /// Values held in place.
    const INLINE: usize = 4;

    /// The values `v`.
    fn new(v: impl ExactSizeIterator<Item = f32>) -> Rho {
        if v.len() <= Rho::INLINE {
            let mut a = [0f32; Rho::INLINE];
            let n = v.len() as u8;
            for (a, v) in a.iter_mut().zip(v) {
                *a = v;
            }
            Rho::Inline(a, n)
        } else {
            Rho::Heap(v.collect())
        }
    }

    /// The values.
    #[inline]
    fn get(&self) -> &[f32] {
        match self {
            Rho::Inline(a, n) => &a[..*n as usize],
            Rho::Heap(v) => v,
        }
    }
}

impl BrickBound {
    /// A bound with no POF for the world box [lo, hi]: it claims nothing until given a
    /// floor (`with_floor`).
    pub fn floor_only(lo: DVec3, hi: DVec3) -> BrickBound {
        BrickBound {
            rho: Rho::new([0.0].into_iter()),
            subdiv: 1,
            center: ((lo + hi) * 0.5).as_vec3(),
            right: glam::Vec3::X,
            up: glam::Vec3::Y,
            uv0: [0.0; 2],
            inv: [1.0; 2],
            need: f32::INFINITY,
            floor: 0.0,
        }
    }

    /// Whether the brick claims no opacity anywhere.
    pub fn is_zero(&self) -> bool {
        self.floor <= 0.0 && self.rho.get().iter().all(|&r| r <= 0.0)
    }

    /// The bound with a floor: `sample_depth` (`FrameTable::min_sample_depth` of the
    /// brick's value range, apron included) is the least optical depth any of its samples
    /// adds, so every ray, grazing or not and in any sub-footprint, gets at least
    /// (sample_depth / Δ)·(chord − Δ). This is what lets pixels near brick edges, whose
    /// chords are too short for the POF itself, accumulate opacity inside solid material.
    pub fn with_floor(mut self, sample_depth: f32, delta: f32) -> BrickBound {
        self.floor = (sample_depth / delta).max(0.0);
        self
    }

    /// A lower bound of the optical depth the renderer accumulates in this brick along a
    /// ray from world point `origin` in direction `dir` (any length) whose chord through the
    /// brick is `chord`, sampled `delta` apart: ρ·(chord − Δ), since at least chord/Δ − 1
    /// samples fall on it; 0 for chords below `CHORD_RUN` of the smallest edge. Never less
    /// than the floor (`with_floor`) for that chord.
    pub fn credit(&self, origin: glam::Vec3, dir: glam::Vec3, chord: f32, delta: f32) -> f32 {
        let floor = self.floor * (chord - delta).max(0.0);
        if chord < self.need {
            return floor;
        }
        let rho = if self.subdiv == 1 {
            self.rho.get()[0]
        } else {
            // The ray's point nearest the brick's centre, in the brick's view frame.
            let t = (self.center - origin).dot(dir) / dir.length_squared();
            let q = origin + dir * t - self.center;
            let s = self.subdiv;
            let cell =
                |x: f32, x0: f32, inv: f32| (((x - x0) * inv).floor().max(0.0) as usize).min(s - 1);
            let su = cell(q.dot(self.right), self.uv0[0], self.inv[0]);
            let sv = cell(q.dot(self.up), self.uv0[1], self.inv[1]);
            self.rho.get()[sv * s + su]
        };
        (rho * (chord - delta).max(0.0)).max(floor)
    }

    /// `credit` of 8 rays at once (lane l: ray l's origin, direction and chord), bit for
    /// bit: the same operations in the same order per lane (`wide`'s max and min return the
    /// operand that is not NaN, as `f32::max` and `f32::min` do; the sub-footprint cell is
    /// clamped before it becomes an integer, which gives `as usize`'s saturation).
    #[inline(always)]
    pub(crate) fn credit_lanes(
        &self,
        origin: [f32x8; 3],
        dir: [f32x8; 3],
        chord: f32x8,
        delta: f32,
    ) -> f32x8 {
        let zero = f32x8::splat(0.0);
        let run = (chord - f32x8::splat(delta)).max(zero);
        let floor = f32x8::splat(self.floor) * run;
        let rho = if self.subdiv == 1 {
            f32x8::splat(self.rho.get()[0])
        } else {
            let dot = |a: [f32x8; 3], b: [f32x8; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            let splat = |v: glam::Vec3| v.to_array().map(f32x8::splat);
            let c = splat(self.center);
            let t = dot([0, 1, 2].map(|a| c[a] - origin[a]), dir) / dot(dir, dir);
            let q = [0, 1, 2].map(|a| origin[a] + dir[a] * t - c[a]);
            let s = self.subdiv;
            let last = f32x8::splat((s - 1) as f32);
            let cell = |x: f32x8, x0: f32, inv: f32| {
                ((x - f32x8::splat(x0)) * f32x8::splat(inv))
                    .floor()
                    .max(zero)
                    .min(last)
            };
            let su = cell(dot(q, splat(self.right)), self.uv0[0], self.inv[0]);
            let sv = cell(dot(q, splat(self.up)), self.uv0[1], self.inv[1]);
            // Small whole numbers: exact in f32 and in the conversion.
            let at = (sv * f32x8::splat(s as f32) + su).fast_trunc_int();
            let rho = self.rho.get();
            assert!(rho.len() >= s * s);
            // SAFETY: su and sv are whole numbers clamped to [0, s − 1], so at < s² ≤ rho.len().
            unsafe { crate::simd::wide8::gather(rho, at) }
        };
        chord
            .cmp_lt(f32x8::splat(self.need))
            .blend(floor, (rho * run).max(floor))
    }
}

#[cfg(test)]
impl BrickBound {
    /// A bound of `subdiv`² sub-footprints with depths per unit chord `rho` (row-major),
    /// centred at `center` in the view frame (`right`, `up`), its cells from `uv0` on,
    /// `inv` per unit of u and v, crediting chords from `need` on: for tests of culling.
    // Left with eight arguments: they are the bound's fields one for one (a test builds a
    // bound field by field); a type bundling them would be `BrickBound` itself.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn of_cells(
        rho: &[f32],
        subdiv: usize,
        center: glam::Vec3,
        right: glam::Vec3,
        up: glam::Vec3,
        uv0: [f32; 2],
        inv: [f32; 2],
        need: f32,
    ) -> BrickBound {
        assert_eq!(rho.len(), subdiv * subdiv);
        BrickBound {
            rho: Rho::new(rho.iter().copied()),
            subdiv,
            center,
            right,
            up,
            uv0,
            inv,
            need,
            floor: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `credit_lanes` is `credit` bit for bit, lane by lane: 1, 2×2 (in place) and 3×3 (on
    /// the heap) sub-footprints, chords of 0, below Δ, below `need` and long, directions
    /// along an axis and zero, rays far outside the footprint (clamped cells).
    #[test]
    fn credit_lanes_are_the_scalar_credits() {
        use glam::Vec3;
        let seed = std::cell::Cell::new(11u64);
        let next = || {
            let v = seed
                .get()
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            seed.set(v);
            (v >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut cells, mut floors) = (std::collections::HashSet::new(), 0);
        for case in 0..3000 {
            let subdiv = [1, 2, 2, 3][case % 4];
            let v3 = |scale: f32| Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * scale;
            let (center, right, up) = (v3(40.0), v3(2.0).normalize(), v3(2.0).normalize());
            let rho: Vec<f32> = (0..subdiv * subdiv)
                .map(|i| i as f32 * 0.25 + 0.1)
                .collect();
            let mut bound = BrickBound {
                rho: Rho::new(rho.iter().copied()),
                subdiv,
                center,
                right,
                up,
                uv0: [-(next() * 9.0), -(next() * 9.0)],
                inv: [next() * 0.5, next() * 0.5],
                need: if case % 7 == 0 {
                    f32::INFINITY
                } else {
                    next() * 4.0
                },
                floor: if case % 3 == 0 { 0.0 } else { next() },
            };
            let mut dir = v3(2.0);
            match case % 5 {
                0 => dir = Vec3::new(0.0, 0.0, dir.z),
                1 => dir = Vec3::new(dir.x, 0.0, 0.0),
                2 if case % 25 == 2 => dir = Vec3::ZERO,
                _ => {}
            }
            let delta = 0.5;
            let lanes: Vec<(Vec3, f32)> = (0..8)
                .map(|l| {
                    let o = center + v3(if l % 3 == 0 { 200.0 } else { 20.0 });
                    let chord = [0.0, 0.3, next() * 8.0, next() * 30.0][(l + case) % 4];
                    (o, chord)
                })
                .collect();
            if case % 6 == 5 && dir != Vec3::ZERO {
                // Cells 10⁻⁵ wide around lane 0's point: one rounding of the nearest point
                // apart moves it to another cell.
                let (o, _) = lanes[0];
                let t = (center - o).dot(dir) / dir.length_squared();
                let q = o + dir * t - center;
                bound.inv = [1e5; 2];
                bound.uv0 = [q.dot(right) - 1.5e-5, q.dot(up) - 1.5e-5];
            }
            let axis = |f: &dyn Fn(usize) -> f32| f32x8::from(std::array::from_fn::<f32, 8, _>(f));
            let o = [0, 1, 2].map(|a| axis(&|l| lanes[l].0[a]));
            let d = [0, 1, 2].map(|a| f32x8::splat(dir[a]));
            let got = bound
                .credit_lanes(o, d, axis(&|l| lanes[l].1), delta)
                .to_array();
            for (l, &(o, chord)) in lanes.iter().enumerate() {
                let want = bound.credit(o, dir, chord, delta);
                assert_eq!(got[l].to_bits(), want.to_bits(), "case {case} lane {l}");
                if chord >= bound.need && subdiv > 1 {
                    cells.insert((
                        subdiv,
                        rho.iter().position(|&r| r * (chord - delta) == want),
                    ));
                } else if want > 0.0 {
                    floors += 1;
                }
            }
        }
        // Every cell of both grids was credited from, and some pixels had the floor alone.
        assert!(
            cells.len() >= 4 + 9 && floors > 100,
            "{} cells, {floors} floors",
            cells.len()
        );
    }
}
