//! The datasheet's files: `datasheet.md` in the form of a gyro test report (IEEE Std
//! 952-1997 / 1554-2005, and 813-1988 for a dynamically tuned gyro where it fits),
//! `datasheet.json` (every number, the version, seed and settings), and its figures.
//! Renders only: every figure is computed by `gyrowheel_studies::study::datasheet`.
use crate::plot::{self, Curve, LinePanel, Series};
use crate::{Artifacts, Result};
use gyrowheel_studies::allan::Reading;
use gyrowheel_studies::allan_run::{ColumnTerms, Datasheet as Units};
use gyrowheel_studies::study::datasheet::{Cost, Datasheet, Spread};
use std::fmt::Write as _;
use std::path::Path;

const DEG_H: f64 = 3600.0 * 180.0 / std::f64::consts::PI;

fn term(t: &gyrowheel_studies::allan::Term, d: &Units, si: &str) -> String {
    match t.reading {
        Reading::Estimate => format!(
            "{:.3e} [{:.3e}, {:.3e}] {si} = {:.3e} [{:.3e}, {:.3e}] {}",
            t.value, t.lower, t.upper, d.value, d.lower, d.upper, d.unit
        ),
        _ => format!(
            "≤ {:.3e} {si} = ≤ {:.3e} {} (bound)",
            t.bound, d.bound, d.unit
        ),
    }
}

fn spread(s: &Spread, scale: f64, unit: &str) -> String {
    format!(
        "{:+.3e} ± {:.2e} (range {:+.3e} … {:+.3e}) {unit}, {} values",
        s.mean * scale,
        s.std * scale,
        s.min * scale,
        s.max * scale,
        s.count
    )
}

/// The headline rows (the pipeline's summary table, and the datasheet's first table).
pub fn summary_table(d: &Datasheet) -> String {
    let mut m = String::new();
    let (x, y) = (&d.scale[0], &d.scale[1]);
    let _ = writeln!(m, "| parameter | x | y | unit |\n|---|---|---|---|");
    let _ = writeln!(
        m,
        "| rated range | ±{} | ±{} | rad/s |",
        d.settings.range, d.settings.range
    );
    let _ = writeln!(
        m,
        "| converter limit (a coil current at ±{} A) | {:.4} | {:.4} | rad/s |",
        d.settings.current_full_scale, x.clip_rate, y.clip_rate
    );
    let _ = writeln!(
        m,
        "| scale factor error (S − 1) | {:+.3} | {:+.3} | ppm |",
        x.scale_factor_error_ppm, y.scale_factor_error_ppm
    );
    let _ = writeln!(
        m,
        "| scale-factor nonlinearity | {:.1} | {:.1} | ppm of full scale |",
        x.nonlinearity_ppm, y.nonlinearity_ppm
    );
    let _ = writeln!(
        m,
        "| scale-factor asymmetry | {:+.1} | {:+.1} | ppm |",
        x.asymmetry_ppm, y.asymmetry_ppm
    );
    let _ = writeln!(
        m,
        "| bias at the test condition | {:+.3} | {:+.3} | °/h |",
        x.bias * DEG_H,
        y.bias * DEG_H
    );
    let _ = writeln!(
        m,
        "| bias spread over the envelope (std) | {:.3} | {:.3} | °/h |",
        d.envelope_spread[0].std * DEG_H,
        d.envelope_spread[1].std * DEG_H
    );
    let _ = writeln!(
        m,
        "| cross-axis sensitivity | {:+.0} | {:+.0} | ppm |",
        x.cross_axis * 1e6,
        y.cross_axis * 1e6
    );
    let _ = writeln!(
        m,
        "| sensing-axis misalignment | {:+.3} | {:+.3} | mrad |",
        d.misalignment.x * 1e3,
        d.misalignment.y * 1e3
    );
    if let Some(dy) = &d.dynamics {
        let c = &dy.channel;
        let _ = writeln!(
            m,
            "| −3 dB bandwidth ({}) | {} | {} | Hz |",
            c.channel.filter_name,
            c.bandwidth[0].text(),
            c.bandwidth[1].text()
        );
        let _ = writeln!(
            m,
            "| group delay at DC | {:.1} | {:.1} | ms |",
            c.group_delay[0] * 1e3,
            c.group_delay[1] * 1e3
        );
    }
    let t = &d.noise.analysis.terms;
    if t.len() == 2 {
        let n = |c: &ColumnTerms| match c.arw.reading {
            Reading::Estimate => format!("{:.2e}", c.arw_datasheet.value),
            _ => format!("≤ {:.2e}", c.arw_datasheet.bound),
        };
        let b = |c: &ColumnTerms| match c.bias_instability.reading {
            Reading::Estimate => format!("{:.2e}", c.bias_instability_datasheet.value),
            _ => format!("≤ {:.2e}", c.bias_instability_datasheet.bound),
        };
        let _ = writeln!(
            m,
            "| angle random walk N | {} | {} | °/√h |",
            n(&t[0]),
            n(&t[1])
        );
        let _ = writeln!(
            m,
            "| bias instability B | {} | {} | °/h |",
            b(&t[0]),
            b(&t[1])
        );
    }
    let _ = writeln!(
        m,
        "| scale factor, unit to unit, each unit calibrated on its own (std, {} units{}) | {:.2} | {:.2} | ppm |",
        d.unit_spread[2].count,
        if d.reduced_training { ", reduced training" } else { "" },
        d.unit_spread[2].std,
        d.unit_spread[3].std
    );
    let _ = writeln!(
        m,
        "| bias, unit to unit, each unit calibrated on its own (std) | {:.3} | {:.3} | °/h |",
        d.unit_spread[0].std * DEG_H,
        d.unit_spread[1].std * DEG_H
    );
    m
}

