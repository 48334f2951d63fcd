//! The overlapping Allan deviation of a rate series, as gyro datasheets give it
//! (IEEE Std 952-1997, Annex C; IEEE Std 1554-2005; the estimator and its confidence
//! as in NIST SP 1065, Riley 2008). docs/allan.md has the derivations.
//!
//! Input: a uniformly sampled rate Ω_k (rad/s), k = 0 … n−1, sample period τ0. The
//! angle θ_j = τ0 Σ_{k<j} Ω_k (j = 0 … n, N = n + 1 points) gives, for the cluster time
//! τ = m τ0,
//!
//! ```text
//! σ²(τ) = 1 / (2 τ² (N − 2m)) · Σ_{j=0}^{N−2m−1} (θ_{j+2m} − 2 θ_{j+m} + θ_j)²,
//! ```
//!
//! the overlapping estimator: every start j, not only multiples of m. Its equivalent
//! degrees of freedom (EDF) depend on the dominant noise type at τ (Howe, Allan and
//! Barnes 1981, the formulas of NIST SP 1065 Table 5, [`NoiseType::edf`]); the
//! confidence interval of σ² is the chi-square one, σ² · edf / χ²_{1−a/2}(edf) ≤ σ²_true ≤
//! σ² · edf / χ²_{a/2}(edf) (SP 1065 Eq. 45).
//!
//! The noise terms (IEEE 952 Annex C): angle random walk N, σ = N/√τ (slope −1/2, read
//! at τ = 1 s); bias instability B, the flat minimum σ = B √(2 ln 2/π) = 0.664 B; rate
//! random walk K, σ = K √(τ/3) (slope +1/2, read at τ = 3 s). [`read_terms`].
//!
//! SI units and radians throughout; f64.
//!
//! `no_std` with `alloc`: the default `std` feature only makes the floating-point
//! functions the platform's (without it they come from `libm`, whose last bit can
//! differ) and the error type a `std::error::Error`.
//!
//! ```
//! use gyrowheel_allan::{overlapping, AllanSettings};
//! // White rate noise of 1 rad/s per sample at τ0 = 1 s (a fixed pseudo-random series).
//! let mut s = 12345u64;
//! let rate: Vec<f64> = (0..4096)
//!     .map(|_| {
//!         s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
//!         ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt()
//!     })
//!     .collect();
//! let adev = overlapping(&rate, 1.0, &AllanSettings::default()).unwrap();
//! // σ(1 s) is the standard deviation of one sample.
//! assert!((adev.points[0].sigma - 1.0).abs() < 0.05);
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

extern crate alloc;

use alloc::{format, string::String, vec, vec::Vec};
use serde::{Deserialize, Serialize};

#[cfg(not(feature = "std"))]
use float::Float as _;

/// The floating-point functions without std: libm behind the method names std uses, so
/// the code reads the same with and without it (with std the inherent methods win).
#[cfg(not(feature = "std"))]
mod float {
    pub trait Float {
        fn sqrt(self) -> f64;
        fn ln(self) -> f64;
        fn exp(self) -> f64;
        fn powi(self, n: i32) -> f64;
        fn powf(self, e: f64) -> f64;
        fn round(self) -> f64;
    }
    impl Float for f64 {
        fn sqrt(self) -> f64 {
            libm::sqrt(self)
        }
        fn ln(self) -> f64 {
            libm::log(self)
        }
        fn exp(self) -> f64 {
            libm::exp(self)
        }
        fn powi(self, n: i32) -> f64 {
            libm::pow(self, n as f64)
        }
        fn powf(self, e: f64) -> f64 {
            libm::pow(self, e)
        }
        fn round(self) -> f64 {
            libm::round(self)
        }
    }
}

/// √(2 ln 2 / π): the flat level of the Allan deviation of flicker rate noise in units
/// of the bias instability B (IEEE 952 Annex C).
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664_282_095_674_964_9;

/// Degrees per radian × √(s/h) (= 60): rad/√s to °/√h.
pub const RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H: f64 = 60.0 * 180.0 / core::f64::consts::PI;

