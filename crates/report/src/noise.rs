//! The noise study's section and files: `noise.json`, `noise.md`, the figures.
use crate::{plot, Artifacts, Result};
use gyrowheel_studies::noise::{NoiseStudy, WindowPoint};

fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "–".into()
    }
}

/// The study as a markdown section (for the report).
pub fn markdown(st: &NoiseStudy, prefix: &str) -> String {
    use std::fmt::Write as _;
    let s = &st.settings;
    let m = &s.sensors;
    let f = &st.floor;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "## Sensor noise: the rate error against the current-noise floor\n"
    );
    let _ = writeln!(
        o,
        "Unit `{}`; {} random conditions (φ ≤ 4°, λ in the trained quadrant, ωs in the spin range, rate uniform in ±{} rad/s), single-axis (ω_cx alone, then ω_cy alone): {} closed-loop runs with the sensors on, seed {}. Each run starts {} and settles {} spin periods at its table rate, then the telemetry is averaged over {} spin periods ({} samples, {:.3}–{:.3} s).\n",
        st.unit, st.n_conditions, s.rate_max, st.n_runs, st.seed, match s.start { gyrowheel_ratetable::sim::Start::Steady => "on the exact periodic steady state of the ideal loop (controller states consistent with it)", _ => "from rest (loops at rest, spun up at the commanded tilt)" }, s.settle_periods, s.average_periods, f.samples, st.window_seconds.0, st.window_seconds.1
    );
    let _ = writeln!(o, "| sensor | preset |\n|---|---|");
    let _ = writeln!(
        o,
        "| tilt pick-off noise / resolution | {} / {} rad |",
        sci(m.tilt_noise),
        sci(m.tilt_resolution)
    );
    let _ = writeln!(
        o,
        "| tilt-rate signal noise | {} rad/s |",
        sci(m.tilt_rate_noise)
    );
    let _ = writeln!(
        o,
        "| spin-rate noise / encoder resolution | {} rad/s / {} rad |",
        sci(m.spin_rate_noise),
        sci(m.spin_angle_resolution)
    );
    let _ = writeln!(
        o,
        "| coil-current noise / ADC step | {} / {} A |",
        sci(m.current_noise),
        sci(m.current_resolution)
    );
    let _ = writeln!(
        o,
        "| sample rate | {:.0}–{:.0} Hz ({} per spin period) |\n",
        st.sample_rate_hz.0, st.sample_rate_hz.1, s.steps_per_period
    );
    let _ = writeln!(
        o,
        "**Floor.** σ_eff = √(σ_i² + Δ²/12) = √({}² + {}²) = {} A per sample ({}); over N = {} samples σ_ī = σ_eff/√N = {} A; × k = k_c(φ)/h_s(ωs) (Eq. 15; {:.4}…{:.4} (rad/s)/A over the runs) gives a floor of **{} rad/s RMS** over the runs. Direct Monte Carlo of the averaging ({} windows): {} A against {} A derived (ratio {:.3}, ± {:.1} % sampling error).\n",
        sci(f.sigma_i), sci(f.sigma_quantization), sci(f.sigma_eff),
        if f.dithered { "σ_i ≥ Δ/2: the quantization error is white" } else { "σ_i < Δ/2: NOT dithered, the quantization error is not white and the floor formula does not hold" },
        f.samples, sci(f.sigma_mean), st.rate_gain.0, st.rate_gain.1, sci(st.floor_rms),
        st.floor_check.trials, sci(st.floor_check.measured_rms), sci(st.floor_check.derived), st.floor_check.ratio, 100.0 * st.floor_check.relative_standard_error
    );
    let _ = writeln!(o, "| estimator | error RMS | mean | max abs | RMS / floor | without the current sensor (RMS) | current sensor alone (RMS) |\n|---|---|---|---|---|---|---|");
    for e in &st.estimators {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {:.3} | {} | {} |",
            e.estimator,
            sci(e.reported.rms),
            sci(e.reported.mean),
            sci(e.reported.max_abs),
            e.ratio_to_floor,
            sci(e.no_current_sensor.rms),
            sci(e.current_sensor_only.rms)
        );
    }
    let a = &st.acceptance;
    let _ = writeln!(
        o,
        "\n**Acceptance** (within 1.5× of the floor): {} gives {} rad/s RMS against the floor {} rad/s: ratio **{:.3}** (95 % interval {:.3}–{:.3}), {}.\n",
        a.estimator, sci(a.rms), sci(a.floor_rms), a.ratio, a.ratio_interval.0, a.ratio_interval.1,
        if a.pass { "**pass**" } else { "**FAIL**" }
    );
    if let Some(n) = &st.networks {
        let _ = writeln!(
            o,
            "The networks ({}; {}, {} GA generations) have a noise-free model error of {} rad/s RMS (max {}) at the same conditions; with the noise their error is {} rad/s RMS, against √(model² + exact-inverse²) = {} rad/s if the two add independently. {} of {} runs had reported telemetry outside their envelope (flagged, still estimated).\n",
            n.campaign,
            n.train_settings,
            n.ga_generations,
            sci(n.noise_free.rms),
            sci(n.noise_free.max_abs),
            sci(st.estimators.get(2).map(|e| e.reported.rms).unwrap_or(f64::NAN)),
            sci(n.independent_rms),
            st.out_of_envelope,
            st.n_runs
        );
    }
    if !st.shares.is_empty() {
        let _ = writeln!(o, "**Shares** (same conditions, one sensor group noisy at a time; exact inverse unless stated):\n");
        let _ = writeln!(o, "| sensors | error RMS | RMS / floor | with true tilt and spin as inputs (RMS) | Eq. (18) exact (RMS) | networks (RMS) |\n|---|---|---|---|---|---|");
        for sh in &st.shares {
            let _ = writeln!(
                o,
                "| {} | {} | {:.3} | {} | {} | {} |",
                sh.variant,
                sci(sh.inverse.rms),
                sh.ratio_to_floor,
                sci(sh.inverse_true_inputs.rms),
                sci(sh.exact.rms),
                sh.networks
                    .map(|n| sci(n.rms))
                    .unwrap_or_else(|| "–".into())
            );
        }
        let _ = writeln!(o);
    }
    if !st.windows.is_empty() {
        let _ = writeln!(
            o,
            "**Window sweep** ({} conditions × 2 axes, exact inverse):\n",
            s.n_window_conditions
        );
        let _ = writeln!(o, "| window (spin periods) | samples | error RMS | floor | RMS / floor | without the current sensor | Eq. (18) exact |\n|---|---|---|---|---|---|---|");
        for w in &st.windows {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {:.3} | {} | {} |",
                w.periods,
                w.samples,
                sci(w.inverse.rms),
                sci(w.floor_rms),
                w.ratio_to_floor,
                sci(w.inverse_no_current_sensor.rms),
                sci(w.exact.rms)
            );
        }
        let _ = writeln!(o);
    }
    if s.figures {
        let _ = writeln!(o, "![errors]({prefix}noise_hist.png)\n");
        if !st.windows.is_empty() {
            let _ = writeln!(o, "![window]({prefix}noise_window.png)\n");
        }
    }
    o
}

