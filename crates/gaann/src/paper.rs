//! The paper's model (Eq. 26): four networks δ_rex, δ_rey, k_tx, k_ty of (φx, φy, ωs),
//! trained in parallel, written as a [`PaperModel`].
pub use crate::campaign::{CampaignData, FitResidual, INPUTS, TARGETS};
use crate::data::{Dataset, Split};
use crate::error::GaannError;
use crate::fit::{fit_network, FittedNetwork};
use crate::observer::{emit, Event, Observer, Shared};
use crate::settings::{Baseline, CheckedSettings};
use gyrowheel_estimator::baseline::BaselineKind;
use gyrowheel_estimator::model::Network;
use gyrowheel_estimator::model::{
    Envelope, PaperModel, RecordedSettings, SplitRows, FORMAT_VERSION, KIND_PAPER,
};
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rayon::prelude::*;

/// The stream index of the data split in [`derive_seed`].
pub const SPLIT_STREAM: u64 = 1_000;

/// Seed of stream `stream` of master seed `seed`: SplitMix64 of seed ⊕ a
/// SplitMix64-scrambled stream index. Network k uses stream k, the split
/// [`SPLIT_STREAM`]; each stream is a `ChaCha12Rng::seed_from_u64(derive_seed(..))`.
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    fn splitmix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    splitmix(seed ^ splitmix(stream.wrapping_add(0x5EED)))
}

/// The operating envelope of the data ([`Envelope::of_data`], which the coupled
/// calibration uses too).
pub fn envelope(phi_x: &[f64], phi_y: &[f64], omega_s: &[f64]) -> Envelope {
    Envelope::of_data(phi_x, phi_y, omega_s)
}

/// The four trained networks and the model file built from them.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperTraining {
    /// The model file of the four networks (Eq. 26), with settings and envelope.
    pub model: PaperModel,
    /// δ_rex, δ_rey, k_tx, k_ty, with their GA and trainbr records.
    pub networks: Vec<FittedNetwork>,
    /// Per network, the healthy restarts that were not kept (restart order): the
    /// ensemble the accuracy estimate compares the kept network with.
    pub alternates: Vec<Vec<FittedNetwork>>,
    /// The baselines' coefficients per network (empty without a baseline).
    pub baselines: Vec<Vec<f64>>,
    /// The rows of each split (the same for the four networks).
    pub split: Split,
}

/// Trains the four networks of Eq. (26) in parallel (rayon) and builds the model.
/// Bit-identical for a given seed whatever the thread count, except the wall-time
/// field `training.seconds`.
pub fn train_paper_model(
    data: &CampaignData,
    settings: &CheckedSettings,
    seed: u64,
    observer: &dyn Observer,
) -> Result<PaperModel, GaannError> {
    train_paper_model_full(data, settings, seed, observer).map(|t| t.model)
}

/// As [`train_paper_model`], also returning the fitted networks (records, warnings)
/// and the split. The model file records `settings` typed
/// ([`crate::TrainSettings::recorded`] reads them back) and the split's row counts.
pub fn train_paper_model_full(
    data: &CampaignData,
    settings: &CheckedSettings,
    seed: u64,
    observer: &dyn Observer,
) -> Result<PaperTraining, GaannError> {
    let (split, baselines, trained) = fit_parts(data, settings, seed, observer)?;
    let (networks, alternates): (Vec<FittedNetwork>, Vec<Vec<FittedNetwork>>) =
        trained.into_iter().map(|t| (t.kept, t.alternates)).unzip();
    let recorded =
        RecordedSettings::of(settings.get()).map_err(|e| GaannError::Serialize(e.to_string()))?;
    let model = PaperModel {
        format_version: FORMAT_VERSION,
        kind: KIND_PAPER.to_string(),
        producer: format!("gyrowheel-gaann {}", env!("CARGO_PKG_VERSION")),
        seed,
        settings: recorded,
        data: data.source.clone(),
        split_rows: Some(SplitRows {
            train: split.train.len(),
            validation: split.validation.len(),
            test: split.test.len(),
        }),
        envelope: envelope(&data.phi_x, &data.phi_y, &data.omega_s),
        delta_rex: with_baseline(networks[0].to_network(TARGETS[0]), &baselines[0]),
        delta_rey: with_baseline(networks[1].to_network(TARGETS[1]), &baselines[1]),
        k_tx: with_baseline(networks[2].to_network(TARGETS[2]), &baselines[2]),
        k_ty: with_baseline(networks[3].to_network(TARGETS[3]), &baselines[3]),
        accuracy: None,
    };
    Ok(PaperTraining {
        model,
        networks,
        alternates,
        baselines,
        split,
    })
}

