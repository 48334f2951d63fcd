//! The whole job in memory: the rate-table campaign (Section 4.2), the training of
//! the four GA-optimized networks (Section 4.3.2), the evaluation (Section 4.3.3), the
//! ablation of the initialization, and, beyond the paper, the coupled study, the
//! sensor-noise study and the Monte Carlo over units. The campaign and the networks
//! of the pipeline's unit are computed once and handed to every study, and every study
//! follows the pipeline's unit, campaign settings and training settings.
use crate::ablation::{Ablation, AblationModel, AblationSettings, AblationStudy};
use crate::coupled::{Study as CoupledStudy, StudySettings as CoupledSettings};
use crate::error::{Context as _, Result};
use crate::evaluate::{EvalSettings, Evaluate, Evaluation};
use crate::kit::mode::RateMode;
use crate::kit::progress::Progress;
use crate::kit::study::{
    Checked, Estimators, NetworksMade, PaperNetworks, Study as _, UnitEstimators,
};
use crate::montecarlo::{McSettings, MonteCarlo, MonteCarloStudy};
use crate::noise::{Noise, NoiseSettings, NoiseStudy};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_gaann::{train_paper_model_full, CampaignData, CheckedSettings, PaperTraining};
use gyrowheel_ratetable::{CampaignResult, CampaignSettings, Grid, MethodComparison};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Everything the pipeline needs, in memory (the command line reads it from
/// `assets/pipeline.ron` and the files it names).
#[derive(Debug, Clone)]
pub struct Config {
    /// The unit (its true values are simulated; its design values feed Eq. 14).
    pub unit: Unit,
    /// How files name the unit (its path, as given).
    pub unit_label: String,
    /// The rate-table grid of the campaign (the paper's, the disc, a sector or a file's).
    pub grid: Grid,
    /// How files name the grid (`paper`, `disc`, `sector:N` or a path).
    pub grid_label: String,
    /// The campaign's settings (its table rates, the steady or closed-loop method).
    pub campaign: CampaignSettings,
    /// The training settings, departures of the pipeline applied, checked by the
    /// caller (the command line checks them once, where it reads them).
    pub train: CheckedSettings,
    /// How files name the training settings (their path, as given).
    pub train_label: String,
    /// Master seed of the training.
    pub seed: u64,
    /// The evaluation's settings (model.md §9), checked.
    pub eval: Checked<EvalSettings>,
    /// Seed of the evaluation's random conditions.
    pub eval_seed: u64,
    /// The ablation's settings, checked.
    pub ablation: Checked<AblationSettings>,
    /// The coupled study with its further units (the pipeline's unit comes first).
    pub coupled: Option<(Checked<CoupledSettings>, Vec<Unit>)>,
    /// The noise study's settings (`None` skips it), checked.
    pub noise: Option<Checked<NoiseSettings>>,
    /// The Monte Carlo study's settings (`None` skips it), checked.
    pub montecarlo: Option<Checked<McSettings>>,
    /// Beyond the paper: the closed-loop campaign (spin and rebalance loops simulated)
    /// beside the steady one on every `n`-th condition of the grid (`None` skips it).
    pub closed_loop_check: Option<usize>,
    /// The GyroWheel as a gyro in time (run last, on the pipeline's unit and networks).
    pub gyro: Option<Checked<crate::dynamic::GyroSettings>>,
    /// The pipeline's unit's coupled calibration from a lab-like campaign beside the
    /// clean one (run after the others; `None` skips it).
    pub lab_coupled: Option<Checked<crate::lab_coupled::LabCoupledSettings>>,
    /// The datasheet of the pipeline's unit and networks (run last; `None` skips it).
    pub datasheet: Option<Checked<crate::study::datasheet::DatasheetSettings>>,
}

/// Wall time of one stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTime {
    /// The stage's name.
    pub stage: String,
    /// Its wall time, s.
    pub seconds: f64,
}

