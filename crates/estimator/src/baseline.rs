//! A physics-shaped baseline under each network (beyond the paper; optional).
//!
//! The paper's networks learn δ_rex, δ_rey, k_tx, k_ty of Eq. (18) directly. Those
//! targets are dominated by terms whose shape the physics gives: the de-tuned spring
//! term K_d φ / h_s = (K − (I_gt − I_gs/2) ωs²) φ / ((I_rs + I_gs/2) ωs) and the damping
//! term C_g ωs φ / h_s of Eq. (16), the cubic tilt terms the linearization drops
//! (∝ ωs φ³ from the rotor's inertia difference), and k_c(φ)/h_s = k_c0 (1 − κ φ²)/h_s
//! of Eq. (15). A network of 10 tansig neurons fits such targets to a mapped MSE of
//! ~1e-8 (the paper's Table 5), i.e. ~1e-4 of their range, which is ~2e-6 rad/s.
//!
//! With a baseline, each target is `y = Σ_j c_j f_j(φx, φy, ωs) + network(φx, φy, ωs)`:
//! the coefficients c_j are fitted by linear least squares on the calibration data
//! (nothing is assumed about the unit's parameters: only the *shapes*), and the network
//! learns the residual, whose range is ~500× (δ) and ~150× (k) smaller. The features,
//! with w = ωs / [`OMEGA_REF`] and p = (φx² + φy²) / [`PHI2_REF`]:
//!
//! * δ_rex, δ_rey ([`BaselineKind::Delta`], 13 features): for a ∈ {φx, φy} and
//!   g ∈ {1/w, w}: a·g, a·g·p, a·g·p²; then 1.
//! * k_tx, k_ty ([`BaselineKind::TorqueFactor`], 8 features): 1/w, p/w, p²/w, 1, w,
//!   q/w, q·w, p·w with q = φx²/[`PHI2_REF`] (the tilt-direction dependence; φy² is
//!   p·PHI2_REF − φx², so it adds nothing).
//!
//! On the paper's grid (design unit) the fitted baselines alone leave residuals of
//! range 3.5e-5 rad/s (δ, against a target range of 1.75e-2) and 2.8e-6 (rad/s)/A
//! (k, against 1.9e-2), which the networks then learn. Measured and rejected: adding
//! a³·g to δ shrinks its residual to 5.9e-6 but leaves one the networks cannot learn
//! (Bayesian regularization treats it as noise, R < 0) and the rate error grows from
//! 1.2e-6 to 3.3e-6 rad/s; a⁵ and a³p make the 287-condition least-squares problem
//! rank-deficient (condition number 6e17).
//!
//! An empty coefficient list means no baseline: the paper's networks exactly.

/// Reference spin rate of the features, rad/s (a scale only).
pub const OMEGA_REF: f64 = 157.08;
/// Reference squared tilt of the features, rad² ((4°)²; a scale only).
pub const PHI2_REF: f64 = 0.004_873_878_716_587_22;
/// Largest number of features of any kind.
pub const N_BASE: usize = 13;

/// Which feature set a network's baseline uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaselineKind {
    /// δ_rex, δ_rey: 13 features.
    Delta,
    /// k_tx, k_ty: 8 features.
    TorqueFactor,
}

impl BaselineKind {
    /// The kind of the network in Eq. (26) slot `m` (0 δ_rex, 1 δ_rey, 2 k_tx, 3 k_ty).
    pub const fn of_slot(m: usize) -> BaselineKind {
        if m < 2 {
            BaselineKind::Delta
        } else {
            BaselineKind::TorqueFactor
        }
    }

    /// Number of features.
    pub const fn len(self) -> usize {
        match self {
            BaselineKind::Delta => 13,
            BaselineKind::TorqueFactor => 8,
        }
    }

    /// Always false (every kind has features); for clippy's `len` convention.
    pub const fn is_empty(self) -> bool {
        false
    }
}

/// The features at (φx, φy, ωs); entries past `kind.len()` are 0.
#[inline(always)]
pub fn features(kind: BaselineKind, x: [f64; 3]) -> [f64; N_BASE] {
    let w = x[2] * (1.0 / OMEGA_REF);
    let iw = 1.0 / w;
    let p = (x[0] * x[0] + x[1] * x[1]) * (1.0 / PHI2_REF);
    let mut f = [0.0; N_BASE];
    match kind {
        BaselineKind::Delta => {
            let mut n = 0;
            for a in [x[0], x[1]] {
                for g in [iw, w] {
                    let ag = a * g;
                    f[n] = ag;
                    f[n + 1] = ag * p;
                    f[n + 2] = ag * p * p;
                    n += 3;
                }
            }
            f[12] = 1.0;
        }
        BaselineKind::TorqueFactor => {
            f[0] = iw;
            f[1] = p * iw;
            f[2] = p * p * iw;
            f[3] = 1.0;
            f[4] = w;
            let q = x[0] * x[0] * (1.0 / PHI2_REF);
            f[5] = q * iw;
            f[6] = q * w;
            f[7] = p * w;
        }
    }
    f
}

