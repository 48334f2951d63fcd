//! Vectorizable kernels with run-time dispatch (AVX-512 / AVX2+FMA / portable).
//!
//! Every kernel is written once as plain scalar Rust over independent elements and
//! compiled several times with different target features. Only IEEE-754 correctly
//! rounded operations are used (`+ − × ÷`, `mul_add`, bit manipulation), and
//! reductions use a fixed 8-lane accumulator order, so all variants give **the same
//! bits**: a result does not depend on the CPU's vector width (without a hardware
//! FMA, `mul_add` falls back to a correctly rounded software fma, slower but equal).

/// Defines `pub(crate) fn $name(args) -> ret` that dispatches at run time to an
/// AVX-512, AVX2+FMA or portable compilation of the same body.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn inner($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn v4($($arg: $ty),*) $(-> $ret)? { inner($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn v3($($arg: $ty),*) $(-> $ret)? { inner($($arg),*) }
                match $crate::simd::level() {
                    // SAFETY: the CPU supports the features (checked by `level`).
                    4 => return unsafe { v4($($arg),*) },
                    3 => return unsafe { v3($($arg),*) },
                    _ => {}
                }
            }
            inner($($arg),*)
        }
    };
}
pub(crate) use multiversion;

/// 4: AVX-512F+DQ+VL with FMA, 3: AVX2+FMA, 0: portable.
#[inline]
pub(crate) fn level() -> u8 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::atomic::{AtomicU8, Ordering};
        static LEVEL: AtomicU8 = AtomicU8::new(255);
        let l = LEVEL.load(Ordering::Relaxed);
        if l != 255 {
            return l;
        }
        let l = if std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512dq")
            && std::is_x86_feature_detected!("avx512vl")
            && std::is_x86_feature_detected!("fma")
        {
            4
        } else if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            3
        } else {
            0
        };
        LEVEL.store(l, Ordering::Relaxed);
        l
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        0
    }
}

/// 2^(j/16), j = 0..15, correctly rounded.
const EXP2_16: [f64; 16] = [
    1.0,
    1.0442737824274138,
    1.0905077326652577,
    1.1387886347566916,
    1.189207115002721,
    1.241857812073484,
    1.2968395546510096,
    1.3542555469368927,
    std::f64::consts::SQRT_2,
    1.4768261459394993,
    1.5422108254079407,
    1.6104903319492543,
    1.681792830507429,
    1.7562521603732995,
    1.8340080864093424,
    1.9152065613971474,
];
const C_K: f64 = -32.0 * std::f64::consts::LOG2_E; // k = round(−2a·16/ln 2)
                                                   // fdlibm's ln2_hi (32 significant bits, so k·LN2_16_HI is exact) and ln2_lo, over 16.
const LN2_16_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000) / 16.0;
const LN2_16_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76) / 16.0;
const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
const P7: [f64; 8] = [
    1.0 / 5040.0 / 8.0,
    1.0 / 5040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
];