/// Errors of the Allan deviation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AllanError {
    /// Fewer samples than the smallest cluster time needs (2 clusters of m samples).
    #[error("the rate series has {n} samples; at least {min} are needed")]
    TooShort {
        /// Samples given.
        n: usize,
        /// Samples needed.
        min: usize,
    },
    /// A rate sample is NaN or infinite.
    #[error("rate sample {index} is not finite ({value})")]
    NonFinite {
        /// Index of the sample (from 0).
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The sample period is not a positive finite number.
    #[error("the sample period τ0 = {0} s must be positive and finite")]
    SamplePeriod(f64),
    /// A cluster time that cannot be used.
    #[error("cluster time {tau} s: {reason}")]
    ClusterTime {
        /// The cluster time asked for, s.
        tau: f64,
        /// Why it cannot be used.
        reason: String,
    },
    /// A confidence level outside (0, 1).
    #[error("the confidence level {0} must lie strictly between 0 and 1")]
    Confidence(f64),
}

/// The power-law noise types of the rate (IEEE 952 Annex C; in clock terms the
/// frequency is the rate and the phase the angle: S_Ω(f) ∝ f^α).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum NoiseType {
    /// White angle noise (white PM, α = 2): angle quantization, σ ∝ τ⁻¹.
    WhiteAngle,
    /// Flicker angle noise (flicker PM, α = 1): σ ∝ τ⁻¹ (with a log factor).
    FlickerAngle,
    /// White rate noise (white FM, α = 0): angle random walk, σ ∝ τ^(−1/2).
    WhiteRate,
    /// Flicker rate noise (flicker FM, α = −1): bias instability, σ flat.
    FlickerRate,
    /// Rate random walk (random-walk FM, α = −2): σ ∝ τ^(1/2).
    RandomWalkRate,
}

impl NoiseType {
    /// The exponent α of S_Ω(f) ∝ f^α.
    pub fn alpha(self) -> i32 {
        match self {
            NoiseType::WhiteAngle => 2,
            NoiseType::FlickerAngle => 1,
            NoiseType::WhiteRate => 0,
            NoiseType::FlickerRate => -1,
            NoiseType::RandomWalkRate => -2,
        }
    }

    /// The log-log slope of σ(τ) this type gives (μ/2 with σ² ∝ τ^μ).
    pub fn slope(self) -> f64 {
        match self {
            NoiseType::WhiteAngle | NoiseType::FlickerAngle => -1.0,
            NoiseType::WhiteRate => -0.5,
            NoiseType::FlickerRate => 0.0,
            NoiseType::RandomWalkRate => 0.5,
        }
    }

    /// The type whose slope is nearest a measured log-log slope of σ(τ) (the slope
    /// cannot tell white from flicker angle noise; white is taken, whose EDF is the
    /// smaller at large m).
    pub fn from_slope(slope: f64) -> NoiseType {
        if slope < -0.75 {
            NoiseType::WhiteAngle
        } else if slope < -0.25 {
            NoiseType::WhiteRate
        } else if slope < 0.25 {
            NoiseType::FlickerRate
        } else {
            NoiseType::RandomWalkRate
        }
    }

    /// The equivalent degrees of freedom of the overlapping Allan variance at
    /// averaging factor m from N angle points (n + 1 for n rate samples): the
    /// empirical formulas of Howe, Allan and Barnes, "Properties of signal sources and
    /// measurement methods", Proc. 35th Annual Frequency Control Symposium (1981), as
    /// tabulated in NIST SP 1065 (Riley 2008), Table 5:
    ///
    /// * white PM: (N+1)(N−2m) / (2(N−m))
    /// * flicker PM: exp(√(ln((N−1)/(2m)) · ln((2m+1)(N−1)/4)))
    /// * white FM: (3(N−1)/(2m) − 2(N−2)/N) · 4m²/(4m²+5)
    /// * flicker FM: 2(N−2)²/(2.3N−4.9) for m = 1, 5N²/(4m(N+3m)) for m ≥ 2
    /// * random-walk FM: (N−2)/(m(N−3)²) · ((N−1)² − 3m(N−1) + 4m²)
    ///
    /// The result is at least 1 (the formulas fall below it only at the last, nearly
    /// empty, cluster times).
    pub fn edf(self, n_angle: usize, m: usize) -> f64 {
        let n = n_angle as f64;
        let m = m as f64;
        let e = match self {
            NoiseType::WhiteAngle => (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m)),
            NoiseType::FlickerAngle => {
                let a = ((n - 1.0) / (2.0 * m)).ln();
                let b = ((2.0 * m + 1.0) * (n - 1.0) / 4.0).ln();
                (a * b).max(0.0).sqrt().exp()
            }
            NoiseType::WhiteRate => {
                (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * (4.0 * m * m)
                    / (4.0 * m * m + 5.0)
            }
            NoiseType::FlickerRate => {
                if m < 1.5 {
                    2.0 * (n - 2.0).powi(2) / (2.3 * n - 4.9)
                } else {
                    5.0 * n * n / (4.0 * m * (n + 3.0 * m))
                }
            }
            NoiseType::RandomWalkRate => {
                (n - 2.0) / (m * (n - 3.0).powi(2))
                    * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
            }
        };
        if e.is_finite() {
            e.max(1.0)
        } else {
            1.0
        }
    }