/// What the pipeline produced, in memory.
pub struct Outcome {
    /// The rate-table campaign: the steady currents at every grid test and their Eq. (20) fits.
    pub campaign: CampaignResult,
    /// The campaign's fits as the trainer's data.
    pub data: CampaignData,
    /// The paper's four networks of Eq. (26), trained on the campaign.
    pub training: PaperTraining,
    /// Wall time of the training, s.
    pub train_seconds: f64,
    /// The evaluation of the networks beside Eq. (14) and Eq. (18) exact.
    pub evaluation: Evaluation,
    /// The ablation and its models (`None` unless it ran).
    pub ablation: Option<(Ablation, Vec<AblationModel>)>,
    /// The coupled study (`None` unless it ran).
    pub coupled: Option<CoupledStudy>,
    /// The noise study (`None` unless it ran).
    pub noise: Option<NoiseStudy>,
    /// The Monte Carlo study (`None` unless it ran).
    pub montecarlo: Option<MonteCarlo>,
    /// The closed-loop campaign beside the steady one (reduced grid).
    pub closed_loop: Option<MethodComparison>,
    /// The dynamic study (`None` unless it ran).
    pub gyro: Option<crate::dynamic::GyroStudy>,
    /// The coupled calibration from a lab-like campaign beside the clean one.
    pub lab_coupled: Option<crate::lab_coupled::LabCoupled>,
    /// The datasheet of the pipeline's unit and networks.
    pub datasheet: Option<crate::study::datasheet::Datasheet>,
    /// Every stage's wall time, in run order.
    pub timings: Vec<StageTime>,
    /// The stages' wall time together, s (the report's own excluded).
    pub total_seconds: f64,
    /// What the report states beyond the files' values, computed from the above.
    pub findings: Findings,
}

pub use crate::kit::recipe::training_steps;

