//! The ω̇_c term of the coupled model calibrated in the closed loop: ramp tests on the
//! rate table.
//!
//! The steady method ([`crate::coupled`]) gives the ω̇_c term of the held motion,
//! D = ∂ī/∂ω̇_c ≈ J/k_c(φ) (`gyrowheel_dynamics::steady::rate_derivative_term`). A ramp
//! at constant ω̇_c in the closed loop, its mean currents less the quasi-static currents
//! at the *commanded* tilt, gives more: D + ΔD with ΔD growing as φ² (docs/coupled.md:
//! 0.4 %, 3–5 % and 11–21 % of the diagonal at 0.5°, 2° and 4°, an off-diagonal of the
//! same order). That excess is the loop's tracking error: during a ramp the held tilt
//! departs from the commanded one in proportion to ω̇, and the currents follow the
//! tilt. Taken against the quasi-static currents at the tilt the loop holds
//! ([`RateDerivativeTerm::d_held`], from the same ramps), the ramp gives the steady
//! method's D to 0.15 %, and that is the D an estimator that reads the tilt pick-offs
//! needs (the slew of docs/coupled.md confirms it).
//!
//! [`rate_derivative_term`] runs one pair of ramps (about x_c and y_c) at one
//! condition; [`calibrate_closed_loop`] runs them at every condition of a
//! [`DiscGrid`] and fits the held-tilt D as Chebyshev surfaces of their own degrees
//! (the grid can be coarser than the steady calibration's) into the model file, in
//! place of the steady method's ω̇_c surfaces: the calibration a lab makes with its
//! own loop.
//!
//! Deterministic: ideal sensors, no random number enters (the seeds of [`RampTest`]
//! seed the runs' streams, which ideal sensors never draw from); rayon runs the
//! conditions and collects them in grid order.
use crate::error::RatetableError;
use crate::grid::{DiscGrid, GridPoint};
use crate::raw::Axis;
use crate::sim::{ClosedLoopSettings, Segment, Simulation};
use gyrowheel_dynamics::steady::{rate_derivative_term as steady_term, steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::file::{CoupledModel, RateDerivativeTerm as ModelTerm};
use gyrowheel_estimator::coupled::{ChebBasis, CoupledEstimator, EXT_NAMES, N_ZCOEF};
use gyrowheel_io::observe::Observer;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

type Result<T> = std::result::Result<T, RatetableError>;

fn ensure(ok: bool, field: &str, message: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(RatetableError::RampSettings {
            field: field.into(),
            message: message(),
        })
    }
}

fn at(p: &GridPoint, message: impl std::fmt::Display) -> RatetableError {
    RatetableError::Ramp {
        phi_x: p.phi_x,
        phi_y: p.phi_y,
        omega_s: p.omega_s,
        message: message.to_string(),
    }
}

/// One ramp test as the closed loop runs it: the loop, the ramp and the limits.
#[derive(Debug, Clone, PartialEq)]
pub struct RampTest {
    /// The closed-loop method of the runs (its `steps_per_period` is the RK4 steps, =
    /// sensor samples, per spin period; its sensors should be ideal, the measurement
    /// of D being noise-free).
    pub closed_loop: ClosedLoopSettings,
    /// |ω̇_c| of the ramps, a, rad/s².
    pub acceleration: f64,
    /// The length of each ramp, T_r, whole spin periods.
    pub periods: usize,
    /// The whole spin periods averaged at the end of each ramp (below `periods`).
    pub average_periods: usize,
    /// The largest table rate a ramp may reach, rad/s: a ramp runs from −a T_r/2 to
    /// +a T_r/2.
    pub rate_max: f64,
    /// The seeds of the runs about x_c and y_c (the simulation's random stream, which
    /// ideal sensors do not draw from).
    pub seeds: [u64; 2],
}