/// Branch-free tansig (Eq. 27), `tanh(x) = 2/(1+e^{−2x}) − 1`, without a division (a
/// vector division costs as much as the rest together): tanh|x| = 1 − 2e·q with
/// e = exp(−2a), a = min(|x|, 20), q = 1/(1 + e) (one rounding for 1 − 2eq).
///
/// * exp: k = round(−2a·16/ln 2) (the 1.5·2⁵² trick), r = −2a − k·ln2/16 (Cody–Waite,
///   |r| ≤ ln2/32), e = 2^(k>>4) · 2^((k&15)/16) · P(r) with a 16-entry table and the
///   degree-7 Taylor polynomial P (truncation < 2e-18), T·P(r) formed as
///   T + T·(P(r) − 1) with a single rounding;
/// * q: the minimax line 24/17 − 8/17·d on d ∈ [1, 2] (error ≤ 1/17) and four Newton
///   steps q ← q + q(1 − d q) (1/17¹⁶ ≈ 2e-20 before rounding).
///
/// |x| ≥ 20 gives ±1 exactly (as `f64::tanh`); NaN propagates; −0 stays −0. Only
/// correctly rounded operations in a fixed order: the scalar code here and the
/// AVX-512 kernel of [`tanh_slice`] give the same bits (tested). Absolute error
/// ≤ 3e-16 against `f64::tanh` (tested).
#[inline(always)]
pub fn tanh_fast(x: f64) -> f64 {
    let ax = x.abs();
    let a = if ax < 20.0 { ax } else { 20.0 };
    let t = a.mul_add(C_K, MAGIC);
    let kf = t - MAGIC;
    let z = -2.0 * a;
    let r = kf.mul_add(-LN2_16_HI, z);
    let r = kf.mul_add(-LN2_16_LO, r);
    let mut p = P7[0] * 8.0;
    for c in &P7[1..] {
        p = p.mul_add(r, *c);
    }
    // p ≈ (e^r − 1)/r; T·e^r = T + T·(r p) with one rounding at the end.
    let pm1 = p * r;
    let tb = t.to_bits() as i64;
    let tab = EXP2_16[(tb & 15) as usize];
    let k = tb.wrapping_sub(MAGIC.to_bits() as i64);
    let em = tab.mul_add(pm1, tab);
    let e = f64::from_bits((em.to_bits() as i64).wrapping_add((k >> 4) << 52) as u64);
    let d = 1.0 + e;
    let mut q = d.mul_add(-8.0 / 17.0, 24.0 / 17.0);
    for _ in 0..4 {
        let eps = d.mul_add(-q, 1.0);
        q = q.mul_add(eps, q);
    }
    let th = (-2.0 * e).mul_add(q, 1.0).copysign(x);
    if x.is_nan() {
        x
    } else {
        th
    }
}

/// `xs[k] ← tanh(xs[k])` with [`tanh_fast`]: an explicit AVX-512 kernel (8 lanes, the
/// table by a two-register permute) when the CPU has it, the scalar code otherwise.
pub fn tanh_slice(xs: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if level() == 4 {
        // SAFETY: AVX-512F/DQ present (checked by `level`).
        unsafe { tanh_slice_avx512(xs) };
        return;
    }
    tanh_slice_portable(xs);
}

multiversion! {
    fn tanh_slice_portable(xs: &mut [f64]) {
        for v in xs.iter_mut() {
            *v = tanh_fast(*v);
        }
    }
}

/// `y[s] ← y[s] + w·tanh(h[s])` (fused tanh and output-layer axpy, the GA's hot loop).
pub fn tanh_axpy(w: f64, h: &[f64], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if level() == 4 {
        // SAFETY: AVX-512F/DQ present (checked by `level`).
        unsafe { tanh_axpy_avx512(w, h, y) };
        return;
    }
    tanh_axpy_portable(w, h, y);
}

multiversion! {
    fn tanh_axpy_portable(w: f64, h: &[f64], y: &mut [f64]) {
        for (a, &b) in y.iter_mut().zip(h) {
            *a = w.mul_add(tanh_fast(b), *a);
        }
    }
}

