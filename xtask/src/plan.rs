//! `cargo xtask plan --config assets/plan.ron [--out DIR]`: the campaign planner
//! (gyrowheel-studies `plan`, docs/plan.md): the grid, table rates, dwell and settling
//! time for a target accuracy, the table time and the predicted worst error with its
//! parts.
use crate::settings_file::{read_ron, resolve};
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

/// Reads the settings; the unit file is resolved relative to it.
pub fn load(path: &Path) -> Result<Checked<PlanSettings>> {
    let mut s: PlanSettings = read_ron(path, "planner settings")?;
    s.unit = resolve(path, &s.unit);
    s.check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("plan.ron"));
    let settings = load(&config)?;
    let unit = Unit::load(&settings.unit)?;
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
                settings.unit.display().to_string(),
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