/// The ω̇_c term measured at one condition: the mean currents during a ramp at
/// constant ω̇_c exceed the model's quasi-static currents (the mean of the model over
/// the window's true rates) by D ω̇_c.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct RateDerivativeTerm {
    /// D, A/(rad/s²): rows = (i_x, i_y), columns = (ω̇_cx, ω̇_cy), against the
    /// quasi-static currents at the commanded tilt.
    pub d: [[f64; 2]; 2],
    /// D of the same ramps against the quasi-static currents at the tilt and spin rate
    /// the loop holds (the model at φ_c − tilt error, ωs + spin-rate error, at every
    /// sample): what an estimator reading the tilt pick-offs sees. The difference from
    /// `d` is the loop's tracking error in the tilt (docs/coupled.md).
    #[serde(default)]
    pub d_held: [[f64; 2]; 2],
    /// The inertia torque alone, J/k_c(φ) (design J = I_rt + I_gt/2): the diagonal D
    /// would have without the loop's lag, A/(rad/s²).
    pub inertia_only: f64,
    /// κ = J/H of docs/gyro.md (design values), s.
    pub kappa: f64,
    /// A⁻¹ D (A = ∂ī/∂ω of the model at ω = 0), s: the rate error the term gives an
    /// estimator that omits it, per unit ω̇_c (rows ω̂_cx, ω̂_cy). The off-diagonal is the
    /// inertia coupling (≈ ±κ), the diagonal the loop's own lag.
    pub rate_equivalent: [[f64; 2]; 2],
}

/// Measures the ω̇_c term at `p` with the loop of `t` (ideal sensors): for each axis
/// j ∈ {x, y}, a run started on the steady state at ω_j = −a T_r/2 ramps at ω̇_j = a for
/// T_r = `periods` spin periods; over the last `average_periods` (whole periods, so
/// the spin ripple averages out) the mean applied currents minus the mean of the
/// unit's quasi-static (ideal-loop steady) currents at the true rates of those
/// samples, divided by a, is column j of D. `model` gives A for
/// [`RateDerivativeTerm::rate_equivalent`] and, evaluated at every sample's held tilt
/// and spin rate, the reference of [`RateDerivativeTerm::d_held`] (the same runs).
pub fn rate_derivative_term(
    t: &RampTest,
    unit: &Unit,
    model: &CoupledEstimator,
    p: &GridPoint,
) -> Result<RateDerivativeTerm> {
    let cl = &t.closed_loop;
    let tau = std::f64::consts::TAU / p.omega_s;
    let a = t.acceleration;
    let dur = t.periods as f64 * tau;
    let (from, to) = (-0.5 * a * dur, 0.5 * a * dur);
    ensure(to <= t.rate_max, "rate_max", || {
        format!(
            "the ramp reaches {to} rad/s: above `rate_max` = {} (shorten `ramp_periods` or lower `ramp_acceleration`)",
            t.rate_max
        )
    })?;
    ensure(
        t.average_periods >= 1 && t.average_periods < t.periods,
        "average_periods",
        || {
            format!(
                "`average_periods` = {}: must be at least 1 and below `periods` = {}",
                t.average_periods, t.periods
            )
        },
    )?;
    let so = model.coefficients(p.phi_x, p.phi_y, p.omega_s);
    let (mut d, mut d_held) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
    for (j, axis) in [Axis::X, Axis::Y].into_iter().enumerate() {
        // The quasi-static currents along the ramp: the unit's ideal-loop steady map
        // about this axis, exactly quadratic in the rate (docs/coupled.md), from three
        // rates (not the calibrated model: its own error would leak into D).
        let st = |w: f64| -> Result<[f64; 2]> {
            let x = steady_state(
                &unit.truth,
                &Condition {
                    phi_x: p.phi_x,
                    phi_y: p.phi_y,
                    omega_s: p.omega_s,
                    omega_c: axis.direction() * w,
                },
            )
            .map_err(|e| at(p, e))?;
            Ok([x.i_x, x.i_y])
        };
        let (i0, ip, im) = (st(0.0)?, st(to)?, st(from)?);
        let quad = |w: f64| -> [f64; 2] {
            let u = w / to;
            let f = |r: usize| {
                i0[r] + 0.5 * (ip[r] - im[r]) * u + 0.5 * (ip[r] + im[r] - 2.0 * i0[r]) * u * u
            };
            [f(0), f(1)]
        };
        let mut sim = Simulation::at_steady_state(
            unit,
            p,
            axis,
            from,
            cl,
            ChaCha8Rng::seed_from_u64(t.seeds[j]),
        )
        .map_err(|m| at(p, m))?;
        let h = sim.h;
        let n_total = t.periods * cl.steps_per_period;
        let n_avg = t.average_periods * cl.steps_per_period;
        let mut k = 0usize;
        let (mut si, mut sm, mut sh) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        sim.run_with(
            &[Segment::Ramp {
                from,
                to,
                periods: t.periods,
            }],
            &mut |x| {
                if k >= n_total - n_avg {
                    let w = from + a * (k as f64 * h);
                    let m = quad(w);
                    let wv = axis.direction() * w;
                    let mh = model
                        .coefficients(
                            p.phi_x - x.tilt_error.0,
                            p.phi_y - x.tilt_error.1,
                            p.omega_s + x.spin_rate_error,
                        )
                        .currents([wv.x, wv.y]);
                    for r in 0..2 {
                        let i = [x.i_x, x.i_y][r];
                        si[r] += i;
                        sm[r] += m[r];
                        sh[r] += i - mh[r];
                    }
                }
                k += 1;
            },
        )
        .map_err(|m| at(p, m))?;
        for r in 0..2 {
            d[r][j] = (si[r] - sm[r]) / n_avg as f64 / a;
            d_held[r][j] = sh[r] / n_avg as f64 / a;
        }
    }
    let j_design = unit.design.i_rt + 0.5 * unit.design.i_gt;
    let a = so.jacobian([0.0, 0.0]);
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let ainv = [
        [a[1][1] / det, -a[0][1] / det],
        [-a[1][0] / det, a[0][0] / det],
    ];
    let mut re = [[0.0; 2]; 2];
    for r in 0..2 {
        for c in 0..2 {
            re[r][c] = ainv[r][0] * d[0][c] + ainv[r][1] * d[1][c];
        }
    }
    Ok(RateDerivativeTerm {
        rate_equivalent: re,
        d,
        d_held,
        inertia_only: j_design / unit.design.coil_constant(p.phi_x, p.phi_y),
        kappa: j_design / unit.design.h_s(p.omega_s),
    })
}