/// The split, the baselines' coefficients (empty without a baseline) and the four
/// trained networks (restarts chosen, with the healthy alternates) of a campaign table.
pub(crate) type Parts = (Split, Vec<Vec<f64>>, Vec<TrainedNetwork>);

/// See [`Parts`].
pub(crate) fn fit_parts(
    data: &CampaignData,
    checked: &crate::settings::CheckedSettings,
    seed: u64,
    observer: &dyn Observer,
) -> Result<Parts, GaannError> {
    data.check()?;
    let mut split_rng = ChaCha12Rng::seed_from_u64(derive_seed(seed, SPLIT_STREAM));
    let split = Split::random(data.n_rows(), &checked.get().split, &mut split_rng)?;
    // Beyond the paper (checked.get().baseline = physics): fit the physics-shaped baseline
    // of each target by least squares; the network then learns the residual.
    let inputs: Vec<[f64; 3]> = (0..data.n_rows())
        .map(|r| [data.phi_x[r], data.phi_y[r], data.omega_s[r]])
        .collect();
    let baselines: Vec<Vec<f64>> = (0..4usize)
        .map(|k| match checked.get().baseline {
            Baseline::None => Ok(Vec::new()),
            Baseline::Physics => {
                let ds = data.dataset(k);
                gyrowheel_estimator::baseline::fit(BaselineKind::of_slot(k), &inputs, &ds.target)
                    .ok_or_else(|| {
                        GaannError::setting(
                            "baseline",
                            "physics",
                            "the data do not determine the physics baseline (too few or degenerate conditions)",
                        )
                    })
            }
        })
        .collect::<Result<_, _>>()?;
    let datasets: Vec<Dataset> = (0..4usize)
        .map(|k| {
            let mut ds = data.dataset(k);
            if !baselines[k].is_empty() {
                let mut c = [0.0; gyrowheel_estimator::baseline::N_BASE];
                c[..baselines[k].len()].copy_from_slice(&baselines[k]);
                for (t, x) in ds.target.iter_mut().zip(&inputs) {
                    *t -= gyrowheel_estimator::baseline::eval(BaselineKind::of_slot(k), &c, *x);
                }
            }
            ds
        })
        .collect();
    let mut networks = train_candidates(checked, &datasets, &split, seed, observer)?;
    if checked.get().choose == crate::settings::RestartChoice::Reference {
        networks = choose_by_reference(
            data,
            &split,
            &baselines,
            networks,
            checked.get().accuracy.rate,
        );
    }
    Ok((split, baselines, networks))
}

/// Target `k` (0 = δ_rex … 3 = k_ty) predicted at one condition: the baseline (if
/// any) plus the network (Eq. 21, `f64::tanh`).
pub fn predict_target(net: &FittedNetwork, baseline: &[f64], k: usize, x: [f64; 3]) -> f64 {
    let mut y = net.predict(&x);
    if !baseline.is_empty() {
        let mut c = [0.0; gyrowheel_estimator::baseline::N_BASE];
        c[..baseline.len()].copy_from_slice(baseline);
        y += gyrowheel_estimator::baseline::eval(BaselineKind::of_slot(k), &c, x);
    }
    y
}

/// The seed of restart `restart` of network `net` under master seed `seed`: restart 0
/// is `derive_seed(seed, net)` (the seed of the single training before restarts
/// existed, so `restarts: 1` gives the same model as then), restart r > 0 is
/// `derive_seed(derive_seed(seed, net), r)`.
pub fn restart_seed(seed: u64, net: usize, restart: usize) -> u64 {
    let s = derive_seed(seed, net as u64);
    if restart == 0 {
        s
    } else {
        derive_seed(s, restart as u64)
    }
}

