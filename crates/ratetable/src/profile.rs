//! Time-varying rate-table motions about two axes at once, and the sensor streams a
//! run records ([`crate::sim::Simulation::run_table_profile`]).
//!
//! The case turns with the table: ω_c(t) = (ω_x(t), ω_y(t), 0) in F_c, ω̇_c its
//! derivative, both given in closed form so that RK4 sees the exact motion at every
//! stage. A step of the rate is a linear ramp over a short rise time (a true step
//! would be an impulsive case acceleration). Times are seconds from the start of the
//! profile; rates rad/s; accelerations rad/s².
use gyrowheel_dynamics::CaseMotion;
use nalgebra::Vector3;

/// A table motion about x_c and y_c.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum TableProfile {
    /// Piecewise-constant rates: `rates[k]` (ω_x, ω_y) from `times[k]` on (`times`
    /// increasing, the first ≥ 0; before it the rate is zero), each change a linear
    /// ramp over `rise` seconds (> 0) starting at `times[k]`.
    Steps {
        /// When each rate starts, s.
        times: Vec<f64>,
        /// The rates (ω_x, ω_y), rad/s.
        rates: Vec<(f64, f64)>,
        /// The ramp time of each change, s.
        rise: f64,
    },
    /// ω_i(t) = a_i sin(2π f t + p_i) for i = x, y: amplitude (rad/s), frequency (Hz),
    /// phase (rad).
    Sine {
        /// Amplitudes (a_x, a_y), rad/s.
        amplitude: (f64, f64),
        /// Frequency f, Hz.
        frequency: f64,
        /// Phases (p_x, p_y), rad.
        phase: (f64, f64),
    },
    /// A slew: at rest for `rest` s, then constant angular acceleration (ω̇_x, ω̇_y) =
    /// `acceleration` for `accelerate` s up to the rate, `coast` s at that rate, then
    /// the opposite acceleration for `accelerate` s to a stop, at rest afterwards.
    Slew {
        /// Time at rest before the slew, s.
        rest: f64,
        /// Angular acceleration (ω̇_x, ω̇_y), rad/s².
        acceleration: (f64, f64),
        /// Time of each acceleration phase, s.
        accelerate: f64,
        /// Time at the top rate, s.
        coast: f64,
    },
}

/// What the sensors read at one step point of a profile run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSample {
    /// Time from the start of the profile, s.
    pub t: f64,
    /// Table rate (ω_x, ω_y), rad/s (the profile's own values).
    pub table_rate: (f64, f64),
    /// Its time derivative (ω̇_x, ω̇_y), rad/s².
    pub table_acceleration: (f64, f64),
    /// Tilt pick-offs (φx, φy) as read (noise and quantization of the sensor model), rad.
    pub tilt: (f64, f64),
    /// Tilt-rate signal as read (or the filtered derivative of the pick-off when the
    /// loop uses one), rad/s.
    pub tilt_rate: (f64, f64),
    /// Spin angle θz as read, rad.
    pub spin_angle: f64,
    /// Spin rate θ̇z as read, rad/s.
    pub spin_rate: f64,
    /// Coil current i_x as read by the current sensor, A.
    pub i_x: f64,
    /// Coil current i_y as read, A.
    pub i_y: f64,
    /// True tilt error φ_c − φ (not a sensor; for diagnostics), rad.
    pub tilt_error: (f64, f64),
}

fn check(name: &str, v: f64, positive: bool) -> Result<(), String> {
    if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
        let what = if positive { "positive" } else { "non-negative" };
        return Err(format!(
            "table profile `{name}` = {v}: must be finite and {what}"
        ));
    }
    Ok(())
}

fn finite(name: &str, v: (f64, f64)) -> Result<(), String> {
    if !(v.0.is_finite() && v.1.is_finite()) {
        return Err(format!("table profile `{name}` = {v:?}: must be finite"));
    }
    Ok(())
}

impl TableProfile {
    /// Checks the values (finite; durations non-negative, rise and frequency
    /// positive; step times increasing, one rate per time).
    pub fn check(&self) -> Result<(), String> {
        match self {
            TableProfile::Steps { times, rates, rise } => {
                check("rise", *rise, true)?;
                if times.len() != rates.len() {
                    return Err(format!(
                        "table profile: {} step times but {} rates",
                        times.len(),
                        rates.len()
                    ));
                }
                for (k, &t) in times.iter().enumerate() {
                    check("times", t, false)?;
                    if k > 0 && t < times[k - 1] + rise {
                        return Err(format!(
                            "table profile `times`[{k}] = {t}: must follow the previous step by at least the rise time"
                        ));
                    }
                }
                for r in rates {
                    finite("rates", *r)?;
                }
            }
            TableProfile::Sine {
                amplitude,
                frequency,
                phase,
            } => {
                finite("amplitude", *amplitude)?;
                finite("phase", *phase)?;
                check("frequency", *frequency, true)?;
            }
            TableProfile::Slew {
                rest,
                acceleration,
                accelerate,
                coast,
            } => {
                check("rest", *rest, false)?;
                check("accelerate", *accelerate, false)?;
                check("coast", *coast, false)?;
                finite("acceleration", *acceleration)?;
            }
        }
        Ok(())
    }

    /// The case motion at time `t` (s from the start of the profile).
    pub fn motion(&self, t: f64) -> CaseMotion {
        let ((wx, wy), (ax, ay)) = match self {
            TableProfile::Steps { times, rates, rise } => {
                let mut w = (0.0, 0.0);
                let mut a = (0.0, 0.0);
                for (k, &tk) in times.iter().enumerate() {
                    if t < tk {
                        break;
                    }
                    let from = if k == 0 { (0.0, 0.0) } else { rates[k - 1] };
                    let to = rates[k];
                    if t < tk + rise {
                        let x = (t - tk) / rise;
                        w = (from.0 + (to.0 - from.0) * x, from.1 + (to.1 - from.1) * x);
                        a = ((to.0 - from.0) / rise, (to.1 - from.1) / rise);
                    } else {
                        w = to;
                        a = (0.0, 0.0);
                    }
                }
                (w, a)
            }
            TableProfile::Sine {
                amplitude,
                frequency,
                phase,
            } => {
                let om = std::f64::consts::TAU * frequency;
                let (sx, cx) = (om * t + phase.0).sin_cos();
                let (sy, cy) = (om * t + phase.1).sin_cos();
                (
                    (amplitude.0 * sx, amplitude.1 * sy),
                    (amplitude.0 * om * cx, amplitude.1 * om * cy),
                )
            }
            TableProfile::Slew {
                rest,
                acceleration: (ax, ay),
                accelerate,
                coast,
            } => {
                let t1 = *rest;
                let t2 = t1 + accelerate;
                let t3 = t2 + coast;
                let t4 = t3 + accelerate;
                if t < t1 || t >= t4 {
                    ((0.0, 0.0), (0.0, 0.0))
                } else if t < t2 {
                    let d = t - t1;
                    ((ax * d, ay * d), (*ax, *ay))
                } else if t < t3 {
                    ((ax * accelerate, ay * accelerate), (0.0, 0.0))
                } else {
                    let d = t4 - t;
                    ((ax * d, ay * d), (-ax, -ay))
                }
            }
        };
        CaseMotion {
            omega: Vector3::new(wx, wy, 0.0),
            omega_dot: Vector3::new(ax, ay, 0.0),
        }
    }
}
