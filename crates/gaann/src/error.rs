//! Typed errors. Every variant names the parameter or the column at fault.
use thiserror::Error;

/// Errors of the trainer. Nothing in this crate panics on user data: bad data and
/// bad settings come back as one of these.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum GaannError {
    /// The data has fewer rows than the split needs.
    #[error("too few rows: {rows} rows, but the {split} split needs at least {needed}")]
    TooFewRows {
        /// Rows in the data.
        rows: usize,
        /// Rows the split needs.
        needed: usize,
        /// Which split (`training`, `validation`, `test`) came out too small.
        split: String,
    },
    /// An input or target column has a single value: its min-max mapping (Eq. 23) is
    /// degenerate and the network cannot learn from it.
    #[error("column `{column}` is constant (every row is {value:e})")]
    ConstantColumn {
        /// The column's name.
        column: String,
        /// Its one value.
        value: f64,
    },
    /// A NaN or an infinity in the data.
    #[error("column `{column}`, row {row} (0-based): not a finite number ({value})")]
    NonFinite {
        /// The column's name.
        column: String,
        /// The row, from 0.
        row: usize,
        /// The value there.
        value: f64,
    },
    /// Columns of different lengths.
    #[error("column `{column}` has {len} rows, expected {expected}")]
    LengthMismatch {
        /// The column's name.
        column: String,
        /// Its rows.
        len: usize,
        /// The rows of the first column.
        expected: usize,
    },
    /// A setting outside its domain.
    #[error("bad setting `{parameter}` = {value}: {reason}")]
    BadSetting {
        /// The setting, by its name in the settings file (`ga.population`, …).
        parameter: String,
        /// Its value, as written.
        value: String,
        /// Why it is refused.
        reason: String,
    },
    /// A network description (e.g. from a model file) inconsistent with its layout.
    #[error("network `{name}`: {reason}")]
    BadNetwork {
        /// The network's name (`delta_rex`, …).
        name: String,
        /// What is inconsistent.
        reason: String,
    },
    /// A model file's settings record that is not this trainer's settings: the older
    /// `{"key": "value"}` map (`legacy`), or settings this version cannot read.
    #[error("{}", if *legacy { "the model file records its settings as the older key = value map, not typed; retrain it with this version to record them typed".to_string() } else { format!("the model file's settings record is not this version's training settings: {reason}") })]
    SettingsRecord {
        /// Whether the record is the older key → value map.
        legacy: bool,
        /// Why it does not read as this version's settings (empty when `legacy`).
        reason: String,
    },
    /// Serialization failure of the model file.
    #[error("cannot serialize the model: {0}")]
    Serialize(String),
}

impl GaannError {
    pub(crate) fn setting(parameter: &str, value: impl std::fmt::Display, reason: &str) -> Self {
        let mut value = value.to_string();
        // a float far from 1 as people write it (`1e308`, not 309 digits); integers
        // (at most 20 digits) are left as they are
        if value.len() > 24 {
            if let Ok(v) = value.parse::<f64>() {
                value = format!("{v:?}");
            }
        }
        GaannError::BadSetting {
            parameter: parameter.to_string(),
            value,
            reason: reason.to_string(),
        }
    }
}
