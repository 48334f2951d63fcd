//! Beyond the paper: an estimate of the off-grid single-axis rate error from the
//! calibration data alone (a user has no truth).
//!
//! Cross-validation over the campaign grid: each *interior* tilt direction λ of the
//! grid (leave-one-direction-out) and each interior spin rate ωs
//! (leave-one-spin-rate-out) is held out in turn; the four networks (baseline,
//! restarts and all, as [`crate::train_paper_model`] does) are retrained on the other
//! rows and predict δ̂_rex, δ̂_rey, k̂_tx, k̂_ty at the held-out conditions. The
//! campaign's own δ, k there stand for the truth, and Eq. (28) turns the prediction
//! error into a rate error at the table rates ω = ±`rate`:
//!
//! * x axis: i_y = −(ω + δ_rex)/k_ty, ω̂_cx = −k̂_ty i_y − δ̂_rex;
//! * y axis: i_x = (ω + δ_rey)/k_tx, ω̂_cy = k̂_tx i_x − δ̂_rey;
//!
//! error = ω̂ − ω. The edge directions and spin rates are not held out: without them
//! the networks would extrapolate, which the estimator refuses anyway (envelope).
//! Holding out a grid value doubles the gap the networks interpolate across, so the
//! fold errors themselves (`raw_p95`, `raw_max`) overstate the off-grid error; the
//! estimate scales them by 2^−p, p = `accuracy.gap_order` (error ∝ gap^p; 3 for an
//! interpolant exact on quadratics). `docs/gaann.md` gives how both track the true
//! off-grid error.
use crate::error::GaannError;
use crate::fit::FittedNetwork;
use crate::observer::{emit, Event, Observer, Silent};
use crate::paper::{derive_seed, fit_parts, predict_target, CampaignData};
use crate::reference::distinct;
use crate::response::ResponseLeverage;
// The reference surface, at its former paths.
pub use crate::reference::{probes, reference_basis, Reference, REFERENCE_BASIS};
use crate::settings::TrainSettings;
use gyrowheel_estimator::coupled::ChebBasis;
use gyrowheel_estimator::model::{AccuracyBand, AccuracyEstimate, FoldRecord};

/// Stream index base of the fold trainings in [`derive_seed`].
pub const FOLD_STREAM: u64 = 2_000;

/// Method text recorded in [`AccuracyEstimate::method`] by [`estimate_accuracy_retrain`].
pub const METHOD_RETRAIN: &str =
    "leave-one-direction-out + leave-one-spin-rate-out (interior grid values), Eq. (28) at ±rate";

/// Method text recorded in [`AccuracyEstimate::method`] by [`estimate_accuracy`].
pub const METHOD: &str = "reference surface: leave-one-direction-out + leave-one-spin-rate-out \
     of a Chebyshev surface over the physics baseline, scaled by 2^-gap_order, plus the \
     networks' largest departure from the surface, Eq. (28) at ±rate";

/// The folds of the grid: (label, held-out rows).
pub fn folds(data: &CampaignData) -> Vec<(String, Vec<usize>)> {
    let n = data.n_rows();
    let tilt: Vec<f64> = (0..n).map(|r| data.phi_x[r].hypot(data.phi_y[r])).collect();
    let tilt_max = tilt.iter().cloned().fold(0.0, f64::max);
    let lam: Vec<Option<f64>> = (0..n)
        .map(|r| (tilt[r] > 1e-9 * tilt_max).then(|| data.phi_y[r].atan2(data.phi_x[r])))
        .collect();
    let tol_l = 1e-6;
    let dirs = distinct(lam.iter().flatten().copied().collect(), tol_l);
    let mut out = Vec::new();
    if dirs.len() >= 3 {
        for &d in &dirs[1..dirs.len() - 1] {
            let rows: Vec<usize> = (0..n)
                .filter(|&r| lam[r].is_some_and(|l| (l - d).abs() <= tol_l))
                .collect();
            out.push((format!("lambda={d:.4}"), rows));
        }
    }
    let smax = data.omega_s.iter().cloned().fold(0.0, f64::max);
    let tol_s = 1e-9 * smax.max(1.0);
    let spins = distinct(data.omega_s.clone(), tol_s);
    if spins.len() >= 3 {
        for &w in &spins[1..spins.len() - 1] {
            let rows: Vec<usize> = (0..n)
                .filter(|&r| (data.omega_s[r] - w).abs() <= tol_s)
                .collect();
            out.push((format!("omega_s={w:.2}"), rows));
        }
    }
    out
}

fn subset(data: &CampaignData, keep: &[usize]) -> CampaignData {
    let pick = |v: &[f64]| keep.iter().map(|&r| v[r]).collect::<Vec<f64>>();
    CampaignData {
        source: data.source.clone(),
        phi_x: pick(&data.phi_x),
        phi_y: pick(&data.phi_y),
        omega_s: pick(&data.omega_s),
        delta_rex: pick(&data.delta_rex),
        delta_rey: pick(&data.delta_rey),
        k_tx: pick(&data.k_tx),
        k_ty: pick(&data.k_ty),
        residuals: if data.residuals.is_empty() {
            Vec::new()
        } else {
            keep.iter().map(|&r| data.residuals[r]).collect()
        },
    }
}

/// Single-axis rate errors (Eq. 28) at table rates ±`rate` for predicted
/// (δ̂_rex, δ̂_rey, k̂_tx, k̂_ty) `p` against the campaign's values `t`: four errors
/// (x at −rate, +rate; y at −rate, +rate).
pub fn rate_errors(p: [f64; 4], t: [f64; 4], rate: f64) -> [f64; 4] {
    let mut e = [0.0; 4];
    for (i, w) in [-rate, rate].into_iter().enumerate() {
        let i_y = -(w + t[0]) / t[3];
        e[i] = -p[3] * i_y - p[0] - w;
        let i_x = (w + t[1]) / t[2];
        e[2 + i] = p[2] * i_x - p[1] - w;
    }
    e
}

/// Linear-interpolated quantile of sorted values (NaN when empty).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let p = q * (sorted.len() - 1) as f64;
    let i = p.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (p - i as f64) * (sorted[j] - sorted[i])
}

