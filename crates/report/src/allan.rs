//! The Allan deviation's files: `allan.csv`, the log-log figure.
use crate::{anyhow, Result};
use gyrowheel_io::{Cell, TableWriter};
use gyrowheel_studies::allan::{AllanDeviation, Reading};
use gyrowheel_studies::allan_run::{Analysis, ColumnTerms};
use plotters::prelude::*;
use std::path::Path;

/// The log-log figure: σ(τ) with its interval per column, and the N/√τ and K√(τ/3)
/// lines read off (dashed: estimates only). Drawn to a temporary file, then renamed.
pub fn plot(
    path: &Path,
    title: &str,
    curves: &[(String, AllanDeviation, ColumnTerms)],
) -> Result<()> {
    let pts = curves.iter().flat_map(|c| c.1.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for p in pts.filter(|p| p.sigma > 0.0) {
        x0 = x0.min(p.tau);
        x1 = x1.max(p.tau);
        y0 = y0.min(p.lower.max(p.sigma * 1e-3));
        y1 = y1.max(p.upper);
    }
    if !(x1 > 0.0 && y1 > 0.0) {
        return Err(anyhow!(
            "{}: nothing to plot (σ is zero everywhere)",
            path.display()
        ));
    }
    let (x0, x1) = (x0 / 1.5, x1 * 1.5);
    let (y0, y1) = (y0 / 2.0, y1 * 2.0);
    crate::plot::render(path, (900, 650), |root| {
        {
            let mut chart = ChartBuilder::on(root)
                .caption(title, ("sans-serif", 20))
                .margin(14)
                .x_label_area_size(46)
                .y_label_area_size(86)
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc("cluster time τ (s)")
                .y_desc("Allan deviation σ(τ) (rad/s)")
                .x_label_formatter(&|v| format!("{v:.0e}"))
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            for (k, (name, a, t)) in curves.iter().enumerate() {
                let c = crate::plot::distinct(k, curves.len());
                let good: Vec<_> = a.points.iter().filter(|p| p.sigma > 0.0).collect();
                chart
                    .draw_series(LineSeries::new(
                        good.iter().map(|p| (p.tau, p.sigma)),
                        c.stroke_width(2),
                    ))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
                chart
                    .draw_series(good.iter().map(|p| {
                        ErrorBar::new_vertical(
                            p.tau,
                            p.lower.max(y0),
                            p.sigma,
                            p.upper,
                            c.filled(),
                            6,
                        )
                    }))
                    .map_err(|e| anyhow!("{e}"))?;
                // The lines sampled at 41 cluster times across the frame, clipped to it.
                let line = |f: &dyn Fn(f64) -> Option<f64>| -> Vec<(f64, f64)> {
                    (0..=40)
                        .map(|i| x0 * (x1 / x0).powf(i as f64 / 40.0))
                        .filter_map(|x| f(x).map(|y| (x, y)))
                        .filter(|&(_, y)| y >= y0 && y <= y1)
                        .collect()
                };
                if t.arw.reading == Reading::Estimate {
                    let n = t.arw.value;
                    chart
                        .draw_series(DashedLineSeries::new(
                            line(&|x| t.arw_line(x)),
                            6,
                            4,
                            c.mix(0.6).stroke_width(1),
                        ))
                        .map_err(|e| anyhow!("{e}"))?
                        .label(format!("{name}: N = {n:.2e} rad/√s"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], c.mix(0.6))
                        });
                }
                if t.rrw.reading == Reading::Estimate {
                    let kk = t.rrw.value;
                    chart
                        .draw_series(DashedLineSeries::new(
                            line(&|x| t.rrw_line(x)),
                            2,
                            4,
                            c.mix(0.6).stroke_width(1),
                        ))
                        .map_err(|e| anyhow!("{e}"))?
                        .label(format!("{name}: K = {kk:.2e} rad/s/√s"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], c.mix(0.6))
                        });
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 13))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
        Ok(())
    })
}

/// `allan.csv`: column, m, τ, σ, lower, upper, EDF, noise type, tail (past T/10).
pub fn csv_of(an: &Analysis) -> TableWriter {
    let mut w = TableWriter::new(&[
        "column", "m", "tau", "sigma", "lower", "upper", "edf", "noise", "tail",
    ]);
    for (name, a, _) in &an.curves {
        for p in &a.points {
            w.push(&[
                Cell::S(name),
                Cell::U(p.m as u64),
                Cell::F(p.tau),
                Cell::F(p.sigma),
                Cell::F(p.lower),
                Cell::F(p.upper),
                Cell::F(p.edf),
                Cell::S(p.noise.name()),
                Cell::U(p.tail as u64),
            ]);
        }
    }
    w
}
