//! Tests of the dynamics against the golden values, the closed forms and physics.
use crate::eom::*;
use crate::kinematics::*;
use crate::linear::*;
use crate::params::*;
use crate::steady::*;
use gyrowheel_io::Table;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const P: Params = Params::DESIGN;

fn golden(name: &str) -> Table {
    Table::read(concat!(env!("CARGO_MANIFEST_DIR"), "/testdata/").to_string() + name).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn random_state(rng: &mut ChaCha8Rng) -> (State, CaseMotion) {
    let s = State {
        q: Vector3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(0.0..6.3),
        ),
        qd: Vector3::new(
            rng.random_range(-8.0..8.0),
            rng.random_range(-8.0..8.0),
            rng.random_range(130.0..181.0),
        ),
    };
    let c = CaseMotion {
        omega: Vector3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
        ),
        omega_dot: Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ),
    };
    (s, c)
}

#[test]
#[allow(clippy::needless_range_loop)] // r indexes the columns of the golden table
fn golden_dynamics_probe_forward_mass_energy() {
    let t = golden("dynamics_probe.csv");
    let col = |n: &str| t.f64_column(n).unwrap();
    let names = [
        "qx", "qy", "qz", "qdx", "qdy", "qdz", "wcx", "wcy", "wcz", "wcdx", "wcdy", "wcdz", "Tgx",
        "Tgy", "Tgz", "qddx", "qddy", "qddz", "M11", "M13", "M22", "M23", "M33", "T_plus_V",
    ];
    let c: Vec<Vec<f64>> = names.iter().map(|n| col(n)).collect();
    assert_eq!(t.len(), 20);
    for r in 0..t.len() {
        let v = |i: usize| c[i][r];
        let s = State {
            q: Vector3::new(v(0), v(1), v(2)),
            qd: Vector3::new(v(3), v(4), v(5)),
        };
        let case = CaseMotion {
            omega: Vector3::new(v(6), v(7), v(8)),
            omega_dot: Vector3::new(v(9), v(10), v(11)),
        };
        let tg = Vector3::new(v(12), v(13), v(14));
        let qdd = forward_dynamics(&P, &s, &case, &tg).unwrap();
        for k in 0..3 {
            assert!(
                rel(qdd[k], v(15 + k)) < 1e-10,
                "row {r} qdd[{k}] {} vs {}",
                qdd[k],
                v(15 + k)
            );
        }
        let m = mass_matrix(&P, &s.q);
        for (i, (a, b)) in [(0, 0), (0, 2), (1, 1), (1, 2), (2, 2)].iter().enumerate() {
            assert!(rel(m[(*a, *b)], v(18 + i)) < 1e-12, "row {r} M{a}{b}");
        }
        let e = kinetic_energy(&P, &s, &case.omega) + potential_energy(&P, &s.q);
        assert!(rel(e, v(23)) < 1e-12, "row {r} energy {e} vs {}", v(23));
    }
}

#[test]
fn golden_steady_probe_mean_currents() {
    let t = golden("steady_probe.csv");
    let f = |n: &str| t.f64_column(n).unwrap();
    let (px, py, ws, cx, cy, ix, iy, tm) = (
        f("phi_x"),
        f("phi_y"),
        f("omega_s"),
        f("omega_cx"),
        f("omega_cy"),
        f("i_x"),
        f("i_y"),
        f("T_m"),
    );
    for r in 0..t.len() {
        let cond = Condition {
            phi_x: px[r],
            phi_y: py[r],
            omega_s: ws[r],
            omega_c: Vector3::new(cx[r], cy[r], 0.0),
        };
        let s = steady_state(&P, &cond).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-10 * b.abs() + 1e-14;
        assert!(close(s.i_x, ix[r]), "row {r} i_x {} vs {}", s.i_x, ix[r]);
        assert!(close(s.i_y, iy[r]), "row {r} i_y {} vs {}", s.i_y, iy[r]);
        assert!(close(s.t_m, tm[r]), "row {r} T_m {} vs {}", s.t_m, tm[r]);
    }
}

