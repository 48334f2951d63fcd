//! The operating envelope the networks were trained on, and the per-estimate flag.
//!
//! A telemetry row is in the envelope when (all with tolerances, see the constants):
//!
//! * tilt `φ = sqrt(φx² + φy²) ≤ tilt_max`,
//! * `spin_min ≤ ωs ≤ spin_max`,
//! * the tilt direction `λ = atan2(φy, φx)`, taken in `[0, 2π)`, lies in the sector
//!   `[lambda_min, lambda_max]`. The direction is undefined at `φ ≈ 0`: such rows are
//!   in the sector. A sector with `lambda_max − lambda_min ≥ 2π − tol` is the full
//!   disc. The sector test is done with cross products against the two boundary rays
//!   (no `atan2`), and its tolerance is a *distance* in the (φx, φy) plane: a point
//!   within [`ANGLE_TOL`] rad of the sector is in (so a point on the boundary ray
//!   λ = π/2 with φx = 1e−17 is in, whatever the rounding of cos(π/2)).
//! * all five telemetry values are finite.
//!
//! Out-of-envelope rows are still computed, and flagged: the networks are never
//! silently extrapolated.
//!
//! # One rule for what comes out ([`settle`])
//!
//! Every estimator of this crate (the paper's, its `f32` form, the coupled one and its
//! extension) passes its result through [`settle`], so that the command line, the C
//! interface and the Python package, which all call these estimators, give the same
//! rates and flags for the same row:
//!
//! * an input (a telemetry value or an aux rate) that is NaN or infinite: NaN rates,
//!   [`EnvelopeFlags::NON_FINITE`];
//! * an input beyond ±[`INPUT_MAX`] (the bound every reader of the project applies to
//!   a number): NaN rates, [`EnvelopeFlags::RANGE`];
//! * rates that do not come out finite (e.g. a spin rate of 0 in a term ∝ 1/ωs): NaN
//!   rates, [`EnvelopeFlags::NON_FINITE`];
//! * a rate beyond [`EnvelopeCheck::rate_max`] (the envelope's largest spin rate, at
//!   least 1 rad/s: a case rate as fast as the rotor is nothing the model describes,
//!   e.g. 1e299 rad/s from a spin of 1e-300 rad/s): NaN rates,
//!   [`EnvelopeFlags::RANGE`];
//! * otherwise the rates as computed, with the envelope flags of the row.
use crate::error::ModelError;

/// Tolerance on angles and tilt distances, rad.
pub const ANGLE_TOL: f64 = 1e-9;
/// Relative tolerance on the spin limits: `1e−9·max(1, |spin_min|, |spin_max|)` rad/s.
pub const SPIN_REL_TOL: f64 = 1e-9;
/// Largest magnitude of an input the estimators compute with (the bound the project's
/// readers apply to every number, `gyrowheel_io::INPUT_MAX`): beyond it a row is
/// flagged [`EnvelopeFlags::RANGE`] and not computed.
pub const INPUT_MAX: f64 = 1e150;

/// The one rule for an estimate (module docs): the rates `(omega_cx, omega_cy)` as
/// computed from `inputs` with the envelope flags `flags`, or NaN with
/// [`EnvelopeFlags::NON_FINITE`] / [`EnvelopeFlags::RANGE`] when an input or a rate is
/// not one the model can give. `rate_max` is [`EnvelopeCheck::rate_max`].
#[inline(always)]
pub fn settle(
    flags: EnvelopeFlags,
    inputs: &[f64],
    omega_cx: f64,
    omega_cy: f64,
    rate_max: f64,
) -> (f64, f64, EnvelopeFlags) {
    let mut finite = true;
    let mut bounded = true;
    for v in inputs {
        finite &= v.is_finite();
        bounded &= v.abs() <= INPUT_MAX;
    }
    let bad = if !finite {
        EnvelopeFlags::NON_FINITE
    } else if !bounded {
        EnvelopeFlags::RANGE
    } else if !(omega_cx.is_finite() && omega_cy.is_finite()) {
        EnvelopeFlags::NON_FINITE
    } else if omega_cx.abs() > rate_max || omega_cy.abs() > rate_max {
        EnvelopeFlags::RANGE
    } else {
        return (omega_cx, omega_cy, flags);
    };
    (f64::NAN, f64::NAN, flags | bad)
}

const TWO_PI: f64 = core::f64::consts::TAU;

/// The trained operating envelope (SI: rad, rad/s). The no_std twin of
/// `model::Envelope`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeLimits {
    /// Largest tilt magnitude φ = sqrt(φx² + φy²), rad.
    pub tilt_max: f64,
    /// Lowest spin rate ωs, rad/s.
    pub spin_min: f64,
    /// Highest spin rate ωs, rad/s.
    pub spin_max: f64,
    /// Start of the sector of tilt directions λ = atan2(φy, φx) in `[0, 2π]`, rad
    /// (`[0, π/2]` for the paper's grid).
    pub lambda_min: f64,
    /// End of the sector of tilt directions, rad.
    pub lambda_max: f64,
}

