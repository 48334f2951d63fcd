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
use gyrowheel_estimator::baseline::{self, BaselineKind};
use gyrowheel_estimator::coupled::ChebBasis;
use gyrowheel_estimator::model::{AccuracyEstimate, Envelope, FoldRecord};
use nalgebra::{DMatrix, DVector};

/// Stream index base of the fold trainings in [`derive_seed`].
pub const FOLD_STREAM: u64 = 2_000;

/// Method text recorded in [`AccuracyEstimate::method`] by [`estimate_accuracy_retrain`].
pub const METHOD_RETRAIN: &str =
    "leave-one-direction-out + leave-one-spin-rate-out (interior grid values), Eq. (28) at ±rate";

/// Method text recorded in [`AccuracyEstimate::method`] by [`estimate_accuracy`].
pub const METHOD: &str = "reference surface: leave-one-direction-out + leave-one-spin-rate-out \
     of a Chebyshev surface over the physics baseline, scaled by 2^-gap_order, plus the \
     networks' largest departure from the surface, Eq. (28) at ±rate";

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
pub fn estimate_accuracy_retrain(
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
        let (_, baselines, trained) = fit_parts(
            &reduced,
            &checked,
            derive_seed(seed, FOLD_STREAM + f as u64),
            &mut NoObserver,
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

/// Chebyshev degrees of the reference surface: T_a(x) T_b(y) T_c(z), a + b ≤ 4, c ≤ 3
/// (60 terms; on the paper's grid of 287 conditions, 33 tilt points per spin rate
/// remain when a direction is held out).
pub const REFERENCE_BASIS: ChebBasis = ChebBasis {
    deg_xy: 4,
    deg_z: 3,
};

/// The reference basis for a campaign: [`REFERENCE_BASIS`], its degree in ωs capped at
/// (distinct spin rates − 1) and its degree in the tilt at what the distinct tilt
/// points carry ((d + 1)(d + 2)/2 ≤ their number − 1), so that a small grid gets a
/// smaller surface rather than an underdetermined one.
pub fn reference_basis(data: &CampaignData) -> ChebBasis {
    let n = data.n_rows();
    let smax = data.omega_s.iter().cloned().fold(0.0, f64::max);
    let spins = distinct(data.omega_s.clone(), 1e-9 * smax.max(1.0)).len();
    let mut tilts: Vec<(f64, f64)> = (0..n).map(|r| (data.phi_x[r], data.phi_y[r])).collect();
    tilts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    tilts.dedup_by(|a, b| (a.0 - b.0).abs() <= 1e-12 && (a.1 - b.1).abs() <= 1e-12);
    let mut deg_xy = REFERENCE_BASIS.deg_xy;
    while deg_xy > 0 && (deg_xy + 1) * (deg_xy + 2) / 2 > tilts.len().saturating_sub(1) {
        deg_xy -= 1;
    }
    ChebBasis {
        deg_xy,
        deg_z: REFERENCE_BASIS.deg_z.min(spins.saturating_sub(1)),
    }
}

/// A second model of the same campaign, used to audit the networks: each target is
/// fitted by one linear least-squares problem over the physics baseline's features
/// ([`gyrowheel_estimator::baseline`]) together with a Chebyshev surface
/// ([`REFERENCE_BASIS`]) in the normalized inputs (minimum-norm solution by SVD: the
/// two sets share their constant and linear-in-ωs directions). It has no random start
/// and no training: it is the same for every seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    basis: ChebBasis,
    tilt_max: f64,
    spin_mid: f64,
    spin_half: f64,
    /// Per target: the baseline features' coefficients, then the surface's.
    coef: Vec<Vec<f64>>,
}

impl Reference {
    /// Fits the reference on the rows `rows` of `data`; the input scaling comes from
    /// all of `data` (the grid's envelope). None when the rows do not determine it.
    pub fn fit(data: &CampaignData, rows: &[usize], basis: ChebBasis) -> Option<Reference> {
        Self::fit_truncated(data, rows, basis, 1e-12)
    }

    /// [`Reference::fit`] with the singular values below `rcond` × the largest left
    /// out of the least-squares solve (truncated SVD; `fit` uses 1e-12, round-off).
    pub fn fit_truncated(
        data: &CampaignData,
        rows: &[usize],
        basis: ChebBasis,
        rcond: f64,
    ) -> Option<Reference> {
        let n = data.n_rows();
        let tilt_max = (0..n)
            .map(|r| data.phi_x[r].hypot(data.phi_y[r]))
            .fold(0.0, f64::max);
        let smin = data.omega_s.iter().cloned().fold(f64::INFINITY, f64::min);
        let smax = data
            .omega_s
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max);
        let nt = basis.n_terms();
        if !(tilt_max > 0.0 && smax > smin) || rows.is_empty() || !basis.is_supported() {
            return None;
        }
        let mut r = Reference {
            basis,
            tilt_max,
            spin_mid: 0.5 * (smin + smax),
            spin_half: 0.5 * (smax - smin),
            coef: Vec::with_capacity(4),
        };
        let inputs: Vec<[f64; 3]> = rows
            .iter()
            .map(|&i| [data.phi_x[i], data.phi_y[i], data.omega_s[i]])
            .collect();
        let mut solved: Vec<(
            BaselineKind,
            nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>,
        )> = Vec::new();
        for k in 0..4 {
            let kind = BaselineKind::of_slot(k);
            if !solved.iter().any(|(c, _)| *c == kind) {
                let nb = kind.len();
                let a = DMatrix::from_fn(rows.len(), nb + nt, |i, c| r.columns(kind, inputs[i])[c]);
                solved.push((kind, a.svd(true, true)));
            }
            let svd = &solved.iter().find(|(c, _)| *c == kind)?.1;
            let target = data.dataset(k).target;
            let b = DVector::from_fn(rows.len(), |i, _| target[rows[i]]);
            let sol = svd.solve(&b, rcond * svd.singular_values.max()).ok()?;
            if sol.iter().any(|v| !v.is_finite()) {
                return None;
            }
            r.coef.push(sol.iter().copied().collect());
        }
        Some(r)
    }

    /// The baseline features of `kind`, then the surface's terms, at x.
    fn columns(&self, kind: BaselineKind, x: [f64; 3]) -> Vec<f64> {
        let nb = kind.len();
        let mut out = vec![0.0; nb + self.basis.n_terms()];
        out[..nb].copy_from_slice(&baseline::features(kind, x)[..nb]);
        self.basis.eval(
            x[0] / self.tilt_max,
            x[1] / self.tilt_max,
            (x[2] - self.spin_mid) / self.spin_half,
            &mut out[nb..],
        );
        out
    }

    /// (δ_rex, δ_rey, k_tx, k_ty) at (φx, φy, ωs).
    pub fn predict(&self, x: [f64; 3]) -> [f64; 4] {
        let cd = self.columns(BaselineKind::Delta, x);
        let ck = self.columns(BaselineKind::TorqueFactor, x);
        std::array::from_fn(|k| {
            let c = if k < 2 { &cd } else { &ck };
            self.coef[k].iter().zip(c).map(|(a, f)| a * f).sum::<f64>()
        })
    }
}

