//! Campaign settings: the table rates, the axes, the method and its parameters.
//! (De)serializable from RON (`assets/campaign.ron`); every field is optional and a
//! missing one takes its default.
use crate::error::RatetableError;
use crate::lab::LabErrors;
use crate::raw::Axis;
use crate::sim::ClosedLoopSettings;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How each steady state of the rate-table test is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Method {
    /// The sensor-mode steady state of gyrowheel-dynamics (model.md §6) with the
    /// unit's true parameters: an ideal rebalance loop that holds the tilt exactly.
    #[default]
    Steady,
    /// The closed-loop time-domain simulation of this crate ([`crate::sim`]): the
    /// nonlinear plant, the spin and rebalance loops, sensors, a rate table.
    ClosedLoop,
}

impl Method {
    /// The name used on the command line and in provenance (`steady`, `closed-loop`).
    pub fn name(&self) -> &'static str {
        match self {
            Method::Steady => "steady",
            Method::ClosedLoop => "closed-loop",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "steady" => Ok(Method::Steady),
            "closed-loop" | "closed_loop" | "closedloop" => Ok(Method::ClosedLoop),
            other => Err(format!(
                "unknown method `{other}` (expected `steady` or `closed-loop`)"
            )),
        }
    }
}

/// The table rates ω_0 … ω_n of Eq. (19), rad/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TableRates {
    /// `count` rates evenly spaced from −`max` to +`max` (model.md §7: 11 in ±0.05 rad/s).
    Even {
        /// Number of rates (at least 2).
        count: usize,
        /// The largest rate, rad/s.
        max: f64,
    },
    /// An explicit list, in the order the table runs them.
    List(Vec<f64>),
}

impl Default for TableRates {
    fn default() -> Self {
        TableRates::Even {
            count: 11,
            max: 0.05,
        }
    }
}

impl TableRates {
    /// The rates, rad/s. `Even` puts the k-th rate at −max + 2·max·k/(count−1),
    /// with the middle one exactly 0 when `count` is odd.
    pub fn values(&self) -> Vec<f64> {
        match self {
            TableRates::Even { count, max } => {
                let n = *count;
                if n == 1 {
                    return vec![0.0];
                }
                (0..n)
                    .map(|k| {
                        // Symmetric construction: exact negatives, exact 0 in the middle.
                        let j = 2 * k as i64 - (n as i64 - 1);
                        *max * j as f64 / (n as f64 - 1.0)
                    })
                    .collect()
            }
            TableRates::List(v) => v.clone(),
        }
    }
}

/// Upper bound of the number of table rates (`rates.count`, or a `rates` list).
pub const MAX_TABLE_RATES: usize = 1001;
/// Upper bound of `steady_points` (the quadrature is converged to round-off at 64).
pub const MAX_STEADY_POINTS: usize = 1 << 16;
/// Upper bound of `closed_loop.steps_per_period`.
pub const MAX_STEPS_PER_PERIOD: usize = 1 << 14;
/// Upper bound of each period count of `closed_loop` (settle, ramp, rate settle, average).
pub const MAX_PERIODS: usize = 100_000;
/// Upper bound of the integration steps of one test: (settle + ramp + rate settle +
/// average periods) × steps per period.
pub const MAX_STEPS_PER_TEST: usize = 100_000_000;

/// Everything a campaign needs besides the unit and the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CampaignSettings {
    /// Steady-state method (default: [`Method::Steady`]).
    pub method: Method,
    /// Table rates (default: 11 in ±0.05 rad/s).
    pub rates: TableRates,
    /// Table axes to run at each condition (default: x, y; both are needed by Eq. 20).
    pub axes: Vec<Axis>,
    /// Quadrature points per spin period of the steady method (model.md §6).
    pub steady_points: usize,
    /// Master seed of the sensor noise (closed loop with noisy sensors only).
    pub seed: u64,
    /// Settings of the closed-loop method.
    pub closed_loop: ClosedLoopSettings,
    /// Laboratory errors ([`crate::lab`]): off by default, and then left out of the
    /// settings' RON text, so that an ideal campaign's provenance is unchanged.
    #[serde(skip_serializing_if = "LabErrors::is_default")]
    pub lab: LabErrors,
}

