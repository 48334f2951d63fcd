//! Beyond the paper: the calibration of the second-order, cross-coupled
//! current model `i = b + A ω + (q_xx ωx² + q_yy ωy² + q_xy ωx ωy)` at every operating
//! condition, from single-axis rate-table tests about x_c, y_c and the diagonal `xy`,
//! and its coefficient surfaces over the envelope.
//!
//! The model form is exact for the ideal loop (see `gyrowheel_estimator::coupled`);
//! the residual of the per-condition fit measures what a real loop or a lab adds.
//!
//! * [`fit_conditions`]: per condition, one linear least-squares fit per current with
//!   the regressors (1, ωx, ωy, ωx², ωy², ωx ωy), ω = table_rate · axis direction. The
//!   x tests give b, a_·x, q_·xx; the y tests a_·y, q_·yy; the diagonal tests, which turn
//!   about (1, 1)/√2, separate q_·xy. Needs all three axes with ≥ 3 distinct rates each.
//! * [`identify_kappa`]: κ̂ of the coil constant k_c0 (1 − κ φ²) (model.md §3), from how
//!   the rate gain √|det A| grows with tilt against the zero-tilt test at the same spin.
//! * [`fit_surfaces`]: each coefficient × (1 − κ̂ φ²) as a tensor Chebyshev series in
//!   the scaled (φx, φy, ωs), by least squares (SVD), giving the model file.
use crate::error::RatetableError;
use crate::raw::{Axis, RawData};
use crate::systematic::{MountCorrection, YAW_THRESHOLD};
use gyrowheel_dynamics::steady::{rate_derivative_term, steady_state, Condition, DEFAULT_POINTS};
use gyrowheel_dynamics::Params;
use gyrowheel_estimator::coupled::{
    ChebBasis, Scaling, SecondOrder, COEF_NAMES, MAX_TERMS, N_COEF, N_DCOEF, N_ZCOEF,
};
use nalgebra::{DMatrix, DVector, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The second-order model fitted at one operating condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditionFit {
    /// Case-frame tilt φx of the condition, rad.
    pub phi_x: f64,
    /// Case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// The 12 coefficients of the currents' second-order model in the rates, fitted to
    /// this condition's tests.
    pub model: SecondOrder,
    /// RMS residual of the fit of i_x and of i_y, A.
    pub residual_rms: [f64; 2],
    /// Number of tests used.
    pub n_tests: usize,
}

/// Groups raw rows by exact condition, in order of first appearance.
pub(crate) fn group(raw: &RawData) -> Vec<(usize, Vec<usize>)> {
    let mut order: Vec<(usize, Vec<usize>)> = Vec::new();
    let mut index: BTreeMap<(u64, u64, u64), usize> = BTreeMap::new();
    for (r, row) in raw.rows.iter().enumerate() {
        let key = (
            row.phi_x.to_bits(),
            row.phi_y.to_bits(),
            row.omega_s.to_bits(),
        );
        match index.get(&key) {
            Some(&g) => order[g].1.push(r),
            None => {
                index.insert(key, order.len());
                order.push((r, vec![r]));
            }
        }
    }
    order
}

/// Fits the second-order model at every condition of a raw file.
pub fn fit_conditions(raw: &RawData) -> Result<Vec<ConditionFit>, RatetableError> {
    fit_conditions_with(raw, &MountCorrection::default())
}

/// The case-frame rate of a raw test under a mount correction: the indicated rate
/// along the mount's axis when `correction` is zero (exactly), else
/// [`MountCorrection::rate_vector`] (upright: the raw file's tests carry no `turn`).
pub fn test_rate(row: &crate::raw::RawRow, correction: &MountCorrection) -> Vector3<f64> {
    if *correction == MountCorrection::default() {
        row.axis.direction() * row.table_rate
    } else {
        correction.rate_vector(row.axis, row.table_rate, false)
    }
}

/// [`fit_conditions`] with each test's rate vector corrected by `correction` (the
/// mount's yaw estimated from the zero-tilt conditions, [`calibrate_with`]).
pub fn fit_conditions_with(
    raw: &RawData,
    correction: &MountCorrection,
) -> Result<Vec<ConditionFit>, RatetableError> {
    let mut out = Vec::new();
    for (first, rows) in group(raw) {
        let r0 = raw.rows[first];
        let err = |message: String| raw.fit_error(first, r0.phi_x, r0.phi_y, r0.omega_s, message);
        for axis in [Axis::X, Axis::Y, Axis::XY] {
            let mut rates: Vec<u64> = rows
                .iter()
                .filter(|&&r| raw.rows[r].axis == axis)
                .map(|&r| raw.rows[r].table_rate.to_bits())
                .collect();
            rates.sort_unstable();
            rates.dedup();
            if rates.len() < 3 {
                return Err(err(format!(
                    "the second-order model needs at least 3 distinct table rates about each of the axes x, y and xy; axis `{}` has {}",
                    axis.name(),
                    rates.len()
                )));
            }
        }
        let n = rows.len();
        let mut a = DMatrix::zeros(n, 6);
        let mut ix = DVector::zeros(n);
        let mut iy = DVector::zeros(n);
        for (k, &r) in rows.iter().enumerate() {
            let w = test_rate(&raw.rows[r], correction);
            let row = raw.rows[r];
            let f = [1.0, w.x, w.y, w.x * w.x, w.y * w.y, w.x * w.y];
            for (j, v) in f.iter().enumerate() {
                a[(k, j)] = *v;
            }
            ix[k] = row.i_x;
            iy[k] = row.i_y;
        }
        // Column scaling for conditioning: rates are ~0.05, squares ~2.5e-3.
        let scale: Vec<f64> = (0..6).map(|j| a.column(j).amax().max(1e-300)).collect();
        for j in 0..6 {
            a.column_mut(j).scale_mut(1.0 / scale[j]);
        }
        let svd = a.clone().svd(true, true);
        let smax = svd.singular_values.max();
        let smin = svd.singular_values.min();
        if !(smin > 1e-10 * smax) {
            return Err(err(
                "the tests do not determine the second-order model (rank-deficient)".into(),
            ));
        }
        let mut c = [0.0; N_COEF];
        let mut resid = [0.0; 2];
        for (k, t) in [&ix, &iy].into_iter().enumerate() {
            let x = svd.solve(t, 0.0).map_err(|e| err(e.to_string()))?;
            let r = &a * &x - t;
            resid[k] = (r.norm_squared() / n as f64).sqrt();
            for j in 0..6 {
                c[2 * j + k] = x[j] / scale[j];
            }
        }
        out.push(ConditionFit {
            phi_x: r0.phi_x,
            phi_y: r0.phi_y,
            omega_s: r0.omega_s,
            model: SecondOrder { c },
            residual_rms: resid,
            n_tests: n,
        });
    }
    Ok(out)
}

/// The rate gain √|det A| of a fitted condition, ≈ h_s / k_c(φ) at small rates.
fn gain(f: &ConditionFit) -> f64 {
    let c = &f.model.c;
    (c[2] * c[5] - c[4] * c[3]).abs().sqrt()
}

/// κ̂: since every current carries the factor 1/k_c(φ) = 1/(k_c0 (1 − κ φ²)), the rate
/// gain g(φ, ωs) ≈ g(0, ωs)/(1 − κ φ²); least squares of 1 − g(0)/g(φ) = κ φ² over the
/// conditions with a zero-tilt condition at the same spin rate. 0 if there is none.
pub fn identify_kappa(fits: &[ConditionFit]) -> f64 {
    let mut g0: BTreeMap<u64, f64> = BTreeMap::new();
    for f in fits {
        if f.phi_x == 0.0 && f.phi_y == 0.0 {
            g0.insert(f.omega_s.to_bits(), gain(f));
        }
    }
    let (mut num, mut den) = (0.0, 0.0);
    for f in fits {
        let p2 = f.phi_x * f.phi_x + f.phi_y * f.phi_y;
        if p2 == 0.0 {
            continue;
        }
        if let Some(&g) = g0.get(&f.omega_s.to_bits()) {
            num += p2 * (1.0 - g / gain(f));
            den += p2 * p2;
        }
    }
    if den > 0.0 && (num / den).is_finite() {
        num / den
    } else {
        0.0
    }
}

/// Settings of the surface fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceSettings {
    /// Total degree in (x, y). 7 resolves the disc grid's 16 directions (harmonics ≤ 7);
    /// 8 aliases on that grid.
    pub deg_xy: usize,
    /// Degree in the scaled spin rate (7 spin rates on the grid).
    pub deg_z: usize,
    /// Identify κ̂ and take the coil factor (1 − κ̂ φ²) out of the surfaces.
    pub kappa_scaling: bool,
}