    /// A short name for files and tables.
    pub fn name(self) -> &'static str {
        match self {
            NoiseType::WhiteAngle => "white angle",
            NoiseType::FlickerAngle => "flicker angle",
            NoiseType::WhiteRate => "white rate",
            NoiseType::FlickerRate => "flicker rate",
            NoiseType::RandomWalkRate => "rate random walk",
        }
    }
}

/// Which cluster times τ = m τ0 to evaluate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum ClusterTimes {
    /// m = 1, 2, 4, 8, … while m ≤ n/2 (IEEE 952: octave spacing).
    Octave,
    /// `k` logarithmically spaced m per decade (distinct integers), m ≤ n/2.
    PerDecade(usize),
    /// The given averaging factors m (each 1 ≤ m ≤ n/2).
    Factors(Vec<usize>),
    /// The given cluster times in seconds, each rounded to the nearest m = τ/τ0.
    Seconds(Vec<f64>),
}

/// How the noise type behind each point's EDF is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum NoiseModel {
    /// From the local log-log slope of the measured σ(τ) (neighbouring points).
    Auto,
    /// One type everywhere (when it is known, as for synthetic series).
    Fixed(NoiseType),
}

/// Settings of [`overlapping`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AllanSettings {
    /// The cluster times τ evaluated.
    pub clusters: ClusterTimes,
    /// Two-sided confidence level of the intervals, e.g. 0.683 (1σ) or 0.95.
    pub confidence: f64,
    /// How the noise type behind each point's EDF is chosen.
    pub noise: NoiseModel,
}

impl Default for AllanSettings {
    fn default() -> Self {
        AllanSettings {
            clusters: ClusterTimes::Octave,
            confidence: 0.95,
            noise: NoiseModel::Auto,
        }
    }
}

/// One cluster time of the Allan deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AllanPoint {
    /// Averaging factor m.
    pub m: usize,
    /// Cluster time τ = m τ0, s.
    pub tau: f64,
    /// Overlapping Allan deviation σ(τ), rad/s.
    pub sigma: f64,
    /// Number of second differences summed, N − 2m.
    pub terms: usize,
    /// The noise type behind the EDF.
    pub noise: NoiseType,
    /// Equivalent degrees of freedom.
    pub edf: f64,
    /// Confidence interval of σ(τ), rad/s.
    pub lower: f64,
    /// Upper end of the interval, rad/s.
    pub upper: f64,
}

/// The Allan deviation of one series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AllanDeviation {
    /// Sample period τ0, s.
    pub tau0: f64,
    /// Rate samples n.
    pub samples: usize,
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// One point per cluster time, by increasing τ.
    pub points: Vec<AllanPoint>,
}

fn check_series(rate: &[f64], tau0: f64) -> Result<(), AllanError> {
    if !(tau0.is_finite() && tau0 > 0.0) {
        return Err(AllanError::SamplePeriod(tau0));
    }
    if rate.len() < 2 {
        return Err(AllanError::TooShort {
            n: rate.len(),
            min: 2,
        });
    }
    if let Some((index, &value)) = rate.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(AllanError::NonFinite { index, value });
    }
    Ok(())
}

