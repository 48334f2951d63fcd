//! The gyro engine of the dynamic study (`study::dynamic`) and of the datasheet's
//! dynamics rows. The GyroWheel as a gyro, in time: the closed loop of gyrowheel-ratetable
//! (spin and rebalance loops, sensor models) driven by a time-varying spacecraft rate
//! about x_c and y_c (sine tests at a list of frequencies, a step, a slew), with the
//! rate estimators run online on the sensor streams through a causal filter
//! (docs/gyro.md).
//!
//! **Where the filter sits.** Every filter acts on the five sensor streams the
//! estimators read (tilt pick-offs φx, φy, spin-rate reading ωs, coil-current
//! readings i_x, i_y), sampled at the loop rate h = T/`steps_per_period` (T = 2π/ωs,
//! the spin period), before the estimator; the estimator is evaluated on the filtered
//! streams every `decimation` samples (the output rate). Three reasons: the
//! estimators were calibrated on spin-period means of the currents at a held
//! condition (Eq. 20), so the spin-period mean of the streams is what they were
//! fitted to; Eq. (28) is linear in the currents with coefficients that vary slowly
//! with (φx, φy, ωs), so for the paper's networks filtering before or after the
//! estimator is the same to first order, while the coupled estimator's second-order
//! inversion is only consistent with averaged currents; and filtering after the
//! estimator would need it evaluated at every loop sample (four networks at
//! 10–15 kHz) instead of at the output rate.
//!
//! **Filters** ([`Filter`]), each initialized on its first input (as if that value
//! had always been there), so a run that starts on the steady state starts settled:
//!
//! * `MovingAverage`: the boxcar over the n = T/h samples of one spin period,
//!   H(z) = (1/n) Σ_{k<n} z⁻ᵏ. On the unit circle H = e^{−iω(n−1)h/2} sin(nωh/2) /
//!   (n sin(ωh/2)); in continuous time |H| = |sin(πfT)/(πfT)| with delay T/2. Its
//!   zeros at every multiple of 1/T remove the spin harmonics of the currents (the
//!   2ωs ripple of the tilted rotor) exactly, whatever their amplitude.
//! * `TwoStage`: two such boxcars in cascade (a triangle over 2T): |H|² of the
//!   above, delay T, the same zeros doubled (sidelobes −26.5 dB instead of −13.3 dB).
//! * `CriticallyDamped { corner }`: two equal first-order stages, y_k = y_{k−1} +
//!   α (x_k − y_{k−1}), α = 1 − e^{−ω_p h}, ω_p = 2π·`corner` (the pole, Hz):
//!   H(s) = ω_p²/(s + ω_p)², no overshoot, |H| = 1/(1 + (ω/ω_p)²) (−3 dB at
//!   0.644 ω_p), DC group delay 2/ω_p (discrete: 2(1−α)/α samples). It does not null
//!   the spin harmonics: the 2ωs ripple is attenuated by (ω_p/2ωs)² only.
//! * `Raw`: no filter (the loop's own response, a diagnostic: the spin ripple is in
//!   the estimate).
//!
//! **Measures.** Frequency response (gain and phase of the estimate against the true
//! rate by a least-squares sine fit at the known frequency, over whole periods after
//! the transient); the −3 dB bandwidth relative to the gain at the lowest tested
//! frequency, bracketed by the tested frequencies and refined by bisection with extra
//! sine runs until the bracket is no wider than `sine.bandwidth_tolerance` (or reported
//! as below or above the tested range, [`Bandwidth`]); the group delay
//! τ_g(f) = −dφ/dω of the unwrapped phase at every tested frequency, from two extra
//! sine runs at f(1 ± `sine.delay_step`), and its value at DC τ₀ extrapolated from the
//! phase delays −φ/ω ≈ τ₀ + cω² at the two lowest (the phase is odd in ω); the
//! step response (10–90 % rise time, 2 % settling time, overshoot, 50 % delay); the
//! slew error e(t) = ω̂(t) − ω(t) and its maximum, set against the pure-delay
//! prediction ω(t − τ_g) − ω(t) ≈ −ω̇ τ_g.
//!
//! Seeded and deterministic: the sensor noise of run k comes from [`run_rng`]
//! (ChaCha8 on stream k of the seed); runs go in parallel (rayon) and are collected in
//! order, so the outcome is bit-identical at any thread count.
use crate::error::{ensure_input, ensure_setting, ensure_solve, Result, StudyError};
pub use crate::kit::filter::{Filter, FilterState, ResponseCurve};
pub use crate::kit::profile::SlewSettings;
use crate::kit::progress::Progress;
use crate::kit::study::Checked;
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::{Coefficients, PaperEstimator, RateEstimator, Telemetry};
use gyrowheel_ratetable::profile::{SensorSample, TableProfile};
use gyrowheel_ratetable::sim::{ClosedLoopSettings, Segment, SensorModel, Sensors, Simulation};
use gyrowheel_ratetable::{Axis, GridPoint, TableRates};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Least-squares fit of y ≈ a sin(2πft) + b cos(2πft) + c (normal equations, LU);
/// returns (A, φ, c) with y ≈ A sin(2πft + φ) + c, A = √(a² + b²), φ = atan2(b, a).
/// `None` when fewer than four samples or the system is singular.
///
/// ```
/// use gyrowheel_studies::kit::gyro::sine_fit;
/// let t: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-3).collect();
/// let y: Vec<f64> = t.iter().map(|t| 2.0 * (std::f64::consts::TAU * 3.0 * t + 0.5).sin() + 0.25).collect();
/// let (a, ph, c) = sine_fit(&t, &y, 3.0).unwrap();
/// assert!((a - 2.0).abs() < 1e-12 && (ph - 0.5).abs() < 1e-12 && (c - 0.25).abs() < 1e-12);
/// assert!(sine_fit(&t[..3], &y[..3], 3.0).is_none());
/// ```
pub fn sine_fit(t: &[f64], y: &[f64], f: f64) -> Option<(f64, f64, f64)> {
    if t.len() != y.len() || t.len() < 4 {
        return None;
    }
    let w = TAU * f;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (&tk, &yk) in t.iter().zip(y) {
        let (s, c) = (w * tk).sin_cos();
        let v = nalgebra::Vector3::new(s, c, 1.0);
        m += v * v.transpose();
        r += v * yk;
    }
    let x = m.lu().solve(&r)?;
    // a sin + b cos = A sin(wt + φ), A = √(a²+b²), φ = atan2(b, a).
    let amp = x[0].hypot(x[1]);
    let ph = x[1].atan2(x[0]);
    (amp.is_finite() && ph.is_finite()).then_some((amp, ph, x[2]))
}

/// The phase φ wrapped into (−π, π].
fn wrap(p: f64) -> f64 {
    let mut p = p % TAU;
    if p > PI {
        p -= TAU;
    } else if p <= -PI {
        p += TAU;
    }
    p
}

/// The sine tests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SineSettings {
    /// Test frequencies, Hz, increasing. The lowest gives the reference gain of the
    /// −3 dB point; the group delay at DC is extrapolated from the two lowest, which
    /// must lie well below the loop's peaking (≈ 3 Hz on the design unit): ≤ 0.5 Hz.
    pub frequencies: Vec<f64>,
    /// Rate amplitude, rad/s (one axis at a time).
    pub amplitude: f64,
    /// Time before the fit window, s: the loop's and the filter's transient.
    pub settle: f64,
    /// Fit window, s (rounded up to whole sine periods), at least `min_periods`.
    pub fit_seconds: f64,
    /// The fit window holds at least this many sine periods.
    pub min_periods: usize,
    /// The −3 dB point is refined by bisection until its bracket is at most this
    /// wide, Hz.
    pub bandwidth_tolerance: f64,
    /// The group delay at f is the central difference of the phase between
    /// f(1 − δ) and f(1 + δ), δ = `delay_step`.
    pub delay_step: f64,
}

impl Default for SineSettings {
    fn default() -> Self {
        SineSettings {
            frequencies: vec![0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 12.0, 15.0, 20.0],
            amplitude: 0.02,
            settle: 1.0,
            fit_seconds: 1.0,
            min_periods: 2,
            bandwidth_tolerance: 0.01,
            delay_step: 0.05,
        }
    }
}

/// The step tests: one axis at a time (the other axis' estimate shows the coupling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepSettings {
    /// Final rate about the stepped axis, rad/s.
    pub rate: f64,
    /// Time of the step, s (the filters settled on the rate 0 before it).
    pub at: f64,
    /// Ramp time of the step, s (a true step would be an impulsive acceleration).
    pub rise: f64,
    /// Total duration, s; the final value is the mean over the last `tail` s.
    pub duration: f64,
    /// The final value's averaging window at the end of the run, s.
    pub tail: f64,
}

impl Default for StepSettings {
    fn default() -> Self {
        StepSettings {
            rate: 0.02,
            at: 0.2,
            rise: 0.002,
            duration: 1.5,
            tail: 0.3,
        }
    }
}

/// Settings of the study (`assets/gyro.ron`); every field is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GyroSettings {
    /// The operating condition: tilt φ (rad), its direction λ (rad), spin rate ωs
    /// (rad/s).
    pub tilt: f64,
    /// Direction λ of the tilt, rad.
    pub lambda: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// The sensor model (docs/noise.md §1).
    pub sensors: SensorModel,
    /// RK4 steps (= sensor samples) per spin period.
    pub steps_per_period: usize,
    /// Settling on the steady state at rest before each run, spin periods.
    pub settle_periods: usize,
    /// The estimators run every `decimation` samples (the output rate).
    pub decimation: usize,
    /// The causal filters applied to each estimator's output; each pair is a channel.
    pub filters: Vec<Filter>,
    /// The sine (frequency response) tests.
    pub sine: SineSettings,
    /// The step tests.
    pub step: StepSettings,
    /// The slew test.
    pub slew: SlewSettings,
    /// Train the paper's networks for the command (steady campaign, paper grid).
    pub networks: bool,
    /// Override of the GA generations of that training (a quicker run; the command
    /// line trains with the settings file's `train`).
    pub ga_generations: Option<usize>,
    /// Calibrate the coupled estimator for the command (steady disc campaign).
    pub coupled: bool,
    /// The study's seed: run k's sensor noise is stream k of it ([`run_rng`]).
    pub seed: u64,
}

impl Default for GyroSettings {
    fn default() -> Self {
        GyroSettings {
            tilt: 2f64.to_radians(),
            lambda: 30f64.to_radians(),
            omega_s: 157.08,
            sensors: crate::kit::telemetry::preset(),
            steps_per_period: 512,
            settle_periods: 24,
            decimation: 16,
            filters: vec![
                Filter::Raw,
                Filter::MovingAverage,
                Filter::TwoStage,
                Filter::CriticallyDamped { corner: 10.0 },
            ],
            sine: SineSettings::default(),
            step: StepSettings::default(),
            slew: SlewSettings::default(),
            networks: true,
            ga_generations: None,
            coupled: true,
            seed: 2017,
        }
    }
}

fn pos(name: &str, v: f64) -> Result<()> {
    ensure_setting!(
        v.is_finite() && v > 0.0,
        name,
        "gyro: `{name}` = {v}: must be a positive number"
    );
    Ok(())
}

