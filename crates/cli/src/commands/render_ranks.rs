//! `mpirun -np N pofvol render …`: a frame (and `--frames` warm ones) rendered by the MPI
//! ranks sort-last (`pofvol::sort_last_frame`), with the flags of one process; rank 0
//! writes every output, no other rank writes a file.

use super::render::{write_outputs, Outputs};
use super::summary;
use super::util::in_pool;
use crate::cluster;
use pofvol::distributed::exchange::{round, Transport};
use pofvol::distributed::identity::{check_same, identity};
use pofvol::distributed::split::Split;
use pofvol::error::{Error, Result};
use pofvol::frame::CullMode;
use pofvol::pof;
use pofvol::scene::{RenderSettings, Scene};
use pofvol::sort_last_frame::{render_sort_last, SortLastFrame};
use serde_json::json;

/// Renders `settings` over the ranks of `t` (and `frames` more warm frames) to `out`.
pub fn render_ranks(
    t: &(dyn Transport + Sync),
    settings: &RenderSettings,
    frames: usize,
    out: &Outputs,
    started: std::time::Instant,
) -> Result<()> {
    let scene = open_everywhere(t, settings)?;
    if cluster::is_root() {
        crate::setting_flags::print_warnings(&scene.warnings);
    }
    let split = Split::new(scene.renderer.store(), t.size(), settings.curve);
    let n = scene.renderer.caches_len();
    let frame = || {
        render_sort_last(
            &scene.renderer,
            t,
            &split,
            &scene.camera,
            &scene.k,
            &scene.settings,
        )
        .map_err(cluster::settled)
    };
    let (first, warm) = in_pool(n, || -> Result<(SortLastFrame, Vec<SortLastFrame>)> {
        let first = frame()?;
        let warm = (0..frames).map(|_| frame()).collect::<Result<Vec<_>>>()?;
        Ok((first, warm))
    })??;
    cluster::rounds_done();
    let Some(image) = first.image.as_ref() else {
        return Ok(());
    };
    let mut stats = first.stats.clone();
    stats.finish();
    let mut v = serde_json::to_value(&stats).expect("stats serialise");
    v["ms_first"] = stats.ms_total.into();
    add_rank_fields(&mut v, &first, t.size());
    if !warm.is_empty() {
        let median = |stage: fn(&SortLastFrame) -> f64| {
            let mut m: Vec<f64> = warm.iter().map(stage).collect();
            m.sort_by(f64::total_cmp);
            m[m.len() / 2]
        };
        let times: Vec<f64> = warm.iter().map(|f| f.stats.ms_total).collect();
        v["frames"] = warm.len().into();
        v["ms_median"] = median(|f| f.stats.ms_total).into();
        v["ms_min"] = times.iter().copied().fold(f64::INFINITY, f64::min).into();
        v["ms_max"] = times.iter().copied().fold(0.0, f64::max).into();
        v["warm_stages"] = json!({
            "ms_order": median(|f| f.stats.ms_order),
            "ms_cull": median(|f| f.stats.ms_cull),
            "ms_io": median(|f| f.stats.ms_io),
            "ms_raycast": median(|f| f.stats.ms_raycast),
            "ms_composite": median(|f| f.stats.ms_composite),
        });
        v["warm_bytes_read"] = warm
            .iter()
            .map(|f| f.stats.bytes_read)
            .collect::<Vec<_>>()
            .into();
        v["warm_rank_stats"] = serde_json::to_value(&warm.last().expect("warm frames").ranks)
            .expect("figures serialise");
    }
    summary::describe(&mut v, settings, &scene);
    note_cull(&mut v, &scene, t.size());
    write_outputs(&scene.finish(image.clone()), &v, settings, out, started)
}

/// The frame's fields of a sort-last frame: `ranks`, `rank_stats`, `recast_rounds`.
pub fn add_rank_fields(v: &mut serde_json::Value, f: &SortLastFrame, ranks: usize) {
    v["ranks"] = ranks.into();
    v["rank_stats"] = serde_json::to_value(&f.ranks).expect("figures serialise");
    v["recast_rounds"] = f.recast_rounds.into();
    v["recast_pixels"] = f.ranks.iter().map(|r| r.recast_pixels).sum::<u64>().into();
    v["fragment_bytes"] = f.ranks.iter().map(|r| r.fragment_bytes).sum::<u64>().into();
}

/// Across ranks, feedback culling is POF culling (no rank sees the image so far): the
/// stats say which culling ran. One rank renders as one process, feedback included.
pub fn note_cull(v: &mut serde_json::Value, scene: &Scene, ranks: usize) {
    if ranks > 1 && scene.settings.cull == CullMode::Feedback {
        v["cull_requested"] = "feedback".into();
        v["cull"] = if scene.renderer.has_pofs() {
            "pof"
        } else {
            "none"
        }
        .into();
    }
}

/// Opens the scene on every rank, and checks in one round that all opened it (a rank that
/// cannot ends the job naming itself) and that all see the same store and POFs.
pub fn open_everywhere(t: &dyn Transport, settings: &RenderSettings) -> Result<Scene> {
    if settings.reference {
        return Err(Error::new(
            "--reference",
            "renders in one process: not under mpirun",
        ));
    }
    let scene = settings.open();
    let mine = scene
        .as_ref()
        .map_err(|e| Error::msg(crate::setting_flags::line(e.message())))
        .map(|s| {
            let store = s.renderer.store();
            let base = s
                .pof_path
                .clone()
                .unwrap_or_else(|| pof::legacy_path(&settings.store));
            let pofs: Vec<u64> = (0..store.levels())
                .map(|l| {
                    std::fs::metadata(pof::level_path(&base, l)).map_or(0, |m| m.len())
                        * u64::from(s.renderer.has_pofs())
                })
                .collect();
            identity(store, &pofs)
        });
    round(t, mine, |all| {
        check_same(&all, &settings.store)?;
        Ok(Vec::new())
    })
    .map_err(cluster::settled)?;
    Ok(scene.expect("every rank opened the scene"))
}
