//! Beyond the paper: a second-order, cross-coupled current model and its
//! inversion, for rates about both axes at once and tilts over the whole disc.
//!
//! # The model
//! At an operating condition (φx, φy, ωs) with a constant case rate ω = (ω_cx, ω_cy)
//! (ω_cz = 0), the steady mean coil currents are
//!
//! ```text
//! i_k = b_k + a_kx ωx + a_ky ωy + q_kxx ωx² + q_kyy ωy² + q_kxy ωx ωy,   k ∈ {x, y}
//! ```
//!
//! This form is **exact** for the ideal rebalance loop of model.md §6: the body rates of
//! Eqs. (2)–(4) are affine in ω_c, the Lagrangian inertia force is quadratic in the body
//! rates, and the held motion (θ(t), θ̇(t), θ̈(t)) and the coil mapping do not depend on
//! ω_c; so each current is a quadratic polynomial in ω_c at every instant, and so is its
//! mean. It leaves out ω_cz (a third rate the table does not apply), ω̇_c (the estimator
//! assumes a steady rate), and whatever a real loop adds to the ideal one.
//!
//! The paper's Eq. (18) is the special case a_xx = a_yy = 0, q = 0, reading ω_cx from i_y
//! alone; the cross terms are what make it fail with both rates at once.
//!
//! # The coefficients over the envelope
//! Each of the 12 coefficients is a smooth function of (φx, φy, ωs). It is represented
//! by a tensor Chebyshev series in x = φx/φ_max, y = φy/φ_max, z = (ωs − ω_mid)/ω_half,
//! of total degree `deg_xy` in (x, y) and degree `deg_z` in z, of the coefficient
//! *multiplied by* (1 − κ̂ φ²): the coil constant's loss k_c0 (1 − κ φ²) of model.md §3
//! divides every current, and taking it out (κ̂ identified from the table data) leaves
//! functions that are nearly polynomial. See docs/coupled.md for the degrees and the
//! figures.
//!
//! # Coefficient layout
//! `c[2 j + k]` with j = 0 b, 1 a_·x, 2 a_·y, 3 q_·xx, 4 q_·yy, 5 q_·xy and k = 0 for
//! i_x, 1 for i_y.
use crate::compiled::{
    best_isa, Isa, RateColumns, RateEstimate, RateEstimator, Telemetry, TelemetryColumns,
};
use crate::envelope::{EnvelopeCheck, EnvelopeFlags, EnvelopeLimits};
use crate::error::BatchError;
use crate::tanh::{madd, FUSED};
use core::mem::MaybeUninit;

/// Number of model coefficients per condition.
pub const N_COEF: usize = 12;
/// Largest total degree in (x, y).
pub const MAX_DEG_XY: usize = 10;
/// Largest degree in z.
pub const MAX_DEG_Z: usize = 6;
/// Largest number of basis terms.
pub const MAX_TERMS: usize = (MAX_DEG_XY + 1) * (MAX_DEG_XY + 2) / 2 * (MAX_DEG_Z + 1);

/// Names of the 12 coefficients in layout order.
pub const COEF_NAMES: [&str; N_COEF] = [
    "b_x", "b_y", "a_xx", "a_yx", "a_xy", "a_yy", "q_xxx", "q_yxx", "q_xyy", "q_yyy", "q_xxy",
    "q_yxy",
];

/// The second-order current model at one condition.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SecondOrder {
    /// Layout: see the module docs.
    pub c: [f64; N_COEF],
}

impl SecondOrder {
    /// The mean currents (i_x, i_y) the model predicts for a rate ω = (ωx, ωy).
    #[inline]
    pub fn currents(&self, w: [f64; 2]) -> [f64; 2] {
        let c = &self.c;
        let t = [1.0, w[0], w[1], w[0] * w[0], w[1] * w[1], w[0] * w[1]];
        let mut i = [0.0; 2];
        for (j, tj) in t.iter().enumerate() {
            i[0] += c[2 * j] * tj;
            i[1] += c[2 * j + 1] * tj;
        }
        i
    }

    /// The Jacobian ∂i/∂ω at ω, rows = currents.
    #[inline]
    pub fn jacobian(&self, w: [f64; 2]) -> [[f64; 2]; 2] {
        let c = &self.c;
        let row = |k: usize| {
            [
                c[2 + k] + 2.0 * c[6 + k] * w[0] + c[10 + k] * w[1],
                c[4 + k] + 2.0 * c[8 + k] * w[1] + c[10 + k] * w[0],
            ]
        };
        [row(0), row(1)]
    }

    /// Inverts the model: the rate ω that gives the currents `i`, by Newton's method
    /// from the linear solution ω₀ = A⁻¹(i − b). The quadratic terms are small
    /// (|Q ω²| ≪ |A ω| in the envelope), so the iteration converges in 2–3 steps; it
    /// runs a fixed maximum of 8 and returns `None` if the Jacobian is singular or the
    /// result is not finite.
    ///
    /// Each step is one fused 2×2 solve: with `d = b − i` computed once, the residual
    /// `r_k = d_k + ωx (a_kx + q_kxx ωx + q_kxy ωy) + ωy (a_ky + q_kyy ωy)` and the
    /// Jacobian share their inner multiply-adds, and the step is
    /// `(J⁻¹ r) = adj(J) r · (1/det J)` (one division). The first step, from ω = 0,
    /// is the linear solution itself (`r = d`, `J = A`).
    #[inline(always)]
    pub fn invert(&self, i: [f64; 2]) -> Option<[f64; 2]> {
        let c = &self.c;
        let m = |a: f64, b: f64, s: f64| madd(FUSED, a, b, s);
        let d = [c[0] - i[0], c[1] - i[1]];
        // the step from ω = 0: r = d, J = A
        let det = m(c[2], c[5], -(c[4] * c[3]));
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let inv = 1.0 / det;
        let mut w = [
            -(m(d[0], c[5], -(d[1] * c[4])) * inv),
            -(m(c[2], d[1], -(c[3] * d[0])) * inv),
        ];
        for _ in 1..8 {
            // per current k: u_k = a_kx + q_kxy ωy, g_k0 = u_k + q_kxx ωx,
            // g_k1 = a_ky + q_kyy ωy; r_k = d_k + ωx g_k0 + ωy g_k1;
            // J_k0 = g_k0 + q_kxx ωx, J_k1 = g_k1 + q_kyy ωy + q_kxy ωx
            let mut r = [0.0; 2];
            let mut j = [[0.0; 2]; 2];
            for k in 0..2 {
                let u = m(c[10 + k], w[1], c[2 + k]);
                let g0 = m(c[6 + k], w[0], u);
                let g1 = m(c[8 + k], w[1], c[4 + k]);
                r[k] = m(w[0], g0, m(w[1], g1, d[k]));
                j[k] = [
                    m(c[6 + k], w[0], g0),
                    m(c[10 + k], w[0], m(c[8 + k], w[1], g1)),
                ];
            }
            let det = m(j[0][0], j[1][1], -(j[0][1] * j[1][0]));
            if det == 0.0 || !det.is_finite() {
                return None;
            }
            let inv = 1.0 / det;
            let dx = m(r[0], j[1][1], -(r[1] * j[0][1])) * inv;
            let dy = m(j[0][0], r[1], -(j[1][0] * r[0])) * inv;
            w[0] -= dx;
            w[1] -= dy;
            if dx.abs() <= 1e-16 * (1.0 + w[0].abs()) && dy.abs() <= 1e-16 * (1.0 + w[1].abs()) {
                break;
            }
        }
        (w[0].is_finite() && w[1].is_finite()).then_some(w)
    }
}

/// Chebyshev polynomials T_0..=T_n at x into `out[..=n]`.
#[inline(always)]
fn chebyshev<const N: usize>(n: usize, x: f64, out: &mut [f64; N]) {
    out[0] = 1.0;
    if n >= 1 {
        out[1] = x;
    }
    let tx = 2.0 * x;
    for k in 2..=n.min(N - 1) {
        out[k] = tx * out[k - 1] - out[k - 2];
    }
}

/// The tensor Chebyshev basis T_a(x) T_b(y) T_c(z), a + b ≤ `deg_xy`, c ≤ `deg_z`,
/// ordered c outermost, then a, then b.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChebBasis {
    /// Largest total degree a + b in the scaled tilt (x, y).
    pub deg_xy: usize,
    /// Largest degree c in the scaled spin rate z.
    pub deg_z: usize,
}

impl ChebBasis {
    /// Number of terms.
    pub const fn n_terms(&self) -> usize {
        self.n_xy() * (self.deg_z + 1)
    }

    /// Number of (x, y) terms per z degree: (deg_xy + 1)(deg_xy + 2)/2.
    pub const fn n_xy(&self) -> usize {
        (self.deg_xy + 1) * (self.deg_xy + 2) / 2
    }

    /// Whether the degrees fit the fixed storage.
    pub const fn is_supported(&self) -> bool {
        self.deg_xy <= MAX_DEG_XY && self.deg_z <= MAX_DEG_Z
    }

    /// Evaluates all terms at (x, y, z) into `out[..n_terms]`; returns n_terms.
    /// (The reference order, `(T_a(x) T_c(z)) T_b(y)`; the estimator evaluates the
    /// same terms as `(T_a(x) T_b(y)) T_c(z)`, see [`CoupledEstimator`].)
    #[allow(clippy::needless_range_loop)] // `a` also bounds the inner loop
    pub fn eval(&self, x: f64, y: f64, z: f64, out: &mut [f64]) -> usize {
        let mut tx = [0.0; MAX_DEG_XY + 1];
        let mut ty = [0.0; MAX_DEG_XY + 1];
        let mut tz = [0.0; MAX_DEG_Z + 1];
        chebyshev(self.deg_xy, x, &mut tx);
        chebyshev(self.deg_xy, y, &mut ty);
        chebyshev(self.deg_z, z, &mut tz);
        let mut n = 0;
        for c in tz.iter().take(self.deg_z + 1) {
            for a in 0..=self.deg_xy {
                let ta = tx[a] * c;
                for b in ty.iter().take(self.deg_xy - a + 1) {
                    out[n] = ta * b;
                    n += 1;
                }
            }
        }
        n
    }

    /// Where basis term `n` (basis order: c outermost, then the (x, y) triangle) lives
    /// in the surface layout: row `j (deg_z + 1) + c` for the j-th (a, b) of the
    /// triangle and z degree c (the z degrees of one (x, y) term side by side).
    const fn row(&self, n: usize) -> usize {
        let (c, j) = (n / self.n_xy(), n % self.n_xy());
        j * (self.deg_z + 1) + c
    }

    /// The basis factors at (x, y, z): T_a(x), T_b(y) and T_c(z) by their
    /// recurrences, each to the largest degree (a fixed, unrolled chain; the terms past
    /// the basis degrees are not used). The (x, y) triangle `T_a(x) T_b(y)` is formed
    /// term by term where it is used ([`Surfaces::eval`]).
    #[inline(always)]
    fn factors(&self, x: f64, y: f64, z: f64) -> Factors {
        let mut tx = [0.0; MAX_DEG_XY + 1];
        let mut ty = [0.0; MAX_DEG_XY + 1];
        let mut tz = [0.0; MAX_DEG_Z + 1];
        chebyshev(MAX_DEG_XY, x, &mut tx);
        chebyshev(MAX_DEG_XY, y, &mut ty);
        chebyshev(MAX_DEG_Z, z, &mut tz);
        Factors {
            tx,
            ty,
            tz,
            d: self.deg_xy.min(MAX_DEG_XY),
            n_z: self.deg_z.min(MAX_DEG_Z) + 1,
        }
    }
}

/// The basis at one point, factored: see [`ChebBasis::factors`].
struct Factors {
    tx: [f64; MAX_DEG_XY + 1],
    ty: [f64; MAX_DEG_XY + 1],
    tz: [f64; MAX_DEG_Z + 1],
    /// deg_xy
    d: usize,
    /// deg_z + 1
    n_z: usize,
}

