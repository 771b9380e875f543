//! The caster of coarse bricks drawn through the classified levels (`classes`): at each
//! sample the trilinear interpolants of the frame's σ = Σ kᵢσ̄ᵢ and of its Σ kᵢ(σᵢcᵢ)‾ give
//! the sample's transmittance exp(−σΔ) and premultiplied colour (1 − exp(−σΔ))·(σc)/σ, the
//! table's formula on the footprint's means. One ray at a time, and every caster kind casts
//! these bricks with it, so SIMD and scalar frames agree bit for bit; the sample positions
//! and ownership are the value sampler's (`Sampler` over the σ channel).

use crate::camera::PixelRect;
use crate::composite::{composite, composite_shaded, PixelAcc};
use crate::frame::FrameContext;
use crate::rays::VoxelRay;
use crate::sampler::{trilinear, Sampler};
use crate::shading::Shading;
use crate::stats::SampleCount;

/// A classified coarse brick as one frame draws it.
#[derive(Clone, Copy)]
pub(crate) struct ClassSampler<'a> {
    /// The frame's σ per stored voxel, with the brick's geometry (position, ownership).
    pub sigma: Sampler<'a>,
    /// The frame's Σ kᵢ(σᵢcᵢ)‾ per colour channel, laid out as `sigma`'s data.
    pub color: [&'a [f32]; 3],
}

impl ClassSampler<'_> {
    /// The sample at position p: (transmittance, premultiplied r, g, b) over `delta` world
    /// units, and the gradient of σ (stored-voxel units) for shading.
    #[inline]
    fn sample(&self, p: [f32; 3], delta: f32) -> ([f32; 4], [f32; 3]) {
        let (i, f) = self.sigma.locate(p);
        let (sigma, g) = trilinear(&self.sigma.corners(i), f);
        if sigma <= 0.0 {
            return ([1.0, 0.0, 0.0, 0.0], g);
        }
        let sy = self.sigma.size[0];
        let sz = sy * self.sigma.size[1];
        let b = i[0] + i[1] * sy + i[2] * sz;
        let at = [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1];
        let c = self.color.map(|ch| trilinear(&at.map(|o| ch[b + o]), f).0);
        let alpha = -(-sigma * delta).exp_m1();
        let trans = (-sigma * delta).exp();
        (
            [
                trans,
                alpha * c[0] / sigma,
                alpha * c[1] / sigma,
                alpha * c[2] / sigma,
            ],
            g,
        )
    }
}

/// Composites the samples in [n0, n1) that `block` owns into `acc`, stopping once the ray
/// is done: the samples taken.
pub(crate) fn cast_classified(
    ray: &VoxelRay,
    n0: u32,
    n1: u32,
    block: &ClassSampler,
    delta: f32,
    shading: Option<&Shading>,
    acc: &mut PixelAcc,
) -> SampleCount {
    let mut count = SampleCount::default();
    for n in n0..n1 {
        if acc.done() {
            break;
        }
        let p = ray.at(n as f32);
        if !block.sigma.owns(p) {
            continue;
        }
        count.taken += 1;
        let (e, g) = block.sample(p, delta);
        match shading {
            None => composite(acc, e),
            Some(sh) => {
                // Lit by the gradient of what is drawn, at the level's own spacing.
                let (factor, spec) = sh.light(g, ray.light(sh.spacing));
                composite_shaded(acc, e, factor, spec);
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
    let w = tile.x1 - tile.x0;
    let (mut n, mut stopped) = (SampleCount::default(), 0);
    for j in r.y0..r.y1 {
        for i in r.x0..r.x1 {
            let pixel = &mut acc[(j - tile.y0) * w + (i - tile.x0)];
            if pixel.done() {
                continue;
            }
            let ray = &ctx.rays.get(j * ctx.camera.width + i);
            let (n0, n1) = ray.sample_range(block.sigma.lo, block.sigma.hi);
            n += cast_classified(ray, n0, n1, block, ctx.delta, ctx.shading.as_ref(), pixel);
            stopped += usize::from(pixel.done());
        }
    }
    (n, stopped)
}
