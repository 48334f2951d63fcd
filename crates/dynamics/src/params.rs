//! Parameters of a GyroWheel: design values (the paper's Table 1 plus model.md §5)
//! and *units*, whose true values are `design × (1 + deviation)`.
//!
//! A unit file (RON) looks like `assets/units/design.ron`:
//!
//! ```ron
//! (
//!     name: "design",
//!     design: (i_rt: 3.458e-3, i_rs: 6.402e-3, i_gt: 1.276e-5, i_gs: 1.805e-5,
//!              i_mt: 1.0e-5, i_mz: 2.0e-5, k_x: 0.092, k_y: 0.092, c_g: 3.1e-8,
//!              k_c0: 0.05, kappa: 20.0),
//!     deviation: (),                      // fractions; any field may be given, others 0
//!     envelope: (tilt_max_deg: 4.0, spin_min: 133.52, spin_max: 180.64),
//! )
//! ```
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Physical parameters, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Rotor transverse inertia I_rt, kg·m² (Table 1).
    pub i_rt: f64,
    /// Rotor spin inertia I_rs, kg·m² (Table 1).
    pub i_rs: f64,
    /// Gimbal transverse inertia I_gt, kg·m² (Table 1).
    pub i_gt: f64,
    /// Gimbal spin inertia I_gs, kg·m² (Table 1).
    pub i_gs: f64,
    /// Motor-shaft transverse inertia I_mt, kg·m² (model.md §5; does not enter the motion).
    pub i_mt: f64,
    /// Motor-shaft spin inertia I_mz, kg·m² (model.md §5).
    pub i_mz: f64,
    /// Flexure stiffness about x_m, K_x, N·m/rad (Table 1).
    pub k_x: f64,
    /// Flexure stiffness about y_g, K_y, N·m/rad (Table 1).
    pub k_y: f64,
    /// Flexure damping C_g, N·m/(rad/s) (Table 1).
    pub c_g: f64,
    /// Coil constant at zero tilt k_c0, N·m/A (model.md §3).
    pub k_c0: f64,
    /// Coil-constant loss with tilt κ, rad⁻²: k_c(φ) = k_c0 (1 − κ φ²) (model.md §3).
    pub kappa: f64,
}

impl Params {
    /// The design values of model.md §5 (Table 1 and the values the project adds).
    pub const DESIGN: Params = Params {
        i_rt: 3.458e-3,
        i_rs: 6.402e-3,
        i_gt: 1.276e-5,
        i_gs: 1.805e-5,
        i_mt: 1.0e-5,
        i_mz: 2.0e-5,
        k_x: 0.092,
        k_y: 0.092,
        c_g: 3.100e-8,
        k_c0: 0.05,
        kappa: 20.0,
    };

