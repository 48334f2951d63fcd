//! Tests of the closed-loop simulation (release mode: `cargo test --release`).
use crate::campaign::steady_condition;
use crate::sim::*;
use crate::*;
use gyrowheel_dynamics::kinematics::tilt_from_gimbal;
use gyrowheel_dynamics::{Deviation, Unit};
use nalgebra::Vector3;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Three table rates (−0.05, 0, 0.05 rad/s) and the default loops: the reduced
/// configuration of the tests.
fn reduced(method: Method) -> CampaignSettings {
    CampaignSettings {
        method,
        rates: TableRates::Even {
            count: 3,
            max: 0.05,
        },
        ..CampaignSettings::default()
    }
}

fn pt(phi: f64, lam: f64, omega_s: f64) -> GridPoint {
    GridPoint {
        phi_x: phi * lam.cos(),
        phi_y: phi * lam.sin(),
        omega_s,
    }
}

/// Conditions spread over the envelope: zero tilt, the largest tilt in several
/// directions (both quadrants and outside the paper's), both ends of the spin range,
/// the tuned speed and a middle point.
fn spread() -> Vec<GridPoint> {
    vec![
        pt(0.0, 0.0, 157.08),
        pt(4.0 * DEG, 0.0, 133.52),
        pt(4.0 * DEG, 45.0 * DEG, 180.64),
        pt(4.0 * DEG, 200.0 * DEG, 156.9),
        pt(2.5 * DEG, 1.2, 141.37),
    ]
}

/// Closed loop against the ideal loop (model.md §6). What differs: the RK4
/// discretization of the closed loop (O(h⁴); about 4e-8 A at 4° with 512 steps per
/// spin period), the transient left after the settling times (< 1e-10 A), and the
/// harmonics of the tilt ripple the resonant terms do not cover (|n| = 4 negative,
/// 6, 8, …; their effect on the means is second order, < 1e-12 A).
/// Tolerances: |Δδ| ≤ 1e-8 rad/s (the acceptance bound), relative |Δk| ≤ 1e-8, |Δi| ≤ 2e-7 A.
#[test]
fn closed_loop_agrees_with_the_steady_state_over_the_envelope() {
    let dev = Unit::with_deviation(
        "dev",
        Deviation {
            i_rt: 0.08,
            i_rs: -0.1,
            i_gt: 0.1,
            i_gs: -0.08,
            k_x: 0.1,
            k_y: -0.1,
            c_g: 0.1,
            k_c0: -0.1,
            kappa: 0.1,
            ..Deviation::default()
        },
    )
    .unwrap();
    for unit in [Unit::design(), dev] {
        let g = Grid::Points(spread());
        let cl = run_campaign(&unit, &g, &reduced(Method::ClosedLoop), &Silent).unwrap();
        let st = run_campaign(&unit, &g, &reduced(Method::Steady), &Silent).unwrap();
        for (a, b) in cl.raw.iter().zip(&st.raw) {
            assert_eq!((a.axis, a.table_rate), (b.axis, b.table_rate));
            let di = (a.i_x - b.i_x).abs().max((a.i_y - b.i_y).abs());
            assert!(di < 2e-7, "{}: {a:?} vs {b:?}: Δi {di:e}", unit.name);
        }
        for (a, b) in cl.fits.iter().zip(&st.fits) {
            let dd = (a.delta_rex - b.delta_rex)
                .abs()
                .max((a.delta_rey - b.delta_rey).abs());
            let dk = ((a.k_tx - b.k_tx) / b.k_tx)
                .abs()
                .max(((a.k_ty - b.k_ty) / b.k_ty).abs());
            assert!(dd < 1e-8, "{}: Δδ {dd:e} at {a:?}", unit.name);
            assert!(dk < 1e-8, "{}: relative Δk {dk:e} at {a:?}", unit.name);
        }
    }
}

