//! The Allan deviation applied: the noise terms of every column of a rate series in SI
//! and datasheet units, and a long static closed-loop run of the GyroWheel under a
//! sensor preset whose angle random walk is set against the current-noise floor's
//! prediction N = k·σ_eff·√h (docs/allan.md).
use crate::error::{ensure_setting, ensure_solve, Result, StudyError};
use crate::kit::progress::Progress;
use crate::kit::study::{Checked, Study};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{
    run_rng, ClosedLoopSettings, Segment, SensorModel, Sensors, Simulation,
};
use gyrowheel_ratetable::{Axis, GridPoint, TableRates};
use serde::{Deserialize, Serialize};

pub use crate::kit::noise_terms::{analyse, psd_segment, Analysis, ColumnTerms, Datasheet};

/// The closed-loop run's settings (`assets/allan.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClosedLoopRun {
    /// The sensor preset (docs/noise.md §1).
    pub sensors: SensorModel,
    /// Tilt φ, rad, and its direction λ, rad; spin rate ωs, rad/s.
    pub tilt: f64,
    /// Direction λ of the tilt (model.md §4), rad.
    pub lambda: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// Table axis (at rest: the rate is 0; the axis fixes the loop's set-up only).
    pub axis: Axis,
    /// RK4 steps per spin period.
    pub steps_per_period: usize,
    /// Settling before the record, spin periods.
    pub settle_periods: usize,
    /// Length of the record, s (rounded to whole spin periods).
    pub seconds: f64,
    /// Seed of the run's sensor-noise stream: it fixes the record bit for bit.
    pub seed: u64,
}

impl Default for ClosedLoopRun {
    fn default() -> Self {
        ClosedLoopRun {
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
    /// Checks the values once (errors name the parameter): the settings
    /// [`AllanRun::run`] takes.
    pub fn check(self) -> Result<Checked<ClosedLoopRun>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    fn validate(&self) -> Result<()> {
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
    /// The settings run.
    pub settings: ClosedLoopRun,
    /// Spin periods recorded; τ0 = one spin period, s.
    pub periods: usize,
    /// The Allan averaging time τ0 of one spin period, s.
    pub tau0: f64,
    /// Eq. (18) exact coefficients at the condition (Eq. 20 fit of the unit's steady
    /// states): ω̂_x = −k_ty ī_y − δ_rex, ω̂_y = k_tx ī_x − δ_rey.
    pub k_ty: f64,
    /// k_tx of Eq. (18) at the condition, rad/s per A.
    pub k_tx: f64,
    /// σ_eff = √(σ_i² + Δ²/12), A per sample; h, s (one RK4 step).
    pub sigma_eff: f64,
    /// The RK4 step h, s.
    pub step: f64,
    /// The floor's angle random walk N = k σ_eff √h (rad/√s) per axis: the floor
    /// σ_ω(T) = k σ_eff/√(T/h) times √T.
    pub arw_floor_x: f64,
    /// The floor's angle random walk about y_c, rad/√s.
    pub arw_floor_y: f64,
    /// Mean estimate over the record (the closed loop's bias), rad/s.
    pub mean_x: f64,
    /// Mean estimate about y_c over the record, rad/s.
    pub mean_y: f64,
}

/// What the closed-loop run reads beyond its settings.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// The unit simulated; the estimate is Eq. (18) with its exact coefficients at the
    /// condition (no estimator is read).
    pub unit: &'a Unit,
}

/// The closed-loop run's record: the result and the per-period estimates, rad/s.
#[derive(Debug, Clone)]
pub struct ClosedLoopSeries {
    /// The result, beside the floor's prediction.
    pub result: ClosedLoopResult,
    /// One estimate per spin period about x_c, then y_c.
    pub omega_x: Vec<f64>,
    /// One estimate per spin period about y_c, rad/s.
    pub omega_y: Vec<f64>,
}

/// The static closed-loop run whose Allan deviation is analysed ([`analyse`]):
/// [`ClosedLoopRun`] → [`Checked`] → [`AllanRun::run`] → [`ClosedLoopSeries`]. Settle,
/// then one averaging window per spin period.
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::allan_run::{AllanRun, ClosedLoopRun, Inputs};
/// use gyrowheel_studies::kit::study::Study;
///
/// // A tenth of a second at the default condition, coarse steps.
/// let s = ClosedLoopRun { steps_per_period: 64, settle_periods: 4, seconds: 0.2, ..ClosedLoopRun::default() };
/// let unit = Unit::design();
/// let r = AllanRun::run(&AllanRun::check(s).unwrap(), &Inputs { unit: &unit }, &gyrowheel_studies::Silent).unwrap();
/// assert_eq!(r.omega_x.len(), r.result.periods);
/// ```
pub struct AllanRun;

impl Study for AllanRun {
    type Settings = ClosedLoopRun;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = ClosedLoopSeries;

    fn check(settings: ClosedLoopRun) -> Result<Checked<ClosedLoopRun>> {
        settings.check()
    }

    /// Runs the closed loop (no progress is reported: one simulation).
    fn run(
        s: &Checked<ClosedLoopRun>,
        inputs: &Inputs<'_>,
        _progress: &dyn Progress,
    ) -> Result<ClosedLoopSeries> {
        let (result, omega_x, omega_y) = closed_loop_series(s, inputs.unit)?;
        Ok(ClosedLoopSeries {
            result,
            omega_x,
            omega_y,
        })
    }
}

fn closed_loop_series(
    run: &ClosedLoopRun,
    unit: &Unit,
) -> Result<(ClosedLoopResult, Vec<f64>, Vec<f64>)> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allan::{NoiseTerms, Reading, Term};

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