    /// Names and values, in declaration order (for messages and reports).
    pub fn fields(&self) -> [(&'static str, f64); 11] {
        [
            ("i_rt", self.i_rt),
            ("i_rs", self.i_rs),
            ("i_gt", self.i_gt),
            ("i_gs", self.i_gs),
            ("i_mt", self.i_mt),
            ("i_mz", self.i_mz),
            ("k_x", self.k_x),
            ("k_y", self.k_y),
            ("c_g", self.c_g),
            ("k_c0", self.k_c0),
            ("kappa", self.kappa),
        ]
    }

    fn from_fields(v: [f64; 11]) -> Params {
        Params {
            i_rt: v[0],
            i_rs: v[1],
            i_gt: v[2],
            i_gs: v[3],
            i_mt: v[4],
            i_mz: v[5],
            k_x: v[6],
            k_y: v[7],
            c_g: v[8],
            k_c0: v[9],
            kappa: v[10],
        }
    }

    /// Coil constant at tilt φ (model.md §3): k_c(φ) = k_c0 (1 − κ (φx² + φy²)).
    #[inline]
    pub fn coil_constant(&self, phi_x: f64, phi_y: f64) -> f64 {
        self.k_c0 * (1.0 - self.kappa * (phi_x * phi_x + phi_y * phi_y))
    }

    /// Rotor spin angular momentum h_s = (I_rs + I_gs/2) ωs (Eq. 13).
    #[inline]
    pub fn h_s(&self, omega_s: f64) -> f64 {
        (self.i_rs + 0.5 * self.i_gs) * omega_s
    }

    /// The tuned spin rate sqrt(K / (I_gt − I_gs/2)) with K = (K_x + K_y)/2, at which the
    /// de-tuned spring term K_d of Eq. (13) vanishes. `None` when I_gt ≤ I_gs/2.
    pub fn tuned_spin_rate(&self) -> Option<f64> {
        let d = self.i_gt - 0.5 * self.i_gs;
        (d > 0.0).then(|| (0.5 * (self.k_x + self.k_y) / d).sqrt())
    }

    /// Checks the values: inertias, stiffnesses and coil constant positive and finite,
    /// damping and κ finite and non-negative.
    pub fn check(&self, what: &str) -> Result<(), ParamError> {
        for (name, v) in self.fields() {
            if !v.is_finite() {
                return Err(ParamError::invalid(
                    what,
                    name,
                    v,
                    "must be a finite number",
                ));
            }
            if v.abs() > gyrowheel_io::INPUT_MAX {
                return Err(ParamError::invalid(what, name, v, TOO_LARGE));
            }
            let non_negative = matches!(name, "c_g" | "kappa");
            if non_negative && v < 0.0 {
                return Err(ParamError::invalid(what, name, v, "must not be negative"));
            }
            if !non_negative && v <= 0.0 {
                return Err(ParamError::invalid(what, name, v, "must be positive"));
            }
        }
        Ok(())
    }
}

/// Fractional deviations of a unit's true values from design (true = design × (1 + d)).
/// Fields left out of a unit file are 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Deviation {
    /// Fraction by which the rotor's transverse inertia I_rt deviates.
    pub i_rt: f64,
    /// Fraction by which the rotor's spin inertia I_rs deviates.
    pub i_rs: f64,
    /// Fraction by which the gimbal's transverse inertia I_gt deviates.
    pub i_gt: f64,
    /// Fraction by which the gimbal's spin inertia I_gs deviates.
    pub i_gs: f64,
    /// Fraction by which the motor shaft's transverse inertia I_mt deviates.
    pub i_mt: f64,
    /// Fraction by which the motor shaft's spin inertia I_mz deviates.
    pub i_mz: f64,
    /// Fraction by which the flexure stiffness K_x deviates.
    pub k_x: f64,
    /// Fraction by which the flexure stiffness K_y deviates.
    pub k_y: f64,
    /// Fraction by which the flexure damping C_g deviates.
    pub c_g: f64,
    /// Fraction by which the coil constant k_c0 deviates.
    pub k_c0: f64,
    /// Fraction by which the coil constant's tilt loss κ deviates.
    pub kappa: f64,
}

impl Deviation {
    fn as_array(&self) -> [f64; 11] {
        [
            self.i_rt, self.i_rs, self.i_gt, self.i_gs, self.i_mt, self.i_mz, self.k_x, self.k_y,
            self.c_g, self.k_c0, self.kappa,
        ]
    }

    /// A deviation with one named parameter set (names as in [`Params::fields`]).
    pub fn one(name: &str, value: f64) -> Option<Deviation> {
        let names = Params::DESIGN.fields().map(|(n, _)| n);
        let i = names.iter().position(|n| *n == name)?;
        let mut a = [0.0; 11];
        a[i] = value;
        Some(Deviation {
            i_rt: a[0],
            i_rs: a[1],
            i_gt: a[2],
            i_gs: a[3],
            i_mt: a[4],
            i_mz: a[5],
            k_x: a[6],
            k_y: a[7],
            c_g: a[8],
            k_c0: a[9],
            kappa: a[10],
        })
    }
}

