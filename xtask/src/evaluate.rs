//! `cargo xtask evaluate` (interfaces.md; model.md §9, the paper's Section 4.3.3).
//!
//! Random operating conditions (φ uniform in [0, tilt_max], λ uniform in the model's
//! trained sector, ωs uniform in the spin range, rates uniform in ±`rate_max`), drawn
//! serially from one ChaCha12 stream of the seed; the true mean coil currents from the
//! sensor-mode steady state of `gyrowheel-dynamics` with the unit's TRUE parameters;
//! then the rate errors of the networks (Eq. 28) and of the linearized Eq. (14)
//! (design values, T_c = k_c(φ)·i known), per axis, in two modes:
//!
//! * single-axis: one rate at a time (ω_cx alone, then ω_cy alone), as on the table;
//! * both at once: ω_cx and ω_cy together, as a spacecraft turns.
//!
//! Also the sweeps of Figs. 3 and 10 (error against tilt along λ = 0 and 90°, at
//! several spin rates, four panels) and the histograms of Fig. 11, and the paper's
//! Table 2 (Eq. 14's sensitivity to ±10 % parameter errors, see [`baseline`]).
//! Writes `eval.json`, error tables (CSV) and figures (PNG), each with provenance.
use anyhow::{bail, ensure, Context as _, Result};
use gyrowheel_dynamics::linear::rates_from_currents;
use gyrowheel_dynamics::steady::{steady_state_with, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::model::PaperModel;
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use gyrowheel_io::{Cell, Provenance, TableWriter};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub mod baseline;
pub mod plot;

use baseline::{Table2, Table2Settings};

/// Which evaluation modes to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ModeSel {
    /// One rate at a time, as on the rate table.
    Single,
    /// Both rates at once, as a spacecraft turns.
    Both,
    /// Both modes.
    All,
}

/// Arguments of `cargo xtask evaluate`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Model file (RON) written by `cargo xtask train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Unit file (RON): its TRUE values make the telemetry.
    #[arg(long)]
    pub unit: PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the random operating conditions.
    #[arg(long, default_value_t = 2017)]
    pub seed: u64,
    /// Number of random operating conditions (default 500, as the paper).
    #[arg(long)]
    pub n: Option<usize>,
    /// single | both | all (default all).
    #[arg(long, value_enum)]
    pub mode: Option<ModeSel>,
    /// Evaluation settings (RON, e.g. assets/eval.ron); without it the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// The accuracy the acceptance check asks for (issue 5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Accuracy {
    /// The error most conditions must stay within, rad/s.
    pub within: f64,
    /// The fraction that must be within `within`.
    pub fraction: f64,
    /// The error no condition may exceed, rad/s.
    pub limit: f64,
}

impl Default for Accuracy {
    fn default() -> Self {
        Accuracy {
            within: 1e-6,
            fraction: 0.95,
            limit: 2e-6,
        }
    }
}

/// The sweeps of Figs. 3 and 10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SweepSettings {
    /// Tilt points from 0 to the largest tilt.
    pub points: usize,
    /// Spin rates, rad/s (one curve each).
    pub spins: Vec<f64>,
    /// The single-axis rate applied, rad/s.
    pub rate: f64,
}

impl Default for SweepSettings {
    fn default() -> Self {
        SweepSettings {
            points: 41,
            spins: vec![133.52, 149.23, 164.93, 180.64],
            rate: 0.05,
        }
    }
}

/// Evaluation settings (`assets/eval.ron`); every field optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSettings {
    /// Random operating conditions (the paper: 500).
    pub n: usize,
    pub mode: ModeSel,
    /// Rates are drawn uniformly in ±rate_max, rad/s (the table's range).
    pub rate_max: f64,
    /// Quadrature points per spin period of the steady state.
    pub steady_points: usize,
    pub accuracy: Accuracy,
    pub histogram_bins: usize,
    pub sweep: SweepSettings,
    pub table2: Table2Settings,
    /// Draw the PNG figures.
    pub figures: bool,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings {
            n: 500,
            mode: ModeSel::All,
            rate_max: 0.05,
            steady_points: gyrowheel_dynamics::steady::DEFAULT_POINTS,
            accuracy: Accuracy::default(),
            histogram_bins: 30,
            sweep: SweepSettings::default(),
            table2: Table2Settings::default(),
            figures: true,
        }
    }
}

