//! The store's own commands, one file each: `convert`, `pyramid`, `info`, `export`,
//! `verify`.

mod convert;
mod export;
mod info;
mod pyramid;
mod stale_temporaries;
mod verify;

pub use convert::{convert, parse_levels, print_levels_and_times, ConvertArgs};
pub use export::{export, ExportArgs};
pub use info::{info, InfoArgs};
pub use pyramid::{pyramid, PyramidArgs};
pub use verify::{verify, VerifyArgs};
