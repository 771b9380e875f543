//! The culling interface of a streamed frame (in the manner of pbrt-v4's interfaces: the
//! trait here, one implementation per file below it). A culler has two parts:
//!
//! - a **pre-pass** (`Culler::prepass`): which placed bricks stay candidates, decided
//!   before a voxel is read (the POFs, `cull::pof`); the rest count as culled by POFs;
//! - a **per-batch decision** (`Culler::round`): the frame's one streaming loop
//!   (`render::streaming`) cuts the candidates into batches (`Schedule`) and, round by
//!   round, has the culler cast the batches in hand and decide later ones; each decided
//!   brick gets a `Fate`, which the loop counts by cause.
//!
//! Implementations: `termination` (early ray termination alone: `--cull none`),
//! `pof_only` (POFs, then termination: `pof`), `feedback` (POFs where they exist, then
//! the image composited so far: `feedback`). The exact oracle is not a culler but a driver of
//! its own (`render::oracle`): it casts brick by brick, in order, over the whole image.
//! `driver` is the one place a `CullMode` becomes one of these. A new mode is a file here
//! implementing `Culler`, a `CullMode` variant and its arm in `driver`; the loop does not
//! change (`plugged_in` shows it with a culler written in a test).

pub(crate) mod feedback;
#[cfg(test)]
mod plugged_in;
pub(crate) mod pof_only;
pub(crate) mod termination;

use super::rounds::Step;
use super::tiles::{CastBatch, Tiles};
use super::Renderer;
use crate::error::Result;
use crate::frame::{CullMode, FrameContext, FrameSettings};
use crate::pof::BrickBound;
use crate::stats::FrameStats;

/// A frame's culling, run by the streaming loop (`Renderer::stream`).
pub(crate) trait Culler {
    /// Stage 2: the candidates, indices into `pre.ctx.bricks` in visibility order, chosen
    /// before any voxel is read.
    fn prepass(&mut self, pre: &Prepass) -> Result<Vec<usize>>;

    /// How the loop cuts the candidates into batches and how many it casts per round.
    fn schedule(&self) -> Schedule;

    /// One round of the loop: does `round.steps` in order (casting `round.casts[i]` into
    /// `round.tiles`, deciding `round.decides[i]`), counting samples and times into
    /// `round.stats`; returns one verdict per decided batch, in order. A batch n is decided
    /// once batch n − 2 is cast (`rounds::Plan`).
    fn round(&mut self, round: Round) -> Vec<Verdict>;

    /// The frame is over: what the culler keeps for the next frame goes back.
    fn finish(&mut self) {}
}

/// A culler borrowed: what a test hands the loop and inspects afterwards.
impl<C: Culler + ?Sized> Culler for &mut C {
    fn prepass(&mut self, pre: &Prepass) -> Result<Vec<usize>> {
        (**self).prepass(pre)
    }

    fn schedule(&self) -> Schedule {
        (**self).schedule()
    }

    fn round(&mut self, round: Round) -> Vec<Verdict> {
        (**self).round(round)
    }

    fn finish(&mut self) {
        (**self).finish()
    }
}

/// How the streaming loop batches a frame's candidates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Schedule {
    /// For decisions that read only which pixels have stopped (exact, whatever the batches):
    /// the spans that fit the caches (`Pager::spans`; a warm frame is one batch cast over all
    /// tiles at once), one batch cast per round.
    CacheSpans,
    /// For decisions that read the image composited so far: `prefetch` candidates a batch
    /// whatever the caches hold, so that what is culled is the same on every frame and for
    /// every thread count; a round casts the next batch too when its bricks are in hand.
    FixedBatches,
}

/// What happened to one decided brick: the cause the loop counts it under.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fate {
    /// Read and cast.
    Kept,
    /// Every pixel it covers had stopped (early ray termination): `bricks_terminated`.
    Terminated,
    /// Culled by the decision (the image so far, for feedback): `bricks_culled_feedback`.
    Culled,
}

/// A decided batch: the fate of each brick, in the batch's order.
pub(crate) struct Verdict(pub Vec<Fate>);

/// What a pre-pass reads: the frame's placed bricks and the renderer's POFs.
pub(crate) struct Prepass<'a, 'c> {
    /// The frame.
    pub ctx: &'a FrameContext<'c>,
    renderer: &'a Renderer,
    k: &'a [f64],
    settings: &'a FrameSettings,
}

impl<'a, 'c> Prepass<'a, 'c> {
    /// The pre-pass of a frame of `renderer` with weights `k`.
    pub(crate) fn new(
        renderer: &'a Renderer,
        ctx: &'a FrameContext<'c>,
        k: &'a [f64],
        settings: &'a FrameSettings,
    ) -> Self {
        Prepass {
            ctx,
            renderer,
            k,
            settings,
        }
    }

    /// Every placed brick, in order.
    pub(crate) fn everything(&self) -> Vec<usize> {
        (0..self.ctx.bricks.len()).collect()
    }

    /// Every placed brick's POF bound (`cull::pof::brick_bounds`, computed once a frame for
    /// POF culling and feedback's pending credits alike), or None where no level has POFs.
    pub(crate) fn bounds(&self) -> Result<Option<Vec<BrickBound>>> {
        let r = self.renderer;
        if !r.has_pofs() {
            return Ok(None);
        }
        let s = self.settings;
        let w = crate::pof::PofWeighting {
            k: self.k,
            combine: s.combine,
        };
        crate::cull::pof::brick_bounds(self.ctx, &r.pofs, w, &r.spacing).map(Some)
    }

    /// The bricks POF culling keeps with `bounds` (`bounds`'s), in order.
    pub(crate) fn pof_cull(&self, bounds: &[BrickBound]) -> Vec<usize> {
        let r = self.renderer;
        crate::cull::pof::pof_cull(self.ctx, bounds, self.settings.threshold, &r.spacing)
    }
}

/// One round of the streaming loop, handed to the culler (`Culler::round`).
pub(crate) struct Round<'r, 'c> {
    /// The frame.
    pub ctx: &'r FrameContext<'c>,
    /// The image so far.
    pub tiles: &'r mut Tiles,
    /// The batches to cast, in order, ready (`Tiles::prepare`).
    pub casts: &'r [CastBatch<'r>],
    /// The batches to decide, in order: (batch number, its bricks as indices into
    /// ctx.bricks).
    pub decides: &'r [(usize, &'r [usize])],
    /// The order of the casts and decisions (`rounds::Plan::steps`).
    pub steps: &'r [Step],
    /// The frame's stats: samples and times.
    pub stats: &'r mut FrameStats,
}

/// How a frame runs its stages 2–4.
pub(crate) enum Driver<'r> {
    /// The streaming loop over a culler (`Renderer::stream`).
    Streamed(Box<dyn Culler + 'r>),
    /// The exact oracle (`render::oracle`), sequential over the whole image.
    Oracle,
}

/// The driver of a frame of `renderer` under `mode` at `settings`: the one place a
/// `CullMode` chooses its culler.
pub(crate) fn driver<'r>(
    mode: CullMode,
    renderer: &'r Renderer,
    settings: &FrameSettings,
) -> Driver<'r> {
    match mode {
        CullMode::None => Driver::Streamed(Box::new(termination::TerminationOnly)),
        CullMode::Pof => Driver::Streamed(Box::new(pof_only::PofOnly)),
        CullMode::Feedback => Driver::Streamed(Box::new(feedback::Feedback::new(
            &renderer.spare_feedback,
            settings.threshold,
            renderer.spacing,
        ))),
        CullMode::Exact => Driver::Oracle,
    }
}