/// Halving the step (512 → 1024 per spin period) changes the mean currents by less
/// than 1e-7 A at the hardest condition (4°, the lowest spin rate, the largest rate).
#[test]
fn halving_the_step_changes_the_mean_currents_by_less_than_1e_7_a() {
    let unit = Unit::design();
    let p = pt(4.0 * DEG, 30.0 * DEG, 133.52);
    let mut s = ClosedLoopSettings::default();
    let rates = [0.05, -0.05];
    let run = |s: &ClosedLoopSettings| {
        simulate_axis(&unit, &p, Axis::X, &rates, s, run_rng(0, 0, Axis::X)).unwrap()
    };
    let a = run(&s);
    s.steps_per_period *= 2;
    let b = run(&s);
    let st: Vec<_> = rates
        .iter()
        .map(|&w| {
            gyrowheel_dynamics::steady_state(
                &unit.truth,
                &gyrowheel_dynamics::Condition {
                    phi_x: p.phi_x,
                    phi_y: p.phi_y,
                    omega_s: p.omega_s,
                    omega_c: Vector3::new(w, 0.0, 0.0),
                },
            )
            .unwrap()
        })
        .collect();
    for k in 0..rates.len() {
        let d = (a[k].i_x - b[k].i_x).abs().max((a[k].i_y - b[k].i_y).abs());
        assert!(d < 1e-7, "halving the step moved the currents by {d:e} A");
        // And the halved step is closer to the ideal loop (measured: 4.0e-8 → 1.1e-8 A;
        // below ~1e-8 A what remains is not the step: the settling transient and the
        // harmonics without a resonant term).
        let ea = (a[k].i_x - st[k].i_x).abs() + (a[k].i_y - st[k].i_y).abs();
        let eb = (b[k].i_x - st[k].i_x).abs() + (b[k].i_y - st[k].i_y).abs();
        assert!(eb < ea, "no convergence: {ea:e} → {eb:e}");
    }
}

/// The loops hold the unit at the corners of the envelope and in the middle, for a
/// design unit and for one with ±10 % deviations: after settling, the mean tilt error
/// is below 1e-10 rad, its RMS (the uncorrected ripple) below 1e-7 rad, the spin-rate
/// ripple below 1e-4 rad/s.
#[test]
fn loops_are_stable_over_the_envelope_corners() {
    let dev = Unit::with_deviation(
        "dev",
        Deviation {
            i_rt: -0.1,
            i_rs: 0.1,
            i_gt: -0.1,
            i_gs: 0.1,
            i_mz: 0.1,
            k_x: -0.1,
            k_y: 0.1,
            k_c0: 0.1,
            ..Deviation::default()
        },
    )
    .unwrap();
    let mut pts = Vec::new();
    for ws in [133.52, 180.64] {
        pts.push(pt(0.0, 0.0, ws));
        for lam in [0.0, 90.0, 135.0, 270.0] {
            pts.push(pt(4.0 * DEG, lam * DEG, ws));
        }
    }
    pts.push(pt(2.0 * DEG, 60.0 * DEG, 157.08));
    let s = ClosedLoopSettings::default();
    use rayon::prelude::*;
    for unit in [Unit::design(), dev] {
        let res: Vec<_> = pts
            .par_iter()
            .map(|p| {
                let axis = if p.phi_y > 0.0 { Axis::Y } else { Axis::X };
                simulate_axis(&unit, p, axis, &[0.05], &s, run_rng(0, 0, axis))
            })
            .collect();
        for (p, r) in pts.iter().zip(res) {
            let m = r.unwrap_or_else(|e| panic!("{}: {p:?}: {e}", unit.name))[0];
            let em = m.tilt_error_mean.0.hypot(m.tilt_error_mean.1);
            assert!(em < 1e-10, "{}: {p:?}: mean tilt error {em:e}", unit.name);
            assert!(
                m.tilt_error_rms < 1e-7,
                "{}: {p:?}: tilt ripple {:e}",
                unit.name,
                m.tilt_error_rms
            );
            assert!(m.spin_rate_error_rms < 1e-4, "{}: {p:?}: {m:?}", unit.name);
        }
    }
}

