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
pub fn inv_frobenius_sq(j: [[f64; 2]; 2]) -> f64 {
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    (j[0][0].powi(2) + j[0][1].powi(2) + j[1][0].powi(2) + j[1][1].powi(2)) / (det * det)
}
