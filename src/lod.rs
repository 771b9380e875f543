//! Level of detail: which bricks of which pyramid level a frame draws, where each is drawn,
//! and how its sampler reads it.
//!
//! **The drawn box.** Brick c of level l is drawn over the union of the level-0 owned boxes
//! (`BrickGrid::owned_box`) of the level-0 bricks under it, c·2ˡ … (c+1)·2ˡ − 1 per axis:
//! [c·B·2ˡ, (c+1)·B·2ˡ) in level-0 voxel units, its far end inclusive (at dims − 1) when it
//! is the last brick of its axis. Level-l grids have ⌈counts₀ / 2ˡ⌉ bricks per axis, so a
//! coarse brick's children are exactly the 2×2×2 (fewer at the far faces) bricks of the next
//! finer level. A frame draws a *cut*: bricks of any levels whose drawn boxes partition the
//! volume's box (a coarse brick, or the finer bricks under it, never both).
//!
//! **No cracks, no doubles, no seams.** Every ray keeps its one sample sequence
//! P₀ + nΔ·dir (level-0 voxel units, Δ from level 0's spacing), and every brick, whatever its
//! level, decides which samples it owns by its drawn box in those same units, with the same
//! comparisons. The boxes' faces are integers (exact in f32), so a sample on a face between
//! a coarse and a fine brick is owned by exactly one of them: each sample is composited once,
//! in ray order, and the optical depth of a ray is a sum over the same samples at any level.
//! Only the value a sample reads changes with the level (trilinear in that level's voxels,
//! which the apron covers: a coarse box starts at most half a coarse voxel before its first
//! own voxel, see `Placement`).

use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::order::front_to_back_edge;
use crate::setting::Setting;
use glam::DVec3;
use pofvol_bricks::{BrickGrid, Level, Store};
use rayon::prelude::*;

/// Which level a frame draws each brick at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lod {
    /// The coarsest level whose voxel projects to at most `pixels` pixels (`--lod-pixels`,
    /// default 1): one level for the frame with an orthographic camera, per brick by its
    /// distance from the eye (an octree cut) with a perspective one. On a store without
    /// levels, level 0.
    Auto {
        /// Largest on-screen size of a drawn voxel, pixels.
        pixels: f64,
    },
    /// Level N everywhere (0: full resolution, the image without levels, bit for bit).
    Level(usize),
}

impl Lod {
    /// `--lod auto` with the default `--lod-pixels` 1.
    pub const AUTO: Lod = Lod::Auto { pixels: 1.0 };

    /// The level a frame is told to draw everywhere, if any (`None` for an automatic cut).
    pub fn forced(self) -> Option<usize> {
        match self {
            Lod::Level(n) => Some(n),
            Lod::Auto { .. } => None,
        }
    }
}

/// A brick of some level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LevelBrick {
    /// Pyramid level (0 = full resolution).
    pub level: u8,
    /// Brick id in that level's grid.
    pub id: u32,
}

/// The box brick `c` of `level` is drawn over, per axis in level-0 voxel units: (lo, hi,
/// hi inclusive). At level 0 it is `BrickGrid::owned_box`.
pub fn drawn_box(store: &Store, level: usize, c: [u32; 3]) -> [(f64, f64, bool); 3] {
    let g0 = store.grid();
    let counts = store.level_grid(level).counts;
    let edge = g0.brick as f64 * (1u64 << level) as f64;
    [0, 1, 2].map(|a| {
        let lo = c[a] as f64 * edge;
        let last = c[a] + 1 == counts[a];
        let hi = if last {
            (g0.dims[a] - 1) as f64
        } else {
            lo + edge
        };
        (lo, hi, last)
    })
}

/// How a sampler reads brick `c` of `level`: the stored index of level-0 voxel-unit position
/// p is p·scale − base (`Sampler::base`); returns (base, scale). Level l's voxel i lies at
/// level-0 position 2ˡ·i + (2ˡ − 1)/2 (`Placement`), and the brick's stored voxel 0 is the
/// level's voxel c·B − apron. Level 0: scale 1, base c·B − apron, as without levels.
pub fn sampler_transform(grid: &BrickGrid, level: usize, c: [u32; 3]) -> ([f32; 3], f32) {
    let f = (1u64 << level) as f64;
    let o = grid.origin(c);
    let shift = (f - 1.0) / (2.0 * f);
    let base = [0, 1, 2].map(|a| (shift + o[a] as f64 - grid.apron as f64) as f32);
    (base, (1.0 / f) as f32)
}

/// The level whose voxels, `spacing` (level 0's, world) times 2ˡ on their longest axis,
/// span at most `pixels` pixels of `pixel_size` world units: the coarsest such, clamped to
/// the store's `levels`.
pub fn level_for(pixel_size: f64, spacing: DVec3, pixels: f64, levels: usize) -> usize {
    let ratio = pixels * pixel_size / spacing.max_element();
    // NaN (a degenerate camera) or below 2: level 0.
    if ratio.is_nan() || ratio < 2.0 {
        return 0;
    }
    (ratio.log2().floor() as usize).min(levels.saturating_sub(1))
}

