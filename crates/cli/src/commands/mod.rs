//! One file per command: each turns parsed flags into calls of the library.

pub mod compare;
pub mod demo;
mod frame_sink;
mod movie;
mod output_guard;
mod plot;
pub mod pof;
pub mod render;

mod render_ranks;
pub mod scene_args;
pub mod store;
mod summary;
pub mod sweep;
pub mod synth;
pub mod tf;
pub mod view;

mod util;
