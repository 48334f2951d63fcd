//! `cargo xtask coupled [--config assets/coupled.ron] --out DIR`: the coupled study
//! (gyrowheel-studies) on the units the settings name.
use crate::progress::Bars;
use crate::settings_file::{named_file, read_ron, read_train};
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

/// Reads and checks the settings; the unit and training files are resolved relative
/// to it.
pub fn load(path: &Path) -> Result<Checked<StudySettings>> {
    let mut s: StudySettings = read_ron(path, "coupled-study settings")?;
    ensure!(
        !s.units.is_empty(),
        "{}: `units` must name at least one unit file",
        path.display()
    );
    ensure!(
        s.units.len() <= 64,
        "{}: `units`: at most 64 unit files",
        path.display()
    );
    s.units = s
        .units
        .iter()
        .map(|u| named_file(path, "units", u))
        .collect::<Result<_>>()?;
    s.train = named_file(path, "train", &s.train)?;
    s.check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// The files the settings `s` (read from `config`) make a run read.
pub fn inputs(config: &Path, s: &StudySettings) -> crate::settings_file::Inputs {
    let mut v = vec![("coupled settings".to_string(), config.to_path_buf())];
    v.extend(s.units.iter().map(|u| ("unit".to_string(), u.clone())));
    v.push(("train".into(), s.train.clone()));
    v
}

/// The units the settings name, loaded.
pub fn units(s: &StudySettings) -> Result<Vec<Unit>> {
    s.units
        .iter()
        .map(|p| Unit::load(p).map_err(Into::into))
        .collect()
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("coupled.ron"));
    let settings = load(&config)?;
    let train = read_train(&settings.train)?
        .check()
        .with_context(|| settings.train.display().to_string())?;
    let us = units(&settings)?;
    let staging = crate::settings_file::output_folder(
        &args.out,
        "cargo xtask coupled",
        &inputs(&config, &settings),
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
        &settings,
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
            .chain(settings.units.iter().map(|p| p.display().to_string()))
            .collect(),
        serde_json::to_value(&*settings)?,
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
