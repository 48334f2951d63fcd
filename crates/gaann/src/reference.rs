//! The reference surface: a second model of a campaign, with no random start and no
//! training, which audits the paper's networks (the accuracy estimate) and chooses
//! among their restarts (`choose: reference`).
use crate::campaign::CampaignData;
use gyrowheel_estimator::baseline::{self, BaselineKind};
use gyrowheel_estimator::coupled::ChebBasis;
use gyrowheel_estimator::model::Envelope;
use nalgebra::{DMatrix, DVector};

/// Distinct values of `v` (sorted), merging values closer than `tol`.
pub(crate) fn distinct(mut v: Vec<f64>, tol: f64) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::new();
    for x in v {
        if out.last().is_none_or(|&l| x - l > tol) {
            out.push(x);
        }
    }
    out
}

/// Chebyshev degrees of the reference surface: T_a(x) T_b(y) T_c(z), a + b ≤ 4, c ≤ 3
/// (60 terms; on the paper's grid of 287 conditions, 33 tilt points per spin rate
/// remain when a direction is held out).
pub const REFERENCE_BASIS: ChebBasis = ChebBasis {
    deg_xy: 4,
    deg_z: 3,
};

/// The reference basis for a campaign: [`REFERENCE_BASIS`], its degree in ωs capped at
/// (distinct spin rates − 1) and its degree in the tilt at what the distinct tilt
/// points carry ((d + 1)(d + 2)/2 ≤ their number − 1), so that a small grid gets a
/// smaller surface rather than an underdetermined one.
pub fn reference_basis(data: &CampaignData) -> ChebBasis {
    let n = data.n_rows();
    let smax = data.omega_s.iter().cloned().fold(0.0, f64::max);
    let spins = distinct(data.omega_s.clone(), 1e-9 * smax.max(1.0)).len();
    let mut tilts: Vec<(f64, f64)> = (0..n).map(|r| (data.phi_x[r], data.phi_y[r])).collect();
    tilts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    tilts.dedup_by(|a, b| (a.0 - b.0).abs() <= 1e-12 && (a.1 - b.1).abs() <= 1e-12);
    let mut deg_xy = REFERENCE_BASIS.deg_xy;
    while deg_xy > 0 && (deg_xy + 1) * (deg_xy + 2) / 2 > tilts.len().saturating_sub(1) {
        deg_xy -= 1;
    }
    ChebBasis {
        deg_xy,
        deg_z: REFERENCE_BASIS.deg_z.min(spins.saturating_sub(1)),
    }
}

/// One least-squares system of [`Reference::fit_truncated`]: its kind, matrix, SVD and
/// leverage rows.
type Solved = (
    BaselineKind,
    DMatrix<f64>,
    nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>,
    DMatrix<f64>,
);

/// A second model of the same campaign, used to audit the networks: each target is
/// fitted by one linear least-squares problem over the physics baseline's features
/// ([`gyrowheel_estimator::baseline`]) together with a Chebyshev surface
/// ([`REFERENCE_BASIS`]) in the normalized inputs (minimum-norm solution by SVD: the
/// two sets share their constant and linear-in-ωs directions). It has no random start
/// and no training: it is the same for every seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    basis: ChebBasis,
    tilt_max: f64,
    spin_mid: f64,
    spin_half: f64,
    /// Per target: the baseline features' coefficients, then the surface's.
    coef: Vec<Vec<f64>>,
    /// Per target: the rows V_j/s_j of the solve's right singular vectors over its
    /// singular values (those kept), so that a condition's leverage c^T (A^T A)^+ c is
    /// the squared norm of their products with its columns c.
    lev: Vec<DMatrix<f64>>,
    /// Per target: the residual variance on the fitted rows, SS/(n − rank) (0 when
    /// n ≤ rank).
    resid_var: Vec<f64>,
}