fn nonneg(name: &str, v: f64) -> Result<()> {
    ensure_setting!(
        v.is_finite() && v >= 0.0,
        name,
        "gyro: `{name}` = {v}: must be a non-negative number"
    );
    Ok(())
}

/// Rates inside the estimators' envelope (the table's range).
const RATE_LIMIT: f64 = 0.05;
/// The longest simulated run, s.
const MAX_RUN: f64 = 3600.0;

impl GyroSettings {
    /// Checks the values once (errors name the parameter): the settings the dynamic
    /// study (`study::dynamic::Dynamic`) runs on.
    pub fn check(self) -> Result<Checked<Self>> {
        self.check_values()?;
        Ok(Checked::new(self))
    }

    fn check_values(&self) -> Result<()> {
        ensure_setting!(
            self.tilt.is_finite() && (0.0..=0.1).contains(&self.tilt),
            "tilt",
            "gyro: `tilt` = {} rad: expected 0 … 0.1 rad (radians, not degrees)",
            self.tilt
        );
        ensure_setting!(
            self.lambda.is_finite(),
            "lambda",
            "gyro: `lambda` must be finite"
        );
        pos("omega_s", self.omega_s)?;
        ensure_setting!(
            (16..=65536).contains(&self.steps_per_period),
            "steps_per_period",
            "gyro: `steps_per_period` = {}: must be in 16 … 65536",
            self.steps_per_period
        );
        ensure_setting!(
            self.settle_periods <= 100_000,
            "settle_periods",
            "gyro: `settle_periods` = {}: at most 100000",
            self.settle_periods
        );
        ensure_setting!(
            (1..=self.steps_per_period).contains(&self.decimation),
            "decimation",
            "gyro: `decimation` = {}: must be in 1 … steps_per_period ({})",
            self.decimation,
            self.steps_per_period
        );
        ensure_setting!(
            !self.filters.is_empty(),
            "filters",
            "gyro: `filters` is empty"
        );
        for (k, f) in self.filters.iter().enumerate() {
            f.check()?;
            ensure_setting!(
                !self.filters[..k].iter().any(|g| g.key() == f.key()),
                "filters",
                "gyro: `filters`[{k}] = {f:?}: a filter of this kind is already listed"
            );
        }
        crate::kit::check::check_sensors("gyro", &self.sensors)?;
        let sn = &self.sine;
        ensure_setting!(
            sn.frequencies.len() >= 2,
            "sine.frequencies",
            "gyro: `sine.frequencies` needs at least two frequencies (the group delay)"
        );
        let nyquist =
            self.omega_s / TAU * self.steps_per_period as f64 / self.decimation as f64 / 2.0;
        for (k, &f) in sn.frequencies.iter().enumerate() {
            pos("sine.frequencies", f)?;
            ensure_setting!(
                k == 0 || f > sn.frequencies[k - 1],
                "sine.frequencies",
                "gyro: `sine.frequencies`[{k}] = {f}: must be increasing"
            );
            ensure_setting!(
                f * (1.0 + sn.delay_step) < nyquist,
                "sine.frequencies", "gyro: `sine.frequencies`[{k}] = {f} Hz: its group-delay run at f(1 + delay_step) is at or above the output's Nyquist frequency {nyquist:.1} Hz"
            );
        }
        ensure_setting!(
            sn.bandwidth_tolerance.is_finite()
                && sn.bandwidth_tolerance >= 1e-6
                && sn.bandwidth_tolerance <= 1e3,
            "sine.bandwidth_tolerance",
            "gyro: `sine.bandwidth_tolerance` = {} Hz: expected 1e-6 … 1e3 Hz",
            sn.bandwidth_tolerance
        );
        ensure_setting!(
            sn.delay_step.is_finite() && sn.delay_step >= 1e-4 && sn.delay_step <= 0.25,
            "sine.delay_step",
            "gyro: `sine.delay_step` = {}: expected 1e-4 … 0.25 (relative)",
            sn.delay_step
        );
        pos("sine.amplitude", sn.amplitude)?;
        ensure_setting!(
            sn.amplitude <= RATE_LIMIT,
            "sine.amplitude",
            "gyro: `sine.amplitude` = {}: at most {RATE_LIMIT} rad/s (the estimators' envelope)",
            sn.amplitude
        );
        nonneg("sine.settle", sn.settle)?;
        pos("sine.fit_seconds", sn.fit_seconds)?;
        ensure_setting!(
            (1..=10_000).contains(&sn.min_periods),
            "sine.min_periods",
            "gyro: `sine.min_periods` = {}: must be in 1 … 10000",
            sn.min_periods
        );
        let out_step = TAU / self.omega_s / self.steps_per_period as f64 * self.decimation as f64;
        ensure_setting!(
            self.slew.accelerate >= 4.0 * out_step,
            "slew.accelerate",
            "gyro: `slew.accelerate` = {} s: at least four output steps ({:.4} s)",
            self.slew.accelerate,
            4.0 * out_step
        );
        let longest = sn
            .frequencies
            .iter()
            .map(|&f| self.sine_duration(f * (1.0 - sn.delay_step)).1)
            .fold(0.0, f64::max);
        ensure_setting!(
            longest <= MAX_RUN,
            "sine.min_periods", "gyro: a sine run of {longest:.0} s: at most {MAX_RUN} s (lower `sine.min_periods` or raise the lowest frequency)"
        );
        let st = &self.step;
        ensure_setting!(
            st.rate.is_finite() && st.rate != 0.0 && st.rate.abs() <= RATE_LIMIT,
            "step.rate",
            "gyro: `step.rate` = {}: must be non-zero and at most {RATE_LIMIT} rad/s in magnitude",
            st.rate
        );
        pos("step.at", st.at)?;
        pos("step.rise", st.rise)?;
        pos("step.tail", st.tail)?;
        ensure_setting!(
            st.duration.is_finite()
                && st.duration <= MAX_RUN
                && st.duration - st.tail > st.at + st.rise,
            "step.duration", "gyro: `step.duration` = {}: must leave the tail ({} s) after the step ends ({} s), at most {MAX_RUN} s",
            st.duration,
            st.tail,
            st.at + st.rise
        );
        let sl = &self.slew;
        nonneg("slew.rest", sl.rest)?;
        nonneg("slew.coast", sl.coast)?;
        nonneg("slew.after", sl.after)?;
        pos("slew.accelerate", sl.accelerate)?;
        let a = sl.acceleration;
        ensure_setting!(
            a.0.is_finite() && a.1.is_finite() && a.0.hypot(a.1) > 0.0,
            "slew.acceleration",
            "gyro: `slew.acceleration` = {a:?}: must be finite and not zero"
        );
        let peak = a.0.abs().max(a.1.abs()) * sl.accelerate;
        ensure_setting!(
            peak <= RATE_LIMIT,
            "slew.acceleration", "gyro: the slew reaches {peak} rad/s on an axis: at most {RATE_LIMIT} rad/s (`slew.acceleration` × `slew.accelerate`)"
        );
        ensure_setting!(
            self.slew_duration() <= MAX_RUN,
            "slew",
            "gyro: the slew lasts {} s: at most {MAX_RUN} s",
            self.slew_duration()
        );
        if let Some(g) = self.ga_generations {
            ensure_setting!(
                g >= 1,
                "ga_generations",
                "gyro: `ga_generations` must be at least 1"
            );
        }
        Ok(())
    }

    /// Start of the fit window and end of the run of the sine test at `f`, s.
    fn sine_duration(&self, f: f64) -> (f64, f64) {
        let p = 1.0 / f;
        let start = self.sine.settle;
        let periods = ((self.sine.fit_seconds / p).ceil() as usize).max(self.sine.min_periods);
        (start, start + periods as f64 * p)
    }

    fn slew_duration(&self) -> f64 {
        let s = &self.slew;
        s.rest + 2.0 * s.accelerate + s.coast + s.after
    }

    /// The operating condition.
    pub fn point(&self) -> GridPoint {
        GridPoint {
            phi_x: self.tilt * self.lambda.cos(),
            phi_y: self.tilt * self.lambda.sin(),
            omega_s: self.omega_s,
        }
    }
}

/// The rate estimators the study runs.
#[derive(Clone, Copy)]
pub enum Estimator<'a> {
    /// Eq. (18) with the unit's exact Eq. (20) coefficients at the nominal condition
    /// (no network error; the reference).
    Exact(Coefficients),
    /// The paper's networks (Eq. 28), on the filtered tilt and spin-rate readings.
    Paper(&'a PaperEstimator),
    /// The coupled second-order estimator (docs/coupled.md).
    Coupled(&'a CoupledEstimator),
}

impl Estimator<'_> {
    /// The estimate (ω̂_x, ω̂_y), rad/s, from filtered streams [φx, φy, ωs, i_x, i_y].
    pub fn estimate(&self, s: &[f64; 5]) -> (f64, f64) {
        let t = Telemetry {
            phi_x: s[0],
            phi_y: s[1],
            omega_s: s[2],
            i_x: s[3],
            i_y: s[4],
        };
        match self {
            Estimator::Exact(c) => c.rates(s[3], s[4]),
            Estimator::Paper(e) => {
                let r = e.estimate(&t);
                (r.omega_cx, r.omega_cy)
            }
            Estimator::Coupled(e) => {
                let r = RateEstimator::estimate(*e, &t);
                (r.omega_cx, r.omega_cy)
            }
        }
    }
}

/// The noise generator of run `k` of a study: ChaCha8 seeded with the study's seed,
/// on stream k.
pub fn run_rng(seed: u64, k: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(k);
    rng
}

/// The output of one run: per (estimator, filter) channel, the estimates at the
/// output samples; and the true rates there.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Output times, s from the start of the profile.
    pub t: Vec<f64>,
    /// True rate (ω_x, ω_y) and its derivative, rad/s and rad/s².
    pub rate: Vec<(f64, f64)>,
    /// True rate derivative (ω̇_x, ω̇_y), rad/s².
    pub acceleration: Vec<(f64, f64)>,
    /// `estimates[c]`: channel c = estimator index × filters + filter index.
    pub estimates: Vec<Vec<(f64, f64)>>,
}

