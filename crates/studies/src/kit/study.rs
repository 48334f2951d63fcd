//! The one shape every study has: settings → checked settings → `run`.
//!
//! A study's settings struct (serde, every field optional, `Default` = the documented
//! configuration) is checked once, at the door, by its `check`, which returns
//! [`Checked`] settings or refuses a bad value naming its field. Only checked settings
//! reach the study: each study implements [`Study`], whose
//! [`run`](Study::run)`(&checked, &inputs, &dyn Progress)` returns the study's outcome.
//! What a study reads beyond its settings (the unit, the campaign, the estimators) is
//! its `Inputs`; the estimators it reads are one type for every study, [`Estimators`].
//!
//! ```
//! use gyrowheel_studies::dynamic::{Dynamic, GyroSettings};
//! use gyrowheel_studies::kit::study::{Checked, Study};
//!
//! // Checked settings are made by a study's `check` only; they read as the settings
//! // and come back out to be changed and checked again.
//! let c: Checked<GyroSettings> = Dynamic::check(GyroSettings::default()).unwrap();
//! assert_eq!(c.seed, GyroSettings::default().seed);
//! let mut s = c.into_inner();
//! s.tilt = -0.01;
//! assert_eq!(Dynamic::check(s).unwrap_err().setting_field(), Some("tilt"));
//! ```
use crate::error::Result;
use crate::kit::progress::Progress;
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::PaperEstimator;
use std::ops::Deref;

/// Settings that have passed their study's `check`: the only settings a study's
/// [`Study::run`] takes. Made inside this crate only (by the checks), read through
/// [`Deref`] as the settings themselves.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked<S>(S);

impl<S> Checked<S> {
    /// Wraps settings that the caller (a study's `check`, in this crate) has checked.
    pub(crate) fn new(settings: S) -> Self {
        Checked(settings)
    }

    /// The settings, checked.
    pub fn settings(&self) -> &S {
        &self.0
    }

    /// The settings back, to change and check again.
    pub fn into_inner(self) -> S {
        self.0
    }
}

impl<S> Deref for Checked<S> {
    type Target = S;
    fn deref(&self) -> &S {
        &self.0
    }
}

/// How a set of the paper's networks was made (recorded by the studies that report it).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NetworksMade {
    /// The campaign they were trained on, in words (e.g. `steady, paper grid`).
    pub campaign: String,
    /// The training settings, as named by the caller.
    pub train_settings: String,
    /// The GA's generations.
    pub ga_generations: usize,
    /// The training master seed.
    pub training_seed: u64,
    /// Their envelope covers the full disc of tilt directions.
    pub full_disc: bool,
    /// Training wall time, s (never written where outputs must be bit-identical).
    pub seconds: f64,
}

/// One set of the paper's networks (Eq. 28), with how it was made.
#[derive(Clone, Copy)]
pub struct PaperNetworks<'a> {
    /// The runtime estimator of Eq. (28).
    pub estimator: &'a PaperEstimator,
    /// How the networks were made.
    pub made: &'a NetworksMade,
}

/// The estimators a study reads: one type for every study. Each study documents
/// which it needs; an estimator it needs and is not given is an `Input` error.
#[derive(Clone, Copy, Default)]
pub struct Estimators<'a> {
    /// The paper's networks (Eq. 28): one set per evaluation seed where a study draws
    /// several, else at most one. Empty: the study runs without them.
    pub paper: &'a [PaperNetworks<'a>],
    /// A calibrated coupled estimator (docs/coupled.md), for the studies that read one
    /// they did not calibrate themselves.
    pub coupled: Option<&'a CoupledEstimator>,
}

impl<'a> Estimators<'a> {
    /// No estimator: the study reads only what it computes itself (the exact inverse,
    /// Eq. (14)).
    pub fn none() -> Self {
        Self::default()
    }

    /// The first set of the paper's networks, if any.
    pub fn first_paper(&self) -> Option<&PaperNetworks<'a>> {
        self.paper.first()
    }
}

/// One unit with the estimators a study reads for it (the studies over several units).
#[derive(Clone, Copy)]
pub struct UnitEstimators<'a> {
    /// The unit (its true values are simulated).
    pub unit: &'a Unit,
    /// The estimators calibrated for it.
    pub estimators: Estimators<'a>,
}

/// The one shape of a study: checked settings and inputs in, outcome out, progress to
/// the workspace's one observer. Implemented by a marker type per study
/// (`study::noise::Noise`, …), so that every study is found by the same pattern.
pub trait Study {
    /// The study's settings (unchecked: as read from a file or built in code).
    type Settings;
    /// What the study reads beyond its settings.
    type Inputs<'a>;
    /// What the study found.
    type Outcome;

    /// Checks the settings once, refusing a bad value naming its field.
    fn check(settings: Self::Settings) -> Result<Checked<Self::Settings>>;

    /// Runs the study.
    fn run(
        settings: &Checked<Self::Settings>,
        inputs: &Self::Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<Self::Outcome>;
}
