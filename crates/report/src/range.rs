//! The range study's files: `range.json`, `range.md` and `range.png` (error against
//! rate magnitude, log scale).
use crate::plot::{self, LinePanel, Series};
use crate::{Artifacts, Result};
use gyrowheel_studies::evaluate::RateMode;
use gyrowheel_studies::range::{Cell, RangeStudy};
use gyrowheel_studies::range_loop::{LoopCell, RangeLoop};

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
    if let Some(l) = &s.closed_loop {
        m.push_str(&closed_loop_markdown(l));
    }
    m
}

fn lspread(c: &LoopCell, f: impl Fn(&gyrowheel_studies::Stats) -> f64) -> String {
    let (a, b) = c.spread(f);
    if c.stats.len() == 1 || a == b {
        e2(b)
    } else {
        format!("{} – {}", e2(a), e2(b))
    }
}

/// The closed-loop part as a markdown subsection.
pub fn closed_loop_markdown(l: &RangeLoop) -> String {
    let s = &l.settings;
    let mut m = String::new();
    m.push_str("\n### The closed loop past the table's range\n\n");
    m.push_str(&format!(
        "{} conditions per sector (networks: quadrant, coupled: disc) for each mode and |ω|; each run starts on the steady state, settles {} spin periods and averages {} ({} RK4 steps per period), noise-free and under the noise preset (σ_ī = {} A per window mean); *clipped*: the preset's current readings clipped to ±{} A. Errors in rad/s, the range study's metric; *steady*: the ideal loop's steady state at the same condition and rate; *loop − steady*: the metric of the estimate's change from the steady to the noise-free loop telemetry. The preset RMS is given with its 95 % sampling interval (± 1.96/√(2n) relative, n runs).\n\n",
        l.n_conditions, s.settle_periods, s.average_periods, s.steps_per_period, e2(l.sigma_mean), s.adc_full_scale
    ));
    m.push_str("| estimator, calibration, mode, \\|ω\\|, sector | steady max | loop max | loop − steady max | preset RMS (95 %) | preset max | clipped max |\n|---|---|---|---|---|---|---|\n");
    type Key = (String, String, String, RateMode, f64);
    let keys: Vec<Key> = {
        let mut v: Vec<Key> = Vec::new();
        for c in &l.cells {
            let k = (
                c.sector.clone(),
                c.estimator.clone(),
                c.calibration.clone(),
                c.mode,
                c.rate,
            );
            if !v.contains(&k) {
                v.push(k);
            }
        }
        v
    };
    for (sector, est, cal, mode, rate) in &keys {
        let get = |t: &str| l.cell_in(sector, est, cal, *mode, *rate, t);
        let (Some(st), Some(lp), Some(pr), Some(cl), Some(d)) = (
            get("steady"),
            get("loop"),
            get("preset"),
            get("preset-clipped"),
            get("loop-minus-steady"),
        ) else {
            continue;
        };
        let (a, b) = pr.rms_interval;
        m.push_str(&format!(
            "| {est}, {cal}, {mode}, {rate}, {sector} | {} | {} | {} | {} ({} – {}) | {} | {} |\n",
            lspread(st, |x| x.max_abs),
            lspread(lp, |x| x.max_abs),
            lspread(d, |x| x.max_abs),
            lspread(pr, |x| x.rms),
            e2(a),
            e2(b),
            lspread(pr, |x| x.max_abs),
            lspread(cl, |x| x.max_abs),
        ));
    }
    m.push_str("\nThe current-noise floor of the disc runs, σ_ī √(mean ‖J⁻¹‖²_F/2), rad/s: ");
    let f: Vec<String> = l
        .floor
        .iter()
        .map(|(mode, r, v)| format!("{mode} {r}: {}", e2(*v)))
        .collect();
    m.push_str(&f.join("; "));
    m.push_str(".\n\n**The loop itself** (both sectors pooled; noise-free unless marked): *share* = the exact inverse of the ideal loop's map on the loop's telemetry minus the true ω; *rate part* = the share minus the same reading of the loop at ω = 0 at the same condition; k Δī = the rate gain (Eq. 15) times max(|ī_loop − ī_steady|) of the two axes; tilt deviation = max |φ_c − φ| over the window; peak = max(|i_x|, |i_y|) applied over the run; settling = k |ī(second half) − ī(first half)| of the window.\n\n");
    m.push_str("| mode, \\|ω\\| | runs | share RMS | share max | share mean | rate part RMS | rate part max | k Δī RMS | tilt dev. max, rad | preset | peak current, A | steady mean max, A | runs > FS | readings > FS max | settling max |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for b in &l.behaviour {
        m.push_str(&format!(
            "| {}, {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {} | {:.1} % | {} |\n",
            b.mode,
            b.rate,
            b.runs,
            e2(b.share.rms),
            e2(b.share.max_abs),
            e2(b.share_mean_signed),
            e2(b.share_increment.rms),
            e2(b.share_increment.max_abs),
            e2(b.share_gain.rms),
            e2(b.tilt_deviation_max),
            e2(b.tilt_deviation_max_noisy),
            b.peak_current,
            b.steady_mean_current_max,
            b.runs_beyond_full_scale,
            100.0 * b.readings_beyond_full_scale_max,
            e2(b.settling.max_abs),
        ));
    }
    m.push_str("\nOrder in |ω| between consecutive magnitudes, log(s₂/s₁)/log(r₂/r₁) of the RMS:\n\n| mode | r₁ → r₂ | share | rate part |\n|---|---|---|---|\n");
    for o in &l.share_order {
        m.push_str(&format!(
            "| {} | {} → {} | {:.2} | {:.2} |\n",
            o.mode, o.from, o.to, o.share, o.increment
        ));
    }
    m
}

/// The figure: log₁₀ of the largest error against |ω|, per estimator and calibration
/// (networks: the worst seed), one panel per mode.
pub fn figure(s: &RangeStudy, path: &std::path::Path) -> Result<()> {
    let panels: Vec<LinePanel> = [RateMode::SingleAxis, RateMode::Both]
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
