//! `cargo xtask noise [--config assets/noise.ron] [--out results-noise]`: the
//! sensor-noise study (gyrowheel-studies), with the paper's networks trained for the
//! settings' unit.
use crate::progress::Bars;
use crate::settings_file::{
    named_file, read_ron, read_train, resolve, SettingsFile, UnitTrainFiles,
};
use anyhow::{Context, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::{Checked, Estimators, NetworksMade, PaperNetworks, Study};
use gyrowheel_studies::noise::{Inputs, Noise, NoiseSettings};
use gyrowheel_studies::Progress as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask noise`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study settings (RON); default assets/noise.ron.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "results-noise")]
    pub out: PathBuf,
    /// Override the number of random conditions (each gives an x and a y run).
    #[arg(long)]
    pub n: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

/// A noise settings file as loaded: the files it names (resolved) and the study's
/// checked settings.
pub type NoiseFile = SettingsFile<UnitTrainFiles, Checked<NoiseSettings>>;

/// The files the settings file `f` (read from `config`) makes a run read.
pub fn inputs(config: &Path, f: &NoiseFile) -> crate::settings_file::Inputs {
    vec![
        ("noise settings".into(), config.to_path_buf()),
        ("unit".into(), f.files.unit.clone()),
        ("train".into(), f.files.train.clone()),
    ]
}

/// Reads the settings file, resolves the files it names relative to it (checked to be
/// readable: `train` only when `networks`) and checks the settings, once.
pub fn load(path: &Path) -> Result<NoiseFile> {
    let f: SettingsFile<UnitTrainFiles, NoiseSettings> = read_ron(path, "noise settings")?;
    let unit = named_file(path, "unit", &f.files.unit)?;
    let train = if f.settings.networks {
        named_file(path, "train", &f.files.train)?
    } else {
        resolve(path, &f.files.train)
    };
    Ok(SettingsFile {
        files: UnitTrainFiles { unit, train },
        settings: f
            .settings
            .check()
            .with_context(|| path.display().to_string())?,
    })
}

pub fn run(args: Args) -> Result<()> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("noise.ron"));
    let file = load(&config)?;
    let (unit_path, train_path) = (&file.files.unit, &file.files.train);
    let mut s = file.settings.clone();
    if args.n.is_some() || args.seed.is_some() {
        let mut o = s.into_inner();
        if let Some(n) = args.n {
            o.n_conditions = n;
        }
        if let Some(seed) = args.seed {
            o.seed = seed;
        }
        s = o.check().context("command-line overrides")?;
    }
    let staging = crate::settings_file::output_folder(
        &args.out,
        "cargo xtask noise",
        &inputs(&config, &file),
    )?;
    let bars = Bars::new(false);
    if 2 * s.n_conditions < 100 {
        bars.note(&format!(
            "noise: note: {} runs; an RMS from fewer than 100 runs has a sampling error above 7 % (1σ)",
            2 * s.n_conditions
        ));
    }
    let t0 = Instant::now();
    let unit = Unit::load(unit_path)?;
    let mut nets = None;
    if s.networks {
        let mut train = read_train(train_path)?;
        if let Some(g) = s.ga_generations {
            train.ga.generations = g;
        }
        train
            .check()
            .with_context(|| train_path.display().to_string())?;
        let camp = gyrowheel_studies::campaign(
            &unit,
            &gyrowheel_ratetable::Grid::Paper,
            &Default::default(),
            &bars,
        )?;
        let est = gyrowheel_studies::kit::recipe::paper_networks(
            &camp.fits,
            "steady campaign, paper grid",
            &train,
            s.seed,
            Some("train (GA-ANN)"),
            &bars,
        )?;
        nets = Some((est, train.ga.generations));
    }
    let secs = t0.elapsed().as_secs_f64();
    let made = nets.as_ref().map(|(e, g)| NetworksMade {
        campaign: "steady method, paper grid (287 conditions), noise-free".into(),
        train_settings: train_path.display().to_string(),
        ga_generations: *g,
        training_seed: s.seed,
        full_disc: e.envelope_check().is_full_disc(),
        seconds: secs,
    });
    let paper: Vec<PaperNetworks> = match (&nets, &made) {
        (Some((e, _)), Some(m)) => vec![PaperNetworks {
            estimator: e,
            made: m,
        }],
        _ => vec![],
    };
    let inputs = Inputs {
        unit: &unit,
        estimators: Estimators {
            paper: &paper,
            coupled: None,
        },
    };
    let st = Noise::run(&s, &inputs, &bars)?;
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask noise",
        Some(st.seed),
        vec![
            config.display().to_string(),
            unit_path.display().to_string(),
            train_path.display().to_string(),
        ],
        serde_json::to_value(&*s)?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::noise::write(&st, &mut out)?;
    staging.commit()?;
    let a = &st.acceptance;
    eprintln!(
        "noise: {} runs; {}: error RMS {:.3e} rad/s, floor {:.3e} rad/s, ratio {:.3} ({}); {:.1} s -> {}",
        st.n_runs,
        a.estimator,
        a.rms,
        a.floor_rms,
        a.ratio,
        if a.pass { "within 1.5×" } else { "NOT within 1.5×" },
        t0.elapsed().as_secs_f64(),
        args.out.join("noise.md").display()
    );
    Ok(())
}
