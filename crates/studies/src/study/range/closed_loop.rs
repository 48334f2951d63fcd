//! The range study's closed-loop part: the rates past the table's ±0.05 rad/s in the
//! closed loop (the simulation platform of ratetable's `sim`: spin and rebalance loops,
//! sensors) instead of the ideal loop's exact steady state.
//!
//! At random conditions from the one sampler ([`Sampling`], `n_conditions` per sector:
//! the networks' trained quadrant λ ∈ [0°, 90°] for the paper's networks, the full
//! disc for the coupled estimator, as in [`crate::range`]), for every |ω| of
//! `magnitudes`, single-axis (about x_c at even and y_c at odd indices, random sign) and
//! both rates at once (ω = |ω| (cos α, sin α), α uniform), one run per (condition,
//! mode, |ω|): the case turns about the unit vector of ω at |ω|
//! ([`Simulation::at_steady_state_about`]), the run starts on the exact periodic steady
//! state, settles `settle_periods` spin periods and averages the telemetry as the
//! sensors report it over `average_periods` whole spin periods (as
//! [`crate::kit::telemetry::simulate_reported_about`] does). Every run is made with ideal sensors
//! and again with the noisy `sensors` (default the noise preset); on the noisy run the
//! current readings are also averaged clipped to ± `adc_full_scale` (the preset's ADC
//! range: the simulation itself does not clip), which is what a converter of that
//! range would report.
//!
//! Each estimator reads four telemetries of the same condition and rate: `steady` (the
//! ideal loop's steady mean currents at the commanded tilt: the range study's own
//! figure), `loop` (noise-free closed loop), `preset` and `preset-clipped`; and
//! `loop-minus-steady` is the metric of (ω̂ on `loop` − ω̂ on `steady`): what the loop
//! adds to that estimator. The error metric is the range study's: the axis turned about
//! (single-axis), the larger of the two axes (both).
//!
//! The loop itself, per (mode, |ω|) over both sectors, noise-free unless stated:
//!
//! * **share**: the exact inverse of the ideal loop's map (coupled_loop's
//!   [`exact_inverse`]) on the noise-free closed-loop telemetry minus the true ω, the
//!   loop's share in rad/s free of any estimator; and the same in currents,
//!   ```text
//!   Δī = ī_loop − ī_steady   (A),      k Δī   (k = k_c(φ)/h_s(ωs), Eq. 15)
//!   ```
//!   with ī_loop the mean applied currents and ī_steady the ideal loop's at the
//!   commanded tilt (the larger axis); and the share's **rate part**: the share minus
//!   the exact inverse's reading of the noise-free loop at ω = 0 at the same condition
//!   (one more run per condition);
//! * the **order** of the share and of its rate part in |ω|: log(s₂/s₁)/log(r₂/r₁) of
//!   the RMS between consecutive magnitudes;
//! * **the held tilt**: the largest |φ_c − φ| over the averaging window and the largest
//!   |mean (φ_c − φ)|;
//! * **the peak coil current** max(|i_x|, |i_y|) over the whole run (settling and
//!   averaging, applied currents), against `adc_full_scale`, and the largest fraction
//!   of the noisy run's current readings beyond it;
//! * **settling**: the mean currents of the first ⌊P/2⌋ and the last ⌈P/2⌉ periods of
//!   the averaging window (P = `average_periods`) differ by k |Δī|, rad/s (noise-free).
//!
//! Deterministic for a seed at any thread count: the conditions of sector s come from
//! the sampler's ChaCha12 stream `derive_seed(seed, STREAM_CONDITIONS + s)`, the noise
//! of run j from its own ChaCha8 generator on `derive_seed(seed, STREAM_RUN + j)`; rayon
//! runs the runs and collects them in order.
use crate::error::{ensure_input, ensure_setting, ensure_solve, Context as _, Result, StudyError};
use crate::kit::exact::{exact_inverse, inv_frobenius_sq};
use crate::kit::mode::RateMode;
use crate::kit::progress::Progress;
use crate::kit::sampling::{Sample, Sampling};
use crate::kit::seeds::Stream;
use crate::kit::stats::Stats;
use crate::kit::study::Checked;
use crate::kit::telemetry::{rate_gain, CurrentFloor};
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::{PaperEstimator, RateEstimator, Telemetry};
use gyrowheel_ratetable::sim::{
    ClosedLoopSettings, Sample as SimSample, Segment, SensorModel, Sensors, Simulation,
};
use gyrowheel_ratetable::GridPoint;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The telemetries each estimator reads, in the order of [`LoopCell::telemetry`].
pub const TELEMETRY: [&str; 5] = [
    "steady",
    "loop",
    "preset",
    "preset-clipped",
    "loop-minus-steady",
];