#[test]
fn mass_matrix_equals_closed_form_at_random_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..1000 {
        let q = Vector3::new(
            rng.random_range(-1.5..1.5),
            rng.random_range(-1.5..1.5),
            rng.random_range(-7.0..7.0),
        );
        let a = mass_matrix(&P, &q);
        let b = mass_matrix_closed_form(&P, &q);
        assert!((a - b).abs().max() < 1e-16, "{a} vs {b}");
        assert!((a - a.transpose()).abs().max() == 0.0 || (a - a.transpose()).abs().max() < 1e-18);
    }
}

#[test]
fn mass_matrix_printed_i3_differs_from_lagrangian() {
    // The paper's printed I_3 (Eq. 9) has two slips (model.md §2); the Lagrangian's
    // form differs from it at a generic state: this guards against copying the print.
    let q = Vector3::new(0.3f64, 0.4f64, 0.0);
    let (sx, cx, sy, cy) = (q.x.sin(), q.x.cos(), q.y.sin(), q.y.cos());
    let printed = P.i_rt * cy * cy * sy * sy
        + P.i_rt * sx * sx
        + P.i_rs * cy * cy * cy * cy
        + P.i_gt * sx * sx
        + P.i_gs * cx * cx
        + P.i_mz;
    assert!(rel(mass_matrix(&P, &q)[(2, 2)], printed) > 1e-3);
}

/// Lagrangian by finite differences: a second route to the equations of motion.
/// Q_k = d/dt(∂T/∂q̇_k) − ∂T/∂q_k + ∂V/∂q_k + C q̇, along the path q(t) = q + q̇ t + ½q̈ t²,
/// ω_c(t) = ω_c + ω̇_c t, by central differences.
#[test]
fn inverse_dynamics_matches_finite_difference_lagrangian() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..25 {
        let (s, case) = random_state(&mut rng);
        let qdd = Vector3::new(
            rng.random_range(-500.0..500.0),
            rng.random_range(-500.0..500.0),
            rng.random_range(-50.0..50.0),
        );
        let at = |t: f64| {
            let st = State {
                q: s.q + s.qd * t + qdd * (0.5 * t * t),
                qd: s.qd + qdd * t,
            };
            (st, case.omega + case.omega_dot * t)
        };
        let dt_dqd = |st: &State, wc: &Vector3<f64>, k: usize| {
            let h = 1e-4 * (1.0 + st.qd[k].abs());
            let mut a = *st;
            let mut b = *st;
            a.qd[k] += h;
            b.qd[k] -= h;
            (kinetic_energy(&P, &a, wc) - kinetic_energy(&P, &b, wc)) / (2.0 * h)
        };
        let t_lag = 1e-5;
        let (s0, w0) = at(0.0);
        let (sp, wp) = at(t_lag);
        let (sm, wm) = at(-t_lag);
        let id = inverse_dynamics(&P, &s, &case, &qdd);
        for k in 0..3 {
            let ddt = (dt_dqd(&sp, &wp, k) - dt_dqd(&sm, &wm, k)) / (2.0 * t_lag);
            let h = 1e-6;
            let mut a = s0;
            let mut b = s0;
            a.q[k] += h;
            b.q[k] -= h;
            let dtdq = (kinetic_energy(&P, &a, &w0) - kinetic_energy(&P, &b, &w0)) / (2.0 * h);
            let dvdq = (potential_energy(&P, &a.q) - potential_energy(&P, &b.q)) / (2.0 * h);
            let damp = if k < 2 { P.c_g * s.qd[k] } else { 0.0 };
            let q_fd = ddt - dtdq + dvdq + damp;
            let scale = id.abs().max().max(1e-3);
            assert!(
                (q_fd - id[k]).abs() < 2e-6 * scale,
                "k={k}: fd {q_fd} vs {}",
                id[k]
            );
        }
    }
}

#[test]
fn inverse_dynamics_undoes_forward_dynamics() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..1000 {
        let (s, case) = random_state(&mut rng);
        let tg = Vector3::new(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.01..0.01),
        );
        let qdd = forward_dynamics(&P, &s, &case, &tg).unwrap();
        let back = inverse_dynamics(&P, &s, &case, &qdd);
        assert!((back - tg).abs().max() < 1e-13, "{back} vs {tg}");
    }
}

