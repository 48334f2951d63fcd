//! What the coupled calibration's data say about its noise, its systematic errors and
//! its accuracy (beyond the paper; docs/lab.md, docs/coupled.md): the coupled
//! estimator's counterpart of [`crate::diagnostics`] and of the networks' accuracy
//! estimate.
//!
//! **Diagnostics** ([`diagnose`]), from the per-condition second-order fits of
//! [`crate::coupled::fit_conditions`] (6 regressors f(ω) = (1, ωx, ωy, ωx², ωy², ωx ωy)
//! per current, n tests per condition):
//!
//! * the residual RMS of i_x and i_y per condition, and the current noise that
//!   condition alone implies, σ_c² = (SS_x + SS_y) / (2 (n − 6));
//! * the campaign's current noise pooled over conditions and currents,
//!   σ̂² = Σ SS / Σ 2 (n − 6) (on a simulated ideal table the form is exact and σ̂ is
//!   round-off, ~1e-15 A);
//! * through the coupled estimator, the 1σ rate error that noise implies at each
//!   condition: with G = (XᵀX)⁻¹ of the condition's design, a current error
//!   δi_k(ω) = f(ω)ᵀ δc_k has variance σ̂² f(ω)ᵀ G f(ω), and the rate read is off by
//!   δω = −J(ω)⁻¹ δi (J = ∂i/∂ω), per component σ̂ √(fᵀGf) ‖row of J⁻¹‖, at the corners
//!   and the axis ends of the rate square ±ω_max (before the surfaces' smoothing over
//!   the conditions, so a conservative per-condition figure);
//! * the mount's yaw γ: the table's rate arrives rotated by γ about the spin axis, so
//!   at zero tilt (where the rate gain is a pure cross-coupling, a_xx = a_yy = 0 on a
//!   true mount) tan γ = a_xx / a_xy = −a_yy / a_yx; `yaw` is the mean of the two over
//!   the zero-tilt conditions, the same reading as the paper fit's zero-tilt cross
//!   slopes ([`crate::diagnostics`]). The coupled estimator reads the rate *vector*,
//!   so an uncorrected yaw costs |γ| ω_max on the other axis (docs/plan.md).
//!
//! **Accuracy estimate** ([`accuracy`]): the worst rate error of the calibrated
//! estimator, both rates at once over its envelope (its random conditions and its
//! extremes), as √(interpolation² + noise² + yaw²), a central value with a band:
//!
//! * *interpolation*: twice ([`ALIASING_FACTOR`]) the held-out error: every condition
//!   held out of the Chebyshev surfaces in turn (the
//!   least-squares leave-one-out identity r_i/(1 − h_i), h the surface fit's hat
//!   diagonal, κ̂ kept), the held-out condition's own second-order fit taken as its
//!   truth, its currents inverted through the held-out prediction at the 8 points of
//!   the rate square. Each such error carries the condition's own noise, of 1σ
//!   σ̂ √(fᵀGf/(1 − h)) ‖row of J⁻¹‖; an error counts as interpolation only above 5 of
//!   those σ and then as √(d² − s²); the part is the largest of these, or the pooled
//!   RMS √(mean(d² − s²)) if that is larger; a held-out condition sees the surfaces'
//!   error at the grid's conditions, where the part the grid aliases vanishes, and
//!   between them the error is up to twice that (the aliasing bound of an
//!   interpolating fit, [`accuracy`]); the Lebesgue function of the fit is reported
//!   beside it (the looser bound (1 + Λ) × the held-out error);
//! * *noise*: a parametric bootstrap: `draws` copies of the raw tests with
//!   N(0, σ̂²) added to every test's i_x and i_y (seeded), each calibrated again
//!   exactly as the model was (per-condition fits, surfaces, κ̂'s search), and
//!   compared with the model (its own currents as the truth) on `conditions` random
//!   conditions of its envelope with both rates uniform in ±ω_max *and* on the
//!   envelope's extremes ([`envelope_extremes`]: the rim tilt at 96 directions × the
//!   spin-rate ends × the rate square's 8 boundary points), where the surfaces'
//!   leverage, and so their noise, is largest (about three times the noise error of
//!   random conditions, which seldom reach that corner). The chain is linear in the
//!   noise apart from κ̂, so the difference of a noisier calibration and the model is
//!   distributed as that of the model and the truth: the campaign's own worst error
//!   is one more draw of the per-draw worst differences W_d. The part is their
//!   geometric mean exp(mean ln W_d), the central value;
//!
//! **The band** ([`AccuracyBand`], recorded in the model file and the JSON): the true
//! worst error lies in [low, high], √(interpolation_low² + noise_low² + yaw²) to
//! √(interpolation_high² + noise_high² + yaw²):
//!
//! * noise: the 80 % prediction interval of one more draw of a log-normal W from D
//!   draws, exp(mean ln W ± t₀.₉(D − 1) s √(1 + 1/D)), s the draws' standard
//!   deviation of ln W and t₀.₉ Student's 90 % quantile ([`student_t_90`]): the
//!   same 10th–90th percentiles as the networks' band (`gaann::accuracy_band`);
//! * interpolation: from the surfaces' own (in-sample) error at the grid's
//!   conditions, which are part of the envelope (each counted above 5 of its σ, its
//!   noise being (1 − h) of the held-out one's), to the Lebesgue inequality's bound
//!   (1 + Λ) × the held-out error.
//!
//! The decision on a requirement is the record's that [`record`] writes
//! ([`AccuracyRecord::decide`](gyrowheel_estimator::coupled::file::AccuracyRecord::decide), the three-way rule shared with the
//! networks, `gyrowheel_estimator::model::decide_band`): met when high ≤ R, not met
//! when low > R, undecided otherwise, naming the dwell factor (the noise part falling
//! as its square root) that would decide it;
//! * *yaw*: |γ̂| ω_max (zero when the data have no zero-tilt condition); for a model
//!   whose yaw was corrected ([`crate::coupled::calibrate_with`], [`diagnose_calibration`])
//!   the yaw its corrected fits still show × ω_max, and the bootstrap reads and undoes
//!   the yaw again in every draw, so the yaw estimate's noise is in the noise part.
//!
//! What it cannot see: the table-rate scale error and the tilt of the table axis
//! toward the spin axis are linear in the rate and absorbed into the coefficients
//! (docs/lab.md, docs/plan.md); `crate::systematic::TableSpec` states what a target needs.
//!
//! Randomness: ChaCha8 ([`crate::lab::lab_rng`]) on the given seed, stream
//! [`BOOTSTRAP_STREAM`] + d for draw d, [`CONDITION_STREAM`] for the evaluation
//! conditions, drawn serially: a seed fixes every number.
use crate::coupled::{
    calibrate_with, group, test_rate, zero_tilt_yaw, ConditionFit, CoupledCalibration,
    SurfaceSettings, YawCorrection, YawReading,
};
use crate::error::RatetableError;
use crate::lab::lab_rng;
use crate::raw::RawData;
use crate::systematic::MountCorrection;
use gyrowheel_estimator::coupled::file::{AccuracyBand, CoupledModel};
use gyrowheel_estimator::coupled::{ChebBasis, Scaling, SecondOrder, MAX_TERMS, N_COEF};
use gyrowheel_estimator::{RateEstimator, Telemetry};
use nalgebra::{DMatrix, Matrix2};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Stream of the bootstrap's current noise (draw d uses this + d).
pub const BOOTSTRAP_STREAM: u64 = 1 << 62 | 0x100;
/// Stream of the evaluation conditions.
pub const CONDITION_STREAM: u64 = 1 << 62 | 0xC0;
/// The surfaces' error between the grid's conditions against what a held-out
/// condition shows: the aliasing bound of an interpolating fit (module documentation,
/// [`accuracy`]).
pub const ALIASING_FACTOR: f64 = 2.0;

