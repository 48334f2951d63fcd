//! The ablation of the initial weights: the GA of the paper (Fig. 6, Table 3) against
//! random (Nguyen–Widrow) and memetic starts, and the paper's method as printed
//! (`baseline: none`) beside the default, all on the same campaign, split and seeds.
//! Every (arm, seed) trains independently from its own seed, so the runs go in
//! parallel and the result is the same at any thread count.
use super::{evaluate, EvalSettings, Evaluation, Inputs as EvalInputs, ModeSel};
use crate::error::{ensure_setting, Context as _, Result};
use crate::kit::progress::{Progress, Silent};
use crate::kit::stats::{median, Range3};
use crate::kit::study::{Checked, Study};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::model::{PaperModel, SplitValues};
use gyrowheel_gaann::{train_paper_model_full, CampaignData, Init, TrainSettings};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// One initialization of the ablation and how many seeds it is trained with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AblationArm {
    /// The networks' initialization: GA (the paper's, Fig. 6), Nguyen–Widrow or memetic starts.
    pub init: Init,
    /// Training seeds: seed, seed + 1, …
    pub seeds: usize,
    /// The baseline setting of this arm (default: the training settings'); `Some(none)`
    /// trains the paper's method as printed.
    #[serde(default)]
    pub baseline: Option<gyrowheel_gaann::Baseline>,
    /// Restarts per network of this arm (default: the training settings').
    #[serde(default)]
    pub restarts: Option<usize>,
}

impl AblationArm {
    /// The arm's label in tables and file names.
    pub fn label(&self, base: &TrainSettings) -> String {
        let mut l = match self.baseline {
            Some(b) if b != base.baseline => format!("{}, baseline {}", self.init, b.as_str()),
            _ => self.init.to_string(),
        };
        match self.restarts {
            Some(1) if base.restarts != 1 => l.push_str(", one start"),
            Some(r) if r != base.restarts => l.push_str(&format!(", {r} restarts")),
            _ => {}
        }
        l
    }
}

/// The ablation's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AblationSettings {
    /// Run the ablation (`false` skips it).
    pub enabled: bool,
    /// Initializations compared (the paper's is `ga`) with their seed counts.
    pub arms: Vec<AblationArm>,
}

impl Default for AblationSettings {
    fn default() -> Self {
        let arm = |init, seeds| AblationArm {
            init,
            seeds,
            baseline: None,
            restarts: None,
        };
        AblationSettings {
            enabled: true,
            arms: vec![
                arm(Init::Ga, 5),
                arm(Init::Random, 5),
                arm(Init::Memetic, 1),
            ],
        }
    }
}

impl AblationSettings {
    /// Checks the values once (errors name the parameter): the settings
    /// [`AblationStudy::run`] takes.
    pub fn check(self) -> Result<Checked<AblationSettings>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    fn validate(&self) -> Result<()> {
        if !self.enabled {
            return Ok(());
        }
        ensure_setting!(
            self.arms.len() <= 32,
            "ablation.arms",
            "ablation.arms: at most 32 arms"
        );
        for a in &self.arms {
            ensure_setting!(
                a.seeds >= 1,
                "ablation.arms",
                "ablation.arms: `{}` with seeds = 0: at least one seed (or leave it out)",
                a.init
            );
            ensure_setting!(
                a.seeds <= 100,
                "ablation.arms",
                "ablation.arms: `{}` with seeds = {}: at most 100",
                a.init,
                a.seeds
            );
        }
        Ok(())
    }
}

