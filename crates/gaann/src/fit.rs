//! Training one network: mapping, split, initialization (GA / Nguyen–Widrow /
//! memetic), trainbr, metrics.
use crate::data::{fit_minmax, map_value, unmap_value, Dataset, MappedSet, Split};
use crate::error::GaannError;
use crate::ga::{run_ga, GenerationRecord};
use crate::mlp::{forward_reference, hidden_neuron_check, nguyen_widrow, Layout, Warning};
use crate::observer::{emit, Event, Observer};
use crate::settings::{CheckedSettings, CollapseSettings, Init};
use crate::trainbr::{EpochRecord, Trainbr};
use gyrowheel_estimator::model::{Metrics, MinMax, Network, RestartRecord, SplitValues, Training};
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;

/// A trained network with its mappings, metrics and training records.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedNetwork {
    /// Its sizes (inputs, hidden neurons).
    pub layout: Layout,
    /// Parameters in gene order ([`crate::mlp`]).
    pub params: Vec<f64>,
    /// The Eq. (23) mapping of each input, from the training rows.
    pub input_map: Vec<MinMax>,
    /// The Eq. (23) mapping of the target.
    pub target_map: MinMax,
    /// MSE and R per split (Table 5, Fig. 9).
    pub metrics: Metrics,
    /// How it was trained (start, trainbr's end, restarts).
    pub training: Training,
    /// GA history (empty for `random`).
    pub ga_record: Vec<GenerationRecord>,
    /// trainbr record: epoch 0 (start) to the last.
    pub trainbr_record: Vec<EpochRecord>,
    /// Eqs. (24)–(25) warnings.
    pub warnings: Vec<Warning>,
    /// Training MSE (mapped) of the initial weights handed to trainbr.
    pub initial_mse: f64,
    /// Standard deviation of the output over all rows / that of the target (mapped).
    pub output_spread: f64,
    /// Why this network counts as collapsed or failed ([`diagnose`]); empty: healthy.
    pub collapse_reasons: Vec<String>,
}

impl FittedNetwork {
    /// Prediction in physical units for physical inputs (Eqs. 21, 23), `f64::tanh`.
    /// NaN when `inputs` does not have `n_inputs` values.
    pub fn predict(&self, inputs: &[f64]) -> f64 {
        if inputs.len() != self.layout.n_inputs {
            return f64::NAN;
        }
        let u: Vec<f64> = inputs
            .iter()
            .zip(&self.input_map)
            .map(|(&x, m)| crate::data::map_value(m, x))
            .collect();
        unmap_value(
            &self.target_map,
            forward_reference(&self.layout, &self.params, &u),
        )
    }

    /// This training as one restart of the model file's record.
    pub fn restart_record(&self, restart: usize) -> RestartRecord {
        RestartRecord {
            restart,
            init: self.training.init.clone(),
            seed: self.training.seed,
            epochs_run: self.training.epochs_run,
            stop_reason: self.training.stop_reason.clone(),
            gamma: self.training.gamma,
            mse_mapped: self.metrics.mse_mapped,
            output_spread: self.output_spread,
            collapsed: !self.collapse_reasons.is_empty(),
            reasons: self.collapse_reasons.clone(),
        }
    }

    /// The model-file form.
    pub fn to_network(&self, name: &str) -> Network {
        let l = self.layout;
        let (ni, nh) = (l.n_inputs, l.n_hidden);
        Network {
            name: name.to_string(),
            n_inputs: ni,
            n_hidden: nh,
            input_map: self.input_map.clone(),
            target_map: self.target_map,
            w1: self.params[..nh * ni].to_vec(),
            b1: self.params[l.b1(0)..l.b1(0) + nh].to_vec(),
            w2: self.params[l.w2(0)..l.w2(0) + nh].to_vec(),
            b2: self.params[l.b2()],
            baseline: Vec::new(),
            metrics: self.metrics,
            // Wall time stays in `self.training`: in the file it would make model files
            // differ from run to run (a seed fixes the model bit for bit).
            training: Training {
                seconds: 0.0,
                ..self.training.clone()
            },
        }
    }

