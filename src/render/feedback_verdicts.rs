//! Feedback culling's verdicts pinned to their definition (`cull::feedback`): a plain
//! sequential reference over the whole image, compared with the decision tiles driven by the
//! frame's rounds (`rounds::Plan`, as the streaming loop runs them for `culling::feedback`),
//! on many small random frames.

use super::rounds::{Plan, Step};
use crate::camera::{Camera, PixelRect, Projection};
use crate::cull::feedback::{CompositedImage, FeedbackCull, PendingBounds, DECISION_TILE};
use crate::frame::{FrameContext, PlacedBrick};
use crate::pof::BrickBound;
use crate::rays::PixelRays;
use crate::test_rng::Rng;
use crate::tf::{BasisTables, TableAxis, TfFamily};
use glam::{DVec3, Vec3};

/// One transmittance image, row-major.
struct Image<'a> {
    t: &'a [f32],
    width: usize,
}

impl CompositedImage for Image<'_> {
    fn transmittance(&self, i: usize, j: usize) -> f32 {
        self.t[j * self.width + i]
    }
}

/// A random frame: bricks in visibility order, their bounds, the batches, and the image after
/// each number of batches cast (`images[c]`: batches ..c in the image; it only darkens).
struct Case<'a> {
    ctx: FrameContext<'a>,
    bounds: Vec<BrickBound>,
    spacing: DVec3,
    batches: Vec<Vec<usize>>,
    images: Vec<Vec<f32>>,
    threshold: f64,
}

fn case<'a>(rng: &mut Rng, camera: &'a Camera, spacing: DVec3) -> Case<'a> {
    let (w, h) = (camera.width, camera.height);
    let delta = 0.5 * spacing.min_element();
    let mut rays = PixelRays::default();
    rays.fill(camera, spacing, delta, false);
    // Never read by feedback culling; a frame context needs one.
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[0, 0], [255, 0.5]]}]}"#).unwrap();
    let axis = TableAxis {
        lo: 0.0,
        scale: 1.0,
        len: 256,
    };
    let table = BasisTables::new(&tf, axis)
        .member(&tf.weights)
        .combine(delta);
    let extent = camera.center * 2.0 / spacing;
    let count = 20 + rng.below(60);
    let mut bricks = Vec::with_capacity(count);
    let mut bounds = Vec::with_capacity(count);
    while bricks.len() < count {
        // A box in voxel units, its footprint widened or narrowed by a pixel or two (a
        // conservative rect covers pixels the box misses; the chord test must see those).
        // Some small (a footprint of a few pixels), most up to 30 voxels a side.
        let most = if rng.unit() < 0.3 { 3.0 } else { 30.0 };
        let size = [0, 1, 2].map(|_| 0.5 + rng.unit() * most);
        let lo: [f32; 3] = [0, 1, 2].map(|a| (rng.unit() * (extent[a] - size[a])) as f32);
        let hi: [f32; 3] = [0, 1, 2].map(|a| lo[a] + size[a] as f32);
        let world = |v: [f32; 3]| DVec3::from_array(v.map(f64::from)) * spacing;
        let Some(r) = camera.footprint(world(lo), world(hi)) else {
            continue;
        };
        let mut grow = |v: usize, max: usize, sign: i64| {
            let d = rng.below(5) as i64 - 2;
            (v as i64 + sign * d).clamp(0, max as i64) as usize
        };
        let rect = PixelRect {
            x0: grow(r.x0, w, -1),
            y0: grow(r.y0, h, -1),
            x1: grow(r.x1, w, 1),
            y1: grow(r.y1, h, 1),
        };
        // Now and then only a few columns or rows of it, about a decision tile's edge or
        // the image's: where each tile's share of a footprint begins and ends.
        let edge = |rng: &mut Rng, n: usize| {
            let e = [DECISION_TILE, n][rng.below(2)].min(n);
            let (a, b) = (rng.below(3), rng.below(3));
            (e.saturating_sub(a), (e + b).min(n))
        };
        let window = |lo: usize, hi: usize, (a, b): (usize, usize)| (lo.max(a), hi.min(b));
        let ((x0, x1), (y0, y1)) = match rng.below(4) {
            0 => (window(rect.x0, rect.x1, edge(rng, w)), (rect.y0, rect.y1)),
            1 => ((rect.x0, rect.x1), window(rect.y0, rect.y1, edge(rng, h))),
            _ => ((rect.x0, rect.x1), (rect.y0, rect.y1)),
        };
        let rect = PixelRect { x0, y0, x1, y1 };
        if rect.x0 >= rect.x1 || rect.y0 >= rect.y1 {
            continue;
        }
        bricks.push(PlacedBrick::bare(
            bricks.len() as u32,
            rect,
            lo,
            hi,
            (0.0, 1.0),
        ));
        // A quarter claim nothing; the rest a floor from faint to nearly opaque per chord.
        let depth = if rng.unit() < 0.25 {
            0.0
        } else {
            (rng.unit() * rng.unit() * 0.2) as f32
        };
        bounds.push(BrickBound::floor_only(world(lo), world(hi)).with_floor(depth, delta as f32));
    }
    // Batches in visibility order, of random sizes.
    let size = 1 + rng.below(12);
    let batches: Vec<Vec<usize>> = (0..count)
        .collect::<Vec<_>>()
        .chunks(size)
        .map(<[usize]>::to_vec)
        .collect();
    // The image after each batch cast: darker by a random factor on random pixels of its
    // bricks' footprints, and now and then a pixel made opaque outright.
    let threshold = 0.5 + rng.unit() * 0.49;
    let t_opaque = (1.0 - threshold) as f32;
    let mut images = vec![vec![1.0f32; w * h]];
    for batch in &batches {
        let mut t = images.last().unwrap().clone();
        for &bi in batch {
            let r = bricks[bi].rect;
            for j in r.y0..r.y1 {
                for i in r.x0..r.x1 {
                    let u = rng.unit();
                    if u < 0.1 {
                        t[j * w + i] = 0.0;
                    } else if u < 0.15 {
                        // Exactly opaque: the threshold's own value counts as opaque.
                        t[j * w + i] = t[j * w + i].min(t_opaque);
                    } else if u < 0.6 {
                        t[j * w + i] *= (0.4 + 0.6 * rng.unit()) as f32;
                    }
                }
            }
        }
        images.push(t);
    }
    Case {
        ctx: FrameContext {
            camera,
            rays,
            table,
            delta: delta as f32,
            bricks,
            shading: None,
            cell_skipping: true,
            classes: None,
        },
        bounds,
        spacing,
        batches,
        images,
        threshold,
    }
}

