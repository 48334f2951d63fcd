//! The coupled estimator calibrated and tested in the closed loop.
//!
//! docs/coupled.md calibrates the coupled second-order model
//!
//!   i_k = b_k + a_kx ω_cx + a_ky ω_cy + q_kxx ω_cx² + q_kyy ω_cy² + q_kxy ω_cx ω_cy,
//!
//! (k ∈ {x, y}) on the ideal loop (the steady method of model.md §6). Here:
//!
//! 1. **Calibration from closed-loop campaigns.** gyrowheel-ratetable's closed-loop
//!    method (RK4 with the spin and rebalance loops and the sensor models, started on
//!    the steady state) with the table about x_c, y_c and the diagonal, on a reduced
//!    disc grid ([`CoupledLoopSettings::grid`]); the same campaign by the steady method
//!    on the same grid is calibrated beside it, so that what differs is the loop alone.
//!    Optionally the closed-loop campaign again with the noisy sensors (the same
//!    averaging), to see what noisy calibration data costs.
//! 2. **Evaluation on independent closed-loop telemetry.** Random conditions over the
//!    full disc (φ ≤ φ_max, λ over 360°, ωs over the spin range) with both rates at
//!    once (ω_cx, ω_cy uniform in ±`rate_max`): each run turns the case about the
//!    in-plane axis (ω_cx, ω_cy)/|ω| at |ω| (ratetable's
//!    [`Simulation::at_steady_state_about`]), starts on the steady state, settles
//!    `settle_periods` and averages the telemetry as the sensors report it over
//!    `average_periods` spin periods (noise.rs' [`simulate_reported_about`]). Every run
//!    is made twice, with the noisy `sensors` and with ideal ones (the same
//!    condition): the first against the current-noise floor (docs/noise.md §2), the
//!    second for what the estimators add without noise. The **exact inverse** (the ω
//!    whose ideal-loop steady currents of the unit's true parameters at the reported
//!    tilt and spin equal the reported currents, by Newton steps) is evaluated on the
//!    same telemetry: its error is the noise and the loop, so the difference of another
//!    estimator from it is that estimator's own excess, free of the noise's sampling.
//! 3. **Slew** (both axes at once, the slew of the dynamic study) through the
//!    spin-period moving average MA(T) on the five sensor streams: the coupled
//!    estimator's lag against the filter's delay alone (−ω̇ τ_f), and the term in ω̇_c the
//!    second-order model lacks, measured in the closed loop: during a ramp at constant
//!    ω̇_c the mean currents exceed the model's quasi-static currents by D ω̇_c (2 × 2,
//!    [`RateDerivativeTerm`]): the inertia torque J ω̇ the coils must supply to turn the
//!    rotor with the case (Eq. 18 omits it; it reads as κ ω̇ of the other axis, κ ≈
//!    J/H), and the loop's own lag. The estimator extended by that term, ω̂ =
//!    model⁻¹(ī − D ω̇̄_c) with the table's acceleration through the same filter, is run
//!    beside the plain one.
//!
//! 4. **A spread over seeds.** The evaluation (2.) is repeated for every evaluation
//!    seed ([`CoupledLoopSettings::eval_seeds`]) on the same calibrations (those of
//!    `seed`; they draw no noise unless `noisy_calibration`, whose one noisy campaign
//!    is then shared by every evaluation seed), with the paper's networks, when the
//!    caller gives them, one set per seed (the command trains them with the master
//!    seed [`network_seed`] of the evaluation seed). Per estimator the ratio to the
//!    floor of every seed is kept, with its smallest, median and largest value.
//!
//! The paper's networks are scored only on the runs whose true condition lies inside
//! the envelope they were trained on (their tilt, spin range and tilt-direction
//! sector): trained on the disc grid, as the command trains them, that is every run;
//! trained on the paper's quadrant grid, the runs with λ in [0°, 90°]. Each row says
//! how many runs it scored and gives the floor of those runs.
//!
//! Deterministic for a seed at any thread count: the conditions of evaluation seed e
//! come from the one sampler's ChaCha12 stream of e, the noise of run k from its own
//! ChaCha8 generator seeded by [`derive_seed`](gyrowheel_gaann::derive_seed) of e on a named stream; rayon runs the
//! evaluation and collects it in order. The evaluation of a seed depends on that seed
//! and the calibrations only: a run with seeds `[a, b]` gives, per seed, the bits of the
//! runs with `[a]` and with `[b]`.

use crate::error::{ensure_input, ensure_setting, Context as _, Result, StudyError};
pub use crate::kit::exact::exact_inverse;
use crate::kit::exact::inv_frobenius_sq;
use crate::kit::filter::{Filter, FilterState};
pub use crate::kit::grid::DiscGrid;
use crate::kit::profile::SlewSettings;
use crate::kit::progress::Progress;
use crate::kit::sampling::Sampling;
use crate::kit::seeds::Stream;
use crate::kit::stats::rms;
use crate::kit::study::{Checked, UnitEstimators};
use crate::kit::telemetry::{simulate_reported_about, CurrentFloor, Reported};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::file::CoupledModel;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::{PaperEstimator, RateEstimator, Telemetry};
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::profile::TableProfile;
use gyrowheel_ratetable::ramp::{rate_derivative_term, RampTest};
use gyrowheel_ratetable::sim::{ClosedLoopSettings, Segment, SensorModel, Sensors, Simulation};
use gyrowheel_ratetable::{
    run_campaign, Axis, CampaignSettings, Grid, GridPoint, Method, RawData, Silent, TableRates,
};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The most evaluation seeds of one study.
pub const MAX_EVAL_SEEDS: usize = 64;

/// The master seed of the paper's networks trained for evaluation seed `eval_seed`
/// (one network set per evaluation seed, so that the spread over seeds covers the
/// networks' initialization as well as the draws).
pub fn network_seed(eval_seed: u64) -> u64 {
    Stream::CoupledLoopNetworks.seed(eval_seed)
}

