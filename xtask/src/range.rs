//! `cargo xtask range [--config assets/range.ron] --out DIR`: beyond the table's
//! range (gyrowheel-studies `range`).
use crate::progress::Bars;
use crate::settings_file::{named_file, read_ron, read_train, SettingsFile, UnitTrainFiles};
use anyhow::{Context as _, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::{Checked, Study as _};
use gyrowheel_studies::range::{Inputs, Range, RangeSettings};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask range`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study settings (RON); default assets/range.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "results-range")]
    pub out: PathBuf,
}

/// A range settings file as loaded: the unit and training files it names (resolved)
/// and the study's checked settings.
pub type RangeFile = SettingsFile<UnitTrainFiles, Checked<RangeSettings>>;

/// Reads the settings file, resolves the unit and training files relative to it
/// (checked to be readable) and checks the settings, once.
pub fn load(path: &Path) -> Result<RangeFile> {
    let f: SettingsFile<UnitTrainFiles, RangeSettings> = read_ron(path, "range-study settings")?;
    let files = UnitTrainFiles {
        unit: named_file(path, "unit", &f.files.unit)?,
        train: named_file(path, "train", &f.files.train)?,
    };
    let settings = f
        .settings
        .check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(SettingsFile { files, settings })
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("range.ron"));
    let SettingsFile { files, settings } = load(&config)?;
    let train = read_train(&files.train)?
        .check()
        .with_context(|| files.train.display().to_string())?;
    let unit = Unit::load(&files.unit)?;
    let staging = crate::settings_file::output_folder(
        &args.out,
        "cargo xtask range",
        &[
            ("range settings".into(), config.clone()),
            ("unit".into(), files.unit.clone()),
            ("train".into(), files.train.clone()),
        ],
    )?;
    let t0 = Instant::now();
    let st = Range::run(
        &settings,
        &Inputs {
            unit: &unit,
            train: &train,
        },
        &Bars::new(false),
    )?;
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask range",
        Some(settings.seed),
        vec![
            config.display().to_string(),
            files.unit.display().to_string(),
        ],
        serde_json::to_value(&*settings)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::range::write(&st, &mut out)?;
    staging.commit()?;
    eprintln!(
        "range: done in {:.1} s -> {}",
        t0.elapsed().as_secs_f64(),
        args.out.join("range.md").display()
    );
    Ok(())
}
