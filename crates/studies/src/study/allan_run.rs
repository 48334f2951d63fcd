//! The Allan deviation applied: the noise terms of every column of a rate series in SI
//! and datasheet units, and a long static closed-loop run of the GyroWheel under a
//! sensor preset whose angle random walk is set against the current-noise floor's
//! prediction N = k·σ_eff·√h (docs/allan.md).
use crate::allan::{
    arw_from_psd, fit_terms, overlapping, read_terms, welch, AllanDeviation, AllanSettings,
    NoiseTerms, Psd, Term, RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H,
};
use crate::error::{ensure_setting, ensure_solve, Context as _, Result, StudyError};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{
    run_rng, ClosedLoopSettings, Segment, SensorModel, Sensors, Simulation,
};
use gyrowheel_ratetable::{Axis, GridPoint, TableRates};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// One term in SI and in datasheet units: (value, lower, upper, bound) × the unit's
/// factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Datasheet {
    /// The unit, e.g. `°/√h`.
    pub unit: String,
    /// Value, interval and bound in that unit.
    pub value: f64,
    /// Lower end of the interval.
    pub lower: f64,
    /// Upper end of the interval.
    pub upper: f64,
    /// The upper bound ([`Term::bound`]).
    pub bound: f64,
}

impl Datasheet {
    fn of(t: &Term, unit: &str, f: f64) -> Datasheet {
        Datasheet {
            unit: unit.to_string(),
            value: t.value * f,
            lower: t.lower * f,
            upper: t.upper * f,
            bound: t.bound * f,
        }
    }
}

/// Degrees per radian.
const DEG: f64 = 180.0 / std::f64::consts::PI;

/// The read-off terms of one column, in SI and datasheet units.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ColumnTerms {
    /// The column's name.
    pub column: String,
    /// Quantization Q, rad (σ² = 3Q²/τ²); datasheet: arcsec (″).
    pub quantization: Term,
    /// Q in arcsec.
    pub quantization_datasheet: Datasheet,
    /// Angle random walk N, rad/√s; datasheet: °/√h.
    pub arw: Term,
    /// N in °/√h.
    pub arw_datasheet: Datasheet,
    /// Bias instability B, rad/s; datasheet: °/h.
    pub bias_instability: Term,
    /// B in °/h.
    pub bias_instability_datasheet: Datasheet,
    /// Rate random walk K, rad/s/√s; datasheet: °/h/√h.
    pub rrw: Term,
    /// K in °/h/√h.
    pub rrw_datasheet: Datasheet,
    /// Rate ramp R, rad/s²; datasheet: °/h².
    pub rate_ramp: Term,
    /// R in °/h².
    pub rate_ramp_datasheet: Datasheet,
    /// The joint fit's squared coefficients (Q², N², B², K², R²), SI.
    pub coefficients: [f64; 5],
    /// N from the rate PSD, N = √(S₁/2) over the bins up to 1/(2τ_N) (τ_N where N was
    /// read) where the white term dominates the fitted PSD (rad/√s), where there are
    /// such bins.
    pub arw_psd: Option<f64>,
}

impl ColumnTerms {
    /// The terms of a column in SI and datasheet units.
    pub fn new(
        column: &str,
        t: &NoiseTerms,
        coefficients: [f64; 5],
        arw_psd: Option<f64>,
    ) -> ColumnTerms {
        let deg_h = 3600.0 * DEG;
        ColumnTerms {
            column: column.to_string(),
            quantization: t.quantization,
            // rad → arcsec: × (180/π) · 3600.
            quantization_datasheet: Datasheet::of(&t.quantization, "arcsec", deg_h),
            arw: t.arw,
            arw_datasheet: Datasheet::of(&t.arw, "°/√h", RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H),
            bias_instability: t.bias_instability,
            bias_instability_datasheet: Datasheet::of(&t.bias_instability, "°/h", deg_h),
            rrw: t.rrw,
            // rad/s/√s → °/h/√h: × (180/π) · 3600 · 60.
            rrw_datasheet: Datasheet::of(&t.rrw, "°/h/√h", deg_h * 60.0),
            rate_ramp: t.rate_ramp,
            // rad/s² → °/h²: × (180/π) · 3600².
            rate_ramp_datasheet: Datasheet::of(&t.rate_ramp, "°/h²", deg_h * 3600.0),
            coefficients,
            arw_psd,
        }
    }
}

/// The closed-loop run's settings (`assets/allan.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClosedLoopRun {
    /// The unit file (read by the command line, relative to the settings file).
    pub unit: PathBuf,
    /// The sensor preset (docs/noise.md §1).
    pub sensors: SensorModel,
    /// Tilt φ, rad, and its direction λ, rad; spin rate ωs, rad/s.
    pub tilt: f64,
    pub lambda: f64,
    pub omega_s: f64,
    /// Table axis (at rest: the rate is 0; the axis fixes the loop's set-up only).
    pub axis: Axis,
    /// RK4 steps per spin period.
    pub steps_per_period: usize,
    /// Settling before the record, spin periods.
    pub settle_periods: usize,
    /// Length of the record, s (rounded to whole spin periods).
    pub seconds: f64,
    pub seed: u64,
}

