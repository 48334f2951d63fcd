//! The hidden-layer activation `tansig` of Eq. (27), `tansig(x) = 2/(1 + e^(−2x)) − 1`,
//! which is `tanh(x)`.
//!
//! [`tanh`] is a branch-free, allocation-free `f64` tanh written so that the compiler
//! can vectorize it (no table look-ups, no data-dependent branches, only `+ − × ÷`,
//! comparisons and bit operations, all of which are correctly rounded or exact in
//! IEEE 754, so a SIMD lane and a scalar call give the same bits).
//!
//! Method, with `z = min(|x|, 20)` (tanh rounds to 1 above 19.1 and the formula below
//! gives exactly 1.0 at 20, so the clamp replaces a final select; NaN stays NaN):
//!
//! 1. `u = expm1(2z)/2` by Cody–Waite reduction `2z = k·ln2 + 2r`, `|2r| ≤ ln2/2`,
//!    `k = round(2z/ln2)` (the 1.5·2⁵² trick; in the fused variant the constant also
//!    carries the exponent bias, so 2^k is one shift of the sum's bits), and
//!    `expm1(s) = s + s²·(1/2 + s·g(s))` at `s = 2r`, where `g` is the
//!    Chebyshev-economized Taylor series of `(eˢ − 1 − s − s²/2)/s³` on `[−0.35, 0.35]`
//!    (degree 9, truncation error 9e−18 on `g`), evaluated by Estrin's scheme
//!    (dependency depth 7 instead of Horner's 11, for the latency of a single estimate)
//!    with the coefficients pre-scaled so that it runs on `r` and returns
//!    `expm1(2r)/2 = r + r²·Ĥ(r)` (exact powers of two: the values are those of the
//!    unscaled form, halved); then `u = 2^k·expm1(2r)/2 + (2^k − 1)/2`, an exact
//!    scaling and an exactly halved integer.
//! 2. `tanh(z) = e/(e + 2) = u/(u + 1)` with `e = 2u` (every value is the old `e/(e+2)`
//!    form's, halved exactly, so the bits are the same). The relative sensitivity of
//!    this quotient to an error in `e` is `2/(e + 2) ≤ 1`, so the error of `expm1` is
//!    never amplified; near 0 the formula keeps full relative precision (no `1 − …`
//!    cancellation).
//! 3. The sign of `x` is copied onto the result (so `tanh(−0) = −0`).
//!
//! Three operations shorter than the first form (`e/(e + 2)`, `2r` formed in the
//! polynomial, the bias added to 2^k, a select of 1 after the quotient), with the same
//! bits in both arithmetic variants: test `tanh_bits_equal_the_first_form`.
//!
//! Accuracy (test `tanh_ulp_sweep`, against `libm::tanh`, itself within 1 ulp of the
//! exact value; example `tanh_accuracy`): over 3.2·10⁷ points (a dense sweep of
//! `[−25, 25]` and logarithmically spaced magnitudes from `1e−300` to `1e300`, both
//! signs) 98.50 % identical to libm, 1.35 % at 1 ulp, 0.15 % at 2 ulp, 0.0007 % at 3
//! ulp, a few points at 4 ulp near |x| = 0.2525 (fused; unfused at most 3 ulp); the
//! test also covers every reduction boundary and the extremes. The worst cases are at
//! |x| < 0.3, where the two roundings of `u/(u + 1)` add to that of `expm1`.
//!
//! [`libm_tanh`] is the reference (`libm::tanh`, the fdlibm/musl algorithm), used as
//! the baseline in the benches and in the reference implementation of the tests.

/// Coefficients of `g(r) ≈ (e^r − 1 − r − r²/2)/r³`, `|r| ≤ 0.35`, lowest first.
const G: [f64; 10] = [
    0.16666666666666669,
    0.04166666666666667,
    0.008333333333329796,
    0.0013888888888883332,
    0.0001984126986436628,
    2.4801587326991185e-05,
    2.755726644059349e-06,
    2.7557271830298764e-07,
    2.5101336573140253e-08,
    2.091543404701214e-09,
];

/// `Ĥ_n = 2·2ⁿ·H_n` with `H_0 = 1/2`, `H_{n+1} = G_n`: `Ĥ(r) = 2 h(2r)`, exact scalings.
const H: [f64; 11] = [
    1.0,
    G[0] * 4.0,
    G[1] * 8.0,
    G[2] * 16.0,
    G[3] * 32.0,
    G[4] * 64.0,
    G[5] * 128.0,
    G[6] * 256.0,
    G[7] * 512.0,
    G[8] * 1024.0,
    G[9] * 2048.0,
];

