//! Bayesian-regularized Levenberg–Marquardt, as MATLAB's `trainbr` (Foresee & Hagan
//! 1997; docs/gaann.md, "trainbr"), following the **2010-and-later** loop:
//!
//! * errors e = t − y over the training rows (mapped units), J = ∂e/∂x (exact,
//!   [`crate::mlp`]), E_D = Σe², E_W = Σx², F = β E_D + α E_W;
//! * start: γ = N, β = (n − γ)/(2 E_D) (1 if E_D = 0 or β ≤ 0), α = γ/(2 E_W);
//! * each epoch, while μ ≤ μ_max: dx = −(β JᵀJ + (μ + α) I)⁻¹ (β Jᵀe + α x)
//!   (Cholesky; like MATLAB's `\\`, an LU solve when Cholesky finds the matrix not
//!   positive definite); accept if F falls and dx is finite, then
//!   μ ← max(μ μ_dec, 1e-20); otherwise μ ← μ μ_inc;
//! * after the inner loop, if μ ≤ μ_max: J, e, E_D at the new x;
//!   γ = N − α tr((β JᵀJ + α I)⁻¹) (tr via ‖L⁻¹‖²_F of the Cholesky factor);
//!   α = γ/(2 E_W) (1 if E_W = 0); β = (n − γ)/(2 E_D) (1 if E_D = 0); F recomputed;
//! * stop at the start of an epoch on: MSE ≤ goal, epochs reached, μ > μ_max,
//!   ‖Jᵀe‖ ≤ min_grad (the gradient norm of MATLAB's `calcjejj`), in that order;
//! * the last x is returned (2010+), or the lowest-E_D one with `return_best` (2008).
//!
//! The epoch is allocation-free: every buffer lives in [`Trainbr`] and is reused;
//! JᵀJ (the hot part, lower triangle only) is a register-tiled kernel ([`crate::dense`]).
//! The N × N Cholesky factorization, solves and tr(A⁻¹) are the small kernels of
//! [`crate::dense`] (faer's general-size LLᵀ and triangular product measured 3–5×
//! slower at N = 51, nalgebra's dynamic Cholesky slower still); nalgebra is the
//! reference they are tested against and does the LU fallback (MATLAB's `\\` on a
//! non-SPD matrix). [`jtj_lower_faer`] keeps the faer triangular product as a reference.
use crate::data::MappedSet;
use crate::dense::{cholesky_lower, cholesky_solve, cholesky_trace_inverse};
use crate::mlp::{forward_set, jacobian_set, Layout};
use crate::settings::TrainbrSettings;
use faer::linalg::matmul::triangular::{matmul as tri_matmul, BlockStructure};
use faer::{Accum, MatMut, MatRef, Par};
use nalgebra::{DMatrix, DVector};

/// Why trainbr stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The epoch limit was reached.
    Epochs,
    /// μ grew beyond `mu_max` (no step reduces the objective).
    MuMax,
    /// The gradient's norm fell below `min_grad`.
    MinGrad,
    /// The training MSE reached `goal`.
    Goal,
}

impl StopReason {
    /// The model file's text: `epochs`, `mu_max`, `min_grad`, `goal`.
    pub fn as_str(&self) -> &'static str {
        match self {
            StopReason::Epochs => "epochs",
            StopReason::MuMax => "mu_max",
            StopReason::MinGrad => "min_grad",
            StopReason::Goal => "goal",
        }
    }
}

/// One row of the training record (MATLAB `tr`): after `epoch` epochs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochRecord {
    /// Epochs done.
    pub epoch: u64,
    /// Training MSE E_D / n in mapped units.
    pub mse: f64,
    /// Effective number of parameters γ.
    pub gamma: f64,
    /// The weight-decay hyper-parameter α (objective β E_D + α E_W).
    pub alpha: f64,
    /// The data hyper-parameter β.
    pub beta: f64,
    /// Levenberg–Marquardt's μ.
    pub mu: f64,
    /// E_W = Σ x².
    pub ssx: f64,
    /// ‖Jᵀe‖.
    pub grad_norm: f64,
}

