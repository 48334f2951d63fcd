//! The coupled-loop study (docs/coupled.md, "Calibrated and tested in the closed
//! loop") from a settings file, without networks; prints the JSON.
//!
//! `cargo run --release -p gyrowheel-studies --example coupled_loop -- [SETTINGS.ron] [SEED]`
//! (default `assets/coupled-loop.ron`; the units resolved relative to the file; SEED
//! replaces the seed and evaluates that one seed only).
type Result<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;
use gyrowheel_dynamics::Unit;
use gyrowheel_io::settings::SettingsFile;
use gyrowheel_studies::coupled_loop::{CoupledLoop, CoupledLoopSettings, Inputs};
use gyrowheel_studies::kit::study::{Estimators, Study as _, UnitEstimators};

/// The files the settings file names (its `train` is not read: no networks here).
#[derive(Debug)]
struct Files {
    units: Vec<std::path::PathBuf>,
    train: std::path::PathBuf,
}

impl Default for Files {
    fn default() -> Self {
        Files {
            units: vec!["units/design.ron".into(), "units/unit-a.ron".into()],
            train: "train.ron".into(),
        }
    }
}

gyrowheel_io::file_fields!(Files, units, train);

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let path = args
        .get(1)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root.join("coupled-loop.ron"));
    let f: SettingsFile<Files, CoupledLoopSettings> =
        gyrowheel_io::text::from_ron(&std::fs::read_to_string(&path)?)?;
    let mut s = f.settings;
    if let Some(seed) = args.get(2) {
        s.seed = seed.parse()?;
        s.eval_seeds.clear();
    }
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    let units = f
        .files
        .units
        .iter()
        .map(|u| Unit::load(dir.join(u)))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let su: Vec<UnitEstimators<'_>> = units
        .iter()
        .map(|unit| UnitEstimators {
            unit,
            estimators: Estimators::none(),
        })
        .collect();
    let s = s.check()?;
    let t0 = std::time::Instant::now();
    let r = CoupledLoop::run(&s, &Inputs { units: &su }, &gyrowheel_studies::Silent)?;
    for u in &r.units {
        for c in &u.calibrations {
            eprintln!("{} {}: {:.1} s", u.unit, c.method, c.seconds);
        }
    }
    eprintln!("total {:.1} s", t0.elapsed().as_secs_f64());
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}
