//! `pofvol sweep`: run time against error.
//!
//! For N seeded random views, renders a grid of settings (steps × culling × thresholds ×
//! caster, and the level axis: lod 1, 2, auto) and measures each against the f64 reference of the same view. Each row of
//! `DIR/sweep.csv` is one (view, setting, step); `DIR/sweep.svg` plots the mean over views,
//! time per frame against PSNR, one curve per setting through its steps, with the Pareto
//! front (the fastest setting at each accuracy) dashed.
//!
//! Measurement protocol, per view and setting:
//!
//! * the renderer is opened afresh (`RenderSettings::open`, exactly as `pofvol render`
//!   opens it with the same flags), so its brick caches start empty;
//! * the first render is the warm-up. Its stats give `bytes_read`: the bytes of brick data
//!   this setting reads from the store for this view with a cold cache (the OS page cache
//!   may still hold the file; the figure counts what pofvol asks for, not disk traffic).
//!   Warm frames of an in-budget volume read nothing, so their figure would say nothing;
//! * then [`TIMED_FRAMES`] renders; `ms` is the median of their `ms_total` (warm caches),
//!   and `psnr`, `max_abs`, `bricks_visible` come from the last of them.
//!
//! Besides the CSV and SVG, the sweep writes what an outside tool needs to repeat the views
//! (`tools/vtk_sweep.py` renders them with VTK): `views.csv` (view, theta, phi),
//! `ref_view{i}.pfm` (each view's reference image) and `sweep.json` (store, TF, weights,
//! size, seed, reference step).

use super::plot::plot;
use super::util::{in_pool, parse_size, progress_bar};
use crate::out::say;
use clap::Args;
use pofvol::camera::{Camera, Projection};
use pofvol::error::{Error, Result};
use pofvol::tf::WeightedFamily;
use pofvol::threads::worker_threads;

use pofvol::frame::{CasterKind, CullMode};
use pofvol::image::{compare, Image};
use pofvol::lod::Lod;
use pofvol::raycast::reference::{render_reference, DenseVolume, REFERENCE_STEP};
use pofvol::scene::{RenderSettings, MAX_SIDE};
use pofvol::supersample::{box_filter, supersampled_size};
use pofvol_bricks::atomic::write_atomic;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `pofvol sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The store.
    pub store: PathBuf,
    /// Transfer-function family.
    #[arg(long)]
    pub tf: PathBuf,
    /// Number of seeded random views.
    #[arg(long, default_value_t = 3)]
    pub views: usize,
    /// Seed of the views.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (created if missing; its parent must exist).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Image size WxH. [pofvol]
    #[arg(long, default_value = "256x256")]
    pub size: String,
    /// Worker threads [default: all cores]. [pofvol]
    #[arg(long)]
    pub threads: Option<usize>,
    /// The reference each row is measured against traced with N×N rays per pixel and
    /// box-filtered (what the screen can show; 4 is the levels of detail's yardstick)
    /// [default: 1, one ray per pixel]. [pofvol]
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub reference_supersample: usize,
}

/// Sample steps of the grid, coarse to fine (in units of the smallest spacing).
pub const STEPS: [f64; 4] = [2.0, 1.0, 0.5, 0.25];

/// Opacity thresholds of the culling modes.
pub const THRESHOLDS: [f64; 3] = [0.9, 0.95, 0.99];

/// Timed renders per run after the warm-up; `ms` is their median.
pub const TIMED_FRAMES: usize = 3;

/// The CSV header: the contract's columns, then `lod` (the level axis).
pub const CSV_HEADER: &str =
    "view,step,cull,threshold,caster,ms,psnr,max_abs,bricks_visible,bytes_read,lod";

/// One setting of the grid: a curve of the plot, run at every step of [`STEPS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    /// Culling.
    pub cull: CullMode,
    /// Opacity threshold; `None` for `cull none`, where it has no effect.
    pub threshold: Option<f64>,
    /// Caster.
    pub caster: CasterKind,
    /// Level of detail (the reference stays at full resolution).
    pub lod: Lod,
}

/// The CSV's `lod` column: `0`, `1`, …, or `auto`.
pub fn lod_name(lod: Lod) -> String {
    match lod {
        Lod::Level(n) => n.to_string(),
        Lod::Auto { .. } => "auto".to_string(),
    }
}