/// Terms of the (x, y) triangle at the largest degree.
const MAX_XY: usize = (MAX_DEG_XY + 1) * (MAX_DEG_XY + 2) / 2;
/// Rows of the surface storage: one per basis term (at most [`MAX_TERMS`] = 462) in a
/// storage of 504 rows, the size of the former chunked layout (the (x, y) triangle in
/// chunks of 8), so that the estimators' sizes, which the C header states, stay.
const ROWS: usize = MAX_XY.div_ceil(8) * 8 * (MAX_DEG_Z + 1);
const _: () = assert!(ROWS >= MAX_TERMS);

/// `K` coefficient surfaces over one basis, term-major: `v[j (deg_z + 1) + c][k]` is
/// surface k's coefficient of the term T_a(x) T_b(y) T_c(z) with (a, b) the j-th of
/// the (x, y) triangle ([`ChebBasis::row`]). One pass over the rows multiplies each
/// basis factor into all K surfaces at once: the surfaces are the vector lanes (12
/// f64 = three AVX2 or one and a half AVX-512 vectors), so there is no padding and no
/// sum across lanes, and the coefficients stream through memory in order.
#[derive(Debug, Clone, PartialEq)]
struct Surfaces<const K: usize> {
    v: [[f64; K]; ROWS],
}

impl<const K: usize> Surfaces<K> {
    const ZERO: Self = Surfaces {
        v: [[0.0; K]; ROWS],
    };

    /// Surface `k` in basis order.
    fn set(&mut self, basis: ChebBasis, k: usize, s: &[f64]) {
        for (n, v) in s.iter().enumerate().take(basis.n_terms()) {
            self.v[basis.row(n) % ROWS][k % K] = *v;
        }
    }

    /// Coefficient `k` of basis term `n` (the reference evaluation reads it back).
    fn get(&self, basis: ChebBasis, k: usize, n: usize) -> f64 {
        self.v[basis.row(n) % ROWS][k % K]
    }

    /// The K surface values at a point, in one pass over the rows: per z degree c a
    /// vector over the K surfaces `s_c = Σ_j xy_j v[j, c]` (the first (x, y) term a
    /// product, then fused multiply-adds in triangle order, each basis factor
    /// broadcast once to all K surfaces), folded as `a = s_0` (T_0(z) = 1),
    /// `a = fma(T_c(z), s_c, a)` for c = 1, 2, ….
    ///
    /// `FIXED`: compile one form per number of z degrees (the K × (deg_z + 1) sums then
    /// stay in registers); otherwise one loop for every count (smaller code, for
    /// flight builds). The operations, and so the bits, are the same.
    #[inline(always)]
    fn eval<const FIXED: bool>(&self, f: &Factors) -> [f64; K] {
        if !FIXED {
            return self.eval_n::<{ MAX_DEG_Z + 1 }>(f, f.n_z);
        }
        match f.n_z {
            1 => self.eval_n::<1>(f, 1),
            2 => self.eval_n::<2>(f, 2),
            3 => self.eval_n::<3>(f, 3),
            4 => self.eval_n::<4>(f, 4),
            5 => self.eval_n::<5>(f, 5),
            6 => self.eval_n::<6>(f, 6),
            _ => self.eval_n::<{ MAX_DEG_Z + 1 }>(f, f.n_z),
        }
    }

    /// [`Surfaces::eval`] for `nz ≤ NZ` z degrees.
    #[inline(always)]
    fn eval_n<const NZ: usize>(&self, f: &Factors, nz: usize) -> [f64; K] {
        let nz = nz.clamp(1, NZ);
        let d = f.d.min(MAX_DEG_XY);
        let mut rows = self.v.chunks_exact(nz);
        let mut s = [[0.0; K]; NZ];
        // the (x, y) term (0, 0): products
        if let Some(g) = rows.next() {
            let x = f.tx[0] * f.ty[0];
            for (sc, row) in s.iter_mut().zip(g) {
                for (o, v) in sc.iter_mut().zip(row) {
                    *o = x * v;
                }
            }
        }
        // the others in triangle order (a outer, b inner), each product T_a(x) T_b(y)
        // formed once and multiplied into all K surfaces
        for (a, ta) in f.tx.iter().enumerate().take(d + 1) {
            let tb = &f.ty[usize::from(a == 0)..=d - a];
            for (tb, g) in tb.iter().zip(&mut rows) {
                let x = ta * tb;
                for (sc, row) in s.iter_mut().zip(g) {
                    for (o, v) in sc.iter_mut().zip(row) {
                        *o = madd(FUSED, x, *v, *o);
                    }
                }
            }
        }
        let (s0, rest) = s.split_at(1);
        let mut a = s0[0];
        for (sc, t) in rest.iter().zip(&f.tz[1..]).take(nz - 1) {
            for (o, v) in a.iter_mut().zip(sc) {
                *o = madd(FUSED, *t, *v, *o);
            }
        }
        a
    }
}

/// [`Surfaces::eval`] of the 12 base surfaces in AVX2 vectors (three per z degree),
/// with the same operations in the same order: the same bits. The portable form
/// leaves the vector code to the compiler, which does not keep the sums in registers
/// in every caller.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
mod x86 {
    use super::{Factors, MAX_DEG_XY, MAX_DEG_Z, N_COEF, ROWS};
    use core::arch::x86_64::*;

    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn eval12(v: &[[f64; N_COEF]; ROWS], f: &Factors) -> [f64; N_COEF] {
        // SAFETY (all arms): the caller's guarantee.
        unsafe {
            match f.n_z {
                1 => eval12_n::<1>(v, f),
                2 => eval12_n::<2>(v, f),
                3 => eval12_n::<3>(v, f),
                4 => eval12_n::<4>(v, f),
                5 => eval12_n::<5>(v, f),
                6 => eval12_n::<6>(v, f),
                _ => eval12_n::<{ MAX_DEG_Z + 1 }>(v, f),
            }
        }
    }

    /// For `NZ` = deg_z + 1 z degrees.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn eval12_n<const NZ: usize>(v: &[[f64; N_COEF]; ROWS], f: &Factors) -> [f64; N_COEF] {
        const { assert!(NZ >= 1 && NZ <= MAX_DEG_Z + 1 && N_COEF == 12) };
        let d = f.d.min(MAX_DEG_XY);
        // rows read: (d + 1)(d + 2)/2 · NZ ≤ 66 · 7 = 462 ≤ ROWS
        let p = v.as_ptr() as *const f64;
        // SAFETY: every load is within the first 462 rows of `v` (above); the
        // intrinsics need AVX2 and FMA (the caller's guarantee).
        unsafe {
            let load = |r: usize, i: usize| _mm256_loadu_pd(p.add(r * N_COEF + 4 * i));
            let mut s = [[_mm256_setzero_pd(); 3]; NZ];
            let x = _mm256_set1_pd(f.tx[0] * f.ty[0]);
            for (c, sc) in s.iter_mut().enumerate() {
                for (i, o) in sc.iter_mut().enumerate() {
                    *o = _mm256_mul_pd(x, load(c, i));
                }
            }
            let mut r = NZ;
            for (a, ta) in f.tx.iter().enumerate().take(d + 1) {
                for tb in &f.ty[usize::from(a == 0)..=d - a] {
                    let x = _mm256_set1_pd(ta * tb);
                    for (c, sc) in s.iter_mut().enumerate() {
                        for (i, o) in sc.iter_mut().enumerate() {
                            *o = _mm256_fmadd_pd(x, load(r + c, i), *o);
                        }
                    }
                    r += NZ;
                }
            }
            let mut acc = s[0];
            for (sc, t) in s.iter().zip(&f.tz).skip(1) {
                let t = _mm256_set1_pd(*t);
                for (o, v) in acc.iter_mut().zip(sc) {
                    *o = _mm256_fmadd_pd(t, *v, *o);
                }
            }
            let mut out = [0.0; N_COEF];
            for (i, a) in acc.iter().enumerate() {
                _mm256_storeu_pd(out.as_mut_ptr().add(4 * i), *a);
            }
            out
        }
    }
}

/// Checks surfaces `offset + j`: each of `basis.n_terms()` finite values.
fn check_surfaces<const K: usize>(
    basis: ChebBasis,
    offset: usize,
    names: &[&'static str; K],
    surfaces: &[&[f64]],
) -> Result<(), CoupledError> {
    let n = basis.n_terms();
    for (j, s) in surfaces.iter().enumerate() {
        let name = names[(offset + j) % K];
        if s.len() != n {
            return Err(CoupledError::Length {
                coefficient: name,
                expected: n,
                found: s.len(),
            });
        }
        if !s.iter().all(|v| v.is_finite()) {
            return Err(CoupledError::NonFinite { what: name });
        }
    }
    Ok(())
}

/// The input scaling and the physics factor of the coefficient surfaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// φ_max: x = φx/φ_max, y = φy/φ_max.
    pub tilt_max: f64,
    /// The spin rate at z = 0, rad/s: z = (ωs − spin_mid)/spin_half.
    pub spin_mid: f64,
    /// Half the spin range, rad/s: z = ±1 at its ends.
    pub spin_half: f64,
    /// κ̂: the surfaces represent c · (1 − κ̂ (φx² + φy²)).
    pub kappa: f64,
}

impl Scaling {
    /// Normalized inputs (x, y, z) and the factor 1/(1 − κ̂ φ²) that restores c.
    #[inline]
    pub fn apply(&self, phi_x: f64, phi_y: f64, omega_s: f64) -> ([f64; 3], f64) {
        let x = phi_x / self.tilt_max;
        let y = phi_y / self.tilt_max;
        let z = (omega_s - self.spin_mid) / self.spin_half;
        let f = 1.0 / (1.0 - self.kappa * (phi_x * phi_x + phi_y * phi_y));
        ([x, y, z], f)
    }
}

/// Errors building a [`CoupledEstimator`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum CoupledError {
    /// Basis degrees beyond the fixed storage.
    Degree {
        /// The total degree in (x, y) asked.
        deg_xy: usize,
        /// The degree in z asked.
        deg_z: usize,
    },
    /// A surface has the wrong number of coefficients.
    Length {
        /// The surface ([`COEF_NAMES`] or [`EXT_NAMES`]).
        coefficient: &'static str,
        /// The basis's number of terms.
        expected: usize,
        /// The number given.
        found: usize,
    },
    /// A coefficient or scaling value is not finite (or a scale is not positive).
    NonFinite {
        /// Which value (`scaling`, a surface's name).
        what: &'static str,
    },
    /// The envelope is invalid.
    Envelope,
}

