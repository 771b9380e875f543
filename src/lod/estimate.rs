//! The automatic level's error bound: from the pixel cut (no voxel drawn larger than
//! `--lod-pixels`), a brick is drawn at finer levels while its estimated image error exceeds
//! the tolerance (`--lod-tolerance`, default [`DEFAULT_TOLERANCE`]).
//!
//! **The estimate** of brick b at level l is `tf::Bend::spread` over b's subtree range
//! (`SubtreeRanges`) of what one voxel of level l (2ˡ·s long, s the smallest spacing) does
//! to a ray: the largest difference of its opacity or premultiplied colour between any two
//! values the brick holds. Whatever a coarse voxel draws (the classified means of its
//! footprint's extinction and colour, or the classification of its mean value), and
//! whatever each fine voxel under it draws, lies within that spread, so it bounds what the
//! coarse level can change on a ray per drawn voxel: 0 where the TF is constant over the
//! brick's values (a coarse level loses nothing there: bone interiors, the air around the
//! object, which culling empties anyway), near a band's peak opacity where the brick holds
//! a surface. It needs only the store's indices and the TF table, never a render. Level-0
//! bricks estimate 0.
//!
//! Refinement runs top-down (`refine_cut`), and a brick is split exactly when its estimate
//! exceeds the tolerance, so a larger tolerance splits a subset of the bricks: raising it
//! never draws a brick finer.
use super::refine::refine_cut;
use super::{LevelBrick, SubtreeRanges};
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::setting::Setting;
use crate::tf::{Bend, Member};
use glam::DVec3;
use pofvol_bricks::Store;

/// The default tolerance of the estimate: 1, no bound (the pixel cut alone). Measured
/// against the 4×4-supersampled reference (docs/PERFORMANCE.md, `tools/lod_fidelity.py
/// --tolerances`): on CThead at 64², 4 views, 0.3 is within 0.01 dB of level 0 in every view
/// and 0.09 dB closer on average at 0.90× its bytes (0.02: −0.01 dB at 1.00×; 0.6: 0.88×, no
/// closer; 1, the pixel cut alone, −0.62 dB at 0.31×). But on the 32 GiB phantom at 512² the
/// 0.3 bound drew 88 833 bricks against the pixel cut's 1 257, a warm frame 5× slower (853
/// against 172 ms, quiet host): the spread estimate is too conservative to be the default,
/// so a bound is opt-in (`--lod-tolerance`).
pub const DEFAULT_TOLERANCE: f64 = 1.0;

/// The estimated image error of drawing brick `b` at its level: see the module's note.
pub fn estimate(ranges: &SubtreeRanges, bend: &Bend, b: LevelBrick) -> f32 {
    let (lo, hi) = ranges.of(b);
    bend.spread(lo, hi)
}

/// Refines `cut` (front to back, the pixel cut): a brick whose estimate exceeds `tolerance`
/// is drawn at its children, and they are weighed in turn, down to level 0; bricks empty
/// under `member` over their subtree range stay as they are (the frame drops them).
/// Returns the refined cut and the largest estimate of the bricks it keeps above level 0
/// (0 when it keeps none).
pub fn refine_by_error(
    store: &Store,
    ranges: &SubtreeRanges,
    camera: &Camera,
    spacing: DVec3,
    member: Member,
    tolerance: f64,
    cut: Vec<LevelBrick>,
) -> Result<(Vec<LevelBrick>, f64)> {
    if !(tolerance >= 0.0 && tolerance.is_finite()) {
        return Err(Error::setting(
            Setting::LodTolerance,
            format!("{tolerance} is not a number ≥ 0"),
        ));
    }
    let t = tolerance as f32;
    // One voxel's classification per level, built when a brick of the level is weighed.
    let mut bends: Vec<Option<Bend>> = vec![None; store.levels()];
    let voxel = spacing.min_element();
    let mut largest = 0f32;
    let mut split = |b: LevelBrick| -> Result<bool> {
        let (lo, hi) = ranges.of(b);
        if member.empty(lo, hi) {
            return Ok(false);
        }
        let level = b.level as usize;
        let bend =
            bends[level].get_or_insert_with(|| Bend::new(member, voxel * (1u64 << level) as f64));
        let e = estimate(ranges, bend, b);
        if e > t {
            return Ok(true);
        }
        largest = largest.max(e);
        Ok(false)
    };
    let refined = refine_cut(store, camera, spacing, cut, &mut split)?;
    Ok((refined, largest as f64))
}
