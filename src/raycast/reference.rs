//! The f64 reference: image order, exact ray–box clipping, midpoint samples of a fine step
//! (1/16 voxel by default), the TF evaluated exactly (no tables), no culling, no early
//! termination. The truth every speed-up is measured against. It holds the whole volume in
//! memory, so it is for volumes that fit.

use crate::camera::{Camera, Ray};
use crate::clip::ClipBox;
use crate::error::Result;
use crate::gradient::{central, stencil_of, GradientFilter};
use crate::image::Image;
use crate::rays::slab;
use crate::sample_phase::first_sample_phase;
use crate::tf::{BasisTables, TableAxis, WeightedFamily};
use glam::DVec3;
use pofvol_bricks::Store;
use rayon::prelude::*;

/// Default reference step, in units of the smallest spacing.
pub use crate::frame::REFERENCE_STEP;

/// A volume held whole, with which bricks are empty under the frame's weights.
pub struct DenseVolume {
    dims: [usize; 3],
    values: Vec<f32>,
    brick: usize,
    counts: [usize; 3],
    empty: Vec<bool>,
    /// The store's gradient filter (from its apron), so the reference shades as a render.
    filter: GradientFilter,
}

impl DenseVolume {
    /// Decodes every brick of `store` (which are empty is `member`'s question).
    pub fn load(store: &Store, member: WeightedFamily) -> Result<DenseVolume> {
        let WeightedFamily {
            family: tf,
            weights: k,
        } = member;
        let g = *store.grid();
        let dims = g.dims.map(|d| d as usize);
        let n = dims[0]
            .checked_mul(dims[1])
            .and_then(|v| v.checked_mul(dims[2]))
            .filter(|&v| v <= 1 << 31)
            .ok_or_else(|| {
                crate::error::Error::setting(
                    crate::setting::Setting::Reference,
                    "the volume is too large to hold whole",
                )
            })?;
        let mut values = vec![0f32; n];
        let p = g.padded();
        let a = g.apron as usize;
        let tables = BasisTables::new(tf, TableAxis::for_store(store.header()));
        let member = tables.member(k);
        let mut raw = Vec::new();
        let mut vals = Vec::new();
        let mut empty = vec![false; g.len()];
        for id in 0..g.len() as u32 {
            let e = store.entry(id)?;
            empty[id as usize] = member.empty(e.min, e.max);
            let c = g.coords(id);
            let r = g.voxel_range(c);
            store.read_brick_f32(0, id, &mut raw, &mut vals)?;
            let o = g.origin(c).map(|v| v as usize);
            for z in r[2].0 as usize..r[2].1 as usize {
                for y in r[1].0 as usize..r[1].1 as usize {
                    let src = ((z - o[2] + a) * p + (y - o[1] + a)) * p + a;
                    let dst = (z * dims[1] + y) * dims[0] + r[0].0 as usize;
                    let len = (r[0].1 - r[0].0) as usize;
                    values[dst..dst + len].copy_from_slice(&vals[src..src + len]);
                }
            }
        }
        Ok(DenseVolume {
            dims,
            values,
            brick: g.brick as usize,
            counts: g.counts.map(|c| c as usize),
            empty,
            filter: GradientFilter::for_apron(g.apron),
        })
    }

    /// Trilinear value and its gradient (voxel units) at voxel position q (inside the box).
    pub(crate) fn sample_gradient(&self, q: DVec3) -> (f64, [f64; 3]) {
        let d = self.dims;
        let mut i = [0usize; 3];
        let mut f = [0f64; 3];
        for a in 0..3 {
            let x = q[a].clamp(0.0, (d[a] - 1) as f64);
            let fl = x.floor().min((d[a].max(2) - 2) as f64).max(0.0);
            i[a] = fl as usize;
            f[a] = x - fl;
        }
        let at = |x: usize, y: usize, z: usize| {
            let (x, y, z) = (x.min(d[0] - 1), y.min(d[1] - 1), z.min(d[2] - 1));
            self.values[(z * d[1] + y) * d[0] + x] as f64
        };
        let c: [f64; 8] = std::array::from_fn(|k| {
            at(i[0] + (k & 1), i[1] + ((k >> 1) & 1), i[2] + ((k >> 2) & 1))
        });
        let (v, g) = super::trilinear(&c, f);
        match self.filter {
            GradientFilter::Cell => (v, g),
            GradientFilter::Central => {
                // Beyond the volume the nearest face voxel repeats, as in the store's apron.
                let at = |p: [i64; 3]| {
                    let [x, y, z] = [0, 1, 2].map(|a| p[a].clamp(0, d[a] as i64 - 1) as usize);
                    at(x, y, z)
                };
                (v, central(&c, &stencil_of(i.map(|x| x as i64), at), f))
            }
        }
    }

    /// The far corner of the volume's world box (the near one is the origin).
    pub(crate) fn world_hi(&self, spacing: DVec3) -> DVec3 {
        let d = self.dims;
        DVec3::new((d[0] - 1) as f64, (d[1] - 1) as f64, (d[2] - 1) as f64) * spacing
    }

    fn empty_at(&self, q: DVec3) -> bool {
        let b = |a: usize| ((q[a].max(0.0) as usize) / self.brick).min(self.counts[a] - 1);
        self.empty[(b(2) * self.counts[1] + b(1)) * self.counts[0] + b(0)]
    }
}

