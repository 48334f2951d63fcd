//! The paper's linearized rate equations, Eqs. (13)–(14): the baseline every later
//! result is compared to. Linearized about zero tilt and a constant spin rate
//! (Eq. 10), with the 2ωs terms and accelerations dropped.
//!
//! h_s = (I_rs + I_gs/2) ωs, K_d = (K_x + K_y)/2 − (I_gt − I_gs/2) ωs², I_d = I_rs + I_gt.
//! The coil torque T_c = k_c(φ) i (model.md §3) is taken as known (model.md §8).
use crate::params::Params;

/// De-tuned spring coefficient K_d = (K_x + K_y)/2 − (I_gt − I_gs/2) ωs² (Eq. 13).
#[inline]
pub fn k_d(p: &Params, omega_s: f64) -> f64 {
    0.5 * (p.k_x + p.k_y) - (p.i_gt - 0.5 * p.i_gs) * omega_s * omega_s
}

/// Eq. (13): rates from the case-frame control torques (T_cx, T_cy) with tilt rates.
#[allow(clippy::too_many_arguments)]
pub fn rates_eq13(
    p: &Params,
    phi_x: f64,
    phi_y: f64,
    phid_x: f64,
    phid_y: f64,
    omega_s: f64,
    t_cx: f64,
    t_cy: f64,
) -> (f64, f64) {
    let hs = p.h_s(omega_s);
    let kd = k_d(p, omega_s);
    let id = p.i_rs + p.i_gt;
    let cg = p.c_g;
    let wx = (-t_cy + cg * phid_y + kd * phi_y - id * omega_s * phid_x - cg * omega_s * phi_x) / hs;
    let wy = (t_cx - cg * phid_x - kd * phi_x - id * omega_s * phid_y - cg * omega_s * phi_y) / hs;
    (wx, wy)
}

/// Eq. (14): the sensor-mode rate equation (tilt and spin held constant), from the
/// control torques in the case frame.
pub fn rates_eq14(
    p: &Params,
    phi_x: f64,
    phi_y: f64,
    omega_s: f64,
    t_cx: f64,
    t_cy: f64,
) -> (f64, f64) {
    rates_eq13(p, phi_x, phi_y, 0.0, 0.0, omega_s, t_cx, t_cy)
}

/// Eq. (14) from the coil currents, with T_c = k_c(φ) i and k_c, h_s, K, I_gt, I_gs,
/// C_g taken from `p` (the design values, for the baseline).
pub fn rates_from_currents(
    p: &Params,
    phi_x: f64,
    phi_y: f64,
    omega_s: f64,
    i_x: f64,
    i_y: f64,
) -> (f64, f64) {
    let kc = p.coil_constant(phi_x, phi_y);
    rates_eq14(p, phi_x, phi_y, omega_s, kc * i_x, kc * i_y)
}

/// Eq. (14) inverted: the currents it predicts for a case rate (ω_cx, ω_cy).
pub fn currents_eq14(
    p: &Params,
    phi_x: f64,
    phi_y: f64,
    omega_s: f64,
    omega_cx: f64,
    omega_cy: f64,
) -> (f64, f64) {
    let hs = p.h_s(omega_s);
    let kd = k_d(p, omega_s);
    let kc = p.coil_constant(phi_x, phi_y);
    let cg = p.c_g;
    let t_cy = -hs * omega_cx + kd * phi_y - cg * omega_s * phi_x;
    let t_cx = hs * omega_cy + kd * phi_x + cg * omega_s * phi_y;
    (t_cx / kc, t_cy / kc)
}