/// The restart kept among `candidates`: the lowest validation MSE (mapped) among the
/// healthy ones (no collapse reason); only when every restart collapsed, the lowest
/// validation MSE among all. Ties go to the lower index. Without validation rows (NaN
/// validation MSE) the training MSE decides. The test split is never looked at.
pub fn choose_restart(candidates: &[FittedNetwork]) -> usize {
    let key = |f: &FittedNetwork| {
        let m = f.metrics.mse_mapped;
        let v = if m.validation.is_nan() {
            m.train
        } else {
            m.validation
        };
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let healthy = candidates.iter().any(|f| f.collapse_reasons.is_empty());
    let mut best: Option<(usize, f64)> = None;
    for (i, f) in candidates.iter().enumerate() {
        if healthy && !f.collapse_reasons.is_empty() {
            continue;
        }
        let k = key(f);
        if best.is_none_or(|(_, b)| k < b) {
            best = Some((i, k));
        }
    }
    best.map_or(0, |(i, _)| i)
}

/// Trains every restart of the networks of `datasets` (network k has index k in the
/// observer and the seeds) in parallel and keeps one per network
/// ([`choose_restart`]); the kept network's `training` carries every restart's
/// record. Bit-identical for a seed at any thread count: each restart has its own
/// derived stream ([`restart_seed`]) and results are collected in order.
pub fn train_networks(
    checked: &crate::settings::CheckedSettings,
    datasets: &[Dataset],
    split: &Split,
    seed: u64,
    observer: &dyn Observer,
) -> Result<Vec<FittedNetwork>, GaannError> {
    Ok(train_candidates(checked, datasets, split, seed, observer)?
        .into_iter()
        .map(|t| t.kept)
        .collect())
}

/// One network's restarts: the one kept and the healthy ones that were not.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedNetwork {
    /// The restart [`choose_restart`] keeps.
    pub kept: FittedNetwork,
    /// Healthy restarts other than the kept one, in restart order.
    pub alternates: Vec<FittedNetwork>,
    /// The restart index of each alternate.
    pub alternate_restarts: Vec<usize>,
}

/// As [`train_networks`], also keeping the healthy restarts that were not chosen.
pub fn train_candidates(
    checked: &crate::settings::CheckedSettings,
    datasets: &[Dataset],
    split: &Split,
    seed: u64,
    observer: &dyn Observer,
) -> Result<Vec<TrainedNetwork>, GaannError> {
    let restarts = checked.get().restarts.max(1);
    let lock = std::sync::Mutex::new(());
    let jobs: Vec<(usize, usize)> = (0..datasets.len())
        .flat_map(|k| (0..restarts).map(move |r| (k, r)))
        .collect();
    // Restart r of network k (of `of` planned), reported when done.
    let fit_restart = |k: usize, r: usize, of: usize| -> Result<FittedNetwork, GaannError> {
        let obs = Shared {
            lock: &lock,
            observer,
        };
        let f = fit_network(
            checked,
            &datasets[k],
            split,
            restart_seed(seed, k, r),
            k,
            &obs,
        )?;
        emit(
            &obs,
            k,
            Event::RestartFinished {
                restart: r,
                restarts: of,
                record: f.restart_record(r),
            },
        );
        Ok(f)
    };
    let fitted: Vec<FittedNetwork> = jobs
        .par_iter()
        .map(|&(k, r)| fit_restart(k, r, restarts))
        .collect::<Result<_, GaannError>>()?;
    let mut per_net: Vec<Vec<FittedNetwork>> = Vec::with_capacity(datasets.len());
    let mut it = fitted.into_iter();
    for _ in 0..datasets.len() {
        per_net.push(it.by_ref().take(restarts).collect());
    }
    // Recovery: a network whose every restart collapsed gets up to `extra_restarts`
    // more, one after the other (restart indices restarts, restarts + 1, ...), until one
    // is healthy; networks in parallel, each sequence in order: the same bits at any
    // thread count.
    let extra = checked.get().extra_restarts;
    let more: Vec<Vec<FittedNetwork>> = per_net
        .par_iter()
        .enumerate()
        .map(|(k, cands)| -> Result<Vec<FittedNetwork>, GaannError> {
            let mut more = Vec::new();
            if cands.iter().any(|f| f.collapse_reasons.is_empty()) {
                return Ok(more);
            }
            for r in restarts..restarts + extra {
                let f = fit_restart(k, r, restarts + extra)?;
                let healthy = f.collapse_reasons.is_empty();
                more.push(f);
                if healthy {
                    break;
                }
            }
            Ok(more)
        })
        .collect::<Result<_, GaannError>>()?;
    let mut out = Vec::with_capacity(datasets.len());
    for (k, (mut cands, more)) in per_net.into_iter().zip(more).enumerate() {
        cands.extend(more);
        let n_tried = cands.len();
        let chosen = choose_restart(&cands);
        let records: Vec<_> = cands
            .iter()
            .enumerate()
            .map(|(r, f)| f.restart_record(r))
            .collect();
        let collapsed_restarts = records.iter().filter(|r| r.collapsed).count();
        let mut best = None;
        let mut alternates = Vec::new();
        let mut alternate_restarts = Vec::new();
        for (r, f) in cands.into_iter().enumerate() {
            if r == chosen {
                best = Some(f);
            } else if f.collapse_reasons.is_empty() {
                alternates.push(f);
                alternate_restarts.push(r);
            }
        }
        let mut best =
            best.ok_or_else(|| GaannError::setting("restarts", restarts, "no restart trained"))?;
        best.training.collapsed = !best.collapse_reasons.is_empty();
        best.training.chosen_restart = chosen;
        best.training.collapsed_restarts = collapsed_restarts;
        best.training.restarts = records;
        let obs = Shared {
            lock: &lock,
            observer,
        };
        emit(
            &obs,
            k,
            Event::Chosen {
                restart: chosen,
                restarts: n_tried,
                collapsed_restarts,
                collapsed: best.training.collapsed,
                validation_mse_mapped: best.metrics.mse_mapped.validation,
            },
        );
        out.push(TrainedNetwork {
            kept: best,
            alternates,
            alternate_restarts,
        });
    }
    Ok(out)
}

