//! The classified levels as one frame draws them (coarse bricks through `classes`).

use super::PlacedBrick;

/// The classified levels as one frame draws them.
pub(crate) struct ClassFrame {
    /// The file's records.
    pub levels: std::sync::Arc<crate::classes::ClassLevels>,
    /// The frame's weights, one per basis.
    pub k: Vec<f32>,
    /// The world length of a level-0 voxel along a ray (the smallest spacing): a level-l
    /// voxel's footprint is 2ˡ of them (`classes::frame_channels`' path length).
    pub voxel: f32,
    /// Whether the frame is shaded (its coarse bricks then carry their normals).
    pub shaded: bool,
}

impl ClassFrame {
    /// Brick `b` as the frame's weights draw it (`ClassLevels::weighted`), `None` where
    /// nothing shows (or the record failed, which the frame reports after casting).
    pub fn brick(&self, b: &PlacedBrick) -> Option<std::sync::Arc<crate::classes::WeightedBrick>> {
        self.levels
            .weighted(b.level as usize, b.id, &self.k, self.voxel, self.shaded)
    }
}
