//! The evaluation of a model against a unit (model.md §9, the paper's Section 4.3.3).
//!
//! Random operating conditions from the one sampler ([`crate::sample`]) in the model's
//! trained sector; the true mean coil currents from the sensor-mode steady state with
//! the unit's TRUE parameters; then the rate errors of the networks (Eq. 28) and of
//! the linearized Eq. (14) (design values, T_c = k_c(φ)·i known), per axis, in two
//! modes:
//!
//! * single-axis: one rate at a time (ω_cx alone, then ω_cy alone), as on the table;
//! * both at once: ω_cx and ω_cy together, as a spacecraft turns.
//!
//! Also the sweeps of Figs. 3 and 10 (error against tilt along λ = 0 and 90°, at
//! several spin rates, four panels) and the paper's Table 2 ([`crate::table2`]).
//! Everything stays in memory; `gyrowheel-report` writes `eval.json`, the error
//! tables and the figures.
pub mod ablation;
pub mod table2;

use self::table2::{Table2, Table2Settings};
use crate::error::{ensure_setting, Context as _, Result};
pub use crate::kit::mode::RateMode;
use crate::kit::progress::Progress;
use crate::kit::sampling::{probe, Point, Run, RunOut, Sample, Sampling};
pub use crate::kit::stats::{Accuracy, Stats};
use crate::kit::study::{Checked, Study};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::model::PaperModel;
use gyrowheel_estimator::PaperEstimator;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which evaluation modes to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModeSel {
    /// One rate at a time, as on the rate table.
    Single,
    /// Both rates at once, as a spacecraft turns.
    Both,
    /// Both modes.
    All,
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
    /// Which modes run: single-axis, both rates at once, or all.
    pub mode: ModeSel,
    /// Rates are drawn uniformly in ±rate_max, rad/s (the table's range).
    pub rate_max: f64,
    /// Quadrature points per spin period of the steady state.
    pub steady_points: usize,
    /// The accuracy the statistics count against (within, required fraction, limit).
    pub accuracy: Accuracy,
    /// Bins of the error histograms (figures).
    pub histogram_bins: usize,
    /// The sweeps of Figs. 3 and 10.
    pub sweep: SweepSettings,
    /// Table 2's settings (the parameter deviations and tilts).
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
    /// Checks every value once (errors name the parameter): the settings
    /// [`Evaluate::run`] takes.
    pub fn check(self) -> Result<Checked<EvalSettings>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    fn validate(&self) -> Result<()> {
        self.table2.validate()?;
        ensure_setting!(self.n >= 1, "n", "n = {}: at least one condition", self.n);
        ensure_setting!(
            self.n <= crate::MAX_CONDITIONS,
            "n",
            "n = {}: at most {} conditions",
            self.n,
            crate::MAX_CONDITIONS
        );
        for (field, count, limit) in [
            ("steady_points", self.steady_points, 65536),
            ("histogram_bins", self.histogram_bins, 10_000),
            ("sweep.points", self.sweep.points, 100_000),
            ("sweep.spins", self.sweep.spins.len(), 64),
            ("table2.spin_points", self.table2.spin_points, 1_000_000),
            ("table2.lambda_points", self.table2.lambda_points, 1_000_000),
            ("table2.tilts_deg", self.table2.tilts_deg.len(), 64),
        ] {
            ensure_setting!(
                count <= limit,
                field,
                "`{field}` = {count}: beyond its limit ({limit})"
            );
        }
        ensure_setting!(
            self.rate_max.is_finite() && self.rate_max > 0.0,
            "rate_max",
            "rate_max = {}: must be finite and > 0 (rad/s)",
            self.rate_max
        );
        ensure_setting!(
            self.steady_points >= 4,
            "steady_points",
            "steady_points = {}: at least 4",
            self.steady_points
        );
        let a = &self.accuracy;
        ensure_setting!(
            a.within.is_finite() && a.within > 0.0,
            "accuracy.within",
            "accuracy.within = {}: must be > 0",
            a.within
        );
        ensure_setting!(
            a.limit.is_finite() && a.limit >= a.within,
            "accuracy.limit",
            "accuracy.limit = {}: must be ≥ accuracy.within",
            a.limit
        );
        ensure_setting!(
            (0.0..=1.0).contains(&a.fraction),
            "accuracy.fraction",
            "accuracy.fraction = {}: must be in [0, 1]",
            a.fraction
        );
        ensure_setting!(
            self.histogram_bins >= 1,
            "histogram_bins",
            "histogram_bins = {}: at least 1",
            self.histogram_bins
        );
        ensure_setting!(
            self.sweep.points >= 2,
            "sweep.points",
            "sweep.points = {}: at least 2",
            self.sweep.points
        );
        ensure_setting!(
            !self.sweep.spins.is_empty(),
            "sweep.spins",
            "sweep.spins: at least one spin rate"
        );
        for &w in &self.sweep.spins {
            ensure_setting!(
                w.is_finite() && w > 0.0,
                "sweep.spins",
                "sweep.spins: {w}: must be a positive spin rate (rad/s)"
            );
        }
        ensure_setting!(
            self.sweep.rate.is_finite(),
            "sweep.rate",
            "sweep.rate = {}: must be finite (rad/s)",
            self.sweep.rate
        );
        Ok(())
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
    /// ω_cx's error with ω_cy alone applied (single-axis only).
    pub cross_in_y_run: Option<Stats>,
}

/// One evaluation mode's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeResult {
    /// `single-axis` or `both-at-once` in the file.
    #[serde(with = "crate::kit::mode::long")]
    pub mode: RateMode,
    /// The mode in words.
    pub description: String,
    /// Random operating conditions evaluated.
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

/// The acceptance statistics (single-axis, the networks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Acceptance {
    /// The mode judged (single-axis).
    #[serde(with = "crate::kit::mode::long")]
    pub mode: RateMode,
    /// The error most conditions must stay within, rad/s.
    pub within: f64,
    /// The fraction of errors that must be within `within`.
    pub required_fraction: f64,
    /// The error no condition may exceed, rad/s.
    pub limit: f64,
    /// On-axis errors counted: ω_cx of the x runs and ω_cy of the y runs.
    pub n_errors: usize,
    /// Fraction of the on-axis errors within `within`.
    pub fraction_within: f64,
    /// The same for the x runs alone.
    pub fraction_within_x: f64,
    /// The same for the y runs alone.
    pub fraction_within_y: f64,
    /// Largest on-axis |error|, rad/s.
    pub max_abs_error: f64,
    /// Largest |error| of the x runs, rad/s.
    pub max_abs_x: f64,
    /// Largest |error| of the y runs, rad/s.
    pub max_abs_y: f64,
    /// On-axis errors beyond `limit`.
    pub n_beyond_limit: usize,
    /// Whether the fraction within reaches `required_fraction` and no error exceeds `limit`.
    pub pass: bool,
    /// The same including the off-axis outputs (true value 0) of each run.
    pub fraction_within_all_outputs: f64,
    /// Largest |error| including the off-axis outputs, rad/s.
    pub max_abs_all_outputs: f64,
    /// What was counted, in words.
    pub definition: String,
}