/// The state and workspace of one trainbr run.
pub struct Trainbr<'a> {
    layout: Layout,
    set: &'a MappedSet,
    s: TrainbrSettings,
    n_p: usize,
    x: Vec<f64>,
    x_trial: Vec<f64>,
    h: Vec<f64>,
    h_trial: Vec<f64>,
    e: Vec<f64>,
    e_trial: Vec<f64>,
    jac: crate::simd::AlignedBuf,
    jtj: Vec<f64>,
    jte: Vec<f64>,
    /// N × N column-major: β JᵀJ + shift·I, then its Cholesky factor (lower).
    m: Vec<f64>,
    /// Right-hand side, then the solution.
    rhs: Vec<f64>,
    /// Scratch for tr(A⁻¹) (ldm × ldm).
    scratch: Vec<f64>,
    /// Leading dimension of `m` (N rounded up to 8).
    ldm: usize,
    /// Leading dimension of `jac` (n rounded up to 8; padding rows are zero).
    ld: usize,
    ed: f64,
    ew: f64,
    f: f64,
    alpha: f64,
    beta: f64,
    gamma: f64,
    mu: f64,
    grad_norm: f64,
    epoch: u64,
    best_ed: f64,
    best_x: Vec<f64>,
    stopped: Option<StopReason>,
}

impl<'a> Trainbr<'a> {
    /// A run on the training set `set`, starting from `x0` (N = layout.n_params()).
    pub fn new(layout: Layout, set: &'a MappedSet, settings: &TrainbrSettings, x0: &[f64]) -> Self {
        let n_p = layout.n_params();
        let n = set.n;
        let ld = n.div_ceil(8) * 8;
        let mut t = Trainbr {
            layout,
            set,
            s: *settings,
            n_p,
            x: vec![0.0; n_p],
            x_trial: vec![0.0; n_p],
            h: vec![0.0; n * layout.n_hidden],
            h_trial: vec![0.0; n * layout.n_hidden],
            e: vec![0.0; n],
            e_trial: vec![0.0; n],
            jac: crate::simd::AlignedBuf::zeros(ld * crate::dense::padded4(n_p)),
            jtj: vec![0.0; n_p * n_p],
            jte: vec![0.0; n_p],
            m: vec![0.0; crate::dense::padded(n_p) * n_p],
            rhs: vec![0.0; n_p],
            scratch: vec![0.0; crate::dense::padded(n_p) * crate::dense::padded(n_p)],
            ldm: crate::dense::padded(n_p),
            ld,
            ed: 0.0,
            ew: 0.0,
            f: 0.0,
            alpha: 0.0,
            beta: 0.0,
            gamma: 0.0,
            mu: 0.0,
            grad_norm: 0.0,
            epoch: 0,
            best_ed: f64::INFINITY,
            best_x: vec![0.0; n_p],
            stopped: None,
        };
        t.reset(x0);
        t
    }

    /// Restarts from `x0` with the initial μ, γ, α, β (reuses all buffers).
    pub fn reset(&mut self, x0: &[f64]) {
        self.x.copy_from_slice(&x0[..self.n_p]);
        self.mu = self.s.mu;
        self.epoch = 0;
        self.stopped = None;
        self.ed = self.forward_current();
        self.ew = crate::simd::dot(&self.x, &self.x);
        self.jacobian_products();
        let n_err = self.set.n as f64;
        self.gamma = self.n_p as f64;
        self.beta = if self.ed == 0.0 {
            1.0
        } else {
            (n_err - self.gamma) / (2.0 * self.ed)
        };
        if !(self.beta > 0.0) {
            self.beta = 1.0;
        }
        self.alpha = if self.ew == 0.0 {
            1.0
        } else {
            self.gamma / (2.0 * self.ew)
        };
        self.f = self.beta * self.ed + self.alpha * self.ew;
        self.best_ed = self.ed;
        self.best_x.copy_from_slice(&self.x);
    }

