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
#![forbid(unsafe_code)]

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
