//! The sensor-noise study.
//!
//! The rate error under a realistic sensor preset over random operating conditions,
//! single-axis as on the table, against the floor that the coil-current noise alone
//! imposes after averaging (docs/noise.md derives it).
//!
//! Each run is a closed-loop simulation (gyrowheel-ratetable's [`Simulation`](gyrowheel_ratetable::sim::Simulation): the
//! nonlinear plant, the spin and rebalance loops, the sensors) at one condition with
//! the table holding one rate; after settling, the telemetry is averaged over the
//! window *as the sensors report it*: the simulation hands every step's tilt
//! pick-off, spin-rate and current-sensor readings to a probe, which averages them.
//!
//! The estimators given that telemetry: Eq. (18) with the *exact* coefficients of
//! the unit (fitted by Eq. 20 at the reported condition itself from the unit's
//! steady states: no network error, so only the noise and the closed loop remain),
//! the paper's networks (Eq. 28, handed in by the caller: the pipeline gives its own),
//! and Eq. (14) with design values for reference.
//!
//! Every random number is drawn serially from seeded generators (conditions from the
//! one sampler's ChaCha12 stream; the noise of each run from ratetable's per-run
//! ChaCha8 stream); only the simulations run in parallel, so the results are
//! bit-identical for a seed whatever RAYON_NUM_THREADS is.
use crate::error::{ensure_setting, Result};
use crate::kit::progress::Progress;
use crate::kit::sampling::{single_axis_errors, Sample, Sampling};
use crate::kit::seeds::Stream;
pub use crate::kit::stats::{quantile, rms, Stats};
use crate::kit::study::{Checked, Estimators, Study};
use crate::kit::telemetry::quantize;
pub use crate::kit::telemetry::{
    exact_coefficients, invert_single, preset, rate_gain, simulate_reported,
    simulate_reported_about, CurrentFloor, Reported,
};
use gyrowheel_dynamics::linear::rates_from_currents;
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::{Coefficients, PaperEstimator, Telemetry};
use gyrowheel_ratetable::sim::{run_rng, ClosedLoopSettings, SensorModel, Sensors, Start};
use gyrowheel_ratetable::{Axis, GridPoint, TableRates};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of the study (`assets/noise.ron`); every field is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseSettings {
    /// The sensor preset.
    pub sensors: SensorModel,
    /// RK4 steps per spin period = sensor samples per spin period.
    pub steps_per_period: usize,
    /// How each run begins: `Steady` (the default) on the exact periodic steady state
    /// of the ideal loop at the run's condition and table rate, with the controller
    /// states consistent with it (the closed-loop campaign's start), so that only the
    /// noise's own transient is left to settle; `Rest` spun up with the loops at rest,
    /// which must learn the 2ωs ripple first (at least 20 periods).
    pub start: Start,
    /// Settling at the table rate before the window, spin periods.
    pub settle_periods: usize,
    /// Averaging window, spin periods.
    pub average_periods: usize,
    /// Random operating conditions (each: ω_cx alone, then ω_cy alone).
    pub n_conditions: usize,
    /// Table rates drawn uniformly in ±rate_max, rad/s.
    pub rate_max: f64,
    /// The study's seed: the conditions, the rates and every run's sensor noise derive from it.
    pub seed: u64,
    /// Also run each condition with only one sensor group noisy (ideal, current only,
    /// tilt only, spin only) to measure each group's share.
    pub shares: bool,
    /// Averaging windows of the window sweep (spin periods); empty = no sweep.
    pub windows: Vec<usize>,
    /// Conditions of the window sweep.
    pub n_window_conditions: usize,
    /// Evaluate the paper's networks too (the command line trains them with the
    /// settings file's `train`; the pipeline gives its own).
    pub networks: bool,
    /// Overrides the GA generations of the networks' training settings (None: as
    /// given).
    pub ga_generations: Option<usize>,
    /// Trials of the direct Monte Carlo of the current averaging (floor check).
    pub floor_check_trials: usize,
    /// Bins of the error histograms (figures).
    pub histogram_bins: usize,
    /// Draw the figures.
    pub figures: bool,
}

impl Default for NoiseSettings {
    fn default() -> Self {
        NoiseSettings {
            sensors: preset(),
            steps_per_period: 512,
            start: Start::Steady,
            settle_periods: 24,
            average_periods: 25,
            n_conditions: 100,
            rate_max: 0.05,
            seed: 2017,
            shares: true,
            windows: vec![1, 2, 5, 10, 25, 50],
            n_window_conditions: 30,
            networks: true,
            ga_generations: None,
            floor_check_trials: 2000,
            histogram_bins: 30,
            figures: true,
        }
    }
}

