//! One frame rendered by several processes, sort-last (`distributed`): each casts its own
//! visible bricks into fragments; process 0 composites them in visibility order, asks the
//! owners to cast again where a ray stops inside a fragment, and gathers every process's
//! figures. Every exchange is a `distributed::exchange::round`, so a fault on any process
//! ends the frame on all of them with that process's error.

use crate::camera::Camera;
use crate::distributed::exchange::{round, RoundError, Transport};
use crate::distributed::fragment::{
    decode_fragments, decode_recasted, decode_recasts, encode_fragments, encode_recasted,
    encode_recasts, Fragment, Recast, ASK_BYTES,
};
use crate::distributed::sort_last::SortLast;
use crate::distributed::split::Split;
use crate::error::{Error, Result};
use crate::frame::CullMode;
use crate::image::Image;
use crate::render::{FrameSettings, OwnedFrame, Renderer};
use crate::stats::FrameStats;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// What one process did in a frame (the stats' `rank_stats`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RankFigures {
    /// The process.
    pub rank: usize,
    /// Its own visible bricks, cast into fragments.
    pub bricks_cast: usize,
    /// Bytes it read from the store.
    pub bytes_read: u64,
    /// Its bricks paged in from cache or store (decoding included).
    pub ms_io: f64,
    /// Casting its fragments and recasts.
    pub ms_cast: f64,
    /// Its time in the exchanges: sending, waiting and (process 0) compositing.
    pub ms_composite: f64,
    /// Samples it took.
    pub samples: u64,
    /// Fragments it sent (one per run of its own bricks consecutive in visibility order).
    pub fragments: u64,
    /// Bytes of fragments it sent.
    pub fragment_bytes: u64,
    /// Pixels it cast again where a ray stopped inside one of its fragments.
    pub recast_pixels: u64,
}

/// A sort-last frame's result on one process.
pub struct SortLastFrame {
    /// The image: on process 0 only.
    pub image: Option<Image>,
    /// This process's frame stats; on process 0, the frame's: counts of the whole frame,
    /// `bricks_cast`, `samples`, `bytes_read`, cache counts summed over the processes,
    /// `worker_samples` one entry per process, `ms_composite` process 0's compositing.
    pub stats: FrameStats,
    /// Every process's figures (process 0 only; empty elsewhere).
    pub ranks: Vec<RankFigures>,
    /// Rounds of recasts the frame took (process 0).
    pub recast_rounds: usize,
}

impl SortLastFrame {
    /// The fields a sort-last frame over `ranks` processes adds to its stats: `ranks`,
    /// `rank_stats` (every process's figures), `recast_rounds`, and the recast pixels and
    /// fragment bytes summed over the processes.
    pub fn rank_fields(&self, ranks: usize) -> serde_json::Map<String, serde_json::Value> {
        let mut v = serde_json::Map::new();
        v.insert("ranks".into(), ranks.into());
        v.insert(
            "rank_stats".into(),
            serde_json::to_value(&self.ranks).expect("figures serialise"),
        );
        v.insert("recast_rounds".into(), self.recast_rounds.into());
        let sum = |f: fn(&RankFigures) -> u64| self.ranks.iter().map(f).sum::<u64>();
        v.insert("recast_pixels".into(), sum(|r| r.recast_pixels).into());
        v.insert("fragment_bytes".into(), sum(|r| r.fragment_bytes).into());
        v
    }
}

/// The culling a frame over several processes runs for the one asked for: across
/// processes feedback culling is POF culling (no process sees the image composited so far;
/// `Renderer::owned_frame`), or none without POFs. One process renders as one, feedback
/// included.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CullAcross {
    /// The culling asked for.
    pub asked: CullMode,
    /// The culling that runs.
    pub ran: CullMode,
}

impl CullAcross {
    /// The culling `ranks` processes run for `asked`, on a renderer with or without POFs.
    pub fn new(asked: CullMode, ranks: usize, has_pofs: bool) -> CullAcross {
        let ran = match asked {
            CullMode::Feedback if ranks > 1 && has_pofs => CullMode::Pof,
            CullMode::Feedback if ranks > 1 => CullMode::None,
            other => other,
        };
        CullAcross { asked, ran }
    }

    /// Its fields of a frame's stats: `cull`, the culling that ran (in place where the
    /// stats name the one asked for), and where that is not the one asked for,
    /// `cull_requested`.
    pub fn add_to(&self, v: &mut serde_json::Value) {
        v["cull"] = self.ran.name().into();
        if self.ran != self.asked {
            v["cull_requested"] = self.asked.name().into();
        }
    }
}