/// The accuracy estimate of a campaign under `settings` (GA generations and restarts
/// of the folds from `settings.accuracy`). Fold f's networks use the master seed
/// `derive_seed(seed, FOLD_STREAM + f)`; folds run one after the other, each fold's
/// networks and restarts in parallel, so a seed fixes the result at any thread count.
/// `observer` gets one [`Event::Fold`] per fold (tagged net 0).
pub fn estimate_accuracy_retrain(
    data: &CampaignData,
    settings: &TrainSettings,
    seed: u64,
    observer: &dyn Observer,
) -> Result<AccuracyEstimate, GaannError> {
    settings.check()?;
    data.check()?;
    let mut fs = settings.clone();
    if let Some(g) = settings.accuracy.ga_generations {
        fs.ga.generations = g;
    }
    if let Some(r) = settings.accuracy.restarts {
        fs.restarts = r;
    }
    let checked = fs.check()?;
    let rate = settings.accuracy.rate;
    let folds = folds(data);
    if folds.is_empty() {
        return Err(GaannError::setting(
            "accuracy",
            "cross-validation",
            "the grid has fewer than 3 tilt directions and fewer than 3 spin rates: nothing interior to hold out",
        ));
    }
    let mut all = Vec::new();
    let mut records = Vec::with_capacity(folds.len());
    for (f, (label, held)) in folds.iter().enumerate() {
        let keep: Vec<usize> = (0..data.n_rows())
            .filter(|r| held.binary_search(r).is_err())
            .collect();
        let reduced = subset(data, &keep);
        let (_, baselines, trained) = fit_parts(
            &reduced,
            &checked,
            derive_seed(seed, FOLD_STREAM + f as u64),
            &Silent,
        )?;
        let nets: Vec<FittedNetwork> = trained.into_iter().map(|t| t.kept).collect();
        let mut errs = Vec::with_capacity(4 * held.len());
        for &r in held {
            let x = [data.phi_x[r], data.phi_y[r], data.omega_s[r]];
            let p: [f64; 4] = std::array::from_fn(|k| {
                predict_target(&nets[k] as &FittedNetwork, &baselines[k], k, x)
            });
            let t = [
                data.delta_rex[r],
                data.delta_rey[r],
                data.k_tx[r],
                data.k_ty[r],
            ];
            errs.extend(rate_errors(p, t, rate).iter().map(|e| e.abs()));
        }
        errs.sort_by(f64::total_cmp);
        let rec = FoldRecord {
            held_out: label.clone(),
            n_held_out: held.len(),
            p95: quantile(&errs, 0.95),
            max: errs.last().copied().unwrap_or(f64::NAN),
            collapsed_restarts: nets.iter().map(|n| n.training.collapsed_restarts).sum(),
        };
        emit(
            observer,
            0,
            Event::Fold {
                fold: f,
                folds: folds.len(),
                held_out: label.clone(),
                max: rec.max,
            },
        );
        records.push(rec);
        all.extend(errs);
    }
    // NaN (a broken fold) sorts last and makes the max NaN: never a silent pass.
    all.sort_by(f64::total_cmp);
    let p = settings.accuracy.gap_order;
    let scale = 0.5f64.powf(p);
    Ok(AccuracyEstimate {
        method: METHOD_RETRAIN.to_string(),
        rate,
        p95: scale * quantile(&all, 0.95),
        max: scale * all.last().copied().unwrap_or(f64::NAN),
        raw_p95: quantile(&all, 0.95),
        raw_max: all.last().copied().unwrap_or(f64::NAN),
        gap_order: p,
        n_errors: all.len(),
        ga_generations: fs.ga.generations,
        restarts: fs.restarts,
        folds: records,
        ..AccuracyEstimate::default()
    })
}

/// Method text recorded in [`AccuracyEstimate::method`] when the direction folds are
/// refitted at the tilt degree their remaining directions determine.
pub const METHOD_DETERMINED: &str = "reference surface: leave-one-direction-out at the \
     determined tilt degree scaled by DIRECTION_SCALE, leave-one-spin-rate-out scaled by \
     2^-gap_order (raw values given as equivalent doubled-gap errors), plus the networks' \
     largest departure from the surface, Eq. (28) at ±rate";

/// The scale of a determined direction fold's errors to the off-grid error: on the
/// noise-free paper grid the reference surface's true worst error is 0.40 × the
/// largest determined direction-fold error (1.29e-6 against 3.22e-6 rad/s on four
/// ±10 % units; docs/lab.md), while the full-degree folds scaled by 2^-3 give 0.95 ×.
pub const DIRECTION_SCALE: f64 = 0.40;

struct Determined {
    p95: f64,
    max: f64,
    records: Vec<FoldRecord>,
    deg_xy: usize,
}

/// Distinct tilt directions among `rows` (rows with a tilt).
fn n_directions(data: &CampaignData, rows: &[usize]) -> usize {
    let tilt_max = rows
        .iter()
        .map(|&r| data.phi_x[r].hypot(data.phi_y[r]))
        .fold(0.0, f64::max);
    let lam: Vec<f64> = rows
        .iter()
        .filter(|&&r| data.phi_x[r].hypot(data.phi_y[r]) > 1e-9 * tilt_max)
        .map(|&r| data.phi_y[r].atan2(data.phi_x[r]))
        .collect();
    distinct(lam, 1e-6).len()
}

/// The folds with every direction fold refitted at deg_xy = min(basis, m − 1), m the
/// directions left (a tilt polynomial of degree m or more is not determined by m
/// lines through the origin: the product of their linear forms vanishes on all of
/// them, and with noise the nearly free direction amplifies it across the gap). The
/// direction folds' errors are scaled by [`DIRECTION_SCALE`] and the spin folds' by
/// `scale`; p95 and max are returned divided by `scale` (equivalent raw values).
/// None when no direction fold needs a lower degree.
fn determined_folds(
    data: &CampaignData,
    folds: &[(String, Vec<usize>)],
    basis: ChebBasis,
    rate: f64,
    scale: f64,
) -> Option<Determined> {
    let all: Vec<usize> = (0..data.n_rows()).collect();
    let mut pooled = Vec::new();
    let mut records = Vec::with_capacity(folds.len());
    let mut lowest = basis.deg_xy;
    for (label, held) in folds {
        let keep: Vec<usize> = all
            .iter()
            .copied()
            .filter(|r| held.binary_search(r).is_err())
            .collect();
        let direction = label.starts_with("lambda=");
        let (fb, factor) = if direction {
            let m = n_directions(data, &keep);
            let d = basis.deg_xy.min(m.saturating_sub(1));
            lowest = lowest.min(d);
            (
                ChebBasis {
                    deg_xy: d,
                    deg_z: basis.deg_z,
                },
                DIRECTION_SCALE / scale,
            )
        } else {
            (basis, 1.0)
        };
        let reference = Reference::fit(data, &keep, fb)?;
        let mut errs = Vec::with_capacity(4 * held.len());
        for &r in held {
            let x = [data.phi_x[r], data.phi_y[r], data.omega_s[r]];
            let t = [
                data.delta_rex[r],
                data.delta_rey[r],
                data.k_tx[r],
                data.k_ty[r],
            ];
            errs.extend(
                rate_errors(reference.predict(x), t, rate)
                    .iter()
                    .map(|e| factor * e.abs()),
            );
        }
        errs.sort_by(f64::total_cmp);
        records.push(FoldRecord {
            held_out: label.clone(),
            n_held_out: held.len(),
            p95: quantile(&errs, 0.95),
            max: errs.last().copied().unwrap_or(f64::NAN),
            collapsed_restarts: 0,
        });
        pooled.extend(errs);
    }
    if lowest == basis.deg_xy {
        return None;
    }
    pooled.sort_by(f64::total_cmp);
    Some(Determined {
        p95: quantile(&pooled, 0.95),
        max: pooled.last().copied().unwrap_or(f64::NAN),
        records,
        deg_xy: lowest,
    })
}

/// The variances of the four single-axis rate errors of [`rate_errors`] (x at −rate,
/// +rate; y at −rate, +rate) when the predicted (δ_rex, δ_rey, k_tx, k_ty) carry
/// independent errors of variances `var` about the values `t`: Eq. (28) is linear in
/// the coefficients, x axis e = −Δk_ty i_y − Δδ_rex, y axis e = Δk_tx i_x − Δδ_rey.
pub fn rate_noise_var(t: [f64; 4], var: [f64; 4], rate: f64) -> [f64; 4] {
    let mut v = [0.0; 4];
    for (i, w) in [-rate, rate].into_iter().enumerate() {
        let i_y = -(w + t[0]) / t[3];
        v[i] = var[0] + i_y * i_y * var[3];
        let i_x = (w + t[1]) / t[2];
        v[2 + i] = var[1] + i_x * i_x * var[2];
    }
    v
}

/// Appended to [`AccuracyEstimate::method`] when the noise-aware parts are used.
pub const METHOD_NOISE: &str = "noise-aware: the current noise inferred from the torque \
     factors' scatter about the reference surface, through each condition's Eq. (20) line \
     fit and Eq. (28); interpolation counted above the noise it carries in quadrature and \
     the audit above its noise (the bias), and the estimate the median of the largest of \
     the networks' independent noise values with the bias on one of them";

/// Appended to [`METHOD_NOISE`] when the networks' noise and the audit's come from the
/// networks' and the reference's responses to the campaign's values ([`crate::response`]:
/// the default).
pub const METHOD_RESPONSE: &str = "the networks' noise and the audit's difference from their \
     linearized responses to the campaign's values, the audit above the median largest of \
     its noise over the probes, the bias on the probes' largest";

