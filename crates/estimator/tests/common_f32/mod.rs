//! Shared by the f32 test and example: conditions in the operating range with the
//! exact steady-state currents of `gyrowheel-dynamics` (model.md §6), and the
//! comparison of the f32 forms with f64.
#![allow(dead_code)]
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::{FinalStep, PaperEstimator, PaperEstimatorF32, Telemetry};
use nalgebra::Vector3;

pub const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/data/model.ron");

/// Which rates are applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// ω_cx only or ω_cy only (as on the rate table), alternating.
    Single,
    /// Both at once.
    Both,
}

/// A condition with its true rates.
pub struct Case {
    pub t: Telemetry,
    pub w: [f64; 2],
    /// The outputs whose error against the truth counts: single-axis, the applied
    /// axis (as `cargo xtask evaluate` reports it); both at once, both.
    pub counts: [bool; 2],
}

/// `n` conditions uniform in the model's envelope (tilt magnitude ≤ tilt_max, direction
/// in the sector, spin in range), rates uniform in ±0.05 rad/s, currents from the exact
/// steady state of the design unit (the unit the fixture was calibrated on).
pub fn cases(est: &PaperEstimator, n: usize, mode: Mode, seed: u64) -> Vec<Case> {
    let unit = Unit::design();
    let l = *est.envelope_check().limits();
    let mut s = seed | 1;
    let mut u = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|k| {
            let phi = l.tilt_max * u();
            let lam = l.lambda_min + (l.lambda_max - l.lambda_min) * u();
            let ws = l.spin_min + (l.spin_max - l.spin_min) * u();
            let (a, b) = (0.1 * (u() - 0.5), 0.1 * (u() - 0.5));
            let (w, counts) = match mode {
                Mode::Both => ([a, b], [true, true]),
                Mode::Single if k % 2 == 0 => ([a, 0.0], [true, false]),
                Mode::Single => ([0.0, a], [false, true]),
            };
            let (px, py) = (phi * lam.cos(), phi * lam.sin());
            let st = steady_state(
                &unit.truth,
                &Condition {
                    phi_x: px,
                    phi_y: py,
                    omega_s: ws,
                    omega_c: Vector3::new(w[0], w[1], 0.0),
                },
            )
            .expect("steady state");
            Case {
                t: Telemetry {
                    phi_x: px,
                    phi_y: py,
                    omega_s: ws,
                    i_x: st.i_x,
                    i_y: st.i_y,
                },
                w,
                counts,
            }
        })
        .collect()
}

/// Max and RMS of |ω_f32 − ω_f64| (both outputs), max |ω_f64 − ω_true|, max
/// |ω_f32 − ω_true| and the fractions within 1e-6 rad/s of the truth (f64, f32) over
/// the outputs that count ([`Case::counts`]).
#[derive(Debug, Clone, Copy)]
pub struct Stats {
    pub max_vs_f64: f64,
    pub rms_vs_f64: f64,
    pub max_err_f64: f64,
    pub max_err_f32: f64,
    pub within_f64: f64,
    pub within_f32: f64,
}

pub fn compare(est: &PaperEstimator, step: FinalStep, cases: &[Case]) -> Stats {
    let e32 = PaperEstimatorF32::new(est, step);
    let (mut mx, mut ss, mut e64, mut ef, mut n64, mut nf) = (0.0f64, 0.0, 0.0f64, 0.0f64, 0, 0);
    for c in cases {
        let a = est.estimate(&c.t);
        let b = e32.estimate(&c.t);
        let (mut ok64, mut okf) = (true, true);
        for (k, (x, y)) in [(a.omega_cx, b.omega_cx), (a.omega_cy, b.omega_cy)]
            .into_iter()
            .enumerate()
        {
            let d = (x - y).abs();
            mx = mx.max(d);
            ss += d * d;
            if c.counts[k] {
                e64 = e64.max((x - c.w[k]).abs());
                ef = ef.max((y - c.w[k]).abs());
                ok64 &= (x - c.w[k]).abs() <= 1e-6;
                okf &= (y - c.w[k]).abs() <= 1e-6;
            }
        }
        n64 += ok64 as usize;
        nf += okf as usize;
    }
    let n = cases.len() as f64;
    Stats {
        max_vs_f64: mx,
        rms_vs_f64: (ss / (2.0 * n)).sqrt(),
        max_err_f64: e64,
        max_err_f32: ef,
        within_f64: n64 as f64 / n,
        within_f32: nf as f64 / n,
    }
}
