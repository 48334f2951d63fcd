//! The ω̇_c term of the coupled model calibrated in the closed loop: ramp tests on the
//! rate table.
//!
//! The steady method gives the ω̇_c term of the held motion, D = ∂ī/∂ω̇_c ≈ J/k_c(φ)
//! (`gyrowheel_dynamics::steady::rate_derivative_term`). A ramp at constant ω̇_c in the
//! closed loop, its mean currents less the quasi-static currents at the *commanded*
//! tilt, gives more: D + ΔD with ΔD growing as φ² (docs/coupled.md: 0.4 %, 3–5 % and
//! 11–21 % of the diagonal at 0.5°, 2° and 4°, an off-diagonal of the same order). That
//! excess is the loop's tracking error: during a ramp the held tilt departs from the
//! commanded one in proportion to ω̇, and the currents follow the tilt. Taken against
//! the quasi-static currents at the tilt the loop holds
//! ([`super::RateDerivativeTerm::d_held`], from the same ramps), the ramp
//! gives the steady method's D to 0.15 %, and that is the D an estimator that reads the
//! tilt pick-offs needs (the slew of docs/coupled.md confirms it). This module runs the
//! ramp tests in the closed-loop simulation, one pair (about x_c and y_c) per
//! condition of a disc grid, and fits the held-tilt D as Chebyshev surfaces of their
//! own degrees (the grid can be coarser than the steady calibration's) into the model
//! file, in place of the steady method's ω̇_c surfaces: the calibration a lab makes
//! with its own loop.
//!
//! Deterministic: ideal sensors, no random number enters; rayon runs the conditions
//! and collects them in grid order.
use super::{rate_derivative_term, CoupledLoopSettings};
use crate::error::{ensure_setting, Result};
use crate::kit::grid::DiscGrid;
use crate::kit::progress::Progress;
use gyrowheel_dynamics::steady::{rate_derivative_term as steady_term, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::file::{CoupledModel, RateDerivativeTerm};
use gyrowheel_estimator::coupled::{ChebBasis, EXT_NAMES, N_ZCOEF};
use gyrowheel_ratetable::coupled::extension_surfaces;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of the closed-loop ramp calibration.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RampSettings {
    /// The conditions of the ramp tests.
    pub grid: DiscGrid,
    /// Degrees of the four ω̇_c surfaces (ΔD is close to φ² (a + b cos 2λ + c sin 2λ)
    /// with a, b, c smooth in the spin rate: degree 3 in (x, y) leaves room; `deg_xy`
    /// must stay below half the number of directions, whose harmonic it aliases).
    pub deg_xy: usize,
    /// Degree of the surfaces in the spin rate (z).
    pub deg_z: usize,
    /// |ω̇_c| of the ramps, rad/s², their length and the whole spin periods averaged at
    /// their end.
    pub acceleration: f64,
    /// The ramps' length, spin periods.
    pub periods: usize,
    /// The whole spin periods averaged at the ramps' end.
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
    /// Checks the settings; each error names the parameter.
    pub fn check(&self) -> Result<()> {
        let b = ChebBasis {
            deg_xy: self.deg_xy,
            deg_z: self.deg_z,
        };
        ensure_setting!(
            b.is_supported(),
            "deg_xy",
            "`deg_xy` = {}, `deg_z` = {}: beyond the supported maximum",
            self.deg_xy,
            self.deg_z
        );
        ensure_setting!(
            self.acceleration.is_finite() && self.acceleration > 0.0,
            "acceleration",
            "`acceleration` = {}: must be positive (rad/s²)",
            self.acceleration
        );
        ensure_setting!(
            self.average_periods >= 1 && self.average_periods < self.periods,
            "average_periods",
            "`average_periods` = {} must be at least 1 and below `periods` = {}",
            self.average_periods,
            self.periods
        );
        ensure_setting!(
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
            "`grid`: spin rates positive, at least one direction, tilts non-negative"
        );
        ensure_setting!(
            2 * self.deg_xy < self.grid.directions.max(1) || self.deg_xy == 0,
            "deg_xy",
            "`deg_xy` = {}: the grid's {} directions alias harmonics from {} on; use at most {}",
            self.deg_xy,
            self.grid.directions,
            self.grid.directions.div_ceil(2),
            self.grid.directions.saturating_sub(1) / 2
        );
        let spins = {
            let mut v: Vec<u64> = self.grid.spin_rates.iter().map(|w| w.to_bits()).collect();
            v.sort_unstable();
            v.dedup();
            v.len()
        };
        ensure_setting!(
            self.deg_z < spins,
            "deg_z",
            "`deg_z` = {}: needs more than {} distinct spin rates in `grid`",
            self.deg_z,
            self.deg_z
        );
        let n = self.grid.points().len();
        ensure_setting!(
            n >= b.n_terms(),
            "grid",
            "`grid` has {n} conditions; degrees ({}, {}) need at least {}",
            self.deg_xy,
            self.deg_z,
            b.n_terms()
        );
        Ok(())
    }
}

/// One ramp condition, A/(rad/s²), rows (i_x, i_y), columns (ω̇_cx, ω̇_cy): D of the
/// closed-loop ramps against the held tilt (what is calibrated) and against the
/// commanded tilt, and by the steady method.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct RampPoint {
    /// The condition's tilt φx, rad.
    pub phi_x: f64,
    /// The condition's tilt φy, rad.
    pub phi_y: f64,
    /// The condition's spin rate ωs, rad/s.
    pub omega_s: f64,
    /// D of the closed-loop ramps against the held tilt (what is calibrated), A/(rad/s²).
    pub d_loop: [[f64; 2]; 2],
    /// D of the closed-loop ramps against the commanded tilt, A/(rad/s²).
    pub d_commanded: [[f64; 2]; 2],
    /// D by the steady method, A/(rad/s²).
    pub d_steady: [[f64; 2]; 2],
}