/// Why a row is outside the envelope (a bit set; empty = in the envelope).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct EnvelopeFlags(u8);

impl EnvelopeFlags {
    /// In the envelope.
    pub const IN: EnvelopeFlags = EnvelopeFlags(0);
    /// Tilt above `tilt_max`.
    pub const TILT: EnvelopeFlags = EnvelopeFlags(1);
    /// Spin rate outside `[spin_min, spin_max]`.
    pub const SPIN: EnvelopeFlags = EnvelopeFlags(2);
    /// Tilt direction outside `[lambda_min, lambda_max]`.
    pub const SECTOR: EnvelopeFlags = EnvelopeFlags(4);
    /// A telemetry value (or an aux rate) is NaN or infinite, or the rates did not come
    /// out finite (a coupled model that cannot be inverted, a spin rate of 0): the
    /// rates are NaN.
    pub const NON_FINITE: EnvelopeFlags = EnvelopeFlags(8);
    /// Not computed: an input beyond ±[`INPUT_MAX`], or a rate beyond
    /// [`EnvelopeCheck::rate_max`]; the rates are NaN.
    pub const RANGE: EnvelopeFlags = EnvelopeFlags(16);
    /// An aux input of the extended coupled model (ω_cz, ω̇_c) outside the range the
    /// model was calibrated over (or given to a model file that records no range):
    /// computed, and flagged.
    pub const AUX: EnvelopeFlags = EnvelopeFlags(32);
    /// The flags whose rates are NaN (not computed).
    pub const NOT_COMPUTED: EnvelopeFlags = EnvelopeFlags(8 | 16);

    /// True when no flag is set.
    #[inline]
    pub const fn in_envelope(self) -> bool {
        self.0 == 0
    }
    /// True when every flag of `other` is set.
    #[inline]
    pub const fn contains(self, other: EnvelopeFlags) -> bool {
        self.0 & other.0 == other.0
    }
    /// The raw bits.
    #[inline]
    pub const fn bits(self) -> u8 {
        self.0
    }
    #[inline]
    const fn with(self, other: EnvelopeFlags, on: bool) -> EnvelopeFlags {
        EnvelopeFlags(self.0 | if on { other.0 } else { 0 })
    }
}

impl core::ops::BitOr for EnvelopeFlags {
    type Output = EnvelopeFlags;
    fn bitor(self, rhs: EnvelopeFlags) -> EnvelopeFlags {
        EnvelopeFlags(self.0 | rhs.0)
    }
}

/// A checked envelope, ready for the per-row test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeCheck {
    limits: EnvelopeLimits,
    /// `(tilt_max + ANGLE_TOL)²`
    tilt_lim_sq: f64,
    spin_lo: f64,
    spin_hi: f64,
    full_disc: bool,
    /// Sector wider than π (union instead of intersection of half-planes).
    wide: bool,
    /// Unit vectors of the boundary rays λ_min and λ_max.
    u_min: (f64, f64),
    u_max: (f64, f64),
    /// [`EnvelopeCheck::rate_max`].
    rate_max: f64,
}

impl EnvelopeCheck {
    /// Checks the limits: all finite, `tilt_max ≥ 0`, `spin_min ≤ spin_max`,
    /// `0 ≤ lambda_min ≤ lambda_max ≤ 2π` (each within [`ANGLE_TOL`]).
    pub fn new(limits: EnvelopeLimits) -> Result<EnvelopeCheck, ModelError> {
        let EnvelopeLimits {
            tilt_max,
            spin_min,
            spin_max,
            lambda_min,
            lambda_max,
        } = limits;
        let bad = |field, reason| Err(ModelError::Envelope { field, reason });
        for (field, v) in [
            ("tilt_max", tilt_max),
            ("spin_min", spin_min),
            ("spin_max", spin_max),
            ("lambda_min", lambda_min),
            ("lambda_max", lambda_max),
        ] {
            if !v.is_finite() {
                return bad(field, "is not finite");
            }
        }
        if tilt_max < 0.0 {
            return bad("tilt_max", "is negative");
        }
        if spin_min > spin_max {
            return bad("spin_min", "is above spin_max");
        }
        if lambda_min < -ANGLE_TOL {
            return bad("lambda_min", "is below 0 (directions are taken in [0, 2π))");
        }
        if lambda_max > TWO_PI + ANGLE_TOL {
            return bad("lambda_max", "is above 2π");
        }
        if lambda_min > lambda_max {
            return bad("lambda_min", "is above lambda_max");
        }
        let tol_s = SPIN_REL_TOL * 1f64.max(spin_min.abs()).max(spin_max.abs());
        let width = lambda_max - lambda_min;
        let tl = tilt_max + ANGLE_TOL;
        Ok(EnvelopeCheck {
            limits,
            tilt_lim_sq: tl * tl,
            spin_lo: spin_min - tol_s,
            spin_hi: spin_max + tol_s,
            full_disc: width >= TWO_PI - ANGLE_TOL,
            wide: width > core::f64::consts::PI,
            u_min: (libm::cos(lambda_min), libm::sin(lambda_min)),
            u_max: (libm::cos(lambda_max), libm::sin(lambda_max)),
            rate_max: spin_min.abs().max(spin_max.abs()).max(1.0),
        })
    }

