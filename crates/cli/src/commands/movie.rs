//! `pofvol render --orbit N | --path PATH.json`: every frame of a camera path rendered in
//! one process (one scene, one warm cache), written to a [`FrameSink`], with a progress bar
//! on a terminal and one stats line per frame.

use super::frame_sink::FrameSink;
use super::output_guard::Kind;
use super::render::RenderArgs;
use super::util::{in_pool, progress_bar};
use pofvol::camera::{Camera, Projection};
use pofvol::camera_path::{parse_frame_range, CameraPath};
use pofvol::distributed::split::Split;
use pofvol::error::{Error, Result};
use pofvol::orientation::place_camera;
use pofvol::scene::Scene;
use pofvol::sort_last_frame::{render_sort_last, CullAcross};

/// Renders the run `a.orbit` or `a.path` names.
pub fn movie(a: RenderArgs) -> Result<()> {
    if a.reference {
        return Err(Error::new(
            "--reference",
            "renders one frame: not with --orbit or --path",
        ));
    }
    if a.frames > 0 {
        return Err(Error::new(
            "--frames",
            "times one view: not with --orbit or --path",
        ));
    }
    if a.float.is_some() {
        return Err(Error::new(
            "--float",
            "one image: not with --orbit or --path",
        ));
    }
    // A named view fixes the direction every frame would take; a background needs the
    // frame writers to composite (they write the image over black).
    if a.scene.view.is_some() {
        return Err(Error::new(
            "--view",
            "fixes the direction: not with --orbit or --path (give --theta/--phi and --up)",
        ));
    }
    if a.background.is_some() {
        return Err(Error::new(
            "--background",
            "not yet with --orbit or --path (frames are written over black)",
        ));
    }
    let settings = a.settings()?;
    let mut path = match (&a.path, a.orbit) {
        (Some(p), _) => CameraPath::load(p)?,
        (None, Some(n)) => CameraPath::orbit(a.scene.theta(), a.scene.phi(), n)?,
        (None, None) => unreachable!("movie runs only with --orbit or --path"),
    };
    if let Some(fps) = a.fps {
        if !(fps > 0.0 && fps.is_finite()) {
            return Err(Error::new(
                "--fps",
                format!("{fps} is not a positive number"),
            ));
        }
        path.fps = fps;
    }
    let range = parse_frame_range(a.frame_range.as_deref(), path.views.len())?;
    let pof = a.pof_path();
    let name = a.output.to_string_lossy();
    let ext = a
        .output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let plan = a.plan(&pof);
    // A %d pattern names many files, each written as a PNG; one file has a kind (any other
    // name is refused by the frame sink, with the choices).
    let plan = match ext.as_deref() {
        _ if name.contains('%') => plan,
        Some("mp4") => plan.output("-o", &a.output, Kind::Mp4),
        Some("png" | "apng") => plan.output("-o", &a.output, Kind::Png),
        _ => plan,
    };
    plan.output_opt("--stats", a.stats.as_deref(), Kind::Json)
        .check()?;
    // Under mpirun every rank renders its bricks of each frame and rank 0 writes the movie
    // (and says the warnings).
    let ranks = crate::cluster::transport();
    let scene: Scene = match ranks {
        Some(t) => super::render_ranks::open_everywhere(t, &settings)?,
        None => {
            let scene = settings.open()?;
            crate::setting_flags::print_warnings(&scene.warnings);
            scene
        }
    };
    let split = ranks.map(|t| Split::new(scene.renderer.store(), t.size(), settings.curve));
    let processes = ranks.map_or(1, |t| t.size());
    let cull = CullAcross::new(scene.settings.cull, processes, scene.renderer.has_pofs());
    for (i, v) in path.views.iter().enumerate() {
        if let Some(k) = &v.k {
            scene.tf.check_weights(k).map_err(|m| {
                Error::new(
                    a.path.as_ref().expect("k only in path files").display(),
                    format!("frame {i}: {m}"),
                )
            })?;
        }
    }
    let mut sink = match crate::cluster::is_root() {
        true => Some(FrameSink::open(
            &a.output,
            range.len(),
            settings.size,
            path.fps,
        )?),
        false => None,
    };
    let bar = progress_bar(range.len() as u64, "frames");
    let (w, h) = (scene.camera.width, scene.camera.height);
    let extent = scene.renderer.extent();
    let spacing = scene.renderer.store().header().spacing;
    let n = scene.renderer.caches_len();
    let t_run = std::time::Instant::now();
    let run = in_pool(n, || -> Result<Vec<String>> {
        let mut lines = Vec::new();
        for i in range.clone() {
            let v = &path.views[i];
            let projection = match v.fov {
                Some(fov) => Projection::Perspective { fov },
                None => settings.projection,
            };
            let camera = Camera::new(v.theta, v.phi, projection, extent, w, h)?;
            let camera = place_camera(
                camera,
                &settings.store,
                spacing,
                None,
                settings.up,
                v.zoom.unwrap_or(settings.zoom),
            )?;
            let k = v.k.as_ref().unwrap_or(&scene.k);
            let (image, stats, mut line) = match (ranks, &split) {
                (Some(t), Some(split)) => {
                    let f =
                        render_sort_last(&scene.renderer, t, split, &camera, k, &scene.settings)
                            .map_err(crate::cluster::settled)?;
                    let line = serde_json::Value::Object(f.rank_fields(t.size()));
                    (f.image, f.stats, line)
                }
                _ => {
                    let (image, stats) = scene.renderer.render(&camera, k, &scene.settings)?;
                    (
                        Some(image),
                        stats,
                        serde_json::Value::Object(Default::default()),
                    )
                }
            };
            // Only rank 0 (or the one process) has the image, and writes.
            let (Some(image), Some(sink)) = (image, sink.as_mut()) else {
                continue;
            };
            if !image.all_finite() {
                return Err(Error::new(
                    settings.store.display(),
                    format!("frame {i}: the image has non-finite pixels (not written)"),
                ));
            }
            sink.push(i, &scene.finish(image))?;
            let fields = std::mem::take(&mut line);
            let mut line = serde_json::to_value(&stats).expect("stats serialise");
            if let serde_json::Value::Object(extra) = fields {
                for (key, value) in extra {
                    line[key] = value;
                }
            }
            line["frame"] = i.into();
            line["theta"] = v.theta.into();
            line["phi"] = v.phi.into();
            line["k"] = k.clone().into();
            cull.add_to(&mut line);
            line["step"] = scene.settings.step.into();
            line["caster"] = scene.settings.caster.name().into();
            lines.push(serde_json::to_string(&line).expect("JSON values serialise"));
            bar.inc(1);
        }
        Ok(lines)
    })?;
    let lines = match run {
        Ok(lines) => lines,
        Err(e) => {
            if let Some(sink) = sink {
                sink.abort();
            }
            return Err(e);
        }
    };
    crate::cluster::rounds_done();
    let Some(sink) = sink else {
        return Ok(());
    };
    sink.finish()?;
    bar.finish_and_clear();
    let secs = t_run.elapsed().as_secs_f64();
    use std::io::IsTerminal;
    if a.summary || (!a.quiet && std::io::stderr().is_terminal()) {
        eprintln!(
            "{} frames in {secs:.2} s ({:.2} frames/s) → {}",
            lines.len(),
            lines.len() as f64 / secs.max(1e-9),
            a.output.display()
        );
    }
    if let Some(s) = &a.stats {
        pofvol_bricks::atomic::write_atomic(s, |w| {
            lines.iter().try_for_each(|l| writeln!(w, "{l}"))
        })?;
    }
    Ok(())
}