/// One trained alternative of the ablation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AblationRun {
    /// The arm's label (as in [`Ablation::inits`]).
    pub init: String,
    /// The training seed of this run.
    pub seed: u64,
    /// Trainings per network (the kept one chosen among them).
    #[serde(default)]
    pub restarts: usize,
    /// Training wall time (all four networks), s.
    pub train_seconds: f64,
    /// Mapped MSE per network (δ_rex, δ_rey, k_tx, k_ty).
    pub mse_mapped: Vec<SplitValues>,
    /// Epochs the Levenberg–Marquardt training ran per network (δ_rex, δ_rey, k_tx, k_ty).
    pub epochs_run: Vec<u64>,
    /// Single-axis rate errors of the networks on the evaluation's conditions.
    pub fraction_within: f64,
    /// Largest single-axis rate error of the networks on the evaluation's conditions, rad/s.
    pub max_abs_error: f64,
    /// RMS single-axis rate error of the networks on the evaluation's conditions, rad/s.
    pub rms_error: f64,
    /// Restarts diagnosed as collapsed over the four networks, and whether a kept
    /// network is one (every restart of it collapsed).
    #[serde(default)]
    pub collapsed_restarts: usize,
    /// Whether a kept network is collapsed (every restart of it collapsed).
    #[serde(default)]
    pub collapsed_kept: bool,
    /// The accuracy estimate from the campaign alone (max, rad/s), when computed.
    #[serde(default)]
    pub estimated_max: Option<f64>,
    /// Model and evaluation files (relative to the output directory).
    pub model: String,
    /// The run's evaluation file (relative to the output directory).
    pub eval: String,
}

/// `ablation.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ablation {
    /// The arms' labels, in settings order.
    pub inits: Vec<String>,
    /// Every training seed used.
    pub seeds: Vec<u64>,
    /// Random conditions of each run's evaluation.
    pub eval_conditions: usize,
    /// The accuracy the fraction within counts against, rad/s.
    pub within: f64,
    /// One entry per (arm, seed).
    pub runs: Vec<AblationRun>,
}

/// A model of the ablation and its evaluation (None for the pipeline's own model,
/// which is not trained twice).
pub struct AblationModel {
    /// File stem under `ablation/`, e.g. `random-2018`.
    pub stem: String,
    /// The trained networks (Eq. 26).
    pub model: PaperModel,
    /// Their evaluation (single-axis).
    pub eval: Evaluation,
}

/// What the ablation works on: the pipeline's campaign, settings and own result.
pub struct Inputs<'a> {
    /// The campaign's fits as the trainer's data.
    pub data: &'a CampaignData,
    /// The pipeline's training settings (each arm departs from them).
    pub base: &'a TrainSettings,
    /// The pipeline's training seed: an arm's n seeds are seed, seed + 1, …, seed + n − 1.
    pub seed: u64,
    /// The unit simulated.
    pub unit: &'a Unit,
    /// How files name the unit (its path, as given).
    pub unit_label: &'a str,
    /// The evaluation's settings (each run is evaluated single-axis, no figures).
    pub eval: &'a Checked<EvalSettings>,
    /// Seed of the evaluation's random conditions (the same draws for every run).
    pub eval_seed: u64,
    /// The pipeline's own model, its evaluation and training time.
    pub main_model: &'a PaperModel,
    /// The pipeline's own model's evaluation.
    pub main_eval: &'a Evaluation,
    /// The pipeline's own model's training time, s.
    pub main_seconds: f64,
}

fn mse(m: &PaperModel) -> Vec<SplitValues> {
    m.networks().iter().map(|n| n.metrics.mse_mapped).collect()
}

/// (collapsed restarts over the four networks, a kept network collapsed).
fn collapsed(m: &PaperModel) -> (usize, bool) {
    let n = m.networks();
    (
        n.iter().map(|n| n.training.collapsed_restarts).sum(),
        n.iter().any(|n| n.training.collapsed),
    )
}

fn epochs(m: &PaperModel) -> Vec<u64> {
    m.networks().iter().map(|n| n.training.epochs_run).collect()
}

fn single(e: &Evaluation) -> Result<crate::kit::stats::Stats> {
    e.report
        .mode(super::RateMode::SingleAxis)
        .map(|m| m.networks.pooled)
        .context("single-axis result missing")
}