/// The diagnostics of one condition of the coupled fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CoupledConditionDiagnostics {
    /// Case-frame tilt φx of the condition, rad.
    pub phi_x: f64,
    /// Case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// Tests at this condition.
    pub n: usize,
    /// Residual RMS of the fit of i_x and of i_y, A.
    pub residual_rms: [f64; 2],
    /// The current noise this condition alone implies, A (NaN when n ≤ 6).
    pub sigma_current: f64,
    /// 1σ rate error of this condition's fit from the pooled noise, through the
    /// coupled estimator, worst over the rate square and the two rates, rad/s.
    pub rate_sd: f64,
}

/// The coupled calibration's diagnostics (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoupledDiagnostics {
    /// Per condition, in the order of [`crate::coupled::fit_conditions`].
    pub conditions: Vec<CoupledConditionDiagnostics>,
    /// The current noise pooled over the conditions and both currents, A.
    pub sigma_current: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// Largest per-condition 1σ rate error, rad/s.
    pub rate_sd_max: f64,
    /// RMS of the per-condition 1σ rate errors, rad/s.
    pub rate_sd_rms: f64,
    /// The largest table rate of the data, rad/s (ω_max).
    pub rate_max: f64,
    /// The mount's yaw γ̂ from the zero-tilt conditions, rad (NaN without a zero
    /// tilt).
    pub yaw: f64,
    /// Its standard deviation over those conditions, rad (NaN without them).
    pub yaw_sd: f64,
    /// The number of zero-tilt conditions (0 without them).
    pub yaw_conditions: usize,
    /// The standard error of the yaw read, rad ([`crate::coupled::YawReading::se`]).
    pub yaw_se: f64,
    /// Whether the yaw is significant (above `fit`'s threshold and more than
    /// [`crate::coupled::YAW_SIGNIFICANCE`] standard errors: only then corrected, or
    /// warned about when not).
    pub yaw_significant: bool,
    /// What the yaw costs the coupled estimator as calibrated, rad/s: |γ̂| ω_max when
    /// not corrected, the yaw the corrected fits still show × ω_max when corrected (0
    /// without a zero tilt).
    pub yaw_rate_error: f64,
    /// The yaw undone in the tests' rate vectors, rad (0, and not written, when none).
    #[serde(skip_serializing_if = "is_zero")]
    pub yaw_corrected: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Tilt directions of [`envelope_extremes`] over a full circle: 96, every 3.75°, so