/// The operating envelope (Table 1). Tilt in degrees in the file, as meant for people.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeSpec {
    /// Largest tilt φ = sqrt(φx² + φy²), degrees (Table 1: 4°).
    pub tilt_max_deg: f64,
    /// Lowest spin rate ωs, rad/s (Table 1: 133.52).
    pub spin_min: f64,
    /// Highest spin rate ωs, rad/s (Table 1: 180.64).
    pub spin_max: f64,
}

impl EnvelopeSpec {
    /// The paper's envelope (Table 1).
    pub const PAPER: EnvelopeSpec = EnvelopeSpec {
        tilt_max_deg: 4.0,
        spin_min: 133.52,
        spin_max: 180.64,
    };

    /// Largest tilt in radians.
    pub fn tilt_max(&self) -> f64 {
        self.tilt_max_deg.to_radians()
    }
}

/// A unit file: design values, the unit's deviations, and its envelope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitFile {
    /// The unit's name (used in reports and file names).
    pub name: String,
    /// The design values, what Eq. (14) and the estimators may know.
    pub design: Params,
    /// The unit's true values as fractions of design; left out: all 0 (the design
    /// unit).
    #[serde(default)]
    pub deviation: Deviation,
    /// The operating envelope the unit is run in.
    pub envelope: EnvelopeSpec,
}

/// A checked unit: true values, design values and envelope.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// The unit's name, as in its file.
    pub name: String,
    /// Design values: what the linearized Eq. (14) can know.
    pub design: Params,
    /// True values: what the plant is.
    pub truth: Params,
    /// The deviations that make `truth` from `design`.
    pub deviation: Deviation,
    /// The operating envelope the unit is run in.
    pub envelope: EnvelopeSpec,
}

/// The reason given for a finite value beyond [`gyrowheel_io::INPUT_MAX`].
const TOO_LARGE: &str =
    "too large: above 1e150, beyond any physical value (the physics would overflow)";

/// Errors of unit files and parameters.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// The unit file could not be read.
    #[error("{path}: cannot read unit file: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The unit file is not a unit's RON (or not UTF-8).
    #[error("{path}:{line}:{column}: unit file: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// Line of the error, from 1.
        line: usize,
        /// Column of the error, from 1.
        column: usize,
        /// What is wrong there.
        message: String,
    },
    /// A parameter out of its physical range (not finite, not positive, too large).
    #[error("{what}: parameter `{parameter}` = {}: {reason}", gyrowheel_io::fmt_short(*.value))]
    Invalid {
        /// Where the parameter is (the file and its section, e.g. `design`).
        what: String,
        /// The parameter's name, as in [`Params::fields`].
        parameter: String,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: String,
    },
}

impl ParamError {
    fn invalid(what: &str, parameter: &str, value: f64, reason: &str) -> Self {
        ParamError::Invalid {
            what: what.to_string(),
            parameter: parameter.to_string(),
            value,
            reason: reason.to_string(),
        }
    }
}

