//! Plenoptic opacity functions (the paper's section 3): per non-empty brick and per basis,
//! the brick's minimum optical depth D = −ln(1 − α) over the rays it speaks for, from every
//! sample view. Stored once per store and TF family, reused for every weighting kᵢ, since
//! D' = Σ kᵢDᵢ is exact (equation 3 in optical depth).
//!
//! The one function culling calls is [`PofStore::bound`] (which combines the
//! sub-footprint bounds of [`PofStore::depths`]).
//!
//! One concept per file: the file format (`format`: header, records, what a file says of
//! itself), the precompute driver (`driver`: which bricks, computed and written atomically;
//! the per-brick maths in `precompute`), the reader (`reader`: `PofStore`, positioned reads a
//! chunk at a time) and the bound maths (`bound`: a brick's POF for one frame, crediting
//! pixels).

mod bound;
mod chunks;
mod driver;
mod files;
mod format;
pub mod poly;
pub mod precompute;
mod reader;
pub mod views;
mod weighting;

pub use bound::BrickBound;
pub use chunks::{PofCursor, CHUNK_CACHE_BYTES};
pub use driver::{
    nonempty_bricks, precompute, precompute_level, precompute_level_shared, AllHere, PofOptions,
    PofSummary, RecordShare, MAX_SUBDIV,
};
pub use files::{beside, classes_path, family_path, find, legacy_path, level_path};
pub use format::{Encoding, PofFileInfo};
pub use reader::PofStore;
pub use views::ViewGrid;
pub use weighting::PofWeighting;

/// How culling combines the bases' POFs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Combine {
    /// Σ kᵢ·min Dᵢ: conservative (the default).
    Bound,
    /// The paper's POF sets: min over i of Σⱼ kⱼ·Dⱼ at basis i's minimal ray. Aggressive.
    Sets,
}
