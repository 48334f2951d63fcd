//! Checks shared by the studies' settings.
use crate::error::Result;

/// Checks a sensor model's values (each finite and non-negative); errors name
/// `{prefix}: sensors.<field>`.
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
