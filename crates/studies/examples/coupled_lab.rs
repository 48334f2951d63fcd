//! The coupled calibration from lab-like campaigns, its accuracy estimate against the
//! true worst error on units never seen (docs/lab.md, "The coupled estimator from a
//! lab's campaign").
//!
//! `cargo run --release -p gyrowheel-studies --example coupled_lab -- [--units N]
//! [--unit-seed S] [--seeds 1,2,3] [--sigma 0,1e-6,3e-6] [--yaw G] [--scale S]
//! [--grid disc|disc:12] [--n-eval N] [--draws D] [--rates N] [--dwell T] [--no-correct]
//! [--require E] [--truth-offset K]`
//!
//! `--dwell T` replaces `--sigma` by the noise preset's current channel over T s per
//! test; `--rates N` the table rates per axis (11); `--require E` the level whose
//! decisions are printed (1e-6 rad/s).
//!
//! Per unit (±10 % deviations of the design unit, drawn from the unit seed; `--units 0`
//! takes the design unit itself), per current noise σ (A per test mean) and seed: the
//! steady campaign of the grid with tests about x_c, y_c and the diagonal, the lab
//! errors (`Sigma(σ)`, the mount's yaw, the scale error) on the campaign's seed, the
//! coupled calibration, its diagnostics and accuracy estimate (seeded with the same
//! seed), and the true worst error over `n-eval` random conditions of the full disc
//! with both rates uniform in ±0.05 rad/s (truth: the unit's steady state, seed +
//! `--truth-offset`, 1000) and over the envelope's extremes (the rim at 96 directions ×
//! the spin-rate ends × the rate square's 8 boundary points, no seed); `--require`
//! decided three ways on the estimate's band (met, not met, undecided).
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::model::Requirement;
use gyrowheel_ratetable::coupled::{SurfaceSettings, YawCorrection};
use gyrowheel_ratetable::coupled_accuracy::{calibrate_and_estimate, AccuracySettings};
use gyrowheel_ratetable::lab::{CurrentNoise, LabErrors, Misalignment};
use gyrowheel_ratetable::{run_campaign, Axis, CampaignSettings, RawData, Silent, TableRates};
use gyrowheel_studies::kit::truth::envelope_truth;
use gyrowheel_studies::lab_coupled::true_error;
use gyrowheel_studies::plan::{truth, EstimatorKind, PlanGrid};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| -> Option<String> {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let list = |name: &str, default: &str| -> Vec<f64> {
        get(name)
            .unwrap_or_else(|| default.into())
            .split(',')
            .map(|v| v.parse().expect("number"))
            .collect()
    };
    let n_units: usize = get("--units").map_or(3, |v| v.parse().expect("--units"));
    let unit_seed: u64 = get("--unit-seed").map_or(777, |v| v.parse().expect("--unit-seed"));
    let seeds: Vec<u64> = list("--seeds", "1,2,3").iter().map(|&s| s as u64).collect();
    let sigmas = list("--sigma", "0,1e-6,3e-6,1e-5,3e-5");
    let yaw: f64 = get("--yaw").map_or(0.0, |v| v.parse().expect("--yaw"));
    let scale: f64 = get("--scale").map_or(0.0, |v| v.parse().expect("--scale"));
    // `--truth-offset K`: the truth's random conditions on seed + K (1000)
    let truth_offset: u64 =
        get("--truth-offset").map_or(1000, |v| v.parse().expect("--truth-offset"));
    let n_eval: usize = get("--n-eval").map_or(250, |v| v.parse().expect("--n-eval"));
    let draws: usize = get("--draws").map_or(4, |v| v.parse().expect("--draws"));
    let rates: usize = get("--rates").map_or(11, |v| v.parse().expect("--rates"));
    // `--no-correct`: keep the mount's yaw (calibrate's `--no-correct`)
    let yaw_mode = if args.iter().any(|a| a == "--no-correct") {
        YawCorrection::Off
    } else {
        YawCorrection::Auto
    };
    // `--dwell T`: the noise preset's current channel over T s per test (replaces --sigma)
    let dwell: Option<f64> = get("--dwell").map(|v| v.parse().expect("--dwell"));
    let sigmas = if dwell.is_some() {
        vec![f64::NAN]
    } else {
        sigmas
    };
    let grid = PlanGrid::parse(&get("--grid").unwrap_or_else(|| "disc".into()))?;
    let units: Vec<Unit> = if n_units == 0 {
        vec![Unit::design()]
    } else {
        gyrowheel_studies::montecarlo::draw_deviations(n_units, 0.10, unit_seed)
            .iter()
            .enumerate()
            .map(|(i, d)| Unit::with_deviation(&format!("u{i}"), *d))
            .collect::<Result<_, _>>()?
    };
    let surfaces = grid.surfaces();
    println!(
        "grid {} (surfaces {}, {}), {rates} rates, dwell {dwell:?} (preset channel), yaw {yaw}, scale {scale}, {n_eval} conditions, {draws} draws",
        grid.name(),
        surfaces.deg_xy,
        surfaces.deg_z
    );
    let require: f64 = get("--require").map_or(1e-6, |v| v.parse().expect("--require"));
    println!("`--require {require:e}`: met when the band's high end is at most it, not met when its low end is over it, else undecided; right when the true max is on the same side; true max over the random conditions and the envelope's extremes");
    println!("| unit | sigma (A) | seed | inferred sigma (A) | yaw read (rad) | yaw se (rad) | yaw flagged | kappa | kappa sd | kappa at bracket | true max | true max random / rim | estimate | band | held out | Lebesgue | interpolation | noise (min, max of draws) | yaw part | ratio | require | true RMS | s |");
    println!(
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for unit in &units {
        // the envelope's extremes (no seed), once per unit
        let rim = envelope_truth(unit, 0.05)?;
        for &sigma in &sigmas {
            for &seed in &seeds {
                let t0 = Instant::now();
                let mut t = truth(
                    unit,
                    EstimatorKind::Coupled,
                    n_eval,
                    0.05,
                    seed + truth_offset,
                )?;
                let random_only = t.clone();
                t.runs.extend_from_slice(&rim.runs);
                let lab = LabErrors {
                    noise: if dwell.is_some() {
                        CurrentNoise::Preset
                    } else if sigma > 0.0 {
                        CurrentNoise::Sigma(sigma)
                    } else {
                        CurrentNoise::Off
                    },
                    dwell: dwell.unwrap_or(0.0),
                    scale,
                    misalignment: Misalignment {
                        x: 0.0,
                        y: 0.0,
                        z: yaw,
                    },
                    ..LabErrors::default()
                };
                let cs = CampaignSettings {
                    rates: TableRates::Even {
                        count: rates,
                        max: 0.05,
                    },
                    axes: vec![Axis::X, Axis::Y, Axis::XY],
                    seed,
                    lab,
                    ..CampaignSettings::default()
                };
                let camp = run_campaign(unit, &grid.grid(), &cs, &Silent)?;
                let raw = RawData {
                    path: "lab".into(),
                    lines: Vec::new(),
                    rows: camp.raw,
                };
                let s: SurfaceSettings = surfaces;
                let out = calibrate_and_estimate(
                    &raw,
                    &s,
                    "lab",
                    yaw_mode,
                    &AccuracySettings {
                        draws,
                        conditions: 250,
                        seed,
                    },
                )?;
                let (model, diag, acc) = (&out.calibration.model, &out.diagnostics, &out.accuracy);
                let est = model.compile(std::path::Path::new("lab"))?;
                let (worst, rms) = true_error(&*est, &t);
                let (worst_random, _) = true_error(&*est, &random_only);
                let (worst_rim, _) = true_error(&*est, &rim);
                let mut record = model.clone();
                gyrowheel_ratetable::coupled_accuracy::record(&mut record, diag, acc);
                let verdict = record.settings.accuracy.expect("recorded").decide(require);
                let decision = match (verdict, worst <= require) {
                    (Requirement::Met, true) => "met (right)".to_string(),
                    (Requirement::NotMet, false) => "not met (right)".to_string(),
                    (Requirement::Met, false) => "met (WRONG)".to_string(),
                    (Requirement::NotMet, true) => "not met (WRONG)".to_string(),
                    (Requirement::Undecided { dwell }, t) => format!(
                        "undecided (true {}; dwell {})",
                        if t { "within" } else { "over" },
                        dwell.map_or("-".to_string(), |d| format!("x{d:.2}"))
                    ),
                    (_, _) => "?".to_string(),
                };
                let bracket = out.calibration.kappa_search.map_or("-", |k| {
                    if k.at_bracket {
                        "yes"
                    } else {
                        "no"
                    }
                });
                println!(
                    "| {} | {sigma:.1e} | {seed} | {:.2e} | {:.2e}{} | {:.1e} | {} | {:.3} | {:.2} | {bracket} | {worst:.2e} | {worst_random:.2e} / {worst_rim:.2e} | {:.2e} | {:.2e} – {:.2e} | {:.2e} | {:.2} | {:.2e} | {:.2e} ({:.2e}, {:.2e}) | {:.2e} | {:.2} | {decision} | {rms:.2e} | {:.1} |",
                    unit.name,
                    diag.sigma_current,
                    diag.yaw,
                    if diag.yaw_corrected != 0.0 { " (corrected)" } else { "" },
                    diag.yaw_se,
                    if diag.yaw_significant { "yes" } else { "no" },
                    model.kappa,
                    acc.kappa_sd,
                    acc.estimate,
                    acc.band.low,
                    acc.band.high,
                    acc.interpolation_held_out,
                    acc.lebesgue,
                    acc.interpolation,
                    acc.noise,
                    acc.noise_min,
                    acc.noise_max,
                    acc.yaw,
                    acc.estimate / worst,
                    t0.elapsed().as_secs_f64()
                );
            }
        }
    }
    Ok(())
}