/// Renders one frame over the processes of `t`, process `t.rank()` owning its bricks of
/// `split`. One process renders the one-process frame (`Renderer::render`). The stats are
/// complete (`FrameStats::finish`: the imbalance across the processes).
///
/// The visible list goes in batches of `prefetch` bricks per process. Each batch's
/// fragments are composited (and its recasts resolved) before the next is cast, and process
/// 0's reply to the last round of a batch says which bricks of the next batch lie where
/// every pixel has stopped: those are skipped by their owners, unread, as one process skips
/// them (exact: they could add nothing). The price is a round trip per batch.
pub fn render_sort_last(
    r: &Renderer,
    t: &dyn Transport,
    split: &Split,
    camera: &Camera,
    k: &[f64],
    s: &FrameSettings,
) -> std::result::Result<SortLastFrame, RoundError> {
    if t.size() == 1 {
        return alone(r, camera, k, s).map_err(|error| RoundError { rank: 0, error });
    }
    let t_start = Instant::now();
    let rank = t.rank();
    let mut me = RankFigures {
        rank,
        ..RankFigures::default()
    };
    let cache_before = r.cache_counters();
    let mut frame = r.owned_frame(camera, k, s, split, rank);
    let visible = frame.as_ref().map_or(0, OwnedFrame::visible);
    let batch = (s.prefetch.max(1) * t.size()).max(1);
    let batches = visible.div_ceil(batch).max(1);
    let (w, h) = (camera.width, camera.height);
    // Process 0's image being composited.
    let mut image = (rank == 0).then(|| SortLast::new(w, h));
    let mut ms_composite = 0.0;
    let mut recast_rounds = 0;
    let mut terminated = 0usize;
    let t_rounds = Instant::now();
    let mut ms_casting = 0.0;
    // Which bricks of the current batch every pixel under them had stopped for (process
    // 0's verdict after the batch before).
    let mut skip: Vec<bool> = Vec::new();
    for b in 0..batches {
        let seqs = (b * batch) as u32..((b + 1) * batch).min(visible) as u32;
        let t_cast = Instant::now();
        let mine = match frame.as_mut() {
            Err(e) => Err(Error::msg(e.to_string())),
            Ok(f) => {
                let own: Vec<u32> = f
                    .own_seqs()
                    .iter()
                    .copied()
                    .filter(|q| {
                        seqs.contains(q)
                            && !skip
                                .get((q - seqs.start) as usize)
                                .copied()
                                .unwrap_or(false)
                    })
                    .collect();
                r.cast_owned(f, s, &own).map(|fragments| {
                    me.fragments += fragments.len() as u64;
                    let mut bytes = Vec::new();
                    encode_fragments(&fragments, &mut bytes);
                    bytes
                })
            }
        };
        ms_casting += ms(t_cast);
        me.fragment_bytes += mine.as_ref().map_or(0, |b| b.len() as u64);
        let mut fragments: Vec<Fragment> = Vec::new();
        let expected: Vec<u32> = seqs
            .clone()
            .filter(|q| {
                !skip
                    .get((q - seqs.start) as usize)
                    .copied()
                    .unwrap_or(false)
            })
            .collect();
        let mut reply = round(t, mine, |all| {
            let t = Instant::now();
            let mut got: Vec<Fragment> = Vec::with_capacity(expected.len());
            for (from, bytes) in all.iter().enumerate() {
                got.extend(decode_fragments(bytes, &format!("rank {from}"))?);
            }
            got.sort_unstable_by_key(|f| f.seq);
            let mut members: Vec<u32> = got.iter().flat_map(|f| f.members.clone()).collect();
            members.sort_unstable();
            if members != expected {
                return Err(Error::msg(
                    "the fragments are not the batch's bricks: the processes' visible lists differ",
                ));
            }
            fragments = got;
            let sl = image.as_mut().expect("process 0 composites");
            let asks = sl.pass(&fragments.iter().collect::<Vec<_>>());
            ms_composite += ms(t);
            Ok(next_reply(sl, &asks, &frame, seqs.end, batch, visible))
        })?;
        loop {
            let (asks, verdict) =
                decode_reply(&reply).map_err(|error| RoundError { rank: 0, error })?;
            if asks.is_empty() {
                skip = verdict;
                break;
            }
            recast_rounds += 1;
            let t_cast = Instant::now();
            let mine = match frame.as_mut() {
                Err(e) => Err(Error::msg(e.to_string())),
                Ok(f) => {
                    let own: Vec<Recast> = asks.iter().filter(|a| f.owns(a.seq)).copied().collect();
                    me.recast_pixels += own.len() as u64;
                    r.recast(f, s, &own).map(|done| encode_recasted(&done))
                }
            };
            ms_casting += ms(t_cast);
            reply = round(t, mine, |all| {
                let t = Instant::now();
                let sl = image.as_mut().expect("process 0 composites");
                for (from, b) in all.iter().enumerate() {
                    sl.resolve(&decode_recasted(b, &format!("rank {from}"))?);
                }
                let asks = sl.pass(&fragments.iter().collect::<Vec<_>>());
                ms_composite += ms(t);
                Ok(next_reply(sl, &asks, &frame, seqs.end, batch, visible))
            })?;
        }
        terminated += skip.iter().filter(|&&x| x).count();
    }
    let mut f = frame.map_err(|error| RoundError { rank, error })?;
    me.ms_composite = ms(t_rounds) - ms_casting;
    let cache_after = r.cache_counters();
    f.stats.cache_hits = cache_after.hits - cache_before.hits;
    f.stats.cache_misses = cache_after.misses - cache_before.misses;
    me.bricks_cast = f.stats.bricks_cast;
    me.bytes_read = f.stats.bytes_read;
    me.ms_io = f.stats.ms_io;
    me.ms_cast = f.stats.ms_raycast;
    me.samples = f.stats.samples;
    let mine = serde_json::to_vec(&(&me, f.stats.cache_hits, f.stats.cache_misses))
        .map_err(|e| Error::msg(e.to_string()));
    let mut ranks = Vec::new();
    let mut stats = f.stats.clone();
    round(t, mine, |all| {
        for (from, b) in all.iter().enumerate() {
            let (fig, hits, misses): (RankFigures, u64, u64) =
                serde_json::from_slice(b).map_err(|e| {
                    Error::new(format!("rank {from}"), format!("malformed figures: {e}"))
                })?;
            ranks.push((fig, hits, misses));
        }
        Ok(Vec::new())
    })?;
    r.end_owned(f);
    let image = image.map(|sl| {
        let t = Instant::now();
        let img = sl.image();
        ms_composite += ms(t);
        img
    });
    if rank == 0 {
        stats.bricks_cast = ranks.iter().map(|x| x.0.bricks_cast).sum();
        stats.bricks_terminated = terminated;
        stats.bricks_visible = stats.bricks_cast;
        stats.bricks_culled = stats.bricks_culled_pof + terminated;
        stats.samples = ranks.iter().map(|x| x.0.samples).sum();
        stats.bytes_read = ranks.iter().map(|x| x.0.bytes_read).sum();
        stats.cache_hits = ranks.iter().map(|x| x.1).sum();
        stats.cache_misses = ranks.iter().map(|x| x.2).sum();
        stats.worker_samples = ranks.iter().map(|x| x.0.samples).collect();
        stats.ms_io = ranks.iter().map(|x| x.0.ms_io).fold(0.0, f64::max);
        stats.ms_raycast = ranks.iter().map(|x| x.0.ms_cast).fold(0.0, f64::max);
        stats.ms_composite = ms_composite;
    }
    stats.ms_total = ms(t_start);
    stats.finish();
    Ok(SortLastFrame {
        image,
        stats,
        ranks: ranks.into_iter().map(|x| x.0).collect(),
        recast_rounds,
    })
}

