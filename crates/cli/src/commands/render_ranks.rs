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
use pofvol::pof;
use pofvol::scene::{RenderSettings, Scene};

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
    let frame = in_pool(n, || scene.render_ranks(t, &split, frames))?.map_err(cluster::settled)?;
    cluster::rounds_done();
    let Some(image) = frame.image() else {
        return Ok(());
    };
    let mut v = frame.to_json();
    summary::describe(&mut v, settings, &scene);
    frame.cull.add_to(&mut v);
    write_outputs(&scene.finish(image.clone()), &v, settings, out, started)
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
