//! The one-hidden-layer MLP of Eq. (21): n_i inputs, n_h tansig hidden neurons
//! (Eq. 27), one purelin output, on mapped (Eq. 23) inputs and target.
//!
//! **Parameter (gene) order** — one vector `x` of N = n_h·(n_i + 2) + 1 values, in the
//! model file's order (`crates/estimator/src/model.rs`):
//!
//! | range | meaning |
//! |---|---|
//! | `x[j·n_i + i]`, j < n_h, i < n_i | ¹W_{i,j}: input i → hidden j (`w1`, hidden-major) |
//! | `x[n_h·n_i + j]` | ¹b_j (`b1`) |
//! | `x[n_h·(n_i+1) + j]` | ²W_{j,1} (`w2`) |
//! | `x[n_h·(n_i+2)]` | ²b_1 (`b2`) |
//!
//! A GA chromosome is exactly this vector. For the paper (n_i = 3, n_h = 10) N = 51.
use crate::simd::{multiversion, tanh_fast};
use rand::Rng;
use rand_distr::{Distribution, Uniform};

/// Sizes of a network and the index of each parameter in the vector `x`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Inputs n_i (3 for the paper's networks: φx, φy, ωs).
    pub n_inputs: usize,
    /// Hidden neurons n_h (the paper: 10).
    pub n_hidden: usize,
}

impl Layout {
    /// The layout of a network with `n_inputs` inputs and `n_hidden` hidden neurons.
    pub fn new(n_inputs: usize, n_hidden: usize) -> Self {
        Layout { n_inputs, n_hidden }
    }
    /// N = n_h (n_i + 2) + 1.
    pub fn n_params(&self) -> usize {
        self.n_hidden * (self.n_inputs + 2) + 1
    }
    /// The index of ¹W_{i,j} (input i to hidden neuron j, Eq. 21).
    #[inline]
    pub fn w1(&self, j: usize, i: usize) -> usize {
        j * self.n_inputs + i
    }
    /// The index of ¹b_j, hidden neuron j's bias.
    #[inline]
    pub fn b1(&self, j: usize) -> usize {
        self.n_hidden * self.n_inputs + j
    }
    /// The index of ²W_{j,1}, hidden neuron j's output weight.
    #[inline]
    pub fn w2(&self, j: usize) -> usize {
        self.n_hidden * (self.n_inputs + 1) + j
    }
    /// The index of ²b₁, the output bias (the last parameter).
    #[inline]
    pub fn b2(&self) -> usize {
        self.n_hidden * (self.n_inputs + 2)
    }
}

/// Reference network output (Eq. 21) for one mapped input vector `u`, with `f64::tanh`.
/// This is what the run-time estimator computes; the fast paths are tested against it.
pub fn forward_reference(layout: &Layout, x: &[f64], u: &[f64]) -> f64 {
    let mut y = x[layout.b2()];
    for j in 0..layout.n_hidden {
        let mut a = x[layout.b1(j)];
        for i in 0..layout.n_inputs {
            a += x[layout.w1(j, i)] * u[i];
        }
        y += x[layout.w2(j)] * a.tanh();
    }
    y
}

/// MSE (Eq. 22) of every chromosome of `pop` (chromosome-major, N genes each) on a
/// mapped set, by a plain per-sample loop with `f64::tanh`: the reference for
/// [`crate::ga::PopulationEvaluator`].
pub fn population_mse_reference(
    layout: &Layout,
    pop: &[f64],
    set: &crate::data::MappedSet,
) -> Vec<f64> {
    let np = layout.n_params();
    let mut u = vec![0.0; set.n_inputs];
    pop.chunks_exact(np)
        .map(|x| {
            let mut sse = 0.0;
            for s in 0..set.n {
                set.row(s, &mut u);
                let e = set.t[s] - forward_reference(layout, x, &u);
                sse += e * e;
            }
            sse / set.n as f64
        })
        .collect()
}

