//! `cargo xtask coupled-loop [--config assets/coupled-loop.ron] [--out results/coupled-loop]
//! [--seed S] [--n N] [--no-networks]`: the coupled estimator calibrated from closed-loop
//! campaigns and tested on independent closed-loop telemetry under the noise preset,
//! both rates at once, and during a slew (gyrowheel-studies'
//! [`coupled_loop`](gyrowheel_studies::coupled_loop); docs/coupled.md). The paper's
//! networks (Eq. 28) are trained per unit on a steady campaign of ratetable's disc grid
//! when the settings' `networks` is on.
//!
//! Writes, in `--out`: `coupled-loop.md`, `coupled-loop.json` and the calibrated models
//! `model-<unit>-<method>.ron`, each with a `.meta.json` provenance sidecar.
use crate::progress::Bars;
use crate::settings_file::{read_ron, resolve};
use anyhow::{Context, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_ratetable::Grid;
use gyrowheel_studies::coupled_loop::{study, CoupledLoopSettings, StudyUnit};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask coupled-loop`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study settings (RON); default assets/coupled-loop.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "results/coupled-loop")]
    pub out: PathBuf,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override the evaluation runs per unit.
    #[arg(long)]
    pub n: Option<usize>,
    /// Train no networks (the settings' `networks: false`).
    #[arg(long)]
    pub no_networks: bool,
    /// Hide progress bars even on a terminal.
    #[arg(long)]
    pub quiet: bool,
}

/// Reads and checks the settings; `units` and `train` are resolved relative to the file.
pub fn load(path: &Path) -> Result<CoupledLoopSettings> {
    let mut s: CoupledLoopSettings = read_ron(path, "coupled-loop settings")?;
    anyhow::ensure!(
        s.units.len() <= 64,
        "{}: `units`: at most 64 unit files",
        path.display()
    );
    s.units = s.units.iter().map(|u| resolve(path, u)).collect();
    s.train = resolve(path, &s.train);
    s.check().with_context(|| path.display().to_string())?;
    Ok(s)
}

/// The paper's networks of `unit`: steady campaign on the disc grid (x, y), trained
/// with the settings' training file, seed and GA generations.
pub fn networks(s: &CoupledLoopSettings, unit: &Unit, bars: &Bars) -> Result<PaperEstimator> {
    crate::gyro::networks_on(
        unit,
        &Grid::Disc,
        "disc grid",
        &s.train,
        s.ga_generations,
        s.seed,
        bars,
    )
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("coupled-loop.ron"));
    let mut s = load(&config)?;
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    if let Some(n) = args.n {
        s.n_eval = n;
    }
    if args.no_networks {
        s.networks = false;
    }
    s.check().context("command-line overrides")?;
    let bars = Bars::new(args.quiet);
    let t0 = Instant::now();
    let units = s
        .units
        .iter()
        .map(|p| Unit::load(p).map_err(anyhow::Error::from))
        .collect::<Result<Vec<_>>>()?;
    let nets = if s.networks {
        units
            .iter()
            .map(|u| networks(&s, u, &bars).map(Some))
            .collect::<Result<Vec<_>>>()?
    } else {
        units.iter().map(|_| None).collect()
    };
    let su: Vec<StudyUnit<'_>> = units
        .iter()
        .zip(&nets)
        .map(|(unit, n)| StudyUnit {
            unit,
            networks: n.as_ref(),
        })
        .collect();
    let st = study(&s, &su, &bars)?;
    let mut inputs = vec![config.display().to_string()];
    inputs.extend(s.units.iter().map(|p| p.display().to_string()));
    if s.networks {
        inputs.push(s.train.display().to_string());
    }
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask coupled-loop",
        Some(st.settings.seed),
        inputs,
        serde_json::to_value(&s)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(&args.out, prov);
    gyrowheel_report::coupled_loop::write(&st, &mut out)?;
    for u in &st.units {
        for e in &u.estimators {
            eprintln!(
                "coupled-loop: {} {}: RMS {:.3e} rad/s = {:.3} × floor ({:.3}–{:.3}), excess {:.2e}, noise-free {:.2e}",
                u.unit, e.name, e.rms, e.ratio, e.ratio_low, e.ratio_high, e.excess_rms, e.noise_free_rms
            );
        }
    }
    eprintln!(
        "coupled-loop: {:.1} s -> {}",
        t0.elapsed().as_secs_f64(),
        args.out.join("coupled-loop.md").display()
    );
    Ok(())
}