/// Settings of the closed-loop part (`closed_loop` of `assets/range.ron`); every field
/// is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoopSettings {
    /// Run the part (off by default: it costs minutes, the rest of the study seconds).
    pub enabled: bool,
    /// Rate magnitudes |ω|, rad/s.
    pub magnitudes: Vec<f64>,
    /// Random conditions per sector (quadrant: networks; disc: coupled).
    pub n_conditions: usize,
    /// RK4 steps (= sensor samples) per spin period.
    pub steps_per_period: usize,
    /// Settling on the steady state, then the averaging window, spin periods.
    pub settle_periods: usize,
    /// The averaging window after the settling, spin periods.
    pub average_periods: usize,
    /// The noisy runs' sensors (default the noise preset, docs/noise.md §1).
    pub sensors: SensorModel,
    /// Full scale of the current converter, A (the preset's 12-bit ADC over ±2 A).
    pub adc_full_scale: f64,
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            enabled: false,
            magnitudes: vec![0.05, 0.1, 0.15, 0.2],
            n_conditions: 12,
            steps_per_period: 512,
            settle_periods: 24,
            average_periods: 25,
            sensors: crate::kit::telemetry::preset(),
            adc_full_scale: 2.0,
        }
    }
}

impl LoopSettings {
    /// Checks the values once (errors name the parameter, prefixed `closed_loop.`):
    /// the settings [`ClosedLoop`] runs on.
    pub fn check(self) -> Result<Checked<Self>> {
        self.check_values()?;
        Ok(Checked::new(self))
    }

    /// The checks of [`LoopSettings::check`] (the range study's check runs them on its
    /// `closed_loop`).
    pub(crate) fn check_values(&self) -> Result<()> {
        ensure_setting!(
            !self.magnitudes.is_empty() && self.magnitudes.len() <= 16,
            "closed_loop.magnitudes",
            "`closed_loop.magnitudes`: 1 to 16 values"
        );
        ensure_setting!(
            self.magnitudes
                .iter()
                .all(|m| m.is_finite() && *m > 0.0 && *m <= 1.0),
            "closed_loop.magnitudes",
            "`closed_loop.magnitudes`: each in (0, 1] rad/s"
        );
        ensure_setting!(
            (2..=10_000).contains(&self.n_conditions),
            "closed_loop.n_conditions",
            "`closed_loop.n_conditions` = {}: from 2 to 10000",
            self.n_conditions
        );
        ensure_setting!(
            (32..=8192).contains(&self.steps_per_period),
            "closed_loop.steps_per_period", "`closed_loop.steps_per_period` = {}: from 32 to 8192 (the nutation and the 2ωs ripple must be resolved)",
            self.steps_per_period
        );
        ensure_setting!(
            self.settle_periods <= 100_000,
            "closed_loop.settle_periods",
            "`closed_loop.settle_periods` = {}: at most 100000",
            self.settle_periods
        );
        ensure_setting!(
            (2..=100_000).contains(&self.average_periods),
            "closed_loop.average_periods", "`closed_loop.average_periods` = {}: from 2 to 100000 (the settling check compares its two halves)",
            self.average_periods
        );
        crate::kit::check::check_sensors("closed_loop", &self.sensors)?;
        ensure_setting!(
            self.adc_full_scale.is_finite() && self.adc_full_scale > 0.0,
            "closed_loop.adc_full_scale",
            "`closed_loop.adc_full_scale` = {}: must be positive (A)",
            self.adc_full_scale
        );
        Ok(())
    }

    fn sim(&self, sensors: SensorModel) -> ClosedLoopSettings {
        ClosedLoopSettings {
            steps_per_period: self.steps_per_period,
            settle_periods: self.settle_periods,
            average_periods: self.average_periods,
            sensors: Sensors::Custom(sensors),
            ..ClosedLoopSettings::default()
        }
    }
}

/// One estimator on one telemetry of one (sector, mode, |ω|).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LoopCell {
    /// `quadrant` (networks) or `disc` (coupled).
    pub sector: String,
    /// `networks`, `coupled` or `exact-inverse` (of the unit's ideal-loop map).
    pub estimator: String,
    /// `narrow`, `wide` or `truth` (the exact inverse).
    pub calibration: String,
    /// `single-axis` or `both`.
    pub mode: RateMode,
    /// |ω|, rad/s.
    pub rate: f64,
    /// One of [`TELEMETRY`].
    pub telemetry: String,
    /// One entry per training seed (networks) or one, rad/s.
    pub stats: Vec<Stats>,
    /// The 95 % sampling interval of the RMS, rad/s: the smallest RMS over the seeds
    /// × (1 − 1.96/√(2n)) to the largest × (1 + 1.96/√(2n)), n runs (not written: it
    /// follows from the file's values).
    #[serde(skip)]
    pub rms_interval: (f64, f64),
}