/// The pipeline report's section: the summary table of the design unit's datasheet
/// (empty without one).
pub fn pipeline_section(d: Option<&Datasheet>) -> String {
    let Some(d) = d else {
        return String::new();
    };
    let mut m = format!(
        "\n## Datasheet (summary)\n\nUnit `{}`, estimator `{}`, a reduced datasheet (`cargo xtask datasheet` writes the full one as a test report; docs/datasheet.md): steady states over ±{} rad/s ({} points) and over {} envelope conditions, {} units, {} closed-loop seed(s), a {:.0} s static run for the noise terms{}.\n\n",
        d.unit,
        d.estimator,
        d.settings.range,
        d.settings.rate_points,
        d.envelope.len(),
        d.units.len(),
        d.loop_checks.len(),
        d.noise.seconds,
        if d.dynamics.is_some() { "" } else { "; bandwidth and delay in the gyro section" }
    );
    m.push_str(&summary_table(d));
    m
}

/// The rows the model has no terms for.
const NOT_COVERED: &[(&str, &str)] = &[
    ("temperature (bias, scale factor, their sensitivities and hysteresis)", "the model has no temperature: parameters are constant"),
    ("acceleration (g-sensitive and g²-sensitive bias, anisoelasticity)", "the model has no gravity or linear acceleration terms (the flex gimbal's mass unbalance and anisoelasticity are not modelled)"),
    ("magnetic field sensitivity", "no magnetic terms"),
    ("warm-up and turn-on to turn-on bias repeatability", "no thermal or electronic start-up model; the seeds give run-to-run noise only"),
    ("vibration, shock and rectification", "no structural modes beyond the three-body plant"),
    ("ageing and long-term drift (B, K, R of a real unit)", "the sensor preset has white noise and quantization only: B, K and R are bounds set by the record"),
    ("power-supply sensitivity, electromagnetic compatibility", "not modelled"),
];