/// Runs one table profile from the settled steady state at rest, filtering and
/// estimating online.
fn run_profile(
    s: &GyroSettings,
    unit: &Unit,
    ests: &[(String, Estimator<'_>)],
    profile: &TableProfile,
    duration: f64,
    k: u64,
) -> Result<Trace> {
    let p = s.point();
    let cl = ClosedLoopSettings {
        steps_per_period: s.steps_per_period,
        sensors: Sensors::Custom(s.sensors),
        ..ClosedLoopSettings::default()
    };
    let mut sim = Simulation::at_steady_state(unit, &p, Axis::X, 0.0, &cl, run_rng(s.seed, k))
        .map_err(|m| StudyError::solve(format!("gyro: steady start at {p:?}"), m))?;
    let h = sim.h;
    let n = s.steps_per_period;
    let mut filters: Vec<FilterState<5>> = s
        .filters
        .iter()
        .map(|&f| FilterState::new(f, h, n))
        .collect();
    // Settle at rest with the filters running on the readings (an averaging segment,
    // so that the current sensor is read): the profile starts with every filter on
    // the loop's periodic orbit, ripple included.
    sim.run_with(
        &[Segment::Hold {
            rate: 0.0,
            periods: s.settle_periods,
            average: true,
        }],
        &mut |x| {
            if let Some((ix, iy)) = x.current_reading {
                let v = [
                    x.tilt_reading.0,
                    x.tilt_reading.1,
                    x.spin_rate_reading,
                    ix,
                    iy,
                ];
                for f in filters.iter_mut() {
                    f.push(v);
                }
            }
        },
    )
    .map_err(|m| StudyError::solve(format!("gyro: settling at {p:?}"), m))?;
    let cap = (duration / h / s.decimation as f64).ceil() as usize + 1;
    let mut tr = Trace {
        t: Vec::with_capacity(cap),
        rate: Vec::with_capacity(cap),
        acceleration: Vec::with_capacity(cap),
        estimates: vec![Vec::with_capacity(cap); ests.len() * s.filters.len()],
    };
    let mut count = 0usize;
    let mut outs = vec![[0.0; 5]; filters.len()];
    let mut record = |x: &SensorSample| {
        let v = [x.tilt.0, x.tilt.1, x.spin_rate, x.i_x, x.i_y];
        for (o, f) in outs.iter_mut().zip(filters.iter_mut()) {
            *o = f.push(v);
        }
        if count.is_multiple_of(s.decimation) {
            tr.t.push(x.t);
            tr.rate.push(x.table_rate);
            tr.acceleration.push(x.table_acceleration);
            for (e, (_, est)) in ests.iter().enumerate() {
                for (fi, o) in outs.iter().enumerate() {
                    tr.estimates[e * outs.len() + fi].push(est.estimate(o));
                }
            }
        }
        count += 1;
    };
    sim.run_table_profile(profile, duration, &mut record)
        .map_err(|m| StudyError::solve(format!("gyro: run {k} at {p:?}"), m))?;
    Ok(tr)
}

/// One (estimator, filter) channel.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Channel {
    /// The estimator's name.
    pub estimator: String,
    /// The filter on its output.
    pub filter: Filter,
    /// The filter's name, for tables and file names.
    pub filter_name: String,
}

/// The response at one frequency and axis of one channel.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Point {
    /// Test frequency f, Hz.
    pub frequency: f64,
    /// |ω̂|/|ω| and in dB; phase of ω̂ against ω, rad (unwrapped over frequency).
    pub gain: f64,
    /// Gain in dB, 20 log10 of `gain`.
    pub gain_db: f64,
    /// Phase of ω̂ against ω, rad, unwrapped over frequency.
    pub phase: f64,
    /// The other axis' estimate at this frequency, relative to the input amplitude,
    /// and its phase against the input, rad.
    pub cross: f64,
    /// Phase of the other axis' estimate against the input, rad.
    pub cross_phase: f64,
}

/// The −3 dB bandwidth of one axis of one channel, relative to the gain at the
/// lowest tested frequency.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub enum Bandwidth {
    /// The crossing, Hz: bracketed by two tested frequencies, then bisected (in ln f)
    /// with extra sine runs until `bracket` (Hz) is no wider than the tolerance, and
    /// interpolated linearly in (ln f, dB) inside it.
    At {
        /// The crossing, Hz.
        frequency: f64,
        /// The final bracket (low, high), Hz.
        bracket: (f64, f64),
    },
    /// Already 3 dB down at the second tested frequency (Hz): the crossing is below
    /// it, so close to the lowest one that it cannot stand for the low-frequency
    /// gain. Not a bandwidth: test lower frequencies.
    Below {
        /// The second tested frequency, Hz.
        frequency: f64,
    },
    /// Never 3 dB down up to the highest tested frequency (Hz).
    Above {
        /// The highest tested frequency, Hz.
        frequency: f64,
    },
}

impl Bandwidth {
    /// The refined crossing, Hz (`None` below or above the tested range).
    pub fn frequency(&self) -> Option<f64> {
        match *self {
            Bandwidth::At { frequency, .. } => Some(frequency),
            _ => None,
        }
    }

    /// The crossing as text: "8.27", "< 0.5" or "> 15".
    pub fn text(&self) -> String {
        match *self {
            Bandwidth::At { frequency, .. } => format!("{frequency:.2}"),
            Bandwidth::Below { frequency } => format!("< {frequency}"),
            Bandwidth::Above { frequency } => format!("> {frequency}"),
        }
    }

    /// The lower of two axes' figures (a crossing below the range is the lowest, one
    /// above it the highest).
    ///
    /// ```
    /// use gyrowheel_studies::kit::gyro::Bandwidth;
    /// let at = |f: f64| Bandwidth::At { frequency: f, bracket: (f, f) };
    /// assert_eq!(Bandwidth::worst(at(5.0), at(3.0)), at(3.0));
    /// assert_eq!(Bandwidth::worst(Bandwidth::Above { frequency: 15.0 }, at(5.0)), at(5.0));
    /// assert_eq!(Bandwidth::worst(at(5.0), Bandwidth::Below { frequency: 0.5 }).text(), "< 0.5");
    /// ```
    pub fn worst(a: Bandwidth, b: Bandwidth) -> Bandwidth {
        let rank = |x: &Bandwidth| match *x {
            Bandwidth::Below { frequency } => (0, frequency),
            Bandwidth::At { frequency, .. } => (1, frequency),
            Bandwidth::Above { frequency } => (2, frequency),
        };
        let (ra, rb) = (rank(&a), rank(&b));
        if ra.0 < rb.0 || (ra.0 == rb.0 && ra.1 <= rb.1) {
            a
        } else {
            b
        }
    }
}

/// The group delay and phase delay at one frequency.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct DelayPoint {
    /// Frequency f, Hz.
    pub frequency: f64,
    /// −dφ/dω, s: the central difference of the unwrapped phase between f(1 − δ) and
    /// f(1 + δ).
    pub group_delay: f64,
    /// −φ/ω, s.
    pub phase_delay: f64,
}

/// The bracket of a −3 dB crossing among the tested frequencies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bracket {
    /// Between points k − 1 and k (k ≥ 2).
    Between(usize),
    /// At or before point 1.
    Below,
    /// After the last point.
    Above,
}

/// Where the gain first falls 3 dB below the gain at the first (lowest) point.
pub fn bracket(points: &[Point]) -> Bracket {
    let Some(first) = points.first() else {
        return Bracket::Above;
    };
    let r = first.gain_db;
    match points.iter().position(|p| p.gain_db - r < -3.0) {
        None => Bracket::Above,
        Some(k) if k <= 1 => Bracket::Below,
        Some(k) => Bracket::Between(k),
    }
}

/// One −3 dB bisection: `lo` at or above −3 dB, `hi` below, as (f Hz, dB relative to
/// the reference).
#[derive(Debug, Clone, Copy, PartialEq)]
///
/// ```
/// use gyrowheel_studies::kit::gyro::Bisection;
/// let mut b = Bisection { lo: (1.0, -1.0), hi: (4.0, -5.0) };
/// assert_eq!(b.next(0.1), Some(2.0)); // the geometric mean
/// b.update(2.0, -2.0);
/// assert_eq!(b.lo, (2.0, -2.0));
/// // −3 dB a third of the way from −2 to −5 dB, in ln f: 2 · 2^(1/3) Hz.
/// assert!((b.crossing() - 2.0 * 2f64.cbrt()).abs() < 1e-12);
/// assert_eq!(b.next(10.0), None);
/// ```
pub struct Bisection {
    /// The point (f Hz, dB) at or above −3 dB.
    pub lo: (f64, f64),
    /// The point (f Hz, dB) below −3 dB.
    pub hi: (f64, f64),
}

impl Bisection {
    /// The next frequency to measure (the geometric mean of the ends), or `None` when
    /// the bracket is no wider than `tol` Hz.
    pub fn next(&self, tol: f64) -> Option<f64> {
        (self.hi.0 - self.lo.0 > tol).then(|| (self.lo.0 * self.hi.0).sqrt())
    }

    /// Takes the relative gain `db` measured at `f` (from [`Bisection::next`]).
    pub fn update(&mut self, f: f64, db: f64) {
        if db < -3.0 {
            self.hi = (f, db);
        } else {
            self.lo = (f, db);
        }
    }

    /// The crossing interpolated linearly in (ln f, dB) between the ends.
    pub fn crossing(&self) -> f64 {
        crossing(self.lo, self.hi)
    }

    /// The result.
    pub fn bandwidth(&self) -> Bandwidth {
        Bandwidth::At {
            frequency: self.crossing(),
            bracket: (self.lo.0, self.hi.0),
        }
    }
}

/// The −3 dB crossing of a least-squares quadratic (a line with fewer than four
/// points) through (u, dB) points: the root nearest u = 0 (`None` with fewer than two
/// points, or no root).
fn crossing_fit(p: &[(f64, f64)]) -> Option<f64> {
    if p.len() < 2 {
        return None;
    }
    let deg = if p.len() >= 4 { 3 } else { 2 };
    let mut m = nalgebra::DMatrix::<f64>::zeros(deg, deg);
    let mut r = nalgebra::DVector::<f64>::zeros(deg);
    for &(u, y) in p {
        let v: Vec<f64> = (0..deg).map(|k| u.powi(k as i32)).collect();
        for i in 0..deg {
            r[i] += v[i] * y;
            for j in 0..deg {
                m[(i, j)] += v[i] * v[j];
            }
        }
    }
    let c = m.lu().solve(&r)?;
    let (a0, b) = (c[0] + 3.0, c[1]);
    let q = if deg == 3 { c[2] } else { 0.0 };
    let u = if q.abs() < 1e-12 * b.abs().max(1e-300) {
        -a0 / b
    } else {
        let disc = b * b - 4.0 * q * a0;
        if disc < 0.0 {
            return None;
        }
        let roots = [
            (-b + disc.sqrt()) / (2.0 * q),
            (-b - disc.sqrt()) / (2.0 * q),
        ];
        if roots[0].abs() <= roots[1].abs() {
            roots[0]
        } else {
            roots[1]
        }
    };
    u.is_finite().then_some(u)
}

/// The −3 dB crossing between (f, dB) points `a` and `b`, linear in (ln f, dB).
fn crossing(a: (f64, f64), b: (f64, f64)) -> f64 {
    let x = (-3.0 - a.1) / (b.1 - a.1);
    (a.0.ln() + x * (b.0.ln() - a.0.ln())).exp()
}

/// Step-response figures of one axis, s and %.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct StepFigures {
    /// 10–90 % rise time, s.
    pub rise: f64,
    /// Time after the step's start until the estimate stays within 2 % of the step of
    /// its final value, s (NaN: still outside the band in the final `tail`, as the
    /// unfiltered ripple is).
    pub settling: f64,
    /// Overshoot, % of the step.
    pub overshoot: f64,
    /// 50 % crossing after the middle of the step's ramp, s.
    pub delay50: f64,
    /// Final value − final true rate, rad/s (the static error).
    pub static_error: f64,
    /// Largest excursion of the other axis' estimate from its value before the step,
    /// % of the step.
    pub cross_peak: f64,
}