impl Default for SurfaceSettings {
    fn default() -> Self {
        SurfaceSettings {
            deg_xy: 7,
            deg_z: 3,
            kappa_scaling: true,
        }
    }
}

/// Fitted coefficient surfaces.
#[derive(Debug, Clone, PartialEq)]
pub struct Surfaces {
    /// The Chebyshev basis of every surface.
    pub basis: ChebBasis,
    /// The input scaling and κ̂ the surfaces are over.
    pub scaling: Scaling,
    /// One coefficient vector per model coefficient, in basis order.
    pub coef: Vec<Vec<f64>>,
    /// Largest absolute fit residual over the conditions, per coefficient (its own unit).
    pub residual_max: Vec<f64>,
    /// Largest absolute value of each coefficient over the conditions (for scale).
    pub value_max: Vec<f64>,
    /// How κ̂ was found ([`KappaSearch`]; `None` without κ̂ scaling).
    pub kappa_search: Option<KappaSearch>,
}

/// How κ̂ was found: the rate gain's reading ([`identify_kappa`]), the search's
/// minimum of the weighed surface residual, and whether that minimum lay on the
/// search's bracket (κ̂₀ ± (0.1 |κ̂₀| + 0.5)). A minimum on the bracket is not a
/// minimum: the surfaces' residual does not determine κ̂ there (under current noise κ̂
/// trades against the surfaces' own φ² terms), and κ̂ is then the gain's reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KappaSearch {
    /// κ̂₀ from the rate gain.
    pub gain: f64,
    /// Where the search ended.
    pub searched: f64,
    /// The search's bracket.
    pub bracket: [f64; 2],
    /// Whether the search ended on the bracket (then κ̂ = κ̂₀).
    pub at_bracket: bool,
}

/// The power of the rate a coefficient multiplies in the current (0 for b, 1 for a, 2
/// for q), in the layout of `COEF_NAMES`.
pub const COEF_RATE_POWER: [i32; N_COEF] = [0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2];

