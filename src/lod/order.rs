//! Front-to-back visibility order of the brick grid, for both projections.
//!
//! Key of brick c: Σₐ wₐ·nₐ, with nₐ = cₐ counted from the side the rays enter
//! (orthographic) or |cₐ − eₐ|, e the eye's brick (perspective, unclamped). Along any ray each
//! axis' brick index moves monotonically away from the eye, so for any positive weights the
//! key strictly increases from one brick to the next: sorting by key is a valid front-to-back
//! order, and two bricks of equal key are never on one ray. The weights are the view
//! direction's components in world units (|dₐ|·spacingₐ, in integers, at least 1), so the
//! order runs in layers across the view, the way the image fills: feedback culling then
//! decides a brick after the bricks that lie in front of it on screen, not after a far
//! corner of the layer before (with Σₐ nₐ, a view along z reached the third layer before
//! the end of the first).

use crate::camera::Camera;
use pofvol_bricks::BrickGrid;
use rayon::prelude::*;

/// Sorts brick ids front to back for `camera` (ties by id, so the order is deterministic).
pub fn front_to_back(ids: &mut [u32], grid: &BrickGrid, camera: &Camera, spacing: glam::DVec3) {
    front_to_back_edge(ids, grid, camera, spacing, grid.brick as f64);
}

/// `front_to_back` for a grid whose bricks are `edge` level-0 voxels a side in the world
/// (a pyramid level l: brick · 2ˡ); `spacing` is level 0's.
pub fn front_to_back_edge(
    ids: &mut [u32],
    grid: &BrickGrid,
    camera: &Camera,
    spacing: glam::DVec3,
    edge: f64,
) {
    let key = key_fn(grid, camera, spacing, edge);
    // Keys computed once per brick, not twice per comparison (a frame sorts every brick
    // of its level: 110 592 on the 512×512×1728 phantom).
    // (key, id) pairs are distinct, so any sort, parallel or not, gives the same order.
    let mut keyed: Vec<(i64, u32)> = ids
        .par_iter()
        .map(|&id| (key(grid.coords(id)), id))
        .collect();
    keyed.par_sort_unstable();
    for (id, (_, k)) in ids.iter_mut().zip(keyed) {
        *id = k;
    }
}

fn key_fn(
    grid: &BrickGrid,
    camera: &Camera,
    spacing: glam::DVec3,
    b: f64,
) -> impl Fn([u32; 3]) -> i64 {
    let counts = grid.counts;
    let eye = camera.eye().map(|e| {
        let v = e / spacing / b;
        [v.x.floor() as i64, v.y.floor() as i64, v.z.floor() as i64]
    });
    let r = -camera.d;
    let along = (r.abs() * spacing).to_array();
    let max = along.iter().copied().fold(0.0, f64::max).max(1e-300);
    let w = along.map(|v| 1 + (v / max * 1e6).round() as i64);
    move |c: [u32; 3]| -> i64 {
        (0..3)
            .map(|a| {
                let c = c[a] as i64;
                w[a] * match eye {
                    Some(e) => (c - e[a]).abs(),
                    None if r[a] >= 0.0 => c,
                    None => counts[a] as i64 - 1 - c,
                }
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Projection};
    use glam::DVec3;

    /// Walks rays through the grid and checks that bricks come in sorted order.
    #[test]
    fn every_ray_meets_bricks_in_order() {
        let grid = BrickGrid::new([64, 48, 80], 16, 1);
        let ext = DVec3::new(63.0, 47.0, 79.0);
        for proj in [Projection::Ortho, Projection::Perspective { fov: 40.0 }] {
            for (t, p) in [(35.0, 20.0), (120.0, -70.0), (90.0, 180.0), (0.0, 0.0)] {
                let cam = Camera::new(t, p, proj, ext, 32, 32).unwrap();
                let mut ids: Vec<u32> = (0..grid.len() as u32).collect();
                front_to_back(&mut ids, &grid, &cam, DVec3::ONE);
                let mut pos = vec![0usize; ids.len()];
                for (i, &id) in ids.iter().enumerate() {
                    pos[id as usize] = i;
                }
                for j in 0..32 {
                    for i in 0..32 {
                        let r = cam.ray(i, j);
                        let mut last: Option<usize> = None;
                        for n in 0..4000 {
                            let q = r.origin + r.dir * (n as f64 * 0.05);
                            if q.min_element() < 0.0 || q.x > 63.0 || q.y > 47.0 || q.z > 79.0 {
                                continue;
                            }
                            let c =
                                [0, 1, 2].map(|a| ((q[a] / 16.0) as u32).min(grid.counts[a] - 1));
                            let at = pos[grid.id(c) as usize];
                            if let Some(l) = last {
                                assert!(at >= l, "{proj:?} {t} {p}: ray ({i},{j}) went back");
                            }
                            last = Some(at);
                        }
                    }
                }
            }
        }
    }
}
