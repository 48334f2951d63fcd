//! The campaign planner (beyond the paper; docs/plan.md): which grid, table rates,
//! dwell and settling time a lab needs for a target accuracy, what it costs in table
//! time, and the predicted worst rate error with its parts.
//!
//! **Table time** (docs/grid.md): T = conditions × (T_c + tests × (T_s + T_a)), with
//! tests = 2 × rates for the paper's networks (x_c and y_c on the table) and 3 × rates
//! for the coupled estimator (x_c, y_c and the 45° diagonal).
//!
//! **Predicted worst error**: √(interpolation² + noise² + systematic²), the three parts
//! below (they peak at different conditions), with the systematic part the sum of its
//! scale, tilt and yaw parts (each proportional to the rate, all peaking at the largest
//! rate); the plain sum of the three is printed beside it as the bound if all peaked
//! together.
//!
//! Every part is computed from the model of the unit, by the same
//! steady campaign (model.md §6) the lab would run, calibrated by a *surrogate* of the
//! estimator that is linear in the data:
//!
//! * for the paper's networks, the reference surface of the same campaign
//!   ([`gyrowheel_gaann::Reference`], docs/gaann.md): a deterministic smooth model that
//!   errs off the grid by as much as the networks do and that the kept networks track
//!   to 1–8e-7 rad/s; its error is evaluated through Eq. (28) at random single-axis
//!   conditions in the trained quadrant;
//! * for the coupled estimator, its own calibration (per-condition second-order fits
//!   and the Chebyshev surfaces, docs/coupled.md), evaluated with both rates at once
//!   over the disc.
//!
//! The parts:
//! * *interpolation*: the surrogate of the noise-free campaign against the truth, the
//!   worst error over the evaluation conditions (grid density);
//! * *noise*: the test-mean current noise σ_i (from a density d in A/√Hz, one-sided:
//!   σ_i = d/√(2 T_a), or from a current channel over the whole spin periods of T_a,
//!   docs/noise.md §2) enters each test's mean; through the fit of Eq. (20) (or the
//!   coupled per-condition fit) over the table rates it becomes errors of k and δ
//!   (se(k) = kσ_i k/√Σω², se(δ) = kσ_i √(1/n + δ²/Σω²) at evenly spaced rates),
//!   through Eq. (28) a rate error, and through the surrogate's smoothing over the
//!   conditions its worst value. The chain is linear in σ_i, so it is measured once
//!   per grid by `draws` seeded draws of σ_ref on the noise-free tests (the mean over
//!   draws of the worst difference to the noise-free surrogate, per ampere) and
//!   scaled. A table-rate ripple of amplitude a at f adds a rate error per test mean of
//!   RMS a √(1 − cos x)/x, x = 2π f T_a (crate `gyrowheel_ratetable::lab`), taken as a
//!   current noise of that over the mean |k|;
//! * *systematic*: the same campaign with one table error at a time (crate
//!   `gyrowheel_ratetable::lab`): the rate scale error s (≈ s·ω_max: k and δ absorb
//!   it), the axis tilted by ε toward the spin axis on both mounts (the spin-axis
//!   component εω reads as a false transverse rate ≈ φ ε ω, absorbed into k: ≈
//!   φ_max ε ω_max) and the mount's yaw γ (a rate γω on the other axis, read through
//!   the cross-coupling); each part is the worst change of the surrogate's error.
//!
//! Randomness: the evaluation conditions from [`Sampling::draw`](crate::kit::sampling::Sampling::draw) with `seed`, the noise
//! draws from ChaCha12 streams [`Stream::PlanNoiseDraws`](crate::kit::seeds::Stream) (noise draw d).
//! Campaigns run in parallel, collected in order: a seed fixes every number.
use crate::error::{ensure_setting, Context as _, Result, StudyError};
use crate::kit::progress::Progress;
use crate::kit::seeds::Stream;
use crate::kit::study::{Checked, Study};
pub use crate::kit::truth::{truth, EstimatorKind, Truth};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::{PaperEstimator, RateEstimator, Telemetry};
use gyrowheel_gaann::{Reference, TrainSettings};
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::grid::{paper_tilts_deg, sector, PAPER_SPIN_RATES};
use gyrowheel_ratetable::lab::{CurrentChannel, CurrentNoise, LabErrors, Misalignment, Ripple};
use gyrowheel_ratetable::{
    fit_raw, run_campaign, Axis, CampaignSettings, Grid, GridPoint, RawData, RawRow, Silent,
    TableRates,
};
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The current noise of the lab's channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum NoiseSpec {
    /// One-sided white-noise density d, A/√Hz: σ_i = d/√(2 T_a).
    Density(f64),
    /// The noise study's channel (1 mA RMS, 12-bit over ±2 A, 512 samples per spin
    /// period; ≈ 13 µA/√Hz).
    Preset,
    /// A channel read per sample.
    Channel(CurrentChannel),
}