/// Least-squares Chebyshev surfaces for the 12 coefficients over the conditions.
/// `tilt_max`, `spin` give the scaling (the envelope the surfaces are valid in);
/// `rate_max` (the largest table rate, rad/s) weighs the coefficients' residuals in
/// κ̂'s search by what they cost in current at the edge of the rate range.
pub fn fit_surfaces(
    fits: &[ConditionFit],
    settings: &SurfaceSettings,
    tilt_max: f64,
    spin: (f64, f64),
    rate_max: f64,
) -> Result<Surfaces, RatetableError> {
    let bad = |field: &str, message: String| RatetableError::Settings {
        field: field.into(),
        message,
    };
    let basis = ChebBasis {
        deg_xy: settings.deg_xy,
        deg_z: settings.deg_z,
    };
    if !basis.is_supported() {
        return Err(bad(
            "deg_xy",
            format!(
                "degrees ({}, {}) beyond the supported maximum",
                basis.deg_xy, basis.deg_z
            ),
        ));
    }
    let m = basis.n_terms();
    if fits.len() < m {
        return Err(bad(
            "deg_xy",
            format!(
                "{} basis terms need at least as many conditions; the data has {}",
                m,
                fits.len()
            ),
        ));
    }
    let spin_mid = 0.5 * (spin.0 + spin.1);
    let spin_half = 0.5 * (spin.1 - spin.0);
    let n = fits.len();
    // The design matrix does not depend on κ̂ (only the targets do): one SVD serves
    // every κ̂ tried.
    let probe = Scaling {
        tilt_max,
        spin_mid,
        spin_half,
        kappa: 0.0,
    };
    let mut a = DMatrix::zeros(n, m);
    let mut terms = vec![0.0; MAX_TERMS];
    let p2: Vec<f64> = fits
        .iter()
        .map(|f| f.phi_x * f.phi_x + f.phi_y * f.phi_y)
        .collect();
    for (i, f) in fits.iter().enumerate() {
        let (xyz, _) = probe.apply(f.phi_x, f.phi_y, f.omega_s);
        basis.eval(xyz[0], xyz[1], xyz[2], &mut terms);
        for j in 0..m {
            a[(i, j)] = terms[j];
        }
    }
    let svd = a.clone().svd(true, true);
    let smax = svd.singular_values.max();
    if !(svd.singular_values.min() > 1e-12 * smax) {
        return Err(bad(
            "deg_xy",
            format!("the grid does not determine a degree ({}, {}) surface (rank-deficient; lower the degrees or use the disc grid)", basis.deg_xy, basis.deg_z),
        ));
    }
    let value_max: Vec<f64> = (0..N_COEF)
        .map(|k| fits.iter().map(|f| f.model.c[k].abs()).fold(0.0, f64::max))
        .collect();
    // All 12 surfaces for a κ̂: (coefficients, max |residual| and RMS residual per
    // coefficient).
    type Fitted = (Vec<Vec<f64>>, Vec<f64>, Vec<f64>);
    let fit_all = |kappa: f64| -> Result<Fitted, RatetableError> {
        let mut coef = Vec::with_capacity(N_COEF);
        let mut res = Vec::with_capacity(N_COEF);
        let mut rms = Vec::with_capacity(N_COEF);
        for k in 0..N_COEF {
            let t = DVector::from_fn(n, |i, _| fits[i].model.c[k] * (1.0 - kappa * p2[i]));
            let x = svd
                .solve(&t, 0.0)
                .map_err(|e| bad(COEF_NAMES[k], e.to_string()))?;
            let r = &a * &x - &t;
            let ri: Vec<f64> = (0..n).map(|i| r[i] / (1.0 - kappa * p2[i])).collect();
            res.push(ri.iter().fold(0.0f64, |m, v| m.max(v.abs())));
            rms.push((ri.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt());
            coef.push(x.iter().copied().collect());
        }
        Ok((coef, res, rms))
    };
    // κ̂: first from the rate gain (identify_kappa), then refined by a golden-section
    // search for the smallest surface residual: the gain's κ̂ also carries the O(φ²)
    // part of the remaining nonlinearity, and the surfaces decide better. The cost is
    // the sum over the coefficients of the RMS residual over the conditions, each
    // weighed by what it costs in current at the largest table rate, ω_max^p (p = 0
    // for b, 1 for a, 2 for q): the current error of the surfaces at the rate range's
    // edge, what the rate error follows. Two earlier choices followed noise instead:
    // each coefficient's worst residual relative to its range let the near-zero q_xxx
    // and q_yyy (|q| ≤ 3e-6 on the design, surfaces of the per-condition fits' noise
    // alone) take over the sum, and κ̂ moved from 20.0 to 17.3 or 22.2 for a current
    // noise of 1e-13 A (a 400× larger rate error on a clean campaign); the worst
    // residual, weighed, still moved κ̂ by up to 2.5 for 3e-6 A (to the search's
    // bracket); the RMS over 903 conditions averages the noise (within 0.4 of the
    // clean κ̂ up to 1e-5 A; docs/coupled.md).
    let mut kappa_search = None;
    let kappa = if settings.kappa_scaling {
        let k0 = identify_kappa(fits);
        let weight: Vec<f64> = COEF_RATE_POWER
            .iter()
            .map(|&p| rate_max.abs().powi(p))
            .collect();
        let cost = |k: f64| -> Result<f64, RatetableError> {
            let (_, _, r) = fit_all(k)?;
            Ok(r.iter().zip(&weight).map(|(r, w)| (r * w).powi(2)).sum())
        };
        let (mut lo, mut hi) = (k0 - 0.1 * k0.abs() - 0.5, k0 + 0.1 * k0.abs() + 0.5);
        let bracket = [lo, hi];
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (mut f1, mut f2) = (cost(x1)?, cost(x2)?);
        for _ in 0..40 {
            if f1 < f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = cost(x1)?;
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = cost(x2)?;
            }
        }
        let best = 0.5 * (lo + hi);
        // 40 golden-section steps shrink the bracket by 0.618^40 ≈ 4e-9: a search
        // that ended within 1e-6 of the bracket's width from an end found no interior
        // minimum
        let width = bracket[1] - bracket[0];
        let at_bracket = best - bracket[0] < 1e-6 * width || bracket[1] - best < 1e-6 * width;
        kappa_search = Some(KappaSearch {
            gain: k0,
            searched: best,
            bracket,
            at_bracket,
        });
        if !at_bracket && cost(best)? <= cost(k0)? {
            best
        } else {
            k0
        }
    } else {
        0.0
    };
    let scaling = Scaling {
        tilt_max,
        spin_mid,
        spin_half,
        kappa,
    };
    let (coef, residual_max, _) = fit_all(kappa)?;
    Ok(Surfaces {
        basis,
        scaling,
        coef,
        residual_max,
        value_max,
        kappa_search,
    })
}

/// The whole coupled calibration of a raw rate-table data set (tests about x, y and
/// the diagonal): the per-condition fits ([`fit_conditions`]), the Chebyshev surfaces
/// ([`fit_surfaces`]) over the data's envelope, and the model file of kind
/// `coupled-second-order`, checked to compile through the estimator's own loader.
/// `data` is how the model file names its data (a path, as given).
///
/// The rate vectors are the indicated ones (no mount correction): [`calibrate_with`]
/// estimates and corrects the mount's yaw.
pub fn calibrate(
    raw: &RawData,
    settings: &SurfaceSettings,
    data: &str,
) -> Result<
    (
        gyrowheel_estimator::coupled::file::CoupledModel,
        Vec<ConditionFit>,
    ),
    RatetableError,
> {
    let c = calibrate_with(raw, settings, data, YawCorrection::Off)?;
    Ok((c.model, c.fits))
}

/// The mount's yaw read from the zero-tilt conditions of per-condition fits: at zero
/// tilt the true cross-coupled mount has a_xx = a_yy = 0, and a table rate turned by γ
/// about z_c gives tan γ = a_xx / a_xy = −a_yy / a_yx; the mean of the 2 per condition
/// over the conditions, their standard deviation, and the number of conditions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct YawReading {
    /// γ̂, rad (NaN without a zero-tilt condition).
    pub yaw: f64,
    /// The standard deviation of the readings, rad (NaN without a zero tilt).
    pub sd: f64,
    /// The zero-tilt conditions read.
    pub conditions: usize,
    /// The standard error of γ̂ from the cross slopes' regressions, rad: the current
    /// noise pooled from the fits' residuals through each reading's coefficients
    /// (σ̂² (XᵀX)⁻¹ of its condition's design, to first order in the slopes), the
    /// readings independent (their currents and conditions are), over the mean of the
    /// 2K readings ([`yaw_standard_error`]; NaN when unknown: no zero tilt, or no
    /// degrees of freedom for the noise).
    pub se: f64,
}

