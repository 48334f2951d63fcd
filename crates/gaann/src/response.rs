//! The linearized response of the kept networks and of the reference surface to the
//! campaign's values: how much of a small change δy in the campaign's δ_rex, δ_rey,
//! k_tx or k_ty (one value per condition) reaches each model's prediction at a
//! condition x.
//!
//! Each model's prediction at x is, to first order in δy, h(x)ᵀ δy with h(x) one
//! weight per campaign row, so independent noise of variance σ² per row reaches it with
//! variance σ² ‖h(x)‖²: the "leverage" of x in that model. It measures the networks'
//! own noise ([`ResponseLeverage::network`]) and the noise of the audit's difference
//! network − reference ([`ResponseLeverage::difference`]), where the two models'
//! responses are neither equal nor nested. The accuracy estimate
//! ([`crate::accuracy::estimate_accuracy`]) counts both noises so: measured against
//! noise-free twins these responses are the right noise model (docs/lab.md).
//!
//! * **Physics baseline** (least squares on every row, features B): its prediction at x
//!   responds with h_b(x) = B (BᵀB)⁻¹ b(x), b(x) the features at x.
//! * **Network** (trainbr on the training rows S, of the residual y − B c): at trainbr's
//!   end the weights w minimize F = β E_D + α E_W; a change δt of the (mapped) targets
//!   moves them by δw = (β JᵀJ + α I)⁻¹ β Jᵀ δt (Gauss–Newton, J = ∂y/∂w on the
//!   training rows, α and β held), and the output at x by j(x)ᵀ δw, j(x) = ∂y(x)/∂w.
//!   The min-max mapping of the target scales δt and the output alike and cancels. The
//!   residual the network learns is (I − H_B) δy on the rows S, so the network's
//!   response is g(x) = β J (β JᵀJ + α I)⁻¹ j(x) on S, carried back through I − H_B.
//! * **Reference** ([`Reference`], minimum-norm least squares on every row, columns A):
//!   h_r(x) = A (AᵀA)⁺ a(x).
//!
//! The model's total response at x is h_b(x) + (I − H_B) Sᵀ g(x). The mapping's own
//! dependence on the data (its minimum and maximum), α and β's re-estimation and the
//! choice among restarts are second order or discrete and are left out.
use crate::campaign::CampaignData;
use crate::paper::PaperTraining;
use crate::reference::Reference;
use gyrowheel_estimator::baseline::{self, BaselineKind};
use nalgebra::{DMatrix, DVector};

/// Per target (δ_rex, δ_rey, k_tx, k_ty) at one condition: the squared norms of the
/// responses of [`response_leverage`], per unit noise variance of the campaign's
/// values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseLeverage {
    /// ‖h_net(x)‖²: the kept network's (with its baseline) prediction noise.
    pub network: [f64; 4],
    /// ‖h_net(x) − h_ref(x)‖²: the noise of the audit's difference network − reference
    /// (the reference fitted on every row).
    pub difference: [f64; 4],
    /// ‖h_ref(x)‖²: the reference's own ([`Reference::leverage`]).
    pub reference: [f64; 4],
}

/// The output gradient j = ∂y/∂w of a one-hidden-layer network (Eq. 21, `f64::tanh`)
/// at the mapped input `u`, in the gene order of [`crate::mlp::Layout`].
pub fn output_gradient(layout: &crate::mlp::Layout, w: &[f64], u: &[f64]) -> Vec<f64> {
    let mut j = vec![0.0; layout.n_params()];
    j[layout.b2()] = 1.0;
    for h in 0..layout.n_hidden {
        let mut a = w[layout.b1(h)];
        for i in 0..layout.n_inputs {
            a += w[layout.w1(h, i)] * u[i];
        }
        let t = a.tanh();
        let d = w[layout.w2(h)] * (1.0 - t * t);
        j[layout.b1(h)] = d;
        for i in 0..layout.n_inputs {
            j[layout.w1(h, i)] = d * u[i];
        }
        j[layout.w2(h)] = t;
    }
    j
}

