//! The unit's exact inverse: the rates whose true ideal-loop steady currents equal a
//! reading (model.md §6), the reference that leaves only the noise and the loop.
use crate::error::{ensure_solve, Result, StudyError};
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::SecondOrder;
use nalgebra::Vector3;

/// The unit's exact inverse: the ω = (ω_cx, ω_cy) whose ideal-loop steady mean
/// currents (model.md §6, the true parameters) at (φx, φy, ωs) equal (i_x, i_y), by
/// Newton steps from `guess`'s inverse with `guess`'s Jacobian (the coupled model at
/// that condition: exact to ~1e-9 relative, so the steps converge at once).
///
/// The steady currents of a rate about both axes, read back from a rough linear guess
/// of the map (secant slopes, no quadratic terms):
///
/// ```
/// use gyrowheel_dynamics::steady::{steady_state, Condition};
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_estimator::coupled::SecondOrder;
/// use gyrowheel_studies::kit::exact::exact_inverse;
/// use nalgebra::Vector3;
///
/// let unit = Unit::design();
/// let (fx, fy, ws) = (-0.04, 0.045, 171.0);
/// let i = |wx: f64, wy: f64| {
///     let c = Condition { phi_x: fx, phi_y: fy, omega_s: ws, omega_c: Vector3::new(wx, wy, 0.0) };
///     let s = steady_state(&unit.truth, &c).unwrap();
///     [s.i_x, s.i_y]
/// };
/// let (i0, ix, iy) = (i(0.0, 0.0), i(0.05, 0.0), i(0.0, 0.05));
/// let mut c = [0.0; 12];
/// c[..2].copy_from_slice(&i0);
/// for k in 0..2 {
///     c[2 + k] = (ix[k] - i0[k]) / 0.05;
///     c[4 + k] = (iy[k] - i0[k]) / 0.05;
/// }
/// let guess = SecondOrder { c };
/// let w = [0.031, -0.044];
/// let back = exact_inverse(&unit, fx, fy, ws, i(w[0], w[1]), &guess).unwrap();
/// assert!((back[0] - w[0]).abs() < 1e-12 && (back[1] - w[1]).abs() < 1e-12, "{back:?}");
/// ```
pub fn exact_inverse(
    unit: &Unit,
    phi_x: f64,
    phi_y: f64,
    omega_s: f64,
    i: [f64; 2],
    guess: &SecondOrder,
) -> Result<[f64; 2]> {
    let mut w = guess
        .invert(i)
        .ok_or_else(|| StudyError::solve("exact inverse", "the model's Jacobian is singular"))?;
    for _ in 0..6 {
        let st = steady_state(
            &unit.truth,
            &Condition {
                phi_x,
                phi_y,
                omega_s,
                omega_c: Vector3::new(w[0], w[1], 0.0),
            },
        )?;
        let r = [st.i_x - i[0], st.i_y - i[1]];
        let j = guess.jacobian(w);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        ensure_solve!(
            det.is_finite() && det != 0.0,
            "exact inverse",
            "singular Jacobian"
        );
        let dx = (r[0] * j[1][1] - r[1] * j[0][1]) / det;
        let dy = (j[0][0] * r[1] - j[1][0] * r[0]) / det;
        w[0] -= dx;
        w[1] -= dy;
        if dx.abs().max(dy.abs()) <= 1e-15 {
            break;
        }
    }
    Ok(w)
}

/// ‖J⁻¹‖²_F of a 2×2 Jacobian.
///
/// ```
/// use gyrowheel_studies::kit::exact::inv_frobenius_sq;
/// // J = 2 I: J⁻¹ = I/2, ‖J⁻¹‖²_F = 2 · 1/4.
/// assert_eq!(inv_frobenius_sq([[2.0, 0.0], [0.0, 2.0]]), 0.5);
/// // A rotation keeps the norm: ‖R⁻¹‖²_F = 2.
/// let (c, s) = (0.3f64.cos(), 0.3f64.sin());
/// assert!((inv_frobenius_sq([[c, -s], [s, c]]) - 2.0).abs() < 1e-15);
/// ```
pub fn inv_frobenius_sq(j: [[f64; 2]; 2]) -> f64 {
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    (j[0][0].powi(2) + j[0][1].powi(2) + j[1][0].powi(2) + j[1][1].powi(2)) / (det * det)
}