impl Default for CampaignSettings {
    fn default() -> Self {
        CampaignSettings {
            method: Method::Steady,
            rates: TableRates::default(),
            axes: vec![Axis::X, Axis::Y],
            steady_points: gyrowheel_dynamics::steady::DEFAULT_POINTS,
            seed: 2017,
            closed_loop: ClosedLoopSettings::default(),
            lab: LabErrors::default(),
        }
    }
}

fn bad(field: &str, message: impl Into<String>) -> RatetableError {
    RatetableError::Settings {
        field: field.to_string(),
        message: message.into(),
    }
}

impl CampaignSettings {
    /// Every count and size against its upper bound, before anything is allocated
    /// from them.
    pub fn check_sizes(&self) -> Result<(), RatetableError> {
        let limit = |field: &str, v: usize, max: usize| {
            if v > max {
                Err(bad(field, format!("{v} is above the limit of {max}")))
            } else {
                Ok(())
            }
        };
        match &self.rates {
            TableRates::Even { count, .. } => limit("rates.count", *count, MAX_TABLE_RATES)?,
            TableRates::List(v) => limit("rates", v.len(), MAX_TABLE_RATES)?,
        }
        limit("axes", self.axes.len(), 3)?;
        limit("steady_points", self.steady_points, MAX_STEADY_POINTS)?;
        let c = &self.closed_loop;
        limit(
            "closed_loop.steps_per_period",
            c.steps_per_period,
            MAX_STEPS_PER_PERIOD,
        )?;
        let periods = [
            ("closed_loop.settle_periods", c.settle_periods),
            ("closed_loop.ramp_periods", c.ramp_periods),
            ("closed_loop.rate_settle_periods", c.rate_settle_periods),
            ("closed_loop.average_periods", c.average_periods),
        ];
        for (f, v) in periods {
            limit(f, v, MAX_PERIODS)?;
        }
        let total: usize = periods.iter().map(|(_, v)| v).sum::<usize>() * c.steps_per_period;
        if total > MAX_STEPS_PER_TEST {
            return Err(bad(
                "closed_loop.steps_per_period",
                format!(
                    "(settle + ramp + rate_settle + average periods) × steps_per_period = {total} steps per test is above the limit of {MAX_STEPS_PER_TEST}"
                ),
            ));
        }
        Ok(())
    }

    /// Parses RON text; `path` names the source in errors. The result is validated.
    pub fn from_ron(path: &Path, text: &str) -> Result<Self, RatetableError> {
        let s: CampaignSettings =
            gyrowheel_io::text::from_ron(text).map_err(|e| RatetableError::SettingsSyntax {
                path: path.to_path_buf(),
                line: e.line,
                column: e.column,
                message: e.message,
            })?;
        s.check().map_err(|e| match e {
            RatetableError::Settings { field, message } => RatetableError::SettingsValue {
                path: path.to_path_buf(),
                field,
                message,
            },
            other => other,
        })?;
        Ok(s)
    }

