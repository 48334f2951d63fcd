//! Which rates act in a run: one rate at a time (as on the rate table) or both table
//! rates together. One enum for every study and the report; its text in the files is
//! `single-axis`, `single-axis-cross` and `both` (the evaluation's files name the
//! last `both-at-once`: [`long`]).
use serde::{Deserialize, Serialize};
use std::fmt;

/// Which rates act in a run, and which error is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
///
/// ```
/// use gyrowheel_studies::kit::mode::RateMode;
/// for m in [RateMode::SingleAxis, RateMode::SingleAxisCross, RateMode::Both] {
///     // Either name reads back as the mode.
///     let short: RateMode = serde_json::from_str(&format!("\"{}\"", m.name())).unwrap();
///     let long: RateMode = serde_json::from_str(&format!("\"{}\"", m.long_name())).unwrap();
///     assert_eq!((short, long), (m, m));
/// }
/// assert_eq!(RateMode::Both.to_string(), "both");
/// assert!(RateMode::SingleAxisCross.is_single() && !RateMode::Both.is_single());
/// ```
pub enum RateMode {
    /// One rate at a time, about x_c or about y_c; the error of the axis turned about.
    #[serde(rename = "single-axis")]
    SingleAxis,
    /// The same runs; the reading of the other axis, whose true rate is 0.
    #[serde(rename = "single-axis-cross")]
    SingleAxisCross,
    /// ω_cx and ω_cy applied together.
    #[serde(rename = "both", alias = "both-at-once")]
    Both,
}

impl RateMode {
    /// The mode's name in files and tables: `single-axis`, `single-axis-cross`, `both`.
    pub fn name(self) -> &'static str {
        match self {
            RateMode::SingleAxis => "single-axis",
            RateMode::SingleAxisCross => "single-axis-cross",
            RateMode::Both => "both",
        }
    }

    /// The evaluation's name of the mode: `both-at-once` for [`RateMode::Both`].
    pub fn long_name(self) -> &'static str {
        match self {
            RateMode::Both => "both-at-once",
            m => m.name(),
        }
    }

    /// Whether one rate acts at a time.
    pub fn is_single(self) -> bool {
        !matches!(self, RateMode::Both)
    }
}

impl fmt::Display for RateMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Serde of a [`RateMode`] by its [`RateMode::long_name`] (the evaluation's files);
/// either name reads back.
pub mod long {
    use super::RateMode;
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes `m` as its long name.
    pub fn serialize<S: Serializer>(m: &RateMode, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(m.long_name())
    }

    /// Reads a rate mode by its long or its short name.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<RateMode, D::Error> {
        RateMode::deserialize(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Eval {
        #[serde(with = "long")]
        mode: RateMode,
    }

    #[test]
    fn the_names_in_files_are_kept() {
        let j = |m: RateMode| serde_json::to_string(&m).unwrap();
        assert_eq!(j(RateMode::SingleAxis), "\"single-axis\"");
        assert_eq!(j(RateMode::SingleAxisCross), "\"single-axis-cross\"");
        assert_eq!(j(RateMode::Both), "\"both\"");
        let e = Eval {
            mode: RateMode::Both,
        };
        let t = serde_json::to_string(&e).unwrap();
        assert_eq!(t, r#"{"mode":"both-at-once"}"#);
        assert_eq!(serde_json::from_str::<Eval>(&t).unwrap(), e);
        let b: RateMode = serde_json::from_str("\"both-at-once\"").unwrap();
        assert_eq!(b, RateMode::Both);
        assert!(serde_json::from_str::<RateMode>("\"x\"").is_err());
        assert_eq!(RateMode::SingleAxis.long_name(), "single-axis");
        assert!(RateMode::SingleAxisCross.is_single() && !RateMode::Both.is_single());
    }
}
