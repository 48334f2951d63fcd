//! `cargo xtask montecarlo [--config assets/montecarlo.ron]`: units deviating from the
//! design unit within ±10 %, each calibrated on its own simulated table and evaluated.
use crate::progress::Bars;
use crate::settings_file::{named_file, read_ron, read_train, SettingsFile, TrainFile};
use anyhow::{Context, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::{Checked, Study as _};
use gyrowheel_studies::montecarlo::{Inputs, McSettings, MonteCarloStudy};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask montecarlo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Monte Carlo settings (RON); default assets/montecarlo.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "results-montecarlo")]
    pub out: PathBuf,
    /// Override the number of units.
    #[arg(long)]
    pub units: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

/// A Monte Carlo settings file as loaded: the training file it names (resolved) and
/// the study's checked settings.
pub type McFile = SettingsFile<TrainFile, Checked<McSettings>>;

/// The files the settings file `f` (read from `config`) makes a run read.
pub fn inputs(config: &Path, f: &McFile) -> crate::settings_file::Inputs {
    vec![
        ("Monte Carlo settings".into(), config.to_path_buf()),
        ("train".into(), f.files.train.clone()),
    ]
}

/// Reads the settings file, resolves `train` relative to it (checked to be readable)
/// and checks the settings, once.
pub fn load(path: &Path) -> Result<McFile> {
    let f: SettingsFile<TrainFile, McSettings> = read_ron(path, "Monte Carlo settings")?;
    let train = named_file(path, "train", &f.files.train)?;
    Ok(SettingsFile {
        files: TrainFile { train },
        settings: f
            .settings
            .check()
            .with_context(|| path.display().to_string())?,
    })
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("montecarlo.ron"));
    let file = load(&config)?;
    let train_path = &file.files.train;
    let mut s = file.settings.clone();
    if args.units.is_some() || args.seed.is_some() {
        let mut o = s.into_inner();
        if let Some(n) = args.units {
            o.n_units = n;
        }
        if let Some(seed) = args.seed {
            o.seed = seed;
        }
        s = o.check().context("command-line overrides")?;
    }
    let train = read_train(train_path)?;
    let staging = crate::settings_file::output_folder(
        &args.out,
        "cargo xtask montecarlo",
        &inputs(&config, &file),
    )?;
    let t0 = Instant::now();
    let unit = Unit::design();
    let m = MonteCarloStudy::run(
        &s,
        &Inputs {
            unit: &unit,
            grid: gyrowheel_ratetable::Grid::Paper,
            campaign: &Default::default(),
            train: &train,
        },
        &Bars::new(false),
    )?;
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask montecarlo",
        Some(m.seed),
        vec![
            config.display().to_string(),
            train_path.display().to_string(),
        ],
        serde_json::to_value(&*s)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::montecarlo::write(&m, &mut out)?;
    staging.commit()?;
    eprintln!(
        "montecarlo: {} units, {} pass (p95 <= {:.1e}, max <= {:.1e}); max |error| per unit: Eq. (14) {:.2e}…{:.2e}, networks {:.2e}…{:.2e} rad/s{}{}; {:.1} s -> {}",
        m.units.len(),
        m.passed,
        s.pass_p95,
        s.pass_max,
        m.eq14_max.min,
        m.eq14_max.max,
        m.networks_max.min,
        m.networks_max.max,
        m.estimate_within_2x
            .map(|w| format!("; accuracy estimate within 2x of the true max on {w} units"))
            .unwrap_or_default(),
        m.paper_passed
            .map(|p| format!("; paper as printed: {p} pass"))
            .unwrap_or_default(),
        t0.elapsed().as_secs_f64(),
        args.out.join("montecarlo.md").display()
    );
    Ok(())
}
