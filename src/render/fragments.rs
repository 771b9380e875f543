//! A frame of which this process casts only the bricks it owns, each into a fragment of its
//! own (`distributed`): stages 1 and 2 as every frame's (so every process computes the same
//! visible list without talking), culling by the POFs alone, then the owned visible bricks
//! paged in and cast one by one; and the recasts where a ray stops inside one.

use super::culling::{driver, Driver, Prepass};
use super::reuse::{Keyed, Ordered};
use super::tiles::cast_brick;
use super::{check_settings, ms, FirstStage, Renderer};
use crate::camera::Camera;
use crate::composite::PixelAcc;
use crate::distributed::fragment::{Fragment, Recast, Recasted};
use crate::distributed::split::Split;
use crate::error::{Error, Result};
use crate::frame::{FrameContext, FrameSettings};
use crate::stats::FrameStats;
use crate::stats::SampleCount;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::time::Instant;

/// One frame of a process that owns part of the bricks (`Renderer::owned_frame`).
pub struct OwnedFrame<'c> {
    ctx: FrameContext<'c>,
    /// The frame's visible bricks (indices into ctx.bricks), front to back: a fragment's
    /// `seq` is its place here.
    visible: Vec<usize>,
    /// The seqs of this process's own visible bricks.
    own: Vec<u32>,
    /// Bricks each worker has paged in this frame (`Pager::plan`), across `cast_owned` calls.
    taken: Vec<usize>,
    /// This process's figures: the frame's counts, and what it read and cast.
    pub stats: FrameStats,
    /// What the order stage leaves for the next frame (`Renderer::end_owned`).
    spare: super::reuse::FrameReuse,
    order_key: String,
    ordered: (usize, usize, usize),
    rays_key: String,
    table_key: String,
}

impl OwnedFrame<'_> {
    /// The frame's visible bricks, all processes' (each has a fragment).
    pub fn visible(&self) -> usize {
        self.visible.len()
    }

    /// How many of them this process owns.
    pub fn own(&self) -> usize {
        self.own.len()
    }

    /// Its own visible bricks' seqs, ascending.
    pub fn own_seqs(&self) -> &[u32] {
        &self.own
    }

    /// The footprint of visible brick `seq`.
    pub fn rect(&self, seq: u32) -> crate::camera::PixelRect {
        self.ctx.bricks[self.visible[seq as usize]].rect
    }

    /// Whether this process owns visible brick `seq`.
    pub fn owns(&self, seq: u32) -> bool {
        self.own.binary_search(&seq).is_ok()
    }
}