/// Eight lanes of [`tanh_fast`], operation for operation.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
#[inline]
unsafe fn tanh8(x: std::arch::x86_64::__m512d) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    let sign = _mm512_set1_pd(-0.0);
    let c20 = _mm512_set1_pd(20.0);
    let one = _mm512_set1_pd(1.0);
    let m2 = _mm512_set1_pd(-2.0);
    let magic = _mm512_set1_pd(MAGIC);
    let ax = _mm512_andnot_pd(sign, x);
    // a = ax < 20 ? ax : 20 (vminpd returns its second operand on NaN, as the scalar code).
    let a = _mm512_min_pd(ax, c20);
    let t = _mm512_fmadd_pd(a, _mm512_set1_pd(C_K), magic);
    let kf = _mm512_sub_pd(t, magic);
    let z = _mm512_mul_pd(m2, a);
    let r = _mm512_fmadd_pd(kf, _mm512_set1_pd(-LN2_16_HI), z);
    let r = _mm512_fmadd_pd(kf, _mm512_set1_pd(-LN2_16_LO), r);
    let mut p = _mm512_set1_pd(P7[0] * 8.0);
    for c in &P7[1..] {
        p = _mm512_fmadd_pd(p, r, _mm512_set1_pd(*c));
    }
    let pm1 = _mm512_mul_pd(p, r);
    let tb = _mm512_castpd_si512(t);
    let tlo = _mm512_loadu_pd(EXP2_16.as_ptr());
    let thi = _mm512_loadu_pd(EXP2_16.as_ptr().add(8));
    let tab = _mm512_permutex2var_pd(tlo, tb, thi);
    let em = _mm512_fmadd_pd(tab, pm1, tab);
    // em · 2^floor(k/16), exact (em ∈ [1/2, 2], k/16 ≥ −58): the scalar code's exponent add.
    let e = _mm512_scalef_pd(em, _mm512_mul_pd(kf, _mm512_set1_pd(1.0 / 16.0)));
    let d = _mm512_add_pd(one, e);
    let mut q = _mm512_fmadd_pd(d, _mm512_set1_pd(-8.0 / 17.0), _mm512_set1_pd(24.0 / 17.0));
    for _ in 0..4 {
        let eps = _mm512_fnmadd_pd(d, q, one);
        q = _mm512_fmadd_pd(q, eps, q);
    }
    let th = _mm512_fmadd_pd(_mm512_mul_pd(m2, e), q, one);
    // copysign(th, x): magnitude bits of th, sign bit of x; NaN passes through.
    let th = _mm512_castsi512_pd(_mm512_ternarylogic_epi64::<0xCA>(
        _mm512_castpd_si512(sign),
        _mm512_castpd_si512(x),
        _mm512_castpd_si512(th),
    ));
    let nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(x, x);
    _mm512_mask_mov_pd(th, nan, x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn tanh_slice_avx512(xs: &mut [f64]) {
    use std::arch::x86_64::*;
    let n8 = xs.len() / 8 * 8;
    let ptr = xs.as_mut_ptr();
    let mut i = 0;
    while i < n8 {
        _mm512_storeu_pd(ptr.add(i), tanh8(_mm512_loadu_pd(ptr.add(i))));
        i += 8;
    }
    for v in &mut xs[n8..] {
        *v = tanh_fast(*v);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn tanh_axpy_avx512(w: f64, h: &[f64], y: &mut [f64]) {
    use std::arch::x86_64::*;
    let n = h.len().min(y.len());
    let n8 = n / 8 * 8;
    let (hp, yp) = (h.as_ptr(), y.as_mut_ptr());
    let wv = _mm512_set1_pd(w);
    let mut i = 0;
    while i < n8 {
        let th = tanh8(_mm512_loadu_pd(hp.add(i)));
        _mm512_storeu_pd(
            yp.add(i),
            _mm512_fmadd_pd(wv, th, _mm512_loadu_pd(yp.add(i))),
        );
        i += 8;
    }
    for k in n8..n {
        y[k] = w.mul_add(tanh_fast(h[k]), y[k]);
    }
}

/// Σ (t − y)² with a fixed 8-lane order.
#[inline(always)]
pub(crate) fn sse8(t: &[f64], y: &[f64]) -> f64 {
    let n = t.len().min(y.len());
    let (t, y) = (&t[..n], &y[..n]);
    let mut acc = [0.0f64; 8];
    let mut tc = t.chunks_exact(8);
    let mut yc = y.chunks_exact(8);
    for (a, b) in (&mut tc).zip(&mut yc) {
        for l in 0..8 {
            let e = a[l] - b[l];
            acc[l] = e.mul_add(e, acc[l]);
        }
    }
    for (l, (a, b)) in tc.remainder().iter().zip(yc.remainder()).enumerate() {
        let e = a - b;
        acc[l] = e.mul_add(e, acc[l]);
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

/// Σ a·b with a fixed 8-lane order.
#[inline(always)]
pub(crate) fn dot8(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let mut ac = a.chunks_exact(8);
    let mut bc = b.chunks_exact(8);
    for (x, y) in (&mut ac).zip(&mut bc) {
        for l in 0..8 {
            acc[l] = x[l].mul_add(y[l], acc[l]);
        }
    }
    for (l, (x, y)) in ac.remainder().iter().zip(bc.remainder()).enumerate() {
        acc[l] = x.mul_add(*y, acc[l]);
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

multiversion! {
    /// Σ a·b, vectorized.
    pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
        dot8(a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_fast_matches_std_to_a_few_ulp_of_one() {
        let mut worst: f64 = 0.0;
        let mut x = -25.0;
        while x < 25.0 {
            let d = (tanh_fast(x) - x.tanh()).abs();
            worst = worst.max(d);
            x += 0.000_731;
        }
        for &x in &[
            0.0, -0.0, 1e-300, -1e-12, 1e-8, 0.3465, 19.99, 20.0, 40.0, 1e300, -1e300,
        ] {
            worst = worst.max((tanh_fast(x) - f64::tanh(x)).abs());
        }
        assert!(worst <= 3e-16, "max abs error {worst:e}");
        assert!(tanh_fast(f64::NAN).is_nan());
        assert_eq!(tanh_fast(f64::INFINITY), 1.0);
        assert_eq!(tanh_fast(f64::NEG_INFINITY), -1.0);
        assert_eq!(tanh_fast(0.0), 0.0);
    }

    #[test]
    fn slice_variants_agree_bit_for_bit_with_scalar() {
        let v: Vec<f64> = (0..1001).map(|k| (k as f64 - 500.0) * 0.0371).collect();
        let mut v = v;
        v.extend_from_slice(&[
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            20.0,
            -19.999,
            1e-300,
            5e-324,
            1e300,
            0.3465,
        ]);
        let mut w = v.clone();
        tanh_slice(&mut w);
        for (a, b) in v.iter().zip(&w) {
            assert_eq!(tanh_fast(*a).to_bits(), b.to_bits(), "x = {a:e}");
        }
        let mut y1: Vec<f64> = (0..v.len()).map(|k| k as f64 * 0.01).collect();
        let mut y2 = y1.clone();
        tanh_axpy(-0.37, &v, &mut y1);
        tanh_axpy_portable(-0.37, &v, &mut y2);
        for (a, b) in y1.iter().zip(&y2) {
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        }
        let mut u = v.clone();
        tanh_slice_portable(&mut u);
        for (a, b) in u.iter().zip(&w) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(dot(&v, &w).to_bits(), dot8(&v, &w).to_bits());
    }
}

/// A zero-initialized `f64` buffer whose data starts on a 64-byte boundary (so that
/// 512-bit loads of columns with a leading dimension that is a multiple of 8 never
/// split cache lines). Derefs to a slice of exactly `len` values.
#[derive(Clone, Debug, Default)]
pub struct AlignedBuf {
    raw: Vec<f64>,
    off: usize,
    len: usize,
}

impl AlignedBuf {
    /// `len` zeros, the first on a 64-byte boundary.
    pub fn zeros(len: usize) -> Self {
        let raw = vec![0.0f64; len + 8];
        let addr = raw.as_ptr() as usize;
        let off = ((64 - addr % 64) % 64) / 8;
        AlignedBuf { raw, off, len }
    }
}

impl std::ops::Deref for AlignedBuf {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.raw[self.off..self.off + self.len]
    }
}

impl std::ops::DerefMut for AlignedBuf {
    fn deref_mut(&mut self) -> &mut [f64] {
        &mut self.raw[self.off..self.off + self.len]
    }
}