/// The bricks a frame draws, front to back: every brick of one level (orthographic auto,
/// or a forced level), or an octree cut by distance (perspective auto). Empty bricks are
/// included (the frame skips them under its TF); off-screen ones too (the frame places them).
pub fn cut(store: &Store, camera: &Camera, spacing: DVec3, lod: Lod) -> Result<Vec<LevelBrick>> {
    Ok(match single_level(store, camera, spacing, lod)? {
        Some(level) => single(store, camera, spacing, level, all_ids(store, level)),
        None => octree_cut(store, camera, spacing, lod),
    })
}

/// The bricks of `cut` that `keep` keeps (given each brick's level index and id), in the
/// same order, and how many bricks `cut` has. A one-level cut drops the others before it
/// sorts (a TF can empty most bricks: 65,640 of the 512×512×1728 phantom's 110,592), and
/// the kept ones come in the same order, since (key, id) orders bricks totally.
pub fn cut_kept(
    store: &Store,
    camera: &Camera,
    spacing: DVec3,
    lod: Lod,
    keep: impl Fn(&Level, u32) -> bool + Sync,
) -> Result<(Vec<LevelBrick>, usize)> {
    cut_kept_by(store, camera, spacing, lod, &keep, |level| {
        kept_ids(store, level, &keep)
    })
}

/// `cut_kept`, a one-level cut taking the kept ids of its level from `level_ids` (which must
/// give `kept_ids(store, level, keep)`: a frame keeps them for the next, since they depend
/// on the weights and not on the view).
pub fn cut_kept_by(
    store: &Store,
    camera: &Camera,
    spacing: DVec3,
    lod: Lod,
    keep: impl Fn(&Level, u32) -> bool + Sync,
    level_ids: impl FnOnce(usize) -> Result<Vec<u32>>,
) -> Result<(Vec<LevelBrick>, usize)> {
    match single_level(store, camera, spacing, lod)? {
        Some(level) => {
            let total = store.level_grid(level).len();
            let ids = level_ids(level)?;
            Ok((single(store, camera, spacing, level, ids), total))
        }
        None => kept(store, octree_cut(store, camera, spacing, lod), keep),
    }
}

/// The ids of the bricks of `level` that `keep` keeps, ascending.
pub fn kept_ids(
    store: &Store,
    level: usize,
    keep: impl Fn(&Level, u32) -> bool + Sync,
) -> Result<Vec<u32>> {
    let index = store.level(level)?;
    Ok((0..store.level_grid(level).len() as u32)
        .into_par_iter()
        .filter(|&id| keep(index, id))
        .collect())
}

/// The bricks of `cut` that `keep` keeps (given each brick's level index and id), in
/// order, and how many `cut` has; each level's index is loaded (and checked) on first use.
pub fn kept(
    store: &Store,
    cut: Vec<LevelBrick>,
    keep: impl Fn(&Level, u32) -> bool + Sync,
) -> Result<(Vec<LevelBrick>, usize)> {
    let levels = level_indices(store, &cut)?;
    let total = cut.len();
    let kept = cut
        .into_par_iter()
        .filter(|b| keep(levels[b.level as usize].expect("loaded above"), b.id))
        .collect();
    Ok((kept, total))
}

/// The index of each level `bricks` are drawn at (None for the others), each loaded (and
/// checked) on its first use.
pub fn level_indices<'s>(
    store: &'s Store,
    bricks: &[LevelBrick],
) -> Result<Vec<Option<&'s Level>>> {
    let mut levels: Vec<Option<&Level>> = vec![None; store.levels()];
    for b in bricks {
        let l = b.level as usize;
        if levels[l].is_none() {
            levels[l] = Some(store.level(l)?);
        }
    }
    Ok(levels)
}

/// The level every brick of `lod`'s cut is drawn at, or None for an octree cut
/// (perspective auto); an error for a level the store lacks or a bad `--lod-pixels`.
fn single_level(store: &Store, camera: &Camera, spacing: DVec3, lod: Lod) -> Result<Option<usize>> {
    let levels = store.levels();
    match lod {
        Lod::Level(n) if n >= levels => Err(Error::setting(
            Setting::Lod,
            format!(
                "level {n} does not exist: the store has levels 0..{} (run `pofvol pyramid` for more)",
                levels - 1
            ),
        )),
        Lod::Level(n) => Ok(Some(n)),
        Lod::Auto { pixels } if !(pixels > 0.0 && pixels.is_finite()) => Err(Error::setting(
            Setting::LodPixels,
            format!("{pixels} is not a positive number"),
        )),
        Lod::Auto { pixels } => match (camera.projection, camera.eye()) {
            (Projection::Ortho, _) | (_, None) => Ok(Some(level_for(
                camera.pixel_size(1.0),
                spacing,
                pixels,
                levels,
            ))),
            (Projection::Perspective { .. }, Some(_)) => Ok(None),
        },
    }
}