/// The angle θ_j = τ0 Σ_{k<j} (Ω_k − Ω̄), j = 0 … n (the mean removed first: σ is
/// blind to it, and the prefix sums stay small). Compensated (Neumaier) summation.
pub fn angle(rate: &[f64], tau0: f64) -> Vec<f64> {
    let mean = rate.iter().sum::<f64>() / rate.len().max(1) as f64;
    let mut out = Vec::with_capacity(rate.len() + 1);
    let (mut s, mut c) = (0.0f64, 0.0f64);
    out.push(0.0);
    for &r in rate {
        let v = r - mean;
        let t = s + v;
        if s.abs() >= v.abs() {
            c += (s - t) + v;
        } else {
            c += (v - t) + s;
        }
        s = t;
        out.push((s + c) * tau0);
    }
    out
}

/// The overlapping Allan variance σ²(m τ0) from the angle points θ (m ≥ 1,
/// 2m < θ.len()).
fn avar(theta: &[f64], m: usize, tau: f64) -> f64 {
    let terms = theta.len() - 2 * m;
    let mut s = 0.0;
    for j in 0..terms {
        let d = theta[j + 2 * m] - 2.0 * theta[j + m] + theta[j];
        s += d * d;
    }
    s / (2.0 * tau * tau * terms as f64)
}

/// The averaging factors of `clusters` for n samples (sorted, distinct).
pub fn factors(clusters: &ClusterTimes, n: usize, tau0: f64) -> Result<Vec<usize>, AllanError> {
    let max = n / 2;
    if max < 1 {
        return Err(AllanError::TooShort { n, min: 2 });
    }
    let mut ms: Vec<usize> = match clusters {
        ClusterTimes::Octave => {
            let mut v = Vec::new();
            let mut m = 1usize;
            while m <= max {
                v.push(m);
                m *= 2;
            }
            v
        }
        ClusterTimes::PerDecade(k) => {
            if *k == 0 {
                return Err(AllanError::ClusterTime {
                    tau: tau0,
                    reason: "`PerDecade` needs at least one point per decade".into(),
                });
            }
            let mut v = Vec::new();
            let mut i = 0usize;
            loop {
                let m = 10f64.powf(i as f64 / *k as f64).round() as usize;
                if m > max {
                    break;
                }
                v.push(m);
                i += 1;
            }
            v
        }
        ClusterTimes::Factors(v) => {
            for &m in v {
                if m < 1 || m > max {
                    return Err(AllanError::ClusterTime {
                        tau: m as f64 * tau0,
                        reason: format!("averaging factor m = {m} must lie in 1 … {max} (n/2)"),
                    });
                }
            }
            v.clone()
        }
        ClusterTimes::Seconds(v) => {
            let mut out = Vec::with_capacity(v.len());
            for &t in v {
                let m = (t / tau0).round();
                if !(t.is_finite() && m >= 1.0 && m <= max as f64) {
                    return Err(AllanError::ClusterTime {
                        tau: t,
                        reason: format!(
                            "must lie between τ0 = {tau0} s and n τ0/2 = {} s",
                            max as f64 * tau0
                        ),
                    });
                }
                out.push(m as usize);
            }
            out
        }
    };
    ms.sort_unstable();
    ms.dedup();
    Ok(ms)
}

/// The overlapping Allan deviation of the rate series `rate` (rad/s) sampled every
/// `tau0` seconds, with EDF and confidence intervals.
pub fn overlapping(
    rate: &[f64],
    tau0: f64,
    settings: &AllanSettings,
) -> Result<AllanDeviation, AllanError> {
    check_series(rate, tau0)?;
    let c = settings.confidence;
    if !(c > 0.0 && c < 1.0) {
        return Err(AllanError::Confidence(c));
    }
    let ms = factors(&settings.clusters, rate.len(), tau0)?;
    let theta = angle(rate, tau0);
    let sig: Vec<(usize, f64, f64)> = ms
        .iter()
        .map(|&m| {
            let tau = m as f64 * tau0;
            (m, tau, avar(&theta, m, tau).sqrt())
        })
        .collect();
    let n_angle = theta.len();
    let lo_p = 0.5 * (1.0 - c);
    let hi_p = 1.0 - lo_p;
    let points = (0..sig.len())
        .map(|i| {
            let (m, tau, sigma) = sig[i];
            let noise = match settings.noise {
                NoiseModel::Fixed(t) => t,
                NoiseModel::Auto => NoiseType::from_slope(local_slope(&sig, i)),
            };
            let edf = noise.edf(n_angle, m);
            let (lower, upper) = interval(sigma, edf, lo_p, hi_p);
            AllanPoint {
                m,
                tau,
                sigma,
                terms: n_angle - 2 * m,
                noise,
                edf,
                lower,
                upper,
            }
        })
        .collect();
    Ok(AllanDeviation {
        tau0,
        samples: rate.len(),
        confidence: c,
        points,
    })
}