impl LoopCell {
    /// The smallest and largest over seeds of a statistic.
    pub fn spread(&self, f: impl Fn(&Stats) -> f64) -> (f64, f64) {
        crate::kit::stats::spread(&self.stats, f)
    }
}

/// What the loop does at one (mode, |ω|), both sectors pooled.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LoopBehaviour {
    /// The rate mode (single-axis or both at once).
    pub mode: RateMode,
    /// The rate magnitude |ω|, rad/s.
    pub rate: f64,
    /// Runs pooled over both sectors.
    pub runs: usize,
    /// Exact inverse on the noise-free loop telemetry minus the true ω (the metric of
    /// the mode), rad/s.
    pub share: Stats,
    /// Mean of the signed share of the axis turned about (single-axis) or of ω_cx
    /// (both), rad/s: the part common to every run.
    pub share_mean_signed: f64,
    /// The share minus the exact inverse's reading of the noise-free loop at ω = 0 at
    /// the same condition (the metric of the difference): the part of the share that
    /// depends on the rate, rad/s.
    pub share_increment: Stats,
    /// max(|Δī_x|, |Δī_y|), Δī = ī_loop − ī_steady, A.
    pub share_current: Stats,
    /// k · max(|Δī_x|, |Δī_y|) (Eq. 15), rad/s.
    pub share_gain: Stats,
    /// Largest |φ_c − φ| over the averaging window, rad: noise-free and noisy runs.
    pub tilt_deviation_max: f64,
    /// Largest |φ_c − φ| over the averaging window of the noisy runs, rad.
    pub tilt_deviation_max_noisy: f64,
    /// Largest |mean (φ_c − φ)| over the window, rad (noise-free).
    pub tilt_mean_max: f64,
    /// Largest applied max(|i_x|, |i_y|) over the run (settling and averaging, the
    /// noise-free and the noisy run), A; largest ideal-loop steady
    /// mean max(|ī_x|, |ī_y|), A.
    pub peak_current: f64,
    /// Largest ideal-loop steady mean max(|ī_x|, |ī_y|), A.
    pub steady_mean_current_max: f64,
    /// Runs whose peak current exceeds `adc_full_scale`, and the largest fraction of a
    /// noisy run's current readings beyond it.
    pub runs_beyond_full_scale: usize,
    /// The largest fraction of a noisy run's current readings beyond `adc_full_scale`.
    pub readings_beyond_full_scale_max: f64,
    /// k |ī(second half) − ī(first half)| of the averaging window, rad/s (noise-free).
    pub settling: Stats,
}

/// The order of the loop's share in |ω| between two magnitudes: log(s₂/s₁)/log(r₂/r₁)
/// of the RMS share (`share`) and of the RMS rate-dependent part (`increment`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShareOrder {
    /// The rate mode.
    pub mode: RateMode,
    /// The smaller magnitude r₁, rad/s.
    pub from: f64,
    /// The larger magnitude r₂, rad/s.
    pub to: f64,
    /// The order of the RMS share: log(s₂/s₁)/log(r₂/r₁).
    pub share: f64,
    /// The order of the RMS rate-dependent part (`share_increment`).
    pub increment: f64,
}

/// The closed-loop part's results.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RangeLoop {
    /// The closed-loop part's settings, as run.
    pub settings: LoopSettings,
    /// Runs per sector per (mode, |ω|), each noise-free and noisy.
    pub n_conditions: usize,
    /// σ_eff/√N of the noisy runs' window-mean current, A (docs/noise.md §2).
    pub sigma_mean: f64,
    /// The error cells: one per (sector, mode, |ω|, estimator, calibration).
    pub cells: Vec<LoopCell>,
    /// What the loop does at each (mode, |ω|).
    pub behaviour: Vec<LoopBehaviour>,
    /// Per mode, between consecutive magnitudes (r₁, r₂): log(s₂/s₁)/log(r₂/r₁) of the
    /// RMS share (the order of the loop's share in |ω|).
    pub share_order: Vec<ShareOrder>,
    /// The current-noise floor per mode and |ω|: σ_ī √(mean ‖J⁻¹‖²_F / 2) over the disc
    /// runs (J = ∂ī/∂ω of the narrow coupled model at the run), rad/s per axis.
    pub floor: Vec<(RateMode, f64, f64)>,
}

impl RangeLoop {
    /// The cell with these keys in `sector` (`quadrant` or `disc`).
    pub fn cell_in(
        &self,
        sector: &str,
        estimator: &str,
        calibration: &str,
        mode: RateMode,
        rate: f64,
        telemetry: &str,
    ) -> Option<&LoopCell> {
        self.find(Some(sector), estimator, calibration, mode, rate, telemetry)
    }

