//! Equations of motion of the 3-body GyroWheel (Eqs. 6–9), exact and nonlinear.
//!
//! Lagrange's equations of the second kind (Eq. 8),
//! d/dt(∂L/∂q̇) − ∂L/∂q = T_g − diag(C_g, C_g, 0) q̇, with L = T − V of Eq. (6).
//!
//! For rigid bodies whose kinetic energy is T_b = ½ ω_bᵀ I_b ω_b with ω_b the body's
//! inertial angular velocity in its own frame and I_b constant there, the Lagrangian
//! inertia term of coordinate k is exactly
//!
//! d/dt(∂T/∂q̇_k) − ∂T/∂q_k = Σ_b (∂ω_b/∂q̇_k) · (I_b ω̇_b + ω_b × I_b ω_b)
//!
//! (the generalized inertia force of Kane's method; no term is dropped). The partial
//! angular velocities ∂ω_b/∂q̇ and the body accelerations ω̇_b follow from Eqs. (2)–(4):
//!
//! * ∂ω_m/∂q̇ = [0, 0, e_z],  ∂ω_g/∂q̇ = [e_x, 0, Rxᵀe_z],  ∂ω_r/∂q̇ = [Ryᵀe_x, e_y, RyᵀRxᵀe_z]
//! * ω̇_m = e_z θ̈z + Rzᵀω̇_c − θ̇z e_z × (Rzᵀω_c)
//! * ω̇_g = e_x θ̈x + Rxᵀω̇_m − θ̇x e_x × (Rxᵀω_m)
//! * ω̇_r = e_y θ̈y + Ryᵀω̇_g − θ̇y e_y × (Ryᵀω_g)
//!
//! The mass matrix M = Σ_b Jᵀ_b I_b J_b is the paper's M(x) of Eq. (9) (checked against
//! the closed form of model.md §2 by [`mass_matrix_closed_form`]), and the nonlinear
//! terms F_nl of Eq. (9) are what the inverse dynamics gives at q̈ = 0. A second,
//! independent route (finite differences of the Lagrangian itself) is in the tests.
use crate::kinematics::{rx, ry, rz, tilt_from_gimbal};
use crate::params::Params;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// The state of the three bodies relative to the case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// q = (θx, θy, θz), rad.
    pub q: Vector3<f64>,
    /// q̇, rad/s.
    pub qd: Vector3<f64>,
}

/// The case's motion: inertial angular velocity ω_c and its rate ω̇_c, both in F_c.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CaseMotion {
    /// ω_c, the case's inertial angular velocity in F_c, rad/s.
    pub omega: Vector3<f64>,
    /// ω̇_c, its time derivative (components in F_c), rad/s².
    pub omega_dot: Vector3<f64>,
}

impl CaseMotion {
    /// A constant case rate.
    pub fn constant(omega: Vector3<f64>) -> Self {
        CaseMotion {
            omega,
            omega_dot: Vector3::zeros(),
        }
    }
}

/// Body inertias as diagonal vectors (Eq. 7).
#[inline]
fn inertias(p: &Params) -> [Vector3<f64>; 3] {
    [
        Vector3::new(p.i_mt, p.i_mt, p.i_mz),
        Vector3::new(p.i_gt, p.i_gt, p.i_gs),
        Vector3::new(p.i_rt, p.i_rt, p.i_rs),
    ]
}

/// Everything about the configuration needed by both dynamics directions.
struct Kin {
    /// Partial angular velocities, columns = (θ̇x, θ̇y, θ̇z), one matrix per body.
    j: [Matrix3<f64>; 3],
    /// Body rates ω_m, ω_g, ω_r.
    w: [Vector3<f64>; 3],
    /// Velocity-dependent part of the body accelerations (ω̇_b at q̈ = 0).
    a0: [Vector3<f64>; 3],
}

#[inline]
fn kin(q: &Vector3<f64>, qd: &Vector3<f64>, case: &CaseMotion) -> Kin {
    let rzt = rz(q.z).transpose();
    let rxt = rx(q.x).transpose();
    let ryt = ry(q.y).transpose();
    let ex = Vector3::x();
    let ey = Vector3::y();
    let ez = Vector3::z();

    let wc_m = rzt * case.omega;
    let wm = ez * qd.z + wc_m;
    let wm_g = rxt * wm;
    let wg = ex * qd.x + wm_g;
    let wg_r = ryt * wg;
    let wr = ey * qd.y + wg_r;

    let am = rzt * case.omega_dot - (ez * qd.z).cross(&wc_m);
    let ag = rxt * am - (ex * qd.x).cross(&wm_g);
    let ar = ryt * ag - (ey * qd.y).cross(&wg_r);

    let rxt_ez = rxt * ez;
    let jm = Matrix3::from_columns(&[Vector3::zeros(), Vector3::zeros(), ez]);
    let jg = Matrix3::from_columns(&[ex, Vector3::zeros(), rxt_ez]);
    let jr = Matrix3::from_columns(&[ryt * ex, ey, ryt * rxt_ez]);
    Kin {
        j: [jm, jg, jr],
        w: [wm, wg, wr],
        a0: [am, ag, ar],
    }
}

