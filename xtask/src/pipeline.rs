//! `cargo xtask pipeline [--config assets/pipeline.ron] [--out results]`: the whole
//! job on the paper's settings: the rate-table campaign (Section 4.2), the training of
//! the four GA-optimized networks (Section 4.3.2), the evaluation (Section 4.3.3), the
//! ablation of the initialization (GA against random and memetic), and the
//! reproduction report (`report.md` with figures). Each stage is timed.
//!
//! Paths in the configuration file are relative to the file's own directory.
use anyhow::{bail, Context as _, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::model::{PaperModel, SplitValues};
use gyrowheel_gaann::{
    train_paper_model_full, CampaignData, Event, Init, Observer, PaperTraining, TrainSettings,
};
use gyrowheel_io::Provenance;
use gyrowheel_ratetable::CampaignSettings;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::evaluate::{EvalReport, EvalSettings, ModeSel};

pub mod report;

/// Arguments of `cargo xtask pipeline`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct Args {
    /// Pipeline configuration (RON); default assets/pipeline.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory; default `results`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip the ablation (GA against random and memetic initialization).
    #[arg(long)]
    pub no_ablation: bool,
    /// Hide progress bars even on a terminal.
    #[arg(long)]
    pub quiet: bool,
}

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
}

impl AblationArm {
    /// The arm's label in tables and file names.
    pub fn label(&self, base: &TrainSettings) -> String {
        match self.baseline {
            Some(b) if b != base.baseline => format!("{}, baseline {}", self.init, b.as_str()),
            _ => self.init.to_string(),
        }
    }
}

/// The ablation of the initial weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AblationSettings {
    pub enabled: bool,
    /// Initializations compared (the paper's is `ga`) with their seed counts.
    pub arms: Vec<AblationArm>,
}

impl Default for AblationSettings {
    fn default() -> Self {
        AblationSettings {
            enabled: true,
            arms: vec![
                AblationArm {
                    init: Init::Ga,
                    seeds: 5,
                    baseline: None,
                },
                AblationArm {
                    init: Init::Random,
                    seeds: 5,
                    baseline: None,
                },
                AblationArm {
                    init: Init::Memetic,
                    seeds: 1,
                    baseline: None,
                },
            ],
        }
    }
}

/// `assets/pipeline.ron`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// Unit file (its true values are simulated; its design values feed Eq. 14).
    pub unit: PathBuf,
    /// `paper`, `disc`, `sector:N` (the paper's tilt magnitudes and spin rates with the
    /// directions λ = 0 … 90° in N equal steps; `sector:4` is `paper`) or a CSV of
    /// conditions.
    pub grid: String,
    /// Campaign settings (gyrowheel-ratetable); missing fields take their defaults.
    #[serde(default)]
    pub campaign: CampaignSettings,
    /// GA/ANN settings file (assets/train.ron).
    pub train: PathBuf,
    /// Departures from the settings file (none for the paper's settings).
    #[serde(default)]
    pub train_overrides: TrainOverrides,
    /// Evaluation settings; missing fields take their defaults.
    #[serde(default)]
    pub eval: EvalSettings,
    /// Master seed of the training; the evaluation uses `eval_seed`.
    pub seed: u64,
    #[serde(default = "default_eval_seed")]
    pub eval_seed: u64,
    #[serde(default)]
    pub ablation: AblationSettings,
    /// Beyond the paper (issue 6): the coupled study's settings file (relative to this
    /// file, like every path here); `None` skips it.
    #[serde(default)]
    pub coupled: Option<PathBuf>,
    /// Issue 7: the sensor-noise study's settings file; `None` skips it.
    #[serde(default)]
    pub noise: Option<PathBuf>,
    /// Issue 7: the Monte Carlo over units' settings file; `None` skips it.
    #[serde(default)]
    pub montecarlo: Option<PathBuf>,
}

fn default_eval_seed() -> u64 {
    500
}

