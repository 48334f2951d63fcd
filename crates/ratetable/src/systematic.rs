//! Systematic errors of the rate table and the mount (beyond the paper; docs/lab.md,
//! "Systematic errors"): found where the data show them, bounded where they cannot.
//!
//! The unit reads, at a tilt (φx, φy) of its spin axis n ≈ (φy, −φx, 1), the
//! gyroscopic torque h_s ω × n of the case rate ω (model.md §6, Eq. 13): the
//! currents i_y and i_x respond to
//!
//!   ω_x,eff = ω_x − φy ω_z,   ω_y,eff = ω_y + φx ω_z,
//!
//! so a rate ω_z about the spin axis reads, at a tilt, as a transverse rate.
//!
//! * **Mount yaw** γ (about z_c): a test about x_c turns at ω (cos γ, sin γ, 0), about
//!   y_c at ω (−sin γ, cos γ, 0). Eq. (20) gets k/cos γ and, through the response to
//!   the other transverse rate, a first-order error. The responses of (i_x, i_y) to
//!   pure ω_x and ω_y follow from both mounts' slopes by undoing the rotation
//!   ([`correct_yaw`]); at zero tilt the unit's symmetry makes the true cross responses
//!   vanish, so the cross slopes measure tan γ ([`crate::diagnostics`]).
//! * **Table-rate scale error** s (indicated = (1 + s) × true): k and δ come out × (1 + s)
//!   at every condition, a rate error s·ω at the rate ω ([`scale_error`]); no test of
//!   the unit alone can tell it from k (the unit has no absolute rate reference that
//!   the lab's scale does not also scale: docs/lab.md). An independent measurement of
//!   the table's rate (the raw file's `measured_rate`) does: [`estimate_scale`].
//! * **Axis tilt** ε toward the spin axis (the table axis in the case frame
//!   (cos ε, 0, −sin ε) about x_c, pitch ε_y; (0, cos ε, sin ε) about y_c, roll ε_x,
//!   the convention of [`crate::lab::Misalignment`]): ω_z = −ε_y ω about x_c and ε_x ω
//!   about y_c, so k_ty comes out / (1 + φy ε_y) and k_tx / (1 + φx ε_x): a rate error
//!   ≈ φ ε ω ([`tilt_error`]). Turning the unit 180° about z_c on the fixture keeps the
//!   rate about the case axis and reverses ω_z (the fixture's error stays with the
//!   fixture): the turned tests give k / (1 − φ ε), so the ratio of the two slopes at
//!   one condition is ≈ 1 + 2 φ ε ([`estimate_tilt`]) and each test's rate can be put
//!   back to what the unit saw, ω (1 ± φ ε) ([`correct_tilt`]). Reversing the spin
//!   flips h_s and so the wanted response and the error together: it reveals neither
//!   ε nor s.
use crate::fit::{fit_line, groups, FitRow};
use crate::raw::{Axis, RawProcedure, RawRow};
use nalgebra::{Rotation3, Vector3};
use serde::Serialize;

/// The rate error of a table-rate scale error s at the largest rate ω_max: |s| ω_max
/// (k and δ absorb (1 + s), so the calibrated rate is off by s ω), rad/s.
pub fn scale_error(scale: f64, omega_max: f64) -> f64 {
    scale.abs() * omega_max
}

/// The rate error of a table axis tilted by ε toward the spin axis at the largest
/// tilt φ_max and rate ω_max: |ε| φ_max ω_max (the spin-axis component ε ω read as a
/// transverse rate φ ε ω and absorbed into k), rad/s.
pub fn tilt_error(tilt: f64, phi_max: f64, omega_max: f64) -> f64 {
    tilt.abs() * phi_max * omega_max
}

/// The table specification a rate-error budget needs (the errors the plain campaign
/// cannot reveal): half the budget each to the scale error and the axis tilt, through
/// [`scale_error`] and [`tilt_error`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TableSpec {
    /// The rate error the two errors together may cost, rad/s.
    pub budget: f64,
    /// The largest table rate of the calibration, rad/s.
    pub omega_max: f64,
    /// The largest tilt of the calibration, rad.
    pub phi_max: f64,
    /// |s| at most (relative).
    pub scale_max: f64,
    /// The axis tilt toward the spin axis at most, rad.
    pub tilt_max: f64,
}

impl TableSpec {
    /// The specification for `budget` (rad/s) at `omega_max` (rad/s) and `phi_max` (rad).
    pub fn for_budget(budget: f64, omega_max: f64, phi_max: f64) -> TableSpec {
        TableSpec {
            budget,
            omega_max,
            phi_max,
            scale_max: 0.5 * budget / omega_max,
            tilt_max: 0.5 * budget / (phi_max * omega_max),
        }
    }

