//! The casters: scalar ([`scalar`], one ray at a time, the conformance reference), explicit
//! SIMD ([`packet`]: packets of rays through one brick, one ray per lane; one packet loop,
//! `kernel.rs`, over the lane primitives of 8 lanes (`lanes8.rs`) or 16 (`lanes16.rs`,
//! AVX-512 builds)), and the f64 reference
//! ([`reference`](mod@reference)); coarse bricks drawn through the classified levels have
//! their own one-ray-at-a-time caster (`classified.rs`), which every caster kind uses. The SIMD casters' images are the scalar caster's, bit for bit.

pub(crate) mod classified;
pub(crate) mod coarse_steps;
mod kernel;
pub(crate) mod lanes16;
mod lanes8;
pub mod packet;
pub mod reference;
pub mod reference_preint;
pub mod scalar;
mod segment;

pub use crate::composite::{composite, composite_shaded, PixelAcc, TERMINATE_BELOW};
pub use crate::rays::{pixel_rays, VoxelRay};
pub use crate::sampler::{trilinear, Sampler, VoxelData};
pub use crate::shading::Shading;
pub use scalar::cast_scalar;
