use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::*;
use gyrowheel_ratetable::{Axis, GridPoint};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let unit = Unit::design();
    let mut s = ClosedLoopSettings::default();

    let rate: f64 = args.get(1).map(|a| a.parse().unwrap()).unwrap_or(0.05);
    let phi: f64 = args
        .get(2)
        .map(|a| a.parse::<f64>().unwrap().to_radians())
        .unwrap_or(4f64.to_radians());
    s.steps_per_period = args.get(3).map(|a| a.parse().unwrap()).unwrap_or(256);
    let p = GridPoint {
        phi_x: phi,
        phi_y: 0.0,
        omega_s: 157.08,
    };
    let mut sim = Simulation::new(&unit, &p, Axis::X, &s, run_rng(1, 0, Axis::X));
    let prof: Vec<Segment> = (0..30)
        .map(|_| Segment::Hold {
            rate,
            periods: 10,
            average: true,
        })
        .collect();
    let m = sim.run(&prof).unwrap();
    for (k, w) in m.iter().enumerate() {
        println!(
            "{k} t={:.2}: i ({:.12}, {:.12}) e ({:.3e},{:.3e}) rms {:.3e}",
            (k + 1) as f64 * 10.0 * 0.04,
            w.i_x,
            w.i_y,
            w.tilt_error_mean.0,
            w.tilt_error_mean.1,
            w.tilt_error_rms
        );
    }
}