/// The log-log slope of σ at point i from its neighbours (one-sided at the ends; 0
/// where σ vanishes or only one point exists).
fn local_slope(sig: &[(usize, f64, f64)], i: usize) -> f64 {
    if sig.len() < 2 {
        return 0.0;
    }
    let a = i.saturating_sub(1);
    let b = (i + 1).min(sig.len() - 1);
    let (ta, sa) = (sig[a].1, sig[a].2);
    let (tb, sb) = (sig[b].1, sig[b].2);
    if sa > 0.0 && sb > 0.0 && tb > ta {
        (sb / sa).ln() / (tb / ta).ln()
    } else {
        0.0
    }
}

/// The chi-square interval of a deviation σ with `edf` degrees of freedom: (σ√(edf /
/// χ²_hi), σ√(edf / χ²_lo)) with χ²_p the p-quantile.
pub fn interval(sigma: f64, edf: f64, lo_p: f64, hi_p: f64) -> (f64, f64) {
    let ql = chi2_quantile(lo_p, edf);
    let qh = chi2_quantile(hi_p, edf);
    (sigma * (edf / qh).sqrt(), sigma * (edf / ql).sqrt())
}

/// The regularized lower incomplete gamma function P(a, x) (Numerical Recipes §6.2:
/// the series for x < a + 1, the continued fraction otherwise).
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let ln_pre = -x + a * x.ln() - libm::lgamma(a);
    if x < a + 1.0 {
        let (mut ap, mut del) = (a, 1.0 / a);
        let mut sum = del;
        for _ in 0..1_000_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum.ln() + ln_pre).exp().min(1.0)
    } else {
        // Lentz's method for the continued fraction of Q(a, x).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1_000_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (1.0 - (h.ln() + ln_pre).exp()).max(0.0)
    }
}

/// The p-quantile of the chi-square distribution with ν (real, > 0) degrees of
/// freedom: the x with P(ν/2, x/2) = p, by bisection (to 1e-13 relative) on a bracket
/// around the Wilson–Hilferty approximation.
pub fn chi2_quantile(p: f64, nu: f64) -> f64 {
    let a = 0.5 * nu;
    let cdf = |x: f64| gamma_p(a, 0.5 * x);
    // Wilson–Hilferty start, then widen a bracket around it.
    let z = normal_quantile(p);
    let h = 2.0 / (9.0 * nu);
    let wh = nu * (1.0 - h + z * h.sqrt()).max(1e-3).powi(3);
    let (mut lo, mut hi) = (wh * 0.5, wh * 2.0 + 1e-300);
    while cdf(lo) > p && lo > 1e-300 {
        lo *= 0.1;
    }
    while cdf(hi) < p {
        hi *= 2.0;
    }
    for _ in 0..400 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The standard normal quantile (Acklam's rational approximation, relative error below
/// 1.2e-9; only a starting point here).
fn normal_quantile(p: f64) -> f64 {
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// How a term was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Reading {
    /// From a cluster time where the term's slope dominates.
    Estimate,
    /// No cluster time shows the term's slope: the value is an upper bound (the
    /// term is at most this large), read at the point that bounds it best.
    UpperBound,
}

/// One noise term read off the Allan deviation, with the confidence interval of the
/// point it was read at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// The value (an estimate, or the bound).
    pub value: f64,
    /// Lower end of its confidence interval.
    pub lower: f64,
    /// Upper end of its confidence interval.
    pub upper: f64,
    /// The cluster time read, s.
    pub tau: f64,
    /// Estimate or upper bound.
    pub reading: Reading,
}

/// The IEEE 952 noise terms of one Allan deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseTerms {
    /// Angle random walk N, rad/√s (σ = N/√τ; ×[`RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H`] for
    /// °/√h).
    pub arw: Term,
    /// Bias instability B, rad/s (the flat minimum σ_min = 0.664 B).
    pub bias_instability: Term,
    /// Rate random walk K, rad/s/√s (σ = K √(τ/3)).
    pub rrw: Term,
}