/// What the calibration measured.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RampCalibration {
    /// Every ramp condition's D, in grid order.
    pub points: Vec<RampPoint>,
    /// The largest |surface − measured D| over the grid, A/(rad/s²).
    pub surface_residual_max: f64,
}

/// Runs the ramp tests of `s` on `unit` in the closed loop (ideal sensors, the loop of
/// [`CoupledLoopSettings::default`]) and writes the ω̇_c surfaces (degrees of `s`)
/// into `model`, replacing any. `model` supplies the coupled estimator whose A turns
/// D into a rate error (only for the record) and the scaling of the surfaces.
pub fn calibrate_closed_loop(
    s: &RampSettings,
    unit: &Unit,
    model: &mut CoupledModel,
    progress: &dyn Progress,
) -> Result<RampCalibration> {
    s.check()?;
    let label = std::path::PathBuf::from(&model.data);
    let est = model.compile(&label)?;
    let cl = CoupledLoopSettings {
        ramp_acceleration: s.acceleration,
        ramp_periods: s.periods,
        ramp_average_periods: s.average_periods,
        ..CoupledLoopSettings::default()
    };
    let grid = s.grid.points();
    progress.start("ramp tests (closed loop)", grid.len() as u64);
    let points: Vec<RampPoint> = grid
        .par_iter()
        .map(|p| -> Result<RampPoint> {
            let t = rate_derivative_term(&cl, unit, &est, p)?;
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
            .map_err(|e| crate::StudyError::solve(format!("ramp condition {p:?}"), e))?;
            progress.inc(1);
            Ok(RampPoint {
                phi_x: p.phi_x,
                phi_y: p.phi_y,
                omega_s: p.omega_s,
                d_loop: t.d_held,
                d_commanded: t.d,
                d_steady: d,
            })
        })
        .collect::<Result<_>>()?;
    progress.finish();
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
    let surfaces = extension_surfaces(model, Some(basis), &at, &refs, &EXT_NAMES[N_ZCOEF..])?;
    let surface_residual_max = surfaces.iter().map(|x| x.residual_max).fold(0.0, f64::max);
    model.rate_derivative_surfaces = surfaces;
    model.rate_derivative_degrees = Some((s.deg_xy, s.deg_z));
    // the envelope of the ω̇_c input: the ramps' acceleration
    model.omega_dot_max = Some(s.acceleration);
    model.settings.rate_derivative_term = Some(RateDerivativeTerm::Ramp {
        acceleration: s.acceleration,
        periods: s.periods,
        average_periods: s.average_periods,
        conditions: points.len(),
        degrees: (s.deg_xy, s.deg_z),
    });
    model.compile_extended(&label)?;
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
            let e = s.check().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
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