/// The rate table's specifications.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TableSpec {
    /// Rate scale error s (relative, magnitude).
    pub scale: f64,
    /// Axis alignment: the table axis within ε of the mount's nominal axis toward the
    /// spin axis, rad.
    pub tilt: f64,
    /// Mount yaw about the spin axis, rad.
    pub yaw: f64,
    /// Rate ripple.
    pub ripple: Ripple,
    /// Largest rate the table holds, rad/s.
    pub max_rate: f64,
    /// The table's own settling time after a rate change, s.
    pub settle: f64,
    /// Time to change condition (re-tilt, re-spin), s.
    pub change: f64,
}

impl Default for TableSpec {
    fn default() -> Self {
        TableSpec {
            scale: 0.0,
            tilt: 0.0,
            yaw: 0.0,
            ripple: Ripple::default(),
            max_rate: 0.05,
            settle: 10.0,
            change: 60.0,
        }
    }
}

/// What the planner searches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Search {
    /// Candidate grids (`paper`, `sector:N`, `disc`, `disc:N`); empty: the
    /// estimator's defaults (paper, sector:6, sector:8, sector:12 for the networks;
    /// disc:8, disc:12, disc for the coupled estimator).
    pub grids: Vec<String>,
    /// Candidate dwells (averaging time per test), s, ascending.
    pub dwells: Vec<f64>,
    /// The rate range the estimator must read, rad/s (the evaluation's ±range).
    pub rate_max: f64,
    /// Table rates per axis (evenly spaced over ± min(rate_max, table max)).
    pub rate_count: usize,
    /// Random evaluation conditions.
    pub conditions: usize,
    /// Noise draws per grid.
    pub draws: usize,
    /// Seed of the evaluation conditions and the noise draws.
    pub seed: u64,
}

impl Default for Search {
    fn default() -> Self {
        Search {
            grids: Vec::new(),
            dwells: vec![1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0],
            rate_max: 0.05,
            rate_count: 11,
            conditions: 250,
            draws: 4,
            seed: 2017,
        }
    }
}

/// The planner's settings (`assets/plan.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanSettings {
    /// The current noise.
    pub noise: NoiseSpec,
    /// The table's specifications.
    #[serde(default)]
    pub table: TableSpec,
    /// Target worst rate error, rad/s.
    pub target: f64,
    /// Which estimator.
    pub estimator: EstimatorKind,
    /// What the planner searches (the grids and the dwells).
    #[serde(default)]
    pub search: Search,
}

/// A candidate grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanGrid {
    /// The paper's 287 conditions.
    Paper,
    /// The paper's magnitudes and spin rates, N + 1 directions over 0 … 90°.
    Sector(usize),
    /// The paper's magnitudes and spin rates, N directions over the full circle
    /// (N = 16: the disc grid).
    Disc(usize),
}

impl PlanGrid {
    /// Parses `paper`, `sector:N`, `disc`, `disc:N`.
    pub fn parse(s: &str) -> Result<PlanGrid> {
        let num = |t: &str| -> Result<usize> {
            t.parse::<usize>().map_err(|_| {
                StudyError::setting("grid", format!("grid `{s}`: `{t}` is not a whole number"))
            })
        };
        match s.split_once(':') {
            None if s == "paper" => Ok(PlanGrid::Paper),
            None if s == "disc" => Ok(PlanGrid::Disc(16)),
            Some(("sector", n)) => {
                let n = num(n)?;
                ensure_setting!(
                    (2..=24).contains(&n),
                    "grid",
                    "grid `{s}`: sector:N needs N in 2 ..= 24"
                );
                Ok(PlanGrid::Sector(n))
            }
            Some(("disc", n)) => {
                let n = num(n)?;
                ensure_setting!(
                    (4..=16).contains(&n) && n % 4 == 0,
                    "grid",
                    "grid `{s}`: disc:N needs N in 4, 8, 12, 16 (directions over the circle)"
                );
                Ok(PlanGrid::Disc(n))
            }
            _ => Err(StudyError::setting(
                "grid",
                format!("grid `{s}`: expected paper, sector:N, disc or disc:N"),
            )),
        }
    }

    /// The name as parsed.
    pub fn name(&self) -> String {
        match self {
            PlanGrid::Paper => "paper".into(),
            PlanGrid::Sector(n) => format!("sector:{n}"),
            PlanGrid::Disc(16) => "disc".into(),
            PlanGrid::Disc(n) => format!("disc:{n}"),
        }
    }

