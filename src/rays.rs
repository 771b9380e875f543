//! Rays and ray–box clipping: the voxel-unit rays every frame stage walks (culling,
//! casters), a frame's pixel rays, and the f64 slab test of the precompute and the
//! reference caster.

use crate::camera::{Camera, Ray};
use crate::sample_phase::first_sample_phase;
use glam::DVec3;
use wide::{f32x8, CmpEq, CmpGt, CmpLt};

/// A ray in voxel units: sample n lies at `o + n·s`. Plain floats (`Pod`), so that the SIMD
/// caster gathers a packet's rays lane by lane.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub struct VoxelRay {
    /// P₀ in voxel units.
    pub o: [f32; 3],
    /// One step, in voxel units.
    pub s: [f32; 3],
    /// 1 / s per axis (infinite where s is 0), computed once per frame for the slab tests.
    pub inv: [f32; 3],
}

// SAFETY: repr(C), nine f32 fields: no padding, every bit pattern valid.
unsafe impl bytemuck::Zeroable for VoxelRay {}
// SAFETY: as above.
unsafe impl bytemuck::Pod for VoxelRay {}

impl VoxelRay {
    /// The voxel-unit ray of a world ray, with steps of `delta` world units; `inv_spacing`
    /// is 1 / spacing per axis.
    pub fn new(ray: &Ray, inv_spacing: DVec3, delta: f64) -> VoxelRay {
        let o = ray.origin * inv_spacing;
        let s = ray.dir * (inv_spacing * delta);
        VoxelRay::from_parts(
            [o.x as f32, o.y as f32, o.z as f32],
            [s.x as f32, s.y as f32, s.z as f32],
        )
    }

    /// The ray with sample n at `o + n·s` (voxel units).
    pub fn from_parts(o: [f32; 3], s: [f32; 3]) -> VoxelRay {
        VoxelRay {
            o,
            s,
            inv: s.map(|v| 1.0 / v),
        }
    }

    /// Unit direction toward the eye in world units (the headlight), from the step;
    /// `spacing` converts voxel units to world.
    pub fn light(&self, spacing: [f32; 3]) -> [f32; 3] {
        let w = [
            -self.s[0] * spacing[0],
            -self.s[1] * spacing[1],
            -self.s[2] * spacing[2],
        ];
        let len = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
            .sqrt()
            .max(f32::MIN_POSITIVE);
        [w[0] / len, w[1] / len, w[2] / len]
    }

    /// Position of sample n, computed the one way every caster computes it.
    #[inline(always)]
    pub fn at(&self, n: f32) -> [f32; 3] {
        [
            self.o[0] + n * self.s[0],
            self.o[1] + n * self.s[1],
            self.o[2] + n * self.s[2],
        ]
    }

    /// The world length of this ray's chord through the box [lo, hi] (voxel units), for
    /// steps of `delta` world units; 0 if it misses.
    #[inline]
    pub fn chord(&self, lo: [f32; 3], hi: [f32; 3], delta: f32) -> f32 {
        let mut t0 = f32::MIN;
        let mut t1 = f32::MAX;
        for a in 0..3 {
            let (o, s) = (self.o[a], self.s[a]);
            if s == 0.0 {
                if o < lo[a] || o > hi[a] {
                    return 0.0;
                }
                continue;
            }
            let inv = self.inv[a];
            let (u, v) = ((lo[a] - o) * inv, (hi[a] - o) * inv);
            t0 = t0.max(u.min(v));
            t1 = t1.min(u.max(v));
        }
        ((t1 - t0) * delta).max(0.0)
    }