/// RK4 on (q, q̇) with no torque, no damping and ω_c = 0. Energy is an invariant; RK4's
/// global error is O(h⁴), so the drift over a fixed time must fall ~16× when h halves.
#[test]
fn energy_is_conserved_without_torque_damping_or_case_rate() {
    let p = Params { c_g: 0.0, ..P };
    let case = CaseMotion::default();
    let rhs = |s: &State| -> (Vector3<f64>, Vector3<f64>) {
        (
            s.qd,
            forward_dynamics(&p, s, &case, &Vector3::zeros()).unwrap(),
        )
    };
    let run = |h: f64, t_end: f64| -> f64 {
        let mut s = State {
            q: Vector3::new(0.03, -0.05, 0.0),
            qd: Vector3::new(2.0, -1.0, 150.0),
        };
        let e0 = kinetic_energy(&p, &s, &case.omega) + potential_energy(&p, &s.q);
        let n = (t_end / h).round() as usize;
        let mut worst: f64 = 0.0;
        for _ in 0..n {
            let (k1q, k1v) = rhs(&s);
            let s2 = State {
                q: s.q + k1q * (h / 2.0),
                qd: s.qd + k1v * (h / 2.0),
            };
            let (k2q, k2v) = rhs(&s2);
            let s3 = State {
                q: s.q + k2q * (h / 2.0),
                qd: s.qd + k2v * (h / 2.0),
            };
            let (k3q, k3v) = rhs(&s3);
            let s4 = State {
                q: s.q + k3q * h,
                qd: s.qd + k3v * h,
            };
            let (k4q, k4v) = rhs(&s4);
            s.q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
            s.qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
            let e = kinetic_energy(&p, &s, &case.omega) + potential_energy(&p, &s.q);
            worst = worst.max(((e - e0) / e0).abs());
        }
        worst
    };
    // Time scales: spin 2π/150 ≈ 42 ms, nutation ≈ 2π/(I_rs ωs / I_rt) ≈ 23 ms.
    let d1 = run(2e-4, 0.5);
    let d2 = run(1e-4, 0.5);
    assert!(d1 < 1e-9, "relative energy drift {d1}");
    assert!(
        d2 < d1 / 8.0 || d2 < 1e-13,
        "drift must fall like h^4: {d1} -> {d2}"
    );
}

#[test]
fn tilt_inverse_is_closed_form_inverse() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..1000 {
        let (fx, fy, tz) = (
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-7.0..7.0),
        );
        let (tx, ty) = gimbal_from_tilt(fx, fy, tz);
        let (gx, gy) = tilt_from_gimbal(&Vector3::new(tx, ty, tz));
        assert!((gx - fx).abs() < 1e-14 && (gy - fy).abs() < 1e-14);
        // and the attitude's third column is the spin axis
        let r = rotor_attitude(&Vector3::new(tx, ty, tz));
        assert!((r.column(2) - axis_from_tilt(fx, fy)).norm() < 1e-14);
    }
    // Eq. (12) at small angles: φ ≈ R(ωs t) θ.
    let (tx, ty, tz): (f64, f64, f64) = (1e-5, -2e-5, 0.7);
    let (fx, fy) = tilt_from_gimbal(&Vector3::new(tx, ty, tz));
    let (c, s) = (tz.cos(), tz.sin());
    assert!((fx - (c * tx - s * ty)).abs() < 1e-13 && (fy - (s * tx + c * ty)).abs() < 1e-13);
}

#[test]
fn sensor_motion_derivatives_match_finite_differences() {
    let (fx, fy, ws) = (0.05, -0.03, 150.0);
    for k in 0..16 {
        let tz = 0.4 * k as f64;
        let (s, qdd) = sensor_motion(fx, fy, ws, tz);
        let dt = 1e-6;
        let (sp, _) = sensor_motion(fx, fy, ws, tz + ws * dt);
        let (sm, _) = sensor_motion(fx, fy, ws, tz - ws * dt);
        let qd_fd = (sp.q - sm.q) / (2.0 * dt);
        let qdd_fd = (sp.qd - sm.qd) / (2.0 * dt);
        assert!((qd_fd - s.qd).abs().max() < 1e-6, "{qd_fd} vs {}", s.qd);
        assert!((qdd_fd - qdd).abs().max() < 1e-3, "{qdd_fd} vs {qdd}");
        let (gx, gy) = tilt_from_gimbal(&s.q);
        assert!((gx - fx).abs() < 1e-15 && (gy - fy).abs() < 1e-15);
    }
}