/// Appended to [`METHOD_NOISE`] when the networks' responses cannot be formed and their
/// noise is counted at the mean leverage of their effective parameters.
pub const METHOD_MEAN_LEVERAGE: &str = "the networks' noise at the mean leverage of their \
     effective parameters, the audit's difference nested";

/// The median of the largest of m independent |N(0, 1)|: z with (2Φ(z) − 1)^m = 1/2.
pub fn median_max_abs_normal(m: f64) -> f64 {
    let target = 0.5f64.powf(1.0 / m.max(1.0));
    let (mut lo, mut hi) = (0.0f64, 10.0f64);
    for _ in 0..100 {
        let z = 0.5 * (lo + hi);
        if libm::erf(z / std::f64::consts::SQRT_2) < target {
            lo = z;
        } else {
            hi = z;
        }
    }
    0.5 * (lo + hi)
}

/// The q-quantile of the largest of m independent |N(0, s²)| values one of which is
/// offset by b: of max(|b + s Z₀|, s max_{j=1..m−1} |Z_j|), whose distribution is
/// P(max ≤ t) = [Φ((t − b)/s) − Φ((−t − b)/s)] (2Φ(t/s) − 1)^(m−1). With s = 0 it is
/// |b|; with b = 0 and q = 1/2 it is s × [`median_max_abs_normal`]`(m)`.
pub fn offset_max_quantile(b: f64, s: f64, m: f64, q: f64) -> f64 {
    offset_max_quantile2(b, s, s, m, q)
}

/// [`offset_max_quantile`] with the offset value's sd `s_b` apart from the other
/// m − 1 values' `s`: P(max ≤ t) = [Φ((t − b)/s_b) − Φ((−t − b)/s_b)] (2Φ(t/s) − 1)^(m−1).
pub fn offset_max_quantile2(b: f64, s_b: f64, s: f64, m: f64, q: f64) -> f64 {
    let b = b.abs();
    let s_top = s_b.max(s);
    if !(s_top > 0.0) || !s_top.is_finite() {
        return b;
    }
    let phi = |x: f64| 0.5 * (1.0 + libm::erf(x / std::f64::consts::SQRT_2));
    let cdf = |t: f64| {
        let head = if s_b > 0.0 {
            phi((t - b) / s_b) - phi((-t - b) / s_b)
        } else {
            f64::from(u8::from(t >= b))
        };
        let rest = if s > 0.0 {
            (2.0 * phi(t / s) - 1.0).powf((m - 1.0).max(0.0))
        } else {
            1.0
        };
        head * rest
    };
    let (mut lo, mut hi) = (0.0f64, b + 40.0 * s_top);
    for _ in 0..200 {
        let t = 0.5 * (lo + hi);
        if cdf(t) < q {
            lo = t;
        } else {
            hi = t;
        }
    }
    0.5 * (lo + hi)
}

/// The one sd s that gives the m − 1 values whose sds are `sds` (each of them counting
/// (m − 1)/len of a value, spread evenly over the conditions) the same median largest
/// as s on all of them: t with Π_j (2Φ(t/s_j) − 1)^((m − 1)/len) = 1/2, over
/// [`median_max_abs_normal`]`(m − 1)`. With every s_j equal it is that s_j.
pub fn equivalent_sd(sds: &[f64], m: f64) -> f64 {
    let s_max = sds.iter().copied().fold(0.0, f64::max);
    if !(s_max > 0.0) || !s_max.is_finite() {
        return s_max;
    }
    let phi = |x: f64| 0.5 * (1.0 + libm::erf(x / std::f64::consts::SQRT_2));
    let w = (m - 1.0).max(1.0) / sds.len() as f64;
    let log_cdf = |t: f64| -> f64 {
        sds.iter()
            .filter(|&&s| s > 0.0)
            .map(|&s| (2.0 * phi(t / s) - 1.0).max(f64::MIN_POSITIVE).ln())
            .sum::<f64>()
            * w
    };
    let (mut lo, mut hi) = (0.0f64, 40.0 * s_max);
    for _ in 0..100 {
        let t = 0.5 * (lo + hi);
        if log_cdf(t) < 0.5f64.ln() {
            lo = t;
        } else {
            hi = t;
        }
    }
    0.5 * (lo + hi) / median_max_abs_normal((m - 1.0).max(1.0))
}

/// The bias part's spread against the truth: on noise-free campaigns the estimate
/// (then the bias alone) was 0.86–1.41 × the true worst error over 26 runs (three unit
/// sets of three ±10 % units at three seeds, one run missing; docs/lab.md), so the
/// truth lies in `[b/1.41, b/0.86]`.
pub const BIAS_BAND: (f64, f64) = (1.0 / 1.41, 1.0 / 0.86);

/// The quantiles of the noise's largest value at the band's ends.
pub const BAND_QUANTILES: (f64, f64) = (0.1, 0.9);

/// The band of the noise-aware estimate ([`AccuracyBand`]): from the 10th percentile of
/// the largest value with the bias at its low end ([`BIAS_BAND`]) and the noise σ, to
/// the 90th with the bias at its high end and the noise at the edge, `edge` × σ.
///
/// `sd_bias`: the sd of the value that carries the bias when it is not `sd`
/// ([`offset_max_quantile2`]; the networks' responses give the noise at the bias's
/// corner), None when it is.
pub fn accuracy_band(bias: f64, sd: f64, sd_bias: Option<f64>, m: f64, edge: f64) -> (f64, f64) {
    let s_b = sd_bias.unwrap_or(sd);
    (
        offset_max_quantile2(BIAS_BAND.0 * bias, s_b, sd, m, BAND_QUANTILES.0),
        offset_max_quantile2(
            BIAS_BAND.1 * bias,
            edge * s_b,
            edge * sd,
            m,
            BAND_QUANTILES.1,
        ),
    )
}

pub use gyrowheel_estimator::model::Requirement;

/// The decision on `require` (rad/s): [`Requirement::Met`] when the band's high end
/// is within it, [`Requirement::NotMet`] when its low end is over it, else
/// [`Requirement::Undecided`] (the dwell factor that would decide it from
/// [`accuracy_band`] with the noise scaled). Model files without a band decide on
/// `max` alone. The three-way rule is [`gyrowheel_estimator::model::decide_band`],
/// shared with the coupled calibration's.
pub fn decide(estimate: &AccuracyEstimate, require: f64) -> Requirement {
    let band = estimate.band;
    gyrowheel_estimator::model::decide_band(
        estimate.max,
        band.map(|b| (b.low, b.high)),
        require,
        false,
        |f| match band {
            Some(b) => accuracy_band(
                b.bias,
                f * b.sd,
                b.sd_bias.map(|s| f * s),
                b.independent,
                b.edge,
            ),
            None => (estimate.max, estimate.max),
        },
    )
}

/// The networks' smoothing of the campaign's noise, per network: its effective number
/// of parameters (the physics baseline's features + trainbr's γ) over its training
/// rows, the mean leverage of its fitted values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothing {
    /// Per network (δ_rex, δ_rey, k_tx, k_ty): effective parameters.
    pub parameters: [f64; 4],
    /// Rows the networks were trained on.
    pub n_train: usize,
}

impl Smoothing {
    /// Per network, the mean leverage p/n of its fitted values.
    pub fn mean_leverage(&self) -> [f64; 4] {
        std::array::from_fn(|k| self.parameters[k] / self.n_train.max(1) as f64)
    }
}

/// One held-out condition's fold errors ([`fold_errors`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoldError {
    /// The campaign row held out.
    pub row: usize,
    /// The scale applied to its fold's errors: [`DIRECTION_SCALE`] for a direction fold
    /// at the tilt degree its directions determine, else 2^−`gap_order`.
    pub factor: f64,
    /// The four signed single-axis rate errors of [`rate_errors`] (unscaled).
    pub error: [f64; 4],
    /// Their noise sd: the held-out value's own noise and the fold surface's
    /// prediction noise there, (1 + leverage) times the condition's noise.
    pub sd: [f64; 4],
}