multiversion! {
    /// Forward pass over a whole mapped set: `h` (n × n_h, column-major) receives the
    /// hidden outputs, `e` the errors t − y; returns E_D = Σ e².
    pub(crate) fn forward_set(
        x: &[f64],
        n_i: usize,
        n_h: usize,
        u: &[f64],
        t: &[f64],
        h: &mut [f64],
        e: &mut [f64],
    ) -> f64 {
        let n = t.len();
        let e = &mut e[..n];
        e.fill(x[n_h * (n_i + 2)]);
        for j in 0..n_h {
            let hj = &mut h[j * n..(j + 1) * n];
            hj.fill(x[n_h * n_i + j]);
            for i in 0..n_i {
                let w = x[j * n_i + i];
                let ui = &u[i * n..(i + 1) * n];
                for (a, &b) in hj.iter_mut().zip(ui) {
                    *a = w.mul_add(b, *a);
                }
            }
            let w2 = x[n_h * (n_i + 1) + j];
            for (a, y) in hj.iter_mut().zip(e.iter_mut()) {
                *a = tanh_fast(*a);
                *y = w2.mul_add(*a, *y);
            }
        }
        for (y, &tt) in e.iter_mut().zip(t) {
            *y = tt - *y;
        }
        crate::simd::dot8(e, e)
    }
}

multiversion! {
    /// Jacobian of the errors e = t − y with respect to x (n × N, column-major), from
    /// the hidden outputs `h` of [`forward_set`], columns `ld` apart (rows n..ld untouched):
    /// ∂e/∂¹W_{i,j} = −²W_j (1 − h_j²) u_i, ∂e/∂¹b_j = −²W_j (1 − h_j²),
    /// ∂e/∂²W_j = −h_j, ∂e/∂²b = −1.
    pub(crate) fn jacobian_set(x: &[f64], n_i: usize, n_h: usize, u: &[f64], h: &[f64], n: usize, ld: usize, jac: &mut [f64]) {
        for j in 0..n_h {
            let w2 = x[n_h * (n_i + 1) + j];
            let hj = &h[j * n..(j + 1) * n];
            let cb = n_h * n_i + j;
            {
                let d = &mut jac[cb * ld..cb * ld + n];
                for (dv, &hv) in d.iter_mut().zip(hj) {
                    *dv = -w2 * hv.mul_add(-hv, 1.0);
                }
            }
            for i in 0..n_i {
                let c = j * n_i + i;
                let (lo, hi) = jac.split_at_mut(cb * ld);
                let d = &hi[..n];
                let col = &mut lo[c * ld..c * ld + n];
                let ui = &u[i * n..(i + 1) * n];
                for ((cv, &dv), &uv) in col.iter_mut().zip(d).zip(ui) {
                    *cv = dv * uv;
                }
            }
            let cw = n_h * (n_i + 1) + j;
            for (cv, &hv) in jac[cw * ld..cw * ld + n].iter_mut().zip(hj) {
                *cv = -hv;
            }
        }
        let cb2 = n_h * (n_i + 2);
        jac[cb2 * ld..cb2 * ld + n].fill(-1.0);
    }
}

/// Nguyen–Widrow initial weights (MATLAB `initnw`, R2010+ form) for mapped inputs in
/// [−1, 1]: hidden rows w_j = 0.7·n_h^{1/n_i} · d_j with d_j a random unit vector
/// (`randnr`: uniform [−1, 1] entries, row normalized), b_j = 0.7·n_h^{1/n_i} ·
/// linspace(−1, 1, n_h)_j · sign(w_{j,1}) (0 when n_h = 1), then both scaled by the
/// half-width 2 of tansig's active input range [−2, 2]. The purelin output layer has
/// an infinite active range, for which initnw falls back to `rands`: ²W, ²b ~ U(−1, 1).
pub fn nguyen_widrow<R: Rng + ?Sized>(layout: &Layout, rng: &mut R) -> Vec<f64> {
    let (n_i, n_h) = (layout.n_inputs, layout.n_hidden);
    let mut x = vec![0.0; layout.n_params()];
    let uni = Uniform::new_inclusive(-1.0, 1.0).expect("valid range");
    let w_mag = 0.7 * (n_h as f64).powf(1.0 / n_i as f64);
    const ACTIVE_HALF_WIDTH: f64 = 2.0;
    for j in 0..n_h {
        let mut norm2 = 0.0;
        for i in 0..n_i {
            let v: f64 = uni.sample(rng);
            x[layout.w1(j, i)] = v;
            norm2 += v * v;
        }
        let norm = norm2.sqrt();
        for i in 0..n_i {
            let v = if norm > 0.0 {
                x[layout.w1(j, i)] / norm
            } else {
                1.0 / (n_i as f64).sqrt()
            };
            x[layout.w1(j, i)] = ACTIVE_HALF_WIDTH * w_mag * v;
        }
        let lin = if n_h == 1 {
            0.0
        } else {
            -1.0 + 2.0 * j as f64 / (n_h - 1) as f64
        };
        let sign = if x[layout.w1(j, 0)] >= 0.0 { 1.0 } else { -1.0 };
        x[layout.b1(j)] = ACTIVE_HALF_WIDTH * w_mag * lin * sign;
    }
    for j in 0..n_h {
        x[layout.w2(j)] = uni.sample(rng);
    }
    x[layout.b2()] = uni.sample(rng);
    x
}

