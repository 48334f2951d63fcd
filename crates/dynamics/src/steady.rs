//! The sensor-mode steady state (model.md §6, the paper's Section 3.1).
//!
//! In sensor mode the tilt is held constant in the case frame and the spin rate is
//! constant: θz = ωs t, (φx, φy) fixed, ω_c constant. θx(t), θy(t) follow in closed
//! form (model.md §4) and are periodic with period 2π/ωs; so are their derivatives,
//! obtained here analytically. Inverse dynamics gives the generalized torques that hold
//! this motion, and the coil mapping the currents a perfect rebalance loop would draw,
//! i = τ_c / k_c(φ). Their means over one spin period are the steady-state currents of
//! the rate-table test (Section 4.2).
//!
//! Quadrature: the mean of a smooth periodic function over its period by N equispaced
//! points (the periodic trapezoidal rule), which converges geometrically in N; the
//! tests show the convergence. [`DEFAULT_POINTS`] = 64 is converged to round-off over
//! the envelope.
use crate::eom::{currents_for_torques, inverse_dynamics, CaseMotion, State};
use crate::kinematics::axis_from_tilt;
use crate::params::{EnvelopeSpec, Params, Unit};
use nalgebra::Vector3;

/// Margin of the coil constant: a condition needs k_c(φ) ≥ `COIL_MARGIN` · k_c0
/// (model.md §3). Below it the currents i = τ_c / k_c(φ) grow without bound
/// (k_c → 0) or change sign (k_c < 0).
pub const COIL_MARGIN: f64 = 0.1;

/// Relative tolerance of the envelope check (a grid point exactly on the boundary,
/// e.g. 4° converted to radians, is inside).
pub const ENVELOPE_REL_TOL: f64 = 1e-9;

/// Default number of equispaced points per spin period.
pub const DEFAULT_POINTS: usize = 64;

/// An operating condition with a constant case rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    /// Case-frame tilt φx, rad (model.md §4).
    pub phi_x: f64,
    /// Case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs = θ̇z, rad/s.
    pub omega_s: f64,
    /// Case inertial rate ω_c, rad/s, in F_c.
    pub omega_c: Vector3<f64>,
}

/// Mean coil currents and motor torque over one spin period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState {
    /// Mean coil current i_x over the spin period, A.
    pub i_x: f64,
    /// Mean coil current i_y over the spin period, A.
    pub i_y: f64,
    /// Mean spin-motor torque T_m, N·m.
    pub t_m: f64,
}

/// One point of the periodic steady motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadySample {
    /// Spin angle θz, rad.
    pub theta_z: f64,
    /// The gimbal angles and rates at this point.
    pub state: State,
    /// Coil current i_x holding the motion here, A.
    pub i_x: f64,
    /// Coil current i_y holding the motion here, A.
    pub i_y: f64,
    /// Spin-motor torque T_m here, N·m.
    pub t_m: f64,
}

/// Errors of the steady-state solve.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum SteadyError {
    /// A condition value not finite or outside the model's range.
    #[error("condition parameter `{parameter}` = {}: {reason}", gyrowheel_io::fmt_short(*.value))]
    Condition {
        /// The value's name (`phi_x`, `omega_s`, `omega_cy`, …).
        parameter: &'static str,
        /// The value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The currents cannot be found: the coil mapping's determinant cos θx is 0
    /// (model.md §3).
    #[error("the coil mapping is singular at this condition (cos θx = 0)")]
    Singular,
    /// A number of points per spin period out of range.
    #[error("`points` = {points}: must be between 1 and {MAX_POINTS}")]
    Points {
        /// The number given.
        points: usize,
    },
}

impl Condition {
    /// Checks that the condition is finite and physically meaningful.
    pub fn check(&self) -> Result<(), SteadyError> {
        let checks = [
            ("phi_x", self.phi_x),
            ("phi_y", self.phi_y),
            ("omega_s", self.omega_s),
            ("omega_cx", self.omega_c.x),
            ("omega_cy", self.omega_c.y),
            ("omega_cz", self.omega_c.z),
        ];
        for (parameter, value) in checks {
            if !value.is_finite() {
                return Err(SteadyError::Condition {
                    parameter,
                    value,
                    reason: "must be a finite number",
                });
            }
        }
        for (parameter, value) in [("phi_x", self.phi_x), ("phi_y", self.phi_y)] {
            if value.abs() >= std::f64::consts::FRAC_PI_4 {
                return Err(SteadyError::Condition {
                    parameter,
                    value,
                    reason: "tilt must be below 45° (0.785 rad); is it in degrees by mistake?",
                });
            }
        }
        if self.omega_s <= 0.0 {
            return Err(SteadyError::Condition {
                parameter: "omega_s",
                value: self.omega_s,
                reason: "spin rate must be positive (rad/s)",
            });
        }
        Ok(())
    }
}

