//! What a frame leaves for the next: its buffers, and those of its results that depend only
//! on inputs the next frame may repeat, each kept beside the key of what it was computed
//! from. A warm frame of an unchanged view (`--frames`, a paused camera path) then skips
//! the order stage, the rays and the table, and gets the same bits: each is a pure function
//! of its key and of the renderer's store and TF family, which a renderer never changes.

use super::tiles::Tiles;
use super::Placement;
use crate::frame::PlacedBrick;
use crate::rays::PixelRays;
use crate::tf::FrameTable;
use std::fmt::Debug;

/// The key of a result computed from `inputs`: their `Debug` text. Rust prints every float
/// as the shortest text that parses back to the same value (−0 as `-0.0`), so two keys are
/// equal only if the inputs are bit for bit (NaN payloads aside), and a field added to an
/// input type later joins its key without anyone remembering to add it.
pub(crate) fn key(inputs: &dyn Debug) -> String {
    format!("{inputs:?}")
}

/// A result and the key of its inputs.
pub(crate) struct Keyed<T> {
    /// `key` of the inputs `value` was computed from.
    pub key: String,
    /// The result.
    pub value: T,
}

impl<T> Keyed<T> {
    /// The value, if it was computed from inputs of key `key`.
    pub(crate) fn matching(self, key: &str) -> Option<T> {
        (self.key == key).then_some(self.value)
    }
}

/// The order stage's result: the bricks on screen, front to back, and the counts the
/// frame's stats take from the stage.
pub(crate) struct Ordered {
    /// The non-empty bricks on screen, front to back (`FrameContext::bricks`).
    pub bricks: Vec<PlacedBrick>,
    /// Bricks in the level-of-detail cut, empty ones included.
    pub total: usize,
    /// Non-empty bricks of the cut (on screen or not).
    pub kept: usize,
    /// Non-empty bricks wholly outside the clip box.
    pub clipped: usize,
    /// The largest estimated error of the bricks the auto cut keeps above level 0
    /// (`FrameStats::lod_error`).
    pub lod_error: f64,
}

/// What the last frame left (`Renderer`): each part None until a frame leaves it.
#[derive(Default)]
pub(crate) struct FrameReuse {
    /// Its tiles, reset and reused by a frame of the same size (no fresh megabytes to zero
    /// and fault in every frame).
    pub tiles: Option<Tiles>,
    /// Its rays: the buffers are reused by any frame, refilled unless the key (camera,
    /// step, jitter) is the same.
    pub rays: Option<Keyed<PixelRays>>,
    /// Its table, key (weights, step).
    pub table: Option<Keyed<FrameTable>>,
    /// Its order stage, key (camera, weights, level of detail, tolerance, clip box); its
    /// bricks' buffer is refilled by a frame whose key differs.
    pub order: Option<Keyed<Ordered>>,
    /// The order stage's buffer of placements (empty between frames).
    pub placements: Vec<Placement>,
}