/// The interpolation part's fold errors of [`noise_parts`]: each interior tilt direction
/// and spin rate of [`folds`] held out in turn, the reference surface refitted on the
/// rest (`determined`: each direction fold at the tilt degree its remaining directions
/// determine), its rate errors at the held-out conditions against the campaign's values
/// with their noise sd from `noise`. None when a fold surface is not determined.
pub fn fold_errors(
    data: &CampaignData,
    noise: &CampaignNoise,
    settings: &TrainSettings,
    determined: bool,
) -> Option<Vec<FoldError>> {
    let rate = settings.accuracy.rate;
    let scale = 0.5f64.powf(settings.accuracy.gap_order);
    let basis = reference_basis(data);
    let all: Vec<usize> = (0..data.n_rows()).collect();
    let mut out = Vec::new();
    for (label, held) in folds(data) {
        let keep: Vec<usize> = all
            .iter()
            .copied()
            .filter(|r| held.binary_search(r).is_err())
            .collect();
        let (fb, factor) = if label.starts_with("lambda=") && determined {
            let m = n_directions(data, &keep);
            (
                ChebBasis {
                    deg_xy: basis.deg_xy.min(m.saturating_sub(1)),
                    deg_z: basis.deg_z,
                },
                DIRECTION_SCALE,
            )
        } else {
            (basis, scale)
        };
        let fold = Reference::fit(data, &keep, fb)?;
        for &r in &held {
            let x = [data.phi_x[r], data.phi_y[r], data.omega_s[r]];
            let lev = fold.leverage(x);
            let t = [
                data.delta_rex[r],
                data.delta_rey[r],
                data.k_tx[r],
                data.k_ty[r],
            ];
            let v = noise.rate_var(lev.map(|l| 1.0 + l), [t[2], t[3]]);
            out.push(FoldError {
                row: r,
                factor,
                error: rate_errors(fold.predict(x), t, rate),
                sd: v.map(f64::sqrt),
            });
        }
    }
    Some(out)
}

/// The noise-aware parts of the estimate (see [`estimate_accuracy`]): the
/// interpolation part with the folds' own noise removed, the audit with the noise of
/// the difference of two smoothers removed, and the networks' noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseParts {
    /// Interpolation part, already scaled (rad/s).
    pub interp_p95: f64,
    /// Its maximum, rad/s.
    pub interp_max: f64,
    /// The networks' departure from the reference, its noise removed (95th
    /// percentile, rad/s).
    pub audit_p95: f64,
    /// Its maximum, rad/s.
    pub audit_max: f64,
    /// The departure's maximum with no noise removed, rad/s.
    pub audit_raw_max: f64,
    /// The networks' own noise: 1.96 σ at the 95th percentile of σ over the probes,
    /// and the median largest of the independent values over the probes' largest σ.
    pub noise_p95: f64,
    /// The networks' own noise at the maximum (the second figure above), rad/s.
    pub noise_max: f64,
    /// The probes' largest σ of the networks' noise.
    pub sd_max: f64,
    /// The σ of the m − 1 values that do not carry the bias ([`equivalent_sd`] of the
    /// probes' σs with the networks' responses; `sd_max` at the mean leverage).
    pub sd_eff: f64,
    /// Per axis, the campaign's current noise variance (A²).
    pub current_var: [f64; 2],
    /// m: the networks' independent values (their effective parameters, summed).
    pub independent: f64,
    /// √ of the reference surface's largest leverage at the probes over its mean
    /// (rank / rows), the largest over the four targets.
    pub edge: f64,
    /// The estimate: the median of the largest of m noise values of σ `sd_max`, one of
    /// them offset by the bias `interp_max + audit_max` ([`offset_max_quantile`]).
    pub median_max: f64,
}

/// The campaign's current noise, and what a condition's line fit of Eq. (20) passes
/// of it to δ and to k.
///
/// A noise σ_i on a test's current is a rate noise s = k σ_i per test. A condition's
/// line fit ω = k u − δ over n tests at the table rates ω_j passes s²/n to δ and
/// s² k²/Σω_j² to k (so s² ω²/Σω_j² to k u at the table rate ω: the covariance of k
/// and δ taken into the centred form, the error of Eq. (28) at ω being
/// Δk (u − ū) − (Δδ − ū Δk), u − ū = ω/k for rates symmetric about 0). The table rates
/// are taken evenly spaced over ±`accuracy.rate` (the campaign's default), so
/// Σω_j² = rate² n(n + 1)/(3(n − 1)); n from the campaign's residual rows
/// ([`CampaignData::residuals`]), else the paper's 11.
///
/// σ_i is inferred per axis from the torque factors' scatter about the reference
/// surface (its residual variance SS/(n − rank) for k_ty on the x axis, k_tx on the y
/// axis, divided by the mean of k⁴/Σω_j²): the surface fits k to 1e-9 relative on a
/// noise-free campaign, so what remains there is the tests' noise. Not from δ, where
/// the surface's lack of fit (4e-8 rad/s) would be taken for noise, nor from the
/// Eq. (20) residual RMS, which also holds the currents' second-order response to the
/// rate (about 2e-6 A-equivalent on noise-free campaigns; it is even in ω and moves
/// δ smoothly, not at random).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampaignNoise {
    /// Per axis (x, y): inferred current noise variance σ̂², A².
    pub current_var: [f64; 2],
    /// Per axis: the share of s² a condition's fit passes to δ (1/n).
    pub delta_share: [f64; 2],
    /// Per axis: the share of s² passed to k u at ω = ±rate (3(n − 1)/(n(n + 1))).
    pub slope_share: [f64; 2],
}

impl CampaignNoise {
    /// The noise of `data` from its reference surface `full` (fitted on every row).
    pub fn of(data: &CampaignData, full: &Reference, rate: f64) -> CampaignNoise {
        let var = full.residual_variance();
        let mut out = CampaignNoise {
            current_var: [0.0; 2],
            delta_share: [0.0; 2],
            slope_share: [0.0; 2],
        };
        for a in 0..2 {
            let n = if data.residuals.len() == data.n_rows() && !data.residuals.is_empty() {
                let s: usize = data
                    .residuals
                    .iter()
                    .map(|f| if a == 0 { f.n_x } else { f.n_y })
                    .sum();
                (s as f64 / data.residuals.len() as f64).max(2.0)
            } else {
                11.0
            };
            let sum_w2 = rate * rate * n * (n + 1.0) / (3.0 * (n - 1.0));
            let k = if a == 0 { &data.k_ty } else { &data.k_tx };
            let k4 = k.iter().map(|k| k.powi(4)).sum::<f64>() / k.len().max(1) as f64;
            let vk = if a == 0 { var[3] } else { var[2] };
            out.current_var[a] = if k4 > 0.0 { vk * sum_w2 / k4 } else { 0.0 };
            out.delta_share[a] = 1.0 / n;
            out.slope_share[a] = 3.0 * (n - 1.0) / (n * (n + 1.0));
        }
        out
    }

    /// The variances of the four single-axis rate errors of [`rate_errors`] (x at
    /// −rate, +rate; y at −rate, +rate) of coefficients that carry the campaign's
    /// noise with leverage `lev` (per target, per unit noise variance of a
    /// condition's own values; 1 for a campaign value itself), at torque factors
    /// (k_tx, k_ty) = `k`.
    pub fn rate_var(&self, lev: [f64; 4], k: [f64; 2]) -> [f64; 4] {
        // x axis: δ_rex (0), k_ty (3), k = k_ty; y axis: δ_rey (1), k_tx (2), k = k_tx.
        let vx = k[1]
            * k[1]
            * self.current_var[0]
            * (self.delta_share[0] * lev[0] + self.slope_share[0] * lev[3]);
        let vy = k[0]
            * k[0]
            * self.current_var[1]
            * (self.delta_share[1] * lev[1] + self.slope_share[1] * lev[2]);
        [vx, vx, vy, vy]
    }
}

