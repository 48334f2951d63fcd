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
    let _ = writeln!(o, "| unit | max \\|dev\\| | tuned ωs (rad/s) | Eq. (14) RMS | p95 | max | networks RMS | p95 | max | out of envelope |\n|---|---|---|---|---|---|---|---|---|---|");
    for u in &m.units {
        let _ = writeln!(
            o,
            "| {} | {:.1} % | {} | {} | {} | {} | {} | {} | {} | {} |",
            u.name,
            100.0 * u.max_deviation,
            u.tuned_spin_rate
                .map(|w| format!("{w:.1}"))
                .unwrap_or_else(|| "–".into()),
            sci(u.eq14.rms),
            sci(u.eq14.p95_abs),
            sci(u.eq14.max_abs),
            sci(u.networks.rms),
            sci(u.networks.p95_abs),
            sci(u.networks.max_abs),
            u.out_of_envelope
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
    Ok(())
}