impl EvalSettings {
    /// Reads settings from a RON file; errors name the file.
    pub fn load(path: &Path) -> Result<Self> {
        let s: EvalSettings = crate::settings_file::read_ron(path, "evaluation settings")?;
        s.check()
            .with_context(|| format!("{}: bad evaluation settings", path.display()))?;
        Ok(s)
    }

    /// Checks every value; errors name the parameter.
    pub fn check(&self) -> Result<()> {
        ensure!(self.n >= 1, "n = {}: at least one condition", self.n);
        ensure!(
            self.rate_max.is_finite() && self.rate_max > 0.0,
            "rate_max = {}: must be finite and > 0 (rad/s)",
            self.rate_max
        );
        ensure!(
            self.steady_points >= 4,
            "steady_points = {}: at least 4",
            self.steady_points
        );
        let a = &self.accuracy;
        ensure!(
            a.within.is_finite() && a.within > 0.0,
            "accuracy.within = {}: must be > 0",
            a.within
        );
        ensure!(
            a.limit.is_finite() && a.limit >= a.within,
            "accuracy.limit = {}: must be ≥ accuracy.within",
            a.limit
        );
        ensure!(
            (0.0..=1.0).contains(&a.fraction),
            "accuracy.fraction = {}: must be in [0, 1]",
            a.fraction
        );
        ensure!(
            self.histogram_bins >= 1,
            "histogram_bins = {}: at least 1",
            self.histogram_bins
        );
        ensure!(
            self.sweep.points >= 2,
            "sweep.points = {}: at least 2",
            self.sweep.points
        );
        ensure!(
            !self.sweep.spins.is_empty(),
            "sweep.spins: at least one spin rate"
        );
        for &w in &self.sweep.spins {
            ensure!(
                w.is_finite() && w > 0.0,
                "sweep.spins: {w}: must be a positive spin rate (rad/s)"
            );
        }
        ensure!(
            self.sweep.rate.is_finite(),
            "sweep.rate = {}: must be finite (rad/s)",
            self.sweep.rate
        );
        Ok(())
    }
}

/// Error statistics of one set of errors (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
    pub rms: f64,
    pub max_abs: f64,
    /// 50 % and 95 % quantiles of |error|.
    pub p50_abs: f64,
    pub p95_abs: f64,
    /// Fraction with |error| ≤ accuracy.within and ≤ accuracy.limit.
    pub frac_within: f64,
    pub frac_within_limit: f64,
    /// Number with |error| > accuracy.limit.
    pub n_beyond_limit: usize,
}

impl Stats {
    pub fn of(e: &[f64], acc: &Accuracy) -> Stats {
        let n = e.len();
        if n == 0 {
            return Stats {
                n,
                mean: f64::NAN,
                std: f64::NAN,
                rms: f64::NAN,
                max_abs: f64::NAN,
                p50_abs: f64::NAN,
                p95_abs: f64::NAN,
                frac_within: f64::NAN,
                frac_within_limit: f64::NAN,
                n_beyond_limit: 0,
            };
        }
        let nf = n as f64;
        let mean = e.iter().sum::<f64>() / nf;
        let var = e.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / nf;
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / nf).sqrt();
        let mut a: Vec<f64> = e
            .iter()
            .map(|v| if v.is_nan() { f64::INFINITY } else { v.abs() })
            .collect();
        a.sort_by(f64::total_cmp);
        let q = |p: f64| a[((p * nf).ceil() as usize).clamp(1, n) - 1];
        let within = a.iter().filter(|v| **v <= acc.within).count();
        let within_l = a.iter().filter(|v| **v <= acc.limit).count();
        Stats {
            n,
            mean,
            std: var.sqrt(),
            rms,
            max_abs: a[n - 1],
            p50_abs: q(0.5),
            p95_abs: q(0.95),
            frac_within: within as f64 / nf,
            frac_within_limit: within_l as f64 / nf,
            n_beyond_limit: n - within_l,
        }
    }
}

/// Errors of one estimator in one mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisErrors {
    /// x-axis error (single-axis: of ω_cx with ω_cx alone applied).
    pub x: Stats,
    /// y-axis error (single-axis: of ω_cy with ω_cy alone applied).
    pub y: Stats,
    /// x and y errors together.
    pub pooled: Stats,
    /// Single-axis only: the other output's error (true value 0): ω_cy with ω_cx
    /// alone applied, and ω_cx with ω_cy alone applied.
    pub cross_in_x_run: Option<Stats>,
    pub cross_in_y_run: Option<Stats>,
}

