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

mod boxes;
mod cut;
mod cutter;
mod estimate;
mod order;
mod pixels;
mod ranges;
mod refine;

pub use boxes::{drawn_box, sampler_transform};
pub use cut::{cut, cut_kept, cut_kept_by, kept, kept_ids, level_indices};
pub use cutter::{Cutter, FrameCut, Keep};
pub use estimate::{estimate, refine_by_error, DEFAULT_TOLERANCE};
pub use order::{front_to_back, front_to_back_edge};
pub use pixels::level_for;
pub use ranges::SubtreeRanges;
pub use refine::refine_cut;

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
