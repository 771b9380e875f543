//! The settings of making a store that a user chooses (`SourceOverrides`, `ConvertOptions`),
//! by name: an error says which one is at fault, and a front end says it in its own terms
//! (the binary as its flag), so the store knows no command line.

use std::fmt;

/// A setting of reading a source volume or writing a store.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StoreSetting {
    /// `SourceOverrides::dims`.
    Dims,
    /// `SourceOverrides::dtype`.
    Dtype,
    /// `SourceOverrides::t`: the time point.
    TimePoint,
    /// `SourceOverrides::c`: the channel.
    Channel,
    /// `SourceOverrides::series`: the DICOM series.
    Series,
    /// The pyramid's levels (`Levels`).
    Levels,
    /// `ConvertOptions::brick`: the brick edge.
    BrickEdge,
    /// `ConvertOptions::level`: the zstd level.
    ZstdLevel,
    /// `ConvertOptions::apron`: the ghost voxels around each brick.
    Apron,
    /// `ConvertOptions::non_finite`: what becomes of NaN and ±inf voxels.
    NonFinite,
}

impl StoreSetting {
    /// The setting's own name (the field's), as the library says it.
    pub fn name(self) -> &'static str {
        match self {
            StoreSetting::Dims => "dims",
            StoreSetting::Dtype => "dtype",
            StoreSetting::TimePoint => "time point",
            StoreSetting::Channel => "channel",
            StoreSetting::Series => "series",
            StoreSetting::Levels => "levels",
            StoreSetting::BrickEdge => "brick edge",
            StoreSetting::ZstdLevel => "zstd level",
            StoreSetting::Apron => "apron",
            StoreSetting::NonFinite => "non-finite handling",
        }
    }
}

impl fmt::Display for StoreSetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