/// The linearized tilt loop (the complex model of [`sim`]) is stable over the spin
/// range and tilt, with the plant's J, H, K_d off by ±10 % from the design the
/// controller was placed on.
#[test]
fn linear_tilt_loop_is_stable_with_parameter_errors() {
    let unit = Unit::design();
    let g = LoopGains::default();
    for ws in [133.52, 145.0, 156.9, 170.0, 180.64] {
        let c = Controller::design(&unit.design, ws, 0.0, 0.0, &g);
        for fj in [0.9, 1.0, 1.1] {
            for fh in [0.9, 1.0, 1.1] {
                for kd in [c.k_d * 0.9, c.k_d * 1.1, c.k_d + 0.01, c.k_d - 0.01] {
                    let a = c.linear_closed_loop(c.j * fj, c.h * fh, kd);
                    let m = a
                        .complex_eigenvalues()
                        .iter()
                        .map(|e| e.re)
                        .fold(f64::MIN, f64::max);
                    assert!(
                        m < -1.0,
                        "ωs {ws}, J×{fj}, H×{fh}, K_d {kd}: pole at Re {m}"
                    );
                }
            }
        }
    }
}

#[test]
fn tilt_rate_is_the_derivative_of_the_tilt() {
    let q = Vector3::new(0.03, -0.05, 1.3);
    let qd = Vector3::new(2.1, -1.7, 150.0);
    let (rx, ry) = tilt_rate(&q, &qd);
    let e = 1e-7;
    let (ax, ay) = tilt_from_gimbal(&(q + qd * e));
    let (bx, by) = tilt_from_gimbal(&(q - qd * e));
    let (fx, fy) = ((ax - bx) / (2.0 * e), (ay - by) / (2.0 * e));
    assert!((rx - fx).abs() < 1e-6 * fx.abs().max(1.0), "{rx} {fx}");
    assert!((ry - fy).abs() < 1e-6 * fy.abs().max(1.0), "{ry} {fy}");
    // The fused form the simulation uses gives the same, to the round-off of terms
    // of the size of |q̇|.
    let sc = gyrowheel_dynamics::eom::SinCos::of(&q);
    let (sx, sy) = tilt_rate_sc(&sc, &sc.spin_axis(), &qd);
    let tol = 1e-15 * qd.norm();
    assert!(
        (sx - rx).abs() <= tol && (sy - ry).abs() <= tol,
        "{sx} {rx} {sy} {ry}"
    );
}

/// The fused plant evaluation of the simulation against the general routes it
/// replaced (tilt, tilt rate, coil mapping, nalgebra forward dynamics), over a whole
/// test from rest at 4°: the window means agree to round-off.
#[test]
fn fused_plant_evaluation_matches_the_general_routes() {
    let unit = Unit::design();
    let p = pt(4.0 * DEG, 250.0 * DEG, 141.37);
    let s = ClosedLoopSettings {
        settle_periods: 10,
        ..ClosedLoopSettings::default()
    };
    let prof = test_profile(&[0.03], &s);
    let mut a = Simulation::new(&unit, &p, Axis::Y, &s, run_rng(0, 0, Axis::Y));
    let mut b = Simulation::new(&unit, &p, Axis::Y, &s, run_rng(0, 0, Axis::Y));
    b.use_reference_plant(true);
    let (ma, mb) = (a.run(&prof).unwrap()[0], b.run(&prof).unwrap()[0]);
    let d = (ma.i_x - mb.i_x).abs().max((ma.i_y - mb.i_y).abs());
    assert!(d < 1e-12, "{ma:?} vs {mb:?}: {d:e} A");
    let sa = a.state();
    let sb = b.state();
    assert!((sa.q - sb.q).amax() < 1e-12 && (sa.qd - sb.qd).amax() < 1e-9);
}

