use crate::cli::SweepArgs;
use crate::error::Result;
/// `pofvol sweep`.
pub fn sweep(_a: SweepArgs) -> Result<()> {
    Err(crate::error::Error::msg("sweep: WIP"))
}
