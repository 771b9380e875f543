//! Refining a cut: bricks replaced by their children at the next finer level, in octree
//! order, so that the result is again a cut in a valid front-to-back order.

use super::boxes::drawn_box;
use super::LevelBrick;
use crate::camera::Camera;
use crate::error::Result;
use glam::DVec3;
use pofvol_bricks::Store;

/// The children of brick `c` of `level` (> 0) at the next finer level, front to back in
/// octree order: the nearer side of each split plane first (by the eye for perspective, by
/// the rays' direction for orthographic cameras), a valid visibility order inside the
/// brick's box.
pub(super) fn children_front_to_back(
    store: &Store,
    camera: &Camera,
    spacing: DVec3,
    level: usize,
    c: [u32; 3],
) -> Vec<[u32; 3]> {
    let finer = store.level_grid(level - 1).counts;
    let edge = store.grid().brick as f64 * (1u64 << (level - 1)) as f64;
    let eye_v = camera.eye().map(|eye| eye / spacing);
    // Orthographic rays run along −d.
    let along = -camera.d;
    let mut children: Vec<(u32, [u32; 3])> = Vec::with_capacity(8);
    for k in 0..8u32 {
        let d = [k & 1, (k >> 1) & 1, (k >> 2) & 1];
        let cc = [0, 1, 2].map(|a| 2 * c[a] + d[a]);
        if (0..3).any(|a| cc[a] >= finer[a]) {
            continue;
        }
        // How many split planes lie between the eye (or the rays' entry side) and this child.
        let far: u32 = (0..3)
            .map(|a| {
                let near_low = match eye_v {
                    Some(e) => e[a] < (2 * c[a] + 1) as f64 * edge,
                    None => along[a] >= 0.0,
                };
                if near_low {
                    d[a]
                } else {
                    1 - d[a]
                }
            })
            .sum();
        children.push((far, cc));
    }
    children.sort_unstable_by_key(|&(far, cc)| (far, cc));
    children.into_iter().map(|(_, cc)| cc).collect()
}

/// Refines a cut (front to back, as `cut` gives it): each brick above level 0 that is on
/// screen and that `split` accepts is replaced by its children at the next finer level, in
/// octree order, and they are refined in turn. The result is again a cut (a partition of
/// the volume's box, since children partition their parent's drawn box) in a valid
/// front-to-back order. `split` sees each candidate once; its errors end the refinement.
pub fn refine_cut(
    store: &Store,
    camera: &Camera,
    spacing: DVec3,
    cut: Vec<LevelBrick>,
    split: &mut dyn FnMut(LevelBrick) -> Result<bool>,
) -> Result<Vec<LevelBrick>> {
    let mut out = Vec::with_capacity(cut.len());
    let mut stack: Vec<LevelBrick> = Vec::new();
    for root in cut {
        stack.push(root);
        while let Some(b) = stack.pop() {
            let level = b.level as usize;
            if level == 0 || !on_screen(store, camera, spacing, b) || !split(b)? {
                out.push(b);
                continue;
            }
            let c = store.level_grid(level).coords(b.id);
            let finer = store.level_grid(level - 1);
            // Pushed back to front, so the nearest child is refined first.
            for cc in children_front_to_back(store, camera, spacing, level, c)
                .into_iter()
                .rev()
            {
                stack.push(LevelBrick {
                    level: level as u8 - 1,
                    id: finer.id(cc),
                });
            }
        }
    }
    Ok(out)
}

/// Whether brick `b`'s drawn box reaches the image.
fn on_screen(store: &Store, camera: &Camera, spacing: DVec3, b: LevelBrick) -> bool {
    let level = b.level as usize;
    let bx = drawn_box(store, level, store.level_grid(level).coords(b.id));
    let lo = DVec3::new(bx[0].0, bx[1].0, bx[2].0) * spacing;
    let hi = DVec3::new(bx[0].1, bx[1].1, bx[2].1) * spacing;
    camera.footprint(lo, hi).is_some()
}