/// The probe conditions of the audit: a lattice over the grid's envelope — 12 tilt
/// magnitudes φ_max·j/12 (j = 1 … 12), 37 directions evenly over the λ sector, 13 spin
/// rates evenly over the spin range, ends included (5772 conditions).
pub fn probes(data: &CampaignData) -> Vec<[f64; 3]> {
    let env = Envelope::of_data(&data.phi_x, &data.phi_y, &data.omega_s);
    let mut out = Vec::with_capacity(12 * 37 * 13);
    for j in 1..=12 {
        let phi = env.tilt_max * j as f64 / 12.0;
        for l in 0..37 {
            let lam = env.lambda_min + (env.lambda_max - env.lambda_min) * l as f64 / 36.0;
            for w in 0..13 {
                let ws = env.spin_min + (env.spin_max - env.spin_min) * w as f64 / 12.0;
                out.push([phi * lam.cos(), phi * lam.sin(), ws]);
            }
        }
    }
    out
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
    data.validate()?;
    let at_probes: Vec<[f64; 4]> = probes(data)
        .into_iter()
        .map(|x| {
            std::array::from_fn(|k| {
                predict_target(&training.networks[k], &training.baselines[k], k, x)
            })
        })
        .collect();
    estimate_accuracy_at_probes(data, &at_probes, settings)
}

/// [`estimate_accuracy`] from the kept networks' (δ_rex, δ_rey, k_tx, k_ty) at the
/// [`probes`] of `data` (in their order) rather than from the networks themselves.
pub fn estimate_accuracy_at_probes(
    data: &CampaignData,
    at_probes: &[[f64; 4]],
    settings: &TrainSettings,
) -> Result<AccuracyEstimate, GaannError> {
    data.validate()?;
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
        return Err(bad("the networks' values do not match the probe conditions"));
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
    Ok(AccuracyEstimate {
        method,
        rate,
        p95: scale * raw_p95 + audit_p95,
        max: scale * raw_max + audit_max,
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
    })
}
