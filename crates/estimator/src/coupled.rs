//! Beyond the paper: a second-order, cross-coupled current model and its
//! inversion, for rates about both axes at once and tilts over the whole disc.
//!
//! # The model
//! At an operating condition (φx, φy, ωs) with a constant case rate ω = (ω_cx, ω_cy)
//! (ω_cz = 0), the steady mean coil currents are
//!
//! ```text
//! i_k = b_k + a_kx ωx + a_ky ωy + q_kxx ωx² + q_kyy ωy² + q_kxy ωx ωy,   k ∈ {x, y}
//! ```
//!
//! This form is **exact** for the ideal rebalance loop of model.md §6: the body rates of
//! Eqs. (2)–(4) are affine in ω_c, the Lagrangian inertia force is quadratic in the body
//! rates, and the held motion (θ(t), θ̇(t), θ̈(t)) and the coil mapping do not depend on
//! ω_c; so each current is a quadratic polynomial in ω_c at every instant, and so is its
//! mean. It leaves out ω_cz (a third rate the table does not apply), ω̇_c (the estimator
//! assumes a steady rate), and whatever a real loop adds to the ideal one.
//!
//! The paper's Eq. (18) is the special case a_xx = a_yy = 0, q = 0, reading ω_cx from i_y
//! alone; the cross terms are what make it fail with both rates at once.
//!
//! # The coefficients over the envelope
//! Each of the 12 coefficients is a smooth function of (φx, φy, ωs). It is represented
//! by a tensor Chebyshev series in x = φx/φ_max, y = φy/φ_max, z = (ωs − ω_mid)/ω_half,
//! of total degree `deg_xy` in (x, y) and degree `deg_z` in z, of the coefficient
//! *multiplied by* (1 − κ̂ φ²): the coil constant's loss k_c0 (1 − κ φ²) of model.md §3
//! divides every current, and taking it out (κ̂ identified from the table data) leaves
//! functions that are nearly polynomial. See docs/coupled.md for the degrees and the
//! figures.
//!
//! # Coefficient layout
//! `c[2 j + k]` with j = 0 b, 1 a_·x, 2 a_·y, 3 q_·xx, 4 q_·yy, 5 q_·xy and k = 0 for
//! i_x, 1 for i_y.
use crate::compiled::{RateColumns, RateEstimate, RateEstimator, Telemetry, TelemetryColumns};
use crate::envelope::{EnvelopeCheck, EnvelopeFlags, EnvelopeLimits};
use crate::error::BatchError;

/// Number of model coefficients per condition.
pub const N_COEF: usize = 12;
/// Largest total degree in (x, y).
pub const MAX_DEG_XY: usize = 10;
/// Largest degree in z.
pub const MAX_DEG_Z: usize = 6;
/// Largest number of basis terms.
pub const MAX_TERMS: usize = (MAX_DEG_XY + 1) * (MAX_DEG_XY + 2) / 2 * (MAX_DEG_Z + 1);

/// Names of the 12 coefficients in layout order.
pub const COEF_NAMES: [&str; N_COEF] = [
    "b_x", "b_y", "a_xx", "a_yx", "a_xy", "a_yy", "q_xxx", "q_yxx", "q_xyy", "q_yyy", "q_xxy",
    "q_yxy",
];

/// The second-order current model at one condition.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SecondOrder {
    /// Layout: see the module docs.
    pub c: [f64; N_COEF],
}

impl SecondOrder {
    /// The mean currents (i_x, i_y) the model predicts for a rate ω = (ωx, ωy).
    #[inline]
    pub fn currents(&self, w: [f64; 2]) -> [f64; 2] {
        let c = &self.c;
        let t = [1.0, w[0], w[1], w[0] * w[0], w[1] * w[1], w[0] * w[1]];
        let mut i = [0.0; 2];
        for (j, tj) in t.iter().enumerate() {
            i[0] += c[2 * j] * tj;
            i[1] += c[2 * j + 1] * tj;
        }
        i
    }