/// What the f64 reference draws: the volume `vol` under one member of a family (`member`,
/// its weights applied to the exact TF), seen by `camera`, sampled every `step` units of
/// the smallest of `spacing` (the world spacing).
#[derive(Clone, Copy)]
pub struct ReferenceShot<'a> {
    pub vol: &'a DenseVolume,
    pub member: WeightedFamily<'a>,
    pub camera: &'a Camera,
    pub spacing: DVec3,
    pub step: f64,
}

/// Renders the reference image.
pub fn render_reference(
    vol: &DenseVolume,
    member: WeightedFamily,
    camera: &Camera,
    spacing: DVec3,
    step: f64,
    shade: bool,
) -> Image {
    let shot = ReferenceShot {
        vol,
        member,
        camera,
        spacing,
        step,
    };
    render_reference_clipped(&shot, shade, None)
}

/// Renders the reference image of what lies inside `clip` (default `None`: the whole
/// volume): every ray clipped exactly to the volume's box and the clip box.
pub fn render_reference_clipped(
    shot: &ReferenceShot,
    shade: bool,
    clip: Option<&ClipBox>,
) -> Image {
    render_reference_jittered(shot, shade, clip, false)
}

/// `render_reference_clipped`, with `jitter`: each ray's first segment is the pixel's phase
/// (`first_sample_phase`) of a step long, and the midpoint segments follow it, as the
/// casters' jittered rays start their sample grids that phase of a step past P₀.
pub fn render_reference_jittered(
    shot: &ReferenceShot,
    shade: bool,
    clip: Option<&ClipBox>,
    jitter: bool,
) -> Image {
    let ReferenceShot {
        vol,
        member: WeightedFamily {
            family: tf,
            weights: k,
        },
        camera,
        spacing,
        step,
    } = *shot;
    let sh = super::Shading::new(spacing);
    let h = step * spacing.min_element();
    let (lo, hi) = (DVec3::ZERO, vol.world_hi(spacing));
    let Some((lo, hi)) = clip.map_or(Some((lo, hi)), |c| c.intersect(lo, hi)) else {
        return Image::new(camera.width, camera.height);
    };
    trace_box(camera, lo, hi, jitter, |ray, t0, t1, phase| {
        let (mut c, mut t) = ([0f64; 3], 1f64);
        // With a phase, a first segment [t0, t0 + phase·h] (clipped to the ray's exit), and
        // the rest from its end; without, the rest is every segment.
        let first = (phase > 0.0).then(|| (t0, (phase * h).min(t1 - t0)));
        let t0 = first.map_or(t0, |(a, len)| a + len);
        let segments = if t1 > t0 {
            ((t1 - t0) / h).ceil() as usize
        } else {
            0
        };
        let rest = (0..segments).map(|m| {
            let a = t0 + m as f64 * h;
            (a, (t1 - a).min(h))
        });
        for (a, len) in first.into_iter().chain(rest) {
            let q = (ray.origin + ray.dir * (a + 0.5 * len)) / spacing;
            if vol.empty_at(q) {
                continue;
            }
            let (v, grad) = vol.sample_gradient(q);
            let (mut sig, mut sc) = (0f64, [0f64; 3]);
            for (b, kb) in tf.bases.iter().zip(k) {
                let s = kb * b.sigma_at(v);
                if s > 0.0 {
                    let col = b.color_at(v);
                    sig += s;
                    for ch in 0..3 {
                        sc[ch] += s * col[ch];
                    }
                }
            }
            if sig <= 0.0 {
                continue;
            }
            let trans = (-sig * len).exp();
            let w = t * (1.0 - trans) / sig;
            let (factor, spec) = if shade {
                let n: [f64; 3] = std::array::from_fn(|a| grad[a] * sh.inv_spacing[a] as f64);
                let m = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if m < 1e-12 {
                    ((sh.ambient + sh.diffuse) as f64, 0.0)
                } else {
                    let ndl = ((-n[0] * ray.dir.x - n[1] * ray.dir.y - n[2] * ray.dir.z) / m)
                        .abs()
                        .min(1.0);
                    (
                        sh.ambient as f64 + sh.diffuse as f64 * ndl,
                        sh.specular as f64 * ndl.powi(sh.power),
                    )
                }
            } else {
                (1.0, 0.0)
            };
            for ch in 0..3 {
                c[ch] += w * sc[ch] * factor + t * (1.0 - trans) * spec;
            }
            t *= trans;
        }
        [c[0] as f32, c[1] as f32, c[2] as f32, (1.0 - t) as f32]
    })
}

/// The image of `pixel(ray, t0, t1, phase)` for every pixel whose ray meets the world box
/// [lo, hi] over [t0, t1]; pixels whose rays miss it stay transparent. `phase` is the
/// pixel's `first_sample_phase` with `jitter`, else 0. Image order, rows in parallel: the
/// loop both f64 references share.
pub(crate) fn trace_box(
    camera: &Camera,
    lo: DVec3,
    hi: DVec3,
    jitter: bool,
    pixel: impl Fn(&Ray, f64, f64, f64) -> [f32; 4] + Sync,
) -> Image {
    let mut img = Image::new(camera.width, camera.height);
    img.pixels
        .par_chunks_mut(camera.width)
        .enumerate()
        .for_each(|(j, row)| {
            for (i, px) in row.iter_mut().enumerate() {
                let ray = camera.ray(i, j);
                if let Some((t0, t1)) = slab(ray.origin, ray.dir, lo, hi) {
                    let phase = if jitter {
                        first_sample_phase(i, j)
                    } else {
                        0.0
                    };
                    *px = pixel(&ray, t0, t1, phase);
                }
            }
        });
    img
}