impl NoiseSettings {
    /// Checks the values once (errors name the parameter): the settings [`Noise::run`]
    /// takes.
    pub fn check(self) -> Result<Checked<NoiseSettings>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    /// The closed-loop runs of one sensor variant: one about each axis per condition.
    ///
    /// ```
    /// use gyrowheel_studies::noise::NoiseSettings;
    /// let s = NoiseSettings { n_conditions: 3, n_window_conditions: 5, ..NoiseSettings::default() };
    /// assert_eq!(s.runs(), 6);
    /// assert_eq!(s.window_runs(), 10);
    /// let none = NoiseSettings { windows: vec![], ..s };
    /// assert_eq!(none.window_runs(), 0);
    /// ```
    pub fn runs(&self) -> usize {
        2 * self.n_conditions
    }

    /// The runs of the window sweep: one about each axis per condition of the sweep
    /// (none without `windows`).
    pub fn window_runs(&self) -> usize {
        if self.windows.is_empty() {
            0
        } else {
            2 * self.n_window_conditions
        }
    }

    fn validate(&self) -> Result<()> {
        let m = &self.sensors;
        for (n, v) in [
            ("tilt_noise", m.tilt_noise),
            ("tilt_resolution", m.tilt_resolution),
            ("tilt_rate_noise", m.tilt_rate_noise),
            ("spin_rate_noise", m.spin_rate_noise),
            ("spin_angle_resolution", m.spin_angle_resolution),
            ("current_noise", m.current_noise),
            ("current_resolution", m.current_resolution),
        ] {
            ensure_setting!(
                v.is_finite() && v >= 0.0,
                format!("sensors.{n}"),
                "`sensors.{n}` = {v}: must be finite and non-negative"
            );
        }
        ensure_setting!(
            m.current_noise > 0.0 || m.current_resolution > 0.0,
            "sensors.current_noise", "`sensors.current_noise` and `sensors.current_resolution` are both 0: there is no current-noise floor to compare with"
        );
        ensure_setting!(
            self.steps_per_period >= 32,
            "steps_per_period",
            "`steps_per_period` = {}: must be at least 32",
            self.steps_per_period
        );
        ensure_setting!(
            self.average_periods >= 1,
            "average_periods",
            "`average_periods` must be at least 1"
        );
        let min_settle = match self.start {
            Start::Steady => 4,
            Start::Rest => 20,
        };
        ensure_setting!(
            self.settle_periods >= min_settle,
            "settle_periods", "`settle_periods` = {}: must be at least {min_settle} with `start: {:?}` (the loops must settle)",
            self.settle_periods,
            self.start
        );
        ensure_setting!(
            self.n_conditions >= 1,
            "n_conditions",
            "`n_conditions` must be at least 1"
        );
        ensure_setting!(
            self.n_conditions <= crate::MAX_CONDITIONS
                && self.n_window_conditions <= crate::MAX_CONDITIONS,
            "n_conditions",
            "`n_conditions` = {}, `n_window_conditions` = {}: at most {} each",
            self.n_conditions,
            self.n_window_conditions,
            crate::MAX_CONDITIONS
        );
        ensure_setting!(
            self.steps_per_period <= 65536
                && self.settle_periods <= 100_000
                && self.average_periods <= 100_000
                && self.windows.len() <= 64
                && self.windows.iter().all(|&w| w <= 100_000)
                && self.floor_check_trials <= 10_000_000,
            "windows", "a count is beyond its limit: steps_per_period ≤ 65536, settle_periods, average_periods and each of `windows` ≤ 100000, at most 64 `windows`, floor_check_trials ≤ 10000000"
        );
        crate::kit::check::check_rate_max(self.rate_max)?;
        ensure_setting!(
            self.windows.iter().all(|&w| w >= 1),
            "windows",
            "`windows`: every window must be at least 1 spin period"
        );
        ensure_setting!(
            self.windows.is_empty() || self.n_window_conditions >= 1,
            "n_window_conditions",
            "`n_window_conditions` must be at least 1 when `windows` is given"
        );
        ensure_setting!(
            self.histogram_bins >= 1,
            "histogram_bins",
            "`histogram_bins` must be at least 1"
        );
        if let Some(g) = self.ga_generations {
            ensure_setting!(
                g >= 1,
                "ga_generations",
                "`ga_generations` must be at least 1"
            );
        }
        Ok(())
    }
}

