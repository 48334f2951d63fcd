//! Why the noise study's window sweep can show a 25-period window well above the
//! current-noise floor (docs/noise.md §3, "The 25-period window"): the sweep of the
//! pipeline's settings (`assets/noise-pipeline.ron`; by default its former 10 conditions × 2 axes, windows
//! 1, 5, 25 spin periods) repeated over `R` seeds, splitting each run's error into the
//! current sensor's share (reported − applied currents) and the rest.
//!
//! `cargo run --release -p gyrowheel-studies --example window_spread -- [R] [CONDITIONS]`
type Result<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;
/// Per run and window: (total error, current share, rest, floor).
type Split = (f64, f64, f64, f64);
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{run_rng, ClosedLoopSettings, Sensors};
use gyrowheel_ratetable::{Axis, GridPoint, TableRates};
use gyrowheel_studies::noise::{
    exact_coefficients, invert_single, rate_gain, simulate_reported, CurrentFloor, NoiseSettings,
};
use gyrowheel_studies::sample::Sampling;
use rayon::prelude::*;

/// The files the settings file names (its `train` is not read here).
#[derive(Debug)]
struct Files {
    unit: std::path::PathBuf,
    train: std::path::PathBuf,
}

impl Default for Files {
    fn default() -> Self {
        Files {
            unit: "units/design.ron".into(),
            train: "train.ron".into(),
        }
    }
}

gyrowheel_io::file_fields!(Files, unit, train);

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let reps: u64 = args.get(1).map(|a| a.parse()).transpose()?.unwrap_or(8);
    let nc: usize = args.get(2).map(|a| a.parse()).transpose()?.unwrap_or(10);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let f: gyrowheel_io::settings::SettingsFile<Files, NoiseSettings> =
        gyrowheel_io::text::from_ron(&std::fs::read_to_string(root.join("noise-pipeline.ron"))?)?;
    let s = f.settings;
    let unit = Unit::load(root.join(&f.files.unit))?;
    let rates = TableRates::default().values();
    let cl = ClosedLoopSettings {
        steps_per_period: s.steps_per_period,
        settle_periods: s.settle_periods,
        average_periods: s.average_periods,
        sensors: Sensors::Custom(s.sensors),
        ..ClosedLoopSettings::default()
    };
    let windows = s.windows.clone();
    println!("seed windows: ratio(total) ratio(current share) ratio(rest) corr(current,rest)");
    for r in 0..reps {
        let seed = s.seed + r;
        let conds = Sampling::of_unit(&unit, s.rate_max)
            .draw(nc, gyrowheel_studies::seeds::derive(seed, 0x77));
        let jobs: Vec<(usize, Axis)> = (0..nc).flat_map(|c| [(c, Axis::X), (c, Axis::Y)]).collect();
        // per job, per window: (total error, current share, rest, floor)
        let per: Vec<Vec<Split>> = jobs
            .par_iter()
            .map(|&(ci, axis)| -> Result<Vec<Split>> {
                let c = &conds[ci];
                let p = GridPoint {
                    phi_x: c.phi_x,
                    phi_y: c.phi_y,
                    omega_s: c.omega_s,
                };
                let rate = if axis == Axis::X { c.w_x } else { c.w_y };
                let rng = run_rng(gyrowheel_gaann::derive_seed(seed, 0x5E05 + 100), ci, axis);
                let rs = simulate_reported(&unit, &p, axis, rate, &cl, &windows, rng)?;
                rs.iter()
                    .map(|rp| {
                        let f = exact_coefficients(&unit, rp.phi_x, rp.phi_y, rp.omega_s, &rates)?;
                        let inv = |ix, iy| {
                            invert_single(&unit, rp.phi_x, rp.phi_y, rp.omega_s, axis, ix, iy, &f)
                                .map(|w| w - rate)
                        };
                        let tot = inv(rp.i_x, rp.i_y)?;
                        let rest = inv(rp.applied_i_x, rp.applied_i_y)?;
                        let fl = rate_gain(&unit, c.phi_x, c.phi_y, c.omega_s)
                            * CurrentFloor::new(&s.sensors, rp.samples).sigma_mean;
                        Ok((tot, tot - rest, rest, fl))
                    })
                    .collect()
            })
            .collect::<Result<_>>()?;
        let mut line = format!("{seed}");
        for (k, w) in windows.iter().enumerate() {
            let n = per.len() as f64;
            let ms = |g: &dyn Fn(&Split) -> f64| {
                (per.iter().map(|v| g(&v[k]).powi(2)).sum::<f64>() / n).sqrt()
            };
            let fl = ms(&|t| t.3);
            let cov = per.iter().map(|v| v[k].1 * v[k].2).sum::<f64>() / n;
            let (tot, cur, rest) = (ms(&|t| t.0), ms(&|t| t.1), ms(&|t| t.2));
            line += &format!(
                " | w{w}: {:.3} {:.3} {:.3} {:+.2}",
                tot / fl,
                cur / fl,
                rest / fl,
                cov / (cur * rest)
            );
        }
        println!("{line}");
    }
    Ok(())
}
