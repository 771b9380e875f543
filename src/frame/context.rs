//! What the frame pipeline's stages share after placement.

use super::{ClassFrame, PlacedBrick};
use crate::camera::Camera;
use crate::rays::PixelRays;
use crate::shading::Shading;
use crate::tf::FrameTable;

/// What the frame pipeline shares between its stages.
pub(crate) struct FrameContext<'a> {
    pub camera: &'a Camera,
    /// Every pixel's ray, row by row.
    pub rays: PixelRays,
    /// The frame's table (weights and step applied).
    pub table: FrameTable,
    /// Sample distance, world units.
    pub delta: f32,
    /// The non-empty bricks on screen, front to back.
    pub bricks: Vec<PlacedBrick>,
    /// Shading, when on.
    pub shading: Option<Shading>,
    /// Whether the casters skip samples in transparent macro cells (`FrameSettings`).
    pub cell_skipping: bool,
    /// With a pre-integrating table, how far each macro cell's window is widened for the
    /// segments that enter a block (`Brick::entry_ranges`): the voxels a step moves along
    /// an axis, rounded up, and one more.
    pub entry_widening: usize,
    /// The classified levels and the frame's weights, where coarse bricks are drawn through
    /// them (`PlacedBrick::classified`).
    pub classes: Option<ClassFrame>,
}
