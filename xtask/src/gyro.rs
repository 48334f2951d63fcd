//! `cargo xtask gyro [--config assets/gyro.ron] [--out results-gyro]`: the GyroWheel
//! as a gyro in time (gyrowheel-studies' [`dynamic`](gyrowheel_studies::dynamic);
//! docs/gyro.md): sine tests, steps and a slew on the closed loop with the estimators
//! run online through causal filters. The estimators: Eq. (18) with the unit's exact
//! coefficients; the paper's networks trained for the unit (steady campaign, paper
//! grid) when `networks`; the coupled estimator calibrated for the unit (steady disc
//! campaign, x, y and xy tests) when `coupled`.
//!
//! Writes, in `--out`: `gyro.md`, `gyro.json`, `gyro_response.csv`, `gyro_step.csv`,
//! `gyro_slew.csv`, `gyro_bode.png`, `gyro_step.png`, `gyro_slew.png`, each with a
//! `.meta.json` provenance sidecar. Everything is computed before anything is
//! written.
use crate::progress::Bars;
use crate::settings_file::{
    file_fields, named_file, read_ron, read_train, resolve, SettingsFile, UnitTrainFiles,
};
use anyhow::{Context, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_ratetable::Grid;
use gyrowheel_studies::dynamic::{Dynamic, GyroSettings, Inputs};
use gyrowheel_studies::gyro_envelope::EnvelopeSettings;
use gyrowheel_studies::kit::study::{Checked, Estimators, NetworksMade, PaperNetworks, Study as _};
use gyrowheel_studies::Progress as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask gyro`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study settings (RON); default assets/gyro.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "results-gyro")]
    pub out: PathBuf,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Hide progress bars even on a terminal.
    #[arg(long)]
    pub quiet: bool,
    /// The study at several operating conditions instead (settings RON, e.g.
    /// assets/gyro-envelope.ron, naming the gyro settings it repeats): writes
    /// `gyro-envelope.md` and `gyro-envelope.json` in `--out`.
    #[arg(long, conflicts_with = "config")]
    pub envelope: Option<PathBuf>,
}

/// A gyro settings file as loaded: the files it names (resolved) and the study's
/// checked settings.
pub type GyroFile = SettingsFile<UnitTrainFiles, Checked<GyroSettings>>;

/// The files the settings file `f` (read from `config`) makes a run read.
pub fn inputs(config: &Path, f: &GyroFile) -> crate::settings_file::Inputs {
    let mut v = vec![
        ("gyro settings".to_string(), config.to_path_buf()),
        ("unit".into(), f.files.unit.clone()),
    ];
    if f.settings.networks {
        v.push(("train".into(), f.files.train.clone()));
    }
    v
}

/// Reads the settings file, resolves `unit` (checked to be readable) and `train`
/// relative to it and checks the settings, once.
pub fn load(path: &Path) -> Result<GyroFile> {
    let f: SettingsFile<UnitTrainFiles, GyroSettings> = read_ron(path, "gyro settings")?;
    let files = UnitTrainFiles {
        unit: named_file(path, "unit", &f.files.unit)?,
        train: resolve(path, &f.files.train),
    };
    let settings = f
        .settings
        .check()
        .with_context(|| path.display().to_string())?;
    Ok(SettingsFile { files, settings })
}

/// `f` with the command line's seed, when given (checked again: new settings).
fn with_seed(mut f: GyroFile, seed: Option<u64>) -> Result<GyroFile> {
    if let Some(seed) = seed {
        let mut s = f.settings.into_inner();
        s.seed = seed;
        f.settings = s.check().context("command-line overrides")?;
    }
    Ok(f)
}

/// The file field of the envelope settings: the gyro settings file it repeats
/// (`gyro`, default `gyro-pipeline.ron`, relative to the envelope file).
#[derive(Debug, Clone)]
pub struct EnvelopeFiles {
    /// The gyro settings file, as written.
    pub gyro: PathBuf,
}

impl Default for EnvelopeFiles {
    fn default() -> Self {
        EnvelopeFiles {
            gyro: "gyro-pipeline.ron".into(),
        }
    }
}

file_fields!(EnvelopeFiles, gyro);

/// The estimators calibrated for the unit, as the studies read them.
fn estimators<'a>(
    nets: &'a [PaperNetworks<'a>],
    coupled: Option<&'a CoupledEstimator>,
) -> Estimators<'a> {
    Estimators {
        paper: nets,
        coupled,
    }
}

/// The paper's networks of `unit` (steady campaign on the paper grid, the settings
/// file's training file, the settings' seed).
pub fn networks(f: &GyroFile, unit: &Unit, bars: &Bars) -> Result<(PaperEstimator, NetworksMade)> {
    let s = &f.settings;
    networks_on(
        unit,
        &Grid::Paper,
        "paper grid",
        &f.files.train,
        s.ga_generations,
        s.seed,
        bars,
    )
}

/// The paper's networks of `unit` trained for a command: a steady campaign on `grid`
/// (named `grid_name`), the training file `train` with its GA generations overridden
/// when given, the master seed `seed`; with how they were made.
pub fn networks_on(
    unit: &Unit,
    grid: &Grid,
    grid_name: &str,
    train: &Path,
    ga_generations: Option<usize>,
    seed: u64,
    bars: &Bars,
) -> Result<(PaperEstimator, NetworksMade)> {
    let t0 = Instant::now();
    let mut settings = read_train(train)?;
    if let Some(g) = ga_generations {
        settings.ga.generations = g;
    }
    settings
        .check()
        .with_context(|| train.display().to_string())?;
    let camp = gyrowheel_studies::campaign(unit, grid, &Default::default(), bars)?;
    let est = gyrowheel_studies::kit::recipe::paper_networks(
        &camp.fits,
        &format!("steady campaign, {grid_name}"),
        &settings,
        seed,
        Some(&format!("train (GA-ANN, {}, {grid_name})", unit.name)),
        bars,
    )?;
    let made = NetworksMade {
        campaign: format!("steady campaign, {grid_name}"),
        train_settings: train.display().to_string(),
        ga_generations: settings.ga.generations,
        training_seed: seed,
        full_disc: est.envelope_check().is_full_disc(),
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((est, made))
}

/// The coupled estimator of `unit` (steady campaign on the disc grid, x, y and xy
/// tests, the default surfaces).
pub fn coupled(unit: &Unit, bars: &Bars) -> Result<Box<CoupledEstimator>> {
    bars.start("coupled calibration (disc campaign)", 1);
    let label = format!("{}-disc-raw", unit.name);
    let (model, _, _) = gyrowheel_studies::coupled::steady_disc_calibration(
        unit,
        &Default::default(),
        &Default::default(),
        &label,
    )?;
    bars.finish();
    Ok(model.compile(Path::new("coupled"))?)
}

/// The estimators calibrated once for `unit`, as the settings ask: the paper's networks
/// (`networks`) and the coupled estimator (`coupled`).
#[allow(clippy::type_complexity)]
fn calibrated(
    f: &GyroFile,
    unit: &Unit,
    bars: &Bars,
) -> Result<(
    Option<(PaperEstimator, NetworksMade)>,
    Option<Box<CoupledEstimator>>,
)> {
    let nets = if f.settings.networks {
        Some(networks(f, unit, bars)?)
    } else {
        None
    };
    let coupled_est = if f.settings.coupled {
        Some(coupled(unit, bars)?)
    } else {
        None
    };
    Ok((nets, coupled_est))
}

/// Reads the envelope settings file: the gyro settings file it names (resolved relative
/// to it, checked to be readable) and the envelope's checked settings.
pub fn load_envelope(path: &Path) -> Result<SettingsFile<PathBuf, Checked<EnvelopeSettings>>> {
    let f: SettingsFile<EnvelopeFiles, EnvelopeSettings> =
        read_ron(path, "gyro envelope settings")?;
    let gyro = named_file(path, "gyro", &f.files.gyro)?;
    let settings = f
        .settings
        .check()
        .with_context(|| path.display().to_string())?;
    Ok(SettingsFile {
        files: gyro,
        settings,
    })
}

/// `--envelope FILE`: the gyro study at every condition of FILE.
fn run_envelope(args: &Args, path: &Path) -> Result<()> {
    use gyrowheel_studies::gyro_envelope::GyroEnvelope;
    let SettingsFile {
        files: gyro,
        settings: e,
    } = load_envelope(path)?;
    let f = with_seed(load(&gyro)?, args.seed)?;
    let s = &f.settings;
    let bars = Bars::new(args.quiet);
    let t0 = Instant::now();
    let unit = Unit::load(&f.files.unit)?;
    e.check_against(&unit)
        .with_context(|| path.display().to_string())?;
    let mut reads = vec![("--envelope".to_string(), path.to_path_buf())];
    reads.extend(inputs(&gyro, &f));
    let staging =
        crate::settings_file::output_folder(&args.out, "cargo xtask gyro --envelope", &reads)?;
    let (nets, coupled_est) = calibrated(&f, &unit, &bars)?;
    let paper: Vec<PaperNetworks<'_>> = nets
        .iter()
        .map(|(estimator, made)| PaperNetworks { estimator, made })
        .collect();
    let env = GyroEnvelope::run(
        &e,
        &gyrowheel_studies::gyro_envelope::Inputs {
            unit: &unit,
            base: s,
            estimators: estimators(&paper, coupled_est.as_deref()),
        },
        &bars,
    )?;
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask gyro --envelope",
        Some(s.seed),
        vec![
            path.display().to_string(),
            gyro.display().to_string(),
            f.files.unit.display().to_string(),
            f.files.train.display().to_string(),
        ],
        serde_json::to_value(&*e)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::gyro::write_envelope(&env, &mut out)?;
    staging.commit()?;
    eprintln!(
        "gyro envelope: {} conditions, {:.1} s -> {}",
        e.conditions.len(),
        t0.elapsed().as_secs_f64(),
        args.out.join("gyro-envelope.md").display()
    );
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    if let Some(p) = args.envelope.clone() {
        return run_envelope(&args, &p);
    }
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("gyro.ron"));
    let f = with_seed(load(&config)?, args.seed)?;
    let s = &f.settings;
    let bars = Bars::new(args.quiet);
    let t0 = Instant::now();
    let unit = Unit::load(&f.files.unit)?;
    let staging =
        crate::settings_file::output_folder(&args.out, "cargo xtask gyro", &inputs(&config, &f))?;
    let (nets, coupled_est) = calibrated(&f, &unit, &bars)?;
    let paper: Vec<PaperNetworks<'_>> = nets
        .iter()
        .map(|(estimator, made)| PaperNetworks { estimator, made })
        .collect();
    let st = Dynamic::run(
        s,
        &Inputs {
            unit: &unit,
            estimators: estimators(&paper, coupled_est.as_deref()),
        },
        &bars,
    )?;
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask gyro",
        Some(st.seed),
        vec![
            config.display().to_string(),
            f.files.unit.display().to_string(),
            f.files.train.display().to_string(),
        ],
        serde_json::to_value(&**s)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::gyro::write(&st, &mut out)?;
    staging.commit()?;
    for c in &st.channels {
        let settling = if c.step[0].settling.is_nan() || c.step[1].settling.is_nan() {
            "not within 2 %".to_string()
        } else {
            format!(
                "settling {:.0} ms",
                c.step[0].settling.max(c.step[1].settling) * 1e3
            )
        };
        let bw = format!(
            "{} Hz",
            gyrowheel_studies::dynamic::Bandwidth::worst(c.bandwidth[0], c.bandwidth[1]).text()
        );
        eprintln!(
            "gyro: {} {}: −3 dB {bw}, group delay at DC {:.1} ms, rise {:.1} ms, {settling}, slew max error {:.2e} rad/s",
            c.channel.estimator,
            c.channel.filter_name,
            c.group_delay[0].max(c.group_delay[1]) * 1e3,
            c.step[0].rise.max(c.step[1].rise) * 1e3,
            c.slew[0].max_error.max(c.slew[1].max_error),
        );
    }
    eprintln!(
        "gyro: {:.1} s -> {}",
        t0.elapsed().as_secs_f64(),
        args.out.join("gyro.md").display()
    );
    Ok(())
}