    fn forward_current(&mut self) -> f64 {
        let l = self.layout;
        forward_set(
            &self.x,
            l.n_inputs,
            l.n_hidden,
            &self.set.u,
            &self.set.t,
            &mut self.h,
            &mut self.e,
        )
    }

    /// J at the current x (from the current `h`), then JᵀJ (lower) and Jᵀe.
    fn jacobian_products(&mut self) {
        let l = self.layout;
        let (n, ld) = (self.set.n, self.ld);
        jacobian_set(
            &self.x,
            l.n_inputs,
            l.n_hidden,
            &self.set.u,
            &self.h,
            n,
            ld,
            &mut self.jac,
        );
        crate::dense::jtj_lower(&self.jac, ld, self.n_p, &mut self.jtj);
        for k in 0..self.n_p {
            self.jte[k] = crate::simd::dot(&self.jac[k * ld..k * ld + n], &self.e);
        }
        self.grad_norm = crate::simd::dot(&self.jte, &self.jte).sqrt();
    }

    /// Factorizes `self.m` in place (lower Cholesky); false if not positive definite.
    fn factor(&mut self) -> bool {
        cholesky_lower(&mut self.m, self.n_p, self.ldm)
    }

    /// m ← β JᵀJ + shift·I (lower triangle).
    fn fill_m(&mut self, shift: f64) {
        let (np, ld) = (self.n_p, self.ldm);
        for c in 0..np {
            for r in c..np {
                self.m[c * ld + r] = self.beta * self.jtj[c * np + r];
            }
            self.m[c * ld + c] += shift;
        }
    }

    /// Solves m·z = rhs with the factor in `m` (z into `rhs`).
    fn solve_factored(&mut self) {
        cholesky_solve(&self.m, self.n_p, self.ldm, &mut self.rhs);
    }

    /// The LU fallback (nalgebra, allocating: rare) on β JᵀJ + shift·I; false if singular.
    fn solve_lu(&mut self, shift: f64) -> bool {
        let np = self.n_p;
        let a = DMatrix::from_fn(np, np, |r, c| {
            let (r, c) = if r >= c { (r, c) } else { (c, r) };
            self.beta * self.jtj[c * np + r] + if r == c { shift } else { 0.0 }
        });
        let b = DVector::from_column_slice(&self.rhs);
        match a.lu().solve(&b) {
            Some(z) => {
                self.rhs.copy_from_slice(z.as_slice());
                true
            }
            None => false,
        }
    }

    /// tr((β JᵀJ + α I)⁻¹) = ‖L⁻¹‖²_F from the factor in `m`.
    fn trace_inverse_factored(&mut self) -> f64 {
        cholesky_trace_inverse(&self.m, self.n_p, self.ldm, &mut self.scratch)
    }

    fn check_stop(&self) -> Option<StopReason> {
        let mse = self.ed / self.set.n as f64;
        if mse <= self.s.goal {
            Some(StopReason::Goal)
        } else if self.epoch >= self.s.epochs {
            Some(StopReason::Epochs)
        } else if self.mu > self.s.mu_max {
            Some(StopReason::MuMax)
        } else if self.grad_norm <= self.s.min_grad {
            Some(StopReason::MinGrad)
        } else {
            None
        }
    }

