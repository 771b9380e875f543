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

/// The bits [a, b) of a tile row's pixel mask (b ≤ 64): POF culling and feedback culling
/// keep a u64 per 64-pixel tile row of the pixels not yet opaque.
#[inline(always)]
pub(crate) fn columns(a: usize, b: usize) -> u64 {
    let below = |n: usize| if n >= 64 { u64::MAX } else { (1u64 << n) - 1 };
    below(b) & !below(a)
}
