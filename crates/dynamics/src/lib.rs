//! # gyrowheel-dynamics
//!
//! The GyroWheel as a 3-body system (motor shaft, gimbal, rotor) after Zhao et al.,
//! *Sensors* 2017, 17, 1692, Section 2, with the conventions of the project's
//! `model.md` (docs/model.md): exact nonlinear equations of motion (Eqs. 6–9), forward
//! and inverse, with a time-varying case rate; the actuator mapping; the case-frame
//! tilt angles and their closed-form inverse; the sensor-mode steady state; and the
//! linearized rate equation (Eqs. 13–14) as the baseline.
//!
//! SI units and radians throughout; f64.
//!
//! A unit and its sensor-mode steady state (model.md §6): the mean coil currents that
//! hold the rotor at a tilt while the case turns, the telemetry a rate table reads.
//! At a small tilt they agree with the linearized Eq. (13)–(14) to first order:
//!
//! ```
//! use gyrowheel_dynamics::{steady_state, Condition, Unit};
//! use gyrowheel_dynamics::linear::rates_from_currents;
//! use nalgebra::Vector3;
//!
//! let unit = Unit::design(); // Table 1 at its design values
//! let cond = Condition {
//!     phi_x: 0.2f64.to_radians(),
//!     phi_y: 0.0,
//!     omega_s: 160.0,                          // rad/s
//!     omega_c: Vector3::new(0.0, 0.01, 0.0), // the spacecraft turns about y_c
//! };
//! let s = steady_state(&unit.truth, &cond).unwrap();
//! let (wx, wy) = rates_from_currents(&unit.design, cond.phi_x, cond.phi_y, 160.0, s.i_x, s.i_y);
//! assert!(wx.abs() < 1e-4 && (wy - 0.01).abs() < 1e-4, "Eq. (14) reads ({wx}, {wy})");
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod eom;
pub mod kinematics;
pub mod linear;
pub mod params;
pub mod steady;

pub use eom::{
    forward_dynamics, generalized_torques, inverse_dynamics, mass_matrix, CaseMotion, Inputs, State,
};
pub use params::{Deviation, EnvelopeSpec, ParamError, Params, Unit, UnitFile};
pub use steady::{steady_state, Condition, SteadyError, SteadyState};

#[cfg(test)]
mod tests;