    /// One line for people: "|scale error| <= X and axis tilt toward the spin axis <= Y mrad".
    pub fn describe(&self) -> String {
        format!(
            "|table-rate scale error| <= {:.1e} and table axis tilt toward the spin axis <= {:.2} mrad (each costing at most {:.1e} rad/s: s x {:.3} rad/s, tilt x {:.4} rad x {:.3} rad/s)",
            self.scale_max,
            1e3 * self.tilt_max,
            0.5 * self.budget,
            self.omega_max,
            self.phi_max,
            self.omega_max
        )
    }
}

/// The largest table rate and the largest tilt magnitude of raw tests (rad/s, rad).
pub fn extent(rows: &[RawRow]) -> (f64, f64) {
    rows.iter().fold((0.0f64, 0.0f64), |(w, p), r| {
        (w.max(r.table_rate.abs()), p.max(r.phi_x.hypot(r.phi_y)))
    })
}

/// The largest tilt magnitude of fitted conditions, rad.
pub fn phi_max(fits: &[FitRow]) -> f64 {
    fits.iter()
        .fold(0.0f64, |p, f| p.max(f.phi_x.hypot(f.phi_y)))
}

/// The yaw (rad) above which `fit` corrects the mount yaw and warns: below it the yaw
/// costs less than 1e-8 rad/s at the design's rates (docs/lab.md).
pub const YAW_THRESHOLD: f64 = 1e-5;

/// The fits with the mount's yaw γ undone (module documentation). With both mounts'
/// slopes at a condition, S = [[cross_x, 1/k_tx], [−1/k_ty, cross_y]] (columns: the
/// test about x_c, about y_c; rows: d i_x/dω, d i_y/dω) is A R(γ) with A the responses
/// to pure (ω_x, ω_y), so A = S R(γ)ᵀ:
///
///   k_tx' = 1/(cos γ / k_tx + sin γ cross_x),  k_ty' = 1/(cos γ / k_ty + sin γ cross_y),
///   cross_x' = cos γ cross_x − sin γ / k_tx,  cross_y' = cos γ cross_y − sin γ / k_ty,
///
/// and δ' = δ k'/k (the zero-rate currents do not depend on the mount). `yaw` in rad
/// (atan of [`crate::FitDiagnostics::yaw`], which measures tan γ). The residuals and
/// counts are kept.
pub fn correct_yaw(fits: &[FitRow], yaw: f64) -> Vec<FitRow> {
    if yaw == 0.0 {
        return fits.to_vec();
    }
    let (s, c) = yaw.sin_cos();
    fits.iter()
        .map(|f| {
            let k_tx = 1.0 / (c / f.k_tx + s * f.cross_x);
            let k_ty = 1.0 / (c / f.k_ty + s * f.cross_y);
            FitRow {
                k_tx,
                k_ty,
                delta_rex: f.delta_rex * k_ty / f.k_ty,
                delta_rey: f.delta_rey * k_tx / f.k_tx,
                cross_x: c * f.cross_x - s / f.k_tx,
                cross_y: c * f.cross_y - s / f.k_ty,
                ..*f
            }
        })
        .collect()
}

/// The table-rate scale error from the independently measured rates: the indicated
/// rate regressed on the measured one through the origin, 1 + s = Σ ω_ind ω_m / Σ ω_m².
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScaleEstimate {
    /// The scale error s (relative).
    pub scale: f64,
    /// Its standard error.
    pub se: f64,
    /// Tests with a measured rate.
    pub tests: usize,
}

/// [`ScaleEstimate`] of the tests with a finite measured rate; `None` with fewer than
/// two or no rate that is not zero.
pub fn estimate_scale(rows: &[RawRow], procedure: &RawProcedure) -> Option<ScaleEstimate> {
    let pairs: Vec<(f64, f64)> = rows
        .iter()
        .zip(&procedure.measured_rate)
        .filter(|(_, m)| m.is_finite())
        .map(|(r, &m)| (r.table_rate, m))
        .collect();
    let smm: f64 = pairs.iter().map(|(_, m)| m * m).sum();
    if pairs.len() < 2 || !(smm > 0.0) {
        return None;
    }
    let g = pairs.iter().map(|(w, m)| w * m).sum::<f64>() / smm;
    let ss: f64 = pairs.iter().map(|(w, m)| (w - g * m).powi(2)).sum();
    Some(ScaleEstimate {
        scale: g - 1.0,
        se: (ss / (pairs.len() - 1) as f64 / smm).sqrt(),
        tests: pairs.len(),
    })
}

/// The tests with the scale error undone: each recorded rate / (1 + s).
pub fn correct_scale(rows: &[RawRow], scale: f64) -> Vec<RawRow> {
    rows.iter()
        .map(|r| RawRow {
            table_rate: r.table_rate / (1.0 + scale),
            ..*r
        })
        .collect()
}