/// Settings of the closed-loop ramp calibration ([`calibrate_closed_loop`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RampSettings {
    /// The conditions of the ramp tests.
    pub grid: DiscGrid,
    /// Degree in (x, y) of the four ω̇_c surfaces (ΔD is close to
    /// φ² (a + b cos 2λ + c sin 2λ) with a, b, c smooth in the spin rate: degree 3 in
    /// (x, y) leaves room; `deg_xy` must stay below half the number of directions,
    /// whose harmonic it aliases).
    pub deg_xy: usize,
    /// Degree in the spin rate ωs of the four ω̇_c surfaces (below the number of
    /// distinct spin rates of `grid`).
    pub deg_z: usize,
    /// |ω̇_c| of the ramps, a, rad/s².
    pub acceleration: f64,
    /// The length of each ramp, T_r, whole spin periods.
    pub periods: usize,
    /// The whole spin periods averaged at the end of each ramp.
    pub average_periods: usize,
}

impl Default for RampSettings {
    fn default() -> Self {
        RampSettings {
            grid: DiscGrid {
                tilts_deg: vec![0.0, 1.0, 2.0, 3.0, 4.0],
                directions: 8,
                spin_rates: vec![133.52, 157.08, 180.64],
            },
            deg_xy: 3,
            deg_z: 2,
            acceleration: 0.008,
            periods: 100,
            average_periods: 50,
        }
    }
}

