//! Ray casting through bricks: rays in voxel units, the trilinear sampler over a brick with
//! its apron, and the casters (scalar here, SIMD in `simd.rs`, the f64 reference in
//! `reference.rs`).
//!
//! Every caster samples a ray at p(n) = o + n·s (voxel units), n = 0, 1, 2, …, the contract's
//! global grid. A brick casts exactly the samples whose position it owns
//! (`BrickGrid::owned_box`), so a ray's samples split between bricks without doubles or
//! gaps, and a bricked render composites the same samples in the same order as a render of
//! the whole volume.

#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
mod avx512;
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
mod lanes8;
pub mod reference;
pub mod simd;

use crate::camera::{Camera, Ray};
use crate::tf::FrameTable;
use glam::DVec3;

/// Transmittance below which a ray stops: its remaining contribution is < 1/256 per channel.
pub const TERMINATE_BELOW: f32 = 1.0 / 256.0;

/// Gradient shading with a headlight (`--shade`): colour × (ambient + diffuse·|n·l|) +
/// specular·|n·l|^power, n the normalised gradient of the trilinear interpolant (world
/// units), l the direction to the eye. Off by default: then images depend only on the TF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Ambient weight; 0.3.
    pub ambient: f32,
    /// Diffuse weight; 0.7.
    pub diffuse: f32,
    /// Specular weight (white); 0.2.
    pub specular: f32,
    /// Specular power; 10 (VTK's default).
    pub power: i32,
    /// 1 / spacing, to turn voxel-unit gradients into world units.
    pub inv_spacing: [f32; 3],
    /// Spacing, to turn voxel-unit ray steps into world directions.
    pub spacing: [f32; 3],
}

impl Shading {
    /// The default lighting for a volume of `spacing`.
    pub fn new(spacing: DVec3) -> Shading {
        Shading {
            ambient: 0.3,
            diffuse: 0.7,
            specular: 0.2,
            power: 10,
            inv_spacing: [
                (1.0 / spacing.x) as f32,
                (1.0 / spacing.y) as f32,
                (1.0 / spacing.z) as f32,
            ],
            spacing: [spacing.x as f32, spacing.y as f32, spacing.z as f32],
        }
    }

    /// (colour factor, specular term) for voxel-unit gradient `g` and unit light `l`.
    #[inline(always)]
    pub fn light(&self, g: [f32; 3], l: [f32; 3]) -> (f32, f32) {
        let n = [
            g[0] * self.inv_spacing[0],
            g[1] * self.inv_spacing[1],
            g[2] * self.inv_spacing[2],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len < 1e-12 {
            // No surface: ambient + diffuse, as if lit head-on, without highlight.
            return (self.ambient + self.diffuse, 0.0);
        }
        let ndl = ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len)
            .abs()
            .min(1.0);
        // Repeated multiplication, exactly as the SIMD caster does it.
        let mut p = 1f32;
        for _ in 0..self.power {
            p *= ndl;
        }
        (self.ambient + self.diffuse * ndl, self.specular * p)
    }
}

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

/// The voxels of a block, X fastest, apron included.
#[derive(Clone, Copy, Debug)]
pub enum VoxelData<'a> {
    /// f32 values.
    Wide(&'a [f32]),
    /// value = `values[i] as f32 + offset` (integer stores, see `pofvol_bricks::Voxels`).
    Narrow {
        /// The values less `offset`.
        values: &'a [u16],
        /// Added back to each value.
        offset: f32,
    },
}