    /// The limits it was built from.
    pub fn limits(&self) -> &EnvelopeLimits {
        &self.limits
    }

    /// The largest rate magnitude an estimate may give, rad/s: the envelope's largest
    /// spin rate, at least 1 rad/s (see [`settle`]).
    #[inline]
    pub fn rate_max(&self) -> f64 {
        self.rate_max
    }

    /// True when the sector is the full disc of directions.
    pub fn is_full_disc(&self) -> bool {
        self.full_disc
    }

    /// The envelope test of one operating point (φx, φy in rad, ωs in rad/s).
    /// Non-finite values give [`EnvelopeFlags::NON_FINITE`] (with the other flags
    /// their comparisons produce).
    #[inline]
    // `!(a <= b)` on purpose: NaN compares false, so NaN is flagged.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn check(&self, phi_x: f64, phi_y: f64, omega_s: f64) -> EnvelopeFlags {
        let finite = phi_x.is_finite() && phi_y.is_finite() && omega_s.is_finite();
        let r2 = phi_x * phi_x + phi_y * phi_y;
        let mut f = EnvelopeFlags::IN
            .with(EnvelopeFlags::NON_FINITE, !finite)
            .with(EnvelopeFlags::TILT, !(r2 <= self.tilt_lim_sq))
            .with(
                EnvelopeFlags::SPIN,
                !(omega_s >= self.spin_lo && omega_s <= self.spin_hi),
            );
        if !self.full_disc && !(r2 <= ANGLE_TOL * ANGLE_TOL) {
            f = f.with(EnvelopeFlags::SECTOR, !self.in_sector(phi_x, phi_y, r2));
        }
        f
    }

    /// Sector test for a point away from the origin (distance tolerance).
    /// [`EnvelopeCheck::check`] of `N` rows at once, the same flags: the tilt, spin and
    /// finiteness tests and the sector's inside test are branch-free over the rows (they
    /// vectorize); a row the inside test does not clear (outside the sector or within
    /// the tolerance of its edges, or not finite) is then checked by `check` itself.
    #[inline(always)]
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn check_many<const N: usize>(
        &self,
        phi_x: &[f64; N],
        phi_y: &[f64; N],
        omega_s: &[f64; N],
    ) -> [EnvelopeFlags; N] {
        let mut bits = [0u8; N];
        let mut slow = [false; N];
        for i in 0..N {
            let (px, py, ws) = (phi_x[i], phi_y[i], omega_s[i]);
            let finite = px.is_finite() & py.is_finite() & ws.is_finite();
            let r2 = px * px + py * py;
            let tilt = !(r2 <= self.tilt_lim_sq);
            let spin = !((ws >= self.spin_lo) & (ws <= self.spin_hi));
            let c_min = self.u_min.0 * py - self.u_min.1 * px;
            let c_max = self.u_max.0 * py - self.u_max.1 * px;
            let inside = if self.wide {
                (c_min >= 0.0) | (c_max <= 0.0)
            } else {
                (c_min >= 0.0) & (c_max <= 0.0)
            };
            let sector_clear = self.full_disc | (r2 <= ANGLE_TOL * ANGLE_TOL) | inside;
            bits[i] = ((tilt as u8) * EnvelopeFlags::TILT.0)
                | ((spin as u8) * EnvelopeFlags::SPIN.0)
                | ((!finite as u8) * EnvelopeFlags::NON_FINITE.0);
            slow[i] = !sector_clear;
        }
        let mut out = [EnvelopeFlags::IN; N];
        for i in 0..N {
            out[i] = if slow[i] {
                self.check(phi_x[i], phi_y[i], omega_s[i])
            } else {
                EnvelopeFlags(bits[i])
            };
        }
        out
    }

    #[inline]
    fn in_sector(&self, px: f64, py: f64, r2: f64) -> bool {
        // > 0: counter-clockwise of the ray
        let c_min = self.u_min.0 * py - self.u_min.1 * px;
        let c_max = self.u_max.0 * py - self.u_max.1 * px;
        let inside = if self.wide {
            c_min >= 0.0 || c_max <= 0.0
        } else {
            c_min >= 0.0 && c_max <= 0.0
        };
        if inside {
            return true;
        }
        let r = libm::sqrt(r2);
        let d_min = if self.u_min.0 * px + self.u_min.1 * py >= 0.0 {
            c_min.abs()
        } else {
            r
        };
        let d_max = if self.u_max.0 * px + self.u_max.1 * py >= 0.0 {
            c_max.abs()
        } else {
            r
        };
        d_min <= ANGLE_TOL || d_max <= ANGLE_TOL
    }
}