    /// The Jacobian ∂i/∂ω at ω, rows = currents.
    #[inline]
    pub fn jacobian(&self, w: [f64; 2]) -> [[f64; 2]; 2] {
        let c = &self.c;
        let row = |k: usize| {
            [
                c[2 + k] + 2.0 * c[6 + k] * w[0] + c[10 + k] * w[1],
                c[4 + k] + 2.0 * c[8 + k] * w[1] + c[10 + k] * w[0],
            ]
        };
        [row(0), row(1)]
    }

    /// Inverts the model: the rate ω that gives the currents `i`, by Newton's method
    /// from the linear solution ω₀ = A⁻¹(i − b). The quadratic terms are small
    /// (|Q ω²| ≪ |A ω| in the envelope), so the iteration converges in 2–3 steps; it
    /// runs a fixed maximum of 8 and returns `None` if the Jacobian is singular or the
    /// result is not finite.
    pub fn invert(&self, i: [f64; 2]) -> Option<[f64; 2]> {
        let mut w = [0.0; 2];
        for _ in 0..8 {
            let f = self.currents(w);
            let r = [f[0] - i[0], f[1] - i[1]];
            let j = self.jacobian(w);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if det == 0.0 || !det.is_finite() {
                return None;
            }
            let dx = (r[0] * j[1][1] - r[1] * j[0][1]) / det;
            let dy = (j[0][0] * r[1] - j[1][0] * r[0]) / det;
            w[0] -= dx;
            w[1] -= dy;
            if dx.abs() <= 1e-16 * (1.0 + w[0].abs()) && dy.abs() <= 1e-16 * (1.0 + w[1].abs()) {
                break;
            }
        }
        (w[0].is_finite() && w[1].is_finite()).then_some(w)
    }
}

/// Chebyshev polynomials T_0..=T_n at x into `out[..=n]`.
#[inline]
fn chebyshev(n: usize, x: f64, out: &mut [f64]) {
    out[0] = 1.0;
    if n >= 1 {
        out[1] = x;
    }
    for k in 2..=n {
        out[k] = 2.0 * x * out[k - 1] - out[k - 2];
    }
}

/// The tensor Chebyshev basis T_a(x) T_b(y) T_c(z), a + b ≤ `deg_xy`, c ≤ `deg_z`,
/// ordered c outermost, then a, then b.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChebBasis {
    pub deg_xy: usize,
    pub deg_z: usize,
}

impl ChebBasis {
    /// Number of terms.
    pub const fn n_terms(&self) -> usize {
        (self.deg_xy + 1) * (self.deg_xy + 2) / 2 * (self.deg_z + 1)
    }

    /// Whether the degrees fit the fixed storage.
    pub const fn is_supported(&self) -> bool {
        self.deg_xy <= MAX_DEG_XY && self.deg_z <= MAX_DEG_Z
    }

    /// Evaluates all terms at (x, y, z) into `out[..n_terms]`; returns n_terms.
    #[allow(clippy::needless_range_loop)] // `a` also bounds the inner loop
    pub fn eval(&self, x: f64, y: f64, z: f64, out: &mut [f64]) -> usize {
        let mut tx = [0.0; MAX_DEG_XY + 1];
        let mut ty = [0.0; MAX_DEG_XY + 1];
        let mut tz = [0.0; MAX_DEG_Z + 1];
        chebyshev(self.deg_xy, x, &mut tx);
        chebyshev(self.deg_xy, y, &mut ty);
        chebyshev(self.deg_z, z, &mut tz);
        let mut n = 0;
        for c in tz.iter().take(self.deg_z + 1) {
            for a in 0..=self.deg_xy {
                let ta = tx[a] * c;
                for b in ty.iter().take(self.deg_xy - a + 1) {
                    out[n] = ta * b;
                    n += 1;
                }
            }
        }
        n
    }
}

