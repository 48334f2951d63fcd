//! `cargo xtask coupled-loop [--config assets/coupled-loop.ron] [--out results-coupled-loop]
//! [--seed S] [--seeds A,B,..] [--n N] [--no-networks]`: the coupled estimator calibrated
//! from closed-loop campaigns and tested on independent closed-loop telemetry under the
//! noise preset, both rates at once, and during a slew (gyrowheel-studies'
//! [`coupled_loop`](gyrowheel_studies::coupled_loop); docs/coupled.md), once per
//! evaluation seed. The paper's networks (Eq. 28) are trained, when the settings'
//! `networks` is on, per unit on one steady campaign of ratetable's disc grid (the full
//! disc of tilt directions, the evaluation's domain) and once per evaluation seed, with
//! the master seed [`network_seed`] of that seed; the trainer's campaign-only accuracy
//! estimate is switched off (its fold networks change no network of the model).
//!
//! Writes, in `--out`: `coupled-loop.md`, `coupled-loop.json` and the calibrated models
//! `model-<unit>-<method>.ron`, each with a `.meta.json` provenance sidecar.
use crate::progress::Bars;
use crate::settings_file::{read_ron, read_train, resolve, SettingsFile, UnitsTrainFiles};
use anyhow::{Context, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_ratetable::Grid;
use gyrowheel_studies::coupled_loop::{network_seed, CoupledLoop, CoupledLoopSettings, Inputs};
use gyrowheel_studies::kit::study::{
    Checked, Estimators, NetworksMade, PaperNetworks, Study as _, UnitEstimators,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask coupled-loop`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study settings (RON); default assets/coupled-loop.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "results-coupled-loop")]
    pub out: PathBuf,
    /// Override the seed (calibrations and slew) and evaluate this one seed only.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override the evaluation seeds (comma-separated); applied after `--seed`.
    #[arg(long, value_delimiter = ',')]
    pub seeds: Option<Vec<u64>>,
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

/// A coupled-loop settings file as loaded: the files it names (resolved) and the
/// study's checked settings.
pub type CoupledLoopFile = SettingsFile<UnitsTrainFiles, Checked<CoupledLoopSettings>>;

/// Reads the settings file, resolves the files it names relative to it (`units`, 1 to
/// 64, checked to be readable; `train`, read when networks are trained) and checks the
/// settings, once. `run` checks again only settings the command line changed.
pub fn load(path: &Path) -> Result<CoupledLoopFile> {
    let f: SettingsFile<UnitsTrainFiles, CoupledLoopSettings> =
        read_ron(path, "coupled-loop settings")?;
    let files = UnitsTrainFiles {
        units: crate::coupled::resolve_units(path, &f.files.units)?,
        train: resolve(path, &f.files.train),
    };
    let settings = f
        .settings
        .check()
        .with_context(|| path.display().to_string())?;
    Ok(SettingsFile { files, settings })
}

/// The paper's networks of `unit`, one set per evaluation seed: one steady campaign on
/// the disc grid (x, y), then a training per seed with the settings' training file and
/// GA generations and the master seed [`network_seed`] of the evaluation seed.
pub fn networks(
    s: &CoupledLoopSettings,
    train: &Path,
    unit: &Unit,
    bars: &Bars,
) -> Result<Vec<(PaperEstimator, NetworksMade)>> {
    let mut settings = read_train(train)?;
    if let Some(g) = s.ga_generations {
        settings.ga.generations = g;
    }
    // The campaign-only accuracy estimate trains fold networks that change no network of
    // the model: off, as in the range study.
    settings.accuracy.enabled = false;
    settings
        .check()
        .with_context(|| train.display().to_string())?;
    let camp = gyrowheel_studies::campaign(unit, &Grid::Disc, &Default::default(), bars)?;
    s.evaluation_seeds()
        .into_iter()
        .map(|e| {
            let t0 = Instant::now();
            let seed = network_seed(e);
            let estimator = gyrowheel_studies::kit::recipe::paper_networks(
                &camp.fits,
                "steady campaign, disc grid",
                &settings,
                seed,
                Some(&format!(
                    "train (GA-ANN, {}, disc grid, seed {e})",
                    unit.name
                )),
                bars,
            )?;
            let made = NetworksMade {
                campaign: "steady campaign, disc grid".into(),
                train_settings: train.display().to_string(),
                ga_generations: settings.ga.generations,
                training_seed: seed,
                full_disc: estimator.envelope_check().is_full_disc(),
                seconds: t0.elapsed().as_secs_f64(),
            };
            Ok((estimator, made))
        })
        .collect()
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("coupled-loop.ron"));
    let SettingsFile { files, settings } = load(&config)?;
    let overridden =
        args.seed.is_some() || args.seeds.is_some() || args.n.is_some() || args.no_networks;
    let mut s = settings.clone().into_inner();
    if let Some(seed) = args.seed {
        s.seed = seed;
        s.eval_seeds.clear();
    }
    if let Some(seeds) = &args.seeds {
        s.eval_seeds = seeds.clone();
    }
    if let Some(n) = args.n {
        s.n_eval = n;
    }
    if args.no_networks {
        s.networks = false;
    }
    let s = if overridden {
        s.check()
            .with_context(|| format!("{} (with the command-line overrides)", config.display()))?
    } else {
        settings
    };
    let bars = Bars::new(args.quiet);
    let t0 = Instant::now();
    let units = files
        .units
        .iter()
        .map(|p| Unit::load(p).map_err(anyhow::Error::from))
        .collect::<Result<Vec<_>>>()?;
    let mut reads = vec![("coupled-loop settings".to_string(), config.clone())];
    reads.extend(files.units.iter().map(|u| ("unit".to_string(), u.clone())));
    if s.networks {
        reads.push(("train".into(), files.train.clone()));
    }
    let staging =
        crate::settings_file::output_folder(&args.out, "cargo xtask coupled-loop", &reads)?;
    let nets: Vec<Vec<(PaperEstimator, NetworksMade)>> = if s.networks {
        units
            .iter()
            .map(|u| networks(&s, &files.train, u, &bars))
            .collect::<Result<_>>()?
    } else {
        units.iter().map(|_| Vec::new()).collect()
    };
    let paper: Vec<Vec<PaperNetworks<'_>>> = nets
        .iter()
        .map(|n| {
            n.iter()
                .map(|(estimator, made)| PaperNetworks { estimator, made })
                .collect()
        })
        .collect();
    let su: Vec<UnitEstimators<'_>> = units
        .iter()
        .zip(&paper)
        .map(|(unit, p)| UnitEstimators {
            unit,
            estimators: Estimators {
                paper: p,
                coupled: None,
            },
        })
        .collect();
    let st = CoupledLoop::run(&s, &Inputs { units: &su }, &bars)?;
    let mut inputs = vec![config.display().to_string()];
    inputs.extend(files.units.iter().map(|p| p.display().to_string()));
    if s.networks {
        inputs.push(files.train.display().to_string());
    }
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask coupled-loop",
        Some(st.settings.seed),
        inputs,
        serde_json::to_value(&*s)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::coupled_loop::write(&st, &mut out)?;
    staging.commit()?;
    for u in &st.units {
        for sd in &u.seeds {
            for e in &sd.estimators {
                eprintln!(
                    "coupled-loop: {} seed {} {}: {} runs, RMS {:.3e} rad/s = {:.3} × floor ({:.3}–{:.3}), excess {:.2e}, noise-free {:.2e}",
                    u.unit, sd.seed, e.name, e.runs, e.rms, e.ratio, e.ratio_low, e.ratio_high, e.excess_rms, e.noise_free_rms
                );
            }
        }
        for sp in &u.spread {
            eprintln!(
                "coupled-loop: {} {}: RMS / floor over seeds {:?}: min {:.3}, median {:.3}, max {:.3}",
                u.unit, sp.name, sp.seeds, sp.ratio_min, sp.ratio_median, sp.ratio_max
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