impl UnitFile {
    /// Checks and combines into a [`Unit`]; `what` names the source in messages.
    pub fn check(self, what: &str) -> Result<Unit, ParamError> {
        self.design.check(&format!("{what}: design"))?;
        for ((name, _), d) in Params::DESIGN
            .fields()
            .iter()
            .zip(self.deviation.as_array())
        {
            if !d.is_finite() || d <= -1.0 {
                return Err(ParamError::invalid(
                    &format!("{what}: deviation"),
                    name,
                    d,
                    "must be a finite fraction above -1 (true = design × (1 + deviation))",
                ));
            }
        }
        let dev = self.deviation.as_array();
        let mut t = [0.0; 11];
        for (i, (_, v)) in self.design.fields().iter().enumerate() {
            t[i] = v * (1.0 + dev[i]);
        }
        let truth = Params::from_fields(t);
        truth.check(&format!("{what}: true values"))?;
        let e = self.envelope;
        let env = format!("{what}: envelope");
        if !e.tilt_max_deg.is_finite() || e.tilt_max_deg <= 0.0 || e.tilt_max_deg >= 45.0 {
            return Err(ParamError::invalid(
                &env,
                "tilt_max_deg",
                e.tilt_max_deg,
                "the tilt range must be non-empty: 0 < tilt_max_deg < 45",
            ));
        }
        if !e.spin_min.is_finite() || e.spin_min <= 0.0 {
            return Err(ParamError::invalid(
                &env,
                "spin_min",
                e.spin_min,
                "must be a positive finite spin rate (rad/s)",
            ));
        }
        for (name, v) in [("spin_min", e.spin_min), ("spin_max", e.spin_max)] {
            if v.abs() > gyrowheel_io::INPUT_MAX {
                return Err(ParamError::invalid(&env, name, v, TOO_LARGE));
            }
        }
        if !e.spin_max.is_finite() {
            return Err(ParamError::invalid(
                &env,
                "spin_max",
                e.spin_max,
                "must be a finite spin rate (rad/s)",
            ));
        }
        if e.spin_max <= e.spin_min {
            return Err(ParamError::invalid(
                &env,
                "spin_max",
                e.spin_max,
                "the spin range must be non-empty: spin_max > spin_min",
            ));
        }
        for (p, label) in [(&self.design, "design"), (&truth, "true values")] {
            let loss = p.kappa * e.tilt_max() * e.tilt_max();
            if loss >= 1.0 {
                return Err(ParamError::invalid(
                    &format!("{what}: {label}"),
                    "kappa",
                    p.kappa,
                    "the coil constant k_c0 (1 − κ φ²) must stay positive over the tilt range",
                ));
            }
        }
        Ok(Unit {
            name: self.name,
            design: self.design,
            truth,
            deviation: self.deviation,
            envelope: e,
        })
    }
}

impl Unit {
    /// The design unit (no deviation, the paper's envelope).
    pub fn design() -> Unit {
        UnitFile {
            name: "design".into(),
            design: Params::DESIGN,
            deviation: Deviation::default(),
            envelope: EnvelopeSpec::PAPER,
        }
        .check("design")
        .expect("design values are valid")
    }

    /// A unit with the given deviations from the design values.
    pub fn with_deviation(name: &str, deviation: Deviation) -> Result<Unit, ParamError> {
        Unit::design().deviated(name, deviation)
    }

    /// A unit with this unit's design values and envelope whose true values deviate
    /// from the design by `deviation` (its own deviation is replaced, not added).
    pub fn deviated(&self, name: &str, deviation: Deviation) -> Result<Unit, ParamError> {
        UnitFile {
            name: name.into(),
            design: self.design,
            deviation,
            envelope: self.envelope,
        }
        .check(name)
    }

    /// Parses a unit file's text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Unit, ParamError> {
        let file: UnitFile =
            gyrowheel_io::text::from_ron(text).map_err(|e| ParamError::Syntax {
                path: path.to_path_buf(),
                line: e.line,
                column: e.column,
                message: e.message,
            })?;
        file.check(&path.display().to_string())
    }

    /// Loads and checks a unit file.
    pub fn load(path: impl AsRef<Path>) -> Result<Unit, ParamError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| ParamError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let text = gyrowheel_io::text::decode(&bytes).map_err(|e| ParamError::Syntax {
            path: path.to_path_buf(),
            line: e.line,
            column: e.column,
            message: e.to_string(),
        })?;
        Unit::parse(path, text)
    }

    /// The file form of this unit.
    pub fn to_file(&self) -> UnitFile {
        UnitFile {
            name: self.name.clone(),
            design: self.design,
            deviation: self.deviation,
            envelope: self.envelope,
        }
    }
}
