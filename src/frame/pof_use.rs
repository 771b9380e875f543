//! What a culling mode does with the POFs.

/// What a culling mode does with the POFs: where a scene looks for them, what it says when
/// they are missing or stale.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PofUse {
    /// Reads none.
    Ignored,
    /// Culls with them where they exist; without them the image alone decides.
    WhereFound,
    /// Culls with nothing else: a frame without them is refused.
    Required,
}