    /// Runs one epoch. Returns `Some(reason)` (and does nothing) when a stopping
    /// condition holds at its start.
    pub fn epoch(&mut self) -> Option<StopReason> {
        if let Some(r) = self.stopped {
            return Some(r);
        }
        if let Some(r) = self.check_stop() {
            self.stopped = Some(r);
            if self.s.return_best && self.best_ed < self.ed {
                self.x.copy_from_slice(&self.best_x);
                self.ed = self.forward_current();
                self.ew = crate::simd::dot(&self.x, &self.x);
            }
            return Some(r);
        }
        let l = self.layout;
        let np = self.n_p;
        while self.mu <= self.s.mu_max {
            self.fill_m(self.mu + self.alpha);
            for k in 0..np {
                self.rhs[k] = self.beta * self.jte[k] + self.alpha * self.x[k];
            }
            let ok = if self.factor() {
                self.solve_factored();
                true
            } else {
                for k in 0..np {
                    self.rhs[k] = self.beta * self.jte[k] + self.alpha * self.x[k];
                }
                self.solve_lu(self.mu + self.alpha)
            };
            if ok {
                let mut finite = true;
                for k in 0..np {
                    let dx = -self.rhs[k];
                    finite &= dx.is_finite();
                    self.x_trial[k] = self.x[k] + dx;
                }
                if finite {
                    let ew2 = crate::simd::dot(&self.x_trial, &self.x_trial);
                    let ed2 = forward_set(
                        &self.x_trial,
                        l.n_inputs,
                        l.n_hidden,
                        &self.set.u,
                        &self.set.t,
                        &mut self.h_trial,
                        &mut self.e_trial,
                    );
                    let f2 = self.beta * ed2 + self.alpha * ew2;
                    if f2 < self.f {
                        std::mem::swap(&mut self.x, &mut self.x_trial);
                        std::mem::swap(&mut self.h, &mut self.h_trial);
                        std::mem::swap(&mut self.e, &mut self.e_trial);
                        self.ed = ed2;
                        self.ew = ew2;
                        self.f = f2;
                        self.mu = (self.mu * self.s.mu_dec).max(1e-20);
                        break;
                    }
                }
            }
            self.mu *= self.s.mu_inc;
        }
        if self.mu <= self.s.mu_max {
            self.jacobian_products();
            self.fill_m(self.alpha);
            if self.factor() {
                let tr = self.trace_inverse_factored();
                self.gamma = np as f64 - self.alpha * tr;
                self.alpha = if self.ew == 0.0 {
                    1.0
                } else {
                    self.gamma / (2.0 * self.ew)
                };
                self.beta = if self.ed == 0.0 {
                    1.0
                } else {
                    (self.set.n as f64 - self.gamma) / (2.0 * self.ed)
                };
                self.f = self.beta * self.ed + self.alpha * self.ew;
            }
            // else: keep γ, α, β (MATLAB would invert a singular matrix).
        }
        self.epoch += 1;
        if self.ed < self.best_ed {
            self.best_ed = self.ed;
            self.best_x.copy_from_slice(&self.x);
        }
        None
    }

    /// Runs until a stopping condition; `on_epoch` sees the record after every epoch.
    pub fn run(&mut self, mut on_epoch: impl FnMut(&EpochRecord)) -> StopReason {
        loop {
            if let Some(r) = self.epoch() {
                return r;
            }
            on_epoch(&self.record());
        }
    }

    /// The record of the current state.
    pub fn record(&self) -> EpochRecord {
        EpochRecord {
            epoch: self.epoch,
            mse: self.ed / self.set.n as f64,
            gamma: self.gamma,
            alpha: self.alpha,
            beta: self.beta,
            mu: self.mu,
            ssx: self.ew,
            grad_norm: self.grad_norm,
        }
    }

    /// Current parameters.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// Training MSE (mapped) at the current parameters.
    pub fn mse(&self) -> f64 {
        self.ed / self.set.n as f64
    }

    /// The Jacobian of the errors at the current x (N columns of length
    /// [`Trainbr::jacobian_ld`], rows beyond n zero).
    pub fn jacobian(&self) -> &[f64] {
        &self.jac
    }

    /// Leading dimension of [`Trainbr::jacobian`].
    pub fn jacobian_ld(&self) -> usize {
        self.ld
    }

