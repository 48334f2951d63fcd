//! The Monte Carlo over units.
//!
//! N units, each with every parameter deviation drawn uniformly in ±`deviation`
//! (model.md §5: up to ±10 % between true and design values); each unit is
//! calibrated on its own simulated rate table (steady method, paper grid, Eq. 20),
//! its own networks trained (the pipeline's GA-ANN settings), and both are
//! evaluated on random operating conditions (single-axis, model.md §9) against the
//! linearized Eq. (14) with design values, which cannot be calibrated. Per unit: the
//! RMS, 95th percentile and maximum of |error|.
//!
//! Every random number is drawn serially before any work starts (deviations from one
//! ChaCha12 stream, conditions from another, training seeds derived from the master
//! seed and the unit index); units are then processed in parallel (rayon) and
//! collected in order, so the output is bit-identical for a seed whatever
//! RAYON_NUM_THREADS is.
use crate::error::{ensure_setting, Context as _, Result};
use crate::kit::progress::Progress;
use crate::kit::sampling::{single_axis_errors, Sample, Sampling};
use crate::kit::seeds::Stream;
use crate::kit::stats::Stats;
use crate::kit::study::{Checked, Study};
use gyrowheel_dynamics::{Deviation, Unit};
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_gaann::TrainSettings;
use gyrowheel_ratetable::{run_campaign, CampaignSettings, Grid, Silent};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Settings (`assets/montecarlo.ron`); every field is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct McSettings {
    /// Number of units.
    pub n_units: usize,
    /// Every deviation is uniform in ±deviation (relative; 0.10 = ±10 %).
    pub deviation: f64,
    /// The master seed: the deviations, the conditions and (with the unit index) the
    /// training seeds derive from it.
    pub seed: u64,
    /// Overrides the GA generations of the training settings (None: as given; the
    /// command line reads them from the settings file's `train`, the pipeline gives
    /// its own).
    pub ga_generations: Option<usize>,
    /// Random conditions per unit (each: ω_cx alone, then ω_cy alone).
    pub n_eval: usize,
    /// Rates uniform in ±rate_max, rad/s.
    pub rate_max: f64,
    /// Draw the Monte Carlo figures (the report reads this; the study computes the same).
    pub figures: bool,
    /// Beyond the paper: each unit's accuracy estimate from its own campaign alone
    /// (`gaann::estimate_accuracy`), beside its true error.
    pub accuracy: bool,
    /// Also calibrate every unit with the paper's method as printed (the training
    /// settings with `baseline: none`, same restarts and seed).
    pub paper_as_printed: bool,
    /// The acceptance of a unit: p95 ≤ `pass_p95` and max ≤ `pass_max` (rad/s,
    /// single-axis, noise-free).
    pub pass_p95: f64,
    /// A unit passes only with max |error| ≤ `pass_max`, rad/s.
    pub pass_max: f64,
}

impl Default for McSettings {
    fn default() -> Self {
        McSettings {
            n_units: 20,
            deviation: 0.10,
            seed: 2017,
            ga_generations: None,
            n_eval: 250,
            rate_max: 0.05,
            figures: true,
            accuracy: true,
            paper_as_printed: false,
            pass_p95: 1e-6,
            pass_max: 2e-6,
        }
    }
}

impl McSettings {
    /// Checks the values once (errors name the parameter): the settings
    /// [`MonteCarloStudy::run`] takes.
    pub fn check(self) -> Result<Checked<McSettings>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    fn validate(&self) -> Result<()> {
        ensure_setting!(self.n_units >= 1, "n_units", "`n_units` must be at least 1");
        ensure_setting!(
            self.n_units <= crate::MAX_UNITS,
            "n_units",
            "`n_units` = {}: at most {}",
            self.n_units,
            crate::MAX_UNITS
        );
        ensure_setting!(
            self.deviation.is_finite() && (0.0..0.5).contains(&self.deviation),
            "deviation",
            "`deviation` = {}: must be in [0, 0.5) (a fraction: 0.10 = ±10 %)",
            self.deviation
        );
        crate::kit::check::check_n_eval(self.n_eval)?;
        crate::kit::check::check_rate_max(self.rate_max)?;
        if let Some(g) = self.ga_generations {
            ensure_setting!(
                g >= 1,
                "ga_generations",
                "`ga_generations` must be at least 1"
            );
        }
        for (name, v) in [("pass_p95", self.pass_p95), ("pass_max", self.pass_max)] {
            ensure_setting!(
                v.is_finite() && v > 0.0 && v <= 1.0,
                format!("{name}"),
                "`{name}` = {v}: must be in (0, 1] rad/s"
            );
        }
        Ok(())
    }
}