/// With the realistic sensors, the campaign is bit-identical on 1 and 2 threads, a
/// different seed changes it, and the noise does not bias the fit beyond what the
/// averaging window allows.
#[test]
fn noisy_closed_loop_is_deterministic_per_seed() {
    let unit = Unit::design();
    let mut s = reduced(Method::ClosedLoop);
    s.closed_loop.sensors = Sensors::Realistic;
    s.closed_loop.settle_periods = 60;
    s.closed_loop.rate_settle_periods = 20;
    let g = Grid::Points(vec![pt(1.0 * DEG, 0.3, 150.0), pt(3.0 * DEG, 2.0, 170.0)]);
    let run = |n: usize, s: &CampaignSettings| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| run_campaign(&unit, &g, s, &Silent).unwrap())
    };
    let a = run(1, &s);
    let b = run(2, &s);
    assert_eq!(raw_table(&a.raw).to_text(), raw_table(&b.raw).to_text());
    let mut s2 = s.clone();
    s2.seed += 1;
    let c = run(2, &s2);
    assert_ne!(raw_table(&a.raw).to_text(), raw_table(&c.raw).to_text());
    let st = run(1, &reduced(Method::Steady));
    for (f, e) in a.fits.iter().zip(&st.fits) {
        assert!(((f.k_tx - e.k_tx) / e.k_tx).abs() < 1e-3, "{f:?} {e:?}");
        assert!((f.delta_rey - e.delta_rey).abs() < 1e-4, "{f:?} {e:?}");
        // Noise shows in the residuals.
        assert!(f.rms_x > 1e-9 && f.rms_y > 1e-9, "{f:?}");
    }
}

#[test]
fn profile_has_whole_periods_and_ramps_between_rates() {
    let s = ClosedLoopSettings::default();
    let p = test_profile(&[-0.05, 0.0, 0.05], &s);
    assert_eq!(p.len(), 2 + 3 * 2);
    assert!(matches!(p[2], Segment::Ramp { from, to, .. } if from == -0.05 && to == 0.0));
    let n_avg = p
        .iter()
        .filter(|x| matches!(x, Segment::Hold { average: true, .. }))
        .count();
    assert_eq!(n_avg, 3);
}

#[test]
fn closed_loop_settings_are_checked() {
    let mut s = CampaignSettings::default();
    s.closed_loop.steps_per_period = 8;
    assert!(s.check().is_err());
    let mut s = CampaignSettings::default();
    s.closed_loop.gains.harmonics = vec![2, 2];
    assert!(s.check().is_err());
    let mut s = CampaignSettings::default();
    s.closed_loop.gains.harmonics = vec![0];
    assert!(s.check().is_err());
    let mut s = CampaignSettings::default();
    s.closed_loop.sensors = Sensors::Custom(SensorModel {
        tilt_noise: -1.0,
        ..SensorModel::IDEAL
    });
    assert!(s.check().is_err());
    let r = CampaignSettings::from_ron(
        "c.ron".as_ref(),
        "(method: ClosedLoop, closed_loop: (sensors: Realistic, gains: (harmonics: [2])))",
    )
    .unwrap();
    assert_eq!(r.closed_loop.sensors.model(), SensorModel::realistic());
    assert_eq!(r.closed_loop.gains.harmonics, vec![2]);
}

/// The steady method at the same condition and rates as the closed loop: used above.
#[test]
fn steady_condition_records_both_currents_per_axis() {
    let unit = Unit::design();
    let s = reduced(Method::Steady);
    let rows = steady_condition(&unit.truth, &pt(2.0 * DEG, 0.5, 150.0), &s, 0).unwrap();
    assert_eq!(rows.len(), 6);
    // On the x axis the main response is in i_y (Eq. 19), on y in i_x; both recorded.
    let x: Vec<_> = rows.iter().filter(|r| r.axis == Axis::X).collect();
    assert!((x[2].i_y - x[0].i_y).abs() > 1.0 && (x[2].i_x - x[0].i_x).abs() > 0.0);
}

