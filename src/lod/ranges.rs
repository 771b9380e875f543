//! Every brick's value range together with the bricks under it: what any sample drawn at
//! that brick, or at any refinement of it, can interpolate.

use super::LevelBrick;
use crate::error::Result;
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