/// One evaluation mode's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeResult {
    /// `single-axis` or `both-at-once`.
    pub mode: String,
    pub description: String,
    pub n_conditions: usize,
    /// Telemetry rows the estimator flagged out of its envelope.
    pub out_of_envelope: usize,
    /// The GA-optimized networks (Eq. 28).
    pub networks: AxisErrors,
    /// The linearized Eq. (14) with design values.
    pub eq14: AxisErrors,
    /// The error table (relative to the output directory).
    pub table: String,
}

/// The acceptance statistics of issue 5 (single-axis, the networks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Acceptance {
    pub mode: String,
    pub within: f64,
    pub required_fraction: f64,
    pub limit: f64,
    /// On-axis errors counted: ω_cx of the x runs and ω_cy of the y runs.
    pub n_errors: usize,
    pub fraction_within: f64,
    pub fraction_within_x: f64,
    pub fraction_within_y: f64,
    pub max_abs_error: f64,
    pub max_abs_x: f64,
    pub max_abs_y: f64,
    pub n_beyond_limit: usize,
    pub pass: bool,
    /// The same including the off-axis outputs (true value 0) of each run.
    pub fraction_within_all_outputs: f64,
    pub max_abs_all_outputs: f64,
    /// What was counted, in words.
    pub definition: String,
}

/// Where the random conditions were drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sampling {
    pub tilt_max_deg: f64,
    pub lambda_min_deg: f64,
    pub lambda_max_deg: f64,
    pub spin_min: f64,
    pub spin_max: f64,
    pub rate_max: f64,
    pub rng: String,
}

/// One panel of Fig. 3 / Fig. 10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPanel {
    pub id: String,
    pub title: String,
    /// The tilt axis swept (`x`: λ = 0, `y`: λ = 90°) and the error axis shown.
    pub tilt_axis: String,
    pub error_axis: String,
    /// Errors per spin rate (outer) and tilt (inner), rad/s.
    pub networks: Vec<Vec<f64>>,
    pub eq14: Vec<Vec<f64>>,
    pub networks_max_abs: f64,
    pub eq14_max_abs: f64,
    pub out_of_envelope: usize,
}

/// The sweeps of Figs. 3 and 10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweeps {
    /// Single-axis rate applied, rad/s.
    pub rate: f64,
    pub spins: Vec<f64>,
    pub tilt_deg: Vec<f64>,
    pub panels: Vec<SweepPanel>,
    pub table: String,
}

/// Everything `eval.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub format: String,
    pub tool: String,
    pub version: String,
    pub seed: u64,
    /// The model file (path as given) and its training seed.
    pub model: String,
    pub model_seed: u64,
    pub unit: String,
    pub unit_file: String,
    pub settings: EvalSettings,
    pub sampling: Sampling,
    pub modes: Vec<ModeResult>,
    /// Present when the single-axis mode ran.
    pub acceptance: Option<Acceptance>,
    pub sweeps: Sweeps,
    pub table2: Table2,
    /// Files written (relative to the output directory).
    pub files: Vec<String>,
}

impl EvalReport {
    /// The result of a mode (`single-axis` or `both-at-once`).
    pub fn mode(&self, name: &str) -> Option<&ModeResult> {
        self.modes.iter().find(|m| m.mode == name)
    }
}

/// One random operating condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub phi: f64,
    pub lambda: f64,
    pub phi_x: f64,
    pub phi_y: f64,
    pub omega_s: f64,
    pub w_x: f64,
    pub w_y: f64,
}

/// Which rates are applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Run {
    /// ω_cx alone.
    X,
    /// ω_cy alone.
    Y,
    /// Both at once.
    Xy,
}

impl Run {
    fn name(self) -> &'static str {
        match self {
            Run::X => "x",
            Run::Y => "y",
            Run::Xy => "xy",
        }
    }
}

/// The telemetry and the estimates of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOut {
    pub omega_cx: f64,
    pub omega_cy: f64,
    pub i_x: f64,
    pub i_y: f64,
    pub net: (f64, f64),
    pub in_envelope: bool,
    pub eq14: (f64, f64),
}

impl RunOut {
    pub fn net_err(&self) -> (f64, f64) {
        (self.net.0 - self.omega_cx, self.net.1 - self.omega_cy)
    }
    pub fn eq14_err(&self) -> (f64, f64) {
        (self.eq14.0 - self.omega_cx, self.eq14.1 - self.omega_cy)
    }
}