/// Long runs: 60 simulated seconds at the corners of the envelope
/// with the largest table rate, after settling: no drift of the mean tilt, and the
/// mean currents stay put window after window.
#[test]
fn sixty_second_runs_hold_the_tilt_without_drift() {
    let unit = Unit::design();
    let s = ClosedLoopSettings::default();
    let corners = [
        pt(0.0, 0.0, 133.52),
        pt(0.0, 0.0, 180.64),
        pt(4.0 * DEG, 30.0 * DEG, 133.52),
        pt(4.0 * DEG, 300.0 * DEG, 180.64),
    ];
    use rayon::prelude::*;
    let res: Vec<_> = corners
        .par_iter()
        .map(|p| {
            let mut sim = Simulation::new(&unit, p, Axis::Y, &s, run_rng(0, 0, Axis::Y));
            let periods = (60.0 * p.omega_s / std::f64::consts::TAU).ceil() as usize;
            let mut prof = vec![Segment::Hold {
                rate: 0.05,
                periods: s.settle_periods,
                average: false,
            }];
            let n = 10;
            prof.extend((0..n).map(|_| Segment::Hold {
                rate: 0.05,
                periods: periods.div_ceil(n),
                average: true,
            }));
            (sim.run(&prof).unwrap(), sim.step as f64 * sim.h)
        })
        .collect();
    for (p, (w, t)) in corners.iter().zip(res) {
        assert!(t > 60.0 + 4.0, "{t}");
        for m in &w {
            let e = m.tilt_error_mean.0.hypot(m.tilt_error_mean.1);
            assert!(e < 1e-10, "{p:?}: mean tilt error {e:e}");
        }
        // The window means wander by ~2.5e-10 A at 4° and 133.52 rad/s, without a
        // trend (measured window by window over 60 s; 1e-3 of the 2e-7 A budget of the
        // campaign); the bound is 1e-9 A between any two windows.
        for m in &w {
            for n in &w {
                let d = (m.i_x - n.i_x).abs().max((m.i_y - n.i_y).abs());
                assert!(d < 1e-9, "{p:?}: window means differ by {d:e} A over 60 s");
            }
        }
    }
}

/// The 45° mount (`xy`): the closed loop on the diagonal agrees with the ideal
/// loop as on the x and y axes.
#[test]
fn closed_loop_on_the_diagonal_axis_agrees_with_the_steady_state() {
    let unit = Unit::design();
    let p = pt(3.0 * DEG, 110.0 * DEG, 170.0);
    let mut cl = reduced(Method::ClosedLoop);
    cl.axes = vec![Axis::X, Axis::Y, Axis::XY];
    let mut st = cl.clone();
    st.method = Method::Steady;
    let a = crate::campaign::run_condition(&unit, &p, &cl, 0).unwrap();
    let b = crate::campaign::run_condition(&unit, &p, &st, 0).unwrap();
    let xy: Vec<_> = a
        .iter()
        .zip(&b)
        .filter(|(r, _)| r.axis == Axis::XY)
        .collect();
    assert_eq!(xy.len(), 3);
    for (r, s) in xy {
        let d = (r.i_x - s.i_x).abs().max((r.i_y - s.i_y).abs());
        assert!(d < 2e-7, "{r:?} vs {s:?}: {d:e}");
    }
}

