//! The shared toolkit of the studies: no study lives here, and nothing here imports
//! a study.
//!
//! * [`sampling`]: the one condition sampler and the steady-state probe;
//! * [`stats`]: the one statistics type;
//! * [`seeds`]: the named random streams of every study;
//! * [`telemetry`]: the sensor preset, telemetry as the sensors report it, the exact
//!   Eq. (18)/(20) coefficients, the current-noise floor, the rate gain of Eq. (15);
//! * [`exact`]: the unit's exact inverse;
//! * [`grid`]: the reduced disc grid of the coupled calibrations;
//! * [`filter`]: causal filters on the sensor streams;
//! * [`gyro`]: the GyroWheel as a gyro in time (sine tests, steps, a slew through the
//!   closed loop): the engine of the dynamic study and the datasheet's dynamics rows;
//! * [`profile`]: table profiles (the slew);
//! * [`truth`]: the truth an estimator is judged against;
//! * [`recipe`]: campaign → trainer data → the paper's networks, and the ideal loop's
//!   coupled model;
//! * [`check`]: checks shared by the studies' settings;
//! * [`progress`]: how a study reports its progress;
//! * [`units`]: the deviations of units drawn about a unit;
//! * [`noise_terms`]: a rate series' Allan deviation, its five terms and its PSD;
//! * [`study`]: the one shape of a study ([`study::Study`]: settings → checked
//!   settings → `run`) and the one set of estimators a study reads
//!   ([`study::Estimators`]).
pub mod check;
pub mod exact;
pub mod filter;
pub mod grid;
pub mod gyro;
pub mod mode;
pub mod noise_terms;
pub mod profile;
pub mod progress;
pub mod recipe;
pub mod sampling;
pub mod seeds;
pub mod stats;
pub mod study;
pub mod telemetry;
pub mod truth;
pub mod units;