/// The axis tilt toward the spin axis from the turned tests: at each condition and
/// axis with upright and turned tests (two distinct rates each), ρ = k_turned/k_upright − 1
/// ≈ 2 φ ε (φ = φy about x_c, φx about y_c); ε by least squares over those, per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TiltEstimate {
    /// Pitch ε_y (tilt of the x_c test's axis toward z_c, [`crate::lab::Misalignment`]'s
    /// `y`), rad (NaN when no condition has φy ≠ 0).
    pub pitch: f64,
    /// Its standard error, rad.
    pub pitch_se: f64,
    /// The condition-axes (upright and turned pairs) that gave it.
    pub pitch_pairs: usize,
    /// Roll ε_x (the y_c test's axis, `x`), rad, likewise from φx.
    pub roll: f64,
    /// Its standard error, rad.
    pub roll_se: f64,
    /// The condition-axes that gave it.
    pub roll_pairs: usize,
}

impl TiltEstimate {
    /// The estimate if it has both parts, or 0 for a part that cannot be estimated.
    pub fn or_zero(&self) -> (f64, f64) {
        let z = |v: f64| if v.is_finite() { v } else { 0.0 };
        (z(self.pitch), z(self.roll))
    }
}

/// [`TiltEstimate`] of raw tests with their `turn` column; `None` when no condition
/// has both upright and turned tests on an axis.
pub fn estimate_tilt(rows: &[RawRow], procedure: &RawProcedure) -> Option<TiltEstimate> {
    if !procedure.any_turned() {
        return None;
    }
    // (φ, ρ) per axis
    let mut pts: [Vec<(f64, f64)>; 2] = [Vec::new(), Vec::new()];
    for g in groups(rows) {
        for (ai, axis) in [Axis::X, Axis::Y].into_iter().enumerate() {
            let slope = |turned: bool| -> Option<f64> {
                let sel: Vec<&RawRow> = g
                    .iter()
                    .filter(|&&i| rows[i].axis == axis && procedure.is_turned(i) == turned)
                    .map(|&i| &rows[i])
                    .collect();
                let u: Vec<f64> = sel
                    .iter()
                    .map(|r| if axis == Axis::X { -r.i_y } else { r.i_x })
                    .collect();
                let w: Vec<f64> = sel.iter().map(|r| r.table_rate).collect();
                fit_line(&u, &w).map(|f| f.k)
            };
            if let (Some(up), Some(turned)) = (slope(false), slope(true)) {
                let r = &rows[g[0]];
                let phi = if axis == Axis::X { r.phi_y } else { r.phi_x };
                pts[ai].push((phi, turned / up - 1.0));
            }
        }
    }
    if pts.iter().all(|p| p.is_empty()) {
        return None;
    }
    let solve = |p: &[(f64, f64)]| -> (f64, f64, usize) {
        let spp: f64 = p.iter().map(|(f, _)| f * f).sum();
        if !(spp > 0.0) {
            return (f64::NAN, f64::NAN, 0);
        }
        let e = p.iter().map(|(f, r)| f * r).sum::<f64>() / (2.0 * spp);
        let ss: f64 = p.iter().map(|(f, r)| (r - 2.0 * f * e).powi(2)).sum();
        let se = if p.len() > 1 {
            (ss / (p.len() - 1) as f64).sqrt() / (2.0 * spp.sqrt())
        } else {
            f64::NAN
        };
        // the conditions that inform it (φ ≠ 0); the others only check the ratio is 1
        (e, se, p.iter().filter(|(f, _)| *f != 0.0).count())
    };
    let (pitch, pitch_se, pitch_pairs) = solve(&pts[0]);
    let (roll, roll_se, roll_pairs) = solve(&pts[1]);
    Some(TiltEstimate {
        pitch,
        pitch_se,
        pitch_pairs,
        roll,
        roll_se,
        roll_pairs,
    })
}

/// The tests with the axis tilt undone: each recorded rate replaced by the one the
/// unit read, ω (1 + τ φy ε_y) about x_c and ω (1 + τ φx ε_x) about y_c, τ = +1 upright
/// and −1 turned (module documentation). Tests about the diagonal are kept.
pub fn correct_tilt(
    rows: &[RawRow],
    procedure: &RawProcedure,
    pitch: f64,
    roll: f64,
) -> Vec<RawRow> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            let tau = if procedure.is_turned(i) { -1.0 } else { 1.0 };
            let f = match r.axis {
                Axis::X => 1.0 + tau * r.phi_y * pitch,
                Axis::Y => 1.0 + tau * r.phi_x * roll,
                Axis::XY => 1.0,
            };
            RawRow {
                table_rate: r.table_rate * f,
                ..*r
            }
        })
        .collect()
}

