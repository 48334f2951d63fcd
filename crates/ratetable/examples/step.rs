use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::*;
use gyrowheel_ratetable::{Axis, GridPoint};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let unit = Unit::design();
    let mut s = ClosedLoopSettings::default();
    s.steps_per_period = 256;
    let phi: f64 = args
        .get(1)
        .map(|a| a.parse::<f64>().unwrap().to_radians())
        .unwrap_or(0.0);
    if let Some(r) = args.get(2) {
        s.gains.resonant = r.parse().unwrap();
    }
    if let Some(r) = args.get(3) {
        s.gains.integral = r.parse().unwrap();
    }
    let p = GridPoint {
        phi_x: phi,
        phi_y: 0.0,
        omega_s: 157.08,
    };
    let mut sim = Simulation::new(&unit, &p, Axis::X, &s, run_rng(1, 0, Axis::X));
    let mut prof = vec![
        Segment::Hold {
            rate: 0.0,
            periods: 150,
            average: false,
        },
        Segment::Ramp {
            from: 0.0,
            to: 0.01,
            periods: 2,
        },
    ];
    prof.extend((0..40).map(|_| Segment::Hold {
        rate: 0.01,
        periods: 2,
        average: true,
    }));
    let m = sim.run(&prof).unwrap();
    let last = m.last().unwrap().i_y;
    for (k, w) in m.iter().enumerate() {
        if k % 2 == 0 {
            println!(
                "{:.2}s: di_y {:.3e} e ({:.2e},{:.2e})",
                (k + 1) as f64 * 2.0 * 0.04,
                w.i_y - last,
                w.tilt_error_mean.0,
                w.tilt_error_mean.1
            );
        }
    }
}
