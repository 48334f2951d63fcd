//! The GyroWheel as a gyro across its operating envelope: the time-domain study of
//! [`crate::dynamic`] (sine tests, steps, a slew through the closed loop, the
//! estimators online behind causal filters) repeated at several operating conditions
//! (tilt φ, its direction λ, spin rate ωs), one row per (condition, channel).
//!
//! What to expect, independently of the simulation: the spin-period moving average
//! MA(T), T = 2π/ωs, has the DC group delay (T − h)/2 and its −3 dB point at
//! ≈ 0.443/T (sinc² = 1/2), so both scale with 1/ωs: from 133.52 to 180.64 rad/s the
//! bandwidth should grow by the ratio of the spin rates (1.35×) and the delay shrink by
//! it, less the loop's own share (its peaking near 3–5 Hz and ~1 ms of delay,
//! docs/gyro.md). Each row carries the filter's own delay beside the measured one, and
//! the table can be read against that ratio.
use super::{labelled, run_with, GyroSettings};
use crate::error::{ensure_setting, Result};
use crate::kit::progress::{Progress, Silent};
use crate::kit::study::{Checked, Estimators};
use gyrowheel_dynamics::Unit;
use serde::{Deserialize, Serialize};

/// One operating condition: tilt and its direction in degrees (as a user writes them),
/// spin rate in rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatingPoint {
    /// Tilt φ, degrees.
    pub tilt_deg: f64,
    /// Tilt direction λ, degrees.
    pub lambda_deg: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
}

/// Settings of the envelope study (`assets/gyro-envelope.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvelopeSettings {
    /// The operating conditions, each run through the whole gyro study.
    pub conditions: Vec<OperatingPoint>,
}

impl Default for EnvelopeSettings {
    fn default() -> Self {
        let p = |tilt_deg, omega_s| OperatingPoint {
            tilt_deg,
            lambda_deg: 30.0,
            omega_s,
        };
        EnvelopeSettings {
            conditions: vec![
                p(0.5, 133.52),
                p(0.5, 157.08),
                p(0.5, 180.64),
                p(2.0, 133.52),
                p(2.0, 157.08),
                p(2.0, 180.64),
                p(4.0, 133.52),
                p(4.0, 157.08),
                p(4.0, 180.64),
            ],
        }
    }
}

impl EnvelopeSettings {
    /// Checks the values once (errors name the parameter): the settings
    /// [`GyroEnvelope`] runs on. Each condition is checked against the unit's envelope
    /// when the study runs ([`EnvelopeSettings::check_against`]).
    pub fn check(self) -> Result<Checked<Self>> {
        ensure_setting!(
            !self.conditions.is_empty() && self.conditions.len() <= 64,
            "conditions",
            "gyro envelope: `conditions`: between 1 and 64"
        );
        Ok(Checked::new(self))
    }

    /// Checks the conditions against `unit`'s envelope (errors name the parameter).
    pub fn check_against(&self, unit: &Unit) -> Result<()> {
        let env = &unit.envelope;
        for (k, c) in self.conditions.iter().enumerate() {
            ensure_setting!(
                c.tilt_deg.is_finite()
                    && c.tilt_deg >= 0.0
                    && c.tilt_deg <= env.tilt_max_deg * (1.0 + 1e-12),
                format!("conditions[{k}].tilt_deg"),
                "gyro envelope: conditions[{k}].tilt_deg = {}: must be in [0, {}]° (the unit's envelope)",
                c.tilt_deg,
                env.tilt_max_deg
            );
            ensure_setting!(
                c.lambda_deg.is_finite(),
                format!("conditions[{k}].lambda_deg"),
                "gyro envelope: conditions[{k}].lambda_deg must be finite"
            );
            ensure_setting!(
                c.omega_s.is_finite()
                    && c.omega_s >= env.spin_min * (1.0 - 1e-12)
                    && c.omega_s <= env.spin_max * (1.0 + 1e-12),
                format!("conditions[{k}].omega_s"),
                "gyro envelope: conditions[{k}].omega_s = {}: must be in [{}, {}] rad/s (the unit's envelope)",
                c.omega_s,
                env.spin_min,
                env.spin_max
            );
        }
        Ok(())
    }
}

/// One (condition, estimator, filter) row.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EnvelopeRow {
    /// The operating condition.
    pub condition: OperatingPoint,
    /// Spin period T = 2π/ωs, s.
    pub spin_period: f64,
    /// The estimator's name.
    pub estimator: String,
    /// The filter's name.
    pub filter: String,
    /// −3 dB bandwidth (relative to the gain at the lowest test frequency, refined),
    /// the lower of the two axes.
    pub bandwidth: super::Bandwidth,
    /// Group delay at DC of the axis with the larger |τ₀|, s.
    pub group_delay: f64,
    /// The filter's own exact DC group delay, s.
    pub filter_delay: f64,
    /// Step response, the worse of the two axes: 10–90 % rise, s; settling to 2 %, s
    /// (NaN: not within 2 %); overshoot, %.
    pub rise: f64,
    /// Settling time to within 2 % of the final value, s (NaN: never within 2 %).
    pub settling: f64,
    /// Largest overshoot past the final value, % of the step.
    pub overshoot: f64,
    /// Slew: the worse axis' steady lag, rad/s, and its prediction from the measured
    /// delay and cross-axis coefficient.
    pub slew_lag: f64,
    /// The lag predicted from the measured delay and cross-axis coefficient, rad/s.
    pub slew_lag_predicted: f64,
}