impl<'a> VoxelData<'a> {
    /// The voxels of a decoded brick.
    pub fn of(v: &'a pofvol_bricks::Voxels) -> VoxelData<'a> {
        match v {
            pofvol_bricks::Voxels::Wide(v) => VoxelData::Wide(v),
            pofvol_bricks::Voxels::Narrow { values, offset } => VoxelData::Narrow {
                values,
                offset: *offset,
            },
        }
    }

    /// Voxel i.
    #[inline(always)]
    pub fn get(&self, i: usize) -> f32 {
        match *self {
            VoxelData::Wide(v) => v[i],
            VoxelData::Narrow { values, offset } => values[i] as f32 + offset,
        }
    }
}

/// A block of voxels with an apron, and the sample positions it owns.
#[derive(Clone, Copy, Debug)]
pub struct Sampler<'a> {
    /// Voxels, X fastest, apron included.
    pub data: VoxelData<'a>,
    /// Stored size along X, Y, Z (apron included).
    pub size: [usize; 3],
    /// Voxel-unit position of stored voxel (0, 0, 0).
    pub base: [f32; 3],
    /// Owned positions per axis: lo ≤ p < hi, or ≤ hi where `hi_inclusive`.
    pub lo: [f32; 3],
    /// See `lo`.
    pub hi: [f32; 3],
    /// Whether `hi` itself is owned (the last brick on an axis).
    pub hi_inclusive: [bool; 3],
    /// Per macro cell of `pofvol_bricks::MACRO` voxels from `lo` (X fastest, `cells` per
    /// axis), −1 where a sample there can attenuate under this frame's table and 0 where it
    /// cannot (an `i32` mask, so that SIMD lanes gather it); empty: no skipping. Skipped
    /// samples are exact no-ops (transmittance 1, no colour).
    pub occupied: &'a [i32],
    /// Macro cells per axis.
    pub cells: usize,
}

impl Sampler<'_> {
    /// Stored voxels before `lo` on each axis (the apron): macro cell 0 starts there.
    #[inline(always)]
    pub fn apron(&self) -> i32 {
        (self.lo[0] - self.base[0]) as i32
    }

    /// Whether a sample interpolating from stored cell `i` (the index of its lowest corner)
    /// lies in a macro cell that can attenuate. The macro cell is found from the voxels
    /// the sample reads, not from its position, so that it is exactly the cell whose value
    /// range covers them; the SIMD caster computes the same in lanes.
    #[inline(always)]
    pub fn occupied_cell(&self, i: [usize; 3]) -> bool {
        if self.occupied.is_empty() {
            return true;
        }
        let c = self.cells;
        let a = self.apron() as usize;
        let m = |k: usize| ((i[k].saturating_sub(a)) / pofvol_bricks::MACRO).min(c - 1);
        self.occupied[(m(2) * c + m(1)) * c + m(0)] != 0
    }

    /// The samples [n0, n1) of `ray` this block owns, exactly. Ownership along a ray is one
    /// interval, because each coordinate of `VoxelRay::at` is monotone in n (rounding is
    /// monotone), so the widened range of `sample_range` is trimmed at both ends.
    #[inline]
    pub fn owned_samples(&self, ray: &VoxelRay) -> (u32, u32) {
        let (mut n0, mut n1) = ray.sample_range(self.lo, self.hi);
        while n0 < n1 && !self.owns(ray.at(n0 as f32)) {
            n0 += 1;
        }
        while n1 > n0 && !self.owns(ray.at((n1 - 1) as f32)) {
            n1 -= 1;
        }
        (n0, n1)
    }

    /// Whether this block owns position p.
    #[inline(always)]
    pub fn owns(&self, p: [f32; 3]) -> bool {
        (0..3).all(|a| {
            p[a] >= self.lo[a]
                && (p[a] < self.hi[a] || (self.hi_inclusive[a] && p[a] <= self.hi[a]))
        })
    }

    /// The stored cell holding p: its lowest corner (clamped inside the block) and p's
    /// position in it.
    #[inline(always)]
    pub fn locate(&self, p: [f32; 3]) -> ([usize; 3], [f32; 3]) {
        let mut i = [0usize; 3];
        let mut f = [0f32; 3];
        for a in 0..3 {
            let l = p[a] - self.base[a];
            let fl = l.floor().clamp(0.0, (self.size[a] - 2) as f32);
            i[a] = fl as usize;
            f[a] = l - fl;
        }
        (i, f)
    }

    /// The 8 corner values of stored cell `i` (X fastest).
    #[inline(always)]
    fn corners(&self, i: [usize; 3]) -> [f32; 8] {
        let sy = self.size[0];
        let sz = self.size[0] * self.size[1];
        let b = i[0] + i[1] * sy + i[2] * sz;
        [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1].map(|o| self.data.get(b + o))
    }

    /// Trilinear value and its gradient (voxel units, the interpolant's own derivative, so
    /// it needs no voxel beyond the cell) at an owned position p.
    #[inline(always)]
    pub fn sample_gradient(&self, p: [f32; 3]) -> (f32, [f32; 3]) {
        let (i, f) = self.locate(p);
        trilinear(&self.corners(i), f)
    }

    /// Trilinear value at an owned position p.
    #[inline(always)]
    pub fn sample(&self, p: [f32; 3]) -> f32 {
        let (i, f) = self.locate(p);
        trilinear(&self.corners(i), f).0
    }
}

