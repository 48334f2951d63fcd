use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::*;
use gyrowheel_ratetable::{Axis, GridPoint};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let unit = Unit::design();
    let mut s = ClosedLoopSettings::default();
    if let Some(n) = args.get(1) {
        s.steps_per_period = n.parse().unwrap();
    }
    let d = 4f64.to_radians();
    let l = 30f64.to_radians();
    let p = GridPoint {
        phi_x: d * l.cos(),
        phi_y: d * l.sin(),
        omega_s: 133.52,
    };
    let mut sim = Simulation::new(&unit, &p, Axis::Y, &s, run_rng(0, 0, Axis::Y));
    let mut prof = vec![Segment::Hold {
        rate: 0.05,
        periods: 120,
        average: false,
    }];
    prof.extend((0..10).map(|_| Segment::Hold {
        rate: 0.05,
        periods: 128,
        average: true,
    }));
    let w = sim.run(&prof).unwrap();
    for m in &w {
        println!(
            "i ({:.14}, {:.14}) e ({:.2e},{:.2e}) rms {:.2e} spin {:.2e}",
            m.i_x,
            m.i_y,
            m.tilt_error_mean.0,
            m.tilt_error_mean.1,
            m.tilt_error_rms,
            m.spin_rate_error_rms
        );
    }
}