/// The direct Monte Carlo of the averaging: `trials` windows of `samples` readings of a
/// current with a random offset (uniform over one ADC step), a 2ωs ripple of three
/// steps at a random phase, white noise σ_i and the ADC; the RMS of (mean reading −
/// mean current) against σ_eff/√N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FloorCheck {
    /// Windows simulated.
    pub trials: usize,
    /// Readings per window N.
    pub samples: usize,
    /// The measured RMS of (mean reading − mean current), A.
    pub measured_rms: f64,
    /// The derived floor σ_eff/√N, A.
    pub derived: f64,
    /// measured_rms / derived (1 when the derivation holds).
    pub ratio: f64,
    /// Relative standard error of the measured RMS, 1/√(2·trials).
    pub relative_standard_error: f64,
}

/// The direct Monte Carlo of the current averaging ([`FloorCheck`]) for `m`'s current
/// sensor: `trials` windows of `samples` readings, the 2ωs ripple sampled
/// `steps_per_period` times per spin period, from the floor-check stream of `seed`.
pub fn floor_check(
    m: &SensorModel,
    samples: usize,
    steps_per_period: usize,
    trials: usize,
    seed: u64,
) -> FloorCheck {
    let f = CurrentFloor::new(m, samples);
    let mut rng = ChaCha12Rng::seed_from_u64(Stream::NoiseFloorCheck.seed(seed));
    let lsb = m.current_resolution;
    let mut s2 = 0.0;
    for _ in 0..trials {
        let off = 0.3 + lsb * (rng.random::<f64>() - 0.5);
        let ph = std::f64::consts::TAU * rng.random::<f64>();
        let amp = 3.0 * lsb;
        let (mut sr, mut sx) = (0.0, 0.0);
        for k in 0..samples {
            let x = off
                + amp
                    * (2.0 * std::f64::consts::TAU * k as f64 / steps_per_period as f64 + ph).sin();
            let n: f64 = StandardNormal.sample(&mut rng);
            sr += quantize(x + m.current_noise * n, lsb);
            sx += x;
        }
        let d = (sr - sx) / samples as f64;
        s2 += d * d;
    }
    let measured = (s2 / trials.max(1) as f64).sqrt();
    FloorCheck {
        trials,
        samples,
        measured_rms: measured,
        derived: f.sigma_mean,
        ratio: measured / f.sigma_mean,
        relative_standard_error: 1.0 / (2.0 * trials.max(1) as f64).sqrt(),
    }
}

/// The sensor groups of the share runs.
pub fn variants(m: &SensorModel) -> Vec<(&'static str, SensorModel)> {
    let ideal = SensorModel::IDEAL;
    vec![
        ("all", *m),
        ("ideal", ideal),
        (
            "current only",
            SensorModel {
                current_noise: m.current_noise,
                current_resolution: m.current_resolution,
                ..ideal
            },
        ),
        (
            "tilt only",
            SensorModel {
                tilt_noise: m.tilt_noise,
                tilt_resolution: m.tilt_resolution,
                tilt_rate_noise: m.tilt_rate_noise,
                ..ideal
            },
        ),
        (
            "spin only",
            SensorModel {
                spin_rate_noise: m.spin_rate_noise,
                spin_angle_resolution: m.spin_angle_resolution,
                ..ideal
            },
        ),
    ]
}

/// The errors of one run (estimate − truth on the axis turned about), rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunErrors {
    /// Index of the condition, 0-based, in draw order.
    pub condition: usize,
    /// `x` (ω_cx alone) or `y` (ω_cy alone).
    pub axis: char,
    /// The table rate applied, rad/s.
    pub rate: f64,
    /// The current-noise floor of this run, k·σ_eff/√N, rad/s.
    pub floor: f64,
    /// The unit's exact steady-state map inverted at the reported telemetry (no model
    /// error at all: only the noise and the closed loop remain).
    pub inverse: f64,
    /// … with the applied currents instead of the current sensor's.
    pub inverse_no_current_sensor: f64,
    /// … with the true mean tilt and spin rate as inputs.
    pub inverse_true_inputs: f64,
    /// Eq. (18), exact coefficients, reported telemetry.
    pub exact: f64,
    /// … with the applied currents instead of the current sensor's (no current-sensor
    /// noise; tilt, spin and closed loop remain).
    pub exact_no_current_sensor: f64,
    /// … with the true mean tilt and spin rate instead of the sensors' (the noise
    /// enters through the loop only).
    pub exact_true_inputs: f64,
    /// The networks (Eq. 28), reported telemetry (NaN without networks).
    pub networks: f64,
    /// The networks with the applied currents.
    pub networks_no_current_sensor: f64,
    /// Eq. (14), design values, reported telemetry.
    pub eq14: f64,
    /// The reported telemetry was outside the networks' envelope.
    pub out_of_envelope: bool,
}

