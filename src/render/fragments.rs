//! A frame of which this process casts only the bricks it owns, each into a fragment of its
//! own (`distributed`): stages 1 and 2 as every frame's (so every process computes the same
//! visible list without talking), culling by the POFs alone, then the owned visible bricks
//! paged in and cast one by one; and the recasts where a ray stops inside one.

use super::culling::{driver, Driver, Prepass};
use super::reuse::{Keyed, Ordered};
use super::tiles::cast_run;
use super::{ms, FirstStage, Renderer};
use crate::camera::Camera;
use crate::camera::PixelRect;
use crate::composite::PixelAcc;
use crate::distributed::fragment::{Fragment, Recast, Recasted};
use crate::distributed::split::Split;
use crate::error::{Error, Result};
use crate::frame::{FrameContext, FrameSettings};
use crate::setting::Setting;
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
    /// The members of each fragment this process cast, by its seq (for the recasts).
    groups: BTreeMap<u32, Vec<u32>>,
    /// This process's figures: the frame's counts, and what it read and cast.
    pub stats: FrameStats,
    /// What the order stage leaves for the next frame (`Renderer::end_owned`).
    spare: super::reuse::FrameReuse,
    order_key: String,
    ordered: (usize, usize, usize, f64),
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
        s.check()?;
        let Driver::Streamed(mut culler) = driver(s.cull, self, s) else {
            return Err(Error::setting_value(
                Setting::Cull,
                "exact",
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
            groups: BTreeMap::new(),
            stats,
            spare,
            order_key,
            ordered: counts,
            rays_key,
            table_key,
        })
    }

    /// Stages 3 and 4 for the own visible bricks `seqs` (ascending): paged in through this
    /// process's caches in spans that fit them, cast in groups (`groups`), each group into its
    /// fragment (groups in parallel, and bands of rows within one), in visibility order.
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
        let rect_of = |q: u32| ctx.bricks[f.visible[q as usize]].rect;
        let mut fragments = Vec::with_capacity(seqs.len());
        for span in seqs.chunks(fits) {
            let part: Vec<usize> = span.iter().map(|&q| f.visible[q as usize]).collect();
            let t_io = Instant::now();
            let data = self.pager.page_in(&self.store, ctx, &part, taken)?;
            f.stats.ms_io += ms(t_io);
            let t_cast = Instant::now();
            let cast: Vec<(Fragment, SampleCount, usize)> = groups(span, rect_of)
                .into_par_iter()
                .with_max_len(1)
                .map(|(group, rect)| {
                    let bricks: Vec<_> = group
                        .iter()
                        .map(|&i| (&ctx.bricks[part[i]], &data[i]))
                        .collect();
                    let mut acc = vec![PixelAcc::default(); rect.area()];
                    let n = cast_run(ctx, &bricks, p, s.caster, &mut acc, rect);
                    let frag = Fragment {
                        seq: span[group[0]],
                        members: group.iter().map(|&i| span[i]).collect(),
                        rect,
                        acc,
                    };
                    (frag, n, part[group[0]])
                })
                .collect();
            f.stats.ms_raycast += ms(t_cast);
            for (frag, n, b) in cast {
                f.groups.insert(frag.seq, frag.members.clone());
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

    /// Casts again the own fragments of `asks` for the pixels asked, each from colour 0 and
    /// the transmittance asked (every other pixel of the footprint stopped, so skipped): what
    /// the one-process frame composites of those bricks there, ray termination included.
    pub fn recast(
        &self,
        f: &mut OwnedFrame,
        s: &FrameSettings,
        asks: &[Recast],
    ) -> Result<Vec<Recasted>> {
        let t_start = Instant::now();
        let bytes_before = self.store.bytes_read();
        let ctx = &f.ctx;
        let mut by_group: BTreeMap<u32, Vec<Recast>> = BTreeMap::new();
        for a in asks {
            if !f.groups.contains_key(&a.seq) {
                return Err(Error::new(
                    "recast",
                    format!("no fragment {} of this process's", a.seq),
                ));
            }
            by_group.entry(a.seq).or_default().push(*a);
        }
        let p = self.store.grid().padded();
        let mut taken = vec![0usize; self.pager.workers()];
        let per_brick = super::paging::Pager::brick_cost(&self.store).max(1);
        let fits = (self.pager.budget() / per_brick).max(1);
        // Fragments in sets whose bricks fit the caches together (a fragment fits: it came
        // from a span that did).
        let mut sets: Vec<Vec<u32>> = vec![Vec::new()];
        let mut in_set = 0;
        for &q in by_group.keys() {
            let n = f.groups[&q].len();
            if in_set + n > fits && in_set > 0 {
                sets.push(Vec::new());
                in_set = 0;
            }
            sets.last_mut().expect("a set").push(q);
            in_set += n;
        }
        let mut out = Vec::with_capacity(asks.len());
        for set in sets.iter().filter(|g| !g.is_empty()) {
            let part: Vec<usize> = set
                .iter()
                .flat_map(|q| f.groups[q].iter().map(|&m| f.visible[m as usize]))
                .collect();
            let t_io = Instant::now();
            let data = self.pager.page_in(&self.store, ctx, &part, &mut taken)?;
            f.stats.ms_io += ms(t_io);
            let t_cast = Instant::now();
            let starts: Vec<usize> = set
                .iter()
                .scan(0, |at, q| {
                    let s = *at;
                    *at += f.groups[q].len();
                    Some(s)
                })
                .collect();
            let groups = &f.groups;
            let done: Vec<Result<Vec<Recasted>>> = set
                .par_iter()
                .zip(&starts)
                .with_max_len(1)
                .map(|(&q0, &at)| {
                    let n = groups[&q0].len();
                    let bricks: Vec<_> = (at..at + n)
                        .map(|i| (&ctx.bricks[part[i]], &data[i]))
                        .collect();
                    let r = bricks
                        .iter()
                        .map(|(b, _)| b.rect)
                        .reduce(|a, b| a.union(&b))
                        .expect("a run has a brick");
                    let w = r.x1 - r.x0;
                    let stopped = PixelAcc {
                        rgb: [0.0; 3],
                        t: 0.0,
                    };
                    let mut acc = vec![stopped; r.area()];
                    let here = &by_group[&q0];
                    let at = |a: &Recast| -> Result<usize> {
                        let (x, y) = (a.x as usize, a.y as usize);
                        if !(r.x0..r.x1).contains(&x) || !(r.y0..r.y1).contains(&y) {
                            return Err(Error::new(
                                "recast",
                                format!("pixel ({x}, {y}) is outside fragment {q0}"),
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
                    cast_run(ctx, &bricks, p, s.caster, &mut acc, r);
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
            ordered: (total, kept, clipped, lod_error),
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
                lod_error,
            },
        });
        *self.spare.lock().unwrap() = Some(spare);
    }
}

/// The groups of `seqs` (a span of one process's visible bricks, ascending) cast into one
/// fragment each, greedily in visibility order. A fragment is composited at its first
/// brick's place, so a brick may join the open group only if no brick between the group's
/// first and it that is not this span's (another process's, or skipped) overlaps it on
/// screen: where one does, it lies in front of the brick on some ray, and the brick starts
/// a group of its own. A group also grows only while the union of its footprints stays no
/// larger than their areas summed, so a fragment never holds more pixels than its bricks'
/// own fragments would (measured: without this the fragments' bytes grew 2-7x). Within a
/// group, a ray stops (early termination) as in one process. Each group as indices into
/// `seqs` (ascending), with the union of its footprints.
fn groups(seqs: &[u32], rect_of: impl Fn(u32) -> PixelRect) -> Vec<(Vec<usize>, PixelRect)> {
    let mut out: Vec<(Vec<usize>, PixelRect)> = Vec::new();
    // Footprints of the bricks between the open group's first and the next of `seqs`.
    let mut between: Vec<PixelRect> = Vec::new();
    // The open group's footprints' areas, summed.
    let mut areas = 0;
    for (i, &q) in seqs.iter().enumerate() {
        let r = rect_of(q);
        if let Some((group, rect)) = out.last_mut() {
            between.extend((seqs[i - 1] + 1..q).map(&rect_of));
            let union = rect.union(&r);
            if union.area() <= areas + r.area() && between.iter().all(|b| b.intersect(&r).is_none())
            {
                group.push(i);
                *rect = union;
                areas += r.area();
                continue;
            }
        }
        out.push((vec![i], r));
        between.clear();
        areas = r.area();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_brick_joins_its_group_unless_a_brick_between_lies_over_it() {
        let r = |x0, x1| PixelRect {
            x0,
            y0: 0,
            x1,
            y1: 4,
        };
        // Own: 3, 4, 6, 8, 9, 11, 12. Not own: 5 (over 0..4), 7 (3..5), 10 (20..22).
        let rects = |q: u32| match q {
            3 => r(0, 4),
            4 => r(2, 6),
            5 => r(0, 4),
            6 => r(5, 9),
            7 => r(3, 5),
            8 => r(0, 4),
            9 => r(3, 6),
            10 => r(20, 22),
            11 => r(21, 24),
            12 => r(40, 44),
            _ => unreachable!("brick {q}"),
        };
        let got = groups(&[3, 4, 6, 8, 9, 11, 12], rects);
        let members: Vec<_> = got.iter().map(|(g, _)| g.clone()).collect();
        // 4 and 6 join 3 (5 lies beside 6); 5 lies over 8: a new group, which 9 joins (7,
        // over 9, lies before that group's first); 10 lies over 11: another; 12 lies far
        // off (the union would outgrow the footprints): another.
        assert_eq!(members, vec![vec![0, 1, 2], vec![3, 4], vec![5], vec![6]]);
        assert_eq!(got[0].1, r(0, 9));
        assert_eq!(got[1].1, r(0, 6));
        assert!(groups(&[], rects).is_empty());
    }
}