impl PipelineConfig {
    /// Reads a configuration; relative paths are made relative to the file's directory.
    pub fn load(path: &Path) -> Result<Self> {
        let mut c: PipelineConfig = crate::settings_file::read_ron(path, "pipeline configuration")?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let fix = |p: &Path| {
            if p.is_relative() {
                base.join(p)
            } else {
                p.to_path_buf()
            }
        };
        c.unit = fix(&c.unit);
        c.train = fix(&c.train);
        c.coupled = c.coupled.as_deref().map(fix);
        c.noise = c.noise.as_deref().map(fix);
        c.montecarlo = c.montecarlo.as_deref().map(fix);
        if !matches!(c.grid.as_str(), "paper" | "disc") && !c.grid.starts_with("sector:") {
            c.grid = fix(Path::new(&c.grid)).display().to_string();
        }
        c.campaign
            .validate()
            .with_context(|| format!("{}: campaign", path.display()))?;
        c.eval
            .check()
            .with_context(|| format!("{}: eval", path.display()))?;
        for a in &c.ablation.arms {
            if c.ablation.enabled && a.seeds == 0 {
                bail!(
                    "{}: ablation.arms: `{}` with seeds = 0: at least one seed (or leave it out)",
                    path.display(),
                    a.init
                );
            }
        }
        Ok(c)
    }
}

/// Departures from the GA/ANN settings file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainOverrides {
    /// Hidden neurons (the paper: 10; the estimator compiles at most 16).
    pub n_hidden: Option<usize>,
    /// trainbr epochs (the paper: 2000).
    pub trainbr_epochs: Option<u64>,
}

impl TrainOverrides {
    /// Applies the overrides to settings read from a file.
    pub fn apply(&self, s: &mut TrainSettings) {
        if let Some(n) = self.n_hidden {
            s.n_hidden = n;
        }
        if let Some(e) = self.trainbr_epochs {
            s.trainbr.epochs = e;
        }
    }
}

/// Parses the grid of the configuration: `paper`, `disc`, `sector:N` or a CSV path.
pub fn parse_grid(s: &str) -> Result<gyrowheel_ratetable::Grid> {
    use gyrowheel_ratetable::grid::{paper_tilts_deg, PAPER_SPIN_RATES};
    use gyrowheel_ratetable::{Grid, GridPoint};
    let Some(n) = s.strip_prefix("sector:") else {
        return crate::campaign::parse_grid(s);
    };
    let n: usize = n
        .trim()
        .parse()
        .ok()
        .filter(|n| (1..=360).contains(n))
        .with_context(|| {
            format!("grid `{s}`: sector:N needs N = 1 … 360 direction steps over 0 … 90°")
        })?;
    let mut tilts = vec![(0.0, 0.0)];
    for &phi in paper_tilts_deg().iter().skip(1) {
        let p = phi.to_radians();
        for k in 0..=n {
            // Exact zeros on the axes, as the paper grid.
            tilts.push(if k == 0 {
                (p, 0.0)
            } else if k == n {
                (0.0, p)
            } else {
                let l = (90.0 * k as f64 / n as f64).to_radians();
                (p * l.cos(), p * l.sin())
            });
        }
    }
    Ok(Grid::Points(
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
    ))
}

/// Wall time of one stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTime {
    pub stage: String,
    pub seconds: f64,
}

/// One trained alternative of the ablation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AblationRun {
    pub init: String,
    pub seed: u64,
    /// Training wall time (all four networks, in parallel), s.
    pub train_seconds: f64,
    /// Mapped MSE per network (δ_rex, δ_rey, k_tx, k_ty).
    pub mse_mapped: Vec<SplitValues>,
    pub epochs_run: Vec<u64>,
    /// Single-axis rate errors of the networks on the evaluation's conditions.
    pub fraction_within: f64,
    pub max_abs_error: f64,
    pub rms_error: f64,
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

