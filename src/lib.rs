//! pofvol: out-of-core volume rendering with visibility culling by plenoptic opacity
//! functions (Gao, Huang, Shen, Kohl). See ARCHITECTURE.md for the frame pipeline.

// Numeric kernels index several arrays by the same axis or channel; iterators obscure that.
#![allow(clippy::needless_range_loop)]

pub mod camera;
pub mod cli;
pub mod cmd;
pub mod cull;
pub mod error;
pub mod image;
pub mod order;
pub mod pof;
pub mod raycast;
pub mod render;
pub mod stats;
pub mod synth;
pub mod tf;

pub use error::{Error, Result};
