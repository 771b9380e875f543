//! Stages 2–4 under the exact oracle (`cull::exact`): its own driver, not a culler of the
//! streaming loop, because it is sequential by definition: each brick it keeps is paged in
//! and cast over the whole image before the next is tested.

use super::tiles::Tiles;
use super::{ms, Renderer};
use crate::cull::exact::{exact_cull, OracleImage};
use crate::error::Result;
use crate::frame::{CasterKind, FrameContext, FrameSettings};
use crate::stats::FrameStats;
use std::time::Instant;

impl Renderer {
    /// Culls and casts the frame `ctx` into `tiles` by the exact oracle at `s.threshold`:
    /// the bricks it keeps are the frame's visible ones, the rest count as culled by the image.
    pub(super) fn cast_exact(
        &self,
        ctx: &FrameContext,
        s: &FrameSettings,
        tiles: &mut Tiles,
        stats: &mut FrameStats,
    ) -> Result<()> {
        let mut oracle = Oracle {
            renderer: self,
            ctx,
            caster: s.caster,
            tiles,
            stats,
            taken: vec![0; self.pager.workers()],
        };
        let vis = exact_cull(ctx, s.threshold, &mut oracle)?;
        stats.visible_ids = vis.iter().map(|&b| ctx.bricks[b].id).collect();
        stats.bricks_cast = vis.len();
        stats.bricks_culled_feedback = ctx.bricks.len() - vis.len();
        Ok(())
    }
}

/// The exact oracle's image: the frame's tiles, each kept brick paged in and cast as the
/// oracle decides.
struct Oracle<'r, 'f> {
    renderer: &'r Renderer,
    ctx: &'f FrameContext<'f>,
    caster: CasterKind,
    tiles: &'f mut Tiles,
    stats: &'f mut FrameStats,
    taken: Vec<usize>,
}

impl OracleImage for Oracle<'_, '_> {
    fn transmittance(&self, i: usize, j: usize) -> f32 {
        self.tiles.acc(i, j).t
    }

    fn cast(&mut self, b: usize) -> Result<()> {
        let r = self.renderer;
        let t_io = Instant::now();
        let data = r.pager.page_in(&r.store, self.ctx, &[b], &mut self.taken)?;
        self.stats.ms_io += ms(t_io);
        let t_cast = Instant::now();
        let p = r.store.grid().padded();
        self.tiles
            .cast(self.ctx, &[b], &data, p, self.caster, self.stats);
        self.stats.ms_raycast += ms(t_cast);
        Ok(())
    }
}