    /// The conditions.
    pub fn grid(&self) -> Grid {
        match self {
            PlanGrid::Paper => Grid::Paper,
            PlanGrid::Sector(n) => sector(*n),
            PlanGrid::Disc(16) => Grid::Disc,
            PlanGrid::Disc(n) => {
                let mut tilts = vec![(0.0, 0.0)];
                for &phi in paper_tilts_deg().iter().skip(1) {
                    let p = phi.to_radians();
                    for k in 0..*n {
                        let l = std::f64::consts::TAU * k as f64 / *n as f64;
                        let (c, s) = match (4 * k) % n {
                            0 => match 4 * k / n {
                                0 => (1.0, 0.0),
                                1 => (0.0, 1.0),
                                2 => (-1.0, 0.0),
                                _ => (0.0, -1.0),
                            },
                            _ => (l.cos(), l.sin()),
                        };
                        tilts.push((p * c, p * s));
                    }
                }
                Grid::Points(
                    tilts
                        .iter()
                        .flat_map(|&(phi_x, phi_y)| {
                            PAPER_SPIN_RATES.iter().map(move |&omega_s| GridPoint {
                                phi_x,
                                phi_y,
                                omega_s,
                            })
                        })
                        .collect(),
                )
            }
        }
    }

    /// The coupled surfaces this grid resolves: total degree in (φx, φy) below half
    /// the number of directions (docs/coupled.md), degree 3 in ωs.
    pub fn surfaces(&self) -> SurfaceSettings {
        let dirs = match self {
            PlanGrid::Disc(n) => *n,
            _ => 16,
        };
        SurfaceSettings {
            deg_xy: (dirs / 2 - 1).min(7),
            deg_z: 3,
            kappa_scaling: true,
        }
    }
}

/// The predicted worst error of a plan and its parts, rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Predicted {
    /// The interpolation part: the estimator's error between the grid's conditions, rad/s.
    pub interpolation: f64,
    /// The current-noise part at the candidate's dwell, rad/s.
    pub noise: f64,
    /// The part from the table's rate scale error s, rad/s.
    pub scale: f64,
    /// The part from the table axis's alignment error ε, rad/s.
    pub tilt: f64,
    /// The part from the mount's yaw about the spin axis, rad/s.
    pub yaw: f64,
    /// scale + tilt + yaw: each is proportional to the rate and peaks at the largest
    /// rate, so a table within its specifications can have them add.
    pub systematic: f64,
    /// The predicted worst error: √(interpolation² + noise² + systematic²) (the three
    /// peak at different conditions).
    pub total: f64,
    /// The bound if every part peaked at the same condition with the same sign: their
    /// sum.
    pub bound: f64,
}

/// One grid's assessment: everything that does not depend on the dwell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridAssessment {
    /// The grid's name.
    pub grid: String,
    /// The number of conditions of the grid.
    pub conditions: usize,
    /// Table tests at each condition (rates × axes).
    pub tests_per_condition: usize,
    /// The table rates, rad/s.
    pub rates: Vec<f64>,
    /// The interpolation part of the worst error, rad/s.
    pub interpolation: f64,
    /// Worst noise error per ampere of test-mean current noise, (rad/s)/A.
    pub noise_per_amp: f64,
    /// Mean |k| over the grid, (rad/s)/A.
    pub k_mean: f64,
    /// The scale-error part of the worst error, rad/s.
    pub scale: f64,
    /// The alignment (tilt) part of the worst error, rad/s.
    pub tilt: f64,
    /// The yaw part of the worst error, rad/s.
    pub yaw: f64,
}

/// One candidate plan: a grid and a dwell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// The grid's name.
    pub grid: String,
    /// The number of conditions of the grid.
    pub conditions: usize,
    /// Table tests at each condition.
    pub tests_per_condition: usize,
    /// Averaging time per test, s.
    pub dwell: f64,
    /// Settling time per test, s.
    pub settle: f64,
    /// Time per condition change, s.
    pub change: f64,
    /// Test-mean current noise σ_i at the lowest spin rate, A.
    pub sigma_current: f64,
    /// Table time, h.
    pub hours: f64,
    /// The predicted worst error and its parts.
    pub predicted: Predicted,
    /// Whether the predicted worst error is within the target.
    pub meets_target: bool,
}

/// The planner's answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// Which estimator the plan calibrates.
    pub estimator: EstimatorKind,
    /// Target worst rate error, rad/s.
    pub target: f64,
    /// Every grid searched, assessed.
    pub grids: Vec<GridAssessment>,
    /// Every grid × dwell, grid-major.
    pub candidates: Vec<Candidate>,
    /// The cheapest candidate that meets the target; if none does, the most accurate.
    pub recommended: usize,
    /// Whether the recommended candidate meets the target.
    pub target_met: bool,
}

impl Plan {
    /// The recommended candidate.
    pub fn best(&self) -> &Candidate {
        &self.candidates[self.recommended]
    }
}

fn finite_nonneg(name: &str, v: f64) -> Result<()> {
    ensure_setting!(
        v.is_finite() && v >= 0.0,
        name,
        "`{name}` = {v}: must be a finite value ≥ 0"
    );
    Ok(())
}