    /// The first cell with these keys (the exact inverse is in both sectors: see
    /// [`RangeLoop::cell_in`]).
    pub fn cell(
        &self,
        estimator: &str,
        calibration: &str,
        mode: RateMode,
        rate: f64,
        telemetry: &str,
    ) -> Option<&LoopCell> {
        self.find(None, estimator, calibration, mode, rate, telemetry)
    }

    fn find(
        &self,
        sector: Option<&str>,
        estimator: &str,
        calibration: &str,
        mode: RateMode,
        rate: f64,
        telemetry: &str,
    ) -> Option<&LoopCell> {
        self.cells.iter().find(|c| {
            sector.is_none_or(|s| c.sector == s)
                && c.estimator == estimator
                && c.calibration == calibration
                && c.mode == mode
                && c.rate == rate
                && c.telemetry == telemetry
        })
    }

    /// The loop's behaviour at (mode, |ω|).
    pub fn behaviour(&self, mode: RateMode, rate: f64) -> Option<&LoopBehaviour> {
        self.behaviour
            .iter()
            .find(|b| b.mode == mode && b.rate == rate)
    }
}

/// The estimators the part reads.
pub struct LoopReaders<'a> {
    /// (calibration, networks per seed): read in the quadrant.
    pub networks: Vec<(&'a str, &'a [PaperEstimator])>,
    /// (calibration, coupled estimator): read on the disc. The first one is also the
    /// exact inverse's starting model and the floor's Jacobian (at least one).
    pub coupled: Vec<(&'a str, &'a CoupledEstimator)>,
}

/// One run's condition.
#[derive(Debug, Clone, Copy)]
struct Job {
    sector: usize,
    ri: usize,
    mi: usize,
    k: usize,
    c: Sample,
    w: [f64; 2],
}

impl Job {
    /// The range study's metric: the axis turned about, or the larger of the two.
    fn metric(&self, d: [f64; 2]) -> f64 {
        let v = if self.mi == 0 {
            d[self.k % 2].abs()
        } else {
            d[0].abs().max(d[1].abs())
        };
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    }
    fn error(&self, e: [f64; 2]) -> f64 {
        self.metric([e[0] - self.w[0], e[1] - self.w[1]])
    }
}

/// The telemetry one window reports.
#[derive(Debug, Clone, Copy, Default)]
struct Window {
    phi_x: f64,
    phi_y: f64,
    omega_s: f64,
    /// Mean current readings, and clipped to the full scale.
    i: [f64; 2],
    i_clipped: [f64; 2],
    /// Mean applied currents, whole window and its two halves.
    applied: [f64; 2],
    halves: [[f64; 2]; 2],
    tilt_dev_max: f64,
    tilt_mean: f64,
    peak: f64,
    beyond: f64,
}

impl Window {
    fn telemetry(&self, i: [f64; 2]) -> Telemetry {
        Telemetry {
            phi_x: self.phi_x,
            phi_y: self.phi_y,
            omega_s: self.omega_s,
            i_x: i[0],
            i_y: i[1],
        }
    }
}

fn simulate(
    s: &LoopSettings,
    unit: &Unit,
    j: &Job,
    noisy: bool,
    rng: ChaCha8Rng,
) -> Result<Window> {
    let mag = j.w[0].hypot(j.w[1]);
    let dir = if mag > 0.0 {
        Vector3::new(j.w[0] / mag, j.w[1] / mag, 0.0)
    } else {
        Vector3::x()
    };
    let p = GridPoint {
        phi_x: j.c.phi_x,
        phi_y: j.c.phi_y,
        omega_s: j.c.omega_s,
    };
    let m = if noisy {
        s.sensors
    } else {
        SensorModel::default()
    };
    let cls = s.sim(m);
    let where_ = || {
        format!(
            "closed loop at {p:?}, ω = ({:e}, {:e}) rad/s",
            j.w[0], j.w[1]
        )
    };
    let mut sim = Simulation::at_steady_state_about(unit, &p, dir, mag, &cls, rng)
        .map_err(|e| StudyError::solve(where_(), e))?;
    let profile = [
        Segment::Hold {
            rate: mag,
            periods: s.settle_periods,
            average: false,
        },
        Segment::Hold {
            rate: mag,
            periods: s.average_periods,
            average: true,
        },
    ];
    let half = (s.average_periods / 2) * s.steps_per_period;
    let fs = s.adc_full_scale;
    let mut w = Window::default();
    let (mut n, mut nh, mut beyond) = (0usize, [0usize; 2], 0usize);
    let mut tilt_sum = [0.0; 2];
    let mut probe = |x: &SimSample| {
        w.peak = w.peak.max(x.i_x.abs()).max(x.i_y.abs());
        let Some((cx, cy)) = x.current_reading else {
            return;
        };
        w.phi_x += x.tilt_reading.0;
        w.phi_y += x.tilt_reading.1;
        w.omega_s += x.spin_rate_reading;
        w.i[0] += cx;
        w.i[1] += cy;
        w.i_clipped[0] += cx.clamp(-fs, fs);
        w.i_clipped[1] += cy.clamp(-fs, fs);
        if cx.abs() > fs || cy.abs() > fs {
            beyond += 1;
        }
        w.applied[0] += x.i_x;
        w.applied[1] += x.i_y;
        let h = usize::from(n >= half);
        w.halves[h][0] += x.i_x;
        w.halves[h][1] += x.i_y;
        nh[h] += 1;
        tilt_sum[0] += x.tilt_error.0;
        tilt_sum[1] += x.tilt_error.1;
        w.tilt_dev_max = w.tilt_dev_max.max(x.tilt_error.0.hypot(x.tilt_error.1));
        n += 1;
    };
    sim.run_with(&profile, &mut probe)
        .map_err(|e| StudyError::solve(where_(), e))?;
    ensure_solve!(
        n > 0 && nh[0] > 0 && nh[1] > 0,
        where_(),
        "the averaging window recorded no samples"
    );
    let inv = 1.0 / n as f64;
    for v in [&mut w.phi_x, &mut w.phi_y, &mut w.omega_s] {
        *v *= inv;
    }
    for k in 0..2 {
        w.i[k] *= inv;
        w.i_clipped[k] *= inv;
        w.applied[k] *= inv;
        for (h, c) in nh.iter().enumerate() {
            w.halves[h][k] /= *c as f64;
        }
    }
    w.tilt_mean = (tilt_sum[0] * inv).hypot(tilt_sum[1] * inv);
    w.beyond = beyond as f64 * inv;
    Ok(w)
}