/// The bias of a fold error of magnitude `f` whose noise alone reaches `reach` (z_f σ):
/// (f² − reach²)^½, 0 below it. Right in both limits of the interpolation part: a
/// bias far above the noise is kept nearly whole (f − reach²/(2f)), where the linear
/// removal f − reach took a whole z_f σ ≈ 3.3 σ from it (measured against noise-free
/// twins: the noise at the fold value that carries the bias is +0.8 to +3.5 σ, so the
/// linear removal left 0.16–1.01e-6 of a 1.29e-6 rad/s bias, docs/lab.md), and a value
/// the noise alone reaches counts nothing. Between, a noise value at t σ above the
/// median largest leaves (t² − z_f²)^½ σ (t = 4.5: 3.1 σ).
pub fn interp_removal(f: f64, reach: f64) -> f64 {
    let d = f * f - reach * reach;
    if d.is_nan() {
        // a broken fold is never a silent pass
        f64::NAN
    } else {
        d.max(0.0).sqrt()
    }
}

/// The noise-aware parts of the estimate of networks whose values at the [`probes`]
/// are `at_probes` and whose smoothing is `sm`, with the campaign's noise `noise`;
/// `determined`: the direction folds at the tilt degree their directions determine
/// (scaled by [`DIRECTION_SCALE`]), else at the reference's (scaled by
/// 2^−gap_order). None when a surface is not determined.
pub fn noise_parts(
    data: &CampaignData,
    at_probes: &[[f64; 4]],
    sm: Smoothing,
    local: Option<&[ResponseLeverage]>,
    noise: &CampaignNoise,
    settings: &TrainSettings,
    determined: bool,
) -> Option<NoiseParts> {
    let rate = settings.accuracy.rate;
    let all: Vec<usize> = (0..data.n_rows()).collect();
    let full = Reference::fit(data, &all, reference_basis(data))?;
    // Interpolation: each fold error f = b + η, η the held-out value's own noise and
    // the fold surface's prediction noise there (independent: the fold does not see
    // the held-out row), of variance (1 + leverage) times the condition's noise. b is
    // counted by how far |f| exceeds what the noise alone reaches over the pooled
    // errors, z_f σ (z_f the median largest of their independent values, one per
    // held-out condition and axis), in quadrature: (f² − z_f² σ²)^½
    // ([`interp_removal`]).
    let pooled_f: Vec<(f64, f64, f64)> = fold_errors(data, noise, settings, determined)?
        .into_iter()
        .flat_map(|e| (0..4).map(move |i| (e.factor, e.error[i].abs(), e.sd[i])))
        .collect();
    let z_f = median_max_abs_normal(pooled_f.len() as f64 / 2.0);
    let mut interp: Vec<f64> = pooled_f
        .iter()
        .map(|&(factor, f, sd)| factor * interp_removal(f, z_f * sd))
        .collect();
    interp.sort_by(f64::total_cmp);
    // Audit and the networks' noise: the reference's prediction noise at x has
    // leverage lev(x); a network of p effective parameters on n rows averages the
    // noise over many conditions, its fitted values' mean leverage p/n. The audit
    // counts |net − ref| by how far it exceeds the median largest of the difference's
    // noise: with the responses, over the probes' values, two per probe (each axis's
    // ±rate pair counted once; measured against the noise-free twins the difference's
    // largest over the probes is 3.4–18 of its sd, median 4.7, docs/lab.md), else
    // over the reference's independent values (its rank, per target), as the nested
    // model counts them.
    let rank = full.rank();
    let g = sm.mean_leverage();
    let xs = probes(data);
    let z_a = if local.is_some() {
        median_max_abs_normal(2.0 * xs.len() as f64)
    } else {
        median_max_abs_normal(rank.iter().sum::<usize>() as f64)
    };
    if xs.len() != at_probes.len() || local.is_some_and(|l| l.len() != xs.len()) {
        return None;
    }
    let mut audit = Vec::with_capacity(4 * xs.len());
    let mut audit_raw = Vec::with_capacity(4 * xs.len());
    let mut sd = Vec::with_capacity(4 * xs.len());
    // The edge: the reference's rate noise at a probe over what its mean leverage
    // (rank / rows, per target) would give there, the largest over the probes.
    let n_rows = data.n_rows().max(1) as f64;
    let lev_mean: [f64; 4] = std::array::from_fn(|k| rank[k] as f64 / n_rows);
    let mut edge2 = 1.0f64;
    for (j, (x, &p)) in xs.into_iter().zip(at_probes).enumerate() {
        let r = full.predict(x);
        let lev = full.leverage(x);
        let d = rate_errors(p, r, rate);
        let vr = noise.rate_var(lev, [r[2], r[3]]);
        let vm = noise.rate_var(lev_mean, [r[2], r[3]]);
        for i in 0..4 {
            if vm[i] > 0.0 {
                edge2 = edge2.max(vr[i] / vm[i]);
            }
        }
        // The networks' noise and the difference's: from their responses where given
        // ([`crate::response`]), else the mean leverage and the nested model vr − vn.
        let (vn, vd) = match local {
            Some(l) => (
                noise.rate_var(l[j].network, [r[2], r[3]]),
                noise.rate_var(l[j].difference, [r[2], r[3]]),
            ),
            None => {
                let vn = noise.rate_var(g, [r[2], r[3]]);
                (vn, std::array::from_fn(|i| (vr[i] - vn[i]).abs()))
            }
        };
        audit.extend((0..4).map(|i| (d[i].abs() - z_a * vd[i].sqrt()).max(0.0)));
        audit_raw.extend(d.iter().map(|v| v.abs()));
        sd.extend(vn.iter().map(|v| v.sqrt()));
    }
    audit.sort_by(f64::total_cmp);
    audit_raw.sort_by(f64::total_cmp);
    sd.sort_by(f64::total_cmp);
    let m: f64 = sm.parameters.iter().sum();
    let interp_max = interp.last().copied().unwrap_or(f64::NAN);
    let audit_max = audit.last().copied().unwrap_or(f64::NAN);
    let sd_max = sd.last().copied().unwrap_or(f64::NAN);
    let bias = interp_max + audit_max;
    // With the responses the noise differs from probe to probe: the bias sits on a
    // value of the probes' largest sd (the corners, where both are largest), the
    // other values count with the one sd that gives their own median largest
    // ([`equivalent_sd`]), and the band's edge is √ of the largest sd over that one.
    // Without, every value has the mean leverage's sd and the edge is the
    // reference's largest leverage over its mean, to the power 1/4.
    let (median_max, sd_eff, edge) = if local.is_some() {
        let s_eff = equivalent_sd(&sd, m);
        let edge = if s_eff > 0.0 {
            (sd_max / s_eff).sqrt().max(1.0)
        } else {
            1.0
        };
        (
            offset_max_quantile2(bias, sd_max, s_eff, m, 0.5),
            s_eff,
            edge,
        )
    } else {
        (
            offset_max_quantile(bias, sd_max, m, 0.5),
            sd_max,
            edge2.sqrt().sqrt().max(1.0),
        )
    };
    Some(NoiseParts {
        independent: m,
        edge,
        median_max,
        sd_eff,
        interp_p95: quantile(&interp, 0.95),
        interp_max,
        audit_p95: quantile(&audit, 0.95),
        audit_max,
        audit_raw_max: audit_raw.last().copied().unwrap_or(f64::NAN),
        noise_p95: 1.96 * quantile(&sd, 0.95),
        noise_max: median_max_abs_normal(m) * sd_eff,
        sd_max,
        current_var: noise.current_var,
    })
}