/// ln 2 split so that `k·LN2_HI` is exact for |k| < 2^20 (fdlibm's constants).
const LN2_HI: f64 = 0.693_147_180_369_123_8; // 0x1.62e42fee00000p-1
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
const INV_LN2: f64 = core::f64::consts::LOG2_E;
/// 1.5·2^52: adding it rounds a small float to an integer (ties to even) and leaves
/// the integer in the low bits of the sum's mantissa.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
/// 1.5·2^52 + 1023, for the fused arithmetic: the same rounding (ties cannot occur:
/// the exact product z·2/ln2 of a double z < 2^50 is never a half-integer) and the
/// low bits of the sum are k + 1023, the exponent field of 2^k. (The unfused product
/// is rounded first and can be a half-integer; ties to even would then pick the other
/// k than with an even constant, so that variant keeps [`ROUND_MAGIC`].)
const ROUND_MAGIC_BIASED: f64 = 6_755_399_441_056_767.0;
/// Above this magnitude tanh(x) rounds to ±1 (tanh(19.1) = 1 − 5.4e−17).
const CLAMP: f64 = 20.0;

/// True when this build's arithmetic uses fused multiply-adds (feature `fma`, on with
/// `std`): see [`madd`].
pub const FUSED: bool = cfg!(feature = "fma");

/// `a·b + c`: with `fused`, one correctly rounded fused multiply-add (hardware FMA
/// where the code is compiled with it, a correctly rounded software `fma` otherwise:
/// the same bits either way); without, a product then a sum, each rounded.
#[inline(always)]
pub fn madd(fused: bool, a: f64, b: f64, c: f64) -> f64 {
    if fused {
        fma(a, b, c)
    } else {
        a * b + c
    }
}

#[inline(always)]
fn fma(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        a.mul_add(b, c)
    }
    #[cfg(all(not(feature = "std"), target_arch = "x86_64", target_feature = "fma"))]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_fmadd_sd, _mm_set_sd};
        // SAFETY: the build enables the `fma` target feature.
        #[allow(unused_unsafe)]
        unsafe {
            _mm_cvtsd_f64(_mm_fmadd_sd(_mm_set_sd(a), _mm_set_sd(b), _mm_set_sd(c)))
        }
    }
    #[cfg(all(
        not(feature = "std"),
        not(all(target_arch = "x86_64", target_feature = "fma"))
    ))]
    {
        libm::fma(a, b, c)
    }
}

/// `tanh(x)` (the paper's `tansig`, Eq. 27): branch-free, vectorizable, within 4 ulp
/// of `libm::tanh` over the whole range. Uses this build's arithmetic ([`FUSED`]).
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    tanh_with(FUSED, x)
}

/// [`tanh`] with the arithmetic chosen explicitly (`fused`: FMA, see [`madd`]). Both
/// variants meet the same accuracy; they may differ in the last bit.
#[inline(always)]
pub fn tanh_with(fused: bool, x: f64) -> f64 {
    tanh_with_quotient(fused, x, |u, d| u / d)
}

/// [`tanh_with`] with the final quotient `u/d` (`d = u + 1 ∈ [1, 2^57]`) computed by
/// `quot`: the division for the crate's tanh; the example `tanh_division_free` passes
/// division-free forms to compare them.
#[doc(hidden)]
#[inline(always)]
pub fn tanh_with_quotient(fused: bool, x: f64, quot: impl Fn(f64, f64) -> f64) -> f64 {
    let f = fused;
    let sign = x.to_bits() & 0x8000_0000_0000_0000;
    let z = f64::from_bits(x.to_bits() & 0x7fff_ffff_ffff_ffff);
    // |x| > 20: tanh rounds to 1, and tanh(20) as computed below is exactly 1.0, so
    // clamping z gives the same bits as selecting 1 at the end (one `min`, not a
    // compare and a blend). NaN fails the comparison and stays NaN.
    let z = if z > CLAMP { CLAMP } else { z };
    // k = round(2z / ln2); r = (2z − k ln2)/2, so 2r is the usual reduced argument.
    // (Working with r = half the reduced argument keeps the doubling off the critical
    // path; every scaling by 2 is exact, so the values are those of 2z − k ln2.)
    let magic = if f { ROUND_MAGIC_BIASED } else { ROUND_MAGIC };
    let kt = madd(f, z, 2.0 * INV_LN2, magic);
    let k = kt - magic;
    let r = madd(f, -k, 0.5 * LN2_LO, madd(f, -k, 0.5 * LN2_HI, z));
    // expm1(2r) = 2r + (2r)²·h(2r), h(s) = 1/2 + s·g(s); with Ĥ(r) = 2 h(2r):
    // expm1(2r)/2 = r + r²·Ĥ(r). Estrin's scheme (depth 7, not 11).
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let a0 = madd(f, H[1], r, H[0]);
    let a1 = madd(f, H[3], r, H[2]);
    let a2 = madd(f, H[5], r, H[4]);
    let a3 = madd(f, H[7], r, H[6]);
    let a4 = madd(f, H[9], r, H[8]);
    let b0 = madd(f, a1, r2, a0);
    let b1 = madd(f, a3, r2, a2);
    let b2 = madd(f, H[10], r2, a4);
    let h = madd(f, b2, r8, madd(f, b1, r4, b0));
    let p = madd(f, r2, h, r);
    // 2^k from the integer in the low mantissa bits of kt: 0 ≤ k ≤ 58 here, so the
    // shift keeps exactly the bits of k + 1023 (fused: the magic holds the bias) or of
    // k (the bias is added); the magic's upper bits fall off.
    let bias = if f { 0 } else { 1023 << 52 };
    let two_k = f64::from_bits((kt.to_bits() << 52).wrapping_add(bias));
    // u = expm1(2z)/2 = 2^k·expm1(2r)/2 + (2^k − 1)/2 (an exact scaling and an exactly
    // halved integer); tanh z = e/(e + 2) = u/(u + 1). (Computing u + 1 from p in
    // parallel would round it independently of u and lose the attenuation.)
    let u = madd(f, two_k, p, madd(f, two_k, 0.5, -0.5));
    let t = quot(u, u + 1.0);
    f64::from_bits(t.to_bits() | sign)
}