#[test]
fn steady_quadrature_converges_geometrically() {
    let cond = Condition {
        phi_x: 0.06,
        phi_y: -0.03,
        omega_s: 180.64,
        omega_c: Vector3::new(0.05, -0.05, 0.0),
    };
    let exact = steady_state_with(&P, &cond, 512).unwrap();
    let mut errs = vec![];
    for n in [3, 4, 6, 8, 16, 32, 64] {
        let s = steady_state_with(&P, &cond, n).unwrap();
        errs.push(
            ((s.i_x - exact.i_x).abs() + (s.i_y - exact.i_y).abs())
                / exact.i_x.abs().max(exact.i_y.abs()),
        );
    }
    // Coarse rules are visibly wrong, then the error collapses to round-off.
    assert!(errs[0] > 1e-8, "{errs:?}");
    assert!(errs[0] > 100.0 * errs[3], "{errs:?}");
    assert!(
        errs[4] < 1e-13 && errs[5] < 1e-13 && errs[6] < 1e-13,
        "{errs:?}"
    );
}

#[test]
fn steady_at_zero_tilt_and_rate_draws_no_current() {
    let s = steady_state(
        &P,
        &Condition {
            phi_x: 0.0,
            phi_y: 0.0,
            omega_s: 150.0,
            omega_c: Vector3::zeros(),
        },
    )
    .unwrap();
    assert!(s.i_x.abs() < 1e-15 && s.i_y.abs() < 1e-15 && s.t_m.abs() < 1e-15);
}

#[test]
fn gyroscopic_sign_positive_x_rate_needs_negative_iy_and_y_rate_positive_ix() {
    for ws in [133.52, 157.08, 180.64] {
        let base = |w: Vector3<f64>| {
            steady_state(
                &P,
                &Condition {
                    phi_x: 0.0,
                    phi_y: 0.0,
                    omega_s: ws,
                    omega_c: w,
                },
            )
            .unwrap()
        };
        let sx = base(Vector3::new(0.01, 0.0, 0.0));
        let sy = base(Vector3::new(0.0, 0.01, 0.0));
        assert!(sx.i_y < 0.0, "ω_cx > 0 must need i_y < 0, got {}", sx.i_y);
        assert!(sy.i_x > 0.0, "ω_cy > 0 must need i_x > 0, got {}", sy.i_x);
        // and with the magnitude of Eq. (14): |i| = h_s ω / k_c at zero tilt
        let expect = P.h_s(ws) * 0.01 / P.k_c0;
        assert!(rel(-sx.i_y, expect) < 1e-3 && rel(sy.i_x, expect) < 1e-3);
    }
}

/// Eq. (14) with exact (design) values applied to the exact steady currents: at ω_c = 0
/// the rate error is odd in the tilt and so O(φ³); at a small case rate the first
/// neglected terms are O(φ ω_c). Both orders are measured as log-log slopes.
#[test]
fn eq14_is_exact_to_the_order_of_its_linearization_at_small_tilt() {
    let slope = |omega_c: Vector3<f64>, ws: f64, lam: f64| -> f64 {
        let err = |phi: f64| {
            let (fx, fy) = (phi * lam.cos(), phi * lam.sin());
            let s = steady_state(
                &P,
                &Condition {
                    phi_x: fx,
                    phi_y: fy,
                    omega_s: ws,
                    omega_c,
                },
            )
            .unwrap();
            let (wx, wy) = rates_from_currents(&P, fx, fy, ws, s.i_x, s.i_y);
            (wx - omega_c.x).hypot(wy - omega_c.y)
        };
        let (a, b) = (err(1e-3), err(2e-3));
        (b / a).log2()
    };
    for (ws, lam) in [(133.52, 0.3), (157.08, 1.2), (180.64, 2.5)] {
        let s0 = slope(Vector3::zeros(), ws, lam);
        assert!(
            (s0 - 3.0).abs() < 0.05,
            "ω_c = 0: error slope {s0}, expected 3"
        );
    }
    // At zero tilt with a rate, the error must be far below the rate itself.
    let s = steady_state(
        &P,
        &Condition {
            phi_x: 0.0,
            phi_y: 0.0,
            omega_s: 150.0,
            omega_c: Vector3::new(1e-3, -2e-3, 0.0),
        },
    )
    .unwrap();
    let (wx, wy) = rates_from_currents(&P, 0.0, 0.0, 150.0, s.i_x, s.i_y);
    assert!(
        (wx - 1e-3).abs() < 1e-8 && (wy + 2e-3).abs() < 1e-8,
        "{wx} {wy}"
    );
}

