//! Exploration: closed loop vs the steady method at a few conditions.
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::*;
use gyrowheel_ratetable::{Axis, GridPoint};
use nalgebra::Vector3;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let unit = Unit::design();
    let mut s = ClosedLoopSettings::default();
    if args.len() > 1 {
        s.steps_per_period = args[1].parse().unwrap();
    }
    if args.len() > 2 {
        s.settle_periods = args[2].parse().unwrap();
    }

    if args.len() > 4 {
        s.gains.resonant = args[4].parse().unwrap();
    }
    if args.len() > 5 {
        s.gains.precession = args[5].parse().unwrap();
    }
    if args.len() > 6 {
        s.gains.integral = args[6].parse().unwrap();
    }
    if args.len() > 7 {
        s.gains.derivative_filter = args[7].parse().unwrap();
    }
    if args.len() > 8 {
        s.gains.nutation_damping = args[8].parse().unwrap();
    }
    let deg = 4f64.to_radians();
    for (phi, lam, ws) in [
        (0.0, 0.0, 157.08),
        (deg, 0.4, 133.52),
        (deg, 1.2, 180.64),
        (2f64.to_radians(), 0.0, 157.08),
    ] {
        let p = GridPoint {
            phi_x: phi * f64::cos(lam),
            phi_y: phi * f64::sin(lam),
            omega_s: ws,
        };
        let c = Controller::design(&unit.design, ws, p.phi_x, p.phi_y, &s.gains);
        let a = c.linear_closed_loop(c.j, c.h, c.k_d);
        let ev = a.complex_eigenvalues();
        let maxre = ev.iter().map(|e| e.re).fold(f64::MIN, f64::max);
        let rates = [0.05];
        let t = std::time::Instant::now();
        let m = simulate_axis(&unit, &p, Axis::X, &rates, &s, run_rng(1, 0, Axis::X));
        let el = t.elapsed();
        let st = steady_state(
            &unit.truth,
            &Condition {
                phi_x: p.phi_x,
                phi_y: p.phi_y,
                omega_s: ws,
                omega_c: Vector3::new(0.05, 0.0, 0.0),
            },
        )
        .unwrap();
        match m {
            Ok(m) => {
                let m = m[0];
                println!("phi {:.2}deg ws {ws}: maxRe {maxre:.2}  di_x {:.3e} di_y {:.3e}  tilt mean ({:.2e},{:.2e}) rms {:.2e} spin rms {:.2e}  [{el:?}]",
                    phi.to_degrees(), m.i_x - st.i_x, m.i_y - st.i_y, m.tilt_error_mean.0, m.tilt_error_mean.1, m.tilt_error_rms, m.spin_rate_error_rms);
            }
            Err(e) => println!("phi {phi} ws {ws}: maxRe {maxre:.2} ERR {e}"),
        }
    }
}