/// The input scaling and the physics factor of the coefficient surfaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// φ_max: x = φx/φ_max, y = φy/φ_max.
    pub tilt_max: f64,
    /// z = (ωs − spin_mid)/spin_half.
    pub spin_mid: f64,
    pub spin_half: f64,
    /// κ̂: the surfaces represent c · (1 − κ̂ (φx² + φy²)).
    pub kappa: f64,
}

impl Scaling {
    /// Normalized inputs (x, y, z) and the factor 1/(1 − κ̂ φ²) that restores c.
    #[inline]
    pub fn apply(&self, phi_x: f64, phi_y: f64, omega_s: f64) -> ([f64; 3], f64) {
        let x = phi_x / self.tilt_max;
        let y = phi_y / self.tilt_max;
        let z = (omega_s - self.spin_mid) / self.spin_half;
        let f = 1.0 / (1.0 - self.kappa * (phi_x * phi_x + phi_y * phi_y));
        ([x, y, z], f)
    }
}

/// Errors building a [`CoupledEstimator`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum CoupledError {
    /// Basis degrees beyond the fixed storage.
    Degree { deg_xy: usize, deg_z: usize },
    /// A surface has the wrong number of coefficients.
    Length {
        coefficient: &'static str,
        expected: usize,
        found: usize,
    },
    /// A coefficient or scaling value is not finite (or a scale is not positive).
    NonFinite { what: &'static str },
    /// The envelope is invalid.
    Envelope,
}