/// Everything one job measures.
struct Out {
    /// Per estimator column: the errors on [`TELEMETRY`].
    errs: Vec<[f64; 5]>,
    share: f64,
    share_signed: f64,
    share_increment: f64,
    share_current: f64,
    share_gain: f64,
    tilt_dev: f64,
    tilt_dev_noisy: f64,
    tilt_mean: f64,
    peak: f64,
    steady_mean: f64,
    beyond: f64,
    settling: f64,
    jinv2: f64,
}

fn zero_share(
    s: &LoopSettings,
    unit: &Unit,
    guess: &CoupledEstimator,
    j: &Job,
) -> Result<[f64; 2]> {
    let z = Job { w: [0.0; 2], ..*j };
    let w = simulate(s, unit, &z, false, ChaCha8Rng::seed_from_u64(0))?;
    let t = w.telemetry(w.i);
    let g = guess.coefficients(t.phi_x, t.phi_y, t.omega_s);
    exact_inverse(unit, t.phi_x, t.phi_y, t.omega_s, [t.i_x, t.i_y], &g)
        .with_context(|| format!("exact inverse at {:?}, ω = 0", j.c))
}

#[allow(clippy::too_many_arguments)]
fn run_job(
    s: &LoopSettings,
    unit: &Unit,
    r: &LoopReaders<'_>,
    j: &Job,
    zero: [f64; 2],
    seed: u64,
    index: u64,
) -> Result<Out> {
    let c = &j.c;
    let st = steady_state(
        &unit.truth,
        &Condition {
            phi_x: c.phi_x,
            phi_y: c.phi_y,
            omega_s: c.omega_s,
            omega_c: Vector3::new(j.w[0], j.w[1], 0.0),
        },
    )
    .with_context(|| format!("steady state at {c:?}, ω = {:?}", j.w))?;
    let steady = Telemetry {
        phi_x: c.phi_x,
        phi_y: c.phi_y,
        omega_s: c.omega_s,
        i_x: st.i_x,
        i_y: st.i_y,
    };
    let rng = || ChaCha8Rng::seed_from_u64(Stream::RangeLoopRuns.seed_at(seed, index));
    let clean = simulate(s, unit, j, false, rng())?;
    let noisy = simulate(s, unit, j, true, rng())?;
    let tel = [
        clean.telemetry(clean.i),
        noisy.telemetry(noisy.i),
        noisy.telemetry(noisy.i_clipped),
    ];
    let mut errs = Vec::new();
    let mut push = |f: &dyn Fn(&Telemetry) -> [f64; 2]| {
        let e0 = f(&steady);
        let e = tel.map(|t| f(&t));
        errs.push([
            j.error(e0),
            j.error(e[0]),
            j.error(e[1]),
            j.error(e[2]),
            j.metric([e[0][0] - e0[0], e[0][1] - e0[1]]),
        ]);
    };
    if j.sector == 0 {
        for (_, nets) in &r.networks {
            for n in nets.iter() {
                push(&|t| {
                    let p = n.estimate(t);
                    [p.omega_cx, p.omega_cy]
                });
            }
        }
    } else {
        for (_, e) in &r.coupled {
            push(&|t| {
                let p = RateEstimator::estimate(*e, t);
                [p.omega_cx, p.omega_cy]
            });
        }
    }
    let guess = r.coupled[0].1;
    let ex = |t: &Telemetry| -> Result<[f64; 2]> {
        let g = guess.coefficients(t.phi_x, t.phi_y, t.omega_s);
        exact_inverse(unit, t.phi_x, t.phi_y, t.omega_s, [t.i_x, t.i_y], &g)
            .with_context(|| format!("exact inverse at {c:?}, ω = {:?}", j.w))
    };
    let ex_steady = ex(&steady)?;
    let ex_t = [ex(&tel[0])?, ex(&tel[1])?, ex(&tel[2])?];
    errs.push([
        j.error(ex_steady),
        j.error(ex_t[0]),
        j.error(ex_t[1]),
        j.error(ex_t[2]),
        j.metric([ex_t[0][0] - ex_steady[0], ex_t[0][1] - ex_steady[1]]),
    ]);
    let k = rate_gain(unit, c.phi_x, c.phi_y, c.omega_s);
    let di = [clean.applied[0] - st.i_x, clean.applied[1] - st.i_y];
    let dh = [
        clean.halves[1][0] - clean.halves[0][0],
        clean.halves[1][1] - clean.halves[0][1],
    ];
    let axis = if j.mi == 0 { j.k % 2 } else { 0 };
    let jac = guess
        .coefficients(c.phi_x, c.phi_y, c.omega_s)
        .jacobian(j.w);
    Ok(Out {
        errs,
        share: j.error(ex_t[0]),
        share_signed: ex_t[0][axis] - j.w[axis],
        share_increment: j.metric([ex_t[0][0] - j.w[0] - zero[0], ex_t[0][1] - j.w[1] - zero[1]]),
        share_current: di[0].abs().max(di[1].abs()),
        share_gain: k * di[0].abs().max(di[1].abs()),
        tilt_dev: clean.tilt_dev_max,
        tilt_dev_noisy: noisy.tilt_dev_max,
        tilt_mean: clean.tilt_mean,
        peak: clean.peak.max(noisy.peak),
        steady_mean: st.i_x.abs().max(st.i_y.abs()),
        beyond: noisy.beyond,
        settling: k * dh[0].hypot(dh[1]),
        jinv2: inv_frobenius_sq(jac),
    })
}