/// Trilinear interpolation of 8 corners (X fastest) at `f`, and its gradient.
#[inline(always)]
pub fn trilinear<T>(c: &[T; 8], f: [T; 3]) -> (T, [T; 3])
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>,
{
    let lerp = |a: T, b: T, t: T| a + (b - a) * t;
    let c00 = lerp(c[0], c[1], f[0]);
    let c10 = lerp(c[2], c[3], f[0]);
    let c01 = lerp(c[4], c[5], f[0]);
    let c11 = lerp(c[6], c[7], f[0]);
    let (y0, y1) = (lerp(c00, c10, f[1]), lerp(c01, c11, f[1]));
    let gx = lerp(
        lerp(c[1] - c[0], c[3] - c[2], f[1]),
        lerp(c[5] - c[4], c[7] - c[6], f[1]),
        f[2],
    );
    let gy = lerp(c10 - c00, c11 - c01, f[2]);
    (lerp(y0, y1, f[2]), [gx, gy, y1 - y0])
}

/// A pixel being composited front to back: premultiplied colour and transmittance.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct PixelAcc {
    /// Premultiplied linear RGB so far.
    pub rgb: [f32; 3],
    /// Transmittance so far (1 − opacity).
    pub t: f32,
}

// SAFETY: repr(C), four f32s: no padding, every bit pattern valid.
unsafe impl bytemuck::Zeroable for PixelAcc {}
// SAFETY: as above.
unsafe impl bytemuck::Pod for PixelAcc {}

impl Default for PixelAcc {
    fn default() -> PixelAcc {
        PixelAcc {
            rgb: [0.0; 3],
            t: 1.0,
        }
    }
}

impl PixelAcc {
    /// Whether the ray has stopped (early termination).
    #[inline]
    pub fn done(&self) -> bool {
        self.t < TERMINATE_BELOW
    }
}

/// Composites one shaded sample: colour scaled by `factor`, plus a white highlight `spec`
/// weighted by the sample's opacity.
#[inline(always)]
pub fn composite_shaded(acc: &mut PixelAcc, e: [f32; 4], factor: f32, spec: f32) {
    let hl = (1.0 - e[0]) * spec;
    acc.rgb[0] += acc.t * (e[1] * factor + hl);
    acc.rgb[1] += acc.t * (e[2] * factor + hl);
    acc.rgb[2] += acc.t * (e[3] * factor + hl);
    acc.t *= e[0];
}

/// Composites one sample, given as (transmittance, premultiplied r, g, b).
#[inline(always)]
pub fn composite(acc: &mut PixelAcc, e: [f32; 4]) {
    acc.rgb[0] += acc.t * e[1];
    acc.rgb[1] += acc.t * e[2];
    acc.rgb[2] += acc.t * e[3];
    acc.t *= e[0];
}