/// The sampling domain: the model's trained envelope within the unit's.
pub fn sampling(model: &PaperModel, unit: &Unit, rate_max: f64) -> Result<Sampling> {
    let e = model.envelope;
    let tilt_max = e.tilt_max.min(unit.envelope.tilt_max());
    let spin_min = e.spin_min.max(unit.envelope.spin_min);
    let spin_max = e.spin_max.min(unit.envelope.spin_max);
    ensure!(
        tilt_max > 0.0,
        "the model's tilt range and the unit's do not overlap"
    );
    ensure!(
        spin_max > spin_min,
        "the model's spin range [{}, {}] and the unit's [{}, {}] do not overlap",
        e.spin_min,
        e.spin_max,
        unit.envelope.spin_min,
        unit.envelope.spin_max
    );
    Ok(Sampling {
        tilt_max_deg: tilt_max.to_degrees(),
        lambda_min_deg: e.lambda_min.to_degrees(),
        lambda_max_deg: e.lambda_max.to_degrees(),
        spin_min,
        spin_max,
        rate_max,
        rng: "ChaCha12Rng::seed_from_u64(seed); per condition, in order: φ, λ, ωs, ω_cx, ω_cy, each lo + (hi − lo)·u, u = random::<f64>()".into(),
    })
}

/// Draws `n` conditions serially from one ChaCha12 stream.
pub fn draw_conditions(s: &Sampling, n: usize, seed: u64) -> Vec<Sample> {
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    (0..n)
        .map(|_| {
            let phi = u(0.0, s.tilt_max_deg.to_radians());
            let lambda = u(s.lambda_min_deg.to_radians(), s.lambda_max_deg.to_radians());
            let omega_s = u(s.spin_min, s.spin_max);
            let w_x = u(-s.rate_max, s.rate_max);
            let w_y = u(-s.rate_max, s.rate_max);
            Sample {
                phi,
                lambda,
                phi_x: phi * lambda.cos(),
                phi_y: phi * lambda.sin(),
                omega_s,
                w_x,
                w_y,
            }
        })
        .collect()
}

/// The true steady-state currents at a condition and the two estimates.
pub fn run_one(
    unit: &Unit,
    est: &PaperEstimator,
    phi_x: f64,
    phi_y: f64,
    omega_s: f64,
    w_x: f64,
    w_y: f64,
    points: usize,
) -> Result<RunOut> {
    let cond = Condition {
        phi_x,
        phi_y,
        omega_s,
        omega_c: Vector3::new(w_x, w_y, 0.0),
    };
    let ss = steady_state_with(&unit.truth, &cond, points)
        .with_context(|| format!("steady state at φx = {phi_x}, φy = {phi_y}, ωs = {omega_s}"))?;
    let r = est.estimate(&Telemetry {
        phi_x,
        phi_y,
        omega_s,
        i_x: ss.i_x,
        i_y: ss.i_y,
    });
    let eq14 = rates_from_currents(&unit.design, phi_x, phi_y, omega_s, ss.i_x, ss.i_y);
    Ok(RunOut {
        omega_cx: w_x,
        omega_cy: w_y,
        i_x: ss.i_x,
        i_y: ss.i_y,
        net: (r.omega_cx, r.omega_cy),
        in_envelope: r.in_envelope,
        eq14,
    })
}

fn runs_of(mode: ModeSel) -> Vec<(&'static str, Vec<Run>)> {
    let single = ("single-axis", vec![Run::X, Run::Y]);
    let both = ("both-at-once", vec![Run::Xy]);
    match mode {
        ModeSel::Single => vec![single],
        ModeSel::Both => vec![both],
        ModeSel::All => vec![single, both],
    }
}

fn rates(s: &Sample, run: Run) -> (f64, f64) {
    match run {
        Run::X => (s.w_x, 0.0),
        Run::Y => (0.0, s.w_y),
        Run::Xy => (s.w_x, s.w_y),
    }
}

fn errors(outs: &[(Run, RunOut)], acc: &Accuracy, eq14: bool, single: bool) -> AxisErrors {
    let err = |o: &RunOut| if eq14 { o.eq14_err() } else { o.net_err() };
    let (mut ex, mut ey, mut cx, mut cy) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (run, o) in outs {
        let (x, y) = err(o);
        match run {
            Run::X => {
                ex.push(x);
                cx.push(y);
            }
            Run::Y => {
                ey.push(y);
                cy.push(x);
            }
            Run::Xy => {
                ex.push(x);
                ey.push(y);
            }
        }
    }
    let pooled: Vec<f64> = ex.iter().chain(&ey).copied().collect();
    AxisErrors {
        x: Stats::of(&ex, acc),
        y: Stats::of(&ey, acc),
        pooled: Stats::of(&pooled, acc),
        cross_in_x_run: single.then(|| Stats::of(&cx, acc)),
        cross_in_y_run: single.then(|| Stats::of(&cy, acc)),
    }
}

