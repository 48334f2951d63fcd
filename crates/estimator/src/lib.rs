//! GyroWheel runtime rate estimator (Zhao et al., Sensors 2017, 17, 1692: Eqs. 18,
//! 21, 23, 26–28).
//!
//! * The no_std core (no allocation): [`PaperEstimator`], the four networks of
//!   Eq. (26) compiled into fixed arrays, evaluated by Eq. (28)
//!   `ω_cx = −k_ty·i_y − δ_rex`, `ω_cy = k_tx·i_x − δ_rey` on one [`Telemetry`] row
//!   ([`PaperEstimator::estimate`]) or on a batch ([`PaperEstimator::estimate_slice`],
//!   [`PaperEstimator::estimate_columns`]), with the envelope flag of [`envelope`].
//! * The `f32` form for single-precision flight processors: [`PaperEstimatorF32`]
//!   ([`single`]).
//! * With the default `std` feature: the model file ([`model`]), [`load()`] with typed
//!   errors, and [`PaperEstimator::from_model`].
//!
//! See `docs/estimator.md` for the equations, the layout, the tanh and the figures.
//!
//! One estimate (Eq. 28) from a model file's networks (here a synthetic model):
//!
//! ```
//! use gyrowheel_estimator::{synthetic::synthetic_model, PaperEstimator, Telemetry};
//!
//! let model = synthetic_model(7, 10); // random weights, the paper's shapes
//! let est = PaperEstimator::from_model(&model).unwrap();
//! let t = Telemetry { phi_x: 0.02, phi_y: 0.03, omega_s: 160.0, i_x: 0.01, i_y: -0.02 };
//! let r = est.estimate(&t);
//! let c = est.coefficients([t.phi_x, t.phi_y, t.omega_s]);
//! assert_eq!(r.omega_cx, -(c.k_ty * t.i_y) - c.delta_rex);
//! assert!(r.in_envelope);
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod baseline;
pub mod compiled;
pub mod coupled;
pub mod envelope;
pub mod eq18;
pub mod error;
pub mod single;
pub mod tanh;

#[cfg(feature = "std")]
pub mod load;
#[cfg(feature = "std")]
pub mod model;
#[cfg(feature = "std")]
pub mod synthetic;
#[cfg(feature = "std")]
pub mod text;

pub use compiled::{
    Coefficients, NetParams, PaperEstimator, Range, RateColumns, RateEstimate, RateEstimator,
    Telemetry, TelemetryColumns, BLOCK, MAX_HIDDEN, N_INPUTS,
};
pub use envelope::{
    settle, EnvelopeCheck, EnvelopeFlags, EnvelopeLimits, ANGLE_TOL, INPUT_MAX, SPIN_REL_TOL,
};
pub use error::{BatchError, ModelError, NetId};
#[cfg(feature = "std")]
pub use load::{
    check_model, load, load_estimator, parse, parse_header, LoadError, LoadedModel, ModelHeader,
};
pub use single::{tanh_f32, FinalStep, PaperEstimatorF32};