/// The scalar caster: composites the samples in [n0, n1) that `block` owns into `acc`,
/// stopping early once the ray is done. Returns the samples taken.
pub fn cast_scalar(
    ray: &VoxelRay,
    n0: u32,
    n1: u32,
    block: &Sampler,
    table: &FrameTable,
    shading: Option<&Shading>,
    acc: &mut PixelAcc,
) -> u64 {
    let mut taken = 0;
    for n in n0..n1 {
        if acc.done() {
            break;
        }
        let p = ray.at(n as f32);
        if !block.owns(p) {
            continue;
        }
        taken += 1;
        let (i, f) = block.locate(p);
        if !block.occupied_cell(i) {
            continue;
        }
        let c = block.corners(i);
        match shading {
            None => composite(acc, table.lookup(trilinear(&c, f).0)),
            Some(sh) => {
                let (v, g) = trilinear(&c, f);
                let (factor, spec) = sh.light(g, ray.light(sh.spacing));
                composite_shaded(acc, table.lookup(v), factor, spec);
            }
        }
    }
    taken
}

/// The voxel-unit rays of every pixel of a camera, row by row.
pub fn pixel_rays(camera: &Camera, spacing: DVec3, delta: f64) -> Vec<VoxelRay> {
    let mut rays = PixelRays::default();
    rays.fill(camera, spacing, delta);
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
    /// The rays of `camera`, bit for bit `VoxelRay::new(&camera.ray(i, j), …)`.
    pub(crate) fn fill(&mut self, camera: &Camera, spacing: DVec3, delta: f64) {
        use rayon::prelude::*;
        let (w, n) = (camera.width.max(1), camera.width * camera.height);
        let inv_spacing = spacing.recip();
        let (cols, rows) = camera.pixel_offsets();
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
                        for (r, &c) in row.iter_mut().zip(&columns) {
                            // camera.ray(i, j).origin, bit for bit.
                            let o = (c + up) * inv_spacing;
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
                            *r = VoxelRay::new(
                                &camera.ray_screen(cols[i], rows[j]),
                                inv_spacing,
                                delta,
                            );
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampler_is_trilinear_and_exact_at_voxels() {
        // A 3×3×3 block of v = x + 10y + 100z is reproduced exactly by trilinear sampling.
        let data: Vec<f32> = (0..27)
            .map(|i| (i % 3 + 10 * ((i / 3) % 3) + 100 * (i / 9)) as f32)
            .collect();
        let s = Sampler {
            data: VoxelData::Wide(&data),
            size: [3, 3, 3],
            base: [5.0, 5.0, 5.0],
            lo: [5.0; 3],
            hi: [7.0; 3],
            hi_inclusive: [true; 3],
            occupied: &[],
            cells: 1,
        };
        assert_eq!(s.sample([5.0, 5.0, 5.0]), 0.0);
        assert_eq!(s.sample([7.0, 7.0, 7.0]), 222.0);
        assert!((s.sample([5.5, 6.25, 6.75]) - (0.5 + 12.5 + 175.0)).abs() < 1e-4);
        assert!(s.owns([7.0, 5.0, 5.0]) && !s.owns([7.01, 5.0, 5.0]) && !s.owns([4.99, 6.0, 6.0]));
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
            rays.fill(&cam, spacing, 0.5);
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

    #[test]
    fn compositing_matches_the_closed_form() {
        // n samples of constant σ: T = exp(−nσΔ), colour = c·(1 − T).
        let mut acc = PixelAcc::default();
        let trans = (-0.3f32 * 0.1).exp();
        for _ in 0..100 {
            composite(
                &mut acc,
                [trans, (1.0 - trans) * 0.5, (1.0 - trans) * 0.25, 0.0],
            );
        }
        let t = (-0.3f64 * 0.1 * 100.0).exp();
        assert!((acc.t as f64 - t).abs() < 1e-5);
        assert!((acc.rgb[0] as f64 - 0.5 * (1.0 - t)).abs() < 1e-5);
    }
}
