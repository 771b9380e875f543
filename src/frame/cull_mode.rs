//! Which bricks a frame culls, and what each mode does with the POFs.

use super::PofUse;

/// Which bricks a frame culls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CullMode {
    /// Render every non-empty brick.
    None,
    /// Cull with the precomputed POFs alone (the paper's culling).
    Pof,
    /// Occlusion feedback (`cull::feedback`): POF culling first where POFs exist, then each
    /// batch of the survivors against the real image composited so far plus the POF bounds
    /// of the bricks decided but not yet cast (the real image alone without POFs). The
    /// command line's default.
    Feedback,
    /// The sequential oracle: cull on the real composited image.
    Exact,
}

impl CullMode {
    /// The contract's spelling (`--cull`, the stats' `cull`).
    pub const fn name(self) -> &'static str {
        match self {
            CullMode::None => "none",
            CullMode::Pof => "pof",
            CullMode::Feedback => "feedback",
            CullMode::Exact => "exact",
        }
    }

    /// What this mode does with the POFs.
    pub const fn pof_use(self) -> PofUse {
        match self {
            CullMode::None | CullMode::Exact => PofUse::Ignored,
            CullMode::Feedback => PofUse::WhereFound,
            CullMode::Pof => PofUse::Required,
        }
    }
}
