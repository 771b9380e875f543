//! A brick's macro-cell masks under one frame's table, as its sampler reads them.

/// A brick's macro-cell masks under one frame's table: `Sampler::occupied` and
/// `Sampler::entry_occupied`.
#[derive(Clone, Debug, Default)]
pub(crate) struct CellMasks {
    pub occupied: Vec<i32>,
    pub entry: Vec<i32>,
}