    /// Candidate samples [n0, n1) that may lie in the box [lo, hi] (voxel units); callers
    /// still check ownership per sample, so the range is widened by one on each side and
    /// f32 suffices.
    #[inline]
    pub fn sample_range(&self, lo: [f32; 3], hi: [f32; 3]) -> (u32, u32) {
        let mut t0 = 0f32;
        let mut t1 = f32::MAX;
        for a in 0..3 {
            let (o, s) = (self.o[a], self.s[a]);
            if s == 0.0 {
                if o < lo[a] || o > hi[a] {
                    return (0, 0);
                }
                continue;
            }
            let inv = self.inv[a];
            let (u, v) = ((lo[a] - o) * inv, (hi[a] - o) * inv);
            t0 = t0.max(u.min(v));
            t1 = t1.min(u.max(v));
        }
        if t0 > t1 + 1.0 {
            return (0, 0);
        }
        let n0 = (t0.floor() - 1.0).max(0.0);
        let n1 = (t1.ceil() + 2.0).min(8.0e6);
        if n1 <= n0 {
            return (0, 0);
        }
        (n0 as u32, n1 as u32)
    }
}

/// Up to 8 rays in the lanes of `wide` vectors (lane l: ray l's components): what the
/// culling pass's row kernels test 8 pixels of a row with.
#[derive(Clone, Copy)]
pub(crate) struct RayLanes {
    /// Origins per axis.
    pub(crate) o: [f32x8; 3],
    /// Steps per axis.
    pub(crate) s: [f32x8; 3],
    /// Inverse steps per axis.
    pub(crate) inv: [f32x8; 3],
}

impl RayLanes {
    /// Lanes per vector.
    pub(crate) const N: usize = 8;

    /// `VoxelRay::chord` of every lane, bit for bit but for the sign of a zero chord (a
    /// miss either way): the same operations in the same order, and `wide`'s min and max
    /// return the operand that is not NaN, as `f32::min` and `f32::max` do. An axis the ray
    /// does not move along (step 0) is blended out instead of skipped.
    #[inline(always)]
    pub(crate) fn chord(&self, lo: [f32; 3], hi: [f32; 3], delta: f32) -> f32x8 {
        let zero = f32x8::splat(0.0);
        let mut t0 = f32x8::splat(f32::MIN);
        let mut t1 = f32x8::splat(f32::MAX);
        let mut missed = zero;
        for a in 0..3 {
            let (o, s) = (self.o[a], self.s[a]);
            let (l, h) = (f32x8::splat(lo[a]), f32x8::splat(hi[a]));
            let flat = s.cmp_eq(zero);
            missed |= flat & (o.cmp_lt(l) | o.cmp_gt(h));
            let (u, v) = ((l - o) * self.inv[a], (h - o) * self.inv[a]);
            t0 = flat.blend(t0, t0.max(u.min(v)));
            t1 = flat.blend(t1, t1.min(u.max(v)));
        }
        missed.blend(zero, ((t1 - t0) * f32x8::splat(delta)).max(zero))
    }
}

/// The voxel-unit rays of every pixel of a camera, row by row, as a frame casts them
/// (`jitter`: `FrameSettings::jitter`).
pub fn pixel_rays(camera: &Camera, spacing: DVec3, delta: f64, jitter: bool) -> Vec<VoxelRay> {
    let mut rays = PixelRays::default();
    rays.fill(camera, spacing, delta, jitter);
    (0..camera.width * camera.height)
        .map(|p| rays.get(p))
        .collect()
}

/// A frame's pixel rays, row by row, kept from frame to frame to reuse the memory.
/// Orthographic rays share one step, so only their origins are stored: 12 bytes a pixel
/// instead of 36, a third of the memory traffic to fill them and to gather them.
#[derive(Default)]
pub(crate) struct PixelRays {
    /// Orthographic cameras: every ray's origin (the rest is `shared`'s).
    origins: Vec<[f32; 3]>,
    /// Perspective cameras: every ray.
    rays: Vec<VoxelRay>,
    /// Orthographic cameras: pixel (0, 0)'s ray, whose step and inverse step every ray has.
    shared: Option<VoxelRay>,
}