/// Runs the pipeline with its stages reported to `progress`.
pub fn run(cfg: &Config, progress: &dyn Progress) -> Result<Outcome> {
    let mut timings = Vec::new();
    let mut stage = |name: &str, t0: Instant| {
        timings.push(StageTime {
            stage: name.to_string(),
            seconds: t0.elapsed().as_secs_f64(),
        });
    };
    let train = &cfg.train;

    // 1. Campaign.
    let t0 = Instant::now();
    let campaign = crate::kit::recipe::campaign(&cfg.unit, &cfg.grid, &cfg.campaign, progress)?;
    stage("campaign", t0);

    // 1b. The closed loop beside the steady method, on every n-th condition.
    let closed_loop = match cfg.closed_loop_check {
        Some(n) => {
            let t0 = Instant::now();
            let grid = Grid::Points(cfg.grid.points().into_iter().step_by(n.max(1)).collect());
            let c = crate::kit::recipe::compare_methods(&cfg.unit, &grid, &cfg.campaign, progress)?;
            stage("closed-loop check", t0);
            Some(c)
        }
        None => None,
    };

    // 2. Training.
    let t0 = Instant::now();
    let data = crate::kit::recipe::campaign_data(&campaign.fits, "campaign.csv");
    progress.start("train (GA-ANN)", training_steps(&cfg.train));
    let training = train_paper_model_full(&data, train, cfg.seed, progress)
        .with_context(|| format!("training (seed {})", cfg.seed))?;
    progress.finish();
    for n in &training.networks {
        for w in &n.warnings {
            progress.note(&format!("warning: {w}"));
        }
    }
    let mut training = training;
    if cfg.train.accuracy.enabled {
        match gyrowheel_gaann::estimate_accuracy(&data, &training, &cfg.train) {
            Ok(a) => training.model.accuracy = Some(a),
            Err(e) => progress.note(&format!("accuracy estimate not available: {e}")),
        }
    }
    let train_seconds = t0.elapsed().as_secs_f64();
    stage("train", t0);
    let est = PaperEstimator::from_model(&training.model)?;

    // 3. Evaluation.
    let t0 = Instant::now();
    let evaluation = Evaluate::run(
        &cfg.eval,
        &crate::evaluate::Inputs {
            model_label: "model.ron",
            model: &training.model,
            unit_label: &cfg.unit_label,
            unit: &cfg.unit,
            seed: cfg.eval_seed,
            table2: None,
        },
        progress,
    )?;
    stage("evaluate", t0);

    // 4. Ablation.
    let ablation = if cfg.ablation.enabled {
        let t0 = Instant::now();
        let a = AblationStudy::run(
            &cfg.ablation,
            &crate::ablation::Inputs {
                data: &data,
                base: &cfg.train,
                seed: cfg.seed,
                unit: &cfg.unit,
                unit_label: &cfg.unit_label,
                eval: &cfg.eval,
                eval_seed: cfg.eval_seed,
                main_model: &training.model,
                main_eval: &evaluation,
                main_seconds: train_seconds,
            },
            progress,
        )?;
        stage("ablation", t0);
        Some(a)
    } else {
        None
    };

    // The pipeline's networks as the studies read them.
    let made = NetworksMade {
        campaign: format!(
            "{} method, {} grid ({} conditions), noise-free",
            cfg.campaign.method.name(),
            cfg.grid_label,
            campaign.points.len()
        ),
        train_settings: cfg.train_label.clone(),
        ga_generations: cfg.train.ga.generations,
        training_seed: cfg.seed,
        full_disc: est.envelope_check().is_full_disc(),
        seconds: train_seconds,
    };
    let nets = [PaperNetworks {
        estimator: &est,
        made: &made,
    }];

    // 5. The coupled study: the pipeline's unit first, with its networks when the
    //    study's table rates are the pipeline's.
    let coupled = match &cfg.coupled {
        Some((cs, others)) => {
            let t0 = Instant::now();
            let reuse = cs.rates == cfg.campaign.rates
                && cfg.campaign.method == gyrowheel_ratetable::Method::Steady
                && matches!(cfg.grid, Grid::Paper)
                && cs.seed == cfg.seed;
            let mut units = vec![UnitEstimators {
                unit: &cfg.unit,
                estimators: Estimators {
                    paper: if reuse { &nets } else { &[] },
                    coupled: None,
                },
            }];
            for u in others.iter().filter(|u| u.name != cfg.unit.name) {
                units.push(UnitEstimators {
                    unit: u,
                    estimators: Estimators::none(),
                });
            }
            let inputs = crate::coupled::Inputs {
                units: &units,
                train: &cfg.train,
            };
            let st = crate::coupled::Coupled::run(cs, &inputs, progress)?;
            stage("coupled", t0);
            Some(st)
        }
        None => None,
    };

    // 6. Sensor noise on the pipeline's unit with the pipeline's networks.
    let noise = match &cfg.noise {
        Some(ns) => {
            let t0 = Instant::now();
            let inputs = crate::noise::Inputs {
                unit: &cfg.unit,
                estimators: Estimators {
                    paper: &nets,
                    coupled: None,
                },
            };
            let st = Noise::run(ns, &inputs, progress)?;
            stage("noise", t0);
            Some(st)
        }
        None => None,
    };

    // 7. Monte Carlo over units deviating from the pipeline's unit.
    let montecarlo = match &cfg.montecarlo {
        Some(ms) => {
            let t0 = Instant::now();
            let m = MonteCarloStudy::run(
                ms,
                &crate::montecarlo::Inputs {
                    unit: &cfg.unit,
                    grid: cfg.grid.clone(),
                    campaign: &cfg.campaign,
                    train: &cfg.train,
                },
                progress,
            )?;
            stage("montecarlo", t0);
            Some(m)
        }
        None => None,
    };

    // 8. The GyroWheel as a gyro: the exact Eq. (18), the pipeline's networks and, when
    //    the coupled study calibrated the pipeline's unit, its coupled estimator.
    let gyro = match &cfg.gyro {
        Some(gs) => {
            let t0 = Instant::now();
            let coupled_est = match coupled
                .as_ref()
                .and_then(|c| c.models.iter().find(|m| m.0 == cfg.unit.name))
            {
                Some((_, m)) => Some(m.compile(std::path::Path::new("coupled"))?),
                None => None,
            };
            let inputs = crate::dynamic::Inputs {
                unit: &cfg.unit,
                estimators: Estimators {
                    paper: &nets,
                    coupled: coupled_est.as_deref(),
                },
            };
            let st = crate::dynamic::Dynamic::run(gs, &inputs, progress)?;
            stage("gyro", t0);
            Some(st)
        }
        None => None,
    };
    // 9. The coupled calibration from a lab-like campaign beside the clean one.
    let lab_coupled = match &cfg.lab_coupled {
        Some(ls) => {
            let t0 = Instant::now();
            let l = crate::lab_coupled::LabCoupledStudy::run(
                ls,
                &crate::lab_coupled::Inputs { unit: &cfg.unit },
                progress,
            )?;
            stage("lab-coupled", t0);
            Some(l)
        }
        None => None,
    };
    // 10. The datasheet of the pipeline's unit with its networks.
    let datasheet = match &cfg.datasheet {
        Some(ds) => {
            let t0 = Instant::now();
            let made = NetworksMade::default();
            let paper = [PaperNetworks {
                estimator: &est,
                made: &made,
            }];
            let d = crate::study::datasheet::DatasheetStudy::run(
                ds,
                &crate::study::datasheet::Inputs {
                    unit: &cfg.unit,
                    estimators: Estimators {
                        paper: &paper,
                        coupled: None,
                    },
                    train: Some(&cfg.train),
                },
                progress,
            )?;
            stage("datasheet", t0);
            Some(d)
        }
        None => None,
    };
    let findings = Findings::of(
        cfg,
        &est,
        &OutcomeParts {
            data: &data,
            training: &training,
            evaluation: &evaluation,
            campaign: &campaign,
            ablation: ablation.as_ref().map(|a| &a.0),
            coupled: coupled.as_ref(),
            closed_loop: closed_loop.as_ref(),
        },
    );
    let total_seconds = timings.iter().map(|t| t.seconds).sum::<f64>();
    Ok(Outcome {
        findings,
        total_seconds,
        campaign,
        data,
        training,
        train_seconds,
        evaluation,
        ablation,
        coupled,
        noise,
        montecarlo,
        closed_loop,
        gyro,
        lab_coupled,
        datasheet,
        timings,
    })
}