fn provenance(args_config: serde_json::Value, seed: u64, inputs: Vec<String>) -> Provenance {
    Provenance {
        tool: "gyrowheel xtask evaluate".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(seed),
        inputs,
        config: args_config,
    }
}

const SINGLE_DESC: &str = "one rate at a time, as on the rate table: ω_cx alone (error of ω_cx), then ω_cy alone (error of ω_cy), at the same condition";
const BOTH_DESC: &str = "ω_cx and ω_cy applied together, as a spacecraft turns; the networks were fitted to single-axis table data, so any coupling of one rate into the other axis' current is not in their model";

/// Everything `evaluate` needs, in memory.
pub struct Inputs<'a> {
    pub model_path: &'a Path,
    pub model: &'a PaperModel,
    pub unit_path: &'a Path,
    pub unit: &'a Unit,
    pub settings: &'a EvalSettings,
    pub seed: u64,
    pub out: &'a Path,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
}

/// Runs the evaluation and writes `eval.json`, error tables and figures under `out`.
pub fn evaluate(inp: &Inputs<'_>) -> Result<EvalReport> {
    let s = inp.settings;
    s.check()?;
    let est = PaperEstimator::from_model(inp.model)
        .with_context(|| format!("{}: cannot compile the model", inp.model_path.display()))?;
    let unit = inp.unit;
    let samp = sampling(inp.model, unit, s.rate_max).with_context(|| {
        format!(
            "{} with {}",
            inp.model_path.display(),
            inp.unit_path.display()
        )
    })?;
    let conds = draw_conditions(&samp, s.n, inp.seed);
    std::fs::create_dir_all(inp.out)
        .with_context(|| format!("{}: cannot create the output directory", inp.out.display()))?;
    let mut files = Vec::new();
    let inputs = vec![
        inp.model_path.display().to_string(),
        inp.unit_path.display().to_string(),
    ];
    let config = serde_json::to_value(s)?;
    let prov = provenance(config, inp.seed, inputs);
    let write_table = |name: &str, t: &TableWriter, files: &mut Vec<String>| -> Result<()> {
        let p = inp.out.join(name);
        t.write(&p)?;
        prov.write_for(&p)?;
        files.push(name.to_string());
        Ok(())
    };

    let mode_runs = runs_of(s.mode);
    let total: usize = mode_runs.iter().map(|(_, r)| r.len() * conds.len()).sum();
    let pb = if inp.progress {
        crate::progress::bar(total as u64, "evaluate")
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut modes = Vec::new();
    let mut acceptance = None;
    let mut mode_outs: Vec<(String, Vec<(Run, RunOut)>)> = Vec::new();
    for (mode, runs) in &mode_runs {
        let jobs: Vec<(usize, Run)> = (0..conds.len())
            .flat_map(|i| runs.iter().map(move |r| (i, *r)))
            .collect();
        let outs: Vec<(Run, RunOut)> = jobs
            .par_iter()
            .map(|&(i, run)| {
                let c = &conds[i];
                let (wx, wy) = rates(c, run);
                let o = run_one(
                    unit,
                    &est,
                    c.phi_x,
                    c.phi_y,
                    c.omega_s,
                    wx,
                    wy,
                    s.steady_points,
                );
                pb.inc(1);
                o.map(|o| (run, o))
            })
            .collect::<Result<_>>()?;
        let single = *mode == "single-axis";
        let mut t = TableWriter::new(&[
            "condition",
            "run",
            "phi_x",
            "phi_y",
            "omega_s",
            "omega_cx",
            "omega_cy",
            "i_x",
            "i_y",
            "net_omega_cx",
            "net_omega_cy",
            "net_err_x",
            "net_err_y",
            "eq14_omega_cx",
            "eq14_omega_cy",
            "eq14_err_x",
            "eq14_err_y",
            "in_envelope",
        ]);
        for (k, (run, o)) in outs.iter().enumerate() {
            let c = &conds[jobs[k].0];
            let (nx, ny) = o.net_err();
            let (lx, ly) = o.eq14_err();
            t.push(&[
                Cell::U(jobs[k].0 as u64),
                Cell::S(run.name()),
                Cell::F(c.phi_x),
                Cell::F(c.phi_y),
                Cell::F(c.omega_s),
                Cell::F(o.omega_cx),
                Cell::F(o.omega_cy),
                Cell::F(o.i_x),
                Cell::F(o.i_y),
                Cell::F(o.net.0),
                Cell::F(o.net.1),
                Cell::F(nx),
                Cell::F(ny),
                Cell::F(o.eq14.0),
                Cell::F(o.eq14.1),
                Cell::F(lx),
                Cell::F(ly),
                Cell::B(o.in_envelope),
            ]);
        }
        let table = if single {
            "errors_single.csv"
        } else {
            "errors_both.csv"
        };
        write_table(table, &t, &mut files)?;
        let networks = errors(&outs, &s.accuracy, false, single);
        let eq14 = errors(&outs, &s.accuracy, true, single);
        if single {
            let a = &s.accuracy;
            let all: Vec<f64> = outs
                .iter()
                .flat_map(|(_, o)| {
                    let (x, y) = o.net_err();
                    [x, y]
                })
                .collect();
            let all = Stats::of(&all, a);
            let p = &networks.pooled;
            acceptance = Some(Acceptance {
                mode: mode.to_string(),
                within: a.within,
                required_fraction: a.fraction,
                limit: a.limit,
                n_errors: p.n,
                fraction_within: p.frac_within,
                fraction_within_x: networks.x.frac_within,
                fraction_within_y: networks.y.frac_within,
                max_abs_error: p.max_abs,
                max_abs_x: networks.x.max_abs,
                max_abs_y: networks.y.max_abs,
                n_beyond_limit: p.n_beyond_limit,
                pass: p.frac_within >= a.fraction && p.n_beyond_limit == 0,
                fraction_within_all_outputs: all.frac_within,
                max_abs_all_outputs: all.max_abs,
                definition: "single-axis runs of the networks (Eq. 28) on the true unit's steady-state telemetry: |ω_cx estimate − ω_cx| with ω_cx alone applied and |ω_cy estimate − ω_cy| with ω_cy alone applied, one error per condition and axis; pass = fraction_within ≥ required_fraction and no error above limit".into(),
            });
        }
        modes.push(ModeResult {
            mode: mode.to_string(),
            description: if single {
                SINGLE_DESC.into()
            } else {
                BOTH_DESC.into()
            },
            n_conditions: conds.len(),
            out_of_envelope: outs.iter().filter(|(_, o)| !o.in_envelope).count(),
            networks,
            eq14,
            table: table.into(),
        });
        mode_outs.push((mode.to_string(), outs));
    }
    pb.finish_and_clear();

    let sweeps = sweeps(unit, &est, &samp, s, &prov, inp.out, &mut files)?;
    let table2 = baseline::table2(unit, &s.table2, s.rate_max)?;
    {
        let mut t = TableWriter::new(&[
            "parameter",
            "tilt_deg",
            "reading",
            "d_omega_cx_max",
            "d_omega_cy_max",
        ]);
        for r in &table2.rows {
            t.push(&[
                Cell::S(&r.label),
                Cell::F(r.tilt_deg),
                Cell::S("Tc_over_hs_known"),
                Cell::F(r.x.error),
                Cell::F(r.y.error),
            ]);
            t.push(&[
                Cell::S(&r.label),
                Cell::F(r.tilt_deg),
                Cell::S("Tc_known"),
                Cell::F(r.x_tc_known),
                Cell::F(r.y_tc_known),
            ]);
        }
        write_table("table2.csv", &t, &mut files)?;
    }

    if s.figures {
        figures(&sweeps, &mode_outs, s, &prov, inp.out, &mut files)?;
    }

    files.push("eval.json".into());
    let report = EvalReport {
        format: "gyrowheel-eval/1".into(),
        tool: "gyrowheel xtask evaluate".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: inp.seed,
        model: inp.model_path.display().to_string(),
        model_seed: inp.model.seed,
        unit: unit.name.clone(),
        unit_file: inp.unit_path.display().to_string(),
        settings: s.clone(),
        sampling: samp,
        modes,
        acceptance,
        sweeps,
        table2,
        files,
    };
    let p = inp.out.join("eval.json");
    let text = serde_json::to_string_pretty(&report)?;
    gyrowheel_io::write_atomic(&p, text.as_bytes())?;
    prov.write_for(&p)?;
    Ok(report)
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            if k + 1 == n {
                b
            } else {
                a + (b - a) * k as f64 / (n - 1) as f64
            }
        })
        .collect()
}