/// What the pipeline produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub out: PathBuf,
    pub timings: Vec<StageTime>,
    pub model: PaperModel,
    pub eval: EvalReport,
    pub ablation: Option<Ablation>,
}

/// The default configuration file: assets/pipeline.ron of the current directory, or
/// of the workspace this binary was built from.
fn default_config() -> PathBuf {
    let local = PathBuf::from("assets/pipeline.ron");
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/pipeline.ron")
}

/// One progress bar over the four networks' GA generations and trainbr epochs.
struct TrainBar(indicatif::ProgressBar);

impl Observer for TrainBar {
    fn observe(&mut self, _net: usize, ev: &Event) {
        match ev {
            Event::Generation { .. } | Event::Epoch { .. } => self.0.inc(1),
            _ => {}
        }
    }
}

fn bar(show: bool, len: u64, msg: &str) -> indicatif::ProgressBar {
    if show {
        crate::progress::bar(len, msg)
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// Trains the four networks with a progress bar; returns the training and its time.
fn train(
    data: &CampaignData,
    settings: &TrainSettings,
    seed: u64,
    show: bool,
    label: &str,
) -> Result<(PaperTraining, f64)> {
    let per_net = (settings.ga.generations as u64)
        .saturating_add(settings.trainbr.epochs)
        .saturating_add(2);
    let mut obs = TrainBar(bar(show, per_net.saturating_mul(4), label));
    let t0 = Instant::now();
    let t = train_paper_model_full(data, settings, seed, &mut obs)
        .with_context(|| format!("training ({label}, seed {seed})"))?;
    let secs = t0.elapsed().as_secs_f64();
    obs.0.finish_and_clear();
    Ok((t, secs))
}

fn write_model(path: &Path, model: &PaperModel, inputs: Vec<String>) -> Result<()> {
    let text = gyrowheel_gaann::model_to_ron(model)?;
    gyrowheel_io::write_atomic(path, text.as_bytes())?;
    let config: serde_json::Map<String, serde_json::Value> = model
        .settings
        .iter()
        .map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone())))
        .collect();
    Provenance {
        tool: "gyrowheel xtask pipeline (train)".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(model.seed),
        inputs,
        config: serde_json::Value::Object(config),
    }
    .write_for(path)?;
    Ok(())
}

/// The campaign's fits as the trainer's data (Eq. 20 results → the targets of Eq. 26).
pub fn campaign_data(fits: &[gyrowheel_ratetable::FitRow], source: &str) -> CampaignData {
    CampaignData {
        source: source.to_string(),
        phi_x: fits.iter().map(|f| f.phi_x).collect(),
        phi_y: fits.iter().map(|f| f.phi_y).collect(),
        omega_s: fits.iter().map(|f| f.omega_s).collect(),
        delta_rex: fits.iter().map(|f| f.delta_rex).collect(),
        delta_rey: fits.iter().map(|f| f.delta_rey).collect(),
        k_tx: fits.iter().map(|f| f.k_tx).collect(),
        k_ty: fits.iter().map(|f| f.k_ty).collect(),
    }
}

/// Runs the pipeline (the command and the workspace tests).
pub fn run(args: Args) -> Result<()> {
    let o = execute(&args)?;
    println!(
        "pipeline: {:.1} s in all -> {}",
        o.timings.iter().map(|t| t.seconds).sum::<f64>(),
        o.out.display()
    );
    Ok(())
}