#[test]
fn tuned_spin_rate_cancels_the_detuned_spring_term() {
    let wt = P.tuned_spin_rate().unwrap();
    assert!((wt - 156.9).abs() < 0.1, "tuned spin {wt}");
    assert!(k_d(&P, wt).abs() < 1e-15);
    // Without damping, at the tuned speed and zero rate the holding current is only the
    // nonlinear remainder, O(φ³); off-tuned it is the spring term, O(φ).
    let p = Params { c_g: 0.0, ..P };
    let cur = |ws: f64, phi: f64| {
        let s = steady_state(
            &p,
            &Condition {
                phi_x: phi,
                phi_y: 0.0,
                omega_s: ws,
                omega_c: Vector3::zeros(),
            },
        )
        .unwrap();
        s.i_x.hypot(s.i_y)
    };
    let r_tuned = (cur(wt, 2e-3) / cur(wt, 1e-3)).log2();
    let r_off = (cur(133.52, 2e-3) / cur(133.52, 1e-3)).log2();
    assert!((r_tuned - 3.0).abs() < 0.05, "tuned slope {r_tuned}");
    assert!((r_off - 1.0).abs() < 0.01, "off-tuned slope {r_off}");
    // What remains at the tuned speed shrinks like φ² relative to the spring term.
    let ratio = |phi: f64| cur(wt, phi) / cur(133.52, phi);
    assert!(
        ratio(1e-3) < 1e-2 && ratio(2e-3) / ratio(1e-3) > 3.9,
        "{} {}",
        ratio(1e-3),
        ratio(2e-3)
    );
}

#[test]
fn eq14_inverse_round_trips() {
    let (wx, wy) = rates_from_currents(&P, 0.03, 0.04, 150.0, 0.0, 0.0);
    let (ix, iy) = currents_eq14(&P, 0.03, 0.04, 150.0, wx + 0.01, wy - 0.02);
    let (a, b) = rates_from_currents(&P, 0.03, 0.04, 150.0, ix, iy);
    assert!((a - wx - 0.01).abs() < 1e-15 && (b - wy + 0.02).abs() < 1e-15);
}

#[test]
fn symmetry_rotating_tilt_and_rate_together_rotates_currents() {
    // Rotating the whole picture about z_c by ψ (tilt direction and case rate) rotates
    // the mean currents by ψ: the device is axisymmetric in the mean (K_x = K_y).
    let psi: f64 = 0.7;
    let (c, s) = (psi.cos(), psi.sin());
    let rot = |x: f64, y: f64| (c * x - s * y, s * x + c * y);
    let (fx, fy) = (0.05, 0.02);
    let (wx, wy) = (0.03, -0.01);
    let a = steady_state(
        &P,
        &Condition {
            phi_x: fx,
            phi_y: fy,
            omega_s: 160.0,
            omega_c: Vector3::new(wx, wy, 0.0),
        },
    )
    .unwrap();
    let (rfx, rfy) = rot(fx, fy);
    let (rwx, rwy) = rot(wx, wy);
    let b = steady_state(
        &P,
        &Condition {
            phi_x: rfx,
            phi_y: rfy,
            omega_s: 160.0,
            omega_c: Vector3::new(rwx, rwy, 0.0),
        },
    )
    .unwrap();
    let (eix, eiy) = rot(a.i_x, a.i_y);
    // Case-frame tilt angles are not exactly a rotation of a vector at finite tilt
    // (φ = atan2 pairs), so compare at the accuracy that entails: O(φ²) relative.
    assert!(
        (b.i_x - eix).abs() < 5e-3 * a.i_x.hypot(a.i_y)
            && (b.i_y - eiy).abs() < 5e-3 * a.i_x.hypot(a.i_y),
        "{b:?} vs ({eix}, {eiy})"
    );
}