/// Settings of the study (`assets/coupled-loop.ron`); every field is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoupledLoopSettings {
    /// Table rates of every calibration test (x, y and xy).
    pub rates: TableRates,
    /// The calibration grid.
    pub grid: DiscGrid,
    /// The surface fit of the reduced-grid calibrations.
    pub surfaces: SurfaceSettings,
    /// The surface fit of the ideal-loop reference on the full disc grid
    /// (docs/coupled.md: degree 7 in (φx, φy), 3 in ωs).
    pub reference_surfaces: SurfaceSettings,
    /// The closed-loop method of the calibration campaigns (ratetable's settings; the
    /// sensors given here are replaced by ideal ones, and by `sensors` for the noisy
    /// calibration).
    pub calibration: ClosedLoopSettings,
    /// Also calibrate from a closed-loop campaign with the noisy `sensors` (the same
    /// grid, rates and averaging).
    pub noisy_calibration: bool,
    /// The sensors of the evaluation runs (docs/noise.md §1).
    pub sensors: SensorModel,
    /// RK4 steps (= sensor samples) per spin period of the evaluation runs.
    pub steps_per_period: usize,
    /// Evaluation runs: settling on the steady state, then the averaging window, in
    /// spin periods.
    pub settle_periods: usize,
    /// The averaging window after the settling, spin periods.
    pub average_periods: usize,
    /// Random conditions per unit.
    pub n_eval: usize,
    /// The largest rate per axis of the evaluation, rad/s.
    pub rate_max: f64,
    /// The spin-rate range of the evaluation, rad/s (`None`: the unit's envelope); a
    /// single spin rate pairs with a calibration grid of that one spin rate and
    /// `surfaces.deg_z: 0` (the reduced configuration of the tests).
    pub eval_spin: Option<(f64, f64)>,
    /// The slew (both axes at once) and its condition (tilt φ and direction λ, rad;
    /// spin rate, rad/s); the first unit only.
    pub slew: SlewSettings,
    /// The slew's tilt φ, rad.
    pub slew_tilt: f64,
    /// The slew's tilt direction λ, rad.
    pub slew_lambda: f64,
    /// The slew's spin rate ωs, rad/s.
    pub slew_omega_s: f64,
    /// The ramp that measures the ω̇_c term: |ω̇| (rad/s²), its length and the
    /// averaging window at its end (spin periods).
    pub ramp_acceleration: f64,
    /// The ramp's length, spin periods.
    pub ramp_periods: usize,
    /// The averaging window at the ramp's end, spin periods.
    pub ramp_average_periods: usize,
    /// Train the paper's networks (Eq. 28) for the command: steady campaign of the
    /// unit on ratetable's disc grid (x and y tests, Eq. 20), the GA/ANN settings file
    /// the settings file names in `train`, `ga_generations` overriding its GA
    /// generations. The study itself takes them from the caller ([`Inputs`]).
    pub networks: bool,
    /// Override of the GA generations of that training (None: as in the file).
    pub ga_generations: Option<usize>,
    /// The seed of the calibrations (the noisy calibration's sensor noise) and of the
    /// slew; with `eval_seeds` empty, also the one evaluation seed.
    pub seed: u64,
    /// The evaluation seeds: per seed and unit `n_eval` runs with their own condition
    /// draws and noise (and, when the caller gives networks, their own network set),
    /// on the same calibrations (those of `seed`). Empty (the default): `[seed]`.
    pub eval_seeds: Vec<u64>,
}

impl Default for CoupledLoopSettings {
    fn default() -> Self {
        CoupledLoopSettings {
            rates: TableRates::default(),
            grid: DiscGrid::default(),
            surfaces: SurfaceSettings::default(),
            reference_surfaces: SurfaceSettings::default(),
            calibration: ClosedLoopSettings::default(),
            noisy_calibration: false,
            sensors: crate::kit::telemetry::preset(),
            steps_per_period: 512,
            settle_periods: 24,
            average_periods: 25,
            n_eval: 200,
            rate_max: 0.05,
            eval_spin: None,
            slew: SlewSettings::default(),
            slew_tilt: 2f64.to_radians(),
            slew_lambda: 30f64.to_radians(),
            slew_omega_s: 157.08,
            ramp_acceleration: 0.008,
            ramp_periods: 100,
            ramp_average_periods: 50,
            networks: true,
            ga_generations: None,
            seed: 2017,
            eval_seeds: Vec::new(),
        }
    }
}

impl CoupledLoopSettings {
    /// Checks the values once (errors name the parameter): the settings
    /// [`CoupledLoop`] runs on.
    pub fn check(self) -> Result<Checked<Self>> {
        self.check_values()?;
        Ok(Checked::new(self))
    }

    fn check_values(&self) -> Result<()> {
        crate::kit::grid::check(&self.grid, &self.surfaces)?;
        self.calibration
            .check()
            .context("`calibration` (closed-loop settings)")?;
        crate::kit::check::check_sensors("coupled-loop", &self.sensors)?;
        ensure_setting!(
            self.steps_per_period >= 16,
            "steps_per_period",
            "`steps_per_period` = {}: at least 16",
            self.steps_per_period
        );
        ensure_setting!(
            self.average_periods >= 1,
            "average_periods",
            "`average_periods` must be at least 1"
        );
        ensure_setting!(self.n_eval >= 2, "n_eval", "`n_eval` must be at least 2");
        if let Some((a, b)) = self.eval_spin {
            ensure_setting!(
                a.is_finite() && b.is_finite() && a > 0.0 && b >= a,
                "eval_spin",
                "`eval_spin` = ({a}, {b}): must be positive and ascending (rad/s)"
            );
        }
        ensure_setting!(
            self.eval_seeds.len() <= MAX_EVAL_SEEDS,
            "eval_seeds",
            "`eval_seeds`: at most {MAX_EVAL_SEEDS} seeds ({} given)",
            self.eval_seeds.len()
        );
        let mut seeds = self.eval_seeds.clone();
        seeds.sort_unstable();
        seeds.dedup();
        ensure_setting!(
            seeds.len() == self.eval_seeds.len(),
            "eval_seeds",
            "`eval_seeds` = {:?}: a seed given twice would repeat the same draws, not spread them",
            self.eval_seeds
        );
        if let Some(g) = self.ga_generations {
            ensure_setting!(
                g >= 1,
                "ga_generations",
                "`ga_generations` must be at least 1"
            );
        }
        ensure_setting!(
            self.n_eval <= crate::MAX_CONDITIONS,
            "n_eval",
            "`n_eval` = {}: at most {}",
            self.n_eval,
            crate::MAX_CONDITIONS
        );
        crate::kit::check::check_rate_max(self.rate_max)?;
        ensure_setting!(
            self.ramp_acceleration.is_finite() && self.ramp_acceleration > 0.0,
            "ramp_acceleration",
            "`ramp_acceleration` = {}: must be positive (rad/s²)",
            self.ramp_acceleration
        );
        ensure_setting!(
            self.ramp_average_periods >= 1 && self.ramp_average_periods < self.ramp_periods,
            "ramp_average_periods",
            "`ramp_average_periods` = {}: must be at least 1 and below `ramp_periods` = {}",
            self.ramp_average_periods,
            self.ramp_periods
        );
        let s = &self.slew;
        for (name, v) in [
            ("slew.rest", s.rest),
            ("slew.accelerate", s.accelerate),
            ("slew.coast", s.coast),
            ("slew.after", s.after),
        ] {
            ensure_setting!(
                v.is_finite() && v >= 0.0,
                format!("{name}"),
                "`{name}` = {v}: must be non-negative (s)"
            );
        }
        ensure_setting!(
            s.accelerate > 0.0 && s.rest > 0.0,
            "slew.rest",
            "`slew.rest` and `slew.accelerate` must be positive"
        );
        let peak = s.acceleration.0.abs().max(s.acceleration.1.abs()) * s.accelerate;
        ensure_setting!(
            peak <= self.rate_max,
            "rate_max",
            "the slew's peak rate {peak} rad/s exceeds `rate_max` = {}",
            self.rate_max
        );
        ensure_setting!(
            self.slew_tilt.is_finite()
                && self.slew_tilt >= 0.0
                && self.slew_lambda.is_finite()
                && self.slew_omega_s.is_finite()
                && self.slew_omega_s > 0.0,
            "slew_tilt", "`slew_tilt`, `slew_lambda`, `slew_omega_s`: finite, the tilt non-negative and the spin rate positive"
        );
        Ok(())
    }