impl Renderer {
    /// Stages 1 and 2 of a frame of which process `part` of `split` casts its own bricks:
    /// the same order and, from the POFs alone, the same visible list on every process.
    /// Feedback culling, which needs the image composited so far, becomes POF culling
    /// (where POFs exist); the sequential oracle is refused.
    pub fn owned_frame<'c>(
        &self,
        camera: &'c Camera,
        k: &[f64],
        s: &FrameSettings,
        split: &Split,
        part: usize,
    ) -> Result<OwnedFrame<'c>> {
        let t_start = Instant::now();
        check_settings(s)?;
        let Driver::Streamed(mut culler) = driver(s.cull, self, s) else {
            return Err(Error::new(
                "--cull exact",
                "the oracle is sequential over the whole image: not across processes",
            ));
        };
        let bytes_before = self.store.bytes_read();
        let mut spare = self.spare.lock().unwrap().take().unwrap_or_default();
        let FirstStage {
            ctx,
            mut stats,
            counts,
            order_key,
            rays_key,
            table_key,
        } = self.first_stage(camera, k, s, &mut spare)?;
        stats.ms_order = ms(t_start);

        let t_cull = Instant::now();
        // The culler's pre-pass alone: its per-batch decisions would read an image that no
        // process holds whole.
        let visible = culler.prepass(&Prepass::new(self, &ctx, k, s))?;
        let mut own = Vec::new();
        for (seq, &b) in visible.iter().enumerate() {
            let pb = &ctx.bricks[b];
            if split.owner(&self.store, pb.level, pb.id)? as usize == part {
                own.push(seq as u32);
            }
        }
        stats.ms_cull = ms(t_cull);
        stats.bricks_offscreen = counts.1 - ctx.bricks.len() - counts.2;
        stats.bricks_culled_pof = ctx.bricks.len() - visible.len();
        stats.bricks_culled = stats.bricks_culled_pof;
        stats.bricks_visible = visible.len();
        stats.bytes_read = self.store.bytes_read() - bytes_before;
        stats.ms_total = ms(t_start);
        Ok(OwnedFrame {
            ctx,
            visible,
            own,
            taken: vec![0; self.pager.workers()],
            stats,
            spare,
            order_key,
            ordered: counts,
            rays_key,
            table_key,
        })
    }

    /// Stages 3 and 4 for the own visible bricks `seqs` (ascending): paged in through this
    /// process's caches in spans that fit them, each brick cast alone into its fragment
    /// (bricks in parallel), in visibility order.
    pub fn cast_owned(
        &self,
        f: &mut OwnedFrame,
        s: &FrameSettings,
        seqs: &[u32],
    ) -> Result<Vec<Fragment>> {
        let t_start = Instant::now();
        let bytes_before = self.store.bytes_read();
        if let Some(&q) = seqs.iter().find(|&&q| !f.owns(q)) {
            return Err(Error::new(
                "cast",
                format!("visible brick {q} is not this process's"),
            ));
        }
        let ctx = &f.ctx;
        let per_brick = super::paging::Pager::brick_cost(&self.store).max(1);
        let fits = (self.pager.budget() / per_brick).max(1);
        let p = self.store.grid().padded();
        let taken = &mut f.taken;
        let mut fragments = Vec::with_capacity(seqs.len());
        for span in seqs.chunks(fits) {
            let part: Vec<usize> = span.iter().map(|&q| f.visible[q as usize]).collect();
            let t_io = Instant::now();
            let data = self.pager.page_in(&self.store, ctx, &part, taken)?;
            f.stats.ms_io += ms(t_io);
            let t_cast = Instant::now();
            let cast: Vec<(Fragment, SampleCount)> = span
                .par_iter()
                .zip(part.par_iter().zip(&data))
                .with_max_len(1)
                .map(|(&seq, (&b, d))| {
                    let brick = &ctx.bricks[b];
                    let r = brick.rect;
                    let mut acc = vec![PixelAcc::default(); (r.x1 - r.x0) * (r.y1 - r.y0)];
                    let n = cast_brick(ctx, brick, d, p, s.caster, &mut acc);
                    (Fragment { seq, rect: r, acc }, n)
                })
                .collect();
            f.stats.ms_raycast += ms(t_cast);
            for ((frag, n), &b) in cast.into_iter().zip(&part) {
                f.stats.samples += n.taken;
                f.stats.samples_skipped += n.skipped;
                f.stats.worker_samples[ctx.bricks[b].worker as usize] += n.taken;
                fragments.push(frag);
            }
        }
        f.stats.bricks_cast += seqs.len();
        f.stats
            .visible_ids
            .extend(seqs.iter().map(|&q| ctx.bricks[f.visible[q as usize]].id));
        f.stats.bytes_read += self.store.bytes_read() - bytes_before;
        f.stats.cache_used_bytes = self.pager.used_bytes();
        f.stats.ms_total += ms(t_start);
        Ok(fragments)
    }

    /// Casts again the own bricks of `asks` for the pixels asked, each from colour 0 and the
    /// transmittance asked (every other pixel of the footprint stopped, so skipped): what
    /// the one-process frame composites of the brick there, ray termination included.
    pub fn recast(
        &self,
        f: &mut OwnedFrame,
        s: &FrameSettings,
        asks: &[Recast],
    ) -> Result<Vec<Recasted>> {
        let t_start = Instant::now();
        let bytes_before = self.store.bytes_read();
        let ctx = &f.ctx;
        let mut by_seq: BTreeMap<u32, Vec<Recast>> = BTreeMap::new();
        for a in asks {
            if a.seq as usize >= f.visible.len() {
                return Err(Error::new("recast", format!("no visible brick {}", a.seq)));
            }
            by_seq.entry(a.seq).or_default().push(*a);
        }
        let seqs: Vec<u32> = by_seq.keys().copied().collect();
        let part: Vec<usize> = seqs.iter().map(|&q| f.visible[q as usize]).collect();
        let p = self.store.grid().padded();
        let mut taken = vec![0usize; self.pager.workers()];
        let per_brick = super::paging::Pager::brick_cost(&self.store).max(1);
        let fits = (self.pager.budget() / per_brick).max(1);
        let mut out = Vec::with_capacity(asks.len());
        for (span, bricks) in seqs.chunks(fits).zip(part.chunks(fits)) {
            let t_io = Instant::now();
            let data = self.pager.page_in(&self.store, ctx, bricks, &mut taken)?;
            f.stats.ms_io += ms(t_io);
            let t_cast = Instant::now();
            let done: Vec<Result<Vec<Recasted>>> = span
                .par_iter()
                .zip(bricks.par_iter().zip(&data))
                .with_max_len(1)
                .map(|(seq, (&b, d))| {
                    let brick = &ctx.bricks[b];
                    let r = brick.rect;
                    let w = r.x1 - r.x0;
                    let stopped = PixelAcc {
                        rgb: [0.0; 3],
                        t: 0.0,
                    };
                    let mut acc = vec![stopped; w * (r.y1 - r.y0)];
                    let here = &by_seq[seq];
                    let at = |a: &Recast| -> Result<usize> {
                        let (x, y) = (a.x as usize, a.y as usize);
                        if !(r.x0..r.x1).contains(&x) || !(r.y0..r.y1).contains(&y) {
                            return Err(Error::new(
                                "recast",
                                format!("pixel ({x}, {y}) is outside brick {}", a.seq),
                            ));
                        }
                        Ok((y - r.y0) * w + (x - r.x0))
                    };
                    for a in here {
                        acc[at(a)?] = PixelAcc {
                            rgb: [0.0; 3],
                            t: a.t,
                        };
                    }
                    cast_brick(ctx, brick, d, p, s.caster, &mut acc);
                    here.iter()
                        .map(|a| {
                            Ok(Recasted {
                                ask: *a,
                                acc: acc[at(a)?],
                            })
                        })
                        .collect()
                })
                .collect();
            f.stats.ms_raycast += ms(t_cast);
            for d in done {
                out.extend(d?);
            }
        }
        f.stats.bytes_read += self.store.bytes_read() - bytes_before;
        f.stats.ms_total += ms(t_start);
        Ok(out)
    }

    /// Ends an owned frame: what its order stage, rays and table computed is kept for the
    /// next frame, as `render` keeps its own.
    pub fn end_owned(&self, f: OwnedFrame) {
        let OwnedFrame {
            ctx,
            mut spare,
            order_key,
            ordered: (total, kept, clipped),
            rays_key,
            table_key,
            ..
        } = f;
        let FrameContext {
            rays,
            table,
            bricks,
            ..
        } = ctx;
        spare.rays = Some(Keyed {
            key: rays_key,
            value: rays,
        });
        spare.table = Some(Keyed {
            key: table_key,
            value: table,
        });
        spare.order = Some(Keyed {
            key: order_key,
            value: Ordered {
                bricks,
                total,
                kept,
                clipped,
            },
        });
        *self.spare.lock().unwrap() = Some(spare);
    }
}