/// Mass matrix M(q) = ∂²T/∂q̇∂q̇ of Eq. (9), from the partial angular velocities.
pub fn mass_matrix(p: &Params, q: &Vector3<f64>) -> Matrix3<f64> {
    let k = kin(q, &Vector3::zeros(), &CaseMotion::default());
    mass_from(&k, &inertias(p))
}

#[inline]
fn mass_from(k: &Kin, inr: &[Vector3<f64>; 3]) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for (j, i) in k.j.iter().zip(inr) {
        m += j.transpose() * (Matrix3::from_diagonal(i) * j);
    }
    m
}

/// The closed form of model.md §2 (the paper's Eq. 9 with its I_3 corrected).
pub fn mass_matrix_closed_form(p: &Params, q: &Vector3<f64>) -> Matrix3<f64> {
    let (sx, cx) = q.x.sin_cos();
    let (sy, cy) = q.y.sin_cos();
    let m11 = p.i_rt * cy * cy + p.i_rs * sy * sy + p.i_gt;
    let m13 = 0.5 * (p.i_rs - p.i_rt) * cx * (2.0 * q.y).sin();
    let m22 = p.i_rt;
    let m23 = p.i_rt * sx;
    let c2 = cx * cx * cy * cy;
    let m33 = p.i_gs * cx * cx + p.i_gt * sx * sx + p.i_mz + p.i_rs * c2 + p.i_rt * (1.0 - c2);
    Matrix3::new(m11, 0.0, m13, 0.0, m22, m23, m13, m23, m33)
}

/// Σ_b J_bᵀ (I_b α_b + ω_b × I_b ω_b) with α_b = a0_b + J_b q̈.
#[inline]
fn inertia_force(k: &Kin, inr: &[Vector3<f64>; 3], qdd: &Vector3<f64>) -> Vector3<f64> {
    let mut f = Vector3::zeros();
    for (((j, a0), w), i) in k.j.iter().zip(&k.a0).zip(&k.w).zip(inr) {
        let alpha = a0 + j * qdd;
        let iw = i.component_mul(w);
        let t = i.component_mul(&alpha) + w.cross(&iw);
        f += j.transpose() * t;
    }
    f
}

/// Spring and damping torques K q + C q̇ (Eqs. 6, 8).
#[inline]
fn spring_damping(p: &Params, s: &State) -> Vector3<f64> {
    Vector3::new(
        p.k_x * s.q.x + p.c_g * s.qd.x,
        p.k_y * s.q.y + p.c_g * s.qd.y,
        0.0,
    )
}

/// Inverse dynamics: the generalized torques T_g that produce q̈ at a state (Eq. 9):
/// T_g = M(q) q̈ + C q̇ + K q − F_nl(q, q̇, ω_c, ω̇_c).
pub fn inverse_dynamics(
    p: &Params,
    s: &State,
    case: &CaseMotion,
    qdd: &Vector3<f64>,
) -> Vector3<f64> {
    let k = kin(&s.q, &s.qd, case);
    inertia_force(&k, &inertias(p), qdd) + spring_damping(p, s)
}

/// The nonlinear generalized torques F_nl(q, q̇, ω_c, ω̇_c) of Eq. (9): everything of
/// the equations of motion that is neither M q̈ nor C q̇ nor K q.
pub fn nonlinear_terms(p: &Params, s: &State, case: &CaseMotion) -> Vector3<f64> {
    let k = kin(&s.q, &s.qd, case);
    -inertia_force(&k, &inertias(p), &Vector3::zeros())
}

/// Forward dynamics: q̈ from the state, the case motion and the generalized torques,
/// M(q) q̈ = T_g − C q̇ − K q + F_nl. Returns `None` if M is not positive definite
/// (it always is for positive inertias).
///
/// This is the hand-written form of [`forward_dynamics_reference`] (same equations,
/// scalar code: one `sin_cos` per angle, the closed-form mass matrix of model.md §2,
/// the body-rate recursion of Eqs. 2–4 with the diagonal inertias of Eq. 7, and the
/// 3×3 solve by the Schur complement of the (θx, θy) block, which is diagonal since
/// M₁₂ = 0). A test checks the two against each other to 1e-13 at random states.
#[inline]
pub fn forward_dynamics(
    p: &Params,
    s: &State,
    case: &CaseMotion,
    tg: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    forward_dynamics_sc(p, &SinCos::of(&s.q), s, case, tg)
}