    /// The evaluation seeds: `eval_seeds`, or `[seed]` when it is empty.
    pub fn evaluation_seeds(&self) -> Vec<u64> {
        if self.eval_seeds.is_empty() {
            vec![self.seed]
        } else {
            self.eval_seeds.clone()
        }
    }

    /// The ramp test that measures the ω̇_c term
    /// ([`gyrowheel_ratetable::ramp::rate_derivative_term`]): the evaluation loop with
    /// ideal sensors, `ramp_acceleration`, `ramp_periods`, `ramp_average_periods`,
    /// `rate_max`, and the seeds of the runs about x_c and y_c from `seed`.
    pub fn ramp_test(&self) -> RampTest {
        RampTest {
            closed_loop: self.eval_loop(SensorModel::default()),
            acceleration: self.ramp_acceleration,
            periods: self.ramp_periods,
            average_periods: self.ramp_average_periods,
            rate_max: self.rate_max,
            seeds: [1, 2].map(|j| Stream::CoupledLoopSlew.seed_at(self.seed, j)),
        }
    }

    fn eval_loop(&self, sensors: SensorModel) -> ClosedLoopSettings {
        ClosedLoopSettings {
            steps_per_period: self.steps_per_period,
            settle_periods: self.settle_periods,
            sensors: Sensors::Custom(sensors),
            ..self.calibration.clone()
        }
    }
}

/// One calibration of a unit.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Calibration {
    /// `steady`, `closed-loop` or `closed-loop-noisy`.
    pub method: String,
    /// Conditions of the calibration grid.
    pub conditions: usize,
    /// Rate-table tests of the campaign (every condition × rate × axis).
    pub tests: usize,
    /// The coil-constant loss κ (model.md §3) the calibration identified, rad⁻².
    pub kappa_identified: f64,
    /// The largest RMS residual of the per-condition fits, A.
    pub condition_fit_rms_max: f64,
    /// The largest surface residual relative to the coefficient's range.
    pub surface_residual_rel_max: f64,
    /// Wall time, s (not written: the JSON is bit-identical for a seed).
    #[serde(skip)]
    pub seconds: f64,
}

/// One estimator on the evaluation runs of a unit (errors per axis, both axes pooled).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EstimatorRow {
    /// The estimator's name.
    pub name: String,
    /// The runs scored: every run for the coupled estimators and the exact inverse;
    /// for the networks the runs whose true condition (φx, φy, ωs) lies inside the
    /// envelope they were trained on (tilt, spin range and sector of their grid).
    pub runs: usize,
    /// The current-noise floor over the scored runs (as [`SeedResult::floor`]), rad/s.
    pub floor: f64,
    /// Noisy telemetry: error RMS (rad/s) and RMS / floor, with the 95 % interval of the
    /// ratio from the sampling of an RMS of 2n errors (± 1.96/√(4n) relative).
    pub rms: f64,
    /// rms / floor.
    pub ratio: f64,
    /// Lower end of the ratio's 95 % interval.
    pub ratio_low: f64,
    /// Upper end of the ratio's 95 % interval.
    pub ratio_high: f64,
    /// RMS over the runs of (this estimate − the exact inverse's) on the same noisy
    /// telemetry: the estimator's own excess, free of the sampling of the noise, rad/s.
    pub excess_rms: f64,
    /// Noise-free closed-loop telemetry: error RMS, largest error and mean (ω_cx, ω_cy)
    /// error (the bias common to every rate), rad/s.
    pub noise_free_rms: f64,
    /// Noise-free closed-loop telemetry: the largest |error|, rad/s.
    pub noise_free_max: f64,
    /// Noise-free closed-loop telemetry: the mean (ω_cx, ω_cy) error, rad/s.
    pub noise_free_mean: (f64, f64),
}

pub use gyrowheel_ratetable::ramp::RateDerivativeTerm;

/// One axis of the slew through MA(T).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct SlewAxis {
    /// The acceleration of this axis and the other during the ramp-up, rad/s².
    pub acceleration: f64,
    /// The other axis' acceleration during the ramp-up, rad/s².
    pub other_acceleration: f64,
    /// Mean error over the second half of the ramp-up (the steady lag), rad/s, of the
    /// coupled estimator and of the one extended by D ω̇_c.
    pub lag: f64,
    /// The steady lag of the estimator extended by D ω̇_c, rad/s.
    pub lag_extended: f64,
    /// The filter's delay alone, −ω̇ τ_f, and with the measured ω̇_c term,
    /// −ω̇ τ_f + (A⁻¹ D ω̇_c) of this axis ([`RateDerivativeTerm::rate_equivalent`]).
    pub lag_filter: f64,
    /// The lag predicted with the measured ω̇_c term, −ω̇ τ_f + (A⁻¹ D ω̇_c), rad/s.
    pub lag_predicted: f64,
    /// Largest |error| and RMS error over the slew (after the first 0.1 s), both
    /// estimators; the extended one's error against the pure filter delay
    /// ω(t − τ_f) − ω(t): its largest |residual| and RMS.
    pub max_error: f64,
    /// Largest |error| of the extended estimator over the slew, rad/s.
    pub max_error_extended: f64,
    /// RMS error of the coupled estimator over the slew, rad/s.
    pub rms_error: f64,
    /// RMS error of the extended estimator over the slew, rad/s.
    pub rms_error_extended: f64,
    /// Largest |residual| of the extended estimator against the pure filter delay, rad/s.
    pub max_residual_extended: f64,
    /// RMS residual of the extended estimator against the pure filter delay, rad/s.
    pub rms_residual_extended: f64,
}