/// The datasheet's sections against the standards' items (IEEE Std 952-1997, 1554-2005,
/// 813-1988): clause numbers only where certain (Annex C of IEEE 952), else the
/// item's title; and what of the item is not covered.
const STANDARDS: &[(&str, &str, &str)] = &[
    ("1. Test conditions", "IEEE 952 and 813: the test procedures' test conditions (operating condition, equipment, data acquisition); IEEE 1554: test equipment and data acquisition", "the laboratory's environment and equipment tolerances (a simulated test)"),
    ("2. Input range and scale factor", "IEEE 952: input rate limits, scale factor, scale-factor nonlinearity and asymmetry; IEEE 813: torquer scale factor and its linearity (the rebalance loop reads the coil currents)", "scale-factor stability over time and temperature"),
    ("3. Cross-axis sensitivity and misalignment", "IEEE 952: input axis misalignment; IEEE 813: cross-coupling of the two sensing axes and input-axis misalignment", "misalignment against a mounting reference (no case)"),
    ("4. Bias over the envelope", "IEEE 952: bias (drift rate) and its sensitivities; here to the unit's own operating variables, tilt and spin rate", "bias sensitivity to temperature, acceleration and field (§9)"),
    ("5. Repeatability", "IEEE 952: bias and scale-factor repeatability; here run to run (noise seeds) and unit to unit (each unit calibrated on its own)", "turn-on to turn-on and day-to-day repeatability (no turn-on model)"),
    ("6. Frequency response, group delay, step", "IEEE 952: bandwidth (frequency response) test; IEEE 813: frequency response of the rebalance loop", "response to angular acceleration and vibration inputs beyond the slew of the gyro study"),
    ("7. Noise", "IEEE 952 Annex C (Allan variance: Q, N, B, K, R); IEEE 952: random drift (angle random walk, bias instability); IEEE 1554: Allan variance and PSD analysis", "long-term drift of a real unit (B, K, R are bounds set by the record and the white sensor preset)"),
    ("8. Cost per sample", "none (a software estimator's figure; no standard item)", "—"),
    ("9. Rows the model does not cover", "IEEE 952 and 813: the environmental sensitivities and their tests", "all of them (named in §9)"),
];