/// The reference tanh, `libm::tanh` (fdlibm/musl): the baseline of the benches.
#[inline]
pub fn libm_tanh(x: f64) -> f64 {
    libm::tanh(x)
}

/// A choice of tanh for the networks' hidden layer (Eq. 27).
///
/// [`FastTanh`] is the default; [`LibmTanh`] exists so that benches and tests can
/// run the same compiled networks with the reference tanh.
pub trait Tansig {
    /// Arithmetic of the layer sums around it (see [`madd`]).
    const FUSED: bool;
    /// tansig(x) = tanh(x) (Eq. 27).
    fn tansig(x: f64) -> f64;
}

/// The crate's vectorizable [`tanh`].
#[derive(Debug, Clone, Copy, Default)]
pub struct FastTanh;

/// `libm::tanh`, the reference.
#[derive(Debug, Clone, Copy, Default)]
pub struct LibmTanh;

impl Tansig for FastTanh {
    const FUSED: bool = FUSED;
    #[inline(always)]
    fn tansig(x: f64) -> f64 {
        tanh(x)
    }
}

impl Tansig for LibmTanh {
    const FUSED: bool = FUSED;
    #[inline(always)]
    fn tansig(x: f64) -> f64 {
        libm::tanh(x)
    }
}

/// The crate's tanh with an explicit arithmetic: `FastTanhOf<true>` fused,
/// `FastTanhOf<false>` unfused (for tests of the variant a build does not use).
#[doc(hidden)]
#[derive(Debug, Clone, Copy, Default)]
pub struct FastTanhOf<const F: bool>;

impl<const F: bool> Tansig for FastTanhOf<F> {
    const FUSED: bool = F;
    #[inline(always)]
    fn tansig(x: f64) -> f64 {
        tanh_with(F, x)
    }
}

