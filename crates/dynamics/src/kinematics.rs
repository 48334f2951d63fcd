//! Frames, body angular velocities (Eqs. 2–4) and case-frame tilt angles (model.md §4).
//!
//! Generalized coordinates q = (θx, θy, θz): a rotation θz about z_c (case → motor),
//! then θx about x_m (motor → gimbal), then θy about y_g (gimbal → rotor). The paper's
//! frame transforms are passive: T_θ = R(θ)ᵀ with R the active rotation matrix.
use nalgebra::{Matrix3, Vector3};

/// Active rotation about x: Rx(a).
#[inline]
pub fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Active rotation about y: Ry(a).
#[inline]
pub fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Active rotation about z: Rz(a).
#[inline]
pub fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Inertial angular velocities of the three bodies, each in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyRates {
    /// ω_m in F_m (Eq. 2).
    pub motor: Vector3<f64>,
    /// ω_g in F_g (Eq. 3).
    pub gimbal: Vector3<f64>,
    /// ω_r in F_r (Eq. 4).
    pub rotor: Vector3<f64>,
}

/// Body angular velocities, Eqs. (2)–(4):
/// ω_m = [0,0,θ̇z]ᵀ + Rz(θz)ᵀ ω_c, ω_g = [θ̇x,0,0]ᵀ + Rx(θx)ᵀ ω_m, ω_r = [0,θ̇y,0]ᵀ + Ry(θy)ᵀ ω_g.
pub fn body_rates(q: &Vector3<f64>, qd: &Vector3<f64>, omega_c: &Vector3<f64>) -> BodyRates {
    let motor = Vector3::new(0.0, 0.0, qd.z) + rz(q.z).transpose() * omega_c;
    let gimbal = Vector3::new(qd.x, 0.0, 0.0) + rx(q.x).transpose() * motor;
    let rotor = Vector3::new(0.0, qd.y, 0.0) + ry(q.y).transpose() * gimbal;
    BodyRates {
        motor,
        gimbal,
        rotor,
    }
}

/// The rotor's attitude in the case frame, R_cr = Rz(θz) Rx(θx) Ry(θy).
pub fn rotor_attitude(q: &Vector3<f64>) -> Matrix3<f64> {
    rz(q.z) * rx(q.x) * ry(q.y)
}

/// The rotor spin axis in the case frame, n = R_cr e_z.
pub fn spin_axis(q: &Vector3<f64>) -> Vector3<f64> {
    // Rx(θx) Ry(θy) e_z = (sθy, −sθx cθy, cθx cθy), then Rz(θz).
    let (sx, cx) = q.x.sin_cos();
    let (sy, cy) = q.y.sin_cos();
    let (sz, cz) = q.z.sin_cos();
    let m = Vector3::new(sy, -sx * cy, cx * cy);
    Vector3::new(cz * m.x - sz * m.y, sz * m.x + cz * m.y, m.z)
}

/// Case-frame tilt angles (model.md §4): φx = atan2(−n_y, n_z), φy = atan2(n_x, n_z),
/// which reduce to the paper's Eq. (12) at small angles.
pub fn tilt_from_gimbal(q: &Vector3<f64>) -> (f64, f64) {
    let n = spin_axis(q);
    ((-n.y).atan2(n.z), n.x.atan2(n.z))
}

/// The spin-axis direction n (unit vector, case frame) of a case-frame tilt (φx, φy).
pub fn axis_from_tilt(phi_x: f64, phi_y: f64) -> Vector3<f64> {
    Vector3::new(phi_y.tan(), -phi_x.tan(), 1.0).normalize()
}

/// Closed-form inverse of [`tilt_from_gimbal`] (model.md §4): given (φx, φy) and θz,
/// m = Rz(θz)ᵀ n, θy = asin(m_x), θx = atan2(−m_y, m_z). Valid for |φx|, |φy| < 90°.
pub fn gimbal_from_tilt(phi_x: f64, phi_y: f64, theta_z: f64) -> (f64, f64) {
    let n = axis_from_tilt(phi_x, phi_y);
    let (s, c) = theta_z.sin_cos();
    let m = Vector3::new(c * n.x + s * n.y, -s * n.x + c * n.y, n.z);
    ((-m.y).atan2(m.z), m.x.clamp(-1.0, 1.0).asin())
}

/// Tilt magnitude φ = sqrt(φx² + φy²) and direction λ = atan2(φy, φx) (Section 4.3.2, Step 1).
pub fn tilt_polar(phi_x: f64, phi_y: f64) -> (f64, f64) {
    (phi_x.hypot(phi_y), phi_y.atan2(phi_x))
}
