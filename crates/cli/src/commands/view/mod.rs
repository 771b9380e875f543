//! `pofvol view`: a local web viewer. The binary serves one page (embedded) and streams
//! frames rendered by the library over a WebSocket; the page sends the whole view state
//! (camera, weights, threshold, step, clip) as it changes. Threads: one accepts
//! connections (`http`), one per connection reads it (`client`), one renders (`frames`,
//! taking each client's newest request in turn from `queue`), one waits for the ending
//! signals (`signals`).

mod client;
mod frames;
mod http;
mod hub;
mod message;
mod page;
mod queue;
mod signals;
mod token;

use super::scene_args::SceneArgs;
use super::util::in_pool;
use crate::out::say;
use clap::Args;
use hub::Hub;
use pofvol::camera::Projection;
use pofvol::error::{Error, Result};
use pofvol::histogram::Histogram;
use pofvol::orientation::{self, place_camera, NamedView};
use pofvol::scene::{RenderSettings, Scene};
use serde_json::json;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener};
use std::sync::Arc;

/// Histogram bins the page draws.
const HISTOGRAM_BINS: usize = 128;
/// Stores up to this many voxels get a histogram: it reads and decodes every brick once, in
/// the background (~1 GiB of 16-bit voxels: a few seconds of both cores).
const HISTOGRAM_MAX_VOXELS: u64 = 1 << 29;

/// `pofvol view`: `pofvol render`'s scene flags (the same declaration) and the server's.
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// The store, TF, starting camera and frame settings, as for render.
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Port to listen on; 0 picks a free one.
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// Address to listen on. Anything but loopback lets other machines in (the token
    /// still guards every request).
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    pub bind: IpAddr,
    /// Open the page in the default browser (xdg-open).
    #[arg(long)]
    pub open: bool,
}

/// `pofvol view`: serves until a signal ends it (exit 0).
pub fn view(a: ViewArgs) -> Result<()> {
    // Before any thread exists, so that every thread inherits the mask.
    signals::exit_zero_on_signals()?;
    let settings = a.scene.settings(false)?;
    let scene = settings.open()?;
    crate::setting_flags::print_warnings(&scene.warnings);
    let listener = TcpListener::bind(SocketAddr::new(a.bind, a.port)).map_err(|e| {
        Error::new(
            format!("--bind {} --port {}", a.bind, a.port),
            format!("cannot listen: {e}"),
        )
    })?;
    let port = listener
        .local_addr()
        .map_err(|e| Error::new("--port", e.to_string()))?
        .port();
    let token = token::Token::random()?;
    let title = settings
        .store
        .file_name()
        .map_or_else(|| "store".into(), |n| n.to_string_lossy().into_owned());
    let page = page::page(&title, &scene.tf, &scene.k);
    let hub = Arc::new(Hub::new(
        token,
        page,
        hello(&scene, &settings, &title).to_string(),
        scene.tf.bases.len(),
    ));
    // An unspecified address listens on loopback too, which the printed URL names.
    let host = match a.bind {
        ip if ip.is_unspecified() => "127.0.0.1".to_string(),
        IpAddr::V6(ip) => format!("[{ip}]"),
        ip => ip.to_string(),
    };
    let url = format!("http://{host}:{port}/?token={}", hub.token.as_str());
    say!("{url}")?;
    if a.open {
        if let Err(e) = std::process::Command::new("xdg-open").arg(&url).spawn() {
            eprintln!("pofvol: warning: --open: cannot run xdg-open ({e}); open {url}");
        }
    }
    let accept = hub.clone();
    std::thread::Builder::new()
        .name("view-accept".into())
        .spawn(move || http::serve(listener, accept))
        .map_err(|e| Error::new("view", e.to_string()))?;
    if histogram_coming(&scene) {
        let store = settings.store.clone();
        let hist = hub.clone();
        std::thread::Builder::new()
            .name("view-histogram".into())
            .spawn(move || send_histogram(&store, &hist))
            .map_err(|e| Error::new("view", e.to_string()))?;
    }
    let n = scene.renderer.caches_len();
    in_pool(n, || frames::render_loop(&scene, &settings, &hub))
}

