//! End-to-end tests on a synthetic campaign table of the paper's grid.
#![allow(clippy::field_reassign_with_default, clippy::type_complexity)] // test tables
use gyrowheel_gaann::*;

fn reduced(init: Init) -> TrainSettings {
    let mut s = TrainSettings::default();
    s.init = init;
    s.ga.population = 20;
    s.ga.generations = 4;
    s.trainbr.epochs = 60;
    s.memetic.epochs = 3;
    s
}

#[test]
fn assets_train_ron_is_the_paper_default_plus_the_physics_baseline() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/train.ron"
    ))
    .unwrap();
    let s = TrainSettings::from_ron(&text).unwrap();
    // assets/train.ron = the paper's Tables 3-4 (the code defaults) with one change
    // beyond the paper: the physics-shaped baseline under each network.
    assert_eq!(
        s,
        TrainSettings {
            baseline: gyrowheel_gaann::Baseline::Physics,
            ..TrainSettings::default()
        }
    );
    // Partial files take defaults; unknown keys are refused.
    let p = TrainSettings::from_ron("(ga: (population: 7))").unwrap();
    assert_eq!(p.ga.population, 7);
    assert_eq!(p.trainbr.epochs, 2000);
    assert!(TrainSettings::from_ron("(ga: (populaton: 7))").is_err());
    // And the settings round-trip through RON.
    assert_eq!(TrainSettings::from_ron(&s.to_ron()).unwrap(), s);
}

#[test]
fn bad_settings_name_the_parameter() {
    let cases: Vec<(Box<dyn Fn(&mut TrainSettings)>, &str)> = vec![
        (Box::new(|s| s.ga.population = 1), "ga.population"),
        (Box::new(|s| s.ga.crossover = 1.5), "ga.crossover"),
        (Box::new(|s| s.ga.mutation = -0.1), "ga.mutation"),
        (Box::new(|s| s.n_hidden = 0), "n_hidden"),
        (Box::new(|s| s.trainbr.mu_inc = 0.5), "trainbr.mu_inc"),
        (Box::new(|s| s.trainbr.mu_dec = 1.0), "trainbr.mu_dec"),
        (Box::new(|s| s.split.train = 0.0), "split.train"),
        (Box::new(|s| s.ga.elitism = 500), "ga.elitism"),
    ];
    for (f, name) in cases {
        let mut s = TrainSettings::default();
        f(&mut s);
        let e = s.check().unwrap_err();
        assert!(
            matches!(&e, GaannError::BadSetting { parameter, .. } if parameter == name),
            "{e}"
        );
        assert!(e.to_string().contains(name));
    }
}

#[test]
fn bad_data_refused_with_the_column() {
    let s = reduced(Init::Random);
    let mut d = synthetic_campaign();
    d.k_ty[17] = f64::NAN;
    let e = train_paper_model(&d, &s.check().unwrap(), 1, &Silent).unwrap_err();
    assert!(
        matches!(&e, GaannError::NonFinite { column, row: 17, .. } if column == "k_ty"),
        "{e}"
    );
    let mut d = synthetic_campaign();
    d.omega_s.iter_mut().for_each(|w| *w = 150.0);
    let e = train_paper_model(&d, &s.check().unwrap(), 1, &Silent).unwrap_err();
    assert!(
        matches!(&e, GaannError::ConstantColumn { column, .. } if column == "omega_s"),
        "{e}"
    );
    let mut d = synthetic_campaign();
    for c in [
        &mut d.phi_x,
        &mut d.phi_y,
        &mut d.omega_s,
        &mut d.delta_rex,
        &mut d.delta_rey,
        &mut d.k_tx,
        &mut d.k_ty,
    ] {
        c.truncate(4);
    }
    d.omega_s[1] = 140.0;
    let e = train_paper_model(&d, &s.check().unwrap(), 1, &Silent).unwrap_err();
    assert!(
        matches!(
            e,
            GaannError::TooFewRows { .. } | GaannError::ConstantColumn { .. }
        ),
        "{e}"
    );
    let mut d = synthetic_campaign();
    d.k_tx.pop();
    assert!(matches!(
        train_paper_model(&d, &s.check().unwrap(), 1, &Silent),
        Err(GaannError::LengthMismatch { .. })
    ));
}

