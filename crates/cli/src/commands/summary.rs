//! What a render tells its user: the output format chosen by `-o`'s extension, the
//! `--background`, the fields that record what a frame's stats describe (view, size, TF,
//! weights, threshold, cull mode, POF file, step), and the one-line summary on a terminal.

use pofvol::error::{Error, Result};
use pofvol::scene::{RenderSettings, Scene};
use serde_json::Value;
use std::path::Path;

/// The image formats `-o` writes, chosen by extension (case-insensitive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// `.png`: 8-bit RGB over the background, or RGBA when the background is not opaque.
    Png,
    /// `.pfm`: the linear premultiplied float RGB.
    Pfm,
}

impl ImageFormat {
    /// The format of `path`; an unknown or missing extension is an error (never a PNG
    /// under a `.jpg` name).
    pub fn of(flag: &str, path: &Path) -> Result<ImageFormat> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("png") => Ok(ImageFormat::Png),
            Some("pfm") => Ok(ImageFormat::Pfm),
            other => Err(Error::new(
                path.display(),
                format!(
                    "{flag}: {} is not an image format pofvol writes (use .png or .pfm)",
                    other.map_or("no extension".to_string(), |e| format!("'.{e}'"))
                ),
            )),
        }
    }
}

/// `--background R G B [A]`: each in [0, 1]; A defaults to 1 (opaque).
pub fn background(v: &[f32]) -> Result<[f32; 4]> {
    if let Some(bad) = v.iter().find(|x| !(0.0..=1.0).contains(*x)) {
        return Err(Error::new(
            "--background",
            format!("{bad} is not in [0, 1] (R G B [A], linear)"),
        ));
    }
    Ok([v[0], v[1], v[2], v.get(3).copied().unwrap_or(1.0)])
}

/// Adds to a frame's stats what they describe, so a stats file stands on its own.
pub fn describe(v: &mut Value, settings: &RenderSettings, scene: &Scene) {
    let c = &scene.camera;
    let s = &scene.settings;
    v["store"] = settings.store.display().to_string().into();
    v["tf"] = settings.tf.display().to_string().into();
    v["k"] = scene.k.clone().into();
    v["theta"] = c.angles.0.into();
    v["phi"] = c.angles.1.into();
    v["view"] = settings.view.map(|n| n.name()).into();
    v["view_dir"] = c.d.to_array().to_vec().into();
    v["view_up"] = c.up.to_array().to_vec().into();
    v["zoom"] = c.zoom.into();
    v["projection"] = match c.projection {
        pofvol::camera::Projection::Ortho => "ortho".into(),
        pofvol::camera::Projection::Perspective { fov } => format!("fov {fov}").into(),
    };
    let n = scene.supersample;
    v["size"] = format!("{}x{}", c.width / n, c.height / n).into();
    // What the frame's other stats (bricks, samples, times) counted: N×N rays per pixel,
    // averaged down to `size`.
    v["supersample"] = n.into();
    if n > 1 {
        v["rays_size"] = format!("{}x{}", c.width, c.height).into();
        v["filter"] = "box, linear premultiplied RGBA".into();
    }
    v["step"] = s.step.into();
    v["shade"] = s.shade.into();
    v["jitter"] = s.jitter.into();
    if settings.reference {
        v["cull"] = "none".into();
        v["caster"] = "reference".into();
        return;
    }
    v["cull"] = s.cull.name().into();
    v["threshold"] = s.threshold.into();
    v["pof"] = scene
        .pof_path
        .as_ref()
        .map(|p| p.display().to_string())
        .into();
    v["caster"] = s.caster.name().into();
}

/// The one-line summary: output, time, cull mode, bricks culled (and the warm frames').
pub fn line(image: &Path, v: &Value, seconds: f64) -> String {
    let f = |k: &str| v[k].as_f64().unwrap_or(0.0);
    let u = |k: &str| v[k].as_u64().unwrap_or(0);
    let mut s = format!(
        "{} {}: {:.2} s ({:.1} ms frame), cull {}",
        image.display(),
        v["size"].as_str().unwrap_or(""),
        seconds,
        f("ms_first"),
        v["cull"].as_str().unwrap_or("?"),
    );
    if v["reference"] != Value::Bool(true) {
        let nonempty = u("bricks_total") - u("bricks_empty");
        s += &format!(
            ": {} of {} non-empty bricks culled, {} off-screen, {} cast",
            u("bricks_culled"),
            nonempty,
            u("bricks_offscreen"),
            u("bricks_cast")
        );
    }
    if let Some(n) = v["frames"].as_u64() {
        s += &format!(
            "; {n} warm frames: median {:.1} ms (min {:.1}, max {:.1})",
            f("ms_median"),
            f("ms_min"),
            f("ms_max")
        );
    }
    s
}
