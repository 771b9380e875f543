//! pofvol: out-of-core volume rendering with visibility culling by plenoptic opacity
//! functions (Gao, Huang, Shen, Kohl). See ARCHITECTURE.md for the frame pipeline.
//!
//! Modules from the bottom layer up (each imports only those before it; `tools/layers.py`
//! checks it): `test_rng` (unit tests only), `setting`, `task`, `error`, `threads`, `stats`,
//! `image`, `supersample`, `camera`, `camera_path`, `clip`, `orientation`, `histogram`, `synth`, `tf`, `occupied_box`, `simd`, `sample_phase`, `rays`, `sampler`,
//! `gradient`, `composite`, `shading`, `lod`, `pof`, `classes`, `frame`, `distributed`, `cull`, `raycast`, `render`,
//! `sort_last_frame`, `scene`, `scene_frame`, `scene_ranks_frame`. The command line lives in
//! the binary (package `pofvol-cli`, `crates/cli/`), not here.

// Numeric kernels index several arrays by the same axis or channel; iterators obscure that.
#![allow(clippy::needless_range_loop)]

pub mod camera;
pub mod camera_path;
pub mod classes;
pub mod clip;
pub mod composite;
pub mod cull;
pub mod distributed;
pub mod error;
pub mod frame;
pub mod gradient;
pub mod histogram;
pub mod image;
pub mod lod;
pub mod occupied_box;
pub mod orientation;
pub mod pof;
pub mod raycast;
pub mod rays;
pub mod render;
pub mod sample_phase;
pub mod sampler;
pub mod scene;
pub mod scene_frame;
pub mod scene_ranks_frame;
pub mod setting;
pub mod shading;
pub mod simd;
pub mod sort_last_frame;
pub mod stats;
pub mod supersample;
pub mod synth;
pub mod task;
#[cfg(test)]
mod test_rng;
pub mod tf;
pub mod threads;

pub use error::{Error, Result};