/// Slew-error figures of one axis.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct SlewFigures {
    /// Mean error over the second half of the acceleration phase (the steady lag),
    /// rad/s; its prediction −ω̇ τ_g + κ ω̇_other from the channel's group delay and
    /// cross-axis coefficient (both measured by the sine tests), and −ω̇ τ_f with the
    /// filter's own delay alone.
    pub lag: f64,
    /// The lag predicted, −ω̇ τ_g + κ ω̇_other, rad/s.
    pub lag_predicted: f64,
    /// The lag the filter alone would cause, −ω̇ τ_f, rad/s.
    pub lag_filter: f64,
    /// RMS error over the rest before the slew (noise and ripple), rad/s.
    pub rest_rms: f64,
    /// max |ω̂ − ω| over the slew, rad/s.
    pub max_error: f64,
    /// max |ω̇| τ_g with τ_g the channel's measured group delay, rad/s.
    pub delay_bound: f64,
    /// max and RMS of the error left after the model ω(t − τ_g) − ω(t) + κ ω̇_other,
    /// rad/s; RMS of the error itself.
    pub max_residual: f64,
    /// RMS of the residual after that model, rad/s.
    pub rms_residual: f64,
    /// RMS of the error itself over the slew, rad/s.
    pub rms_error: f64,
}

/// Everything measured on one channel.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChannelResult {
    /// The estimator and filter.
    pub channel: Channel,
    /// Frequency response per axis (x, y).
    pub response: [Vec<Point>; 2],
    /// The reference of the −3 dB point per axis: the gain at the lowest tested
    /// frequency, dB.
    pub reference_db: [f64; 2],
    /// −3 dB bandwidth per axis, relative to `reference_db`, refined by bisection.
    pub bandwidth: [Bandwidth; 2],
    /// The same crossing read a second way, per axis, Hz: the unfiltered channel of
    /// the same estimator (the loop alone) times the filter's exact |H(e^{iωh})|, at
    /// every run within 10 % of the crossing, fitted by a quadratic in ln f (`None`
    /// without a `Raw` filter, for `Raw` itself, or without a refined crossing).
    pub bandwidth_check: [Option<f64>; 2],
    /// Group delay at DC per axis, s: the phase is odd in ω, φ ≈ −τ₀ω − cω³, so the
    /// phase delay −φ/ω ≈ τ₀ + cω²; τ₀ through the phase delays at the two lowest
    /// tested frequencies (`delay`), extrapolated to DC.
    pub group_delay: [f64; 2],
    /// The group delay τ_g(f) = −dφ/dω and the phase delay −φ/ω at each tested
    /// frequency, per axis.
    pub delay: [Vec<DelayPoint>; 2],
    /// The cross-axis response at the lowest frequency as a derivative: the other
    /// axis' estimate ≈ κ ω̇ of the driven axis, κ = Im(C)/ω with C the complex
    /// cross response, per driven axis, s (compare [`GyroStudy::inertia_ratio`]).
    pub cross_derivative: [f64; 2],
    /// The filter's own DC group delay (exact discrete), s.
    pub filter_delay: f64,
    /// The filter inside the loop against its own transfer function: the largest
    /// |ΔdB| and |Δφ| (rad), over frequencies and axes, between this channel's
    /// response divided by the same estimator's unfiltered one and the filter's exact
    /// H(e^{iωh}) (`None` without a `Raw` filter in the study).
    pub filter_check: Option<(f64, f64)>,
    /// Step-response figures per stepped axis (x, y).
    pub step: [StepFigures; 2],
    /// Slew-error figures per axis (x, y).
    pub slew: [SlewFigures; 2],
    /// The largest group delay over the tested frequencies, the worse axis at each:
    /// (frequency, Hz; delay, s) (not written: it follows from `delay`).
    #[serde(skip)]
    pub group_delay_peak: (f64, f64),
    /// The largest |lag − predicted| / |predicted| of the slew over the axes (not
    /// written: it follows from `slew`).
    #[serde(skip)]
    pub slew_lag_prediction_error: f64,
    /// The figures at the worse of the two axes (not written: they follow from the
    /// per-axis figures).
    #[serde(skip)]
    pub worse: WorseAxis,
}

/// A channel's figures at the worse of its two axes, the ones a one-line summary
/// quotes. A figure measured on one axis only (NaN on the other: a step that never
/// settles) is NaN here.
#[derive(Debug, Clone, PartialEq)]
pub struct WorseAxis {
    /// The worse −3 dB bandwidth ([`Bandwidth::worst`]).
    pub bandwidth: Bandwidth,
    /// Group delay at DC, s: the axis with the larger |τ₀|.
    pub group_delay: f64,
    /// The loop's share of `group_delay`: τ₀ minus the filter's own delay, s.
    pub loop_delay: f64,
    /// At each tested frequency: the group delay of the axis with the larger |τ_g|,
    /// and the larger phase delay, s.
    pub delay: Vec<DelayPoint>,
    /// At each tested frequency: the phase lag 2πf × (the larger phase delay) against
    /// the lag 2πf τ₀ of a pure delay of `group_delay`, rad.
    pub phase_lag: Vec<PhaseLag>,
    /// The largest gain over both axes and the tested frequencies: (f Hz, dB).
    pub gain_peak: Option<(f64, f64)>,
    /// 10–90 % rise time, s.
    pub rise: f64,
    /// Settling time to 2 %, s (NaN when an axis does not settle).
    pub settling: f64,
    /// Overshoot, % of the step.
    pub overshoot: f64,
    /// RMS error at rest before the slew, rad/s.
    pub rest_rms: f64,
    /// max |ω̂ − ω| over the slew, rad/s.
    pub max_error: f64,
    /// The slew's steady lag of the axis with the larger |lag|, rad/s.
    pub slew_lag: f64,
    /// The lag predicted for that axis, −ω̇ τ_g + κ ω̇_other, rad/s.
    pub slew_lag_predicted: f64,
}

/// The phase lag at one tested frequency, measured against a pure delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseLag {
    /// Frequency f, Hz.
    pub frequency: f64,
    /// 2πf × the phase delay −φ/ω (the worse axis), rad.
    pub measured: f64,
    /// 2πf τ₀ with τ₀ the DC group delay (the worse axis), rad.
    pub pure_delay: f64,
}

impl Default for WorseAxis {
    fn default() -> Self {
        WorseAxis {
            bandwidth: Bandwidth::Above {
                frequency: f64::NAN,
            },
            group_delay: f64::NAN,
            loop_delay: f64::NAN,
            delay: Vec::new(),
            phase_lag: Vec::new(),
            gain_peak: None,
            rise: f64::NAN,
            settling: f64::NAN,
            overshoot: f64::NAN,
            rest_rms: f64::NAN,
            max_error: f64::NAN,
            slew_lag: f64::NAN,
            slew_lag_predicted: f64::NAN,
        }
    }
}

/// The larger of `a` and `b`; NaN when either is (f64::max would hide it).
///
/// ```
/// use gyrowheel_studies::kit::gyro::{larger_magnitude, worse};
/// assert_eq!(worse(1.0, 2.0), 2.0);
/// assert!(worse(1.0, f64::NAN).is_nan() && worse(f64::NAN, 1.0).is_nan());
/// assert_eq!((larger_magnitude(-3.0, 2.0), larger_magnitude(2.0, -2.0)), (-3.0, 2.0));
/// ```
pub fn worse(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The value of the larger magnitude, with its sign (`a` on a tie).
pub fn larger_magnitude(a: f64, b: f64) -> f64 {
    if a.abs() >= b.abs() {
        a
    } else {
        b
    }
}

impl WorseAxis {
    /// The worse-axis figures of a channel's per-axis ones ([`worse`] of the step
    /// figures, [`larger_magnitude`] of the delays and lags, the larger RMS and max
    /// errors, [`Bandwidth::worst`]).
    pub fn of(c: &ChannelResult) -> WorseAxis {
        let group_delay = larger_magnitude(c.group_delay[0], c.group_delay[1]);
        let delay: Vec<DelayPoint> = c.delay[0]
            .iter()
            .zip(&c.delay[1])
            .map(|(x, y)| DelayPoint {
                frequency: x.frequency,
                group_delay: larger_magnitude(x.group_delay, y.group_delay),
                phase_delay: x.phase_delay.max(y.phase_delay),
            })
            .collect();
        let phase_lag = delay
            .iter()
            .map(|d| PhaseLag {
                frequency: d.frequency,
                measured: TAU * d.frequency * d.phase_delay,
                pure_delay: TAU * d.frequency * group_delay,
            })
            .collect();
        let gain_peak = c.response[0]
            .iter()
            .chain(&c.response[1])
            .max_by(|a, b| a.gain_db.total_cmp(&b.gain_db))
            .map(|p| (p.frequency, p.gain_db));
        let k = if c.slew[0].lag.abs() >= c.slew[1].lag.abs() {
            0
        } else {
            1
        };
        WorseAxis {
            bandwidth: Bandwidth::worst(c.bandwidth[0], c.bandwidth[1]),
            group_delay,
            loop_delay: group_delay - c.filter_delay,
            delay,
            phase_lag,
            gain_peak,
            rise: worse(c.step[0].rise, c.step[1].rise),
            settling: worse(c.step[0].settling, c.step[1].settling),
            overshoot: worse(c.step[0].overshoot, c.step[1].overshoot),
            rest_rms: c.slew[0].rest_rms.max(c.slew[1].rest_rms),
            max_error: c.slew[0].max_error.max(c.slew[1].max_error),
            slew_lag: c.slew[k].lag,
            slew_lag_predicted: c.slew[k].lag_predicted,
        }
    }
}

/// The study's outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GyroStudy {
    /// The settings run.
    pub settings: GyroSettings,
    /// The unit's name; spin period T, s; sample step h, s; output step, s.
    pub unit: String,
    /// Spin period T = 2π/ωs, s.
    pub spin_period: f64,
    /// Sample step h (one RK4 step), s.
    pub step_h: f64,
    /// Output step (h × decimation), s.
    pub output_step: f64,
    /// Every channel's measurements, estimators × filters.
    pub channels: Vec<ChannelResult>,
    /// J/H of the design (J = I_rt + I_gt/2, H = (I_rs + I_gs/2) ωs), s: the
    /// coupling of a case acceleration into the other axis' estimate expected from the
    /// inertia torque J ω̇ that Eq. (18) leaves out.
    pub inertia_ratio: f64,
    /// Extra sine runs: for the group delay (two per tested frequency and axis) and
    /// for the −3 dB bisection.
    pub delay_runs: usize,
    /// Extra sine runs of the −3 dB bisection.
    pub bisection_runs: usize,
    /// The step traces (about x, about y) and the slew trace (output samples; not
    /// serialized: the report writes them as CSV).
    #[serde(skip)]
    pub step_trace: [Trace; 2],
    /// The slew trace.
    #[serde(skip)]
    pub slew_trace: Trace,
    /// `slew_error[c]`: channel c's estimate minus the true rate, (x, y) rad/s, at
    /// the slew trace's output samples (not written: it follows from the trace).
    #[serde(skip)]
    pub slew_error: Vec<Vec<(f64, f64)>>,
    /// The slew error the delay-and-coupling model predicts for the first
    /// estimator's spin-period moving average, when the study has that channel (not
    /// written: it follows from the trace and the channel's figures).
    #[serde(skip)]
    pub slew_model: Option<SlewModel>,
    /// Each filter's own response but `Raw`'s ([`Filter::response_curve`], 481
    /// frequencies over [`GyroStudy::response_span`]; not written: it follows from
    /// the settings).
    #[serde(skip)]
    pub filter_response: Vec<(Filter, ResponseCurve)>,
    /// The frequencies the responses cover, Hz: the lowest tested one ÷ 1.3 to the
    /// highest × 1.3.
    #[serde(skip)]
    pub response_span: (f64, f64),
    /// The seed run.
    pub seed: u64,
}

