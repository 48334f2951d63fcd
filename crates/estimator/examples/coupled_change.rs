//! The coupled estimator's current evaluation (surfaces summed together from the
//! factored basis with fused multiply-adds, fused 2×2 Newton steps) against its former
//! one (`coupled::reference`: term by term in basis order, products and sums, two
//! divisions per step), on the shipped coupled model, rows at random conditions in
//! and around the envelope:
//! `cargo run --release -p gyrowheel-estimator --example coupled_change [-- ROWS]`.
use gyrowheel_estimator::coupled::{reference, CoupledEstimatorF32};
use gyrowheel_estimator::{RateEstimator, Telemetry};

#[path = "../benches/common/mod.rs"]
mod common;

fn ulp(x: f64) -> f64 {
    let a = x.abs();
    if a == 0.0 {
        f64::from_bits(1)
    } else {
        f64::from_bits(a.to_bits() + 1) - a
    }
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200_000);
    let est = common::coupled();
    for (label, scale) in [("in the envelope", 1.0), ("around it (x1.25)", 1.25)] {
        let rows = common::coupled_rows_scaled(&est, n, scale);
        let (mut same, mut max_abs, mut max_ulp, mut max_rel_c) = (0usize, 0.0f64, 0.0f64, 0.0f64);
        let mut flags_differ = 0;
        for t in &rows {
            let a = reference::estimate(&est, t);
            let b = est.estimate(t);
            if a.flags != b.flags {
                flags_differ += 1;
            }
            if a.omega_cx.to_bits() == b.omega_cx.to_bits()
                && a.omega_cy.to_bits() == b.omega_cy.to_bits()
            {
                same += 1;
            }
            for (x, y) in [(a.omega_cx, b.omega_cx), (a.omega_cy, b.omega_cy)] {
                if x.is_finite() && y.is_finite() {
                    max_abs = max_abs.max((x - y).abs());
                    max_ulp = max_ulp.max((x - y).abs() / ulp(x));
                }
            }
            let ca = reference::coefficients(&est, t.phi_x, t.phi_y, t.omega_s);
            let cb = est.coefficients(t.phi_x, t.phi_y, t.omega_s);
            for (x, y) in ca.c.iter().zip(&cb.c) {
                max_rel_c = max_rel_c.max((x - y).abs() / x.abs().max(f64::MIN_POSITIVE));
            }
        }
        newton_stats(&est, &rows);
        // the f32 surfaces against the f64 estimator
        let e32 = Box::new(CoupledEstimatorF32::new(&est));
        let (mut m32, mut ss, mut cnt) = (0.0f64, 0.0f64, 0usize);
        for t in &rows {
            let a = est.estimate(t);
            let b = e32.estimate(t);
            assert_eq!(a.flags, b.flags);
            for d in [a.omega_cx - b.omega_cx, a.omega_cy - b.omega_cy] {
                m32 = m32.max(d.abs());
                ss += d * d;
                cnt += 1;
            }
        }
        println!(
            "  f32 surfaces against f64: max |delta omega| {m32:.3e} rad/s, RMS {:.3e} rad/s",
            (ss / cnt as f64).sqrt()
        );
        println!(
            "{label}: {n} rows, identical bits {:.2} %, max |delta omega| {max_abs:.3e} rad/s, max {max_ulp:.1} ulp of omega, max relative change of a coefficient {max_rel_c:.3e}, flags differ {flags_differ}",
            100.0 * same as f64 / n as f64
        );
    }
}

/// Newton steps of the former inversion and the contraction of the chord iteration
/// with A⁻¹ (|A⁻¹ ∂(Qω²)/∂ω|), over the rows.
#[allow(dead_code)]
pub fn newton_stats(est: &gyrowheel_estimator::coupled::CoupledEstimator, rows: &[Telemetry]) {
    let mut hist = [0usize; 9];
    let mut rho_max = 0.0f64;
    for t in rows {
        let m = est.coefficients(t.phi_x, t.phi_y, t.omega_s);
        let c = m.c;
        let mut w = [0.0; 2];
        let mut steps = 0;
        for s in 1..=8 {
            let f = m.currents(w);
            let r = [f[0] - t.i_x, f[1] - t.i_y];
            let j = m.jacobian(w);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            let dx = (r[0] * j[1][1] - r[1] * j[0][1]) / det;
            let dy = (j[0][0] * r[1] - j[1][0] * r[0]) / det;
            w[0] -= dx;
            w[1] -= dy;
            steps = s;
            if dx.abs() <= 1e-16 * (1.0 + w[0].abs()) && dy.abs() <= 1e-16 * (1.0 + w[1].abs()) {
                break;
            }
        }
        hist[steps] += 1;
        let j = m.jacobian(w);
        let det = c[2] * c[5] - c[4] * c[3];
        let ai = [[c[5] / det, -c[4] / det], [-c[3] / det, c[2] / det]];
        let d = [
            [j[0][0] - c[2], j[0][1] - c[4]],
            [j[1][0] - c[3], j[1][1] - c[5]],
        ];
        let p = |r: usize, q: usize| ai[r][0] * d[0][q] + ai[r][1] * d[1][q];
        let n = (p(0, 0).abs() + p(0, 1).abs()).max(p(1, 0).abs() + p(1, 1).abs());
        rho_max = rho_max.max(n);
    }
    println!("Newton steps (former): {hist:?}; chord contraction |A^-1 (J - A)| max {rho_max:.3e}");
}