/// Sines and cosines of the gimbal angles, computed once per state and shared by
/// the forward dynamics, the coil mapping and the tilt (the closed-loop simulation
/// needs all three at every evaluation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinCos {
    /// sin θx.
    pub sx: f64,
    /// cos θx.
    pub cx: f64,
    /// sin θy.
    pub sy: f64,
    /// cos θy.
    pub cy: f64,
    /// sin θz.
    pub sz: f64,
    /// cos θz.
    pub cz: f64,
}

impl SinCos {
    /// sin and cos of θx, θy, θz.
    #[inline]
    pub fn of(q: &Vector3<f64>) -> Self {
        let (sx, cx) = q.x.sin_cos();
        let (sy, cy) = q.y.sin_cos();
        let (sz, cz) = q.z.sin_cos();
        SinCos {
            sx,
            cx,
            sy,
            cy,
            sz,
            cz,
        }
    }

    /// The spin axis n = Rz(θz) Rx(θx) Ry(θy) e_z in F_c (as
    /// [`crate::kinematics::spin_axis`]).
    #[inline]
    pub fn spin_axis(&self) -> [f64; 3] {
        let (mx, my, mz) = (self.sy, -self.sx * self.cy, self.cx * self.cy);
        [self.cz * mx - self.sz * my, self.sz * mx + self.cz * my, mz]
    }
}

/// [`forward_dynamics`] with the sines and cosines of `s.q` given.
#[inline]
pub fn forward_dynamics_sc(
    p: &Params,
    t: &SinCos,
    s: &State,
    case: &CaseMotion,
    tg: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let SinCos {
        sx,
        cx,
        sy,
        cy,
        sz,
        cz,
    } = *t;
    let (qdx, qdy, qdz) = (s.qd.x, s.qd.y, s.qd.z);
    let (w, dw) = (&case.omega, &case.omega_dot);
    // Motor shaft (Eq. 2): ω_m = θ̇z e_z + Rzᵀ ω_c, ω̇_m at q̈ = 0.
    let wcx = cz * w.x + sz * w.y;
    let wcy = -sz * w.x + cz * w.y;
    let wm = [wcx, wcy, w.z + qdz];
    let am = [
        cz * dw.x + sz * dw.y + qdz * wcy,
        -sz * dw.x + cz * dw.y - qdz * wcx,
        dw.z,
    ];
    // Gimbal (Eq. 3): ω_g = θ̇x e_x + Rxᵀ ω_m.
    let uy = cx * wm[1] + sx * wm[2];
    let uz = -sx * wm[1] + cx * wm[2];
    let wg = [wm[0] + qdx, uy, uz];
    let ag = [
        am[0],
        cx * am[1] + sx * am[2] + qdx * uz,
        -sx * am[1] + cx * am[2] - qdx * uy,
    ];
    // Rotor (Eq. 4): ω_r = θ̇y e_y + Ryᵀ ω_g.
    let vx = cy * wg[0] - sy * wg[2];
    let vz = sy * wg[0] + cy * wg[2];
    let wr = [vx, wg[1] + qdy, vz];
    let ar = [
        cy * ag[0] - sy * ag[2] - qdy * vz,
        ag[1],
        sy * ag[0] + cy * ag[2] + qdy * vx,
    ];
    // I_b α_b + ω_b × I_b ω_b for I_b = diag(t, t, s): the gyroscopic part is
    // ((s − t) ω_y ω_z, −(s − t) ω_x ω_z, 0).
    let body = |it: f64, is: f64, a: &[f64; 3], w: &[f64; 3]| {
        let d = is - it;
        [
            it * a[0] + d * w[1] * w[2],
            it * a[1] - d * w[0] * w[2],
            is * a[2],
        ]
    };
    let tgm = body(p.i_gt, p.i_gs, &ag, &wg);
    let trr = body(p.i_rt, p.i_rs, &ar, &wr);
    // F_nl = −Σ_b J_bᵀ t_b with J_m = [0, 0, e_z], J_g = [e_x, 0, Rxᵀ e_z],
    // J_r = [Ryᵀ e_x, e_y, Ryᵀ Rxᵀ e_z]; (Ryᵀ v)·t = v·(Ry t).
    let ryt_x = cy * trr[0] + sy * trr[2];
    let ryt_z = -sy * trr[0] + cy * trr[2];
    let f0x = tgm[0] + ryt_x;
    let f0y = trr[1];
    let f0z = p.i_mz * am[2] + sx * (tgm[1] + trr[1]) + cx * (tgm[2] + ryt_z);
    let r1 = tg.x - (p.k_x * s.q.x + p.c_g * qdx) - f0x;
    let r2 = tg.y - (p.k_y * s.q.y + p.c_g * qdy) - f0y;
    let r3 = tg.z - f0z;
    // The closed-form mass matrix (model.md §2), M₁₂ = 0.
    let m11 = p.i_rt * cy * cy + p.i_rs * sy * sy + p.i_gt;
    let m13 = (p.i_rs - p.i_rt) * cx * sy * cy;
    let m22 = p.i_rt;
    let m23 = p.i_rt * sx;
    let c2 = cx * cx * cy * cy;
    let m33 = p.i_gs * cx * cx + p.i_gt * sx * sx + p.i_mz + p.i_rs * c2 + p.i_rt * (1.0 - c2);
    // Schur complement of the diagonal (1, 2) block.
    if m11.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        || m22.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return None;
    }
    let (a1, a2) = (m13 / m11, m23 / m22);
    let schur = m33 - a1 * m13 - a2 * m23;
    if schur.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let q3 = (r3 - a1 * r1 - a2 * r2) / schur;
    Some(Vector3::new(
        (r1 - m13 * q3) / m11,
        (r2 - m23 * q3) / m22,
        q3,
    ))
}