/// The estimated table and mount errors as one correction of the true case-frame rate
/// of a test, for calibrations that use the whole rate vector (the coupled estimator):
/// ω_c = M d ω_ind / (1 + s), M = R_z(yaw) R_y(pitch) R_x(roll) upright and
/// R_z(yaw) R_y(−pitch) R_x(−roll) turned (the convention of [`crate::lab`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct MountCorrection {
    /// Table-rate scale error s.
    pub scale: f64,
    /// Yaw γ about z_c, rad.
    pub yaw: f64,
    /// Pitch ε_y, rad.
    pub pitch: f64,
    /// Roll ε_x, rad.
    pub roll: f64,
}

impl MountCorrection {
    /// The case-frame rate of a test about `axis` at the recorded `rate`.
    pub fn rate_vector(&self, axis: Axis, rate: f64, turned: bool) -> Vector3<f64> {
        let t = if turned { -1.0 } else { 1.0 };
        let m = Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), t * self.pitch)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), t * self.roll);
        m * axis.direction() * (rate / (1.0 + self.scale))
    }
}

/// The fit of Eq. (20) with the systematic errors the data reveal estimated and (with
/// `correct`) corrected: the scale error from measured rates and the axis tilt from
/// turned tests on the tests, then the fit, its diagnostics, and the mount yaw (above
/// [`YAW_THRESHOLD`]) on the fits. Without procedure columns and with a yaw below the
/// threshold the fits are exactly those of [`crate::RawData::fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct Corrected {
    /// The tests as fitted (corrected for scale and tilt when asked and revealed).
    pub rows: Vec<RawRow>,
    /// The fits (corrected for the yaw when asked and above the threshold).
    pub fits: Vec<FitRow>,
    /// The diagnostics of `rows` and their fits before the yaw correction (the yaw
    /// there is the one estimated).
    pub diagnostics: crate::FitDiagnostics,
    /// The scale error, when the data have measured rates.
    pub scale: Option<ScaleEstimate>,
    /// Whether the tests were corrected for it.
    pub scale_corrected: bool,
    /// The axis tilt, when the data have turned tests.
    pub tilt: Option<TiltEstimate>,
    /// Whether the tests were corrected for it.
    pub tilt_corrected: bool,
    /// γ = atan(diagnostics.yaw), rad (NaN without a zero-tilt condition).
    pub yaw: f64,
    /// Whether the fits were corrected for it.
    pub yaw_corrected: bool,
}

/// [`Corrected`] of raw tests and their procedure columns.
pub fn fit_corrected(
    data: &crate::RawData,
    procedure: &RawProcedure,
    correct: bool,
) -> Result<Corrected, crate::RatetableError> {
    let mut rows = data.rows.clone();
    let scale = estimate_scale(&rows, procedure);
    let scale_corrected = scale.is_some() && correct;
    if let (Some(e), true) = (&scale, scale_corrected) {
        rows = correct_scale(&rows, e.scale);
    }
    let tilt = estimate_tilt(&rows, procedure);
    let tilt_corrected = tilt.is_some() && correct;
    if let (Some(t), true) = (&tilt, tilt_corrected) {
        let (pitch, roll) = t.or_zero();
        rows = correct_tilt(&rows, procedure, pitch, roll);
    }
    let fitted = crate::RawData {
        path: data.path.clone(),
        rows,
        lines: data.lines.clone(),
    };
    let mut fits = fitted.fit()?;
    let diagnostics = crate::diagnose(&fitted.rows, &fits);
    let yaw = diagnostics.yaw.atan();
    let yaw_corrected = yaw.abs() > YAW_THRESHOLD && correct;
    if yaw_corrected {
        fits = correct_yaw(&fits, yaw);
    }
    Ok(Corrected {
        rows: fitted.rows,
        fits,
        diagnostics,
        scale,
        scale_corrected,
        tilt,
        tilt_corrected,
        yaw,
        yaw_corrected,
    })
}

impl Corrected {
    /// The estimated errors as a [`MountCorrection`] of the rate vectors (those
    /// corrected; zero for the others).
    pub fn mount_correction(&self) -> MountCorrection {
        let (pitch, roll) = match (&self.tilt, self.tilt_corrected) {
            (Some(t), true) => t.or_zero(),
            _ => (0.0, 0.0),
        };
        MountCorrection {
            scale: match (&self.scale, self.scale_corrected) {
                (Some(e), true) => e.scale,
                _ => 0.0,
            },
            yaw: if self.yaw_corrected { self.yaw } else { 0.0 },
            pitch,
            roll,
        }
    }
}