/// that both the disc's 16 directions and the midpoints between them (11.25°) and
/// those of a 12-direction disc (15°) are among them.
pub const EXTREME_DIRECTIONS: usize = 96;

/// The envelope's extremes, where an interpolating fit's error and its noise are
/// largest (the Chebyshev surfaces' error and leverage grow toward the edges of their
/// domain): the rim tilt φ = `tilt_max` at [`EXTREME_DIRECTIONS`] directions over the
/// sector `lambda` (both ends when it is not the full circle) × the two spin-rate
/// ends × the 8 boundary points of the rate square ±`rate_max` (corners and axis
/// ends). Each row is (φx, φy, ωs, ω_cx, ω_cy). Random conditions over the envelope
/// seldom reach this corner (φ within 5 % of the rim, a spin end and a rate corner at
/// once), so a worst error over them alone depends on the draw; the truth
/// (`gyrowheel_studies::kit::truth::envelope_truth`) and the estimate's bootstrap
/// ([`accuracy`]) both add this set.
pub fn envelope_extremes(
    tilt_max: f64,
    lambda: [f64; 2],
    spin: [f64; 2],
    rate_max: f64,
) -> Vec<[f64; 5]> {
    let span = lambda[1] - lambda[0];
    let full = span >= std::f64::consts::TAU * (1.0 - 1e-9);
    let steps = ((EXTREME_DIRECTIONS as f64) * span / std::f64::consts::TAU)
        .ceil()
        .max(1.0) as usize;
    let dirs: Vec<f64> = if full {
        (0..EXTREME_DIRECTIONS)
            .map(|j| lambda[0] + span * j as f64 / EXTREME_DIRECTIONS as f64)
            .collect()
    } else {
        (0..=steps)
            .map(|j| lambda[0] + span * j as f64 / steps as f64)
            .collect()
    };
    let mut out = Vec::with_capacity(dirs.len() * 2 * 8);
    for &l in &dirs {
        for &ws in &spin {
            for w in rate_points(rate_max) {
                out.push([tilt_max * l.cos(), tilt_max * l.sin(), ws, w[0], w[1]]);
            }
        }
    }
    out
}

/// The one-sided 90 % quantile of Student's t with `dof` degrees of freedom (the
/// normal's 1.2816 beyond 30; 0 without degrees of freedom: no spread to scale).
pub fn student_t_90(dof: usize) -> f64 {
    const T: [f64; 30] = [
        3.078, 1.886, 1.638, 1.533, 1.476, 1.440, 1.415, 1.397, 1.383, 1.372, 1.363, 1.356, 1.350,
        1.345, 1.341, 1.337, 1.333, 1.330, 1.328, 1.325, 1.323, 1.321, 1.319, 1.318, 1.316, 1.315,
        1.314, 1.313, 1.311, 1.310,
    ];
    match dof {
        0 => 0.0,
        d if d <= 30 => T[d - 1],
        _ => 1.2816,
    }
}

/// The 8 rate points of the square ±ω_max: corners and axis ends.
fn rate_points(r: f64) -> [[f64; 2]; 8] {
    [
        [r, r],
        [r, -r],
        [-r, r],
        [-r, -r],
        [r, 0.0],
        [-r, 0.0],
        [0.0, r],
        [0.0, -r],
    ]
}

fn regressors(w: [f64; 2]) -> [f64; 6] {
    [1.0, w[0], w[1], w[0] * w[0], w[1] * w[1], w[0] * w[1]]
}

/// (XᵀX)⁻¹ of one condition's design (columns scaled for the inverse, then unscaled).
pub(crate) fn design_inverse(
    raw: &RawData,
    rows: &[usize],
    correction: &MountCorrection,
) -> Option<DMatrix<f64>> {
    let n = rows.len();
    let mut a = DMatrix::zeros(n, 6);
    for (k, &r) in rows.iter().enumerate() {
        let w = test_rate(&raw.rows[r], correction);
        for (j, v) in regressors([w.x, w.y]).iter().enumerate() {
            a[(k, j)] = *v;
        }
    }
    let scale: Vec<f64> = (0..6).map(|j| a.column(j).amax().max(1e-300)).collect();
    for j in 0..6 {
        a.column_mut(j).scale_mut(1.0 / scale[j]);
    }
    let g = (a.transpose() * &a).try_inverse()?;
    Some(DMatrix::from_fn(6, 6, |i, j| {
        g[(i, j)] / (scale[i] * scale[j])
    }))
}