/// The closed loop with the defaults (each test started on the steady state) beside
/// the steady method on a reduced paper grid (every 7th condition: 41 of the 287,
/// all spin rates, tilts 0–4° in the five directions), 11 table rates on both axes,
/// and on a few conditions for a unit with ±10 % deviations: |Δδ| ≤ 1e-8 rad/s,
/// relative |Δk| ≤ 1e-7, |Δi| ≤ 2e-7 A per test.
#[test]
fn closed_loop_campaign_agrees_with_the_steady_one_on_a_reduced_grid() {
    let dev = Unit::with_deviation(
        "dev",
        Deviation {
            i_rt: -0.1,
            i_rs: 0.08,
            i_gt: 0.1,
            i_gs: -0.1,
            i_mz: 0.1,
            k_x: 0.1,
            k_y: -0.08,
            c_g: -0.1,
            k_c0: 0.1,
            kappa: -0.1,
            ..Deviation::default()
        },
    )
    .unwrap();
    let s = CampaignSettings::default();
    for (unit, grid) in [
        (Unit::design(), Grid::paper_every(7)),
        (dev, Grid::paper_every(41)),
    ] {
        let c = compare_methods(&unit, &grid, &s, &Silent).unwrap();
        assert_eq!(c.steady.len(), c.closed_loop.len());
        let at = |i: usize| c.points[i];
        assert!(
            c.max_abs_delta <= 1e-8,
            "{}: Δδ {:e} at {:?}",
            unit.name,
            c.max_abs_delta,
            at(c.worst_delta_at)
        );
        assert!(
            c.max_rel_k <= 1e-7,
            "{}: relative Δk {:e} at {:?}",
            unit.name,
            c.max_rel_k,
            at(c.worst_k_at)
        );
        assert!(
            c.max_abs_current <= 2e-7,
            "{}: Δi {:e}",
            unit.name,
            c.max_abs_current
        );
        // Not trivially equal: the closed loop has its own (RK4) error.
        assert!(c.max_abs_delta > 0.0);
    }
}

/// Started on the steady state or from rest (the Section 4.2 procedure with its
/// long settling), the closed loop settles to the same means: the start changes the
/// answer by less than 2e-9 A (1 % of the campaign's current budget).
#[test]
fn steady_start_and_start_from_rest_settle_to_the_same_means() {
    let unit = Unit::design();
    let p = pt(4.0 * DEG, 67.5 * DEG, 180.64);
    let rates = [-0.05, 0.0, 0.05];
    let mut s = ClosedLoopSettings::default();
    let steady = simulate_axis_from_steady(&unit, &p, Axis::X, &rates, &s, &|k| {
        test_rng(0, 0, Axis::X, k)
    })
    .unwrap();
    s.start = Start::Rest;
    let rest = simulate_axis(&unit, &p, Axis::X, &rates, &s, run_rng(0, 0, Axis::X)).unwrap();
    for (a, b) in steady.iter().zip(&rest) {
        let d = (a.i_x - b.i_x).abs().max((a.i_y - b.i_y).abs());
        assert!(d < 2e-9, "{a:?} vs {b:?}: {d:e} A");
    }
}