/// The four panels of Figs. 3 and 10: (id, title, tilt axis, error axis).
pub const PANELS: [(&str, &str, &str, &str); 4] = [
    ("a", "(a) x-axis error vs x-axis tilt", "x", "x"),
    ("b", "(b) y-axis error vs y-axis tilt", "y", "y"),
    ("c", "(c) x-axis error vs y-axis tilt", "y", "x"),
    ("d", "(d) y-axis error vs x-axis tilt", "x", "y"),
];

fn sweeps(
    unit: &Unit,
    est: &PaperEstimator,
    samp: &Sampling,
    s: &EvalSettings,
    prov: &Provenance,
    out: &Path,
    files: &mut Vec<String>,
) -> Result<Sweeps> {
    let tilt_deg = linspace(0.0, samp.tilt_max_deg, s.sweep.points);
    let w = s.sweep.rate;
    let mut panels = Vec::new();
    let mut t = TableWriter::new(&[
        "panel",
        "omega_s",
        "tilt_deg",
        "phi_x",
        "phi_y",
        "omega_cx",
        "omega_cy",
        "i_x",
        "i_y",
        "net_err",
        "eq14_err",
        "in_envelope",
    ]);
    for (id, title, tilt_axis, err_axis) in PANELS {
        let jobs: Vec<(f64, f64)> = s
            .sweep
            .spins
            .iter()
            .flat_map(|&ws| tilt_deg.iter().map(move |&d| (ws, d)))
            .collect();
        let outs: Vec<RunOut> = jobs
            .par_iter()
            .map(|&(ws, d)| {
                let phi = d.to_radians();
                let (px, py) = if tilt_axis == "x" {
                    (phi, 0.0)
                } else {
                    (0.0, phi)
                };
                let (wx, wy) = if err_axis == "x" { (w, 0.0) } else { (0.0, w) };
                run_one(unit, est, px, py, ws, wx, wy, s.steady_points)
            })
            .collect::<Result<_>>()?;
        let pick = |e: (f64, f64)| if err_axis == "x" { e.0 } else { e.1 };
        let np = tilt_deg.len();
        let mut net = Vec::new();
        let mut lin = Vec::new();
        for (k, chunk) in outs.chunks(np).enumerate() {
            net.push(chunk.iter().map(|o| pick(o.net_err())).collect::<Vec<_>>());
            lin.push(chunk.iter().map(|o| pick(o.eq14_err())).collect::<Vec<_>>());
            for (j, o) in chunk.iter().enumerate() {
                let phi = tilt_deg[j].to_radians();
                let (px, py) = if tilt_axis == "x" {
                    (phi, 0.0)
                } else {
                    (0.0, phi)
                };
                t.push(&[
                    Cell::S(id),
                    Cell::F(s.sweep.spins[k]),
                    Cell::F(tilt_deg[j]),
                    Cell::F(px),
                    Cell::F(py),
                    Cell::F(o.omega_cx),
                    Cell::F(o.omega_cy),
                    Cell::F(o.i_x),
                    Cell::F(o.i_y),
                    Cell::F(pick(o.net_err())),
                    Cell::F(pick(o.eq14_err())),
                    Cell::B(o.in_envelope),
                ]);
            }
        }
        let max_abs = |v: &Vec<Vec<f64>>| v.iter().flatten().fold(0.0f64, |m, e| m.max(e.abs()));
        panels.push(SweepPanel {
            id: id.into(),
            title: title.into(),
            tilt_axis: tilt_axis.into(),
            error_axis: err_axis.into(),
            networks_max_abs: max_abs(&net),
            eq14_max_abs: max_abs(&lin),
            networks: net,
            eq14: lin,
            out_of_envelope: outs.iter().filter(|o| !o.in_envelope).count(),
        });
    }
    let name = "sweeps.csv";
    let p = out.join(name);
    t.write(&p)?;
    prov.write_for(&p)?;
    files.push(name.into());
    Ok(Sweeps {
        rate: w,
        spins: s.sweep.spins.clone(),
        tilt_deg,
        panels,
        table: name.into(),
    })
}