/// One panel of Fig. 3 / Fig. 10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPanel {
    /// The panel's letter (`a`–`d`, as in [`PANELS`]).
    pub id: String,
    /// The panel's caption.
    pub title: String,
    /// The tilt axis swept (`x`: λ = 0, `y`: λ = 90°) and the error axis shown.
    pub tilt_axis: String,
    /// The error axis shown (`x`: ω_cx, `y`: ω_cy).
    pub error_axis: String,
    /// Errors per spin rate (outer) and tilt (inner), rad/s.
    pub networks: Vec<Vec<f64>>,
    /// Eq. (14)'s errors with design values, per spin rate and tilt, rad/s.
    pub eq14: Vec<Vec<f64>>,
    /// Largest |error| of the networks over the panel, rad/s.
    pub networks_max_abs: f64,
    /// Largest |error| of Eq. (14) over the panel, rad/s.
    pub eq14_max_abs: f64,
    /// Sweep points the networks flagged out of their envelope.
    pub out_of_envelope: usize,
    /// Per tilt, the largest |error| of the networks over the spin rates, rad/s (the
    /// log overlay of Figs. 3 and 10; not in `eval.json`, which holds the errors).
    #[serde(skip)]
    pub networks_max_over_spins: Vec<f64>,
    /// The same for Eq. (14).
    #[serde(skip)]
    pub eq14_max_over_spins: Vec<f64>,
}