impl Setting {
    /// The legend label, e.g. `pof T=0.95 simd`, with ` lod N` beside full resolution.
    pub fn label(&self) -> String {
        let base = match self.threshold {
            Some(t) => format!("{} T={t} {}", self.cull.name(), self.caster.name()),
            None => format!("{} {}", self.cull.name(), self.caster.name()),
        };
        match self.lod {
            Lod::Level(0) => base,
            lod => format!("{base} lod {}", lod_name(lod)),
        }
    }
}

/// The level axis: levels 1, 2 and auto, beside the full-resolution grid.
pub const LODS: [Lod; 3] = [Lod::Level(1), Lod::Level(2), Lod::AUTO];

/// The grid of settings: `none` with both casters (the scalar caster only there, where
/// it gives the SIMD speed-up without multiplying the slow runs by every threshold), then
/// `pof` (only when POFs exist), `feedback` (POF bounds where they exist, else the real
/// image alone) and `exact` at every threshold with the SIMD caster.
pub fn settings(has_pofs: bool) -> Vec<Setting> {
    let mut out = vec![
        Setting {
            cull: CullMode::None,
            threshold: None,
            caster: CasterKind::Simd,
            lod: Lod::Level(0),
        },
        Setting {
            cull: CullMode::None,
            threshold: None,
            caster: CasterKind::Scalar,
            lod: Lod::Level(0),
        },
    ];
    let culls: &[CullMode] = if has_pofs {
        &[CullMode::Pof, CullMode::Feedback, CullMode::Exact]
    } else {
        &[CullMode::Feedback, CullMode::Exact]
    };
    for &cull in culls {
        for t in THRESHOLDS {
            out.push(Setting {
                cull,
                threshold: Some(t),
                caster: CasterKind::Simd,
                lod: Lod::Level(0),
            });
        }
    }
    // The level axis (levels the store lacks are skipped by the caller): no culling, and
    // POF culling at the default threshold where POFs exist.
    for lod in LODS {
        out.push(Setting {
            cull: CullMode::None,
            threshold: None,
            caster: CasterKind::Simd,
            lod,
        });
        if has_pofs {
            out.push(Setting {
                cull: CullMode::Pof,
                threshold: Some(pofvol::frame::DEFAULT_THRESHOLD),
                caster: CasterKind::Simd,
                lod,
            });
        }
    }
    out
}

/// SplitMix64: a tiny, well-mixed generator, so the views depend on the seed alone (no
/// dependency, no platform-dependent state).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// `n` view directions (θ, φ) in degrees, uniform on the sphere: θ = acos(u), u uniform in
/// [−1, 1] (uniform in cos θ, not in θ, so the poles are not over-sampled), φ uniform in
/// [0, 360). The same seed always gives the same views.
pub fn views(seed: u64, n: usize) -> Vec<(f64, f64)> {
    let mut rng = SplitMix64(seed);
    (0..n)
        .map(|_| {
            let u = 2.0 * rng.uniform() - 1.0;
            let theta = u.clamp(-1.0, 1.0).acos().to_degrees();
            let phi = 360.0 * rng.uniform();
            (theta, phi)
        })
        .collect()
}

/// One run: a view, a setting, a step, and what was measured.
#[derive(Clone, Debug)]
pub(super) struct Row {
    view: usize,
    pub(super) step: f64,
    pub(super) setting: Setting,
    pub(super) ms: f64,
    pub(super) psnr: f64,
    max_abs: f64,
    bricks_visible: usize,
    bytes_read: u64,
}

impl Row {
    fn csv(&self) -> String {
        let t = self
            .setting
            .threshold
            .map_or(String::new(), |t| t.to_string());
        format!(
            "{},{},{},{},{},{:.3},{:.3},{:.6},{},{},{}",
            self.view,
            self.step,
            self.setting.cull.name(),
            t,
            self.setting.caster.name(),
            self.ms,
            self.psnr,
            self.max_abs,
            self.bricks_visible,
            self.bytes_read,
            lod_name(self.setting.lod)
        )
    }
}

