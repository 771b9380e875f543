//! The f64 reference with pre-integrated classification: the same image-order rays and exact
//! clipping as [`reference`](super::reference), point samples `h` apart from the ray's entry
//! (and one at its exit), and each segment between consecutive samples classified by
//! [`PreintTable::segment`]. No shading, no culling, no early termination, and no skipping of
//! empty bricks (a segment ending in one may still cross values that attenuate). It measures
//! what pre-integration buys at a given step, before the casters have it.

use super::reference::DenseVolume;
use crate::camera::Camera;
use crate::image::Image;
use crate::tf::{PreintTable, TableAxis};
use glam::DVec3;

/// Sub-segments of each segment when integrating self-attenuation.
const SUB_SEGMENTS: usize = 64;

/// Which segments the pre-integrated reference classifies along each ray.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PreintSegments {
    /// Segments a step long from the ray's entry (and a shorter last one at its exit);
    /// `attenuated`: coloured with self-attenuation; `jitter`: the first segment is the
    /// pixel's phase of a step long (as `render_reference_jittered`).
    FromEntry { attenuated: bool, jitter: bool },
    /// The casters' segments: samples where the casters take them (n steps from the ray's
    /// origin, the contract's P₀ + nΔ), each segment from the sample before (the first from
    /// outside the box, at the clamped value) and none past the last sample: what the
    /// casters compute, in f64 from the exact TF's integrals, for checking them.
    CasterPlanes,
}

/// Renders the pre-integrated reference image at `step` (units of the smallest spacing);
/// `table` is the frame's pre-integration table on `axis`; `segments` says which segments
/// it classifies.
pub fn render_reference_preint(
    vol: &DenseVolume,
    table: &PreintTable,
    axis: TableAxis,
    camera: &Camera,
    spacing: DVec3,
    step: f64,
    segments: PreintSegments,
) -> Image {
    let (attenuated, jitter, planes) = match segments {
        PreintSegments::FromEntry { attenuated, jitter } => (attenuated, jitter, false),
        PreintSegments::CasterPlanes => (false, false, true),
    };
    let h = step * spacing.min_element();
    let hi = vol.world_hi(spacing);
    let coord = |v: f64| (v - axis.lo as f64) * axis.scale as f64;
    super::reference::trace_box(camera, DVec3::ZERO, hi, jitter, |ray, t0, t1, phase| {
        let at = |a: f64| coord(vol.sample_gradient((ray.origin + ray.dir * a) / spacing).0);
        let (mut c, mut t) = ([0f64; 3], 1f64);
        if planes {
            let (first, last) = ((t0 / h).ceil(), (t1 / h).floor());
            let mut u = at((first - 1.0) * h);
            let mut n = first;
            while n <= last {
                let ub = at(n * h);
                let s = table.segment(u, ub, h);
                for ch in 0..3 {
                    c[ch] += t * s[1 + ch];
                }
                t *= s[0];
                (u, n) = (ub, n + 1.0);
            }
            return [c[0] as f32, c[1] as f32, c[2] as f32, (1.0 - t) as f32];
        }
        let (mut a, mut u) = (t0, at(t0));
        // The first segment is the phase of a step long (with jitter), the others a step.
        let mut len = if phase > 0.0 { phase * h } else { h };
        while a < t1 {
            let b = (a + len).min(t1);
            len = h;
            let ub = at(b);
            let s = if attenuated {
                table.segment_attenuated(u, ub, b - a, SUB_SEGMENTS)
            } else {
                table.segment(u, ub, b - a)
            };
            for ch in 0..3 {
                c[ch] += t * s[1 + ch];
            }
            t *= s[0];
            (a, u) = (b, ub);
        }
        [c[0] as f32, c[1] as f32, c[2] as f32, (1.0 - t) as f32]
    })
}
