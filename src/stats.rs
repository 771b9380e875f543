//! A frame's statistics, as `--stats` writes them (the contract's fields and a few more).

use serde::Serialize;

/// Counters and timings of one frame.
#[derive(Clone, Debug, Default, Serialize)]
pub struct FrameStats {
    /// Bricks in the store.
    pub bricks_total: usize,
    /// Bricks with zero extinction under the frame's weights (never read).
    pub bricks_empty: usize,
    /// Non-empty bricks on screen that the frame read and cast (= `bricks_cast`); with
    /// `bricks_empty`, `bricks_offscreen` and `bricks_culled` it adds up to `bricks_total`.
    pub bricks_visible: usize,
    /// Bricks whose voxels the frame sampled, from cache or store.
    pub bricks_cast: usize,
    /// Non-empty bricks on screen never read, whatever the cause: `bricks_culled_pof` +
    /// `bricks_culled_feedback` + `bricks_terminated`.
    pub bricks_culled: usize,
    /// Culled by the POFs alone (`pof`, and `feedback`'s first pass where POFs exist).
    pub bricks_culled_pof: usize,
    /// Culled against the real image so far (plus pending POF bounds) by `feedback`; for
    /// `exact`, every brick the oracle culls.
    pub bricks_culled_feedback: usize,
    /// Skipped because every pixel of their footprint had already stopped (early
    /// termination across bricks at transmittance 1/256: exact, never read).
    pub bricks_terminated: usize,
    /// Non-empty bricks outside the image.
    pub bricks_offscreen: usize,
    /// Non-empty bricks wholly outside the clip box (`--clip`): never culled nor read.
    pub bricks_clipped: usize,
    /// Payload bytes read from the store file during this frame, and from the classified
    /// levels' file.
    pub bytes_read: u64,
    /// Decoded bricks served from the caches.
    pub cache_hits: u64,
    /// Bricks read and decoded.
    pub cache_misses: u64,
    /// Decoded bytes the caches hold after the frame.
    pub cache_used_bytes: u64,
    /// Samples taken: positions whose voxels were read and classified (early-terminated
    /// rays take none after they stop). Not counted: `samples_skipped`.
    pub samples: u64,
    /// Samples skipped: positions a ray owned and passed while still going that lie in
    /// macro cells this frame's TF makes transparent, so that they are never read (each is
    /// an exact no-op). `samples + samples_skipped` is every owned sample passed.
    pub samples_skipped: u64,
    /// Wall time of the frame.
    pub ms_total: f64,
    /// The frame's set-up: empty-brick skip, visibility order, placement, pixel rays, the
    /// frame's table (the first frame of a process also pages in the store's index).
    pub ms_order: f64,
    /// Culling (POFs only for `pof`; for `exact`, the oracle's bookkeeping).
    pub ms_cull: f64,
    /// Reading and decoding bricks: the time at least one reader was busy (readers run
    /// beside the casters, so a cold frame's `ms_total` can be less than
    /// `ms_io + ms_raycast`).
    pub ms_io: f64,
    /// Time the casters waited for the readers (the part of `ms_io` not hidden).
    pub ms_io_wait: f64,
    /// Casting.
    pub ms_raycast: f64,
    /// Assembling the final image from the tiles.
    pub ms_composite: f64,
    /// Worker threads.
    pub threads: usize,
    /// Samples in the bricks each worker owns (static Hilbert-curve assignment).
    pub worker_samples: Vec<u64>,
    /// max / mean of `worker_samples` (1 = perfect balance).
    pub imbalance: f64,
    /// Bricks of the frame's level-of-detail cut placed on screen (non-empty), per level:
    /// index l counts level l's (one entry per level of the store).
    pub level_bricks: Vec<usize>,
    /// The level drawn: the forced level; with `--lod auto`, the finest level drawn.
    pub level: usize,
    /// Of the bricks placed on screen, those drawn through the classified levels (the
    /// footprint's per-basis means of extinction and colour) rather than their value means.
    pub bricks_classified: usize,
    /// With `--lod auto`: the largest estimated image error of the bricks drawn above level 0
    /// (`lod::estimate`, what `--lod-tolerance` bounds): the largest change to a ray's
    /// opacity or colour one drawn voxel can make; 0 where every brick is drawn at level 0,
    /// and with a forced level.
    pub lod_error: f64,
    /// Ids of the bricks read and cast, in visibility order (not written to the stats file).
    #[serde(skip)]
    pub visible_ids: Vec<u32>,
}

impl FrameStats {
    /// Zeroed stats for a store of `bricks` bricks and `threads` workers.
    pub fn new(bricks: usize, threads: usize) -> FrameStats {
        FrameStats {
            bricks_total: bricks,
            threads,
            worker_samples: vec![0; threads],
            ..FrameStats::default()
        }
    }

    /// Fills `level_bricks` and `level` from the levels of the bricks placed, for a store of
    /// `levels` levels; `forced` is the level a frame was told to draw (`Lod::Level`), which
    /// `level` reports as it is, and `None` for an automatic cut (`level`: the finest drawn).
    pub fn count_levels(
        &mut self,
        levels: usize,
        placed: impl Iterator<Item = u8>,
        forced: Option<usize>,
    ) {
        self.level_bricks = vec![0; levels.max(1)];
        for l in placed {
            self.level_bricks[l as usize] += 1;
        }
        self.level = match forced {
            Some(n) => n,
            None => self.level_bricks.iter().position(|&n| n > 0).unwrap_or(0),
        };
    }

    /// Fills `imbalance` from `worker_samples`.
    pub fn finish(&mut self) {
        let n = self.worker_samples.len().max(1) as f64;
        let mean = self.worker_samples.iter().sum::<u64>() as f64 / n;
        let max = self.worker_samples.iter().copied().max().unwrap_or(0) as f64;
        self.imbalance = if mean > 0.0 { max / mean } else { 1.0 };
    }
}

/// What a caster did with the samples it owned (`FrameStats::samples`,
/// `FrameStats::samples_skipped`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SampleCount {
    /// Read and classified.
    pub taken: u64,
    /// Passed unread in transparent macro cells.
    pub skipped: u64,
}

impl std::ops::AddAssign for SampleCount {
    fn add_assign(&mut self, o: SampleCount) {
        self.taken += o.taken;
        self.skipped += o.skipped;
    }
}
