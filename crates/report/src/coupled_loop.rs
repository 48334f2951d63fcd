//! The coupled-loop study's section and files: `coupled-loop.json`,
//! `coupled-loop.md` and the coupled model file of each unit and calibration.
use crate::{Artifacts, Result};
use gyrowheel_studies::coupled_loop::CoupledLoopStudy;

/// The study as a markdown section.
pub fn markdown(s: &CoupledLoopStudy) -> String {
    let st = &s.settings;
    let mut m = String::new();
    m.push_str("## The coupled estimator calibrated and tested in the closed loop\n\n");
    m.push_str(&format!(
        "Calibration: closed-loop campaigns (RK4, spin and rebalance loops, started on the steady state, ideal sensors) with the table about x_c, y_c and the diagonal, {} table rates each, on a reduced disc grid of {} conditions (φ ∈ {:?}°, {} directions over 360°, ωs ∈ {:?} rad/s), surfaces of degree {} in (φx, φy) and {} in ωs; beside it the steady method on the same grid and the ideal loop on the full disc grid (903 conditions). ",
        st.rates.values().len(),
        s.conditions,
        st.grid.tilts_deg,
        st.grid.directions,
        st.grid.spin_rates,
        st.surfaces.deg_xy,
        st.surfaces.deg_z,
    ));
    m.push_str(&format!(
        "Evaluation: {} closed-loop runs per unit at random conditions over the full disc with ω_cx and ω_cy drawn together (uniform in ±{} rad/s), the case turning about the in-plane axis of the rate vector; settled {} spin periods from the steady state, telemetry averaged over {} spin periods as the sensors report it; each run made under the noise preset and again with ideal sensors. Errors per axis, both axes pooled; the floor is the current-noise floor of docs/noise.md §2 for these runs; the ratio's interval is the 95 % sampling interval of an RMS of 2n errors; *excess* is the RMS of the estimate minus the exact inverse's on the same noisy telemetry (the estimator's own share, free of the noise's sampling). Calibration seed {}; evaluation seeds {:?}: per seed its own condition draws and noise (and its own network set, when the networks are on) on the same calibrations. The paper's networks are scored on the runs whose true condition lies inside the envelope they were trained on (*runs* gives how many).\n\n",
        st.n_eval, st.rate_max, st.settle_periods, st.average_periods, st.seed, st.evaluation_seeds()
    ));
    for u in &s.units {
        m.push_str(&format!(
            "**{}**: RMS / floor over {} evaluation seed(s) of {} runs each\n\n",
            u.unit,
            u.seeds.len(),
            st.n_eval
        ));
        m.push_str("| estimator | RMS / floor per seed | min | median | max | RMS (rad/s) min–max | excess RMS max (rad/s) | noise-free RMS max | runs scored |\n|---|---|---|---|---|---|---|---|---|\n");
        for sp in &u.spread {
            let per: Vec<String> = sp
                .seeds
                .iter()
                .zip(&sp.ratio)
                .map(|(seed, r)| format!("{seed}: {r:.3}"))
                .collect();
            m.push_str(&format!(
                "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3e}–{:.3e} | {:.2e} | {:.2e} | {} |\n",
                sp.name,
                per.join(", "),
                sp.ratio_min,
                sp.ratio_median,
                sp.ratio_max,
                sp.rms_min,
                sp.rms_max,
                sp.excess_rms_max,
                sp.noise_free_rms_max,
                sp.runs
            ));
        }
        m.push('\n');
        for sd in &u.seeds {
            let nets = match &sd.networks {
                Some(n) => format!(
                    "; networks trained with seed {} on the {} ({})",
                    n.training_seed,
                    n.campaign,
                    if n.full_disc {
                        "full disc of directions"
                    } else {
                        "a sector of directions only"
                    }
                ),
                None => String::new(),
            };
            m.push_str(&format!(
                "*{}, seed {}* ({} runs; floor {:.3e} rad/s, σ_ī = {:.3e} A{})\n\n",
                u.unit, sd.seed, sd.n_runs, sd.floor, sd.sigma_mean, nets
            ));
            m.push_str("| estimator | runs | RMS (rad/s) | RMS / floor | 95 % interval | excess RMS (rad/s) | noise-free RMS | noise-free max | noise-free mean (x, y) |\n|---|---|---|---|---|---|---|---|---|\n");
            for e in &sd.estimators {
                m.push_str(&format!(
                    "| {} | {} | {:.3e} | {:.3} | {:.3}–{:.3} | {:.2e} | {:.2e} | {:.2e} | {:.1e}, {:.1e} |\n",
                    e.name,
                    e.runs,
                    e.rms,
                    e.ratio,
                    e.ratio_low,
                    e.ratio_high,
                    e.excess_rms,
                    e.noise_free_rms,
                    e.noise_free_max,
                    e.noise_free_mean.0,
                    e.noise_free_mean.1
                ));
            }
            m.push_str(&format!(
                "\nThe loop's own share without noise (free of surface error): the exact inverse of the ideal loop's map reads the closed loop's telemetry to {:.2e} rad/s RMS; after the closed-loop calibration {:.2e} rad/s is left of it.\n\n",
                sd.loop_share_rms, sd.loop_share_after_rms
            ));
        }
        m.push_str("| calibration | conditions | tests | κ̂ | per-condition fit RMS max (A) | surface residual (rel. max) |\n|---|---|---|---|---|---|\n");
        for c in &u.calibrations {
            m.push_str(&format!(
                "| {} | {} | {} | {:.4} | {:.1e} | {:.1e} |\n",
                c.method,
                c.conditions,
                c.tests,
                c.kappa_identified,
                c.condition_fit_rms_max,
                c.surface_residual_rel_max
            ));
        }
        m.push('\n');
    }
    if let Some(sl) = &s.slew {
        let t = &sl.term;
        m.push_str(&format!(
            "**Slew** ({}, φ = ({:.4}, {:.4}) rad, ωs = {} rad/s; MA(T) on the five streams, τ_f = {:.2} ms; the closed-loop-calibrated coupled estimator). The ω̇_c term measured in the closed loop: D = [[{:.4}, {:.4}], [{:.4}, {:.4}]] A/(rad/s²) against the inertia torque alone J/k_c = {:.4}; as a rate error A⁻¹D = [[{:.2e}, {:.2e}], [{:.2e}, {:.2e}]] s against κ = J/H = {:.2e} s.\n\n",
            sl.unit,
            sl.phi_x,
            sl.phi_y,
            sl.omega_s,
            sl.filter_delay * 1e3,
            t.d[0][0],
            t.d[0][1],
            t.d[1][0],
            t.d[1][1],
            t.inertia_only,
            t.rate_equivalent[0][0],
            t.rate_equivalent[0][1],
            t.rate_equivalent[1][0],
            t.rate_equivalent[1][1],
            t.kappa
        ));
        m.push_str("| axis | ω̇ (rad/s²) | lag (rad/s) | −ω̇ τ_f | −ω̇ τ_f + A⁻¹D ω̇ | lag, with D ω̇ | max error | max error, with D ω̇ | RMS error | RMS error, with D ω̇ | with D ω̇ against ω(t − τ_f): max, RMS |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
        for (k, a) in sl.axes.iter().enumerate() {
            m.push_str(&format!(
                "| {} | {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e}, {:.2e} |\n",
                ["x", "y"][k],
                a.acceleration,
                a.lag,
                a.lag_filter,
                a.lag_predicted,
                a.lag_extended,
                a.max_error,
                a.max_error_extended,
                a.rms_error,
                a.rms_error_extended,
                a.max_residual_extended,
                a.rms_residual_extended
            ));
        }
        m.push('\n');
    }
    m
}

/// Writes coupled-loop.json, coupled-loop.md and `model-<unit>-<method>.ron` (with
/// sidecars).
pub fn write(s: &CoupledLoopStudy, out: &mut Artifacts) -> Result<()> {
    out.json("coupled-loop.json", s)?;
    out.text("coupled-loop.md", &markdown(s))?;
    for (unit, method, m) in &s.models {
        out.text(&format!("model-{unit}-{method}.ron"), &m.to_ron())?;
    }
    Ok(())
}