    /// Loads and validates a RON settings file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, RatetableError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| {
            RatetableError::Io(gyrowheel_io::IoError::Read {
                path: path.to_path_buf(),
                source,
            })
        })?;
        let text =
            gyrowheel_io::text::decode(&bytes).map_err(|e| RatetableError::SettingsSyntax {
                path: path.to_path_buf(),
                line: e.line,
                column: e.column,
                message: e.to_string(),
            })?;
        Self::from_ron(path, text)
    }

    /// The settings as pretty RON.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .expect("settings serialize")
    }

    /// Checks the values: at least two distinct finite rates, both x and y axes,
    /// positive quadrature, and sane closed-loop settings.
    pub fn check(&self) -> Result<(), RatetableError> {
        self.check_sizes()?;
        let rates = self.rates.values();
        if let TableRates::Even { count, max } = self.rates {
            if count < 2 {
                return Err(bad(
                    "rates.count",
                    "at least two table rates are needed for the fit of Eq. (20)",
                ));
            }
            if !max.is_finite() || max <= 0.0 {
                return Err(bad("rates.max", "must be a positive finite rate (rad/s)"));
            }
            if max > gyrowheel_io::INPUT_MAX {
                return Err(bad(
                    "rates.max",
                    format!(
                        "{} is too large: above 1e150, beyond any physical rate",
                        gyrowheel_io::fmt_short(max)
                    ),
                ));
            }
        }
        if let Some(r) = rates.iter().find(|r| !r.is_finite()) {
            return Err(bad("rates", format!("{r} is not a finite rate")));
        }
        if let Some(r) = rates.iter().find(|r| r.abs() > gyrowheel_io::INPUT_MAX) {
            return Err(bad(
                "rates",
                format!(
                    "{} is too large: above 1e150, beyond any physical rate",
                    gyrowheel_io::fmt_short(*r)
                ),
            ));
        }
        let mut distinct = rates.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        if distinct.len() < 2 {
            return Err(bad(
                "rates",
                "at least two distinct table rates are needed for the fit of Eq. (20)",
            ));
        }
        if rates.iter().any(|r| r.abs() > 10.0) {
            return Err(bad(
                "rates",
                "a table rate above 10 rad/s: are the rates in degrees by mistake?",
            ));
        }
        for a in [Axis::X, Axis::Y] {
            if !self.axes.contains(&a) {
                return Err(bad(
                    "axes",
                    format!(
                        "axis `{}` is required (Eq. 20 needs both x and y)",
                        a.name()
                    ),
                ));
            }
        }
        for (i, a) in self.axes.iter().enumerate() {
            if self.axes[..i].contains(a) {
                return Err(bad("axes", format!("axis `{}` given twice", a.name())));
            }
        }
        if self.steady_points < 4 {
            return Err(bad("steady_points", "must be at least 4"));
        }
        self.lab.check()?;
        if (!self.lab.is_off() || self.lab.has_procedure()) && self.method != Method::Steady {
            return Err(bad(
                "lab",
                "laboratory errors are simulated with the steady method only (the closed loop has its own sensor models)",
            ));
        }
        self.closed_loop.check()
    }
}

#[cfg(test)]
mod bounds_tests {
    use super::*;

    fn err(text: &str) -> String {
        CampaignSettings::from_ron(Path::new("c.ron"), text)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn every_count_has_an_upper_bound_named_with_its_limit() {
        let cases = [
            (
                "(rates: Even(count: 1000000000000000000, max: 0.05))",
                "rates.count",
                "1001",
            ),
            ("(steady_points: 100000000000)", "steady_points", "65536"),
            (
                "(closed_loop: (steps_per_period: 10000000))",
                "closed_loop.steps_per_period",
                "16384",
            ),
            (
                "(closed_loop: (settle_periods: 10000000))",
                "closed_loop.settle_periods",
                "100000",
            ),
            (
                "(closed_loop: (average_periods: 100000, settle_periods: 100000))",
                "steps per test",
                "100000000",
            ),
            ("(axes: [X, Y, X, Y, X])", "axes", "3"),
        ];
        for (text, field, limit) in cases {
            let e = err(text);
            assert!(e.starts_with("c.ron: campaign settings: "), "{e}");
            assert!(e.contains(field) && e.contains(limit), "{text}: {e}");
        }
        let list = format!("(rates: List([{}]))", vec!["0.01"; 2000].join(","));
        assert!(err(&list).contains("limit of 1001"));
    }

    #[test]
    fn a_byte_order_mark_is_accepted_and_a_fraction_for_an_integer_is_named() {
        let s =
            CampaignSettings::from_ron(Path::new("c.ron"), "\u{feff}(steady_points: 32)").unwrap();
        assert_eq!(s.steady_points, 32);
        let e = err("(steady_points: 4.5)");
        assert!(
            e.contains("c.ron:1:") && e.contains("expected an integer") && e.contains("4.5"),
            "{e}"
        );
    }
}