    /// Back from the model-file form (parameters in gene order).
    pub fn params_from_network(net: &Network) -> Result<(Layout, Vec<f64>), GaannError> {
        let l = Layout::new(net.n_inputs, net.n_hidden);
        let bad = |r: &str| GaannError::BadNetwork {
            name: net.name.clone(),
            reason: r.to_string(),
        };
        if net.w1.len() != l.n_inputs * l.n_hidden {
            return Err(bad("w1 length is not n_inputs·n_hidden"));
        }
        if net.b1.len() != l.n_hidden || net.w2.len() != l.n_hidden {
            return Err(bad("b1/w2 length is not n_hidden"));
        }
        let mut x = Vec::with_capacity(l.n_params());
        x.extend_from_slice(&net.w1);
        x.extend_from_slice(&net.b1);
        x.extend_from_slice(&net.w2);
        x.push(net.b2);
        Ok((l, x))
    }
}

/// The data's noise floor in mapped target units: the residual variance, with the
/// degrees of freedom counted (SS/(n − p)), of a least-squares Chebyshev surface
/// T_a(x) T_b(y) T_c(z), a + b ≤ 4, c ≤ 3 (the accuracy estimate's reference basis)
/// over the mapped inputs of `rows`. A smooth target leaves only the surface's lack of
/// fit (far below the collapse threshold); noise on the target leaves its variance.
/// 0 for other than three inputs or too few rows.
pub fn noise_floor(
    data: &Dataset,
    rows: &[usize],
    input_map: &[MinMax],
    target_map: &MinMax,
) -> f64 {
    let basis = gyrowheel_estimator::coupled::ChebBasis {
        deg_xy: 4,
        deg_z: 3,
    };
    let p = basis.n_terms();
    if data.inputs.len() != 3 || rows.len() <= p + 10 {
        return 0.0;
    }
    let set = MappedSet::new(data, rows, input_map, target_map);
    let mut u = vec![0.0; set.n_inputs];
    let mut a = nalgebra::DMatrix::zeros(set.n, p);
    let mut row = vec![0.0; p];
    for s in 0..set.n {
        set.row(s, &mut u);
        basis.eval(u[0], u[1], u[2], &mut row);
        for (j, v) in row.iter().enumerate() {
            a[(s, j)] = *v;
        }
    }
    let b = nalgebra::DVector::from_fn(set.n, |s, _| set.t[s]);
    let svd = a.clone().svd(true, true);
    let Ok(sol) = svd.solve(&b, 1e-12 * svd.singular_values.max()) else {
        return 0.0;
    };
    let r = &a * sol - b;
    r.norm_squared() / (set.n - p) as f64
}

/// The target's own variance on `rows` in mapped units, SS about its mean/(n − 1): the
/// training MSE of a constant output. Under the physics baseline the target is the
/// residual about the baseline, so this is what there is to learn at all; compared
/// with [`noise_floor`] it says whether anything of it stands above the data's noise
/// ([`nothing_to_learn`]). NaN for fewer than two rows.
pub fn target_variance(data: &Dataset, rows: &[usize], target_map: &MinMax) -> f64 {
    if rows.len() < 2 {
        return f64::NAN;
    }
    let t: Vec<f64> = rows
        .iter()
        .map(|&r| map_value(target_map, data.target[r]))
        .collect();
    let m = t.iter().sum::<f64>() / t.len() as f64;
    t.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (t.len() - 1) as f64
}

/// How many times the data's noise floor the target's own variance
/// ([`target_variance`]) may be for the target to hold nothing above the noise: at
/// 2 × the part a smooth surface could explain is at most as large as the noise
/// itself (variance about the mean = explainable + noise), so a network that learns
/// nothing of it (γ → 0, a constant output over the baseline) leaves at each
/// condition an error of the order of the noise, which the accuracy estimate counts.
/// Clean campaigns: the floor is the surface's lack of fit, 1e-9 … 1e-6 of the
/// target's variance, far from this.
pub const NOTHING_TO_LEARN_FACTOR: f64 = 2.0;

