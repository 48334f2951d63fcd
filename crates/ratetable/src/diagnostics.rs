//! What the fit of Eq. (20) says about the campaign's noise and systematic errors
//! (beyond the paper; docs/lab.md).
//!
//! Per condition and axis, with the regression ω_k = k u_k − δ of [`crate::fit`]
//! (u = −i_y about x_c, u = i_x about y_c), n tests, S_uu = Σ(u_k − ū)² and the
//! residual variance s² = SS/(n − 2):
//!
//! * standard errors se(k) = s/√S_uu, se(δ) = s √(1/n + ū²/S_uu), cov(k, δ) = ū s²/S_uu
//!   (δ = k ū − ω̄);
//! * through Eq. (28) at a table rate ω (u(ω) = (ω + δ)/k), the 1σ error of the
//!   calibrated rate at this condition, s √(1/n + (u(ω) − ū)²/S_uu), at both ends of
//!   the condition's rates.
//!
//! The campaign's current noise: a noise σ_i on the currents is a residual k σ_i in
//! rate, so σ̂_i² = Σ SS_q/k² / Σ (n − 3), pooled over conditions and axes, from the
//! residuals SS_q of a *quadratic* fit in u (the currents are second order in ω,
//! docs/coupled.md: the quadratic fit keeps that physics out of the noise). The
//! per-condition rate errors above use k σ̂_i for s.
//!
//! Structure rather than noise:
//! * non-linearity: the pooled F = [Σ (SS_lin − SS_q)/k² / G] / σ̂_i² over the G
//!   condition-axes (≈ 1 for pure noise, spread √(2/G)); its size in rate is the RMS
//!   of the quadratic part, √(Σ (SS_lin − SS_q) / Σ n);
//! * outliers: a test whose quadratic-fit residual exceeds 5 k σ̂_i √(1 − h) (h its
//!   leverage);
//! * a drift across the test order: the residuals of the current read (i_y about
//!   x_c, i_x about y_c, in A) regressed on the test's position
//!   in its condition-axis, that position first made orthogonal to 1, u, u² (so a
//!   campaign whose rates run in monotonic order cannot show a drift this way: it is
//!   absorbed into k, docs/lab.md); pooled slope and its t statistic.
//!
//! Systematic errors the campaign can show: the mount's yaw γ puts sin γ of the
//! table rate on the other case axis, so at zero tilt cross_x k_tx = cross_y k_ty =
//! sin γ (crate::lab); [`FitDiagnostics::yaw`] is their mean over the zero-tilt
//! conditions.
use crate::fit::{groups, FitRow};
use crate::raw::{Axis, RawRow};
use serde::Serialize;

/// The diagnostics of one axis at one condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AxisDiagnostics {
    /// Tests.
    pub n: usize,
    /// Residual RMS of Eq. (20), rad/s (= `rms_x` / `rms_y` of campaign.csv).
    pub rms: f64,
    /// Residual RMS of the quadratic fit in u, rad/s (0 when n ≤ 3).
    pub rms_quadratic: f64,
    /// Standard error of k, (rad/s)/A, from this condition's own residuals (NaN when
    /// n ≤ 2).
    pub se_k: f64,
    /// Standard error of δ, rad/s (NaN when n ≤ 2).
    pub se_delta: f64,
    /// Covariance of k and δ, rad²/(s²·A) (NaN when n ≤ 2).
    pub cov_k_delta: f64,
    /// The current noise this condition's quadratic residuals alone imply, A.
    pub sigma_current: f64,
    /// 1σ rate error of the calibration at this condition from the campaign's
    /// pooled noise, through Eq. (28) at the condition's extreme table rates, rad/s.
    pub rate_sd: f64,
}

/// The diagnostics of one condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ConditionDiagnostics {
    /// Case-frame tilt φx of the condition, rad.
    pub phi_x: f64,
    /// Case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// x_c on the table (k_ty, δ_rex).
    pub x: AxisDiagnostics,
    /// y_c on the table (k_tx, δ_rey).
    pub y: AxisDiagnostics,
}

/// A test whose residual is far outside the noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outlier {
    /// Index of the test in the rows given to [`diagnose`].
    pub row: usize,
    /// Residual of the quadratic fit, rad/s.
    pub residual: f64,
    /// Residual over its standard deviation.
    pub z: f64,
}

