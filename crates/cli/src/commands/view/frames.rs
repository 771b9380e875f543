//! The renderer's side of the viewer: takes the queue's next request, renders it with the
//! one warm scene (its caches and last-frame reuse serve every frame), encodes a PNG and
//! sends it with its statistics. A full-quality frame is what `pofvol render` computes for
//! the same camera and settings, built the same way, so its PNG has the same bits; a draft
//! is smaller (fewer rays, and under `--lod auto` a coarser level), its size steered so that
//! a draft takes about [`DRAFT_MS`].

use super::hub::Hub;
use super::message::{Purpose, Quality, Request, ViewState};
use pofvol::camera::Camera;
use pofvol::clip::ClipBox;
use pofvol::error::{Error, Result};
use pofvol::image::Image;
use pofvol::orientation::place_camera;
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

/// Renders requests for ever.
pub fn render_loop(scene: &Scene, settings: &RenderSettings, hub: &Hub) {
    let mut scale = 0.5;
    loop {
        let (client, req, dropped) = hub.queue.next();
        let t = Instant::now();
        match frame(scene, settings, &req, scale) {
            Ok((image, stats)) => {
                let ms_render = t.elapsed().as_secs_f64() * 1e3;
                let t_encode = Instant::now();
                let png = encode_png(&image, req.quality == Quality::Draft);
                let meta = describe(&req, &image, &stats, ms_render, t_encode, dropped);
                hub.send(
                    client,
                    &[Message::text(meta.to_string()), Message::binary(png)],
                );
                if req.quality == Quality::Draft {
                    scale = steer(scale, ms_render);
                }
            }
            Err(e) => hub.error(client, Some(req.seq), &e.to_string()),
        }
    }
}

/// The next draft scale after a draft that took `ms`: the area follows the time.
fn steer(scale: f64, ms: f64) -> f64 {
    let ratio = (DRAFT_MS / ms.max(1.0)).sqrt().clamp(0.7, 1.25);
    (scale * ratio).clamp(DRAFT_SCALE.0, DRAFT_SCALE.1)
}

/// The camera `pofvol render --theta --phi --up --zoom` (with the view's projection and
/// size `w`×`h`) makes, shifted by the state's pan.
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
    let mut c = place_camera(c, &settings.store, spacing, None, Some(s.up), s.zoom)?;
    if s.pan != [0.0, 0.0] {
        // Perpendicular to the view: the sample planes stay where they are.
        c.center += c.right * s.pan[0] + c.up * s.pan[1];
    }
    Ok(c)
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
    fs.step = s.step;
    fs.threshold = s.threshold;
    fs.clip = s
        .clip
        .as_ref()
        .map(|c| ClipBox::from_flags(c))
        .transpose()?;
    let before = scene.renderer.cache_counters();
    let (image, mut stats) = scene.renderer.render(&camera, &s.k, &fs)?;
    let after = scene.renderer.cache_counters();
    stats.cache_hits = after.hits - before.hits;
    stats.cache_misses = after.misses - before.misses;
    stats.finish();
    if !image.all_finite() {
        return Err(Error::new(
            "frame",
            "the image has non-finite pixels (a numerical fault)",
        ));
    }
    Ok((image, stats))
}

/// The PNG `pofvol render -o x.png` writes (8-bit RGB over black, the same encoder
/// settings); drafts compress faster.
fn encode_png(image: &Image, fast: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let mut e = png::Encoder::new(&mut out, image.width as u32, image.height as u32);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    if fast {
        e.set_compression(png::Compression::Fast);
    }
    let mut w = e.write_header().expect("PNG header into memory");
    w.write_image_data(&image.rgb8())
        .expect("PNG data into memory");
    w.finish().expect("PNG into memory");
    out
}

/// The text sent before a frame's PNG: what was rendered and how it went.
fn describe(
    req: &Request,
    image: &Image,
    st: &FrameStats,
    ms_render: f64,
    t_encode: Instant,
    dropped: u64,
) -> serde_json::Value {
    let s = &req.state;
    json!({
        "type": match req.purpose { Purpose::View => "frame", Purpose::Save => "save" },
        "seq": req.seq,
        "quality": match req.quality { Quality::Draft => "draft", Quality::Full => "full" },
        "width": image.width,
        "height": image.height,
        "ms_render": ms_render,
        "ms_encode": t_encode.elapsed().as_secs_f64() * 1e3,
        "level": st.level,
        "bricks_cast": st.bricks_cast,
        "bricks_culled": st.bricks_culled,
        "bricks_empty": st.bricks_empty,
        "bytes_read": st.bytes_read,
        "dropped": dropped,
        "theta": s.theta, "phi": s.phi, "up": s.up, "zoom": s.zoom, "pan": s.pan,
        "k": s.k, "threshold": s.threshold, "step": s.step, "clip": s.clip,
    })
}