/// The kept restart of each network re-chosen by [`RestartChoice::Reference`]: among
/// the healthy restarts, the smallest largest departure from a reference surface fitted
/// on the training and validation rows (never the test split), over the probe lattice,
/// in rate units at ±`accuracy.rate` (δ directly, k times (rate + |δ|)/k). A collapsed
/// kept network (every restart collapsed) is left as it is.
fn choose_by_reference(
    data: &CampaignData,
    split: &Split,
    baselines: &[Vec<f64>],
    trained: Vec<TrainedNetwork>,
    rate: f64,
) -> Vec<TrainedNetwork> {
    let mut rows: Vec<usize> = split
        .train
        .iter()
        .chain(&split.validation)
        .copied()
        .collect();
    rows.sort_unstable();
    let basis = crate::reference::reference_basis(data);
    let Some(reference) = crate::reference::Reference::fit(data, &rows, basis) else {
        return trained;
    };
    let probes = crate::reference::probes(data);
    let refs: Vec<[f64; 4]> = probes.iter().map(|&x| reference.predict(x)).collect();
    trained
        .into_iter()
        .enumerate()
        .map(|(k, t)| {
            if !t.kept.collapse_reasons.is_empty() || t.alternates.is_empty() {
                return t;
            }
            let score = |f: &FittedNetwork| {
                probes
                    .iter()
                    .zip(&refs)
                    .map(|(&x, q)| {
                        let d = (predict_target(f, &baselines[k], k, x) - q[k]).abs();
                        if k < 2 {
                            d
                        } else {
                            let delta = if k == 2 { q[1] } else { q[0] };
                            d * (rate + delta.abs()) / q[k].abs()
                        }
                    })
                    .fold(
                        0.0,
                        |a: f64, v| if v.is_nan() { f64::INFINITY } else { a.max(v) },
                    )
            };
            let kept_score = score(&t.kept);
            let mut best: Option<(usize, f64)> = None;
            for (i, a) in t.alternates.iter().enumerate() {
                let sc = score(a);
                if sc < kept_score && best.is_none_or(|(_, b)| sc < b) {
                    best = Some((i, sc));
                }
            }
            let Some((i, _)) = best else { return t };
            let TrainedNetwork {
                kept,
                mut alternates,
                mut alternate_restarts,
            } = t;
            let old_index = kept.training.chosen_restart;
            let mut new = alternates.remove(i);
            let new_index = alternate_restarts.remove(i);
            new.training.restarts = kept.training.restarts.clone();
            new.training.collapsed_restarts = kept.training.collapsed_restarts;
            new.training.collapsed = false;
            new.training.chosen_restart = new_index;
            // The old kept one becomes an alternate, in restart order.
            let pos = alternate_restarts.partition_point(|&r| r < old_index);
            alternates.insert(pos, kept);
            alternate_restarts.insert(pos, old_index);
            TrainedNetwork {
                kept: new,
                alternates,
                alternate_restarts,
            }
        })
        .collect()
}