/// The definition, sequentially over the whole image: batch n is decided against the image
/// after batches ..n − 1 (that is, up to n − 2) were cast, plus the POF credits of the kept
/// bricks of batch n − 1 and of those of batch n kept so far; a brick is kept iff some pixel
/// of its footprint ∩ image has real transmittance > 1 − T, transmittance · exp(−pending
/// depth) > 1 − T, and a positive chord through its box. The pending depth of a pixel: per
/// batch (of n − 1 and n), the credits of its kept bricks whose footprint holds the pixel and
/// whose box the pixel's ray crosses, summed in list order from 0; then the two added (the
/// f32 operations of `cull::pending`).
///
/// One rule more than the module docs state: a kept brick credits only the pixels of the
/// `DECISION_TILE` squares that hold one of its keeping pixels ("what a tile credits is its
/// own"). Crediting every pixel of a kept brick's footprint keeps fewer bricks: this test's
/// cases find such a brick (case 68 of the seed below, batch 2).
fn reference(c: &Case) -> Vec<Vec<bool>> {
    let ctx = &c.ctx;
    let t_opaque = (1.0 - c.threshold) as f32;
    let (w, h) = (ctx.camera.width, ctx.camera.height);
    let sp = c.spacing.as_vec3();
    // Per brick, the decision tiles (column, row) of its keeping pixels.
    let mut keeps_in: Vec<Vec<(usize, usize)>> = vec![Vec::new(); ctx.bricks.len()];
    let tile = |i: usize, j: usize| (i / DECISION_TILE, j / DECISION_TILE);
    let depth = |keeps_in: &[Vec<(usize, usize)>], kept: &[usize], i: usize, j: usize| -> f32 {
        let ray = ctx.rays.get(j * w + i);
        let (o, s) = (Vec3::from_array(ray.o) * sp, Vec3::from_array(ray.s) * sp);
        let mut d = 0.0f32;
        for &bi in kept {
            let b = &ctx.bricks[bi];
            let r = b.rect;
            if i < r.x0 || i >= r.x1 || j < r.y0 || j >= r.y1 {
                continue;
            }
            if !keeps_in[bi].contains(&tile(i, j)) {
                continue;
            }
            let chord = ray.chord(b.place.lo, b.place.hi, ctx.delta);
            if chord <= 0.0 {
                continue;
            }
            d += c.bounds[bi].credit(o, s, chord, ctx.delta);
        }
        d
    };
    let mut verdicts: Vec<Vec<bool>> = Vec::new();
    for (n, batch) in c.batches.iter().enumerate() {
        let image = &c.images[n.saturating_sub(1)];
        let before: Vec<usize> = match n {
            0 => Vec::new(),
            _ => c.batches[n - 1]
                .iter()
                .zip(&verdicts[n - 1])
                .filter(|(_, &k)| k)
                .map(|(&bi, _)| bi)
                .collect(),
        };
        let mut now: Vec<usize> = Vec::new();
        let mut keep = Vec::with_capacity(batch.len());
        for &bi in batch {
            let b = &ctx.bricks[bi];
            let r = b.rect;
            let mut tiles = Vec::new();
            for j in r.y0..r.y1.min(h) {
                for i in r.x0..r.x1.min(w) {
                    let tr = image[j * w + i];
                    if tr <= t_opaque {
                        continue;
                    }
                    if ctx
                        .rays
                        .get(j * w + i)
                        .chord(b.place.lo, b.place.hi, ctx.delta)
                        <= 0.0
                    {
                        continue;
                    }
                    let (d_prev, d_now) = (
                        depth(&keeps_in, &before, i, j),
                        depth(&keeps_in, &now, i, j),
                    );
                    // `cull::pending` adds the even batch's sum first: f32 addition
                    // commutes, the same bits.
                    let p = d_prev + d_now;
                    if tr * (-p).exp() > t_opaque && !tiles.contains(&tile(i, j)) {
                        tiles.push(tile(i, j));
                    }
                }
            }
            let kept = !tiles.is_empty();
            keeps_in[bi] = tiles;
            if kept {
                now.push(bi);
            }
            keep.push(kept);
        }
        verdicts.push(keep);
    }
    verdicts
}

