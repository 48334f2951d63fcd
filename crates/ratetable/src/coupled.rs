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
use gyrowheel_estimator::coupled::{
    ChebBasis, Scaling, SecondOrder, COEF_NAMES, MAX_TERMS, N_COEF,
};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The second-order model fitted at one operating condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditionFit {
    pub phi_x: f64,
    pub phi_y: f64,
    pub omega_s: f64,
    pub model: SecondOrder,
    /// RMS residual of the fit of i_x and of i_y, A.
    pub residual_rms: [f64; 2],
    /// Number of tests used.
    pub n_tests: usize,
}

/// Groups raw rows by exact condition, in order of first appearance.
fn group(raw: &RawData) -> Vec<(usize, Vec<usize>)> {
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
    let mut out = Vec::new();
    for (first, rows) in group(raw) {
        let r0 = raw.rows[first];
        let err = |message: String| RatetableError::Fit {
            path: raw.path.clone(),
            line: raw.lines.get(first).copied().unwrap_or(0),
            phi_x: r0.phi_x,
            phi_y: r0.phi_y,
            omega_s: r0.omega_s,
            message,
        };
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
            let row = raw.rows[r];
            let w = row.axis.direction() * row.table_rate;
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
    pub basis: ChebBasis,
    pub scaling: Scaling,
    /// One coefficient vector per model coefficient, in basis order.
    pub coef: Vec<Vec<f64>>,
    /// Largest absolute fit residual over the conditions, per coefficient (its own unit).
    pub residual_max: Vec<f64>,
    /// Largest absolute value of each coefficient over the conditions (for scale).
    pub value_max: Vec<f64>,
}

/// Least-squares Chebyshev surfaces for the 12 coefficients over the conditions.
/// `tilt_max`, `spin` give the scaling (the envelope the surfaces are valid in).
pub fn fit_surfaces(
    fits: &[ConditionFit],
    settings: &SurfaceSettings,
    tilt_max: f64,
    spin: (f64, f64),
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
    // All 12 surfaces for a κ̂: (coefficients, max |residual| per coefficient).
    let fit_all = |kappa: f64| -> Result<(Vec<Vec<f64>>, Vec<f64>), RatetableError> {
        let mut coef = Vec::with_capacity(N_COEF);
        let mut res = Vec::with_capacity(N_COEF);
        for k in 0..N_COEF {
            let t = DVector::from_fn(n, |i, _| fits[i].model.c[k] * (1.0 - kappa * p2[i]));
            let x = svd
                .solve(&t, 0.0)
                .map_err(|e| bad(COEF_NAMES[k], e.to_string()))?;
            let r = &a * &x - &t;
            res.push(
                (0..n)
                    .map(|i| (r[i] / (1.0 - kappa * p2[i])).abs())
                    .fold(0.0, f64::max),
            );
            coef.push(x.iter().copied().collect());
        }
        Ok((coef, res))
    };
    // κ̂: first from the rate gain (identify_kappa), then refined by a golden-section
    // search for the smallest relative surface residual: the gain's κ̂ also carries
    // the O(φ²) part of the remaining nonlinearity, and the surfaces decide better.
    let kappa = if settings.kappa_scaling {
        let k0 = identify_kappa(fits);
        let cost = |k: f64| -> Result<f64, RatetableError> {
            let (_, r) = fit_all(k)?;
            Ok(r.iter()
                .zip(&value_max)
                .map(|(r, v)| (r / v.max(1e-300)).powi(2))
                .sum())
        };
        let (mut lo, mut hi) = (k0 - 0.1 * k0.abs() - 0.5, k0 + 0.1 * k0.abs() + 0.5);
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
        if cost(best)? <= cost(k0)? {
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
    let (coef, residual_max) = fit_all(kappa)?;
    Ok(Surfaces {
        basis,
        scaling,
        coef,
        residual_max,
        value_max,
    })
}

/// The whole coupled calibration of a raw rate-table data set (tests about x, y and
/// the diagonal): the per-condition fits ([`fit_conditions`]), the Chebyshev surfaces
/// ([`fit_surfaces`]) over the data's envelope, and the model file of kind
/// `coupled-second-order`, checked to compile through the estimator's own loader.
/// `data` is how the model file names its data (a path, as given).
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
    use gyrowheel_estimator::coupled::file::{CoupledModel, Surface, KIND_COUPLED};
    let fits = fit_conditions(raw)?;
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
    let s = fit_surfaces(
        &fits,
        settings,
        envelope.tilt_max,
        (envelope.spin_min, envelope.spin_max),
    )?;
    let mut map = BTreeMap::new();
    map.insert("deg_xy".into(), settings.deg_xy.to_string());
    map.insert("deg_z".into(), settings.deg_z.to_string());
    map.insert("kappa_scaling".into(), settings.kappa_scaling.to_string());
    map.insert("conditions".into(), fits.len().to_string());
    let worst = |k: usize| fits.iter().map(|f| f.residual_rms[k]).fold(0.0, f64::max);
    map.insert(
        "condition_fit_rms_max_i_x".into(),
        format!("{:e}", worst(0)),
    );
    map.insert(
        "condition_fit_rms_max_i_y".into(),
        format!("{:e}", worst(1)),
    );
    let model = CoupledModel {
        format_version: gyrowheel_estimator::model::FORMAT_VERSION,
        kind: KIND_COUPLED.into(),
        producer: format!("gyrowheel calibrate {}", env!("CARGO_PKG_VERSION")),
        data: data.into(),
        settings: map,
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
    };
    // What is written must load.
    if let Err(e) = model.compile(std::path::Path::new(data)) {
        return Err(RatetableError::Calibration {
            path: raw.path.clone(),
            message: format!("the calibrated model does not compile: {e}"),
        });
    }
    Ok((model, fits))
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
        let mut rows = vec![];
        for &(fx, fy, ws) in conds {
            for axis in [Axis::X, Axis::Y, Axis::XY] {
                for &r in rates {
                    let w = axis.direction() * r;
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
}