fn ron_without_seconds(mut m: gyrowheel_estimator::model::PaperModel) -> String {
    for n in [&mut m.delta_rex, &mut m.delta_rey, &mut m.k_tx, &mut m.k_ty] {
        n.training.seconds = 0.0;
    }
    model_to_ron(&m).unwrap()
}

#[test]
fn same_seed_same_bits_with_1_and_2_threads() {
    let d = synthetic_campaign();
    for init in [Init::Ga, Init::Memetic, Init::Random] {
        let s = reduced(init);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| train_paper_model(&d, &s.check().unwrap(), 42, &Silent).unwrap())
        };
        let a = ron_without_seconds(run(1));
        let b = ron_without_seconds(run(2));
        assert!(a == b, "{init}: 1-thread and 2-thread models differ");
        let c =
            ron_without_seconds(train_paper_model(&d, &s.check().unwrap(), 43, &Silent).unwrap());
        assert!(a != c, "another seed gives another model");
    }
}

#[test]
fn model_file_round_trips_and_matches_predictions() {
    let d = synthetic_campaign();
    let s = reduced(Init::Ga);
    let t = train_paper_model_full(&d, &s.check().unwrap(), 7, &Silent).unwrap();
    let m = &t.model;
    assert_eq!(m.format_version, gyrowheel_estimator::model::FORMAT_VERSION);
    assert_eq!(m.kind, gyrowheel_estimator::model::KIND_PAPER);
    assert_eq!(m.delta_rex.name, "delta_rex");
    assert_eq!(m.k_ty.name, "k_ty");
    assert_eq!(m.delta_rex.w1.len(), 30);
    // The settings are recorded typed, and read back as they were given.
    assert_eq!(TrainSettings::recorded(m).unwrap(), s);
    let rows = m.split_rows.unwrap();
    assert_eq!((rows.train, rows.validation, rows.test), (229, 29, 29));
    let text = model_to_ron(m).unwrap();
    let back: gyrowheel_estimator::model::PaperModel = ron::from_str(&text).unwrap();
    assert_eq!(&back, m, "RON round trip is exact");
    assert_eq!(TrainSettings::recorded(&back).unwrap(), s);
    // A model file of the older form (settings as a key = value map) still loads for
    // estimation; its settings record is named as the older form, not misread.
    let old = text.replacen(back.settings.ron(), "{\"ga.population\": \"20\"}", 1);
    let old = gyrowheel_estimator::load::parse("old.ron", &old).unwrap();
    assert!(matches!(
        TrainSettings::recorded(&old),
        Err(GaannError::SettingsRecord { legacy: true, .. })
    ));
    // Prediction from the model-file form equals the fitted network's.
    let (l, x) = FittedNetwork::params_from_network(&m.k_tx).unwrap();
    let net = &t.networks[2];
    assert_eq!(l, net.layout);
    assert_eq!(x, net.params);
    assert!(
        net.predict(&[0.0, 0.0]).is_nan(),
        "wrong input count gives NaN, no panic"
    );
    for r in [0usize, 100, 286] {
        let y = net.predict(&[d.phi_x[r], d.phi_y[r], d.omega_s[r]]);
        assert!(
            (y - d.k_tx[r]).abs() < 1e-2 * d.k_tx[r].abs(),
            "row {r}: {y} vs {}",
            d.k_tx[r]
        );
    }
    // The envelope of the paper grid: 4°, spin range, λ in [0, π/2].
    let e = m.envelope;
    assert!((e.tilt_max - 4f64.to_radians()).abs() < 1e-15);
    assert_eq!((e.spin_min, e.spin_max), (133.52, 180.64));
    assert!(
        e.lambda_min.abs() < 1e-12 && (e.lambda_max - std::f64::consts::FRAC_PI_2).abs() < 1e-12,
        "{e:?}"
    );
    // Metrics are consistent: physical = mapped · (range/2)².
    let half = (m.k_tx.target_map.xmax - m.k_tx.target_map.xmin) / 2.0;
    let mm = m.k_tx.metrics;
    assert!(
        (mm.mse_physical.test - mm.mse_mapped.test * half * half).abs()
            <= 1e-9 * mm.mse_physical.test
    );
    assert!(mm.r.train > 0.99, "R = {}", mm.r.train);
}

