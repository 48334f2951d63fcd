//! One statistics type for every study, with one quantile rule.
//!
//! **Quantile rule (nearest rank).** Of n values sorted by |error|, the p-quantile is
//! the ⌈p·n⌉-th smallest (1-based, clamped to 1 … n): the smallest value with at least
//! a fraction p of the values at or below it. It is always one of the data (no
//! interpolation), so "p95 ≤ 1e-6" means that at least 95 % of the errors are within
//! 1e-6. A NaN error counts as +∞ (it can never hide inside a quantile).
use serde::{Deserialize, Serialize};

/// The accuracy an acceptance check asks for, rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Accuracy {
    /// The error most conditions must stay within, rad/s.
    pub within: f64,
    /// The fraction that must be within `within`.
    pub fraction: f64,
    /// The error no condition may exceed, rad/s.
    pub limit: f64,
}

impl Default for Accuracy {
    fn default() -> Self {
        Accuracy {
            within: 1e-6,
            fraction: 0.95,
            limit: 2e-6,
        }
    }
}

/// Statistics of one set of errors (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Number of errors.
    pub n: usize,
    /// Mean error, rad/s.
    pub mean: f64,
    /// Standard deviation of the errors (population, 1/n), rad/s.
    pub std: f64,
    /// Root mean square error, rad/s.
    pub rms: f64,
    /// Largest |error|, rad/s (a NaN error counts as infinite).
    pub max_abs: f64,
    /// 50 % and 95 % quantiles of |error| (nearest rank, see the module docs).
    pub p50_abs: f64,
    /// 95 % quantile of |error|, rad/s (nearest rank).
    pub p95_abs: f64,
    /// Fraction with |error| ≤ accuracy.within and ≤ accuracy.limit.
    pub frac_within: f64,
    /// Fraction with |error| ≤ accuracy.limit.
    pub frac_within_limit: f64,
    /// Number with |error| > accuracy.limit.
    pub n_beyond_limit: usize,
}

/// The nearest-rank p-quantile of values sorted ascending (NaN for none).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    sorted[((p * n as f64).ceil() as usize).clamp(1, n) - 1]
}

impl Stats {
    /// The statistics of `e` against the default [`Accuracy`] (1e-6, 2e-6 rad/s).
    pub fn plain(e: &[f64]) -> Stats {
        Stats::of(e, &Accuracy::default())
    }

    /// The statistics of `e`, with the fractions counted against `acc`.
    ///
    /// ```
    /// use gyrowheel_studies::kit::stats::{Accuracy, Stats};
    /// let acc = Accuracy { within: 1.5, fraction: 0.95, limit: 2.5 };
    /// let s = Stats::of(&[1.0, -1.0, 2.0, -2.0, 3.0], &acc);
    /// assert_eq!((s.n, s.mean, s.max_abs), (5, 0.6, 3.0));
    /// assert!((s.rms - 19f64.sqrt() / 5f64.sqrt()).abs() < 1e-15);
    /// // Nearest rank of |e| sorted (1, 1, 2, 2, 3): p50 the 3rd, p95 the 5th.
    /// assert_eq!((s.p50_abs, s.p95_abs), (2.0, 3.0));
    /// assert_eq!((s.frac_within, s.frac_within_limit, s.n_beyond_limit), (0.4, 0.8, 1));
    /// // A NaN error counts as infinite.
    /// assert_eq!(Stats::plain(&[0.0, f64::NAN]).max_abs, f64::INFINITY);
    /// ```
    pub fn of(e: &[f64], acc: &Accuracy) -> Stats {
        let n = e.len();
        if n == 0 {
            return Stats {
                n,
                mean: f64::NAN,
                std: f64::NAN,
                rms: f64::NAN,
                max_abs: f64::NAN,
                p50_abs: f64::NAN,
                p95_abs: f64::NAN,
                frac_within: f64::NAN,
                frac_within_limit: f64::NAN,
                n_beyond_limit: 0,
            };
        }
        let nf = n as f64;
        let mean = e.iter().sum::<f64>() / nf;
        let var = e.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / nf;
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / nf).sqrt();
        let mut a: Vec<f64> = e
            .iter()
            .map(|v| if v.is_nan() { f64::INFINITY } else { v.abs() })
            .collect();
        a.sort_by(f64::total_cmp);
        let within = a.iter().filter(|v| **v <= acc.within).count();
        let within_l = a.iter().filter(|v| **v <= acc.limit).count();
        Stats {
            n,
            mean,
            std: var.sqrt(),
            rms,
            max_abs: a[n - 1],
            p50_abs: quantile(&a, 0.5),
            p95_abs: quantile(&a, 0.95),
            frac_within: within as f64 / nf,
            frac_within_limit: within_l as f64 / nf,
            n_beyond_limit: n - within_l,
        }
    }
}