/// Whether the store is small enough for the page's histogram.
fn histogram_coming(scene: &Scene) -> bool {
    let voxels: u64 = scene.renderer.store().header().dims.iter().product();
    voxels <= HISTOGRAM_MAX_VOXELS
}

/// Computes the value histogram (on a store of its own: one more file handle) and sends it
/// to every client, and to each that joins later.
fn send_histogram(store: &std::path::Path, hub: &Hub) {
    let Ok(store) = pofvol_bricks::Store::open(store) else {
        return;
    };
    let Ok(h) = Histogram::of_store(&store, HISTOGRAM_BINS) else {
        return;
    };
    let text = json!({"type": "histogram", "lo": h.lo, "hi": h.hi, "counts": h.counts}).to_string();
    *hub.histogram.lock().unwrap() = Some(text.clone());
    hub.broadcast(&text);
}

/// The named views of a store with a patient orientation, as θ, φ, view-up and mirror (what
/// the page's keys send, with the view's name): each placed as `render --view` places it,
/// by the one function; none for other stores.
fn named_views(scene: &Scene, settings: &RenderSettings) -> serde_json::Value {
    let Ok(Some(_)) = orientation::recorded(&settings.store) else {
        return json!({});
    };
    let spacing = scene.renderer.store().header().spacing;
    let mut views = serde_json::Map::new();
    for v in NamedView::ALL {
        let c = place_camera(
            scene.camera.clone(),
            &settings.store,
            spacing,
            Some(v),
            None,
            1.0,
        );
        if let Ok(c) = c {
            views.insert(
                v.name().into(),
                json!({"theta": c.angles.0, "phi": c.angles.1, "up": c.up.to_array(),
                       "mirror": c.is_mirrored()}),
            );
        }
    }
    views.into()
}

/// The starting view-up as the flag would say it: `--up`, the world axis the contract's rule
/// takes without one (what `Camera::new` projects), or a named view's (already across the
/// view), so that the page sends round numbers back.
fn start_up(c: &pofvol::camera::Camera, settings: &RenderSettings) -> [f64; 3] {
    match (settings.up, settings.view) {
        (Some(up), _) => up,
        (None, Some(_)) => c.up.to_array(),
        (None, None) if c.d.z.abs() > 0.999 => [0.0, 1.0, 0.0],
        (None, None) => [0.0, 0.0, 1.0],
    }
}

/// The first message a client gets: the TF family, the starting view state, the volume's
/// box and levels.
fn hello(scene: &Scene, settings: &RenderSettings, title: &str) -> serde_json::Value {
    let c = &scene.camera;
    let h = scene.renderer.store().header();
    let bases: Vec<_> = scene
        .tf
        .bases
        .iter()
        .map(|b| json!({"name": b.name, "opacity": b.opacity, "color": b.color}))
        .collect();
    json!({
        "type": "hello",
        "title": title,
        "bases": bases,
        "size": [settings.size.0, settings.size.1],
        "extent": scene.renderer.extent().to_array(),
        "value_range": [h.value_min, h.value_max],
        "levels": scene.renderer.store().levels(),
        "perspective": matches!(settings.projection, Projection::Perspective { .. }),
        "draft_ms": frames::DRAFT_MS,
        "histogram_coming": histogram_coming(scene),
        "zoom_max": match settings.projection {
            // Perspective: the eye must stay outside the bounding sphere (`Camera::with_zoom`).
            Projection::Perspective { fov } => 0.999 / (fov.to_radians() * 0.5).sin(),
            Projection::Ortho => 1e6,
        },
        "views": named_views(scene, settings),
        "state": {
            "theta": c.angles.0, "phi": c.angles.1, "up": start_up(c, settings), "zoom": c.zoom,
            "pan": [0.0, 0.0], "k": scene.k, "threshold": scene.settings.threshold,
            "step": scene.settings.step,
            "clip": scene.settings.clip.map(|b| [b.lo.x, b.hi.x, b.lo.y, b.hi.y, b.lo.z, b.hi.z]),
            "view": settings.view.map(|v| v.name()), "mirror": c.is_mirrored(),
        },
    })
}
