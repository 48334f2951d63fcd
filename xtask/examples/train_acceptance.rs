//! Measurement study of the trainer (not a command): units never seen (deviations
//! uniform in ±10 % on every parameter, drawn from their own seed), each calibrated by
//! the default chain (steady campaign on the paper grid, training with a settings file)
//! at several training seeds, read with noise-free single-axis steady telemetry at
//! random conditions in the paper's range; prints p95 and max |rate error| per run,
//! the training record of each network, and the accuracy estimate from the
//! calibration data alone when the settings ask for it.
//!
//!     cargo run --release -p xtask --example train_acceptance -- \
//!         [--units 5] [--unit-seed 4242] [--seeds 1,2,3] [--config assets/train.ron] \
//!         [--restarts N] [--n-eval 250] [--cv [--retrain] [--cv-generations G]] \
//!         [--sigma 0,1e-6,3e-6 [--noise-per-unit]] [--save DIR]
//!
//! `--sigma` runs every unit and seed at each σ (A) of current noise on each test
//! mean (the campaign's lab errors, the noise drawn from the run's seed, so the same
//! draws, scaled, for every unit and σ; with `--noise-per-unit` from the run's seed
//! and the unit's own stream of the unit seed, so that each unit and seed has its own);
//! the truth
//! telemetry stays noise-free, so the error measured is the calibration's.
//! `--cv` adds the accuracy estimate (the reference-surface method; `--retrain` the
//! networks retrained on every fold) and the ratio of the estimated max to the true max.
//! `--save DIR` writes each run for `accuracy_replay`, with the networks' and the
//! reference's response leverages at the probes and the truth conditions.
use anyhow::{Context, Result};
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::{Deviation, Unit};
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use gyrowheel_gaann::{CampaignData, TrainSettings};
use gyrowheel_ratetable::{run_campaign, CampaignSettings, CurrentNoise, Grid, LabErrors, Silent};
use gyrowheel_studies::kit::{
    seeds::{derive, Stream},
    units::draw_deviations,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;

fn arg<T: std::str::FromStr>(name: &str, default: T) -> T {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|i| a.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn flag(name: &str) -> bool {
    std::env::args().any(|x| x == name)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let p = q * (sorted.len() - 1) as f64;
    let i = p.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (p - i as f64) * (sorted[j] - sorted[i])
}

fn main() -> Result<()> {
    let n_units: usize = arg("--units", 5);
    let unit_seed: u64 = arg("--unit-seed", 4242);
    let first_unit: usize = arg("--first-unit", 0);
    let seeds: String = arg("--seeds", "1,2,3".to_string());
    let seeds: Vec<u64> = seeds.split(',').filter_map(|s| s.parse().ok()).collect();
    let config: String = arg("--config", "assets/train.ron".to_string());
    let n_eval: usize = arg("--n-eval", 250);
    let sigmas: String = arg("--sigma", "0".to_string());
    let sigmas: Vec<f64> = sigmas.split(',').filter_map(|s| s.parse().ok()).collect();
    let mut settings = TrainSettings::from_ron(&std::fs::read_to_string(&config)?)?;
    if let Some(r) = std::env::args()
        .position(|x| x == "--restarts")
        .map(|_| arg("--restarts", 1usize))
    {
        settings.restarts = r;
    }
    if let Some(g) = std::env::args()
        .position(|x| x == "--generations")
        .map(|_| arg("--generations", 50usize))
    {
        settings.ga.generations = g;
    }
    let cv = flag("--cv");
    let save_dir: Option<String> = std::env::args()
        .position(|x| x == "--save")
        .map(|_| arg("--save", String::new()));
    if let Some(g) = std::env::args()
        .position(|x| x == "--cv-generations")
        .map(|_| arg("--cv-generations", 10usize))
    {
        settings.accuracy.ga_generations = Some(g);
    }
    let noise_per_unit = std::env::args().any(|x| x == "--noise-per-unit");
    // the Monte Carlo's units: ±10 % deviations from the unit seed's deviation stream
    let devs: Vec<Deviation> = draw_deviations(first_unit + n_units, 0.10, unit_seed);
    // Conditions: φ ≤ 4°, λ ∈ [0, 90°], ωs in the spin range, rates ±0.05 rad/s.
    let env = Unit::design().envelope;
    let mut crng = ChaCha12Rng::seed_from_u64(Stream::MonteCarloConditions.seed(unit_seed));
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * crng.random::<f64>();
    let conds: Vec<[f64; 5]> = (0..n_eval)
        .map(|_| {
            let phi = u(0.0, env.tilt_max());
            let lam = u(0.0, std::f64::consts::FRAC_PI_2);
            let ws = u(env.spin_min, env.spin_max);
            [
                phi * lam.cos(),
                phi * lam.sin(),
                ws,
                u(-0.05, 0.05),
                u(-0.05, 0.05),
            ]
        })
        .collect();
    println!(
        "config {config}, restarts {}, generations {}, {} conditions x 2 axes",
        settings.restarts,
        settings.ga.generations,
        conds.len()
    );
    println!("unit seed p95 max | est_p95 est_max | per network: epochs stop gamma collapsed-restarts | seconds");
    for (ui, dev) in devs.iter().enumerate().skip(first_unit) {
        let name = format!("u{ui}");
        let unit = Unit::with_deviation(&name, *dev)?;
        // Truth telemetry once per unit.
        let tele: Vec<(Telemetry, usize, f64)> = conds
            .iter()
            .flat_map(|c| {
                (0..2).map(move |k| {
                    let (wx, wy) = if k == 0 { (c[3], 0.0) } else { (0.0, c[4]) };
                    (c, k, wx, wy)
                })
            })
            .map(|(c, k, wx, wy)| {
                let s = steady_state(
                    &unit.truth,
                    &Condition {
                        phi_x: c[0],
                        phi_y: c[1],
                        omega_s: c[2],
                        omega_c: nalgebra::Vector3::new(wx, wy, 0.0),
                    },
                )?;
                Ok((
                    Telemetry {
                        phi_x: c[0],
                        phi_y: c[1],
                        omega_s: c[2],
                        i_x: s.i_x,
                        i_y: s.i_y,
                    },
                    k,
                    if k == 0 { wx } else { wy },
                ))
            })
            .collect::<Result<_>>()?;
        for (&sigma, &seed) in sigmas
            .iter()
            .flat_map(|s| seeds.iter().map(move |d| (s, d)))
        {
            // The campaign with σ of current noise on each test mean (crate lab errors),
            // its noise drawn from the run's seed; σ = 0 is the ideal campaign.
            let cs = CampaignSettings {
                seed: if noise_per_unit {
                    derive(
                        seed,
                        Stream::AcceptanceCampaignNoise.seed_at(unit_seed, ui as u64),
                    )
                } else {
                    seed
                },
                lab: LabErrors {
                    noise: if sigma > 0.0 {
                        CurrentNoise::Sigma(sigma)
                    } else {
                        CurrentNoise::Off
                    },
                    ..LabErrors::default()
                },
                ..CampaignSettings::default()
            };
            let camp = run_campaign(&unit, &Grid::Paper, &cs, &Silent)?;
            let f = &camp.fits;
            let data = CampaignData {
                source: name.clone(),
                phi_x: f.iter().map(|f| f.phi_x).collect(),
                phi_y: f.iter().map(|f| f.phi_y).collect(),
                omega_s: f.iter().map(|f| f.omega_s).collect(),
                delta_rex: f.iter().map(|f| f.delta_rex).collect(),
                delta_rey: f.iter().map(|f| f.delta_rey).collect(),
                k_tx: f.iter().map(|f| f.k_tx).collect(),
                k_ty: f.iter().map(|f| f.k_ty).collect(),
                residuals: gyrowheel_studies::campaign_data(f, "").residuals,
            };
            let t0 = std::time::Instant::now();
            let trained =
                gyrowheel_gaann::train_paper_model_full(&data, &settings.check()?, seed, &Silent)
                    .context("training")?;
            let est_acc = if cv {
                Some(if flag("--retrain") {
                    gyrowheel_gaann::estimate_accuracy_retrain(&data, &settings, seed, &Silent)?
                } else {
                    gyrowheel_gaann::estimate_accuracy(&data, &trained, &settings)?
                })
            } else {
                None
            };
            let model = &trained.model;
            for n in &trained.networks {
                if !n.collapse_reasons.is_empty() {
                    println!(
                        "   kept network collapsed: {}",
                        n.collapse_reasons.join("; ")
                    );
                }
            }
            // The kept networks' (δ_rex, δ_rey, k_tx, k_ty) at a condition, each with its
            // baseline.
            let coef = |x: [f64; 3]| -> [f64; 4] {
                std::array::from_fn(|k| {
                    gyrowheel_gaann::predict_target(
                        &trained.networks[k],
                        &trained.baselines[k],
                        k,
                        x,
                    )
                })
            };
            // Held-out split rows (validation + test) with the final networks.
            let mut ho: Vec<f64> = Vec::new();
            for &r in trained.split.validation.iter().chain(&trained.split.test) {
                let p = coef([data.phi_x[r], data.phi_y[r], data.omega_s[r]]);
                let t = [
                    data.delta_rex[r],
                    data.delta_rey[r],
                    data.k_tx[r],
                    data.k_ty[r],
                ];
                ho.extend(
                    gyrowheel_gaann::accuracy::rate_errors(p, t, 0.05)
                        .iter()
                        .map(|e| e.abs()),
                );
            }
            ho.sort_by(f64::total_cmp);
            let folds_txt = est_acc
                .as_ref()
                .map(|a| {
                    a.folds
                        .iter()
                        .map(|f| format!("{}:{:.1e}", f.held_out, f.max))
                        .collect::<Vec<_>>()
                        .join(" ")
                })
                .unwrap_or_default();
            println!(
                "   split-held-out p95 {:.2e} max {:.2e} | {folds_txt}",
                quantile(&ho, 0.95),
                ho[ho.len() - 1]
            );
            if let Some(dir) = save_dir.as_ref() {
                // The run's campaign, the kept networks' coefficients at the audit's
                // probes and at the truth conditions, and the truth: enough to replay
                // the accuracy estimate (`--example accuracy_replay`) without training.
                let probes: Vec<[f64; 4]> = gyrowheel_gaann::accuracy::probes(&data)
                    .into_iter()
                    .map(coef)
                    .collect();
                let truth: Vec<[f64; 7]> = tele
                    .iter()
                    .map(|(t, k, w)| [t.phi_x, t.phi_y, t.omega_s, t.i_x, t.i_y, *k as f64, *w])
                    .collect();
                let truth_coef: Vec<[f64; 4]> = tele
                    .iter()
                    .map(|(t, _, _)| coef([t.phi_x, t.phi_y, t.omega_s]))
                    .collect();
                // The networks' and the reference's linearized response leverages
                // (gaann::response) at the probes and at the truth conditions.
                let all: Vec<usize> = (0..data.n_rows()).collect();
                let full = gyrowheel_gaann::reference::Reference::fit(
                    &data,
                    &all,
                    gyrowheel_gaann::reference::reference_basis(&data),
                )
                .context("reference")?;
                let lev_of = |xs: &[[f64; 3]]| -> Result<Vec<[f64; 12]>> {
                    Ok(
                        gyrowheel_gaann::response::response_leverage(&data, &trained, &full, xs)
                            .context("response leverage")?
                            .into_iter()
                            .map(|l| {
                                let mut o = [0.0; 12];
                                o[..4].copy_from_slice(&l.network);
                                o[4..8].copy_from_slice(&l.difference);
                                o[8..].copy_from_slice(&l.reference);
                                o
                            })
                            .collect(),
                    )
                };
                let lev_probes = lev_of(&gyrowheel_gaann::accuracy::probes(&data))?;
                let lev_truth = lev_of(
                    &tele
                        .iter()
                        .map(|(t, _, _)| [t.phi_x, t.phi_y, t.omega_s])
                        .collect::<Vec<_>>(),
                )?;
                let rec = serde_json::json!({
                    "lev_probes": lev_probes, "lev_truth": lev_truth,
                    "unit": name, "seed": seed, "sigma": sigma, "campaign_seed": cs.seed,
                    "phi_x": data.phi_x, "phi_y": data.phi_y, "omega_s": data.omega_s,
                    "delta_rex": data.delta_rex, "delta_rey": data.delta_rey,
                    "k_tx": data.k_tx, "k_ty": data.k_ty,
                    "probes": probes, "truth": truth, "truth_coef": truth_coef,
                    "gamma": trained.networks.iter().map(|n| n.training.gamma).collect::<Vec<f64>>(),
                    "n_train": trained.split.train.len(),
                    "unit_seed": unit_seed,
                    "rms_x": f.iter().map(|f| f.rms_x).collect::<Vec<f64>>(),
                    "rms_y": f.iter().map(|f| f.rms_y).collect::<Vec<f64>>(),
                    "n_x": f.iter().map(|f| f.n_x).collect::<Vec<usize>>(),
                    "n_y": f.iter().map(|f| f.n_y).collect::<Vec<usize>>(),
                });
                std::fs::create_dir_all(dir)?;
                std::fs::write(
                    format!("{dir}/{name}-s{seed}-sig{sigma:.1e}.json"),
                    serde_json::to_string(&rec)?,
                )?;
            }
            let est = PaperEstimator::from_model(model)?;
            let mut e: Vec<f64> = tele
                .iter()
                .map(|(t, k, w)| {
                    let r = est.estimate(t);
                    (if *k == 0 { r.omega_cx } else { r.omega_cy } - w).abs()
                })
                .collect();
            e.sort_by(f64::total_cmp);
            let mut nets = String::new();
            for n in [&model.delta_rex, &model.delta_rey, &model.k_tx, &model.k_ty] {
                let t = &n.training;
                let collapsed = t.restarts.iter().filter(|r| r.collapsed).count();
                nets += &format!(
                    " {}:{}/{}/{:.1e}/{}of{}",
                    &n.name,
                    t.epochs_run,
                    t.stop_reason,
                    t.gamma,
                    collapsed,
                    t.restarts.len().max(1)
                );
            }
            let (ep, em) = est_acc
                .as_ref()
                .map(|a| (a.p95, a.max))
                .unwrap_or((f64::NAN, f64::NAN));
            println!(
                "{name} {seed} sigma {sigma:.1e} {:.2e} {:.2e} | {:.2e} {:.2e} ratio {:.2} |{nets} | {:.0}",
                quantile(&e, 0.95),
                e[e.len() - 1],
                ep,
                em,
                em / e[e.len() - 1],
                t0.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
