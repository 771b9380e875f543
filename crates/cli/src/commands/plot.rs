//! The sweep's plot: time per frame against PSNR, one curve per setting through its steps,
//! with the Pareto front dashed (SVG, via plotters).

use super::sweep::{write_text, Row, Setting, STEPS};
use pofvol::error::{Error, Result};
use pofvol::frame::{CasterKind, CullMode};
use std::path::Path;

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
        (CullMode::None, CasterKind::Scalar) => RGBColor(23, 190, 207),
        (CullMode::None, _) => RGBColor(31, 119, 180),
        (CullMode::Pof, _) => shade(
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
pub fn plot(path: &Path, rows: &[Row], title: &str) -> Result<()> {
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
        if s.caster == CasterKind::Scalar {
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
    use crate::commands::sweep::settings;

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
