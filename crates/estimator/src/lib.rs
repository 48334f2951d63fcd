//! GyroWheel runtime rate estimator (Zhao et al. 2017, Eqs. 18, 26, 28).
#![cfg_attr(not(feature = "std"), no_std)]

#[cfg(feature = "std")]
pub mod model;
