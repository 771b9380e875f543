//! Which pixels of a brick's screen rectangle can see the brick, row by row: its projection
//! is a hexagon that covers only part of its bounding rectangle, and a pixel outside it owns
//! no sample of the brick (its ray misses the box), so the SIMD caster need not give it a
//! lane. Leaving such pixels out changes which pixels share a packet, never what a pixel
//! composites (each lane is the scalar caster's ray), and they take and skip no sample.

use crate::camera::{Camera, PixelRect};
use glam::DVec3;

/// Pixels (in each pixel's centre's distance, along either axis) by which a row's span is
/// widened beyond the projected box: far beyond any rounding of the projection itself.
const MARGIN_PIXELS: f64 = 1.0;

/// Per row of a brick's rectangle, the columns whose pixel centres may see its box.
pub(crate) struct RowSpans {
    /// The rectangle's first row.
    y0: usize,
    /// Row `y0 + k`'s columns `[spans[k].0, spans[k].1)` (empty where `.0 >= .1`).
    spans: Vec<(u32, u32)>,
}

impl RowSpans {
    /// The columns of `rect` whose pixel centres may see the world box [lo, hi] through
    /// `camera`, row by row, or `None` (every pixel of `rect`) where the box is not wholly in
    /// front of a perspective eye. Conservative: the box is widened by far more than the
    /// rays' f32 positions can stray from the exact line (`ray_slack`), and each row's span
    /// by `MARGIN_PIXELS` both ways around the band of rows within `MARGIN_PIXELS`.
    pub(crate) fn new(
        camera: &Camera,
        spacing: DVec3,
        lo: DVec3,
        hi: DVec3,
        rect: PixelRect,
    ) -> Option<RowSpans> {
        if !(lo.is_finite() && hi.is_finite()) || rect.y0 >= rect.y1 || rect.x0 >= rect.x1 {
            return None;
        }
        let slack = DVec3::splat(ray_slack(camera, spacing, lo, hi));
        let (lo, hi) = (lo - slack, hi + slack);
        let corner = |c: usize| {
            DVec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            )
        };
        if let Some(eye) = camera.eye() {
            // Behind or at the eye a point's projection flips: then no spans.
            if (0..8).any(|c| (eye - corner(c)).dot(camera.d) <= 0.0) {
                return None;
            }
        }
        let projector = camera.projector();
        let p: [(f64, f64); 8] = std::array::from_fn(|c| projector.project(corner(c)));
        if p.iter().any(|&(x, y)| !(x.is_finite() && y.is_finite())) {
            return None;
        }
        // The outline of a projected box is made of projected box edges, and every point of
        // an edge lies inside the projection: so within a band of rows, the projection's
        // least and greatest x are those of the box's 12 edges clipped to the band.
        let edges = (0..8usize).flat_map(|c| {
            [1usize, 2, 4]
                .into_iter()
                .filter(move |&bit| c & bit == 0)
                .map(move |bit| (p[c], p[c | bit]))
        });
        let edges: Vec<((f64, f64), (f64, f64))> = edges.collect();
        let spans = (rect.y0..rect.y1)
            .map(|j| {
                // Pixel row j's centres lie at y = j + 0.5.
                let (b0, b1) = (
                    j as f64 + 0.5 - MARGIN_PIXELS,
                    j as f64 + 0.5 + MARGIN_PIXELS,
                );
                let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
                for &((ax, ay), (bx, by)) in &edges {
                    if let Some((u, v)) = clip_to_band(ax, ay, bx, by, b0, b1) {
                        x0 = x0.min(u.min(v));
                        x1 = x1.max(u.max(v));
                    }
                }
                if x0 > x1 {
                    return (0, 0);
                }
                // Columns i whose centre i + 0.5 lies in [x0 − m, x1 + m].
                let first = (x0 - MARGIN_PIXELS - 0.5).ceil().max(rect.x0 as f64);
                let last = (x1 + MARGIN_PIXELS - 0.5).floor() + 1.0;
                let last = last.min(rect.x1 as f64);
                if first >= last {
                    (0, 0)
                } else {
                    (first as u32, last as u32)
                }
            })
            .collect();
        Some(RowSpans { y0: rect.y0, spans })
    }

    /// Row `j`'s columns (of the rectangle it was made for) that may see the box.
    #[inline]
    pub(crate) fn row(&self, j: usize) -> (usize, usize) {
        let (a, b) = self.spans[j - self.y0];
        (a as usize, b as usize)
    }
}