/// The campaign's diagnostics (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitDiagnostics {
    /// Per condition, in the order of [`crate::fit_raw`].
    pub conditions: Vec<ConditionDiagnostics>,
    /// The current noise inferred from the residuals, pooled, A.
    pub sigma_current: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// The largest per-condition 1σ rate error through Eq. (28), rad/s.
    pub rate_sd_max: f64,
    /// Its RMS over the conditions and axes, rad/s.
    pub rate_sd_rms: f64,
    /// Non-linearity: the pooled F statistic of the quadratic term in rate.
    pub nonlinearity_f: f64,
    /// Its threshold (5σ of pure noise).
    pub nonlinearity_threshold: f64,
    /// The RMS of the quadratic part in rate, rad/s.
    pub nonlinearity_rms: f64,
    /// Outliers (|z| > 5), at most [`MAX_OUTLIERS`] listed, the largest first.
    pub outliers: Vec<Outlier>,
    /// How many outliers there were (listed or not).
    pub n_outliers: usize,
    /// Drift across the test order: pooled slope of the current residual per test,
    /// A per test (NaN when no condition-axis could show it).
    pub drift_per_test: f64,
    /// Its t statistic.
    pub drift_t: f64,
    /// The condition-axes that could show a drift (rates not in monotonic order).
    pub drift_groups: usize,
    /// The mount's yaw from the zero-tilt cross slopes, rad (NaN without a zero
    /// tilt).
    pub yaw: f64,
    /// Its standard deviation over those conditions, rad.
    pub yaw_sd: f64,
    /// The number of zero-tilt conditions.
    pub yaw_conditions: usize,
}

/// Outliers listed at most.
pub const MAX_OUTLIERS: usize = 20;
/// |z| above which a test is an outlier.
pub const OUTLIER_Z: f64 = 5.0;