#[test]
fn bad_unit_values_are_refused_naming_the_parameter() {
    let base = Unit::design().to_file();
    let cases: Vec<(UnitFile, &str)> = vec![
        (
            UnitFile {
                design: Params { i_rt: -1e-3, ..P },
                ..base.clone()
            },
            "i_rt",
        ),
        (
            UnitFile {
                design: Params { k_x: 0.0, ..P },
                ..base.clone()
            },
            "k_x",
        ),
        (
            UnitFile {
                design: Params { k_c0: -0.05, ..P },
                ..base.clone()
            },
            "k_c0",
        ),
        (
            UnitFile {
                design: Params { c_g: f64::NAN, ..P },
                ..base.clone()
            },
            "c_g",
        ),
        (
            UnitFile {
                envelope: EnvelopeSpec {
                    spin_min: 180.0,
                    spin_max: 150.0,
                    ..EnvelopeSpec::PAPER
                },
                ..base.clone()
            },
            "spin_max",
        ),
        (
            UnitFile {
                envelope: EnvelopeSpec {
                    tilt_max_deg: 0.0,
                    ..EnvelopeSpec::PAPER
                },
                ..base.clone()
            },
            "tilt_max_deg",
        ),
        (
            UnitFile {
                deviation: Deviation {
                    i_gt: -1.5,
                    ..Default::default()
                },
                ..base.clone()
            },
            "i_gt",
        ),
        (
            UnitFile {
                design: Params { kappa: 1000.0, ..P },
                ..base.clone()
            },
            "kappa",
        ),
    ];
    for (f, name) in cases {
        let e = f.check("u.ron").unwrap_err().to_string();
        assert!(
            e.contains(&format!("`{name}`")) && e.contains("u.ron"),
            "{e}"
        );
    }
}

#[test]
fn unit_files_in_assets_load_and_syntax_errors_name_line_and_column() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/units");
    let d = Unit::load(format!("{dir}/design.ron")).unwrap();
    assert_eq!(d.truth, Params::DESIGN);
    let u = Unit::load(format!("{dir}/unit-a.ron")).unwrap();
    assert_ne!(u.truth, Params::DESIGN);
    for (_, dv) in u
        .truth
        .fields()
        .iter()
        .zip(u.design.fields())
        .map(|(t, d)| (t.0, t.1 / d.1 - 1.0))
    {
        assert!(dv.abs() <= 0.1 + 1e-12);
    }
    let e = Unit::parse(
        std::path::Path::new("x.ron"),
        "(\n name: \"a\",\n design: (i_rt: oops),\n)",
    )
    .unwrap_err();
    let s = e.to_string();
    assert!(s.starts_with("x.ron:3:"), "{s}");
    let e = Unit::parse(
        std::path::Path::new("x.ron"),
        "(name: \"a\", design: (i_rtt: 1.0))",
    )
    .unwrap_err();
    assert!(e.to_string().contains("i_rtt"), "{e}");
}

#[test]
fn conditions_in_degrees_or_nan_are_refused() {
    let c = Condition {
        phi_x: 2.0,
        phi_y: 0.0,
        omega_s: 150.0,
        omega_c: Vector3::zeros(),
    };
    assert!(steady_state(&P, &c)
        .unwrap_err()
        .to_string()
        .contains("degrees"));
    let c = Condition {
        omega_s: f64::NAN,
        ..c
    };
    assert!(steady_state(&P, &c).is_err());
    let c = Condition {
        phi_x: 0.0,
        omega_s: -1.0,
        ..c
    };
    assert!(steady_state(&P, &c).is_err());
}