impl PlanSettings {
    /// Checks every value once, naming the parameter: the settings [`Planner::run`]
    /// takes.
    pub fn check(self) -> Result<Checked<PlanSettings>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    fn validate(&self) -> Result<()> {
        match self.noise {
            NoiseSpec::Density(d) => {
                finite_nonneg("noise: Density", d)?;
                ensure_setting!(
                    d < 1.0,
                    "noise",
                    "`noise: Density({d})` A/√Hz is above 1: is it in mA or µA by mistake?"
                );
            }
            NoiseSpec::Preset => {}
            NoiseSpec::Channel(c) => {
                finite_nonneg("noise.noise", c.noise)?;
                finite_nonneg("noise.resolution", c.resolution)?;
                ensure_setting!(
                    (1..=1 << 20).contains(&c.samples_per_period),
                    "noise.samples_per_period",
                    "`noise.samples_per_period` = {}: must be in 1 ..= {}",
                    c.samples_per_period,
                    1 << 20
                );
            }
        }
        let t = &self.table;
        ensure_setting!(
            t.scale.is_finite() && t.scale.abs() < 0.1,
            "table.scale",
            "`table.scale` = {}: must be a relative error below 0.1 in magnitude",
            t.scale
        );
        for (n, v) in [("table.tilt", t.tilt), ("table.yaw", t.yaw)] {
            ensure_setting!(
                v.is_finite() && v.abs() <= 0.1,
                format!("{n}"), "`{n}` = {v} rad: must be finite and at most 0.1 rad (is it in degrees by mistake?)"
            );
        }
        finite_nonneg("table.ripple.amplitude", t.ripple.amplitude)?;
        finite_nonneg("table.ripple.frequency", t.ripple.frequency)?;
        ensure_setting!(
            t.ripple.amplitude == 0.0 || t.ripple.frequency > 0.0,
            "table.ripple.frequency",
            "`table.ripple.frequency` must be > 0 Hz with a ripple"
        );
        ensure_setting!(
            t.max_rate.is_finite() && t.max_rate > 0.0 && t.max_rate <= 10.0,
            "table.max_rate",
            "`table.max_rate` = {}: must be in (0, 10] rad/s (is it in degrees by mistake?)",
            t.max_rate
        );
        finite_nonneg("table.settle", t.settle)?;
        finite_nonneg("table.change", t.change)?;
        ensure_setting!(
            self.target.is_finite() && self.target > 0.0 && self.target < 1.0,
            "target",
            "`target` = {}: must be a worst rate error in (0, 1) rad/s",
            self.target
        );
        let s = &self.search;
        for g in &s.grids {
            let pg = PlanGrid::parse(g).context("`search.grids`")?;
            let coupled = matches!(pg, PlanGrid::Disc(_));
            ensure_setting!(
                coupled == (self.estimator == EstimatorKind::Coupled),
                "search.grids", "`search.grids`: grid `{g}` does not suit the {:?} estimator (paper, sector:N for the networks; disc, disc:N for the coupled one)",
                self.estimator
            );
        }
        ensure_setting!(
            !s.dwells.is_empty(),
            "search.dwells",
            "`search.dwells` is empty"
        );
        for (i, d) in s.dwells.iter().enumerate() {
            ensure_setting!(
                d.is_finite() && *d > 0.0 && *d <= 86_400.0,
                format!("search.dwells[{i}]"),
                "`search.dwells[{i}]` = {d}: must be in (0, 86400] s"
            );
            ensure_setting!(
                i == 0 || *d > s.dwells[i - 1],
                "search.dwells",
                "`search.dwells` must be ascending"
            );
        }
        ensure_setting!(
            s.rate_max.is_finite() && s.rate_max > 0.0 && s.rate_max <= 10.0,
            "search.rate_max",
            "`search.rate_max` = {}: must be in (0, 10] rad/s",
            s.rate_max
        );
        ensure_setting!(
            (3..=101).contains(&s.rate_count),
            "search.rate_count",
            "`search.rate_count` = {}: must be in 3 ..= 101",
            s.rate_count
        );
        ensure_setting!(
            (1..=100_000).contains(&s.conditions),
            "search.conditions",
            "`search.conditions` = {}: must be in 1 ..= 100000",
            s.conditions
        );
        ensure_setting!(
            (1..=1000).contains(&s.draws),
            "search.draws",
            "`search.draws` = {}: must be in 1 ..= 1000",
            s.draws
        );
        Ok(())
    }

    /// The candidate grids.
    pub fn grids(&self) -> Result<Vec<PlanGrid>> {
        if self.search.grids.is_empty() {
            return Ok(match self.estimator {
                EstimatorKind::Paper => vec![
                    PlanGrid::Paper,
                    PlanGrid::Sector(6),
                    PlanGrid::Sector(8),
                    PlanGrid::Sector(12),
                ],
                EstimatorKind::Coupled => {
                    vec![PlanGrid::Disc(8), PlanGrid::Disc(12), PlanGrid::Disc(16)]
                }
            });
        }
        self.search
            .grids
            .iter()
            .map(|g| PlanGrid::parse(g))
            .collect()
    }

    /// The table rates: `rate_count` evenly over ± min(rate_max, table max).
    pub fn table_rates(&self) -> TableRates {
        TableRates::Even {
            count: self.search.rate_count,
            max: self.search.rate_max.min(self.table.max_rate),
        }
    }

