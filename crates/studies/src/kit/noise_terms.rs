//! The noise terms of a rate series: its overlapping Allan deviation, the five IEEE
//! Std 952 Annex C terms read off it (in SI and datasheet units) and its Welch PSD, per
//! column (docs/allan.md). Used by the Allan study and the datasheet.
use crate::allan::{
    arw_from_psd, fit_terms, overlapping, read_terms, welch, AllanDeviation, AllanSettings,
    NoiseTerms, Psd, Reading, Term, RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H,
};
use crate::error::{Context as _, Result, StudyError};
use serde::{Deserialize, Serialize};

/// One term in SI and in datasheet units: (value, lower, upper, bound) × the unit's
/// factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Datasheet {
    /// The unit, e.g. `°/√h`.
    pub unit: String,
    /// Value, interval and bound in that unit.
    pub value: f64,
    /// Lower end of the interval.
    pub lower: f64,
    /// Upper end of the interval.
    pub upper: f64,
    /// The upper bound ([`Term::bound`]).
    pub bound: f64,
}

impl Datasheet {
    fn of(t: &Term, unit: &str, f: f64) -> Datasheet {
        Datasheet {
            unit: unit.to_string(),
            value: t.value * f,
            lower: t.lower * f,
            upper: t.upper * f,
            bound: t.bound * f,
        }
    }
}

/// Degrees per radian.
const DEG: f64 = 180.0 / std::f64::consts::PI;

/// The read-off terms of one column, in SI and datasheet units.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ColumnTerms {
    /// The column's name.
    pub column: String,
    /// Quantization Q, rad (σ² = 3Q²/τ²); datasheet: arcsec (″).
    pub quantization: Term,
    /// Q in arcsec.
    pub quantization_datasheet: Datasheet,
    /// Angle random walk N, rad/√s; datasheet: °/√h.
    pub arw: Term,
    /// N in °/√h.
    pub arw_datasheet: Datasheet,
    /// Bias instability B, rad/s; datasheet: °/h.
    pub bias_instability: Term,
    /// B in °/h.
    pub bias_instability_datasheet: Datasheet,
    /// Rate random walk K, rad/s/√s; datasheet: °/h/√h.
    pub rrw: Term,
    /// K in °/h/√h.
    pub rrw_datasheet: Datasheet,
    /// Rate ramp R, rad/s²; datasheet: °/h².
    pub rate_ramp: Term,
    /// R in °/h².
    pub rate_ramp_datasheet: Datasheet,
    /// The joint fit's squared coefficients (Q², N², B², K², R²), SI.
    pub coefficients: [f64; 5],
    /// N from the rate PSD, N = √(S₁/2) over the bins up to 1/(2τ_N) (τ_N where N was
    /// read) where the white term dominates the fitted PSD (rad/√s), where there are
    /// such bins.
    pub arw_psd: Option<f64>,
}

impl ColumnTerms {
    /// The terms of a column in SI and datasheet units.
    pub fn new(
        column: &str,
        t: &NoiseTerms,
        coefficients: [f64; 5],
        arw_psd: Option<f64>,
    ) -> ColumnTerms {
        let deg_h = 3600.0 * DEG;
        ColumnTerms {
            column: column.to_string(),
            quantization: t.quantization,
            // rad → arcsec: × (180/π) · 3600.
            quantization_datasheet: Datasheet::of(&t.quantization, "arcsec", deg_h),
            arw: t.arw,
            arw_datasheet: Datasheet::of(&t.arw, "°/√h", RAD_PER_SQRT_S_TO_DEG_PER_SQRT_H),
            bias_instability: t.bias_instability,
            bias_instability_datasheet: Datasheet::of(&t.bias_instability, "°/h", deg_h),
            rrw: t.rrw,
            // rad/s/√s → °/h/√h: × (180/π) · 3600 · 60.
            rrw_datasheet: Datasheet::of(&t.rrw, "°/h/√h", deg_h * 60.0),
            rate_ramp: t.rate_ramp,
            // rad/s² → °/h²: × (180/π) · 3600².
            rate_ramp_datasheet: Datasheet::of(&t.rate_ramp, "°/h²", deg_h * 3600.0),
            coefficients,
            arw_psd,
        }
    }
}

impl ColumnTerms {
    /// The angle random walk's line on the Allan deviation, N/√τ at `tau` s (`None`
    /// unless N was read as an estimate).
    ///
    /// ```
    /// use gyrowheel_studies::allan::{NoiseTerms, Reading, Term};
    /// use gyrowheel_studies::kit::noise_terms::ColumnTerms;
    /// let term = |value, reading| Term { value, lower: value, upper: value, tau: 1.0, reading, bound: value, share: 1.0 };
    /// let bound = term(1e-9, Reading::UpperBound);
    /// let t = NoiseTerms {
    ///     quantization: bound,
    ///     arw: term(2e-3, Reading::Estimate),
    ///     bias_instability: bound,
    ///     rrw: bound,
    ///     rate_ramp: bound,
    /// };
    /// let c = ColumnTerms::new("x", &t, [0.0; 5], None);
    /// // σ(τ) = N/√τ: N itself at τ = 1 s, half of it at 4 s; the PSD level N².
    /// assert_eq!((c.arw_line(1.0), c.arw_line(4.0)), (Some(2e-3), Some(1e-3)));
    /// assert_eq!(c.arw_psd_level(), Some(4e-6));
    /// assert_eq!(c.rrw_line(3.0), None, "not read");
    /// ```
    pub fn arw_line(&self, tau: f64) -> Option<f64> {
        (self.arw.reading == Reading::Estimate).then(|| self.arw.value / tau.sqrt())
    }

