//! The ablation of the initial weights: the GA of the paper (Fig. 6, Table 3) against
//! random (Nguyen–Widrow) and memetic starts, and the paper's method as printed
//! (`baseline: none`) beside the default, all on the same campaign, split and seeds.
//! Every (arm, seed) trains independently from its own seed, so the runs go in
//! parallel and the result is the same at any thread count.
use super::{evaluate, EvalSettings, Evaluation, Inputs as EvalInputs, ModeSel};
use crate::error::{ensure_setting, Context as _, Result};
use crate::kit::progress::{Progress, Silent};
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
    /// Checks the values (errors name the parameter).
    pub fn check(&self) -> Result<()> {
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
    pub init: String,
    pub seed: u64,
    /// Trainings per network (the kept one chosen among them).
    #[serde(default)]
    pub restarts: usize,
    /// Training wall time (all four networks), s.
    pub train_seconds: f64,
    /// Mapped MSE per network (δ_rex, δ_rey, k_tx, k_ty).
    pub mse_mapped: Vec<SplitValues>,
    pub epochs_run: Vec<u64>,
    /// Single-axis rate errors of the networks on the evaluation's conditions.
    pub fraction_within: f64,
    pub max_abs_error: f64,
    pub rms_error: f64,
    /// Restarts diagnosed as collapsed over the four networks, and whether a kept
    /// network is one (every restart of it collapsed).
    #[serde(default)]
    pub collapsed_restarts: usize,
    #[serde(default)]
    pub collapsed_kept: bool,
    /// The accuracy estimate from the campaign alone (max, rad/s), when computed.
    #[serde(default)]
    pub estimated_max: Option<f64>,
    /// Model and evaluation files (relative to the output directory).
    pub model: String,
    pub eval: String,
}

/// `ablation.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ablation {
    pub inits: Vec<String>,
    pub seeds: Vec<u64>,
    pub eval_conditions: usize,
    pub within: f64,
    pub runs: Vec<AblationRun>,
}

/// A model of the ablation and its evaluation (None for the pipeline's own model,
/// which is not trained twice).
pub struct AblationModel {
    /// File stem under `ablation/`, e.g. `random-2018`.
    pub stem: String,
    pub model: PaperModel,
    pub eval: Evaluation,
}

/// What the ablation works on: the pipeline's campaign, settings and own result.
pub struct Inputs<'a> {
    pub data: &'a CampaignData,
    pub base: &'a TrainSettings,
    pub seed: u64,
    pub unit: &'a Unit,
    pub unit_label: &'a str,
    pub eval: &'a EvalSettings,
    pub eval_seed: u64,
    /// The pipeline's own model, its evaluation and training time.
    pub main_model: &'a PaperModel,
    pub main_eval: &'a Evaluation,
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
        .mode("single-axis")
        .map(|m| m.networks.pooled)
        .context("single-axis result missing")
}

/// Runs the ablation; `progress` counts the trainings.
pub fn ablation(
    s: &AblationSettings,
    inp: &Inputs<'_>,
    progress: &dyn Progress,
) -> Result<(Ablation, Vec<AblationModel>)> {
    s.check()?;
    let max_seeds = s.arms.iter().map(|a| a.seeds).max().unwrap_or(0) as u64;
    let seeds: Vec<u64> = (0..max_seeds).map(|k| inp.seed.wrapping_add(k)).collect();
    let mut eval_settings = inp.eval.clone();
    eval_settings.mode = ModeSel::Single;
    eval_settings.figures = false;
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
                &EvalInputs {
                    model_label: &format!("ablation/model-{stem}.ron"),
                    model: &model,
                    unit_label: inp.unit_label,
                    unit: inp.unit,
                    settings: &eval_settings,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arms_without_seeds_are_refused_and_labels_name_the_baseline() {
        let mut s = AblationSettings::default();
        s.arms[0].seeds = 0;
        assert!(s.check().unwrap_err().to_string().contains("seeds = 0"));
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
