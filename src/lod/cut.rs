//! The pixel cut: every brick of one level (orthographic auto, or a forced level), or an
//! octree cut by distance (perspective auto), front to back, and the kept (non-empty)
//! bricks of it.

use super::boxes::drawn_box;
use super::order::front_to_back_edge;
use super::pixels::level_for;
use super::refine::children_front_to_back;
use super::{LevelBrick, Lod};
use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::setting::Setting;
use crate::task::Task;
use glam::DVec3;
use pofvol_bricks::{Level, Store, Wording};
use rayon::prelude::*;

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
            Wording::from(format!(
                "level {n} does not exist: the store has levels 0..{} (run ",
                levels - 1
            ))
            .term(Task::Levels)
            .text(" for more)"),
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
    let octree = OctreeCut {
        store,
        camera,
        spacing,
        eye,
        pixels,
    };
    let mut out = Vec::new();
    for root in single(store, camera, spacing, top, all_ids(store, top)) {
        let c = store.level_grid(top).coords(root.id);
        octree.refine(top, c, &mut out);
    }
    out
}

/// A perspective camera's octree cut by distance: no voxel of a drawn brick, at its nearest
/// point to the eye, wider on screen than `pixels`.
struct OctreeCut<'a> {
    store: &'a Store,
    camera: &'a Camera,
    spacing: DVec3,
    eye: DVec3,
    pixels: f64,
}

impl OctreeCut<'_> {
    /// Appends the cut under brick `c` of `level`, front to back: the brick itself where
    /// its nearest point to the eye wants this level or a coarser one (or it is off-screen,
    /// or at level 0), else its children in octree order (nearer side of each split plane
    /// first, which is a valid visibility order inside the brick's box).
    fn refine(&self, level: usize, c: [u32; 3], out: &mut Vec<LevelBrick>) {
        let (store, camera, spacing) = (self.store, self.camera, self.spacing);
        let grid = store.level_grid(level);
        let b = drawn_box(store, level, c);
        let lo = DVec3::new(b[0].0, b[1].0, b[2].0) * spacing;
        let hi = DVec3::new(b[0].1, b[1].1, b[2].1) * spacing;
        let distance = (self.eye - self.eye.clamp(lo, hi)).length();
        let wanted = level_for(camera.pixel_size(distance), spacing, self.pixels, level + 1);
        if level == 0 || wanted >= level || camera.footprint(lo, hi).is_none() {
            out.push(LevelBrick {
                level: level as u8,
                id: grid.id(c),
            });
            return;
        }
        for cc in children_front_to_back(store, camera, spacing, level, c) {
            self.refine(level - 1, cc, out);
        }
    }
}
