//! The level of detail's TF- and view-aware refinement (`--lod-tolerance E`, default off):
//! from the auto cut, a brick is drawn at finer levels while the transfer function bends
//! inside the values its voxels stand for, and down to level 0 only where it lies on the
//! outline of the object.
//!
//! A level-l voxel is the mean of 2ˡ×2ˡ×2ˡ level-0 values, and the frame classifies the
//! mean; where the TF is linear over the values under the brick, mean and classification
//! commute and the coarse brick is as good as its children, but a narrow band or a kink
//! inside that range (skin, a thin bone shell) is thickened or averaged away. The refinement
//! weighs each candidate brick by `tf::Bend`: the largest deviation from its chord, over the
//! brick's [`SubtreeRanges`] range, of what one voxel of the brick's level does to a ray
//! (its opacity over 2ˡ·s, s the smallest spacing, and its premultiplied colour). Bricks
//! empty under the TF over that range stay coarse.
//!
//! **Why the silhouette.** A band thickened by a coarse level changes a ray in proportion to
//! the path it runs inside the band: little where the ray crosses the surface, much where it
//! grazes it, along the outline. On the phantom at 256², one level finer than auto leaves
//! 87% of the squared error on the 1.3% of pixels within 2 of the background, and refining
//! every bending brick to level 0 to fix them costs nearly lod 0's bytes. So a bending brick
//! (bend > E) refines at most one level below its level in the auto cut, and only a
//! silhouette brick ([`is_silhouette`]: empty neighbours on a side the view grazes) refines
//! further, while it bends by more than E/4 (a skin brick bends about 0.08 at level 1).
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::lod::{refine_cut, LevelBrick};
use crate::setting::Setting;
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

/// How the refinement weighs a brick (`--lod-tolerance E`): the TF's bend threshold and
/// the silhouette test that lets a brick refine past one level below auto's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// The bend a brick may keep, E (≥ 0).
    pub bend: f64,
    /// A brick is a silhouette brick while |n̂ · v| < `silhouette`, n̂ its outward normal
    /// estimate and v the view direction at its centre (default [`SILHOUETTE`]).
    pub silhouette: f64,
}

/// The default silhouette cosine, measured on the phantom (docs/PERFORMANCE.md).
pub const SILHOUETTE: f64 = 0.2;

impl Tolerance {
    /// Tolerance `bend` with the default silhouette cosine.
    pub fn new(bend: f64) -> Tolerance {
        Tolerance {
            bend,
            silhouette: SILHOUETTE,
        }
    }
}

/// Whether brick `b` lies on the outline of what the TF shows, seen from `camera`: the sum
/// of the unit directions (world units) to its 26 same-level neighbours that are empty
/// under the TF over their subtree ranges (outside the volume counts as empty) estimates
/// its outward normal n; none empty: an interior brick, never a silhouette; n cancelling
/// out (a thin plate, an isolated brick): a silhouette; otherwise one when
/// |n̂ · v| < `cos`, v the view direction at the brick's centre.
#[allow(clippy::too_many_arguments)]
pub fn is_silhouette(
    store: &Store,
    ranges: &SubtreeRanges,
    camera: &Camera,
    spacing: DVec3,
    tables: &BasisTables,
    k: &[f64],
    cos: f64,
    b: LevelBrick,
) -> bool {
    let level = b.level as usize;
    let grid = store.level_grid(level);
    let c = grid.coords(b.id);
    let edge = spacing * (store.grid().brick as f64 * (1u64 << level) as f64);
    let mut n = DVec3::ZERO;
    let mut open = false;
    for dz in -1i64..=1 {
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                if (dx, dy, dz) == (0, 0, 0) {
                    continue;
                }
                let d = [dx, dy, dz];
                let nc = [0, 1, 2].map(|a| c[a] as i64 + d[a]);
                let inside = (0..3).all(|a| nc[a] >= 0 && nc[a] < grid.counts[a] as i64);
                let empty = !inside || {
                    let id = grid.id(nc.map(|x| x as u32));
                    let (lo, hi) = ranges.of(LevelBrick { level: b.level, id });
                    tables.empty(k, lo, hi)
                };
                if empty {
                    open = true;
                    n += (DVec3::new(dx as f64, dy as f64, dz as f64) * edge).normalize();
                }
            }
        }
    }
    if !open {
        return false;
    }
    if n.length() < 1e-9 {
        return true;
    }
    let bx = crate::lod::drawn_box(store, level, c);
    let centre =
        DVec3::new(bx[0].0 + bx[0].1, bx[1].0 + bx[1].1, bx[2].0 + bx[2].1) * 0.5 * spacing;
    n.normalize().dot(camera.view_dir_at(centre)).abs() < cos
}

/// Refines `cut` (front to back): a brick not empty under the TF over its subtree range
/// (`ranges`) is split while the classification of weights `k` bends there by more than
/// `tolerance.bend` (E), down to one level below its level in `cut`; past that, and at any
/// level, a silhouette brick ([`is_silhouette`]) is split while it bends by more than E/4.
/// See the module's note.
#[allow(clippy::too_many_arguments)]
pub fn refine_by_tf(
    store: &Store,
    ranges: &SubtreeRanges,
    camera: &Camera,
    spacing: DVec3,
    tables: &BasisTables,
    k: &[f64],
    tolerance: Tolerance,
    cut: Vec<LevelBrick>,
) -> Result<Vec<LevelBrick>> {
    let e = tolerance.bend;
    if !(e >= 0.0 && e.is_finite()) {
        return Err(Error::setting(
            Setting::LodTolerance,
            format!("{e} is not a number ≥ 0"),
        ));
    }
    let (e, e_outline) = (e as f32, (e / 4.0) as f32);
    // One voxel's classification per level, built when a brick of the level is weighed.
    let mut bends: Vec<Option<Bend>> = vec![None; store.levels()];
    let voxel = spacing.min_element();
    let mut out = Vec::with_capacity(cut.len());
    for root in cut {
        let mut split = |b: LevelBrick| -> Result<bool> {
            let (lo, hi) = ranges.of(b);
            if tables.empty(k, lo, hi) {
                return Ok(false);
            }
            let level = b.level as usize;
            let bend = bends[level]
                .get_or_insert_with(|| Bend::new(tables, k, voxel * (1u64 << level) as f64));
            // The silhouette test (26 O(1) lookups) before the bend's scan of the range.
            Ok((b.level >= root.level && bend.exceeds(lo, hi, e))
                || (is_silhouette(
                    store,
                    ranges,
                    camera,
                    spacing,
                    tables,
                    k,
                    tolerance.silhouette,
                    b,
                ) && bend.exceeds(lo, hi, e_outline)))
        };
        out.extend(refine_cut(store, camera, spacing, vec![root], &mut split)?);
    }
    Ok(out)
}