/// The rates of run `k` of a cell (the range study's draws at |ω| = `rate`).
fn rates(c: &Sample, mi: usize, k: usize, rate: f64) -> [f64; 2] {
    if mi == 0 {
        if k.is_multiple_of(2) {
            [rate * c.w_x.signum(), 0.0]
        } else {
            [0.0, rate * c.w_y.signum()]
        }
    } else {
        let a = std::f64::consts::PI * c.w_x;
        [rate * a.cos(), rate * a.sin()]
    }
}

/// What the closed-loop part reads: the unit, the range study's seed, its two
/// samplers (`quadrant` and `disc`; their `rate_max` is replaced by 1: the rates come
/// from the draws' ω_cx, ω_cy as signs and angles) and the estimators, labelled by
/// their calibration.
pub struct Inputs<'a> {
    /// The unit simulated.
    pub unit: &'a Unit,
    /// The range study's seed (the conditions' draws and the sensor noise).
    pub seed: u64,
    /// The quadrant sampler (the networks' sector), its `rate_max` replaced by 1.
    pub quadrant: &'a Sampling,
    /// The disc sampler (the coupled estimator's sector), its `rate_max` replaced by 1.
    pub disc: &'a Sampling,
    /// The estimators read, labelled by their calibration.
    pub readers: LoopReaders<'a>,
}

/// The range study's closed-loop part ([`crate::kit::study::Study`]):
/// [`LoopSettings`] and [`Inputs`] in, [`RangeLoop`] out.
///
/// Settings are checked once, before anything runs (a full run simulates the closed
/// loop at every magnitude and condition: the range study runs it, `cargo xtask range`):
///
/// ```
/// use gyrowheel_studies::kit::study::Study;
/// use gyrowheel_studies::range_loop::{ClosedLoop, LoopSettings};
///
/// let d = LoopSettings::default();
/// assert!(ClosedLoop::check(d.clone()).is_ok());
/// let e = ClosedLoop::check(LoopSettings { magnitudes: vec![2.0], ..d }).unwrap_err();
/// assert_eq!(e.setting_field(), Some("closed_loop.magnitudes"));
/// ```
pub struct ClosedLoop;

impl crate::kit::study::Study for ClosedLoop {
    type Settings = LoopSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = RangeLoop;

    fn check(settings: LoopSettings) -> Result<Checked<LoopSettings>> {
        settings.check()
    }

