//! The explicit-SIMD packet caster (placeholder being replaced: currently per-pixel scalar).

use super::{cast_scalar, PixelAcc, Sampler};
use crate::camera::PixelRect;
use crate::render::FrameContext;

/// Casts the pixels of `r` (inside tile `tile`, whose accumulators are `acc`) through one block.
pub(crate) fn cast_rect(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    block: &Sampler,
) -> u64 {
    let w = tile.x1 - tile.x0;
    let mut n = 0;
    for j in r.y0..r.y1 {
        for i in r.x0..r.x1 {
            let a = &mut acc[(j - tile.y0) * w + (i - tile.x0)];
            if a.done() {
                continue;
            }
            let ray = &ctx.rays[j * ctx.camera.width + i];
            let (n0, n1) = ray.sample_range(block.lo, block.hi);
            n += cast_scalar(ray, n0, n1, block, &ctx.table, ctx.delta, a);
        }
    }
    n
}
