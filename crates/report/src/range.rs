//! The range study's files: `range.json`, `range.md` and `range.png` (error against
//! rate magnitude, log scale).
use crate::plot::{self, LinePanel, Series};
use crate::{Artifacts, Result};
use gyrowheel_studies::range::{Cell, RangeStudy};

fn e2(v: f64) -> String {
    format!("{v:.2e}")
}

/// "a" for one value, "a – b" for a spread over seeds.
fn spread(c: &Cell, f: impl Fn(&gyrowheel_studies::Stats) -> f64) -> String {
    let (a, b) = c.spread(f);
    if c.stats.len() == 1 || a == b {
        e2(b)
    } else {
        format!("{} – {}", e2(a), e2(b))
    }
}

fn row(m: &mut String, lead: &str, c: &Cell) {
    m.push_str(&format!(
        "| {lead} | {} | {} | {} | {} |\n",
        c.stats.len(),
        spread(c, |s| s.max_abs),
        spread(c, |s| s.p95_abs),
        spread(c, |s| s.rms),
    ));
}

/// The study as a markdown section.
pub fn markdown(s: &RangeStudy) -> String {
    let mut m = String::new();
    m.push_str("## Beyond the table's range\n\n");
    m.push_str(&format!(
        "Unit `{}`, {} random conditions per cell, seed {}; the networks trained with {} seeds (each column: the smallest – largest over the seeds). Networks: the paper's quadrant grid, evaluated in their quadrant; coupled: the disc grid, evaluated on the full disc. Errors in rad/s; *single-axis*: the axis turned about; *both*: the larger of the two axes. *within*: today's sampling (rates uniform in ± the narrow table's range).\n\n",
        s.unit, s.n_eval, s.seed, s.network_seeds.len()
    ));
    m.push_str("| calibration | table range, rad/s | per-condition second-order fit RMS max, A | κ̂ |\n|---|---|---|---|\n");
    for c in &s.calibrations {
        m.push_str(&format!(
            "| {} | ±{} | {} | {:.4} |\n",
            c.name,
            c.rate_max,
            e2(c.condition_fit_rms_max),
            c.kappa_identified
        ));
    }
    m.push('\n');
    m.push_str("### Error against the rate magnitude\n\n");
    m.push_str("| estimator, calibration, mode, \\|ω\\| | trainings | max | p95 | RMS |\n|---|---|---|---|---|\n");
    for c in s
        .cells
        .iter()
        .filter(|c| c.part == "within" || c.part == "magnitude")
    {
        let r = if c.part == "within" {
            format!("uniform ±{}", c.rate)
        } else {
            format!("{}", c.rate)
        };
        row(
            &mut m,
            &format!("{}, {}, {}, {r}", c.estimator, c.calibration, c.mode),
            c,
        );
    }
    m.push_str("\n### A rate about the spin axis\n\n");
    m.push_str("Both rates uniform in ± the narrow range, ω_cz = ±|ω_cz|; `coupled+z` is given the true ω_cz.\n\n");
    m.push_str("| estimator, \\|ω_cz\\| | trainings | max | p95 | RMS |\n|---|---|---|---|---|\n");
    for c in s.cells.iter().filter(|c| c.part == "omega_z") {
        row(&mut m, &format!("{}, {}", c.estimator, c.omega_z), c);
    }
    m.push_str("\nSensitivity |∂ω̂/∂ω_cz| at ω_cz = 0 (rad/s per rad/s, the larger axis):\n\n");
    m.push_str("| estimator | trainings | max | p95 | RMS |\n|---|---|---|---|---|\n");
    for c in s.cells.iter().filter(|c| c.part == "sensitivity") {
        row(&mut m, &c.estimator, c);
    }
    m.push_str(&format!(
        "\nω_cz terms: per-condition fit RMS max {} A, surface residual max {} of each coefficient's range.\n\n",
        e2(s.z_fit_rms_max),
        e2(s.z_surface_residual_rel_max)
    ));
    m.push_str("### The orders of the current model\n\nAlong random directions at |ω| = r, the degree-4 polynomial through the exact steady currents at t·r, t ∈ {−1, −½, 0, ½, 1}; each term of the larger current divided by the rate gain √|det A| (rad/s).\n\n");
    m.push_str("| direction | r | 2nd max | 3rd max | 4th max |\n|---|---|---|---|---|\n");
    for o in &s.orders {
        m.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            o.direction,
            o.rate,
            e2(o.second.max_abs),
            e2(o.third.max_abs),
            e2(o.fourth.max_abs)
        ));
    }
    m
}

/// The figure: log₁₀ of the largest error against |ω|, per estimator and calibration
/// (networks: the worst seed), one panel per mode.
pub fn figure(s: &RangeStudy, path: &std::path::Path) -> Result<()> {
    let panels: Vec<LinePanel> = ["single-axis", "both"]
        .into_iter()
        .map(|mode| {
            let mut series = Vec::new();
            for est in ["networks", "coupled"] {
                for cal in ["narrow", "wide"] {
                    let points = s
                        .cells
                        .iter()
                        .filter(|c| {
                            c.part == "magnitude"
                                && c.mode == mode
                                && c.estimator == est
                                && c.calibration == cal
                        })
                        .map(|c| (c.rate, c.spread(|st| st.max_abs).1.max(1e-300).log10()))
                        .collect();
                    series.push(Series {
                        label: format!("{est}, {cal} table"),
                        points,
                    });
                }
            }
            LinePanel {
                title: format!("{mode}: largest error"),
                x_label: "|ω|, rad/s".into(),
                y_label: "log10(max error / (rad/s))".into(),
                series,
            }
        })
        .collect();
    plot::line_panels(path, "Error against the rate magnitude", &panels, 2)
}

/// Writes range.json, range.md and range.png (with sidecars).
pub fn write(s: &RangeStudy, out: &mut Artifacts) -> Result<()> {
    out.json("range.json", s)?;
    out.text("range.md", &markdown(s))?;
    out.figure("range.png", |p| figure(s, p))?;
    Ok(())
}