struct RunEstimators<'a> {
    unit: &'a Unit,
    rates: Vec<f64>,
    nets: Option<&'a PaperEstimator>,
}

impl RunEstimators<'_> {
    fn errors(
        &self,
        c: &Sample,
        idx: usize,
        axis: Axis,
        r: &Reported,
        fl: &CurrentFloor,
    ) -> Result<RunErrors> {
        type Pick = fn((f64, f64)) -> f64;
        let (rate, pick): (f64, Pick) = match axis {
            Axis::X => (c.w_x, |v| v.0),
            _ => (c.w_y, |v| v.1),
        };
        let eq18 = |fx: f64, fy: f64, ws: f64, ix: f64, iy: f64| -> Result<f64> {
            let f = exact_coefficients(self.unit, fx, fy, ws, &self.rates)?;
            Ok(pick(f.coefficients().rates(ix, iy)) - rate)
        };
        let f = exact_coefficients(self.unit, r.phi_x, r.phi_y, r.omega_s, &self.rates)?;
        let c18: Coefficients = f.coefficients();
        let lin = |ix: f64, iy: f64| pick(c18.rates(ix, iy)) - rate;
        let (mut nets, mut nets_nc, mut out) = (f64::NAN, f64::NAN, false);
        if let Some(est) = self.nets {
            let t = |ix: f64, iy: f64| Telemetry {
                phi_x: r.phi_x,
                phi_y: r.phi_y,
                omega_s: r.omega_s,
                i_x: ix,
                i_y: iy,
            };
            let e = est.estimate(&t(r.i_x, r.i_y));
            nets = pick((e.omega_cx, e.omega_cy)) - rate;
            out = !e.in_envelope;
            let e = est.estimate(&t(r.applied_i_x, r.applied_i_y));
            nets_nc = pick((e.omega_cx, e.omega_cy)) - rate;
        }
        let inv = |fx: f64, fy: f64, ws: f64, ix: f64, iy: f64| -> Result<f64> {
            invert_single(self.unit, fx, fy, ws, axis, ix, iy, &f).map(|w| w - rate)
        };
        Ok(RunErrors {
            inverse: inv(r.phi_x, r.phi_y, r.omega_s, r.i_x, r.i_y)?,
            inverse_no_current_sensor: inv(
                r.phi_x,
                r.phi_y,
                r.omega_s,
                r.applied_i_x,
                r.applied_i_y,
            )?,
            inverse_true_inputs: inv(r.true_phi_x, r.true_phi_y, r.true_omega_s, r.i_x, r.i_y)?,
            condition: idx,
            axis: if axis == Axis::X { 'x' } else { 'y' },
            rate,
            floor: rate_gain(self.unit, c.phi_x, c.phi_y, c.omega_s) * fl.sigma_mean,
            exact: lin(r.i_x, r.i_y),
            exact_no_current_sensor: lin(r.applied_i_x, r.applied_i_y),
            exact_true_inputs: eq18(r.true_phi_x, r.true_phi_y, r.true_omega_s, r.i_x, r.i_y)?,
            networks: nets,
            networks_no_current_sensor: nets_nc,
            eq14: pick(rates_from_currents(
                &self.unit.design,
                r.phi_x,
                r.phi_y,
                r.omega_s,
                r.i_x,
                r.i_y,
            )) - rate,
            out_of_envelope: out,
        })
    }
}

/// Statistics of one estimator in the main study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorResult {
    /// The estimator's name.
    pub estimator: String,
    /// Reported telemetry (what the acceptance is about).
    pub reported: Stats,
    /// Applied currents instead of the current sensor's: everything but the current
    /// sensor (tilt and spin sensors, the closed loop, the estimator's model error).
    pub no_current_sensor: Stats,
    /// reported − no_current_sensor: the current sensor's contribution alone.
    pub current_sensor_only: Stats,
    /// reported RMS / floor RMS.
    pub ratio_to_floor: f64,
}

/// One sensor group's share (the condition set of the main study).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Share {
    /// The variant's name: which sensor group is noisy (`ideal`, `current only`, …).
    pub variant: String,
    /// The sensor model of the variant.
    pub sensors: SensorModel,
    /// Exact inverse, reported telemetry.
    pub inverse: Stats,
    /// Exact inverse, true tilt and spin as inputs (noise through the loop only).
    pub inverse_true_inputs: Stats,
    /// Eq. (18) exact, reported telemetry.
    pub exact: Stats,
    /// Networks, reported telemetry.
    pub networks: Option<Stats>,
    /// inverse RMS / floor RMS.
    pub ratio_to_floor: f64,
}