/// Whether a target of variance `target_var` (mapped) holds nothing above a noise
/// floor `floor` (mapped; [`noise_floor`]): `target_var` ≤
/// [`NOTHING_TO_LEARN_FACTOR`] × `floor`, with a positive, finite floor.
pub fn nothing_to_learn(target_var: f64, floor: f64) -> bool {
    floor.is_finite() && floor > 0.0 && target_var <= NOTHING_TO_LEARN_FACTOR * floor
}

/// MSE (mapped and physical) and R of a parameter vector on some rows.
pub fn split_metrics(
    layout: &Layout,
    x: &[f64],
    data: &Dataset,
    rows: &[usize],
    input_map: &[MinMax],
    target_map: &MinMax,
) -> (f64, f64, f64) {
    if rows.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let set = MappedSet::new(data, rows, input_map, target_map);
    let mut u = vec![0.0; set.n_inputs];
    let (mut sm, mut sp) = (0.0, 0.0);
    let mut ys = Vec::with_capacity(rows.len());
    for s in 0..set.n {
        set.row(s, &mut u);
        let y = forward_reference(layout, x, &u);
        sm += (set.t[s] - y).powi(2);
        let yp = unmap_value(target_map, y);
        sp += (data.target[rows[s]] - yp).powi(2);
        ys.push(yp);
    }
    let n = rows.len() as f64;
    let ts: Vec<f64> = rows.iter().map(|&r| data.target[r]).collect();
    (sm / n, sp / n, pearson(&ys, &ts))
}

/// The collapse and failure rules (thresholds in [`CollapseSettings`], the
/// measurements behind them in `docs/gaann.md`): returns why a trained network counts
/// as collapsed or failed, empty when it is healthy.
///
/// * γ < `gamma_min`: the Bayesian regularization switched the weights off;
/// * output spread < `output_spread_min`: an (almost) constant output;
/// * trainbr stopped on μ > μ_max within `early_epochs` epochs;
/// * validation MSE > `validation_ratio_max` × training MSE (mapped);
/// * training MSE (mapped) > `train_mse_max`: did not fit (e.g. no training at all);
/// * a non-finite training or validation MSE.
pub fn diagnose(
    metrics: &Metrics,
    training: &Training,
    output_spread: f64,
    c: &CollapseSettings,
) -> Vec<String> {
    diagnose_with_floor(metrics, training, output_spread, c, 0.0)
}

/// How many times the data's own noise floor (mapped MSE) a training MSE may reach
/// before it counts as "did not fit": a network trained by trainbr on noisy data ends
/// near the floor (1 − γ/n of it), so 10 × leaves a wide margin while a constant
/// output of a target with any structure sits far above.
pub const NOISE_FLOOR_FACTOR: f64 = 10.0;

/// [`diagnose`] with the training-MSE rule relative to the data's noise floor: the
/// threshold is max(`train_mse_max`, [`NOISE_FLOOR_FACTOR`] × `floor`), `floor` the
/// mapped MSE a smooth model leaves ([`noise_floor`]). On noise-free data the floor is
/// far below `train_mse_max` / 10 and the rule is the absolute one.
pub fn diagnose_with_floor(
    metrics: &Metrics,
    training: &Training,
    output_spread: f64,
    c: &CollapseSettings,
    floor: f64,
) -> Vec<String> {
    diagnose_with_noise(metrics, training, output_spread, c, floor, f64::INFINITY)
}

