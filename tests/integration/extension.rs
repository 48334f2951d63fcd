//! The coupled model extended past constant rates about the tilt axes: the ω_cz terms
//! and the ω̇_c term, calibrated by the steady method (the studies' disc calibration)
//! and the ω̇_c term by closed-loop ramp tests on a reduced grid.
use gyrowheel_dynamics::steady::{rate_derivative_term, steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::AuxRates;
use gyrowheel_estimator::{RateEstimator, Telemetry};
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::ramp::{calibrate_closed_loop, RampSettings};
use gyrowheel_ratetable::DiscGrid;
use gyrowheel_ratetable::TableRates;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A condition (φx, φy, ωs), a rate about all three axes and an acceleration.
type Draw = (f64, f64, f64, Vector3<f64>, [f64; 2]);

/// Random conditions over the disc and the spin range, with rates about all three axes
/// and an acceleration.
fn draws(n: usize) -> Vec<Draw> {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    (0..n)
        .map(|_| {
            let tilt = 4f64.to_radians() * rng.random::<f64>().sqrt();
            let lam = std::f64::consts::TAU * rng.random::<f64>();
            let ws = rng.random_range(133.52..180.64);
            let w = Vector3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            let a = [rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
            (tilt * lam.cos(), tilt * lam.sin(), ws, w, a)
        })
        .collect()
}

#[test]
fn extended_coupled_model_reads_omega_z_and_the_acceleration_term() {
    let unit = Unit::design();
    let (model, _, _) = gyrowheel_studies::coupled::steady_disc_calibration(
        &unit,
        &TableRates::default(),
        &SurfaceSettings::default(),
        "design-disc",
    )
    .unwrap();
    let ext = model
        .compile_extended(std::path::Path::new("design-disc"))
        .unwrap();
    assert!(ext.has_omega_z_terms() && ext.has_rate_derivative_term());
    let (mut worst_plain_z, mut worst_z, mut worst_plain_d, mut worst_d) =
        (0.0f64, 0.0f64, f64::INFINITY, 0.0f64);
    for (fx, fy, ws, w, a) in draws(40) {
        let cond = Condition {
            phi_x: fx,
            phi_y: fy,
            omega_s: ws,
            omega_c: w,
        };
        let st = steady_state(&unit.truth, &cond).unwrap();
        let d = rate_derivative_term(&unit.truth, &cond, 64).unwrap();
        // The model's D against the held motion's, to the surfaces' accuracy.
        let dm = ext.rate_derivative(fx, fy, ws).unwrap();
        for r in 0..2 {
            for c in 0..2 {
                assert!(
                    (dm[r][c] - d[r][c]).abs() < 1e-5 * d[r][r],
                    "D {dm:?} against {d:?} at ({fx}, {fy}, {ws})"
                );
            }
        }
        let err = |e: (f64, f64)| (e.0 - w.x).abs().max((e.1 - w.y).abs());
        // ω_cz: the base model reads it as a transverse rate; given, it is taken out.
        let t = Telemetry {
            phi_x: fx,
            phi_y: fy,
            omega_s: ws,
            i_x: st.i_x,
            i_y: st.i_y,
        };
        let plain = ext.base().estimate(&t);
        worst_plain_z = worst_plain_z.max(err((plain.omega_cx, plain.omega_cy)));
        let aux = AuxRates {
            omega_z: Some(w.z),
            omega_dot: None,
        };
        let e = ext.estimate_with(&t, &aux).unwrap();
        worst_z = worst_z.max(err((e.omega_cx, e.omega_cy)));
        // ω̇_c: currents of the held motion at an acceleration (the steady currents plus
        // D ω̇, the phase-averaged ramp of the dynamics tests); ignoring it costs ≈ κ ω̇,
        // given it is taken out.
        let ta = Telemetry {
            i_x: st.i_x + d[0][0] * a[0] + d[0][1] * a[1],
            i_y: st.i_y + d[1][0] * a[0] + d[1][1] * a[1],
            ..t
        };
        let aux = AuxRates {
            omega_z: Some(w.z),
            omega_dot: Some(a),
        };
        let both = ext.estimate_with(&ta, &aux).unwrap();
        worst_d = worst_d.max(err((both.omega_cx, both.omega_cy)));
        let no_d = ext
            .estimate_with(
                &ta,
                &AuxRates {
                    omega_z: Some(w.z),
                    omega_dot: None,
                },
            )
            .unwrap();
        let kappa = (unit.truth.i_rt + 0.5 * unit.truth.i_gt) / unit.truth.h_s(ws);
        let lag = err((no_d.omega_cx, no_d.omega_cy));
        let expect = kappa * a[0].abs().max(a[1].abs());
        worst_plain_d = worst_plain_d.min(lag / expect);
        assert!(
            lag < 1.1 * expect,
            "ω̇ ignored: {lag:e} against κ ω̇ = {expect:e}"
        );
    }
    assert!(worst_plain_z > 1e-4, "ω_cz leaks in: {worst_plain_z:e}");
    assert!(worst_z < 1e-9, "ω_cz given: {worst_z:e}");
    assert!(worst_d < 1e-9, "ω_cz and ω̇ given: {worst_d:e}");
    assert!(
        worst_plain_d > 0.5,
        "ω̇ ignored: at least half of κ ω̇ ({worst_plain_d})"
    );
}

#[test]
fn closed_loop_ramp_tests_give_the_held_motion_term_at_the_held_tilt() {
    let unit = Unit::design();
    let (mut model, _, _) = gyrowheel_studies::coupled::steady_disc_calibration(
        &unit,
        &TableRates::default(),
        &SurfaceSettings::default(),
        "design-disc",
    )
    .unwrap();
    let s = RampSettings {
        grid: DiscGrid {
            tilts_deg: vec![0.0, 2.0, 4.0],
            directions: 8,
            spin_rates: vec![133.52, 180.64],
        },
        deg_xy: 2,
        deg_z: 1,
        ..RampSettings::default()
    };
    let base = gyrowheel_studies::coupled_loop::CoupledLoopSettings::default().ramp_test();
    let r =
        calibrate_closed_loop(&s, &base, &unit, &mut model, &gyrowheel_studies::Silent).unwrap();
    assert_eq!(r.points.len(), 34);
    // Against the commanded tilt, the ramps' D exceeds the held motion's: at zero tilt
    // by a small part that changes sign with the spin rate (−1.5 % at 133.52 rad/s,
    // +1 % at 180.64 rad/s), and by a part growing as φ² (about 4 % of the diagonal at
    // 2°, 20 % at 4°, along the tilt): the loop's tracking error in the tilt.
    let share = |p: &gyrowheel_ratetable::ramp::RampPoint| {
        (0..2)
            .map(|k| p.d_commanded[k][k] / p.d_steady[k][k] - 1.0)
            .fold(0.0f64, |a, b| a.max(b.abs()))
    };
    let tilt = |p: &gyrowheel_ratetable::ramp::RampPoint| p.phi_x.hypot(p.phi_y).to_degrees();
    for p in &r.points {
        if tilt(p) < 0.1 {
            assert!(share(p) < 0.02, "zero tilt: {}", share(p));
        }
    }
    let mean = |deg: f64| {
        let v: Vec<f64> = r
            .points
            .iter()
            .filter(|p| (tilt(p) - deg).abs() < 0.1)
            .map(share)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!(
        mean(4.0) > 2.0 * mean(2.0) && mean(2.0) > 0.005,
        "{} {}",
        mean(2.0),
        mean(4.0)
    );
    // Against the tilt the loop holds, the ramps give the steady method's D: the
    // excess is all in the tilt, which the estimator reads.
    for p in &r.points {
        for k in 0..2 {
            let rel = p.d_loop[k][k] / p.d_steady[k][k] - 1.0;
            assert!(rel.abs() < 0.005, "{p:?}: held-tilt D off by {rel:e}");
            assert!(
                (p.d_loop[k][1 - k] - p.d_steady[k][1 - k]).abs() < 5e-4,
                "{p:?}"
            );
        }
    }
    // The model now carries the closed-loop D: its surfaces reproduce the ramp tests.
    let ext = model
        .compile_extended(std::path::Path::new("design-disc"))
        .unwrap();
    assert_eq!(ext.rate_derivative_basis().deg_xy, 2);
    let (mut fit, mut share_ss) = (0.0, 0.0);
    for p in &r.points {
        let dm = ext.rate_derivative(p.phi_x, p.phi_y, p.omega_s).unwrap();
        for ((m, l), st) in dm
            .iter()
            .flatten()
            .zip(p.d_loop.iter().flatten())
            .zip(p.d_commanded.iter().flatten())
        {
            fit += (m - l).powi(2);
            share_ss += (st - l).powi(2);
        }
    }
    // Over the grid, the surfaces of degree (2, 1) leave less than a tenth of what the
    // ramps against the commanded tilt would have added.
    assert!(
        fit.sqrt() < 0.1 * share_ss.sqrt(),
        "surfaces miss {:.3e}, the commanded-tilt reference {:.3e} (RMS)",
        (fit / r.points.len() as f64).sqrt(),
        (share_ss / r.points.len() as f64).sqrt()
    );
}