/// The decision tiles as the frame drives them (`render::streaming`, `rounds::round`): round
/// by round (`Plan`: a second batch cast in a round when `ready`, a coin toss here), each
/// tile doing the round's steps on its own image (`images[c]`, c the batches it has cast);
/// a brick is kept when any tile keeps it.
fn tiled(c: &Case, rng: &mut Rng) -> Vec<Vec<bool>> {
    let (w, h) = (c.ctx.camera.width, c.ctx.camera.height);
    let mut feedback = FeedbackCull::new(w, h, c.threshold);
    let pending = PendingBounds {
        bounds: &c.bounds,
        spacing: c.spacing,
    };
    let batches = c.batches.len();
    let mut verdicts: Vec<Option<Vec<bool>>> = vec![None; batches];
    let mut cast = vec![0usize; feedback.tiles_mut().len()];
    let mut plan = Plan::first(batches);
    loop {
        let decides: Vec<_> = plan
            .decide
            .iter()
            .map(|&n| feedback.batch(n, &c.batches[n], Some(&pending)))
            .collect();
        let steps = plan.steps();
        let mut any: Vec<Vec<bool>> = plan
            .decide
            .iter()
            .map(|&n| vec![false; c.batches[n].len()])
            .collect();
        for (tile, cast) in feedback.tiles_mut().iter_mut().zip(&mut cast) {
            for &step in &steps {
                match step {
                    Step::Cast(ci) => {
                        assert_eq!(plan.cast[ci], *cast, "batches cast in order");
                        *cast += 1;
                    }
                    Step::Decide(d) => {
                        let image = Image {
                            t: &c.images[*cast],
                            width: w,
                        };
                        let mut keep = vec![false; decides[d].bricks().len()];
                        tile.decide(&c.ctx, &decides[d], &image, &mut keep);
                        for (a, &k) in any[d].iter_mut().zip(&keep) {
                            *a |= k;
                        }
                    }
                }
            }
        }
        for (&n, v) in plan.decide.iter().zip(any) {
            assert!(verdicts[n].replace(v).is_none(), "batch {n} decided once");
        }
        match plan.next(batches, |_| rng.unit() < 0.5) {
            Some(following) => plan = following,
            None => break,
        }
    }
    verdicts
        .into_iter()
        .map(|v| v.expect("every batch decided"))
        .collect()
}

/// Seeded random frames larger than one decision tile (rects crossing tile edges), random
/// thresholds, batch sizes, bounds and darkening images, orthographic and perspective: the
/// tiles' verdicts are the definition's, brick by brick.
#[test]
fn decision_tiles_keep_what_the_definition_keeps() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let (mut kept, mut culled) = (0, 0);
    for k in 0..120 {
        let spacing = DVec3::new(1.0, 0.8 + rng.unit() * 0.4, 1.0 + rng.unit());
        let extent = DVec3::new(40.0, 48.0, 36.0) * spacing;
        let (w, h) = (
            DECISION_TILE + 8 + rng.below(80),
            DECISION_TILE / 2 + rng.below(100),
        );
        let projection = if k % 3 == 2 {
            Projection::Perspective { fov: 30.0 }
        } else {
            Projection::Ortho
        };
        let (theta, phi) = (rng.unit() * 180.0, rng.unit() * 360.0 - 180.0);
        let camera = Camera::new(theta, phi, projection, extent, w, h).unwrap();
        let c = case(&mut rng, &camera, spacing);
        let want = reference(&c);
        let got = tiled(&c, &mut rng);
        for (n, (a, b)) in want.iter().zip(&got).enumerate() {
            assert_eq!(
                a,
                b,
                "case {k} ({w}×{h}, threshold {}), batch {n} of {}: the definition keeps \
                 {a:?}, the tiles {b:?}",
                c.threshold,
                c.batches.len()
            );
        }
        for v in want.iter().flatten() {
            if *v {
                kept += 1;
            } else {
                culled += 1;
            }
        }
    }
    // The cases decide both ways, often: a test that keeps (or culls) all proves nothing.
    assert!(kept > 200 && culled > 200, "kept {kept}, culled {culled}");
}
