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
    /// The classified levels and the frame's weights, where coarse bricks are drawn through
    /// them (`PlacedBrick::classified`).
    pub classes: Option<ClassFrame>,
}