/// The ablation of the initialization (GA against random and memetic starts):
/// [`AblationSettings`] → [`Checked`] → [`AblationStudy::run`] → ([`Ablation`], the
/// models trained with their evaluations).
///
/// It trains and evaluates one model per arm and seed, each a full training: the
/// example does not run (the pipeline's tests run a reduced one).
///
/// ```no_run
/// use gyrowheel_studies::ablation::{AblationSettings, AblationStudy, Inputs};
/// use gyrowheel_studies::evaluate::EvalSettings;
/// use gyrowheel_studies::kit::study::Study;
/// # fn inputs<'a>(_: &'a gyrowheel_studies::kit::study::Checked<EvalSettings>) -> Inputs<'a> { unimplemented!() }
///
/// let eval = EvalSettings::default().check().unwrap();
/// let inp: Inputs<'_> = inputs(&eval); // the pipeline's campaign, model and evaluation
/// let s = AblationStudy::check(AblationSettings::default()).unwrap();
/// let (ablation, models) = AblationStudy::run(&s, &inp, &gyrowheel_studies::Silent).unwrap();
/// assert!(ablation.runs.len() >= models.len());
/// ```
pub struct AblationStudy;

impl Study for AblationStudy {
    type Settings = AblationSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = (Ablation, Vec<AblationModel>);

    fn check(settings: AblationSettings) -> Result<Checked<AblationSettings>> {
        settings.check()
    }

