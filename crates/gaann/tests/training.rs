//! End-to-end tests on a synthetic campaign table of the paper's grid.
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
    let e = train_paper_model(&d, &s, 1, &mut NoObserver).unwrap_err();
    assert!(
        matches!(&e, GaannError::NonFinite { column, row: 17, .. } if column == "k_ty"),
        "{e}"
    );
    let mut d = synthetic_campaign();
    d.omega_s.iter_mut().for_each(|w| *w = 150.0);
    let e = train_paper_model(&d, &s, 1, &mut NoObserver).unwrap_err();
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
    let e = train_paper_model(&d, &s, 1, &mut NoObserver).unwrap_err();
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
        train_paper_model(&d, &s, 1, &mut NoObserver),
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
            pool.install(|| train_paper_model(&d, &s, 42, &mut NoObserver).unwrap())
        };
        let a = ron_without_seconds(run(1));
        let b = ron_without_seconds(run(2));
        assert!(a == b, "{init}: 1-thread and 2-thread models differ");
        let c = ron_without_seconds(train_paper_model(&d, &s, 43, &mut NoObserver).unwrap());
        assert!(a != c, "another seed gives another model");
    }
}

#[test]
fn model_file_round_trips_and_matches_predictions() {
    let d = synthetic_campaign();
    let s = reduced(Init::Ga);
    let t = train_paper_model_full(&d, &s, 7, &mut NoObserver).unwrap();
    let m = &t.model;
    assert_eq!(m.format_version, gyrowheel_estimator::model::FORMAT_VERSION);
    assert_eq!(m.kind, gyrowheel_estimator::model::KIND_PAPER);
    assert_eq!(m.delta_rex.name, "delta_rex");
    assert_eq!(m.k_ty.name, "k_ty");
    assert_eq!(m.delta_rex.w1.len(), 30);
    assert_eq!(
        m.settings.get("ga.population").map(String::as_str),
        Some("20")
    );
    assert_eq!(
        m.settings.get("split.rows").map(String::as_str),
        Some("229/29/29")
    );
    let text = model_to_ron(m).unwrap();
    let back: gyrowheel_estimator::model::PaperModel = ron::from_str(&text).unwrap();
    assert_eq!(&back, m, "RON round trip is exact");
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
    let mut counts = [[0usize; 4]; 4];
    let mut obs = |net: usize, ev: &Event| {
        let k = match ev {
            Event::Started { .. } => 0,
            Event::Generation { .. } => 1,
            Event::Epoch { .. } => 2,
            Event::Finished { .. } => 3,
            _ => return,
        };
        counts[net][k] += 1;
    };
    let m = train_paper_model(&d, &s, 3, &mut obs).unwrap();
    for (k, c) in counts.iter().enumerate() {
        assert_eq!(c[0], 1);
        assert_eq!(c[1], s.ga.generations + 1);
        let net = [&m.delta_rex, &m.delta_rey, &m.k_tx, &m.k_ty][k];
        assert_eq!(c[2] as u64, net.training.epochs_run);
        assert_eq!(c[3], 1);
    }
}

#[test]
fn estimator_accepts_the_model_file() {
    let d = synthetic_campaign();
    let s = reduced(Init::Random);
    let m = train_paper_model(&d, &s, 11, &mut NoObserver).unwrap();
    let text = model_to_ron(&m).unwrap();
    let back = gyrowheel_estimator::parse("model.ron", &text)
        .expect("the estimator parses the model file");
    gyrowheel_estimator::validate(&back).expect("the estimator validates the model file");
    gyrowheel_estimator::PaperEstimator::from_model(&back)
        .expect("the estimator compiles the model");
}
