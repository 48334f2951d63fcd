//! Figures of the noise study and the Monte Carlo (plotters, bitmap backend, the
//! bundled DejaVu Sans font). Each figure is drawn to a temporary file beside the
//! target and renamed into place.
use anyhow::{anyhow, Context as _, Result};
use plotters::prelude::*;
use std::path::Path;

use crate::evaluate::plot::{color, font};

fn e<E: std::fmt::Display>(err: E) -> anyhow::Error {
    anyhow!("{err}")
}

fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    font()?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "figure.png".into());
    let tmp = path.with_file_name(format!(
        ".{}.tmp-{}.png",
        name.trim_end_matches(".png"),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        {
            let root = BitMapBackend::new(&tmp, size).into_drawing_area();
            root.fill(&WHITE).map_err(e)?;
            draw(&root)?;
            root.present().map_err(e)?;
        }
        std::fs::rename(&tmp, path)?;
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("{}: cannot draw the figure", path.display()))
}

fn tick(v: f64) -> String {
    if v.abs() < 1e-18 {
        "0".into()
    } else {
        format!("{v:.1e}")
    }
}

/// A histogram of `values` (already scaled to the axis unit) with vertical marks
/// (label, x) drawn as dashed lines.
pub fn histogram_with_marks(
    path: &Path,
    caption: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
    marks: &[(String, f64)],
) -> Result<()> {
    let h = crate::evaluate::plot::histogram(values, bins);
    let mut lo = h.first().map(|b| b.0).unwrap_or(-1.0);
    let mut hi = h.last().map(|b| b.1).unwrap_or(1.0);
    for (_, m) in marks {
        lo = lo.min(*m);
        hi = hi.max(*m);
    }
    let pad = 0.05 * (hi - lo).max(1e-300);
    let (lo, hi) = (lo - pad, hi + pad);
    let ymax = h.iter().map(|b| b.2).max().unwrap_or(1).max(1) as f64 * 1.12;
    render(path, (900, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, 0.0..ymax)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("number of runs")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(("sans-serif", 14))
            .x_labels(7)
            .draw()
            .map_err(e)?;
        let fill = color(0).mix(0.7).filled();
        chart
            .draw_series(
                h.iter()
                    .map(|&(a, b, c)| Rectangle::new([(a, 0.0), (b, c as f64)], fill)),
            )
            .map_err(e)?;
        for (k, (label, x)) in marks.iter().enumerate() {
            let c = color(1 + k / 2);
            let x = *x;
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x, 0.0), (x, ymax)],
                    8,
                    5,
                    c.stroke_width(2),
                ))
                .map_err(e)?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        if !marks.is_empty() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(e)?;
        }
        Ok(())
    })
}

/// One named curve of a log-log plot; `dashed` for a model line, else points joined.
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
}

/// A log-log line plot.
pub fn loglog(
    path: &Path,
    caption: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<()> {
    let pos = |f: fn(&(f64, f64)) -> f64| {
        curves
            .iter()
            .flat_map(|c| c.points.iter().map(f))
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)))
    };
    let (x0, x1) = pos(|p| p.0);
    let (y0, y1) = pos(|p| p.1);
    anyhow::ensure!(x0.is_finite() && y0.is_finite(), "nothing positive to plot");
    let (x0, x1) = (x0 / 1.3, x1 * 1.3);
    let (y0, y1) = (y0 / 2.0, y1 * 2.0);
    render(path, (900, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .x_labels(6)
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        for (k, c) in curves.iter().enumerate() {
            let col = color(k);
            let pts: Vec<(f64, f64)> = c
                .points
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
                .collect();
            if c.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 8, 5, col.stroke_width(2)))
                    .map_err(e)?
                    .label(c.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                    });
            } else {
                chart
                    .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                    .map_err(e)?
                    .label(c.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(e)?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        Ok(())
    })
}

/// Per-unit bars on a log scale: for each unit index and each group, a vertical line
/// from p95 to max with a marker at p95 and at max.
pub struct UnitBars {
    pub label: String,
    /// (p95, max) per unit.
    pub values: Vec<(f64, f64)>,
}

/// The Monte Carlo figure: per-unit p95..max of |error| of each estimator, log scale.
pub fn unit_bars(path: &Path, caption: &str, y_label: &str, groups: &[UnitBars]) -> Result<()> {
    let n = groups.iter().map(|g| g.values.len()).max().unwrap_or(0);
    anyhow::ensure!(n > 0, "no units to plot");
    let all: Vec<f64> = groups
        .iter()
        .flat_map(|g| g.values.iter().flat_map(|v| [v.0, v.1]))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    anyhow::ensure!(!all.is_empty(), "nothing positive to plot");
    let y0 = all.iter().copied().fold(f64::INFINITY, f64::min) / 3.0;
    let y1 = all.iter().copied().fold(0.0, f64::max) * 30.0;
    let ng = groups.len().max(1) as f64;
    render(path, (1000, 620), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), (y0..y1).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("unit")
            .y_desc(y_label)
            .x_label_formatter(&|v| format!("{}", v.round() as i64 + 1))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        for (gi, g) in groups.iter().enumerate() {
            let col = color(gi);
            let off = (gi as f64 - (ng - 1.0) / 2.0) * 0.25;
            let pos: Vec<(f64, (f64, f64))> = g
                .values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.0 > 0.0 && v.1 > 0.0 && v.1.is_finite())
                .map(|(k, &v)| (k as f64 + off, v))
                .collect();
            chart
                .draw_series(pos.iter().map(|&(x, (a, b))| {
                    PathElement::new(vec![(x, a), (x, b)], col.stroke_width(2))
                }))
                .map_err(e)?
                .label(format!("{} (● p95 … ▲ max)", g.label))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3))
                });
            chart
                .draw_series(
                    pos.iter()
                        .map(|&(x, (a, _))| Circle::new((x, a), 4, col.filled())),
                )
                .map_err(e)?;
            chart
                .draw_series(
                    pos.iter()
                        .map(|&(x, (_, b))| TriangleMarker::new((x, b), 6, col.filled())),
                )
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        Ok(())
    })
}