/// What the report states about the run beyond the values of its files, computed here
/// so that the report only renders.
#[derive(Debug, Clone, PartialEq)]
pub struct Findings {
    /// Per campaign row, the runtime estimator's coefficients (δ_rex, δ_rey, k_tx,
    /// k_ty: the baseline, if any, plus the network, what Eq. 28 uses).
    pub outputs: Vec<[f64; 4]>,
    /// Per network, R (Pearson) of the full target against [`Findings::outputs`] on
    /// the training, validation and test rows.
    pub full_target_r: Vec<[f64; 3]>,
    /// The same as 1 − R, computed without the cancellation of 1 minus a number that
    /// rounds to 1 (Fig. 9's panels, where R prints as 1.00000000).
    pub full_target_one_minus_r: Vec<[f64; 3]>,
    /// The campaign's cross-axis coupling.
    pub cross: CrossCoupling,
    /// Where the single-axis errors are (`None` without the single-axis mode or a
    /// tilted campaign direction).
    pub where_errors: Option<WhereErrors>,
    /// Max |error(both at once) − error(single-axis)| of the networks per axis (x, y)
    /// over the conditions, rad/s (`None` unless both modes ran).
    pub mode_effect: Option<(f64, f64)>,
    /// What adding the other rate does, against the networks' own error (`None`
    /// unless both modes ran).
    pub coupling: Option<CouplingFinding>,
    /// Both rates at once: the networks' error beside the coupled estimator's (`None`
    /// unless the both-at-once mode ran).
    pub both_rates: Option<BothRates>,
    /// Our Table 2 against the paper's printed cells.
    pub table2: crate::table2::Table2Comparison,
    /// The panels of Figs. 3/10 (indices) where Eq. (14)'s largest error is below the
    /// networks'.
    pub eq14_beats: Vec<usize>,
    /// The largest |error| over every panel of Figs. 3/10: (Eq. 14, the networks),
    /// rad/s.
    pub sweep_max: (f64, f64),
    /// The campaign's largest |table rate|, rad/s.
    pub largest_table_rate: f64,
    /// The restarts of the model's networks and of the ablation.
    pub health: TrainingHealth,
    /// The accuracy estimate from the campaign alone over the true largest
    /// single-axis error (`None` without either).
    pub accuracy_ratio: Option<f64>,
    /// The closed-loop campaign against the steady one (`None` unless it ran).
    pub closed_loop: Option<ClosedLoopFinding>,
    /// The ablation over its seeds and the GA's verdict (`None` unless it ran).
    pub ablation: Option<crate::ablation::AblationSummary>,
}