fn scaled(p: &AllanPoint, f: f64, reading: Reading) -> Term {
    Term {
        value: p.sigma * f,
        lower: p.lower * f,
        upper: p.upper * f,
        tau: p.tau,
        reading,
    }
}

/// Reads the IEEE 952 terms off an Allan deviation (docs/allan.md §3):
///
/// * N: at the point of the white-rate region (the type behind its EDF,
///   [`AllanPoint::noise`], before the first flicker or walk point) nearest τ = 1 s
///   on the log scale, N = σ(τ)√τ: the −1/2
///   line through it read at τ = 1 s (σ(1 s) itself when 1 s is in the region);
///   without such a point, the smallest σ√τ over all points, an upper bound (σ² ≥
///   N²/τ everywhere).
/// * B: σ_min / 0.664 at the minimum of σ; an estimate when the minimum is interior,
///   flat (flicker-rate type there) and significantly above the white-rate line (the
///   lower end of its interval above N/√τ), else an upper bound.
/// * K: at the point of the rate-random-walk region (after the white region, each
///   point significantly above the white line) nearest τ = 3 s, K = σ √(3/τ)
///   (the +1/2 line read at τ = 3 s); without one, the smallest σ√(3/τ), an upper
///   bound.
///
/// Where more than one term is an estimate, each is corrected for the others' share
/// at its point ([`separate`]). The intervals are those of the single point read (the
/// points are correlated, so no combination of them is claimed).
pub fn read_terms(adev: &AllanDeviation) -> Option<NoiseTerms> {
    let pts = &adev.points;
    if pts.is_empty() {
        return None;
    }
    // For a sum of power-law terms the log-log slope of σ never decreases with τ, so
    // the white-rate region comes before any flicker or walk point: white points past
    // the first flicker/walk point are noise in the slope of a sparse tail.
    let first_slow = pts
        .iter()
        .position(|p| matches!(p.noise, NoiseType::FlickerRate | NoiseType::RandomWalkRate))
        .unwrap_or(pts.len());
    let bound = |f: &dyn Fn(&AllanPoint) -> f64| {
        pts.iter()
            .min_by(|a, b| (a.sigma * f(a)).total_cmp(&(b.sigma * f(b))))
            .expect("non-empty")
    };
    let white: Vec<&AllanPoint> = pts[..first_slow]
        .iter()
        .filter(|p| p.noise == NoiseType::WhiteRate && p.sigma > 0.0)
        .collect();
    let arw = match nearest(white, 1.0) {
        Some(p) => scaled(p, p.tau.sqrt(), Reading::Estimate),
        None => {
            let p = bound(&|p| p.tau.sqrt());
            scaled(p, p.tau.sqrt(), Reading::UpperBound)
        }
    };
    // A walk point counts where it stands significantly above the white line read off
    // (the lower end of its interval above N/√τ).
    let above =
        |p: &AllanPoint| arw.reading != Reading::Estimate || p.lower > arw.value / p.tau.sqrt();
    let walk: Vec<&AllanPoint> = pts[first_slow..]
        .iter()
        .filter(|p| p.noise == NoiseType::RandomWalkRate && p.sigma > 0.0 && above(p))
        .collect();
    let rrw = match nearest(walk, 3.0) {
        Some(p) => scaled(p, (3.0 / p.tau).sqrt(), Reading::Estimate),
        None => {
            let p = bound(&|p| (3.0 / p.tau).sqrt());
            scaled(p, (3.0 / p.tau).sqrt(), Reading::UpperBound)
        }
    };
    let (imin, pmin) = pts
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.sigma.total_cmp(&b.1.sigma))
        .expect("non-empty");
    let interior = imin > 0 && imin + 1 < pts.len();
    // A flat minimum counts only where it stands significantly above the white-rate
    // line read off (its interval's lower end above N/√τ): a noisy tail of a white
    // curve is not a bias instability.
    let above_white = above(pmin);
    let reading = if interior && pmin.noise == NoiseType::FlickerRate && above_white {
        Reading::Estimate
    } else {
        Reading::UpperBound
    };
    let bias_instability = scaled(pmin, 1.0 / BIAS_INSTABILITY_FACTOR, reading);
    let mut terms = [arw, bias_instability, rrw];
    separate(&mut terms);
    Some(NoiseTerms {
        arw: terms[0],
        bias_instability: terms[1],
        rrw: terms[2],
    })
}

