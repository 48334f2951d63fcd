//! # gyrowheel-studies
//!
//! Studies of the GyroWheel beyond the paper (Zhao et al., *Sensors* 2017, 17, 1692).
//!
//! * [`allan`]: the overlapping Allan deviation of a uniformly sampled rate series
//!   (IEEE Std 952 / 1554 conventions), its equivalent degrees of freedom and
//!   chi-square confidence intervals, and the noise terms read off it (angle random
//!   walk, bias instability, rate random walk).
#![forbid(unsafe_code)]

pub mod allan;
