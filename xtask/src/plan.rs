//! `cargo xtask plan --config assets/plan.ron [--out DIR]`: the campaign planner
//! (gyrowheel-studies `plan`, docs/plan.md): the grid, table rates, dwell and settling
//! time for a target accuracy, the table time and the predicted worst error with its
//! parts.
use crate::settings_file::{named_file, read_ron, FileFields, SettingsFile};
use anyhow::Result;
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::{Checked, Study as _};
use gyrowheel_studies::plan::{markdown, Inputs, PlanSettings, Planner};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask plan`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Planner settings (RON); default assets/plan.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory for plan.json and plan.md (nothing is written without it).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The file field of the planner's settings: the unit file (`unit`, required).
#[derive(Debug, Clone, Default)]
pub struct PlanFiles {
    /// The unit file (its design values, or a measured unit), as written.
    pub unit: Option<PathBuf>,
}

impl FileFields for PlanFiles {
    const FIELDS: &'static [&'static str] = &["unit"];
    fn read<'de, A: serde::de::MapAccess<'de>>(
        &mut self,
        _field: &'static str,
        map: &mut A,
    ) -> std::result::Result<(), A::Error> {
        self.unit = Some(map.next_value()?);
        Ok(())
    }
}

/// A planner settings file as loaded: the unit file it names (resolved) and the
/// planner's checked settings.
pub type PlanFile = SettingsFile<PathBuf, Checked<PlanSettings>>;

/// Reads the settings file, resolves the unit file relative to it (checked to be
/// readable) and checks the settings, once.
pub fn load(path: &Path) -> Result<PlanFile> {
    let f: SettingsFile<PlanFiles, PlanSettings> = read_ron(path, "planner settings")?;
    let Some(unit) = &f.files.unit else {
        anyhow::bail!("{}: missing field `unit` (the unit file)", path.display());
    };
    let unit = named_file(path, "unit", unit)?;
    let settings = f
        .settings
        .check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(SettingsFile {
        files: unit,
        settings,
    })
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("plan.ron"));
    let SettingsFile {
        files: unit_path,
        settings,
    } = load(&config)?;
    let unit = Unit::load(&unit_path)?;
    let t0 = Instant::now();
    let p = Planner::run(
        &settings,
        &Inputs { unit: &unit },
        &gyrowheel_studies::Silent,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    let md = markdown(&p);
    print!("{md}");
    if let Some(out) = &args.out {
        let prov = gyrowheel_report::provenance(
            "gyrowheel xtask plan",
            Some(settings.search.seed),
            vec![
                config.display().to_string(),
                unit_path.display().to_string(),
            ],
            serde_json::to_value(&*settings)?,
        );
        let mut a = gyrowheel_report::Artifacts::new(out, prov);
        a.json("plan.json", &p)?;
        a.text("plan.md", &md)?;
    }
    eprintln!("plan: done in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