/// One unit's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitResult {
    /// The unit's index, 0-based, in draw order.
    pub index: usize,
    /// The unit's name.
    pub name: String,
    /// The unit's fractional deviations from the design (true = design × (1 + deviation)).
    pub deviation: Deviation,
    /// Largest |deviation| of the unit.
    pub max_deviation: f64,
    /// The unit's tuned spin rate (rad/s), if it has one.
    pub tuned_spin_rate: Option<f64>,
    /// Training seed.
    pub train_seed: u64,
    /// Largest RMS residual of the Eq. (20) fits of its campaign, rad/s.
    pub fit_rms_max: f64,
    /// Single-axis errors of Eq. (14) with design values, rad/s.
    pub eq14: Stats,
    /// Single-axis errors of the unit's networks (Eq. 28), rad/s.
    pub networks: Stats,
    /// p95 ≤ pass_p95 and max ≤ pass_max.
    pub pass: bool,
    /// Restarts diagnosed as collapsed over the four networks, and whether a kept
    /// network is one (every restart of it collapsed).
    pub collapsed_restarts: usize,
    /// Whether a kept network is collapsed.
    pub collapsed_kept: bool,
    /// The accuracy estimate from the unit's campaign alone (p95, max; rad/s).
    pub estimated_p95: Option<f64>,
    /// The accuracy estimate's max, rad/s.
    pub estimated_max: Option<f64>,
    /// The estimated max over the networks' true max (not written: it follows from
    /// the file's values).
    #[serde(skip)]
    pub estimate_ratio: Option<f64>,
    /// The paper's method as printed on the same campaign (same restarts and seed).
    pub paper: Option<Stats>,
    /// The accuracy estimate of the paper's method as printed (max, rad/s).
    pub paper_estimated_max: Option<f64>,
    /// Runs whose networks' inputs fell outside the envelope they were trained over.
    pub out_of_envelope: usize,
    /// Wall time (not written: the JSON is bit-identical for a seed).
    #[serde(skip)]
    pub seconds: f64,
}

/// Across units: min, median and max of a per-unit number (the kit's).
pub use crate::kit::stats::Range3;

/// The Monte Carlo.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonteCarlo {
    /// The file format's name and version (`gyrowheel-montecarlo/1`).
    pub format: String,
    /// The tool that wrote it.
    pub tool: String,
    /// The crate version that wrote it.
    pub version: String,
    /// The study's seed.
    pub seed: u64,
    /// The settings run.
    pub settings: McSettings,
    /// GA generations actually used.
    pub ga_generations: usize,
    /// Random conditions per unit.
    pub n_conditions: usize,
    /// One result per unit, in index order.
    pub units: Vec<UnitResult>,
    /// Across units: per-unit p95 and max of |error|.
    pub eq14_p95: Range3,
    /// Across units: the per-unit max |error| of Eq. (14), rad/s.
    pub eq14_max: Range3,
    /// Across units: the per-unit p95 |error| of the networks, rad/s.
    pub networks_p95: Range3,
    /// Across units: the per-unit max |error| of the networks, rad/s.
    pub networks_max: Range3,
    /// Units whose networks' max |error| is below Eq. (14)'s.
    pub networks_better: usize,
    /// Units that pass (p95 ≤ pass_p95 and max ≤ pass_max).
    pub passed: usize,
    /// Units with a kept network that collapsed (every restart of it).
    pub collapsed_kept: usize,
    /// Estimated max / true max across units, and how many units are within a factor
    /// of 2 (0.5 ≤ ratio ≤ 2); the same for the p95.
    pub estimate_ratio: Option<Range3>,
    /// Units whose estimated max is within a factor 2 of the true max.
    pub estimate_within_2x: Option<usize>,
    /// [`MonteCarlo::estimate_within_2x`] as a fraction of the units (not written).
    #[serde(skip)]
    pub estimate_within_2x_fraction: Option<f64>,
    /// The estimated p95 over the true p95 across units.
    pub estimate_ratio_p95: Option<Range3>,
    /// Units whose estimated p95 is within a factor 2 of the true p95.
    pub estimate_within_2x_p95: Option<usize>,
    /// The paper's method as printed: across units, per-unit p95, max, fraction within
    /// the accuracy bound, the units passing, and its estimate's tracking.
    pub paper_p95: Option<Range3>,
    /// The paper's method as printed: per-unit max |error| across units, rad/s.
    pub paper_max: Option<Range3>,
    /// The paper's method as printed: per-unit fraction within the accuracy bound, across units.
    pub paper_within: Option<Range3>,
    /// The paper's method as printed: the units passing.
    pub paper_passed: Option<usize>,
    /// The paper's method as printed: units whose estimated max is within a factor 2 of the true.
    pub paper_estimate_within_2x: Option<usize>,
    /// For reference: Eq. (14) on the design unit itself (no deviation) at the same
    /// conditions: its linearization error alone.
    pub eq14_design_unit: Stats,
}

