//! One store's level-of-detail cutter: a frame's cut (the pixel cut, refined by the error
//! bound when one is asked for) less the bricks the frame leaves empty, and the caches the
//! cut keeps from frame to frame, each a pure function of the store and of its key.

use super::{cut, cut_kept_by, kept, kept_ids, refine_by_error, LevelBrick, Lod};
use super::{SubtreeRanges, DEFAULT_TOLERANCE};
use crate::camera::Camera;
use crate::error::Result;
use crate::tf::Member;
use glam::DVec3;
use pofvol_bricks::{Level, Store};
use std::sync::{Arc, Mutex, OnceLock};

/// A frame's cut: the non-empty bricks it draws, front to back.
pub struct FrameCut {
    /// The bricks, front to back (off-screen ones included: the frame places them).
    pub bricks: Vec<LevelBrick>,
    /// Bricks in the cut, empty ones included.
    pub total: usize,
    /// The largest estimated error of the bricks the auto cut keeps above level 0
    /// (`refine_by_error`); 0 without an error bound.
    pub lod_error: f64,
}

/// The bricks a frame keeps: `keep(level index, id)` says whether a brick is drawn (not
/// empty), and `key` names every input it depends on besides the store and the level (the
/// kept ids of a level are cached under it).
pub struct Keep<'k, F> {
    /// Whether a brick is drawn.
    pub keep: F,
    /// What `keep` depends on besides the store and the level.
    pub key: &'k str,
}

/// The cutter of one store (`Renderer` holds one per store).
pub struct Cutter {
    store: Arc<Store>,
    spacing: DVec3,
    /// Every brick's range with the bricks under it, built on the first frame whose auto
    /// cut weighs a coarse brick's error.
    subtree_ranges: OnceLock<SubtreeRanges>,
    /// The non-empty bricks of the last one-level cut's level, ascending (`kept_ids`), with
    /// the key of the level and `Keep::key`: a moving camera's frames share them.
    kept_ids: Mutex<Option<(String, Vec<u32>)>>,
}

impl Cutter {
    /// The cutter of `store`, whose voxels are `spacing` world units apart.
    pub fn new(store: Arc<Store>, spacing: DVec3) -> Cutter {
        Cutter {
            store,
            spacing,
            subtree_ranges: OnceLock::new(),
            kept_ids: Mutex::new(None),
        }
    }

    /// The cut of a frame through `camera` at level of detail `lod`, error bound
    /// `tolerance` (`None`: `DEFAULT_TOLERANCE`, no bound), less the bricks `keep` drops;
    /// `member` is the frame's TF member the error is weighed under. The same bricks in the
    /// same order whatever the caches hold.
    pub fn cut(
        &self,
        camera: &Camera,
        lod: Lod,
        tolerance: Option<f64>,
        member: Member,
        keep: Keep<impl Fn(&Level, u32) -> bool + Sync>,
    ) -> Result<FrameCut> {
        let (store, spacing) = (&*self.store, self.spacing);
        let tolerance = tolerance.unwrap_or(DEFAULT_TOLERANCE);
        let Keep { keep, key } = keep;
        match lod {
            // The pixel cut refined by the error bound when one is asked for, then the
            // empty bricks dropped. A cut wholly at level 0 (a store without levels, a
            // close view) has no estimate to weigh. Without a bound (the default: see
            // `DEFAULT_TOLERANCE`) auto is the pixel cut, below.
            Lod::Auto { .. } if tolerance < 1.0 => {
                let cut = cut(store, camera, spacing, lod)?;
                let (cut, lod_error) = if cut.iter().any(|b| b.level > 0) {
                    let ranges = self.subtree_ranges()?;
                    refine_by_error(store, ranges, camera, spacing, member, tolerance, cut)?
                } else {
                    (cut, 0.0)
                };
                let (bricks, total) = kept(store, cut, keep)?;
                Ok(FrameCut {
                    bricks,
                    total,
                    lod_error,
                })
            }
            // The empty bricks dropped before the sort (fewer to sort, same order); those
            // of a one-level cut are the last frame's where its level and `key` were the
            // same (a moving camera's), bit for bit.
            _ => {
                let (bricks, total) = cut_kept_by(store, camera, spacing, lod, &keep, |l| {
                    let level_key = format!("{l} {key}");
                    let last = self.kept_ids.lock().unwrap().take();
                    let ids = match last {
                        Some((k, ids)) if k == level_key => ids,
                        _ => kept_ids(store, l, &keep)?,
                    };
                    *self.kept_ids.lock().unwrap() = Some((level_key, ids.clone()));
                    Ok(ids)
                })?;
                Ok(FrameCut {
                    bricks,
                    total,
                    lod_error: 0.0,
                })
            }
        }
    }

    /// Every brick's subtree range, built on first use.
    fn subtree_ranges(&self) -> Result<&SubtreeRanges> {
        match self.subtree_ranges.get() {
            Some(r) => Ok(r),
            None => {
                let r = SubtreeRanges::new(&self.store)?;
                Ok(self.subtree_ranges.get_or_init(|| r))
            }
        }
    }
}
