//! A scene's frame rendered by several processes sort-last (`sort_last_frame`), and warm
//! frames after it, with its stats complete: what a front end calls under mpirun, as it
//! calls `Scene::render_frame` in one process, so none builds or finishes stats itself.

use crate::distributed::exchange::{RoundError, Transport};
use crate::distributed::split::Split;
use crate::image::Image;
use crate::scene::Scene;
use crate::scene_frame::{add_warm_fields, Stage};
use crate::sort_last_frame::{render_sort_last, CullAcross, SortLastFrame};

/// The stages a sort-last frame's `warm_stages` report: each process times its paging
/// whole in `ms_io` (its wait inside), so there is no `ms_io_wait`.
const SORT_LAST_STAGES: &[Stage] = &[
    ("ms_order", |s| s.ms_order),
    ("ms_cull", |s| s.ms_cull),
    ("ms_io", |s| s.ms_io),
    ("ms_raycast", |s| s.ms_raycast),
    ("ms_composite", |s| s.ms_composite),
];

/// A scene's sort-last frame on one process, and the warm frames rendered after it.
pub struct RanksFrame {
    /// The first frame (its image and figures on process 0 only).
    pub first: SortLastFrame,
    /// The warm frames.
    pub warm: Vec<SortLastFrame>,
    /// The processes that rendered it.
    pub ranks: usize,
    /// The culling the scene asked for, and the one the processes ran.
    pub cull: CullAcross,
}

impl Scene {
    /// Renders the scene's frame over the processes of `t`, each owning its bricks of
    /// `split`, and `warm_frames` more after it. Every process calls it; run it inside the
    /// thread pool the frames should use.
    pub fn render_ranks(
        &self,
        t: &dyn Transport,
        split: &Split,
        warm_frames: usize,
    ) -> std::result::Result<RanksFrame, RoundError> {
        let frame = || {
            render_sort_last(
                &self.renderer,
                t,
                split,
                &self.camera,
                &self.k,
                &self.settings,
            )
        };
        let first = frame()?;
        let warm = (0..warm_frames)
            .map(|_| frame())
            .collect::<Result<_, _>>()?;
        Ok(RanksFrame {
            first,
            warm,
            ranks: t.size(),
            cull: CullAcross::new(self.settings.cull, t.size(), self.renderer.has_pofs()),
        })
    }
}

impl RanksFrame {
    /// The image, on process 0 only (at the rays' size: `Scene::finish` filters it).
    pub fn image(&self) -> Option<&Image> {
        self.first.image.as_ref()
    }

    /// The frame's stats as the contract's JSON (`render --stats` under mpirun), process
    /// 0's: the first frame's figures and its processes' (`SortLastFrame::rank_fields`);
    /// with warm frames their count, times, each stage's median, bytes read per frame and
    /// the last one's processes' figures. What the stats describe goes after (the
    /// front end's), and then the culling that ran (`self.cull.add_to`), which may be
    /// another than the one asked for.
    pub fn to_json(&self) -> serde_json::Value {
        let stats = &self.first.stats;
        let mut v = serde_json::to_value(stats).expect("stats serialise");
        v["ms_first"] = stats.ms_total.into();
        for (key, value) in self.first.rank_fields(self.ranks) {
            v[key] = value;
        }
        let warm: Vec<_> = self.warm.iter().map(|f| &f.stats).collect();
        add_warm_fields(&mut v, &warm, SORT_LAST_STAGES);
        if let Some(last) = self.warm.last() {
            v["warm_bytes_read"] = warm.iter().map(|s| s.bytes_read).collect::<Vec<_>>().into();
            v["warm_rank_stats"] = serde_json::to_value(&last.ranks).expect("figures serialise");
        }
        v
    }
}
