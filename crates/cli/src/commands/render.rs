//! `pofvol render`.

use super::output_guard::{Kind, Plan};
use super::scene_args::SceneArgs;
use super::summary::{self, ImageFormat};
use super::util::{check_output, in_pool, write_json};
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::image::OPAQUE_BLACK;
use pofvol::lod::Lod;
use pofvol::orientation::NamedView;
use pofvol::scene::{RenderSettings, Scene};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// `pofvol render`.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// What the frame shows and how (`view` takes the same).
    #[command(flatten)]
    pub scene: SceneArgs,
    /// The f64 reference: image order, exact clipping, step 1/16, no culling or early stop.
    #[arg(long)]
    pub reference: bool,
    /// N×N rays per pixel, box-filtered in linear premultiplied RGBA (the frame is rendered
    /// at N·W × N·H with the same camera and averaged down); with --reference, the
    /// supersampled f64 reference. Stats count the N² rays.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub supersample: usize,
    /// Start each ray's samples a per-pixel fraction of a step past the common plane (a hash
    /// of the pixel: the same bits every run, every caster and thread count): breaks the
    /// rings that samples starting on one plane draw on surfaces into fine noise. [pofvol]
    #[arg(long)]
    pub jitter: bool,
    /// Frame the camera on the part of the volume the TF can see (its non-empty bricks,
    /// inside --clip) instead of the whole volume's bounding sphere; --zoom then magnifies
    /// that. [pofvol]
    #[arg(long, conflicts_with_all = ["orbit", "path"])]
    pub fit: bool,
    /// Render N more warm frames after the first and report their times.
    #[arg(long, default_value_t = 0)]
    pub frames: usize,
    /// A turntable: N frames evenly around the vertical axis from --theta/--phi (frame N
    /// would be frame 0). -o then takes a %04d pattern, an animated .png/.apng or an .mp4.
    /// [pofvol]
    #[arg(long, conflicts_with = "path")]
    pub orbit: Option<usize>,
    /// A keyframed camera path (JSON, docs/GUIDE.md); -o as with --orbit. [pofvol]
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// With --orbit/--path: render only frames A..B (half-open; files keep their numbers in
    /// the whole path). [pofvol]
    #[arg(long)]
    pub frame_range: Option<String>,
    /// With --orbit/--path: frames per second of an animated PNG or MP4 [default: the
    /// path's, or 30]. [pofvol]
    #[arg(long)]
    pub fps: Option<f64>,
    /// Output image, by extension: .png (8-bit, over --background) or .pfm (float RGB).
    #[arg(short, long)]
    pub output: PathBuf,
    /// PNG background R G B [A], linear, each in [0, 1]: A < 1 writes RGBA, A = 0 a
    /// transparent background [default: 0 0 0 1, opaque black].
    #[arg(long, num_args = 3..=4, value_names = ["R", "G", "B", "A"], allow_negative_numbers = true)]
    pub background: Option<Vec<f32>>,
    /// No summary line (it is printed only when stderr is a terminal anyway).
    #[arg(short, long)]
    pub quiet: bool,
    /// Print the summary line even when stderr is not a terminal. [pofvol]
    #[arg(long, conflicts_with = "quiet")]
    pub summary: bool,
    /// Also write the linear premultiplied RGB as PFM.
    #[arg(long)]
    pub float: Option<PathBuf>,
    /// Write the frame's statistics as JSON.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

impl RenderArgs {
    /// The library's render settings for these flags.
    pub fn settings(&self) -> Result<RenderSettings> {
        let moving = self.orbit.is_some() || self.path.is_some();
        Ok(RenderSettings {
            reference: self.reference,
            supersample: self.supersample,
            jitter: self.jitter,
            fit: self.fit,
            ..self.scene.settings(moving)?
        })
    }

    /// The POF file this render reads (`SceneArgs::pof_path`).
    pub fn pof_path(&self) -> PathBuf {
        self.scene.pof_path()
    }

    /// The output rule's plan with this render's inputs declared (the store, the TF, the
    /// POF file `pof` from `pof_path`, the camera path); the caller adds the outputs.
    pub fn plan<'a>(&'a self, pof: &'a Path) -> Plan<'a> {
        let plan = Plan::new(self.force)
            .input("STORE", &self.scene.store)
            .input("--tf", &self.scene.tf)
            .input("--pof", pof);
        match &self.path {
            Some(p) => plan.input("--path", p),
            None => plan,
        }
    }
}

/// The named view a render (or the viewer) starts from: `--view`, or — when no flag
/// places the camera (`placed`) and the store knows its patient orientation — the anterior
/// view: a patient is seen from the front, whatever way the scanner stored the axes (a
/// NIfTI's RAS axes would put the default eye behind).
pub fn starting_view(
    view: Option<NamedView>,
    placed: bool,
    store: &Path,
) -> Result<Option<NamedView>> {
    if view.is_some() {
        return Ok(view);
    }
    // A store that is not a file is reported when it is opened.
    if placed || !store.is_file() {
        return Ok(None);
    }
    Ok(pofvol::orientation::recorded(store)?.map(|_| NamedView::Anterior))
}