/// The features of both kinds at (φx, φy, ωs), network-minor: `f[j][m]` is feature `j`
/// of the kind of Eq. (26) slot `m` (0 where the kind has fewer). The same values as
/// [`features`] (same expressions), computed once for the four networks.
#[inline(always)]
pub fn features_all(x: [f64; 3]) -> [[f64; 4]; N_BASE] {
    let d = features(BaselineKind::Delta, x);
    let t = features(BaselineKind::TorqueFactor, x);
    core::array::from_fn(|j| [d[j], d[j], t[j], t[j]])
}

/// The four baselines at once: `Σ_j coef[j][m] · f[j][m]` summed in increasing `j`
/// (the order of [`eval`], so the values are the same bits), `coef` network-minor with
/// zeros past each kind's length.
#[inline(always)]
pub fn eval_all(coef: &[[f64; 4]; N_BASE], f: &[[f64; 4]; N_BASE]) -> [f64; 4] {
    let mut s = [0.0f64; 4];
    for (c, f) in coef.iter().zip(f) {
        for m in 0..4 {
            s[m] += c[m] * f[m];
        }
    }
    s
}

/// Σ_j c_j f_j in a fixed order (so that single and batched estimates agree bit for bit).
#[inline(always)]
pub fn eval(kind: BaselineKind, coef: &[f64; N_BASE], x: [f64; 3]) -> f64 {
    let f = features(kind, x);
    let mut s = 0.0;
    for j in 0..kind.len() {
        s += coef[j] * f[j];
    }
    s
}

/// Least-squares baseline coefficients for `kind` on data (std): columns scaled to unit
/// norm, Householder QR. Returns `None` if the data do not determine them (fewer rows
/// than features, or rank-deficient), or on non-finite input.
#[cfg(feature = "std")]
pub fn fit(kind: BaselineKind, inputs: &[[f64; 3]], target: &[f64]) -> Option<Vec<f64>> {
    let n = inputs.len();
    let m = kind.len();
    if n < m || target.len() != n {
        return None;
    }
    // a: column-major n × m
    let mut a = vec![0.0; n * m];
    for (r, x) in inputs.iter().enumerate() {
        let f = features(kind, *x);
        for j in 0..m {
            a[j * n + r] = f[j];
        }
    }
    let mut b = target.to_vec();
    if a.iter().chain(&b).any(|v| !v.is_finite()) {
        return None;
    }
    let mut scale = vec![1.0; m];
    for j in 0..m {
        let s = a[j * n..(j + 1) * n]
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        if s == 0.0 {
            return None;
        }
        scale[j] = s;
        for v in &mut a[j * n..(j + 1) * n] {
            *v /= s;
        }
    }
    let mut diag = vec![0.0; m];
    for k in 0..m {
        let norm = a[k * n + k..(k + 1) * n]
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        if norm < 1e-12 {
            return None;
        }
        let alpha = if a[k * n + k] > 0.0 { -norm } else { norm };
        a[k * n + k] -= alpha;
        let vnorm2: f64 = a[k * n + k..(k + 1) * n].iter().map(|v| v * v).sum();
        diag[k] = alpha;
        if vnorm2 == 0.0 {
            continue;
        }
        for j in k + 1..m {
            let dot: f64 = (k..n).map(|r| a[k * n + r] * a[j * n + r]).sum();
            let t = 2.0 * dot / vnorm2;
            for r in k..n {
                a[j * n + r] -= t * a[k * n + r];
            }
        }
        let dot: f64 = (k..n).map(|r| a[k * n + r] * b[r]).sum();
        let t = 2.0 * dot / vnorm2;
        for r in k..n {
            b[r] -= t * a[k * n + r];
        }
    }
    let mut c = vec![0.0; m];
    for k in (0..m).rev() {
        let mut s = b[k];
        for j in k + 1..m {
            s -= a[j * n + k] * c[j];
        }
        c[k] = s / diag[k];
    }
    let out: Vec<f64> = c.iter().zip(&scale).map(|(c, s)| c / s).collect();
    out.iter().all(|v| v.is_finite()).then_some(out)
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_coefficients_of_data_in_the_span() {
        let mut xs = vec![];
        for i in 0..9 {
            for j in 0..5 {
                for s in [133.52, 157.08, 180.64] {
                    let phi = (0.5 * i as f64).to_radians();
                    let l = (22.5 * j as f64).to_radians();
                    xs.push([phi * l.cos(), phi * l.sin(), s]);
                }
            }
        }
        for kind in [BaselineKind::Delta, BaselineKind::TorqueFactor] {
            let truth: Vec<f64> = (0..kind.len())
                .map(|j| (j as f64 + 1.0) * 1e-3 * if j % 2 == 0 { 1.0 } else { -1.0 })
                .collect();
            let mut c = [0.0; N_BASE];
            c[..kind.len()].copy_from_slice(&truth);
            let y: Vec<f64> = xs.iter().map(|x| eval(kind, &c, *x)).collect();
            let got = fit(kind, &xs, &y).unwrap();
            for (a, b) in got.iter().zip(&truth) {
                assert!(
                    (a - b).abs() < 1e-9 * b.abs().max(1e-3),
                    "{kind:?}: {a} vs {b}"
                );
            }
        }
        assert!(fit(BaselineKind::Delta, &xs[..5], &[0.0; 5]).is_none());
    }
}
