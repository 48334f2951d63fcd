//! `cargo xtask campaign --unit U [--grid paper|disc|FILE] [--method steady|closed-loop]
//! [--config assets/campaign.ron] --out DIR`: the simulated rate-table campaign of
//! Section 4.2 over a grid; writes DIR/rate_table_raw.csv and DIR/campaign.csv, each
//! with a provenance sidecar, as one folder with its manifest (built beside DIR and put
//! in place whole). Nothing is written unless the whole campaign succeeds; DIR must be
//! new, empty or a folder this tool wrote.
use anyhow::{Context, Result};
use gyrowheel_dynamics::{Condition, SteadyError, Unit};
use gyrowheel_io::Provenance;
use gyrowheel_ratetable::{
    campaign_table, run_campaign, CampaignResult, CampaignSettings, Grid, Method,
};
use std::path::{Path, PathBuf};

/// Arguments of `cargo xtask campaign`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Unit file (RON), e.g. assets/units/design.ron; its true values are simulated.
    #[arg(long)]
    pub unit: PathBuf,
    /// Grid: `paper` (287 conditions), `disc` (903) or a CSV of phi_x, phi_y, omega_s.
    #[arg(long, default_value = "paper")]
    pub grid: String,
    /// Method: `steady` (ideal loop, model.md §6) or `closed-loop` (simulation);
    /// overrides the settings file.
    #[arg(long)]
    pub method: Option<Method>,
    /// Campaign settings (RON); without it, the built-in defaults (= assets/campaign.ron).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed of the sensor noise; overrides the settings file.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
}

/// Parses the `--grid` argument.
pub fn parse_grid(s: &str) -> Result<Grid> {
    Ok(match s {
        "paper" => Grid::Paper,
        "disc" => Grid::Disc,
        file => Grid::read_csv(file)?,
    })
}

/// Runs a campaign with a progress bar.
pub fn campaign_with_bar(
    unit: &Unit,
    grid: &Grid,
    settings: &CampaignSettings,
) -> Result<CampaignResult> {
    use gyrowheel_studies::Progress as _;
    let bars = crate::progress::Bars::new(false);
    bars.start(
        &format!("campaign ({})", settings.method.name()),
        grid.points().len() as u64,
    );
    let r = run_campaign(unit, grid, settings, &bars);
    bars.finish();
    Ok(r?)
}

/// The raw rate-table file written in the output directory.
pub const RAW_FILE: &str = "rate_table_raw.csv";
/// The campaign table written in the output directory.
pub const CAMPAIGN_FILE: &str = "campaign.csv";

/// Checks every grid condition against the unit ([`Condition::check_for`]: inside
/// the envelope, k_c(φ) positive with margin); a condition from a grid file is named
/// by its line.
pub fn check_grid(unit: &Unit, grid: &Grid, grid_arg: &str) -> Result<()> {
    let table = match grid {
        Grid::Points(_) => Some(gyrowheel_io::Table::read(grid_arg)?),
        _ => None,
    };
    for (k, p) in grid.points().iter().enumerate() {
        let c = Condition {
            phi_x: p.phi_x,
            phi_y: p.phi_y,
            omega_s: p.omega_s,
            omega_c: nalgebra::Vector3::zeros(),
        };
        if let Err(e) = c.check_for(unit) {
            let (parameter, reason) = match &e {
                SteadyError::Condition {
                    parameter, reason, ..
                } => (*parameter, reason.to_string()),
                other => ("phi_x", other.to_string()),
            };
            return Err(match &table {
                Some(t) if k < t.len() => gyrowheel_io::IoError::bad_value(t, k, parameter, reason).into(),
                _ => anyhow::anyhow!(
                    "grid `{}`, condition {} (phi_x = {}, phi_y = {}, omega_s = {}): {e}; the unit {} cannot run this grid",
                    grid.name(),
                    k + 1,
                    p.phi_x,
                    p.phi_y,
                    p.omega_s,
                    unit.name
                ),
            });
        }
    }
    Ok(())
}

/// Writes DIR/rate_table_raw.csv and DIR/campaign.csv, each with its provenance
/// sidecar as one set.
pub fn write_outputs(out: &Path, r: &CampaignResult, provenance: &Provenance) -> Result<()> {
    // Render both tables first; the directory is created only when there is something to write.
    let raw = gyrowheel_ratetable::raw::raw_table_with(&r.raw, &r.procedure);
    let camp = campaign_table(&r.fits);
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output directory", out.display()))?;
    raw.write_set(out.join(RAW_FILE), provenance)?;
    camp.write_set(out.join(CAMPAIGN_FILE), provenance)?;
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    let mut reads: crate::settings_file::Inputs = vec![("--unit".into(), args.unit.clone())];
    if let Some(c) = &args.config {
        reads.push(("--config".into(), c.clone()));
    }
    if !matches!(args.grid.as_str(), "paper" | "disc") {
        reads.push(("--grid".into(), PathBuf::from(&args.grid)));
    }
    let unit = Unit::load(&args.unit)?;
    let mut settings = match &args.config {
        Some(p) => CampaignSettings::load(p)?,
        None => CampaignSettings::default(),
    };
    if let Some(m) = args.method {
        settings.method = m;
    }
    if let Some(s) = args.seed {
        settings.seed = s;
    }
    settings.check()?;
    let grid = parse_grid(&args.grid)?;
    check_grid(&unit, &grid, &args.grid)?;
    // the two tables are one set: built beside --out and put in place together
    let staging = crate::settings_file::output_folder(&args.out, "cargo xtask campaign", &reads)?;
    let r = campaign_with_bar(&unit, &grid, &settings)?;
    let mut inputs = vec![args.unit.display().to_string()];
    if let Some(c) = &args.config {
        inputs.push(c.display().to_string());
    }
    if !matches!(grid, Grid::Paper | Grid::Disc) {
        inputs.push(args.grid.clone());
    }
    let provenance = Provenance {
        tool: "cargo xtask campaign".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(settings.seed),
        inputs,
        config: serde_json::json!({
            "unit": unit.name,
            "grid": grid.name(),
            "conditions": r.points.len(),
            "method": settings.method.name(),
            "settings_ron": settings.to_ron(),
        }),
    };
    write_outputs(staging.path(), &r, &provenance)?;
    staging.commit()?;
    eprintln!(
        "campaign: {} conditions, {} tests ({}) -> {}",
        r.fits.len(),
        r.raw.len(),
        settings.method.name(),
        args.out.display()
    );
    Ok(())
}