/// The coupling of the two rates against the networks' own (single-axis) error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingFinding {
    /// Max |error| both at once over max |error| single-axis (the networks').
    pub ratio: f64,
    /// Which of the two is the larger.
    pub dominance: Dominance,
    /// The cross-coupling's rate error per rate ([`CrossCoupling::max_rate_per_rate`])
    /// at the evaluation's largest rate, rad/s.
    pub at_rate_max: f64,
}

/// Which of two errors is the larger, with a factor 2 of margin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dominance {
    /// The networks' own error is more than twice the coupling's.
    OwnError,
    /// The coupling is more than twice the networks' own error.
    Coupling,
    /// Within a factor 2 of each other.
    SameSize,
}

/// Both rates at once: the paper's networks beside the coupled estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BothRates {
    /// The networks' errors with both rates applied (pooled over the axes), on the
    /// evaluation's conditions: their floor in this mode.
    pub networks: crate::Stats,
    /// The coupled study on the pipeline's unit, quadrant, both rates (`None` unless
    /// it ran): Eq. (18) with exact k, δ (the floor of the paper's model form) and the
    /// coupled estimator, max |error|, rad/s.
    pub eq18_exact_max: Option<f64>,
    /// The coupled estimator's max |error| on the same cells, rad/s (`None` unless it ran).
    pub coupled_max: Option<f64>,
}

/// The restarts of the model's networks and of the ablation's runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainingHealth {
    /// Restarts of the model's networks diagnosed collapsed (never kept while a
    /// healthy one exists), of `restarts` (the networks × the restarts setting).
    pub collapsed: usize,
    /// Restarts in all: the networks × the restarts setting.
    pub restarts: usize,
    /// Kept networks that are collapsed (every restart failed).
    pub kept_collapsed: usize,
}

/// Acceptance of the closed-loop campaign against the steady one: |Δδ| in rad/s.
pub const CLOSED_LOOP_MAX_DELTA: f64 = 1e-8;
/// Acceptance of the closed-loop campaign against the steady one: relative |Δk|.
pub const CLOSED_LOOP_MAX_REL_K: f64 = 1e-7;

/// The closed-loop campaign's fits against the steady method's.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopFinding {
    /// Within [`CLOSED_LOOP_MAX_DELTA`] and [`CLOSED_LOOP_MAX_REL_K`].
    pub agree: bool,
    /// Per condition: closed − steady of δ_rex and δ_rey (rad/s), and of k_tx and
    /// k_ty relative to the steady value.
    pub differences: Vec<[f64; 4]>,
}

impl ClosedLoopFinding {
    /// The comparison's verdict and differences.
    pub fn of(c: &MethodComparison) -> ClosedLoopFinding {
        ClosedLoopFinding {
            agree: c.max_abs_delta <= CLOSED_LOOP_MAX_DELTA && c.max_rel_k <= CLOSED_LOOP_MAX_REL_K,
            differences: c
                .closed_loop
                .iter()
                .zip(&c.steady)
                .map(|(a, b)| {
                    [
                        a.delta_rex - b.delta_rex,
                        a.delta_rey - b.delta_rey,
                        (a.k_tx - b.k_tx) / b.k_tx,
                        (a.k_ty - b.k_ty) / b.k_ty,
                    ]
                })
                .collect(),
        }
    }
}

/// The campaign's cross-axis slopes and the rate error per unit off-axis rate they
/// imply through the torque factors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossCoupling {
    /// Max |d i_x/dω| over the x tests, A/(rad/s).
    pub max_cross_x: f64,
    /// Max |d i_y/dω| over the y tests, A/(rad/s).
    pub max_cross_y: f64,
    /// Max of |k_tx·cross_x|, |k_ty·cross_y|: rad/s of error per rad/s of the other
    /// axis' rate.
    pub max_rate_per_rate: f64,
}

/// The networks' on-axis single-axis errors by the angular distance of the
/// condition's tilt direction to the nearest campaign direction, and by tilt.
#[derive(Debug, Clone, PartialEq)]
pub struct WhereErrors {
    /// The campaign's tilt directions, degrees, sorted.
    pub directions: Vec<f64>,
    /// By distance to the nearest direction (degrees): the non-empty bins.
    pub by_distance: Vec<ErrorBin>,
    /// By tilt (degrees, four equal bins up to the campaign's largest tilt): the
    /// non-empty bins.
    pub by_tilt: Vec<ErrorBin>,
}