/// [`diagnose_with_floor`] knowing also the target's own variance `target_var`
/// (mapped; [`target_variance`]): when the target holds nothing above the noise
/// floor ([`nothing_to_learn`]) the γ, output-spread and early μ_max rules do not
/// apply (trainbr switching the weights off, a constant output over the baseline and
/// Levenberg–Marquardt finding no step that lowers the error are then the right
/// answer, not a collapse); every other rule does, the training-MSE one included.
pub fn diagnose_with_noise(
    metrics: &Metrics,
    training: &Training,
    output_spread: f64,
    c: &CollapseSettings,
    floor: f64,
    target_var: f64,
) -> Vec<String> {
    let noise_only = nothing_to_learn(target_var, floor);
    let mut why = Vec::new();
    let m = metrics.mse_mapped;
    let limit = if floor.is_finite() {
        c.train_mse_max.max(NOISE_FLOOR_FACTOR * floor)
    } else {
        c.train_mse_max
    };
    if !m.train.is_finite() {
        why.push(format!("training MSE is {}", m.train));
    } else if m.train > limit {
        if limit > c.train_mse_max {
            why.push(format!(
                "training MSE {:.3e} > {NOISE_FLOOR_FACTOR} x the data's noise floor {:.3e} (did not fit)",
                m.train, floor
            ));
        } else {
            why.push(format!(
                "training MSE {:.3e} > collapse.train_mse_max {} (did not fit)",
                m.train, c.train_mse_max
            ));
        }
    }
    if !(training.gamma >= c.gamma_min) && !noise_only {
        why.push(format!(
            "gamma {:.3e} < collapse.gamma_min {}",
            training.gamma, c.gamma_min
        ));
    }
    if !(output_spread >= c.output_spread_min) && !noise_only {
        why.push(format!(
            "output spread {:.3e} < collapse.output_spread_min {} (almost constant output)",
            output_spread, c.output_spread_min
        ));
    }
    if training.stop_reason == "mu_max" && training.epochs_run < c.early_epochs && !noise_only {
        why.push(format!(
            "mu_max reached after {} epochs (< collapse.early_epochs {})",
            training.epochs_run, c.early_epochs
        ));
    }
    if m.validation.is_nan() && !m.train.is_nan() {
        // No validation rows: nothing to compare.
    } else if !m.validation.is_finite() {
        why.push(format!("validation MSE is {}", m.validation));
    } else if m.validation > c.validation_ratio_max * m.train {
        why.push(format!(
            "validation MSE {:.3e} > collapse.validation_ratio_max {} x training MSE {:.3e}",
            m.validation, c.validation_ratio_max, m.train
        ));
    }
    why
}

/// Standard deviation of the network output over `rows` / that of the target, both
/// mapped (Eq. 23); 0 for a constant output, NaN when the target is constant.
pub fn output_spread(
    layout: &Layout,
    x: &[f64],
    data: &Dataset,
    rows: &[usize],
    input_map: &[MinMax],
    target_map: &MinMax,
) -> f64 {
    let set = MappedSet::new(data, rows, input_map, target_map);
    let mut u = vec![0.0; set.n_inputs];
    let ys: Vec<f64> = (0..set.n)
        .map(|s| {
            set.row(s, &mut u);
            forward_reference(layout, x, &u)
        })
        .collect();
    fn sd(v: &[f64]) -> f64 {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()
    }
    sd(&ys) / sd(&set.t[..set.n])
}

/// Pearson correlation coefficient R (Fig. 9); 0 when a side has no variance (no
/// linear relation can be measured; a NaN would end up in the model file).
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    let d = (saa * sbb).sqrt();
    if d > 0.0 && d.is_finite() {
        sab / d
    } else {
        0.0
    }
}