    /// The rate random walk's line on the Allan deviation, K √(τ/3) at `tau` s
    /// (`None` unless K was read as an estimate).
    pub fn rrw_line(&self, tau: f64) -> Option<f64> {
        (self.rrw.reading == Reading::Estimate).then(|| self.rrw.value * (tau / 3.0).sqrt())
    }

    /// The two-sided PSD of white rate noise of that angle random walk, N²,
    /// (rad/s)²/Hz (`None` unless N was read as an estimate).
    pub fn arw_psd_level(&self) -> Option<f64> {
        (self.arw.reading == Reading::Estimate).then_some(self.arw.value * self.arw.value)
    }
}

/// Everything the command computes, before anything is written.
pub struct Analysis {
    /// Sample period, s.
    pub tau0: f64,
    /// Per column: its name, its Allan deviation and the terms read off it.
    pub curves: Vec<(String, AllanDeviation, ColumnTerms)>,
    /// Per column (same order): the rate's Welch PSD ([`psd_segment`] samples a segment).
    pub psd: Vec<Psd>,
}

/// The Welch segment for n ≥ 16 samples: the largest power of two ≤ n/8 (15 or more
/// segments averaged at 50 % overlap), at least 8.
pub fn psd_segment(n: usize) -> usize {
    let mut l = 8usize;
    while l * 2 <= n / 8 {
        l *= 2;
    }
    l
}

/// The Allan deviation and the terms of every column of a series.
///
/// White rate noise of σ per sample at τ₀: the angle random walk N = σ √τ₀ is read off
/// the Allan deviation (and the PSD).
///
/// ```
/// use gyrowheel_studies::allan::AllanSettings;
/// use gyrowheel_studies::kit::noise_terms::{analyse, psd_segment};
/// use rand::SeedableRng;
/// use rand_distr::{Distribution, Normal};
///
/// let (sigma, tau0, n) = (1e-4, 0.01, 20_000);
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
/// let d = Normal::new(0.0, sigma).unwrap();
/// let x: Vec<f64> = (0..n).map(|_| d.sample(&mut rng)).collect();
/// let a = analyse(&[("x".to_string(), x)], tau0, &AllanSettings::default(), "white").unwrap();
/// let arw = a.curves[0].2.arw.value;
/// assert!((arw / (sigma * tau0.sqrt()) - 1.0).abs() < 0.1, "{arw}");
/// assert_eq!(psd_segment(n), 2048);
/// ```
pub fn analyse(
    series: &[(String, Vec<f64>)],
    tau0: f64,
    settings: &AllanSettings,
    source: &str,
) -> Result<Analysis> {
    let mut curves = Vec::new();
    let mut psd = Vec::new();
    for (name, v) in series {
        let a = overlapping(v, tau0, settings)
            .map_err(|e| StudyError::input(name, format!("{source}: column `{name}`: {e}")))?;
        if a.points.iter().all(|p| p.sigma == 0.0) {
            let why = match v.first() {
                Some(&v0) if v.iter().all(|&x| x == v0) => {
                    format!("the series is constant (every sample is {v0:?})")
                }
                _ => "the series repeats itself at every cluster time".to_string(),
            };
            return Err(StudyError::input(
                name,
                format!("{source}: column `{name}`: the Allan deviation is zero at every cluster time: {why}; there is no noise to analyse"),
            ));
        }
        let t = read_terms(&a)
            .with_context(|| format!("{source}: column `{name}`: no cluster time"))?;
        let c = fit_terms(&a);
        let p =
            if v.len() >= 16 {
                Some(welch(v, tau0, psd_segment(v.len())).map_err(|e| {
                    StudyError::input(name, format!("{source}: column `{name}`: {e}"))
                })?)
            } else {
                None
            };
        let f_max = 0.5 / t.arw.tau;
        let n_psd = p.as_ref().and_then(|p| arw_from_psd(p, &c, tau0, f_max));
        let ct = ColumnTerms::new(name, &t, c, n_psd);
        curves.push((name.clone(), a, ct));
        psd.push(p.unwrap_or(Psd {
            frequency: vec![],
            one_sided: vec![],
            segment: 0,
            segments: 0,
        }));
    }
    Ok(Analysis { tau0, curves, psd })
}