/// The errors of one bin `[lo, hi)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorBin {
    /// The bin's lower edge (included), degrees.
    pub lo: f64,
    /// The bin's upper edge (excluded), degrees.
    pub hi: f64,
    /// The errors in the bin, rad/s.
    pub stats: crate::Stats,
}

/// 1 − R (Pearson) of `a` and `b`: half the mean squared difference of their
/// standardized values (population normalization), which equals 1 − R and keeps its
/// digits where R rounds to 1. NaN for fewer than two values or a constant one.
fn one_minus_r(a: &[f64], b: &[f64]) -> f64 {
    if a.len() < 2 || a.len() != b.len() {
        return f64::NAN;
    }
    let n = a.len() as f64;
    let z = |v: &[f64]| -> Vec<f64> {
        let m = v.iter().sum::<f64>() / n;
        let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
        v.iter().map(|x| (x - m) / s).collect()
    };
    let (za, zb) = (z(a), z(b));
    0.5 * za
        .iter()
        .zip(&zb)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        / n
}

impl Findings {
    /// The findings of a run.
    pub fn of(cfg: &Config, est: &PaperEstimator, o: &OutcomeParts<'_>) -> Findings {
        let OutcomeParts {
            data,
            training,
            evaluation,
            campaign,
            ..
        } = *o;
        let outputs: Vec<[f64; 4]> = (0..data.n_rows())
            .map(|i| {
                let c = est.coefficients([data.phi_x[i], data.phi_y[i], data.omega_s[i]]);
                [c.delta_rex, c.delta_rey, c.k_tx, c.k_ty]
            })
            .collect();
        let split = &training.split;
        let targets = [&data.delta_rex, &data.delta_rey, &data.k_tx, &data.k_ty];
        let full_target_r = (0..4)
            .map(|k| {
                let r = |rows: &[usize]| {
                    let a: Vec<f64> = rows.iter().map(|&i| targets[k][i]).collect();
                    let b: Vec<f64> = rows.iter().map(|&i| outputs[i][k]).collect();
                    gyrowheel_gaann::pearson(&a, &b)
                };
                [r(&split.train), r(&split.validation), r(&split.test)]
            })
            .collect();
        let full_target_one_minus_r = (0..4)
            .map(|k| {
                let r = |rows: &[usize]| {
                    let a: Vec<f64> = rows.iter().map(|&i| targets[k][i]).collect();
                    let b: Vec<f64> = rows.iter().map(|&i| outputs[i][k]).collect();
                    one_minus_r(&a, &b)
                };
                [r(&split.train), r(&split.validation), r(&split.test)]
            })
            .collect();
        let report = &evaluation.report;
        let cross = cross_coupling(&campaign.fits);
        let mode_effect = mode_effect(evaluation);
        let coupling = match (
            report.mode(RateMode::SingleAxis),
            report.mode(RateMode::Both),
            mode_effect,
        ) {
            (Some(s1), Some(b), Some((dx, dy))) => {
                let (m, c) = (s1.networks.pooled.max_abs, dx.max(dy));
                Some(CouplingFinding {
                    at_rate_max: cross.max_rate_per_rate * report.sampling.rate_max,
                    ratio: b.networks.pooled.max_abs / m,
                    dominance: if c < 0.5 * m {
                        Dominance::OwnError
                    } else if c > 2.0 * m {
                        Dominance::Coupling
                    } else {
                        Dominance::SameSize
                    },
                })
            }
            _ => None,
        };
        let coupled_cell = o.coupled.and_then(|c| {
            c.cells.iter().find(|k| {
                k.unit == cfg.unit.name && k.sector == "quadrant" && k.mode == RateMode::Both
            })
        });
        let both_rates = report.mode(RateMode::Both).map(|b| BothRates {
            networks: b.networks.pooled,
            eq18_exact_max: coupled_cell.map(|k| k.eq18_exact.max_abs),
            coupled_max: coupled_cell.map(|k| k.coupled.max_abs),
        });
        let panels = &report.sweeps.panels;
        let nets = training.model.networks();
        let health = TrainingHealth {
            collapsed: nets.iter().map(|n| n.training.collapsed_restarts).sum(),
            restarts: nets.len() * cfg.train.restarts.max(1),
            kept_collapsed: nets.iter().filter(|n| n.training.collapsed).count(),
        };
        let accuracy_ratio = match (&training.model.accuracy, &report.acceptance) {
            (Some(acc), Some(a)) => Some(acc.max / a.max_abs_error),
            _ => None,
        };
        Findings {
            outputs,
            full_target_r,
            full_target_one_minus_r,
            cross,
            where_errors: where_errors(evaluation, data, &report.settings.accuracy),
            mode_effect,
            coupling,
            both_rates,
            table2: crate::table2::Table2Comparison::of(&report.table2),
            eq14_beats: (0..panels.len())
                .filter(|&k| panels[k].eq14_max_abs < panels[k].networks_max_abs)
                .collect(),
            sweep_max: (
                panels.iter().map(|p| p.eq14_max_abs).fold(0.0, f64::max),
                panels
                    .iter()
                    .map(|p| p.networks_max_abs)
                    .fold(0.0, f64::max),
            ),
            largest_table_rate: cfg
                .campaign
                .rates
                .values()
                .iter()
                .fold(0.0f64, |m, r| m.max(r.abs())),
            health,
            accuracy_ratio,
            closed_loop: o.closed_loop.map(ClosedLoopFinding::of),
            ablation: o
                .ablation
                .map(|a| crate::ablation::AblationSummary::of(a, &cfg.ablation, &cfg.train)),
        }
    }
}