impl core::fmt::Display for CoupledError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CoupledError::Degree { deg_xy, deg_z } => write!(
                f,
                "basis degrees deg_xy = {deg_xy}, deg_z = {deg_z} exceed the supported {MAX_DEG_XY}, {MAX_DEG_Z}"
            ),
            CoupledError::Length { coefficient, expected, found } => {
                write!(f, "surface `{coefficient}` has {found} coefficients, expected {expected}")
            }
            CoupledError::NonFinite { what } => write!(f, "`{what}` must be finite (and scales positive)"),
            CoupledError::Envelope => write!(f, "invalid envelope"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for CoupledError {}

/// The estimate from an inversion's result, through the one rule of
/// [`crate::envelope::settle`]: NaN rates flagged [`EnvelopeFlags::NON_FINITE`] when an
/// input was not finite or the inversion failed, [`EnvelopeFlags::RANGE`] for an input
/// or a rate beyond what the model can give.
#[inline]
fn rate_estimate(
    w: Option<[f64; 2]>,
    flags: EnvelopeFlags,
    inputs: &[f64],
    rate_max: f64,
) -> RateEstimate {
    let [wx, wy] = w.unwrap_or([f64::NAN; 2]);
    let (omega_cx, omega_cy, flags) = crate::envelope::settle(flags, inputs, wx, wy, rate_max);
    RateEstimate {
        omega_cx,
        omega_cy,
        in_envelope: flags.in_envelope(),
        flags,
    }
}

/// True when every input is finite and within ±[`crate::envelope::INPUT_MAX`] (the
/// only inputs the inversion is run on).
#[inline]
fn computable(inputs: &[f64]) -> bool {
    inputs
        .iter()
        .all(|v| v.is_finite() && v.abs() <= crate::envelope::INPUT_MAX)
}

/// The coupled estimator: 12 coefficient surfaces in fixed storage, no allocation,
/// `no_std`. Large (≈ 48 KB): keep one in a `static` or a `Box`, or build it in
/// place ([`CoupledEstimator::init_in_place`]).
///
/// # Evaluation
/// The basis is factored: the (x, y) triangle `T_a(x) T_b(y)` (a + b ≤ deg_xy) and
/// `T_c(z)` are computed once per estimate, and all 12 surfaces are summed together
/// from them as one small matrix-vector product (`Surfaces::eval`: the coefficients
/// term-major, the 12 surfaces side by side; per z degree a vector of the 12 sums,
/// one fused multiply-add per (x, y) term, folded over the z degrees with T_c(z)),
/// then multiplied by 1/(1 − κ̂ φ²) and inverted by [`SecondOrder::invert`]. Every
/// instruction-set
/// variant and a batch perform the same operations per row: the same bits.
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledEstimator {
    basis: ChebBasis,
    scaling: Scaling,
    /// The surfaces in the chunked layout.
    coef: Surfaces<N_COEF>,
    envelope: EnvelopeCheck,
}

/// The checks of [`CoupledEstimator::new`] short of the surfaces' values.
fn check_base(basis: ChebBasis, scaling: &Scaling) -> Result<(), CoupledError> {
    if !basis.is_supported() {
        return Err(CoupledError::Degree {
            deg_xy: basis.deg_xy,
            deg_z: basis.deg_z,
        });
    }
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !ok(scaling.tilt_max)
        || !ok(scaling.spin_half)
        || !scaling.spin_mid.is_finite()
        || !scaling.kappa.is_finite()
    {
        return Err(CoupledError::NonFinite { what: "scaling" });
    }
    Ok(())
}

impl CoupledEstimator {
    /// Builds from the basis, scaling, one coefficient slice per model coefficient (each
    /// of `basis.n_terms()` values, in basis order) and the trained envelope.
    pub fn new(
        basis: ChebBasis,
        scaling: Scaling,
        surfaces: [&[f64]; N_COEF],
        envelope: EnvelopeLimits,
    ) -> Result<Self, CoupledError> {
        let mut slot = MaybeUninit::uninit();
        Self::init_in_place(&mut slot, basis, scaling, surfaces, envelope)?;
        // SAFETY: `init_in_place` returned Ok, so every field is written.
        Ok(unsafe { slot.assume_init() })
    }

    /// As [`CoupledEstimator::new`], built in the caller's storage (a `static`, a
    /// `Box::new_uninit`, a C caller's object): every argument is checked first, then
    /// the fields are written in place, so the stack holds no copy of the ~48 KB
    /// object. On error nothing is written. On success the slot is initialized and
    /// returned.
    pub fn init_in_place<'a>(
        slot: &'a mut MaybeUninit<Self>,
        basis: ChebBasis,
        scaling: Scaling,
        surfaces: [&[f64]; N_COEF],
        envelope: EnvelopeLimits,
    ) -> Result<&'a mut Self, CoupledError> {
        check_base(basis, &scaling)?;
        check_surfaces(basis, 0, &COEF_NAMES, &surfaces)?;
        let envelope = EnvelopeCheck::new(envelope).map_err(|_| CoupledError::Envelope)?;
        let p = slot.as_mut_ptr();
        // SAFETY: `p` is valid for writes of a `CoupledEstimator`; every field is written
        // before the reference is made (the surfaces with zero bytes first, which are
        // the value +0.0 of every f64 in them).
        let e = unsafe {
            core::ptr::addr_of_mut!((*p).basis).write(basis);
            core::ptr::addr_of_mut!((*p).scaling).write(scaling);
            core::ptr::addr_of_mut!((*p).envelope).write(envelope);
            core::ptr::addr_of_mut!((*p).coef).write_bytes(0, 1);
            &mut *p
        };
        for (k, s) in surfaces.iter().enumerate() {
            e.coef.set(basis, k, s);
        }
        Ok(e)
    }

    /// The basis.
    pub fn basis(&self) -> ChebBasis {
        self.basis
    }

    /// The input scaling.
    pub fn scaling(&self) -> Scaling {
        self.scaling
    }

    /// Coefficient `k` ([`COEF_NAMES`] order) of basis term `n`.
    pub fn surface_coefficient(&self, k: usize, n: usize) -> f64 {
        self.coef.get(self.basis, k, n)
    }

    #[inline(always)]
    fn coefficients_g<const FIXED: bool>(
        &self,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
    ) -> SecondOrder {
        let ([x, y, z], f) = self.scaling.apply(phi_x, phi_y, omega_s);
        let fac = self.basis.factors(x, y, z);
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        let mut c = if FIXED {
            // SAFETY: `FIXED` is only compiled into the AVX2 and AVX-512 variants, which
            // run only where the CPU has AVX2 and FMA (`Isa::available`).
            unsafe { x86::eval12(&self.coef.v, &fac) }
        } else {
            self.coef.eval::<FIXED>(&fac)
        };
        #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
        let mut c = self.coef.eval::<FIXED>(&fac);
        for v in &mut c {
            *v *= f;
        }
        SecondOrder { c }
    }

    #[inline(always)]
    fn estimate_g<const FIXED: bool>(&self, t: &Telemetry) -> RateEstimate {
        let flags = self.envelope.check(t.phi_x, t.phi_y, t.omega_s);
        let inputs = [t.phi_x, t.phi_y, t.omega_s, t.i_x, t.i_y];
        let w = if computable(&inputs) {
            self.coefficients_g::<FIXED>(t.phi_x, t.phi_y, t.omega_s)
                .invert([t.i_x, t.i_y])
        } else {
            None
        };
        rate_estimate(w, flags, &inputs, self.envelope.rate_max())
    }

    #[inline(always)]
    fn slice_g<const FIXED: bool>(&self, input: &[Telemetry], out: &mut [RateEstimate]) {
        for (t, o) in input.iter().zip(out.iter_mut()) {
            *o = self.estimate_g::<FIXED>(t);
        }
    }

    #[inline(always)]
    fn columns_g<const FIXED: bool>(
        &self,
        input: &TelemetryColumns<'_>,
        out: &mut RateColumns<'_>,
    ) {
        let rows = input
            .phi_x
            .iter()
            .zip(input.phi_y)
            .zip(input.omega_s)
            .zip(input.i_x)
            .zip(input.i_y);
        let outs = out
            .omega_cx
            .iter_mut()
            .zip(out.omega_cy.iter_mut())
            .zip(out.flags.iter_mut());
        for (((((phi_x, phi_y), omega_s), i_x), i_y), ((wx, wy), fl)) in rows.zip(outs) {
            let e = self.estimate_g::<FIXED>(&Telemetry {
                phi_x: *phi_x,
                phi_y: *phi_y,
                omega_s: *omega_s,
                i_x: *i_x,
                i_y: *i_y,
            });
            *wx = e.omega_cx;
            *wy = e.omega_cy;
            *fl = e.flags;
        }
    }
}

