//! Harmonic content of the tilt and spin errors in the last averaging window.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::*;
use gyrowheel_ratetable::{Axis, GridPoint};
use nalgebra::Complex;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let unit = Unit::design();
    let mut s = ClosedLoopSettings::default();

    s.gains.resonant = args.get(2).map(|a| a.parse().unwrap()).unwrap_or(0.0);
    s.gains.spin_resonant = args.get(3).map(|a| a.parse().unwrap()).unwrap_or(0.0);
    s.settle_periods = args.get(4).map(|a| a.parse().unwrap()).unwrap_or(60);
    let phi = 4f64.to_radians();
    let ws = 157.08;
    let p = GridPoint {
        phi_x: phi,
        phi_y: 0.0,
        omega_s: ws,
    };
    let mut sim = Simulation::new(&unit, &p, Axis::X, &s, run_rng(1, 0, Axis::X));
    let mut samples = Vec::new();
    let m = sim
        .run_with(&test_profile(&[0.05], &s), &mut |x| {
            if x.averaging {
                samples.push(*x)
            }
        })
        .unwrap();
    println!("{:?}", m[0]);
    let n = samples.len() as f64;
    for h in -5i32..=5 {
        let (mut ct, mut cz) = (Complex::new(0.0, 0.0), Complex::new(0.0, 0.0));
        for x in &samples {
            let ph = Complex::new(0.0, -(h as f64) * ws * x.t).exp();
            ct += Complex::new(x.tilt_error.0, x.tilt_error.1) * ph;
            cz += ph * x.spin_angle_error;
        }
        println!(
            "n {h:+}: tilt {:.3e}  spin angle {:.3e}",
            ct.norm() / n,
            cz.norm() / n
        );
    }
}