/// One target's linearized models, ready to give responses at any condition.
struct TargetResponse {
    kind: BaselineKind,
    /// n × r: the left singular vectors U of the baseline's features B at every row
    /// (r their rank; none without a baseline), so that H_B = U Uᵀ.
    u: DMatrix<f64>,
    /// r × nb: Σ⁻¹ Vᵀ, so that h_b(x) = U Σ⁻¹ Vᵀ b(x).
    w: DMatrix<f64>,
    n: usize,
    /// n_train × N: ∂y/∂w at the training rows.
    jac: DMatrix<f64>,
    /// The Cholesky factor of β JᵀJ + α I; None when trainbr regularized every
    /// weight away (the network's output does not respond).
    chol: Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    beta: f64,
    train: Vec<usize>,
}

impl TargetResponse {
    fn new(data: &CampaignData, training: &PaperTraining, k: usize) -> Option<TargetResponse> {
        let net = training.networks.get(k)?;
        let n = data.n_rows();
        let kind = BaselineKind::of_slot(k);
        let nb = if training.baselines.get(k)?.is_empty() {
            0
        } else {
            kind.len()
        };
        let x_of = |r: usize| [data.phi_x[r], data.phi_y[r], data.omega_s[r]];
        let b = DMatrix::from_fn(n, nb, |r, c| baseline::features(kind, x_of(r))[c]);
        let (u, w) = if nb > 0 {
            let svd = b.svd(true, true);
            let tol = 1e-12 * svd.singular_values.max();
            let kept: Vec<usize> = (0..svd.singular_values.len())
                .filter(|&j| svd.singular_values[j] > tol)
                .collect();
            let (su, sv) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
            (
                DMatrix::from_fn(n, kept.len(), |r, j| su[(r, kept[j])]),
                DMatrix::from_fn(kept.len(), nb, |j, c| {
                    sv[(kept[j], c)] / svd.singular_values[kept[j]]
                }),
            )
        } else {
            (DMatrix::zeros(n, 0), DMatrix::zeros(0, 0))
        };
        let train = training.split.train.clone();
        let layout = net.layout;
        let map = |x: [f64; 3]| -> Vec<f64> {
            x.iter()
                .zip(&net.input_map)
                .map(|(&v, m)| crate::data::map_value(m, v))
                .collect()
        };
        let np = layout.n_params();
        let mut jac = DMatrix::zeros(train.len(), np);
        for (s, &r) in train.iter().enumerate() {
            let g = output_gradient(&layout, &net.params, &map(x_of(r)));
            for (c, v) in g.into_iter().enumerate() {
                jac[(s, c)] = v;
            }
        }
        let (alpha, beta) = (net.training.alpha, net.training.beta);
        // trainbr can end with every weight regularized away (γ = 0: the data's noise
        // leaves the network nothing to learn above the baseline; α then is 0, huge
        // or, from γ's round-off, negative). Its output no longer responds to the
        // data: α → ∞, (β JᵀJ + α I)⁻¹ → 0, and only the baseline's response is left.
        let responds = net.training.gamma > 1e-9
            && alpha.is_finite()
            && alpha > 0.0
            && beta.is_finite()
            && beta > 0.0;
        let chol = if !responds {
            None
        } else {
            let mut a = jac.transpose() * &jac * beta;
            for c in 0..a.ncols() {
                a[(c, c)] += alpha;
            }
            Some(a.cholesky()?)
        };
        Some(TargetResponse {
            kind,
            u,
            w,
            n,
            jac,
            chol,
            beta,
            train,
        })
    }

    /// The network's (with its baseline) response at x over every campaign row.
    fn at(&self, net: &crate::fit::FittedNetwork, x: [f64; 3]) -> DVector<f64> {
        let n = self.n;
        let u: Vec<f64> = x
            .iter()
            .zip(&net.input_map)
            .map(|(&v, m)| crate::data::map_value(m, v))
            .collect();
        let mut q = DVector::zeros(n);
        if let Some(chol) = &self.chol {
            let j = DVector::from_vec(output_gradient(&net.layout, &net.params, &u));
            let g = &self.jac * chol.solve(&j) * self.beta;
            for (s, &r) in self.train.iter().enumerate() {
                q[r] = g[s];
            }
        }
        if self.w.ncols() > 0 {
            let f = baseline::features(self.kind, x);
            let fx = DVector::from_fn(self.w.ncols(), |c, _| f[c]);
            // h_b(x) + (I − H_B) q, h_b(x) = U Σ⁻¹ Vᵀ b(x), H_B q = U Uᵀ q.
            let c = &self.w * fx - self.u.transpose() * &q;
            q += &self.u * c;
        }
        q
    }
}

