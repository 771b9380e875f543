//! The scalar caster: one ray at a time (the conformance reference for the SIMD caster).

use crate::camera::PixelRect;
use crate::composite::{composite, composite_shaded, PixelAcc};
use crate::frame::FrameContext;
use crate::gradient::{central, stencil_in, GradientFilter};
use crate::rays::VoxelRay;
use crate::sampler::{trilinear, Sampler};
use crate::shading::Shading;
use crate::stats::SampleCount;
use crate::tf::FrameTable;

/// The scalar caster: composites the samples in [n0, n1) that `block` owns into `acc`,
/// stopping early once the ray is done. Returns the samples taken, and those skipped
/// unread in transparent macro cells (each an exact no-op).
pub fn cast_scalar(
    ray: &VoxelRay,
    n0: u32,
    n1: u32,
    block: &Sampler,
    table: &FrameTable,
    shading: Option<&Shading>,
    acc: &mut PixelAcc,
) -> SampleCount {
    let mut count = SampleCount::default();
    for n in n0..n1 {
        if acc.done() {
            break;
        }
        let p = ray.at(n as f32);
        if !block.owns(p) {
            continue;
        }
        let (i, f) = block.locate(p);
        if !block.occupied_cell(i) {
            count.skipped += 1;
            continue;
        }
        count.taken += 1;
        let c = block.corners(i);
        match shading {
            None => composite(acc, table.lookup(trilinear(&c, f).0)),
            Some(sh) => {
                let (v, g) = trilinear(&c, f);
                let g = match sh.filter {
                    GradientFilter::Cell => g,
                    GradientFilter::Central => central(&c, &stencil_in(block, i), f),
                };
                let (factor, spec) = sh.light(g, ray.light(sh.spacing));
                composite_shaded(acc, table.lookup(v), factor, spec);
            }
        }
    }
    count
}

/// The scalar caster over the pixels of `r` (inside tile `tile`, whose accumulators are
/// `acc`): samples taken and skipped, pixels that stopped.
pub(crate) fn cast_rect_scalar(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    sampler: &Sampler,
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
            let (n0, n1) = ray.sample_range(sampler.lo, sampler.hi);
            n += cast_scalar(
                ray,
                n0,
                n1,
                sampler,
                &ctx.table,
                ctx.shading.as_ref(),
                pixel,
            );
            stopped += usize::from(pixel.done());
        }
    }
    (n, stopped)
}