/// The parts of an [`Outcome`] the [`Findings`] read.
#[derive(Clone, Copy)]
pub struct OutcomeParts<'a> {
    /// The campaign's fits as the trainer's data.
    pub data: &'a CampaignData,
    /// The paper's networks.
    pub training: &'a PaperTraining,
    /// The networks' evaluation.
    pub evaluation: &'a Evaluation,
    /// The rate-table campaign.
    pub campaign: &'a CampaignResult,
    /// The ablation (`None` unless it ran).
    pub ablation: Option<&'a Ablation>,
    /// The coupled study (`None` unless it ran).
    pub coupled: Option<&'a CoupledStudy>,
    /// The closed-loop campaign beside the steady one (`None` unless it ran).
    pub closed_loop: Option<&'a MethodComparison>,
}

/// Max |cross slopes| of the campaign and the rate error per unit off-axis rate they
/// imply through the torque factors.
fn cross_coupling(fits: &[gyrowheel_ratetable::FitRow]) -> CrossCoupling {
    let mx = fits.iter().fold(0.0f64, |m, f| m.max(f.cross_x.abs()));
    let my = fits.iter().fold(0.0f64, |m, f| m.max(f.cross_y.abs()));
    let e = fits
        .iter()
        .map(|f| (f.k_tx * f.cross_x).abs().max((f.k_ty * f.cross_y).abs()))
        .fold(0.0f64, f64::max);
    CrossCoupling {
        max_cross_x: mx,
        max_cross_y: my,
        max_rate_per_rate: e,
    }
}