/// The slew result.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Slew {
    /// The unit's name (the first unit's).
    pub unit: String,
    /// The slew's tilt φx, rad.
    pub phi_x: f64,
    /// The slew's tilt φy, rad.
    pub phi_y: f64,
    /// The slew's spin rate ωs, rad/s.
    pub omega_s: f64,
    /// MA(T)'s delay τ_f = (n − 1) h / 2, s.
    pub filter_delay: f64,
    /// The ω̇_c term measured by ramps at the slew's condition.
    pub term: RateDerivativeTerm,
    /// The two axes' figures (x, y).
    pub axes: [SlewAxis; 2],
}

/// One evaluation seed of a unit: `n_eval` runs with that seed's condition draws and
/// noise, on the unit's calibrations.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SeedResult {
    /// The evaluation seed.
    pub seed: u64,
    /// The networks of this seed (when given): their training master seed and the grid
    /// they were trained on.
    pub networks: Option<NetworksInfo>,
    /// Evaluation runs of this seed.
    pub n_runs: usize,
    /// The current-noise floor of the runs (docs/noise.md §2), per axis, rad/s:
    /// σ_ī √(mean over the runs of ‖J⁻¹‖²_F / 2), J = ∂ī/∂ω of the unit at the run's
    /// condition and rate (for J = k⁻¹ × a rotation this is σ_ī k).
    pub floor: f64,
    /// σ_ī = σ_eff/√N, A.
    pub sigma_mean: f64,
    /// Each estimator on this seed's runs.
    pub estimators: Vec<EstimatorRow>,
    /// The loop's own share on noise-free telemetry, free of any surface error: the RMS
    /// error of the exact inverse of the ideal loop's map (what the loop adds to the
    /// ideal loop), and what is left of it after the closed-loop calibration, e_ex −
    /// (e_steady − e_closed-loop) with e_steady and e_closed-loop the errors of the
    /// steady- and closed-loop-calibrated estimators of the same grid and surfaces
    /// (their surface errors are the same linear fit of nearly the same data, so their
    /// difference is the fitted loop share), rad/s.
    pub loop_share_rms: f64,
    /// What is left of the loop's share after the closed-loop calibration, rad/s.
    pub loop_share_after_rms: f64,
}

/// One estimator over the evaluation seeds of a unit: RMS / floor per seed (in the
/// order of [`UnitResult::seeds`]) and its smallest, median and largest value, so
/// that a seed that fails shows in the maximum instead of being averaged away.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SeedSpread {
    /// The estimator's name.
    pub name: String,
    /// The evaluation seeds, in order.
    pub seeds: Vec<u64>,
    /// RMS / floor per seed.
    pub ratio: Vec<f64>,
    /// Smallest RMS / floor over the seeds.
    pub ratio_min: f64,
    /// Median RMS / floor over the seeds.
    pub ratio_median: f64,
    /// Largest RMS / floor over the seeds.
    pub ratio_max: f64,
    /// RMS (rad/s) per seed, and its smallest, median and largest value.
    pub rms: Vec<f64>,
    /// Smallest RMS over the seeds, rad/s.
    pub rms_min: f64,
    /// Median RMS over the seeds, rad/s.
    pub rms_median: f64,
    /// Largest RMS over the seeds, rad/s.
    pub rms_max: f64,
    /// The largest excess RMS and noise-free RMS over the seeds, rad/s.
    pub excess_rms_max: f64,
    /// The largest noise-free RMS over the seeds, rad/s.
    pub noise_free_rms_max: f64,
    /// Scored runs summed over the seeds.
    pub runs: usize,
}

/// Per unit.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct UnitResult {
    /// The unit's name.
    pub unit: String,
    /// Each calibration of the unit (steady, closed-loop, closed-loop noisy).
    pub calibrations: Vec<Calibration>,
    /// One evaluation per seed, in the order of the evaluation seeds.
    pub seeds: Vec<SeedResult>,
    /// Per estimator (the rows of every seed), the spread over the seeds.
    pub spread: Vec<SeedSpread>,
}

/// The study's results.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CoupledLoopStudy {
    /// The file format's name and version (`gyrowheel-coupled-loop/2`).
    pub format: String,
    /// The crate version that wrote it.
    pub version: String,
    /// The settings run.
    pub settings: CoupledLoopSettings,
    /// Conditions of the calibration grid.
    pub conditions: usize,
    /// Each unit's result.
    pub units: Vec<UnitResult>,
    /// The slew (`None` unless it ran).
    pub slew: Option<Slew>,
    /// The calibrated models (unit, method, model); written as `model-<unit>-<method>.ron`.
    #[serde(skip)]
    pub models: Vec<(String, String, CoupledModel)>,
}

/// Where a network set came from (recorded per seed).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct NetworksInfo {
    /// The training master seed ([`network_seed`] of the evaluation seed, when the
    /// caller follows the command).
    pub training_seed: u64,
    /// The campaign it was trained on (e.g. `steady, disc grid`).
    pub campaign: String,
    /// Its envelope covers the full disc of tilt directions.
    pub full_disc: bool,
}

/// What the study reads: its units, each with the paper's networks (Eq. 28) to
/// compare when given ([`Estimators::paper`](crate::kit::study::Estimators::paper):
/// one set per evaluation seed, [`CoupledLoopSettings::evaluation_seeds`], the same
/// order, or none; their [`NetworksMade`](crate::kit::study::NetworksMade) gives the
/// training seed and the campaign recorded per seed).
pub struct Inputs<'a> {
    /// The units, each with its estimators.
    pub units: &'a [UnitEstimators<'a>],
}

/// The coupled estimator in the closed loop ([`crate::kit::study::Study`]):
/// [`CoupledLoopSettings`] and [`Inputs`] in, [`CoupledLoopStudy`] out.
///
/// Settings are checked once, before anything runs (a full run calibrates in the closed
/// loop and takes minutes: `cargo xtask coupled-loop`):
///
/// ```
/// use gyrowheel_studies::coupled_loop::{CoupledLoop, CoupledLoopSettings};
/// use gyrowheel_studies::kit::study::Study;
///
/// let d = CoupledLoopSettings::default();
/// assert!(CoupledLoop::check(d.clone()).is_ok());
/// let e = CoupledLoop::check(CoupledLoopSettings { steps_per_period: 8, ..d }).unwrap_err();
/// assert_eq!(e.setting_field(), Some("steps_per_period"));
/// ```
pub struct CoupledLoop;

impl crate::kit::study::Study for CoupledLoop {
    type Settings = CoupledLoopSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = CoupledLoopStudy;

    fn check(settings: CoupledLoopSettings) -> Result<Checked<CoupledLoopSettings>> {
        settings.check()
    }