/// How many standard errors a yaw must be from zero to be read as the mount's rather
/// than the noise's ([`YawReading::significant`]).
pub const YAW_SIGNIFICANCE: f64 = 3.0;

impl YawReading {
    /// Whether the reading is a yaw to correct or report: above `fit`'s threshold
    /// ([`YAW_THRESHOLD`], 1e-5 rad: 5e-7 rad/s at 0.05 rad/s, half a 1e-6 rad/s
    /// target) *and*, when its standard error is known, more than
    /// [`YAW_SIGNIFICANCE`] standard errors from zero (noise alone crosses 3 se in
    /// 0.3 % of campaigns).
    pub fn significant(&self) -> bool {
        self.yaw.is_finite()
            && self.yaw.abs() > YAW_THRESHOLD
            && !(self.se.is_finite() && self.yaw.abs() <= YAW_SIGNIFICANCE * self.se)
    }
}

/// The current noise pooled over the fits and both currents, A, with its degrees of
/// freedom: σ̂² = Σ n (rms_x² + rms_y²) / Σ 2 (n − 6) (NaN without degrees of freedom).
pub fn pooled_sigma(fits: &[ConditionFit]) -> (f64, usize) {
    let (mut ss, mut dof) = (0.0, 0usize);
    for f in fits {
        if f.n_tests > 6 {
            ss += (f.residual_rms[0].powi(2) + f.residual_rms[1].powi(2)) * f.n_tests as f64;
            dof += 2 * (f.n_tests - 6);
        }
    }
    let sigma = if dof > 0 {
        (ss / dof as f64).sqrt()
    } else {
        f64::NAN
    };
    (sigma, dof)
}

/// The standard error of [`zero_tilt_yaw`] of `fits` (the fits of `raw` under
/// `correction`), rad ([`YawReading::se`]). The readings are
/// γ₁ = atan(a_xx / a_xy) of the i_x fit and γ₂ = atan(−a_yy / a_yx) of the i_y fit;
/// with g the gradient of a reading in its two slopes and G = (XᵀX)⁻¹ of the
/// condition's design (rows ωx, ωy), var γ = σ̂² gᵀ G g.
pub fn yaw_standard_error(
    raw: &RawData,
    fits: &[ConditionFit],
    correction: &MountCorrection,
) -> f64 {
    let (sigma, _) = pooled_sigma(fits);
    if !sigma.is_finite() {
        return f64::NAN;
    }
    let groups = group(raw);
    let (mut var, mut count) = (0.0, 0usize);
    for (f, (_, rows)) in fits.iter().zip(&groups) {
        if !(f.phi_x == 0.0 && f.phi_y == 0.0) {
            continue;
        }
        let Some(g) = crate::coupled_accuracy::design_inverse(raw, rows, correction) else {
            return f64::NAN;
        };
        let c = &f.model.c;
        // γ₁ = atan(c2 / c4): ∂/∂c2 = c4 / (c2² + c4²), ∂/∂c4 = −c2 / (c2² + c4²);
        // γ₂ = atan(−c5 / c3): ∂/∂c3 = c5 / (c3² + c5²), ∂/∂c5 = −c3 / (c3² + c5²);
        // regressor 1 is ωx (c2 of i_x, c3 of i_y), 2 is ωy (c4, c5)
        let d1 = c[2] * c[2] + c[4] * c[4];
        let d2 = c[3] * c[3] + c[5] * c[5];
        for (gx, gy) in [(c[4] / d1, -c[2] / d1), (c[5] / d2, -c[3] / d2)] {
            var += gx * gx * g[(1, 1)] + 2.0 * gx * gy * g[(1, 2)] + gy * gy * g[(2, 2)];
            count += 1;
        }
    }
    if count == 0 {
        return f64::NAN;
    }
    sigma * var.max(0.0).sqrt() / count as f64
}

/// [`YawReading`] of `fits`.
pub fn zero_tilt_yaw(fits: &[ConditionFit]) -> YawReading {
    let yaws: Vec<f64> = fits
        .iter()
        .filter(|f| f.phi_x == 0.0 && f.phi_y == 0.0)
        .flat_map(|f| {
            let c = &f.model.c;
            [(c[2] / c[4]).atan(), (-c[5] / c[3]).atan()]
        })
        .collect();
    if yaws.is_empty() {
        return YawReading {
            yaw: f64::NAN,
            sd: f64::NAN,
            conditions: 0,
            se: f64::NAN,
        };
    }
    let m = yaws.iter().sum::<f64>() / yaws.len() as f64;
    let v = yaws.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (yaws.len().max(2) - 1) as f64;
    YawReading {
        yaw: m,
        sd: v.sqrt(),
        conditions: yaws.len() / 2,
        se: f64::NAN,
    }
}

/// Whether [`calibrate_with`] corrects the mount's yaw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum YawCorrection {
    /// Never (the indicated rate vectors).
    Off,
    /// When the yaw read is significant ([`YawReading::significant`]: above
    /// [`YAW_THRESHOLD`], `fit`'s rule, and more than [`YAW_SIGNIFICANCE`] standard
    /// errors from zero; `cargo xtask calibrate`'s default).
    Auto,
    /// Whenever the data have a zero-tilt condition (the accuracy estimate's bootstrap
    /// re-estimates the yaw of a model that was corrected).
    Always,
}

/// A coupled calibration with the mount's yaw estimated and (as asked) corrected.
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledCalibration {
    /// The model file: surfaces, scaling, envelope and the settings record.
    pub model: gyrowheel_estimator::coupled::file::CoupledModel,
    /// The per-condition fits the surfaces were fitted to (of the corrected rates).
    pub fits: Vec<ConditionFit>,
    /// The yaw read from the fits of the indicated rates.
    pub yaw: YawReading,
    /// The correction applied to every test's rate vector (zero when none).
    pub correction: MountCorrection,
    /// How κ̂ was found (`None` without κ̂ scaling).
    pub kappa_search: Option<KappaSearch>,
}