    /// The test-mean current noise at dwell `t` and spin rate `omega_s`, A.
    pub fn sigma_current(&self, t: f64, omega_s: f64) -> f64 {
        match self.noise {
            NoiseSpec::Density(d) => d / (2.0 * t).sqrt(),
            NoiseSpec::Preset => CurrentChannel::PRESET
                .mean_sigma(t, omega_s)
                .unwrap_or(f64::INFINITY),
            NoiseSpec::Channel(c) => c.mean_sigma(t, omega_s).unwrap_or(f64::INFINITY),
        }
    }

    /// RMS of a test mean's ripple error at dwell `t`, rad/s: a √(1 − cos x)/x.
    pub fn ripple_sigma(&self, t: f64) -> f64 {
        let r = self.table.ripple;
        if r.amplitude == 0.0 {
            return 0.0;
        }
        let x = std::f64::consts::TAU * r.frequency * t;
        r.amplitude * (1.0 - x.cos()).max(0.0).sqrt() / x
    }

    /// Settling time per test: the table's own, at least 24 spin periods at the
    /// lowest spin rate (the rebalance loop's transient, docs/noise.md §3).
    pub fn settle(&self, unit: &Unit) -> f64 {
        self.table
            .settle
            .max(24.0 * std::f64::consts::TAU / unit.envelope.spin_min)
    }

    /// The lab errors of a campaign run to this plan at dwell `t` (every table error
    /// at its specified magnitude, positive).
    pub fn lab_errors(&self, unit: &Unit, t: f64) -> LabErrors {
        LabErrors {
            noise: match self.noise {
                NoiseSpec::Density(d) => CurrentNoise::Sigma(d / (2.0 * t).sqrt()),
                NoiseSpec::Preset => CurrentNoise::Preset,
                NoiseSpec::Channel(c) => CurrentNoise::Channel(c),
            },
            dwell: t,
            settle: self.settle(unit),
            change: self.table.change,
            scale: self.table.scale,
            ripple: self.table.ripple,
            misalignment: Misalignment {
                x: self.table.tilt,
                y: self.table.tilt,
                z: self.table.yaw,
            },
            drift: Default::default(),
            ..LabErrors::default()
        }
    }
}

/// A calibrated estimator's error at each run of `truth` (the component the run
/// reads: ω_cx on x runs, ω_cy on y runs; both for the coupled estimator, in order).
fn errors(truth: &Truth, est: &dyn Fn(&[f64; 7]) -> (f64, f64)) -> Vec<f64> {
    let mut out = Vec::with_capacity(truth.runs.len() * 2);
    for (i, r) in truth.runs.iter().enumerate() {
        let (ex, ey) = est(r);
        match truth.estimator {
            EstimatorKind::Paper => out.push(if i % 2 == 0 { ex - r[3] } else { ey - r[4] }),
            EstimatorKind::Coupled => {
                out.push(ex - r[3]);
                out.push(ey - r[4]);
            }
        }
    }
    out
}

