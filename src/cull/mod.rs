//! Culling: which of a frame's placed bricks are cast. POF culling ([`pof`]) decides from the
//! precomputed POFs alone, before a voxel is read; the exact oracle ([`exact`]) decides on
//! the real composited image, casting as it goes (the reference POF culling is measured
//! against). Both read the frame's `FrameContext` and return
//! indices into its bricks, in visibility order.

pub mod exact;
pub mod feedback;
mod pending;
pub mod pof;

pub use crate::pof::Combine;