/// The accuracy estimate of trained networks from the calibration data alone, with no
/// retraining and no random numbers.
///
/// The networks' error at an off-grid condition x is the sum of two parts,
/// e_net(x) = [ref(x) − truth(x)] + [net(x) − ref(x)], where ref is the [`Reference`]
/// model of the same campaign:
/// * the first, the error any smooth model of this grid makes between its grid
///   values (on the paper's grid it is common to the networks and the reference, and
///   dominated by the gaps between the five tilt directions), is estimated by
///   cross-validating the reference: each interior direction and each interior spin
///   rate held out in turn, the held-out conditions' predicted δ, k turned into rate
///   errors through Eq. (28) at ±`rate` against the campaign's values, scaled by
///   2^−`gap_order` (a fold doubles the gap; error ∝ gap^p);
/// * the second is known exactly wherever it is evaluated: the networks against the
///   reference at the [`probes`], through Eq. (28) at ±`rate`.
///
/// The estimate is the sum of the two (p95 with p95, max with max): the bound
/// |e_net| ≤ |e_ref| + |net − ref|. A collapsed or badly interpolating network shows
/// in the second part whatever the first.
pub fn estimate_accuracy(
    data: &CampaignData,
    training: &crate::paper::PaperTraining,
    settings: &TrainSettings,
) -> Result<AccuracyEstimate, GaannError> {
    data.check()?;
    let at_probes: Vec<[f64; 4]> = probes(data)
        .into_iter()
        .map(|x| {
            std::array::from_fn(|k| {
                predict_target(&training.networks[k], &training.baselines[k], k, x)
            })
        })
        .collect();
    // The noise-aware parts ([`noise_parts`]) replace the sum where smaller: on a
    // noise-free campaign they are the same sum (docs/lab.md). The networks' noise and
    // the audit's difference come from their linearized responses to the campaign's
    // values ([`crate::response`]); where those cannot be formed, from the networks'
    // mean leverage.
    let all: Vec<usize> = (0..data.n_rows()).collect();
    let local = Reference::fit(data, &all, reference_basis(data))
        .and_then(|full| crate::response::response_leverage(data, training, &full, &probes(data)));
    estimate_accuracy_at_probes(
        data,
        &at_probes,
        Some(smoothing_of(training)),
        local.as_deref(),
        settings,
    )
}

/// The networks' [`Smoothing`] of a training: per network the physics baseline's
/// features + trainbr's γ, over the training rows.
pub fn smoothing_of(training: &crate::paper::PaperTraining) -> Smoothing {
    Smoothing {
        parameters: std::array::from_fn(|k| {
            training.networks[k].training.gamma + training.baselines[k].len() as f64
        }),
        n_train: training.split.train.len(),
    }
}

/// [`estimate_accuracy`] from the kept networks' (δ_rex, δ_rey, k_tx, k_ty) at the
/// [`probes`] of `data` (in their order) rather than from the networks themselves.
/// With `smoothing` (the networks' [`Smoothing`]) the noise-aware sum of
/// [`noise_parts`] replaces the estimate where it is smaller (the default, as
/// [`estimate_accuracy`] calls it: docs/lab.md); with None the sum without it (the
/// estimate before the noise-aware default). `local`: the networks' and the
/// reference's responses at the probes ([`crate::response::response_leverage`], as
/// [`estimate_accuracy`] passes them), None for the mean leverage.
pub fn estimate_accuracy_at_probes(
    data: &CampaignData,
    at_probes: &[[f64; 4]],
    smoothing: Option<Smoothing>,
    local: Option<&[ResponseLeverage]>,
    settings: &TrainSettings,
) -> Result<AccuracyEstimate, GaannError> {
    data.check()?;
    let acc = &settings.accuracy;
    let rate = acc.rate;
    let bad = |why: &str| GaannError::setting("accuracy", "reference surface", why);
    let folds = folds(data);
    if folds.is_empty() {
        return Err(bad(
            "the grid has fewer than 3 tilt directions and fewer than 3 spin rates: nothing interior to hold out",
        ));
    }
    let all: Vec<usize> = (0..data.n_rows()).collect();
    let basis = reference_basis(data);
    let full = Reference::fit(data, &all, basis)
        .ok_or_else(|| bad("the campaign does not determine the reference surface (too few or degenerate conditions)"))?;
    let t_of = |r: usize| {
        [
            data.delta_rex[r],
            data.delta_rey[r],
            data.k_tx[r],
            data.k_ty[r],
        ]
    };
    let mut pooled = Vec::new();
    let mut records = Vec::with_capacity(folds.len());
    for (label, held) in &folds {
        let keep: Vec<usize> = all
            .iter()
            .copied()
            .filter(|r| held.binary_search(r).is_err())
            .collect();
        let reference = Reference::fit(data, &keep, basis).ok_or_else(|| {
            bad(&format!(
                "with {label} held out the rest does not determine the reference surface"
            ))
        })?;
        let mut errs = Vec::with_capacity(4 * held.len());
        for &r in held {
            let x = [data.phi_x[r], data.phi_y[r], data.omega_s[r]];
            errs.extend(
                rate_errors(reference.predict(x), t_of(r), rate)
                    .iter()
                    .map(|e| e.abs()),
            );
        }
        errs.sort_by(f64::total_cmp);
        records.push(FoldRecord {
            held_out: label.clone(),
            n_held_out: held.len(),
            p95: quantile(&errs, 0.95),
            max: errs.last().copied().unwrap_or(f64::NAN),
            collapsed_restarts: 0,
        });
        pooled.extend(errs);
    }
    pooled.sort_by(f64::total_cmp);
    let scale = 0.5f64.powf(acc.gap_order);
    let mut raw_p95 = quantile(&pooled, 0.95);
    let mut raw_max = pooled.last().copied().unwrap_or(f64::NAN);
    let mut method = METHOD.to_string();
    // The same folds with each direction fold's surface at the tilt degree its
    // remaining directions determine (module docs: noise in the campaign). Used when
    // it gives the smaller interpolation part, which on a noise-free campaign it
    // does not (the estimate is then unchanged).
    if let Some(d) = determined_folds(data, &folds, basis, rate, scale) {
        if d.max < raw_max {
            raw_p95 = d.p95;
            raw_max = d.max;
            records = d.records;
            method = format!(
                "{METHOD_DETERMINED} (tilt degree {} in the direction folds)",
                d.deg_xy
            );
        }
    }
    // The networks against the reference.
    let mut audit = Vec::new();
    let xs = probes(data);
    if xs.len() != at_probes.len() {
        return Err(bad(
            "the networks' values do not match the probe conditions",
        ));
    }
    for (x, &p) in xs.into_iter().zip(at_probes) {
        audit.extend(
            rate_errors(p, full.predict(x), rate)
                .iter()
                .map(|e| e.abs()),
        );
    }
    audit.sort_by(f64::total_cmp);
    let audit_p95 = quantile(&audit, 0.95);
    // NaN (a broken network) sorts last and makes the max NaN: never a silent pass.
    let audit_max = audit.last().copied().unwrap_or(f64::NAN);
    let determined = method.starts_with(METHOD_DETERMINED);
    let mut p95 = scale * raw_p95 + audit_p95;
    let mut max = scale * raw_max + audit_max;
    let noise = CampaignNoise::of(data, &full, rate);
    let mut band = None;
    if let Some(np) = smoothing
        .and_then(|sm| noise_parts(data, at_probes, sm, local, &noise, settings, determined))
    {
        // The noise-aware sum counts the campaign's noise once (through the networks'
        // smoothing) where the parts above count it in each; with negligible noise the
        // two agree, and the smaller is kept (so a noise-free campaign's estimate is
        // the one measured before).
        // The largest error is the median of the largest of the networks' noise
        // values with the bias on one of them ([`offset_max_quantile`]): the bias and
        // the noise's own largest value seldom fall on the same condition, so their
        // sum (the estimate before) overstated it by up to 3.6x at σ = 1e-4 A.
        let m = np.median_max;
        if m < max {
            max = m;
            p95 = p95.min(np.interp_p95 + np.audit_p95 + np.noise_p95);
            method = format!("{method}; {METHOD_NOISE}");
            let how = if local.is_some() {
                METHOD_RESPONSE
            } else {
                METHOD_MEAN_LEVERAGE
            };
            method = format!("{method}; {how}");
            let bias = np.interp_max + np.audit_max;
            let sd_bias = local.is_some().then_some(np.sd_max);
            let (low, high) = accuracy_band(bias, np.sd_eff, sd_bias, np.independent, np.edge);
            band = Some(AccuracyBand {
                bias,
                sd: np.sd_eff,
                sd_bias,
                independent: np.independent,
                edge: np.edge,
                current_sigma: np.current_var.map(f64::sqrt),
                low,
                high,
            });
        }
    }
    Ok(AccuracyEstimate {
        method,
        rate,
        p95,
        max,
        raw_p95,
        raw_max,
        gap_order: acc.gap_order,
        n_errors: pooled.len(),
        ga_generations: 0,
        restarts: 0,
        folds: records,
        audit_p95,
        audit_max,
        n_probes: audit.len() / 4,
        reference: format!(
            "Chebyshev deg_xy {} deg_z {} with the physics baseline's features",
            basis.deg_xy, basis.deg_z
        ),
        band,
    })
}