    /// Epochs run so far.
    pub fn epochs_run(&self) -> u64 {
        self.epoch
    }

    /// Why it stopped; `None` while it may go on.
    pub fn stop_reason(&self) -> Option<StopReason> {
        self.stopped
    }
}

/// Lower triangle of JᵀJ (N × N, column-major) for J (ld × N, column-major) by faer's
/// triangular product: the reference and bench comparison for [`crate::dense::jtj_lower`].
/// `#[inline]`: compiled only where it is called (the tests, the bench and the timing
/// example), so a release build of the command does not compile faer's triangular
/// product it never runs (docs/speed.md, "The first build").
#[inline]
pub fn jtj_lower_faer(jac: &[f64], n: usize, n_p: usize, out: &mut [f64]) {
    let j = MatRef::from_column_major_slice(&jac[..n * n_p], n, n_p);
    let dst = MatMut::from_column_major_slice_mut(&mut out[..n_p * n_p], n_p, n_p);
    tri_matmul(
        dst,
        BlockStructure::TriangularLower,
        Accum::Replace,
        j.transpose(),
        BlockStructure::Rectangular,
        j,
        BlockStructure::Rectangular,
        1.0,
        Par::Seq,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::forward_reference;
    use rand::{Rng, SeedableRng};

    fn toy_set(n: usize, seed: u64) -> MappedSet {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut u = vec![0.0f64; 3 * n];
        for v in u.iter_mut() {
            *v = rng.random_range(-1.0..=1.0);
        }
        let t = (0..n)
            .map(|s| (1.3 * u[s] - 0.4 * u[n + s]).sin() * 0.8 + 0.1 * u[2 * n + s] * u[s])
            .collect();
        MappedSet {
            n,
            n_inputs: 3,
            u,
            t,
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let set = toy_set(37, 3);
        let l = Layout::new(3, 5);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let x0: Vec<f64> = (0..l.n_params())
            .map(|_| rng.random_range(-1.5..1.5))
            .collect();
        let br = Trainbr::new(l, &set, &TrainbrSettings::default(), &x0);
        let jac = br.jacobian();
        let mut u = [0.0; 3];
        let err = |x: &[f64], s: usize, u: &mut [f64; 3]| {
            set.row(s, u);
            set.t[s] - forward_reference(&l, x, u)
        };
        let hstep = 1e-6;
        let mut worst: f64 = 0.0;
        for k in 0..l.n_params() {
            let mut xp = x0.clone();
            let mut xm = x0.clone();
            xp[k] += hstep;
            xm[k] -= hstep;
            for s in 0..set.n {
                let fd = (err(&xp, s, &mut u) - err(&xm, s, &mut u)) / (2.0 * hstep);
                worst = worst.max((fd - jac[k * br.ld + s]).abs());
            }
        }
        assert!(worst < 1e-8, "max |J − FD| = {worst:e}");
    }

    #[test]
    fn jtj_matches_naive() {
        let set = toy_set(29, 4);
        let l = Layout::new(3, 4);
        let x0: Vec<f64> = (0..l.n_params()).map(|k| (k as f64 * 0.37).sin()).collect();
        let br = Trainbr::new(l, &set, &TrainbrSettings::default(), &x0);
        let np = l.n_params();
        for c in 0..np {
            for r in c..np {
                let naive: f64 = (0..set.n)
                    .map(|s| br.jac[r * br.ld + s] * br.jac[c * br.ld + s])
                    .sum();
                assert!((naive - br.jtj[c * np + r]).abs() < 1e-12 * (1.0 + naive.abs()));
            }
        }
    }

    #[test]
    fn tiled_jtj_equals_faer_product() {
        let set = toy_set(229, 12);
        let l = Layout::new(3, 10);
        let x0: Vec<f64> = (0..l.n_params()).map(|k| (k as f64 * 0.37).sin()).collect();
        let br = Trainbr::new(l, &set, &TrainbrSettings::default(), &x0);
        let np = l.n_params();
        let mut f = vec![0.0; np * np];
        jtj_lower_faer(&br.jac, br.ld, np, &mut f);
        for c in 0..np {
            for r in c..np {
                let (a, b) = (br.jtj[c * np + r], f[c * np + r]);
                assert!(
                    (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                    "({r},{c}) {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn kernel_solves_match_nalgebra_reference() {
        let set = toy_set(60, 8);
        let l = Layout::new(3, 5);
        let x0: Vec<f64> = (0..l.n_params()).map(|k| (k as f64 * 0.71).cos()).collect();
        let mut br = Trainbr::new(l, &set, &TrainbrSettings::default(), &x0);
        let np = l.n_params();
        let shift = br.mu + br.alpha;
        let full = nalgebra::DMatrix::from_fn(np, np, |r, c| {
            let (r, c) = if r >= c { (r, c) } else { (c, r) };
            br.beta * br.jtj[c * np + r] + if r == c { shift } else { 0.0 }
        });
        let b = nalgebra::DVector::from_fn(np, |k, _| br.beta * br.jte[k] + br.alpha * br.x[k]);
        let want = nalgebra::Cholesky::new(full.clone()).unwrap().solve(&b);
        br.fill_m(shift);
        br.rhs.copy_from_slice(b.as_slice());
        assert!(br.factor());
        br.solve_factored();
        let scale = want.amax();
        for k in 0..np {
            assert!(
                (br.rhs[k] - want[k]).abs() <= 1e-10 * scale,
                "{k}: {} vs {}",
                br.rhs[k],
                want[k]
            );
        }
        let tr_want = full.clone().try_inverse().unwrap().trace();
        let tr = br.trace_inverse_factored();
        assert!(
            (tr - tr_want).abs() <= 1e-10 * tr_want.abs(),
            "{tr} vs {tr_want}"
        );
        br.rhs.copy_from_slice(b.as_slice());
        assert!(br.solve_lu(shift));
        for k in 0..np {
            assert!((br.rhs[k] - want[k]).abs() <= 1e-10 * scale);
        }
    }

    #[test]
    fn return_best_gives_the_lowest_recorded_error() {
        let set = toy_set(80, 6);
        let l = Layout::new(3, 4);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let x0 = crate::mlp::nguyen_widrow(&l, &mut rng);
        for return_best in [false, true] {
            let s = TrainbrSettings {
                epochs: 40,
                return_best,
                ..Default::default()
            };
            let mut br = Trainbr::new(l, &set, &s, &x0);
            let mut mses = vec![br.mse()];
            br.run(|r| mses.push(r.mse));
            let best = mses.iter().cloned().fold(f64::INFINITY, f64::min);
            if return_best {
                assert_eq!(br.mse(), best);
            } else {
                assert_eq!(br.mse(), *mses.last().unwrap());
            }
        }
    }

    #[test]
    fn trainbr_decreases_objective_and_fits() {
        let set = toy_set(120, 5);
        let l = Layout::new(3, 6);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let x0 = crate::mlp::nguyen_widrow(&l, &mut rng);
        let s = TrainbrSettings {
            epochs: 200,
            ..Default::default()
        };
        let mut br = Trainbr::new(l, &set, &s, &x0);
        let mse0 = br.mse();
        let mut last_gamma = f64::NAN;
        let reason = br.run(|r| {
            assert!(
                r.gamma > 0.0 && r.gamma <= l.n_params() as f64 + 1e-9,
                "γ = {}",
                r.gamma
            );
            last_gamma = r.gamma;
        });
        assert!(br.mse() < mse0 * 1e-3, "mse {} from {}", br.mse(), mse0);
        assert!(br.mse() < 1e-4, "mse {}", br.mse());
        assert!(matches!(
            reason,
            StopReason::Epochs | StopReason::MinGrad | StopReason::MuMax
        ));
        assert!(last_gamma.is_finite());
    }
}