/// How far (world units, along any axis) the rays' f32 sample positions can stray from the
/// exact lines the camera defines, with room to spare: positions are voxel coordinates, a
/// few roundings of magnitudes up to the box's, the volume's and the ray origins' plane's
/// (within a few radii of the centre), each off by an ulp (2⁻²⁴ relative), and an axis'
/// world error is its voxel error times its spacing: at most max/min spacing times an ulp
/// of the largest world magnitude. Taken as 10⁻⁴ of those magnitudes times that ratio: over
/// a hundred times the bound.
fn ray_slack(camera: &Camera, spacing: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    let reach = lo.abs().max_element().max(hi.abs().max_element())
        + camera.center.abs().max_element()
        + 4.0 * camera.radius;
    1e-4 * reach * (spacing.max_element() / spacing.min_element())
}

/// The x at both ends of the part of segment (ax, ay)–(bx, by) whose y lies in [b0, b1], if
/// any.
fn clip_to_band(ax: f64, ay: f64, bx: f64, by: f64, b0: f64, b1: f64) -> Option<(f64, f64)> {
    let (ylo, yhi) = (ay.min(by), ay.max(by));
    if yhi < b0 || ylo > b1 {
        return None;
    }
    if ay == by {
        return Some((ax, bx));
    }
    // x along the segment at height y, clamped to the segment's own ends.
    let at = |y: f64| {
        let t = ((y - ay) / (by - ay)).clamp(0.0, 1.0);
        ax + (bx - ax) * t
    };
    let (y0, y1) = (b0.max(ylo), b1.min(yhi));
    Some((at(y0), at(y1)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Projection;
    use crate::rays::PixelRays;

    use crate::test_rng::Rng;

    /// Every pixel with a sample inside a box (closed: more than it owns) lies in its row's
    /// span, on seeded boxes, views, projections, zooms, anisotropic spacings and jitter;
    /// and the spans leave out some of the rectangles' pixels (else they would prove
    /// nothing).
    #[test]
    fn every_pixel_whose_ray_has_a_sample_in_the_box_is_in_its_span() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let (mut inside, mut left_out) = (0usize, 0usize);
        for case in 0..300 {
            let dims = DVec3::new(48.0, 40.0, 56.0);
            let spacing = DVec3::new(1.0, 0.5 + rng.unit(), 0.5 + 2.0 * rng.unit());
            let projection = if case % 3 == 0 {
                Projection::Perspective {
                    fov: 20.0 + 40.0 * rng.unit(),
                }
            } else {
                Projection::Ortho
            };
            let (w, h) = (40 + case % 17, 36 + case % 13);
            let camera = Camera::new(
                180.0 * rng.unit(),
                360.0 * rng.unit() - 180.0,
                projection,
                dims * spacing,
                w,
                h,
            )
            .unwrap();
            let zoom = match (case % 4, projection) {
                (3, Projection::Ortho) => 1.0 + 8.0 * rng.unit(),
                (3, _) => 1.0 + 0.3 * rng.unit(),
                _ => 1.0,
            };
            let camera = camera.with_zoom(zoom).unwrap();
            let step = 0.3 + rng.unit();
            let mut rays = PixelRays::default();
            rays.fill(
                &camera,
                spacing,
                step * spacing.min_element(),
                case % 5 == 0,
            );
            // A brick-sized box (voxel units) somewhere in the volume.
            let size = DVec3::splat(4.0 + 12.0 * rng.unit());
            let at = DVec3::new(rng.unit(), rng.unit(), rng.unit()) * (dims - size);
            let (lo, hi) = (at, at + size);
            let Some(rect) = camera.footprint(lo * spacing, hi * spacing) else {
                continue;
            };
            let spans = RowSpans::new(&camera, spacing, lo * spacing, hi * spacing, rect)
                .expect("a box inside the volume is in front of the eye");
            let (lo32, hi32) = (lo.as_vec3().to_array(), hi.as_vec3().to_array());
            for j in rect.y0..rect.y1 {
                let (a, b) = spans.row(j);
                for i in rect.x0..rect.x1 {
                    let ray = rays.get(j * w + i);
                    let (n0, n1) = ray.sample_range(lo32, hi32);
                    let hits = (n0..n1).any(|n| {
                        let p = ray.at(n as f32);
                        (0..3).all(|k| p[k] >= lo32[k] && p[k] <= hi32[k])
                    });
                    let spanned = (a..b).contains(&i);
                    if hits {
                        inside += 1;
                        assert!(
                            spanned,
                            "case {case}: pixel ({i}, {j}) sees the box, span {a}..{b}"
                        );
                    }
                    left_out += usize::from(!spanned);
                }
            }
        }
        assert!(inside > 10_000, "{inside} pixels saw a box");
        assert!(
            left_out > 5_000,
            "the spans left out only {left_out} pixels"
        );
    }
}