    fn run(
        s: &Checked<LoopSettings>,
        i: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<RangeLoop> {
        measure(s, i.unit, i.seed, i.quadrant, i.disc, &i.readers, progress)
    }
}

fn measure(
    s: &LoopSettings,
    unit: &Unit,
    seed: u64,
    quadrant: &Sampling,
    disc: &Sampling,
    r: &LoopReaders<'_>,
    progress: &dyn Progress,
) -> Result<RangeLoop> {
    ensure_input!(
        !r.coupled.is_empty(),
        "coupled estimator",
        "the closed-loop part needs a coupled estimator (the exact inverse's start)"
    );
    let n = s.n_conditions;
    let nm = s.magnitudes.len();
    let sectors: Vec<(usize, &Sampling)> = [(0, quadrant), (1, disc)]
        .into_iter()
        .filter(|(sec, _)| *sec == 1 || !r.networks.is_empty())
        .collect();
    let mut jobs = Vec::new();
    for &(sec, dom) in &sectors {
        let dom = Sampling {
            rate_max: 1.0,
            ..dom.clone()
        };
        let conds = dom.draw(n, Stream::RangeLoopConditions.seed_at(seed, sec as u64));
        for ri in 0..nm {
            for mi in 0..2 {
                for (k, c) in conds.iter().enumerate() {
                    jobs.push(Job {
                        sector: sec,
                        ri,
                        mi,
                        k,
                        c: *c,
                        w: rates(c, mi, k, s.magnitudes[ri]),
                    });
                }
            }
        }
    }
    progress.start(
        "range: closed loop",
        (jobs.len() + sectors.len() * n) as u64,
    );
    // The ω = 0 run of each condition (the jobs of the first magnitude and mode hold
    // every condition once per sector).
    let guess = r.coupled[0].1;
    let zero_jobs: Vec<&Job> = jobs.iter().filter(|j| j.ri == 0 && j.mi == 0).collect();
    let zeros: Vec<[f64; 2]> = zero_jobs
        .par_iter()
        .map(|j| {
            let z = zero_share(s, unit, guess, j);
            progress.inc(1);
            z
        })
        .collect::<Result<_>>()?;
    let outs: Vec<Out> = jobs
        .par_iter()
        .map(|j| {
            let index = (((j.sector * nm + j.ri) * 2 + j.mi) * n + j.k) as u64;
            let zi = sectors
                .iter()
                .position(|&(sec, _)| sec == j.sector)
                .unwrap_or(0)
                * n
                + j.k;
            let o = run_job(s, unit, r, j, zeros[zi], seed, index);
            progress.inc(1);
            o
        })
        .collect::<Result<_>>()?;
    progress.finish();

    let modes = [RateMode::SingleAxis, RateMode::Both];
    let mut cells = Vec::new();
    let mut behaviour = Vec::new();
    let mut floor = Vec::new();
    for (ri, &rate) in s.magnitudes.iter().enumerate() {
        for (mi, mode) in modes.into_iter().enumerate() {
            let sel = |sec: usize| -> Vec<&Out> {
                jobs.iter()
                    .zip(&outs)
                    .filter(|(j, _)| j.sector == sec && j.ri == ri && j.mi == mi)
                    .map(|(_, o)| o)
                    .collect()
            };
            for &(sec, _) in &sectors {
                let os = sel(sec);
                let mut col = 0;
                let mut columns: Vec<(String, String, usize)> = Vec::new();
                if sec == 0 {
                    for (name, nets) in &r.networks {
                        columns.push(("networks".into(), name.to_string(), nets.len()));
                    }
                } else {
                    for (name, _) in &r.coupled {
                        columns.push(("coupled".into(), name.to_string(), 1));
                    }
                }
                columns.push(("exact-inverse".into(), "truth".into(), 1));
                for (est, cal, seeds) in columns {
                    for (ti, tname) in TELEMETRY.into_iter().enumerate() {
                        let stats: Vec<Stats> = (0..seeds)
                            .map(|sd| {
                                Stats::plain(
                                    &os.iter().map(|o| o.errs[col + sd][ti]).collect::<Vec<_>>(),
                                )
                            })
                            .collect();
                        let n = stats.first().map_or(0, |x| x.n).max(1) as f64;
                        let h = 1.96 / (2.0 * n).sqrt();
                        let (lo, hi) = crate::kit::stats::spread(&stats, |x| x.rms);
                        cells.push(LoopCell {
                            rms_interval: (lo * (1.0 - h), hi * (1.0 + h)),
                            sector: if sec == 0 { "quadrant" } else { "disc" }.into(),
                            estimator: est.clone(),
                            calibration: cal.clone(),
                            mode,
                            rate,
                            telemetry: tname.into(),
                            stats,
                        });
                    }
                    col += seeds;
                }
            }
            let all: Vec<&Out> = sectors.iter().flat_map(|&(sec, _)| sel(sec)).collect();
            let col = |f: &dyn Fn(&Out) -> f64| all.iter().map(|o| f(o)).collect::<Vec<f64>>();
            let mx = |f: &dyn Fn(&Out) -> f64| all.iter().map(|o| f(o)).fold(0.0, f64::max);
            let signed = col(&|o| o.share_signed);
            behaviour.push(LoopBehaviour {
                mode,
                rate,
                runs: all.len(),
                share: Stats::plain(&col(&|o| o.share)),
                share_mean_signed: signed.iter().sum::<f64>() / signed.len() as f64,
                share_increment: Stats::plain(&col(&|o| o.share_increment)),
                share_current: Stats::plain(&col(&|o| o.share_current)),
                share_gain: Stats::plain(&col(&|o| o.share_gain)),
                tilt_deviation_max: mx(&|o| o.tilt_dev),
                tilt_deviation_max_noisy: mx(&|o| o.tilt_dev_noisy),
                tilt_mean_max: mx(&|o| o.tilt_mean),
                peak_current: mx(&|o| o.peak),
                steady_mean_current_max: mx(&|o| o.steady_mean),
                runs_beyond_full_scale: all.iter().filter(|o| o.peak > s.adc_full_scale).count(),
                readings_beyond_full_scale_max: mx(&|o| o.beyond),
                settling: Stats::plain(&col(&|o| o.settling)),
            });
            let d = sel(1);
            let sigma =
                CurrentFloor::new(&s.sensors, s.average_periods * s.steps_per_period).sigma_mean;
            let m2 = d.iter().map(|o| o.jinv2).sum::<f64>() / d.len() as f64;
            floor.push((mode, rate, sigma * (m2 / 2.0).sqrt()));
        }
    }
    let mut share_order = Vec::new();
    for mode in modes {
        for w in s.magnitudes.windows(2) {
            let rms = |r: f64| {
                behaviour
                    .iter()
                    .find(|b| b.mode == mode && b.rate == r)
                    .map_or(f64::NAN, |b| b.share.rms)
            };
            let inc = |r: f64| {
                behaviour
                    .iter()
                    .find(|b| b.mode == mode && b.rate == r)
                    .map_or(f64::NAN, |b| b.share_increment.rms)
            };
            let l = (w[1] / w[0]).ln();
            share_order.push(ShareOrder {
                mode,
                from: w[0],
                to: w[1],
                share: (rms(w[1]) / rms(w[0])).ln() / l,
                increment: (inc(w[1]) / inc(w[0])).ln() / l,
            });
        }
    }
    Ok(RangeLoop {
        settings: s.clone(),
        n_conditions: n,
        sigma_mean: CurrentFloor::new(&s.sensors, s.average_periods * s.steps_per_period)
            .sigma_mean,
        cells,
        behaviour,
        share_order,
        floor,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loop_settings_are_checked_and_errors_name_the_parameter() {
        assert!(LoopSettings::default().check().is_ok());
        let d = LoopSettings::default;
        for (bad, field) in [
            (
                LoopSettings {
                    magnitudes: vec![],
                    ..d()
                },
                "closed_loop.magnitudes",
            ),
            (
                LoopSettings {
                    magnitudes: vec![0.1, f64::NAN],
                    ..d()
                },
                "closed_loop.magnitudes",
            ),
            (
                LoopSettings {
                    n_conditions: 1,
                    ..d()
                },
                "closed_loop.n_conditions",
            ),
            (
                LoopSettings {
                    steps_per_period: 8,
                    ..d()
                },
                "closed_loop.steps_per_period",
            ),
            (
                LoopSettings {
                    average_periods: 1,
                    ..d()
                },
                "closed_loop.average_periods",
            ),
            (
                LoopSettings {
                    adc_full_scale: 0.0,
                    ..d()
                },
                "closed_loop.adc_full_scale",
            ),
            (
                LoopSettings {
                    sensors: SensorModel {
                        current_noise: -1.0,
                        ..crate::kit::telemetry::preset()
                    },
                    ..d()
                },
                "sensors.current_noise",
            ),
        ] {
            let msg = bad.check().unwrap_err().to_string();
            assert!(msg.contains(field), "{field}: {msg}");
        }
    }

    #[test]
    fn single_axis_and_both_rates_have_the_magnitude() {
        let c = Sample {
            phi: 0.0,
            lambda: 0.0,
            phi_x: 0.0,
            phi_y: 0.0,
            omega_s: 150.0,
            w_x: -0.3,
            w_y: 0.7,
        };
        assert_eq!(rates(&c, 0, 0, 0.2), [-0.2, 0.0]);
        assert_eq!(rates(&c, 0, 1, 0.2), [0.0, 0.2]);
        let w = rates(&c, 1, 0, 0.2);
        assert!((w[0].hypot(w[1]) - 0.2).abs() < 1e-15, "{w:?}");
    }
}