/// σ²(τ) of each term per unit coefficient (IEEE 952 Annex C, without the angle and
/// ramp terms): N²/τ, (2 ln 2/π) B², K² τ/3.
fn basis(j: usize, tau: f64) -> f64 {
    match j {
        0 => 1.0 / tau,
        1 => BIAS_INSTABILITY_FACTOR * BIAS_INSTABILITY_FACTOR,
        _ => tau / 3.0,
    }
}

/// The estimated terms, each read at its own point, carry the others' share there
/// (the white rate adds N²/τ at the walk's point, …). The squared terms solve the
/// small linear system σ²(τ_i) = Σ_j basis_j(τ_i) x_j over the estimated terms; each
/// term's interval is its point's interval with the other terms held at their values.
/// Where the system gives a term ≤ 0 (inconsistent readings), the single-point
/// readings are kept.
fn separate(t: &mut [Term; 3]) {
    let est: Vec<usize> = (0..3)
        .filter(|&j| t[j].reading == Reading::Estimate)
        .collect();
    let k = est.len();
    if k < 2 {
        return;
    }
    let f = [1.0, BIAS_INSTABILITY_FACTOR, (1.0f64 / 3.0).sqrt()];
    // σ at each point: the reading divided by its scale (N = σ√τ, B = σ/0.664, K = σ√(3/τ)).
    let (tau_n, tau_k) = (t[0].tau, t[2].tau);
    let sig = |j: usize, v: f64| -> f64 {
        match j {
            0 => v / tau_n.sqrt(),
            1 => v * f[1],
            _ => v * f[2] * tau_k.sqrt(),
        }
    };
    let mut a = vec![vec![0.0; k + 1]; k];
    for (r, &i) in est.iter().enumerate() {
        for (c, &j) in est.iter().enumerate() {
            a[r][c] = basis(j, t[i].tau);
        }
        a[r][k] = sig(i, t[i].value).powi(2);
    }
    // Gaussian elimination with partial pivoting.
    for c in 0..k {
        let p = (c..k)
            .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
            .unwrap_or(c);
        a.swap(c, p);
        if a[c][c] == 0.0 {
            return;
        }
        let pivot = a[c].clone();
        for (r, row) in a.iter_mut().enumerate() {
            if r != c {
                let m = row[c] / pivot[c];
                for (v, &pv) in row.iter_mut().zip(&pivot).skip(c) {
                    *v -= m * pv;
                }
            }
        }
    }
    let x: Vec<f64> = (0..k).map(|r| a[r][k] / a[r][r]).collect();
    if x.iter().any(|&v| v.is_nan() || v <= 0.0) {
        return;
    }
    let old = *t;
    for (r, &j) in est.iter().enumerate() {
        let tau = old[j].tau;
        let others: f64 = est
            .iter()
            .enumerate()
            .filter(|&(q, _)| q != r)
            .map(|(q, &l)| basis(l, tau) * x[q])
            .sum();
        let coef = |s: f64| ((s * s - others).max(0.0) / basis(j, tau)).sqrt();
        t[j].value = x[r].sqrt();
        t[j].lower = coef(sig(j, old[j].lower));
        t[j].upper = coef(sig(j, old[j].upper));
    }
}

/// The candidate nearest `at` on the log scale.
fn nearest(cands: Vec<&AllanPoint>, at: f64) -> Option<&AllanPoint> {
    let d = |p: &AllanPoint| (p.tau / at).ln().abs();
    cands.into_iter().min_by(|a, b| d(a).total_cmp(&d(b)))
}

#[cfg(test)]
mod tests;