/// Per component, the 1σ rate error of a current error of variance `var` on each
/// current (independent), through J(ω)⁻¹.
fn rate_sd_of(m: &SecondOrder, w: [f64; 2], var: f64) -> f64 {
    let j = m.jacobian(w);
    let jm = Matrix2::new(j[0][0], j[0][1], j[1][0], j[1][1]);
    match jm.try_inverse() {
        Some(inv) => {
            let r0 = (inv[(0, 0)].powi(2) + inv[(0, 1)].powi(2)).sqrt();
            let r1 = (inv[(1, 0)].powi(2) + inv[(1, 1)].powi(2)).sqrt();
            var.max(0.0).sqrt() * r0.max(r1)
        }
        None => f64::INFINITY,
    }
}

fn quad_form(g: &DMatrix<f64>, f: &[f64; 6]) -> f64 {
    let mut s = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            s += f[i] * g[(i, j)] * f[j];
        }
    }
    s
}

/// The diagnostics of a coupled calibration: `raw` its tests and `fits` their
/// per-condition fits ([`crate::coupled::fit_conditions`] of the same data, the
/// indicated rates).
pub fn diagnose(raw: &RawData, fits: &[ConditionFit]) -> CoupledDiagnostics {
    diagnose_with(raw, fits, &MountCorrection::default(), None)
}

/// The diagnostics of a calibration of [`crate::coupled::calibrate_with`]: its fits
/// (of the corrected rates), the yaw as read from the indicated ones, and what the
/// yaw still costs after the correction.
pub fn diagnose_calibration(raw: &RawData, cal: &CoupledCalibration) -> CoupledDiagnostics {
    diagnose_with(raw, &cal.fits, &cal.correction, Some(cal.yaw))
}

fn diagnose_with(
    raw: &RawData,
    fits: &[ConditionFit],
    correction: &MountCorrection,
    read: Option<crate::coupled::YawReading>,
) -> CoupledDiagnostics {
    let groups = group(raw);
    let rate_max = raw
        .rows
        .iter()
        .fold(0.0f64, |a, r| a.max(r.table_rate.abs()));
    let (sigma, dof) = crate::coupled::pooled_sigma(fits);
    let pts = rate_points(rate_max);
    let conditions: Vec<CoupledConditionDiagnostics> = fits
        .iter()
        .zip(&groups)
        .map(|(f, (_, rows))| {
            let rate_sd = match design_inverse(raw, rows, correction) {
                Some(g) => pts
                    .iter()
                    .map(|&w| {
                        rate_sd_of(&f.model, w, sigma * sigma * quad_form(&g, &regressors(w)))
                    })
                    .fold(0.0, f64::max),
                None => f64::NAN,
            };
            let n = f.n_tests;
            CoupledConditionDiagnostics {
                phi_x: f.phi_x,
                phi_y: f.phi_y,
                omega_s: f.omega_s,
                n,
                residual_rms: f.residual_rms,
                sigma_current: if n > 6 {
                    ((f.residual_rms[0].powi(2) + f.residual_rms[1].powi(2)) * n as f64
                        / (2 * (n - 6)) as f64)
                        .sqrt()
                } else {
                    f64::NAN
                },
                rate_sd,
            }
        })
        .collect();
    let sds: Vec<f64> = conditions.iter().map(|c| c.rate_sd).collect();
    let rate_sd_max = sds.iter().cloned().fold(0.0, f64::max);
    let rate_sd_rms = (sds.iter().map(|a| a * a).sum::<f64>() / sds.len().max(1) as f64).sqrt();
    // the yaw the fits show (after a correction: what is left of it)
    let left = zero_tilt_yaw(fits);
    // the reading of the indicated rates (uncorrected, the same as `left`, with its
    // standard error)
    let mut shown: YawReading = read.unwrap_or(left);
    if shown.conditions > 0 && !shown.se.is_finite() {
        shown.se = crate::coupled::yaw_standard_error(raw, fits, correction);
    }
    CoupledDiagnostics {
        conditions,
        sigma_current: sigma,
        dof,
        rate_sd_max,
        rate_sd_rms,
        rate_max,
        yaw: shown.yaw,
        yaw_sd: shown.sd,
        yaw_se: shown.se,
        yaw_significant: shown.significant(),
        yaw_conditions: shown.conditions,
        yaw_rate_error: if left.yaw.is_finite() {
            left.yaw.abs() * rate_max
        } else {
            0.0
        },
        yaw_corrected: correction.yaw,
    }
}

/// Settings of the accuracy estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AccuracySettings {
    /// Bootstrap draws of the noise part.
    pub draws: usize,
    /// Random evaluation conditions of the noise part.
    pub conditions: usize,
    /// Seed of the draws and the conditions.
    pub seed: u64,
}

impl Default for AccuracySettings {
    fn default() -> Self {
        AccuracySettings {
            draws: 4,
            conditions: 250,
            seed: 1,
        }
    }
}