/// The sweeps of Figs. 3 and 10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweeps {
    /// Single-axis rate applied, rad/s.
    pub rate: f64,
    /// The spin rates ωs swept, rad/s.
    pub spins: Vec<f64>,
    /// The tilts swept, degrees.
    pub tilt_deg: Vec<f64>,
    /// The four panels, in [`PANELS`] order.
    pub panels: Vec<SweepPanel>,
    /// The sweeps' error table (relative to the output directory).
    pub table: String,
}

/// Everything `eval.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// The file format's name and version (`gyrowheel-eval/1`).
    pub format: String,
    /// The tool that wrote it.
    pub tool: String,
    /// The crate version that wrote it.
    pub version: String,
    /// Seed of the random conditions.
    pub seed: u64,
    /// The model file (path as given) and its training seed.
    pub model: String,
    /// The model's training seed.
    pub model_seed: u64,
    /// The unit's name.
    pub unit: String,
    /// The settings run.
    pub settings: EvalSettings,
    /// Where the conditions were drawn.
    pub sampling: Sampling,
    /// Each mode's result.
    pub modes: Vec<ModeResult>,
    /// Present when the single-axis mode ran.
    pub acceptance: Option<Acceptance>,
    /// The sweeps of Figs. 3 and 10.
    pub sweeps: Sweeps,
    /// Table 2 for the unit's design values.
    pub table2: Table2,
    /// Files written (relative to the output directory).
    pub files: Vec<String>,
}

impl EvalReport {
    /// The result of a mode ([`RateMode::SingleAxis`] or [`RateMode::Both`]).
    pub fn mode(&self, mode: RateMode) -> Option<&ModeResult> {
        self.modes.iter().find(|m| m.mode == mode)
    }
}

fn runs_of(mode: ModeSel) -> Vec<(RateMode, Vec<Run>)> {
    let single = (RateMode::SingleAxis, vec![Run::X, Run::Y]);
    let both = (RateMode::Both, vec![Run::Xy]);
    match mode {
        ModeSel::Single => vec![single],
        ModeSel::Both => vec![both],
        ModeSel::All => vec![single, both],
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

const SINGLE_DESC: &str = "one rate at a time, as on the rate table: ω_cx alone (error of ω_cx), then ω_cy alone (error of ω_cy), at the same condition";
const BOTH_DESC: &str = "ω_cx and ω_cy applied together, as a spacecraft turns; the networks were fitted to single-axis table data, so any coupling of one rate into the other axis' current is not in their model";

/// What the evaluation reads beyond its settings.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// How the model is named in `eval.json` (its file, as given).
    pub model_label: &'a str,
    /// The paper's model (the four networks of Eq. 26) evaluated.
    pub model: &'a PaperModel,
    /// How the unit is named in messages (its file, as given).
    pub unit_label: &'a str,
    /// The unit simulated (its true steady states are the truth).
    pub unit: &'a Unit,
    /// Seed of the random conditions.
    pub seed: u64,
    /// Table 2 when it is already computed for this unit's design values, spin range
    /// and `settings.table2` (it does not depend on the model): the ablation's runs
    /// take the pipeline's instead of computing it again. `None`: computed here.
    pub table2: Option<&'a Table2>,
}

/// The runs of one mode: the conditions, which run of which condition, the outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeRuns {
    /// The mode.
    pub mode: RateMode,
    /// (condition index, run) per output, in order.
    pub jobs: Vec<(usize, Run)>,
    /// The probe's output per job, in the same order.
    pub outs: Vec<RunOut>,
}

