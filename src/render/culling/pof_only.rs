//! POF culling (`--cull pof`, the paper's): the candidates are what the POFs alone keep,
//! before a voxel is read; then early ray termination, as `termination`.

use super::termination::termination_round;
use super::{Culler, Prepass, Round, Schedule, Verdict};
use crate::error::{Error, Result};
use crate::setting::Setting;
use crate::task::Task;
use pofvol_bricks::Wording;

/// Culling by the POFs alone.
pub(crate) struct PofOnly;

impl Culler for PofOnly {
    fn prepass(&mut self, pre: &Prepass) -> Result<Vec<usize>> {
        match pre.bounds()? {
            Some(bounds) => Ok(pre.pof_cull(&bounds)),
            None => Err(Error::setting_value(
                Setting::Cull,
                "pof",
                Wording::from("no POFs for this store and TF: run ")
                    .term(Task::PofsAgain)
                    .text(" first"),
            )),
        }
    }

    fn schedule(&self) -> Schedule {
        Schedule::CacheSpans
    }

    fn round(&mut self, round: Round) -> Vec<Verdict> {
        termination_round(round)
    }
}
