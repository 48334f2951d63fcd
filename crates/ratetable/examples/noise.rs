//! Which realistic sensor costs what: Δ of the fit against the ideal loop at one condition.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::campaign::closed_loop_condition;
use gyrowheel_ratetable::campaign::steady_condition;
use gyrowheel_ratetable::sim::{SensorModel, Sensors};
use gyrowheel_ratetable::*;
fn main() {
    let unit = Unit::design();
    let d = 4f64.to_radians();
    let p = GridPoint {
        phi_x: d * std::f64::consts::FRAC_1_SQRT_2,
        phi_y: d * std::f64::consts::FRAC_1_SQRT_2,
        omega_s: 180.64,
    };
    let r = SensorModel::realistic();
    let z = SensorModel::IDEAL;
    let variants = [
        ("all", r),
        (
            "tilt noise+quant",
            SensorModel {
                tilt_noise: r.tilt_noise,
                tilt_resolution: r.tilt_resolution,
                ..z
            },
        ),
        (
            "spin quant 2^20",
            SensorModel {
                spin_angle_resolution: std::f64::consts::TAU / 1048576.0,
                ..z
            },
        ),
        (
            "all, enc 2^20",
            SensorModel {
                spin_angle_resolution: std::f64::consts::TAU / 1048576.0,
                ..r
            },
        ),
        (
            "current",
            SensorModel {
                current_noise: r.current_noise,
                current_resolution: r.current_resolution,
                ..z
            },
        ),
    ];
    let mut s = CampaignSettings::default();
    let st = fit_raw(&steady_condition(&unit.truth, &p, &s, 0).unwrap()).unwrap()[0];
    for (name, m) in variants {
        s.closed_loop.sensors = Sensors::Custom(m);
        let f = fit_raw(&closed_loop_condition(&unit, &p, &s, 0).unwrap()).unwrap()[0];
        println!(
            "{name:>16}: dd {:.2e} {:.2e} dk {:.2e} {:.2e} rms {:.1e} {:.1e}",
            f.delta_rex - st.delta_rex,
            f.delta_rey - st.delta_rey,
            (f.k_tx - st.k_tx) / st.k_tx,
            (f.k_ty - st.k_ty) / st.k_ty,
            f.rms_x,
            f.rms_y
        );
    }
}