impl Condition {
    /// [`Condition::check`], then the unit's envelope and its coil constant:
    /// the tilt φ = √(φx² + φy²) at most `tilt_max_deg`, the spin rate in
    /// [`spin_min`, `spin_max`] (Table 1; relative tolerance [`ENVELOPE_REL_TOL`]),
    /// and k_c(φ) ≥ [`COIL_MARGIN`] · k_c0 for the unit's design and true values.
    /// Every command that takes conditions for a unit checks them with this.
    pub fn check_for(&self, unit: &Unit) -> Result<(), SteadyError> {
        self.check()?;
        self.check_envelope(&unit.envelope)?;
        let tilt_param = if self.phi_x.abs() >= self.phi_y.abs() {
            "phi_x"
        } else {
            "phi_y"
        };
        for p in [&unit.design, &unit.truth] {
            let kc = p.coil_constant(self.phi_x, self.phi_y);
            if kc.is_nan() || kc < COIL_MARGIN * p.k_c0 {
                return Err(SteadyError::Condition {
                    parameter: tilt_param,
                    value: if tilt_param == "phi_x" {
                        self.phi_x
                    } else {
                        self.phi_y
                    },
                    reason: "at this tilt the unit's coil constant k_c(φ) = k_c0 (1 − κ φ²) is below 10 % of k_c0 (or negative): the currents would be meaningless",
                });
            }
        }
        Ok(())
    }

    /// The tilt and spin parts of [`Condition::check_for`].
    pub fn check_envelope(&self, e: &EnvelopeSpec) -> Result<(), SteadyError> {
        let tol = 1.0 + ENVELOPE_REL_TOL;
        let tilt = self.phi_x.hypot(self.phi_y);
        if tilt > e.tilt_max() * tol {
            let (parameter, value) = if self.phi_x.abs() >= self.phi_y.abs() {
                ("phi_x", self.phi_x)
            } else {
                ("phi_y", self.phi_y)
            };
            return Err(SteadyError::Condition {
                parameter,
                value,
                reason: "the tilt √(φx² + φy²) is outside the unit's envelope (above tilt_max_deg of the unit file)",
            });
        }
        if self.omega_s < e.spin_min / tol || self.omega_s > e.spin_max * tol {
            return Err(SteadyError::Condition {
                parameter: "omega_s",
                value: self.omega_s,
                reason: "the spin rate is outside the unit's envelope [spin_min, spin_max]",
            });
        }
        Ok(())
    }
}

/// The sensor-mode state at spin angle θz: (θx, θy, θz), its rates and accelerations,
/// for a tilt (φx, φy) held constant in the case frame and θ̇z = ωs, θ̈z = 0.
///
/// With n the spin axis and m = Rz(θz)ᵀ n: ṁ = ωs (m_y, −m_x, 0), m̈ = −ωs² (m_x, m_y, 0);
/// θy = asin m_x ⇒ θ̇y = ṁ_x / cos θy, θ̈y = (m̈_x + θ̇y² sin θy)/cos θy;
/// θx = atan2(−m_y, m_z), m_z constant ⇒ θ̇x = −m_z ṁ_y / D, θ̈x = −m_z (m̈_y D − ṁ_y Ḋ)/D²,
/// D = m_y² + m_z², Ḋ = 2 m_y ṁ_y.
pub fn sensor_motion(phi_x: f64, phi_y: f64, omega_s: f64, theta_z: f64) -> (State, Vector3<f64>) {
    let n = axis_from_tilt(phi_x, phi_y);
    let (s, c) = theta_z.sin_cos();
    let m = Vector3::new(c * n.x + s * n.y, -s * n.x + c * n.y, n.z);
    let md = Vector3::new(omega_s * m.y, -omega_s * m.x, 0.0);
    let mdd = Vector3::new(-omega_s * omega_s * m.x, -omega_s * omega_s * m.y, 0.0);
    let theta_y = m.x.clamp(-1.0, 1.0).asin();
    let theta_x = (-m.y).atan2(m.z);
    let d = m.y * m.y + m.z * m.z;
    let cy = d.sqrt();
    let thd_y = md.x / cy;
    let thdd_y = (mdd.x + thd_y * thd_y * theta_y.sin()) / cy;
    let thd_x = -m.z * md.y / d;
    let dd = 2.0 * m.y * md.y;
    let thdd_x = -m.z * (mdd.y * d - md.y * dd) / (d * d);
    (
        State {
            q: Vector3::new(theta_x, theta_y, theta_z),
            qd: Vector3::new(thd_x, thd_y, omega_s),
        },
        Vector3::new(thdd_x, thdd_y, 0.0),
    )
}

/// The currents and motor torque that hold the sensor motion at spin angle θz.
pub fn sample_at(p: &Params, cond: &Condition, theta_z: f64) -> Result<SteadySample, SteadyError> {
    let (state, qdd) = sensor_motion(cond.phi_x, cond.phi_y, cond.omega_s, theta_z);
    let tg = inverse_dynamics(p, &state, &CaseMotion::constant(cond.omega_c), &qdd);
    let (i_x, i_y) = currents_for_torques(p, &state.q, tg.x, tg.y).ok_or(SteadyError::Singular)?;
    Ok(SteadySample {
        theta_z,
        state,
        i_x,
        i_y,
        t_m: tg.z,
    })
}

