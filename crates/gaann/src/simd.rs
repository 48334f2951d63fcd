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

/// Branch-free tansig (Eq. 27), `tanh(x) = 2/(1+e^{−2x}) − 1`, written so that the
/// compiler vectorizes it and without a division (a vector division costs as much as
/// the rest together): tanh|x| = (1 − e)·q with e = exp(−2|x|) and q = 1/(1 + e).
/// exp by Cody–Waite reduction (k = round(z/ln 2) by the 1.5·2⁵² trick, r = z − k ln 2,
/// |r| ≤ ln2/2), a degree-12 Taylor polynomial in r (truncation < 2e-16 relative) and
/// 2ᵏ put into the exponent bits; q by the minimax line 24/17 − 8/17·d on d ∈ [1, 2]
/// (error ≤ 1/17) and four Newton steps q ← q + q(1 − d q) (error 1/17^16 ≈ 2e-20
/// before rounding). |x| ≥ 20 gives ±1 exactly (as `f64::tanh`). Only correctly
/// rounded operations: the same bits on every CPU. Absolute error ≤ 3e-16 against
/// `f64::tanh` (tested); NaN propagates.
#[inline(always)]
pub fn tanh_fast(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    let z0 = -2.0 * x.abs();
    let z = if z0 < -40.0 { -40.0 } else { z0 };
    let t = z.mul_add(LOG2E, MAGIC);
    let kf = t - MAGIC;
    let r = kf.mul_add(-LN2_HI, z);
    let r = kf.mul_add(-LN2_LO, r);
    let mut p: f64 = 1.0 / 479_001_600.0;
    p = p.mul_add(r, 1.0 / 39_916_800.0);
    p = p.mul_add(r, 1.0 / 3_628_800.0);
    p = p.mul_add(r, 1.0 / 362_880.0);
    p = p.mul_add(r, 1.0 / 40_320.0);
    p = p.mul_add(r, 1.0 / 5_040.0);
    p = p.mul_add(r, 1.0 / 720.0);
    p = p.mul_add(r, 1.0 / 120.0);
    p = p.mul_add(r, 1.0 / 24.0);
    p = p.mul_add(r, 1.0 / 6.0);
    p = p.mul_add(r, 0.5);
    p = p.mul_add(r, 1.0);
    p = p.mul_add(r, 1.0);
    let k = (t.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let e = f64::from_bits((p.to_bits() as i64).wrapping_add(k << 52) as u64);
    let d = 1.0 + e;
    let mut q = d.mul_add(-8.0 / 17.0, 24.0 / 17.0);
    for _ in 0..4 {
        let eps = d.mul_add(-q, 1.0);
        q = q.mul_add(eps, q);
    }
    let th = ((1.0 - e) * q).copysign(x);
    if x.is_nan() {
        x
    } else {
        th
    }
}

multiversion! {
    /// `xs[k] ← tanh(xs[k])` with [`tanh_fast`], vectorized.
    pub fn tanh_slice(xs: &mut [f64]) {
        for v in xs.iter_mut() {
            *v = tanh_fast(*v);
        }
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
        let mut w = v.clone();
        tanh_slice(&mut w);
        for (a, b) in v.iter().zip(&w) {
            assert_eq!(tanh_fast(*a).to_bits(), b.to_bits());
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