/// Runs the pipeline and returns what it produced.
pub fn execute(args: &Args) -> Result<Outcome> {
    let config_path = args.config.clone().unwrap_or_else(default_config);
    let cfg = PipelineConfig::load(&config_path)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("results"));
    let show = !args.quiet;
    std::fs::create_dir_all(&out)
        .with_context(|| format!("{}: cannot create the output directory", out.display()))?;
    let unit = Unit::load(&cfg.unit)?;
    let mut train_settings = crate::train::read_settings(&cfg.train)?;
    cfg.train_overrides.apply(&mut train_settings);
    if train_settings.n_hidden > gyrowheel_estimator::MAX_HIDDEN {
        bail!(
            "{}: n_hidden = {}: the estimator compiles at most {} hidden neurons",
            config_path.display(),
            train_settings.n_hidden,
            gyrowheel_estimator::MAX_HIDDEN
        );
    }
    train_settings
        .check()
        .with_context(|| format!("{}: bad settings", cfg.train.display()))?;
    let mut timings = Vec::new();
    let stage = |name: &str, t0: Instant, timings: &mut Vec<StageTime>| {
        let s = t0.elapsed().as_secs_f64();
        println!("{name}: {s:.1} s");
        timings.push(StageTime {
            stage: name.to_string(),
            seconds: s,
        });
    };

    // 1. Campaign.
    let t0 = Instant::now();
    let grid = parse_grid(&cfg.grid).with_context(|| format!("{}: grid", config_path.display()))?;
    let camp = if show {
        crate::campaign::campaign_with_bar(&unit, &grid, &cfg.campaign)?
    } else {
        gyrowheel_ratetable::run_campaign(
            &unit,
            &grid,
            &cfg.campaign,
            &gyrowheel_ratetable::Silent,
        )?
    };
    let prov = Provenance {
        tool: "gyrowheel xtask pipeline (campaign)".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(cfg.campaign.seed),
        inputs: vec![
            config_path.display().to_string(),
            cfg.unit.display().to_string(),
        ],
        config: serde_json::json!({
            "unit": unit.name, "grid": grid.name(), "conditions": camp.points.len(),
            "method": cfg.campaign.method.name(), "settings_ron": cfg.campaign.to_ron(),
        }),
    };
    crate::campaign::write_outputs(&out, &camp, &prov)?;
    stage("campaign", t0, &mut timings);

    // 2. Training (the paper's GA-optimized networks).
    let t0 = Instant::now();
    let campaign_csv = out.join("campaign.csv");
    let data = campaign_data(&camp.fits, &campaign_csv.display().to_string());
    let (trained, main_train_secs) =
        train(&data, &train_settings, cfg.seed, show, "train (GA-ANN)")?;
    let model_path = out.join("model.ron");
    write_model(
        &model_path,
        &trained.model,
        vec![
            campaign_csv.display().to_string(),
            cfg.train.display().to_string(),
        ],
    )?;
    for n in &trained.networks {
        for w in &n.warnings {
            eprintln!("warning: {w}");
        }
    }
    stage("train", t0, &mut timings);

    // 3. Evaluation (reads the model back from its file, as a user would).
    let t0 = Instant::now();
    let loaded = gyrowheel_estimator::load_estimator(&model_path)?;
    let eval = crate::evaluate::evaluate(&crate::evaluate::Inputs {
        model_path: &model_path,
        model: &loaded.model,
        unit_path: &cfg.unit,
        unit: &unit,
        settings: &cfg.eval,
        seed: cfg.eval_seed,
        out: &out,
        progress: show,
    })?;
    stage("evaluate", t0, &mut timings);
    if show {
        crate::evaluate::print_summary(&eval);
    }

    // 4. Ablation: the initialization of the weights.
    let ablation = if cfg.ablation.enabled && !args.no_ablation {
        let t0 = Instant::now();
        let a = ablation(
            &cfg,
            &data,
            &train_settings,
            &unit,
            &out,
            &model_path,
            &eval,
            &trained,
            main_train_secs,
            show,
        )?;
        stage("ablation", t0, &mut timings);
        Some(a)
    } else {
        None
    };

    // 5. Report (numbers read back from the files).
    let t0 = Instant::now();
    report::write(&report::Inputs {
        out: &out,
        config_path: &config_path,
        config: &cfg,
        unit: &unit,
        model_path: &model_path,
        data: &data,
        training: &trained,
        timings: &timings,
        ablation: ablation.is_some(),
    })?;
    stage("report", t0, &mut timings);

    // 6. Beyond the paper: the coupled study, appended to the report.
    if let Some(cp) = &cfg.coupled {
        let t0 = Instant::now();
        let (settings, base) = crate::coupled::load_settings(cp)?;
        let dir = out.join("coupled");
        let say = |m: &str| {
            if show {
                eprintln!("  coupled: {m}");
            }
        };
        let st = crate::coupled::study(&settings, &base, &say)?;
        crate::coupled::write_outputs(&st, &settings, cp, &dir)?;
        let rp = out.join("report.md");
        let mut text = std::fs::read_to_string(&rp)
            .with_context(|| format!("{}: cannot read", rp.display()))?;
        text.push('\n');
        text.push_str(&crate::coupled::markdown(&st, &settings));
        text.push_str("Files: `coupled/coupled.json`, the coupled model files `coupled/model-<unit>.ron` (read by `cargo xtask estimate`).\n");
        gyrowheel_io::write_atomic(&rp, text.as_bytes())?;
        stage("coupled", t0, &mut timings);
    }
    // 7. Issue 7: sensor noise and unit-to-unit spread, appended to the report with
    // their figures (image links made relative to the report).
    let mut appendix = String::new();
    if let Some(np) = &cfg.noise {
        let t0 = Instant::now();
        let ns = crate::noise::NoiseSettings::load(np)?;
        let st = crate::noise::study(&ns, &|_, _, _| {})?;
        let dir = out.join("noise");
        crate::noise::write(&st, &dir, np)?;
        appendix.push_str(&crate::noise::markdown(&st).replace("](noise_", "](noise/noise_"));
        stage("noise", t0, &mut timings);
    }
    if let Some(mp) = &cfg.montecarlo {
        let t0 = Instant::now();
        let ms = crate::montecarlo::McSettings::load(mp)?;
        let m = crate::montecarlo::monte_carlo(&ms, &|_, _| {})?;
        let dir = out.join("montecarlo");
        crate::montecarlo::write(&m, &dir, mp)?;
        appendix.push_str(
            &crate::montecarlo::markdown(&m)
                .replace("](montecarlo.png)", "](montecarlo/montecarlo.png)"),
        );
        stage("montecarlo", t0, &mut timings);
    }
    if !appendix.is_empty() {
        let rp = out.join("report.md");
        let mut text = std::fs::read_to_string(&rp)
            .with_context(|| format!("{}: cannot read", rp.display()))?;
        text.push('\n');
        text.push_str(&appendix);
        gyrowheel_io::write_atomic(&rp, text.as_bytes())?;
    }
    let tj = out.join("timings.json");
    gyrowheel_io::write_atomic(&tj, serde_json::to_string_pretty(&timings)?.as_bytes())?;
    Ok(Outcome {
        out,
        timings,
        model: loaded.model,
        eval,
        ablation,
    })
}

