//! GyroWheel evaluation and studies, in memory: no files, no printing, progress
//! through the workspace's one observer ([`Progress`]: gyrowheel-io's `Observer`, which
//! the rate-table and trainer crates report to as well; [`Silent`] ignores it).
//!
//! # The map
//!
//! The crate has two halves and the pipeline:
//!
//! * [`kit`]: the shared toolkit. It imports no study. The condition sampler and the
//!   steady-state probe ([`kit::sampling`]), the one statistics type ([`kit::stats`]),
//!   the named seed streams ([`kit::seeds::Stream`]), telemetry as the sensors report
//!   it and the sensor preset ([`kit::telemetry`]), the unit's exact inverse
//!   ([`kit::exact`]), the disc grid of the coupled calibrations ([`kit::grid`]),
//!   causal filters ([`kit::filter`]) and table profiles ([`kit::profile`]), the truth
//!   an estimator is judged against ([`kit::truth`]), the recipes every study repeats
//!   (campaign → trainer data → the paper's networks, the ideal loop's coupled model:
//!   [`kit::recipe`]) and the shared checks ([`kit::check`]).
//! * [`study`]: one module (a file, or a folder with its parts) per study. A study
//!   imports the kit and never another study.
//! * [`pipeline`]: all of it in one run, the campaign and the networks computed once.
//!
//! Every study follows one pattern: a settings struct (serde, every field optional,
//! `Default` = the documented configuration) with `check()`, which refuses a bad value
//! naming its field, and holding no file path (the command line reads the files a
//! settings file names and passes what they hold in the inputs); then one entry function that takes the settings, the inputs (the
//! unit, the estimators it reads) and a `&dyn Progress`, and returns the study's
//! outcome struct. Every study but the ramp calibration (a step of the coupled loop's
//! calibration) is a marker type implementing [`kit::study::Study`]:
//!
//! | study | settings | entry | outcome |
//! |---|---|---|---|
//! | [`study::evaluate`]: a model over random conditions (model.md §9), Figs. 3/10 sweeps | `EvalSettings` | `Evaluate::run(&checked, &Inputs, &dyn Progress)` | `Evaluation` |
//! | [`study::evaluate::table2`]: the paper's Table 2 | `Table2Settings` | `Table2Study::run(&checked, &Inputs, &dyn Progress)` | `Table2` |
//! | [`study::evaluate::ablation`]: GA against random and memetic starts | `AblationSettings` | `AblationStudy::run(&checked, &Inputs, &dyn Progress)` | `(Ablation, Vec<AblationModel>)` |
//! | [`study::noise`]: the rate error under a sensor preset against the current-noise floor | `NoiseSettings` | `Noise::run(&checked, &Inputs, &dyn Progress)` | `NoiseStudy` |
//! | [`study::montecarlo`]: units with random deviations, each calibrated and evaluated | `McSettings` | `MonteCarloStudy::run(&checked, &Inputs, &dyn Progress)` | `MonteCarlo` |
//! | [`study::coupled`]: both rates at once over the disc, the coupled estimator | `StudySettings` → `Checked<StudySettings>` | `Coupled::run(&checked, &Inputs, &dyn Progress)` | `Study` |
//! | [`study::coupled_loop`]: the coupled estimator in the closed loop | `CoupledLoopSettings` → `Checked<CoupledLoopSettings>` | `CoupledLoop::run(&checked, &Inputs, &dyn Progress)` | `CoupledLoopStudy` |
//! | [`gyrowheel_ratetable::ramp`] (beside ratetable's coupled calibration; `base` from [`study::coupled_loop::CoupledLoopSettings::ramp_test`]): the ω̇_c surfaces from closed-loop ramp tests | `RampSettings` | `calibrate_closed_loop(&settings, &base, &Unit, &mut CoupledModel, &dyn Progress)` | `RampCalibration` |
//! | [`study::dynamic`]: the GyroWheel as a gyro in time (bandwidth, delay, step, slew) | `GyroSettings` → `Checked<GyroSettings>` | `Dynamic::run(&checked, &Inputs, &dyn Progress)` | `GyroStudy` |
//! | [`study::dynamic::envelope`]: the dynamic study over an envelope of conditions | `EnvelopeSettings` → `Checked<EnvelopeSettings>` | `GyroEnvelope::run(&checked, &Inputs, &dyn Progress)` | `Envelope` |
//! | [`study::range`]: accuracy against the calibrated range | `RangeSettings` → `Checked<RangeSettings>` | `Range::run(&checked, &Inputs, &dyn Progress)` | `RangeStudy` |
//! | [`study::range::closed_loop`]: the range study's closed-loop part | `LoopSettings` → `Checked<LoopSettings>` | `ClosedLoop::run(&checked, &Inputs, &dyn Progress)` | `RangeLoop` |
//! | [`study::allan_run`]: the closed-loop rate series whose Allan deviation is analysed (`analyse`) | `ClosedLoopRun` | `AllanRun::run(&checked, &Inputs, &dyn Progress)` | `ClosedLoopSeries` |
//! | [`study::plan`]: the campaign a lab needs for a target accuracy | `PlanSettings` | `Planner::run(&checked, &Inputs, &dyn Progress)` | `Plan` |
//! | [`study::lab_coupled`]: the coupled calibration from a lab-like campaign | `LabCoupledSettings` | `LabCoupledStudy::run(&checked, &Inputs, &dyn Progress)` | `LabCoupled` |
//! | [`study::datasheet`]: the unit's datasheet as a gyro test report | `DatasheetSettings` | `DatasheetStudy::run(&checked, &Inputs, &dyn Progress)` | `Datasheet` |
//!
//! The pipeline is the exception that joins them: [`pipeline::run`]`(&Config, &dyn
//! Progress) -> Outcome`.
//!
//! The old flat paths (`gyrowheel_studies::noise`, `::sample`, `::ramp`, …) are kept
//! as re-exports of the modules above.
//!
//! Errors are one type, [`StudyError`], by kind: a setting naming its field
//! (`Setting`), a condition the study cannot use (`Condition`), an input that is not a
//! setting, named (`Input`), a failed solve or simulation (`Solve`), and the domain
//! crates' own errors, each with what the study was doing on top (`Context`). The
//! crate's tests read its import graph (`tests/imports.rs`).
//!
//! [`allan`] is the crate `gyrowheel-allan` (the overlapping Allan deviation, IEEE Std
//! 952 / 1554), re-exported.
//!
//! ```
//! use gyrowheel_studies::kit::sampling::{probe, Point, Sampling};
//! use gyrowheel_dynamics::Unit;
//!
//! let unit = Unit::design();
//! // Random single-axis conditions in the unit's envelope, from a seed.
//! let conds = Sampling::of_unit(&unit, 0.05).draw(3, 2017);
//! // The probe: the true steady state, then Eq. (14) (no networks here).
//! let c = &conds[0];
//! let p = Point { phi_x: c.phi_x, phi_y: c.phi_y, omega_s: c.omega_s, omega_cx: c.w_x, omega_cy: 0.0 };
//! let out = probe(&unit, None, &p, 64).unwrap();
//! assert!((out.eq14.0 - c.w_x).abs() < 0.05);
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// `ensure!(x > 0.0, …)` refuses NaN too: negated comparisons are deliberate.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// The overlapping Allan deviation: the crate `gyrowheel-allan`, re-exported.
pub use gyrowheel_allan as allan;
pub mod error;
pub mod kit;
pub mod pipeline;
pub mod study;

pub use error::{Result, StudyError};
pub use kit::progress::{Progress, Silent};
pub use kit::recipe::{campaign, campaign_data, compare_methods};
pub use kit::stats::{Accuracy, Stats};

// The flat paths of the modules, kept for the code written against them.
pub use gyrowheel_ratetable::ramp;
pub use kit::progress;
pub use kit::sampling as sample;
pub use kit::seeds;
pub use kit::stats;
pub use study::dynamic::envelope as gyro_envelope;
pub use study::evaluate::{ablation, table2};
pub use study::range::closed_loop as range_loop;
pub use study::{
    allan_run, coupled, coupled_loop, dynamic, evaluate, lab_coupled, montecarlo, noise, plan,
    range,
};

/// The most random conditions a study takes (a bound checked at load time, so that
/// no allocation is sized from an unchecked count).
pub const MAX_CONDITIONS: usize = 1_000_000;
/// The most units a Monte Carlo takes.
pub const MAX_UNITS: usize = 10_000;
