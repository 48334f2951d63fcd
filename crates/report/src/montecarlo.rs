//! The Monte Carlo's section and files: `montecarlo.json`, `montecarlo.md`, the figure.
use crate::{plot, Artifacts, Result};
use gyrowheel_studies::montecarlo::{MonteCarlo, Range3};

fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "–".into()
    }
}

/// The Monte Carlo as a markdown section.
pub fn markdown(m: &MonteCarlo, prefix: &str) -> String {
    use std::fmt::Write as _;
    let s = &m.settings;
    let mut o = String::new();
    let _ = writeln!(o, "## Monte Carlo over units\n");
    let _ = writeln!(
        o,
        "{} units, every parameter deviation (the 11 of model.md §5) uniform in ±{:.0} %, seed {}. Each unit: its own simulated rate table (steady method, paper grid, Eq. 20), its own networks (the pipeline's training settings, {} GA generations), then {} random conditions × 2 (ω_cx alone, ω_cy alone; φ ≤ 4°, λ in the trained quadrant, noise-free steady telemetry). Eq. (14) uses the design values: it cannot be calibrated.\n",
        m.units.len(), 100.0 * s.deviation, m.seed, m.ga_generations, m.n_conditions
    );
    // What a reviewer asks first: does every unit pass, and does the estimate a user
    // gets without truth track the truth.
    let n = m.units.len();
    let _ = writeln!(
        o,
        "- **Acceptance** (p95 ≤ {} and max ≤ {} rad/s single-axis, noise-free): **{} of {} units pass** with the default chain; worst p95 {}, worst max {} rad/s. Kept networks that collapsed (every restart): {} units.",
        sci(s.pass_p95),
        sci(s.pass_max),
        m.passed,
        n,
        sci(m.networks_p95.max),
        sci(m.networks_max.max),
        m.collapsed_kept
    );
    if let (Some(r), Some(w), Some(f)) = (
        m.estimate_ratio,
        m.estimate_within_2x,
        m.estimate_within_2x_fraction,
    ) {
        let _ = writeln!(
            o,
            "- **Accuracy estimate from the campaign alone** (reference-surface method, docs/gaann.md) against the true max: within a factor of 2 on **{w} of {n} units** ({:.0} %); estimated / true max from {:.2} to {:.2} (median {:.2}).{}",
            100.0 * f,
            r.min,
            r.max,
            r.median,
            match (m.estimate_ratio_p95, m.estimate_within_2x_p95) {
                (Some(rp), Some(wp)) => format!(
                    " The p95 estimate against the true p95: within 2× on {wp} of {n} (ratio {:.2} to {:.2}): it runs high.",
                    rp.min, rp.max
                ),
                _ => String::new(),
            }
        );
    }
    if let (Some(p95), Some(mx), Some(wi), Some(pp)) =
        (m.paper_p95, m.paper_max, m.paper_within, m.paper_passed)
    {
        let _ = writeln!(
            o,
            "- **The paper's method as printed** (no physics baseline; the same GA, trainbr, restarts and seed) on the same units: {pp} of {n} pass; per-unit max {} / {} / {} rad/s (min / median / max), p95 {} / {} / {}, within 1e-6 rad/s {:.0} % / {:.0} % / {:.0} %.{}",
            sci(mx.min),
            sci(mx.median),
            sci(mx.max),
            sci(p95.min),
            sci(p95.median),
            sci(p95.max),
            100.0 * wi.min,
            100.0 * wi.median,
            100.0 * wi.max,
            m.paper_estimate_within_2x
                .map(|w| format!(" Its accuracy estimate is within 2× of its true max on {w} of {n} units."))
                .unwrap_or_default()
        );
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "| across units | Eq. (14) p95 | Eq. (14) max | networks p95 | networks max |\n|---|---|---|---|---|");
    for (name, f) in [
        ("min", (|r: &Range3| r.min) as fn(&Range3) -> f64),
        ("median", |r| r.median),
        ("max", |r| r.max),
    ] {
        let _ = writeln!(
            o,
            "| {name} | {} | {} | {} | {} |",
            sci(f(&m.eq14_p95)),
            sci(f(&m.eq14_max)),
            sci(f(&m.networks_p95)),
            sci(f(&m.networks_max))
        );
    }
    let _ = writeln!(
        o,
        "\nThe networks' max |error| is below Eq. (14)'s on {} of {} units (rad/s throughout). For reference, Eq. (14) on the design unit itself (no deviation) at the same conditions: p95 {}, max {}: most of Eq. (14)'s error is its linearization (tilt), the deviations add to it.\n",
        m.networks_better,
        m.units.len(),
        sci(m.eq14_design_unit.p95_abs),
        sci(m.eq14_design_unit.max_abs)
    );
    let paper = s.paper_as_printed;
    let _ = writeln!(
        o,
        "| unit | max \\|dev\\| | tuned ωs (rad/s) | Eq. (14) p95 | max | networks RMS | p95 | max | pass | collapsed restarts | estimated max | est. / true |{} out of envelope |\n|---|---|---|---|---|---|---|---|---|---|---|---|{}---|",
        if paper { " paper as printed p95 | max | its estimate |" } else { "" },
        if paper { "---|---|---|" } else { "" }
    );
    for u in &m.units {
        let _ = writeln!(
            o,
            "| {} | {:.1} % | {} | {} | {} | {} | {} | {} | {} | {}{} | {} | {} |{} {} |",
            u.name,
            100.0 * u.max_deviation,
            u.tuned_spin_rate
                .map(|w| format!("{w:.1}"))
                .unwrap_or_else(|| "–".into()),
            sci(u.eq14.p95_abs),
            sci(u.eq14.max_abs),
            sci(u.networks.rms),
            sci(u.networks.p95_abs),
            sci(u.networks.max_abs),
            if u.pass { "yes" } else { "**no**" },
            u.collapsed_restarts,
            if u.collapsed_kept { " (kept one!)" } else { "" },
            u.estimated_max.map(sci).unwrap_or_else(|| "–".into()),
            u.estimate_ratio
                .map(|r| format!("{r:.2}"))
                .unwrap_or_else(|| "–".into()),
            if paper {
                format!(
                    " {} | {} | {} |",
                    u.paper
                        .map(|p| sci(p.p95_abs))
                        .unwrap_or_else(|| "–".into()),
                    u.paper
                        .map(|p| sci(p.max_abs))
                        .unwrap_or_else(|| "–".into()),
                    u.paper_estimated_max.map(sci).unwrap_or_else(|| "–".into())
                )
            } else {
                String::new()
            },
            u.out_of_envelope
        );
    }
    if s.figures && m.estimate_ratio.is_some() {
        let _ = writeln!(
            o,
            "\n![accuracy estimate against the true error]({prefix}montecarlo_estimate.png)\n"
        );
    }
    if s.figures {
        let _ = writeln!(o, "\n![per-unit errors]({prefix}montecarlo.png)\n");
    }
    o
}

