//! Ripple of the ideal (sensor-mode) torques and currents over one spin period.
use gyrowheel_dynamics::steady::{steady_samples, Condition};
use gyrowheel_dynamics::Unit;
use nalgebra::Vector3;
fn main() {
    let unit = Unit::design();
    for (phi, ws) in [(4f64, 133.52), (4.0, 180.64), (1.0, 157.08)] {
        let c = Condition {
            phi_x: phi.to_radians(),
            phi_y: 0.0,
            omega_s: ws,
            omega_c: Vector3::new(0.05, 0.0, 0.0),
        };
        let s = steady_samples(&unit.truth, &c, 256).unwrap();
        let amp = |f: &dyn Fn(&gyrowheel_dynamics::steady::SteadySample) -> f64| {
            let m = s.iter().map(f).sum::<f64>() / s.len() as f64;
            (m, s.iter().map(|x| (f(x) - m).abs()).fold(0.0, f64::max))
        };
        println!(
            "phi {phi} ws {ws}: T_m mean/ripple {:?}  i_x {:?}  i_y {:?}",
            amp(&|x| x.t_m),
            amp(&|x| x.i_x),
            amp(&|x| x.i_y)
        );
    }
}
