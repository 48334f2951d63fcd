//! Measurement study of the systematic errors (not a command; docs/lab.md,
//! "Systematic errors"): the design unit's paper campaign with table and mount errors
//! of the lab-error model, fitted as `cargo xtask fit` does (plain, and with the
//! errors the data reveal corrected: gyrowheel_ratetable::systematic::fit_corrected),
//! the paper's networks trained on each, and read with noise-free single-axis steady
//! telemetry at random conditions of the paper's range (φ ≤ 4°, λ in the quadrant,
//! rates ±0.05 rad/s): the true p95 and max rate error.
//!
//!     cargo run --release -p xtask --example lab_systematic -- \
//!         [--yaw G] [--scale S] [--tilt E] [--turned] [--measured SD] \
//!         [--seeds 1] [--n-eval 200] [--restarts N] [--config assets/train.ron]
use anyhow::{Context, Result};
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use gyrowheel_gaann::{CampaignData, TrainSettings};
use gyrowheel_ratetable::lab::Misalignment;
use gyrowheel_ratetable::systematic::fit_corrected;
use gyrowheel_ratetable::{
    run_campaign, CampaignSettings, FitRow, Grid, LabErrors, RawData, Silent,
};
use gyrowheel_studies::kit::seeds::Stream;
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

fn data(f: &[FitRow]) -> CampaignData {
    CampaignData {
        source: "lab_systematic".into(),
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
    let yaw: f64 = arg("--yaw", 0.0);
    let scale: f64 = arg("--scale", 0.0);
    let tilt: f64 = arg("--tilt", 0.0);
    let measured: Option<f64> = std::env::args()
        .position(|x| x == "--measured")
        .map(|_| arg("--measured", 0.0));
    let seeds: String = arg("--seeds", "1".to_string());
    let seeds: Vec<u64> = seeds.split(',').filter_map(|s| s.parse().ok()).collect();
    let n_eval: usize = arg("--n-eval", 200);
    let config: String = arg("--config", "assets/train.ron".to_string());
    let mut settings = TrainSettings::from_ron(&std::fs::read_to_string(&config)?)?;
    if std::env::args().any(|x| x == "--restarts") {
        settings.restarts = arg("--restarts", 1usize);
    }
    let unit = Unit::design();
    let env = unit.envelope;
    let mut crng = ChaCha12Rng::seed_from_u64(Stream::MonteCarloConditions.seed(4242));
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * crng.random::<f64>();
    let conds: Vec<[f64; 5]> = (0..n_eval)
        .map(|_| {
            let phi = u(0.0, env.tilt_max());
            let lam = u(0.0, std::f64::consts::FRAC_PI_2);
            [
                phi * lam.cos(),
                phi * lam.sin(),
                u(env.spin_min, env.spin_max),
                u(-0.05, 0.05),
                u(-0.05, 0.05),
            ]
        })
        .collect();
    let mut tele: Vec<(Telemetry, usize, f64)> = Vec::new();
    for c in &conds {
        for k in 0..2 {
            let (wx, wy) = if k == 0 { (c[3], 0.0) } else { (0.0, c[4]) };
            let s = steady_state(
                &unit.truth,
                &Condition {
                    phi_x: c[0],
                    phi_y: c[1],
                    omega_s: c[2],
                    omega_c: nalgebra::Vector3::new(wx, wy, 0.0),
                },
            )?;
            tele.push((
                Telemetry {
                    phi_x: c[0],
                    phi_y: c[1],
                    omega_s: c[2],
                    i_x: s.i_x,
                    i_y: s.i_y,
                },
                k,
                if k == 0 { wx } else { wy },
            ));
        }
    }
    let lab = LabErrors {
        scale,
        misalignment: Misalignment {
            x: tilt,
            y: tilt,
            z: yaw,
        },
        turned: flag("--turned"),
        measured_rate: measured,
        ..LabErrors::default()
    };
    println!(
        "design unit, paper grid, lab errors {lab:?}; {} conditions x 2 axes",
        conds.len()
    );
    for &seed in &seeds {
        let camp = run_campaign(
            &unit,
            &Grid::Paper,
            &CampaignSettings {
                seed,
                lab,
                ..CampaignSettings::default()
            },
            &Silent,
        )?;
        let raw = RawData {
            path: "simulated".into(),
            rows: camp.raw.clone(),
            lines: Vec::new(),
        };
        for correct in [false, true] {
            let c = fit_corrected(&raw, &camp.procedure, correct)?;
            let trained = gyrowheel_gaann::train_paper_model_full(
                &data(&c.fits),
                &settings.check()?,
                seed,
                &Silent,
            )
            .context("training")?;
            let est = PaperEstimator::from_model(&trained.model)?;
            let mut e: Vec<f64> = tele
                .iter()
                .map(|(t, k, w)| {
                    let r = est.estimate(t);
                    (if *k == 0 { r.omega_cx } else { r.omega_cy } - w).abs()
                })
                .collect();
            e.sort_by(f64::total_cmp);
            println!(
                "seed {seed} {}: true p95 {:.2e} max {:.2e} rad/s | yaw {:.3e} (corrected {}), scale {:?} (corrected {}), tilt {:?} (corrected {})",
                if correct { "corrected" } else { "plain    " },
                e[(e.len() * 95) / 100],
                e[e.len() - 1],
                c.yaw,
                c.yaw_corrected,
                c.scale.map(|s| s.scale),
                c.scale_corrected,
                c.tilt.map(|t| (t.pitch, t.roll)),
                c.tilt_corrected
            );
        }
    }
    Ok(())
}
