//! Checks shared by the studies' settings.
use crate::error::Result;

/// Checks a sensor model's values (each finite and non-negative); errors name
/// `{prefix}: sensors.<field>`.
///
/// ```
/// use gyrowheel_studies::kit::check::{check_n_eval, check_rate_max, check_sensors};
/// use gyrowheel_studies::kit::telemetry::preset;
///
/// assert!(check_sensors("noise", &preset()).is_ok());
/// let mut s = preset();
/// s.current_noise = -1.0;
/// let e = check_sensors("noise", &s).unwrap_err().to_string();
/// assert!(e.contains("sensors.current_noise"), "{e}");
/// assert!(check_n_eval(1).is_ok() && check_n_eval(0).is_err());
/// assert!(check_rate_max(0.05).is_ok());
/// assert!(check_rate_max(3.0).is_err(), "degrees by mistake");
/// ```
pub fn check_sensors(prefix: &str, s: &gyrowheel_ratetable::sim::SensorModel) -> Result<()> {
    for (name, v) in [
        ("tilt_noise", s.tilt_noise),
        ("tilt_resolution", s.tilt_resolution),
        ("tilt_rate_noise", s.tilt_rate_noise),
        ("spin_rate_noise", s.spin_rate_noise),
        ("spin_angle_resolution", s.spin_angle_resolution),
        ("current_noise", s.current_noise),
        ("current_resolution", s.current_resolution),
    ] {
        crate::error::ensure_setting!(
            v.is_finite() && v >= 0.0,
            format!("sensors.{name}"),
            "{prefix}: `sensors.{name}` = {v}: must be a non-negative number"
        );
    }
    Ok(())
}

/// Checks the number of evaluation conditions a study draws: at least 1 and at most
/// [`crate::MAX_CONDITIONS`]; errors name `n_eval`.
pub fn check_n_eval(n_eval: usize) -> Result<()> {
    crate::error::ensure_setting!(n_eval >= 1, "n_eval", "`n_eval` must be at least 1");
    crate::error::ensure_setting!(
        n_eval <= crate::MAX_CONDITIONS,
        "n_eval",
        "`n_eval` = {}: at most {}",
        n_eval,
        crate::MAX_CONDITIONS
    );
    Ok(())
}

/// Checks the largest spacecraft rate a study applies: in (0, 1] rad/s; errors name
/// `rate_max`.
pub fn check_rate_max(rate_max: f64) -> Result<()> {
    crate::error::ensure_setting!(
        rate_max.is_finite() && rate_max > 0.0 && rate_max <= 1.0,
        "rate_max",
        "`rate_max` = {}: must be in (0, 1] rad/s (degrees by mistake?)",
        rate_max
    );
    Ok(())
}