fn telemetry(r: &[f64; 7]) -> Telemetry {
    Telemetry {
        phi_x: r[0],
        phi_y: r[1],
        omega_s: r[2],
        i_x: r[5],
        i_y: r[6],
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// The surrogate calibration of a campaign's tests and its errors at `truth`
/// (module documentation): the reference surface through Eq. (28) for the networks,
/// the coupled calibration itself for the coupled estimator.
fn surrogate_errors(rows: &[RawRow], grid: PlanGrid, truth: &Truth) -> Result<Vec<f64>> {
    match truth.estimator {
        EstimatorKind::Paper => {
            let fits = fit_raw(rows).map_err(|e| StudyError::solve("plan: fit", e))?;
            let data = crate::kit::recipe::campaign_data(&fits, "plan");
            let all: Vec<usize> = (0..data.n_rows()).collect();
            let basis = gyrowheel_gaann::reference::reference_basis(&data);
            let r = Reference::fit(&data, &all, basis).ok_or_else(|| {
                StudyError::setting(
                    "grid",
                    "plan: the reference surface is not determined by this grid",
                )
            })?;
            Ok(errors(truth, &|t| {
                let p = r.predict([t[0], t[1], t[2]]);
                (-p[3] * t[6] - p[0], p[2] * t[5] - p[1])
            }))
        }
        EstimatorKind::Coupled => {
            let est = coupled_estimator(rows, grid)?;
            Ok(errors(truth, &|t| {
                let e = est.estimate(&telemetry(t));
                (e.omega_cx, e.omega_cy)
            }))
        }
    }
}

fn raw_data(rows: &[RawRow], label: &str) -> RawData {
    RawData {
        path: PathBuf::from(label),
        lines: (0..rows.len() as u64).map(|l| l + 2).collect(),
        rows: rows.to_vec(),
    }
}

fn coupled_estimator(rows: &[RawRow], grid: PlanGrid) -> Result<Box<CoupledEstimator>> {
    let label = format!("plan-{}", grid.name());
    let (model, _) =
        gyrowheel_ratetable::coupled::calibrate(&raw_data(rows, &label), &grid.surfaces(), &label)?;
    Ok(model.compile(std::path::Path::new(&label))?)
}

fn campaign_settings(s: &PlanSettings, lab: LabErrors, seed: u64) -> CampaignSettings {
    CampaignSettings {
        rates: s.table_rates(),
        axes: match s.estimator {
            EstimatorKind::Paper => vec![Axis::X, Axis::Y],
            EstimatorKind::Coupled => vec![Axis::X, Axis::Y, Axis::XY],
        },
        seed,
        lab,
        ..CampaignSettings::default()
    }
}

/// The dwell-independent parts of one grid (module documentation).
pub fn assess_grid(
    unit: &Unit,
    s: &PlanSettings,
    grid: PlanGrid,
    truth: &Truth,
) -> Result<GridAssessment> {
    let g = grid.grid();
    let ctx = || format!("plan: grid {}", grid.name());
    let clean = run_campaign(
        unit,
        &g,
        &campaign_settings(s, LabErrors::default(), 0),
        &Silent,
    )
    .with_context(ctx)?;
    let e0 = surrogate_errors(&clean.raw, grid, truth).with_context(ctx)?;
    let interpolation = max_abs(&e0);
    // Noise: linear in σ, measured at σ_ref.
    const SIGMA_REF: f64 = 1e-6;
    let normal = Normal::new(0.0, 1.0).expect("unit normal");
    let mut noise = 0.0;
    for d in 0..s.search.draws {
        let mut rng =
            ChaCha12Rng::seed_from_u64(Stream::PlanNoiseDraws.seed_at(s.search.seed, d as u64));
        let mut rows = clean.raw.clone();
        for r in rows.iter_mut() {
            r.i_x += SIGMA_REF * normal.sample(&mut rng);
            r.i_y += SIGMA_REF * normal.sample(&mut rng);
        }
        let e = surrogate_errors(&rows, grid, truth).with_context(ctx)?;
        let worst = e
            .iter()
            .zip(&e0)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        noise += worst / s.search.draws as f64;
    }
    let systematic = |lab: LabErrors| -> Result<f64> {
        if lab.is_off() {
            return Ok(0.0);
        }
        let c = run_campaign(unit, &g, &campaign_settings(s, lab, 0), &Silent).with_context(ctx)?;
        let e = surrogate_errors(&c.raw, grid, truth).with_context(ctx)?;
        Ok(e.iter()
            .zip(&e0)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs())))
    };
    let t = &s.table;
    let scale = systematic(LabErrors {
        scale: t.scale.abs(),
        ..LabErrors::default()
    })?;
    let tilt = systematic(LabErrors {
        misalignment: Misalignment {
            x: t.tilt.abs(),
            y: t.tilt.abs(),
            z: 0.0,
        },
        ..LabErrors::default()
    })?;
    let yaw = systematic(LabErrors {
        misalignment: Misalignment {
            x: 0.0,
            y: 0.0,
            z: t.yaw.abs(),
        },
        ..LabErrors::default()
    })?;
    let k_mean = clean
        .fits
        .iter()
        .map(|f| 0.5 * (f.k_tx.abs() + f.k_ty.abs()))
        .sum::<f64>()
        / clean.fits.len() as f64;
    let rates = s.table_rates().values();
    Ok(GridAssessment {
        grid: grid.name(),
        conditions: clean.points.len(),
        tests_per_condition: clean.raw.len() / clean.points.len(),
        rates,
        interpolation,
        noise_per_amp: noise / SIGMA_REF,
        k_mean,
        scale,
        tilt,
        yaw,
    })
}

/// One grid at one dwell.
pub fn candidate(unit: &Unit, s: &PlanSettings, a: &GridAssessment, dwell: f64) -> Candidate {
    let settle = s.settle(unit);
    let sigma = s.sigma_current(dwell, unit.envelope.spin_min);
    let ripple = s.ripple_sigma(dwell) / a.k_mean;
    let noise = a.noise_per_amp * (sigma * sigma + ripple * ripple).sqrt();
    let systematic = a.scale + a.tilt + a.yaw;
    let total = (a.interpolation.powi(2) + noise.powi(2) + systematic.powi(2)).sqrt();
    let bound = a.interpolation + noise + systematic;
    let hours = a.conditions as f64
        * (s.table.change + a.tests_per_condition as f64 * (settle + dwell))
        / 3600.0;
    Candidate {
        grid: a.grid.clone(),
        conditions: a.conditions,
        tests_per_condition: a.tests_per_condition,
        dwell,
        settle,
        change: s.table.change,
        sigma_current: sigma,
        hours,
        predicted: Predicted {
            interpolation: a.interpolation,
            noise,
            scale: a.scale,
            tilt: a.tilt,
            yaw: a.yaw,
            systematic,
            total,
            bound,
        },
        meets_target: total <= s.target,
    }
}