/// The accuracy estimate of a coupled calibration (module documentation), rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CoupledAccuracy {
    /// √(interpolation² + noise² + yaw²).
    pub estimate: f64,
    /// [`ALIASING_FACTOR`] × the held-out part (module documentation).
    pub interpolation: f64,
    /// The held-out conditions' error beyond their noise (before the Lebesgue factor).
    pub interpolation_held_out: f64,
    /// Λ: the largest Lebesgue function of the surfaces' fit over the evaluation
    /// conditions ((1 + Λ) × the held-out part is the Lebesgue inequality's bound).
    pub lebesgue: f64,
    /// κ̂'s standard deviation over the bootstrap draws (each repeats κ̂'s search on
    /// the data with the inferred noise added once more): how well the campaign
    /// determines κ̂ (NaN with one draw, 0 without κ̂ scaling).
    pub kappa_sd: f64,
    /// The largest held-out error before the noise was taken out of it.
    pub interpolation_raw: f64,
    /// Held-out errors counted as interpolation (above 5 σ of their noise).
    pub interpolation_significant: usize,
    /// Held-out errors in all.
    pub interpolation_points: usize,
    /// The noise part, rad/s: the geometric mean over the bootstrap's draws of the
    /// worst rate difference between a noisier calibration and the model (module
    /// documentation).
    pub noise: f64,
    /// The smallest of the bootstrap's per-draw worst differences, rad/s.
    pub noise_min: f64,
    /// Their mean, rad/s.
    pub noise_mean: f64,
    /// Their largest, rad/s.
    pub noise_max: f64,
    /// The standard deviation of their logarithms (the band's spread).
    pub noise_log_sd: f64,
    /// The band the true worst error lies in (module documentation).
    pub band: AccuracyBand,
    /// The yaw part, rad/s: |γ̂| ω_max of the yaw the model's fits still show.
    pub yaw: f64,
    /// The rate range the estimate is for (±ω_max on both axes), rad/s.
    pub rate_max: f64,
    /// The settings it was made with.
    pub settings: AccuracySettings,
}