impl PixelRays {
    /// The rays of `camera`, bit for bit `VoxelRay::new(&camera.ray(i, j), …)`; with
    /// `jitter`, each ray's origin moves `first_sample_phase(i, j)` of a step along it
    /// (`jittered`), so every caster, and culling, sees the same jittered rays.
    pub(crate) fn fill(&mut self, camera: &Camera, spacing: DVec3, delta: f64, jitter: bool) {
        use rayon::prelude::*;
        let (w, n) = (camera.width.max(1), camera.width * camera.height);
        let inv_spacing = spacing.recip();
        let (cols, rows) = camera.pixel_offsets();
        let dir = -camera.d;
        match camera.ortho_columns(&cols) {
            // Orthographic rays share one direction (its step and inverse are computed
            // once) and the column part of their origins.
            Some(columns) => {
                self.shared = Some(VoxelRay::new(&camera.ray(0, 0), inv_spacing, delta));
                self.rays = Vec::new();
                // Every element is overwritten below.
                self.origins.resize(n, [0.0; 3]);
                self.origins
                    .par_chunks_mut(w)
                    .enumerate()
                    .for_each(|(j, row)| {
                        let up = camera.up * rows[j];
                        for (i, (r, &c)) in row.iter_mut().zip(&columns).enumerate() {
                            // camera.ray(i, j).origin, bit for bit (without jitter).
                            let o = jittered(c + up, dir, delta, jitter, i, j) * inv_spacing;
                            *r = [o.x as f32, o.y as f32, o.z as f32];
                        }
                    });
            }
            None => {
                self.shared = None;
                self.origins = Vec::new();
                self.rays.resize(n, VoxelRay::default());
                self.rays
                    .par_chunks_mut(w)
                    .enumerate()
                    .for_each(|(j, row)| {
                        for (i, r) in row.iter_mut().enumerate() {
                            // camera.ray(i, j), without recomputing the offsets per pixel.
                            let ray = camera.ray_screen(cols[i], rows[j]);
                            let origin = jittered(ray.origin, ray.dir, delta, jitter, i, j);
                            *r = VoxelRay::new(&Ray { origin, ..ray }, inv_spacing, delta);
                        }
                    });
            }
        }
    }

    /// The ray of pixel `p` (row-major).
    #[inline]
    pub(crate) fn get(&self, p: usize) -> VoxelRay {
        match &self.shared {
            Some(shared) => VoxelRay {
                o: self.origins[p],
                ..*shared
            },
            None => self.rays[p],
        }
    }

    /// The rays of pixels `p..p + n` (row-major, 1 ≤ n ≤ `RayLanes::N`) in lanes; lanes
    /// from n on repeat the last of them.
    #[inline(always)]
    pub(crate) fn lanes(&self, p: usize, n: usize) -> RayLanes {
        debug_assert!((1..=RayLanes::N).contains(&n));
        let mut o = [[0f32; RayLanes::N]; 3];
        match &self.shared {
            Some(shared) => {
                let rays = &self.origins[p..p + n];
                for l in 0..RayLanes::N {
                    let r = &rays[l.min(n - 1)];
                    for a in 0..3 {
                        o[a][l] = r[a];
                    }
                }
                RayLanes {
                    o: o.map(f32x8::from),
                    s: shared.s.map(f32x8::splat),
                    inv: shared.inv.map(f32x8::splat),
                }
            }
            None => {
                let rays = &self.rays[p..p + n];
                let (mut s, mut inv) = (o, o);
                for l in 0..RayLanes::N {
                    let r = &rays[l.min(n - 1)];
                    for a in 0..3 {
                        o[a][l] = r.o[a];
                        s[a][l] = r.s[a];
                        inv[a][l] = r.inv[a];
                    }
                }
                RayLanes {
                    o: o.map(f32x8::from),
                    s: s.map(f32x8::from),
                    inv: inv.map(f32x8::from),
                }
            }
        }
    }

    /// For orthographic cameras, a ray with the step and inverse step every ray has.
    #[inline]
    pub(crate) fn shared(&self) -> Option<&VoxelRay> {
        self.shared.as_ref()
    }