    /// Runs the ablation; `progress` counts the trainings.
    fn run(
        s: &Checked<AblationSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<(Ablation, Vec<AblationModel>)> {
        ablation(s, inputs, progress)
    }
}

fn ablation(
    s: &AblationSettings,
    inp: &Inputs<'_>,
    progress: &dyn Progress,
) -> Result<(Ablation, Vec<AblationModel>)> {
    let max_seeds = s.arms.iter().map(|a| a.seeds).max().unwrap_or(0) as u64;
    let seeds: Vec<u64> = (0..max_seeds).map(|k| inp.seed.wrapping_add(k)).collect();
    let mut eval_settings: EvalSettings = (**inp.eval).clone();
    eval_settings.mode = ModeSel::Single;
    eval_settings.figures = false;
    // The mode and the figures are not checked values: the settings stay checked.
    let eval_settings = Checked::new(eval_settings);
    // The jobs, in table order; the pipeline's own model is not trained twice.
    let mut jobs = Vec::new();
    for arm in &s.arms {
        let label = arm.label(inp.base);
        for &seed in &seeds[..arm.seeds] {
            let own =
                arm.init == inp.base.init && seed == inp.seed && label == inp.base.init.to_string();
            jobs.push((arm, label.clone(), seed, own));
        }
    }
    progress.start("ablation", jobs.iter().filter(|j| !j.3).count() as u64);
    let done: Vec<(AblationRun, Option<AblationModel>)> = jobs
        .par_iter()
        .map(|(arm, label, seed, own)| -> Result<_> {
            if *own {
                let p = single(inp.main_eval)?;
                return Ok((
                    AblationRun {
                        init: arm.init.to_string(),
                        seed: *seed,
                        restarts: inp.base.restarts,
                        train_seconds: inp.main_seconds,
                        mse_mapped: mse(inp.main_model),
                        epochs_run: epochs(inp.main_model),
                        fraction_within: p.frac_within,
                        max_abs_error: p.max_abs,
                        rms_error: p.rms,
                        collapsed_restarts: collapsed(inp.main_model).0,
                        collapsed_kept: collapsed(inp.main_model).1,
                        estimated_max: inp.main_model.accuracy.as_ref().map(|a| a.max),
                        model: "model.ron".into(),
                        eval: "eval.json".into(),
                    },
                    None,
                ));
            }
            let mut st = inp.base.clone();
            st.init = arm.init;
            if let Some(b) = arm.baseline {
                st.baseline = b;
            }
            if let Some(r) = arm.restarts {
                st.restarts = r;
            }
            let t0 = Instant::now();
            let trained =
                train_paper_model_full(inp.data, &st.check()?, *seed, &gyrowheel_gaann::Silent)
                    .with_context(|| format!("ablation {label}, seed {seed}"))?;
            let mut model = trained.model.clone();
            if st.accuracy.enabled {
                // Not available on grids without interior values to hold out: left out.
                model.accuracy = gyrowheel_gaann::estimate_accuracy(inp.data, &trained, &st).ok();
            }
            let secs = t0.elapsed().as_secs_f64();
            let stem = format!("{}-{seed}", label.replace(", ", "-").replace(' ', "-"));
            let e = evaluate(
                &eval_settings,
                &EvalInputs {
                    model_label: &format!("ablation/model-{stem}.ron"),
                    model: &model,
                    unit_label: inp.unit_label,
                    unit: inp.unit,
                    seed: inp.eval_seed,
                    table2: Some(&inp.main_eval.report.table2),
                },
                &Silent,
            )?;
            let p = single(&e)?;
            progress.inc(1);
            Ok((
                AblationRun {
                    init: label.clone(),
                    seed: *seed,
                    restarts: st.restarts,
                    train_seconds: secs,
                    mse_mapped: mse(&model),
                    epochs_run: epochs(&model),
                    fraction_within: p.frac_within,
                    max_abs_error: p.max_abs,
                    rms_error: p.rms,
                    collapsed_restarts: collapsed(&model).0,
                    collapsed_kept: collapsed(&model).1,
                    estimated_max: model.accuracy.as_ref().map(|a| a.max),
                    model: format!("ablation/model-{stem}.ron"),
                    eval: format!("ablation/eval-{stem}/eval.json"),
                },
                Some(AblationModel {
                    stem,
                    model,
                    eval: e,
                }),
            ))
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let (runs, models): (Vec<_>, Vec<_>) = done.into_iter().unzip();
    Ok((
        Ablation {
            inits: s.arms.iter().map(|a| a.label(inp.base)).collect(),
            seeds,
            eval_conditions: inp.eval.n,
            within: inp.eval.accuracy.within,
            runs,
        },
        models.into_iter().flatten().collect(),
    ))
}

/// The worst error the paper claims to reach, with the factor the acceptance allows:
/// the paper's method "reaches" its claim on this run when every seed's largest
/// single-axis error is at most this, rad/s.
pub const PAPER_CLAIM_LIMIT: f64 = 2.0 * 1e-6;

/// One arm of the ablation over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSpread {
    /// The arm's label (as in `ablation.json`'s `inits`).
    pub label: String,
    /// The arm's initialization.
    pub init: Init,
    /// The arm's baseline (the training settings' unless the arm sets one).
    pub baseline: gyrowheel_gaann::Baseline,
    /// Trainings per network of the first run (at least 1).
    pub restarts: usize,
    /// The runs (seeds) of the arm.
    pub runs: usize,
    /// Over the seeds: the largest single-axis rate error, the RMS and the fraction
    /// within the accuracy (min, nearest-rank median, max).
    pub max_abs_error: Range3,
    /// RMS single-axis rate error over the seeds (min, median, max), rad/s.
    pub rms_error: Range3,
    /// The fraction within the accuracy over the seeds (min, median, max).
    pub fraction_within: Range3,
    /// The median training time over the seeds (mean of the middle two), s.
    pub train_seconds_median: f64,
}

/// How the GA's starts compare with another initialization's of the same baseline and
/// restarts, on the largest single-axis rate error over the seeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaFinding {
    /// The GA's worst seed is better than the other's best: the GA helps.
    BetterAtEverySeed,
    /// The GA's best seed is worse than the other's worst: the GA hurts.
    WorseAtEverySeed,
    /// The spreads overlap: no clear difference at this number of seeds;
    /// `ga_median_lower` says which way the medians lean.
    Overlap {
        /// The GA arm's median is lower (better) than the other's.
        ga_median_lower: bool,
    },
}

/// The answer to "does the GA help?" for one pair of arms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaVerdict {
    /// Index of the GA arm in [`AblationSummary::arms`].
    pub ga: usize,
    /// Index of the other arm (random or memetic starts).
    pub other: usize,
    /// How the GA arm compares with the other.
    pub finding: GaFinding,
}

