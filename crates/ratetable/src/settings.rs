//! Campaign settings: the table rates, the axes, the method and its parameters.
//! (De)serializable from RON (`assets/campaign.ron`); every field is optional and a
//! missing one takes its default.
use crate::error::RatetableError;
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
    Even { count: usize, max: f64 },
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
    /// Parses RON text; `path` names the source in errors. The result is validated.
    pub fn from_ron(path: &Path, text: &str) -> Result<Self, RatetableError> {
        let s: CampaignSettings =
            ron::from_str(text).map_err(|e| RatetableError::SettingsSyntax {
                path: path.to_path_buf(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })?;
        s.validate()?;
        Ok(s)
    }

    /// Loads and validates a RON settings file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, RatetableError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| {
            RatetableError::Io(gyrowheel_io::IoError::Read {
                path: path.to_path_buf(),
                source,
            })
        })?;
        Self::from_ron(path, &text)
    }

    /// The settings as pretty RON.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .expect("settings serialize")
    }

    /// Checks the values: at least two distinct finite rates, both x and y axes,
    /// positive quadrature, and sane closed-loop settings.
    pub fn validate(&self) -> Result<(), RatetableError> {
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
        }
        if let Some(r) = rates.iter().find(|r| !r.is_finite()) {
            return Err(bad("rates", format!("{r} is not a finite rate")));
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
        self.closed_loop.validate()
    }
}