impl RampSettings {
    /// Checks the settings; each error ([`RatetableError::RampSettings`]) names the
    /// parameter.
    pub fn check(&self) -> Result<()> {
        let b = ChebBasis {
            deg_xy: self.deg_xy,
            deg_z: self.deg_z,
        };
        ensure(b.is_supported(), "deg_xy", || {
            format!(
                "`deg_xy` = {}, `deg_z` = {}: beyond the supported maximum",
                self.deg_xy, self.deg_z
            )
        })?;
        ensure(
            self.acceleration.is_finite() && self.acceleration > 0.0,
            "acceleration",
            || {
                format!(
                    "`acceleration` = {}: must be positive (rad/s²)",
                    self.acceleration
                )
            },
        )?;
        ensure(
            self.average_periods >= 1 && self.average_periods < self.periods,
            "average_periods",
            || {
                format!(
                    "`average_periods` = {} must be at least 1 and below `periods` = {}",
                    self.average_periods, self.periods
                )
            },
        )?;
        ensure(
            !self.grid.spin_rates.is_empty()
                && self
                    .grid
                    .spin_rates
                    .iter()
                    .all(|w| w.is_finite() && *w > 0.0)
                && self.grid.directions >= 1
                && self
                    .grid
                    .tilts_deg
                    .iter()
                    .all(|t| t.is_finite() && *t >= 0.0),
            "grid",
            || "`grid`: spin rates positive, at least one direction, tilts non-negative".into(),
        )?;
        ensure(
            2 * self.deg_xy < self.grid.directions.max(1) || self.deg_xy == 0,
            "deg_xy",
            || {
                format!(
                    "`deg_xy` = {}: the grid's {} directions alias harmonics from {} on; use at most {}",
                    self.deg_xy,
                    self.grid.directions,
                    self.grid.directions.div_ceil(2),
                    self.grid.directions.saturating_sub(1) / 2
                )
            },
        )?;
        let spins = {
            let mut v: Vec<u64> = self.grid.spin_rates.iter().map(|w| w.to_bits()).collect();
            v.sort_unstable();
            v.dedup();
            v.len()
        };
        ensure(self.deg_z < spins, "deg_z", || {
            format!(
                "`deg_z` = {}: needs more than {} distinct spin rates in `grid`",
                self.deg_z, self.deg_z
            )
        })?;
        let n = self.grid.points().len();
        ensure(n >= b.n_terms(), "grid", || {
            format!(
                "`grid` has {n} conditions; degrees ({}, {}) need at least {}",
                self.deg_xy,
                self.deg_z,
                b.n_terms()
            )
        })?;
        Ok(())
    }
}

/// One ramp condition, A/(rad/s²), rows (i_x, i_y), columns (ω̇_cx, ω̇_cy): D of the
/// closed-loop ramps against the held tilt (what is calibrated) and against the
/// commanded tilt, and by the steady method.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct RampPoint {
    /// The condition's commanded tilt φx, rad.
    pub phi_x: f64,
    /// Its commanded tilt φy, rad.
    pub phi_y: f64,
    /// Its spin rate ωs, rad/s.
    pub omega_s: f64,
    /// D against the held tilt ([`RateDerivativeTerm::d_held`]): what is calibrated.
    pub d_loop: [[f64; 2]; 2],
    /// D against the commanded tilt ([`RateDerivativeTerm::d`]).
    pub d_commanded: [[f64; 2]; 2],
    /// D by the steady method (`gyrowheel_dynamics::steady::rate_derivative_term`).
    pub d_steady: [[f64; 2]; 2],
}

/// What the calibration measured.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RampCalibration {
    /// The conditions in grid order.
    pub points: Vec<RampPoint>,
    /// The largest |surface − measured D| over the grid, A/(rad/s²).
    pub surface_residual_max: f64,
}