/// Generates `$name(&self, args)` (best variant) and `$isa_name(&self, isa, args)`,
/// each calling `$inner::<FIXED>` compiled per instruction set (the x86-64 variants
/// with one straight-line surface sum per chunk count, the baseline with one loop).
macro_rules! coupled_multiversion {
    ($ty:ty: $(#[$m:meta])* $vis:vis fn $name:ident / $isa_name:ident (&self $(, $a:ident : $t:ty)*) -> $ret:ty => $inner:ident) => {
        $(#[$m])*
        #[inline]
        $vis fn $name(&self $(, $a: $t)*) -> $ret {
            self.$isa_name(best_isa() $(, $a)*)
        }

        #[doc(hidden)]
        #[inline]
        $vis fn $isa_name(&self, isa: Isa $(, $a: $t)*) -> $ret {
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            {
                #[target_feature(enable = "avx512f,fma")]
                fn v512(e: &$ty $(, $a: $t)*) -> $ret {
                    e.$inner::<true>($($a),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn v256(e: &$ty $(, $a: $t)*) -> $ret {
                    e.$inner::<true>($($a),*)
                }
                match isa {
                    // SAFETY: the variant is only called when the CPU has the feature.
                    Isa::Avx512 if Isa::Avx512.available() => return unsafe { v512(self $(, $a)*) },
                    Isa::Avx2 if Isa::Avx2.available() => return unsafe { v256(self $(, $a)*) },
                    _ => {}
                }
            }
            let _ = isa;
            self.$inner::<false>($($a),*)
        }
    };
}

impl CoupledEstimator {
    coupled_multiversion! { CoupledEstimator:
        /// The 12 model coefficients at an operating condition.
        pub fn coefficients / coefficients_isa(&self, phi_x: f64, phi_y: f64, omega_s: f64) -> SecondOrder => coefficients_g
    }

    coupled_multiversion! { CoupledEstimator:
        /// One estimate (both rates) with the envelope flag, on the given variant.
        pub fn estimate_best / estimate_isa(&self, t: &Telemetry) -> RateEstimate => estimate_g
    }

    coupled_multiversion! { CoupledEstimator:
        fn slice_best / slice_isa(&self, input: &[Telemetry], out: &mut [RateEstimate]) -> () => slice_g
    }

    coupled_multiversion! { CoupledEstimator:
        fn columns_best / columns_isa(&self, input: &TelemetryColumns<'_>, out: &mut RateColumns<'_>) -> () => columns_g
    }
}

impl RateEstimator for CoupledEstimator {
    fn estimate(&self, t: &Telemetry) -> RateEstimate {
        self.estimate_best(t)
    }

    fn estimate_slice(
        &self,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError> {
        if input.len() != out.len() {
            return Err(BatchError {
                slice: "out",
                len: out.len(),
                expected: input.len(),
            });
        }
        self.slice_best(input, out);
        Ok(())
    }

    fn estimate_columns(
        &self,
        input: TelemetryColumns<'_>,
        mut out: RateColumns<'_>,
    ) -> Result<(), BatchError> {
        let n = input.phi_x.len();
        let lens = [
            ("phi_y", input.phi_y.len()),
            ("omega_s", input.omega_s.len()),
            ("i_x", input.i_x.len()),
            ("i_y", input.i_y.len()),
            ("omega_cx", out.omega_cx.len()),
            ("omega_cy", out.omega_cy.len()),
            ("flags", out.flags.len()),
        ];
        for (slice, len) in lens {
            if len != n {
                return Err(BatchError {
                    slice,
                    len,
                    expected: n,
                });
            }
        }
        self.columns_best(&input, &mut out);
        Ok(())
    }

    fn envelope(&self) -> &EnvelopeCheck {
        &self.envelope
    }
}

/// Lanes of the `f32` surface layout (one AVX-512 vector of f32).
pub const LANES_F32: usize = 16;
type Lanes32 = [f32; LANES_F32];
const MAX_XY_CHUNKS_F32: usize = ((MAX_DEG_XY + 1) * (MAX_DEG_XY + 2) / 2).div_ceil(LANES_F32);
const MAX_CHUNKS_F32: usize = MAX_XY_CHUNKS_F32 * (MAX_DEG_Z + 1);

/// The coupled estimator with its 12 surfaces in `f32`, for single-precision flight
/// processors (a Cortex-M4F has no double-precision hardware): the coefficients
/// rounded to `f32`, the basis and the surface sums in `f32` (the same nesting as
/// [`CoupledEstimator`], 16 lanes per chunk), then in `f64` the factor 1/(1 − κ̂ φ²),
/// the inversion ([`SecondOrder::invert`]) and the envelope test. The surfaces are
/// nearly all the work (1728 multiply-adds against ~60 operations for the rest).
/// ≈ 27 KB; no allocation, `no_std`.
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledEstimatorF32 {
    basis: ChebBasis,
    scaling: Scaling,
    v: [[Lanes32; N_COEF]; MAX_CHUNKS_F32],
    envelope: EnvelopeCheck,
}

impl CoupledEstimatorF32 {
    /// The `f32` form of `e`.
    pub fn new(e: &CoupledEstimator) -> Self {
        let mut slot = MaybeUninit::uninit();
        Self::init_in_place(&mut slot, e);
        // SAFETY: `init_in_place` initialized it.
        unsafe { slot.assume_init() }
    }

    /// The `f32` form of `e`, built in the caller's storage.
    pub fn init_in_place<'a>(
        slot: &'a mut MaybeUninit<Self>,
        e: &CoupledEstimator,
    ) -> &'a mut Self {
        let p = slot.as_mut_ptr();
        // SAFETY: every field is written before the reference is made (the surfaces
        // with zero bytes first: +0.0 in every f32).
        let o = unsafe {
            core::ptr::addr_of_mut!((*p).basis).write(e.basis);
            core::ptr::addr_of_mut!((*p).scaling).write(e.scaling);
            core::ptr::addr_of_mut!((*p).envelope).write(e.envelope);
            core::ptr::addr_of_mut!((*p).v).write_bytes(0, 1);
            &mut *p
        };
        let b = e.basis;
        let (nxy, nch) = (b.n_xy(), b.n_xy().div_ceil(LANES_F32));
        for n in 0..b.n_terms() {
            let (c, j) = (n / nxy, n % nxy);
            let g = (c * nch + j / LANES_F32) % MAX_CHUNKS_F32;
            for k in 0..N_COEF {
                o.v[g][k][j % LANES_F32] = e.surface_coefficient(k, n) as f32;
            }
        }
        o
    }

    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // index form keeps the lanes in step
    fn coefficients_g<const FIXED: bool>(
        &self,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
    ) -> SecondOrder {
        let ([x, y, z], f) = self.scaling.apply(phi_x, phi_y, omega_s);
        let (x, y, z) = (x as f32, y as f32, z as f32);
        let cheb = |n: usize, x: f32, out: &mut [f32; MAX_DEG_XY + 1]| {
            out[0] = 1.0;
            out[1] = x;
            let tx = 2.0 * x;
            for k in 2..=n.min(MAX_DEG_XY) {
                out[k] = tx * out[k - 1] - out[k - 2];
            }
        };
        let b = self.basis;
        let d = b.deg_xy.min(MAX_DEG_XY);
        let (mut tx, mut ty, mut tz) = (
            [0.0f32; MAX_DEG_XY + 1],
            [0.0f32; MAX_DEG_XY + 1],
            [0.0f32; MAX_DEG_XY + 1],
        );
        cheb(d, x, &mut tx);
        cheb(d, y, &mut ty);
        cheb(b.deg_z.min(MAX_DEG_Z), z, &mut tz);
        let mut xy = [[0.0f32; LANES_F32]; MAX_XY_CHUNKS_F32];
        let mut j = 0;
        for (a, ta) in tx.iter().enumerate().take(d + 1) {
            for tb in ty.iter().take(d - a + 1) {
                xy[(j / LANES_F32) % MAX_XY_CHUNKS_F32][j % LANES_F32] = ta * tb;
                j += 1;
            }
        }
        let n = b.n_xy().div_ceil(LANES_F32).clamp(1, MAX_XY_CHUNKS_F32);
        let nz = b.deg_z.min(MAX_DEG_Z) + 1;
        let _ = FIXED;
        let mut c = [0.0f64; N_COEF];
        for (k, o) in c.iter_mut().enumerate() {
            let mut acc = [0.0f32; LANES_F32];
            for (ci, blk) in self.v.chunks_exact(n).take(nz).enumerate() {
                let mut s = [0.0f32; LANES_F32];
                let v0 = &blk[0][k];
                for l in 0..LANES_F32 {
                    s[l] = xy[0][l] * v0[l];
                }
                for ch in 1..n {
                    let v = &blk[ch][k];
                    for l in 0..LANES_F32 {
                        s[l] = crate::single::madd32(xy[ch][l], v[l], s[l]);
                    }
                }
                if ci == 0 {
                    acc = s;
                } else {
                    let tc = tz[ci];
                    for l in 0..LANES_F32 {
                        acc[l] = crate::single::madd32(tc, s[l], acc[l]);
                    }
                }
            }
            let h: [f32; 8] = core::array::from_fn(|l| acc[l] + acc[l + 8]);
            let q = [h[0] + h[4], h[1] + h[5], h[2] + h[6], h[3] + h[7]];
            *o = f64::from((q[0] + q[2]) + (q[1] + q[3])) * f;
        }
        SecondOrder { c }
    }

    #[inline(always)]
    fn estimate_g<const FIXED: bool>(&self, t: &Telemetry) -> RateEstimate {
        let flags = self.envelope.check(t.phi_x, t.phi_y, t.omega_s);
        let inputs = [t.phi_x, t.phi_y, t.omega_s, t.i_x, t.i_y];
        let w = if computable(&inputs) {
            self.coefficients_g::<FIXED>(t.phi_x, t.phi_y, t.omega_s)
                .invert([t.i_x, t.i_y])
        } else {
            None
        };
        rate_estimate(w, flags, &inputs, self.envelope.rate_max())
    }

    coupled_multiversion! { CoupledEstimatorF32:
        /// The 12 model coefficients at an operating condition (surfaces in `f32`).
        pub fn coefficients / coefficients_isa(&self, phi_x: f64, phi_y: f64, omega_s: f64) -> SecondOrder => coefficients_g
    }

    coupled_multiversion! { CoupledEstimatorF32:
        /// One estimate (both rates) with the envelope flag.
        pub fn estimate / estimate_isa(&self, t: &Telemetry) -> RateEstimate => estimate_g
    }
}

/// The former evaluation of the coupled estimator, kept as the reference its
/// current form is compared with (tests, `examples/coupled_change.rs`): the terms
/// `(T_a(x) T_c(z)) T_b(y)` in basis order, each surface summed term by term with a
/// product and a sum (no fused operations), and the Newton inversion with two
/// divisions per step from ω = 0.
#[doc(hidden)]
pub mod reference {
    use super::*;

    /// The 12 coefficients, the former way.
    pub fn coefficients(e: &CoupledEstimator, phi_x: f64, phi_y: f64, omega_s: f64) -> SecondOrder {
        let ([x, y, z], f) = e.scaling.apply(phi_x, phi_y, omega_s);
        let mut terms = [0.0; MAX_TERMS];
        let n = e.basis.eval(x, y, z, &mut terms);
        let mut c = [0.0; N_COEF];
        for (t, tv) in terms[..n].iter().enumerate() {
            for (k, ck) in c.iter_mut().enumerate() {
                *ck += tv * e.coef.get(e.basis, k, t);
            }
        }
        for v in &mut c {
            *v *= f;
        }
        SecondOrder { c }
    }

    /// The former Newton inversion.
    pub fn invert(m: &SecondOrder, i: [f64; 2]) -> Option<[f64; 2]> {
        let mut w = [0.0; 2];
        for _ in 0..8 {
            let f = m.currents(w);
            let r = [f[0] - i[0], f[1] - i[1]];
            let j = m.jacobian(w);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if det == 0.0 || !det.is_finite() {
                return None;
            }
            let dx = (r[0] * j[1][1] - r[1] * j[0][1]) / det;
            let dy = (j[0][0] * r[1] - j[1][0] * r[0]) / det;
            w[0] -= dx;
            w[1] -= dy;
            if dx.abs() <= 1e-16 * (1.0 + w[0].abs()) && dy.abs() <= 1e-16 * (1.0 + w[1].abs()) {
                break;
            }
        }
        (w[0].is_finite() && w[1].is_finite()).then_some(w)
    }

    /// One estimate, the former way (the same envelope flags).
    pub fn estimate(e: &CoupledEstimator, t: &Telemetry) -> RateEstimate {
        let flags = e.envelope.check(t.phi_x, t.phi_y, t.omega_s);
        let inputs = [t.phi_x, t.phi_y, t.omega_s, t.i_x, t.i_y];
        let w = if computable(&inputs) {
            invert(
                &coefficients(e, t.phi_x, t.phi_y, t.omega_s),
                [t.i_x, t.i_y],
            )
        } else {
            None
        };
        rate_estimate(w, flags, &inputs, e.envelope.rate_max())
    }
}

/// Number of extension coefficients per condition: the 8 ω_cz terms, then the 4 of
/// the ω̇_c term (layout: [`EXT_NAMES`]).
pub const N_EXT: usize = 12;
/// Number of ω_cz coefficients.
pub const N_ZCOEF: usize = 8;
/// Number of ω̇_c coefficients.
pub const N_DCOEF: usize = 4;

/// Names of the extension coefficients, in layout order: per current k ∈ {x, y}
/// (`2 j + k`), the ω_cz terms a_kz, q_kzz, q_kxz, q_kyz (j = 0..4), then the ω̇_c term
/// D = ∂ī/∂ω̇_c, d_kx, d_ky (j = 4, 5).
pub const EXT_NAMES: [&str; N_EXT] = [
    "a_xz", "a_yz", "q_xzz", "q_yzz", "q_xxz", "q_yxz", "q_xyz", "q_yyz", "d_xx", "d_yx", "d_xy",
    "d_yy",
];

/// What the extended model is given beyond the telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AuxRates {
    /// The rate about the spin axis ω_cz (rad/s), from another sensor (a star tracker,
    /// an attitude filter, a third gyro); `None`: taken as 0.
    pub omega_z: Option<f64>,
    /// The case's angular acceleration (ω̇_cx, ω̇_cy) (rad/s²), e.g. the attitude
    /// controller's commanded acceleration; `None`: taken as 0 (a steady rate).
    pub omega_dot: Option<[f64; 2]>,
}

/// The range of the aux inputs the extension terms were calibrated over (the aux
/// inputs' envelope, stored in the model file): |ω_cz| ≤ `omega_z_max` (rad/s),
/// |ω̇_cx|, |ω̇_cy| ≤ `omega_dot_max` (rad/s²), each with the relative tolerance
/// [`crate::SPIN_REL_TOL`]. `None`: no range recorded (a model file written before the
/// range was stored): every row that gives that input is flagged
/// [`EnvelopeFlags::AUX`], since it is not known to be inside.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AuxLimits {
    /// The largest |ω_cz| the ω_cz terms were calibrated at, rad/s.
    pub omega_z_max: Option<f64>,
    /// The largest |ω̇_cx|, |ω̇_cy| the ω̇_c term was calibrated for, rad/s².
    pub omega_dot_max: Option<f64>,
}

impl AuxLimits {
    /// The [`EnvelopeFlags::AUX`] flag of the aux inputs of a row (NaN is outside).
    #[inline]
    // `!(a <= b)` on purpose: NaN compares false, so NaN is flagged.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn check(&self, aux: &AuxRates) -> EnvelopeFlags {
        let outside = |v: f64, max: Option<f64>| match max {
            Some(m) => !(v.abs() <= m * (1.0 + crate::SPIN_REL_TOL)),
            None => true,
        };
        let z = aux.omega_z.is_some_and(|z| outside(z, self.omega_z_max));
        let d = aux
            .omega_dot
            .is_some_and(|[a, b]| outside(a, self.omega_dot_max) || outside(b, self.omega_dot_max));
        if z || d {
            EnvelopeFlags::AUX
        } else {
            EnvelopeFlags::IN
        }
    }
}

/// Why an extended estimate was refused: the model lacks the terms of a given input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum AuxError {
    /// ω_cz was given, but the model has no ω_cz terms.
    NoOmegaZTerms,
    /// ω̇_c was given, but the model has no ω̇_c term.
    NoRateDerivativeTerm,
}