/// The study's outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Envelope {
    /// The unit's name.
    pub unit: String,
    /// The gyro study repeated, as read (its own condition is replaced by each row's).
    pub base: GyroSettings,
    /// One row per condition × estimator × filter.
    pub rows: Vec<EnvelopeRow>,
}

/// What the envelope study reads: the unit, the gyro study it repeats (its condition
/// replaced by each of the settings'), and the estimators run beside Eq. (18) with
/// the exact coefficients at each condition (the first set of the paper's networks and
/// the coupled estimator, when given, calibrated once for the unit).
pub struct Inputs<'a> {
    /// The unit simulated.
    pub unit: &'a Unit,
    /// The gyro study repeated at each condition, checked.
    pub base: &'a Checked<GyroSettings>,
    /// The estimators run beside Eq. (18): the paper's networks and the coupled one, when given.
    pub estimators: Estimators<'a>,
}

/// The dynamic study across the operating envelope ([`crate::kit::study::Study`]):
/// [`EnvelopeSettings`] and [`Inputs`] in, [`Envelope`] out; `progress` counts the
/// conditions.
///
/// Settings are checked once, before anything runs, and against the unit's envelope
/// (each condition is a whole dynamic study: `cargo xtask gyro --envelope`):
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::gyro_envelope::{EnvelopeSettings, GyroEnvelope};
/// use gyrowheel_studies::kit::study::Study;
///
/// let d = EnvelopeSettings::default();
/// assert!(GyroEnvelope::check(d.clone()).is_ok());
/// let e = GyroEnvelope::check(EnvelopeSettings { conditions: vec![], ..d.clone() }).unwrap_err();
/// assert_eq!(e.setting_field(), Some("conditions"));
/// let mut far = d;
/// far.conditions[0].omega_s = 100.0;
/// let e = far.check_against(&Unit::design()).unwrap_err();
/// assert_eq!(e.setting_field(), Some("conditions[0].omega_s"));
/// ```
pub struct GyroEnvelope;

impl crate::kit::study::Study for GyroEnvelope {
    type Settings = EnvelopeSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = Envelope;

    fn check(settings: EnvelopeSettings) -> Result<Checked<EnvelopeSettings>> {
        settings.check()
    }

    fn run(
        s: &Checked<EnvelopeSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<Envelope> {
        envelope(s, inputs.base, inputs.unit, &inputs.estimators, progress)
    }
}

fn envelope(
    s: &EnvelopeSettings,
    base: &GyroSettings,
    unit: &Unit,
    estimators: &Estimators<'_>,
    progress: &dyn Progress,
) -> Result<Envelope> {
    s.check_against(unit)?;
    progress.start("gyro envelope", s.conditions.len() as u64);
    let mut rows = Vec::new();
    for c in &s.conditions {
        // The base at this condition: new values, checked.
        let g = GyroSettings {
            tilt: c.tilt_deg.to_radians(),
            lambda: c.lambda_deg.to_radians(),
            omega_s: c.omega_s,
            ..base.clone()
        }
        .check()?;
        let ests = labelled(&g, unit, estimators)?;
        let st = run_with(&g, unit, &ests, &Silent)?;
        for ch in &st.channels {
            let w = &ch.worse;
            rows.push(EnvelopeRow {
                condition: *c,
                spin_period: st.spin_period,
                estimator: ch.channel.estimator.clone(),
                filter: ch.channel.filter_name.clone(),
                bandwidth: w.bandwidth,
                group_delay: w.group_delay,
                filter_delay: ch.filter_delay,
                rise: w.rise,
                settling: w.settling,
                overshoot: w.overshoot,
                slew_lag: w.slew_lag,
                slew_lag_predicted: w.slew_lag_predicted,
            });
        }
        progress.inc(1);
    }
    progress.finish();
    Ok(Envelope {
        unit: unit.name.clone(),
        base: base.clone(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conditions_outside_the_envelope_are_refused_with_their_index() {
        let unit = Unit::design();
        let mut s = EnvelopeSettings::default();
        assert!(s.check_against(&unit).is_ok());
        s.conditions[3].omega_s = 100.0;
        let e = s.check_against(&unit).unwrap_err().to_string();
        assert!(e.contains("conditions[3].omega_s"), "{e}");
        s.conditions[3].omega_s = 157.08;
        s.conditions[1].tilt_deg = 9.0;
        let e = s.check_against(&unit).unwrap_err().to_string();
        assert!(e.contains("conditions[1].tilt_deg"), "{e}");
        s.conditions.clear();
        assert!(s.check().is_err());
    }
}