/// Every brick id of `level`.
fn all_ids(store: &Store, level: usize) -> Vec<u32> {
    (0..store.level_grid(level).len() as u32).collect()
}

/// The bricks `ids` of `level`, front to back.
fn single(
    store: &Store,
    camera: &Camera,
    spacing: DVec3,
    level: usize,
    mut ids: Vec<u32>,
) -> Vec<LevelBrick> {
    let grid = store.level_grid(level);
    let edge = store.grid().brick as f64 * (1u64 << level) as f64;
    front_to_back_edge(&mut ids, grid, camera, spacing, edge);
    ids.into_iter()
        .map(|id| LevelBrick {
            level: level as u8,
            id,
        })
        .collect()
}

/// The octree cut of a perspective `lod` (`single_level` gave None).
fn octree_cut(store: &Store, camera: &Camera, spacing: DVec3, lod: Lod) -> Vec<LevelBrick> {
    let (Lod::Auto { pixels }, Some(eye)) = (lod, camera.eye()) else {
        unreachable!("single_level: an octree cut is perspective auto")
    };
    let top = store.levels() - 1;
    let mut out = Vec::new();
    for root in single(store, camera, spacing, top, all_ids(store, top)) {
        let c = store.level_grid(top).coords(root.id);
        refine(store, camera, spacing, eye, pixels, top, c, &mut out);
    }
    out
}

/// Appends the cut under brick `c` of `level`, front to back: the brick itself where its
/// nearest point to the eye wants this level or a coarser one (or it is off-screen, or at
/// level 0), else its children in octree order (nearer side of each split plane first,
/// which is a valid visibility order inside the brick's box).
#[allow(clippy::too_many_arguments)]
fn refine(
    store: &Store,
    camera: &Camera,
    spacing: DVec3,
    eye: DVec3,
    pixels: f64,
    level: usize,
    c: [u32; 3],
    out: &mut Vec<LevelBrick>,
) {
    let grid = store.level_grid(level);
    let b = drawn_box(store, level, c);
    let lo = DVec3::new(b[0].0, b[1].0, b[2].0) * spacing;
    let hi = DVec3::new(b[0].1, b[1].1, b[2].1) * spacing;
    let distance = (eye - eye.clamp(lo, hi)).length();
    let wanted = level_for(camera.pixel_size(distance), spacing, pixels, level + 1);
    if level == 0 || wanted >= level || camera.footprint(lo, hi).is_none() {
        out.push(LevelBrick {
            level: level as u8,
            id: grid.id(c),
        });
        return;
    }
    for cc in children_front_to_back(store, camera, spacing, level, c) {
        refine(store, camera, spacing, eye, pixels, level - 1, cc, out);
    }
}

/// The children of brick `c` of `level` (> 0) at the next finer level, front to back in
/// octree order: the nearer side of each split plane first (by the eye for perspective, by
/// the rays' direction for orthographic cameras), a valid visibility order inside the
/// brick's box.
fn children_front_to_back(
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_for_picks_the_coarsest_voxel_within_the_pixels() {
        let s = DVec3::ONE;
        assert_eq!(level_for(0.5, s, 1.0, 8), 0);
        assert_eq!(level_for(1.99, s, 1.0, 8), 0);
        assert_eq!(level_for(2.0, s, 1.0, 8), 1);
        assert_eq!(level_for(7.9, s, 1.0, 8), 2);
        assert_eq!(level_for(7.9, s, 2.0, 8), 3);
        assert_eq!(level_for(1e9, s, 1.0, 4), 3);
        assert_eq!(level_for(8.0, DVec3::new(1.0, 1.0, 2.0), 1.0, 8), 2);
    }

    #[test]
    fn sampler_transform_reads_each_level_where_its_voxels_lie() {
        let g = BrickGrid::new([64, 64, 64], 16, 1);
        // Level 0: the identity shifted by the brick's origin less the apron.
        assert_eq!(
            sampler_transform(&g, 0, [1, 0, 2]),
            ([15.0, -1.0, 31.0], 1.0)
        );
        // Level 2: voxel i at 4i + 1.5; brick 1 stores voxel 16 − 1 = 15 at index 0.
        let (base, scale) = sampler_transform(&g, 2, [1, 0, 0]);
        assert_eq!(scale, 0.25);
        let p = 4.0 * 15.0 + 1.5; // level-2 voxel 15's level-0 position
        assert_eq!(p * scale - base[0], 0.0);
        assert_eq!((4.0 * 16.0 + 1.5) * scale - base[0], 1.0);
    }
}
