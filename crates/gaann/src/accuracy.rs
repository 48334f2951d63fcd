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
use crate::observer::{Event, NoObserver, Observer};
use crate::paper::{derive_seed, fit_parts, predict_target, CampaignData};
use crate::settings::TrainSettings;
use gyrowheel_estimator::model::{AccuracyEstimate, FoldRecord};

/// Stream index base of the fold trainings in [`derive_seed`].
pub const FOLD_STREAM: u64 = 2_000;

/// Method text recorded in [`AccuracyEstimate::method`].
pub const METHOD: &str =
    "leave-one-direction-out + leave-one-spin-rate-out (interior grid values), Eq. (28) at ±rate";

/// Distinct values of `v` (sorted), merging values closer than `tol`.
fn distinct(mut v: Vec<f64>, tol: f64) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::new();
    for x in v {
        if out.last().is_none_or(|&l| x - l > tol) {
            out.push(x);
        }
    }
    out
}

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
pub fn estimate_accuracy(
    data: &CampaignData,
    settings: &TrainSettings,
    seed: u64,
    observer: &mut (dyn Observer + Send),
) -> Result<AccuracyEstimate, GaannError> {
    settings.check()?;
    data.validate()?;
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
        let (_, baselines, nets) = fit_parts(
            &reduced,
            &checked,
            derive_seed(seed, FOLD_STREAM + f as u64),
            &mut NoObserver,
        )?;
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
        observer.observe(
            0,
            &Event::Fold {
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
        method: METHOD.to_string(),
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
    })
}
