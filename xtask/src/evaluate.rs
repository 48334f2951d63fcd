//! `cargo xtask evaluate`: a model against a unit (gyrowheel-studies' evaluation),
//! its files written by gyrowheel-report as one folder with its manifest (built beside
//! `--out` and put in place whole).
use crate::progress::Bars;
use anyhow::{bail, Context as _, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::evaluate::{EvalReport, EvalSettings, Evaluate, Inputs, ModeSel};
use gyrowheel_studies::kit::study::{Checked, Study as _};
use std::path::PathBuf;

/// Arguments of `cargo xtask evaluate`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Model file (RON) written by `cargo xtask train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Unit file (RON): its TRUE values make the telemetry.
    #[arg(long)]
    pub unit: PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the random operating conditions.
    #[arg(long, default_value_t = 2017)]
    pub seed: u64,
    /// Number of random operating conditions (default 500, as the paper).
    #[arg(long)]
    pub n: Option<usize>,
    /// single | both | all (default all).
    #[arg(long)]
    pub mode: Option<ModeSel>,
    /// Evaluation settings (RON, e.g. assets/eval.ron); without it the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Reads and checks evaluation settings.
pub fn load_settings(path: &std::path::Path) -> Result<Checked<EvalSettings>> {
    let s: EvalSettings = crate::settings_file::read_ron(path, "evaluation settings")?;
    s.check()
        .with_context(|| format!("{}: bad evaluation settings", path.display()))
}

/// `cargo xtask evaluate`.
pub fn run(args: Args) -> Result<()> {
    // Read, the overrides applied, then checked once.
    let mut settings = match &args.config {
        Some(p) => crate::settings_file::read_ron(p, "evaluation settings")?,
        None => EvalSettings::default(),
    };
    if let Some(n) = args.n {
        settings.n = n;
    }
    if let Some(m) = args.mode {
        settings.mode = m;
    }
    if settings.n == 0 {
        bail!("--n 0: at least one condition is needed");
    }
    let settings = settings.check().with_context(|| match &args.config {
        Some(p) => format!(
            "{}: bad evaluation settings (with the command-line overrides)",
            p.display()
        ),
        None => "command-line overrides".to_string(),
    })?;
    let loaded = gyrowheel_estimator::load_estimator(&args.model)?;
    let unit = Unit::load(&args.unit)?;
    let mut inputs: crate::settings_file::Inputs = vec![
        ("--model".into(), args.model.clone()),
        ("--unit".into(), args.unit.clone()),
    ];
    inputs.extend(args.config.iter().map(|p| ("--config".into(), p.clone())));
    let staging = crate::settings_file::output_folder(&args.out, "cargo xtask evaluate", &inputs)?;
    let t0 = std::time::Instant::now();
    let (ml, ul) = (
        args.model.display().to_string(),
        args.unit.display().to_string(),
    );
    let ev = Evaluate::run(
        &settings,
        &Inputs {
            model_label: &ml,
            model: &loaded.model,
            unit_label: &ul,
            unit: &unit,
            seed: args.seed,
            table2: None,
        },
        &Bars::new(false),
    )?;
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask evaluate",
        Some(args.seed),
        vec![ml, ul],
        serde_json::to_value(&*settings)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::eval::write(&ev, &mut out)?;
    staging.commit()?;
    print_summary(&ev.report);
    eprintln!("evaluate: {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// A few lines on stderr: the headline numbers.
pub fn print_summary(r: &EvalReport) {
    for m in &r.modes {
        eprintln!(
            "{:>13}: networks max |err| x {:.3e} y {:.3e} rad/s, rms {:.3e}; Eq. (14) max |err| {:.3e} rad/s ({} conditions)",
            m.mode.long_name(), m.networks.x.max_abs, m.networks.y.max_abs, m.networks.pooled.rms, m.eq14.pooled.max_abs, m.n_conditions
        );
    }
    if let Some(a) = &r.acceptance {
        eprintln!(
            "   acceptance: single-axis, {:.1} % within {:.0e} rad/s (need {:.0} %), max {:.3e} rad/s (limit {:.0e}): {}",
            100.0 * a.fraction_within, a.within, 100.0 * a.required_fraction, a.max_abs_error, a.limit, if a.pass { "pass" } else { "FAIL" }
        );
    }
}