#[test]
fn conditions_are_checked_against_the_envelope_and_the_coil_constant() {
    use crate::steady::{Condition, SteadyError};
    let unit = Unit::design();
    let c = |phi_x: f64, phi_y: f64, omega_s: f64| Condition {
        phi_x,
        phi_y,
        omega_s,
        omega_c: Vector3::zeros(),
    };
    let t = unit.envelope.tilt_max();
    // on the boundary (4° in radians, at 45° direction too) and inside: accepted
    c(t, 0.0, 133.52).check_for(&unit).unwrap();
    c(t * 0.5f64.sqrt(), t * 0.5f64.sqrt(), 180.64)
        .check_for(&unit)
        .unwrap();
    // just outside the tilt: refused, naming the larger tilt component
    let e = c(0.0, -t * 1.001, 150.0).check_for(&unit).unwrap_err();
    assert!(
        matches!(
            e,
            SteadyError::Condition {
                parameter: "phi_y",
                ..
            }
        ),
        "{e}"
    );
    let e = c(0.0, 0.0, 200.0).check_for(&unit).unwrap_err();
    assert!(
        matches!(
            e,
            SteadyError::Condition {
                parameter: "omega_s",
                ..
            }
        ),
        "{e}"
    );
    // a unit whose κ makes k_c(φ) small inside its envelope: refused there
    let mut weak = unit.clone();
    weak.truth.kappa = 0.95 / (t * t);
    let e = c(t, 0.0, 150.0).check_for(&weak).unwrap_err().to_string();
    assert!(e.contains("k_c"), "{e}");
    c(0.5 * t, 0.0, 150.0).check_for(&weak).unwrap();
    // NaN still refused as before
    assert!(c(f64::NAN, 0.0, 150.0).check_for(&unit).is_err());
}

/// The hand-written forward dynamics against the general (nalgebra, Cholesky) route
/// at random states: the operating range of the tests above, and wider (gimbal
/// angles to ±0.7 rad, gimbal rates to ±50 rad/s, case rates to ±2 rad/s, large
/// torques), relative to the largest component of q̈.
#[test]
fn hand_written_forward_dynamics_matches_the_general_route() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst: f64 = 0.0;
    for i in 0..20_000 {
        let (mut s, mut case) = random_state(&mut rng);
        let mut tg = Vector3::new(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.01..0.01),
        );
        if i % 2 == 1 {
            let mut u = |a: f64| rng.random_range(-a..a);
            s.q = Vector3::new(u(0.7), u(0.7), u(10.0));
            s.qd = Vector3::new(u(50.0), u(50.0), u(300.0));
            case.omega = Vector3::new(u(2.0), u(2.0), u(2.0));
            case.omega_dot = Vector3::new(u(20.0), u(20.0), u(20.0));
            tg = Vector3::new(u(2.0), u(2.0), u(1.0));
        }
        let a = forward_dynamics(&P, &s, &case, &tg).unwrap();
        let b = forward_dynamics_reference(&P, &s, &case, &tg).unwrap();
        let r = (a - b).amax() / b.amax();
        worst = worst.max(r);
        assert!(r < 1e-13, "{s:?} {case:?} {tg}: {a} vs {b} ({r:e})");
    }
    // Not a bit-identical copy by accident either: the routes round differently.
    assert!(worst > 0.0);
}

/// The mean held currents over one spin period that starts at spin angle `theta0`,
/// with a case rate ramping through the condition's ω_c at `a` (ω_c(t) = ω_c + a (t −
/// T/2), ω̇_c = a): the inverse dynamics of the held sensor motion at `n` points.
fn ramp_mean_currents(cond: &Condition, a: Vector3<f64>, theta0: f64, n: usize) -> [f64; 2] {
    let period = std::f64::consts::TAU / cond.omega_s;
    let mut s = [0.0; 2];
    for k in 0..n {
        // Midpoints: the ramp is not periodic, and their mean time is exactly T/2.
        let t = period * (k as f64 + 0.5) / n as f64;
        let (state, qdd) = sensor_motion(
            cond.phi_x,
            cond.phi_y,
            cond.omega_s,
            theta0 + cond.omega_s * t,
        );
        let case = CaseMotion {
            omega: cond.omega_c + a * (t - 0.5 * period),
            omega_dot: a,
        };
        let tg = inverse_dynamics(&P, &state, &case, &qdd);
        let (ix, iy) = currents_for_torques(&P, &state.q, tg.x, tg.y).unwrap();
        s[0] += ix;
        s[1] += iy;
    }
    [s[0] / n as f64, s[1] / n as f64]
}

