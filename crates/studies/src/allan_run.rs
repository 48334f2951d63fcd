//! The Allan deviation applied: the noise terms of every column of a rate series in SI
//! and datasheet units, and a long static closed-loop run of the GyroWheel under a
//! sensor preset whose angle random walk is set against the current-noise floor's
//! prediction N = k·σ_eff·√h (docs/allan.md).
use crate::allan::{
    overlapping, read_terms, AllanDeviation, AllanSettings, NoiseTerms, Term,
    RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H,
};
use crate::error::{ensure, Context as _, Result, StudyError};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{
    run_rng, ClosedLoopSettings, Segment, SensorModel, Sensors, Simulation,
};
use gyrowheel_ratetable::{Axis, GridPoint, TableRates};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The read-off terms of one column, in SI and datasheet units.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ColumnTerms {
    pub column: String,
    /// Angle random walk N, rad/√s and °/√h.
    pub arw: Term,
    pub arw_deg_per_sqrt_h: (f64, f64, f64),
    /// Bias instability B, rad/s and °/h.
    pub bias_instability: Term,
    pub bias_instability_deg_per_h: (f64, f64, f64),
    /// Rate random walk K, rad/s/√s and °/h/√h.
    pub rrw: Term,
    pub rrw_deg_per_h_sqrt_h: (f64, f64, f64),
}

fn triple(t: &Term, f: f64) -> (f64, f64, f64) {
    (t.value * f, t.lower * f, t.upper * f)
}

impl ColumnTerms {
    /// The terms of a column in SI and datasheet units.
    pub fn new(column: &str, t: &NoiseTerms) -> ColumnTerms {
        let deg_h = 3600.0 * 180.0 / std::f64::consts::PI;
        ColumnTerms {
            column: column.to_string(),
            arw: t.arw,
            arw_deg_per_sqrt_h: triple(&t.arw, RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H),
            bias_instability: t.bias_instability,
            bias_instability_deg_per_h: triple(&t.bias_instability, deg_h),
            rrw: t.rrw,
            // rad/s/√s → °/h/√h: × (180/π) · 3600 · 60.
            rrw_deg_per_h_sqrt_h: triple(&t.rrw, deg_h * 60.0),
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
        ensure!(
            self.tilt.is_finite() && (0.0..=0.1).contains(&self.tilt),
            "{p}: `tilt` = {} rad: expected 0 … 0.1 rad (radians, not degrees)",
            self.tilt
        );
        ensure!(self.lambda.is_finite(), "{p}: `lambda` must be finite");
        ensure!(
            self.omega_s.is_finite() && self.omega_s > 0.0,
            "{p}: `omega_s` must be positive"
        );
        ensure!(
            (16..=65536).contains(&self.steps_per_period),
            "{p}: `steps_per_period` = {}: must be in 16 … 65536",
            self.steps_per_period
        );
        ensure!(
            self.settle_periods <= 100_000,
            "{p}: `settle_periods` = {}: at most 100000",
            self.settle_periods
        );
        ensure!(
            self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= 1e5,
            "{p}: `seconds` = {}: expected 0 < seconds ≤ 1e5",
            self.seconds
        );
        crate::check_sensors(p, &self.sensors)?;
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
    let fit = crate::noise::exact_coefficients(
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
        .map_err(|m| StudyError::invalid(format!("closed loop at {p:?}: {m}")))?;
    ensure!(
        means.len() == periods,
        "the simulation returned {} windows",
        means.len()
    );
    let c = fit.coefficients();
    let wx: Vec<f64> = means.iter().map(|m| c.rates(m.i_x, m.i_y).0).collect();
    let wy: Vec<f64> = means.iter().map(|m| c.rates(m.i_x, m.i_y).1).collect();
    let sigma_eff = crate::noise::CurrentFloor::new(&run.sensors, 1).sigma_eff;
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
    pub tau0: f64,
    /// Per column: its name, its Allan deviation and the terms read off it.
    pub curves: Vec<(String, AllanDeviation, ColumnTerms)>,
}

/// The Allan deviation and the terms of every column of a series.
pub fn analyse(
    series: &[(String, Vec<f64>)],
    tau0: f64,
    settings: &AllanSettings,
    source: &str,
) -> Result<Analysis> {
    let mut curves = Vec::new();
    for (name, v) in series {
        let a = overlapping(v, tau0, settings)
            .map_err(|e| StudyError::invalid(format!("{source}: column `{name}`: {e}")))?;
        if a.points.iter().all(|p| p.sigma == 0.0) {
            let why = match v.first() {
                Some(&v0) if v.iter().all(|&x| x == v0) => {
                    format!("the series is constant (every sample is {v0:?})")
                }
                _ => "the series repeats itself at every cluster time".to_string(),
            };
            return Err(StudyError::invalid(format!(
                "{source}: column `{name}`: the Allan deviation is zero at every cluster time: {why}; there is no noise to analyse"
            )));
        }
        let t = read_terms(&a)
            .with_context(|| format!("{source}: column `{name}`: no cluster time"))?;
        let ct = ColumnTerms::new(name, &t);
        curves.push((name.clone(), a, ct));
    }
    Ok(Analysis { tau0, curves })
}