/// [`calibrate`] with the mount's yaw γ̂ ([`zero_tilt_yaw`] of the fits of the
/// indicated rates) undone in every test's rate vector when `yaw` asks
/// ([`MountCorrection::rate_vector`], the correction `fit` applies to the paper's
/// slopes) and the conditions fitted again. Without a correction the result is
/// bit for bit that of [`calibrate`]; with one, the model's settings record it
/// (`mount_yaw_corrected`, rad).
pub fn calibrate_with(
    raw: &RawData,
    settings: &SurfaceSettings,
    data: &str,
    yaw: YawCorrection,
) -> Result<CoupledCalibration, RatetableError> {
    use gyrowheel_estimator::coupled::file::{
        CoupledModel, CoupledSettings, KappaBracket, Surface, KIND_COUPLED,
    };
    let plain = fit_conditions(raw)?;
    let mut reading = zero_tilt_yaw(&plain);
    if reading.conditions > 0 {
        reading.se = yaw_standard_error(raw, &plain, &MountCorrection::default());
    }
    let apply = reading.yaw.is_finite()
        && match yaw {
            YawCorrection::Off => false,
            YawCorrection::Auto => reading.significant(),
            YawCorrection::Always => true,
        };
    let correction = MountCorrection {
        yaw: if apply { reading.yaw } else { 0.0 },
        ..MountCorrection::default()
    };
    let fits = if apply {
        fit_conditions_with(raw, &correction)?
    } else {
        plain
    };
    let px: Vec<f64> = fits.iter().map(|f| f.phi_x).collect();
    let py: Vec<f64> = fits.iter().map(|f| f.phi_y).collect();
    let ws: Vec<f64> = fits.iter().map(|f| f.omega_s).collect();
    let envelope = gyrowheel_estimator::model::Envelope::of_data(&px, &py, &ws);
    if !(envelope.tilt_max > 0.0 && envelope.spin_max > envelope.spin_min) {
        return Err(RatetableError::Calibration {
            path: raw.path.clone(),
            message: "the calibration needs tilted conditions and at least two spin rates".into(),
        });
    }
    let rate_max = raw
        .rows
        .iter()
        .fold(0.0f64, |a, r| a.max(r.table_rate.abs()));
    let s = fit_surfaces(
        &fits,
        settings,
        envelope.tilt_max,
        (envelope.spin_min, envelope.spin_max),
        rate_max,
    )?;
    let worst = |k: usize| fits.iter().map(|f| f.residual_rms[k]).fold(0.0, f64::max);
    let recorded = CoupledSettings {
        deg_xy: settings.deg_xy,
        deg_z: settings.deg_z,
        kappa_scaling: settings.kappa_scaling,
        conditions: fits.len(),
        condition_fit_rms_max: [worst(0), worst(1)],
        mount_yaw_corrected: apply.then_some(correction.yaw),
        kappa_undetermined: s
            .kappa_search
            .filter(|k| k.at_bracket)
            .map(|k| KappaBracket {
                searched: k.searched,
                bracket: k.bracket,
            }),
        ..CoupledSettings::default()
    };
    let model = CoupledModel {
        format_version: gyrowheel_estimator::model::FORMAT_VERSION,
        kind: KIND_COUPLED.into(),
        producer: format!("gyrowheel calibrate {}", env!("CARGO_PKG_VERSION")),
        data: data.into(),
        settings: recorded,
        envelope,
        deg_xy: s.basis.deg_xy,
        deg_z: s.basis.deg_z,
        tilt_max: s.scaling.tilt_max,
        spin_mid: s.scaling.spin_mid,
        spin_half: s.scaling.spin_half,
        kappa: s.scaling.kappa,
        surfaces: (0..COEF_NAMES.len())
            .map(|k| Surface {
                name: COEF_NAMES[k].into(),
                coef: s.coef[k].clone(),
                residual_max: s.residual_max[k],
                value_max: s.value_max[k],
            })
            .collect(),
        omega_z_surfaces: Vec::new(),
        rate_derivative_surfaces: Vec::new(),
        rate_derivative_degrees: None,
        omega_z_max: None,
        omega_dot_max: None,
    };
    // What is written must load.
    if let Err(e) = model.compile(std::path::Path::new(data)) {
        return Err(RatetableError::Calibration {
            path: raw.path.clone(),
            message: format!("the calibrated model does not compile: {e}"),
        });
    }
    Ok(CoupledCalibration {
        model,
        fits,
        yaw: reading,
        correction,
        kappa_search: s.kappa_search,
    })
}

/// The directions of the ω_cz tests: the spin axis z_c and the two diagonals
/// (x_c + z_c)/√2, (y_c + z_c)/√2 (the unit mounted so that the table axis has a
/// spin-axis component).
pub fn omega_z_axes() -> [Vector3<f64>; 3] {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    [
        Vector3::z(),
        Vector3::new(h, 0.0, h),
        Vector3::new(0.0, h, h),
    ]
}