/// Least squares of y on the columns of `x` (n × m, row-major in `cols`) by
/// modified Gram–Schmidt; returns the residuals and the hat diagonal. None when the
/// columns are (numerically) dependent.
fn ls_residuals(cols: &[Vec<f64>], y: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = y.len();
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(cols.len());
    for c in cols {
        let mut v = c.clone();
        let norm0 = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        for b in &q {
            let d: f64 = v.iter().zip(b).map(|(a, b)| a * b).sum();
            for (a, b) in v.iter_mut().zip(b) {
                *a -= d * b;
            }
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if !(norm > 1e-10 * norm0) {
            return None;
        }
        v.iter_mut().for_each(|a| *a /= norm);
        q.push(v);
    }
    let mut r = y.to_vec();
    let mut h = vec![0.0; n];
    for b in &q {
        let d: f64 = r.iter().zip(b).map(|(a, b)| a * b).sum();
        for (a, b) in r.iter_mut().zip(b) {
            *a -= d * b;
        }
        for (hi, bi) in h.iter_mut().zip(b) {
            *hi += bi * bi;
        }
    }
    Some((r, h))
}

struct Group {
    x_axis: bool,
    rows: Vec<usize>,
    u: Vec<f64>,
    w: Vec<f64>,
    k: f64,
    delta: f64,
    ss_lin: f64,
    /// Quadratic-fit residuals and leverages (None when n ≤ 3).
    quad: Option<(Vec<f64>, Vec<f64>)>,
}

impl Group {
    fn new(raw: &[RawRow], rows: Vec<usize>, axis: Axis, k: f64, delta: f64) -> Group {
        let u: Vec<f64> = rows
            .iter()
            .map(|&i| match axis {
                Axis::X => -raw[i].i_y,
                _ => raw[i].i_x,
            })
            .collect();
        let w: Vec<f64> = rows.iter().map(|&i| raw[i].table_rate).collect();
        let ss_lin = u
            .iter()
            .zip(&w)
            .map(|(&u, &w)| (w - (k * u - delta)).powi(2))
            .sum();
        let quad = if rows.len() > 3 {
            let ub = u.iter().sum::<f64>() / u.len() as f64;
            let c0 = vec![1.0; u.len()];
            let c1: Vec<f64> = u.iter().map(|x| x - ub).collect();
            let c2: Vec<f64> = c1.iter().map(|x| x * x).collect();
            ls_residuals(&[c0, c1, c2], &w)
        } else {
            None
        };
        Group {
            x_axis: axis == Axis::X,
            rows,
            u,
            w,
            k,
            delta,
            ss_lin,
            quad,
        }
    }
    fn n(&self) -> usize {
        self.rows.len()
    }
    fn ss_quad(&self) -> Option<f64> {
        self.quad
            .as_ref()
            .map(|(r, _)| r.iter().map(|a| a * a).sum())
    }
    fn ub(&self) -> f64 {
        self.u.iter().sum::<f64>() / self.n() as f64
    }
    fn suu(&self) -> f64 {
        let ub = self.ub();
        self.u.iter().map(|x| (x - ub).powi(2)).sum()
    }
    /// 1σ of the calibrated rate at the extreme rates for a residual SD `s` (rad/s).
    fn rate_sd(&self, s: f64) -> f64 {
        let (n, ub, suu) = (self.n() as f64, self.ub(), self.suu());
        let lo = self.w.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = self.w.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        [lo, hi]
            .iter()
            .map(|&w| {
                let u = (w + self.delta) / self.k;
                s * (1.0 / n + (u - ub).powi(2) / suu).sqrt()
            })
            .fold(0.0, f64::max)
    }
    fn axis(&self, sigma: f64) -> AxisDiagnostics {
        let n = self.n();
        let (ub, suu) = (self.ub(), self.suu());
        let s2 = if n > 2 {
            self.ss_lin / (n - 2) as f64
        } else {
            f64::NAN
        };
        let ssq = self.ss_quad();
        AxisDiagnostics {
            n,
            rms: (self.ss_lin / n as f64).sqrt(),
            rms_quadratic: ssq.map_or(0.0, |s| (s / n as f64).sqrt()),
            se_k: (s2 / suu).sqrt(),
            se_delta: (s2 * (1.0 / n as f64 + ub * ub / suu)).sqrt(),
            cov_k_delta: ub * s2 / suu,
            sigma_current: ssq.map_or(f64::NAN, |s| (s / (n - 3) as f64).sqrt() / self.k.abs()),
            rate_sd: self.rate_sd(self.k.abs() * sigma),
        }
    }
}

/// The diagnostics of a campaign: `rows` the raw tests and `fits` their fit of
/// Eq. (20) ([`crate::fit_raw`] of the same rows).
pub fn diagnose(rows: &[RawRow], fits: &[FitRow]) -> FitDiagnostics {
    let gs = groups(rows);
    let mut pairs: Vec<(Group, Group)> = Vec::with_capacity(gs.len());
    for (g, f) in gs.iter().zip(fits) {
        let pick =
            |a: Axis| -> Vec<usize> { g.iter().copied().filter(|&i| rows[i].axis == a).collect() };
        pairs.push((
            Group::new(rows, pick(Axis::X), Axis::X, f.k_ty, f.delta_rex),
            Group::new(rows, pick(Axis::Y), Axis::Y, f.k_tx, f.delta_rey),
        ));
    }
    let all = || pairs.iter().flat_map(|(a, b)| [a, b]);
    // Pooled noise in current units from the quadratic residuals (linear if no group
    // has more than 3 tests).
    let (mut ssq, mut dof, mut ssl, mut dofl) = (0.0, 0usize, 0.0, 0usize);
    let (mut extra, mut gq, mut n_tot, mut ss_extra_rate) = (0.0, 0usize, 0usize, 0.0);
    for g in all() {
        let k2 = g.k * g.k;
        n_tot += g.n();
        if g.n() > 2 {
            ssl += g.ss_lin / k2;
            dofl += g.n() - 2;
        }
        if let Some(s) = g.ss_quad() {
            ssq += s / k2;
            dof += g.n() - 3;
            extra += (g.ss_lin - s).max(0.0) / k2;
            ss_extra_rate += (g.ss_lin - s).max(0.0);
            gq += 1;
        }
    }
    let (sigma, dof) = if dof > 0 {
        ((ssq / dof as f64).sqrt(), dof)
    } else if dofl > 0 {
        ((ssl / dofl as f64).sqrt(), dofl)
    } else {
        (f64::NAN, 0)
    };
    let conditions: Vec<ConditionDiagnostics> = pairs
        .iter()
        .zip(fits)
        .map(|((gx, gy), f)| ConditionDiagnostics {
            phi_x: f.phi_x,
            phi_y: f.phi_y,
            omega_s: f.omega_s,
            x: gx.axis(sigma),
            y: gy.axis(sigma),
        })
        .collect();
    let sds: Vec<f64> = conditions
        .iter()
        .flat_map(|c| [c.x.rate_sd, c.y.rate_sd])
        .collect();
    let rate_sd_max = sds.iter().cloned().fold(0.0, f64::max);
    let rate_sd_rms = (sds.iter().map(|a| a * a).sum::<f64>() / sds.len().max(1) as f64).sqrt();
    // Non-linearity.
    let (nonlinearity_f, nonlinearity_threshold) = if gq > 0 && dof > 0 {
        let f = (extra / gq as f64) / (sigma * sigma);
        (f, 1.0 + 5.0 * (2.0 / gq as f64 + 2.0 / dof as f64).sqrt())
    } else {
        (f64::NAN, f64::NAN)
    };
    let nonlinearity_rms = (ss_extra_rate / n_tot.max(1) as f64).sqrt();
    // Outliers.
    let mut outliers = Vec::new();
    for g in all() {
        if let Some((r, h)) = &g.quad {
            let sd = g.k.abs() * sigma;
            for (j, (&ri, &hi)) in r.iter().zip(h).enumerate() {
                let z = ri / (sd * (1.0 - hi).max(1e-12).sqrt());
                if z.abs() > OUTLIER_Z {
                    outliers.push(Outlier {
                        row: g.rows[j],
                        residual: ri,
                        z,
                    });
                }
            }
        }
    }
    outliers.sort_by(|a, b| b.z.abs().total_cmp(&a.z.abs()));
    let n_outliers = outliers.len();
    outliers.truncate(MAX_OUTLIERS);
    // Drift across the test order within each condition-axis.
    let (mut sxy, mut sxx, mut groups_d) = (0.0, 0.0, 0usize);
    for g in all() {
        let Some((r, _)) = &g.quad else { continue };
        let n = g.n();
        let ub = g.ub();
        let c0 = vec![1.0; n];
        let c1: Vec<f64> = g.u.iter().map(|x| x - ub).collect();
        let c2: Vec<f64> = c1.iter().map(|x| x * x).collect();
        let pos: Vec<f64> = (0..n).map(|j| j as f64).collect();
        let pbar = (n - 1) as f64 / 2.0;
        let spp: f64 = pos.iter().map(|p| (p - pbar).powi(2)).sum();
        let Some((pt, _)) = ls_residuals(&[c0, c1, c2], &pos) else {
            continue;
        };
        let s2: f64 = pt.iter().map(|a| a * a).sum();
        if !(s2 > 1e-6 * spp) {
            continue; // position collinear with u, u²: monotonic rates
        }
        groups_d += 1;
        // Residuals of the current read (i_y about x_c, i_x about y_c): an error e in
        // u leaves −k e in the rate residual, and u = −i_y about x_c, u = i_x about y_c.
        let sign = if g.x_axis { 1.0 } else { -1.0 };
        for (p, ri) in pt.iter().zip(r) {
            sxy += p * sign * ri / g.k;
            sxx += p * p;
        }
    }
    let (drift_per_test, drift_t) = if groups_d > 0 && sxx > 0.0 {
        let b = sxy / sxx;
        (b, b / (sigma / sxx.sqrt()))
    } else {
        (f64::NAN, f64::NAN)
    };
    // Mount yaw from the zero-tilt cross slopes.
    let yaws: Vec<f64> = fits
        .iter()
        .filter(|f| f.phi_x == 0.0 && f.phi_y == 0.0)
        .flat_map(|f| [f.cross_x * f.k_tx, f.cross_y * f.k_ty])
        .collect();
    let (yaw, yaw_sd) = if yaws.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        let m = yaws.iter().sum::<f64>() / yaws.len() as f64;
        let v = yaws.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (yaws.len().max(2) - 1) as f64;
        (m, v.sqrt())
    };
    FitDiagnostics {
        conditions,
        sigma_current: sigma,
        dof,
        rate_sd_max,
        rate_sd_rms,
        nonlinearity_f,
        nonlinearity_threshold,
        nonlinearity_rms,
        outliers,
        n_outliers,
        drift_per_test,
        drift_t,
        drift_groups: groups_d,
        yaw,
        yaw_sd,
        yaw_conditions: yaws.len() / 2,
    }
}
