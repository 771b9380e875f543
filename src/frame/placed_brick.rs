//! A brick placed on screen for one frame: what every stage after placement knows of it.

use crate::camera::PixelRect;
use crate::sampler::{BrickPlacement, Sampler, VoxelData};
use pofvol_bricks::Brick;

/// A brick placed for one frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlacedBrick {
    /// Pyramid level (0: full resolution).
    pub level: u8,
    /// Brick id in its level's grid.
    pub id: u32,
    /// The worker whose cache holds it (`render::paging`).
    pub worker: u16,
    /// The brick's value range, apron included (from the store's index).
    pub range: (f32, f32),
    /// Its footprint on screen.
    pub rect: PixelRect,
    /// Where its voxels sit among the rays' positions (`lod::sampler_transform`), and its
    /// owned box (`lod::drawn_box`).
    pub place: BrickPlacement,
    /// Whether the clip box trimmed its owned box (then its POF, which speaks for the whole
    /// brick, is not used: `cull::pof::brick_bound`).
    pub clipped: bool,
    /// Whether it is drawn through the classified levels (`classes`; a coarse brick): then
    /// neither its value range nor its level's POFs speak for what is drawn.
    pub classified: bool,
}

impl PlacedBrick {
    /// Level-0 brick `id` owning the box [lo, hi) (voxel units) over `rect`, value range
    /// `range`, nothing clipped: for tests of culling, which read no voxel.
    #[cfg(test)]
    pub(crate) fn bare(
        id: u32,
        rect: PixelRect,
        lo: [f32; 3],
        hi: [f32; 3],
        range: (f32, f32),
    ) -> PlacedBrick {
        PlacedBrick {
            level: 0,
            id,
            worker: 0,
            range,
            rect,
            place: BrickPlacement::level0(lo, hi),
            clipped: false,
            classified: false,
        }
    }

    /// The sampler over the decoded `brick` (`p` voxels a side, apron included), with the
    /// frame's macro-cell mask `occupied`.
    pub(crate) fn sampler<'a>(
        &self,
        brick: &'a Brick,
        occupied: &'a [i32],
        p: usize,
    ) -> Sampler<'a> {
        Sampler {
            data: VoxelData::of(&brick.voxels),
            size: [p; 3],
            place: self.place,
            occupied,
            cells: brick.cells,
        }
    }
}