/// The slew error predicted from a channel's sine-test figures: −ω̇ τ_g + κ ω̇_other
/// per axis, τ_g the axis' DC group delay and κ the other axis' cross derivative.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SlewModel {
    /// The channel modelled (index into [`GyroStudy::channels`]).
    pub channel: usize,
    /// τ_g per axis, s.
    pub group_delay: [f64; 2],
    /// The predicted error (x, y), rad/s, at the slew trace's output samples.
    pub error: Vec<(f64, f64)>,
}

impl SlewModel {
    /// The model of channel `c` of `channels` over the accelerations `acceleration`
    /// (ω̇_x, ω̇_y), rad/s².
    ///
    /// ```
    /// use gyrowheel_studies::kit::gyro::SlewModel;
    /// // τ_g = 10 ms on both axes, no cross coupling: a steady −ω̇ τ_g.
    /// let m = SlewModel::new(0, [0.01, 0.01], [0.0, 0.0], &[(2.0, -1.0)]);
    /// assert_eq!(m.error, vec![(-0.02, 0.01)]);
    /// // κ alone: each axis reads the other's acceleration times the other axis' κ
    /// // (κ of a drive about y leaks into x).
    /// let m = SlewModel::new(0, [0.0, 0.0], [1e-3, 3e-3], &[(2.0, -1.0)]);
    /// assert_eq!(m.error, vec![(-3e-3, 2e-3)]);
    /// ```
    pub fn new(
        channel: usize,
        group_delay: [f64; 2],
        cross_derivative: [f64; 2],
        acceleration: &[(f64, f64)],
    ) -> SlewModel {
        let comp = |p: &(f64, f64), a: usize| if a == 0 { p.0 } else { p.1 };
        let at = |p: &(f64, f64), a: usize| {
            -comp(p, a) * group_delay[a] + cross_derivative[1 - a] * comp(p, 1 - a)
        };
        SlewModel {
            channel,
            group_delay,
            error: acceleration.iter().map(|p| (at(p, 0), at(p, 1))).collect(),
        }
    }
}

/// Gain and phase of the estimate `e` (one axis) against the input `w` at `f`.
fn response_at(
    t: &[f64],
    w: &[f64],
    e: &[f64],
    other: &[f64],
    f: f64,
) -> Result<(f64, f64, f64, f64)> {
    let fit = |y: &[f64]| {
        sine_fit(t, y, f)
            .ok_or_else(|| StudyError::solve(format!("gyro: sine fit at {f} Hz"), "failed"))
    };
    let (aw, pw, _) = fit(w)?;
    let (ae, pe, _) = fit(e)?;
    let (ao, po, _) = fit(other)?;
    ensure_solve!(aw > 0.0, format!("gyro: sine fit at {f} Hz"), "no input");
    Ok((ae / aw, wrap(pe - pw), ao / aw, wrap(po - pw)))
}