    /// The stored floats, for gathers in lanes, and the floats per pixel: each pixel's
    /// origin first, then (perspective only) its step and inverse step.
    #[inline]
    pub(crate) fn floats(&self) -> (&[f32], usize) {
        match self.shared {
            Some(_) => (bytemuck::cast_slice(&self.origins), 3),
            None => (bytemuck::cast_slice(&self.rays), 9),
        }
    }
}

/// P₀ of pixel (i, j)'s ray (`origin`, direction `dir`, world units) moved its phase of a
/// step `delta` along the ray when `jitter` is on; unchanged (the same bits) when off.
/// Moving by less than a step keeps the ray's first sample in front of the volume: P₀'s
/// plane is tangent to the bounding sphere.
#[inline]
fn jittered(origin: DVec3, dir: DVec3, delta: f64, jitter: bool, i: usize, j: usize) -> DVec3 {
    if jitter {
        origin + dir * (first_sample_phase(i, j) * delta)
    } else {
        origin
    }
}

/// Ray–box intersection in world units; `None` if the ray misses.
pub fn slab(origin: DVec3, dir: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, f64)> {
    let mut t0 = f64::MIN;
    let mut t1 = f64::MAX;
    for a in 0..3 {
        if dir[a].abs() < 1e-300 {
            if origin[a] < lo[a] || origin[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (mut u, mut v) = ((lo[a] - origin[a]) / dir[a], (hi[a] - origin[a]) / dir[a]);
        if u > v {
            std::mem::swap(&mut u, &mut v);
        }
        t0 = t0.max(u);
        t1 = t1.min(v);
    }
    (t1 > t0).then_some((t0, t1))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator for the lane tests.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
        fn pick<T: Copy>(&mut self, v: &[T]) -> T {
            v[(self.next() * v.len() as f32) as usize % v.len()]
        }
    }

    /// The lanes' chords are `VoxelRay::chord`'s bit for bit (a zero's sign aside), for
    /// orthographic and perspective rays, partial lane counts, axis-parallel rays (steps
    /// of 0 and −0), steps so small their inverse is infinite, origins on a box face (0·∞),
    /// flat boxes and misses.
    #[test]
    fn ray_lanes_chords_are_the_scalar_chords() {
        let mut g = Lcg(3);
        let (mut hits, mut zeros) = (0, 0);
        for case in 0..4000 {
            let lo = [0, 1, 2].map(|_| g.next() * 16.0 - 4.0);
            let hi = lo.map(|l| l + g.pick(&[0.0, 3.0, 16.0, 16.0]) * g.next().max(0.5));
            let step = |g: &mut Lcg| {
                let v = g.next() * 2.0 - 1.0;
                g.pick(&[v, v, v, 0.0, -0.0, 1e-40, -1e-40, v * 1e-3])
            };
            let ray = |g: &mut Lcg, s: [f32; 3]| {
                let o = [0, 1, 2].map(|a| match g.pick(&[0, 0, 0, 1, 2]) {
                    0 => lo[a] + (g.next() * 2.0 - 0.5) * (hi[a] - lo[a] + 1.0),
                    1 => lo[a],
                    _ => hi[a],
                });
                VoxelRay::from_parts(o, s)
            };
            let n = 1 + case % RayLanes::N;
            let shared = [0, 1, 2].map(|_| step(&mut g));
            let ortho = case % 2 == 0;
            let rays: Vec<VoxelRay> = (0..n + 3)
                .map(|_| {
                    let s = if ortho {
                        shared
                    } else {
                        [0, 1, 2].map(|_| step(&mut g))
                    };
                    ray(&mut g, s)
                })
                .collect();
            let pixel_rays = if ortho {
                PixelRays {
                    origins: rays.iter().map(|r| r.o).collect(),
                    rays: Vec::new(),
                    shared: Some(VoxelRay::from_parts([0.0; 3], shared)),
                }
            } else {
                PixelRays {
                    origins: Vec::new(),
                    rays: rays.clone(),
                    shared: None,
                }
            };
            let p = case % 4;
            let delta = g.pick(&[0.5, 1.0, 0.37]);
            let got = pixel_rays.lanes(p, n).chord(lo, hi, delta).to_array();
            for l in 0..n {
                let want = rays[p + l].chord(lo, hi, delta);
                let same = got[l].to_bits() == want.to_bits() || (got[l] == 0.0 && want == 0.0);
                assert!(same, "case {case} lane {l}: {} vs {want}", got[l]);
                if want > 0.0 {
                    hits += 1;
                } else {
                    zeros += 1;
                }
            }
        }
        assert!(hits > 1000 && zeros > 1000, "{hits} hits, {zeros} misses");
    }

    /// Jittered rays keep the camera ray's step and direction; each origin lies its pixel's
    /// phase of a step along the ray from P₀ (so the samples are the camera ray's lattice
    /// shifted by less than one step), and the phases differ from pixel to pixel.
    #[test]
    fn jittered_rays_start_their_phase_of_a_step_along_the_ray() {
        use crate::camera::Projection;
        let spacing = DVec3::new(1.0, 0.9, 2.0);
        let extent = DVec3::new(63.0, 40.0, 30.0) * spacing;
        let delta = 0.5;
        for proj in [Projection::Ortho, Projection::Perspective { fov: 35.0 }] {
            let cam = Camera::new(63.0, 21.0, proj, extent, 37, 23).unwrap();
            let mut rays = PixelRays::default();
            rays.fill(&cam, spacing, delta, true);
            let mut phases = std::collections::HashSet::new();
            for j in 0..cam.height {
                for i in 0..cam.width {
                    let plain = VoxelRay::new(&cam.ray(i, j), spacing.recip(), delta);
                    let got = rays.get(j * cam.width + i);
                    assert_eq!(got.s.map(f32::to_bits), plain.s.map(f32::to_bits));
                    let u = first_sample_phase(i, j);
                    phases.insert(u.to_bits());
                    let want = plain.at(u as f32);
                    for a in 0..3 {
                        let tol = 1e-4 * (1.0 + want[a].abs());
                        assert!((got.o[a] - want[a]).abs() < tol, "{proj:?} ({i}, {j})");
                    }
                }
            }
            assert!(
                phases.len() > 37 * 23 * 9 / 10,
                "{} distinct phases",
                phases.len()
            );
        }
    }

    #[test]
    fn pixel_rays_are_the_cameras_rays_bit_for_bit() {
        use crate::camera::Projection;
        let spacing = DVec3::new(1.0, 0.9, 2.0);
        let extent = DVec3::new(63.0, 40.0, 30.0) * spacing;
        for (t, p, proj) in [
            (63.0, 21.0, Projection::Ortho),
            (0.0, 0.0, Projection::Ortho),
            (140.0, -100.0, Projection::Perspective { fov: 35.0 }),
        ] {
            let cam = Camera::new(t, p, proj, extent, 37, 23).unwrap();
            let mut rays = PixelRays::default();
            rays.fill(&cam, spacing, 0.5, false);
            let shared = rays.shared().copied();
            assert_eq!(shared.is_some(), proj == Projection::Ortho);
            for j in 0..cam.height {
                for i in 0..cam.width {
                    let want = VoxelRay::new(&cam.ray(i, j), spacing.recip(), 0.5);
                    let got = rays.get(j * cam.width + i);
                    let bits = |r: &VoxelRay| [r.o, r.s, r.inv].map(|v| v.map(f32::to_bits));
                    assert_eq!(bits(&got), bits(&want), "{proj:?} pixel ({i}, {j})");
                    // The casters splat the shared step instead of reading each ray's.
                    if let Some(sh) = shared {
                        assert_eq!(bits(&sh)[1..], bits(&want)[1..], "shared step ({i}, {j})");
                    }
                }
            }
        }
    }
}
