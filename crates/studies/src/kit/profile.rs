//! Table profiles shared by the studies run in time (the dynamic and coupled-loop
//! studies).
use serde::{Deserialize, Serialize};

/// The slew: rest, constant ω̇ up to the rate, coast, stop, about both axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
///
/// ```
/// use gyrowheel_studies::kit::profile::SlewSettings;
/// // Missing fields take their defaults; an unknown field is refused.
/// let s: SlewSettings = serde_json::from_str(r#"{"rest": 1.0}"#).unwrap();
/// assert_eq!(s, SlewSettings { rest: 1.0, ..SlewSettings::default() });
/// assert!(serde_json::from_str::<SlewSettings>(r#"{"rset": 1.0}"#).is_err());
/// ```
pub struct SlewSettings {
    /// At rest before the slew starts, s.
    pub rest: f64,
    /// (ω̇_x, ω̇_y), rad/s².
    pub acceleration: (f64, f64),
    /// Duration of the constant-ω̇ phase, s (the rate reached is ω̇ × this).
    pub accelerate: f64,
    /// Duration at the constant rate before the stop, s.
    pub coast: f64,
    /// At rest after the stop, s.
    pub after: f64,
}

impl Default for SlewSettings {
    fn default() -> Self {
        SlewSettings {
            rest: 0.5,
            acceleration: (0.008, -0.006),
            accelerate: 4.0,
            coast: 2.0,
            after: 1.0,
        }
    }
}
