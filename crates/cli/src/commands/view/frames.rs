//! The renderer's side of the viewer: takes the queue's next request, renders it with the
//! one warm scene (its caches and last-frame reuse serve every frame) and sends it with its
//! statistics. A full-quality frame is what `pofvol render` computes for the same camera
//! and settings, built the same way, and goes as the same PNG bits; a draft is smaller
//! (fewer rays, and under `--lod auto` a coarser level), its size steered so that a draft
//! takes about [`DRAFT_MS`], and goes as raw pixels.

use super::hub::Hub;
use super::message::{Purpose, Quality, Request, ViewState};
use pofvol::camera::Camera;
use pofvol::clip::ClipBox;
use pofvol::error::{Error, Result};
use pofvol::image::Image;
use pofvol::orientation::place_camera_mirrored;
use pofvol::render::Warming;
use pofvol::scene::{RenderSettings, Scene};
use pofvol::stats::FrameStats;
use serde_json::json;
use std::time::Instant;
use tungstenite::Message;

/// The time a draft frame should take, ms: room for the transfer and the page's drawing
/// within a 10-frames/s budget.
pub const DRAFT_MS: f64 = 45.0;
/// The smallest and largest draft size, as a fraction of the full size.
const DRAFT_SCALE: (f64, f64) = (0.125, 1.0);

/// Renders requests for ever. Between requests it reads the bricks of the level the last
/// full frame drew into the caches (`warm`), a few at a time, so that the full frame after
/// a camera move finds them there.
pub fn render_loop(scene: &Scene, settings: &RenderSettings, hub: &Hub) {
    let mut scale = 0.5;
    let mut warm = Warm::default();
    loop {
        let (client, job, dropped) = match hub.queue.try_next() {
            Some(turn) => turn,
            None if warm.step(scene, hub) => continue,
            None => hub.queue.next(),
        };
        let req = &job.req;
        let ms_queue = job.arrived.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        match frame(scene, settings, req, scale) {
            Ok((image, stats)) => {
                let ms_render = t.elapsed().as_secs_f64() * 1e3;
                let t_encode = Instant::now();
                let pixels = match req.quality {
                    Quality::Draft => rgba8(&image),
                    Quality::Full => encode_png(&image),
                };
                let times = Times {
                    ms_queue,
                    ms_render,
                    ms_encode: t_encode.elapsed().as_secs_f64() * 1e3,
                };
                let meta = describe(req, &image, &stats, &times, dropped);
                hub.send(
                    client,
                    &[Message::text(meta.to_string()), Message::binary(pixels)],
                );
                hub.queue.sent(client);
                match req.quality {
                    Quality::Draft => scale = steer(scale, ms_render),
                    Quality::Full => warm.after_full(stats.level, &req.state.k),
                }
            }
            Err(e) => hub.error(
                client,
                Some(req.seq),
                &crate::setting_flags::line(e.message()),
            ),
        }
    }
}

/// The render loop's cache warming: the level and weights of the last full frame, and the
/// reading of that level's bricks while no request waits.
#[derive(Default)]
struct Warm {
    /// The level and weights the next warming is for.
    wanted: Option<(usize, Vec<f64>)>,
    /// The warming under way (or done) and the weights it is for.
    current: Option<(Warming, Vec<f64>, usize)>,
}

impl Warm {
    /// Full frame drawn at `level` with weights `k`: the level to warm next.
    fn after_full(&mut self, level: usize, k: &[f64]) {
        self.wanted = Some((level, k.to_vec()));
    }

    /// Reads the next few bricks; false when there is nothing left to do (the caller may
    /// then sleep). Once a warming ends, every client hears how it went.
    fn step(&mut self, scene: &Scene, hub: &Hub) -> bool {
        let Some((level, k)) = &self.wanted else {
            return false;
        };
        let same = matches!(&self.current, Some((w, wk, _)) if w.level() == *level && wk == k);
        if !same {
            match scene.renderer.warming(*level, k) {
                Ok(w) => self.current = Some((w, k.clone(), 0)),
                Err(_) => {
                    // An unreadable level shows in the frames that draw it.
                    self.wanted = None;
                    return false;
                }
            }
        }
        let (w, wk, read) = self.current.as_mut().expect("set above");
        if w.done() {
            return false;
        }
        match scene.renderer.warm_some(w, WARM_STEP_BRICKS) {
            Ok(n) => *read += n,
            Err(_) => self.wanted = None,
        }
        if w.done() || self.wanted.is_none() {
            let used = scene.renderer.cache_used_bytes();
            let m = json!({"type": "warmed", "level": w.level(), "bricks": w.bricks(),
                           "read": *read, "cache_used_bytes": used, "k": wk});
            hub.broadcast(&m.to_string());
        }
        true
    }
}

/// Bricks read per warming step: a request that arrives meanwhile waits for at most this
/// many reads.
const WARM_STEP_BRICKS: usize = 32;

/// How long a frame's request waited, rendered and encoded, ms.
struct Times {
    ms_queue: f64,
    ms_render: f64,
    ms_encode: f64,
}