/// The accuracy estimate `settings.accuracy.method` names, for the training
/// `training` of `data` under master seed `seed`: [`estimate_accuracy`] (the reference
/// surface) or [`estimate_accuracy_retrain`] (fold networks; `observer` gets their
/// [`Event::Fold`]s). What `cargo xtask train` and the Python package's `train()` both
/// run, so that their model files are the same bit for bit.
pub fn estimate_accuracy_by_method(
    data: &CampaignData,
    training: &crate::paper::PaperTraining,
    settings: &TrainSettings,
    seed: u64,
    observer: &dyn Observer,
) -> Result<AccuracyEstimate, GaannError> {
    match settings.accuracy.method {
        crate::settings::AccuracyMethod::Reference => estimate_accuracy(data, training, settings),
        crate::settings::AccuracyMethod::Retrain => {
            estimate_accuracy_retrain(data, settings, seed, observer)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn campaign_noise_is_inferred_from_the_torque_factors_and_is_nil_when_clean() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let rate = 0.05;
        let clean = crate::paper::synthetic_campaign();
        let all: Vec<usize> = (0..clean.n_rows()).collect();
        let full = Reference::fit(&clean, &all, reference_basis(&clean)).unwrap();
        let n0 = CampaignNoise::of(&clean, &full, rate);
        // noise-free: far below any current noise of interest (1e-7 A)
        assert!(n0.current_var.iter().all(|v| v.sqrt() < 1e-7), "{n0:?}");
        // k carrying the Eq. (20) noise of σ_i = 1e-5 A over 11 tests evenly in ±rate:
        // se(k) = s k/√Σω², s = k σ_i
        let sigma = 1e-5;
        let sum_w2 = rate * rate * 11.0 * 12.0 / 30.0;
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(7);
        let mut noisy = clean.clone();
        for k in noisy.k_tx.iter_mut().chain(noisy.k_ty.iter_mut()) {
            let z: f64 = StandardNormal.sample(&mut rng);
            *k += *k * *k * sigma / sum_w2.sqrt() * z;
        }
        let full = Reference::fit(&noisy, &all, reference_basis(&noisy)).unwrap();
        let n1 = CampaignNoise::of(&noisy, &full, rate);
        for v in n1.current_var {
            assert!((v.sqrt() / sigma - 1.0).abs() < 0.15, "{n1:?}");
        }
        assert!((n1.delta_share[0] - 1.0 / 11.0).abs() < 1e-12);
        assert!((n1.slope_share[0] - 30.0 / 132.0).abs() < 1e-12);
    }

    #[test]
    fn the_interpolation_removal_keeps_a_large_bias_and_counts_noise_alone_as_nothing() {
        // m unit-sd values, one offset by b; the removal's largest with the reach
        // z σ, z the median largest of m, over 201 draws: its median against b.
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let m = 373;
        let z = median_max_abs_normal(m as f64);
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(11);
        let mut median_of = |b: f64, linear: bool| {
            let mut best: Vec<f64> = (0..201)
                .map(|_| {
                    (0..m)
                        .map(|j| {
                            let e: f64 = StandardNormal.sample(&mut rng);
                            let f = (if j == 0 { b } else { 0.0 } + e).abs();
                            if linear {
                                (f - z).max(0.0)
                            } else {
                                interp_removal(f, z)
                            }
                        })
                        .fold(0.0, f64::max)
                })
                .collect();
            best.sort_by(f64::total_cmp);
            best[100]
        };
        // a bias far above the noise: kept within 0.6 σ (the linear removal lost z σ)
        let big = median_of(10.0, false);
        assert!((big - 10.0).abs() < 0.6, "{big}");
        assert!(median_of(10.0, true) < 10.0 - 0.8 * z);
        // no bias: the median largest is the noise's own, which counts nothing
        let none = median_of(0.0, false);
        assert!(none < 0.5, "{none}");
        // the limits of the formula itself
        assert!((interp_removal(100.0, 3.0) - (100.0 - 0.045)).abs() < 1e-3);
        assert_eq!(interp_removal(3.0, 3.0), 0.0);
        assert_eq!(interp_removal(2.0, 3.0), 0.0);
        assert!(interp_removal(f64::NAN, 3.0).is_nan());
    }

    #[test]
    fn fold_errors_carry_the_noise_their_sd_says() {
        // A second way to the fold errors' sd: the same campaign with and without
        // Eq. (20) noise of σ_i per test mean (11 tests evenly in ±rate), the folds'
        // response (noisy − clean, at the same held-out rows) in units of the sd
        // `fold_errors` gives it has an RMS near 1 (0.92–1.07 on the saved runs of
        // docs/lab.md). Not exactly 1: the leverage takes each target's noise as even
        // over the rows, where it scales with k per row (1.03 and 0.87 here).
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let settings = TrainSettings::default();
        let rate = settings.accuracy.rate;
        let clean = crate::paper::synthetic_campaign();
        let all: Vec<usize> = (0..clean.n_rows()).collect();
        let sigma = 1e-5;
        let n = 11.0;
        let sum_w2 = rate * rate * n * (n + 1.0) / (3.0 * (n - 1.0));
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(11);
        let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
        let mut noisy = clean.clone();
        for r in 0..noisy.n_rows() {
            // x axis: δ_rex with k_ty; y axis: δ_rey with k_tx (s = k σ_i per test)
            let (kx, ky) = (clean.k_ty[r], clean.k_tx[r]);
            noisy.delta_rex[r] += kx * sigma / n.sqrt() * z();
            noisy.k_ty[r] += kx * kx * sigma / sum_w2.sqrt() * z();
            noisy.delta_rey[r] += ky * sigma / n.sqrt() * z();
            noisy.k_tx[r] += ky * ky * sigma / sum_w2.sqrt() * z();
        }
        let full = Reference::fit(&noisy, &all, reference_basis(&noisy)).unwrap();
        let noise = CampaignNoise::of(&noisy, &full, rate);
        for determined in [true, false] {
            let fn_ = fold_errors(&noisy, &noise, &settings, determined).unwrap();
            let fc = fold_errors(&clean, &noise, &settings, determined).unwrap();
            assert_eq!(fn_.len(), fc.len());
            let (mut q, mut m) = (0.0, 0.0);
            for (a, b) in fn_.iter().zip(&fc) {
                assert_eq!(a.row, b.row);
                for i in 0..4 {
                    q += ((a.error[i] - b.error[i]) / a.sd[i]).powi(2);
                    m += 1.0;
                }
            }
            let rms = (q / m).sqrt();
            assert!(
                (0.8..1.25).contains(&rms),
                "determined {determined}: RMS {rms}"
            );
        }
    }

    #[test]
    fn median_largest_of_one_is_the_quartile_and_grows_with_m() {
        // m = 1: the median of |Z| is Φ⁻¹(0.75) = 0.674490 (tables).
        assert!((median_max_abs_normal(1.0) - 0.674_490).abs() < 1e-5);
        let z100 = median_max_abs_normal(100.0);
        // (2Φ(z) − 1)^100 = 1/2: 2Φ(z) − 1 = 0.993092, z = 2.70127 (computed independently).
        assert!((z100 - 2.701_27).abs() < 1e-4, "{z100}");
        assert!(median_max_abs_normal(1000.0) > z100);
    }

    #[test]
    fn the_offset_largest_meets_its_limits() {
        // No noise: the bias itself.
        assert_eq!(offset_max_quantile(1.5e-6, 0.0, 200.0, 0.5), 1.5e-6);
        // No bias: the median largest of m |N(0, s²)|.
        let s = 3e-7;
        let z = median_max_abs_normal(150.0);
        assert!((offset_max_quantile(0.0, s, 150.0, 0.5) / (s * z) - 1.0).abs() < 1e-9);
        // m = 1: the quantiles of a folded normal |b + sZ|; at b = 0 the median is
        // Φ⁻¹(0.75) s, the 90th percentile Φ⁻¹(0.95) s = 1.644854 s (tables).
        assert!((offset_max_quantile(0.0, 1.0, 1.0, 0.9) - 1.644_854).abs() < 1e-5);
        // A bias far above the noise: b + s Φ⁻¹(q) (one value decides the largest).
        let q90 = offset_max_quantile(1.0, 1e-3, 100.0, 0.9);
        assert!((q90 - (1.0 + 1e-3 * 1.281_552)).abs() < 1e-7, "{q90}");
        // Between the two: above each, below their sum (the estimate before).
        let (b, s, m) = (1.2e-6, 4e-7, 150.0);
        let med = offset_max_quantile(b, s, m, 0.5);
        assert!(med > b && med > s * z && med < b + s * z, "{med}");
        // Monotone in q.
        assert!(offset_max_quantile(b, s, m, 0.1) < med);
        assert!(offset_max_quantile(b, s, m, 0.9) > med);
    }

    #[test]
    fn unequal_sds_reduce_to_equal_ones_and_the_bias_value_decides_when_far_above() {
        // One sd among many: the equivalent sd is that sd, whatever the count.
        let s = 3e-7;
        for m in [2.0, 40.0, 150.0] {
            let e = equivalent_sd(&vec![s; 500], m);
            assert!((e / s - 1.0).abs() < 1e-9, "{m}: {e}");
        }
        // A few values of twice the sd count for more than their share of the rest.
        let mut sds = vec![s; 500];
        sds[..25].fill(2.0 * s);
        let e = equivalent_sd(&sds, 150.0);
        assert!(e > s && e < 2.0 * s, "{e}");
        // The same sd on the bias value: offset_max_quantile.
        let (b, m) = (1.2e-6, 150.0);
        for q in [0.1, 0.5, 0.9] {
            let a = offset_max_quantile2(b, s, s, m, q);
            assert_eq!(a, offset_max_quantile(b, s, m, q));
        }
        // A bias far above both: b + s_b Φ⁻¹(q), the other values' sd irrelevant.
        let q90 = offset_max_quantile2(1.0, 1e-3, 1e-4, 100.0, 0.9);
        assert!((q90 - (1.0 + 1e-3 * 1.281_552)).abs() < 1e-7, "{q90}");
        // No bias and a bias value of larger sd: above the equal-sd median largest.
        let z = median_max_abs_normal(m);
        let med = offset_max_quantile2(0.0, 3.0 * s, s, m, 0.5);
        assert!(med > s * z && med < 3.0 * s * z, "{med}");
    }

    fn banded(bias: f64, sd: f64) -> AccuracyEstimate {
        let (m, edge) = (150.0, 1.9);
        let (low, high) = accuracy_band(bias, sd, None, m, edge);
        AccuracyEstimate {
            max: offset_max_quantile(bias, sd, m, 0.5),
            band: Some(AccuracyBand {
                bias,
                sd,
                independent: m,
                edge,
                sd_bias: None,
                current_sigma: [0.0; 2],
                low,
                high,
            }),
            ..AccuracyEstimate::default()
        }
    }

    #[test]
    fn a_requirement_is_met_refused_or_left_undecided_by_the_band() {
        // Clean: the band is the bias' own spread.
        let clean = banded(1.4e-6, 0.0);
        let b = clean.band.unwrap();
        assert!((b.low - 1.4e-6 * BIAS_BAND.0).abs() < 1e-18);
        assert!((b.high - 1.4e-6 * BIAS_BAND.1).abs() < 1e-18);
        assert_eq!(decide(&clean, 2e-6), Requirement::Met);
        assert_eq!(decide(&clean, 0.5e-6), Requirement::NotMet);
        // Across the band with no noise to remove: no dwell decides it.
        assert_eq!(
            decide(&clean, 1.5e-6),
            Requirement::Undecided { dwell: None }
        );
        // Noisy: undecided, and the dwell it names decides it.
        let noisy = banded(1.3e-6, 4e-7);
        let Requirement::Undecided { dwell: Some(f) } = decide(&noisy, 2e-6) else {
            panic!("{:?}", decide(&noisy, 2e-6));
        };
        assert!(f > 1.0, "{f}");
        let longer = banded(1.3e-6, 4e-7 / f.sqrt() * (1.0 - 1e-9));
        assert_eq!(decide(&longer, 2e-6), Requirement::Met);
        // Not a number: refused. Without a band (older files): the estimate alone.
        let nan = AccuracyEstimate {
            max: f64::NAN,
            ..banded(1.3e-6, 4e-7)
        };
        assert_eq!(decide(&nan, 2e-6), Requirement::NotMet);
        let old = AccuracyEstimate {
            max: 1.9e-6,
            ..AccuracyEstimate::default()
        };
        assert_eq!(decide(&old, 2e-6), Requirement::Met);
        assert_eq!(decide(&old, 1.8e-6), Requirement::NotMet);
    }

    #[test]
    fn leverages_on_the_fitted_rows_sum_to_the_rank_and_clean_rates_carry_no_noise() {
        let d = crate::paper::synthetic_campaign();
        let rows: Vec<usize> = (0..d.n_rows()).collect();
        let r = Reference::fit(&d, &rows, reference_basis(&d)).unwrap();
        let rank = r.rank();
        let sums: [f64; 4] = std::array::from_fn(|k| {
            rows.iter()
                .map(|&i| r.leverage([d.phi_x[i], d.phi_y[i], d.omega_s[i]])[k])
                .sum()
        });
        for k in 0..4 {
            // The trace of the hat matrix is the rank of the fit.
            assert!(
                (sums[k] - rank[k] as f64).abs() < 1e-3,
                "{k}: {sums:?} {rank:?}"
            );
        }
        let v = rate_noise_var([1e-3, -1e-3, 0.06, 0.05], [0.0; 4], 0.05);
        assert_eq!(v, [0.0; 4]);
        // x axis at +rate: var δ_rex + i_y² var k_ty, i_y = −(0.05 + 1e-3)/0.05.
        let v = rate_noise_var([1e-3, -1e-3, 0.06, 0.05], [1.0, 0.0, 0.0, 4.0], 0.05);
        let i_y = -(0.05 + 1e-3) / 0.05;
        assert!((v[1] - (1.0 + 4.0 * i_y * i_y)).abs() < 1e-12);
        assert_eq!(v[2], 0.0);
    }
}
