//! `pofvol sweep`: run time against error.
//!
//! For N seeded random views, renders a grid of settings (steps × culling × thresholds ×
//! caster) and measures each against the f64 reference of the same view. Each row of
//! `DIR/sweep.csv` is one (view, setting, step); `DIR/sweep.svg` plots the mean over views,
//! time per frame against PSNR, one curve per setting through its steps, with the Pareto
//! front (the fastest setting at each accuracy) dashed.
//!
//! Measurement protocol, per view and setting:
//!
//! * the renderer is opened afresh (`open_scene`, exactly as `pofvol render` opens it with the
//!   same flags), so its brick caches start empty;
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

use super::render::open_scene;
use super::util::{in_pool, parse_size, progress_bar, threads};
use crate::camera::{Camera, Projection};
use crate::cli::{RenderArgs, SweepArgs};
use crate::error::{Error, Result};
use crate::image::{compare, Image};
use crate::raycast::reference::{render_reference, DenseVolume, REFERENCE_STEP};
use pofvol_bricks::atomic::write_atomic;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Sample steps of the grid, coarse to fine (in units of the smallest spacing).
pub const STEPS: [f64; 4] = [2.0, 1.0, 0.5, 0.25];

/// Opacity thresholds of the culling modes.
pub const THRESHOLDS: [f64; 3] = [0.9, 0.95, 0.99];

/// Timed renders per run after the warm-up; `ms` is their median.
pub const TIMED_FRAMES: usize = 3;

/// The CSV header, exactly the contract's columns.
pub const CSV_HEADER: &str =
    "view,step,cull,threshold,caster,ms,psnr,max_abs,bricks_visible,bytes_read";

/// One setting of the grid: a curve of the plot, run at every step of [`STEPS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    /// `none`, `pof` or `exact` (the `--cull` spelling).
    pub cull: &'static str,
    /// Opacity threshold; `None` for `cull none`, where it has no effect.
    pub threshold: Option<f64>,
    /// `simd` or `scalar` (the `--caster` spelling).
    pub caster: &'static str,
}

impl Setting {
    /// The legend label, e.g. `pof T=0.95 simd`.
    pub fn label(&self) -> String {
        match self.threshold {
            Some(t) => format!("{} T={t} {}", self.cull, self.caster),
            None => format!("{} {}", self.cull, self.caster),
        }
    }
}