/// The evaluation: `eval.json`'s content and the per-condition runs behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// What `eval.json` holds.
    pub report: EvalReport,
    /// The random conditions, in draw order.
    pub conditions: Vec<Sample>,
    /// The runs of each mode.
    pub modes: Vec<ModeRuns>,
    /// The sweep outputs per panel (spin rate outer, tilt inner), in [`PANELS`] order.
    pub sweep_runs: Vec<Vec<RunOut>>,
}

/// The files the report crate writes for an evaluation (relative to its folder).
pub fn eval_files(s: &EvalSettings) -> Vec<String> {
    let mut f: Vec<String> = runs_of(s.mode)
        .iter()
        .map(|(m, _)| table_name(*m).to_string())
        .collect();
    f.push("sweeps.csv".into());
    f.push("table2.csv".into());
    if s.figures {
        f.push("figures/fig3_eq14_error_vs_tilt.png".into());
        f.push("figures/fig10_ann_error_vs_tilt.png".into());
        for (m, _) in runs_of(s.mode) {
            f.push(if m == RateMode::SingleAxis {
                "figures/fig11_histograms_single.png".into()
            } else {
                "figures/fig11_histograms_both.png".into()
            });
        }
    }
    f.push("eval.json".into());
    f
}

/// The error table of a mode.
pub fn table_name(mode: RateMode) -> &'static str {
    if mode == RateMode::SingleAxis {
        "errors_single.csv"
    } else {
        "errors_both.csv"
    }
}

/// The evaluation of a model (model.md §9) with the sweeps of Figs. 3/10 and Table 2:
/// [`EvalSettings`] → [`Checked`] → [`Evaluate::run`] → [`Evaluation`].
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::evaluate::{EvalSettings, Evaluate, Inputs, ModeSel, SweepSettings};
/// use gyrowheel_studies::kit::study::Study;
/// use gyrowheel_studies::table2::Table2Settings;
///
/// // A small synthetic model (no training), ten conditions, a coarse sweep and a
/// // coarse Table 2.
/// let unit = Unit::design();
/// let model = gyrowheel_estimator::synthetic::synthetic_model(3, 6);
/// let s = EvalSettings {
///     n: 10,
///     mode: ModeSel::Single,
///     sweep: SweepSettings { points: 3, spins: vec![157.08], rate: 0.05 },
///     table2: Table2Settings { spin_points: 5, lambda_points: 8, ..Table2Settings::default() },
///     figures: false,
///     ..EvalSettings::default()
/// };
/// let inputs = Inputs {
///     model_label: "model.ron",
///     model: &model,
///     unit_label: "design",
///     unit: &unit,
///     seed: 2017,
///     table2: None,
/// };
/// let e = Evaluate::run(&Evaluate::check(s).unwrap(), &inputs, &gyrowheel_studies::Silent).unwrap();
/// assert_eq!(e.conditions.len(), 10);
/// ```
pub struct Evaluate;

impl Study for Evaluate {
    type Settings = EvalSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = Evaluation;

    fn check(settings: EvalSettings) -> Result<Checked<EvalSettings>> {
        settings.check()
    }