/// `datasheet.md`.
pub fn markdown(d: &Datasheet, cost: Option<&Cost>) -> String {
    let s = &d.settings;
    let mut m = String::new();
    let _ = writeln!(
        m,
        "# Datasheet: unit `{}`, estimator `{}`\n",
        d.unit, d.estimator
    );
    let _ = writeln!(
        m,
        "gyrowheel {} · seed {} · every figure below computed from the model (a simulated test report; no hardware was measured). `datasheet.json` holds every number and the settings.\n",
        d.version, d.seed
    );
    m.push_str("## Summary\n\n");
    m.push_str(&summary_table(d));
    m.push_str("\n## 1. Test conditions\n\n");
    let _ = writeln!(m, "| item | value |\n|---|---|");
    let _ = writeln!(
        m,
        "| unit | `{}` (true parameters; design values for the loop) |",
        d.unit
    );
    let _ = writeln!(m, "| estimator | `{}` |", d.estimator);
    let _ = writeln!(
        m,
        "| operating condition | tilt φ = {:.3}° at λ = {:.1}°, spin ωs = {} rad/s (spin period {:.2} ms) |",
        s.tilt.to_degrees(),
        s.lambda.to_degrees(),
        s.omega_s,
        d.spin_period * 1e3
    );
    let _ = writeln!(
        m,
        "| sensors | tilt noise {:.1e} rad, step {:.2e} rad; spin-rate noise {:.1e} rad/s; current noise {:.1e} A, step {:.3e} A; converter full scale ±{} A |",
        s.sensors.tilt_noise, s.sensors.tilt_resolution, s.sensors.spin_rate_noise, s.sensors.current_noise, s.sensors.current_resolution, s.current_full_scale
    );
    let _ = writeln!(
        m,
        "| closed loop | {} RK4 steps per spin period, settle {} periods, {} periods averaged per level, {} seeds |",
        s.steps_per_period, s.settle_periods, s.average_periods, s.seeds
    );
    let _ = writeln!(
        m,
        "| environment | none modelled: no temperature, gravity, vibration or field (see §9) |"
    );
    let _ = writeln!(
        m,
        "| seed streams | allan, repeat, units, dynamic: each derived from seed {} |",
        d.seed
    );

    m.push_str("\n## 2. Input range and scale factor\n\n");
    let _ = writeln!(
        m,
        "The steady state of the unit (Eqs. 2–9, the periodic solution at each held rate), its coil currents read through the converter (clipped at ±{} A), the estimator on the readings. Least-squares line over ±{} rad/s ({} points); nonlinearity = largest residual / (S·range); asymmetry = (S₊ − S₋)/S of the half-range fits. Figure: `datasheet_scale.png` (continued to ±{}× the range).\n\n![Scale-factor error and cross-axis output over and past the range](datasheet_scale.png)\n",
        s.current_full_scale, s.range, s.rate_points, s.past_range
    );
    let _ = writeln!(m, "| axis | S | S − 1 (ppm) | bias (rad/s) | nonlinearity (ppm FS) | asymmetry (ppm) | cross-axis (ppm) | converter limit (rad/s) | clipped past |\n|---|---|---|---|---|---|---|---|---|");
    for a in &d.scale {
        let clip = match a.first_clipped {
            Some(r) => format!("{r:.4} rad/s"),
            None => "not within the curve".into(),
        };
        let _ = writeln!(
            m,
            "| {} | {:.9} | {:+.3} | {:+.3e} | {:.1} | {:+.1} | {:+.0} | {:.4} | {clip} |",
            a.axis,
            a.scale_factor,
            a.scale_factor_error_ppm,
            a.bias,
            a.nonlinearity_ppm,
            a.asymmetry_ppm,
            a.cross_axis * 1e6,
            a.clip_rate
        );
    }
    m.push_str("\n## 3. Cross-axis sensitivity and misalignment\n\n");
    let mi = &d.misalignment;
    let _ = writeln!(
        m,
        "S_yx = {:+.1} ppm, S_xy = {:+.1} ppm. Sensing-axis misalignment m_x = atan2(S_yx, S_xx) = {:+.4} mrad, m_y = atan2(−S_xy, S_yy) = {:+.4} mrad; non-orthogonality m_x − m_y = {:+.4} mrad.\n",
        d.scale[0].cross_axis * 1e6,
        d.scale[1].cross_axis * 1e6,
        mi.x * 1e3,
        mi.y * 1e3,
        mi.non_orthogonality * 1e3
    );
    m.push_str("**The second way** (the closed loop with the sensor model, spin-period means at ±range and 0, against the steady state's two-point figures at the same rates):\n\n");
    let _ = writeln!(m, "| seed | S_x (loop) | S_x (steady) | S_y (loop) | S_y (steady) | S_yx (loop, ppm) | S_yx (steady) | S_xy (loop, ppm) | S_xy (steady) | bias x (rad/s) | bias y |\n|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &d.loop_checks {
        let _ = writeln!(
            m,
            "| {} | {:.6} | {:.6} | {:.6} | {:.6} | {:+.0} | {:+.0} | {:+.0} | {:+.0} | {:+.2e} | {:+.2e} |",
            c.seed,
            c.scale_factor[0],
            d.scale[0].two_point,
            c.scale_factor[1],
            d.scale[1].two_point,
            c.cross_axis[0] * 1e6,
            d.scale[0].two_point_cross * 1e6,
            c.cross_axis[1] * 1e6,
            d.scale[1].two_point_cross * 1e6,
            c.bias[0],
            c.bias[1]
        );
    }
    m.push_str("\n## 4. Bias and scale factor over the envelope\n\n");
    if d.estimator == "eq18-exact" {
        m.push_str("Eq. (18) here keeps the coefficients of the test condition everywhere (no networks to follow φ and ωs): the rows show how far they hold.\n\n");
    }
    let _ = writeln!(m, "| tilt (°) | ωs (rad/s) | bias x (°/h) | bias y (°/h) | S_x − 1 (ppm) | S_y − 1 (ppm) |\n|---|---|---|---|---|---|");
    for e in &d.envelope {
        let _ = writeln!(
            m,
            "| {:.2} | {:.2} | {:+.4} | {:+.4} | {:+.3} | {:+.3} |",
            e.tilt.to_degrees(),
            e.omega_s,
            e.bias.0 * DEG_H,
            e.bias.1 * DEG_H,
            (e.scale_factor.0 - 1.0) * 1e6,
            (e.scale_factor.1 - 1.0) * 1e6
        );
    }
    let es = &d.envelope_spread;
    let _ = writeln!(
        m,
        "\nOver the envelope: bias x {}; bias y {}; S_x {}; S_y {}.",
        spread(&es[0], DEG_H, "°/h"),
        spread(&es[1], DEG_H, "°/h"),
        spread(&es[2], 1.0, "ppm"),
        spread(&es[3], 1.0, "ppm")
    );
    m.push_str("\n## 5. Repeatability\n\n");
    let ss = &d.seed_spread;
    let _ = writeln!(
        m,
        "**Run to run** (the closed loop, {} noise seeds): bias x {}; bias y {}; S_x {}; S_y {}. Only the sensor noise differs between runs (no turn-on model).\n",
        ss[0].count,
        spread(&ss[0], DEG_H, "°/h"),
        spread(&ss[1], DEG_H, "°/h"),
        spread(&ss[2], 1.0, "ppm"),
        spread(&ss[3], 1.0, "ppm")
    );
    let us = &d.unit_spread;
    let how = match d.unit_calibration.as_str() {
        "paper" => format!(
            "its own steady campaign over {} conditions and its own networks (Eq. 28){}",
            s.recalibration.grid.points().len(),
            if d.reduced_training {
                format!(
                    ", trained with a reduced training ({} restart(s) per network, {} GA generations, {} trainbr epochs: fewer than the networks of the unit, so the spread includes the reduced training's own error)",
                    s.recalibration.restarts.map_or("the settings'".to_string(), |r| r.to_string()),
                    s.recalibration.ga_generations.map_or("the settings'".to_string(), |g| g.to_string()),
                    s.recalibration.trainbr_epochs.map_or("the settings'".to_string(), |e| e.to_string())
                )
            } else {
                ", trained with the training settings given".to_string()
            }
        ),
        "coupled" => format!(
            "its own coupled calibration: a steady campaign about x_c, y_c and the diagonal over {} conditions, surfaces of degree {} in (φx, φy) and {} in ωs (the ω_cz and ω̇_c terms are not fitted: these tests hold a rate about x or y)",
            s.recalibration.grid.points().len(),
            s.recalibration.surfaces.deg_xy,
            s.recalibration.surfaces.deg_z
        ),
        _ => "its own exact Eq. (20) coefficients at the test condition (Eq. 18)".to_string(),
    };
    let _ = writeln!(
        m,
        "**Unit to unit** ({} units, each of the 11 parameters deviated uniformly within ±{} of the unit's), each unit calibrated on its own: {how}. Two-point figures at ±{} rad/s at the test condition: bias x {}; bias y {}; S_x {}; S_y {}; S_yx {}; S_xy {}.\n",
        us[0].count,
        s.deviation,
        s.range,
        spread(&us[0], DEG_H, "°/h"),
        spread(&us[1], DEG_H, "°/h"),
        spread(&us[2], 1.0, "ppm"),
        spread(&us[3], 1.0, "ppm"),
        spread(&us[4], 1e6, "ppm"),
        spread(&us[5], 1e6, "ppm")
    );
    let r = &d.repeatability;
    let _ = writeln!(
        m,
        "**Over units and seeds** (the unit-to-unit and run-to-run standard deviations in quadrature): bias x {:.3e} °/h, bias y {:.3e} °/h; S_x {:.2} ppm, S_y {:.2} ppm.\n",
        r[0] * DEG_H,
        r[1] * DEG_H,
        r[2],
        r[3]
    );
    let un = &d.uncalibrated_spread;
    let _ = writeln!(
        m,
        "**Uncalibrated-unit sensitivity** (not a repeatability: the same units read by the estimator of unit `{}`, not recalibrated; the spread a fleet would show without a calibration of its own): bias x {}; bias y {}; S_x {}; S_y {}; S_yx {}; S_xy {}.\n",
        d.unit,
        spread(&un[0], DEG_H, "°/h"),
        spread(&un[1], DEG_H, "°/h"),
        spread(&un[2], 1.0, "ppm"),
        spread(&un[3], 1.0, "ppm"),
        spread(&un[4], 1e6, "ppm"),
        spread(&un[5], 1e6, "ppm")
    );
    m.push_str("## 6. Frequency response, group delay and step\n\n");
    match &d.dynamics {
        Some(dy) => {
            let c = &dy.channel;
            let _ = writeln!(
                m,
                "The gyro study (docs/gyro.md) with `{}` through {}: sine tests at {:?} Hz of {} rad/s, each axis alone, {} closed-loop runs in all. −3 dB relative to the gain at the lowest frequency, bisected to {} Hz. Figures: `datasheet_response.png` (gain and group delay against frequency), `datasheet_step.png` (the step about each axis: the true rate and the estimate).\n\n![Frequency response](datasheet_response.png)\n",
                d.estimator, c.channel.filter_name, s.sine.frequencies, s.sine.amplitude, dy.runs, s.sine.bandwidth_tolerance
            );
            let _ = writeln!(m, "| axis | −3 dB (Hz) | group delay at DC (ms) | rise 10–90 % (ms) | settling 2 % (ms) | overshoot (%) | static error (rad/s) | cross peak (%) |\n|---|---|---|---|---|---|---|---|");
            for a in 0..2 {
                let st = &c.step[a];
                let _ = writeln!(
                    m,
                    "| {} | {} | {:.2} | {:.1} | {} | {:.2} | {:+.2e} | {:.2} |",
                    ["x", "y"][a],
                    c.bandwidth[a].text(),
                    c.group_delay[a] * 1e3,
                    st.rise * 1e3,
                    if st.settling.is_nan() {
                        "not within 2 %".to_string()
                    } else {
                        format!("{:.1}", st.settling * 1e3)
                    },
                    st.overshoot,
                    st.static_error,
                    st.cross_peak
                );
            }
            if dy.study.is_some() {
                m.push_str("\n![Step responses](datasheet_step.png)\n");
            }
            m.push_str("\n| f (Hz) | gain x (dB) | phase x (°) | group delay x (ms) | gain y (dB) | group delay y (ms) |\n|---|---|---|---|---|---|\n");
            for (k, p) in c.response[0].iter().enumerate() {
                let gd = |a: usize| {
                    c.delay[a]
                        .get(k)
                        .map(|q| format!("{:.2}", q.group_delay * 1e3))
                        .unwrap_or_default()
                };
                let py = c.response[1]
                    .get(k)
                    .map(|q| format!("{:+.3}", q.gain_db))
                    .unwrap_or_default();
                let _ = writeln!(
                    m,
                    "| {} | {:+.3} | {:+.2} | {} | {py} | {} |",
                    p.frequency,
                    p.gain_db,
                    p.phase.to_degrees(),
                    gd(0),
                    gd(1)
                );
            }
        }
        None => m.push_str("Not run (`dynamic: false`).\n"),
    }
    m.push_str("\n## 7. Noise: Allan deviation terms and rate PSD\n\n");
    let n = &d.noise;
    let _ = writeln!(
        m,
        "A static closed-loop run of {} spin periods (τ0 = {:.2} ms, {:.0} s), one estimate per period; overlapping Allan deviation with 95 % intervals and the joint five-term fit of IEEE 952 Annex C (docs/allan.md §3). Mean over the record: ({:+.2e}, {:+.2e}) rad/s. Figures: `datasheet_allan.png`, `datasheet_psd.png`.\n\n![Allan deviation](datasheet_allan.png)\n\n![Rate PSD](datasheet_psd.png)\n",
        n.periods,
        n.tau0 * 1e3,
        n.seconds,
        n.mean.0,
        n.mean.1
    );
    let _ = writeln!(m, "| term | x | y |\n|---|---|---|");
    let t = &n.analysis.terms;
    if t.len() == 2 {
        let row = |name: &str, f: &dyn Fn(&ColumnTerms) -> String| {
            format!("| {name} | {} | {} |\n", f(&t[0]), f(&t[1]))
        };
        m.push_str(&row("quantization Q", &|c| {
            term(&c.quantization, &c.quantization_datasheet, "rad")
        }));
        m.push_str(&row("angle random walk N", &|c| {
            term(&c.arw, &c.arw_datasheet, "rad/√s")
        }));
        m.push_str(&row("bias instability B", &|c| {
            term(&c.bias_instability, &c.bias_instability_datasheet, "rad/s")
        }));
        m.push_str(&row("rate random walk K", &|c| {
            term(&c.rrw, &c.rrw_datasheet, "rad/s/√s")
        }));
        m.push_str(&row("rate ramp R", &|c| {
            term(&c.rate_ramp, &c.rate_ramp_datasheet, "rad/s²")
        }));
        m.push_str(&row("N from the PSD, √(S₁/2)", &|c| {
            c.arw_psd
                .map(|v| format!("{v:.3e} rad/√s"))
                .unwrap_or_else(|| "—".into())
        }));
    }
    m.push_str("\n## 8. The estimator's cost per sample\n\n");
    match cost {
        Some(c) => {
            let _ = writeln!(
                m,
                "Measured in this run over {} estimates: {:.1} ns per estimate, {:.1}× Eq. (18) with fixed coefficients ({:.2} ns) on the same samples. Wall clock on the machine of the run, not fixed by the seed; the benches of `gyrowheel-estimator` (`cargo bench -p gyrowheel-estimator`) are the reference.",
                c.samples, c.ns_per_sample, c.relative(), c.reference_ns_per_sample
            );
        }
        None => m.push_str("Not measured in this run: see the benches of `gyrowheel-estimator` (`cargo bench -p gyrowheel-estimator`).\n"),
    }
    m.push_str("\n## 9. Rows the model does not cover\n\n| row | why not |\n|---|---|\n");
    for (r, why) in NOT_COVERED {
        let _ = writeln!(m, "| {r} | {why} |");
    }
    m.push_str("\n## 10. The standards' form\n\n");
    m.push_str("The layout follows the test report of IEEE Std 952-1997 (specification format guide and test procedure for single-axis interferometric fiber optic gyros), IEEE Std 1554-2005 (recommended practice for inertial sensor test equipment, instrumentation, data acquisition and analysis) and, for the two-axis flex-gimbal rotor, IEEE Std 813-1988 (specification format guide and test procedure for two-degree-of-freedom dynamically tuned gyros). Each section against the standards' item it follows; clause numbers are quoted only where certain (Annex C of IEEE Std 952, the Allan variance), elsewhere the item is named by its title:\n\n| section | the standards' item it follows | not covered here |\n|---|---|---|\n");
    for (sec, item, not) in STANDARDS {
        let _ = writeln!(m, "| {sec} | {item} | {not} |");
    }
    m.push_str("\nRows of the standards the model does not cover at all: see §9 (temperature, acceleration, magnetic, warm-up and turn-on, vibration and shock, ageing, supply), and the standards' physical, electrical, interface, mounting, life and reliability items (no hardware).\n");
    m
}

