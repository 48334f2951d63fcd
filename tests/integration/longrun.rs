//! The closed-loop simulation holds a unit for 60 simulated seconds
//! at the corners of the envelope (0° and 4° tilt, both ends of the spin range, the
//! largest table rate 0.05 rad/s) with no drift of the mean tilt.
//!
//! Each corner: one run of 60 s (the Section 4.2 settling of 120 spin periods, then
//! consecutive windows of ≈ 1 s, whole spin periods each). The mean true tilt error
//! φ_c − φ of the first five windows after settling is compared with that of the last
//! five (≈ 50 s later). Bounds: with ideal sensors the mean tilt error must stay below
//! 1e-9 rad in every window and move by less than 1e-12 rad between the first and the
//! last five seconds (a drift rate below 2e-14 rad/s; observed ≤ 4e-15 rad); the mean
//! currents must move by less than 5e-9 A (observed ≤ 5.2e-10 A, i.e. 2.6e-11 rad/s). With the noise study's sensor preset (one corner, 4° and the
//! lowest spin rate) the mean tilt error is set by the pick-off noise: below 2e-7 rad
//! in every window, and first-versus-last change below 1e-7 rad.
//!
//! Run in release mode (`cargo test --release -p gyrowheel-tests longrun`): 60 s of
//! simulation is 0.65–0.88 million RK4 steps per corner.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{
    run_rng, ClosedLoopSettings, Segment, SensorModel, Sensors, Simulation, WindowMean,
};
use gyrowheel_ratetable::{Axis, GridPoint};
use std::f64::consts::TAU;

const RATE: f64 = 0.05;
const SECONDS: f64 = 60.0;
const SETTLE_PERIODS: usize = 120;

/// Runs 60 s at `point` with the table about `axis` at the largest rate; the window
/// means (≈ 1 s each) after settling.
fn long_run(unit: &Unit, point: GridPoint, axis: Axis, sensors: SensorModel) -> Vec<WindowMean> {
    let s = ClosedLoopSettings {
        sensors: Sensors::Custom(sensors),
        ..ClosedLoopSettings::default()
    };
    let period = TAU / point.omega_s;
    let total = (SECONDS / period).round() as usize;
    let window = (1.0 / period).round() as usize;
    let mut profile = vec![Segment::Hold {
        rate: RATE,
        periods: SETTLE_PERIODS,
        average: false,
    }];
    let mut left = total - SETTLE_PERIODS;
    while left >= window {
        profile.push(Segment::Hold {
            rate: RATE,
            periods: window,
            average: true,
        });
        left -= window;
    }
    let simulated: usize = SETTLE_PERIODS + (total - SETTLE_PERIODS) / window * window;
    assert!(
        simulated as f64 * period > SECONDS - 1.0,
        "profile too short: {} s",
        simulated as f64 * period
    );
    let mut sim = Simulation::new(unit, &point, axis, &s, run_rng(7, 0, axis));
    sim.run(&profile)
        .unwrap_or_else(|e| panic!("{point:?}: the loop failed: {e}"))
}

fn mean(w: &[WindowMean], f: impl Fn(&WindowMean) -> f64) -> f64 {
    w.iter().map(f).sum::<f64>() / w.len() as f64
}

struct Drift {
    max_abs: f64,
    tilt_change: f64,
    current_change: f64,
}

fn drift(w: &[WindowMean]) -> Drift {
    assert!(w.len() >= 20, "only {} windows", w.len());
    let (first, last) = (&w[..5], &w[w.len() - 5..]);
    let dx = mean(last, |m| m.tilt_error_mean.0) - mean(first, |m| m.tilt_error_mean.0);
    let dy = mean(last, |m| m.tilt_error_mean.1) - mean(first, |m| m.tilt_error_mean.1);
    let di = (mean(last, |m| m.i_x) - mean(first, |m| m.i_x))
        .abs()
        .max((mean(last, |m| m.i_y) - mean(first, |m| m.i_y)).abs());
    Drift {
        max_abs: w
            .iter()
            .map(|m| m.tilt_error_mean.0.hypot(m.tilt_error_mean.1))
            .fold(0.0, f64::max),
        tilt_change: dx.hypot(dy),
        current_change: di,
    }
}

fn corner(phi_deg: f64, omega_s: f64) -> GridPoint {
    let phi = phi_deg.to_radians();
    let l = 30f64.to_radians();
    GridPoint {
        phi_x: phi * l.cos(),
        phi_y: phi * l.sin(),
        omega_s,
    }
}

#[test]
fn closed_loop_holds_the_corners_for_60_s_without_tilt_drift() {
    let unit = Unit::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/units/unit-a.ron"
    ))
    .expect("unit-a");
    let design = Unit::design();
    // (unit, tilt, spin, table axis): all four corners of tilt × spin, the table
    // about x and y alternately, the deviating unit at two of them.
    let cases: Vec<(&Unit, f64, f64, Axis)> = vec![
        (&design, 0.0, 133.52, Axis::X),
        (&unit, 0.0, 180.64, Axis::Y),
        (&unit, 4.0, 133.52, Axis::X),
        (&design, 4.0, 180.64, Axis::Y),
    ];
    let results: Vec<(String, Drift)> = std::thread::scope(|sc| {
        let hs: Vec<_> = cases
            .iter()
            .map(|&(u, phi, ws, axis)| {
                sc.spawn(move || {
                    let w = long_run(u, corner(phi, ws), axis, SensorModel::IDEAL);
                    (
                        format!("{} φ = {phi}° ωs = {ws} axis {}", u.name, axis.name()),
                        drift(&w),
                    )
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (name, d) in &results {
        eprintln!(
            "long run {name}: max |mean tilt error| {:.3e} rad, first-to-last change {:.3e} rad, current change {:.3e} A",
            d.max_abs, d.tilt_change, d.current_change
        );
    }
    for (name, d) in &results {
        assert!(
            d.max_abs < 1e-9,
            "{name}: mean tilt error {:e} rad",
            d.max_abs
        );
        assert!(
            d.tilt_change < 1e-12,
            "{name}: the mean tilt drifted by {:e} rad",
            d.tilt_change
        );
        assert!(
            d.current_change < 5e-9,
            "{name}: the mean currents drifted by {:e} A",
            d.current_change
        );
    }
}

#[test]
fn closed_loop_with_noisy_sensors_holds_4_degrees_for_60_s_without_tilt_drift() {
    let unit = Unit::design();
    let w = long_run(
        &unit,
        corner(4.0, 133.52),
        Axis::X,
        gyrowheel_studies::noise::preset(),
    );
    let d = drift(&w);
    eprintln!(
        "long run, noise preset, 4° 133.52 rad/s: max |mean tilt error| {:.3e} rad, first-to-last change {:.3e} rad, current change {:.3e} A",
        d.max_abs, d.tilt_change, d.current_change
    );
    assert!(d.max_abs < 2e-7, "mean tilt error {:e} rad", d.max_abs);
    assert!(
        d.tilt_change < 1e-7,
        "the mean tilt drifted by {:e} rad",
        d.tilt_change
    );
}
