//! `pofvol-bricks`: the on-disk compressed brick store of pofvol.
//!
//! A volume is cut into cubic bricks (16³ voxels by default) with an apron of ghost voxels,
//! each brick compressed with zstd and laid out along a Hilbert curve of the brick grid.
//! See `FORMAT.md` for the byte layout. The store is read by positioned reads (`pread`); decoded bricks
//! are held in an LRU cache bounded by bytes.

pub mod atomic;
pub mod cache;
pub mod curve;
pub mod dtype;
pub mod error;
pub mod format;
pub mod grid;
mod layer;
pub mod level;
pub mod payload_reader;
pub mod pyramid;
pub mod reader;
pub mod setting;
pub mod source;
pub mod source_record;
pub mod stored_levels;
pub mod wording;
pub mod writer;

pub use cache::{Brick, BrickCache, BrickKey, CacheCounters, DecodedBrick, Voxels, MACRO};
pub use curve::Curve;
pub use dtype::Dtype;
pub use error::{Result, StoreError};
pub use format::{BrickEntry, Header};
pub use grid::BrickGrid;
pub use level::Level;
pub use payload_reader::PayloadReader;
pub use pyramid::Placement;
pub use reader::Store;
pub use setting::StoreSetting;
pub use source::{
    open_source, SourceAxes, SourceFormat, SourceInfo, SourceLevel, SourceOverrides, VolumeSource,
};
pub use source_record::SourceRecord;
pub use stored_levels::PyramidPlan;
pub use wording::Wording;
pub use writer::{
    add_levels, convert, ConvertOptions, ConvertReport, ConvertTimings, Levels, NonFinite,
};
