//! # gyrowheel-ratetable
//!
//! The GyroWheel on a rate table, after Zhao et al., *Sensors* 2017, 17, 1692:
//! the simulation platform of Fig. 7 (Part 1) and the test procedure of Section 4.2.
//!
//! * [`sim`]: a closed-loop time-domain simulation of a unit on a rate table (the
//!   exact nonlinear plant of gyrowheel-dynamics with the unit's true parameters, a
//!   spin-rate loop, a tilt rebalance loop, sensor models, a rate-table profile).
//! * [`campaign`]: at each operating condition (φx, φy, ωs) and each table rate ω_k,
//!   the mean coil currents, by the closed loop or by the ideal sensor-mode steady
//!   state (model.md §6), over a grid ([`Grid`]), in parallel and deterministic.
//! * [`fit`]: the least-squares fit of Eq. (20) giving k_ty, δ_rex (x_c on the table)
//!   and k_tx, δ_rey (y_c on the table), with residuals: `campaign.csv`.
//! * [`raw`]: `rate_table_raw.csv`, simulated or measured in a lab.
//! * [`ramp`]: the ω̇_c term of the coupled model from closed-loop ramp tests.
//!
//! SI units and radians throughout; f64. The library never prints; progress goes to
//! an [`Observer`].
//!
//! A campaign and its fit of Eq. (20), as a lab would run it:
//!
//! ```
//! use gyrowheel_dynamics::Unit;
//! use gyrowheel_ratetable::{run_campaign, CampaignSettings, Grid, GridPoint, Silent};
//!
//! let unit = Unit::design();
//! let grid = Grid::Points(vec![GridPoint { phi_x: 0.03, phi_y: 0.04, omega_s: 157.08 }]);
//! let r = run_campaign(&unit, &grid, &CampaignSettings::default(), &Silent).unwrap();
//! assert_eq!(r.raw.len(), 22); // 11 table rates about x_c and about y_c
//! let f = &r.fits[0];
//! // Eq. (20): k ≈ k_c(φ)/h_s (Eq. 15), δ the equivalent rates.
//! let k15 = unit.truth.coil_constant(0.03, 0.04) / unit.truth.h_s(157.08);
//! assert!((f.k_tx / k15 - 1.0).abs() < 0.05 && (f.k_ty / k15 - 1.0).abs() < 0.05);
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// Index loops mirror the equations' subscripts; NaN-aware negated comparisons
// (`!(x > 0.0)` refuses NaN too) are deliberate.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod campaign;
pub mod coupled;
pub mod coupled_accuracy;
pub mod diagnostics;
pub mod error;
pub mod fit;
pub mod grid;
pub mod lab;
pub mod profile;
pub mod ramp;
pub mod raw;
pub mod settings;
pub mod sim;
pub mod systematic;

pub use campaign::{
    compare_methods, run_campaign, run_condition, CampaignResult, MethodComparison, Observer,
    Silent,
};
pub use diagnostics::{diagnose, FitDiagnostics};
pub use error::RatetableError;
pub use fit::{campaign_table, fit_line, fit_raw, write_campaign, FitIssue, FitRow, LineFit};
pub use grid::{DiscGrid, Grid, GridPoint};
pub use lab::{CurrentChannel, CurrentNoise, LabErrors};
pub use raw::{parse_raw, raw_table, read_raw, write_raw, Axis, RawData, RawRow};
pub use settings::{CampaignSettings, Method, TableRates};

#[cfg(test)]
mod lab_tests;
#[cfg(test)]
mod sim_tests;
#[cfg(test)]
mod systematic_tests;
#[cfg(test)]
mod tests;
