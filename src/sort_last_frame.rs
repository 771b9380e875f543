//! One frame rendered by several processes, sort-last (`distributed`): each casts its own
//! visible bricks into fragments; process 0 composites them in visibility order, asks the
//! owners to cast again where a ray stops inside a fragment, and gathers every process's
//! figures. Every exchange is a `distributed::exchange::round`, so a fault on any process
//! ends the frame on all of them with that process's error.

use crate::camera::Camera;
use crate::distributed::exchange::{round, RoundError, Transport};
use crate::distributed::fragment::{
    decode_fragments, decode_recasted, decode_recasts, encode_fragments, encode_recasted,
    encode_recasts, Fragment, Recast,
};
use crate::distributed::sort_last::SortLast;
use crate::distributed::split::Split;
use crate::error::{Error, Result};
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

/// Renders one frame over the processes of `t`, process `t.rank()` owning its bricks of
/// `split`.
pub fn render_sort_last(
    r: &Renderer,
    t: &dyn Transport,
    split: &Split,
    camera: &Camera,
    k: &[f64],
    s: &FrameSettings,
) -> std::result::Result<SortLastFrame, RoundError> {
    let t_start = Instant::now();
    let rank = t.rank();
    let mut me = RankFigures {
        rank,
        ..RankFigures::default()
    };
    let cache_before = r.cache_counters();
    let mut frame: Option<OwnedFrame> = None;
    let mine = (|| -> Result<Vec<u8>> {
        let mut f = r.owned_frame(camera, k, s, split, rank)?;
        let fragments = r.cast_owned(&mut f, s)?;
        let mut b = Vec::new();
        encode_fragments(&fragments, &mut b);
        frame = Some(f);
        Ok(b)
    })();
    me.fragment_bytes = mine.as_ref().map_or(0, |b| b.len() as u64);
    // Process 0's compositing state, built from the first round's fragments.
    let mut image: Option<(SortLast, Vec<Fragment>)> = None;
    let mut ms_composite = 0.0;
    let visible = frame.as_ref().map_or(0, OwnedFrame::visible);
    let (w, h) = (camera.width, camera.height);
    let t_round = Instant::now();
    let mut asks = round(t, mine, |all| {
        let t = Instant::now();
        let mut slots: Vec<Option<Fragment>> = vec![None; visible];
        for (from, b) in all.iter().enumerate() {
            for f in decode_fragments(b, &format!("rank {from}"))? {
                let Some(slot) = slots.get_mut(f.seq as usize) else {
                    return Err(Error::new(
                        format!("rank {from}"),
                        "a fragment beyond the visible list",
                    ));
                };
                if slot.is_some() {
                    return Err(Error::new(
                        format!("rank {from}"),
                        format!("brick {} cast twice", f.seq),
                    ));
                }
                *slot = Some(f);
            }
        }
        let fragments = slots
            .into_iter()
            .enumerate()
            .map(|(q, f)| {
                f.ok_or_else(|| {
                    Error::msg(format!(
                        "no process cast visible brick {q}: the processes' visible lists differ"
                    ))
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let mut sl = SortLast::new(w, h);
        let asks = sl.pass(&fragments.iter().collect::<Vec<_>>());
        image = Some((sl, fragments));
        ms_composite += ms(t);
        Ok(encode_recasts(&asks))
    })?;
    let mut recast_rounds = 0;
    loop {
        let all_asks =
            decode_recasts(&asks, "rank 0").map_err(|error| RoundError { rank: 0, error })?;
        if all_asks.is_empty() {
            break;
        }
        recast_rounds += 1;
        let mine = (|| -> Result<Vec<u8>> {
            let f = frame.as_mut().expect("a frame once the first round passed");
            let own: Vec<Recast> = all_asks.iter().filter(|a| f.owns(a.seq)).copied().collect();
            me.recast_pixels += own.len() as u64;
            Ok(encode_recasted(&r.recast(f, s, &own)?))
        })();
        asks = round(t, mine, |all| {
            let t = Instant::now();
            let (sl, fragments) = image.as_mut().expect("built in the first round");
            for (from, b) in all.iter().enumerate() {
                sl.resolve(&decode_recasted(b, &format!("rank {from}"))?);
            }
            let asks = sl.pass(&fragments.iter().collect::<Vec<_>>());
            ms_composite += ms(t);
            Ok(encode_recasts(&asks))
        })?;
    }
    let mut f = frame.expect("a frame once the first round passed");
    me.ms_composite = ms(t_round);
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
    let image = image.map(|(sl, _)| {
        let t = Instant::now();
        let img = sl.image();
        ms_composite += ms(t);
        img
    });
    if rank == 0 {
        stats.bricks_cast = ranks.iter().map(|x| x.0.bricks_cast).sum();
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
    Ok(SortLastFrame {
        image,
        stats,
        ranks: ranks.into_iter().map(|x| x.0).collect(),
        recast_rounds,
    })
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