/// The grid of settings: `none` with both casters (the scalar caster only there, where
/// it gives the SIMD speed-up without multiplying the slow runs by every threshold), then
/// `pof` (only when POFs exist) and `exact` at every threshold with the SIMD caster.
pub fn settings(has_pofs: bool) -> Vec<Setting> {
    let mut out = vec![
        Setting {
            cull: "none",
            threshold: None,
            caster: "simd",
        },
        Setting {
            cull: "none",
            threshold: None,
            caster: "scalar",
        },
    ];
    let culls: &[&'static str] = if has_pofs {
        &["pof", "exact"]
    } else {
        &["exact"]
    };
    for &cull in culls {
        for t in THRESHOLDS {
            out.push(Setting {
                cull,
                threshold: Some(t),
                caster: "simd",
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
struct Row {
    view: usize,
    step: f64,
    setting: Setting,
    ms: f64,
    psnr: f64,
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
            "{},{},{},{},{},{:.3},{:.3},{:.6},{},{}",
            self.view,
            self.step,
            self.setting.cull,
            t,
            self.setting.caster,
            self.ms,
            self.psnr,
            self.max_abs,
            self.bricks_visible,
            self.bytes_read
        )
    }
}

/// `pofvol sweep`.
pub fn sweep(a: SweepArgs) -> Result<()> {
    let (w, h) = parse_size("--size", &a.size)?;
    let n = threads(a.threads)?;
    if a.views == 0 {
        return Err(Error::new("--views", "must be at least 1"));
    }
    // Check every input before creating anything: a bad store or TF leaves no folder.
    let base = render_args(&a, None);
    let probe = open_scene(&base)?;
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
    let grid = settings(has_pofs);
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
        let vol = DenseVolume::load(probe.renderer.store(), &probe.tf, &probe.k)?;
        let mut rows = Vec::with_capacity(runs);
        for (vi, &(theta, phi)) in views.iter().enumerate() {
            let camera = Camera::new(theta, phi, Projection::Ortho, extent, w, h)?;
            bar.set_message(format!("ref {vi}"));
            let reference = render_reference(
                &vol,
                &probe.tf,
                &probe.k,
                &camera,
                spacing,
                REFERENCE_STEP,
                false,
            );
            check_finite(&reference, &a.store, &format!("reference of view {vi}"))?;
            reference.write_pfm(&a.output.join(format!("ref_view{vi}.pfm")))?;
            bar.inc(1);
            for s in &grid {
                for step in STEPS {
                    bar.set_message(format!("view {vi}"));
                    let args = render_args(&a, Some((theta, phi, step, s)));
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
    println!(
        "{}: {} runs ({} views x {} settings x {} steps); plot {}",
        csv_path.display(),
        rows.len(),
        views.len(),
        grid.len(),
        STEPS.len(),
        svg_path.display()
    );
    Ok(())
}

/// The `pofvol render` flags of one run (or, with `None`, of the probe that validates the
/// store, TF and POFs with render's defaults). Going through `open_scene` means a row of
/// the CSV is exactly what `pofvol render` gives with the same flags.
fn render_args(a: &SweepArgs, run: Option<(f64, f64, f64, &Setting)>) -> RenderArgs {
    let mut r = RenderArgs {
        store: a.store.clone(),
        tf: a.tf.clone(),
        k: None,
        theta: 90.0,
        phi: -90.0,
        ortho: true,
        fov: None,
        size: a.size.clone(),
        step: None,
        cull: None,
        threshold: 0.95,
        pof_combine: "bound".into(),
        pof: None,
        cache_mb: 1024,
        prefetch: crate::render::DEFAULT_PREFETCH,
        threads: a.threads,
        reference: false,
        shade: false,
        caster: "simd".into(),
        curve: "hilbert".into(),
        frames: 0,
        output: a.output.join("unused.png"),
        float: None,
        stats: None,
    };
    if let Some((theta, phi, step, s)) = run {
        r.theta = theta;
        r.phi = phi;
        r.step = Some(step);
        r.cull = Some(s.cull.into());
        // `cull none` ignores the threshold; the default keeps the flags valid.
        r.threshold = s.threshold.unwrap_or(0.95);
        r.caster = s.caster.into();
    }
    r
}

/// One run: a fresh renderer (cold caches), a warm-up frame, then the timed frames.
fn run(
    args: &RenderArgs,
    camera: &Camera,
    reference: &Image,
    view: usize,
    step: f64,
    setting: Setting,
) -> Result<Row> {
    let scene = open_scene(args)?;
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
    if img.pixels.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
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

fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(text.as_bytes()))?;
    Ok(())
}

fn absolute(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| PathBuf::from(p))
        .display()
        .to_string()
}

/// One point of the plot: a setting at one step, averaged over the views.
#[derive(Clone, Copy, Debug)]
struct Point {
    step: f64,
    ms: f64,
    psnr: f64,
}

/// Mean ms and mean PSNR (dB) over the views, per setting (in grid order) and step.
fn mean_curves(rows: &[Row]) -> Vec<(Setting, Vec<Point>)> {
    let mut curves: Vec<(Setting, Vec<Point>)> = Vec::new();
    for r in rows {
        if !curves.iter().any(|(s, _)| *s == r.setting) {
            curves.push((r.setting, Vec::new()));
        }
    }
    for (s, pts) in &mut curves {
        for step in STEPS {
            let of: Vec<&Row> = rows
                .iter()
                .filter(|r| r.setting == *s && r.step == step)
                .collect();
            if of.is_empty() {
                continue;
            }
            let n = of.len() as f64;
            pts.push(Point {
                step,
                ms: of.iter().map(|r| r.ms).sum::<f64>() / n,
                psnr: of.iter().map(|r| r.psnr).sum::<f64>() / n,
            });
        }
    }
    curves
}

/// The non-dominated points, fastest first: each is more accurate than every faster point,
/// so it is the fastest way to reach its accuracy.
fn pareto(curves: &[(Setting, Vec<Point>)]) -> Vec<Point> {
    let mut all: Vec<Point> = curves.iter().flat_map(|(_, p)| p.iter().copied()).collect();
    // Ties in time: the more accurate first, so the less accurate one is dominated.
    all.sort_by(|a, b| a.ms.total_cmp(&b.ms).then(b.psnr.total_cmp(&a.psnr)));
    let mut front: Vec<Point> = Vec::new();
    for p in all {
        let better = match front.last() {
            Some(f) => p.psnr > f.psnr,
            None => true,
        };
        if better {
            front.push(p);
        }
    }
    front
}

/// A colour per setting: blues for no culling, greens for POF culling, reds for the exact
/// oracle, darker for a higher threshold, so related curves read as a family.
fn colour(s: &Setting) -> plotters::style::RGBColor {
    use plotters::style::RGBColor;
    let shade = |t: Option<f64>, ramp: [RGBColor; 3]| match t {
        Some(t) if t < 0.925 => ramp[0],
        Some(t) if t < 0.975 => ramp[1],
        _ => ramp[2],
    };
    match (s.cull, s.caster) {
        ("none", "scalar") => RGBColor(23, 190, 207),
        ("none", _) => RGBColor(31, 119, 180),
        ("pof", _) => shade(
            s.threshold,
            [
                RGBColor(116, 196, 118),
                RGBColor(44, 160, 44),
                RGBColor(0, 90, 30),
            ],
        ),
        _ => shade(
            s.threshold,
            [
                RGBColor(253, 174, 107),
                RGBColor(255, 127, 14),
                RGBColor(200, 30, 30),
            ],
        ),
    }
}

/// Writes the time-vs-PSNR plot of `rows` to `path` (atomically).
fn plot(path: &Path, rows: &[Row], title: &str) -> Result<()> {
    let curves = mean_curves(rows);
    let front = pareto(&curves);
    let mut svg = String::new();
    draw(&mut svg, &curves, &front, title).map_err(|e| Error::new(path.display(), e))?;
    write_text(path, &svg)
}

/// Ticks of a log axis over [lo, hi]: bold (labelled) at 1-2-5 of each decade, or 1-2-3-5,
/// or every integer multiple, whichever first gives five; light at every integer multiple.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let decades = lo.log10().floor() as i32..=hi.log10().ceil() as i32;
    let multiples = |ms: &[f64]| -> Vec<f64> {
        decades
            .clone()
            .flat_map(|d| ms.iter().map(move |m| m * 10f64.powi(d)))
            .filter(|v| (lo..=hi).contains(v))
            .collect()
    };
    let all = multiples(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    // Enough labels to read a value off the axis, few enough not to collide.
    let bold = [&[1.0, 2.0, 5.0][..], &[1.0, 2.0, 3.0, 5.0]]
        .into_iter()
        .map(&multiples)
        .find(|b| b.len() >= 5)
        .unwrap_or_else(|| all.clone());
    (bold, all)
}

/// Draws the plot: the chart on the left, the legend and notes in a panel on the right (so
/// the legend never hides a curve, wherever the points fall).
fn draw(
    svg: &mut String,
    curves: &[(Setting, Vec<Point>)],
    front: &[Point],
    title: &str,
) -> std::result::Result<(), String> {
    use plotters::coord::combinators::BindKeyPoints;
    use plotters::prelude::*;
    let pts = || curves.iter().flat_map(|(_, p)| p.iter());
    // A log axis needs positive bounds; a frame faster than a microsecond is clamped.
    let ms_lo = pts().map(|p| p.ms).fold(f64::INFINITY, f64::min).max(1e-3);
    let ms_hi = pts().map(|p| p.ms).fold(0.0, f64::max).max(ms_lo * 1.01);
    let db_lo = pts().map(|p| p.psnr).fold(f64::INFINITY, f64::min);
    let db_hi = pts().map(|p| p.psnr).fold(f64::NEG_INFINITY, f64::max);
    let pad = ((db_hi - db_lo) * 0.06).max(1.0);
    let (x0, x1) = (ms_lo / 1.25, ms_hi * 1.25);
    let (y0, y1) = (db_lo - pad, db_hi + pad);
    let (bold, light) = log_ticks(x0, x1);

    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let root = SVGBackend::with_string(svg, (1150, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let (left, right) = root.split_horizontally(850);
    let mut chart = ChartBuilder::on(&left)
        .caption(title, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (x0..x1)
                .log_scale()
                .with_key_points(bold)
                .with_light_points(light),
            y0..y1,
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("time per frame, ms (log scale)")
        .y_desc("PSNR against the f64 reference, dB")
        .x_label_formatter(&|v| {
            if *v >= 10.0 {
                format!("{v:.0}")
            } else if *v >= 0.1 {
                format!("{v:.1}")
            } else {
                format!("{v:.3}")
            }
        })
        .y_label_formatter(&|v| format!("{v:.0}"))
        .light_line_style(BLACK.mix(0.06))
        .bold_line_style(BLACK.mix(0.18))
        .draw()
        .map_err(e)?;

    let style = |s: &Setting| {
        let c = colour(s);
        if s.caster == "scalar" {
            c.stroke_width(1)
        } else {
            c.stroke_width(2)
        }
    };
    for (i, (s, p)) in curves.iter().enumerate() {
        let c = colour(s);
        chart
            .draw_series(LineSeries::new(p.iter().map(|q| (q.ms, q.psnr)), style(s)))
            .map_err(e)?;
        chart
            .draw_series(p.iter().map(|q| Circle::new((q.ms, q.psnr), 3, c.filled())))
            .map_err(e)?;
        // Name the steps once, on the first curve: the others run through them in order.
        if i == 0 {
            chart
                .draw_series(p.iter().map(|q| {
                    EmptyElement::at((q.ms, q.psnr))
                        + Text::new(
                            format!("step {}", q.step),
                            (6, 4),
                            ("sans-serif", 12).into_font().color(&c),
                        )
                }))
                .map_err(e)?;
        }
    }
    let black = BLACK.stroke_width(2);
    chart
        .draw_series(DashedLineSeries::new(
            front.iter().map(|q| (q.ms, q.psnr)),
            8,
            5,
            black,
        ))
        .map_err(e)?;
    chart
        .draw_series(
            front
                .iter()
                .map(|q| Circle::new((q.ms, q.psnr), 7, BLACK.stroke_width(1))),
        )
        .map_err(e)?;

    // The legend panel.
    let font = ("sans-serif", 14).into_font();
    let small = ("sans-serif", 12).into_font().color(&BLACK.mix(0.7));
    let mut y = 70;
    right
        .draw(&Text::new(
            "setting (cull, threshold, caster)",
            (0, y - 30),
            font.clone(),
        ))
        .map_err(e)?;
    for (s, _) in curves {
        right
            .draw(&PathElement::new(vec![(0, y), (30, y)], style(s)))
            .map_err(e)?;
        right
            .draw(&Circle::new((15, y), 3, colour(s).filled()))
            .map_err(e)?;
        right
            .draw(&Text::new(s.label(), (40, y - 8), font.clone()))
            .map_err(e)?;
        y += 24;
    }
    right
        .draw(&PathElement::new(vec![(0, y), (9, y)], black))
        .map_err(e)?;
    right
        .draw(&PathElement::new(vec![(21, y), (30, y)], black))
        .map_err(e)?;
    right
        .draw(&Circle::new((15, y), 7, BLACK.stroke_width(1)))
        .map_err(e)?;
    right
        .draw(&Text::new("Pareto front", (40, y - 8), font.clone()))
        .map_err(e)?;
    right
        .draw(&Text::new(
            "(fastest at each accuracy)",
            (40, y + 8),
            small.clone(),
        ))
        .map_err(e)?;
    y += 50;
    for note in [
        "Each point: one setting at one step",
        "(2, 1, 0.5, 0.25 × the smallest spacing),",
        "mean over the views of the median of",
        "3 warm frames and of the PSNR.",
        "",
        "Reference: f64, step 1/16, no culling,",
        "no early termination.",
    ] {
        right
            .draw(&Text::new(note, (0, y), small.clone()))
            .map_err(e)?;
        y += 17;
    }
    root.present().map_err(e)?;
    Ok(())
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
        assert!(settings(false).iter().all(|s| s.cull != "pof"));
        assert_eq!(settings(true).len(), 8);
        assert!(settings(true)
            .iter()
            .all(|s| (s.cull == "none") == s.threshold.is_none()));
    }

    #[test]
    fn pareto_keeps_only_non_dominated_points() {
        let s = settings(false)[0];
        let p = |ms, psnr| Point {
            step: 1.0,
            ms,
            psnr,
        };
        let curves = vec![(
            s,
            vec![p(1.0, 30.0), p(2.0, 25.0), p(3.0, 40.0), p(3.0, 35.0)],
        )];
        let f = pareto(&curves);
        let got: Vec<(f64, f64)> = f.iter().map(|q| (q.ms, q.psnr)).collect();
        assert_eq!(got, vec![(1.0, 30.0), (3.0, 40.0)]);
    }
}