/// A slew about both table axes at once (rest, constant ω̇ to (0.03, −0.02) rad/s,
/// coast, stop): the recorded table rate is the profile's; the loop holds the tilt
/// through it; over the last whole spin periods of the coast the recorded currents
/// are the steady state's at ω_c = (0.03, −0.02, 0) to 1e-7 A; the same seed gives the
/// same streams.
#[test]
fn slew_about_two_axes_records_the_streams_and_settles_to_the_steady_state() {
    let unit = Unit::design();
    let p = pt(3.0 * DEG, 40.0 * DEG, 150.0);
    let s = ClosedLoopSettings::default();
    let prof = TableProfile::Slew {
        rest: 0.1,
        acceleration: (0.06, -0.04),
        accelerate: 0.5,
        coast: 2.0,
    };
    let run = || {
        let mut sim =
            Simulation::at_steady_state(&unit, &p, Axis::X, 0.0, &s, test_rng(1, 0, Axis::X, 0))
                .unwrap();
        let mut v = Vec::new();
        sim.run_table_profile(&prof, 3.2, &mut |x| v.push(*x))
            .unwrap();
        (v, sim.h)
    };
    let (v, h) = run();
    assert_eq!(v.len(), (3.2 / h).ceil() as usize);
    let at = |t: f64| v[(t / h).round() as usize];
    assert_eq!(at(0.05).table_rate, (0.0, 0.0));
    let r = at(0.35).table_rate;
    assert!((r.0 - 0.06 * 0.25).abs() < 1e-3 * 0.06 && (r.1 + 0.04 * 0.25).abs() < 1e-3 * 0.04);
    assert_eq!(at(1.5).table_rate, (0.06 * 0.5, -0.04 * 0.5));
    assert_eq!(at(3.15).table_rate, (0.0, 0.0));
    let worst = v
        .iter()
        .map(|x| x.tilt_error.0.hypot(x.tilt_error.1))
        .fold(0.0, f64::max);
    // The acceleration phases are a ramp disturbance to the tilt loop: measured
    // 1.1e-4 rad at most; the bound says the loop stays in control.
    assert!(worst < 5e-4, "tilt error {worst:e} rad during the slew");
    // The last 20 whole spin periods of the coast (it ends at 2.6 s).
    let n = s.steps_per_period;
    let end = (2.6 / h).floor() as usize;
    let w = &v[end - 20 * n..end];
    let mean = |f: &dyn Fn(&SensorSample) -> f64| w.iter().map(f).sum::<f64>() / w.len() as f64;
    let st = gyrowheel_dynamics::steady_state(
        &unit.truth,
        &gyrowheel_dynamics::Condition {
            phi_x: p.phi_x,
            phi_y: p.phi_y,
            omega_s: p.omega_s,
            omega_c: Vector3::new(0.03, -0.02, 0.0),
        },
    )
    .unwrap();
    let rms = mean(&|x| x.tilt_error.0.powi(2) + x.tilt_error.1.powi(2)).sqrt();
    assert!(
        rms < 1e-7,
        "tilt error {rms:e} rad RMS at the end of the coast"
    );
    let d = (mean(&|x| x.i_x) - st.i_x)
        .abs()
        .max((mean(&|x| x.i_y) - st.i_y).abs());
    assert!(
        d < 1e-7,
        "coast mean currents off the steady state by {d:e} A"
    );
    assert_eq!(run().0, v);
}

/// A sine about both axes with the realistic sensors: the recorded tilt is the true
/// tilt plus the pick-off's noise and quantization (RMS √(σ² + q²/12)), and the
/// recorded table rate is the sine.
#[test]
fn sine_profile_records_what_the_sensors_read() {
    let unit = Unit::design();
    let p = pt(2.0 * DEG, 120.0 * DEG, 160.0);
    let s = ClosedLoopSettings {
        sensors: Sensors::Realistic,
        ..ClosedLoopSettings::default()
    };
    let prof = TableProfile::Sine {
        amplitude: (0.05, 0.03),
        frequency: 2.0,
        phase: (0.0, 1.0),
    };
    let mut sim =
        Simulation::at_steady_state(&unit, &p, Axis::X, 0.0, &s, test_rng(3, 0, Axis::X, 0))
            .unwrap();
    let mut v = Vec::new();
    sim.run_table_profile(&prof, 1.0, &mut |x| v.push(*x))
        .unwrap();
    let m = SensorModel::realistic();
    let expect = (m.tilt_noise.powi(2) + m.tilt_resolution.powi(2) / 12.0).sqrt();
    let mut e2 = 0.0;
    for x in &v {
        // true tilt = φ_c − error
        let ex = x.tilt.0 - (p.phi_x - x.tilt_error.0);
        let ey = x.tilt.1 - (p.phi_y - x.tilt_error.1);
        e2 += ex * ex + ey * ey;
        let wx = 0.05 * (std::f64::consts::TAU * 2.0 * x.t).sin();
        assert!((x.table_rate.0 - wx).abs() < 1e-15);
    }
    let rms = (e2 / (2 * v.len()) as f64).sqrt();
    assert!(
        (rms / expect - 1.0).abs() < 0.05,
        "pick-off error RMS {rms:e} vs {expect:e}"
    );
    let worst = v
        .iter()
        .map(|x| x.tilt_error.0.hypot(x.tilt_error.1))
        .fold(0.0, f64::max);
    // 2 Hz is inside the tilt loop's bandwidth (crossover ≈ 8 Hz) but not far:
    // measured 9.5e-4 rad at most; the bound says the loop stays in control.
    assert!(worst < 3e-3, "tilt error {worst:e}");
}

