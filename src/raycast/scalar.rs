//! The scalar caster: one ray at a time (the conformance reference for the SIMD caster).

use crate::camera::PixelRect;
use crate::composite::{composite, composite_shaded, PixelAcc};
use crate::frame::FrameContext;
use crate::gradient::{central, stencil_in, GradientFilter};
use crate::rays::VoxelRay;
use crate::sampler::{trilinear, Sampler};
use crate::shading::Shading;
use crate::stats::SampleCount;
use crate::tf::{FrameTable, SegmentTable};

use super::segment::{segment, End};

/// The scalar caster: composites the samples in [n0, n1) that `block` owns into `acc`,
/// stopping early once the ray is done. Returns the samples taken, and those skipped
/// unread in transparent macro cells (each an exact no-op). With a pre-integrating table
/// ([`FrameTable::pre`]) each sample taken draws the segment from the sample before it.
pub fn cast_scalar(
    ray: &VoxelRay,
    n0: u32,
    n1: u32,
    block: &Sampler,
    table: &FrameTable,
    shading: Option<&Shading>,
    acc: &mut PixelAcc,
) -> SampleCount {
    if let Some(pre) = &table.pre {
        return cast_scalar_pre(ray, n0, n1, block, pre, shading, acc);
    }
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

/// The value of `block`'s data at the point of its stored voxels nearest `p`: a front
/// sample outside them (past an apron narrower than the step) takes the value at their
/// face rather than an extrapolation.
#[inline(always)]
fn value_at(block: &Sampler, p: [f32; 3]) -> f32 {
    let (i, f) = block.locate(p);
    trilinear(&block.corners(i), f.map(|x| x.clamp(0.0, 1.0))).0
}

/// [`cast_scalar`] pre-integrated: sample n draws the segment from sample n − 1 to n. A
/// sample is read where its macro cell or the one before it on the ray can attenuate, and
/// always the first the block owns: a segment passed unread then has both ends in
/// transparent cells, which touch (a step is at most one cell, `first_stage`), so its values
/// lie in their ranges' union and it is exactly transparent. The front of a segment is the
/// sample before where that was read, else read now from this block (`value_at`, as the
/// SIMD caster does). That is exact where the sample before lies within the block's stored
/// voxels: a step of at most 1 with an apron of 2 (`convert --apron 2`); with an apron of
/// 1, on a brick's low faces along the ray only.
fn cast_scalar_pre(
    ray: &VoxelRay,
    n0: u32,
    n1: u32,
    block: &Sampler,
    pre: &SegmentTable,
    shading: Option<&Shading>,
    acc: &mut PixelAcc,
) -> SampleCount {
    let mut count = SampleCount::default();
    let record = |e: f32| [pre.records[2 * e as usize], pre.records[2 * e as usize + 1]];
    let end = |v: f32| End::at(pre, v, record);
    // The last sample read (its number and end), and whether the last owned sample's cell
    // could attenuate (true before the first: that one is always read).
    let mut front: Option<(u32, End<f32>)> = None;
    let mut cell_before = true;
    for n in n0..n1 {
        if acc.done() {
            break;
        }
        let p = ray.at(n as f32);
        if !block.owns(p) {
            continue;
        }
        let (i, f) = block.locate(p);
        let occupied = block.occupied_cell(i);
        let read = occupied || cell_before;
        cell_before = occupied;
        if !read {
            count.skipped += 1;
            continue;
        }
        count.taken += 1;
        let c = block.corners(i);
        let (v, g) = trilinear(&c, f);
        let back = end(v);
        let from = match front {
            Some((m, e)) if m + 1 == n => e,
            _ => end(value_at(block, ray.at(n as f32 - 1.0))),
        };
        front = Some((n, back));
        let e = segment(&from, &back);
        match shading {
            None => composite(acc, e),
            Some(sh) => {
                let g = match sh.filter {
                    GradientFilter::Cell => g,
                    GradientFilter::Central => central(&c, &stencil_in(block, i), f),
                };
                let (factor, spec) = sh.light(g, ray.light(sh.spacing));
                composite_shaded(acc, e, factor, spec);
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
    each_live_pixel(ctx, acc, tile, r, |ray, pixel| {
        let (n0, n1) = ray.sample_range(sampler.place.lo, sampler.place.hi);
        cast_scalar(
            ray,
            n0,
            n1,
            sampler,
            &ctx.table,
            ctx.shading.as_ref(),
            pixel,
        )
    })
}

/// `cast` over each pixel of `r` (inside tile `tile`, whose accumulators are `acc`) that has
/// not stopped, in row order: the one-ray-at-a-time loop of the scalar and classified
/// casters. Samples counted, pixels that stopped.
pub(crate) fn each_live_pixel(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    mut cast: impl FnMut(&VoxelRay, &mut PixelAcc) -> SampleCount,
) -> (SampleCount, usize) {
    let w = tile.x1 - tile.x0;
    let (mut n, mut stopped) = (SampleCount::default(), 0);
    for j in r.y0..r.y1 {
        for i in r.x0..r.x1 {
            let pixel = &mut acc[(j - tile.y0) * w + (i - tile.x0)];
            if pixel.done() {
                continue;
            }
            n += cast(&ctx.rays.get(j * ctx.camera.width + i), pixel);
            stopped += usize::from(pixel.done());
        }
    }
    (n, stopped)
}