/// Writes `datasheet.md`, `datasheet.json` and the figures.
pub fn write(d: &Datasheet, cost: Option<&Cost>, out: &mut Artifacts) -> Result<()> {
    #[derive(serde::Serialize)]
    struct Record<'a> {
        format: &'static str,
        datasheet: &'a Datasheet,
        /// Wall clock: the one figure a seed does not fix.
        measured_cost: Option<&'a Cost>,
    }
    out.json(
        "datasheet.json",
        &Record {
            format: "gyrowheel-datasheet/1",
            datasheet: d,
            measured_cost: cost,
        },
    )?;
    out.text("datasheet.md", &markdown(d, cost))?;
    out.figure("datasheet_scale.png", |p| scale_figure(d, p))?;
    if d.dynamics.is_some() {
        out.figure("datasheet_response.png", |p| response_figure(d, p))?;
    }
    if let Some(g) = d.dynamics.as_ref().and_then(|y| y.study.as_deref()) {
        out.figure("datasheet_step.png", |p| crate::gyro::step_figure(g, p))?;
    }
    out.figure("datasheet_allan.png", |p| allan_figure(d, p))?;
    out.figure("datasheet_psd.png", |p| psd_figure(d, p))?;
    Ok(())
}

fn scale_figure(d: &Datasheet, path: &Path) -> Result<()> {
    let panels: Vec<LinePanel> = d
        .scale
        .iter()
        .map(|a| LinePanel {
            title: format!(
                "axis {}: estimate − S·rate − b (scale-factor error)",
                a.axis
            ),
            x_label: "input rate (rad/s)".into(),
            y_label: "error (ppm of full scale)".into(),
            series: vec![
                Series {
                    label: "error".into(),
                    points: a.curve.iter().map(|c| (c.rate, c.error_fs * 1e6)).collect(),
                },
                Series {
                    label: "cross axis (ppm of full scale)".into(),
                    points: a.curve.iter().map(|c| (c.rate, c.cross_fs * 1e6)).collect(),
                },
            ],
        })
        .collect();
    plot::line_panels(
        path,
        &format!("Scale factor, {} / {}", d.unit, d.estimator),
        &panels,
        2,
    )
}

