//! `pofvol render`.

use super::util::{check_output, parse_size, threads, write_json};
use crate::camera::{Camera, Projection};
use crate::cli::RenderArgs;
use crate::cull::Combine;
use crate::error::{Error, Result};
use crate::pof::{self, PofStore};
use crate::raycast::reference::{render_reference, DenseVolume, REFERENCE_STEP};
use crate::render::{CasterKind, CullMode, FrameSettings, Renderer};
use crate::tf::TfFamily;
use pofvol_bricks::Store;
use std::sync::Arc;

/// Everything a render needs, validated from the flags.
pub(crate) struct Scene {
    pub renderer: Renderer,
    pub tf: TfFamily,
    pub k: Vec<f64>,
    pub settings: FrameSettings,
    pub camera: Camera,
}

/// Opens store, TF and POFs and checks every flag of `a`.
pub(crate) fn open_scene(a: &RenderArgs) -> Result<Scene> {
    let store = Arc::new(Store::open(&a.store)?);
    let tf = TfFamily::load(&a.tf)?;
    let k = match &a.k {
        Some(s) => tf.parse_weights(s)?,
        None => tf.weights.clone(),
    };
    let (w, h) = parse_size("--size", &a.size)?;
    let projection = match a.fov {
        Some(fov) => Projection::Perspective { fov },
        None => Projection::Ortho,
    };
    let n = threads(a.threads)?;
    if a.cache_mb == 0 {
        return Err(Error::new("--cache-mb", "must be at least 1"));
    }
    let pof_path = a.pof.clone().unwrap_or_else(|| pof::default_path(&a.store));
    let pofs = if pof_path.exists() {
        match PofStore::open(&pof_path, &store, &tf) {
            Ok(p) => Some(p),
            // Explicitly asked-for POFs must be right; the default file may just be stale.
            Err(e) if a.pof.is_some() || a.cull.as_deref() == Some("pof") => return Err(e),
            Err(_) => None,
        }
    } else if a.pof.is_some() {
        return Err(Error::new(pof_path.display(), "POF file does not exist"));
    } else {
        None
    };
    let cull = match a.cull.as_deref() {
        None | Some("feedback") => CullMode::Feedback,
        Some("none") => CullMode::None,
        Some("pof") => CullMode::Pof,
        Some("exact") => CullMode::Exact,
        Some(o) => {
            return Err(Error::new(
                "--cull",
                format!("'{o}' is not feedback, pof, exact or none"),
            ))
        }
    };
    if cull == CullMode::Pof && pofs.is_none() {
        return Err(Error::new(
            "--cull pof",
            format!(
                "no POFs at {}: run `pofvol pof {} --tf {}` first",
                pof_path.display(),
                a.store.display(),
                a.tf.display()
            ),
        ));
    }
    let combine = match a.pof_combine.as_str() {
        "bound" => Combine::Bound,
        "sets" => Combine::Sets,
        o => {
            return Err(Error::new(
                "--pof-combine",
                format!("'{o}' is not bound or sets"),
            ))
        }
    };
    if combine == Combine::Sets && !pofs.as_ref().is_some_and(|p| p.has_sets()) {
        return Err(Error::new(
            "--pof-combine sets",
            "the POFs were computed without --sets",
        ));
    }
    let caster = match a.caster.as_str() {
        "simd" => CasterKind::Simd,
        "scalar" => CasterKind::Scalar,
        o => {
            return Err(Error::new(
                "--caster",
                format!("'{o}' is not simd or scalar"),
            ))
        }
    };
    let curve = a.curve.parse().map_err(|e| Error::new("--curve", e))?;
    let step = a
        .step
        .unwrap_or(if a.reference { REFERENCE_STEP } else { 0.5 });
    if !(step > 0.0 && step.is_finite() && step <= 1e4) {
        return Err(Error::new(
            "--step",
            format!("{step} is not a positive number"),
        ));
    }
    if !(a.threshold > 0.0 && a.threshold < 1.0) {
        return Err(Error::new(
            "--threshold",
            format!("{} is not in (0, 1)", a.threshold),
        ));
    }
    if a.prefetch == 0 {
        return Err(Error::new("--prefetch", "must be at least 1"));
    }
    let cache = (a.cache_mb as usize).saturating_mul(1 << 20);
    let renderer = Renderer::new(store, &tf, pofs, cache, n, curve);
    let camera = Camera::new(a.theta, a.phi, projection, renderer.extent(), w, h)?;
    Ok(Scene {
        renderer,
        tf,
        k,
        settings: FrameSettings {
            step,
            cull,
            threshold: a.threshold,
            combine,
            caster,
            shade: a.shade,
            prefetch: a.prefetch,
        },
        camera,
    })
}

/// `pofvol render`.
pub fn render(a: RenderArgs) -> Result<()> {
    check_output("-o", &a.output)?;
    if let Some(f) = &a.float {
        check_output("--float", f)?;
    }
    if let Some(s) = &a.stats {
        check_output("--stats", s)?;
    }
    let scene = open_scene(&a)?;
    let n = scene.renderer.caches_len();
    let (image, stats_json) = super::util::in_pool(n, || -> Result<_> {
        if a.reference {
            let t = std::time::Instant::now();
            let vol = DenseVolume::load(scene.renderer.store(), &scene.tf, &scene.k)?;
            let img = render_reference(
                &vol,
                &scene.tf,
                &scene.k,
                &scene.camera,
                scene.renderer.spacing(),
                scene.settings.step,
                scene.settings.shade,
            );
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let v = serde_json::json!({"reference": true, "step": scene.settings.step, "ms_total": ms, "ms_first": ms, "threads": n});
            return Ok((img, v));
        }
        let before = scene.renderer.cache_counters();
        let (img, mut stats) = scene
            .renderer
            .render(&scene.camera, &scene.k, &scene.settings)?;
        let after = scene.renderer.cache_counters();
        stats.cache_hits = after.hits - before.hits;
        stats.cache_misses = after.misses - before.misses;
        stats.finish();
        let first = stats.ms_total;
        let mut times = Vec::new();
        for _ in 0..a.frames {
            let (_, s) = scene
                .renderer
                .render(&scene.camera, &scene.k, &scene.settings)?;
            times.push(s.ms_total);
        }
        let mut v = serde_json::to_value(&stats).expect("stats serialise");
        v["ms_first"] = first.into();
        v["cull"] = format!("{:?}", scene.settings.cull).to_lowercase().into();
        v["step"] = scene.settings.step.into();
        v["caster"] = format!("{:?}", scene.settings.caster).to_lowercase().into();
        if !times.is_empty() {
            times.sort_by(f64::total_cmp);
            v["frames"] = times.len().into();
            v["ms_median"] = times[times.len() / 2].into();
            v["ms_min"] = times[0].into();
            v["ms_max"] = times[times.len() - 1].into();
        }
        Ok((img, v))
    })??;
    if image
        .pixels
        .iter()
        .any(|p| p.iter().any(|c| !c.is_finite()))
    {
        return Err(Error::new(
            a.store.display(),
            "the image has non-finite pixels (a numerical fault; not written)",
        ));
    }
    image.write_png(&a.output)?;
    if let Some(f) = &a.float {
        image.write_pfm(f)?;
    }
    if let Some(s) = &a.stats {
        write_json(s, &stats_json)?;
    }
    Ok(())
}