/// What the ablation found: the spread of every arm over its seeds, the paper's method
/// as printed against its claim, and the GA against the other starts.
#[derive(Debug, Clone, PartialEq)]
pub struct AblationSummary {
    /// Every arm's spread over its seeds, in settings order.
    pub arms: Vec<ArmSpread>,
    /// The first arm that trains the paper's method as printed (GA, no baseline, when
    /// the training settings have one), and whether every one of its seeds reached
    /// [`PAPER_CLAIM_LIMIT`].
    pub paper_arm: Option<(usize, bool)>,
    /// Every GA arm against every random or memetic arm of the same baseline and
    /// restarts, in arm order.
    pub verdicts: Vec<GaVerdict>,
    /// Whether an arm with memetic starts ran.
    pub memetic_run: bool,
    /// Restarts diagnosed collapsed over every run, and the runs that kept a collapsed
    /// network.
    pub collapsed_restarts: usize,
    /// Runs that kept a collapsed network.
    pub collapsed_kept_runs: usize,
}

impl AblationSummary {
    /// The summary of `a`, run with the settings `s` on the training settings `base`.
    pub fn of(a: &Ablation, s: &AblationSettings, base: &TrainSettings) -> AblationSummary {
        let arms: Vec<ArmSpread> = a
            .inits
            .iter()
            .zip(&s.arms)
            .map(|(label, arm)| {
                let rs: Vec<&AblationRun> = a.runs.iter().filter(|r| &r.init == label).collect();
                ArmSpread {
                    label: label.clone(),
                    init: arm.init,
                    baseline: arm.baseline.unwrap_or(base.baseline),
                    restarts: rs.first().map_or(1, |r| r.restarts.max(1)),
                    runs: rs.len(),
                    max_abs_error: Range3::of(rs.iter().map(|r| r.max_abs_error)),
                    rms_error: Range3::of(rs.iter().map(|r| r.rms_error)),
                    fraction_within: Range3::of(rs.iter().map(|r| r.fraction_within)),
                    train_seconds_median: median(rs.iter().map(|r| r.train_seconds)),
                }
            })
            .collect();
        let paper_arm = s
            .arms
            .iter()
            .position(|arm| {
                arm.init == Init::Ga
                    && arm.baseline == Some(gyrowheel_gaann::Baseline::None)
                    && base.baseline != gyrowheel_gaann::Baseline::None
            })
            .filter(|&k| arms.get(k).is_some_and(|a| a.runs > 0))
            .map(|k| (k, arms[k].max_abs_error.max <= PAPER_CLAIM_LIMIT));
        let mut verdicts = Vec::new();
        for (g, ga) in arms.iter().enumerate().filter(|(_, a)| a.init == Init::Ga) {
            for (o, other) in arms.iter().enumerate() {
                if other.init == Init::Ga
                    || other.baseline != ga.baseline
                    || other.restarts != ga.restarts
                    || ga.runs == 0
                    || other.runs == 0
                {
                    continue;
                }
                let (x, y) = (ga.max_abs_error, other.max_abs_error);
                let finding = if x.max < y.min {
                    GaFinding::BetterAtEverySeed
                } else if x.min > y.max {
                    GaFinding::WorseAtEverySeed
                } else {
                    GaFinding::Overlap {
                        ga_median_lower: x.median < y.median,
                    }
                };
                verdicts.push(GaVerdict {
                    ga: g,
                    other: o,
                    finding,
                });
            }
        }
        AblationSummary {
            memetic_run: arms.iter().any(|a| a.init == Init::Memetic && a.runs > 0),
            arms,
            paper_arm,
            verdicts,
            collapsed_restarts: a.runs.iter().map(|r| r.collapsed_restarts).sum(),
            collapsed_kept_runs: a.runs.iter().filter(|r| r.collapsed_kept).count(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(init: &str, seed: u64, max: f64) -> AblationRun {
        AblationRun {
            init: init.into(),
            seed,
            restarts: 1,
            train_seconds: seed as f64,
            mse_mapped: vec![],
            epochs_run: vec![],
            fraction_within: 0.5,
            max_abs_error: max,
            rms_error: max / 4.0,
            collapsed_restarts: 0,
            collapsed_kept: false,
            estimated_max: None,
            model: String::new(),
            eval: String::new(),
        }
    }

    #[test]
    fn the_summary_gives_the_spread_and_the_ga_verdict() {
        let base = TrainSettings {
            baseline: gyrowheel_gaann::Baseline::Physics,
            ..TrainSettings::default()
        };
        let arm = |init| AblationArm {
            init,
            seeds: 2,
            baseline: Some(gyrowheel_gaann::Baseline::None),
            restarts: Some(1),
        };
        let s = AblationSettings {
            enabled: true,
            arms: vec![arm(Init::Ga), arm(Init::Random)],
        };
        let (g, r) = (s.arms[0].label(&base), s.arms[1].label(&base));
        let mk = |ga: [f64; 2], rnd: [f64; 2]| Ablation {
            inits: vec![g.clone(), r.clone()],
            seeds: vec![1, 2],
            eval_conditions: 10,
            within: 1e-6,
            runs: vec![
                run(&g, 1, ga[0]),
                run(&g, 2, ga[1]),
                run(&r, 1, rnd[0]),
                run(&r, 2, rnd[1]),
            ],
        };
        let sum = AblationSummary::of(&mk([1e-6, 3e-6], [4e-6, 5e-6]), &s, &base);
        assert_eq!(sum.arms[0].max_abs_error.min, 1e-6);
        assert_eq!(sum.arms[0].max_abs_error.max, 3e-6);
        // the mean of the two middle training times
        assert_eq!(sum.arms[0].train_seconds_median, 1.5);
        assert_eq!(sum.paper_arm, Some((0, false)));
        assert!(!sum.memetic_run);
        assert_eq!(sum.verdicts.len(), 1);
        assert_eq!(sum.verdicts[0].finding, GaFinding::BetterAtEverySeed);
        let sum = AblationSummary::of(&mk([6e-6, 7e-6], [4e-6, 5e-6]), &s, &base);
        assert_eq!(sum.verdicts[0].finding, GaFinding::WorseAtEverySeed);
        let sum = AblationSummary::of(&mk([1e-6, 7e-6], [4e-6, 5e-6]), &s, &base);
        assert_eq!(
            sum.verdicts[0].finding,
            GaFinding::Overlap {
                ga_median_lower: true
            }
        );
        let sum = AblationSummary::of(&mk([1e-6, 1.5e-6], [4e-6, 5e-6]), &s, &base);
        assert_eq!(sum.paper_arm, Some((0, true)));
    }

    #[test]
    fn arms_without_seeds_are_refused_and_labels_name_the_baseline() {
        let mut s = AblationSettings::default();
        s.arms[0].seeds = 0;
        assert!(s
            .clone()
            .check()
            .unwrap_err()
            .to_string()
            .contains("seeds = 0"));
        s.enabled = false;
        assert!(s.check().is_ok());
        let base = TrainSettings::default();
        let arm = AblationArm {
            init: Init::Random,
            seeds: 1,
            baseline: Some(gyrowheel_gaann::Baseline::Physics),
            restarts: None,
        };
        assert_eq!(arm.label(&base), "random, baseline physics");
        let one = AblationArm {
            restarts: Some(1),
            ..arm.clone()
        };
        assert_eq!(one.label(&base), "random, baseline physics, one start");
        let same = AblationArm {
            restarts: Some(base.restarts),
            ..arm
        };
        assert_eq!(same.label(&base), "random, baseline physics");
    }
}