/// What the planner reads beyond its settings.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// The unit (its design values, or a measured unit); the planner calibrates its
    /// own estimators (no estimator is read).
    pub unit: &'a Unit,
}

/// The campaign planner: [`PlanSettings`] → [`Checked`] → [`Planner::run`] → [`Plan`].
/// Every candidate grid assessed, every dwell tried; the recommendation is the
/// cheapest in table time that meets the target, else the most accurate.
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::kit::study::Study;
/// use gyrowheel_studies::plan::{EstimatorKind, Inputs, NoiseSpec, PlanSettings, Planner, Search};
///
/// // The coupled estimator on a coarse disc grid, two dwells, few conditions.
/// let s = PlanSettings {
///     noise: NoiseSpec::Density(4e-5),
///     table: Default::default(),
///     target: 2e-6,
///     estimator: EstimatorKind::Coupled,
///     search: Search {
///         grids: vec!["disc:8".into()],
///         dwells: vec![10.0, 60.0],
///         conditions: 10,
///         draws: 1,
///         ..Search::default()
///     },
/// };
/// let unit = Unit::design();
/// let p = Planner::run(&Planner::check(s).unwrap(), &Inputs { unit: &unit }, &gyrowheel_studies::Silent).unwrap();
/// assert_eq!(p.candidates.len(), 2);
/// ```
pub struct Planner;

impl Study for Planner {
    type Settings = PlanSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = Plan;

    fn check(settings: PlanSettings) -> Result<Checked<PlanSettings>> {
        settings.check()
    }

    /// Plans the campaign (no progress is reported).
    fn run(
        s: &Checked<PlanSettings>,
        inputs: &Inputs<'_>,
        _progress: &dyn Progress,
    ) -> Result<Plan> {
        plan(inputs.unit, s)
    }
}

fn plan(unit: &Unit, s: &PlanSettings) -> Result<Plan> {
    let grids = s.grids()?;
    let t = truth(
        unit,
        s.estimator,
        s.search.conditions,
        s.search.rate_max,
        s.search.seed,
    )?;
    let mut assessed = Vec::new();
    let mut candidates = Vec::new();
    for g in grids {
        let a = assess_grid(unit, s, g, &t)?;
        for &d in &s.search.dwells {
            candidates.push(candidate(unit, s, &a, d));
        }
        assessed.push(a);
    }
    let cheapest = candidates
        .iter()
        .enumerate()
        .filter(|(_, c)| c.meets_target)
        .min_by(|a, b| a.1.hours.total_cmp(&b.1.hours))
        .map(|(i, _)| i);
    let (recommended, target_met) = match cheapest {
        Some(i) => (i, true),
        None => (
            candidates
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.predicted.total.total_cmp(&b.1.predicted.total))
                .map(|(i, _)| i)
                .unwrap_or(0),
            false,
        ),
    };
    Ok(Plan {
        estimator: s.estimator,
        target: s.target,
        grids: assessed,
        candidates,
        recommended,
        target_met,
    })
}

/// One simulated run of a planned campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckRun {
    /// The grid's name.
    pub grid: String,
    /// Averaging time per test, s.
    pub dwell: f64,
    /// The run's seed (the campaign's noise).
    pub seed: u64,
    /// The predicted worst error of the candidate, rad/s.
    pub predicted: f64,
    /// True worst error of the calibrated estimator at the evaluation conditions.
    pub achieved: f64,
    /// achieved / predicted.
    pub ratio: f64,
}

/// Simulates candidate `c` of a plan with the lab errors of the settings (every
/// table error at its specified magnitude; the current noise of `c.dwell`) at `seed`,
/// calibrates the real estimator (the networks trained with `train`, or the coupled
/// calibration) and measures its true worst error at `truth`.
pub fn check_candidate(
    unit: &Unit,
    s: &PlanSettings,
    c: &Candidate,
    truth: &Truth,
    train: &TrainSettings,
    seed: u64,
) -> Result<CheckRun> {
    let grid = PlanGrid::parse(&c.grid)?;
    let ctx = || {
        format!(
            "plan check: grid {}, dwell {} s, seed {seed}",
            c.grid, c.dwell
        )
    };
    let lab = s.lab_errors(unit, c.dwell);
    let camp = run_campaign(
        unit,
        &grid.grid(),
        &campaign_settings(s, lab, seed),
        &Silent,
    )
    .with_context(ctx)?;
    let e = match s.estimator {
        EstimatorKind::Paper => {
            let data = crate::kit::recipe::campaign_data(&camp.fits, "plan check");
            let model = gyrowheel_gaann::train_paper_model(&data, &train.check()?, seed, &Silent)
                .with_context(ctx)?;
            let est = PaperEstimator::from_model(&model).with_context(ctx)?;
            errors(truth, &|t| {
                let r = est.estimate(&telemetry(t));
                (r.omega_cx, r.omega_cy)
            })
        }
        EstimatorKind::Coupled => {
            let est = coupled_estimator(&camp.raw, grid).with_context(ctx)?;
            errors(truth, &|t| {
                let r = est.estimate(&telemetry(t));
                (r.omega_cx, r.omega_cy)
            })
        }
    };
    let achieved = max_abs(&e);
    Ok(CheckRun {
        grid: c.grid.clone(),
        dwell: c.dwell,
        seed,
        predicted: c.predicted.total,
        achieved,
        ratio: achieved / c.predicted.total,
    })
}

fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

/// The plan as markdown: the recommendation, then every grid at every dwell (the
/// planner's own table, accuracy against table hours).
pub fn markdown(p: &Plan) -> String {
    use std::fmt::Write as _;
    let b = p.best();
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# Campaign plan ({} estimator, target {} rad/s)\n",
        match p.estimator {
            EstimatorKind::Paper => "paper networks",
            EstimatorKind::Coupled => "coupled",
        },
        sci(p.target)
    );
    let rates = &p
        .grids
        .iter()
        .find(|g| g.grid == b.grid)
        .map(|g| g.rates.clone())
        .unwrap_or_default();
    let rmax = rates.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let _ = writeln!(
        o,
        "{}: grid `{}` ({} conditions), {} table rates in ±{} rad/s per axis ({} tests per condition), dwell {} s, settle {} s, condition change {} s: **{:.1} h** of table time; predicted worst error **{}** rad/s (root sum of squares of interpolation {}, noise {} and systematic {} = scale {} + axis tilt {} + yaw {}; bound if all peaked together {}); test-mean current noise {} A.\n",
        if p.target_met { "Recommended (the cheapest plan that meets the target)" } else { "The target is not met by any candidate; the most accurate" },
        b.grid,
        b.conditions,
        rates.len(),
        rmax,
        b.tests_per_condition,
        b.dwell,
        b.settle,
        b.change,
        b.hours,
        sci(b.predicted.total),
        sci(b.predicted.interpolation),
        sci(b.predicted.noise),
        sci(b.predicted.systematic),
        sci(b.predicted.scale),
        sci(b.predicted.tilt),
        sci(b.predicted.yaw),
        sci(b.predicted.bound),
        sci(b.sigma_current),
    );
    let _ = writeln!(
        o,
        "| grid | conditions | dwell (s) | table time (h) | σ_i (A) | interpolation | noise | systematic | predicted worst (rad/s) | bound | meets |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, c) in p.candidates.iter().enumerate() {
        let _ = writeln!(
            o,
            "| {}{} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {} |",
            c.grid,
            if i == p.recommended { " ◀" } else { "" },
            c.conditions,
            c.dwell,
            c.hours,
            sci(c.sigma_current),
            sci(c.predicted.interpolation),
            sci(c.predicted.noise),
            sci(c.predicted.systematic),
            sci(c.predicted.total),
            sci(c.predicted.bound),
            if c.meets_target { "yes" } else { "no" }
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_parse_and_count() {
        assert_eq!(PlanGrid::parse("paper").unwrap().grid().points().len(), 287);
        assert_eq!(PlanGrid::parse("disc").unwrap().grid().points().len(), 903);
        assert_eq!(
            PlanGrid::parse("disc:8").unwrap().grid().points().len(),
            65 * 7
        );
        assert_eq!(
            PlanGrid::parse("sector:8").unwrap().grid().points().len(),
            511
        );
        assert_eq!(PlanGrid::parse("disc:8").unwrap().surfaces().deg_xy, 3);
        for bad in ["sector:x", "disc:7", "ring", "sector:1"] {
            assert!(PlanGrid::parse(bad).is_err(), "{bad}");
        }
        // disc:16 is the disc grid, point for point.
        let a = PlanGrid::Disc(16).grid().points();
        let b = gyrowheel_ratetable::grid::Grid::Disc.points();
        assert_eq!(a, b);
    }

    #[test]
    fn noise_conventions() {
        let s = PlanSettings {
            noise: NoiseSpec::Density(13e-6),
            table: TableSpec::default(),
            target: 2e-6,
            estimator: EstimatorKind::Paper,
            search: Search::default(),
        };
        // One-sided density: 13 µA/√Hz over 10 s gives 2.9 µA.
        assert!((s.sigma_current(10.0, 157.08) - 2.907e-6).abs() < 1e-8);
        let p = PlanSettings {
            noise: NoiseSpec::Preset,
            ..s.clone()
        };
        let sp = p.sigma_current(10.0, 157.08);
        assert!((sp / 2.9e-6 - 1.0).abs() < 0.02, "{sp}");
        // A whole number of ripple cycles averages out.
        let r = PlanSettings {
            table: TableSpec {
                ripple: Ripple {
                    amplitude: 1e-4,
                    frequency: 1.0,
                },
                ..TableSpec::default()
            },
            ..s
        };
        assert!(r.ripple_sigma(10.0) < 1e-18);
        assert!(r.ripple_sigma(10.25) > 1e-7);
    }
}