/// The accuracy estimate of the model `model` calibrated from `raw` (its fits `fits`,
/// its diagnostics `diag`) with `surfaces`, the settings it was calibrated with.
pub fn accuracy(
    raw: &RawData,
    fits: &[ConditionFit],
    model: &CoupledModel,
    surfaces: &SurfaceSettings,
    diag: &CoupledDiagnostics,
    s: &AccuracySettings,
) -> Result<CoupledAccuracy, RatetableError> {
    let bad = |field: &str, message: String| RatetableError::Settings {
        field: field.into(),
        message,
    };
    if s.draws == 0 || s.conditions == 0 {
        return Err(bad(
            "draws",
            "the accuracy estimate needs at least one draw and one condition".into(),
        ));
    }
    let path = std::path::Path::new(&model.data);
    let compile_err =
        |e: gyrowheel_estimator::coupled::file::CoupledLoadError| RatetableError::Calibration {
            path: raw.path.clone(),
            message: format!("the calibrated model does not compile: {e}"),
        };
    let est = model.compile(path).map_err(compile_err)?;
    let sigma = if diag.sigma_current.is_finite() {
        diag.sigma_current
    } else {
        0.0
    };
    let r = diag.rate_max;
    let pts = rate_points(r);

    // Interpolation: leave-one-condition-out of the surfaces.
    let basis = ChebBasis {
        deg_xy: model.deg_xy,
        deg_z: model.deg_z,
    };
    let probe = Scaling {
        tilt_max: model.tilt_max,
        spin_mid: model.spin_mid,
        spin_half: model.spin_half,
        kappa: 0.0,
    };
    let m = basis.n_terms();
    let n = fits.len();
    let mut b = DMatrix::zeros(n, m);
    let mut terms = vec![0.0; MAX_TERMS];
    for (i, f) in fits.iter().enumerate() {
        let (xyz, _) = probe.apply(f.phi_x, f.phi_y, f.omega_s);
        basis.eval(xyz[0], xyz[1], xyz[2], &mut terms);
        for j in 0..m {
            b[(i, j)] = terms[j];
        }
    }
    let svd = b.svd(true, true);
    let u = svd
        .u
        .as_ref()
        .ok_or_else(|| bad("deg_xy", "surface basis SVD failed".into()))?;
    let v_t = svd
        .v_t
        .as_ref()
        .ok_or_else(|| bad("deg_xy", "surface basis SVD failed".into()))?;
    let smax = svd.singular_values.max();
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&j| svd.singular_values[j] > 1e-12 * smax)
        .collect();
    let correction = MountCorrection {
        yaw: diag.yaw_corrected,
        ..MountCorrection::default()
    };
    // the bootstrap re-estimates the yaw of a corrected model (its noise is part of
    // the calibration's) and never corrects an uncorrected one
    let yaw_mode = if correction.yaw != 0.0 {
        YawCorrection::Always
    } else {
        YawCorrection::Off
    };
    let groups = group(raw);
    let (mut worst, mut worst_raw, mut sig, mut pooled, mut count) = (0.0f64, 0.0f64, 0, 0.0, 0);
    // the surfaces' own error at the grid's conditions (in-sample, not held out): a
    // lower bound of the worst error over the envelope, which holds them
    let mut worst_in = 0.0f64;
    for (i, f) in fits.iter().enumerate() {
        let h: f64 = keep.iter().map(|&j| u[(i, j)] * u[(i, j)]).sum();
        let fitted = est.coefficients(f.phi_x, f.phi_y, f.omega_s);
        let mut loo = f.model;
        let lever = 1.0 / (1.0 - h).max(1e-6);
        for k in 0..N_COEF {
            loo.c[k] = f.model.c[k] - (f.model.c[k] - fitted.c[k]) * lever;
        }
        let g = design_inverse(raw, &groups[i].1, &correction);
        for &w in &pts {
            let cur = f.model.currents(w);
            let Some(wh) = loo.invert(cur) else {
                continue;
            };
            let w_in = fitted.invert(cur);
            let sd = match &g {
                Some(g) => rate_sd_of(
                    &f.model,
                    w,
                    sigma * sigma * quad_form(g, &regressors(w)) * lever,
                ),
                None => 0.0,
            };
            for c in 0..2 {
                let d = (wh[c] - w[c]).abs();
                worst_raw = worst_raw.max(d);
                pooled += d * d - sd * sd;
                count += 1;
                if d > 5.0 * sd {
                    sig += 1;
                    worst = worst.max((d * d - sd * sd).max(0.0).sqrt());
                }
                // in-sample: the residual's noise is (1 − h) of the held-out one's
                if let Some(wi) = w_in {
                    let (di, si) = ((wi[c] - w[c]).abs(), sd * (1.0 - h).max(0.0));
                    if di > 5.0 * si {
                        worst_in = worst_in.max((di * di - si * si).max(0.0).sqrt());
                    }
                }
            }
        }
    }
    let pooled_rms = (pooled / count.max(1) as f64).max(0.0).sqrt();
    let held_out = worst.max(pooled_rms);

    // Noise: parametric bootstrap.
    let env = model.envelope;
    let mut crng = lab_rng(s.seed, CONDITION_STREAM);
    let mut uni = |lo: f64, hi: f64| lo + (hi - lo) * crng.random::<f64>();
    let conds: Vec<(Telemetry, [f64; 2])> = (0..s.conditions)
        .map(|_| {
            let phi = uni(0.0, env.tilt_max);
            let lam = uni(env.lambda_min, env.lambda_max);
            let ws = uni(env.spin_min, env.spin_max);
            let w = [uni(-r, r), uni(-r, r)];
            let i = est
                .coefficients(phi * lam.cos(), phi * lam.sin(), ws)
                .currents(w);
            (
                Telemetry {
                    phi_x: phi * lam.cos(),
                    phi_y: phi * lam.sin(),
                    omega_s: ws,
                    i_x: i[0],
                    i_y: i[1],
                },
                w,
            )
        })
        .collect();
    // the envelope's extremes (rim × spin ends × the rate square's boundary), where
    // the surfaces' error and noise are largest and random conditions seldom reach
    let extremes: Vec<(Telemetry, [f64; 2])> = envelope_extremes(
        env.tilt_max,
        [env.lambda_min, env.lambda_max],
        [env.spin_min, env.spin_max],
        r,
    )
    .into_iter()
    .map(|[px, py, ws, wx, wy]| {
        let i = est.coefficients(px, py, ws).currents([wx, wy]);
        (
            Telemetry {
                phi_x: px,
                phi_y: py,
                omega_s: ws,
                i_x: i[0],
                i_y: i[1],
            },
            [wx, wy],
        )
    })
    .collect();
    // Between the grid's conditions. The held-out errors read the surfaces' error at
    // the grid's conditions only, and part of it vanishes there: on the disc's 16
    // equally spaced directions a direction harmonic k > 7 of a coefficient takes the
    // values of its alias 16 − k (cos kλ_j = cos (16 − k)λ_j), which the degree-7
    // surface absorbs, so the error is zero at the grid's directions and up to twice
    // the harmonic's amplitude between them (|cos kλ − cos (16 − k)λ| ≤ 2); sin 8λ
    // vanishes on all of them. The same holds in tilt and spin between the rings and
    // spin rates: the classical aliasing bound of an interpolating fit,
    // ‖f − I f‖∞ ≤ 2 Σ |tail|, against Σ |tail| for what a node held out sees
    // ([`ALIASING_FACTOR`]). The interpolation part is the held-out part times 2.
    // The Lebesgue function Λ(x) = Σ_i |ℓ_i(x)| w_i / w(x) of the surfaces'
    // least-squares fit (ℓ(x) = U Σ⁻¹ Vᵀ b(x), w = 1 − κ̂ φ², largest over the
    // evaluation conditions) is reported beside it: (1 + Λ) × the held-out error is
    // the rigorous bound of the Lebesgue inequality, ‖f − P f‖∞ ≤ (1 + Λ) ‖f − p*‖∞,
    // if the held-out error is taken as ‖f − p*‖∞; it is a bound, ~3× the truth on
    // the disc (docs/lab.md).
    let wi: Vec<f64> = fits
        .iter()
        .map(|f| 1.0 - model.kappa * (f.phi_x * f.phi_x + f.phi_y * f.phi_y))
        .collect();
    let mut lebesgue = 0.0f64;
    {
        let mut terms = vec![0.0; MAX_TERMS];
        let sv = &svd.singular_values;
        let mut z = vec![0.0; keep.len()];
        for (t, _) in conds.iter().chain(extremes.iter().step_by(8)) {
            let (xyz, _) = probe.apply(t.phi_x, t.phi_y, t.omega_s);
            basis.eval(xyz[0], xyz[1], xyz[2], &mut terms);
            let w = 1.0 - model.kappa * (t.phi_x * t.phi_x + t.phi_y * t.phi_y);
            for (zk, &j) in z.iter_mut().zip(&keep) {
                let mut acc = 0.0;
                for l in 0..m {
                    acc += v_t[(j, l)] * terms[l];
                }
                *zk = acc / sv[j];
            }
            let mut lam = 0.0;
            for i in 0..n {
                let mut li = 0.0;
                for (zk, &j) in z.iter().zip(&keep) {
                    li += u[(i, j)] * zk;
                }
                lam += li.abs() * wi[i] / w;
            }
            lebesgue = lebesgue.max(lam);
        }
    }
    let interpolation = ALIASING_FACTOR * held_out;
    let normal = Normal::new(0.0, 1.0).expect("unit normal");
    let mut per_draw = Vec::with_capacity(s.draws);
    let mut per_kappa = Vec::with_capacity(s.draws);
    for d in 0..s.draws {
        let mut rng = lab_rng(s.seed, BOOTSTRAP_STREAM + d as u64);
        let mut data = raw.clone();
        for row in data.rows.iter_mut() {
            row.i_x += sigma * normal.sample(&mut rng);
            row.i_y += sigma * normal.sample(&mut rng);
        }
        let m2 = calibrate_with(&data, surfaces, &model.data, yaw_mode)?.model;
        per_kappa.push(m2.kappa);
        let e2 = m2.compile(path).map_err(compile_err)?;
        let mut wd = 0.0f64;
        for (t, w) in conds.iter().chain(&extremes) {
            let e = e2.estimate(t);
            wd = wd
                .max((e.omega_cx - w[0]).abs())
                .max((e.omega_cy - w[1]).abs());
        }
        per_draw.push(wd);
    }
    // The campaign's own noise error is one more draw of the per-draw worst
    // differences: their geometric mean is the central value and a prediction
    // interval of one more draw (log-normal, Student's t on the draws' spread) the
    // band; without a spread (one draw, or a round-off σ̂) the band is the value.
    let logs: Vec<f64> = per_draw
        .iter()
        .map(|&w| w.max(f64::MIN_POSITIVE).ln())
        .collect();
    let log_mean = logs.iter().sum::<f64>() / logs.len() as f64;
    let log_sd = if logs.len() > 1 {
        (logs.iter().map(|l| (l - log_mean).powi(2)).sum::<f64>() / (logs.len() - 1) as f64).sqrt()
    } else {
        0.0
    };
    let noise = log_mean.exp();
    let half = student_t_90(logs.len().saturating_sub(1))
        * log_sd
        * (1.0 + 1.0 / logs.len() as f64).sqrt();
    let (noise_low, noise_high) = (noise * (-half).exp(), noise * half.exp());
    let yaw = diag.yaw_rate_error;
    // the interpolation part's band: from the surfaces' own error at the grid's
    // conditions (part of the envelope) to the Lebesgue inequality's bound
    let (interpolation_low, interpolation_high) =
        (worst_in.min(interpolation), (1.0 + lebesgue) * held_out);
    let rss = |a: f64, b: f64| (a * a + b * b + yaw * yaw).sqrt();
    let band = AccuracyBand {
        low: rss(interpolation_low, noise_low),
        high: rss(interpolation_high, noise_high),
        noise_low,
        noise_high,
        interpolation_low,
        interpolation_high,
    };
    let kappas: Vec<f64> = per_kappa
        .iter()
        .copied()
        .filter(|k| k.is_finite())
        .collect();
    let kappa_mean = kappas.iter().sum::<f64>() / kappas.len().max(1) as f64;
    let kappa_sd = if kappas.len() > 1 {
        (kappas.iter().map(|k| (k - kappa_mean).powi(2)).sum::<f64>() / (kappas.len() - 1) as f64)
            .sqrt()
    } else {
        f64::NAN
    };
    Ok(CoupledAccuracy {
        estimate: (interpolation.powi(2) + noise.powi(2) + yaw.powi(2)).sqrt(),
        interpolation,
        interpolation_held_out: held_out,
        lebesgue,
        kappa_sd,
        interpolation_raw: worst_raw,
        interpolation_significant: sig,
        interpolation_points: count,
        noise,
        noise_min: per_draw.iter().cloned().fold(f64::INFINITY, f64::min),
        noise_mean: per_draw.iter().sum::<f64>() / per_draw.len() as f64,
        noise_max: per_draw.iter().cloned().fold(0.0, f64::max),
        noise_log_sd: log_sd,
        band,
        yaw,
        rate_max: r,
        settings: *s,
    })
}

