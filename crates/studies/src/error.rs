//! The studies' error type: every failure of a domain crate, or a value a study
//! refuses, with the context (which condition, which unit, which setting) on top.
use std::fmt;

/// Errors of the studies. Each message names what failed and where.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A setting the study cannot use: `field` is its path in the settings
    /// (`sensors.current_noise`, `grid.directions`, …); the message names it too.
    #[error("{message}")]
    Setting {
        /// The setting's path (`sensors.current_noise`).
        field: String,
        /// What is wrong with it, naming the field, for people.
        message: String,
    },
    /// A numerical solve or a simulation that failed (`what` says which).
    #[error("{what}: {message}")]
    Solve {
        /// What was being solved or simulated.
        what: String,
        /// Why it failed.
        message: String,
    },
    /// A condition (tilt, spin rate, rate) the study cannot use: outside the range of
    /// the model or of the unit, or where a quantity it divides by vanishes.
    #[error("{message}")]
    Condition {
        /// The condition and why it cannot be used, for people.
        message: String,
    },
    /// An input that is not a setting (the unit, the estimators, a campaign or a rate
    /// series) the study cannot use: `input` names it.
    #[error("{message}")]
    Input {
        /// Which input (`unit`, `campaign`, `paper model`).
        input: String,
        /// What is wrong with it, for people.
        message: String,
    },
    /// The unit's parameters were refused (a non-positive inertia, a bad deviation).
    #[error(transparent)]
    Param(#[from] gyrowheel_dynamics::ParamError),
    /// The sensor-mode steady state (model.md §6) could not be computed.
    #[error(transparent)]
    Steady(#[from] gyrowheel_dynamics::steady::SteadyError),
    /// The rate-table campaign or a calibration failed.
    #[error(transparent)]
    Ratetable(#[from] gyrowheel_ratetable::RatetableError),
    /// The GA-ANN trainer failed.
    #[error(transparent)]
    Gaann(#[from] gyrowheel_gaann::GaannError),
    /// The paper's model (the four networks of Eq. 26) was invalid.
    #[error(transparent)]
    Model(#[from] gyrowheel_estimator::ModelError),
    /// The coupled second-order estimator could not be built or solved.
    #[error(transparent)]
    Coupled(#[from] gyrowheel_estimator::coupled::CoupledError),
    /// A coupled-model file could not be read.
    #[error(transparent)]
    CoupledLoad(#[from] gyrowheel_estimator::coupled::file::CoupledLoadError),
    /// An error with what the study was doing when it happened.
    #[error("{context}: {source}")]
    Context {
        /// What the study was doing ("unit 3", "condition 12").
        context: String,
        /// The error underneath.
        #[source]
        source: Box<StudyError>,
    },
}

/// `Result` of the studies.
pub type Result<T, E = StudyError> = std::result::Result<T, E>;

impl StudyError {
    /// A refused setting, naming its field.
    pub fn setting(field: impl fmt::Display, msg: impl fmt::Display) -> Self {
        StudyError::Setting {
            field: field.to_string(),
            message: msg.to_string(),
        }
    }
    /// A condition the study cannot use.
    pub fn condition(msg: impl fmt::Display) -> Self {
        StudyError::Condition {
            message: msg.to_string(),
        }
    }
    /// An input (not a setting) the study cannot use, naming it.
    pub fn input(input: impl fmt::Display, msg: impl fmt::Display) -> Self {
        StudyError::Input {
            input: input.to_string(),
            message: msg.to_string(),
        }
    }
    /// A failed solve or simulation.
    pub fn solve(what: impl fmt::Display, msg: impl fmt::Display) -> Self {
        StudyError::Solve {
            what: what.to_string(),
            message: msg.to_string(),
        }
    }
    /// The field of a refused setting, if this is one (under any context).
    pub fn setting_field(&self) -> Option<&str> {
        match self {
            StudyError::Setting { field, .. } => Some(field),
            StudyError::Context { source, .. } => source.setting_field(),
            _ => None,
        }
    }
}

/// Adds what the study was doing to an error.
pub trait Context<T> {
    /// Wraps the error, if any, with the context `c`.
    fn context(self, c: impl fmt::Display) -> Result<T>;
    /// Wraps the error, if any, with the context `f` makes (called only on an error).
    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<StudyError>> Context<T> for std::result::Result<T, E> {
    fn context(self, c: impl fmt::Display) -> Result<T> {
        self.map_err(|e| StudyError::Context {
            context: c.to_string(),
            source: Box::new(e.into()),
        })
    }
    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| StudyError::Context {
            context: f().to_string(),
            source: Box::new(e.into()),
        })
    }
}

/// A missing value: the condition where it is missing
/// ([`StudyError::Condition`]).
impl<T> Context<T> for Option<T> {
    fn context(self, c: impl fmt::Display) -> Result<T> {
        self.ok_or_else(|| StudyError::condition(c))
    }
    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.ok_or_else(|| StudyError::condition(f()))
    }
}

/// Returns early with [`StudyError::Setting`] naming `field`.
macro_rules! bail_setting {
    ($field:expr, $($t:tt)*) => {
        return Err($crate::error::StudyError::Setting {
            field: $field.to_string(),
            message: format!($($t)*),
        })
    };
}
/// Returns early with [`StudyError::Setting`] naming `field` unless the condition holds.
macro_rules! ensure_setting {
    ($c:expr, $field:expr, $($t:tt)*) => { if !$c { $crate::error::bail_setting!($field, $($t)*); } };
}
/// Returns early with [`StudyError::Condition`] unless the condition holds.
macro_rules! ensure_condition {
    ($c:expr, $($t:tt)*) => {
        if !$c {
            return Err($crate::error::StudyError::condition(format!($($t)*)));
        }
    };
}
/// Returns early with [`StudyError::Solve`] (`what` failed) unless the condition holds.
macro_rules! ensure_solve {
    ($c:expr, $what:expr, $($t:tt)*) => {
        if !$c {
            return Err($crate::error::StudyError::solve($what, format!($($t)*)));
        }
    };
}
/// Returns early with [`StudyError::Input`] naming `input` unless the condition holds.
macro_rules! ensure_input {
    ($c:expr, $input:expr, $($t:tt)*) => {
        if !$c {
            return Err($crate::error::StudyError::input($input, format!($($t)*)));
        }
    };
}
pub(crate) use {bail_setting, ensure_condition, ensure_input, ensure_setting, ensure_solve};