fn with_baseline(mut n: Network, coef: &[f64]) -> Network {
    n.baseline = coef.to_vec();
    n
}

/// RON text of a model file.
pub fn model_to_ron(model: &PaperModel) -> Result<String, GaannError> {
    ron::ser::to_string_pretty(model, ron::ser::PrettyConfig::default())
        .map_err(|e| GaannError::Serialize(e.to_string()))
}

/// Synthetic campaign table on the paper's grid (287 rows) from the linearized
/// physics with the design values, plus a small smooth nonlinear term: for tests,
/// benches and demos only (the real table comes from the physics crates).
///
/// φ ∈ {0, 0.5, …, 4}°, λ ∈ {0, 22.5, …, 90}° (φ = 0 once: 41 tilts), ωs ∈ {133.52, …,
/// 180.64} rad/s; h_s = (I_rs + I_gs/2) ωs, K_d = K − (I_gt − I_gs/2) ωs²,
/// k_t = k_c0 (1 − κφ²)/h_s, δ_rex = −(K_d φy − C_g ωs φx)/h_s,
/// δ_rey = (K_d φx + C_g ωs φy)/h_s, each δ times (1 + 1e-3·φ²/φ_max²·…) nonlinearity.
pub fn synthetic_campaign() -> CampaignData {
    let spins = [133.52, 141.37, 149.23, 157.08, 164.93, 172.79, 180.64];
    let mut tilts = vec![(0.0f64, 0.0f64)];
    for a in 1..=8 {
        for l in 0..5 {
            tilts.push((
                (a as f64 * 0.5).to_radians(),
                (l as f64 * 22.5).to_radians(),
            ));
        }
    }
    let mut d = CampaignData {
        source: "synthetic".into(),
        ..Default::default()
    };
    for &ws in &spins {
        for &(phi, lam) in &tilts {
            let (px, py) = (phi * lam.cos(), phi * lam.sin());
            let p = synthetic_point(px, py, ws);
            d.phi_x.push(px);
            d.phi_y.push(py);
            d.omega_s.push(ws);
            d.delta_rex.push(p[0]);
            d.delta_rey.push(p[1]);
            d.k_tx.push(p[2]);
            d.k_ty.push(p[3]);
        }
    }
    d
}

/// The synthetic targets (δ_rex, δ_rey, k_tx, k_ty) at one operating condition.
pub fn synthetic_point(px: f64, py: f64, ws: f64) -> [f64; 4] {
    let (i_rs, i_gs, i_gt, k, c_g, k_c0, kappa) =
        (6.402e-3, 1.805e-5, 1.276e-5, 0.092, 3.1e-8, 0.05, 20.0);
    let phi2 = px * px + py * py;
    let hs = (i_rs + i_gs / 2.0) * ws;
    let kd = k - (i_gt - i_gs / 2.0) * ws * ws;
    let kt = k_c0 * (1.0 - kappa * phi2) / hs;
    let drx = -(kd * py - c_g * ws * px) / hs;
    let dry = (kd * px + c_g * ws * py) / hs;
    // Smooth nonlinearity: 1e-3·φ²·δ in units of rad² scaled so it matters (φ ≤ 0.07 rad).
    let nl = 1.0 + 1e-3 * phi2 / (0.07f64 * 0.07) + 2e-3 * (px * 20.0).sin() * (ws / 157.08);
    [drx * nl, dry * nl, kt, kt]
}