impl Reference {
    /// Fits the reference on the rows `rows` of `data`; the input scaling comes from
    /// all of `data` (the grid's envelope). None when the rows do not determine it.
    pub fn fit(data: &CampaignData, rows: &[usize], basis: ChebBasis) -> Option<Reference> {
        Self::fit_truncated(data, rows, basis, 1e-12)
    }

    /// [`Reference::fit`] with the singular values below `rcond` × the largest left
    /// out of the least-squares solve (truncated SVD; `fit` uses 1e-12, round-off).
    pub fn fit_truncated(
        data: &CampaignData,
        rows: &[usize],
        basis: ChebBasis,
        rcond: f64,
    ) -> Option<Reference> {
        let n = data.n_rows();
        let tilt_max = (0..n)
            .map(|r| data.phi_x[r].hypot(data.phi_y[r]))
            .fold(0.0, f64::max);
        let smin = data.omega_s.iter().cloned().fold(f64::INFINITY, f64::min);
        let smax = data
            .omega_s
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max);
        let nt = basis.n_terms();
        if !(tilt_max > 0.0 && smax > smin) || rows.is_empty() || !basis.is_supported() {
            return None;
        }
        let mut r = Reference {
            basis,
            tilt_max,
            spin_mid: 0.5 * (smin + smax),
            spin_half: 0.5 * (smax - smin),
            coef: Vec::with_capacity(4),
            lev: Vec::with_capacity(4),
            resid_var: Vec::with_capacity(4),
        };
        let inputs: Vec<[f64; 3]> = rows
            .iter()
            .map(|&i| [data.phi_x[i], data.phi_y[i], data.omega_s[i]])
            .collect();
        let mut solved: Vec<Solved> = Vec::new();
        for k in 0..4 {
            let kind = BaselineKind::of_slot(k);
            if !solved.iter().any(|(c, ..)| *c == kind) {
                let nb = kind.len();
                let a = DMatrix::from_fn(rows.len(), nb + nt, |i, c| r.columns(kind, inputs[i])[c]);
                let svd = a.clone().svd(true, true);
                let tol = rcond * svd.singular_values.max();
                let v_t = svd.v_t.as_ref()?;
                let kept: Vec<usize> = (0..svd.singular_values.len())
                    .filter(|&j| svd.singular_values[j] > tol)
                    .collect();
                let lev = DMatrix::from_fn(kept.len(), nb + nt, |j, c| {
                    v_t[(kept[j], c)] / svd.singular_values[kept[j]]
                });
                solved.push((kind, a, svd, lev));
            }
            let (_, a, svd, lev) = solved.iter().find(|(c, ..)| *c == kind)?;
            let target = data.dataset(k).target;
            let b = DVector::from_fn(rows.len(), |i, _| target[rows[i]]);
            let sol = svd.solve(&b, rcond * svd.singular_values.max()).ok()?;
            if sol.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let dof = rows.len().saturating_sub(lev.nrows());
            r.resid_var.push(if dof > 0 {
                (a * &sol - b).norm_squared() / dof as f64
            } else {
                0.0
            });
            r.lev.push(lev.clone());
            r.coef.push(sol.iter().copied().collect());
        }
        Some(r)
    }

    /// The baseline features of `kind`, then the surface's terms, at x.
    fn columns(&self, kind: BaselineKind, x: [f64; 3]) -> Vec<f64> {
        let nb = kind.len();
        let mut out = vec![0.0; nb + self.basis.n_terms()];
        out[..nb].copy_from_slice(&baseline::features(kind, x)[..nb]);
        self.basis.eval(
            x[0] / self.tilt_max,
            x[1] / self.tilt_max,
            (x[2] - self.spin_mid) / self.spin_half,
            &mut out[nb..],
        );
        out
    }

    /// Per target (δ_rex, δ_rey, k_tx, k_ty): the leverage c^T (A^T A)^+ c of the
    /// condition x in the fit (the variance of the prediction at x per unit noise
    /// variance on the fitted rows).
    pub fn leverage(&self, x: [f64; 3]) -> [f64; 4] {
        let cd = self.columns(BaselineKind::Delta, x);
        let ck = self.columns(BaselineKind::TorqueFactor, x);
        std::array::from_fn(|k| {
            let c = if k < 2 { &cd } else { &ck };
            let l = &self.lev[k];
            (0..l.nrows())
                .map(|j| {
                    let v: f64 = (0..l.ncols()).map(|i| l[(j, i)] * c[i]).sum();
                    v * v
                })
                .sum()
        })
    }

    /// The columns A of the fit at the fitted rows' conditions `fitted` (in their
    /// order), for δ (0) and for k (1): what [`Reference::response`] multiplies.
    pub fn design(&self, fitted: &[[f64; 3]]) -> [DMatrix<f64>; 2] {
        [BaselineKind::Delta, BaselineKind::TorqueFactor].map(|kind| {
            let rows: Vec<Vec<f64>> = fitted.iter().map(|&x| self.columns(kind, x)).collect();
            let nc = rows.first().map_or(0, |r| r.len());
            DMatrix::from_fn(fitted.len(), nc, |i, j| rows[i][j])
        })
    }

    /// Per target: the response h(x) = A (AᵀA)⁺ a(x) of the prediction at x to the
    /// fitted rows' values (one weight per row), `design` the fit's [`Reference::design`];
    /// its squared norm is [`Reference::leverage`].
    pub fn response(&self, design: &[DMatrix<f64>; 2], x: [f64; 3]) -> [DVector<f64>; 4] {
        let c = [BaselineKind::Delta, BaselineKind::TorqueFactor]
            .map(|kind| DVector::from_vec(self.columns(kind, x)));
        std::array::from_fn(|k| {
            let kind = usize::from(k >= 2);
            let l = &self.lev[k];
            &design[kind] * (l.transpose() * (l * &c[kind]))
        })
    }

    /// Per target: the residual variance SS/(n − rank) on the fitted rows (the data's
    /// noise variance when the surface fits the smooth part; its lack of fit on
    /// noise-free data).
    pub fn residual_variance(&self) -> [f64; 4] {
        std::array::from_fn(|k| self.resid_var[k])
    }

    /// Per target: the rank of the fit (the surface's effective number of parameters).
    pub fn rank(&self) -> [usize; 4] {
        std::array::from_fn(|k| self.lev[k].nrows())
    }

    /// (δ_rex, δ_rey, k_tx, k_ty) at (φx, φy, ωs).
    pub fn predict(&self, x: [f64; 3]) -> [f64; 4] {
        let cd = self.columns(BaselineKind::Delta, x);
        let ck = self.columns(BaselineKind::TorqueFactor, x);
        std::array::from_fn(|k| {
            let c = if k < 2 { &cd } else { &ck };
            self.coef[k].iter().zip(c).map(|(a, f)| a * f).sum::<f64>()
        })
    }
}

/// The probe conditions of the audit: a lattice over the grid's envelope — 12 tilt
/// magnitudes φ_max·j/12 (j = 1 … 12), 37 directions evenly over the λ sector, 13 spin
/// rates evenly over the spin range, ends included (5772 conditions).
pub fn probes(data: &CampaignData) -> Vec<[f64; 3]> {
    let env = Envelope::of_data(&data.phi_x, &data.phi_y, &data.omega_s);
    let mut out = Vec::with_capacity(12 * 37 * 13);
    for j in 1..=12 {
        let phi = env.tilt_max * j as f64 / 12.0;
        for l in 0..37 {
            let lam = env.lambda_min + (env.lambda_max - env.lambda_min) * l as f64 / 36.0;
            for w in 0..13 {
                let ws = env.spin_min + (env.spin_max - env.spin_min) * w as f64 / 12.0;
                out.push([phi * lam.cos(), phi * lam.sin(), ws]);
            }
        }
    }
    out
}