#[allow(clippy::too_many_arguments)]
fn ablation(
    cfg: &PipelineConfig,
    data: &CampaignData,
    base: &TrainSettings,
    unit: &Unit,
    out: &Path,
    main_model: &Path,
    main_eval: &EvalReport,
    main: &PaperTraining,
    main_seconds: f64,
    show: bool,
) -> Result<Ablation> {
    let dir = out.join("ablation");
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let max_seeds = cfg.ablation.arms.iter().map(|a| a.seeds).max().unwrap_or(0) as u64;
    let seeds: Vec<u64> = (0..max_seeds).map(|k| cfg.seed.wrapping_add(k)).collect();
    let mut eval_settings = cfg.eval.clone();
    eval_settings.mode = ModeSel::Single;
    eval_settings.figures = false;
    let rel = |p: &Path| p.strip_prefix(out).unwrap_or(p).display().to_string();
    let mse = |m: &PaperModel| {
        m.networks()
            .iter()
            .map(|n| n.metrics.mse_mapped)
            .collect::<Vec<_>>()
    };
    let epochs = |m: &PaperModel| {
        m.networks()
            .iter()
            .map(|n| n.training.epochs_run)
            .collect::<Vec<_>>()
    };
    let mut runs = Vec::new();
    for arm in &cfg.ablation.arms {
        let init = arm.init;
        let label = arm.label(base);
        let file_label = label.replace(", ", "-").replace(' ', "-");
        for &seed in &seeds[..arm.seeds] {
            let single = |e: &EvalReport| {
                e.mode("single-axis")
                    .map(|m| m.networks.pooled)
                    .context("single-axis result missing")
            };
            if init == base.init && seed == cfg.seed && label == base.init.to_string() {
                // The pipeline's own model: not trained twice.
                let p = single(main_eval)?;
                runs.push(AblationRun {
                    init: init.to_string(),
                    seed,
                    train_seconds: main_seconds,
                    mse_mapped: mse(&main.model),
                    epochs_run: epochs(&main.model),
                    fraction_within: p.frac_within,
                    max_abs_error: p.max_abs,
                    rms_error: p.rms,
                    model: rel(main_model),
                    eval: "eval.json".into(),
                });
                continue;
            }
            let mut s = base.clone();
            s.init = init;
            if let Some(b) = arm.baseline {
                s.baseline = b;
            }
            let (t, secs) = train(data, &s, seed, show, &format!("ablation {label} {seed}"))?;
            let mp = dir.join(format!("model-{file_label}-{seed}.ron"));
            write_model(
                &mp,
                &t.model,
                vec![
                    out.join("campaign.csv").display().to_string(),
                    cfg.train.display().to_string(),
                ],
            )?;
            let ed = dir.join(format!("eval-{file_label}-{seed}"));
            let e = crate::evaluate::evaluate(&crate::evaluate::Inputs {
                model_path: &mp,
                model: &t.model,
                unit_path: &cfg.unit,
                unit,
                settings: &eval_settings,
                seed: cfg.eval_seed,
                out: &ed,
                progress: false,
            })?;
            let p = single(&e)?;
            runs.push(AblationRun {
                init: label.clone(),
                seed,
                train_seconds: secs,
                mse_mapped: mse(&t.model),
                epochs_run: epochs(&t.model),
                fraction_within: p.frac_within,
                max_abs_error: p.max_abs,
                rms_error: p.rms,
                model: rel(&mp),
                eval: rel(&ed.join("eval.json")),
            });
        }
    }
    let a = Ablation {
        inits: cfg.ablation.arms.iter().map(|a| a.label(base)).collect(),
        seeds,
        eval_conditions: cfg.eval.n,
        within: cfg.eval.accuracy.within,
        runs,
    };
    let p = out.join("ablation.json");
    gyrowheel_io::write_atomic(&p, serde_json::to_string_pretty(&a)?.as_bytes())?;
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sector_4_is_the_paper_grid_and_bad_sectors_are_refused() {
        let a = parse_grid("sector:4").unwrap().points();
        let b = gyrowheel_ratetable::Grid::Paper.points();
        assert_eq!(a.len(), 287);
        assert_eq!(a.len(), b.len());
        for (p, q) in a.iter().zip(&b) {
            assert!(
                (p.phi_x - q.phi_x).abs() < 1e-15
                    && (p.phi_y - q.phi_y).abs() < 1e-15
                    && p.omega_s == q.omega_s
            );
        }
        assert_eq!(
            parse_grid("sector:8").unwrap().points().len(),
            (1 + 8 * 9) * 7
        );
        for bad in ["sector:0", "sector:x", "sector:-2"] {
            assert!(parse_grid(bad).is_err(), "{bad}");
        }
    }
}