/// `n` equispaced samples over one spin period, θz = 2πk/n.
pub fn steady_samples(
    p: &Params,
    cond: &Condition,
    n: usize,
) -> Result<Vec<SteadySample>, SteadyError> {
    cond.check()?;
    let n = n.max(1);
    (0..n)
        .map(|k| sample_at(p, cond, std::f64::consts::TAU * k as f64 / n as f64))
        .collect()
}

/// Upper bound of the quadrature points per spin period every interface accepts (the
/// quadrature converges to round-off by [`DEFAULT_POINTS`]).
pub const MAX_POINTS: usize = 1 << 16;

/// The steady state of `unit`'s true parameters at `cond` with `n` points, under the
/// one envelope rule: the condition is checked with [`Condition::check_for`] (inside
/// the unit's envelope) and `n` must be in 1 ..= [`MAX_POINTS`]. The entry point for
/// every caller that simulates a unit (the command line's `steady`, Python's
/// `steady_state`).
pub fn steady_state_for(
    unit: &Unit,
    cond: &Condition,
    n: usize,
) -> Result<SteadyState, SteadyError> {
    if !(1..=MAX_POINTS).contains(&n) {
        return Err(SteadyError::Points { points: n });
    }
    cond.check_for(unit)?;
    steady_state_with(&unit.truth, cond, n)
}

/// The steady-state mean currents and motor torque over one spin period by the
/// periodic trapezoidal rule with `n` points (use [`DEFAULT_POINTS`]).
pub fn steady_state_with(
    p: &Params,
    cond: &Condition,
    n: usize,
) -> Result<SteadyState, SteadyError> {
    cond.check()?;
    let n = n.max(1);
    let (mut sx, mut sy, mut sm) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let s = sample_at(p, cond, std::f64::consts::TAU * k as f64 / n as f64)?;
        sx += s.i_x;
        sy += s.i_y;
        sm += s.t_m;
    }
    let inv = 1.0 / n as f64;
    Ok(SteadyState {
        i_x: sx * inv,
        i_y: sy * inv,
        t_m: sm * inv,
    })
}

/// [`steady_state_with`] at [`DEFAULT_POINTS`].
pub fn steady_state(p: &Params, cond: &Condition) -> Result<SteadyState, SteadyError> {
    steady_state_with(p, cond, DEFAULT_POINTS)
}

/// The ω̇_c term of the held currents, D = ∂ī/∂ω̇_c (A per rad/s²; rows (i_x, i_y),
/// columns (ω̇_cx, ω̇_cy)), at the condition's tilt and spin rate, by the periodic
/// trapezoidal rule with `n` points.
///
/// With the sensor motion held (the ideal rebalance loop of model.md §6) and a case
/// rate that varies in time, the body rates of Eqs. (2)–(4) stay affine in ω_c and
/// their rates ω̇_b are affine in ω̇_c with coefficients that depend on the gimbal
/// angles only (the rotations from F_c to each body). The inertia force of Eq. (9) is
/// linear in ω̇_b, and the coil mapping is linear, so at every instant
///
/// ```text
/// i(t) = i_steady(θz(t), ω_c(t)) + D_inst(θz(t)) ω̇_c(t)
/// ```
///
/// exactly, and D_inst does not depend on ω_c. D is its mean over one spin period: the
/// inertia torque the coils must supply to turn the held rotor with the case. For a
/// small tilt its diagonal is J/k_c(φ) with J = I_rt + I_gt/2 (the rotor's transverse
/// inertia and half the gimbal's, whose spin-averaged share is half), and its
/// off-diagonal vanishes; the tests check both. The ω_c of `cond` is not used.
///
/// For a slowly varying rate, the mean current over a spin period is then
/// ī = ī_steady(ω̄_c) + D ω̇_c (to first order in ω̇_c and up to a spin-phase ripple
/// of zero mean): the quasi-static model extended by one term.
pub fn rate_derivative_term(
    p: &Params,
    cond: &Condition,
    n: usize,
) -> Result<[[f64; 2]; 2], SteadyError> {
    let cond = Condition {
        omega_c: Vector3::zeros(),
        ..*cond
    };
    cond.check()?;
    let n = n.max(1);
    let mut d = [[0.0; 2]; 2];
    for k in 0..n {
        let theta_z = std::f64::consts::TAU * k as f64 / n as f64;
        let (state, qdd) = sensor_motion(cond.phi_x, cond.phi_y, cond.omega_s, theta_z);
        let base = inverse_dynamics(p, &state, &CaseMotion::default(), &qdd);
        for (j, e) in [Vector3::x(), Vector3::y()].into_iter().enumerate() {
            let case = CaseMotion {
                omega: Vector3::zeros(),
                omega_dot: e,
            };
            // Inverse dynamics is affine in ω̇_c: the difference is the linear part.
            let tg = inverse_dynamics(p, &state, &case, &qdd) - base;
            let (ix, iy) =
                currents_for_torques(p, &state.q, tg.x, tg.y).ok_or(SteadyError::Singular)?;
            d[0][j] += ix;
            d[1][j] += iy;
        }
    }
    let inv = 1.0 / n as f64;
    for row in &mut d {
        for v in row {
            *v *= inv;
        }
    }
    Ok(d)
}