/// Trains one network on `data` with the given split and network seed (the seed of
/// its ChaCha12 stream). Events go to `observer` tagged `net`. The mapping of
/// Eq. (23) is fitted on all rows (MATLAB processes before dividing).
pub fn fit_network(
    settings: &CheckedSettings,
    data: &Dataset,
    split: &Split,
    net_seed: u64,
    net: usize,
    observer: &dyn Observer,
) -> Result<FittedNetwork, GaannError> {
    let start = std::time::Instant::now();
    let s = settings.get();
    data.check()?;
    let n_rows = data.n_rows();
    if let Some(&bad) = split
        .train
        .iter()
        .chain(&split.validation)
        .chain(&split.test)
        .find(|&&r| r >= n_rows)
    {
        return Err(GaannError::setting(
            "split",
            bad,
            "row index beyond the data",
        ));
    }
    let layout = Layout::new(data.n_inputs(), s.n_hidden);
    let input_map: Vec<MinMax> = data.inputs.iter().map(|c| fit_minmax(c)).collect();
    let target_map = fit_minmax(&data.target);
    let mut train_rows = split.train.clone();
    if s.trainbr.fold_validation {
        train_rows.extend_from_slice(&split.validation);
    }
    let train = MappedSet::new(data, &train_rows, &input_map, &target_map);
    let warnings = hidden_neuron_check(layout.n_inputs, 1, layout.n_hidden, train_rows.len());
    let mut rng = ChaCha12Rng::seed_from_u64(net_seed);
    let generations = if s.init == Init::Random {
        0
    } else {
        s.ga.generations
    };
    emit(
        observer,
        net,
        Event::Started {
            init: s.init,
            generations,
            epochs: s.trainbr.epochs,
        },
    );
    let (x0, ga_record) = match s.init {
        Init::Random => (nguyen_widrow(&layout, &mut rng), Vec::new()),
        Init::Ga | Init::Memetic => {
            let memetic = (s.init == Init::Memetic).then_some((&s.trainbr, &s.memetic));
            let out = run_ga(layout, &train, &s.ga, memetic, &mut rng, |r| {
                emit(
                    observer,
                    net,
                    Event::Generation {
                        generation: r.generation,
                        generations,
                        best_mse: r.best_mse,
                        mean_mse: r.mean_mse,
                    },
                )
            });
            (out.best, out.history)
        }
    };
    let mut br = Trainbr::new(layout, &train, &s.trainbr, &x0);
    let initial_mse = br.mse();
    let mut record = Vec::with_capacity(s.trainbr.epochs as usize + 1);
    record.push(br.record());
    let epochs = s.trainbr.epochs;
    let reason = br.run(|r| {
        record.push(*r);
        emit(
            observer,
            net,
            Event::Epoch {
                epoch: r.epoch,
                epochs,
                mse: r.mse,
                gamma: r.gamma,
                mu: r.mu,
            },
        );
    });
    let x = br.x().to_vec();
    let last = br.record();
    let m = |rows: &[usize]| split_metrics(&layout, &x, data, rows, &input_map, &target_map);
    let (tr, va, te) = (m(&train_rows), m(&split.validation), m(&split.test));
    let metrics = Metrics {
        mse_mapped: SplitValues {
            train: tr.0,
            validation: va.0,
            test: te.0,
        },
        mse_physical: SplitValues {
            train: tr.1,
            validation: va.1,
            test: te.1,
        },
        r: SplitValues {
            train: tr.2,
            validation: va.2,
            test: te.2,
        },
    };
    let training = Training {
        init: s.init.to_string(),
        seed: net_seed,
        epochs_run: br.epochs_run(),
        stop_reason: reason.as_str().to_string(),
        gamma: last.gamma,
        alpha: last.alpha,
        beta: last.beta,
        mu: last.mu,
        seconds: start.elapsed().as_secs_f64(),
        ..Training::default()
    };
    let all_rows: Vec<usize> = (0..n_rows).collect();
    let spread = output_spread(&layout, &x, data, &all_rows, &input_map, &target_map);
    let floor = noise_floor(data, &train_rows, &input_map, &target_map);
    let target_var = target_variance(data, &train_rows, &target_map);
    let collapse_reasons =
        diagnose_with_noise(&metrics, &training, spread, &s.collapse, floor, target_var);
    emit(
        observer,
        net,
        Event::Finished {
            stop_reason: training.stop_reason.clone(),
            epochs_run: training.epochs_run,
            test_mse_mapped: metrics.mse_mapped.test,
        },
    );
    Ok(FittedNetwork {
        layout,
        params: x,
        input_map,
        target_map,
        metrics,
        training,
        ga_record,
        trainbr_record: record,
        warnings,
        initial_mse,
        output_spread: spread,
        collapse_reasons,
    })
}
