//! The level of detail's TF-aware refinement (`--lod-tolerance E`, default off): from the
//! auto cut, a brick is drawn at the next finer level while the transfer function bends
//! inside the values its voxels stand for.
//!
//! A level-l voxel is the mean of 2ˡ×2ˡ×2ˡ level-0 values, and the frame classifies the
//! mean; where the TF is linear over the values under the brick, mean and classification
//! commute and the coarse brick is as good as its children, but a narrow band or a kink
//! inside that range (skin, a thin bone shell) is thickened or averaged away. The refinement
//! weighs each candidate brick by `tf::Bend`: the largest deviation from its chord, over the
//! brick's [`SubtreeRanges`] range, of what one voxel of the brick's level does to a ray
//! (its opacity over 2ˡ·s, s the smallest spacing, and its premultiplied colour). It splits
//! the brick (`lod::refine_cut`) while that exceeds E; bricks empty under the TF over that
//! range stay coarse.

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::lod::{refine_cut, LevelBrick};
use crate::tf::{BasisTables, Bend};
use glam::DVec3;
use pofvol_bricks::Store;

/// Per level and brick, the value range of the brick and of every brick under it at the
/// finer levels (from the store's indices, aprons included): every value a sample drawn at
/// that brick or at any refinement of it can interpolate. Built bottom-up once per store
/// (it reads every level's index, level 0's included).
#[derive(Clone, Debug)]
pub struct SubtreeRanges {
    ranges: Vec<Vec<(f32, f32)>>,
}

impl SubtreeRanges {
    /// The ranges of `store`.
    pub fn new(store: &Store) -> Result<SubtreeRanges> {
        let mut ranges: Vec<Vec<(f32, f32)>> = Vec::with_capacity(store.levels());
        for level in 0..store.levels() {
            let index = store.level(level)?;
            let grid = *index.grid();
            let mut own: Vec<(f32, f32)> = (0..grid.len() as u32)
                .map(|id| {
                    let e = index.entry(id);
                    (e.min, e.max)
                })
                .collect();
            if let Some(finer) = ranges.last() {
                let fg = store.level_grid(level - 1);
                for (fid, &(lo, hi)) in finer.iter().enumerate() {
                    let c = fg.coords(fid as u32).map(|x| x / 2);
                    let r = &mut own[grid.id(c) as usize];
                    *r = (r.0.min(lo), r.1.max(hi));
                }
            }
            ranges.push(own);
        }
        Ok(SubtreeRanges { ranges })
    }

    /// The range of brick `b` and the bricks under it.
    pub fn of(&self, b: LevelBrick) -> (f32, f32) {
        self.ranges[b.level as usize][b.id as usize]
    }
}

/// Refines `cut` (front to back) where the classification of weights `k` bends by more than
/// `tolerance` over a brick's subtree range (`ranges`); see the module's note.
#[allow(clippy::too_many_arguments)]
pub fn refine_by_tf(
    store: &Store,
    ranges: &SubtreeRanges,
    camera: &Camera,
    spacing: DVec3,
    tables: &BasisTables,
    k: &[f64],
    tolerance: f64,
    cut: Vec<LevelBrick>,
) -> Result<Vec<LevelBrick>> {
    if !(tolerance >= 0.0 && tolerance.is_finite()) {
        return Err(Error::new(
            "--lod-tolerance",
            format!("{tolerance} is not a number ≥ 0"),
        ));
    }
    // One voxel's classification per level, built when a brick of the level is weighed.
    let mut bends: Vec<Option<Bend>> = vec![None; store.levels()];
    let voxel = spacing.min_element();
    let mut split = |b: LevelBrick| -> Result<bool> {
        let (lo, hi) = ranges.of(b);
        if tables.empty(k, lo, hi) {
            return Ok(false);
        }
        let level = b.level as usize;
        let bend = bends[level]
            .get_or_insert_with(|| Bend::new(tables, k, voxel * (1u64 << level) as f64));
        Ok(bend.exceeds(lo, hi, tolerance as f32))
    };
    refine_cut(store, camera, spacing, cut, &mut split)
}