/// A warning about the number of hidden neurons (returned, never printed).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// Eq. (24): n_h = sqrt(n_i + n_o) + a with a an integer in 1..=10.
    HiddenOutsideEq24 {
        /// The hidden neurons n_h asked.
        n_hidden: usize,
        /// The lowest n_h of Eq. (24).
        low: f64,
        /// The highest n_h of Eq. (24).
        high: f64,
    },
    /// Eq. (25): n_h ≤ n_t / (4 (n_i + 1)) (Belman-Flores).
    HiddenAboveEq25 {
        /// The hidden neurons n_h asked.
        n_hidden: usize,
        /// The bound n_t / (4 (n_i + 1)) of Eq. (25).
        bound: f64,
    },
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::HiddenOutsideEq24 { n_hidden, low, high } => write!(
                f,
                "n_h = {n_hidden} is outside the Eq. (24) range sqrt(n_i + n_o) + [1, 10] = [{low:.2}, {high:.2}]"
            ),
            Warning::HiddenAboveEq25 { n_hidden, bound } => {
                write!(f, "n_h = {n_hidden} exceeds the Eq. (25) over-fitting bound n_t/(4(n_i+1)) = {bound:.2}")
            }
        }
    }
}

/// Checks n_h against Eqs. (24) and (25) for n_i inputs, n_o outputs and n_t
/// training rows. The paper: n_i = 3, n_o = 1, n_t = 229 → Eq. 24 gives [3, 12],
/// Eq. 25 gives 14.3; n_h = 10 passes both.
pub fn hidden_neuron_check(
    n_inputs: usize,
    n_outputs: usize,
    n_hidden: usize,
    n_train: usize,
) -> Vec<Warning> {
    let mut w = Vec::new();
    let root = ((n_inputs + n_outputs) as f64).sqrt();
    let (low, high) = (root + 1.0, root + 10.0);
    let nh = n_hidden as f64;
    if nh < low.floor() || nh > high.ceil() {
        w.push(Warning::HiddenOutsideEq24 {
            n_hidden,
            low,
            high,
        });
    }
    let bound = n_train as f64 / (4.0 * (n_inputs as f64 + 1.0));
    if nh > bound {
        w.push(Warning::HiddenAboveEq25 { n_hidden, bound });
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_model_file() {
        let l = Layout::new(3, 10);
        assert_eq!(l.n_params(), 51);
        assert_eq!(l.w1(9, 2), 29);
        assert_eq!(l.b1(0), 30);
        assert_eq!(l.w2(0), 40);
        assert_eq!(l.b2(), 50);
    }

    #[test]
    fn hidden_check_paper_passes_and_extremes_warn() {
        assert!(hidden_neuron_check(3, 1, 10, 229).is_empty());
        let w = hidden_neuron_check(3, 1, 30, 229);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(matches!(
            hidden_neuron_check(3, 1, 1, 229)[0],
            Warning::HiddenOutsideEq24 { .. }
        ));
    }

    #[test]
    fn nguyen_widrow_row_norms() {
        use rand::SeedableRng;
        let l = Layout::new(3, 10);
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(1);
        let x = nguyen_widrow(&l, &mut rng);
        let mag = 2.0 * 0.7 * 10f64.powf(1.0 / 3.0);
        for j in 0..10 {
            let n: f64 = (0..3).map(|i| x[l.w1(j, i)].powi(2)).sum::<f64>().sqrt();
            assert!((n - mag).abs() < 1e-12);
        }
        assert!((x[l.b1(0)].abs() - mag).abs() < 1e-12);
        assert!((x[l.b1(9)].abs() - mag).abs() < 1e-12);
    }
}