/// `--lod auto|N` with `--lod-pixels P`.
pub fn parse_lod(lod: &str, pixels: f64) -> Result<Lod> {
    if lod == "auto" {
        return Ok(Lod::Auto { pixels });
    }
    lod.parse::<usize>()
        .map(Lod::Level)
        .map_err(|_| Error::new("--lod", format!("{lod:?} is not auto or a level number")))
}

/// Where a render writes: the image, and optionally the PFM and the stats.
pub struct Outputs<'a> {
    /// The image (`-o`), its format by extension.
    pub image: &'a Path,
    /// The linear premultiplied RGB as PFM.
    pub float: Option<&'a Path>,
    /// The frame's statistics as JSON.
    pub stats: Option<&'a Path>,
    /// The PNG background (linear RGBA, straight).
    pub background: [f32; 4],
    /// Whether to print the one-line summary on stderr.
    pub summary: bool,
}

/// `pofvol render`.
pub fn render(a: RenderArgs) -> Result<()> {
    if a.orbit.is_some() || a.path.is_some() {
        return super::movie::movie(a);
    }
    if a.reference && a.scene.cull.is_some() {
        return Err(Error::new(
            "--cull",
            "the --reference image culls nothing (every brick, no early stop): drop one",
        ));
    }
    if a.frame_range.is_some() || a.fps.is_some() {
        return Err(Error::new(
            "--frame-range/--fps",
            "only with --orbit or --path",
        ));
    }
    let background = match a.background.as_deref() {
        None => OPAQUE_BLACK,
        Some(b) => summary::background(b)?,
    };
    let out = Outputs {
        image: &a.output,
        float: a.float.as_deref(),
        stats: a.stats.as_deref(),
        background,
        summary: a.summary || (!a.quiet && std::io::stderr().is_terminal()),
    };
    let pof = a.pof_path();
    let image_kind = match ImageFormat::of("-o", out.image)? {
        ImageFormat::Png => Kind::Png,
        ImageFormat::Pfm => Kind::Pfm,
    };
    a.plan(&pof)
        .output("-o", out.image, image_kind)
        .output_opt("--float", out.float, Kind::Pfm)
        .output_opt("--stats", out.stats, Kind::Json)
        .check()?;
    render_to(&a.settings()?, a.frames, &out)
}

/// Checks every output's folder (and the image's format) before any work.
fn check_outputs(out: &Outputs) -> Result<()> {
    check_output("-o", out.image)?;
    ImageFormat::of("-o", out.image)?;
    if let Some(f) = out.float {
        check_output("--float", f)?;
    }
    if let Some(s) = out.stats {
        check_output("--stats", s)?;
    }
    Ok(())
}

/// Renders `settings` (and `frames` more warm frames) to `out`.
pub fn render_to(settings: &RenderSettings, frames: usize, out: &Outputs) -> Result<()> {
    check_outputs(out)?;
    let started = std::time::Instant::now();
    if let Some(t) = crate::cluster::transport() {
        return super::render_ranks::render_ranks(t, settings, frames, out, started);
    }
    let scene: Scene = settings.open()?;
    crate::setting_flags::print_warnings(&scene.warnings);
    let n = scene.renderer.caches_len();
    let frame = in_pool(n, || scene.render_frame(frames))??;
    if frame.classify_wanted != frame.report.classify() && out.summary {
        eprintln!(
            "pofvol: note: --classify auto would pre-integrate (a basis' opacity peak is \
             narrower than one step's value change); the shaded reference classifies post"
        );
    }
    let mut stats_json = frame.report.to_json(n);
    summary::describe(&mut stats_json, settings, &scene);
    write_outputs(&frame.image, &stats_json, settings, out, started)
}

/// Writes a rendered frame's outputs (image, PFM, stats) and prints the summary line.
pub fn write_outputs(
    image: &pofvol::image::Image,
    stats_json: &serde_json::Value,
    settings: &RenderSettings,
    out: &Outputs,
    started: std::time::Instant,
) -> Result<()> {
    if !image.all_finite() {
        return Err(Error::new(
            settings.store.display(),
            "the image has non-finite pixels (a numerical fault; not written)",
        ));
    }
    match ImageFormat::of("-o", out.image)? {
        ImageFormat::Png => image.write_png_over(out.image, out.background)?,
        ImageFormat::Pfm => image.write_pfm(out.image)?,
    }
    if let Some(f) = out.float {
        image.write_pfm(f)?;
    }
    if let Some(s) = out.stats {
        write_json(s, stats_json)?;
    }
    if out.summary {
        eprintln!(
            "pofvol: {}",
            summary::line(out.image, stats_json, started.elapsed().as_secs_f64())
        );
    }
    Ok(())
}