/// Records the estimate and the diagnostics' noise and yaw in the model's settings
/// (their `accuracy` record: estimate, interpolation, noise and yaw in rad/s, the
/// current noise σ in A, the mount's yaw in rad): what `cargo xtask calibrate` and
/// the Python package's `calibrate()` both write, so that their model files agree.
pub fn record(
    model: &mut gyrowheel_estimator::coupled::file::CoupledModel,
    diag: &CoupledDiagnostics,
    acc: &CoupledAccuracy,
) {
    model.settings.accuracy = Some(gyrowheel_estimator::coupled::file::AccuracyRecord {
        estimate: acc.estimate,
        interpolation: acc.interpolation,
        noise: acc.noise,
        yaw: acc.yaw,
        sigma_current: diag.sigma_current,
        mount_yaw: diag.yaw,
        band: Some(acc.band),
    });
}

/// A coupled calibration with its diagnostics and accuracy estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimated {
    /// The calibration: the model and its per-condition fits.
    pub calibration: CoupledCalibration,
    /// What the data say about its noise and systematic errors.
    pub diagnostics: CoupledDiagnostics,
    /// Its accuracy estimate.
    pub accuracy: CoupledAccuracy,
}

/// The coupled calibration of `raw` ([`crate::coupled::calibrate_with`], the mount's
/// yaw as `yaw` asks), its diagnostics ([`diagnose_calibration`]) and its accuracy
/// estimate ([`accuracy`]): what `cargo xtask calibrate`, the Python package's
/// `calibrate()` and the studies run, in one place. Not yet [`record`]ed.
pub fn calibrate_and_estimate(
    raw: &RawData,
    surfaces: &SurfaceSettings,
    data: &str,
    yaw: YawCorrection,
    s: &AccuracySettings,
) -> Result<Estimated, RatetableError> {
    let calibration = calibrate_with(raw, surfaces, data, yaw)?;
    let diagnostics = diagnose_calibration(raw, &calibration);
    let accuracy = accuracy(
        raw,
        &calibration.fits,
        &calibration.model,
        surfaces,
        &diagnostics,
        s,
    )?;
    Ok(Estimated {
        calibration,
        diagnostics,
        accuracy,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extremes_hold_the_rim_the_spin_ends_and_the_rate_boundary() {
        let tau = std::f64::consts::TAU;
        let x = envelope_extremes(0.07, [0.0, tau], [130.0, 180.0], 0.05);
        assert_eq!(x.len(), EXTREME_DIRECTIONS * 2 * 8);
        for p in &x {
            assert!(((p[0] * p[0] + p[1] * p[1]).sqrt() - 0.07).abs() < 1e-15);
            assert!(p[2] == 130.0 || p[2] == 180.0);
            assert!(p[3].abs().max(p[4].abs()) == 0.05);
        }
        // the disc's 16 directions, the midpoints between them and a 12-direction
        // disc's midpoints are all among them
        let has = |deg: f64| {
            let l = deg.to_radians();
            x.iter().any(|p| {
                (p[0] - 0.07 * l.cos()).abs() < 1e-12 && (p[1] - 0.07 * l.sin()).abs() < 1e-12
            })
        };
        for k in 0..32 {
            assert!(has(11.25 * k as f64), "{}", 11.25 * k as f64);
        }
        for k in 0..12 {
            assert!(has(15.0 + 30.0 * k as f64));
        }
        assert!(!has(1.0));
        // a sector: both ends
        let q = envelope_extremes(0.07, [0.0, tau / 4.0], [130.0, 180.0], 0.05);
        assert_eq!(q.len(), (EXTREME_DIRECTIONS / 4 + 1) * 16);
        assert!(q
            .iter()
            .any(|p| p[0].abs() < 1e-15 && (p[1] - 0.07).abs() < 1e-15));
    }

    #[test]
    fn student_t_quantiles() {
        assert_eq!(student_t_90(0), 0.0);
        assert_eq!(student_t_90(3), 1.638);
        assert_eq!(student_t_90(30), 1.310);
        assert_eq!(student_t_90(31), 1.2816);
        // decreasing toward the normal's
        for d in 1..40 {
            assert!(student_t_90(d + 1) <= student_t_90(d));
        }
    }
}