/// `pofvol sweep`.
pub fn sweep(a: SweepArgs) -> Result<()> {
    let (w, h) = parse_size("--size", &a.size)?;
    let ss = a.reference_supersample;
    let (ref_w, ref_h) = supersampled_size(
        pofvol::setting::Setting::ReferenceSupersample,
        ss,
        (w, h),
        MAX_SIDE,
    )?;
    let n = worker_threads(a.threads)?;
    if a.views == 0 {
        return Err(Error::new("--views", "must be at least 1"));
    }
    // Check every input before creating anything: a bad store or TF leaves no folder.
    let base = RenderSettings {
        size: (w, h),
        threads: n,
        ..RenderSettings::new(&a.store, &a.tf)
    };
    let probe = base.open()?;
    let has_pofs = probe.renderer.has_pofs();
    prepare_dir(&a.output)?;
    if !has_pofs {
        eprintln!(
            "pofvol sweep: no POFs for {} and this TF: skipping --cull pof (run `pofvol pof {} --tf {}` first)",
            a.store.display(),
            a.store.display(),
            a.tf.display()
        );
    }
    let levels = probe.renderer.store().levels();
    let grid: Vec<Setting> = settings(has_pofs)
        .into_iter()
        .filter(|s| !matches!(s.lod, Lod::Level(n) if n >= levels))
        .collect();
    let views = views(a.seed, a.views);
    let extent = probe.renderer.extent();
    let spacing = probe.renderer.spacing();

    let mut views_csv = String::from("view,theta,phi\n");
    for (i, (t, p)) in views.iter().enumerate() {
        // `{}` prints the shortest text that reads back as the same f64: tools repeat the
        // exact camera.
        writeln!(views_csv, "{i},{t},{p}").expect("String write");
    }
    write_text(&a.output.join("views.csv"), &views_csv)?;
    let meta = serde_json::json!({
        "store": absolute(&a.store),
        "tf": absolute(&a.tf),
        "k": probe.k,
        "size": [w, h],
        "seed": a.seed,
        "views": a.views,
        "threads": n,
        "reference_step": REFERENCE_STEP,
        "reference_supersample": ss,
        "timed_frames": TIMED_FRAMES,
        "steps": STEPS,
        "pofs": has_pofs,
    });
    write_text(
        &a.output.join("sweep.json"),
        &serde_json::to_string_pretty(&meta).expect("JSON values serialise"),
    )?;

    let runs = views.len() * grid.len() * STEPS.len();
    let bar = progress_bar((runs + views.len()) as u64, "sweep");
    let rows = in_pool(n, || -> Result<Vec<Row>> {
        // The reference holds the whole volume; load it once for every view.
        let vol = DenseVolume::load(
            probe.renderer.store(),
            WeightedFamily::new(&probe.tf, &probe.k),
        )?;
        let mut rows = Vec::with_capacity(runs);
        for (vi, &(theta, phi)) in views.iter().enumerate() {
            let camera = Camera::new(theta, phi, Projection::Ortho, extent, w, h)?;
            let ref_camera = Camera::new(theta, phi, Projection::Ortho, extent, ref_w, ref_h)?;
            bar.set_message(format!("ref {vi}"));
            let reference = box_filter(
                &render_reference(
                    &vol,
                    WeightedFamily::new(&probe.tf, &probe.k),
                    &ref_camera,
                    spacing,
                    REFERENCE_STEP,
                    false,
                ),
                ss,
            );
            check_finite(&reference, &a.store, &format!("reference of view {vi}"))?;
            reference.write_pfm(&a.output.join(format!("ref_view{vi}.pfm")))?;
            bar.inc(1);
            for s in &grid {
                for step in STEPS {
                    bar.set_message(format!("view {vi}"));
                    let args = run_settings(&base, theta, phi, step, s);
                    rows.push(run(&args, &camera, &reference, vi, step, *s)?);
                    bar.inc(1);
                }
            }
        }
        Ok(rows)
    })??;
    bar.finish_and_clear();

    let mut csv = String::with_capacity(64 * (rows.len() + 1));
    csv.push_str(CSV_HEADER);
    csv.push('\n');
    for r in &rows {
        csv.push_str(&r.csv());
        csv.push('\n');
    }
    let csv_path = a.output.join("sweep.csv");
    write_text(&csv_path, &csv)?;
    let svg_path = a.output.join("sweep.svg");
    let name = a.store.file_name().map_or_else(
        || a.store.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    let title = format!(
        "{name}: time vs error, {w}x{h}, mean of {} view{}",
        views.len(),
        if views.len() == 1 { "" } else { "s" }
    );
    plot(&svg_path, &rows, &title)?;
    say!(
        "{}: {} runs ({} views x {} settings x {} steps); plot {}",
        csv_path.display(),
        rows.len(),
        views.len(),
        grid.len(),
        STEPS.len(),
        svg_path.display()
    )?;
    Ok(())
}

/// The settings of one run: `base` (render's defaults, with the sweep's size and threads)
/// at one view, step and setting. Going through `RenderSettings::open` means a row of the
/// CSV is exactly what `pofvol render` gives with the same flags.
fn run_settings(
    base: &RenderSettings,
    theta: f64,
    phi: f64,
    step: f64,
    s: &Setting,
) -> RenderSettings {
    RenderSettings {
        theta,
        phi,
        step: Some(step),
        cull: Some(s.cull),
        // `cull none` ignores the threshold; the default keeps the settings valid.
        threshold: s.threshold.unwrap_or(base.threshold),
        caster: s.caster,
        lod: s.lod,
        ..base.clone()
    }
}

/// One run: a fresh renderer (cold caches), a warm-up frame, then the timed frames.
fn run(
    args: &RenderSettings,
    camera: &Camera,
    reference: &Image,
    view: usize,
    step: f64,
    setting: Setting,
) -> Result<Row> {
    let scene = args.open()?;
    let r = &scene.renderer;
    let (_, cold) = r.render(camera, &scene.k, &scene.settings)?;
    let mut times = Vec::with_capacity(TIMED_FRAMES);
    let mut last = None;
    for _ in 0..TIMED_FRAMES {
        let (img, stats) = r.render(camera, &scene.k, &scene.settings)?;
        times.push(stats.ms_total);
        last = Some((img, stats));
    }
    let (img, stats) = last.expect("TIMED_FRAMES >= 1");
    let what = format!("view {view}, step {step}, {}", setting.label());
    check_finite(&img, &args.store, &what)?;
    let c = compare(&img, reference).map_err(|e| Error::new(&what, e))?;
    times.sort_by(f64::total_cmp);
    Ok(Row {
        view,
        step,
        setting,
        ms: times[times.len() / 2],
        psnr: c.psnr,
        max_abs: c.max_abs,
        bricks_visible: stats.bricks_visible,
        bytes_read: cold.bytes_read,
    })
}

/// A non-finite pixel is a numerical fault: stop rather than report a silently wrong figure.
fn check_finite(img: &Image, store: &Path, what: &str) -> Result<()> {
    if !img.all_finite() {
        return Err(Error::new(
            store.display(),
            format!("{what}: the image has non-finite pixels (a numerical fault)"),
        ));
    }
    Ok(())
}

/// Creates the output folder if missing. Its parent must exist: a mistyped path should not
/// grow a tree of folders.
fn prepare_dir(dir: &Path) -> Result<()> {
    if dir.is_dir() {
        return Ok(());
    }
    if dir.exists() {
        return Err(Error::new(dir.display(), "-o: exists and is not a folder"));
    }
    let parent = dir.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(p) = parent {
        if !p.is_dir() {
            return Err(Error::new(
                dir.display(),
                format!("-o: parent folder {} does not exist", p.display()),
            ));
        }
    }
    std::fs::create_dir(dir)
        .map_err(|e| Error::new(dir.display(), format!("-o: cannot create folder: {e}")))
}

pub(super) fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(text.as_bytes()))?;
    Ok(())
}