impl Default for ClosedLoopRun {
    fn default() -> Self {
        ClosedLoopRun {
            unit: PathBuf::from("units/design.ron"),
            sensors: SensorModel::IDEAL,
            tilt: 2f64.to_radians(),
            lambda: 30f64.to_radians(),
            omega_s: 157.08,
            axis: Axis::X,
            steps_per_period: 512,
            settle_periods: 120,
            seconds: 300.0,
            seed: 2017,
        }
    }
}

impl ClosedLoopRun {
    /// Checks the values (errors name the parameter).
    pub fn check(&self) -> Result<()> {
        let p = "closed-loop run";
        ensure_setting!(
            self.tilt.is_finite() && (0.0..=0.1).contains(&self.tilt),
            "tilt",
            "{p}: `tilt` = {} rad: expected 0 … 0.1 rad (radians, not degrees)",
            self.tilt
        );
        ensure_setting!(
            self.lambda.is_finite(),
            "lambda",
            "{p}: `lambda` must be finite"
        );
        ensure_setting!(
            self.omega_s.is_finite() && self.omega_s > 0.0,
            "omega_s",
            "{p}: `omega_s` must be positive"
        );
        ensure_setting!(
            (16..=65536).contains(&self.steps_per_period),
            "steps_per_period",
            "{p}: `steps_per_period` = {}: must be in 16 … 65536",
            self.steps_per_period
        );
        ensure_setting!(
            self.settle_periods <= 100_000,
            "settle_periods",
            "{p}: `settle_periods` = {}: at most 100000",
            self.settle_periods
        );
        ensure_setting!(
            self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= 1e5,
            "seconds",
            "{p}: `seconds` = {}: expected 0 < seconds ≤ 1e5",
            self.seconds
        );
        crate::kit::check::check_sensors(p, &self.sensors)?;
        Ok(())
    }
}

/// The result of the closed-loop run, beside the current-noise floor's prediction.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ClosedLoopResult {
    pub settings: ClosedLoopRun,
    /// Spin periods recorded; τ0 = one spin period, s.
    pub periods: usize,
    pub tau0: f64,
    /// Eq. (18) exact coefficients at the condition (Eq. 20 fit of the unit's steady
    /// states): ω̂_x = −k_ty ī_y − δ_rex, ω̂_y = k_tx ī_x − δ_rey.
    pub k_ty: f64,
    pub k_tx: f64,
    /// σ_eff = √(σ_i² + Δ²/12), A per sample; h, s (one RK4 step).
    pub sigma_eff: f64,
    pub step: f64,
    /// The floor's angle random walk N = k σ_eff √h (rad/√s) per axis: the floor
    /// σ_ω(T) = k σ_eff/√(T/h) times √T.
    pub arw_floor_x: f64,
    pub arw_floor_y: f64,
    /// Mean estimate over the record (the closed loop's bias), rad/s.
    pub mean_x: f64,
    pub mean_y: f64,
}

/// Runs the static closed loop: settle, then one averaging window per spin period;
/// the per-period estimates (rad/s) about x_c and y_c.
pub fn closed_loop_series(
    run: &ClosedLoopRun,
    unit: &Unit,
) -> Result<(ClosedLoopResult, Vec<f64>, Vec<f64>)> {
    run.check()?;
    let p = GridPoint {
        phi_x: run.tilt * run.lambda.cos(),
        phi_y: run.tilt * run.lambda.sin(),
        omega_s: run.omega_s,
    };
    let fit = crate::kit::telemetry::exact_coefficients(
        unit,
        p.phi_x,
        p.phi_y,
        p.omega_s,
        &TableRates::default().values(),
    )?;
    let tau0 = std::f64::consts::TAU / run.omega_s;
    let periods = ((run.seconds / tau0).round() as usize).max(4);
    let cl = ClosedLoopSettings {
        steps_per_period: run.steps_per_period,
        settle_periods: run.settle_periods,
        average_periods: 1,
        sensors: Sensors::Custom(run.sensors),
        ..ClosedLoopSettings::default()
    };
    let mut profile = vec![Segment::Hold {
        rate: 0.0,
        periods: run.settle_periods,
        average: false,
    }];
    profile.extend((0..periods).map(|_| Segment::Hold {
        rate: 0.0,
        periods: 1,
        average: true,
    }));
    let mut sim = Simulation::new(unit, &p, run.axis, &cl, run_rng(run.seed, 0, run.axis));
    let means = sim
        .run(&profile)
        .map_err(|m| StudyError::solve(format!("closed loop at {p:?}"), m))?;
    ensure_solve!(
        means.len() == periods,
        format!("closed loop at {p:?}"),
        "the simulation returned {} windows",
        means.len()
    );
    let c = fit.coefficients();
    let wx: Vec<f64> = means.iter().map(|m| c.rates(m.i_x, m.i_y).0).collect();
    let wy: Vec<f64> = means.iter().map(|m| c.rates(m.i_x, m.i_y).1).collect();
    let sigma_eff = crate::kit::telemetry::CurrentFloor::new(&run.sensors, 1).sigma_eff;
    let step = tau0 / run.steps_per_period as f64;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let res = ClosedLoopResult {
        settings: run.clone(),
        periods,
        tau0,
        k_ty: fit.k_ty,
        k_tx: fit.k_tx,
        sigma_eff,
        step,
        arw_floor_x: fit.k_ty.abs() * sigma_eff * step.sqrt(),
        arw_floor_y: fit.k_tx.abs() * sigma_eff * step.sqrt(),
        mean_x: mean(&wx),
        mean_y: mean(&wy),
    };
    Ok((res, wx, wy))
}

