//! POF culling (the paper's 3.3 and 4.2.1): bricks front to back against a buffer of
//! accumulated optical depth; a brick is culled when every pixel its box covers is already
//! beyond the threshold; otherwise its POF lower bounds are added to the pixels they speak
//! for. It reads POFs only: no voxel, no payload is touched. Screen tiles run in parallel;
//! each pixel's decisions depend only on that pixel, so the result equals the sequential pass.

use super::columns;
use crate::camera::PixelRect;
use crate::error::Result;
use crate::frame::{FrameContext, PlacedBrick};
use crate::pof::{BrickBound, PofCursor, PofStore, PofWeighting};
use crate::rays::RayLanes;
use glam::DVec3;
use rayon::prelude::*;
use wide::{f32x8, CmpGe, CmpGt, CmpLt};

/// Tile edge of the culling pass.
const CULL_TILE: usize = 64;

/// Every placed brick's POF bound for this frame (`brick_bound`), in the order of
/// `ctx.bricks`: computed once per frame, read by POF culling and by feedback culling's
/// pending credits. `pofs[l]` holds level l's POFs (a brick of a level without them is
/// credited only its value-range floor); a POF record that cannot be read is an error.
pub(crate) fn brick_bounds(
    ctx: &FrameContext,
    pofs: &[Option<PofStore>],
    w: PofWeighting,
    spacing: &DVec3,
) -> Result<Vec<BrickBound>> {
    ctx.bricks
        .par_iter()
        // A cursor per level: a cursor's chunks are keyed by view only, so one shared by two
        // levels' POF files would serve one level's chunk for the other's brick.
        .map_init(
            || -> Vec<PofCursor> { pofs.iter().map(|_| PofCursor::default()).collect() },
            |curs, b| brick_bound(ctx, pofs, w, spacing, b, &mut curs[b.level as usize]),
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
    let sp = spacing.as_vec3().to_array();
    let (w, h) = (ctx.camera.width, ctx.camera.height);
    let (ntx, nty) = (w.div_ceil(CULL_TILE), h.div_ceil(CULL_TILE));
    let bins = TileBins::new(ctx.bricks.iter().map(|b| b.rect), w, h);
    let kept: Vec<Vec<u32>> = (0..ntx * nty)
        .into_par_iter()
        // One task per tile: their costs differ widely (see `render::tiles`).
        .with_max_len(1)
        .map(|t| cull_tile(ctx, per_brick, &bins, opaque, sp, t).0)
        .collect();
    let mut keep = vec![false; ctx.bricks.len()];
    for &bi in kept.iter().flatten() {
        keep[bi as usize] = true;
    }
    (0..ctx.bricks.len()).filter(|&bi| keep[bi]).collect()
}

/// POF culling of cull tile `t` (row-major tiles of `CULL_TILE`²) of a frame whose bricks
/// are binned in `bins`: the bricks visible in it, in visibility order, and its pixels'
/// accumulated optical depths afterwards (row-major over the tile); `opaque` is the
/// threshold's optical depth, `sp` the world spacing.
fn cull_tile(
    ctx: &FrameContext,
    per_brick: &[BrickBound],
    bins: &TileBins,
    opaque: f32,
    sp: [f32; 3],
    t: usize,
) -> (Vec<u32>, Vec<f32>) {
    let (w, h) = (ctx.camera.width, ctx.camera.height);
    let ntx = w.div_ceil(CULL_TILE);
    let (x0, y0) = ((t % ntx) * CULL_TILE, (t / ntx) * CULL_TILE);
    let (x1, y1) = ((x0 + CULL_TILE).min(w), (y0 + CULL_TILE).min(h));
    let tw = x1 - x0;
    let mut buf = vec![0f32; tw * (y1 - y0)];
    // Per row of the tile, bit i: whether pixel i is open (its depth below opaque);
    // a covered row with no open pixel is passed over without reading its depths.
    let mut open = vec![if 0.0 < opaque { columns(0, tw) } else { 0 }; y1 - y0];
    let mut visible = Vec::new();
    for &bi in bins.of(t) {
        let b = &ctx.bricks[bi as usize];
        let (bx0, by0) = (b.rect.x0.max(x0), b.rect.y0.max(y0));
        let (bx1, by1) = (b.rect.x1.min(x1), b.rect.y1.min(y1));
        let span = columns(bx0 - x0, bx1 - x0);
        // Visible as soon as one covered open pixel's ray crosses the box; 8 pixels
        // of a row at a time (`RayLanes`), bit for bit the scalar chords.
        let seen = (by0..by1).any(|j| {
            let mut left = open[j - y0] & span;
            while left != 0 {
                let c = left.trailing_zeros() as usize;
                let n = (bx1 - x0 - c).min(RayLanes::N);
                let lanes = columns(0, n) << c;
                let crosses = ctx
                    .rays
                    .lanes(j * w + x0 + c, n)
                    .chord(b.place.lo, b.place.hi, ctx.delta)
                    .cmp_gt(f32x8::splat(0.0))
                    .move_mask() as u64;
                if (crosses << c) & left & lanes != 0 {
                    return true;
                }
                left &= !lanes;
            }
            false
        });
        if !seen {
            continue;
        }
        visible.push(bi);
        let d = &per_brick[bi as usize];
        if d.is_zero() {
            continue;
        }
        for j in by0..by1 {
            for x in (bx0..bx1).step_by(RayLanes::N) {
                let n = (bx1 - x).min(RayLanes::N);
                let px = &mut buf[(j - y0) * tw + (x - x0)..][..n];
                let before = lanes(px);
                let credited = !before.cmp_ge(f32x8::splat(opaque));
                if credited.none() {
                    continue;
                }
                let ray = ctx.rays.lanes(j * w + x, n);
                let c = ray.chord(b.place.lo, b.place.hi, ctx.delta);
                let scaled = |v: [f32x8; 3]| [0, 1, 2].map(|a| v[a] * f32x8::splat(sp[a]));
                let credit = d.credit_lanes(scaled(ray.o), scaled(ray.s), c, ctx.delta);
                let after = credited.blend(before + credit, before);
                px.copy_from_slice(&after.to_array()[..n]);
                let now_open = after.cmp_lt(f32x8::splat(opaque)).move_mask() as u64;
                let at = x - x0;
                let row = &mut open[j - y0];
                *row = (*row & !(columns(0, n) << at)) | ((now_open & columns(0, n)) << at);
            }
        }
    }
    (visible, buf)
}

/// Up to `RayLanes::N` pixels' accumulated depths in lanes; lanes past them are infinite
/// (never open).
#[inline(always)]
fn lanes(px: &[f32]) -> f32x8 {
    let mut v = [f32::INFINITY; RayLanes::N];
    v[..px.len()].copy_from_slice(px);
    f32x8::from(v)
}

/// The bricks whose footprint meets each cull tile (row-major tiles of `CULL_TILE`²), each
/// tile's in visibility order: a tile visits only its own, not every brick on screen.
struct TileBins {
    /// Tile t's bricks are `bricks[start[t]..start[t + 1]]`.
    start: Vec<usize>,
    /// Indices into the frame's bricks.
    bricks: Vec<u32>,
}

impl TileBins {
    /// The bins of the bricks with footprints `rects` (in visibility order) on a `w`×`h`
    /// screen.
    fn new(rects: impl Iterator<Item = PixelRect> + Clone, w: usize, h: usize) -> TileBins {
        let ntx = w.div_ceil(CULL_TILE);
        // The tiles a footprint meets: x in [x0, x1) meets tile columns x0/T ..= (x1 − 1)/T,
        // clipped to the screen; an empty or off-screen footprint meets none.
        let span = |a0: usize, a1: usize, n: usize| {
            let a1 = a1.min(n);
            (a0 < a1).then(|| (a0 / CULL_TILE, (a1 - 1) / CULL_TILE))
        };
        let tiles = |r: PixelRect| {
            span(r.x0, r.x1, w)
                .zip(span(r.y0, r.y1, h))
                .into_iter()
                .flat_map(move |((tx0, tx1), (ty0, ty1))| {
                    (ty0..=ty1).flat_map(move |ty| (tx0..=tx1).map(move |tx| ty * ntx + tx))
                })
        };
        let mut start = vec![0usize; ntx * h.div_ceil(CULL_TILE) + 1];
        for r in rects.clone() {
            for t in tiles(r) {
                start[t + 1] += 1;
            }
        }
        for t in 1..start.len() {
            start[t] += start[t - 1];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; start[start.len() - 1]];
        for (bi, r) in rects.enumerate() {
            for t in tiles(r) {
                order[fill[t]] = bi as u32;
                fill[t] += 1;
            }
        }
        TileBins {
            start,
            bricks: order,
        }
    }

    /// Tile t's bricks, in visibility order.
    fn of(&self, t: usize) -> &[u32] {
        &self.bricks[self.start[t]..self.start[t + 1]]
    }
}

/// Brick `b`'s POF for this frame (its view direction, weighting `w`), with the floor of its
/// value range (`BrickBound::with_floor`): what it credits the pixels it covers.
pub(crate) fn brick_bound(
    ctx: &FrameContext,
    pofs: &[Option<PofStore>],
    w: PofWeighting,
    spacing: &DVec3,
    b: &PlacedBrick,
    cur: &mut PofCursor,
) -> Result<BrickBound> {
    let lo = DVec3::from_array(b.place.lo.map(|v| v as f64)) * *spacing;
    let hi = DVec3::from_array(b.place.hi.map(|v| v as f64)) * *spacing;
    let dir = ctx.camera.view_dir_at((lo + hi) * 0.5);
    let bound = match pofs.get(b.level as usize) {
        // A brick the clip box trims keeps only the floor: its POF covers the whole brick.
        _ if b.clipped => BrickBound::floor_only(lo, hi),
        // A classified brick draws its footprint's means: neither its level's POFs nor its
        // value range bound them, so it is credited nothing (culling stays conservative).
        _ if b.classified => return Ok(BrickBound::floor_only(lo, hi)),
        Some(Some(p)) => p.bound(b.id, w, dir, lo, hi, cur)?,
        // A level without POFs: only the value-range floor, which holds at any level.
        _ => BrickBound::floor_only(lo, hi),
    };
    Ok(bound.with_floor(ctx.table.min_sample_depth(b.range.0, b.range.1), ctx.delta))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Projection};
    use crate::rays::PixelRays;
    use crate::tf::{BasisTables, TableAxis, TfFamily};
    use glam::Vec3;

    /// A small deterministic generator.
    struct Lcg(u64);
    impl Lcg {
        fn below(&mut self, n: usize) -> usize {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 33) as usize % n.max(1)
        }
        fn unit(&mut self) -> f32 {
            self.below(1 << 24) as f32 / (1u32 << 24) as f32
        }
        fn pick<T: Copy>(&mut self, v: &[T]) -> T {
            v[self.below(v.len())]
        }
    }

    /// POF culling as defined (main's first pass, before tiles, bins, lanes and masks):
    /// the bricks in visibility order against one whole-image buffer of optical depth; a
    /// brick is visible iff some pixel of its footprint (clipped to the image) has a depth
    /// below opaque and a positive chord through its box; then its credit is added to every
    /// pixel of its footprint not yet opaque. The visible bricks and the final depths.
    fn reference(
        ctx: &FrameContext,
        per_brick: &[BrickBound],
        threshold: f64,
        spacing: &DVec3,
    ) -> (Vec<usize>, Vec<f32>) {
        let opaque = (-(1.0 - threshold).ln()) as f32;
        let sp = spacing.as_vec3();
        let (w, h) = (ctx.camera.width, ctx.camera.height);
        let mut depth = vec![0f32; w * h];
        let mut visible = Vec::new();
        for (bi, b) in ctx.bricks.iter().enumerate() {
            let (x0, x1) = (b.rect.x0, b.rect.x1.min(w));
            let (y0, y1) = (b.rect.y0, b.rect.y1.min(h));
            let covered: Vec<usize> = (y0..y1)
                .flat_map(|j| (x0..x1).map(move |i| j * w + i))
                .collect();
            let chord = |p: usize| ctx.rays.get(p).chord(b.place.lo, b.place.hi, ctx.delta);
            if !covered.iter().any(|&p| depth[p] < opaque && chord(p) > 0.0) {
                continue;
            }
            visible.push(bi);
            for &p in &covered {
                if depth[p] >= opaque {
                    continue;
                }
                let ray = ctx.rays.get(p);
                let (o, s) = (Vec3::from_array(ray.o) * sp, Vec3::from_array(ray.s) * sp);
                depth[p] += per_brick[bi].credit(o, s, chord(p), ctx.delta);
            }
        }
        (visible, depth)
    }

    /// One random frame: its camera (orthographic or perspective, axis-parallel views
    /// among them), spacing, step, bricks in visibility order (boxes, some flat, with their
    /// footprints, some grown, shrunk, moved or past the image's edges) and their bounds
    /// (zero, floor only, 1–3² sub-footprints with and without a floor).
    struct Case {
        camera: Camera,
        spacing: DVec3,
        delta: f64,
        bricks: Vec<PlacedBrick>,
        bounds: Vec<BrickBound>,
        threshold: f64,
    }

    fn random_case(g: &mut Lcg, case: usize) -> Case {
        let spacing = g.pick(&[
            DVec3::ONE,
            DVec3::new(1.0, 0.9, 1.5),
            DVec3::new(0.7, 1.2, 1.0),
        ]);
        let dims = DVec3::new(40.0, 32.0, 24.0);
        let extent = dims * spacing;
        let (w, h) = g.pick(&[(150, 97), (150, 97), (150, 97), (64, 64), (65, 130), (7, 3)]);
        let projection = if case.is_multiple_of(2) {
            Projection::Ortho
        } else {
            Projection::Perspective {
                fov: g.pick(&[20.0, 50.0]),
            }
        };
        let (theta, phi) = (g.unit() as f64 * 180.0, g.unit() as f64 * 360.0 - 180.0);
        let mut camera = Camera::new(theta, phi, projection, extent, w, h).unwrap();
        if case.is_multiple_of(3) {
            // Along an axis: orthographic rays then have steps of exactly 0 on two axes.
            let axes = [DVec3::X, DVec3::Y, DVec3::Z];
            let a = g.below(3);
            let d = axes[a] * g.pick(&[1.0, -1.0]);
            camera = camera
                .looking_from(d, axes[(a + 1) % 3], crate::setting::Setting::View)
                .unwrap();
        }
        let delta = g.pick(&[0.5, 1.0, 0.37]) * spacing.min_element();
        let n = g.pick(&[1, 10, 40, 80]);
        let mut placed: Vec<(f64, PlacedBrick, BrickBound)> = (0..n)
            .map(|i| {
                let lo = [0, 1, 2].map(|a| (g.unit() as f64 * dims[a]).floor() as f32 - 2.0);
                let hi = [0, 1, 2].map(|a| lo[a] + g.pick(&[0.0, 1.0, 4.0, 8.0, 16.0, 16.0]));
                let world = |v: [f32; 3]| DVec3::from_array(v.map(f64::from)) * spacing;
                let (wlo, whi) = (world(lo), world(hi));
                let near = camera.footprint(wlo, whi);
                let rect = match (near, g.below(4)) {
                    (Some(r), 0 | 1) => r,
                    (Some(r), 2) => {
                        let mut m = |v: usize| (v + g.below(24)).saturating_sub(12);
                        PixelRect {
                            x0: m(r.x0),
                            y0: m(r.y0),
                            x1: m(r.x1) + 10,
                            y1: m(r.y1) + 10,
                        }
                    }
                    _ => {
                        let (x0, y0) = (g.below(w + 10), g.below(h + 10));
                        PixelRect {
                            x0,
                            y0,
                            x1: x0 + g.below(90),
                            y1: y0 + g.below(90),
                        }
                    }
                };
                let center = (wlo + whi) * 0.5;
                let kind = g.below(4);
                let bound = match kind {
                    // No POF: a zero bound (no floor below) or a floor alone.
                    0 | 1 => BrickBound::floor_only(wlo, whi),
                    _ => {
                        let subdiv = g.pick(&[1, 2, 3]);
                        let rho: Vec<f32> = (0..subdiv * subdiv)
                            .map(|_| {
                                let u = g.unit();
                                g.pick(&[0.0, u * 0.5, u * 2.0])
                            })
                            .collect();
                        let r = ((whi - wlo).length() * 0.5).max(1e-3) as f32;
                        let inv = subdiv as f32 / (2.0 * r);
                        BrickBound::of_cells(
                            &rho,
                            subdiv,
                            center.as_vec3(),
                            camera.right.as_vec3(),
                            camera.up.as_vec3(),
                            [-r * g.unit().max(0.3), -r * g.unit().max(0.3)],
                            [inv; 2],
                            g.pick(&[0.0, 2.0, 6.0, f32::INFINITY]),
                        )
                    }
                };
                let floor = match kind {
                    0 => 0.0,
                    _ => {
                        let u = g.unit();
                        g.pick(&[0.0, u * 0.3, u])
                    }
                };
                let bound = bound.with_floor(floor * delta as f32, delta as f32);
                let brick = PlacedBrick::bare(i as u32, rect, lo, hi, (0.0, 0.0));
                // Nearest the eye first (ties kept in order).
                (-camera.d.dot(center), brick, bound)
            })
            .collect();
        placed.sort_by(|a, b| a.0.total_cmp(&b.0));
        let u = g.unit() as f64;
        let threshold = g.pick(&[0.95, 0.95, 0.5, 0.99, 0.999999, 0.0, 1.0, u]);
        let (bricks, bounds) = placed.into_iter().map(|(_, b, d)| (b, d)).unzip();
        Case {
            camera,
            spacing,
            delta,
            bricks,
            bounds,
            threshold,
        }
    }

    /// `pof_cull` keeps exactly the bricks of its definition (`reference`), and each cull
    /// tile ends with the reference's depths bit for bit, on random frames: footprints
    /// across the 64² tiles' edges and the image's, thresholds from 0 to 1, orthographic
    /// and perspective rays, axis-parallel views (ray steps of exactly 0), zero bounds,
    /// floors alone and sub-footprints. What the tiles, bins, lanes and open-pixel masks
    /// must not change.
    #[test]
    fn pof_cull_keeps_the_bricks_of_its_definition() {
        let mut g = Lcg(5);
        let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[0, 0.0]]}]}"#).unwrap();
        let axis = TableAxis {
            lo: 0.0,
            scale: 1.0,
            len: 2,
        };
        let tables = BasisTables::new(&tf, axis);
        // What the cases must have reached for the comparison to mean something.
        let (mut kept, mut occluded, mut missed, mut opaque_px, mut flat_steps) = (0, 0, 0, 0, 0);
        for case in 0..240 {
            let c = random_case(&mut g, case);
            let mut rays = PixelRays::default();
            rays.fill(&c.camera, c.spacing, c.delta, false);
            let ctx = FrameContext {
                camera: &c.camera,
                rays,
                table: tables.member(&[1.0]).combine(c.delta),
                delta: c.delta as f32,
                bricks: c.bricks,
                shading: None,
                cell_skipping: true,
                classes: None,
            };
            let (want, depth) = reference(&ctx, &c.bounds, c.threshold, &c.spacing);
            let got = pof_cull(&ctx, &c.bounds, c.threshold, &c.spacing);
            assert_eq!(got, want, "case {case}: visible bricks");

            let (w, h) = (c.camera.width, c.camera.height);
            let opaque = (-(1.0 - c.threshold).ln()) as f32;
            let sp = c.spacing.as_vec3().to_array();
            let bins = TileBins::new(ctx.bricks.iter().map(|b| b.rect), w, h);
            let ntx = w.div_ceil(CULL_TILE);
            for t in 0..ntx * h.div_ceil(CULL_TILE) {
                let (_, buf) = cull_tile(&ctx, &c.bounds, &bins, opaque, sp, t);
                let (x0, y0) = ((t % ntx) * CULL_TILE, (t / ntx) * CULL_TILE);
                let tw = (x0 + CULL_TILE).min(w) - x0;
                for (k, &d) in buf.iter().enumerate() {
                    let (i, j) = (x0 + k % tw, y0 + k / tw);
                    let want = depth[j * w + i];
                    assert_eq!(d.to_bits(), want.to_bits(), "case {case} pixel ({i}, {j})");
                }
            }

            kept += want.len();
            for (bi, b) in ctx.bricks.iter().enumerate() {
                let covered = (b.rect.y0..b.rect.y1.min(h))
                    .flat_map(|j| (b.rect.x0..b.rect.x1.min(w)).map(move |i| j * w + i));
                let crossed = covered
                    .into_iter()
                    .any(|p| ctx.rays.get(p).chord(b.place.lo, b.place.hi, ctx.delta) > 0.0);
                match (want.contains(&bi), crossed) {
                    (false, true) => occluded += 1,
                    (false, false) => missed += 1,
                    _ => {}
                }
            }
            opaque_px += depth.iter().filter(|&&d| d >= opaque).count();
            if ctx.rays.get(0).s.contains(&0.0) {
                flat_steps += 1;
            }
        }
        assert!(
            kept > 1000 && occluded > 500 && missed > 200 && opaque_px > 50_000 && flat_steps > 20,
            "{kept} kept, {occluded} occluded, {missed} missed, {opaque_px} opaque pixels, \
             {flat_steps} frames with steps of 0"
        );
    }

    /// Each tile's bin is exactly the bricks whose footprint meets it (the test every tile
    /// made of every brick before binning), in visibility order, on a screen whose edges are
    /// not multiples of the tile, with footprints empty, off screen or past its edges.
    #[test]
    fn bins_hold_the_bricks_meeting_each_tile_in_order() {
        let (w, h) = (150, 97);
        let mut seed = 7u64;
        let mut next = |n: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize % n
        };
        let rects: Vec<PixelRect> = (0..400)
            .map(|_| {
                let (x0, y0) = (next(w + 40), next(h + 40));
                PixelRect {
                    x0,
                    y0,
                    x1: x0 + next(80),
                    y1: y0 + next(80),
                }
            })
            .collect();
        let bins = TileBins::new(rects.iter().copied(), w, h);
        let ntx = w.div_ceil(CULL_TILE);
        let mut met = 0;
        for t in 0..ntx * h.div_ceil(CULL_TILE) {
            let (x0, y0) = ((t % ntx) * CULL_TILE, (t / ntx) * CULL_TILE);
            let tile = PixelRect {
                x0,
                y0,
                x1: (x0 + CULL_TILE).min(w),
                y1: (y0 + CULL_TILE).min(h),
            };
            let want: Vec<u32> = (0..rects.len() as u32)
                .filter(|&b| rects[b as usize].intersect(&tile).is_some())
                .collect();
            assert_eq!(bins.of(t), &want[..], "tile {t}");
            met += want.len();
        }
        assert!(met > rects.len(), "footprints should meet several tiles");
    }
}