impl core::fmt::Display for CoupledError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CoupledError::Degree { deg_xy, deg_z } => write!(
                f,
                "basis degrees deg_xy = {deg_xy}, deg_z = {deg_z} exceed the supported {MAX_DEG_XY}, {MAX_DEG_Z}"
            ),
            CoupledError::Length { coefficient, expected, found } => {
                write!(f, "surface `{coefficient}` has {found} coefficients, expected {expected}")
            }
            CoupledError::NonFinite { what } => write!(f, "`{what}` must be finite (and scales positive)"),
            CoupledError::Envelope => write!(f, "invalid envelope"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for CoupledError {}

/// The coupled estimator: 12 coefficient surfaces in fixed storage, no allocation,
/// `no_std`. Large (≈ 44 KB): keep one in a `static` or a `Box`.
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledEstimator {
    basis: ChebBasis,
    scaling: Scaling,
    /// Surface coefficients, term-major: `coef[t][k]` for term t and coefficient k, so
    /// that one pass over the terms accumulates all 12 coefficients.
    coef: [[f64; N_COEF]; MAX_TERMS],
    envelope: EnvelopeCheck,
}

impl CoupledEstimator {
    /// Builds from the basis, scaling, one coefficient slice per model coefficient (each
    /// of `basis.n_terms()` values, in basis order) and the trained envelope.
    pub fn new(
        basis: ChebBasis,
        scaling: Scaling,
        surfaces: [&[f64]; N_COEF],
        envelope: EnvelopeLimits,
    ) -> Result<Self, CoupledError> {
        if !basis.is_supported() {
            return Err(CoupledError::Degree {
                deg_xy: basis.deg_xy,
                deg_z: basis.deg_z,
            });
        }
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !ok(scaling.tilt_max)
            || !ok(scaling.spin_half)
            || !scaling.spin_mid.is_finite()
            || !scaling.kappa.is_finite()
        {
            return Err(CoupledError::NonFinite { what: "scaling" });
        }
        let n = basis.n_terms();
        let mut coef = [[0.0; N_COEF]; MAX_TERMS];
        for (k, s) in surfaces.iter().enumerate() {
            if s.len() != n {
                return Err(CoupledError::Length {
                    coefficient: COEF_NAMES[k],
                    expected: n,
                    found: s.len(),
                });
            }
            for (t, v) in s.iter().enumerate() {
                if !v.is_finite() {
                    return Err(CoupledError::NonFinite {
                        what: COEF_NAMES[k],
                    });
                }
                coef[t][k] = *v;
            }
        }
        let envelope = EnvelopeCheck::new(envelope).map_err(|_| CoupledError::Envelope)?;
        Ok(CoupledEstimator {
            basis,
            scaling,
            coef,
            envelope,
        })
    }

    /// The basis.
    pub fn basis(&self) -> ChebBasis {
        self.basis
    }

    /// The 12 model coefficients at an operating condition.
    pub fn coefficients(&self, phi_x: f64, phi_y: f64, omega_s: f64) -> SecondOrder {
        let ([x, y, z], f) = self.scaling.apply(phi_x, phi_y, omega_s);
        let mut terms = [0.0; MAX_TERMS];
        let n = self.basis.eval(x, y, z, &mut terms);
        let mut c = [0.0; N_COEF];
        for (t, row) in terms[..n].iter().zip(&self.coef[..n]) {
            for k in 0..N_COEF {
                c[k] += t * row[k];
            }
        }
        for v in &mut c {
            *v *= f;
        }
        SecondOrder { c }
    }
}

impl RateEstimator for CoupledEstimator {
    fn estimate(&self, t: &Telemetry) -> RateEstimate {
        let mut flags = self.envelope.check(t.phi_x, t.phi_y, t.omega_s);
        let finite = t.i_x.is_finite() && t.i_y.is_finite();
        let w = if finite && !flags.contains(EnvelopeFlags::NON_FINITE) {
            self.coefficients(t.phi_x, t.phi_y, t.omega_s)
                .invert([t.i_x, t.i_y])
        } else {
            None
        };
        let (omega_cx, omega_cy) = match w {
            Some(w) => (w[0], w[1]),
            None => {
                flags = flags | EnvelopeFlags::NON_FINITE;
                (f64::NAN, f64::NAN)
            }
        };
        RateEstimate {
            omega_cx,
            omega_cy,
            in_envelope: flags.in_envelope(),
            flags,
        }
    }

    fn estimate_slice(
        &self,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError> {
        if input.len() != out.len() {
            return Err(BatchError {
                slice: "out",
                len: out.len(),
                expected: input.len(),
            });
        }
        for (t, o) in input.iter().zip(out.iter_mut()) {
            *o = self.estimate(t);
        }
        Ok(())
    }

    fn estimate_columns(
        &self,
        input: TelemetryColumns<'_>,
        out: RateColumns<'_>,
    ) -> Result<(), BatchError> {
        let n = input.phi_x.len();
        let lens = [
            ("phi_y", input.phi_y.len()),
            ("omega_s", input.omega_s.len()),
            ("i_x", input.i_x.len()),
            ("i_y", input.i_y.len()),
            ("omega_cx", out.omega_cx.len()),
            ("omega_cy", out.omega_cy.len()),
            ("flags", out.flags.len()),
        ];
        for (slice, len) in lens {
            if len != n {
                return Err(BatchError {
                    slice,
                    len,
                    expected: n,
                });
            }
        }
        for r in 0..n {
            let e = self.estimate(&Telemetry {
                phi_x: input.phi_x[r],
                phi_y: input.phi_y[r],
                omega_s: input.omega_s[r],
                i_x: input.i_x[r],
                i_y: input.i_y[r],
            });
            out.omega_cx[r] = e.omega_cx;
            out.omega_cy[r] = e.omega_cy;
            out.flags[r] = e.flags;
        }
        Ok(())
    }

    fn envelope(&self) -> &EnvelopeCheck {
        &self.envelope
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inversion_recovers_the_rate_of_a_quadratic_model() {
        let m = SecondOrder {
            c: [
                0.03, -0.02, 1e-3, -19.0, 19.5, 2e-3, 0.05, -0.04, 0.03, 0.06, -0.02, 0.01,
            ],
        };
        for (wx, wy) in [(0.05, -0.05), (0.0, 0.0), (-0.03, 0.02), (0.049, 0.049)] {
            let i = m.currents([wx, wy]);
            let w = m.invert(i).unwrap();
            assert!(
                (w[0] - wx).abs() < 1e-15 && (w[1] - wy).abs() < 1e-15,
                "{w:?}"
            );
        }
        assert!(SecondOrder::default().invert([1.0, 0.0]).is_none());
    }

    #[test]
    fn basis_counts_and_values() {
        let b = ChebBasis {
            deg_xy: 2,
            deg_z: 1,
        };
        assert_eq!(b.n_terms(), 12);
        let mut t = [0.0; MAX_TERMS];
        let n = b.eval(0.5, -0.5, 0.25, &mut t);
        assert_eq!(n, 12);
        // c = 0: (a,b) = (0,0),(0,1),(0,2),(1,0),(1,1),(2,0)
        let expect0 = [1.0, -0.5, 2.0 * 0.25 - 1.0, 0.5, -0.25, 2.0 * 0.25 - 1.0];
        for (k, e) in expect0.iter().enumerate() {
            assert!((t[k] - e).abs() < 1e-15 && (t[6 + k] - e * 0.25).abs() < 1e-15);
        }
    }
}

/// The model file of the coupled estimator (std feature).
#[cfg(feature = "std")]
pub mod file {
    use super::*;
    use crate::model::{Envelope, FORMAT_VERSION};
    use serde::{Deserialize, Serialize};
    use std::collections::BTreeMap;
    use std::path::{Path, PathBuf};

    /// The `kind` of a coupled model file.
    pub const KIND_COUPLED: &str = "coupled-second-order";

    /// One coefficient surface.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Surface {
        /// One of [`COEF_NAMES`], in layout order.
        pub name: String,
        /// Chebyshev coefficients in basis order.
        pub coef: Vec<f64>,
        /// Largest absolute fit residual over the calibration conditions.
        pub residual_max: f64,
        /// Largest absolute value over the calibration conditions.
        pub value_max: f64,
    }

    /// A model file of kind [`KIND_COUPLED`].
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct CoupledModel {
        pub format_version: u32,
        pub kind: String,
        pub producer: String,
        /// The calibration data (path as given).
        pub data: String,
        /// Settings as key = value text.
        pub settings: BTreeMap<String, String>,
        pub envelope: Envelope,
        pub deg_xy: usize,
        pub deg_z: usize,
        pub tilt_max: f64,
        pub spin_mid: f64,
        pub spin_half: f64,
        /// κ̂ of the coil factor taken out of the surfaces.
        pub kappa: f64,
        /// The 12 surfaces, in [`COEF_NAMES`] order.
        pub surfaces: Vec<Surface>,
    }

    /// Why a coupled model file was refused; every variant names the file.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum CoupledLoadError {
        #[error("{path}: cannot read the model file: {source}")]
        Read {
            path: PathBuf,
            source: std::io::Error,
        },
        #[error("{path}:{line}:{column}: not a valid coupled model file: {message}")]
        Syntax {
            path: PathBuf,
            line: usize,
            column: usize,
            message: String,
        },
        #[error("{path}: format_version {found} is not supported (this build reads version {FORMAT_VERSION})")]
        FormatVersion { path: PathBuf, found: u32 },
        #[error("{path}: model kind `{found}` is not `{KIND_COUPLED}`")]
        Kind { path: PathBuf, found: String },
        #[error("{path}: surface {index} is named `{found}`, expected `{expected}` (12 surfaces in the order {})", COEF_NAMES.join(", "))]
        Surface {
            path: PathBuf,
            index: usize,
            found: String,
            expected: &'static str,
        },
        #[error("{path}: {source}")]
        Invalid { path: PathBuf, source: CoupledError },
        /// Valid numbers, but not a model of a GyroWheel (an absurd envelope, surface
        /// coefficients beyond any current).
        #[error("{path}: `{what}` = {value:e}: {reason}")]
        Implausible {
            path: PathBuf,
            what: String,
            value: f64,
            reason: &'static str,
        },
    }

    impl CoupledModel {
        /// Checks the file and compiles the estimator (boxed: it is large).
        pub fn compile(&self, path: &Path) -> Result<Box<CoupledEstimator>, CoupledLoadError> {
            let p = || path.to_path_buf();
            if self.format_version != FORMAT_VERSION {
                return Err(CoupledLoadError::FormatVersion {
                    path: p(),
                    found: self.format_version,
                });
            }
            if self.kind != KIND_COUPLED {
                return Err(CoupledLoadError::Kind {
                    path: p(),
                    found: self.kind.clone(),
                });
            }
            let implausible = |(what, value, reason): (String, f64, &'static str)| {
                CoupledLoadError::Implausible {
                    path: p(),
                    what,
                    value,
                    reason,
                }
            };
            crate::load::plausible_envelope(&self.envelope).map_err(implausible)?;
            for s in &self.surfaces {
                if let Some(c) = s.coef.iter().find(|c| !c.is_finite() || c.abs() > 1e6) {
                    return Err(implausible((
                        format!("surface `{}`: coefficient", s.name),
                        *c,
                        "a surface coefficient beyond 1e6 (or not finite): not a calibration of this model",
                    )));
                }
            }
            for (index, expected) in COEF_NAMES.iter().enumerate() {
                let found = self
                    .surfaces
                    .get(index)
                    .map(|s| s.name.clone())
                    .unwrap_or_else(|| "(missing)".into());
                if found != *expected {
                    return Err(CoupledLoadError::Surface {
                        path: p(),
                        index,
                        found,
                        expected,
                    });
                }
            }
            if self.surfaces.len() != N_COEF {
                return Err(CoupledLoadError::Surface {
                    path: p(),
                    index: N_COEF,
                    found: self.surfaces[N_COEF].name.clone(),
                    expected: "(none: 12 surfaces)",
                });
            }
            let e = self.envelope;
            let limits = EnvelopeLimits {
                tilt_max: e.tilt_max,
                spin_min: e.spin_min,
                spin_max: e.spin_max,
                lambda_min: e.lambda_min,
                lambda_max: e.lambda_max,
            };
            let surfaces: [&[f64]; N_COEF] =
                core::array::from_fn(|k| self.surfaces[k].coef.as_slice());
            let basis = ChebBasis {
                deg_xy: self.deg_xy,
                deg_z: self.deg_z,
            };
            let scaling = Scaling {
                tilt_max: self.tilt_max,
                spin_mid: self.spin_mid,
                spin_half: self.spin_half,
                kappa: self.kappa,
            };
            // Build on the heap: the estimator is ~44 KB.
            let est = CoupledEstimator::new(basis, scaling, surfaces, limits)
                .map_err(|source| CoupledLoadError::Invalid { path: p(), source })?;
            Ok(Box::new(est))
        }

        /// Parses a coupled model file's text.
        pub fn parse(path: &Path, text: &str) -> Result<CoupledModel, CoupledLoadError> {
            ron::from_str(text).map_err(|e| CoupledLoadError::Syntax {
                path: path.to_path_buf(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })
        }

        /// Loads and checks a coupled model file.
        pub fn load(
            path: impl AsRef<Path>,
        ) -> Result<(CoupledModel, Box<CoupledEstimator>), CoupledLoadError> {
            let path = path.as_ref();
            let text = std::fs::read_to_string(path).map_err(|source| CoupledLoadError::Read {
                path: path.to_path_buf(),
                source,
            })?;
            let m = Self::parse(path, &text)?;
            let est = m.compile(path)?;
            Ok((m, est))
        }

        /// Serializes to RON text.
        pub fn to_ron(&self) -> String {
            ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
                .expect("a coupled model serializes")
        }
    }
}