#[test]
fn envelope_full_disc_and_wrapped_sector() {
    use std::f64::consts::PI;
    let lam = [0.0, 1.0, 2.0, 3.0, 4.0];
    let (px, py): (Vec<f64>, Vec<f64>) = lam
        .iter()
        .map(|l: &f64| (0.01 * l.cos(), 0.01 * l.sin()))
        .unzip();
    let e = envelope(&px, &py, &[100.0; 5]);
    assert_eq!((e.lambda_min, e.lambda_max), (0.0, 2.0 * PI));
    // A sector through 0 ([−0.5, 0.5]) cannot be written in the contract: full disc.
    let sector = |lam: &[f64]| -> (Vec<f64>, Vec<f64>) {
        lam.iter().map(|l| (0.01 * l.cos(), 0.01 * l.sin())).unzip()
    };
    let (px, py) = sector(&[-0.5, 0.0, 0.5]);
    let e = envelope(&px, &py, &[100.0; 3]);
    assert_eq!((e.lambda_min, e.lambda_max), (0.0, 2.0 * PI));
    // A sector not through 0: [1, 2.5].
    let (px, py) = sector(&[1.0, 2.5, 1.7]);
    let e = envelope(&px, &py, &[100.0, 120.0, 110.0]);
    assert!(
        (e.lambda_min - 1.0).abs() < 1e-12 && (e.lambda_max - 2.5).abs() < 1e-12,
        "{e:?}"
    );
    assert_eq!((e.spin_min, e.spin_max), (100.0, 120.0));
}

#[test]
fn observer_sees_generations_and_epochs() {
    let d = synthetic_campaign();
    let s = reduced(Init::Ga);
    let counts = std::sync::Mutex::new([[0usize; 6]; 4]);
    let obs = OnEvent(|net: usize, ev: &Event| {
        let k = match ev {
            Event::Started { .. } => 0,
            Event::Generation { .. } => 1,
            Event::Epoch { .. } => 2,
            Event::Finished { .. } => 3,
            Event::RestartFinished { .. } => 4,
            Event::Chosen { .. } => 5,
            _ => return,
        };
        counts.lock().unwrap()[net][k] += 1;
    });
    let m = train_paper_model(&d, &s.check().unwrap(), 3, &obs).unwrap();
    let counts = counts.into_inner().unwrap();
    let r = s.restarts;
    for (k, c) in counts.iter().enumerate() {
        assert_eq!(c[0], r);
        assert_eq!(c[1], r * (s.ga.generations + 1));
        let net = [&m.delta_rex, &m.delta_rey, &m.k_tx, &m.k_ty][k];
        let epochs: u64 = net.training.restarts.iter().map(|x| x.epochs_run).sum();
        assert_eq!(c[2] as u64, epochs);
        assert_eq!(c[3], r);
        assert_eq!(c[4], r);
        assert_eq!(c[5], 1);
    }
}

#[test]
fn estimator_accepts_the_model_file() {
    let d = synthetic_campaign();
    let s = reduced(Init::Random);
    let m = train_paper_model(&d, &s.check().unwrap(), 11, &Silent).unwrap();
    let text = model_to_ron(&m).unwrap();
    let back = gyrowheel_estimator::parse("model.ron", &text)
        .expect("the estimator parses the model file");
    gyrowheel_estimator::check_model(&back).expect("the estimator validates the model file");
    gyrowheel_estimator::PaperEstimator::from_model(&back)
        .expect("the estimator compiles the model");
}