/// The frame of a job of one process: the one-process frame itself (its culling, feedback
/// included, and its termination across bricks), with that process's figures.
fn alone(r: &Renderer, camera: &Camera, k: &[f64], s: &FrameSettings) -> Result<SortLastFrame> {
    let (image, stats) = r.render(camera, k, s)?;
    let me = RankFigures {
        rank: 0,
        bricks_cast: stats.bricks_cast,
        bytes_read: stats.bytes_read,
        ms_io: stats.ms_io,
        ms_cast: stats.ms_raycast,
        ms_composite: stats.ms_composite,
        samples: stats.samples,
        fragments: 0,
        fragment_bytes: 0,
        recast_pixels: 0,
    };
    Ok(SortLastFrame {
        image: Some(image),
        stats,
        ranks: vec![me],
        recast_rounds: 0,
    })
}

/// Process 0's reply to a batch's round: the pixels to recast, or (none left) which bricks
/// of the next batch, `next..next + batch`, lie where every pixel has stopped.
fn next_reply(
    sl: &SortLast,
    asks: &[Recast],
    frame: &Result<OwnedFrame>,
    next: u32,
    batch: usize,
    visible: usize,
) -> Vec<u8> {
    let mut out = (asks.len() as u64).to_le_bytes().to_vec();
    out.extend(encode_recasts(asks));
    if asks.is_empty() {
        if let Ok(f) = frame {
            let end = (next as usize + batch).min(visible) as u32;
            out.extend((next..end).map(|q| u8::from(sl.all_done(f.rect(q)))));
        }
    }
    out
}

/// Reads `next_reply`'s bytes: the asks, and the next batch's skips.
fn decode_reply(b: &[u8]) -> Result<(Vec<Recast>, Vec<bool>)> {
    let bad = || Error::msg("malformed reply of process 0");
    let n = u64::from_le_bytes(b.get(..8).ok_or_else(bad)?.try_into().unwrap()) as usize;
    let asks_end = n
        .checked_mul(ASK_BYTES)
        .and_then(|x| x.checked_add(8))
        .ok_or_else(bad)?;
    let asks = decode_recasts(b.get(8..asks_end).ok_or_else(bad)?, "rank 0")?;
    Ok((asks, b[asks_end..].iter().map(|&x| x != 0).collect()))
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