/// The ω̇_c term at small tilt against its closed form J/k_c(φ), J = I_rt + I_gt/2,
/// with no cross-axis part, and independent of the spin rate.
#[test]
fn rate_derivative_term_small_tilt_is_inertia_over_coil_constant() {
    let j = P.i_rt + 0.5 * P.i_gt;
    for (fx, fy) in [
        (0.0, 0.0),
        (1e-4, -2e-4),
        (0.02, 0.05),
        (-0.05, 0.03),
        (0.06, 0.0),
    ] {
        let p2: f64 = fx * fx + fy * fy;
        let at = |ws: f64| {
            let cond = Condition {
                phi_x: fx,
                phi_y: fy,
                omega_s: ws,
                omega_c: Vector3::new(0.04, -0.03, 0.01),
            };
            rate_derivative_term(&P, &cond, DEFAULT_POINTS).unwrap()
        };
        let d = at(157.08);
        let jk = j / P.coil_constant(fx, fy);
        for k in 0..2 {
            let r = rel(d[k][k], jk);
            assert!(
                r <= 0.5 * p2 + 1e-14,
                "φ = ({fx}, {fy}): D_{k}{k} = {} vs J/k_c = {jk}",
                d[k][k]
            );
            let off = d[k][1 - k].abs();
            assert!(
                off <= 0.25 * p2 * jk + 1e-16,
                "φ = ({fx}, {fy}): cross term {off:e}"
            );
        }
        for ws in [133.52, 180.64] {
            let e = at(ws);
            for k in 0..2 {
                for c in 0..2 {
                    assert!(
                        (e[k][c] - d[k][c]).abs() <= 1e-12 * jk,
                        "ωs = {ws}: {e:?} vs {d:?}"
                    );
                }
            }
        }
    }
}

/// A second way to the ω̇_c term: the mean currents over one spin period of the held
/// motion with a ramping case rate (full inverse dynamics with ω_c(t) and ω̇_c), averaged
/// over the spin angle at which the period starts, equal the steady currents at the
/// mid-period rate plus D ω̇_c. (For one start angle they differ by a term that
/// oscillates with that angle and has zero mean: the spin ripple of the current
/// correlated with the ramp.)
#[test]
fn rate_derivative_term_is_the_phase_averaged_ramp() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    for _ in 0..6 {
        let cond = Condition {
            phi_x: rng.random_range(-0.05..0.05),
            phi_y: rng.random_range(-0.05..0.05),
            omega_s: rng.random_range(133.52..180.64),
            omega_c: Vector3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                0.0,
            ),
        };
        let a = Vector3::new(
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.02..0.02),
            0.0,
        );
        let d = rate_derivative_term(&P, &cond, DEFAULT_POINTS).unwrap();
        let st = steady_state(&P, &cond).unwrap();
        let pred = [
            st.i_x + d[0][0] * a.x + d[0][1] * a.y,
            st.i_y + d[1][0] * a.x + d[1][1] * a.y,
        ];
        let phases = 16;
        let mut mean = [0.0; 2];
        let mut one_max = 0.0f64;
        for m in 0..phases {
            let th = std::f64::consts::TAU * m as f64 / phases as f64;
            let r = ramp_mean_currents(&cond, a, th, DEFAULT_POINTS);
            one_max = one_max
                .max((r[0] - pred[0]).abs())
                .max((r[1] - pred[1]).abs());
            mean[0] += r[0] / phases as f64;
            mean[1] += r[1] / phases as f64;
        }
        let da = (d[0][0] * a.x + d[0][1] * a.y)
            .abs()
            .max((d[1][0] * a.x + d[1][1] * a.y).abs());
        let err = (mean[0] - pred[0]).abs().max((mean[1] - pred[1]).abs());
        assert!(
            err <= 1e-6 * da,
            "{cond:?}, a = {a:?}: {err:e} against D a = {da:e}"
        );
        // One start angle alone carries the ripple's correlation with the ramp: far
        // above the phase average's error, and a small share of D ω̇.
        assert!(
            one_max > 100.0 * err && one_max < 0.01 * da,
            "{cond:?}: one phase {one_max:e}, averaged {err:e}, D a {da:e}"
        );
    }
}