/// Draws the deviations of `n` units serially (moved to the kit, where the datasheet
/// draws its units too).
pub use crate::kit::units::draw_deviations;

fn ratio_range(units: &[UnitResult], f: impl Fn(&UnitResult) -> Option<f64>) -> Option<Range3> {
    let v: Vec<f64> = units.iter().filter_map(f).collect();
    (!v.is_empty()).then(|| Range3::of(v.into_iter()))
}

fn within_2x(units: &[UnitResult], f: impl Fn(&UnitResult) -> Option<f64>) -> Option<usize> {
    let v: Vec<f64> = units.iter().filter_map(f).collect();
    (!v.is_empty()).then(|| v.iter().filter(|r| (0.5..=2.0).contains(*r)).count())
}

fn max_dev(d: &Deviation) -> f64 {
    [
        d.i_rt, d.i_rs, d.i_gt, d.i_gs, d.i_mt, d.i_mz, d.k_x, d.k_y, d.c_g, d.k_c0, d.kappa,
    ]
    .iter()
    .fold(0.0f64, |a, v| a.max(v.abs()))
}

fn one_unit(
    index: usize,
    dev: &Deviation,
    base: &Unit,
    conds: &[Sample],
    inp: &UnitInputs<'_>,
    seed: u64,
) -> Result<UnitResult> {
    let t0 = Instant::now();
    let name = format!("mc-{:03}", index + 1);
    let unit = base
        .deviated(&name, *dev)
        .with_context(|| format!("unit {name}"))?;
    let camp = run_campaign(&unit, &inp.grid, inp.campaign, &Silent)
        .with_context(|| format!("unit {name}: campaign"))?;
    let train_seed = Stream::MonteCarloTraining.seed_at(seed, index as u64);
    let data = crate::kit::recipe::campaign_data(&camp.fits, &format!("{name}: campaign"));
    let calibrate = |settings: &TrainSettings, label: &str| -> Result<_> {
        let t =
            gyrowheel_gaann::train_paper_model_full(&data, &settings.check()?, train_seed, &Silent)
                .with_context(|| format!("unit {name}: training ({label})"))?;
        // Not available on grids without interior values to hold out: left out.
        let acc = if inp.accuracy {
            gyrowheel_gaann::estimate_accuracy(&data, &t, settings).ok()
        } else {
            None
        };
        let est = PaperEstimator::from_model(&t.model).with_context(|| format!("unit {name}"))?;
        Ok((t, acc, est))
    };
    let (trained, acc, est) = calibrate(inp.train, "default")?;
    let (en, e14, out) = single_axis_errors(
        &unit,
        Some(&est),
        conds,
        gyrowheel_dynamics::steady::DEFAULT_POINTS,
    )
    .with_context(|| format!("unit {name}"))?;
    let (paper, paper_estimated_max) = if inp.paper_as_printed {
        let mut ps = inp.train.clone();
        ps.baseline = gyrowheel_gaann::Baseline::None;
        let (_, pacc, pest) = calibrate(&ps, "paper as printed")?;
        let (ep, _, _) = single_axis_errors(
            &unit,
            Some(&pest),
            conds,
            gyrowheel_dynamics::steady::DEFAULT_POINTS,
        )
        .with_context(|| format!("unit {name}"))?;
        (Some(Stats::plain(&ep)), pacc.map(|a| a.max))
    } else {
        (None, None)
    };
    let networks = Stats::plain(&en);
    let m = &trained.model;
    let nets = [&m.delta_rex, &m.delta_rey, &m.k_tx, &m.k_ty];
    Ok(UnitResult {
        index,
        name,
        deviation: *dev,
        max_deviation: max_dev(dev),
        tuned_spin_rate: unit.truth.tuned_spin_rate(),
        train_seed,
        fit_rms_max: camp
            .fits
            .iter()
            .map(|f| f.rms_x.max(f.rms_y))
            .fold(0.0, f64::max),
        eq14: Stats::plain(&e14),
        pass: networks.p95_abs <= inp.pass.0 && networks.max_abs <= inp.pass.1,
        estimate_ratio: acc.as_ref().map(|a| a.max / networks.max_abs),
        networks,
        collapsed_restarts: nets.iter().map(|n| n.training.collapsed_restarts).sum(),
        collapsed_kept: nets.iter().any(|n| n.training.collapsed),
        estimated_p95: acc.as_ref().map(|a| a.p95),
        estimated_max: acc.as_ref().map(|a| a.max),
        paper,
        paper_estimated_max,
        out_of_envelope: out,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// What the Monte Carlo works on: the base unit whose design values every unit
/// deviates from, and the calibration chain (grid, campaign, training) each unit gets.
pub struct Inputs<'a> {
    /// The base unit: every unit deviates from its design values.
    pub unit: &'a Unit,
    /// The rate-table grid of each unit's campaign.
    pub grid: Grid,
    /// The campaign settings of each unit.
    pub campaign: &'a CampaignSettings,
    /// The training settings of each unit's networks (seeds per unit).
    pub train: &'a TrainSettings,
}

/// What one unit's work needs beyond [`Inputs`].
struct UnitInputs<'a> {
    grid: Grid,
    campaign: &'a CampaignSettings,
    train: &'a TrainSettings,
    accuracy: bool,
    paper_as_printed: bool,
    pass: (f64, f64),
}

/// The Monte Carlo over units: [`McSettings`] → [`Checked`] → [`MonteCarloStudy::run`]
/// → [`MonteCarlo`]. Every unit is calibrated by its own campaign and networks (no
/// estimator is read).
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::kit::study::Study;
/// use gyrowheel_studies::montecarlo::{Inputs, McSettings, MonteCarloStudy};
///
/// // One unit on a two-direction sector, a training of one GA generation and a few
/// // epochs: seconds.
/// let mut train = gyrowheel_gaann::TrainSettings::default();
/// train.ga.population = 4;
/// train.trainbr.epochs = 5;
/// train.restarts = 1;
/// let s = McSettings { n_units: 1, ga_generations: Some(1), n_eval: 5, figures: false, accuracy: false, ..McSettings::default() };
/// let unit = Unit::design();
/// let inputs = Inputs {
///     unit: &unit,
///     grid: gyrowheel_ratetable::grid::sector(1),
///     campaign: &Default::default(),
///     train: &train,
/// };
/// let m = MonteCarloStudy::run(&MonteCarloStudy::check(s).unwrap(), &inputs, &gyrowheel_studies::Silent).unwrap();
/// assert_eq!(m.units.len(), 1);
/// ```
pub struct MonteCarloStudy;

impl Study for MonteCarloStudy {
    type Settings = McSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = MonteCarlo;

    fn check(settings: McSettings) -> Result<Checked<McSettings>> {
        settings.check()
    }

    /// Runs the Monte Carlo; `progress` counts the units.
    fn run(
        s: &Checked<McSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<MonteCarlo> {
        monte_carlo(s, inputs, progress)
    }
}

fn monte_carlo(s: &McSettings, inp: &Inputs<'_>, progress: &dyn Progress) -> Result<MonteCarlo> {
    let mut train = inp.train.clone();
    if let Some(g) = s.ga_generations {
        train.ga.generations = g;
    }
    let uinp = UnitInputs {
        grid: inp.grid.clone(),
        campaign: inp.campaign,
        train: &train,
        accuracy: s.accuracy,
        paper_as_printed: s.paper_as_printed,
        pass: (s.pass_p95, s.pass_max),
    };
    let devs = draw_deviations(s.n_units, s.deviation, s.seed);
    let conds = Sampling::of_unit(inp.unit, s.rate_max)
        .draw(s.n_eval, Stream::MonteCarloConditions.seed(s.seed));
    progress.start("montecarlo", devs.len() as u64);
    let units: Vec<UnitResult> = devs
        .par_iter()
        .enumerate()
        .map(|(i, d)| {
            let r = one_unit(i, d, inp.unit, &conds, &uinp, s.seed);
            progress.inc(1);
            r
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let (_, e14, _) = single_axis_errors(
        inp.unit,
        None,
        &conds,
        gyrowheel_dynamics::steady::DEFAULT_POINTS,
    )?;
    Ok(MonteCarlo {
        eq14_design_unit: Stats::plain(&e14),
        format: "gyrowheel-montecarlo/1".into(),
        tool: "gyrowheel montecarlo".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: s.seed,
        settings: (*s).clone(),
        ga_generations: train.ga.generations,
        n_conditions: conds.len(),
        eq14_p95: Range3::of(units.iter().map(|u| u.eq14.p95_abs)),
        eq14_max: Range3::of(units.iter().map(|u| u.eq14.max_abs)),
        networks_p95: Range3::of(units.iter().map(|u| u.networks.p95_abs)),
        networks_max: Range3::of(units.iter().map(|u| u.networks.max_abs)),
        networks_better: units
            .iter()
            .filter(|u| u.networks.max_abs < u.eq14.max_abs)
            .count(),
        passed: units.iter().filter(|u| u.pass).count(),
        collapsed_kept: units.iter().filter(|u| u.collapsed_kept).count(),
        estimate_ratio: ratio_range(&units, |u| u.estimated_max.map(|e| e / u.networks.max_abs)),
        estimate_within_2x: within_2x(&units, |u| u.estimated_max.map(|e| e / u.networks.max_abs)),
        estimate_within_2x_fraction: within_2x(&units, |u| u.estimate_ratio)
            .map(|w| w as f64 / units.len() as f64),
        estimate_ratio_p95: ratio_range(&units, |u| {
            u.estimated_p95.map(|e| e / u.networks.p95_abs)
        }),
        estimate_within_2x_p95: within_2x(&units, |u| {
            u.estimated_p95.map(|e| e / u.networks.p95_abs)
        }),
        paper_p95: s
            .paper_as_printed
            .then(|| Range3::of(units.iter().filter_map(|u| u.paper.map(|p| p.p95_abs)))),
        paper_max: s
            .paper_as_printed
            .then(|| Range3::of(units.iter().filter_map(|u| u.paper.map(|p| p.max_abs)))),
        paper_within: s
            .paper_as_printed
            .then(|| Range3::of(units.iter().filter_map(|u| u.paper.map(|p| p.frac_within)))),
        paper_passed: s.paper_as_printed.then(|| {
            units
                .iter()
                .filter(|u| {
                    u.paper
                        .is_some_and(|p| p.p95_abs <= s.pass_p95 && p.max_abs <= s.pass_max)
                })
                .count()
        }),
        paper_estimate_within_2x: if s.paper_as_printed {
            within_2x(&units, |u| {
                u.paper_estimated_max
                    .zip(u.paper)
                    .map(|(e, p)| e / p.max_abs)
            })
        } else {
            None
        },
        units,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_setting_is_typed_and_names_its_field() {
        let s = McSettings {
            n_units: 0,
            ..Default::default()
        };
        let e = s.check().unwrap_err();
        assert!(matches!(e, crate::StudyError::Setting { .. }), "{e:?}");
        assert_eq!(e.setting_field(), Some("n_units"));
        assert_eq!(e.to_string(), "`n_units` must be at least 1");
    }

    #[test]
    fn deviations_are_seeded_and_within_bounds() {
        let a = draw_deviations(50, 0.1, 3);
        assert_eq!(a, draw_deviations(50, 0.1, 3));
        assert_ne!(a, draw_deviations(50, 0.1, 4));
        for d in &a {
            assert!(max_dev(d) <= 0.1 && max_dev(d) > 0.0);
        }
        let r = Range3::of([3.0, 1.0, 2.0].into_iter());
        assert_eq!((r.min, r.median, r.max), (1.0, 2.0, 3.0));
    }

    #[test]
    fn a_huge_unit_count_is_refused_by_name() {
        let s = McSettings {
            n_units: MAX_UNITS_FOR_TEST,
            ..McSettings::default()
        };
        assert!(s.check().unwrap_err().to_string().contains("n_units"));
    }

    const MAX_UNITS_FOR_TEST: usize = crate::MAX_UNITS + 1;
}
