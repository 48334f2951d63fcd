//! The planner checked against its own plans: each planned campaign simulated with
//! the lab errors of the settings (crate gyrowheel-ratetable `lab`: the current noise
//! of the dwell, the table's scale error, axis tilt, yaw and ripple at their specified
//! magnitudes), calibrated by the real estimator (the paper's networks with
//! `assets/train.ron`, or the coupled calibration) at several seeds, and its true worst
//! error set against the prediction.
//!
//! `cargo run --release -p gyrowheel-studies --example plan_check -- CONFIG [SEEDS] [best|grids|all] [density=D] [dwells=A,B,..]`
//!
//! CONFIG: planner settings (`assets/plan.ron`); SEEDS: comma list (default 1,2,3);
//! `best` (default) checks the recommended plan; `grids` checks every grid at its
//! cheapest dwell that meets the target (its longest dwell if none does); `all` every
//! candidate. `density=D` replaces the noise by a density D (A/√Hz), `dwells=..` the
//! candidate dwells (s).
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::Study as _;
use gyrowheel_studies::plan::{check_candidate, markdown, truth, Inputs, PlanSettings, Planner};

/// The unit file the settings file names.
#[derive(Debug, Default)]
struct Files {
    unit: std::path::PathBuf,
}

gyrowheel_io::file_fields!(Files, unit);

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let config = std::path::PathBuf::from(
        args.first()
            .ok_or("usage: plan_check CONFIG [SEEDS] [best|grids]")?,
    );
    let seeds: Vec<u64> = args
        .get(1)
        .map(|s| s.split(',').map(|v| v.parse()).collect::<Result<_, _>>())
        .transpose()?
        .unwrap_or_else(|| vec![1, 2, 3]);
    let mode = args.get(2).map(String::as_str).unwrap_or("best");
    let text = std::fs::read_to_string(&config)?;
    let f: gyrowheel_io::settings::SettingsFile<Files, PlanSettings> =
        gyrowheel_io::text::from_ron(&text)?;
    let mut s = f.settings;
    for a in args.iter().skip(3) {
        match a.split_once('=') {
            Some(("density", v)) => {
                s.noise = gyrowheel_studies::plan::NoiseSpec::Density(v.parse()?)
            }
            Some(("dwells", v)) => {
                s.search.dwells = v.split(',').map(|x| x.parse()).collect::<Result<_, _>>()?
            }
            _ => return Err(format!("unknown option `{a}` (density=D, dwells=A,B,..)").into()),
        }
    }
    let unit = Unit::load(
        config
            .parent()
            .unwrap_or(std::path::Path::new(""))
            .join(&f.files.unit),
    )?;
    let train_path = config
        .parent()
        .unwrap_or(std::path::Path::new(""))
        .join("train.ron");
    let train = gyrowheel_gaann::TrainSettings::from_ron(&std::fs::read_to_string(&train_path)?)?;
    let t0 = std::time::Instant::now();
    let s = s.check()?;
    let p = Planner::run(&s, &Inputs { unit: &unit }, &gyrowheel_studies::Silent)?;
    eprintln!("planned in {:.1} s", t0.elapsed().as_secs_f64());
    print!("{}", markdown(&p));
    let picks: Vec<usize> = match mode {
        "best" => vec![p.recommended],
        "grids" => p
            .grids
            .iter()
            .map(|g| {
                let of: Vec<usize> = (0..p.candidates.len())
                    .filter(|&i| p.candidates[i].grid == g.grid)
                    .collect();
                of.iter()
                    .copied()
                    .find(|&i| p.candidates[i].meets_target)
                    .unwrap_or(*of.last().expect("dwells"))
            })
            .collect(),
        "all" => (0..p.candidates.len()).collect(),
        other => return Err(format!("unknown mode `{other}` (best, grids or all)").into()),
    };
    // Truth on conditions the planner did not see (another seed).
    let t = truth(
        &unit,
        s.estimator,
        s.search.conditions,
        s.search.rate_max,
        s.search.seed + 1,
    )?;
    println!("\n| grid | dwell (s) | table time (h) | predicted (rad/s) | seed | achieved (rad/s) | achieved / predicted |");
    println!("|---|---|---|---|---|---|---|");
    for i in picks {
        let c = &p.candidates[i];
        for &seed in &seeds {
            let r = check_candidate(&unit, &s, c, &t, &train, seed)?;
            println!(
                "| {} | {} | {:.1} | {:.2e} | {} | {:.2e} | {:.2} |",
                r.grid, r.dwell, c.hours, r.predicted, r.seed, r.achieved, r.ratio
            );
        }
    }
    eprintln!("done in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