fn response_figure(d: &Datasheet, path: &Path) -> Result<()> {
    let Some(dy) = &d.dynamics else {
        return Ok(());
    };
    let c = &dy.channel;
    let gain = LinePanel {
        title: "gain".into(),
        x_label: "frequency (Hz)".into(),
        y_label: "gain (dB)".into(),
        series: (0..2)
            .map(|a| Series {
                label: ["x", "y"][a].into(),
                points: c.response[a]
                    .iter()
                    .map(|p| (p.frequency, p.gain_db))
                    .collect(),
            })
            .collect(),
    };
    let delay = LinePanel {
        title: "group delay".into(),
        x_label: "frequency (Hz)".into(),
        y_label: "group delay (ms)".into(),
        series: (0..2)
            .map(|a| Series {
                label: ["x", "y"][a].into(),
                points: c.delay[a]
                    .iter()
                    .map(|p| (p.frequency, p.group_delay * 1e3))
                    .collect(),
            })
            .collect(),
    };
    plot::line_panels(
        path,
        &format!(
            "Frequency response, {} through {}",
            d.estimator, c.channel.filter_name
        ),
        &[gain, delay],
        2,
    )
}

fn allan_figure(d: &Datasheet, path: &Path) -> Result<()> {
    let a = &d.noise.analysis;
    let curves: Vec<_> = a
        .columns
        .iter()
        .zip(&a.adev)
        .zip(&a.terms)
        .map(|((n, adev), t)| (format!("ω̂_{n}"), adev.clone(), t.clone()))
        .collect();
    crate::allan::plot(
        path,
        &format!("Allan deviation, {} / {}", d.unit, d.estimator),
        &curves,
    )
}

fn psd_figure(d: &Datasheet, path: &Path) -> Result<()> {
    let a = &d.noise.analysis;
    let mut curves: Vec<Curve> = a
        .columns
        .iter()
        .zip(&a.psd_two_sided)
        .map(|(n, p)| Curve {
            label: format!("ω̂_{n}: S₁/2"),
            points: p.clone(),
            dashed: false,
            ring: false,
        })
        .collect();
    for (n, t) in a.columns.iter().zip(&a.terms) {
        if let Some(v) = t.arw_psd_level() {
            // drawn across the first spectrum's frequencies
            if let Some(p) = a.psd.first().filter(|p| !p.frequency.is_empty()) {
                curves.push(Curve {
                    label: format!("ω̂_{n}: N² (Allan)"),
                    points: vec![
                        (p.frequency[0], v),
                        (*p.frequency.last().unwrap_or(&p.frequency[0]), v),
                    ],
                    dashed: true,
                    ring: false,
                });
            }
        }
    }
    plot::loglog(
        path,
        &format!("Rate PSD (two-sided), {} / {}", d.unit, d.estimator),
        "frequency (Hz)",
        "S₁/2 ((rad/s)²/Hz)",
        &curves,
    )
}