    /// Runs the evaluation in memory; `progress` counts the probes of the random runs.
    fn run(
        s: &Checked<EvalSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<Evaluation> {
        evaluate(s, inputs, progress)
    }
}

fn evaluate(s: &EvalSettings, inp: &Inputs<'_>, progress: &dyn Progress) -> Result<Evaluation> {
    let est = PaperEstimator::from_model(inp.model)
        .with_context(|| format!("{}: cannot compile the model", inp.model_label))?;
    let unit = inp.unit;
    let samp = Sampling::of_model(inp.model, unit, s.rate_max)
        .with_context(|| format!("{} with {}", inp.model_label, inp.unit_label))?;
    let conds = samp.draw(s.n, inp.seed);
    let mode_runs = runs_of(s.mode);
    let total: usize = mode_runs.iter().map(|(_, r)| r.len() * conds.len()).sum();
    progress.start("evaluate", total as u64);
    let mut modes = Vec::new();
    let mut acceptance = None;
    let mut runs_out = Vec::new();
    for (mode, runs) in &mode_runs {
        let jobs: Vec<(usize, Run)> = (0..conds.len())
            .flat_map(|i| runs.iter().map(move |r| (i, *r)))
            .collect();
        let outs: Vec<RunOut> = jobs
            .par_iter()
            .map(|&(i, run)| {
                let o = probe(
                    unit,
                    Some(&est),
                    &Point::of(&conds[i], run),
                    s.steady_points,
                );
                progress.inc(1);
                o
            })
            .collect::<Result<_>>()?;
        let single = *mode == RateMode::SingleAxis;
        let pairs: Vec<(Run, RunOut)> =
            jobs.iter().map(|j| j.1).zip(outs.iter().copied()).collect();
        let networks = errors(&pairs, &s.accuracy, false, single);
        let eq14 = errors(&pairs, &s.accuracy, true, single);
        if single {
            let a = &s.accuracy;
            let all: Vec<f64> = outs
                .iter()
                .flat_map(|o| {
                    let (x, y) = o.net_err();
                    [x, y]
                })
                .collect();
            let all = Stats::of(&all, a);
            let p = &networks.pooled;
            acceptance = Some(Acceptance {
                mode: *mode,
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
            mode: *mode,
            description: if single {
                SINGLE_DESC.into()
            } else {
                BOTH_DESC.into()
            },
            n_conditions: conds.len(),
            out_of_envelope: outs.iter().filter(|o| !o.in_envelope).count(),
            networks,
            eq14,
            table: table_name(*mode).into(),
        });
        runs_out.push(ModeRuns {
            mode: *mode,
            jobs,
            outs,
        });
    }
    progress.finish();

    let (sweeps, sweep_runs) = sweeps(unit, &est, &samp, s)?;
    let table2 = match inp.table2 {
        Some(t)
            if t.settings == s.table2
                && t.rate_b == s.rate_max
                && t.spin_min == unit.envelope.spin_min
                && t.spin_max == unit.envelope.spin_max =>
        {
            t.clone()
        }
        _ => self::table2::table2(unit, &s.table2, s.rate_max)?,
    };
    let report = EvalReport {
        format: "gyrowheel-eval/1".into(),
        tool: "gyrowheel evaluate".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: inp.seed,
        model: inp.model_label.to_string(),
        model_seed: inp.model.seed,
        unit: unit.name.clone(),
        settings: s.clone(),
        sampling: samp,
        modes,
        acceptance,
        sweeps,
        table2,
        files: eval_files(s),
    };
    Ok(Evaluation {
        report,
        conditions: conds,
        modes: runs_out,
        sweep_runs,
    })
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

/// The tilt and rate axes of a sweep panel at tilt φ: (φx, φy, ω_cx, ω_cy).
pub fn panel_point(tilt_axis: &str, err_axis: &str, phi: f64, rate: f64) -> (f64, f64, f64, f64) {
    let (px, py) = if tilt_axis == "x" {
        (phi, 0.0)
    } else {
        (0.0, phi)
    };
    let (wx, wy) = if err_axis == "x" {
        (rate, 0.0)
    } else {
        (0.0, rate)
    };
    (px, py, wx, wy)
}

fn sweeps(
    unit: &Unit,
    est: &PaperEstimator,
    samp: &Sampling,
    s: &EvalSettings,
) -> Result<(Sweeps, Vec<Vec<RunOut>>)> {
    let tilt_deg = linspace(0.0, samp.tilt_max_deg, s.sweep.points);
    let w = s.sweep.rate;
    let mut panels = Vec::new();
    let mut all = Vec::new();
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
                let (phi_x, phi_y, omega_cx, omega_cy) =
                    panel_point(tilt_axis, err_axis, d.to_radians(), w);
                let p = Point {
                    phi_x,
                    phi_y,
                    omega_s: ws,
                    omega_cx,
                    omega_cy,
                };
                probe(unit, Some(est), &p, s.steady_points)
            })
            .collect::<Result<_>>()?;
        let pick = |e: (f64, f64)| if err_axis == "x" { e.0 } else { e.1 };
        let np = tilt_deg.len();
        let mut net = Vec::new();
        let mut lin = Vec::new();
        for chunk in outs.chunks(np) {
            net.push(chunk.iter().map(|o| pick(o.net_err())).collect::<Vec<_>>());
            lin.push(chunk.iter().map(|o| pick(o.eq14_err())).collect::<Vec<_>>());
        }
        let max_abs = |v: &Vec<Vec<f64>>| v.iter().flatten().fold(0.0f64, |m, e| m.max(e.abs()));
        let max_over_spins = |v: &Vec<Vec<f64>>| -> Vec<f64> {
            (0..np)
                .map(|j| v.iter().map(|r| r[j].abs()).fold(0.0f64, f64::max))
                .collect()
        };
        panels.push(SweepPanel {
            id: id.into(),
            title: title.into(),
            tilt_axis: tilt_axis.into(),
            error_axis: err_axis.into(),
            networks_max_abs: max_abs(&net),
            eq14_max_abs: max_abs(&lin),
            networks_max_over_spins: max_over_spins(&net),
            eq14_max_over_spins: max_over_spins(&lin),
            networks: net,
            eq14: lin,
            out_of_envelope: outs.iter().filter(|o| !o.in_envelope).count(),
        });
        all.push(outs);
    }
    Ok((
        Sweeps {
            rate: w,
            spins: s.sweep.spins.clone(),
            tilt_deg,
            panels,
            table: "sweeps.csv".into(),
        },
        all,
    ))
}