impl core::fmt::Display for AuxError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AuxError::NoOmegaZTerms => write!(
                f,
                "omega_cz was given, but the coupled model has no omega_cz terms (calibrate with omega_z tests)"
            ),
            AuxError::NoRateDerivativeTerm => write!(
                f,
                "an angular acceleration was given, but the coupled model has no omega-dot term (calibrate with ramp tests)"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for AuxError {}

/// The coupled estimator extended past constant rates about the tilt axes: the
/// second-order model of [`CoupledEstimator`] plus, when calibrated,
///
/// ```text
/// i_k = b_k + a_kx ωx + a_ky ωy + q_kxx ωx² + q_kyy ωy² + q_kxy ωx ωy
///     + a_kz ωz + q_kzz ωz² + q_kxz ωx ωz + q_kyz ωy ωz          (ω_cz terms)
///     + d_kx ω̇x + d_ky ω̇y                                       (ω̇_c term)
/// ```
///
/// * **ω_cz**: the body rates of Eqs. (2)–(4) are affine in ω_c = (ωx, ωy, ωz), so the
///   held currents are a quadratic in all three; the table turning about x_c, y_c only
///   never excites the ω_cz terms, and a rate about the spin axis reads as a false
///   transverse rate of about φ ω_cz. Given ω_cz, the terms are folded into b and A
///   and the same Newton inversion applies.
/// * **ω̇_c**: with the sensor motion held, the inertia torque the coils supply to turn
///   the rotor with the case is linear in ω̇_c with coefficients that depend on the
///   gimbal angles only, so the mean current over a spin period gains D ω̇_c (D ≈ J/k_c(φ)
///   on the diagonal, J = I_rt + I_gt/2). Given ω̇_c, the estimate inverts
///   ī − D ω̇_c; the filter's delay is the only lag left.
///
/// Each extension coefficient × (1 − κ̂ φ²) is a Chebyshev surface in the base model's
/// basis and scaling. Without aux inputs the estimate is bit for bit the base
/// estimator's. `no_std`, no allocation; large (≈ 97 KB): keep it in a `static` or a
/// `Box`.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtendedCoupled {
    base: CoupledEstimator,
    /// The ω_cz surfaces ([`EXT_NAMES`] 0..8) over the base basis.
    ext_z: Surfaces<N_ZCOEF>,
    /// The ω̇_c surfaces ([`EXT_NAMES`] 8..12) over `d_basis`.
    ext_d: Surfaces<N_DCOEF>,
    /// The basis of the ω̇_c surfaces (a closed-loop ramp campaign may use a coarser grid
    /// than the steady one, so its own degrees); the base's scaling.
    d_basis: ChebBasis,
    has_z: bool,
    has_d: bool,
    /// The calibrated range of the aux inputs.
    aux_limits: AuxLimits,
}

impl ExtendedCoupled {
    /// Extends `base` by the ω_cz surfaces (8, [`EXT_NAMES`] 0..8, each of
    /// `base.basis().n_terms()` values) and/or the ω̇_c surfaces (4, [`EXT_NAMES`]
    /// 8..12, each of `basis.n_terms()` values in their own basis, default the base's).
    pub fn new(
        base: CoupledEstimator,
        omega_z: Option<[&[f64]; N_ZCOEF]>,
        omega_dot: Option<(ChebBasis, [&[f64]; N_DCOEF])>,
    ) -> Result<Self, CoupledError> {
        let d_basis = Self::check_ext(base.basis, &omega_z, &omega_dot)?;
        let mut ext_z = Surfaces::ZERO;
        let mut ext_d = Surfaces::ZERO;
        Self::fill(
            base.basis, d_basis, &mut ext_z, &mut ext_d, &omega_z, &omega_dot,
        );
        Ok(ExtendedCoupled {
            base,
            ext_z,
            ext_d,
            d_basis,
            has_z: omega_z.is_some(),
            has_d: omega_dot.is_some(),
            aux_limits: AuxLimits::default(),
        })
    }

    fn check_ext(
        basis: ChebBasis,
        omega_z: &Option<[&[f64]; N_ZCOEF]>,
        omega_dot: &Option<(ChebBasis, [&[f64]; N_DCOEF])>,
    ) -> Result<ChebBasis, CoupledError> {
        let d_basis = omega_dot.as_ref().map_or(basis, |d| d.0);
        if !d_basis.is_supported() {
            return Err(CoupledError::Degree {
                deg_xy: d_basis.deg_xy,
                deg_z: d_basis.deg_z,
            });
        }
        let zn: [&'static str; N_ZCOEF] = core::array::from_fn(|k| EXT_NAMES[k]);
        let dn: [&'static str; N_DCOEF] = core::array::from_fn(|k| EXT_NAMES[N_ZCOEF + k]);
        if let Some(z) = omega_z {
            check_surfaces(basis, 0, &zn, z)?;
        }
        if let Some((b, d)) = omega_dot {
            check_surfaces(*b, 0, &dn, d)?;
        }
        Ok(d_basis)
    }

    fn fill(
        basis: ChebBasis,
        d_basis: ChebBasis,
        ext_z: &mut Surfaces<N_ZCOEF>,
        ext_d: &mut Surfaces<N_DCOEF>,
        omega_z: &Option<[&[f64]; N_ZCOEF]>,
        omega_dot: &Option<(ChebBasis, [&[f64]; N_DCOEF])>,
    ) {
        if let Some(z) = omega_z {
            for (k, s) in z.iter().enumerate() {
                ext_z.set(basis, k, s);
            }
        }
        if let Some((_, d)) = omega_dot {
            for (k, s) in d.iter().enumerate() {
                ext_d.set(d_basis, k, s);
            }
        }
    }

    /// As [`ExtendedCoupled::new`] with the base built from its parts, in the
    /// caller's storage (see [`CoupledEstimator::init_in_place`]): every argument is
    /// checked first; on error nothing is written.
    pub fn init_in_place<'a>(
        slot: &'a mut MaybeUninit<Self>,
        basis: ChebBasis,
        scaling: Scaling,
        surfaces: [&[f64]; N_COEF],
        envelope: EnvelopeLimits,
        omega_z: Option<[&[f64]; N_ZCOEF]>,
        omega_dot: Option<(ChebBasis, [&[f64]; N_DCOEF])>,
    ) -> Result<&'a mut Self, CoupledError> {
        check_base(basis, &scaling)?;
        check_surfaces(basis, 0, &COEF_NAMES, &surfaces)?;
        EnvelopeCheck::new(envelope).map_err(|_| CoupledError::Envelope)?;
        let d_basis = Self::check_ext(basis, &omega_z, &omega_dot)?;
        let p = slot.as_mut_ptr();
        // SAFETY: `base` is a valid place for a `CoupledEstimator` and the arguments
        // were checked (the same checks `init_in_place` repeats cannot fail); the
        // other fields are written before the reference is made (the surfaces with
        // zero bytes first: +0.0 in every f64).
        let e = unsafe {
            let base =
                &mut *(core::ptr::addr_of_mut!((*p).base) as *mut MaybeUninit<CoupledEstimator>);
            CoupledEstimator::init_in_place(base, basis, scaling, surfaces, envelope)?;
            core::ptr::addr_of_mut!((*p).ext_z).write_bytes(0, 1);
            core::ptr::addr_of_mut!((*p).ext_d).write_bytes(0, 1);
            core::ptr::addr_of_mut!((*p).d_basis).write(d_basis);
            core::ptr::addr_of_mut!((*p).has_z).write(omega_z.is_some());
            core::ptr::addr_of_mut!((*p).has_d).write(omega_dot.is_some());
            core::ptr::addr_of_mut!((*p).aux_limits).write(AuxLimits::default());
            &mut *p
        };
        Self::fill(
            basis,
            d_basis,
            &mut e.ext_z,
            &mut e.ext_d,
            &omega_z,
            &omega_dot,
        );
        Ok(e)
    }

    /// The place of the base estimator in an extended object's storage (to build it
    /// there, then [`ExtendedCoupled::extend_in_place`]).
    pub fn base_slot(slot: &mut MaybeUninit<Self>) -> &mut MaybeUninit<CoupledEstimator> {
        // SAFETY: a field of the slot, of its type, uninitialized as the slot.
        unsafe {
            &mut *(core::ptr::addr_of_mut!((*slot.as_mut_ptr()).base)
                as *mut MaybeUninit<CoupledEstimator>)
        }
    }