#[test]
fn a_collapsing_setup_is_detected() {
    // Starts of ~zero weights and no training: an (almost) constant output.
    let d = synthetic_campaign();
    let mut s = reduced(Init::Ga);
    s.restarts = 2;
    s.ga.init_range = 1e-9;
    s.ga.mutation_sigma = 0.0;
    s.trainbr.epochs = 0;
    let t = train_paper_model_full(&d, &s.check().unwrap(), 5, &Silent).unwrap();
    for n in &t.networks {
        assert!(n.output_spread < 1e-3, "spread {}", n.output_spread);
        assert!(
            n.collapse_reasons
                .iter()
                .any(|r| r.contains("output spread")),
            "{:?}",
            n.collapse_reasons
        );
        // Every restart collapsed, the extra ones too: counted, recorded, and the
        // kept one flagged.
        let tried = s.restarts + s.extra_restarts;
        assert_eq!(n.training.collapsed_restarts, tried);
        assert!(n.training.collapsed);
        assert_eq!(n.training.restarts.len(), tried);
        assert!(n.training.restarts.iter().all(|r| r.collapsed));
    }
    // μ > μ_max at once (μ_max = μ: the first failed step ends trainbr): an early stop.
    let mut s = reduced(Init::Ga);
    s.restarts = 1;
    s.trainbr.mu_max = s.trainbr.mu;
    let t = train_paper_model_full(&d, &s.check().unwrap(), 5, &Silent).unwrap();
    let early: Vec<_> = t
        .networks
        .iter()
        .filter(|n| n.training.stop_reason == "mu_max")
        .collect();
    assert!(!early.is_empty());
    for n in early {
        assert!(
            n.collapse_reasons
                .iter()
                .any(|r| r.contains("mu_max reached")),
            "{:?}",
            n.collapse_reasons
        );
    }
    // A healthy training of the same data is not flagged.
    let mut s = reduced(Init::Ga);
    s.restarts = 1;
    s.trainbr.epochs = 200;
    let t = train_paper_model_full(&d, &s.check().unwrap(), 5, &Silent).unwrap();
    for n in &t.networks {
        assert!(n.collapse_reasons.is_empty(), "{:?}", n.collapse_reasons);
        assert!(n.training.gamma > 1.0 && n.output_spread > 0.9);
    }
}

#[test]
fn diagnose_applies_each_rule() {
    use gyrowheel_estimator::model::{Metrics, SplitValues, Training};
    let c = CollapseSettings::default();
    let m = |train: f64, validation: f64| Metrics {
        mse_mapped: SplitValues {
            train,
            validation,
            test: 1.0,
        },
        ..Metrics::default()
    };
    let t = |gamma: f64, epochs_run: u64, stop: &str| Training {
        gamma,
        epochs_run,
        stop_reason: stop.into(),
        ..Training::default()
    };
    assert!(diagnose(&m(1e-6, 2e-6), &t(40.0, 900, "mu_max"), 1.0, &c).is_empty());
    // The test MSE (1.0 here) is never looked at.
    let one = |mm, tt, sp| diagnose(&mm, &tt, sp, &c);
    assert!(one(m(1e-6, 2e-6), t(1e-14, 900, "mu_max"), 1.0)[0].contains("gamma"));
    assert!(one(m(1e-6, 2e-6), t(40.0, 900, "mu_max"), 0.01)[0].contains("output spread"));
    assert!(one(m(1e-6, 2e-6), t(40.0, 19, "mu_max"), 1.0)[0].contains("mu_max reached"));
    assert!(one(m(1e-6, 2e-6), t(40.0, 19, "epochs"), 1.0).is_empty());
    assert!(one(m(1e-6, 2e-3), t(40.0, 900, "epochs"), 1.0)[0].contains("validation MSE"));
    assert!(!one(m(f64::NAN, 2e-6), t(40.0, 900, "epochs"), 1.0).is_empty());
    assert!(one(m(5e-2, 6e-2), t(40.0, 900, "epochs"), 1.0)[0].contains("did not fit"));
}

