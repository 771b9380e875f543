//! The caster of coarse bricks drawn through the classified levels (`classes`): at each
//! sample the trilinear interpolants of the frame's σ = Σ kᵢσ̄ᵢ and of its Σ kᵢ(σᵢcᵢ)‾ give
//! the sample's transmittance exp(−σΔ) and premultiplied colour (1 − exp(−σΔ))·(σc)/σ, the
//! table's formula on the footprint's means. One ray at a time, and every caster kind casts
//! these bricks with it, so SIMD and scalar frames agree bit for bit; ownership is the value
//! sampler's, and a brick of level l takes one of every 2ˡ grid samples (`coarse_steps`).

use crate::camera::PixelRect;
use crate::composite::{composite, composite_shaded, PixelAcc};
use crate::frame::FrameContext;
use crate::raycast::coarse_steps::segments;
use crate::rays::VoxelRay;
use crate::sampler::{trilinear, Sampler};
use crate::shading::Shading;
use crate::stats::SampleCount;
use wide::f32x4;

/// A classified coarse brick as one frame draws it (`classes::WeightedBrick`).
#[derive(Clone, Copy)]
pub(crate) struct ClassSampler<'a> {
    /// The brick's geometry (position, ownership, macro cells and which of them can
    /// attenuate); its `data` is not read: the voxels are `voxels`.
    pub geometry: Sampler<'a>,
    /// (σ, σr, σg, σb) per stored voxel, laid out as `geometry`'s voxels.
    pub voxels: &'a [[f32; 4]],
    /// The shading normal per stored voxel (three lanes and a 0), laid out alike.
    pub normals: &'a [[f32; 4]],
    /// Grid samples per sample taken: 2ˡ at level l (`coarse_steps`).
    pub stride: u32,
}

impl ClassSampler<'_> {
    /// The 8 corners of stored cell `i` (X fastest) in `of` (the voxels or the normals).
    #[inline(always)]
    fn corners(&self, of: &[[f32; 4]], i: [usize; 3]) -> [f32x4; 8] {
        let sy = self.geometry.size[0];
        let sz = sy * self.geometry.size[1];
        let b = i[0] + i[1] * sy + i[2] * sz;
        // Spelled out: `array::map` over the offsets is not inlined (a call per sample).
        let v = |o: usize| f32x4::from(of[b + o]);
        [
            v(0),
            v(1),
            v(sy),
            v(sy + 1),
            v(sz),
            v(sz + 1),
            v(sy + sz),
            v(sy + sz + 1),
        ]
    }
}

/// The sample of interpolated channels `v` = (σ, σr, σg, σb) over `delta` world units:
/// (transmittance, premultiplied r, g, b), the table's formula on the footprint's means.
#[inline(always)]
fn optical(v: [f32; 4], delta: f32) -> [f32; 4] {
    let sigma = v[0];
    if sigma <= 0.0 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    // One exponential a sample (the sample's opacity loses nothing an 8-bit or 16-bit
    // image shows: 1 − e^(−x) rounds to within 2⁻²⁴/x of itself).
    let trans = (-sigma * delta).exp();
    let alpha = 1.0 - trans;
    [
        trans,
        alpha * v[1] / sigma,
        alpha * v[2] / sigma,
        alpha * v[3] / sigma,
    ]
}

/// Composites the samples of `ray` that `block` owns into `acc`, one per `block.stride`
/// grid samples (`coarse_steps::segments`), stopping once the ray is done: the samples
/// taken, and those skipped where σ = 0 (each counted once per segment).
pub(crate) fn cast_classified(
    ray: &VoxelRay,
    block: &ClassSampler,
    delta: f32,
    shading: Option<&Shading>,
    acc: &mut PixelAcc,
) -> SampleCount {
    let mut count = SampleCount::default();
    let g = &block.geometry;
    let (n0, n1) = g.owned_samples(ray);
    for (n, len) in segments(n0, n1, block.stride) {
        if acc.done() {
            break;
        }
        let p = ray.at(n as f32);
        let (i, f) = g.locate(p);
        if !g.occupied_cell(i) {
            // σ = 0 at every voxel the sample reads: an exact no-op.
            count.skipped += 1;
            continue;
        }
        count.taken += 1;
        let c = block.corners(block.voxels, i);
        let f = f.map(f32x4::splat);
        let length = delta * len as f32;
        let v = trilinear(&c, f).0;
        match shading {
            None => composite(acc, optical(v.to_array(), length)),
            Some(sh) => {
                // Lit by the footprint's mean of the fine gradients where the TF shows them
                // (`classes::frame_channels`), not by the gradient of the coarse σ, which
                // terraces where a thin shell crosses the coarse voxels.
                let n = trilinear(&block.corners(block.normals, i), f).0.to_array();
                let (factor, spec) = sh.light([n[0], n[1], n[2]], ray.light(sh.spacing));
                composite_shaded(acc, optical(v.to_array(), length), factor, spec);
            }
        }
    }
    count
}

/// `cast_classified` over the pixels of `r` (inside tile `tile`, whose accumulators are
/// `acc`): samples taken, pixels that stopped.
pub(crate) fn cast_rect_classified(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    block: &ClassSampler,
) -> (SampleCount, usize) {
    super::scalar::each_live_pixel(ctx, acc, tile, r, |ray, pixel| {
        cast_classified(ray, block, ctx.delta, ctx.shading.as_ref(), pixel)
    })
}