    /// Completes an extended estimator whose base is already built in `slot` (through
    /// [`ExtendedCoupled::base_slot`]): checks the extension surfaces, then writes them
    /// in place. On error the extension fields are not written.
    ///
    /// # Safety
    /// The base in `slot` is initialized.
    pub unsafe fn extend_in_place<'a>(
        slot: &'a mut MaybeUninit<Self>,
        omega_z: Option<[&[f64]; N_ZCOEF]>,
        omega_dot: Option<(ChebBasis, [&[f64]; N_DCOEF])>,
    ) -> Result<&'a mut Self, CoupledError> {
        let p = slot.as_mut_ptr();
        // SAFETY: the caller guarantees the base is initialized.
        let basis = unsafe { (*core::ptr::addr_of!((*p).base)).basis };
        let d_basis = Self::check_ext(basis, &omega_z, &omega_dot)?;
        // SAFETY: the remaining fields are written before the reference is made (the
        // surfaces with zero bytes first: +0.0 in every f64).
        let e = unsafe {
            core::ptr::addr_of_mut!((*p).ext_z).write_bytes(0, 1);
            core::ptr::addr_of_mut!((*p).ext_d).write_bytes(0, 1);
            core::ptr::addr_of_mut!((*p).d_basis).write(d_basis);
            core::ptr::addr_of_mut!((*p).has_z).write(omega_z.is_some());
            core::ptr::addr_of_mut!((*p).has_d).write(omega_dot.is_some());
            core::ptr::addr_of_mut!((*p).aux_limits).write(AuxLimits::default());
            &mut *p
        };
        Self::fill(
            basis,
            d_basis,
            &mut e.ext_z,
            &mut e.ext_d,
            &omega_z,
            &omega_dot,
        );
        Ok(e)
    }

    /// The same estimator with the calibrated range of its aux inputs (by default none:
    /// every row giving an aux input is flagged [`EnvelopeFlags::AUX`]). A limit must be
    /// finite and positive.
    pub fn with_aux_limits(mut self, limits: AuxLimits) -> Result<Self, CoupledError> {
        self.set_aux_limits(limits)?;
        Ok(self)
    }

    /// As [`ExtendedCoupled::with_aux_limits`], on an estimator in place.
    pub fn set_aux_limits(&mut self, limits: AuxLimits) -> Result<(), CoupledError> {
        for (what, v) in [
            ("omega_z_max", limits.omega_z_max),
            ("omega_dot_max", limits.omega_dot_max),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(CoupledError::NonFinite { what });
                }
            }
        }
        self.aux_limits = limits;
        Ok(())
    }

    /// The calibrated range of the aux inputs.
    pub fn aux_limits(&self) -> AuxLimits {
        self.aux_limits
    }

    /// The base (second-order, ω_cz = 0, steady) estimator.
    pub fn base(&self) -> &CoupledEstimator {
        &self.base
    }

    /// Whether the model has the ω_cz terms.
    pub fn has_omega_z_terms(&self) -> bool {
        self.has_z
    }

    /// Whether the model has the ω̇_c term.
    pub fn has_rate_derivative_term(&self) -> bool {
        self.has_d
    }

    /// The basis of the ω̇_c surfaces.
    pub fn rate_derivative_basis(&self) -> ChebBasis {
        self.d_basis
    }

    /// The base model's 12 coefficients and the 12 extension coefficients (zero where
    /// not calibrated) at an operating condition.
    pub fn coefficients(
        &self,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
    ) -> (SecondOrder, [f64; N_EXT]) {
        let b = &self.base;
        let ([x, y, z], f) = b.scaling.apply(phi_x, phi_y, omega_s);
        let fac = b.basis.factors(x, y, z);
        let mut c = b.coef.eval::<false>(&fac);
        let mut e = [0.0; N_EXT];
        if self.has_z {
            e[..N_ZCOEF].copy_from_slice(&self.ext_z.eval::<false>(&fac));
        }
        if self.has_d {
            let d = if self.d_basis == b.basis {
                self.ext_d.eval::<false>(&fac)
            } else {
                self.ext_d.eval::<false>(&self.d_basis.factors(x, y, z))
            };
            e[N_ZCOEF..].copy_from_slice(&d);
        }
        for v in &mut c {
            *v *= f;
        }
        for v in &mut e {
            *v *= f;
        }
        (SecondOrder { c }, e)
    }

    /// D = ∂ī/∂ω̇_c at a condition (rows (i_x, i_y), columns (ω̇x, ω̇y)), A/(rad/s²);
    /// `None` without the ω̇_c term.
    pub fn rate_derivative(&self, phi_x: f64, phi_y: f64, omega_s: f64) -> Option<[[f64; 2]; 2]> {
        self.has_d.then(|| {
            let (_, e) = self.coefficients(phi_x, phi_y, omega_s);
            [[e[8], e[10]], [e[9], e[11]]]
        })
    }

    /// The second-order model in (ωx, ωy) at a condition with a known ω_cz folded in:
    /// b' = b + a_z ωz + q_zz ωz², a'_·x = a_·x + q_·xz ωz, a'_·y = a_·y + q_·yz ωz.
    pub fn fold(base: &SecondOrder, e: &[f64; N_EXT], omega_z: f64) -> SecondOrder {
        let mut c = base.c;
        for k in 0..2 {
            c[k] += e[k] * omega_z + e[2 + k] * omega_z * omega_z;
            c[2 + k] += e[4 + k] * omega_z;
            c[4 + k] += e[6 + k] * omega_z;
        }
        SecondOrder { c }
    }

    /// (ω_cx, ω_cy) from the telemetry and the aux inputs: the model with ω_cz folded in,
    /// inverted for the currents less D ω̇_c. With no aux input this is the base
    /// estimate, bit for bit. A non-finite aux input is flagged like a non-finite
    /// telemetry value (NaN rates, [`EnvelopeFlags::NON_FINITE`]), one beyond
    /// ±[`crate::INPUT_MAX`] [`EnvelopeFlags::RANGE`] (NaN rates), and one outside the
    /// calibrated range ([`AuxLimits`]) [`EnvelopeFlags::AUX`] (computed).
    pub fn estimate_with(&self, t: &Telemetry, aux: &AuxRates) -> Result<RateEstimate, AuxError> {
        if aux.omega_z.is_some() && !self.has_z {
            return Err(AuxError::NoOmegaZTerms);
        }
        if aux.omega_dot.is_some() && !self.has_d {
            return Err(AuxError::NoRateDerivativeTerm);
        }
        if aux.omega_z.is_none() && aux.omega_dot.is_none() {
            return Ok(self.base.estimate(t));
        }
        let flags =
            self.base.envelope.check(t.phi_x, t.phi_y, t.omega_s) | self.aux_limits.check(aux);
        let wz = aux.omega_z.unwrap_or(0.0);
        let wd = aux.omega_dot.unwrap_or([0.0; 2]);
        let inputs = [t.phi_x, t.phi_y, t.omega_s, t.i_x, t.i_y, wz, wd[0], wd[1]];
        let w = if computable(&inputs) {
            let (so, e) = self.coefficients(t.phi_x, t.phi_y, t.omega_s);
            let m = if aux.omega_z.is_some() {
                Self::fold(&so, &e, wz)
            } else {
                so
            };
            let i = [
                t.i_x - (e[8] * wd[0] + e[10] * wd[1]),
                t.i_y - (e[9] * wd[0] + e[11] * wd[1]),
            ];
            m.invert(i)
        } else {
            None
        };
        Ok(rate_estimate(
            w,
            flags,
            &inputs,
            self.base.envelope.rate_max(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inversion_recovers_the_rate_of_a_quadratic_model() {
        let m = SecondOrder {
            c: [
                0.03, -0.02, 1e-3, -19.0, 19.5, 2e-3, 0.05, -0.04, 0.03, 0.06, -0.02, 0.01,
            ],
        };
        for (wx, wy) in [(0.05, -0.05), (0.0, 0.0), (-0.03, 0.02), (0.049, 0.049)] {
            let i = m.currents([wx, wy]);
            let w = m.invert(i).unwrap();
            assert!(
                (w[0] - wx).abs() < 1e-15 && (w[1] - wy).abs() < 1e-15,
                "{w:?}"
            );
        }
        assert!(SecondOrder::default().invert([1.0, 0.0]).is_none());
    }

    /// A model whose currents are i = A ω + Z(ω, ωz) + D ω̇ with constant surfaces:
    /// the extended estimate recovers (ωx, ωy) given ωz and ω̇, and without aux inputs
    /// is bit for bit the base estimate.
    #[test]
    fn extended_estimate_inverts_the_omega_z_and_rate_derivative_terms() {
        let basis = ChebBasis {
            deg_xy: 0,
            deg_z: 0,
        };
        let scaling = Scaling {
            tilt_max: 0.07,
            spin_mid: 157.0,
            spin_half: 24.0,
            kappa: 0.0,
        };
        let c = [
            0.03, -0.02, 1e-3, -19.0, 19.5, 2e-3, 0.05, -0.04, 0.03, 0.06, -0.02, 0.01,
        ];
        let e = [
            1.3, -1.1, 0.02, 0.03, 0.2, -0.1, 0.15, 0.05, 0.074, 0.001, -0.002, 0.073,
        ];
        let cs: Vec<[f64; 1]> = c.iter().map(|v| [*v]).collect();
        let es: Vec<[f64; 1]> = e.iter().map(|v| [*v]).collect();
        let env = EnvelopeLimits {
            tilt_max: 0.07,
            spin_min: 133.0,
            spin_max: 181.0,
            lambda_min: 0.0,
            lambda_max: core::f64::consts::TAU,
        };
        let base = CoupledEstimator::new(basis, scaling, core::array::from_fn(|k| &cs[k][..]), env)
            .unwrap();
        let z: [&[f64]; N_ZCOEF] = core::array::from_fn(|k| &es[k][..]);
        let d: [&[f64]; N_DCOEF] = core::array::from_fn(|k| &es[N_ZCOEF + k][..]);
        let x = ExtendedCoupled::new(base.clone(), Some(z), Some((basis, d))).unwrap();
        let m = SecondOrder { c };
        for (wx, wy, wz, ax, ay) in [
            (0.05, -0.05, 0.03, 0.01, -0.02),
            (-0.03, 0.02, -0.2, 0.0, 0.5),
        ] {
            let i0 = m.currents([wx, wy]);
            let i = [
                i0[0]
                    + e[0] * wz
                    + e[2] * wz * wz
                    + e[4] * wx * wz
                    + e[6] * wy * wz
                    + e[8] * ax
                    + e[10] * ay,
                i0[1]
                    + e[1] * wz
                    + e[3] * wz * wz
                    + e[5] * wx * wz
                    + e[7] * wy * wz
                    + e[9] * ax
                    + e[11] * ay,
            ];
            let t = Telemetry {
                phi_x: 0.01,
                phi_y: 0.02,
                omega_s: 150.0,
                i_x: i[0],
                i_y: i[1],
            };
            let aux = AuxRates {
                omega_z: Some(wz),
                omega_dot: Some([ax, ay]),
            };
            let r = x.estimate_with(&t, &aux).unwrap();
            assert!(
                (r.omega_cx - wx).abs() < 1e-14 && (r.omega_cy - wy).abs() < 1e-14,
                "{r:?}"
            );
            let plain = x.estimate_with(&t, &AuxRates::default()).unwrap();
            assert_eq!(plain, base.estimate(&t));
            // ignoring ω_cz reads it as a false transverse rate
            assert!((plain.omega_cx - wx).abs() > 1e-4);
            let bad = AuxRates {
                omega_z: Some(f64::NAN),
                omega_dot: None,
            };
            let r = x.estimate_with(&t, &bad).unwrap();
            assert!(r.omega_cx.is_nan() && r.flags.contains(EnvelopeFlags::NON_FINITE));
        }
        let zonly = ExtendedCoupled::new(base, Some(z), None).unwrap();
        let t = Telemetry {
            phi_x: 0.0,
            phi_y: 0.0,
            omega_s: 150.0,
            i_x: 0.0,
            i_y: 0.0,
        };
        let aux = AuxRates {
            omega_z: None,
            omega_dot: Some([0.0; 2]),
        };
        assert_eq!(
            zonly.estimate_with(&t, &aux),
            Err(AuxError::NoRateDerivativeTerm)
        );
        assert!(zonly.rate_derivative(0.0, 0.0, 150.0).is_none());
    }

    #[test]
    fn basis_counts_and_values() {
        let b = ChebBasis {
            deg_xy: 2,
            deg_z: 1,
        };
        assert_eq!(b.n_terms(), 12);
        let mut t = [0.0; MAX_TERMS];
        let n = b.eval(0.5, -0.5, 0.25, &mut t);
        assert_eq!(n, 12);
        // c = 0: (a,b) = (0,0),(0,1),(0,2),(1,0),(1,1),(2,0)
        let expect0 = [1.0, -0.5, 2.0 * 0.25 - 1.0, 0.5, -0.25, 2.0 * 0.25 - 1.0];
        for (k, e) in expect0.iter().enumerate() {
            assert!((t[k] - e).abs() < 1e-15 && (t[6 + k] - e * 0.25).abs() < 1e-15);
        }
    }
}

/// The model file of the coupled estimator (std feature).
#[cfg(feature = "std")]
pub mod file {
    use super::*;
    use crate::model::{Envelope, FORMAT_VERSION};
    use serde::{Deserialize, Serialize};
    use std::collections::BTreeMap;
    use std::path::{Path, PathBuf};

    /// The `kind` of a coupled model file.
    pub const KIND_COUPLED: &str = "coupled-second-order";

    /// One coefficient surface.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Surface {
        /// One of [`COEF_NAMES`], in layout order.
        pub name: String,
        /// Chebyshev coefficients in basis order.
        pub coef: Vec<f64>,
        /// Largest absolute fit residual over the calibration conditions.
        pub residual_max: f64,
        /// Largest absolute value over the calibration conditions.
        pub value_max: f64,
    }

    /// The settings record of a coupled model file: what the calibration was run
    /// with and the figures it found, typed. Written by the calibration
    /// (`gyrowheel_ratetable::coupled`); the estimator never reads it.
    ///
    /// A file written before the record was typed holds a `{"key": "value"}` map of
    /// text instead; it loads, read into this record
    /// ([`CoupledSettings::from_legacy_map`]).
    ///
    /// ```
    /// use gyrowheel_estimator::coupled::file::CoupledSettings;
    /// let old = r#"{"deg_xy": "7", "deg_z": "3", "kappa_scaling": "true", "conditions": "903"}"#;
    /// let map: std::collections::BTreeMap<String, String> = ron::from_str(old).unwrap();
    /// let s = CoupledSettings::from_legacy_map(map);
    /// assert_eq!((s.deg_xy, s.deg_z, s.kappa_scaling, s.conditions), (7, 3, true, 903));
    /// assert!(s.legacy.is_empty());
    /// ```
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    pub struct CoupledSettings {
        /// Total degree of the surfaces in the scaled tilt (x, y).
        pub deg_xy: usize,
        /// Degree of the surfaces in the scaled spin rate.
        pub deg_z: usize,
        /// Whether κ̂ was identified and the coil factor (1 − κ̂ φ²) taken out of the
        /// surfaces.
        pub kappa_scaling: bool,
        /// Operating conditions (tilt, direction, spin rate) the surfaces were fitted
        /// at.
        pub conditions: usize,
        /// The largest RMS residual of the per-condition fits of the coil currents
        /// (i_x, i_y), A.
        pub condition_fit_rms_max: [f64; 2],
        /// The mount's yaw γ̂ undone in every test's rate vector, rad; none when no
        /// correction was applied.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub mount_yaw_corrected: Option<f64>,
        /// Present when κ̂'s search ended on its bracket, so that the surface residual
        /// did not determine κ̂ and κ̂ is the rate gain's reading.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub kappa_undetermined: Option<KappaBracket>,
        /// How the ω_cz terms were found; none without them.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub omega_z_terms: Option<OmegaZTerms>,
        /// How the ω̇_c term was found; none without it.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub rate_derivative_term: Option<RateDerivativeTerm>,
        /// The accuracy estimate and the diagnostics it rests on; none when the
        /// calibration was not estimated.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub accuracy: Option<AccuracyRecord>,
        /// Entries of an old file's key → value map that have no typed field (or whose
        /// text does not parse), kept as read. Empty in files written typed.
        #[serde(skip_serializing_if = "BTreeMap::is_empty")]
        pub legacy: BTreeMap<String, String>,
    }

    /// Where κ̂'s search ended when it ended on its bracket.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct KappaBracket {
        /// Where the search of the weighed surface residual ended.
        pub searched: f64,
        /// The search's bracket [low, high].
        pub bracket: [f64; 2],
    }

    /// How the ω_cz terms of a coupled model were found.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub enum OmegaZTerms {
        /// The steady method: the unit's ideal loop held in tests about z,
        /// (x + z)/√2 and (y + z)/√2 at each of these table rates, rad/s.
        Steady {
            /// The table rates of the tests, rad/s.
            rates: Vec<f64>,
        },
    }

    /// How the ω̇_c term of a coupled model was found.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub enum RateDerivativeTerm {
        /// The steady method: the held motion's inertia torque per unit case
        /// acceleration, averaged over a spin period.
        Steady,
        /// Closed-loop ramp tests (quasi-static currents at the held tilt).
        Ramp {
            /// |ω̇_c| of the ramps, rad/s².
            acceleration: f64,
            /// Length of each ramp, spin periods.
            periods: usize,
            /// Whole spin periods averaged at the ramp's end.
            average_periods: usize,
            /// Conditions the ramps were run at.
            conditions: usize,
            /// Degrees (deg_xy, deg_z) of the four ω̇_c surfaces.
            degrees: (usize, usize),
        },
    }

    /// The accuracy estimate of a coupled calibration and the diagnostics it rests
    /// on, as recorded in the model file.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct AccuracyRecord {
        /// The estimated accuracy: the root sum of squares of the three parts below,
        /// rad/s.
        pub estimate: f64,
        /// The interpolation part, rad/s.
        pub interpolation: f64,
        /// The current-noise part, rad/s.
        pub noise: f64,
        /// The part of the mount's yaw left in the rates, rad/s.
        pub yaw: f64,
        /// The coil-current noise σ inferred from the fits' residuals, A.
        pub sigma_current: f64,
        /// The mount's yaw γ̂ read from the fits, rad.
        pub mount_yaw: f64,
        /// The band the true worst error lies in (absent in files written before it,
        /// which decide on `estimate` alone).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub band: Option<AccuracyBand>,
    }

    /// The band of a coupled accuracy estimate (beyond the paper): the true worst
    /// error of the calibrated chain is taken as one more draw of the bootstrap's
    /// worst differences (the campaign's own noise is one draw of the same
    /// distribution), beside the interpolation part's range and the yaw part;
    /// `low` = √(interpolation_low² + noise_low² + yaw²), `high` likewise.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct AccuracyBand {
        /// The band's low end, rad/s.
        pub low: f64,
        /// The band's high end, rad/s.
        pub high: f64,
        /// The noise part's low end (a prediction bound of one more draw), rad/s.
        pub noise_low: f64,
        /// The noise part's high end, rad/s.
        pub noise_high: f64,
        /// The interpolation part's low end, rad/s.
        pub interpolation_low: f64,
        /// The interpolation part's high end, rad/s.
        pub interpolation_high: f64,
    }

    impl AccuracyBand {
        /// The band with the noise part at `f` × today's (a dwell 1/f² as long).
        pub fn with_noise(&self, f: f64, yaw: f64) -> (f64, f64) {
            let rss = |a: f64, b: f64| (a * a + b * b + yaw * yaw).sqrt();
            (
                rss(self.interpolation_low, f * self.noise_low),
                rss(self.interpolation_high, f * self.noise_high),
            )
        }
    }

    impl AccuracyRecord {
        /// The three-way decision on `require`, rad/s
        /// ([`crate::model::decide_band`]): met when the band's high end is within
        /// it, not met when its low end is over it, else undecided with the dwell
        /// factor that would decide it. A record without a band decides on its
        /// estimate alone.
        pub fn decide(&self, require: f64) -> crate::model::Requirement {
            let band = self.band;
            let yaw = self.yaw;
            crate::model::decide_band(
                self.estimate,
                band.map(|b| (b.low, b.high)),
                require,
                true,
                |f| match band {
                    Some(b) => b.with_noise(f, yaw),
                    None => (self.estimate, self.estimate),
                },
            )
        }
    }

    impl CoupledSettings {
        /// Reads the `{"key": "value"}` map of a file written before the settings
        /// were recorded typed. Keys with a typed field are parsed into it (the
        /// numbers as written, bit for bit); every other entry, and any whose text
        /// does not parse, is kept in [`CoupledSettings::legacy`].
        pub fn from_legacy_map(map: BTreeMap<String, String>) -> Self {
            let mut s = CoupledSettings::default();
            let mut acc = [None::<f64>; 6];
            const ACC: [&str; 6] = [
                "accuracy_estimate",
                "accuracy_interpolation",
                "accuracy_noise",
                "accuracy_yaw",
                "sigma_current",
                "mount_yaw",
            ];
            for (k, v) in map {
                let num = v.parse::<f64>().ok();
                let done = match k.as_str() {
                    "deg_xy" => v.parse().map(|n| s.deg_xy = n).is_ok(),
                    "deg_z" => v.parse().map(|n| s.deg_z = n).is_ok(),
                    "kappa_scaling" => v.parse().map(|b| s.kappa_scaling = b).is_ok(),
                    "conditions" => v.parse().map(|n| s.conditions = n).is_ok(),
                    "condition_fit_rms_max_i_x" => {
                        num.map(|x| s.condition_fit_rms_max[0] = x).is_some()
                    }
                    "condition_fit_rms_max_i_y" => {
                        num.map(|x| s.condition_fit_rms_max[1] = x).is_some()
                    }
                    "mount_yaw_corrected" => num.map(|x| s.mount_yaw_corrected = Some(x)).is_some(),
                    "omega_z_terms" => legacy_rates(&v)
                        .map(|rates| s.omega_z_terms = Some(OmegaZTerms::Steady { rates }))
                        .is_some(),
                    "rate_derivative_term" if v.starts_with("steady method") => {
                        s.rate_derivative_term = Some(RateDerivativeTerm::Steady);
                        true
                    }
                    _ => match ACC.iter().position(|a| *a == k) {
                        Some(i) => num.map(|x| acc[i] = Some(x)).is_some(),
                        None => false,
                    },
                };
                if !done {
                    s.legacy.insert(k, v);
                }
            }
            if let [Some(estimate), Some(interpolation), Some(noise), Some(yaw), Some(sigma_current), Some(mount_yaw)] =
                acc
            {
                s.accuracy = Some(AccuracyRecord {
                    estimate,
                    interpolation,
                    noise,
                    yaw,
                    sigma_current,
                    mount_yaw,
                    band: None,
                });
            } else {
                for (i, v) in acc.iter().enumerate() {
                    if let Some(v) = v {
                        s.legacy.insert(ACC[i].into(), format!("{v:e}"));
                    }
                }
            }
            s
        }

        /// Deserializes the `settings` field of a model file in either form: the
        /// typed record, or the key → value map of older files
        /// ([`CoupledSettings::from_legacy_map`]).
        fn deserialize_either<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            use serde::de::Error;
            let raw = Box::<ron::value::RawValue>::deserialize(d)?;
            let inner = |e: ron::error::SpannedError| {
                D::Error::custom(format!(
                    "settings (at their line {}, column {}): {}",
                    e.span.start.line, e.span.start.col, e.code
                ))
            };
            if raw.get_ron().trim_start().starts_with('{') {
                let map: BTreeMap<String, String> = raw.into_rust().map_err(inner)?;
                Ok(CoupledSettings::from_legacy_map(map))
            } else {
                raw.into_rust().map_err(inner)
            }
        }
    }

    /// The test rates `[a, b, …]` of an old file's `omega_z_terms` text.
    fn legacy_rates(text: &str) -> Option<Vec<f64>> {
        let list = &text[text.find('[')?..=text.find(']')?];
        ron::from_str(list).ok()
    }

    /// A model file of kind [`KIND_COUPLED`].
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct CoupledModel {
        /// The file format's version ([`FORMAT_VERSION`]).
        pub format_version: u32,
        /// What the file holds: [`KIND_COUPLED`].
        pub kind: String,
        /// Tool and version that wrote it, e.g. `gyrowheel calibrate 0.1.0`.
        pub producer: String,
        /// The calibration data (path as given).
        pub data: String,
        /// The calibration's settings and the figures it recorded
        /// ([`CoupledSettings`]). Files written before the settings were recorded
        /// typed hold a `{"key": "value"}` map here; it is read into the typed
        /// record ([`CoupledSettings::from_legacy_map`]).
        #[serde(deserialize_with = "CoupledSettings::deserialize_either")]
        pub settings: CoupledSettings,
        /// The operating envelope of the calibration conditions.
        pub envelope: Envelope,
        /// The surfaces' total degree in the scaled tilt ([`ChebBasis::deg_xy`]).
        pub deg_xy: usize,
        /// The surfaces' degree in the scaled spin rate ([`ChebBasis::deg_z`]).
        pub deg_z: usize,
        /// φ_max of the input scaling, rad ([`Scaling::tilt_max`]).
        pub tilt_max: f64,
        /// The spin rate at z = 0, rad/s ([`Scaling::spin_mid`]).
        pub spin_mid: f64,
        /// Half the spin range, rad/s ([`Scaling::spin_half`]).
        pub spin_half: f64,
        /// κ̂ of the coil factor taken out of the surfaces.
        pub kappa: f64,
        /// The 12 surfaces, in [`COEF_NAMES`] order.
        pub surfaces: Vec<Surface>,
        /// The 8 ω_cz surfaces ([`EXT_NAMES`] 0..8), or none.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        pub omega_z_surfaces: Vec<Surface>,
        /// The 4 surfaces of the ω̇_c term ([`EXT_NAMES`] 8..12), or none.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        pub rate_derivative_surfaces: Vec<Surface>,
        /// The degrees (deg_xy, deg_z) of the ω̇_c surfaces; none: the model's.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub rate_derivative_degrees: Option<(usize, usize)>,
        /// The envelope of the ω_cz input: the largest |ω_cz| (rad/s) the ω_cz terms
        /// were calibrated at. Absent (files written before it was stored): every row
        /// giving ω_cz is flagged outside ([`AuxLimits`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub omega_z_max: Option<f64>,
        /// The envelope of the ω̇_c input: the largest |ω̇_cx|, |ω̇_cy| (rad/s²) the ω̇_c
        /// term was calibrated for. Absent: as `omega_z_max`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub omega_dot_max: Option<f64>,
    }

    /// Why a coupled model file was refused; every variant names the file.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum CoupledLoadError {
        /// The file could not be read.
        #[error("{path}: cannot read the model file: {source}")]
        Read {
            /// The file.
            path: PathBuf,
            /// Why.
            source: std::io::Error,
        },
        /// The text is not a coupled model file's RON (or not UTF-8).
        #[error("{path}:{line}:{column}: not a valid coupled model file: {message}")]
        Syntax {
            /// The file.
            path: PathBuf,
            /// Line of the error, from 1.
            line: usize,
            /// Column of the error, from 1.
            column: usize,
            /// What is wrong there.
            message: String,
        },
        /// A format version this build does not read.
        #[error("{path}: format_version {found} is not supported (this build reads version {FORMAT_VERSION})")]
        FormatVersion {
            /// The file.
            path: PathBuf,
            /// The version it gives.
            found: u32,
        },
        /// A model file of another kind.
        #[error("{path}: model kind `{found}` is not `{KIND_COUPLED}`")]
        Kind {
            /// The file.
            path: PathBuf,
            /// The kind it gives.
            found: String,
        },
        /// A surface missing, extra or out of order.
        #[error("{path}: surface {index} is named `{found}`, expected `{expected}` (12 surfaces in the order {})", COEF_NAMES.join(", "))]
        Surface {
            /// The file.
            path: PathBuf,
            /// The surface's place in the list, from 0.
            index: usize,
            /// The name found there (`(missing)` when the list is short).
            found: String,
            /// The name that belongs there.
            expected: &'static str,
        },
        /// The surfaces do not make an estimator (sizes, degrees, scaling).
        #[error("{path}: {source}")]
        Invalid {
            /// The file.
            path: PathBuf,
            /// What the estimator's check refused.
            source: CoupledError,
        },
        /// Valid numbers, but not a model of a GyroWheel (an absurd envelope, surface
        /// coefficients beyond any current).
        #[error("{path}: `{what}` = {value:e}: {reason}")]
        Implausible {
            /// The file.
            path: PathBuf,
            /// The field, as the file spells it.
            what: String,
            /// Its value.
            value: f64,
            /// Why it is refused.
            reason: &'static str,
        },
    }

    impl CoupledModel {
        /// Checks the file and compiles the estimator (boxed: it is large).
        pub fn compile(&self, path: &Path) -> Result<Box<CoupledEstimator>, CoupledLoadError> {
            // Build in place on the heap: the estimator is ~48 KB.
            let mut est = Box::<CoupledEstimator>::new_uninit();
            self.compile_into(path, &mut est)?;
            // SAFETY: `compile_into` returned Ok: the object is initialized.
            Ok(unsafe { est.assume_init() })
        }

        /// Checks the file and compiles the estimator into the caller's storage
        /// (see [`CoupledEstimator::init_in_place`]); on error nothing is written.
        pub fn compile_into<'a>(
            &self,
            path: &Path,
            slot: &'a mut MaybeUninit<CoupledEstimator>,
        ) -> Result<&'a mut CoupledEstimator, CoupledLoadError> {
            let p = || path.to_path_buf();
            if self.format_version != FORMAT_VERSION {
                return Err(CoupledLoadError::FormatVersion {
                    path: p(),
                    found: self.format_version,
                });
            }
            if self.kind != KIND_COUPLED {
                return Err(CoupledLoadError::Kind {
                    path: p(),
                    found: self.kind.clone(),
                });
            }
            let implausible = |(what, value, reason): (String, f64, &'static str)| {
                CoupledLoadError::Implausible {
                    path: p(),
                    what,
                    value,
                    reason,
                }
            };
            crate::load::plausible_envelope(&self.envelope).map_err(implausible)?;
            // the scaling as the file spells it (the estimator's own check says `scaling`)
            for (what, v, positive) in [
                ("tilt_max", self.tilt_max, true),
                ("spin_mid", self.spin_mid, false),
                ("spin_half", self.spin_half, true),
                ("kappa", self.kappa, false),
            ] {
                if !v.is_finite() || (positive && v <= 0.0) {
                    return Err(implausible((
                        what.to_string(),
                        v,
                        if positive {
                            "must be a finite positive number"
                        } else {
                            "must be a finite number"
                        },
                    )));
                }
            }
            for s in &self.surfaces {
                if let Some(c) = s.coef.iter().find(|c| !c.is_finite() || c.abs() > 1e6) {
                    return Err(implausible((
                        format!("surface `{}`: coefficient", s.name),
                        *c,
                        "a surface coefficient beyond 1e6 (or not finite): not a calibration of this model",
                    )));
                }
            }
            for (index, expected) in COEF_NAMES.iter().enumerate() {
                let found = self
                    .surfaces
                    .get(index)
                    .map(|s| s.name.clone())
                    .unwrap_or_else(|| "(missing)".into());
                if found != *expected {
                    return Err(CoupledLoadError::Surface {
                        path: p(),
                        index,
                        found,
                        expected,
                    });
                }
            }
            if self.surfaces.len() != N_COEF {
                return Err(CoupledLoadError::Surface {
                    path: p(),
                    index: N_COEF,
                    found: self.surfaces[N_COEF].name.clone(),
                    expected: "(none: 12 surfaces)",
                });
            }
            let e = self.envelope;
            let limits = EnvelopeLimits {
                tilt_max: e.tilt_max,
                spin_min: e.spin_min,
                spin_max: e.spin_max,
                lambda_min: e.lambda_min,
                lambda_max: e.lambda_max,
            };
            let surfaces: [&[f64]; N_COEF] =
                core::array::from_fn(|k| self.surfaces[k].coef.as_slice());
            let basis = ChebBasis {
                deg_xy: self.deg_xy,
                deg_z: self.deg_z,
            };
            let scaling = Scaling {
                tilt_max: self.tilt_max,
                spin_mid: self.spin_mid,
                spin_half: self.spin_half,
                kappa: self.kappa,
            };
            CoupledEstimator::init_in_place(slot, basis, scaling, surfaces, limits)
                .map_err(|source| CoupledLoadError::Invalid { path: p(), source })
        }

        /// Checks the file and compiles the estimator with its extension terms (the
        /// ω_cz and ω̇_c surfaces, when the file has them).
        pub fn compile_extended(
            &self,
            path: &Path,
        ) -> Result<Box<ExtendedCoupled>, CoupledLoadError> {
            // built in place on the heap: the estimator is ~97 KB
            let mut est = Box::<ExtendedCoupled>::new_uninit();
            self.compile_extended_into(path, &mut est)?;
            // SAFETY: `compile_extended_into` returned Ok: the object is initialized.
            Ok(unsafe { est.assume_init() })
        }

        /// As [`CoupledModel::compile_extended`], into the caller's storage (see
        /// [`CoupledEstimator::init_in_place`]).
        pub fn compile_extended_into<'a>(
            &self,
            path: &Path,
            slot: &'a mut MaybeUninit<ExtendedCoupled>,
        ) -> Result<&'a mut ExtendedCoupled, CoupledLoadError> {
            self.compile_into(path, ExtendedCoupled::base_slot(slot))?;
            let check = |list: &[Surface], names: &'static [&'static str]| {
                if list.is_empty() {
                    return Ok(());
                }
                for (index, expected) in names.iter().enumerate() {
                    let found = list
                        .get(index)
                        .map(|s| s.name.clone())
                        .unwrap_or_else(|| "(missing)".into());
                    if found != *expected {
                        return Err(CoupledLoadError::Surface {
                            path: path.to_path_buf(),
                            index,
                            found,
                            expected,
                        });
                    }
                }
                if let Some(extra) = list.get(names.len()) {
                    return Err(CoupledLoadError::Surface {
                        path: path.to_path_buf(),
                        index: names.len(),
                        found: extra.name.clone(),
                        expected: "(none)",
                    });
                }
                for s in list {
                    if let Some(c) = s.coef.iter().find(|c| !c.is_finite() || c.abs() > 1e6) {
                        return Err(CoupledLoadError::Implausible {
                            path: path.to_path_buf(),
                            what: format!("surface `{}`: coefficient", s.name),
                            value: *c,
                            reason: "a surface coefficient beyond 1e6 (or not finite): not a calibration of this model",
                        });
                    }
                }
                Ok(())
            };
            let (zn, dn) = EXT_NAMES.split_at(N_ZCOEF);
            check(&self.omega_z_surfaces, zn)?;
            check(&self.rate_derivative_surfaces, dn)?;
            let z: Option<[&[f64]; N_ZCOEF]> = (!self.omega_z_surfaces.is_empty())
                .then(|| core::array::from_fn(|k| self.omega_z_surfaces[k].coef.as_slice()));
            let (dxy, dz) = self
                .rate_derivative_degrees
                .unwrap_or((self.deg_xy, self.deg_z));
            let d_basis = ChebBasis {
                deg_xy: dxy,
                deg_z: dz,
            };
            let d: Option<(ChebBasis, [&[f64]; N_DCOEF])> =
                (!self.rate_derivative_surfaces.is_empty()).then(|| {
                    (
                        d_basis,
                        core::array::from_fn(|k| self.rate_derivative_surfaces[k].coef.as_slice()),
                    )
                });
            for (what, v) in [
                ("omega_z_max", self.omega_z_max),
                ("omega_dot_max", self.omega_dot_max),
            ] {
                if let Some(v) = v {
                    if !(v.is_finite() && v > 0.0 && v <= 1e3) {
                        return Err(CoupledLoadError::Implausible {
                            path: path.to_path_buf(),
                            what: what.into(),
                            value: v,
                            reason: "the calibrated range of an aux input must be positive and at most 1e3",
                        });
                    }
                }
            }
            let limits = AuxLimits {
                omega_z_max: self.omega_z_max,
                omega_dot_max: self.omega_dot_max,
            };
            // SAFETY: `compile_into` initialized the base in `slot`.
            let est = unsafe { ExtendedCoupled::extend_in_place(slot, z, d) }
                .and_then(|e| {
                    e.set_aux_limits(limits)?;
                    Ok(e)
                })
                .map_err(|source| CoupledLoadError::Invalid {
                    path: path.to_path_buf(),
                    source,
                })?;
            Ok(est)
        }

        /// Loads and checks a coupled model file with its extension terms.
        pub fn load_extended(
            path: impl AsRef<Path>,
        ) -> Result<(CoupledModel, Box<ExtendedCoupled>), CoupledLoadError> {
            let path = path.as_ref();
            let m = Self::read(path)?;
            let est = m.compile_extended(path)?;
            Ok((m, est))
        }

        /// Reads and parses a coupled model file.
        fn read(path: &Path) -> Result<CoupledModel, CoupledLoadError> {
            let bytes = std::fs::read(path).map_err(|source| CoupledLoadError::Read {
                path: path.to_path_buf(),
                source,
            })?;
            let text = crate::text::decode(&bytes).map_err(|e| CoupledLoadError::Syntax {
                path: path.to_path_buf(),
                line: e.line,
                column: e.column,
                message: e.to_string(),
            })?;
            Self::parse(path, text)
        }

        /// Parses a coupled model file's text (a leading byte-order mark accepted; a
        /// syntax error at its line and column, in the file's terms).
        pub fn parse(path: &Path, text: &str) -> Result<CoupledModel, CoupledLoadError> {
            let text = crate::text::strip_bom(text);
            ron::from_str(text).map_err(|e| {
                let (line, column) = (e.span.start.line, e.span.start.col);
                CoupledLoadError::Syntax {
                    path: path.to_path_buf(),
                    line,
                    column,
                    message: crate::text::explain_syntax(text, line, column, &e.code.to_string()),
                }
            })
        }

        /// Loads and checks a coupled model file.
        pub fn load(
            path: impl AsRef<Path>,
        ) -> Result<(CoupledModel, Box<CoupledEstimator>), CoupledLoadError> {
            let path = path.as_ref();
            let m = Self::read(path)?;
            let est = m.compile(path)?;
            Ok((m, est))
        }

        /// Serializes to RON text.
        pub fn to_ron(&self) -> String {
            ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
                .expect("a coupled model serializes")
        }
    }
}