#[test]
fn the_restart_kept_is_chosen_by_validation_only() {
    let d = synthetic_campaign();
    let mut s = reduced(Init::Ga);
    s.restarts = 1;
    let base = train_paper_model_full(&d, &s.check().unwrap(), 9, &Silent)
        .unwrap()
        .networks
        .remove(0);
    let with = |val: f64, test: f64, collapsed: bool| {
        let mut f = base.clone();
        f.metrics.mse_mapped.validation = val;
        f.metrics.mse_mapped.test = test;
        f.collapse_reasons = if collapsed {
            vec!["gamma".into()]
        } else {
            vec![]
        };
        f
    };
    // The best test MSE (restart 0) and the best validation MSE of a collapsed one
    // (restart 2) lose against the best healthy validation MSE (restart 1).
    let c = [
        with(3e-6, 1e-12, false),
        with(2e-6, 1e-3, false),
        with(1e-9, 1e-12, true),
        with(5e-6, 1e-12, false),
    ];
    assert_eq!(choose_restart(&c), 1);
    // Every restart collapsed: the lowest validation MSE among all.
    let c = [with(3e-6, 0.0, true), with(1e-6, 1.0, true)];
    assert_eq!(choose_restart(&c), 1);
    // Ties go to the lower index.
    let c = [with(1e-6, 1.0, false), with(1e-6, 0.0, false)];
    assert_eq!(choose_restart(&c), 0);
}

#[test]
fn restarts_and_accuracy_same_bits_with_1_and_2_threads() {
    let d = synthetic_campaign();
    let mut s = reduced(Init::Ga);
    s.restarts = 3;
    s.accuracy.ga_generations = Some(2);
    s.accuracy.restarts = Some(2);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut m = train_paper_model(&d, &s.check().unwrap(), 42, &Silent).unwrap();
            m.accuracy = Some(estimate_accuracy_retrain(&d, &s, 42, &Silent).unwrap());
            m
        })
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.delta_rex.training.restarts.len(), 3);
    let acc = a.accuracy.clone().unwrap();
    // 3 interior directions + 5 interior spin rates of the paper grid.
    assert_eq!(acc.folds.len(), 8);
    assert_eq!(acc.folds[0].n_held_out, 7 * 8);
    assert_eq!(acc.folds[3].n_held_out, 41);
    assert!(acc.max.is_finite() && acc.max > 0.0 && acc.p95 <= acc.max);
    assert!((acc.raw_max * 0.125 - acc.max).abs() <= 1e-15 * acc.raw_max);
    let (ra, rb) = (ron_without_seconds(a), ron_without_seconds(b));
    assert!(ra == rb, "1-thread and 2-thread models differ");
}