/// The figures of a step response `y` at times `t` to a step from 0 to `r_final`
/// starting at `t0` with ramp time `rise`.
///
/// A first-order lag of time constant T: rise 10–90 % = T ln 9, settling to 2 % = T ln 50,
/// no overshoot.
///
/// ```
/// use gyrowheel_studies::kit::gyro::step_figures;
/// let (t0, tc) = (0.1, 0.05);
/// let t: Vec<f64> = (0..2000).map(|k| k as f64 * 1e-3).collect();
/// let y: Vec<f64> = t.iter().map(|&t| if t < t0 { 0.0 } else { 1.0 - (-(t - t0) / tc).exp() }).collect();
/// let f = step_figures(&t, &y, t0, 0.0, 0.2, 1.0);
/// assert!((f.rise - tc * 9f64.ln()).abs() < 1e-3, "{}", f.rise);
/// assert!((f.settling - tc * 50f64.ln()).abs() < 2e-3, "{}", f.settling);
/// assert!(f.overshoot < 1e-9 && f.static_error.abs() < 1e-9);
/// ```
pub fn step_figures(
    t: &[f64],
    y: &[f64],
    t0: f64,
    rise: f64,
    tail: f64,
    r_final: f64,
) -> StepFigures {
    let end = t.last().copied().unwrap_or(0.0);
    let mean = |a: f64, b: f64| {
        let v: Vec<f64> = t
            .iter()
            .zip(y)
            .filter(|(tk, _)| **tk >= a && **tk < b)
            .map(|p| *p.1)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let y0 = mean(0.0, t0);
    let yf = mean(end - tail, end + 1.0);
    let d = yf - y0;
    // First crossing of a level, interpolated.
    let cross = |frac: f64| -> f64 {
        let lvl = y0 + frac * d;
        for k in 1..t.len() {
            if t[k] < t0 {
                continue;
            }
            let (a, b) = ((y[k - 1] - lvl) * d.signum(), (y[k] - lvl) * d.signum());
            if a < 0.0 && b >= 0.0 {
                return t[k - 1] + (t[k] - t[k - 1]) * (-a / (b - a));
            }
        }
        f64::NAN
    };
    let (t10, t50, t90) = (cross(0.1), cross(0.5), cross(0.9));
    let band = 0.02 * d.abs();
    let mut settle = t0;
    for k in 0..t.len() {
        if t[k] >= t0 && (y[k] - yf).abs() > band {
            settle = if t[k] >= end - tail {
                f64::NAN
            } else {
                t.get(k + 1).copied().unwrap_or(t[k])
            };
        }
    }
    let peak = t
        .iter()
        .zip(y)
        .filter(|(tk, _)| **tk >= t0)
        .map(|(_, &v)| (v - yf) * d.signum())
        .fold(0.0, f64::max);
    StepFigures {
        rise: t90 - t10,
        settling: settle - t0,
        overshoot: 100.0 * peak / d.abs(),
        delay50: t50 - (t0 + rise / 2.0),
        static_error: yf - r_final,
        cross_peak: 0.0,
    }
}

/// The phases of a slew, s from its start: rest until `rest`, accelerating until
/// `accel_end`.
#[derive(Debug, Clone, Copy)]
pub struct SlewPhases {
    /// End of the rest phase, s.
    pub rest: f64,
    /// End of the acceleration phase, s.
    pub accel_end: f64,
    /// ω̇ during the acceleration, rad/s² (this axis and the other).
    pub acceleration: f64,
    /// The other axis' ω̇ during the acceleration, rad/s².
    pub other_acceleration: f64,
    /// The other axis' acceleration into this axis' estimate, s (κ of
    /// [`ChannelResult::cross_derivative`]).
    pub kappa: f64,
    /// The filter's own delay, s.
    pub filter_delay: f64,
}

/// The slew error of `e` against the true rate `w`, with the model of a delay `tau`
/// and the cross-axis term: ω(t − τ) − ω(t) + κ ω̇_other(t) (ω linearly interpolated
/// on the output samples).
#[allow(clippy::too_many_arguments)]
pub fn slew_figures(
    t: &[f64],
    w: &[f64],
    acc: &[f64],
    acc_other: &[f64],
    e: &[f64],
    tau: f64,
    ph: &SlewPhases,
) -> SlewFigures {
    let mean_err = |a: f64, b: f64, sq: bool| {
        let (mut s, mut n) = (0.0, 0usize);
        for k in 0..t.len() {
            if t[k] >= a && t[k] < b {
                let d = e[k] - w[k];
                s += if sq { d * d } else { d };
                n += 1;
            }
        }
        s / n.max(1) as f64
    };
    let mid = 0.5 * (ph.rest + ph.accel_end);
    let lag = mean_err(mid, ph.accel_end, false);
    let rest_rms = mean_err(0.0, ph.rest, true).sqrt();
    if t.len() < 2
        || [w.len(), e.len(), acc.len(), acc_other.len()]
            .iter()
            .any(|&n| n != t.len())
    {
        return SlewFigures {
            lag: f64::NAN,
            lag_predicted: f64::NAN,
            lag_filter: f64::NAN,
            rest_rms: f64::NAN,
            max_error: f64::NAN,
            delay_bound: f64::NAN,
            max_residual: f64::NAN,
            rms_residual: f64::NAN,
            rms_error: f64::NAN,
        };
    }
    let dt = t[1] - t[0];
    let at = |x: f64| -> f64 {
        if x <= t[0] {
            return w[0];
        }
        let u = (x - t[0]) / dt;
        let k = (u.floor() as usize).min(t.len() - 2);
        let f = u - k as f64;
        w[k] + f * (w[k + 1] - w[k])
    };
    let (mut me, mut mr, mut se, mut sr, mut mb) = (0.0f64, 0.0f64, 0.0, 0.0, 0.0f64);
    for k in 0..t.len() {
        let err = e[k] - w[k];
        let model = at(t[k] - tau) - w[k] + ph.kappa * acc_other[k];
        let r = err - model;
        me = me.max(err.abs());
        mr = mr.max(r.abs());
        mb = mb.max(acc[k].abs() * tau.abs());
        se += err * err;
        sr += r * r;
    }
    let n = t.len().max(1) as f64;
    SlewFigures {
        lag,
        lag_predicted: -ph.acceleration * tau + ph.kappa * ph.other_acceleration,
        lag_filter: -ph.acceleration * ph.filter_delay,
        rest_rms,
        max_error: me,
        delay_bound: mb,
        max_residual: mr,
        rms_residual: (sr / n).sqrt(),
        rms_error: (se / n).sqrt(),
    }
}

/// The sine profile of amplitude `a` about `axis` at `f` Hz.
fn sine_profile(a: f64, f: f64, axis: usize) -> TableProfile {
    TableProfile::Sine {
        amplitude: if axis == 0 { (a, 0.0) } else { (0.0, a) },
        frequency: f,
        phase: (0.0, 0.0),
    }
}

/// The response of every channel of a sine run at `f` about `axis` (phase wrapped).
fn sine_points(s: &GyroSettings, tr: &Trace, f: f64, axis: usize) -> Result<Vec<Point>> {
    let (t0, t1) = s.sine_duration(f);
    let idx: Vec<usize> = (0..tr.t.len())
        .filter(|&j| tr.t[j] >= t0 - 1e-12 && tr.t[j] < t1 - 1e-12)
        .collect();
    let pick = |v: &dyn Fn(usize) -> f64| idx.iter().map(|&j| v(j)).collect::<Vec<_>>();
    let t = pick(&|j| tr.t[j]);
    let comp = |p: (f64, f64), a: usize| if a == 0 { p.0 } else { p.1 };
    let w = pick(&|j| comp(tr.rate[j], axis));
    (0..tr.estimates.len())
        .map(|c| {
            let e = pick(&|j| comp(tr.estimates[c][j], axis));
            let o = pick(&|j| comp(tr.estimates[c][j], 1 - axis));
            let (g, ph, cross, cross_phase) = response_at(&t, &w, &e, &o, f)?;
            Ok(Point {
                frequency: f,
                gain: g,
                gain_db: 20.0 * g.log10(),
                phase: ph,
                cross,
                cross_phase,
            })
        })
        .collect()
}

/// Extra sine runs (frequency, axis), in parallel, with the noise streams
/// `first`, `first + 1`, …: every channel's response at each.
fn sine_batch(
    s: &GyroSettings,
    unit: &Unit,
    ests: &[(String, Estimator<'_>)],
    runs: &[(f64, usize)],
    first: u64,
) -> Result<Vec<Vec<Point>>> {
    runs.par_iter()
        .enumerate()
        .map(|(k, &(f, axis))| {
            let prof = sine_profile(s.sine.amplitude, f, axis);
            let tr = run_profile(s, unit, ests, &prof, s.sine_duration(f).1, first + k as u64)?;
            sine_points(s, &tr, f, axis)
        })
        .collect()
}

/// The study on `unit` with the estimators `ests` (name, estimator), for a caller that
/// builds gyro settings of its own (the datasheet): checks them, then runs.
pub fn study(
    s: &GyroSettings,
    unit: &Unit,
    ests: &[(String, Estimator<'_>)],
    progress: &dyn Progress,
) -> Result<GyroStudy> {
    let checked = s.clone().check()?;
    run_with(&checked, unit, ests, progress)
}

/// The study on `unit` with the estimators `ests` (name, estimator), on checked
/// settings.
pub fn run_with(
    s: &GyroSettings,
    unit: &Unit,
    ests: &[(String, Estimator<'_>)],
    progress: &dyn Progress,
) -> Result<GyroStudy> {
    ensure_input!(!ests.is_empty(), "estimators", "gyro: no estimator");
    for (k, (name, _)) in ests.iter().enumerate() {
        ensure_input!(
            !ests[..k].iter().any(|e| &e.0 == name),
            "estimators",
            "gyro: estimator name `{name}` given twice"
        );
    }
    let nf = s.sine.frequencies.len();
    // Runs: (frequency, axis) sine tests, then the step, then the slew.
    enum Run {
        Sine(usize, usize),
        Step(usize),
        Slew,
    }
    let mut runs: Vec<Run> = (0..nf)
        .flat_map(|k| [Run::Sine(k, 0), Run::Sine(k, 1)])
        .collect();
    runs.push(Run::Step(0));
    runs.push(Run::Step(1));
    runs.push(Run::Slew);
    progress.start("gyro (closed-loop runs)", runs.len() as u64);
    let traces: Vec<Result<Trace>> = runs
        .par_iter()
        .enumerate()
        .map(|(k, r)| {
            let (prof, dur) = match *r {
                Run::Sine(fi, axis) => {
                    let f = s.sine.frequencies[fi];
                    (
                        sine_profile(s.sine.amplitude, f, axis),
                        s.sine_duration(f).1,
                    )
                }
                Run::Step(axis) => (
                    TableProfile::Steps {
                        times: vec![s.step.at],
                        rates: vec![if axis == 0 {
                            (s.step.rate, 0.0)
                        } else {
                            (0.0, s.step.rate)
                        }],
                        rise: s.step.rise,
                    },
                    s.step.duration,
                ),
                Run::Slew => (
                    TableProfile::Slew {
                        rest: s.slew.rest,
                        acceleration: s.slew.acceleration,
                        accelerate: s.slew.accelerate,
                        coast: s.slew.coast,
                    },
                    s.slew_duration(),
                ),
            };
            let tr = run_profile(s, unit, ests, &prof, dur, k as u64);
            progress.inc(1);
            tr
        })
        .collect();
    progress.finish();
    let mut traces = traces.into_iter().collect::<Result<Vec<_>>>()?;
    let slew_trace = traces.pop().expect("slew run");
    let step_y = traces.pop().expect("step run about y");
    let step_x = traces.pop().expect("step run about x");

    let tau = TAU / s.omega_s;
    let h = tau / s.steps_per_period as f64;
    let inertia_ratio = (unit.design.i_rt + 0.5 * unit.design.i_gt) / unit.design.h_s(s.omega_s);
    let nch = ests.len() * s.filters.len();
    // Every channel's response at each tested frequency and axis.
    let mut tested: Vec<[Vec<Point>; 2]> = Vec::with_capacity(nf);
    for (k, &f) in s.sine.frequencies.iter().enumerate() {
        let x = sine_points(s, &traces[2 * k], f, 0)?;
        let y = sine_points(s, &traces[2 * k + 1], f, 1)?;
        tested.push([x, y]);
    }
    // The frequency responses of every channel first (the filter check divides by the
    // unfiltered channel of the same estimator).
    let raw_responses: Vec<[Vec<Point>; 2]> = (0..nch)
        .map(|c| {
            let mut response: [Vec<Point>; 2] =
                [0, 1].map(|a| tested.iter().map(|t| t[a][c]).collect());
            // Unwrap the phase over frequency, starting near 0 at the lowest one.
            for r in response.iter_mut() {
                for k in 1..r.len() {
                    let prev = r[k - 1].phase;
                    r[k].phase = prev + wrap(r[k].phase - prev);
                }
            }
            response
        })
        .collect();
    // Every run's frequency and every channel's response there, per axis (the tested
    // ones, the group-delay and the bisection runs).
    let mut measured: [Vec<(f64, Vec<Point>)>; 2] = [0, 1].map(|a| {
        s.sine
            .frequencies
            .iter()
            .zip(&tested)
            .map(|(&f, t)| (f, t[a].clone()))
            .collect()
    });
    let mut stream = runs.len() as u64;
    // The group delay at each tested frequency: two more runs at f(1 ± δ).
    let d = s.sine.delay_step;
    let delay_runs: Vec<(f64, usize)> = s
        .sine
        .frequencies
        .iter()
        .flat_map(|&f| {
            [
                (f * (1.0 - d), 0),
                (f * (1.0 + d), 0),
                (f * (1.0 - d), 1),
                (f * (1.0 + d), 1),
            ]
        })
        .collect();
    progress.start("gyro (group-delay runs)", delay_runs.len() as u64);
    let delay_res = sine_batch(s, unit, ests, &delay_runs, stream)?;
    progress.inc(delay_runs.len() as u64);
    progress.finish();
    stream += delay_runs.len() as u64;
    let delays: Vec<[Vec<DelayPoint>; 2]> = (0..nch)
        .map(|c| {
            [0, 1].map(|a| {
                (0..nf)
                    .map(|k| {
                        let p = raw_responses[c][a][k];
                        let (lo, hi) = (
                            &delay_res[4 * k + 2 * a][c],
                            &delay_res[4 * k + 2 * a + 1][c],
                        );
                        let (pl, ph) = (
                            p.phase + wrap(lo.phase - p.phase),
                            p.phase + wrap(hi.phase - p.phase),
                        );
                        DelayPoint {
                            frequency: p.frequency,
                            group_delay: -(ph - pl) / (TAU * (hi.frequency - lo.frequency)),
                            phase_delay: -p.phase / (TAU * p.frequency),
                        }
                    })
                    .collect()
            })
        })
        .collect();
    for ((&(f, a), r), _) in delay_runs.iter().zip(delay_res).zip(0..) {
        measured[a].push((f, r));
    }
    // The −3 dB points: bracketed by the tested frequencies, then bisected with extra
    // runs, all channels and axes at once (a run serves every channel; equal brackets
    // share their runs).
    let reference = |c: usize, a: usize| raw_responses[c][a][0].gain_db;
    let mut bws: Vec<Bandwidth> = Vec::with_capacity(2 * nch);
    let mut bis: Vec<Option<Bisection>> = Vec::with_capacity(2 * nch);
    for resp in &raw_responses {
        for r in resp {
            let (b, bi) = match bracket(r) {
                Bracket::Below => (
                    Bandwidth::Below {
                        frequency: r[1].frequency,
                    },
                    None,
                ),
                Bracket::Above => (
                    Bandwidth::Above {
                        frequency: r[nf - 1].frequency,
                    },
                    None,
                ),
                Bracket::Between(k) => {
                    let rel = |p: &Point| (p.frequency, p.gain_db - r[0].gain_db);
                    let bi = Bisection {
                        lo: rel(&r[k - 1]),
                        hi: rel(&r[k]),
                    };
                    (bi.bandwidth(), Some(bi))
                }
            };
            bws.push(b);
            bis.push(bi);
        }
    }
    let tol = s.sine.bandwidth_tolerance;
    for round in 0..64 {
        let mut req: Vec<(f64, usize)> = Vec::new();
        for (i, b) in bis.iter().enumerate() {
            if let Some(m) = b.and_then(|b| b.next(tol)) {
                if !req
                    .iter()
                    .any(|q| q.0.to_bits() == m.to_bits() && q.1 == i % 2)
                {
                    req.push((m, i % 2));
                }
            }
        }
        if req.is_empty() {
            break;
        }
        progress.start(
            &format!("gyro (−3 dB bisection, round {})", round + 1),
            req.len() as u64,
        );
        let res = sine_batch(s, unit, ests, &req, stream)?;
        progress.inc(req.len() as u64);
        progress.finish();
        stream += req.len() as u64;
        for (i, b) in bis.iter_mut().enumerate() {
            let Some(b) = b else { continue };
            let Some(m) = b.next(tol) else { continue };
            let (c, a) = (i / 2, i % 2);
            let q = req
                .iter()
                .position(|q| q.0.to_bits() == m.to_bits() && q.1 == a)
                .expect("requested");
            b.update(m, res[q][c].gain_db - reference(c, a));
        }
        for (&(f, a), r) in req.iter().zip(res) {
            measured[a].push((f, r));
        }
    }
    for (i, b) in bis.iter().enumerate() {
        if let Some(b) = b {
            bws[i] = b.bandwidth();
        }
    }
    let at = |a: usize, f: f64, c: usize| -> Option<f64> {
        measured[a]
            .iter()
            .find(|m| m.0.to_bits() == f.to_bits())
            .map(|m| m.1[c].gain_db)
    };
    let mut channels = Vec::new();
    for (ei, (ename, _)) in ests.iter().enumerate() {
        for (fi, &filter) in s.filters.iter().enumerate() {
            let c = ei * s.filters.len() + fi;
            let response = raw_responses[c].clone();
            let delay = delays[c].clone();
            // The phase is odd in ω, φ ≈ −τ₀ω − cω³: the phase delay −φ/ω ≈ τ₀ + cω²
            // through the two lowest, extrapolated to DC (the phase itself, not its
            // difference, which noise and the unfiltered ripple spoil there).
            let dc = |d: &[DelayPoint]| {
                let (p, q) = (d[0], d[1]);
                let b =
                    (q.phase_delay - p.phase_delay) / (q.frequency.powi(2) - p.frequency.powi(2));
                p.phase_delay - b * p.frequency.powi(2)
            };
            let group_delay = [dc(&delay[0]), dc(&delay[1])];
            let kap = |r: &[Point]| r[0].cross * r[0].cross_phase.sin() / (TAU * r[0].frequency);
            let cross_derivative = [kap(&response[0]), kap(&response[1])];
            let bw = [bws[2 * c], bws[2 * c + 1]];
            let raw_c = s
                .filters
                .iter()
                .position(|f| *f == Filter::Raw)
                .map(|ri| ei * s.filters.len() + ri);
            let bandwidth_check = [0, 1].map(|a| {
                let rc = raw_c.filter(|&rc| rc != c)?;
                let Bandwidth::At {
                    bracket: (lo, hi), ..
                } = bw[a]
                else {
                    return None;
                };
                let h_db = |f: f64| {
                    let (re, im) = filter.response(f, h, s.steps_per_period);
                    20.0 * re.hypot(im).log10()
                };
                let f0 = s.sine.frequencies[0];
                let r0 = at(a, f0, rc)? + h_db(f0);
                // Every run within 10 % of the crossing (the bisection's), fitted by a
                // quadratic in ln f: the unfiltered channel carries the spin ripple, so
                // two close points alone would give a noisy slope.
                let fb = 0.5 * (lo + hi);
                let near: Vec<(f64, f64)> = measured[a]
                    .iter()
                    .filter(|m| (m.0 / fb - 1.0).abs() <= 0.1)
                    .map(|m| ((m.0 / fb).ln(), m.1[rc].gain_db + h_db(m.0) - r0))
                    .collect();
                crossing_fit(&near).map(|u| fb * u.exp())
            });
            let step_axis = |a: usize| {
                let tr = if a == 0 { &step_x } else { &step_y };
                let comp = |p: &(f64, f64), b: usize| if b == 0 { p.0 } else { p.1 };
                let y: Vec<f64> = tr.estimates[c].iter().map(|p| comp(p, a)).collect();
                let o: Vec<f64> = tr.estimates[c].iter().map(|p| comp(p, 1 - a)).collect();
                let mut f =
                    step_figures(&tr.t, &y, s.step.at, s.step.rise, s.step.tail, s.step.rate);
                let before: Vec<f64> =
                    tr.t.iter()
                        .zip(&o)
                        .filter(|(t, _)| **t < s.step.at)
                        .map(|p| *p.1)
                        .collect();
                let o0 = before.iter().sum::<f64>() / before.len().max(1) as f64;
                let peak =
                    tr.t.iter()
                        .zip(&o)
                        .filter(|(t, _)| **t >= s.step.at)
                        .map(|(_, v)| (v - o0).abs())
                        .fold(0.0, f64::max);
                f.cross_peak = 100.0 * peak / s.step.rate.abs();
                f
            };
            let slew_axis = |a: usize| {
                let comp = |p: &(f64, f64)| if a == 0 { p.0 } else { p.1 };
                let w: Vec<f64> = slew_trace.rate.iter().map(comp).collect();
                let acc: Vec<f64> = slew_trace.acceleration.iter().map(comp).collect();
                let acc_o: Vec<f64> = slew_trace
                    .acceleration
                    .iter()
                    .map(|p| if a == 0 { p.1 } else { p.0 })
                    .collect();
                let e: Vec<f64> = slew_trace.estimates[c].iter().map(comp).collect();
                let ph = SlewPhases {
                    rest: s.slew.rest,
                    accel_end: s.slew.rest + s.slew.accelerate,
                    acceleration: if a == 0 {
                        s.slew.acceleration.0
                    } else {
                        s.slew.acceleration.1
                    },
                    other_acceleration: if a == 0 {
                        s.slew.acceleration.1
                    } else {
                        s.slew.acceleration.0
                    },
                    kappa: cross_derivative[1 - a],
                    filter_delay: filter.delay(h, s.steps_per_period),
                };
                slew_figures(&slew_trace.t, &w, &acc, &acc_o, &e, group_delay[a], &ph)
            };
            let filter_check = s.filters.iter().position(|f| *f == Filter::Raw).map(|ri| {
                let raw = &raw_responses[ei * s.filters.len() + ri];
                let (mut db, mut dp) = (0.0f64, 0.0f64);
                for a in 0..2 {
                    for (p, q) in response[a].iter().zip(&raw[a]) {
                        let (re, im) = filter.response(p.frequency, h, s.steps_per_period);
                        let g = re.hypot(im);
                        if g > 0.1 {
                            db = db.max((p.gain_db - q.gain_db - 20.0 * g.log10()).abs());
                            dp = dp.max(wrap(p.phase - q.phase - im.atan2(re)).abs());
                        }
                    }
                }
                (db, dp)
            });
            let slew = [slew_axis(0), slew_axis(1)];
            channels.push(ChannelResult {
                group_delay_peak: delay[0]
                    .iter()
                    .zip(&delay[1])
                    .map(|(x, y)| (x.frequency, x.group_delay.max(y.group_delay)))
                    .fold(
                        (0.0, f64::NEG_INFINITY),
                        |a, b| if b.1 > a.1 { b } else { a },
                    ),
                slew_lag_prediction_error: slew
                    .iter()
                    .map(|m| ((m.lag - m.lag_predicted) / m.lag_predicted).abs())
                    .fold(0.0, f64::max),
                filter_check,
                channel: Channel {
                    estimator: ename.clone(),
                    filter,
                    filter_name: filter.name(),
                },
                reference_db: [reference(c, 0), reference(c, 1)],
                bandwidth: bw,
                bandwidth_check,
                group_delay,
                delay,
                cross_derivative,
                filter_delay: filter.delay(h, s.steps_per_period),
                step: [step_axis(0), step_axis(1)],
                slew,
                response,
                worse: WorseAxis::default(),
            });
            let last = channels.last_mut().expect("just pushed");
            last.worse = WorseAxis::of(last);
        }
    }
    let slew_error = slew_trace
        .estimates
        .iter()
        .map(|e| {
            e.iter()
                .zip(&slew_trace.rate)
                .map(|(e, w)| (e.0 - w.0, e.1 - w.1))
                .collect()
        })
        .collect();
    let slew_model = s
        .filters
        .iter()
        .position(|f| *f == Filter::MovingAverage)
        .map(|c| {
            let m = &channels[c];
            SlewModel::new(
                c,
                m.group_delay,
                m.cross_derivative,
                &slew_trace.acceleration,
            )
        });
    let f0 = s.sine.frequencies.first().copied().unwrap_or(0.1);
    let f1 = s.sine.frequencies.last().copied().unwrap_or(10.0);
    let response_span = (f0 / 1.3, f1 * 1.3);
    let filter_response = s
        .filters
        .iter()
        .filter(|f| **f != Filter::Raw)
        .map(|f| {
            let curve =
                f.response_curve(h, s.steps_per_period, response_span.0, response_span.1, 480);
            (*f, curve)
        })
        .collect();
    Ok(GyroStudy {
        slew_error,
        slew_model,
        filter_response,
        response_span,
        settings: s.clone(),
        unit: unit.name.clone(),
        spin_period: tau,
        step_h: h,
        output_step: h * s.decimation as f64,
        channels,
        inertia_ratio,
        delay_runs: delay_runs.len(),
        bisection_runs: stream as usize - runs.len() - delay_runs.len(),
        step_trace: [step_x, step_y],
        slew_trace,
        seed: s.seed,
    })
}

/// The exact Eq. (18) reference estimator of the settings' condition: Eq. (20) fitted
/// to the unit's steady states at the table rates `rates`.
pub fn exact_estimator(s: &GyroSettings, unit: &Unit) -> Result<Coefficients> {
    let p = s.point();
    let fit = crate::kit::telemetry::exact_coefficients(
        unit,
        p.phi_x,
        p.phi_y,
        p.omega_s,
        &TableRates::default().values(),
    )?;
    Ok(fit.coefficients())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sine through a filter alone: the sine fit of the output against the input
    /// gives the exact discrete transfer function, and the moving average approaches
    /// the continuous |sin(πfT)/(πfT)| with delay T/2.
    #[test]
    fn filters_have_their_transfer_functions() {
        let n = 512;
        let t_spin = TAU / 157.08;
        let h = t_spin / n as f64;
        for filter in [
            Filter::MovingAverage,
            Filter::TwoStage,
            Filter::CriticallyDamped { corner: 10.0 },
        ] {
            for f in [0.5, 3.0, 11.0, 20.0, 40.0] {
                let mut fs = FilterState::<1>::new(filter, h, n);
                let m = (3.0 / h) as usize;
                let (mut t, mut x, mut y) = (vec![], vec![], vec![]);
                for k in 0..m {
                    let tk = k as f64 * h;
                    let xk = 0.7 * (TAU * f * tk + 0.3).sin() + 0.1;
                    let yk = fs.push([xk])[0];
                    // after a second (every filter has forgotten its start)
                    if tk >= 1.0 {
                        t.push(tk);
                        x.push(xk);
                        y.push(yk);
                    }
                }
                let (ax, px, _) = sine_fit(&t, &x, f).unwrap();
                let (ay, py, cy) = sine_fit(&t, &y, f).unwrap();
                let (re, im) = filter.response(f, h, n);
                let g = re.hypot(im);
                let ph = im.atan2(re);
                let gm = ay / ax;
                assert!(
                    (gm - g).abs() < 2e-3 * g.max(1e-3),
                    "{filter:?} {f} Hz: gain {gm} vs {g}"
                );
                if g > 1e-2 {
                    let d = wrap(py - px - ph);
                    assert!(d.abs() < 2e-3, "{filter:?} {f} Hz: phase off by {d}");
                }
                assert!((cy - 0.1).abs() < 1e-3, "DC {cy}");
                if filter == Filter::MovingAverage {
                    // continuous form: |sin(πfT)/(πfT)|, delay T/2 (to h/2)
                    let u = PI * f * t_spin;
                    let gc = (u.sin() / u).abs();
                    assert!((gm - gc).abs() < 1e-3, "{f} Hz: {gm} vs sinc {gc}");
                    if f < 25.0 {
                        let delay = -wrap(py - px) / (TAU * f);
                        assert!(
                            (delay - t_spin / 2.0).abs() < 0.6 * h + 1e-4 * t_spin,
                            "{f} Hz: delay {delay} vs T/2 = {}",
                            t_spin / 2.0
                        );
                    }
                }
            }
            // the DC delay of the discrete filter vs the slope of its phase
            let f = 0.05;
            let (re, im) = filter.response(f, h, n);
            let tau = -im.atan2(re) / (TAU * f);
            assert!((tau - filter.delay(h, n)).abs() < 1e-3 * filter.delay(h, n));
        }
        // The moving average nulls the spin harmonics exactly.
        let mut fs = FilterState::<1>::new(Filter::MovingAverage, h, n);
        let mut worst = 0.0f64;
        for k in 0..(4 * n) {
            let tk = k as f64 * h;
            let v = fs.push([1.0 + 0.3 * (2.0 * 157.08 * tk).sin() + 0.2 * (157.08 * tk).cos()])[0];
            if k >= n {
                worst = worst.max((v - 1.0).abs());
            }
        }
        assert!(worst < 1e-12, "ripple through the MA: {worst:e}");
    }

    /// The sine fit recovers a known amplitude, phase and offset on a noisy signal
    /// with a harmonic, over whole periods.
    #[test]
    fn sine_fit_recovers_gain_and_phase() {
        let f = 3.7;
        let mut rng = run_rng(5, 0);
        use rand_distr::{Distribution, Normal};
        let nd = Normal::new(0.0, 1e-3).unwrap();
        let m = 20_000;
        let dt = 4.0 / f / m as f64;
        let t: Vec<f64> = (0..m).map(|k| k as f64 * dt).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&tk| {
                0.013 * (TAU * f * tk - 0.9).sin()
                    + 0.004
                    + 0.002 * (TAU * 5.0 * f * tk).sin()
                    + nd.sample(&mut rng)
            })
            .collect();
        let (a, p, c) = sine_fit(&t, &y, f).unwrap();
        assert!((a - 0.013).abs() < 1e-4, "amplitude {a}");
        assert!((p + 0.9).abs() < 1e-2, "phase {p}");
        assert!((c - 0.004).abs() < 1e-4, "offset {c}");
        // A pure delay of τ: the response routine reads gain 1 and phase −ωτ.
        let tau = 0.011;
        let w: Vec<f64> = t.iter().map(|&tk| (TAU * f * tk).sin()).collect();
        let e: Vec<f64> = t
            .iter()
            .map(|&tk| 0.5 * (TAU * f * (tk - tau)).sin())
            .collect();
        let o = vec![0.0; t.len()];
        let (g, ph, cr, _) = response_at(&t, &w, &e, &o, f).unwrap();
        assert!((g - 0.5).abs() < 1e-9 && (ph + TAU * f * tau).abs() < 1e-9 && cr < 1e-12);
    }

    #[test]
    fn step_figures_on_known_signals() {
        // A first-order response y = 1 − e^{−t/τ} after t0: rise τ ln 9, 2 % settling τ ln 50.
        let tau = 0.05;
        let dt = 1e-4;
        let t: Vec<f64> = (0..20_000).map(|k| k as f64 * dt).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&tk| {
                if tk < 0.2 {
                    0.0
                } else {
                    1.0 - (-(tk - 0.2) / tau).exp()
                }
            })
            .collect();
        let s = step_figures(&t, &y, 0.2, 0.0, 0.2, 1.0);
        assert!((s.rise - tau * 9f64.ln()).abs() < 2e-4, "{s:?}");
        assert!((s.settling - tau * 50f64.ln()).abs() < 2e-4, "{s:?}");
        assert!(s.overshoot < 1e-9 && s.static_error.abs() < 1e-6);
        assert!((s.delay50 - tau * 2f64.ln()).abs() < 2e-4);
    }

    fn point(f: f64, g: f64) -> Point {
        Point {
            frequency: f,
            gain: g,
            gain_db: 20.0 * g.log10(),
            phase: 0.0,
            cross: 0.0,
            cross_phase: 0.0,
        }
    }

    /// The −3 dB point relative to the low-frequency gain, bisected on a known response
    /// (a peaking second-order loop times the moving average's exact H), against an
    /// independent dense scan of the same response; below and above the range.
    #[test]
    fn bandwidth_is_bisected_relative_to_the_low_frequency_gain() {
        let (n, t_spin) = (512, TAU / 157.08);
        let h = t_spin / n as f64;
        let (wn, zeta) = (TAU * 6.0, 0.5);
        for scale in [1.0, 0.5, 1.3] {
            // |L(iω)| |H(e^{iωh})| × a scale-factor error
            let gain = |f: f64| {
                let w = TAU * f;
                let l =
                    wn * wn / ((wn * wn - w * w).powi(2) + (2.0 * zeta * wn * w).powi(2)).sqrt();
                let (re, im) = Filter::MovingAverage.response(f, h, n);
                scale * l * re.hypot(im)
            };
            let db = |f: f64| 20.0 * gain(f).log10();
            let pts: Vec<Point> = [0.2, 0.5, 2.0, 5.0, 10.0, 15.0]
                .iter()
                .map(|&f| point(f, gain(f)))
                .collect();
            let Bracket::Between(k) = bracket(&pts) else {
                panic!("{:?}", bracket(&pts))
            };
            let r = pts[0].gain_db;
            let rel = |p: &Point| (p.frequency, p.gain_db - r);
            let mut b = Bisection {
                lo: rel(&pts[k - 1]),
                hi: rel(&pts[k]),
            };
            let linear = b.crossing();
            let tol = 1e-3;
            let mut runs = 0;
            while let Some(m) = b.next(tol) {
                b.update(m, db(m) - r);
                runs += 1;
            }
            assert!(runs <= 13, "{runs}");
            // independent: a scan in steps of 1e-5 Hz
            let mut f = pts[k - 1].frequency;
            while db(f + 1e-5) - r >= -3.0 {
                f += 1e-5;
            }
            let Bandwidth::At { frequency, bracket } = b.bandwidth() else {
                unreachable!()
            };
            assert!(bracket.1 - bracket.0 <= tol && bracket.0 <= f && f + 1e-5 >= bracket.0);
            assert!((frequency - f).abs() < tol, "{frequency} vs {f}");
            // the interpolation between 5 and 10 Hz alone is far off
            assert!((linear - f).abs() > 20.0 * tol, "{linear} vs {f}");
        }
        // Already 3 dB down at the second point; never 3 dB down.
        let down: Vec<Point> = [(1.0, 1.0), (2.0, 0.5), (4.0, 0.2)]
            .iter()
            .map(|&(f, g)| point(f, g))
            .collect();
        assert_eq!(bracket(&down), Bracket::Below);
        assert_eq!(bracket(&down[..1]), Bracket::Above);
        let flat: Vec<Point> = [(1.0, 0.2), (2.0, 0.16), (4.0, 0.15)]
            .iter()
            .map(|&(f, g)| point(f, g))
            .collect();
        assert_eq!(bracket(&flat), Bracket::Above);
        let w = Bandwidth::worst(
            Bandwidth::Above { frequency: 15.0 },
            Bandwidth::At {
                frequency: 8.0,
                bracket: (7.99, 8.0),
            },
        );
        assert_eq!(w.frequency(), Some(8.0));
    }

    /// The study's refined −3 dB point of the moving average against the second way
    /// (the unfiltered loop at the final bracket times the filter's exact H), its
    /// bracket within the tolerance; the loop alone has no group delay at DC and the
    /// moving average adds its own (T − h)/2.
    #[test]
    fn study_bandwidth_agrees_with_the_loop_times_the_filter() {
        let unit = Unit::design();
        let s = GyroSettings {
            filters: vec![Filter::Raw, Filter::MovingAverage],
            sine: SineSettings {
                frequencies: vec![0.2, 0.5, 5.0, 12.0],
                ..tiny().sine
            },
            ..tiny()
        };
        let c = exact_estimator(&s, &unit).unwrap();
        let ests = [("exact".to_string(), Estimator::Exact(c))];
        let st = study(&s, &unit, &ests, &crate::Silent).unwrap();
        let tol = s.sine.bandwidth_tolerance;
        let (raw, ma) = (&st.channels[0], &st.channels[1]);
        for a in 0..2 {
            let Bandwidth::At { frequency, bracket } = ma.bandwidth[a] else {
                panic!("{:?}", ma.bandwidth)
            };
            assert!(bracket.1 - bracket.0 <= tol && bracket.0 <= frequency);
            let check = ma.bandwidth_check[a].unwrap();
            // The second way reads the unfiltered channel, whose spin ripple (4e-3 rad/s
            // RMS against the 0.02 rad/s sine) limits it to about 0.01 Hz here.
            assert!((frequency - check).abs() < 0.03, "{frequency} vs {check}");
            assert!((8.0..8.6).contains(&frequency), "{frequency}");
            assert!(raw.bandwidth[a].frequency().unwrap() > frequency);
            assert!(raw.group_delay[a].abs() < 3e-4, "{:?}", raw.group_delay);
            assert!(
                (ma.group_delay[a] - ma.filter_delay).abs() < 3e-4,
                "{:?} vs {}",
                ma.group_delay,
                ma.filter_delay
            );
        }
    }

    #[test]
    fn bad_settings_are_refused_with_the_parameter_named() {
        let bad = |f: &dyn Fn(&mut GyroSettings), what: &str| {
            let mut s = GyroSettings::default();
            f(&mut s);
            let e = s.check().unwrap_err().to_string();
            assert!(e.contains(what), "{e}");
        };
        bad(&|s| s.tilt = 2.0, "tilt");
        bad(&|s| s.sine.frequencies = vec![1.0, 0.5], "sine.frequencies");
        bad(&|s| s.sine.frequencies = vec![1.0, 500.0], "Nyquist");
        bad(&|s| s.sine.amplitude = 0.2, "sine.amplitude");
        bad(&|s| s.step.duration = 0.1, "step.duration");
        bad(&|s| s.slew.acceleration = (0.1, 0.0), "slew.acceleration");
        bad(
            &|s| s.filters = vec![Filter::CriticallyDamped { corner: -1.0 }],
            "corner",
        );
        bad(&|s| s.decimation = 0, "decimation");
        bad(&|s| s.slew.accelerate = 0.001, "slew.accelerate");
        bad(
            &|s| s.filters = vec![Filter::Raw, Filter::Raw],
            "already listed",
        );
        assert!(GyroSettings::default().check().is_ok());
    }

    fn tiny() -> GyroSettings {
        GyroSettings {
            sine: SineSettings {
                frequencies: vec![1.0, 4.0],
                settle: 0.3,
                fit_seconds: 0.5,
                min_periods: 1,
                ..SineSettings::default()
            },
            step: StepSettings {
                duration: 0.5,
                tail: 0.1,
                ..StepSettings::default()
            },
            slew: SlewSettings {
                rest: 0.1,
                acceleration: (0.05, -0.04),
                accelerate: 0.3,
                coast: 0.2,
                after: 0.1,
            },
            settle_periods: 4,
            filters: vec![
                Filter::MovingAverage,
                Filter::CriticallyDamped { corner: 10.0 },
            ],
            ..GyroSettings::default()
        }
    }

    /// The same seed gives the same bits at 1 and 2 threads; another seed differs.
    #[test]
    fn deterministic_at_any_thread_count() {
        let unit = Unit::design();
        let s = tiny();
        let c = exact_estimator(&s, &unit).unwrap();
        let ests = [("exact".to_string(), Estimator::Exact(c))];
        let at = |threads: usize, seed: u64| {
            let mut s = s.clone();
            s.seed = seed;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let st = pool
                .install(|| study(&s, &unit, &ests, &crate::Silent))
                .unwrap();
            (
                serde_json::to_string(&st).unwrap(),
                st.step_trace,
                st.slew_trace,
            )
        };
        let a = at(1, 3);
        assert!(a.1[0].t.len() > 100 && a.2.estimates.len() == 2);
        assert_eq!(a, at(2, 3));
        let b = at(2, 4);
        assert_ne!(a.0, b.0);
        assert_ne!(a.2, b.2);
    }
}