fn figures(
    sw: &Sweeps,
    mode_outs: &[(String, Vec<(Run, RunOut)>)],
    s: &EvalSettings,
    prov: &Provenance,
    out: &Path,
    files: &mut Vec<String>,
) -> Result<()> {
    let save = |name: &str, files: &mut Vec<String>| -> Result<()> {
        prov.write_for(out.join(name))?;
        files.push(name.to_string());
        Ok(())
    };
    for (name, caption, eq14) in [
        (
            "figures/fig3_eq14_error_vs_tilt.png",
            format!(
                "Fig. 3: Eq. (14) rate error vs tilt (single-axis rate {} rad/s)",
                sw.rate
            ),
            true,
        ),
        (
            "figures/fig10_ann_error_vs_tilt.png",
            format!(
                "Fig. 10: GA-ANN (Eq. 28) rate error vs tilt (single-axis rate {} rad/s)",
                sw.rate
            ),
            false,
        ),
    ] {
        let panels: Vec<plot::LinePanel> = sw
            .panels
            .iter()
            .map(|p| plot::LinePanel {
                title: p.title.clone(),
                x_label: format!("{}-axis tilt (deg)", p.tilt_axis),
                y_label: format!("{}-axis rate error (rad/s)", p.error_axis),
                series: sw
                    .spins
                    .iter()
                    .zip(if eq14 { &p.eq14 } else { &p.networks })
                    .map(|(ws, e)| plot::Series {
                        label: format!("ωs = {ws} rad/s"),
                        points: sw.tilt_deg.iter().copied().zip(e.iter().copied()).collect(),
                    })
                    .collect(),
            })
            .collect();
        plot::line_panels(&out.join(name), &caption, &panels, 2)?;
        save(name, files)?;
    }
    for (mode, outs) in mode_outs {
        let single = mode == "single-axis";
        let (ex, ey): (Vec<f64>, Vec<f64>) = if single {
            (
                outs.iter()
                    .filter(|(r, _)| *r == Run::X)
                    .map(|(_, o)| o.net_err().0)
                    .collect(),
                outs.iter()
                    .filter(|(r, _)| *r == Run::Y)
                    .map(|(_, o)| o.net_err().1)
                    .collect(),
            )
        } else {
            (
                outs.iter().map(|(_, o)| o.net_err().0).collect(),
                outs.iter().map(|(_, o)| o.net_err().1).collect(),
            )
        };
        let name = if single {
            "figures/fig11_histograms_single.png"
        } else {
            "figures/fig11_histograms_both.png"
        };
        let n = ex.len();
        let panels = [
            plot::HistPanel {
                title: format!("(a) x-axis, {n} conditions"),
                x_label: "x-axis rate error (rad/s)".into(),
                values: ex,
                bins: s.histogram_bins,
            },
            plot::HistPanel {
                title: format!("(b) y-axis, {n} conditions"),
                x_label: "y-axis rate error (rad/s)".into(),
                values: ey,
                bins: s.histogram_bins,
            },
        ];
        plot::histogram_panels(
            &out.join(name),
            &format!("Fig. 11: GA-ANN rate error histograms, {mode}"),
            &panels,
            2,
        )?;
        save(name, files)?;
    }
    Ok(())
}