/// Writes montecarlo.json, montecarlo.md and the figure (each with its sidecar).
pub fn write(m: &MonteCarlo, out: &mut Artifacts) -> Result<()> {
    out.json("montecarlo.json", m)?;
    out.text("montecarlo.md", &markdown(m, ""))?;
    if m.settings.figures {
        out.figure("montecarlo.png", |p| {
            plot::unit_bars(
                p,
                &format!(
                    "{} units, deviations ±{:.0} %: per-unit |rate error| (single-axis)",
                    m.units.len(),
                    100.0 * m.settings.deviation
                ),
                "|estimate − true rate| (rad/s)",
                &[
                    plot::UnitBars {
                        label: "Eq. (14), design values".into(),
                        values: m
                            .units
                            .iter()
                            .map(|u| (u.eq14.p95_abs, u.eq14.max_abs))
                            .collect(),
                    },
                    plot::UnitBars {
                        label: "networks, calibrated per unit".into(),
                        values: m
                            .units
                            .iter()
                            .map(|u| (u.networks.p95_abs, u.networks.max_abs))
                            .collect(),
                    },
                ],
            )
        })?;
    }
    if m.settings.figures && m.estimate_ratio.is_some() {
        out.figure("montecarlo_estimate.png", |p| {
            let mut groups = vec![plot::Series {
                label: "default chain".into(),
                points: m
                    .units
                    .iter()
                    .filter_map(|u| u.estimated_max.map(|e| (u.networks.max_abs, e)))
                    .collect(),
            }];
            if m.settings.paper_as_printed {
                groups.push(plot::Series {
                    label: "paper as printed".into(),
                    points: m
                        .units
                        .iter()
                        .filter_map(|u| {
                            u.paper_estimated_max
                                .zip(u.paper)
                                .map(|(e, s)| (s.max_abs, e))
                        })
                        .collect(),
                });
            }
            plot::estimate_vs_truth(
                p,
                &format!(
                    "{} units: accuracy estimate (campaign only) against the true max",
                    m.units.len()
                ),
                "true max |single-axis rate error| (rad/s)",
                "estimated max (rad/s)",
                &groups,
            )
        })?;
    }
    Ok(())
}