#[test]
fn model_files_without_the_restart_record_still_load() {
    let d = synthetic_campaign();
    let mut s = reduced(Init::Ga);
    s.restarts = 2;
    let mut m = train_paper_model(&d, &s.check().unwrap(), 3, &Silent).unwrap();
    let text = model_to_ron(&m).unwrap();
    assert!(text.contains("restarts") && text.contains("chosen_restart"));
    let back = gyrowheel_estimator::parse(std::path::Path::new("new.ron"), &text).unwrap();
    assert_eq!(back, m);
    // The format before restarts existed: no restart record, no accuracy.
    for n in [&mut m.delta_rex, &mut m.delta_rey, &mut m.k_tx, &mut m.k_ty] {
        n.training.restarts.clear();
    }
    // ... and its settings recorded as a string map, as every file of that time.
    let mut map = std::collections::BTreeMap::new();
    map.insert("restarts".to_string(), "1".to_string());
    m.settings = gyrowheel_estimator::model::RecordedSettings::of(&map).unwrap();
    let old: String = model_to_ron(&m)
        .unwrap()
        .lines()
        .filter(|l| !l.contains("chosen_restart") && !l.contains("collapsed"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(!old.contains("restarts: [") && !old.contains("accuracy: "));
    let back = gyrowheel_estimator::parse(std::path::Path::new("old.ron"), &old).unwrap();
    assert_eq!(back.delta_rex.training.chosen_restart, 0);
    assert!(back.delta_rex.training.restarts.is_empty() && back.accuracy.is_none());
}

#[test]
fn restart_zero_is_the_single_training_of_before() {
    // restarts: 1 trains exactly the network of the seed derivation used before
    // restarts existed: stream k of the master seed.
    let d = synthetic_campaign();
    let mut s = reduced(Init::Ga);
    s.restarts = 1;
    let t = train_paper_model_full(&d, &s.check().unwrap(), 7, &Silent).unwrap();
    for (k, n) in t.networks.iter().enumerate() {
        assert_eq!(n.training.seed, derive_seed(7, k as u64));
        assert_eq!(restart_seed(7, k, 0), derive_seed(7, k as u64));
    }
    assert_ne!(restart_seed(7, 0, 1), restart_seed(7, 0, 2));
}

#[test]
fn reference_accuracy_is_exact_on_a_surface_it_can_represent_and_sees_a_broken_network() {
    // Targets = physics-baseline shapes + a low-degree polynomial, in the span of the
    // reference's columns: the least-squares fit reproduces them at the grid, and a
    // held-out spin rate (interpolation in ωs of a cubic in z) to rounding. A held-out
    // direction is not determined by the other four (several surfaces agree there), so
    // its error is only bounded.
    let mut d = synthetic_campaign();
    let n = d.n_rows();
    let f = |x: f64, y: f64, ws: f64| {
        let w = ws / 157.08;
        [
            1e-3 + 0.2 * x / w + 0.01 * x * y * w,
            -1e-3 + 0.2 * y / w - 0.02 * x * x,
            0.3 / w + 0.01 * w + 0.5 * x * y,
            0.3 / w - 0.01 * w + 0.4 * y * y * w,
        ]
    };
    for r in 0..n {
        let v = f(d.phi_x[r], d.phi_y[r], d.omega_s[r]);
        d.delta_rex[r] = v[0];
        d.delta_rey[r] = v[1];
        d.k_tx[r] = v[2];
        d.k_ty[r] = v[3];
    }
    let s = reduced(Init::Ga);
    let t = train_paper_model_full(&d, &s.check().unwrap(), 3, &Silent).unwrap();
    let a = estimate_accuracy(&d, &t, &s).unwrap();
    assert_eq!(a.folds.len(), 8);
    for fold in &a.folds {
        let bound = if fold.held_out.starts_with("omega_s") {
            1e-12
        } else {
            1e-3
        };
        assert!(fold.max < bound, "fold {fold:?}");
    }
    assert!(a.audit_max > 0.0 && a.audit_max.is_finite());
    // The plain sum (folds scaled by 2^-3, plus the audit) bounds the estimate; the
    // noise-aware sum replaces it only where smaller, and on a noise-free campaign it
    // may trim it only a little.
    let plain = a.raw_max * 0.125 + a.audit_max;
    if a.method.contains(accuracy::METHOD_NOISE) {
        assert!(a.max < plain && a.max >= 0.9 * plain, "{} {plain}", a.max);
        // the networks' noise from their responses, the default
        assert!(a.method.contains(accuracy::METHOD_RESPONSE), "{}", a.method);
    } else {
        assert!((a.max - plain).abs() <= 1e-15 * a.max);
    }
    // At the grid the full reference reproduces the targets.
    let r = Reference::fit(&d, &(0..n).collect::<Vec<_>>(), accuracy::REFERENCE_BASIS).unwrap();
    for row in [0, 17, 100, 286] {
        let x = [d.phi_x[row], d.phi_y[row], d.omega_s[row]];
        let (q, t) = (r.predict(x), f(x[0], x[1], x[2]));
        for k in 0..4 {
            assert!(
                (q[k] - t[k]).abs() <= 1e-12,
                "row {row} target {k}: {} {}",
                q[k],
                t[k]
            );
        }
    }
    assert_eq!(accuracy::probes(&d).len(), 12 * 37 * 13);
    // A broken network (weights zeroed: a constant output) shows in the estimate.
    let mut broken = t.clone();
    for p in broken.networks[0].params.iter_mut() {
        *p = 0.0;
    }
    let b = estimate_accuracy(&d, &broken, &s).unwrap();
    assert!(
        b.max > 10.0 * a.max,
        "broken {} against healthy {}",
        b.max,
        a.max
    );
    // No random numbers: the same bits twice.
    assert_eq!(estimate_accuracy(&d, &t, &s).unwrap(), a);
}

#[test]
fn every_restart_collapsed_gets_extra_restarts_and_the_reference_choice_keeps_records_consistent() {
    let d = synthetic_campaign();
    // Thresholds no training can meet: every restart counts as failed, so each network
    // gets its extra restarts, then keeps the best of all (flagged collapsed). (The
    // training-MSE rule cannot be forced so: its threshold is at least 10 × the data's
    // noise floor; the γ rule can.)
    let mut s = reduced(Init::Ga);
    s.restarts = 2;
    s.extra_restarts = 2;
    s.collapse.gamma_min = 1e300;
    let t = train_paper_model_full(&d, &s.check().unwrap(), 5, &Silent).unwrap();
    for n in &t.networks {
        assert_eq!(n.training.restarts.len(), 4, "2 restarts + 2 extra");
        assert!(n.training.collapsed);
        assert_eq!(n.training.collapsed_restarts, 4);
    }
    assert!(t.alternates.iter().all(|a| a.is_empty()));
    // Healthy restarts, chosen by the reference: the kept network's index names a
    // healthy record, and the alternates are the other healthy restarts.
    let mut s = reduced(Init::Ga);
    s.restarts = 3;
    s.choose = RestartChoice::Reference;
    let t = train_paper_model_full(&d, &s.check().unwrap(), 5, &Silent).unwrap();
    for (n, alts) in t.networks.iter().zip(&t.alternates) {
        let rec = &n.training.restarts[n.training.chosen_restart];
        assert!(!rec.collapsed);
        let healthy = n.training.restarts.iter().filter(|r| !r.collapsed).count();
        assert_eq!(alts.len() + 1, healthy);
    }
    // The same data and seed chosen by validation MSE: the same restarts trained.
    let mut v = s.clone();
    v.choose = RestartChoice::Validation;
    let tv = train_paper_model_full(&d, &v.check().unwrap(), 5, &Silent).unwrap();
    for (a, b) in t.networks.iter().zip(&tv.networks) {
        assert_eq!(a.training.restarts.len(), b.training.restarts.len());
        assert_eq!(a.training.restarts[0].seed, b.training.restarts[0].seed);
    }
}

/// Three inputs over [-1, 1]³ (seeded) and two targets on them: a smooth one and pure
/// noise of standard deviation `noise`, each plus `noise` × N(0, 1) when asked.
fn three_input_sets(n: usize, noise: f64) -> (Dataset, Dataset, Dataset) {
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(11);
    let mut cols: Vec<Vec<f64>> = (0..3).map(|_| Vec::with_capacity(n)).collect();
    for _ in 0..n {
        for c in cols.iter_mut() {
            c.push(2.0 * rng.random::<f64>() - 1.0);
        }
    }
    let smooth: Vec<f64> = (0..n)
        .map(|r| (1.3 * cols[0][r]).sin() + 0.5 * cols[1][r] * cols[1][r] - 0.3 * cols[2][r])
        .collect();
    let z: Vec<f64> = (0..n)
        .map(|_| {
            let g: f64 = StandardNormal.sample(&mut rng);
            noise * g
        })
        .collect();
    let names = ["a", "b", "c"];
    let clean = Dataset::new(&names, cols.clone(), "t", smooth.clone());
    let noisy = Dataset::new(
        &names,
        cols.clone(),
        "t",
        smooth.iter().zip(&z).map(|(s, z)| s + z).collect(),
    );
    let pure = Dataset::new(&names, cols, "t", z);
    (clean, noisy, pure)
}

#[test]
fn a_noise_only_target_is_not_collapsed_but_a_collapsed_fit_of_structure_is() {
    use gyrowheel_estimator::model::{Metrics, SplitValues, Training};
    let (clean, noisy, pure) = three_input_sets(250, 1e-2);
    let rows: Vec<usize> = (0..250).collect();
    let ratio = |d: &Dataset| {
        let im: Vec<_> = d.inputs.iter().map(|c| fit_minmax(c)).collect();
        let tm = fit_minmax(&d.target);
        let (v, f) = (
            target_variance(d, &rows, &tm),
            noise_floor(d, &rows, &im, &tm),
        );
        (v, f, nothing_to_learn(v, f))
    };
    let (vc, fc, lc) = ratio(&clean);
    let (vn, fn_, ln) = ratio(&noisy);
    let (vp, fp, lp) = ratio(&pure);
    // A smooth target: the floor is the surface's lack of fit, far below its variance.
    assert!(!lc && vc > 1e3 * fc, "clean {vc} {fc}");
    // Structure well above a noise of 1 % of it: still something to learn.
    assert!(!ln && vn > 10.0 * fn_, "noisy {vn} {fn_}");
    // Pure noise: its variance is the floor's (within the scatter of 190 dof).
    assert!(lp && (vp / fp - 1.0).abs() < 0.5, "pure {vp} {fp}");
    // The diagnosis: a switched-off, constant network (γ ≈ 0, spread 0) whose training
    // MSE is the target's own variance.
    let c = CollapseSettings::default();
    let m = |train: f64| Metrics {
        mse_mapped: SplitValues {
            train,
            validation: train,
            test: train,
        },
        ..Metrics::default()
    };
    let t = Training {
        gamma: 1e-9,
        epochs_run: 20,
        stop_reason: "mu_max".into(),
        ..Training::default()
    };
    assert!(diagnose_with_noise(&m(vp), &t, 0.0, &c, fp, vp).is_empty());
    for (v, f) in [(vc, fc), (vn, fn_)] {
        let why = diagnose_with_noise(&m(v), &t, 0.0, &c, f, v);
        assert!(why.iter().any(|r| r.contains("gamma")), "{why:?}");
        assert!(why.iter().any(|r| r.contains("output spread")), "{why:?}");
        assert!(why.iter().any(|r| r.contains("mu_max reached")), "{why:?}");
    }
    // The exemption is only for the γ, spread and early μ_max rules: a noise-only target whose
    // network did not even reach the noise (training MSE 20 × the floor) still fails.
    let why = diagnose_with_noise(&m(20.0 * fp), &t, 0.0, &c, fp, vp);
    assert!(why.iter().any(|r| r.contains("did not fit")), "{why:?}");
    // And diagnose_with_floor (no target variance known) keeps the absolute rules.
    assert!(!diagnose_with_floor(&m(vp), &t, 0.0, &c, fp).is_empty());
}

#[test]
fn torque_factors_at_the_noise_floor_are_not_flagged_collapsed() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    // The synthetic campaign with torque factors that the physics baseline explains
    // (each its campaign mean) up to a noise of 1e-4 relative, as a lab's noisy k
    // reads at high current noise: nothing above the noise to learn, so trainbr
    // switches the weights off.
    let mut d = synthetic_campaign();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(3);
    for k in [&mut d.k_tx, &mut d.k_ty] {
        let mean = k.iter().sum::<f64>() / k.len() as f64;
        for v in k.iter_mut() {
            let z: f64 = StandardNormal.sample(&mut rng);
            *v = mean * (1.0 + 1e-4 * z);
        }
    }
    let mut s = reduced(Init::Ga);
    s.restarts = 1;
    s.extra_restarts = 1;
    s.trainbr.epochs = 200;
    let t = train_paper_model_full(&d, &s.check().unwrap(), 5, &Silent).unwrap();
    for n in &t.networks[2..] {
        // γ below the rule's threshold: the absolute rule would call it collapsed.
        assert!(
            n.training.gamma < s.collapse.gamma_min,
            "{}",
            n.training.gamma
        );
        assert!(!n.training.collapsed, "{:?}", n.collapse_reasons);
    }
}
