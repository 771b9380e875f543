//! POF culling (the paper's 3.3 and 4.2.1): bricks front to back against a buffer of
//! accumulated optical depth; a brick is culled when every pixel its box covers is already
//! beyond the threshold; otherwise its POF lower bounds are added to the pixels they speak
//! for. It reads POFs only: no voxel, no payload is touched. Screen tiles run in parallel;
//! each pixel's decisions depend only on that pixel, so the result equals the sequential pass.

use crate::error::Result;
use crate::frame::{FrameContext, PlacedBrick};
use crate::pof::{BrickBound, Combine, PofCursor, PofStore};
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// Tile edge of the culling pass.
const CULL_TILE: usize = 64;

/// Every placed brick's POF bound for this frame (`brick_bound`), in the order of
/// `ctx.bricks`: computed once per frame, read by POF culling and by feedback culling's
/// pending credits. `pofs[l]` holds level l's POFs (a brick of a level without them is
/// credited only its value-range floor); a POF record that cannot be read is an error.
pub(crate) fn brick_bounds(
    ctx: &FrameContext,
    pofs: &[Option<PofStore>],
    k: &[f64],
    combine: Combine,
    spacing: &DVec3,
) -> Result<Vec<BrickBound>> {
    ctx.bricks
        .par_iter()
        // A cursor per level: a cursor's chunks are keyed by view only, so one shared by two
        // levels' POF files would serve one level's chunk for the other's brick.
        .map_init(
            || -> Vec<PofCursor> { pofs.iter().map(|_| PofCursor::default()).collect() },
            |curs, b| {
                brick_bound(
                    ctx,
                    pofs,
                    k,
                    combine,
                    spacing,
                    b,
                    &mut curs[b.level as usize],
                )
            },
        )
        .collect()
}

/// Indices (into `ctx.bricks`) of the bricks POF culling keeps, in visibility order;
/// `per_brick` is every brick's bound (`brick_bounds`), `spacing` the world spacing.
pub(crate) fn pof_cull(
    ctx: &FrameContext,
    per_brick: &[BrickBound],
    threshold: f64,
    spacing: &DVec3,
) -> Vec<usize> {
    let opaque = (-(1.0 - threshold).ln()) as f32;
    let sp = spacing.as_vec3();
    let (w, h) = (ctx.camera.width, ctx.camera.height);
    let tiles: Vec<(usize, usize)> = (0..h.div_ceil(CULL_TILE))
        .flat_map(|ty| (0..w.div_ceil(CULL_TILE)).map(move |tx| (tx, ty)))
        .collect();
    let flags: Vec<Vec<bool>> = tiles
        .par_iter()
        // One task per tile: their costs differ widely (see `render::tiles`).
        .with_max_len(1)
        .map(|&(tx, ty)| {
            let (x0, y0) = (tx * CULL_TILE, ty * CULL_TILE);
            let (x1, y1) = ((x0 + CULL_TILE).min(w), (y0 + CULL_TILE).min(h));
            let tw = x1 - x0;
            let mut buf = vec![0f32; tw * (y1 - y0)];
            let mut visible = vec![false; ctx.bricks.len()];
            for (bi, b) in ctx.bricks.iter().enumerate() {
                let (bx0, by0) = (b.rect.x0.max(x0), b.rect.y0.max(y0));
                let (bx1, by1) = (b.rect.x1.min(x1), b.rect.y1.min(y1));
                if bx0 >= bx1 || by0 >= by1 {
                    continue;
                }
                // Visible as soon as one covered pixel is not yet opaque.
                let mut seen = false;
                'scan: for j in by0..by1 {
                    for i in bx0..bx1 {
                        if buf[(j - y0) * tw + (i - x0)] < opaque
                            && ctx.rays.get(j * w + i).chord(b.lo, b.hi, ctx.delta) > 0.0
                        {
                            seen = true;
                            break 'scan;
                        }
                    }
                }
                if !seen {
                    continue;
                }
                visible[bi] = true;
                let d = &per_brick[bi];
                if d.is_zero() {
                    continue;
                }
                for j in by0..by1 {
                    for i in bx0..bx1 {
                        let px = &mut buf[(j - y0) * tw + (i - x0)];
                        if *px >= opaque {
                            continue;
                        }
                        let ray = &ctx.rays.get(j * w + i);
                        let c = ray.chord(b.lo, b.hi, ctx.delta);
                        let o = Vec3::from_array(ray.o) * sp;
                        *px += d.credit(o, Vec3::from_array(ray.s) * sp, c, ctx.delta);
                    }
                }
            }
            visible
        })
        .collect();
    (0..ctx.bricks.len())
        .filter(|&bi| flags.iter().any(|f| f[bi]))
        .collect()
}

/// Brick `b`'s POF for this frame (its view direction, weights `k`), with the floor of its
/// value range (`BrickBound::with_floor`): what it credits the pixels it covers.
pub(crate) fn brick_bound(
    ctx: &FrameContext,
    pofs: &[Option<PofStore>],
    k: &[f64],
    combine: Combine,
    spacing: &DVec3,
    b: &PlacedBrick,
    cur: &mut PofCursor,
) -> Result<BrickBound> {
    let lo = DVec3::from_array(b.lo.map(|v| v as f64)) * *spacing;
    let hi = DVec3::from_array(b.hi.map(|v| v as f64)) * *spacing;
    let dir = ctx.camera.view_dir_at((lo + hi) * 0.5);
    let bound = match pofs.get(b.level as usize) {
        // A brick the clip box trims keeps only the floor: its POF covers the whole brick.
        _ if b.clipped => BrickBound::floor_only(lo, hi),
        Some(Some(p)) => p.bound(b.id, k, dir, combine, lo, hi, cur)?,
        // A level without POFs: only the value-range floor, which holds at any level.
        _ => BrickBound::floor_only(lo, hi),
    };
    Ok(bound.with_floor(ctx.table.min_sample_depth(b.range.0, b.range.1), ctx.delta))
}