fn absolute(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| PathBuf::from(p))
        .display()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_seeded_and_in_range() {
        let a = views(7, 50);
        assert_eq!(a, views(7, 50));
        assert_ne!(a, views(8, 50));
        for (t, p) in a {
            assert!((0.0..=180.0).contains(&t), "theta {t}");
            assert!((0.0..360.0).contains(&p), "phi {p}");
        }
    }

    #[test]
    fn grid_skips_pof_without_pofs() {
        assert!(settings(false).iter().all(|s| s.cull != CullMode::Pof));
        // 2 unculled casters, 3 culling modes at each threshold (2 without POFs), and the
        // level axis with and without POF culling.
        assert_eq!(
            settings(true).len(),
            2 + 3 * THRESHOLDS.len() + 2 * LODS.len()
        );
        assert_eq!(settings(false).len(), 2 + 2 * THRESHOLDS.len() + LODS.len());
        for has_pofs in [false, true] {
            assert_eq!(
                settings(has_pofs)
                    .iter()
                    .filter(|s| s.cull == CullMode::Feedback)
                    .count(),
                THRESHOLDS.len(),
                "feedback at every threshold"
            );
        }
        assert!(settings(true)
            .iter()
            .all(|s| (s.cull == CullMode::None) == s.threshold.is_none()));
    }
}
