//! Measurement study (not a command): the reference surface of the accuracy estimate
//! on campaigns with current noise. For each unit, σ and seed: the leave-one-out folds'
//! raw errors (as `estimate_accuracy` computes them) at several truncations of the
//! fold solves, and the full reference's true error at random off-grid conditions
//! (truth: the unit's own Eq. (20) fit there, noise-free), through Eq. (28) at ±0.05.
//!
//!     cargo run --release -p xtask --example lab_reference -- [--units 3] [--sigma 0,1e-5]
use anyhow::Result;
use gyrowheel_dynamics::Unit;
use gyrowheel_gaann::accuracy::{folds, quantile, rate_errors, reference_basis, Reference};
use gyrowheel_gaann::CampaignData;
use gyrowheel_ratetable::{
    run_campaign, CampaignSettings, CurrentNoise, FitRow, Grid, GridPoint, LabErrors, Silent,
};
use gyrowheel_studies::kit::{seeds::Stream, units::draw_deviations};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;

fn arg(name: &str, default: &str) -> String {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|i| a.get(i + 1).cloned())
        .unwrap_or_else(|| default.to_string())
}

fn data_of(f: &[FitRow]) -> CampaignData {
    CampaignData {
        source: "lab".into(),
        phi_x: f.iter().map(|f| f.phi_x).collect(),
        phi_y: f.iter().map(|f| f.phi_y).collect(),
        omega_s: f.iter().map(|f| f.omega_s).collect(),
        delta_rex: f.iter().map(|f| f.delta_rex).collect(),
        delta_rey: f.iter().map(|f| f.delta_rey).collect(),
        k_tx: f.iter().map(|f| f.k_tx).collect(),
        k_ty: f.iter().map(|f| f.k_ty).collect(),
        residuals: gyrowheel_studies::campaign_data(f, "").residuals,
    }
}

fn main() -> Result<()> {
    let n_units: usize = arg("--units", "3").parse()?;
    let sigmas: Vec<f64> = arg("--sigma", "0,1e-6,3e-6,1e-5,3e-5")
        .split(',')
        .filter_map(|s| s.parse().ok())
        .collect();
    let seeds: Vec<u64> = arg("--seeds", "1,2,3")
        .split(',')
        .filter_map(|s| s.parse().ok())
        .collect();
    let rconds: Vec<f64> = arg("--rcond", "1e-12,1e-8,1e-6,1e-4,1e-3")
        .split(',')
        .filter_map(|s| s.parse().ok())
        .collect();
    let unit_seed: u64 = arg("--unit-seed", "777").parse()?;
    let env = Unit::design().envelope;
    let mut crng = ChaCha12Rng::seed_from_u64(Stream::MonteCarloConditions.seed(unit_seed));
    let probes: Vec<GridPoint> = (0..300)
        .map(|_| {
            let phi = env.tilt_max() * crng.random::<f64>();
            let lam = std::f64::consts::FRAC_PI_2 * crng.random::<f64>();
            GridPoint {
                phi_x: phi * lam.cos(),
                phi_y: phi * lam.sin(),
                omega_s: env.spin_min + (env.spin_max - env.spin_min) * crng.random::<f64>(),
            }
        })
        .collect();
    // the Monte Carlo's ±10 % units, as train_acceptance draws them
    let devs = draw_deviations(n_units, 0.10, unit_seed);
    for (u, &dev) in devs.iter().enumerate() {
        let unit = Unit::with_deviation(&format!("u{u}"), dev)?;
        eprintln!("u{u}: {:?}", dev.k_c0);
        let truth = run_campaign(
            &unit,
            &Grid::Points(probes.clone()),
            &CampaignSettings::default(),
            &Silent,
        )?
        .fits;
        for &sigma in &sigmas {
            for &seed in &seeds {
                let cs = CampaignSettings {
                    seed,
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
                let data = data_of(&run_campaign(&unit, &Grid::Paper, &cs, &Silent)?.fits);
                let all: Vec<usize> = (0..data.n_rows()).collect();
                let basis = reference_basis(&data);
                let full = Reference::fit(&data, &all, basis).unwrap();
                let mut te: Vec<f64> = truth
                    .iter()
                    .flat_map(|t| {
                        let x = [t.phi_x, t.phi_y, t.omega_s];
                        rate_errors(
                            full.predict(x),
                            [t.delta_rex, t.delta_rey, t.k_tx, t.k_ty],
                            0.05,
                        )
                    })
                    .map(f64::abs)
                    .collect();
                te.sort_by(f64::total_cmp);
                // Full-reference residuals at the grid (rate units).
                let mut res: Vec<f64> = all
                    .iter()
                    .flat_map(|&r| {
                        let x = [data.phi_x[r], data.phi_y[r], data.omega_s[r]];
                        rate_errors(
                            full.predict(x),
                            [
                                data.delta_rex[r],
                                data.delta_rey[r],
                                data.k_tx[r],
                                data.k_ty[r],
                            ],
                            0.05,
                        )
                    })
                    .collect();
                let res_rms = (res.iter().map(|a| a * a).sum::<f64>() / res.len() as f64).sqrt();
                res.clear();
                let mut line = format!(
                    "u{u} sigma {sigma:.0e} seed {seed}: ref true p95 {:.2e} max {:.2e} | grid residual RMS {res_rms:.2e} | folds raw max (dir / spin) by rcond:",
                    quantile(&te, 0.95),
                    te[te.len() - 1]
                );
                let degs: Vec<usize> = arg("--fold-deg", "4,3,2")
                    .split(',')
                    .filter_map(|s| s.parse().ok())
                    .collect();
                for (&rc, fb) in rconds
                    .iter()
                    .flat_map(|r| degs.iter().map(move |&d| (r, d)))
                    .map(|(r, d)| {
                        (
                            r,
                            gyrowheel_estimator::coupled::ChebBasis {
                                deg_xy: d.min(basis.deg_xy),
                                deg_z: basis.deg_z,
                            },
                        )
                    })
                {
                    let (mut dm, mut sm) = (0.0f64, 0.0f64);
                    for (label, held) in folds(&data) {
                        let keep: Vec<usize> = all
                            .iter()
                            .copied()
                            .filter(|r| held.binary_search(r).is_err())
                            .collect();
                        let fbasis = if label.starts_with("lambda") {
                            fb
                        } else {
                            basis
                        };
                        let Some(refit) = Reference::fit_truncated(&data, &keep, fbasis, rc) else {
                            continue;
                        };
                        for &r in &held {
                            let x = [data.phi_x[r], data.phi_y[r], data.omega_s[r]];
                            let e = rate_errors(
                                refit.predict(x),
                                [
                                    data.delta_rex[r],
                                    data.delta_rey[r],
                                    data.k_tx[r],
                                    data.k_ty[r],
                                ],
                                0.05,
                            );
                            let m = e.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                            if label.starts_with("lambda") {
                                dm = dm.max(m);
                            } else {
                                sm = sm.max(m);
                            }
                        }
                    }
                    line += &format!(" {rc:.0e},d{}: {dm:.2e}/{sm:.2e}", fb.deg_xy);
                }
                println!("{line}");
            }
        }
    }
    Ok(())
}
