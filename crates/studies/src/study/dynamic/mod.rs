//! The GyroWheel as a gyro, in time (docs/gyro.md): bandwidth, group delay, step and
//! slew through the closed loop, the rate estimators run online on the sensor streams
//! through a causal filter. The engine is the kit's ([`crate::kit::gyro`], shared with
//! the datasheet's dynamics rows), re-exported here; the study over an envelope of
//! conditions is [`envelope`].
pub use crate::kit::gyro::*;

/// The dynamic study at every condition of an envelope.
pub mod envelope;