/// Per condition of `xs`, the [`ResponseLeverage`] of the kept networks of `training`
/// and of the reference surface `full` (fitted on every row of `data`). None when a
/// network's trainbr end (α, β) does not give a positive definite system.
pub fn response_leverage(
    data: &CampaignData,
    training: &PaperTraining,
    full: &Reference,
    xs: &[[f64; 3]],
) -> Option<Vec<ResponseLeverage>> {
    let targets: Vec<TargetResponse> = (0..4)
        .map(|k| TargetResponse::new(data, training, k))
        .collect::<Option<_>>()?;
    let inputs: Vec<[f64; 3]> = (0..data.n_rows())
        .map(|r| [data.phi_x[r], data.phi_y[r], data.omega_s[r]])
        .collect();
    let design = full.design(&inputs);
    Some(
        xs.iter()
            .map(|&x| {
                let href = full.response(&design, x);
                let mut out = ResponseLeverage {
                    network: [0.0; 4],
                    difference: [0.0; 4],
                    reference: [0.0; 4],
                };
                for k in 0..4 {
                    let h = targets[k].at(&training.networks[k], x);
                    out.network[k] = h.norm_squared();
                    out.difference[k] = (&h - &href[k]).norm_squared();
                    out.reference[k] = href[k].norm_squared();
                }
                out
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::reference_basis;

    fn trained() -> (CampaignData, PaperTraining) {
        let d = crate::paper::synthetic_campaign();
        let mut s = crate::TrainSettings::default();
        s.ga.population = 10;
        s.ga.generations = 2;
        s.trainbr.epochs = 60;
        s.baseline = crate::settings::Baseline::Physics;
        let t = crate::paper::train_paper_model_full(&d, &s.check().unwrap(), 7, &crate::Silent)
            .unwrap();
        (d, t)
    }

    #[test]
    fn responses_reproduce_a_constant_the_leverage_and_trainbrs_gamma() {
        let (d, t) = trained();
        let all: Vec<usize> = (0..d.n_rows()).collect();
        let full = Reference::fit(&d, &all, reference_basis(&d)).unwrap();
        let inputs: Vec<[f64; 3]> = all
            .iter()
            .map(|&r| [d.phi_x[r], d.phi_y[r], d.omega_s[r]])
            .collect();
        let design = full.design(&inputs);
        let xs = [
            inputs[3],
            [0.6 * inputs[40][0], 0.2 * inputs[40][1], inputs[40][2]],
        ];
        for x in xs {
            let href = full.response(&design, x);
            let lev = full.leverage(x);
            for k in 0..4 {
                // Two ways to the reference's leverage; a constant added to every
                // value moves both models' predictions by the same constant (their
                // features hold one).
                let n2 = href[k].norm_squared();
                assert!(
                    (n2 - lev[k]).abs() <= 1e-9 * lev[k].max(1e-12),
                    "{k}: {n2} {}",
                    lev[k]
                );
                assert!((href[k].sum() - 1.0).abs() < 1e-9, "{k}: {}", href[k].sum());
                let tr = TargetResponse::new(&d, &t, k).unwrap();
                let h = tr.at(&t.networks[k], x);
                assert!((h.sum() - 1.0).abs() < 1e-9, "{k}: {}", h.sum());
            }
        }
        // The network's own hat on its training rows, β J (β JᵀJ + α I)⁻¹ Jᵀ, has trace
        // N − α tr((β JᵀJ + α I)⁻¹): trainbr's effective number of parameters γ
        // (computed there with the α, β of the epoch before, so not to round-off).
        for k in 0..4 {
            let tr = TargetResponse::new(&d, &t, k).unwrap();
            let hat = &tr.jac * tr.chol.as_ref().unwrap().solve(&tr.jac.transpose()) * tr.beta;
            let gamma = t.networks[k].training.gamma;
            assert!(
                (hat.trace() - gamma).abs() < 0.001 * gamma,
                "{k}: trace {} γ {gamma}",
                hat.trace()
            );
        }
        let all_lev = response_leverage(&d, &t, &full, &xs).unwrap();
        for (l, &x) in all_lev.iter().zip(&xs) {
            let lev = full.leverage(x);
            for k in 0..4 {
                assert!(l.network[k] > 0.0, "{k}: {l:?}");
                assert!(
                    (l.reference[k] - lev[k]).abs() <= 1e-9 * lev[k],
                    "{k}: {l:?}"
                );
            }
        }
    }
}