/// The ω_cz terms at one condition by the steady method (the ideal loop's held
/// currents, model.md §6): tests about [`omega_z_axes`] at `rates`, and per current a
/// least-squares fit of (a_kz, q_kzz, q_kxz, q_kyz) to the currents less the
/// condition's own second-order (x–y) model. Returns the 8 coefficients in the layout
/// of `gyrowheel_estimator::coupled::EXT_NAMES` and the RMS residual (A).
pub fn steady_omega_z_terms(
    p: &Params,
    fit: &ConditionFit,
    rates: &[f64],
) -> Result<([f64; N_ZCOEF], f64), RatetableError> {
    let err = |message: String| RatetableError::Calibration {
        path: "omega_z tests".into(),
        message: format!(
            "at phi_x = {}, phi_y = {}, omega_s = {}: {message}",
            fit.phi_x, fit.phi_y, fit.omega_s
        ),
    };
    let axes = omega_z_axes();
    let n = axes.len() * rates.len();
    let mut a = DMatrix::zeros(n, 4);
    let mut t = [DVector::zeros(n), DVector::zeros(n)];
    let mut row = 0;
    for d in axes {
        for &r in rates {
            let w = d * r;
            let cond = Condition {
                phi_x: fit.phi_x,
                phi_y: fit.phi_y,
                omega_s: fit.omega_s,
                omega_c: w,
            };
            let st = steady_state(p, &cond).map_err(|e| err(e.to_string()))?;
            let base = fit.model.currents([w.x, w.y]);
            for (j, v) in [w.z, w.z * w.z, w.x * w.z, w.y * w.z].iter().enumerate() {
                a[(row, j)] = *v;
            }
            t[0][row] = st.i_x - base[0];
            t[1][row] = st.i_y - base[1];
            row += 1;
        }
    }
    let scale: Vec<f64> = (0..4).map(|j| a.column(j).amax().max(1e-300)).collect();
    for (j, sc) in scale.iter().enumerate() {
        a.column_mut(j).scale_mut(1.0 / sc);
    }
    let svd = a.clone().svd(true, true);
    if !(svd.singular_values.min() > 1e-10 * svd.singular_values.max()) {
        return Err(err(
            "the omega_z tests do not determine the omega_z terms (need at least 2 distinct nonzero rates)".into(),
        ));
    }
    let mut c = [0.0; N_ZCOEF];
    let mut ss = 0.0;
    for (k, tk) in t.iter().enumerate() {
        let x = svd.solve(tk, 0.0).map_err(|e| err(e.to_string()))?;
        ss += (&a * &x - tk).norm_squared();
        for j in 0..4 {
            c[2 * j + k] = x[j] / scale[j];
        }
    }
    Ok((c, (ss / (2 * n) as f64).sqrt()))
}

/// The ω̇_c term at one condition by the steady method: D = ∂ī/∂ω̇_c of the held motion
/// ([`gyrowheel_dynamics::steady::rate_derivative_term`]), which is what a ramp test at
/// constant ω̇_c gives, averaged over the spin angle at which its window starts, on the
/// ideal loop. Layout d_xx, d_yx, d_xy, d_yy (of `EXT_NAMES` 8..12).
pub fn steady_rate_derivative_terms(
    p: &Params,
    fit: &ConditionFit,
) -> Result<[f64; N_DCOEF], RatetableError> {
    let cond = Condition {
        phi_x: fit.phi_x,
        phi_y: fit.phi_y,
        omega_s: fit.omega_s,
        omega_c: Vector3::zeros(),
    };
    let d = rate_derivative_term(p, &cond, DEFAULT_POINTS).map_err(|e| {
        RatetableError::Calibration {
            path: "ramp tests".into(),
            message: format!(
                "at phi_x = {}, phi_y = {}, omega_s = {}: {e}",
                fit.phi_x, fit.phi_y, fit.omega_s
            ),
        }
    })?;
    Ok([d[0][0], d[1][0], d[0][1], d[1][1]])
}

/// Least-squares Chebyshev surfaces, in `basis` (default `model`'s) and `model`'s
/// scaling (its κ̂ factor included), of per-condition values `values[i][k]` at the
/// conditions `at[i]` = (φx, φy, ωs), named `names[k]`: the model file's extension
/// surfaces.
pub fn extension_surfaces(
    model: &gyrowheel_estimator::coupled::file::CoupledModel,
    basis: Option<ChebBasis>,
    at: &[[f64; 3]],
    values: &[&[f64]],
    names: &[&str],
) -> Result<Vec<gyrowheel_estimator::coupled::file::Surface>, RatetableError> {
    use gyrowheel_estimator::coupled::file::Surface;
    let bad = |message: String| RatetableError::Settings {
        field: "deg_xy".into(),
        message,
    };
    let basis = basis.unwrap_or(ChebBasis {
        deg_xy: model.deg_xy,
        deg_z: model.deg_z,
    });
    if !basis.is_supported() {
        return Err(bad(format!(
            "degrees ({}, {}) beyond the supported maximum",
            basis.deg_xy, basis.deg_z
        )));
    }
    let scaling = Scaling {
        tilt_max: model.tilt_max,
        spin_mid: model.spin_mid,
        spin_half: model.spin_half,
        kappa: model.kappa,
    };
    let (n, m) = (at.len(), basis.n_terms());
    if n < m || values.len() != n {
        return Err(bad(format!(
            "{m} basis terms need at least as many conditions with values; there are {n} conditions and {} values",
            values.len()
        )));
    }
    let mut a = DMatrix::zeros(n, m);
    let mut terms = vec![0.0; MAX_TERMS];
    let mut factor = Vec::with_capacity(n);
    for (i, f) in at.iter().enumerate() {
        let (xyz, g) = scaling.apply(f[0], f[1], f[2]);
        basis.eval(xyz[0], xyz[1], xyz[2], &mut terms);
        for j in 0..m {
            a[(i, j)] = terms[j];
        }
        factor.push(1.0 / g);
    }
    let svd = a.clone().svd(true, true);
    if !(svd.singular_values.min() > 1e-12 * svd.singular_values.max()) {
        return Err(bad(
            "the conditions do not determine the surfaces (rank-deficient)".into(),
        ));
    }
    let mut out = Vec::with_capacity(names.len());
    for (k, name) in names.iter().enumerate() {
        let t = DVector::from_fn(n, |i, _| values[i][k] * factor[i]);
        let x = svd.solve(&t, 0.0).map_err(|e| bad(e.to_string()))?;
        let r = &a * &x - &t;
        out.push(Surface {
            name: (*name).into(),
            coef: x.iter().copied().collect(),
            residual_max: (0..n).map(|i| (r[i] / factor[i]).abs()).fold(0.0, f64::max),
            value_max: values.iter().map(|v| v[k].abs()).fold(0.0, f64::max),
        });
    }
    Ok(out)
}

/// What [`extend_by_steady_method`] adds to a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExtensionSettings {
    /// The table rates of the ω_cz tests (about each of [`omega_z_axes`]), rad/s.
    pub omega_z_rates: Vec<f64>,
    /// Whether to add ω_cz terms.
    pub omega_z: bool,
    /// Whether to add the ω̇_c term.
    pub rate_derivative: bool,
    /// The range of case accelerations |ω̇_cx|, |ω̇_cy| (rad/s²) the steady-method ω̇_c
    /// term is declared for (stored in the model as its `omega_dot_max`; rows beyond it
    /// are flagged). The term is derived from the held motion, not fitted to tests, so
    /// this is a declared range: the one over which the extension was verified
    /// (docs/coupled.md).
    pub omega_dot_max: f64,
}