    /// Runs the study: per unit the calibrations once (seed `seed`), then one
    /// evaluation per evaluation seed ([`CoupledLoopSettings::evaluation_seeds`]) and
    /// the spread over them; the slew once (first unit).
    fn run(
        s: &Checked<CoupledLoopSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<CoupledLoopStudy> {
        study(s, inputs.units, progress)
    }
}

fn calibrate(
    s: &CoupledLoopSettings,
    unit: &Unit,
    method: &str,
    progress: &dyn Progress,
) -> Result<(CoupledModel, Calibration)> {
    let t0 = std::time::Instant::now();
    let grid = Grid::Points(s.grid.points());
    let (m, sensors) = match method {
        "steady" => (Method::Steady, Sensors::Ideal),
        "closed-loop" => (Method::ClosedLoop, Sensors::Ideal),
        _ => (Method::ClosedLoop, Sensors::Custom(s.sensors)),
    };
    let cs = CampaignSettings {
        method: m,
        rates: s.rates.clone(),
        axes: vec![Axis::X, Axis::Y, Axis::XY],
        seed: Stream::CoupledLoopCampaign.seed(s.seed),
        closed_loop: ClosedLoopSettings {
            sensors,
            ..s.calibration.clone()
        },
        ..CampaignSettings::default()
    };
    let c = run_campaign(unit, &grid, &cs, &Silent)
        .with_context(|| format!("{}: {method} calibration campaign", unit.name))?;
    progress.inc(1);
    let raw = RawData {
        path: PathBuf::from(format!("{}-{method}-reduced-disc-raw", unit.name)),
        lines: Vec::new(),
        rows: c.raw,
    };
    let (model, fits) = gyrowheel_ratetable::coupled::calibrate(
        &raw,
        &s.surfaces,
        &raw.path.display().to_string(),
    )?;
    let cal = Calibration {
        method: method.into(),
        conditions: fits.len(),
        tests: raw.rows.len(),
        kappa_identified: model.kappa,
        condition_fit_rms_max: fits
            .iter()
            .map(|f| f.residual_rms[0].max(f.residual_rms[1]))
            .fold(0.0, f64::max),
        surface_residual_rel_max: model
            .surfaces
            .iter()
            .map(|x| x.residual_max / x.value_max.max(1e-300))
            .fold(0.0, f64::max),
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((model, cal))
}

/// The outputs of one evaluation run: per estimator the (x, y) errors on noisy and on
/// noise-free telemetry; ‖J⁻¹‖²_F.
struct RunOut {
    noisy: Vec<[f64; 2]>,
    clean: Vec<[f64; 2]>,
    jinv2: f64,
}

/// The noise generator of evaluation run `k` of unit `u` (and `clean`: the
/// noise-free twin, which draws nothing).
fn run_rng(seed: u64, u: usize, k: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(
        Stream::CoupledLoopRuns
            .seed_at(seed, (u as u64) * (crate::MAX_CONDITIONS as u64) + k as u64),
    )
}

#[allow(clippy::too_many_arguments)]
fn run_one(
    s: &CoupledLoopSettings,
    unit: &Unit,
    seed: u64,
    ests: &[(String, Est<'_>)],
    reference: &CoupledEstimator,
    c: &crate::kit::sampling::Sample,
    u: usize,
    k: usize,
) -> Result<RunOut> {
    let w = [c.w_x, c.w_y];
    let mag = w[0].hypot(w[1]);
    let dir = if mag > 0.0 {
        Vector3::new(w[0] / mag, w[1] / mag, 0.0)
    } else {
        Vector3::x()
    };
    let p = GridPoint {
        phi_x: c.phi_x,
        phi_y: c.phi_y,
        omega_s: c.omega_s,
    };
    let mut out = RunOut {
        noisy: Vec::new(),
        clean: Vec::new(),
        jinv2: inv_frobenius_sq(
            reference
                .coefficients(c.phi_x, c.phi_y, c.omega_s)
                .jacobian(w),
        ),
    };
    for noisy in [true, false] {
        let m = if noisy {
            s.sensors
        } else {
            SensorModel::default()
        };
        let r: Reported = simulate_reported_about(
            unit,
            &p,
            dir,
            mag,
            &s.eval_loop(m),
            &[s.average_periods],
            run_rng(seed, u, k),
        )?[0];
        let t = Telemetry {
            phi_x: r.phi_x,
            phi_y: r.phi_y,
            omega_s: r.omega_s,
            i_x: r.i_x,
            i_y: r.i_y,
        };
        let g = reference.coefficients(r.phi_x, r.phi_y, r.omega_s);
        let ex = exact_inverse(unit, r.phi_x, r.phi_y, r.omega_s, [r.i_x, r.i_y], &g)
            .with_context(|| format!("run {k} at {p:?}"))?;
        let mut errs = vec![[ex[0] - w[0], ex[1] - w[1]]];
        for (_, e) in ests {
            let (x, y) = e.estimate(&t);
            errs.push([x - w[0], y - w[1]]);
        }
        if noisy {
            out.noisy = errs;
        } else {
            out.clean = errs;
        }
    }
    Ok(out)
}

#[derive(Clone, Copy)]
enum Est<'a> {
    Coupled(&'a CoupledEstimator),
    Paper(&'a PaperEstimator),
}

impl Est<'_> {
    fn estimate(&self, t: &Telemetry) -> (f64, f64) {
        let r = match self {
            Est::Coupled(e) => RateEstimator::estimate(*e, t),
            Est::Paper(e) => e.estimate(t),
        };
        (r.omega_cx, r.omega_cy)
    }
}

/// The slew of the dynamic study (both axes at once) through MA(T) on the five
/// sensor streams under `s.sensors`, the coupled estimator `model` plain and extended
/// by the ω̇_c term (the table's acceleration through the same filter).
pub fn slew(
    s: &CoupledLoopSettings,
    unit: &Unit,
    model: &CoupledEstimator,
    term: &RateDerivativeTerm,
    p: &GridPoint,
) -> Result<Slew> {
    let cl = s.eval_loop(s.sensors);
    let mut sim = Simulation::at_steady_state(
        unit,
        p,
        Axis::X,
        0.0,
        &cl,
        ChaCha8Rng::seed_from_u64(Stream::CoupledLoopSlew.seed(s.seed)),
    )
    .map_err(|m| StudyError::solve(format!("slew at {p:?}"), m))?;
    let h = sim.h;
    let n = s.steps_per_period;
    let mut filt: FilterState<7> = FilterState::new(Filter::MovingAverage, h, n);
    // Settle at rest with the filter running (as the gyro study).
    sim.run_with(
        &[Segment::Hold {
            rate: 0.0,
            periods: s.settle_periods,
            average: true,
        }],
        &mut |x| {
            if let Some((ix, iy)) = x.current_reading {
                filt.push([
                    x.tilt_reading.0,
                    x.tilt_reading.1,
                    x.spin_rate_reading,
                    ix,
                    iy,
                    0.0,
                    0.0,
                ]);
            }
        },
    )
    .map_err(|m| StudyError::solve(format!("slew at {p:?}"), m))?;
    let sl = &s.slew;
    let prof = TableProfile::Slew {
        rest: sl.rest,
        acceleration: sl.acceleration,
        accelerate: sl.accelerate,
        coast: sl.coast,
    };
    let duration = sl.rest + 2.0 * sl.accelerate + sl.coast + sl.after;
    let (mut t, mut w, mut e, mut ee) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let d = term.d;
    sim.run_table_profile(&prof, duration, &mut |x| {
        let (ax, ay) = x.table_acceleration;
        let o = filt.push([x.tilt.0, x.tilt.1, x.spin_rate, x.i_x, x.i_y, ax, ay]);
        let tel = Telemetry {
            phi_x: o[0],
            phi_y: o[1],
            omega_s: o[2],
            i_x: o[3],
            i_y: o[4],
        };
        let r = RateEstimator::estimate(model, &tel);
        let so = model.coefficients(o[0], o[1], o[2]);
        let ic = [
            o[3] - d[0][0] * o[5] - d[0][1] * o[6],
            o[4] - d[1][0] * o[5] - d[1][1] * o[6],
        ];
        let x2 = so.invert(ic).unwrap_or([f64::NAN; 2]);
        t.push(x.t);
        w.push([x.table_rate.0, x.table_rate.1]);
        e.push([r.omega_cx, r.omega_cy]);
        ee.push(x2);
    })
    .map_err(|m| StudyError::solve(format!("slew at {p:?}"), m))?;
    let tau_f = Filter::MovingAverage.delay(h, n);
    let (mid, end) = (sl.rest + 0.5 * sl.accelerate, sl.rest + sl.accelerate);
    let axis = |a: usize| {
        let acc = [sl.acceleration.0, sl.acceleration.1];
        let mean = |v: &[[f64; 2]]| {
            let (mut sum, mut cnt) = (0.0, 0usize);
            for k in 0..t.len() {
                if t[k] >= mid && t[k] < end {
                    sum += v[k][a] - w[k][a];
                    cnt += 1;
                }
            }
            sum / cnt.max(1) as f64
        };
        // The true rate at t − τ_f (the profile is piecewise linear: interpolate).
        let at = |x: f64| -> f64 {
            if x <= t[0] {
                return w[0][a];
            }
            let u = (x - t[0]) / h;
            let k = (u.floor() as usize).min(t.len() - 2);
            let f = u - k as f64;
            w[k][a] + f * (w[k + 1][a] - w[k][a])
        };
        let (mut me, mut mee, mut se, mut see, mut mr, mut sr, mut cnt) =
            (0.0f64, 0.0f64, 0.0, 0.0, 0.0f64, 0.0, 0usize);
        for k in 0..t.len() {
            if t[k] < 0.1 {
                continue;
            }
            let er = e[k][a] - w[k][a];
            let ere = ee[k][a] - w[k][a];
            let res = ee[k][a] - at(t[k] - tau_f);
            me = me.max(er.abs());
            mee = mee.max(ere.abs());
            mr = mr.max(res.abs());
            se += er * er;
            see += ere * ere;
            sr += res * res;
            cnt += 1;
        }
        let c = cnt.max(1) as f64;
        SlewAxis {
            acceleration: acc[a],
            other_acceleration: acc[1 - a],
            lag: mean(&e),
            lag_extended: mean(&ee),
            lag_filter: -acc[a] * tau_f,
            lag_predicted: -acc[a] * tau_f
                + term.rate_equivalent[a][0] * acc[0]
                + term.rate_equivalent[a][1] * acc[1],
            max_error: me,
            max_error_extended: mee,
            rms_error: (se / c).sqrt(),
            rms_error_extended: (see / c).sqrt(),
            max_residual_extended: mr,
            rms_residual_extended: (sr / c).sqrt(),
        }
    };
    Ok(Slew {
        unit: unit.name.clone(),
        phi_x: p.phi_x,
        phi_y: p.phi_y,
        omega_s: p.omega_s,
        filter_delay: tau_f,
        term: *term,
        axes: [axis(0), axis(1)],
    })
}

/// The ideal-loop calibration the study compares against: the steady method on the
/// full disc grid of ratetable with x, y and xy tests and `surfaces` (docs/coupled.md).
pub fn ideal_loop_model(
    unit: &Unit,
    rates: &TableRates,
    surfaces: &SurfaceSettings,
) -> Result<CoupledModel> {
    Ok(crate::kit::recipe::steady_disc_calibration(
        unit,
        rates,
        surfaces,
        &format!("{}-disc-raw", unit.name),
    )?
    .0)
}

/// Median of a non-empty slice (the mean of the two middle values for an even count).
fn median(v: &[f64]) -> f64 {
    let mut w = v.to_vec();
    w.sort_by(f64::total_cmp);
    let n = w.len();
    if n % 2 == 1 {
        w[n / 2]
    } else {
        0.5 * (w[n / 2 - 1] + w[n / 2])
    }
}

/// The spread over the seeds of every estimator of `seeds` (the rows of the first seed,
/// matched by name in the others).
fn spread(seeds: &[SeedResult]) -> Vec<SeedSpread> {
    let Some(first) = seeds.first() else {
        return Vec::new();
    };
    first
        .estimators
        .iter()
        .map(|row| {
            let rows: Vec<&EstimatorRow> = seeds
                .iter()
                .filter_map(|sd| sd.estimators.iter().find(|e| e.name == row.name))
                .collect();
            let ratio: Vec<f64> = rows.iter().map(|e| e.ratio).collect();
            let r: Vec<f64> = rows.iter().map(|e| e.rms).collect();
            let fmax = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let fmin = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
            SeedSpread {
                name: row.name.clone(),
                seeds: seeds
                    .iter()
                    .filter(|sd| sd.estimators.iter().any(|e| e.name == row.name))
                    .map(|sd| sd.seed)
                    .collect(),
                ratio_min: fmin(&ratio),
                ratio_median: median(&ratio),
                ratio_max: fmax(&ratio),
                rms_min: fmin(&r),
                rms_median: median(&r),
                rms_max: fmax(&r),
                excess_rms_max: rows.iter().map(|e| e.excess_rms).fold(0.0, f64::max),
                noise_free_rms_max: rows.iter().map(|e| e.noise_free_rms).fold(0.0, f64::max),
                runs: rows.iter().map(|e| e.runs).sum(),
                ratio,
                rms: r,
            }
        })
        .collect()
}

/// One evaluation of unit `ui` with evaluation seed `seed`: `n_eval` runs drawn from
/// that seed; the networks among `ests` are scored on the runs inside their envelope,
/// everything else on every run.
#[allow(clippy::too_many_arguments)]
fn evaluate(
    s: &CoupledLoopSettings,
    unit: &Unit,
    ui: usize,
    seed: u64,
    ests: &[(String, Est<'_>)],
    reference: &CoupledEstimator,
    networks: Option<NetworksInfo>,
    progress: &dyn Progress,
) -> Result<SeedResult> {
    let mut domain = Sampling {
        lambda_max_deg: 360.0,
        ..Sampling::of_unit(unit, s.rate_max)
    };
    if let Some((a, b)) = s.eval_spin {
        domain.spin_min = a;
        domain.spin_max = b;
    }
    let conds = domain.draw(
        s.n_eval,
        Stream::CoupledLoopConditions.seed_at(seed, ui as u64),
    );
    let outs: Vec<RunOut> = conds
        .par_iter()
        .enumerate()
        .map(|(k, c)| {
            let r = run_one(s, unit, seed, ests, reference, c, ui, k);
            progress.inc(1);
            r
        })
        .collect::<Result<_>>()?;
    let floor_c = CurrentFloor::new(&s.sensors, s.average_periods * s.steps_per_period);
    let floor_of = |mask: &[bool]| {
        let (sum, n) = outs
            .iter()
            .zip(mask)
            .filter(|(_, &m)| m)
            .fold((0.0, 0usize), |(a, n), (o, _)| (a + o.jinv2 / 2.0, n + 1));
        floor_c.sigma_mean * (sum / n.max(1) as f64).sqrt()
    };
    let all = vec![true; outs.len()];
    let floor = floor_of(&all);
    let mut names = vec![("exact inverse".to_string(), None)];
    names.extend(ests.iter().map(|e| (e.0.clone(), Some(e.1))));
    let mut rows = Vec::with_capacity(names.len());
    for (j, (name, est)) in names.iter().enumerate() {
        // The networks are scored inside the envelope they were trained on only (the
        // true condition of the run); everything else on every run.
        let mask: Vec<bool> = match est {
            Some(Est::Paper(p)) => conds
                .iter()
                .map(|c| {
                    p.envelope_check()
                        .check(c.phi_x, c.phi_y, c.omega_s)
                        .in_envelope()
                })
                .collect(),
            _ => all.clone(),
        };
        let runs = mask.iter().filter(|&&m| m).count();
        ensure_setting!(
            runs >= 1,
            "n_eval",
            "coupled-loop: {} seed {seed}: no evaluation run inside the envelope of `{name}` (draw more runs: `n_eval`)",
            unit.name
        );
        let scored: Vec<&RunOut> = outs
            .iter()
            .zip(&mask)
            .filter(|(_, &m)| m)
            .map(|(o, _)| o)
            .collect();
        let flat = |v: &dyn Fn(&RunOut) -> [f64; 2]| {
            scored
                .iter()
                .flat_map(|o| v(o).into_iter())
                .collect::<Vec<f64>>()
        };
        let noisy = flat(&|o| o.noisy[j]);
        let clean = flat(&|o| o.clean[j]);
        let excess = flat(&|o| [o.noisy[j][0] - o.noisy[0][0], o.noisy[j][1] - o.noisy[0][1]]);
        let row_floor = floor_of(&mask);
        let r = rms(noisy.iter().copied());
        let ratio = r / row_floor;
        let half = 1.96 / (2.0 * (2.0 * runs as f64)).sqrt();
        let mean_axis = |a: usize| scored.iter().map(|o| o.clean[j][a]).sum::<f64>() / runs as f64;
        rows.push(EstimatorRow {
            name: name.clone(),
            runs,
            floor: row_floor,
            rms: r,
            ratio,
            ratio_low: ratio * (1.0 - half),
            ratio_high: ratio * (1.0 + half),
            excess_rms: rms(excess.iter().copied()),
            noise_free_rms: rms(clean.iter().copied()),
            noise_free_max: clean
                .iter()
                .map(|v| if v.is_nan() { f64::INFINITY } else { v.abs() })
                .fold(0.0, f64::max),
            noise_free_mean: (mean_axis(0), mean_axis(1)),
        });
    }
    // Columns: 0 exact inverse, 1 ideal loop (full disc), 2 steady (reduced),
    // 3 closed loop (reduced).
    let loop_share_rms = rms(outs.iter().flat_map(|o| o.clean[0]));
    let loop_share_after_rms = rms(outs
        .iter()
        .flat_map(|o| (0..2).map(|a| o.clean[0][a] - (o.clean[2][a] - o.clean[3][a]))));
    Ok(SeedResult {
        seed,
        networks,
        n_runs: outs.len(),
        floor,
        sigma_mean: floor_c.sigma_mean,
        estimators: rows,
        loop_share_rms,
        loop_share_after_rms,
    })
}

fn study(
    s: &CoupledLoopSettings,
    units_in: &[UnitEstimators<'_>],
    progress: &dyn Progress,
) -> Result<CoupledLoopStudy> {
    ensure_input!(!units_in.is_empty(), "units", "coupled-loop: no unit");
    let seeds = s.evaluation_seeds();
    for su in units_in {
        ensure_input!(
            su.estimators.paper.is_empty() || su.estimators.paper.len() == seeds.len(),
            "networks",
            "coupled-loop: {}: {} network sets for {} evaluation seeds (`eval_seeds`): one per seed, or none",
            su.unit.name,
            su.estimators.paper.len(),
            seeds.len()
        );
    }
    let ncal = 2 + usize::from(s.noisy_calibration);
    let mut units = Vec::new();
    let mut models = Vec::new();
    let mut slew_out = None;
    let conditions = s.grid.points().len();
    progress.start(
        "coupled-loop (calibrations, evaluation runs)",
        (units_in.len() * (1 + ncal + seeds.len() * s.n_eval)) as u64 + 1,
    );
    for (ui, su) in units_in.iter().enumerate() {
        let unit = su.unit;
        // The reference: the ideal loop, full disc grid (docs/coupled.md).
        let ideal = ideal_loop_model(unit, &s.rates, &s.reference_surfaces)?;
        progress.inc(1);
        let mut cals = Vec::new();
        let mut compiled: Vec<(String, Box<CoupledEstimator>)> = vec![(
            "coupled, ideal loop (full disc)".into(),
            ideal.compile(Path::new("coupled-ideal"))?,
        )];
        models.push((unit.name.clone(), "ideal-disc".into(), ideal));
        let methods: &[&str] = if s.noisy_calibration {
            &["steady", "closed-loop", "closed-loop-noisy"]
        } else {
            &["steady", "closed-loop"]
        };
        for &m in methods {
            let (model, cal) = calibrate(s, unit, m, progress)?;
            compiled.push((
                format!("coupled, {m} (reduced disc)"),
                model.compile(Path::new(m))?,
            ));
            models.push((unit.name.clone(), m.into(), model));
            cals.push(cal);
        }
        let reference = &compiled[0].1;
        let mut per_seed = Vec::with_capacity(seeds.len());
        for (si, &seed) in seeds.iter().enumerate() {
            let mut ests: Vec<(String, Est<'_>)> = compiled
                .iter()
                .map(|(n, e)| (n.clone(), Est::Coupled(e)))
                .collect();
            let net = su.estimators.paper.get(si);
            if let Some(n) = net {
                ests.push(("paper networks (Eq. 28)".into(), Est::Paper(n.estimator)));
            }
            let info = net.map(|n| NetworksInfo {
                training_seed: n.made.training_seed,
                campaign: n.made.campaign.clone(),
                full_disc: n.estimator.envelope_check().is_full_disc(),
            });
            per_seed.push(evaluate(
                s, unit, ui, seed, &ests, reference, info, progress,
            )?);
        }
        if ui == 0 {
            let p = GridPoint {
                phi_x: s.slew_tilt * s.slew_lambda.cos(),
                phi_y: s.slew_tilt * s.slew_lambda.sin(),
                omega_s: s.slew_omega_s,
            };
            let cl_model = &compiled[2].1;
            let term = rate_derivative_term(&s.ramp_test(), unit, cl_model, &p)?;
            slew_out = Some(slew(s, unit, cl_model, &term, &p)?);
            progress.inc(1);
        }
        units.push(UnitResult {
            unit: unit.name.clone(),
            calibrations: cals,
            spread: spread(&per_seed),
            seeds: per_seed,
        });
    }
    progress.finish();
    Ok(CoupledLoopStudy {
        format: "gyrowheel-coupled-loop/2".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        settings: s.clone(),
        conditions,
        units,
        slew: slew_out,
        models,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use gyrowheel_dynamics::steady::{steady_state, Condition};
    use gyrowheel_estimator::coupled::SecondOrder;

    #[test]
    fn the_reduced_grid_has_the_documented_conditions() {
        let g = DiscGrid::default();
        let p = g.points();
        assert_eq!(p.len(), (1 + 4 * 16) * 4);
        assert!(p
            .iter()
            .all(|q| q.phi_x.hypot(q.phi_y) <= 4f64.to_radians() + 1e-15));
        // Every direction of the disc, not only the paper's quadrant.
        assert!(p.iter().any(|q| q.phi_x < -0.01 && q.phi_y < -0.01));
    }

    #[test]
    fn settings_out_of_range_are_refused_by_name() {
        let ok = CoupledLoopSettings::default();
        ok.clone().check().unwrap();
        let bad = |f: &dyn Fn(&mut CoupledLoopSettings), name: &str| {
            let mut s = ok.clone();
            f(&mut s);
            let e = s.check().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        };
        bad(&|s| s.n_eval = 1, "n_eval");
        bad(&|s| s.rate_max = 5.0, "rate_max");
        bad(&|s| s.grid.directions = 7, "grid.directions");
        bad(
            &|s| s.grid.spin_rates = vec![150.0, 160.0],
            "grid.spin_rates",
        );
        bad(&|s| s.grid.tilts_deg = vec![0.0, 4.0], "grid.tilts_deg");
        bad(&|s| s.ramp_average_periods = 200, "ramp_average_periods");
        bad(&|s| s.sensors.current_noise = -1.0, "current_noise");
        bad(&|s| s.slew.acceleration = (0.1, 0.0), "slew");
        bad(&|s| s.eval_spin = Some((160.0, 150.0)), "eval_spin");
        bad(&|s| s.eval_seeds = vec![2017, 2018, 2017], "eval_seeds");
        bad(&|s| s.eval_seeds = (0..65).collect(), "eval_seeds");
    }

    #[test]
    fn the_evaluation_seeds_default_to_the_seed_and_the_median_is_the_middle() {
        let mut s = CoupledLoopSettings {
            seed: 11,
            ..CoupledLoopSettings::default()
        };
        assert_eq!(s.evaluation_seeds(), vec![11]);
        s.eval_seeds = vec![3, 1, 2];
        assert_eq!(s.evaluation_seeds(), vec![3, 1, 2]);
        // An old settings file (no `eval_seeds`) still loads, to one seed.
        let old: CoupledLoopSettings = ron::from_str("(seed: 5, n_eval: 10)").unwrap();
        assert_eq!(old.evaluation_seeds(), vec![5]);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_ne!(network_seed(2017), network_seed(2018));
    }

    #[test]
    fn the_exact_inverse_inverts_the_steady_map_of_both_rates() {
        // At a tilted condition, the steady currents of a general (ω_cx, ω_cy) are
        // read back to round-off, from a deliberately rough guess of the map.
        let unit = Unit::design();
        let (fx, fy, ws) = (-0.04, 0.045, 171.0);
        let w = [0.031, -0.044];
        let st = steady_state(
            &unit.truth,
            &Condition {
                phi_x: fx,
                phi_y: fy,
                omega_s: ws,
                omega_c: Vector3::new(w[0], w[1], 0.0),
            },
        )
        .unwrap();
        // A linear guess from two single-axis secant slopes (no quadratic terms).
        let i = |wx: f64, wy: f64| {
            let s = steady_state(
                &unit.truth,
                &Condition {
                    phi_x: fx,
                    phi_y: fy,
                    omega_s: ws,
                    omega_c: Vector3::new(wx, wy, 0.0),
                },
            )
            .unwrap();
            [s.i_x, s.i_y]
        };
        let (i0, ix, iy) = (i(0.0, 0.0), i(0.05, 0.0), i(0.0, 0.05));
        let mut c = [0.0; 12];
        c[0] = i0[0];
        c[1] = i0[1];
        c[2] = (ix[0] - i0[0]) / 0.05;
        c[3] = (ix[1] - i0[1]) / 0.05;
        c[4] = (iy[0] - i0[0]) / 0.05;
        c[5] = (iy[1] - i0[1]) / 0.05;
        let g = SecondOrder { c };
        let lin = g.invert([st.i_x, st.i_y]).unwrap();
        let e = exact_inverse(&unit, fx, fy, ws, [st.i_x, st.i_y], &g).unwrap();
        assert!(
            (e[0] - w[0]).abs() < 1e-13 && (e[1] - w[1]).abs() < 1e-13,
            "{e:?}"
        );
        // The linear guess alone is visibly off: the Newton steps did the work.
        assert!((lin[0] - w[0]).abs().max((lin[1] - w[1]).abs()) > 1e-7);
    }
}
