//! `cargo xtask pipeline [--full | --config assets/pipeline.ron] [--out results]`: reads the
//! pipeline's settings file and every file it names (paths relative to the file),
//! runs `gyrowheel_studies::pipeline::run` with progress bars, and writes the results
//! with `gyrowheel-report`. Each stage is timed.
use crate::progress::Bars;
use crate::settings_file::{named_file, read_ron, read_train, resolve, SettingsFile, UnitFile};
use anyhow::{bail, Context as _, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::CampaignSettings;
use gyrowheel_studies::ablation::AblationSettings;
use gyrowheel_studies::evaluate::EvalSettings;
use gyrowheel_studies::pipeline::{Config, Outcome, StageTime};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask pipeline`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct Args {
    /// Pipeline configuration (RON); default assets/pipeline.ron (the paper's chain in
    /// full, the studies beyond it at a reduced size).
    #[arg(long, conflicts_with = "full")]
    pub config: Option<PathBuf>,
    /// Every study at its full size: the same as `--config assets/pipeline-full.ron`.
    #[arg(long)]
    pub full: bool,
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

/// `assets/pipeline.ron`. Every path in it is relative to the file's directory.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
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
    /// Beyond the paper: the coupled study's settings file; `None` skips it.
    #[serde(default)]
    pub coupled: Option<PathBuf>,
    /// The sensor-noise study's settings file; `None` skips it.
    #[serde(default)]
    pub noise: Option<PathBuf>,
    /// The Monte Carlo over units' settings file; `None` skips it.
    #[serde(default)]
    pub montecarlo: Option<PathBuf>,
    /// The closed-loop campaign beside the steady one on every n-th grid condition;
    /// `None` skips it.
    #[serde(default)]
    pub closed_loop_check: Option<usize>,
    /// The GyroWheel as a gyro (`cargo xtask gyro` settings; its unit, training and
    /// coupled fields are ignored: the pipeline's are used); `None` skips it.
    #[serde(default)]
    pub gyro: Option<PathBuf>,
    /// The pipeline's unit's coupled calibration from a lab-like campaign (the noise
    /// preset's current channel at `dwell` s per test, seeded) beside the clean one;
    /// `None` skips it.
    #[serde(default)]
    pub lab_coupled: Option<gyrowheel_studies::lab_coupled::LabCoupledSettings>,
    /// The datasheet of the pipeline's unit and networks (`cargo xtask datasheet`
    /// settings, inline; its `unit` is not read); `None` skips it.
    #[serde(default)]
    pub datasheet:
        Option<SettingsFile<UnitFile, gyrowheel_studies::study::datasheet::DatasheetSettings>>,
}

fn default_eval_seed() -> u64 {
    500
}

/// Departures from the GA/ANN settings file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainOverrides {
    /// Hidden neurons (the paper: 10; the estimator compiles at most 16).
    pub n_hidden: Option<usize>,
    /// trainbr epochs (the paper: 2000).
    pub trainbr_epochs: Option<u64>,
    /// Restarts per network (the settings file's `restarts`).
    pub restarts: Option<usize>,
}

/// Parses the grid of the configuration: `paper`, `disc`, `sector:N` or a CSV path
/// (relative to the settings file).
pub fn parse_grid(s: &str, file: &Path) -> Result<gyrowheel_ratetable::Grid> {
    if let Some(n) = s.strip_prefix("sector:") {
        let n: usize = n
            .trim()
            .parse()
            .ok()
            .filter(|n| (1..=360).contains(n))
            .with_context(|| {
                format!("grid `{s}`: sector:N needs N = 1 … 360 direction steps over 0 … 90°")
            })?;
        return Ok(gyrowheel_ratetable::grid::sector(n));
    }
    if matches!(s, "paper" | "disc") {
        return crate::campaign::parse_grid(s);
    }
    crate::campaign::parse_grid(&resolve(file, Path::new(s)).display().to_string())
}

/// Reads the pipeline's settings file and everything it names into the studies'
/// configuration (the unit, the training settings with the departures applied, the
/// studies' settings and units). Nothing is created or written.
pub fn load(path: &Path, no_ablation: bool) -> Result<Config> {
    let f: PipelineFile = read_ron(path, "pipeline configuration")?;
    let unit_path = named_file(path, "unit", &f.unit)?;
    let unit = Unit::load(&unit_path)?;
    let train_path = named_file(path, "train", &f.train)?;
    let mut train = read_train(&train_path)?;
    if let Some(n) = f.train_overrides.n_hidden {
        train.n_hidden = n;
    }
    if let Some(e) = f.train_overrides.trainbr_epochs {
        train.trainbr.epochs = e;
    }
    if let Some(r) = f.train_overrides.restarts {
        train.restarts = r;
    }
    if train.n_hidden > gyrowheel_estimator::MAX_HIDDEN {
        bail!(
            "{}: n_hidden = {}: the estimator compiles at most {} hidden neurons",
            path.display(),
            train.n_hidden,
            gyrowheel_estimator::MAX_HIDDEN
        );
    }
    let train = train
        .check()
        .with_context(|| format!("{}: bad settings", train_path.display()))?;
    f.campaign
        .check()
        .with_context(|| format!("{}: campaign", path.display()))?;
    let eval = f
        .eval
        .clone()
        .check()
        .with_context(|| format!("{}: eval", path.display()))?;
    let mut ablation = f.ablation.clone();
    ablation.enabled &= !no_ablation;
    let ablation = ablation
        .check()
        .with_context(|| path.display().to_string())?;
    let grid = parse_grid(&f.grid, path).with_context(|| format!("{}: grid", path.display()))?;
    let coupled = match &f.coupled {
        Some(p) => {
            let cp = named_file(path, "coupled", p)?;
            let f = crate::coupled::load(&cp)?;
            let units = crate::coupled::units(&f.files)?;
            Some((f.settings, units))
        }
        None => None,
    };
    let noise = match &f.noise {
        Some(p) => Some(crate::noise::load(&named_file(path, "noise", p)?)?.settings),
        None => None,
    };
    let montecarlo = match &f.montecarlo {
        Some(p) => Some(crate::montecarlo::load(&named_file(path, "montecarlo", p)?)?.settings),
        None => None,
    };
    let lab_coupled = match f.lab_coupled {
        Some(l) => Some(l.check().with_context(|| path.display().to_string())?),
        None => None,
    };
    let gyro = match &f.gyro {
        Some(p) => Some(crate::gyro::load(&named_file(path, "gyro", p)?)?.settings),
        None => None,
    };
    Ok(Config {
        unit,
        unit_label: unit_path.display().to_string(),
        grid,
        grid_label: f.grid.clone(),
        campaign: f.campaign,
        train,
        train_label: train_path.display().to_string(),
        seed: f.seed,
        eval,
        eval_seed: f.eval_seed,
        ablation,
        coupled,
        noise,
        montecarlo,
        closed_loop_check: f.closed_loop_check,
        gyro,
        lab_coupled,
        datasheet: match f.datasheet {
            Some(d) => Some(
                d.settings
                    .check()
                    .with_context(|| format!("{}: `datasheet`", path.display()))?,
            ),
            None => None,
        },
    })
}

/// Every file a run of the settings file `path` reads (`cfg` its loaded
/// configuration): the settings file, the unit, the training settings, a grid file,
/// and each study's settings file with the files it names.
pub fn inputs(path: &Path, cfg: &Config) -> Result<crate::settings_file::Inputs> {
    let f: PipelineFile = read_ron(path, "pipeline configuration")?;
    let at = |p: &Path| resolve(path, p);
    let mut v: crate::settings_file::Inputs = vec![
        ("--config".into(), path.to_path_buf()),
        ("unit".into(), PathBuf::from(&cfg.unit_label)),
        ("train".into(), PathBuf::from(&cfg.train_label)),
    ];
    if !(matches!(f.grid.as_str(), "paper" | "disc") || f.grid.starts_with("sector:")) {
        v.push(("grid".into(), at(Path::new(&f.grid))));
    }
    // The files each study's settings file names (the configuration holds only what
    // the studies read): its settings file read again.
    if let (Some(p), Some(_)) = (&f.coupled, &cfg.coupled) {
        v.extend(crate::coupled::inputs(
            &at(p),
            &crate::coupled::load(&at(p))?,
        ));
    }
    if let (Some(p), Some(_)) = (&f.noise, &cfg.noise) {
        v.extend(crate::noise::inputs(&at(p), &crate::noise::load(&at(p))?));
    }
    if let (Some(p), Some(_)) = (&f.montecarlo, &cfg.montecarlo) {
        v.extend(crate::montecarlo::inputs(
            &at(p),
            &crate::montecarlo::load(&at(p))?,
        ));
    }
    if let (Some(p), Some(_)) = (&f.gyro, &cfg.gyro) {
        v.extend(crate::gyro::inputs(&at(p), &crate::gyro::load(&at(p))?));
    }
    Ok(v)
}

/// What the command produced.
pub struct Done {
    pub out: PathBuf,
    pub config: Config,
    pub outcome: Outcome,
    pub timings: Vec<StageTime>,
}

/// Runs the pipeline (the command and the workspace tests).
pub fn run(args: Args) -> Result<()> {
    let d = execute(&args)?;
    println!(
        "pipeline: {:.1} s in all -> {}",
        d.timings.iter().map(|t| t.seconds).sum::<f64>(),
        d.out.join("report.md").display()
    );
    Ok(())
}

/// Runs the pipeline and writes its results; returns what it produced.
pub fn execute(args: &Args) -> Result<Done> {
    let config_path = args.config.clone().unwrap_or_else(|| {
        crate::settings_file::default_asset(if args.full {
            "pipeline-full.ron"
        } else {
            "pipeline.ron"
        })
    });
    let cfg = load(&config_path, args.no_ablation)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("results"));
    // The results folder is built beside `out` and swapped in whole at the end (with
    // a manifest naming the run): a failed or interrupted run leaves the previous one.
    let staging = crate::settings_file::output_folder(
        &out,
        "cargo xtask pipeline",
        &inputs(&config_path, &cfg)?,
    )?;
    let bars = Bars::new(args.quiet);
    let outcome = gyrowheel_studies::pipeline::run(&cfg, &bars)?;
    let mut timings = outcome.timings.clone();
    for t in &timings {
        println!("{}: {:.1} s", t.stage, t.seconds);
    }
    let t0 = Instant::now();
    let label = config_path.display().to_string();
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask pipeline",
        Some(cfg.seed),
        vec![
            label.clone(),
            cfg.unit_label.clone(),
            cfg.train_label.clone(),
        ],
        serde_json::json!({
            "unit": cfg.unit.name,
            "grid": cfg.grid_label,
            "conditions": outcome.campaign.points.len(),
            "method": cfg.campaign.method.name(),
            "campaign_ron": cfg.campaign.to_ron(),
            "train": cfg.train.get(),
            "eval": *cfg.eval,
            "eval_seed": cfg.eval_seed,
        }),
    );
    let mut art = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::pipeline::write_pipeline(
        &gyrowheel_report::pipeline::Inputs {
            config_label: &label,
            config: &cfg,
            outcome: &outcome,
            timings: &timings,
        },
        &mut art,
    )?;
    staging.commit()?;
    let t = StageTime {
        stage: "report".into(),
        seconds: t0.elapsed().as_secs_f64(),
    };
    println!("report: {:.1} s", t.seconds);
    timings.push(t);
    Ok(Done {
        out,
        config: cfg,
        outcome,
        timings,
    })
}
