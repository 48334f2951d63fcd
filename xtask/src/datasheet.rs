//! `cargo xtask datasheet --unit U [--model M | --coupled C] [--config assets/datasheet.ron]
//! --out DIR`: the unit's datasheet in the form of a gyro test report
//! (gyrowheel-studies' `study::datasheet`; docs/datasheet.md). The estimator: the
//! paper's networks of a model file (`--model`), the coupled estimator of a coupled
//! model file (`--coupled`), or, with neither, Eq. (18) with the unit's exact Eq. (20)
//! coefficients at the test condition (the reference). Each unit of the unit-to-unit
//! spread is calibrated on its own, the same way (`--train`: the training settings of
//! each unit's networks with `--model`, default assets/train.ron).
//!
//! Writes, in `--out`: `datasheet.md`, `datasheet.json`, `datasheet_scale.png`,
//! `datasheet_response.png` and `datasheet_step.png` (when the dynamics run),
//! `datasheet_allan.png`,
//! `datasheet_psd.png`, each with a `.meta.json` provenance sidecar. Everything is
//! computed before anything is written; nothing the tool did not write is touched.
use crate::progress::Bars;
use crate::settings_file::read_ron;
use anyhow::{Context, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::file::CoupledModel;
use gyrowheel_estimator::load_estimator;
use gyrowheel_studies::dynamic::Estimator;
use gyrowheel_studies::kit::study::{Estimators, NetworksMade, PaperNetworks, Study as _};
use gyrowheel_studies::study::datasheet::{Cost, DatasheetSettings, DatasheetStudy, Inputs};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask datasheet`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The unit file.
    #[arg(long)]
    pub unit: PathBuf,
    /// A model file of the paper's networks (kind `paper-eq28`).
    #[arg(long, conflicts_with = "coupled")]
    pub model: Option<PathBuf>,
    /// A coupled model file (kind `coupled-second-order`).
    #[arg(long)]
    pub coupled: Option<PathBuf>,
    /// The training settings of each unit's own networks in the unit-to-unit spread
    /// (with `--model`); default assets/train.ron.
    #[arg(long, requires = "model")]
    pub train: Option<PathBuf>,
    /// Datasheet settings (RON); default assets/datasheet.ron. Its `unit` is not read
    /// (`--unit` is).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The reduced configuration (seconds): coarse curves, few units and seeds, a
    /// short static run. Without `--config`.
    #[arg(long, conflicts_with = "config")]
    pub reduced: bool,
    /// Output directory.
    #[arg(long, default_value = "results-datasheet")]
    pub out: PathBuf,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Hide progress bars even on a terminal.
    #[arg(long)]
    pub quiet: bool,
}

/// The estimator's cost per estimate against Eq. (18) with fixed coefficients, timed
/// over `n` telemetry samples about the condition (wall clock: reported, never
/// asserted).
fn measure_cost(est: &Estimator<'_>, reference: &Estimator<'_>, s: &[f64; 5], n: usize) -> Cost {
    let samples: Vec<[f64; 5]> = (0..n)
        .map(|k| {
            let d = (k as f64 / n as f64 - 0.5) * 1e-3;
            [
                s[0] + d * 1e-2,
                s[1] - d * 1e-2,
                s[2] + d,
                s[3] + d,
                s[4] - d,
            ]
        })
        .collect();
    let time = |e: &Estimator<'_>| {
        let mut acc = 0.0;
        let t = Instant::now();
        for v in &samples {
            let r = e.estimate(std::hint::black_box(v));
            acc += r.0 + r.1;
        }
        std::hint::black_box(acc);
        t.elapsed().as_secs_f64() * 1e9 / n as f64
    };
    // Warm both once, then take the better of three.
    let _ = (time(est), time(reference));
    let a = (0..3).map(|_| time(est)).fold(f64::INFINITY, f64::min);
    let b = (0..3)
        .map(|_| time(reference))
        .fold(f64::INFINITY, f64::min);
    Cost {
        samples: n,
        ns_per_sample: a,
        reference_ns_per_sample: b.max(1e-3),
    }
}

/// Reads a datasheet settings file, unchecked (`run` checks them once, with the command
/// line's seed). A `unit` the file may name is not read: `--unit` gives the unit.
pub fn read_settings(path: &Path) -> Result<DatasheetSettings> {
    let f: crate::settings_file::SettingsFile<crate::settings_file::UnitFile, DatasheetSettings> =
        read_ron(path, "datasheet settings")?;
    Ok(f.settings)
}

pub fn run(args: Args) -> Result<()> {
    let (mut s, config): (DatasheetSettings, Option<PathBuf>) = if args.reduced {
        (DatasheetSettings::reduced(), None)
    } else {
        let c = args
            .config
            .clone()
            .unwrap_or_else(|| crate::settings_file::default_asset("datasheet.ron"));
        (read_settings(&c)?, Some(c))
    };
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    let label = config
        .as_ref()
        .map(|c| c.display().to_string())
        .unwrap_or_else(|| "--reduced".into());
    // Checked once, here; the study takes only the checked settings.
    let checked = s.check().with_context(|| label.clone())?;
    let unit = Unit::load(&args.unit)?;
    let mut reads = vec![("--unit".to_string(), args.unit.clone())];
    if let Some(c) = &config {
        reads.push(("--config".into(), c.clone()));
    }
    if let Some(m) = &args.model {
        reads.push(("--model".into(), m.clone()));
    }
    if let Some(c) = &args.coupled {
        reads.push(("--coupled".into(), c.clone()));
    }
    // The training settings of each unit's own networks (read with `--model` only).
    let train_path = args
        .train
        .clone()
        .unwrap_or_else(|| crate::settings_file::default_asset("train.ron"));
    let train = if args.model.is_some() {
        reads.push(("--train".into(), train_path.clone()));
        crate::settings_file::read_train(&train_path)?
    } else {
        gyrowheel_gaann::TrainSettings::default()
    };
    let staging = crate::settings_file::output_folder(&args.out, "cargo xtask datasheet", &reads)?;
    let bars = Bars::new(args.quiet);
    let t0 = Instant::now();
    let p = checked.point();
    let paper = match &args.model {
        Some(m) => Some(load_estimator(m)?.estimator),
        None => None,
    };
    let coupled = match &args.coupled {
        Some(c) => {
            let (m, _) = CoupledModel::load(c)?;
            Some(m.compile(c)?)
        }
        None => None,
    };
    let made = NetworksMade::default();
    let nets: Vec<PaperNetworks> = paper
        .iter()
        .map(|e| PaperNetworks {
            estimator: e,
            made: &made,
        })
        .collect();
    let inputs = Inputs {
        unit: &unit,
        estimators: Estimators {
            paper: &nets,
            coupled: coupled.as_deref(),
        },
        train: Some(&train),
    };
    let (name, est, _) = inputs.estimator(&checked)?;
    let (_, exact, _) = Inputs {
        estimators: Estimators::none(),
        ..inputs
    }
    .estimator(&checked)?;
    let sheet = DatasheetStudy::run(&checked, &inputs, &bars)?;
    let i = (
        sheet.scale[0].curve[sheet.scale[0].curve.len() / 2]
            .current
            .0,
        sheet.scale[0].curve[sheet.scale[0].curve.len() / 2]
            .current
            .1,
    );
    let cost = measure_cost(
        &est,
        &exact,
        &[p.phi_x, p.phi_y, p.omega_s, i.0, i.1],
        20_000,
    );
    let mut inputs = vec![args.unit.display().to_string()];
    inputs.extend(config.iter().map(|c| c.display().to_string()));
    inputs.extend(args.model.iter().map(|m| m.display().to_string()));
    if args.model.is_some() {
        inputs.push(train_path.display().to_string());
    }
    inputs.extend(args.coupled.iter().map(|m| m.display().to_string()));
    let prov = gyrowheel_report::provenance(
        "gyrowheel xtask datasheet",
        Some(sheet.seed),
        inputs,
        serde_json::to_value(checked.get())?,
    );
    let mut out = gyrowheel_report::Artifacts::new(staging.path(), prov);
    gyrowheel_report::datasheet::write(&sheet, Some(&cost), &mut out)?;
    staging.commit()?;
    let (x, y) = (&sheet.scale[0], &sheet.scale[1]);
    eprintln!(
        "datasheet: {} / {name}: S−1 {:+.1} / {:+.1} ppm, nonlinearity {:.1} / {:.1} ppm FS, cross-axis {:+.0} / {:+.0} ppm, {:.1} s -> {}",
        unit.name,
        x.scale_factor_error_ppm,
        y.scale_factor_error_ppm,
        x.nonlinearity_ppm,
        y.nonlinearity_ppm,
        x.cross_axis * 1e6,
        y.cross_axis * 1e6,
        t0.elapsed().as_secs_f64(),
        args.out.join("datasheet.md").display()
    );
    Ok(())
}