impl std::str::FromStr for ModeSel {
    type Err = crate::error::StudyError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "single" => Ok(ModeSel::Single),
            "both" => Ok(ModeSel::Both),
            "all" => Ok(ModeSel::All),
            _ => crate::error::bail_setting!("mode", "mode `{s}`: expected single, both or all"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kit::progress::Silent;

    fn small() -> EvalSettings {
        let mut s = EvalSettings {
            n: 6,
            figures: false,
            ..EvalSettings::default()
        };
        s.sweep.points = 3;
        s.sweep.spins = vec![157.08];
        s.table2.spin_points = 11;
        s.table2.lambda_points = 8;
        s
    }

    #[test]
    fn evaluation_is_deterministic_and_its_statistics_are_of_its_runs() {
        let model = gyrowheel_estimator::synthetic::synthetic_model(3, 6);
        let unit = Unit::design();
        let s = small();
        let inp = Inputs {
            model_label: "m",
            model: &model,
            unit_label: "u",
            unit: &unit,
            seed: 9,
            table2: None,
        };
        let c = s.clone().check().unwrap();
        let a = Evaluate::run(&c, &inp, &Silent).unwrap();
        assert_eq!(a, Evaluate::run(&c, &inp, &Silent).unwrap());
        let single = &a.modes[0];
        assert_eq!(single.mode, RateMode::SingleAxis);
        assert_eq!(single.outs.len(), 2 * s.n);
        // The pooled statistics are those of the on-axis errors of the runs.
        let e: Vec<f64> = single
            .jobs
            .iter()
            .zip(&single.outs)
            .map(|(j, o)| {
                if j.1 == Run::X {
                    o.net_err().0
                } else {
                    o.net_err().1
                }
            })
            .collect();
        let want = Stats::of(&e, &s.accuracy);
        let got = a.report.mode(RateMode::SingleAxis).unwrap().networks.pooled;
        assert_eq!(got.n, want.n);
        assert_eq!(got.max_abs, want.max_abs);
        // The both-at-once runs apply the same conditions' two rates.
        let both = &a.modes[1];
        assert_eq!(both.outs[0].omega_cx, a.conditions[0].w_x);
        assert_eq!(both.outs[0].omega_cy, a.conditions[0].w_y);
        assert_eq!(a.report.files, eval_files(&s));
    }

    #[test]
    fn bad_settings_name_the_parameter() {
        let mut s = small();
        s.n = 0;
        assert!(s.check().unwrap_err().to_string().contains("n = 0"));
        let mut s = small();
        s.accuracy.limit = 0.5e-6;
        assert!(s
            .check()
            .unwrap_err()
            .to_string()
            .contains("accuracy.limit"));
        assert!("both".parse::<ModeSel>().is_ok() && "x".parse::<ModeSel>().is_err());
    }
}