/// The next draft scale after a draft that took `ms`: a draft's time follows its rays
/// (scale²) times its samples per ray (1/scale, `draft_step`), so scale³.
fn steer(scale: f64, ms: f64) -> f64 {
    let ratio = (DRAFT_MS / ms.max(1.0)).cbrt().clamp(0.7, 1.25);
    (scale * ratio).clamp(DRAFT_SCALE.0, DRAFT_SCALE.1)
}

/// The camera `pofvol render --theta --phi --up --zoom` (or `--view --zoom` for a named
/// view) makes, with the view's projection and size `w`×`h`, mirrored when the state says
/// so and shifted by its pan: the one placement render's flags go through.
pub fn camera(
    scene: &Scene,
    settings: &RenderSettings,
    s: &ViewState,
    w: usize,
    h: usize,
) -> Result<Camera> {
    let c = Camera::new(
        s.theta,
        s.phi,
        settings.projection,
        scene.renderer.extent(),
        w,
        h,
    )?;
    let spacing = scene.renderer.store().header().spacing;
    let up = if s.view.is_some() { None } else { Some(s.up) };
    let mut c = place_camera_mirrored(c, &settings.store, spacing, s.view, up, s.mirror, s.zoom)?;
    if s.pan != [0.0, 0.0] {
        // Perpendicular to the view: the sample planes stay where they are.
        c.center += c.right * s.pan[0] + c.up * s.pan[1];
    }
    Ok(c)
}

/// A draft's sample distance: the state's, times the draft's pixel size over the full
/// frame's, so that a ray samples as densely along itself as the draft's pixels do across
/// (a coarse draft whose rays sampled as finely as the full frame's would spend its time on
/// samples no pixel can show).
fn draft_step(step: f64, scale: f64) -> f64 {
    step / scale.clamp(DRAFT_SCALE.0, DRAFT_SCALE.1)
}

/// Renders one request.
fn frame(
    scene: &Scene,
    settings: &RenderSettings,
    req: &Request,
    scale: f64,
) -> Result<(Image, FrameStats)> {
    let (w, h) = settings.size;
    let (w, h) = match req.quality {
        Quality::Full => (w, h),
        Quality::Draft => (
            ((w as f64 * scale).round() as usize).max(1),
            ((h as f64 * scale).round() as usize).max(1),
        ),
    };
    let s = &req.state;
    let camera = camera(scene, settings, s, w, h)?;
    scene
        .tf
        .check_weights(&s.k)
        .map_err(|m| Error::new("k", m))?;
    let mut fs = scene.settings.clone();
    fs.step = match req.quality {
        Quality::Full => s.step,
        Quality::Draft => draft_step(s.step, scale),
    };
    fs.threshold = s.threshold;
    fs.clip = s
        .clip
        .as_ref()
        .map(|c| ClipBox::from_bounds(c))
        .transpose()?;
    let (image, stats) = scene.renderer.render(&camera, &s.k, &fs)?;
    if !image.all_finite() {
        return Err(Error::new(
            "frame",
            "the image has non-finite pixels (a numerical fault)",
        ));
    }
    Ok((image, stats))
}

/// The PNG `pofvol render -o x.png` writes (8-bit RGB over black, the same encoder
/// settings).
fn encode_png(image: &Image) -> Vec<u8> {
    let mut out = Vec::new();
    let mut e = png::Encoder::new(&mut out, image.width as u32, image.height as u32);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    let mut w = e.write_header().expect("PNG header into memory");
    w.write_image_data(&image.rgb8())
        .expect("PNG data into memory");
    w.finish().expect("PNG into memory");
    out
}

/// A draft's pixels as the page puts them on its canvas: 8-bit RGBA rows, top row first,
/// opaque (the PNG's RGB over black). No encoding here and no decoding in the page: a draft
/// is small (a fraction of the full size), and on loopback bytes are cheaper than time.
fn rgba8(image: &Image) -> Vec<u8> {
    image
        .rgb8()
        .chunks_exact(3)
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect()
}

/// The text sent before a frame's PNG: what was rendered and how it went.
fn describe(
    req: &Request,
    image: &Image,
    st: &FrameStats,
    times: &Times,
    dropped: u64,
) -> serde_json::Value {
    let s = &req.state;
    json!({
        "type": match req.purpose { Purpose::View => "frame", Purpose::Save => "save" },
        "seq": req.seq,
        "quality": match req.quality { Quality::Draft => "draft", Quality::Full => "full" },
        // What the binary message after this text holds.
        "format": match req.quality { Quality::Draft => "rgba", Quality::Full => "png" },
        "width": image.width,
        "height": image.height,
        "ms_queue": times.ms_queue,
        "ms_render": times.ms_render,
        "ms_encode": times.ms_encode,
        "level": st.level,
        "bricks_cast": st.bricks_cast,
        "bricks_culled": st.bricks_culled,
        "bricks_empty": st.bricks_empty,
        "bytes_read": st.bytes_read,
        "dropped": dropped,
        "theta": s.theta, "phi": s.phi, "up": s.up, "zoom": s.zoom, "pan": s.pan,
        "view": s.view.map(|v| v.name()), "mirror": s.mirror,
        "k": s.k, "threshold": s.threshold, "step": s.step, "clip": s.clip,
    })
}
