//! Shared by the bench and the min-of-N example: the shipped models (fixtures in
//! `benches/data/`, written by the pipeline's own stages, see `benches/data/README.md`)
//! and telemetry rows at random operating conditions with the currents of random rates.
#![allow(dead_code)]
use gyrowheel_estimator::coupled::file::CoupledModel;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::{load_estimator, PaperEstimator, Telemetry};

/// The paper-kind model the pipeline ships (physics baseline under the networks).
pub const PAPER_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/data/model.ron");
/// The coupled second-order model of `cargo xtask calibrate`.
pub const COUPLED_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/data/coupled.ron");

pub fn paper() -> PaperEstimator {
    load_estimator(PAPER_MODEL).expect("fixture").estimator
}

pub fn coupled() -> Box<CoupledEstimator> {
    CoupledModel::load(COUPLED_MODEL).expect("fixture").1
}

/// xorshift64 uniform in [0, 1) (timing inputs only; no result depends on it).
pub struct U(u64);
impl U {
    pub fn new() -> U {
        U(0x1234_5678_9abc_def1)
    }
    pub fn next(&mut self) -> f64 {
        let s = &mut self.0;
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Operating conditions uniform in the model's envelope (tilt up to `tilt_max`,
/// direction in the sector, spin in range) and rates uniform in ±0.05 rad/s; the
/// currents are those the model itself maps to the rates (so the inversion of the
/// coupled model takes its usual number of Newton steps).
fn conditions(n: usize, tilt_max: f64, lambda: (f64, f64), spin: (f64, f64)) -> Vec<[f64; 5]> {
    let mut u = U::new();
    (0..n)
        .map(|_| {
            let a = tilt_max * u.next().sqrt();
            let l = lambda.0 + (lambda.1 - lambda.0) * u.next();
            let s = spin.0 + (spin.1 - spin.0) * u.next();
            [
                a * l.cos(),
                a * l.sin(),
                s,
                0.1 * (u.next() - 0.5),
                0.1 * (u.next() - 0.5),
            ]
        })
        .collect()
}

/// Rows for the paper-kind model: i from Eq. (28) inverted with the model's own
/// coefficients, i_y = −(ω_cx + δ_rex)/k_ty, i_x = (ω_cy + δ_rey)/k_tx.
pub fn paper_rows(est: &PaperEstimator, n: usize) -> Vec<Telemetry> {
    let l = est.envelope_check().limits();
    conditions(
        n,
        l.tilt_max,
        (l.lambda_min, l.lambda_max),
        (l.spin_min, l.spin_max),
    )
    .into_iter()
    .map(|[px, py, s, wx, wy]| {
        let c = est.coefficients([px, py, s]);
        Telemetry {
            phi_x: px,
            phi_y: py,
            omega_s: s,
            i_x: (wy + c.delta_rey) / c.k_tx,
            i_y: -(wx + c.delta_rex) / c.k_ty,
        }
    })
    .collect()
}

/// Rows for the coupled model: the currents of its second-order form at the rates.
pub fn coupled_rows(est: &CoupledEstimator, n: usize) -> Vec<Telemetry> {
    coupled_rows_scaled(est, n, 1.0)
}

/// As [`coupled_rows`], with the tilt range and the spin range's half-width scaled by
/// `scale` about the envelope's (1.25: rows around the envelope as well).
pub fn coupled_rows_scaled(est: &CoupledEstimator, n: usize, scale: f64) -> Vec<Telemetry> {
    use gyrowheel_estimator::RateEstimator;
    let l = *est.envelope().limits();
    let (mid, half) = (
        0.5 * (l.spin_min + l.spin_max),
        0.5 * (l.spin_max - l.spin_min),
    );
    conditions(
        n,
        l.tilt_max * scale,
        (l.lambda_min, l.lambda_max),
        if scale == 1.0 {
            (l.spin_min, l.spin_max)
        } else {
            (mid - half * scale, mid + half * scale)
        },
    )
    .into_iter()
    .map(|[px, py, s, wx, wy]| {
        let i = est.coefficients(px, py, s).currents([wx, wy]);
        Telemetry {
            phi_x: px,
            phi_y: py,
            omega_s: s,
            i_x: i[0],
            i_y: i[1],
        }
    })
    .collect()
}