/// Distance in units in the last place between two finite `f64`s of any sign
/// (0 when equal, including `0 == −0`). Used by the accuracy tests.
pub fn ulp_distance(a: f64, b: f64) -> u64 {
    fn key(x: f64) -> i64 {
        let b = x.to_bits() as i64;
        if b < 0 {
            i64::MIN - b
        } else {
            b
        }
    }
    let (ka, kb) = (key(a), key(b));
    ka.abs_diff(kb)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(x: f64, max: &mut (u64, f64)) {
        check_with(true, x, max);
        check_with(false, x, max);
    }

    fn check_with(fused: bool, x: f64, max: &mut (u64, f64)) {
        let got = tanh_with(fused, x);
        let want = libm::tanh(x);
        let d = ulp_distance(got, want);
        assert!(
            d <= 4,
            "fused={fused}: tanh({x:e}) = {got:e}, libm {want:e}: {d} ulp"
        );
        if d > max.0 {
            *max = (d, x);
        }
    }

    #[test]
    fn tanh_ulp_sweep() {
        let mut max = (0u64, 0.0);
        // dense sweep of [-25, 25]
        let n = 2_000_000;
        for i in 0..=n {
            let x = -25.0 + 50.0 * (i as f64) / (n as f64);
            check(x, &mut max);
        }
        // log-spaced magnitudes 1e-300 .. 1e300, both signs
        let mut x = 1e-300f64;
        while x < 1e300 {
            check(x, &mut max);
            check(-x, &mut max);
            x *= 1.001;
        }
        // around the reduction boundaries k·ln2/2 and the clamp
        for k in 0..60 {
            let c = (k as f64 + 0.5) * core::f64::consts::LN_2 / 2.0;
            let mut y = c;
            for _ in 0..50 {
                check(y, &mut max);
                y = f64::from_bits(y.to_bits() + 1);
            }
        }
        for x in [
            0.0,
            f64::MIN_POSITIVE,
            5e-324,
            1e-8,
            0.5,
            0.625,
            1.0,
            19.0,
            19.1,
            20.0,
            20.000001,
            22.0,
            700.0,
            f64::MAX,
        ] {
            check(x, &mut max);
            check(-x, &mut max);
        }
        eprintln!("tanh max error vs libm: {} ulp at x = {:e}", max.0, max.1);
    }

    /// The first form of [`tanh_with`] (select after the quotient, `e/(e + 2)`, the
    /// bias added to 2^k, `r + r` in the polynomial), kept to check that the shorter
    /// form gives the same bits.
    fn tanh_first_form(f: bool, x: f64) -> f64 {
        const H4: [f64; 11] = [
            2.0,
            G[0] * 8.0,
            G[1] * 16.0,
            G[2] * 32.0,
            G[3] * 64.0,
            G[4] * 128.0,
            G[5] * 256.0,
            G[6] * 512.0,
            G[7] * 1024.0,
            G[8] * 2048.0,
            G[9] * 4096.0,
        ];
        let sign = x.to_bits() & 0x8000_0000_0000_0000;
        let z = f64::from_bits(x.to_bits() & 0x7fff_ffff_ffff_ffff);
        let kt = madd(f, z, 2.0 * INV_LN2, ROUND_MAGIC);
        let k = kt - ROUND_MAGIC;
        let r = madd(f, -k, 0.5 * LN2_LO, madd(f, -k, 0.5 * LN2_HI, z));
        let (r2, h) = (r * r, H4);
        let (r4, r8) = (r2 * r2, r2 * r2 * (r2 * r2));
        let b0 = madd(f, madd(f, h[3], r, h[2]), r2, madd(f, h[1], r, h[0]));
        let b1 = madd(f, madd(f, h[7], r, h[6]), r2, madd(f, h[5], r, h[4]));
        let b2 = madd(f, h[10], r2, madd(f, h[9], r, h[8]));
        let hh = madd(f, b2, r8, madd(f, b1, r4, b0));
        let p = madd(f, r2, hh, r + r);
        let two_k = f64::from_bits((kt.to_bits() << 52).wrapping_add(1023 << 52));
        let e = madd(f, two_k, p, two_k - 1.0);
        let t = e / (e + 2.0);
        let t = if z > CLAMP { 1.0 } else { t };
        f64::from_bits(t.to_bits() | sign)
    }

    #[test]
    fn tanh_bits_equal_the_first_form() {
        let mut xs: Vec<f64> = (0..=2_000_000)
            .map(|i| -25.0 + 50.0 * (i as f64) / 2e6)
            .collect();
        let mut x = 1e-300f64;
        while x < 1e300 {
            xs.extend([x, -x]);
            x *= 1.001;
        }
        for k in 0..60 {
            let c = (k as f64 + 0.5) * core::f64::consts::LN_2 / 2.0;
            xs.extend((0..50).map(|i| f64::from_bits(c.to_bits() + i)));
        }
        xs.extend([
            0.0,
            -0.0,
            5e-324,
            f64::MIN_POSITIVE,
            20.0,
            20.000001,
            f64::MAX,
        ]);
        xs.extend([f64::INFINITY, f64::NEG_INFINITY, f64::NAN]);
        for f in [true, false] {
            let differ = xs
                .iter()
                .filter(|&&x| tanh_with(f, x).to_bits() != tanh_first_form(f, x).to_bits())
                .count();
            assert_eq!(
                differ,
                0,
                "fused={f}: {differ} of {} points differ",
                xs.len()
            );
        }
    }

    #[test]
    fn tanh_special_values() {
        for f in [true, false] {
            special(|x| tanh_with(f, x));
        }
    }

    fn special(tanh: impl Fn(f64) -> f64) {
        assert_eq!(tanh(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(tanh(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
        assert!(tanh(f64::NAN).is_nan());
        assert_eq!(tanh(5e-324), 5e-324);
        // odd symmetry holds bit-for-bit
        for i in 0..1000 {
            let x = i as f64 * 0.0371;
            assert_eq!(tanh(-x), -tanh(x));
        }
    }

    #[test]
    fn ulp_distance_counts() {
        assert_eq!(ulp_distance(1.0, 1.0), 0);
        assert_eq!(ulp_distance(0.0, -0.0), 0);
        assert_eq!(ulp_distance(1.0, f64::from_bits(1.0f64.to_bits() + 3)), 3);
        assert_eq!(ulp_distance(5e-324, -5e-324), 2);
    }
}