impl Default for ExtensionSettings {
    fn default() -> Self {
        ExtensionSettings {
            omega_z_rates: vec![-0.05, -0.025, 0.025, 0.05],
            omega_z: true,
            rate_derivative: true,
            omega_dot_max: 0.02,
        }
    }
}

/// The largest per-condition RMS residual of the ω_cz fits (A) and the largest surface
/// residual of any extension coefficient relative to that coefficient's range.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExtensionFit {
    /// The largest per-condition RMS residual of the ω_cz fits, A.
    pub omega_z_fit_rms_max: f64,
    /// The largest surface residual of an extension coefficient over its range.
    pub surface_residual_rel_max: f64,
}

/// Adds the ω_cz and ω̇_c surfaces to a coupled model from the unit's ideal loop (the
/// steady method: [`steady_omega_z_terms`] and [`steady_rate_derivative_terms`] at
/// every condition of `fits`, in parallel and collected in order: the same bits at any
/// thread count), recorded in the model's settings. The result is checked to compile
/// through the estimator's loader.
pub fn extend_by_steady_method(
    model: &mut gyrowheel_estimator::coupled::file::CoupledModel,
    fits: &[ConditionFit],
    p: &Params,
    settings: &ExtensionSettings,
) -> Result<ExtensionFit, RatetableError> {
    use gyrowheel_estimator::coupled::file::{OmegaZTerms, RateDerivativeTerm};
    use gyrowheel_estimator::coupled::EXT_NAMES;
    let mut out = ExtensionFit::default();
    let at: Vec<[f64; 3]> = fits.iter().map(|f| [f.phi_x, f.phi_y, f.omega_s]).collect();
    let rel = |s: &[gyrowheel_estimator::coupled::file::Surface]| {
        s.iter()
            .map(|s| s.residual_max / s.value_max.max(1e-300))
            .fold(0.0, f64::max)
    };
    if settings.omega_z {
        let rates = &settings.omega_z_rates;
        if rates.iter().any(|r| !r.is_finite()) || rates.iter().filter(|r| **r != 0.0).count() < 2 {
            return Err(RatetableError::Settings {
                field: "omega_z_rates".into(),
                message:
                    "the omega_z test rates must be finite, at least two of them nonzero (rad/s)"
                        .into(),
            });
        }
        let per: Vec<([f64; N_ZCOEF], f64)> = fits
            .par_iter()
            .map(|f| steady_omega_z_terms(p, f, &settings.omega_z_rates))
            .collect::<Result<_, _>>()?;
        let vals: Vec<&[f64]> = per.iter().map(|v| &v.0[..]).collect();
        model.omega_z_surfaces =
            extension_surfaces(model, None, &at, &vals, &EXT_NAMES[..N_ZCOEF])?;
        out.omega_z_fit_rms_max = per.iter().map(|v| v.1).fold(0.0, f64::max);
        // the envelope of the ω_cz input: the largest test rate
        model.omega_z_max = Some(rates.iter().map(|r| r.abs()).fold(0.0, f64::max));
        out.surface_residual_rel_max = rel(&model.omega_z_surfaces);
        model.settings.omega_z_terms = Some(OmegaZTerms::Steady {
            rates: settings.omega_z_rates.clone(),
        });
    }
    if settings.rate_derivative {
        let m = settings.omega_dot_max;
        if !(m.is_finite() && m > 0.0 && m <= 1e3) {
            return Err(RatetableError::Settings {
                field: "omega_dot_max".into(),
                message: "must be positive and at most 1e3 (rad/s²)".into(),
            });
        }
        model.omega_dot_max = Some(m);
        let per: Vec<[f64; N_DCOEF]> = fits
            .par_iter()
            .map(|f| steady_rate_derivative_terms(p, f))
            .collect::<Result<_, _>>()?;
        let vals: Vec<&[f64]> = per.iter().map(|v| &v[..]).collect();
        model.rate_derivative_surfaces =
            extension_surfaces(model, None, &at, &vals, &EXT_NAMES[N_ZCOEF..])?;
        model.rate_derivative_degrees = None;
        out.surface_residual_rel_max = out
            .surface_residual_rel_max
            .max(rel(&model.rate_derivative_surfaces));
        model.settings.rate_derivative_term = Some(RateDerivativeTerm::Steady);
    }
    if let Err(e) = model.compile_extended(std::path::Path::new(&model.data)) {
        return Err(RatetableError::Calibration {
            path: model.data.clone().into(),
            message: format!("the extended model does not compile: {e}"),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::RawRow;
    use gyrowheel_dynamics::steady::{steady_state, Condition};
    use gyrowheel_dynamics::Params;
    use nalgebra::Vector3;
    use std::path::PathBuf;

    fn raw_for(p: &Params, conds: &[(f64, f64, f64)], rates: &[f64]) -> RawData {
        raw_with(p, conds, rates, |axis, r| axis.direction() * r)
    }

    /// The noise-free raw file of `conds` × the three mounts × `rates`, the table's rate
    /// vector of each test given by `rate(axis, table rate)` (a yawed mount, …).
    fn raw_with(
        p: &Params,
        conds: &[(f64, f64, f64)],
        rates: &[f64],
        rate: impl Fn(Axis, f64) -> Vector3<f64>,
    ) -> RawData {
        let mut rows = vec![];
        for &(fx, fy, ws) in conds {
            for axis in [Axis::X, Axis::Y, Axis::XY] {
                for &r in rates {
                    let w = rate(axis, r);
                    let s = steady_state(
                        p,
                        &Condition {
                            phi_x: fx,
                            phi_y: fy,
                            omega_s: ws,
                            omega_c: Vector3::new(w.x, w.y, 0.0),
                        },
                    )
                    .unwrap();
                    rows.push(RawRow {
                        axis,
                        phi_x: fx,
                        phi_y: fy,
                        omega_s: ws,
                        table_rate: r,
                        i_x: s.i_x,
                        i_y: s.i_y,
                    });
                }
            }
        }
        let n = rows.len();
        RawData {
            path: PathBuf::from("mem.csv"),
            rows,
            lines: (2..n as u64 + 2).collect(),
        }
    }

    /// The ideal loop's currents are exactly quadratic in ω: the per-condition fit must
    /// reproduce currents at rates about other axes (both at once) to round-off.
    #[test]
    fn second_order_model_is_exact_for_the_ideal_loop() {
        let p = Params::DESIGN;
        let rates: Vec<f64> = (0..11).map(|k| -0.05 + 0.01 * k as f64).collect();
        let conds = [
            (0.06, -0.02, 180.64),
            (0.0, 0.0, 133.52),
            (-0.04, 0.05, 157.08),
        ];
        let raw = raw_for(&p, &conds, &rates);
        let fits = fit_conditions(&raw).unwrap();
        assert_eq!(fits.len(), 3);
        for f in &fits {
            assert!(
                f.residual_rms[0] < 1e-13 && f.residual_rms[1] < 1e-13,
                "{:?}",
                f.residual_rms
            );
            for (wx, wy) in [(0.05, -0.04), (-0.03, -0.05), (0.01, 0.02)] {
                let s = steady_state(
                    &p,
                    &Condition {
                        phi_x: f.phi_x,
                        phi_y: f.phi_y,
                        omega_s: f.omega_s,
                        omega_c: Vector3::new(wx, wy, 0.0),
                    },
                )
                .unwrap();
                let i = f.model.currents([wx, wy]);
                assert!(
                    (i[0] - s.i_x).abs() < 1e-12 && (i[1] - s.i_y).abs() < 1e-12,
                    "{i:?} vs {} {}",
                    s.i_x,
                    s.i_y
                );
                let w = f.model.invert([s.i_x, s.i_y]).unwrap();
                assert!((w[0] - wx).abs() < 1e-12 && (w[1] - wy).abs() < 1e-12);
            }
        }
        // The paper's Eq. (18) ignores a_xx (i_x's response to ω_cx): at 4° tilt it is
        // far from negligible, worth more than 1e-6 rad/s at a 0.05 rad/s rate.
        let c = fits[0].model.c;
        assert!(
            (c[2] * 0.05 / c[3]).abs() > 1e-6,
            "a_xx = {} vs a_yx = {}",
            c[2],
            c[3]
        );
    }

    #[test]
    fn kappa_is_identified_from_the_rate_gain() {
        for kappa in [20.0, 22.0] {
            let p = Params {
                kappa,
                ..Params::DESIGN
            };
            let rates = [-0.05, 0.0, 0.05];
            let mut conds = vec![(0.0, 0.0, 150.0)];
            for k in 1..=8 {
                let phi = (0.5 * k as f64).to_radians();
                conds.push((phi * 0.3f64.cos(), phi * 0.3f64.sin(), 150.0));
            }
            let fits = fit_conditions(&raw_for(&p, &conds, &rates)).unwrap();
            let k = identify_kappa(&fits);
            assert!((k - kappa).abs() < 0.02 * kappa, "κ̂ = {k} for κ = {kappa}");
        }
    }

    #[test]
    fn too_few_axes_or_rates_are_refused_naming_the_condition() {
        let p = Params::DESIGN;
        let mut raw = raw_for(&p, &[(0.01, 0.0, 150.0)], &[-0.05, 0.0, 0.05]);
        raw.rows.retain(|r| r.axis != Axis::XY);
        let e = fit_conditions(&raw).unwrap_err().to_string();
        assert!(e.contains("xy") && e.contains("mem.csv"), "{e}");
    }
    /// The yaw read at the zero-tilt conditions and its standard error: a real mount
    /// yaw of 1 to 10 mrad is found (within 4 standard errors) and, undone, leaves no
    /// significant yaw, under a current noise of 1e-4 A per test mean; noise alone is
    /// never significant over 20 seeds, and the standard error is the spread of the
    /// readings over the seeds (within 0.6–1.6×).
    #[test]
    fn the_yaw_is_significant_beyond_its_standard_error_only() {
        use rand_distr::{Distribution, Normal};
        let p = Params::DESIGN;
        let rates: Vec<f64> = (0..11).map(|k| -0.05 + 0.01 * k as f64).collect();
        let conds = [(0.0, 0.0, 133.52), (0.0, 0.0, 157.08), (0.0, 0.0, 180.64)];
        let sigma = 1e-4;
        let yawed = |gamma: f64| {
            let mount = MountCorrection {
                yaw: gamma,
                ..MountCorrection::default()
            };
            raw_with(&p, &conds, &rates, |axis, r| {
                mount.rate_vector(axis, r, false)
            })
        };
        let noisy = |raw: &RawData, seed: u64| {
            let mut rng = crate::lab::lab_rng(seed, 7);
            let n = Normal::new(0.0, sigma).unwrap();
            let mut out = raw.clone();
            for r in out.rows.iter_mut() {
                r.i_x += n.sample(&mut rng);
                r.i_y += n.sample(&mut rng);
            }
            out
        };
        let read = |raw: &RawData, c: &MountCorrection| {
            let fits = fit_conditions_with(raw, c).unwrap();
            let mut y = zero_tilt_yaw(&fits);
            y.se = yaw_standard_error(raw, &fits, c);
            y
        };
        let clean = yawed(0.0);
        let mut readings = vec![];
        let mut se = vec![];
        for seed in 1..=20 {
            let y = read(&noisy(&clean, seed), &MountCorrection::default());
            assert!(!y.significant(), "noise alone flagged: {y:?}");
            readings.push(y.yaw);
            se.push(y.se);
        }
        let m = readings.iter().sum::<f64>() / 20.0;
        let sd = (readings.iter().map(|y| (y - m).powi(2)).sum::<f64>() / 19.0).sqrt();
        let se_mean = se.iter().sum::<f64>() / 20.0;
        assert!(
            sd > 0.6 * se_mean && sd < 1.6 * se_mean,
            "spread {sd:e} against the standard error {se_mean:e}"
        );
        for gamma in [1e-3, 1e-2] {
            let raw = yawed(gamma);
            for seed in 1..=3 {
                let data = noisy(&raw, seed);
                let y = read(&data, &MountCorrection::default());
                assert!(y.significant(), "{gamma}: {y:?}");
                assert!((y.yaw - gamma).abs() < 4.0 * y.se, "{gamma}: {y:?}");
                let undone = MountCorrection {
                    yaw: y.yaw,
                    ..MountCorrection::default()
                };
                let left = read(&data, &undone);
                assert!(!left.significant(), "{gamma} undone: {left:?}");
                assert!(left.yaw.abs() < 4.0 * left.se, "{gamma} undone: {left:?}");
            }
        }
    }
}
