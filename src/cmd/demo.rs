use crate::cli::DemoArgs;
use crate::error::Result;
/// `pofvol demo`.
pub fn demo(_a: DemoArgs) -> Result<()> {
    Err(crate::error::Error::msg("demo: WIP"))
}