/// Forward dynamics by the general route (nalgebra matrices: the partial angular
/// velocities, M = Σ_b J_bᵀ I_b J_b and a Cholesky solve). [`forward_dynamics`] is
/// the same computation written by hand; this one is kept as its check and as the
/// baseline of the benches.
pub fn forward_dynamics_reference(
    p: &Params,
    s: &State,
    case: &CaseMotion,
    tg: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let k = kin(&s.q, &s.qd, case);
    let inr = inertias(p);
    let m = mass_from(&k, &inr);
    let rhs = tg - spring_damping(p, s) - inertia_force(&k, &inr, &Vector3::zeros());
    m.cholesky().map(|c| c.solve(&rhs))
}

/// Kinetic energy T of Eq. (6), with ω_c included.
pub fn kinetic_energy(p: &Params, s: &State, omega_c: &Vector3<f64>) -> f64 {
    let k = kin(&s.q, &s.qd, &CaseMotion::constant(*omega_c));
    let inr = inertias(p);
    (0..3)
        .map(|b| 0.5 * k.w[b].dot(&inr[b].component_mul(&k.w[b])))
        .sum()
}

/// Potential energy V = ½ (K_x θx² + K_y θy²) of Eq. (6).
pub fn potential_energy(p: &Params, q: &Vector3<f64>) -> f64 {
    0.5 * (p.k_x * q.x * q.x + p.k_y * q.y * q.y)
}

/// Coil currents and motor torque: the actuator inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Coil current i_x, A (coils fixed to the case, model.md §3).
    pub i_x: f64,
    /// Coil current i_y, A.
    pub i_y: f64,
    /// Spin-motor torque T_m about z_c, N·m.
    pub t_m: f64,
}

/// The two directions on which the coil torque acts (model.md §3): the case-frame
/// directions of the θx and θy axes, a = Rz(θz) e_x and b = Rz(θz) Rx(θx) e_y.
#[inline]
fn coil_axes(q: &Vector3<f64>) -> (Vector2<f64>, Vector2<f64>) {
    let (sz, cz) = q.z.sin_cos();
    let cx = q.x.cos();
    (Vector2::new(cz, sz), Vector2::new(-sz * cx, cz * cx))
}

/// Actuator mapping (model.md §3): τ_c = k_c(φ) [i_x, i_y, 0]ᵀ in F_c on the rotor,
/// T_gx = τ_c · Rz(θz) e_x, T_gy = τ_c · Rz(θz) Rx(θx) e_y, T_gz = T_m. The tilt φ
/// is the case-frame tilt of the current state (model.md §4).
pub fn generalized_torques(p: &Params, q: &Vector3<f64>, u: &Inputs) -> Vector3<f64> {
    let (fx, fy) = tilt_from_gimbal(q);
    let kc = p.coil_constant(fx, fy);
    let (a, b) = coil_axes(q);
    let tau = Vector2::new(u.i_x, u.i_y) * kc;
    Vector3::new(tau.dot(&a), tau.dot(&b), u.t_m)
}

/// Inverse of the coil mapping: the currents (i_x, i_y) that give (T_gx, T_gy) at q,
/// i.e. τ_c / k_c(φ) from the 2×2 system of model.md §6. Its determinant is cos θx.
pub fn currents_for_torques(
    p: &Params,
    q: &Vector3<f64>,
    t_gx: f64,
    t_gy: f64,
) -> Option<(f64, f64)> {
    let (fx, fy) = tilt_from_gimbal(q);
    let kc = p.coil_constant(fx, fy);
    let (a, b) = coil_axes(q);
    let m = Matrix2::new(a.x, a.y, b.x, b.y);
    let i = m.try_inverse()? * Vector2::new(t_gx, t_gy) / kc;
    Some((i.x, i.y))
}