/// One point of the window sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowPoint {
    /// Averaging window, spin periods.
    pub periods: usize,
    /// Averaging window, samples N.
    pub samples: usize,
    /// Exact inverse, reported telemetry; and with the applied currents.
    pub inverse: Stats,
    /// Exact inverse with the applied currents instead of the current sensor's.
    pub inverse_no_current_sensor: Stats,
    /// Eq. (18) exact.
    pub exact: Stats,
    /// RMS of the current-noise floor k·σ_eff/√N over the runs, rad/s.
    pub floor_rms: f64,
    /// The exact inverse's RMS / floor RMS.
    pub ratio_to_floor: f64,
}

/// The acceptance: rate-error RMS within 1.5× of the derived floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Acceptance {
    /// The estimator judged (the first: the exact inverse of the unit's map).
    pub estimator: String,
    /// Its rate-error RMS on the reported telemetry, rad/s.
    pub rms: f64,
    /// The floor's RMS, rad/s.
    pub floor_rms: f64,
    /// rms / floor_rms.
    pub ratio: f64,
    /// The acceptance bound on the ratio (1.5).
    pub bound: f64,
    /// 95 % interval of the ratio from the sampling error of the RMS (1.96/√(2n)).
    pub ratio_interval: (f64, f64),
    /// ratio ≤ bound.
    pub pass: bool,
}

/// Training summary of the networks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworksInfo {
    /// How the networks' campaign is named.
    pub campaign: String,
    /// How the networks' training settings are named (their file).
    pub train_settings: String,
    /// GA generations actually used.
    pub ga_generations: usize,
    /// The training seed.
    pub seed: u64,
    /// Wall time of the training (not written: the JSON is bit-identical for a seed).
    #[serde(skip)]
    pub seconds: f64,
    /// The networks' own error on noise-free steady telemetry at the same conditions
    /// (single-axis), rad/s: their model error.
    pub noise_free: Stats,
    /// √(model² + exact-inverse²), rad/s: the networks' RMS under the noise if their
    /// model error and the exact inverse's noise error add independently (not written:
    /// it follows from the file's values).
    #[serde(skip)]
    pub independent_rms: f64,
}

/// Everything the study produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseStudy {
    /// The file format's name and version (`gyrowheel-noise/1`).
    pub format: String,
    /// The tool that wrote it.
    pub tool: String,
    /// The crate version that wrote it.
    pub version: String,
    /// The study's seed.
    pub seed: u64,
    /// The unit's name.
    pub unit: String,
    /// The settings run.
    pub settings: NoiseSettings,
    /// Window length in seconds at the ends of the spin range.
    pub window_seconds: (f64, f64),
    /// Sensor sample rate at the ends of the spin range, Hz.
    pub sample_rate_hz: (f64, f64),
    /// The current-noise floor of the sensor preset (docs/noise.md §2).
    pub floor: CurrentFloor,
    /// The rate gain k = k_c/h_s of Eq. (15) over the runs: min, max, RMS.
    pub rate_gain: (f64, f64, f64),
    /// RMS over the runs of k·σ_eff/√N, rad/s.
    pub floor_rms: f64,
    /// The direct Monte Carlo of the current averaging.
    pub floor_check: FloorCheck,
    /// Random operating conditions.
    pub n_conditions: usize,
    /// Runs: two per condition (ω_cx alone, then ω_cy alone).
    pub n_runs: usize,
    /// Each estimator's statistics over the runs (the exact inverse first).
    pub estimators: Vec<EstimatorResult>,
    /// Each sensor group's share (empty unless `shares`).
    pub shares: Vec<Share>,
    /// The window sweep (empty unless `windows`).
    pub windows: Vec<WindowPoint>,
    /// The networks' training summary (`None` unless `networks`).
    pub networks: Option<NetworksInfo>,
    /// Runs whose networks' inputs fell outside the envelope they were trained over.
    pub out_of_envelope: usize,
    /// The acceptance of the exact inverse against the floor.
    pub acceptance: Acceptance,
    /// Every run's errors.
    pub runs: Vec<RunErrors>,
}

fn closed_loop(s: &NoiseSettings, m: SensorModel) -> ClosedLoopSettings {
    ClosedLoopSettings {
        steps_per_period: s.steps_per_period,
        start: s.start,
        settle_periods: s.settle_periods,
        steady_settle_periods: s.settle_periods,
        average_periods: s.average_periods,
        sensors: Sensors::Custom(m),
        ..ClosedLoopSettings::default()
    }
}