/// Writes the figures.
pub fn figures(st: &NoiseStudy, out: &mut Artifacts) -> Result<()> {
    let v: Vec<f64> = st.runs.iter().map(|r| r.inverse).collect();
    out.figure("noise_hist.png", |p| {
        plot::histogram_with_marks(
            p,
            &format!(
                "Rate error under the sensor preset, exact inverse ({} runs, window {} periods)",
                st.n_runs, st.settings.average_periods
            ),
            "estimate − true rate (rad/s)",
            &v,
            st.settings.histogram_bins,
            &[
                ("−floor (current noise)".to_string(), -st.floor_rms),
                ("+floor (current noise)".to_string(), st.floor_rms),
                (
                    format!("−RMS measured ({:.2}× floor)", st.acceptance.ratio),
                    -st.acceptance.rms,
                ),
                ("+RMS measured".to_string(), st.acceptance.rms),
            ],
        )
    })?;
    if !st.windows.is_empty() {
        let pts = |f: fn(&WindowPoint) -> f64| -> Vec<(f64, f64)> {
            st.windows
                .iter()
                .map(|w| (w.periods as f64, f(w)))
                .collect()
        };
        out.figure("noise_window.png", |p| {
            plot::loglog(
                p,
                "Rate-error RMS against the averaging window",
                "averaging window (spin periods)",
                "rate-error RMS (rad/s)",
                &[
                    plot::Curve {
                        label: "measured, exact inverse".into(),
                        points: pts(|w| w.inverse.rms),
                        dashed: false,
                        // Eq. (18) with exact coefficients lies on it.
                        ring: true,
                    },
                    plot::Curve {
                        label: "without the current sensor".into(),
                        points: pts(|w| w.inverse_no_current_sensor.rms),
                        dashed: false,
                        ring: false,
                    },
                    plot::Curve {
                        label: "Eq. (18), exact coefficients".into(),
                        points: pts(|w| w.exact.rms),
                        dashed: false,
                        ring: false,
                    },
                    plot::Curve {
                        label: "derived current-noise floor k·σ_eff/√N".into(),
                        points: pts(|w| w.floor_rms),
                        dashed: true,
                        ring: false,
                    },
                ],
            )
        })?;
    }
    Ok(())
}

/// Writes noise.json, noise.md and the figures (each with its sidecar).
pub fn write(st: &NoiseStudy, out: &mut Artifacts) -> Result<()> {
    out.json("noise.json", st)?;
    out.text("noise.md", &markdown(st, ""))?;
    if st.settings.figures {
        figures(st, out)?;
    }
    Ok(())
}