/// Runs the ramp tests of `s` on `unit` in the closed loop of `base` (ideal sensors;
/// `s` gives the acceleration, the length and the averaging, replacing those of
/// `base`) and writes the ω̇_c surfaces (degrees of `s`) into `model`, replacing any.
/// `model` supplies the coupled estimator whose A turns D into a rate error (only for
/// the record) and the scaling of the surfaces.
pub fn calibrate_closed_loop(
    s: &RampSettings,
    base: &RampTest,
    unit: &Unit,
    model: &mut CoupledModel,
    observer: &dyn Observer,
) -> Result<RampCalibration> {
    s.check()?;
    let label = std::path::PathBuf::from(&model.data);
    let compile_error = |e: &dyn std::fmt::Display| RatetableError::Calibration {
        path: label.clone(),
        message: format!("the model does not compile: {e}"),
    };
    let est = model.compile(&label).map_err(|e| compile_error(&e))?;
    let t = RampTest {
        acceleration: s.acceleration,
        periods: s.periods,
        average_periods: s.average_periods,
        ..base.clone()
    };
    let grid = s.grid.points();
    observer.start("ramp tests (closed loop)", grid.len() as u64);
    let points: Vec<RampPoint> = grid
        .par_iter()
        .map(|p| -> Result<RampPoint> {
            let term = rate_derivative_term(&t, unit, &est, p)?;
            let d = steady_term(
                &unit.truth,
                &Condition {
                    phi_x: p.phi_x,
                    phi_y: p.phi_y,
                    omega_s: p.omega_s,
                    omega_c: Vector3::zeros(),
                },
                gyrowheel_dynamics::steady::DEFAULT_POINTS,
            )
            .map_err(|e| at(p, e))?;
            observer.inc(1);
            Ok(RampPoint {
                phi_x: p.phi_x,
                phi_y: p.phi_y,
                omega_s: p.omega_s,
                d_loop: term.d_held,
                d_commanded: term.d,
                d_steady: d,
            })
        })
        .collect::<Result<_>>()?;
    observer.finish();
    let at: Vec<[f64; 3]> = points
        .iter()
        .map(|p| [p.phi_x, p.phi_y, p.omega_s])
        .collect();
    // Layout d_xx, d_yx, d_xy, d_yy.
    let vals: Vec<[f64; 4]> = points
        .iter()
        .map(|p| {
            [
                p.d_loop[0][0],
                p.d_loop[1][0],
                p.d_loop[0][1],
                p.d_loop[1][1],
            ]
        })
        .collect();
    let refs: Vec<&[f64]> = vals.iter().map(|v| &v[..]).collect();
    let basis = ChebBasis {
        deg_xy: s.deg_xy,
        deg_z: s.deg_z,
    };
    let surfaces =
        crate::coupled::extension_surfaces(model, Some(basis), &at, &refs, &EXT_NAMES[N_ZCOEF..])?;
    let surface_residual_max = surfaces.iter().map(|x| x.residual_max).fold(0.0, f64::max);
    model.rate_derivative_surfaces = surfaces;
    model.rate_derivative_degrees = Some((s.deg_xy, s.deg_z));
    // the envelope of the ω̇_c input: the ramps' acceleration
    model.omega_dot_max = Some(s.acceleration);
    model.settings.rate_derivative_term = Some(ModelTerm::Ramp {
        acceleration: s.acceleration,
        periods: s.periods,
        average_periods: s.average_periods,
        conditions: points.len(),
        degrees: (s.deg_xy, s.deg_z),
    });
    model
        .compile_extended(&label)
        .map_err(|e| compile_error(&e))?;
    Ok(RampCalibration {
        points,
        surface_residual_max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_refused_by_name() {
        assert!(RampSettings::default().check().is_ok());
        let bad = |f: &dyn Fn(&mut RampSettings), name: &str| {
            let mut s = RampSettings::default();
            f(&mut s);
            let e = s.check().unwrap_err();
            assert!(
                matches!(&e, RatetableError::RampSettings { field, .. } if field == name),
                "{name}: {e}"
            );
            assert!(e.to_string().starts_with("ramp settings: "), "{e}");
        };
        bad(&|s| s.acceleration = 0.0, "acceleration");
        bad(&|s| s.average_periods = 100, "average_periods");
        bad(&|s| s.deg_xy = 11, "deg_xy");
        bad(&|s| s.deg_xy = 4, "deg_xy");
        bad(&|s| s.grid.spin_rates.clear(), "grid");
        bad(&|s| s.deg_z = 3, "deg_z");
        bad(
            &|s| {
                s.deg_xy = 7;
                s.deg_z = 0;
                s.grid.directions = 16;
                s.grid.tilts_deg = vec![0.0, 1.0];
                s.grid.spin_rates = vec![150.0];
            },
            "grid",
        );
    }
}