/// Per-variant seeds (the run streams of ratetable's run_rng hang off these).
fn variant_seed(seed: u64, v: usize) -> u64 {
    Stream::NoiseVariant.seed_at(seed, v as u64)
}

/// What the noise study reads beyond its settings.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// The unit simulated (its true values) and inverted exactly.
    pub unit: &'a Unit,
    /// The estimators: the first set of the paper's networks, if any, is evaluated
    /// beside the exact estimators when `networks` is set (its provenance is
    /// recorded in `networks`); the coupled estimator is not read.
    pub estimators: Estimators<'a>,
}

/// The sensor-noise study: [`NoiseSettings`] → [`Checked`] → [`Noise::run`] →
/// [`NoiseStudy`].
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::kit::study::{Estimators, Study};
/// use gyrowheel_studies::noise::{Inputs, Noise, NoiseSettings};
///
/// // Two conditions, short runs, no sweep: the exact estimators against the floor.
/// let s = NoiseSettings {
///     steps_per_period: 64,
///     settle_periods: 4,
///     average_periods: 2,
///     n_conditions: 2,
///     shares: false,
///     windows: vec![],
///     networks: false,
///     floor_check_trials: 10,
///     ..NoiseSettings::default()
/// };
/// let unit = Unit::design();
/// let inputs = Inputs { unit: &unit, estimators: Estimators::none() };
/// let st = Noise::run(&Noise::check(s).unwrap(), &inputs, &gyrowheel_studies::Silent).unwrap();
/// assert_eq!(st.n_runs, 4);
/// assert!(st.floor_rms > 0.0);
/// ```
pub struct Noise;

impl Study for Noise {
    type Settings = NoiseSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = NoiseStudy;

    fn check(settings: NoiseSettings) -> Result<Checked<NoiseSettings>> {
        settings.check()
    }