/// `cargo xtask evaluate`.
pub fn run(args: Args) -> Result<()> {
    let mut settings = match &args.config {
        Some(p) => EvalSettings::load(p)?,
        None => EvalSettings::default(),
    };
    if let Some(n) = args.n {
        settings.n = n;
    }
    if let Some(m) = args.mode {
        settings.mode = m;
    }
    if settings.n == 0 {
        bail!("--n 0: at least one condition is needed");
    }
    let loaded = gyrowheel_estimator::load_estimator(&args.model)?;
    let unit = Unit::load(&args.unit)?;
    let t0 = std::time::Instant::now();
    let r = evaluate(&Inputs {
        model_path: &args.model,
        model: &loaded.model,
        unit_path: &args.unit,
        unit: &unit,
        settings: &settings,
        seed: args.seed,
        out: &args.out,
        progress: true,
    })?;
    print_summary(&r);
    eprintln!("evaluate: {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// A few lines on stderr: the headline numbers.
pub fn print_summary(r: &EvalReport) {
    for m in &r.modes {
        eprintln!(
            "{:>13}: networks max |err| x {:.3e} y {:.3e} rad/s, rms {:.3e}; Eq. (14) max |err| {:.3e} rad/s ({} conditions)",
            m.mode, m.networks.x.max_abs, m.networks.y.max_abs, m.networks.pooled.rms, m.eq14.pooled.max_abs, m.n_conditions
        );
    }
    if let Some(a) = &r.acceptance {
        eprintln!(
            "   acceptance: single-axis, {:.1} % within {:.0e} rad/s (need {:.0} %), max {:.3e} rad/s (limit {:.0e}): {}",
            100.0 * a.fraction_within, a.within, 100.0 * a.required_fraction, a.max_abs_error, a.limit, if a.pass { "pass" } else { "FAIL" }
        );
    }
}