/// Everything the command computes, before anything is written.
pub struct Analysis {
    /// Sample period, s.
    pub tau0: f64,
    /// Per column: its name, its Allan deviation and the terms read off it.
    pub curves: Vec<(String, AllanDeviation, ColumnTerms)>,
    /// Per column (same order): the rate's Welch PSD ([`psd_segment`] samples a segment).
    pub psd: Vec<Psd>,
}

/// The Welch segment for n ≥ 16 samples: the largest power of two ≤ n/8 (15 or more
/// segments averaged at 50 % overlap), at least 8.
pub fn psd_segment(n: usize) -> usize {
    let mut l = 8usize;
    while l * 2 <= n / 8 {
        l *= 2;
    }
    l
}

/// The Allan deviation and the terms of every column of a series.
pub fn analyse(
    series: &[(String, Vec<f64>)],
    tau0: f64,
    settings: &AllanSettings,
    source: &str,
) -> Result<Analysis> {
    let mut curves = Vec::new();
    let mut psd = Vec::new();
    for (name, v) in series {
        let a = overlapping(v, tau0, settings)
            .map_err(|e| StudyError::input(name, format!("{source}: column `{name}`: {e}")))?;
        if a.points.iter().all(|p| p.sigma == 0.0) {
            let why = match v.first() {
                Some(&v0) if v.iter().all(|&x| x == v0) => {
                    format!("the series is constant (every sample is {v0:?})")
                }
                _ => "the series repeats itself at every cluster time".to_string(),
            };
            return Err(StudyError::input(
                name,
                format!("{source}: column `{name}`: the Allan deviation is zero at every cluster time: {why}; there is no noise to analyse"),
            ));
        }
        let t = read_terms(&a)
            .with_context(|| format!("{source}: column `{name}`: no cluster time"))?;
        let c = fit_terms(&a);
        let p =
            if v.len() >= 16 {
                Some(welch(v, tau0, psd_segment(v.len())).map_err(|e| {
                    StudyError::input(name, format!("{source}: column `{name}`: {e}"))
                })?)
            } else {
                None
            };
        let f_max = 0.5 / t.arw.tau;
        let n_psd = p.as_ref().and_then(|p| arw_from_psd(p, &c, tau0, f_max));
        let ct = ColumnTerms::new(name, &t, c, n_psd);
        curves.push((name.clone(), a, ct));
        psd.push(p.unwrap_or(Psd {
            frequency: vec![],
            one_sided: vec![],
            segment: 0,
            segments: 0,
        }));
    }
    Ok(Analysis { tau0, curves, psd })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allan::Reading;

    #[test]
    fn datasheet_units() {
        // 1 rad = 206264.806″; 1 rad/√s = 3437.747 °/√h; 1 rad/s = 206264.806 °/h;
        // 1 rad/s/√s = 12375888.4 °/h/√h; 1 rad/s² = 742553302 °/h².
        let t = Term {
            value: 1.0,
            lower: 0.5,
            upper: 2.0,
            tau: 1.0,
            reading: Reading::Estimate,
            bound: 3.0,
            share: 1.0,
        };
        let terms = NoiseTerms {
            quantization: t,
            arw: t,
            bias_instability: t,
            rrw: t,
            rate_ramp: t,
        };
        let c = ColumnTerms::new("w", &terms, [0.0; 5], None);
        for (d, f, unit) in [
            (&c.quantization_datasheet, 206_264.806_247, "arcsec"),
            (&c.arw_datasheet, 3_437.746_770_78, "°/√h"),
            (&c.bias_instability_datasheet, 206_264.806_247, "°/h"),
            (&c.rrw_datasheet, 12_375_888.374_8, "°/h/√h"),
            (&c.rate_ramp_datasheet, 742_553_302.49, "°/h²"),
        ] {
            assert_eq!(d.unit, unit);
            assert!((d.value / f - 1.0).abs() < 1e-9, "{unit}: {}", d.value);
            assert!((d.bound / (3.0 * f) - 1.0).abs() < 1e-9, "{unit}");
            assert!((d.lower / (0.5 * f) - 1.0).abs() < 1e-9, "{unit}");
        }
    }

    #[test]
    fn psd_segment_lengths() {
        assert_eq!(psd_segment(16), 8);
        assert_eq!(psd_segment(1000), 64);
        assert_eq!(psd_segment(32768), 4096);
        assert_eq!(psd_segment(25000), 2048);
    }
}