#[test]
fn steps_reach_each_rate_and_bad_profiles_are_refused() {
    let prof = TableProfile::Steps {
        times: vec![0.1, 0.5],
        rates: vec![(0.02, 0.0), (-0.01, 0.03)],
        rise: 0.05,
    };
    prof.check().unwrap();
    assert_eq!(prof.motion(0.05).omega, Vector3::zeros());
    let m = prof.motion(0.125);
    assert!((m.omega.x - 0.01).abs() < 1e-15 && (m.omega_dot.x - 0.4).abs() < 1e-12);
    assert_eq!(prof.motion(0.3).omega, Vector3::new(0.02, 0.0, 0.0));
    assert_eq!(prof.motion(0.7).omega, Vector3::new(-0.01, 0.03, 0.0));
    for bad in [
        TableProfile::Steps {
            times: vec![0.1, 0.12],
            rates: vec![(0.0, 0.0), (0.1, 0.0)],
            rise: 0.05,
        },
        TableProfile::Steps {
            times: vec![0.1],
            rates: vec![],
            rise: 0.05,
        },
        TableProfile::Sine {
            amplitude: (f64::NAN, 0.0),
            frequency: 1.0,
            phase: (0.0, 0.0),
        },
        TableProfile::Slew {
            rest: -1.0,
            acceleration: (0.1, 0.0),
            accelerate: 0.1,
            coast: 0.0,
        },
    ] {
        let e = bad.check().unwrap_err();
        assert!(e.contains("table profile"), "{e}");
    }
}

/// A table axis in a general in-plane direction: about x_c it is the same run bit for
/// bit as [`Axis::X`]; about (cos β, sin β, 0) the settled window means agree with the
/// ideal loop's steady currents at that ω_c (the same 2e-7 A bound as over the
/// envelope); a non-unit direction is refused.
#[test]
fn steady_start_about_a_general_direction() {
    let unit = Unit::design();
    let p = pt(3.0 * DEG, 2.2, 150.0);
    let cl = ClosedLoopSettings::default();
    let rng = || run_rng(7, 0, Axis::X);
    let hold = |rate: f64| {
        [
            Segment::Hold {
                rate,
                periods: 24,
                average: false,
            },
            Segment::Hold {
                rate,
                periods: 4,
                average: true,
            },
        ]
    };
    let w = 0.047;
    let a = Simulation::at_steady_state(&unit, &p, Axis::X, w, &cl, rng())
        .unwrap()
        .run(&hold(w))
        .unwrap();
    let b = Simulation::at_steady_state_about(&unit, &p, Vector3::x(), w, &cl, rng())
        .unwrap()
        .run(&hold(w))
        .unwrap();
    assert_eq!(a, b);
    let beta: f64 = 2.5;
    let dir = Vector3::new(beta.cos(), beta.sin(), 0.0);
    let m = Simulation::at_steady_state_about(&unit, &p, dir, w, &cl, rng())
        .unwrap()
        .run(&hold(w))
        .unwrap();
    let s = gyrowheel_dynamics::steady::steady_state(
        &unit.truth,
        &gyrowheel_dynamics::steady::Condition {
            phi_x: p.phi_x,
            phi_y: p.phi_y,
            omega_s: p.omega_s,
            omega_c: dir * w,
        },
    )
    .unwrap();
    let di = (m[0].i_x - s.i_x).abs().max((m[0].i_y - s.i_y).abs());
    assert!(di < 2e-7, "Δi {di:e}: {:?} vs ({}, {})", m[0], s.i_x, s.i_y);
    // The x-only run differs in i_x: the direction did reach the plant.
    assert!((m[0].i_x - a[0].i_x).abs() > 1e-3);
    assert!(Simulation::at_steady_state_about(&unit, &p, dir * 2.0, w, &cl, rng()).is_err());
}
