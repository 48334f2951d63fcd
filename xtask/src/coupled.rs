//! `cargo xtask coupled [--config assets/coupled.ron] --out DIR`: the coupled study
//! (gyrowheel-studies) on the units the settings name.
use crate::progress::Bars;
use crate::settings_file::{named_file, read_ron, read_train, SettingsFile, UnitsTrainFiles};
use anyhow::{ensure, Context as _, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::coupled::{Coupled, Inputs, StudySettings};
use gyrowheel_studies::kit::study::{Checked, Estimators, Study as _, UnitEstimators};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask coupled`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study settings (RON); default assets/coupled.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "results-coupled")]
    pub out: PathBuf,
}

/// A coupled-study settings file as loaded: the unit and training files it names
/// (resolved) and the study's checked settings.
pub type CoupledFile = SettingsFile<UnitsTrainFiles, Checked<StudySettings>>;

/// Reads the settings file, resolves the unit and training files relative to it
/// (checked to be readable) and checks the settings, once.
pub fn load(path: &Path) -> Result<CoupledFile> {
    let f: SettingsFile<UnitsTrainFiles, StudySettings> = read_ron(path, "coupled-study settings")?;
    let files = resolve_units_train(path, &f.files)?;
    let settings = f
        .settings
        .check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(SettingsFile { files, settings })
}

/// The unit files (1 to 64) and the training file a settings file `path` names,
/// resolved and checked to be readable (the messages name the file and the field).
pub fn resolve_units_train(path: &Path, f: &UnitsTrainFiles) -> Result<UnitsTrainFiles> {
    Ok(UnitsTrainFiles {
        units: resolve_units(path, &f.units)?,
        train: named_file(path, "train", &f.train)?,
    })
}

/// The unit files (1 to 64) a settings file `path` names in `units`, resolved and
/// checked to be readable.
pub fn resolve_units(path: &Path, units: &[PathBuf]) -> Result<Vec<PathBuf>> {
    ensure!(
        !units.is_empty(),
        "{}: `units` must name at least one unit file",
        path.display()
    );
    ensure!(
        units.len() <= 64,
        "{}: `units`: at most 64 unit files",
        path.display()
    );
    units.iter().map(|u| named_file(path, "units", u)).collect()
}

/// The files the settings file `f` (read from `config`) makes a run read.
pub fn inputs(config: &Path, f: &CoupledFile) -> crate::settings_file::Inputs {
    let mut v = vec![("coupled settings".to_string(), config.to_path_buf())];
    v.extend(
        f.files
            .units
            .iter()
            .map(|u| ("unit".to_string(), u.clone())),
    );
    v.push(("train".into(), f.files.train.clone()));
    v
}

/// The units the settings file names, loaded.
pub fn units(f: &UnitsTrainFiles) -> Result<Vec<Unit>> {
    f.units
        .iter()
        .map(|p| Unit::load(p).map_err(Into::into))
        .collect()
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("coupled.ron"));
    let file = load(&config)?;
    let settings = &file.settings;
    let train = read_train(&file.files.train)?
        .check()
        .with_context(|| file.files.train.display().to_string())?;
    let us = units(&file.files)?;
    let staging = crate::settings_file::output_folder(
        &args.out,
        "cargo xtask coupled",
        &inputs(&config, &file),
    )?;
    let t0 = Instant::now();
    let su: Vec<UnitEstimators<'_>> = us
        .iter()
        .map(|u| UnitEstimators {
            unit: u,
            estimators: Estimators::none(),
        })
        .collect();
    let st = Coupled::run(
        settings,
        &Inputs {
            units: &su,
            train: &train,
        },
        &Bars::new(false),
    )?;
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask coupled",
        Some(settings.seed),
        std::iter::once(config.display().to_string())
            .chain(file.files.units.iter().map(|p| p.display().to_string()))
            .collect(),
        serde_json::to_value(&**settings)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::coupled::write(&st, &mut out)?;
    staging.commit()?;
    eprintln!(
        "coupled: done in {:.1} s -> {}",
        t0.elapsed().as_secs_f64(),
        args.out.join("coupled.md").display()
    );
    Ok(())
}