    /// Runs the study; `progress` counts the simulations.
    fn run(
        s: &Checked<NoiseSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<NoiseStudy> {
        study(s, inputs, progress)
    }
}

fn study(s: &NoiseSettings, inputs: &Inputs<'_>, progress: &dyn Progress) -> Result<NoiseStudy> {
    let unit = inputs.unit;
    let networks = inputs.estimators.first_paper();
    let rates = TableRates::default().values();
    let nets = networks
        .as_ref()
        .filter(|_| s.networks)
        .map(|n| n.estimator);
    let domain = Sampling::of_unit(unit, s.rate_max);
    let conds = domain.draw(s.n_conditions, s.seed);
    let n_samples = s.average_periods * s.steps_per_period;
    let fl = CurrentFloor::new(&s.sensors, n_samples);
    let ests = RunEstimators {
        unit,
        rates: rates.clone(),
        nets,
    };
    let all_variants = variants(&s.sensors);
    let vs: Vec<usize> = if s.shares {
        (0..all_variants.len()).collect()
    } else {
        vec![0]
    };
    // Jobs: (variant, condition, axis), in order; simulations in parallel.
    let jobs: Vec<(usize, usize, Axis)> = vs
        .iter()
        .flat_map(|&v| (0..conds.len()).flat_map(move |c| [(v, c, Axis::X), (v, c, Axis::Y)]))
        .collect();
    let total = jobs.len() as u64 + s.window_runs() as u64;
    progress.start("noise", total);
    let results: Vec<RunErrors> = jobs
        .par_iter()
        .map(|&(v, ci, axis)| -> Result<RunErrors> {
            let c = &conds[ci];
            let cl = closed_loop(s, all_variants[v].1);
            let p = GridPoint {
                phi_x: c.phi_x,
                phi_y: c.phi_y,
                omega_s: c.omega_s,
            };
            let rate = if axis == Axis::X { c.w_x } else { c.w_y };
            let rng = run_rng(variant_seed(s.seed, v), ci, axis);
            let r = simulate_reported(unit, &p, axis, rate, &cl, &[s.average_periods], rng)?;
            let e = ests.errors(c, ci, axis, &r[0], &fl)?;
            progress.inc(1);
            Ok(e)
        })
        .collect::<Result<_>>()?;
    let nrun = 2 * conds.len();
    let main = &results[..nrun];
    let floor_rms = rms(main.iter().map(|r| r.floor));
    let gains: Vec<f64> = conds
        .iter()
        .map(|c| rate_gain(unit, c.phi_x, c.phi_y, c.omega_s))
        .collect();
    let col = |rs: &[RunErrors], f: fn(&RunErrors) -> f64| {
        Stats::plain(&rs.iter().map(f).collect::<Vec<_>>())
    };
    let mut estimators = vec![
        EstimatorResult {
            estimator: "exact inverse of the unit's map".into(),
            reported: col(main, |r| r.inverse),
            no_current_sensor: col(main, |r| r.inverse_no_current_sensor),
            current_sensor_only: col(main, |r| r.inverse - r.inverse_no_current_sensor),
            ratio_to_floor: col(main, |r| r.inverse).rms / floor_rms,
        },
        EstimatorResult {
            estimator: "Eq. (18), exact coefficients".into(),
            reported: col(main, |r| r.exact),
            no_current_sensor: col(main, |r| r.exact_no_current_sensor),
            current_sensor_only: col(main, |r| r.exact - r.exact_no_current_sensor),
            ratio_to_floor: col(main, |r| r.exact).rms / floor_rms,
        },
    ];
    if nets.is_some() {
        estimators.push(EstimatorResult {
            estimator: "networks (Eq. 28)".into(),
            reported: col(main, |r| r.networks),
            no_current_sensor: col(main, |r| r.networks_no_current_sensor),
            current_sensor_only: col(main, |r| r.networks - r.networks_no_current_sensor),
            ratio_to_floor: col(main, |r| r.networks).rms / floor_rms,
        });
    }
    estimators.push(EstimatorResult {
        estimator: "Eq. (14), design values".into(),
        reported: col(main, |r| r.eq14),
        no_current_sensor: Stats::plain(&[]),
        current_sensor_only: Stats::plain(&[]),
        ratio_to_floor: col(main, |r| r.eq14).rms / floor_rms,
    });
    let shares: Vec<Share> = vs
        .iter()
        .enumerate()
        .map(|(k, &v)| {
            let rs = &results[k * nrun..(k + 1) * nrun];
            Share {
                variant: all_variants[v].0.into(),
                sensors: all_variants[v].1,
                inverse: col(rs, |r| r.inverse),
                inverse_true_inputs: col(rs, |r| r.inverse_true_inputs),
                exact: col(rs, |r| r.exact),
                networks: nets.is_some().then(|| col(rs, |r| r.networks)),
                ratio_to_floor: col(rs, |r| r.inverse).rms / floor_rms,
            }
        })
        .collect();
    // The networks' own (noise-free, steady) error at the same conditions.
    let networks = match (networks.map(|n| n.made), nets) {
        (Some(n), Some(est)) => {
            let (e, _, _) = single_axis_errors(
                unit,
                Some(est),
                &conds,
                gyrowheel_dynamics::steady::DEFAULT_POINTS,
            )?;
            let noise_free = Stats::plain(&e);
            Some(NetworksInfo {
                campaign: n.campaign.clone(),
                train_settings: n.train_settings.clone(),
                ga_generations: n.ga_generations,
                seed: n.training_seed,
                seconds: n.seconds,
                independent_rms: noise_free.rms.hypot(estimators[0].reported.rms),
                noise_free,
            })
        }
        _ => None,
    };
    // Window sweep: one run per condition and axis with consecutive windows.
    let mut windows = Vec::new();
    if !s.windows.is_empty() {
        let wconds = domain.draw(
            s.n_window_conditions,
            Stream::NoiseWindowConditions.seed(s.seed),
        );
        let wjobs: Vec<(usize, Axis)> = (0..wconds.len())
            .flat_map(|c| [(c, Axis::X), (c, Axis::Y)])
            .collect();
        let cl = closed_loop(s, s.sensors);
        let per: Vec<Vec<RunErrors>> = wjobs
            .par_iter()
            .map(|&(ci, axis)| -> Result<Vec<RunErrors>> {
                let c = &wconds[ci];
                let p = GridPoint {
                    phi_x: c.phi_x,
                    phi_y: c.phi_y,
                    omega_s: c.omega_s,
                };
                let rate = if axis == Axis::X { c.w_x } else { c.w_y };
                let rng = run_rng(variant_seed(s.seed, 100), ci, axis);
                let rs = simulate_reported(unit, &p, axis, rate, &cl, &s.windows, rng)?;
                let no_nets = RunEstimators {
                    unit,
                    rates: rates.clone(),
                    nets: None,
                };
                let out = rs
                    .iter()
                    .map(|r| {
                        no_nets.errors(c, ci, axis, r, &CurrentFloor::new(&s.sensors, r.samples))
                    })
                    .collect::<Result<Vec<_>>>()?;
                progress.inc(1);
                Ok(out)
            })
            .collect::<Result<_>>()?;
        for (k, &w) in s.windows.iter().enumerate() {
            let rs: Vec<RunErrors> = per.iter().map(|v| v[k]).collect();
            let fr = rms(rs.iter().map(|r| r.floor));
            let ex = col(&rs, |r| r.inverse);
            windows.push(WindowPoint {
                periods: w,
                samples: w * s.steps_per_period,
                inverse: ex,
                inverse_no_current_sensor: col(&rs, |r| r.inverse_no_current_sensor),
                exact: col(&rs, |r| r.exact),
                floor_rms: fr,
                ratio_to_floor: ex.rms / fr,
            });
        }
    }
    progress.finish();
    let floor_check = floor_check(
        &s.sensors,
        n_samples,
        s.steps_per_period,
        s.floor_check_trials,
        s.seed,
    );
    let ex = &estimators[0];
    let half = 1.96 / (2.0 * nrun as f64).sqrt();
    let ratio = ex.reported.rms / floor_rms;
    let acceptance = Acceptance {
        estimator: ex.estimator.clone(),
        rms: ex.reported.rms,
        floor_rms,
        ratio,
        bound: 1.5,
        ratio_interval: (ratio * (1.0 - half), ratio * (1.0 + half)),
        pass: ratio <= 1.5,
    };
    let (wmin, wmax) = (unit.envelope.spin_min, unit.envelope.spin_max);
    let tau = std::f64::consts::TAU;
    Ok(NoiseStudy {
        format: "gyrowheel-noise/1".into(),
        tool: "gyrowheel noise".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: s.seed,
        unit: unit.name.clone(),
        settings: (*s).clone(),
        window_seconds: (
            s.average_periods as f64 * tau / wmax,
            s.average_periods as f64 * tau / wmin,
        ),
        sample_rate_hz: (
            s.steps_per_period as f64 * wmin / tau,
            s.steps_per_period as f64 * wmax / tau,
        ),
        floor: fl,
        rate_gain: (
            gains.iter().copied().fold(f64::INFINITY, f64::min),
            gains.iter().copied().fold(0.0, f64::max),
            rms(gains.iter().copied()),
        ),
        floor_rms,
        floor_check,
        n_conditions: conds.len(),
        n_runs: nrun,
        estimators,
        shares,
        windows,
        networks,
        out_of_envelope: main.iter().filter(|r| r.out_of_envelope).count(),
        acceptance,
        runs: main.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_sensors_report_the_true_telemetry() {
        // A second way to the reported telemetry: with ideal sensors every reading is
        // the true value, so the averaged readings equal the true means exactly.
        let unit = Unit::design();
        let cl = ClosedLoopSettings {
            steps_per_period: 64,
            settle_periods: 4,
            average_periods: 2,
            sensors: Sensors::Custom(SensorModel::IDEAL),
            ..ClosedLoopSettings::default()
        };
        let p = GridPoint {
            phi_x: 0.02,
            phi_y: 0.03,
            omega_s: 157.08,
        };
        let r = simulate_reported(
            &unit,
            &p,
            Axis::X,
            0.01,
            &cl,
            &[2, 1],
            run_rng(1, 0, Axis::X),
        )
        .unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].samples, 2 * 64);
        assert_eq!(r[1].samples, 64);
        for w in &r {
            assert_eq!(w.phi_x, w.true_phi_x);
            assert_eq!(w.phi_y, w.true_phi_y);
            assert_eq!(w.omega_s, w.true_omega_s);
            assert_eq!(w.i_x, w.applied_i_x);
            assert_eq!(w.i_y, w.applied_i_y);
        }
    }

    #[test]
    fn the_floor_is_the_dithered_white_noise_of_the_mean() {
        let f = CurrentFloor::new(&preset(), 100);
        assert!(f.dithered);
        let want = (1e-6f64 + (4.0f64 / 4096.0).powi(2) / 12.0).sqrt() / 10.0;
        assert!((f.sigma_mean - want).abs() < 1e-15, "{f:?}");
    }

    #[test]
    fn settings_out_of_range_are_refused_by_name() {
        let s = NoiseSettings {
            rate_max: 5.0,
            ..NoiseSettings::default()
        };
        assert!(s.check().unwrap_err().to_string().contains("rate_max"));
        let s = NoiseSettings {
            n_conditions: crate::MAX_CONDITIONS + 1,
            ..NoiseSettings::default()
        };
        assert!(s.check().unwrap_err().to_string().contains("n_conditions"));
    }
}