/// Where the single-axis errors are: by the angular distance of the condition's tilt
/// direction to the nearest direction of the campaign grid, and by tilt.
fn where_errors(ev: &Evaluation, d: &CampaignData, acc: &crate::Accuracy) -> Option<WhereErrors> {
    use crate::sample::Run;
    let m = ev.modes.iter().find(|m| m.mode == RateMode::SingleAxis)?;
    let px: Vec<f64> = m.jobs.iter().map(|j| ev.conditions[j.0].phi_x).collect();
    let py: Vec<f64> = m.jobs.iter().map(|j| ev.conditions[j.0].phi_y).collect();
    let ex: Vec<f64> = m.outs.iter().map(|o| o.net_err().0).collect();
    let ey: Vec<f64> = m.outs.iter().map(|o| o.net_err().1).collect();
    let run: Vec<Run> = m.jobs.iter().map(|j| j.1).collect();
    let tilt_max = d
        .phi_x
        .iter()
        .zip(&d.phi_y)
        .map(|(x, y)| x.hypot(*y))
        .fold(0.0f64, f64::max);
    let mut dirs: Vec<f64> = d
        .phi_x
        .iter()
        .zip(&d.phi_y)
        .filter(|(x, y)| x.hypot(**y) > 1e-9 * tilt_max.max(1e-300))
        .map(|(x, y)| y.atan2(*x).to_degrees())
        .collect();
    dirs.sort_by(f64::total_cmp);
    dirs.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    if dirs.is_empty() {
        return None;
    }
    let rows: Vec<(f64, f64, f64)> = (0..px.len())
        .map(|k| {
            let lam = py[k].atan2(px[k]).to_degrees();
            let dist = dirs
                .iter()
                .map(|g| {
                    let mut a = (lam - g).abs() % 360.0;
                    if a > 180.0 {
                        a = 360.0 - a;
                    }
                    a
                })
                .fold(f64::INFINITY, f64::min);
            let e = if run[k] == Run::Y { ey[k] } else { ex[k] };
            (dist, px[k].hypot(py[k]).to_degrees(), e)
        })
        .collect();
    let bin = |lo: f64, hi: f64, keep: &dyn Fn(&(f64, f64, f64)) -> bool| {
        let e: Vec<f64> = rows.iter().filter(|r| keep(r)).map(|r| r.2).collect();
        (!e.is_empty()).then(|| ErrorBin {
            lo,
            hi,
            stats: crate::Stats::of(&e, acc),
        })
    };
    let by_distance = [(0.0, 1.0), (1.0, 3.0), (3.0, 6.0), (6.0, 180.0)]
        .into_iter()
        .filter_map(|(lo, hi)| bin(lo, hi, &|r| r.0 >= lo && r.0 < hi))
        .collect();
    let tm = tilt_max.to_degrees();
    let by_tilt = (0..4)
        .filter_map(|k| {
            let (lo, hi) = (tm * k as f64 / 4.0, tm * (k + 1) as f64 / 4.0);
            bin(lo, hi, &|r| r.1 >= lo && (r.1 < hi || k == 3))
        })
        .collect();
    Some(WhereErrors {
        directions: dirs,
        by_distance,
        by_tilt,
    })
}

/// Max |error(both at once) − error(single-axis)| per axis over the conditions.
fn mode_effect(ev: &Evaluation) -> Option<(f64, f64)> {
    use crate::sample::Run;
    let s = ev.modes.iter().find(|m| m.mode == RateMode::SingleAxis)?;
    let b = ev.modes.iter().find(|m| m.mode == RateMode::Both)?;
    let n = ev.conditions.len();
    let mut ex = vec![f64::NAN; n];
    let mut ey = vec![f64::NAN; n];
    for (j, o) in s.jobs.iter().zip(&s.outs) {
        match j.1 {
            Run::X => ex[j.0] = o.net_err().0,
            Run::Y => ey[j.0] = o.net_err().1,
            Run::Xy => {}
        }
    }
    let (mut dx, mut dy) = (0.0f64, 0.0f64);
    for (j, o) in b.jobs.iter().zip(&b.outs) {
        let (x, y) = o.net_err();
        dx = dx.max((x - ex[j.0]).abs());
        dy = dy.max((y - ey[j.0]).abs());
    }
    Some((dx, dy))
}

#[cfg(test)]
mod one_minus_r_tests {
    use super::one_minus_r;

    #[test]
    fn one_minus_r_is_one_minus_pearson_and_keeps_its_digits_near_one() {
        let a: Vec<f64> = (0..50).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..50)
            .map(|i| (i as f64 * 0.37).sin() + 0.3 * (i as f64 * 1.9).cos())
            .collect();
        let r = gyrowheel_gaann::pearson(&a, &b);
        assert!((one_minus_r(&a, &b) - (1.0 - r)).abs() < 1e-12);
        // Outputs within 1e-9 of the targets: R prints as 1.00000000, 1 − R does not.
        let c: Vec<f64> = (0..50)
            .map(|i| a[i] + 1e-9 * (i as f64 * 2.3).cos())
            .collect();
        let d = one_minus_r(&a, &c);
        assert!(d > 0.0 && d < 1e-15, "{d}");
        assert!(one_minus_r(&a, &a[..]) == 0.0);
        assert!(one_minus_r(&a[..1], &a[..1]).is_nan());
    }
}