/// Root mean square (0 for no values).
///
/// ```
/// use gyrowheel_studies::kit::stats::{median, rms, spread, Range3, Stats};
/// assert_eq!(rms([3.0, -3.0]), 3.0);
/// assert_eq!(rms(std::iter::empty()), 0.0);
/// assert_eq!(median([4.0, 1.0, 2.0, 3.0]), 2.5);
/// let r = Range3::of([5.0, 1.0, 3.0].into_iter());
/// assert_eq!((r.min, r.median, r.max), (1.0, 3.0, 5.0));
/// let runs = [Stats::plain(&[1.0]), Stats::plain(&[4.0])];
/// assert_eq!(spread(&runs, |s| s.rms), (1.0, 4.0));
/// ```
pub fn rms(v: impl IntoIterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

/// The smallest and largest of a statistic over several results (seeds, trainings).
pub fn spread(stats: &[Stats], f: impl Fn(&Stats) -> f64) -> (f64, f64) {
    stats
        .iter()
        .map(f)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

/// The median of the values: the middle one, or the mean of the middle two for an
/// even count (NaN for none).
pub fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut a: Vec<f64> = v.into_iter().collect();
    a.sort_by(f64::total_cmp);
    let n = a.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        a[n / 2]
    } else {
        0.5 * (a[n / 2 - 1] + a[n / 2])
    }
}

/// Min, median and max of a number over several results (units, seeds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range3 {
    /// Smallest value.
    pub min: f64,
    /// Median value (nearest rank).
    pub median: f64,
    /// Largest value.
    pub max: f64,
}

impl Range3 {
    /// The min, nearest-rank median and max of the values.
    pub fn of(v: impl Iterator<Item = f64>) -> Range3 {
        let mut a: Vec<f64> = v.collect();
        a.sort_by(f64::total_cmp);
        Range3 {
            min: a.first().copied().unwrap_or(f64::NAN),
            median: quantile(&a, 0.5),
            max: a.last().copied().unwrap_or(f64::NAN),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles() {
        let e: Vec<f64> = (1..=20).map(|k| -(k as f64)).collect();
        let s = Stats::plain(&e);
        // ⌈0.95·20⌉ = 19th smallest |e|; ⌈0.5·20⌉ = 10th.
        assert_eq!(s.p95_abs, 19.0);
        assert_eq!(s.p50_abs, 10.0);
        assert_eq!(s.max_abs, 20.0);
        assert_eq!(quantile(&[3.0], 0.95), 3.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn nan_counts_as_worst() {
        let s = Stats::plain(&[0.0, f64::NAN]);
        assert_eq!(s.max_abs, f64::INFINITY);
        assert_eq!(s.n_beyond_limit, 1);
    }

    #[test]
    fn fractions_against_the_accuracy() {
        let acc = Accuracy {
            within: 1.0,
            fraction: 0.5,
            limit: 2.0,
        };
        let s = Stats::of(&[0.5, 1.5, 2.5, -0.2], &acc);
        assert_eq!(s.frac_within, 0.5);
        assert_eq!(s.frac_within_limit, 0.75);
        assert_eq!(s.n_beyond_limit, 1);
        assert!((s.rms - rms([0.5, 1.5, 2.5, -0.2])).abs() < 1e-15);
    }
}
