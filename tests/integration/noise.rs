//! The sensor-noise study and the Monte Carlo over units (reduced) are deterministic
//! for a seed, and the numbers they report are consistent:
//! the derived current-noise floor against a direct Monte Carlo of the averaging and
//! against the current sensor's own contribution in the closed-loop runs.
use gyrowheel_studies::kit::study::{Estimators, NetworksMade, PaperNetworks, Study};
use gyrowheel_studies::montecarlo::{McSettings, MonteCarloStudy};
use gyrowheel_studies::noise::{floor_check, preset, CurrentFloor, NoiseSettings};
use gyrowheel_studies::Silent;

fn study(s: &NoiseSettings) -> gyrowheel_studies::Result<gyrowheel_studies::noise::NoiseStudy> {
    study_with(s, None)
}

fn study_with(
    s: &NoiseSettings,
    est: Option<&gyrowheel_estimator::PaperEstimator>,
) -> gyrowheel_studies::Result<gyrowheel_studies::noise::NoiseStudy> {
    let unit = gyrowheel_dynamics::Unit::load(assets("units/design.ron")).unwrap();
    let made = NetworksMade {
        campaign: "steady, paper grid".into(),
        train_settings: "train.ron".into(),
        ga_generations: 2,
        training_seed: s.seed,
        full_disc: false,
        seconds: 0.0,
    };
    let paper: Vec<PaperNetworks> = est
        .map(|e| PaperNetworks {
            estimator: e,
            made: &made,
        })
        .into_iter()
        .collect();
    let inputs = gyrowheel_studies::noise::Inputs {
        unit: &unit,
        estimators: Estimators {
            paper: &paper,
            coupled: None,
        },
    };
    gyrowheel_studies::noise::Noise::run(&s.clone().check()?, &inputs, &Silent)
}

fn artifacts(dir: &std::path::Path) -> gyrowheel_report::Artifacts {
    gyrowheel_report::Artifacts::new(
        dir,
        gyrowheel_report::provenance("test", Some(1), vec![], serde_json::json!({})),
    )
}

/// The paper's networks of the design unit with 2 GA generations (fast).
fn quick_networks(seed: u64) -> gyrowheel_estimator::PaperEstimator {
    let unit = gyrowheel_dynamics::Unit::design();
    let camp = gyrowheel_ratetable::run_campaign(
        &unit,
        &gyrowheel_ratetable::Grid::Paper,
        &Default::default(),
        &gyrowheel_ratetable::Silent,
    )
    .unwrap();
    let mut t = xtask::settings_file::read_train(&assets("train.ron")).unwrap();
    t.ga.generations = 2;
    let m = gyrowheel_gaann::train_paper_model(
        &gyrowheel_studies::campaign_data(&camp.fits, "paper"),
        &t.check().unwrap(),
        seed,
        &gyrowheel_gaann::Silent,
    )
    .unwrap();
    gyrowheel_estimator::PaperEstimator::from_model(&m).unwrap()
}

fn assets(p: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .join(p)
}

/// A small, fast study: 256 samples per spin period, short settling, a short window.
fn reduced(n: usize) -> NoiseSettings {
    NoiseSettings {
        steps_per_period: 256,
        settle_periods: 40,
        average_periods: 4,
        n_conditions: n,
        shares: false,
        windows: vec![],
        networks: false,
        floor_check_trials: 200,
        figures: false,
        ..NoiseSettings::default()
    }
}

#[test]
fn noise_study_is_deterministic_for_a_seed() {
    let s = NoiseSettings {
        windows: vec![1, 2],
        n_window_conditions: 2,
        shares: true,
        networks: true,
        ga_generations: Some(2),
        ..reduced(3)
    };
    let nets = quick_networks(s.seed);
    let a = study_with(&s, Some(&nets)).unwrap();
    let b = study_with(&s, Some(&nets)).unwrap();
    let (ja, jb) = (
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap(),
    );
    assert_eq!(ja, jb, "two runs with the same seed differ");
    let c = study_with(
        &NoiseSettings {
            seed: s.seed + 1,
            ..s.clone()
        },
        Some(&nets),
    )
    .unwrap();
    assert_ne!(
        ja,
        serde_json::to_string(&c).unwrap(),
        "the seed is ignored"
    );
    // Files: written atomically, with provenance; the JSON reads back.
    let dir = tempfile::tempdir().unwrap();
    gyrowheel_report::noise::write(&a, &mut artifacts(dir.path())).unwrap();
    for f in [
        "noise.json",
        "noise.md",
        "noise.json.meta.json",
        "noise.md.meta.json",
    ] {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
    let text = std::fs::read(dir.path().join("noise.json")).unwrap();
    assert_eq!(text, ja_pretty(&a));
    let back: serde_json::Value = serde_json::from_slice(&text).unwrap();
    assert_eq!(back["format"], "gyrowheel-noise/1");
    assert_eq!(back["n_runs"], 6);
}

fn ja_pretty(st: &gyrowheel_studies::noise::NoiseStudy) -> Vec<u8> {
    serde_json::to_string_pretty(st).unwrap().into_bytes()
}

#[test]
fn derived_floor_matches_a_direct_monte_carlo_of_the_averaging() {
    // Dithered (σ_i ≈ 1 LSB): the formula holds.
    let m = preset();
    let c = floor_check(&m, 2048, 512, 3000, 11);
    assert!(
        (c.ratio - 1.0).abs() < 4.0 * c.relative_standard_error,
        "direct {} A vs derived {} A",
        c.measured_rms,
        c.derived
    );
    let f = CurrentFloor::new(&m, 2048);
    assert!(f.dithered);
    let se = (m.current_noise.powi(2) + m.current_resolution.powi(2) / 12.0).sqrt();
    assert!((f.sigma_eff - se).abs() <= 1e-15 * se);
    assert!((f.sigma_mean - se / 2048f64.sqrt()).abs() <= 1e-15 * se);
    // Quantization alone counts: with a 10× coarser ADC the floor grows accordingly.
    let coarse = floor_check(
        &gyrowheel_ratetable::sim::SensorModel {
            current_resolution: 10.0 * m.current_resolution,
            current_noise: 5.0 * m.current_resolution,
            ..m
        },
        2048,
        512,
        3000,
        12,
    );
    assert!(
        (coarse.ratio - 1.0).abs() < 4.0 * coarse.relative_standard_error,
        "{coarse:?}"
    );
}

#[test]
fn current_sensor_share_in_the_closed_loop_matches_the_derived_floor() {
    let s = reduced(40);
    let st = study(&s).unwrap();
    assert_eq!(st.n_runs, 80);
    assert_eq!(st.floor.samples, 4 * 256);
    // The floor RMS is the RMS of the per-run k·σ_ī with k = k_c/h_s (Eq. 15).
    let unit = gyrowheel_dynamics::Unit::design();
    let mut k2 = 0.0;
    for r in &st.runs {
        assert!(r.floor > 0.0);
        k2 += r.floor * r.floor;
    }
    assert!(((k2 / 80.0).sqrt() - st.floor_rms).abs() <= 1e-12 * st.floor_rms);
    let k = gyrowheel_studies::noise::rate_gain(&unit, 0.0, 0.0, 157.08);
    assert!((k - 0.05 / unit.design.h_s(157.08)).abs() < 1e-15);
    // The current sensor's own contribution (reported − applied currents through the
    // exact inverse) against the derived floor: 80 runs give the RMS to ±8 % (1σ).
    let cs = st.estimators[0].current_sensor_only.rms / st.floor_rms;
    assert!(
        (0.7..1.3).contains(&cs),
        "current-sensor share {cs} × the derived floor"
    );
    // With this preset the noise acceptance (1.5× the floor) holds on the reduced study too, and
    // the exact inverse is not worse than Eq. (18) with exact coefficients by much.
    assert!(st.acceptance.ratio < 1.5, "{:?}", st.acceptance);
    assert!(st.acceptance.ratio > 0.7, "{:?}", st.acceptance);
    assert_eq!(st.acceptance.estimator, st.estimators[0].estimator);
}

#[test]
fn ideal_sensors_leave_only_the_closed_loop_error() {
    // Ideal tilt and spin sensors and a current sensor far below the loop's error:
    // the exact inverse of the unit's map recovers the rate to the closed loop's
    // accuracy (nanoradians per second), far below any floor of interest.
    let s = NoiseSettings {
        sensors: gyrowheel_ratetable::sim::SensorModel {
            current_noise: 1e-12,
            ..gyrowheel_ratetable::sim::SensorModel::IDEAL
        },
        steps_per_period: 512,
        settle_periods: 120,
        ..reduced(4)
    };
    let st = study(&s).unwrap();
    let e = &st.estimators[0];
    assert!(e.reported.max_abs < 1e-8, "{:?}", e.reported);
    // Eq. (18) with exact coefficients keeps its linear model-form error (the Eq. 19
    // fit residual, ~1e-8…1e-7 rad/s): it cannot be below the exact inverse's.
    assert!(st.estimators[1].reported.rms >= e.reported.rms);
}

#[test]
fn bad_noise_and_montecarlo_settings_name_the_file_and_parameter() {
    let dir = tempfile::tempdir().unwrap();
    crate::settings_files::with_default_files(dir.path());
    let p = dir.path().join("noise.ron");
    std::fs::write(&p, "(rate_max: 5.0)").unwrap();
    let e = format!("{:#}", xtask::noise::load(&p).unwrap_err());
    assert!(e.contains("noise.ron") && e.contains("rate_max"), "{e}");
    std::fs::write(&p, "(n_conditons: 5)").unwrap();
    let e = format!("{:#}", xtask::noise::load(&p).unwrap_err());
    assert!(e.contains("noise.ron") && e.contains("n_conditons"), "{e}");
    std::fs::write(&p, "(sensors: (current_noise: -1.0))").unwrap();
    let e = format!("{:#}", xtask::noise::load(&p).unwrap_err());
    assert!(e.contains("current_noise"), "{e}");
    let q = dir.path().join("mc.ron");
    std::fs::write(&q, "(deviation: 10.0)").unwrap();
    let e = format!("{:#}", xtask::montecarlo::load(&q).unwrap_err());
    assert!(e.contains("mc.ron") && e.contains("deviation"), "{e}");
    assert!(xtask::noise::load(&dir.path().join("none.ron")).is_err());
    // The shipped settings load.
    xtask::noise::load(&assets("noise.ron")).unwrap();
    xtask::montecarlo::load(&assets("montecarlo.ron")).unwrap();
}

#[test]
fn montecarlo_is_deterministic_and_consistent() {
    let s = McSettings {
        n_units: 2,
        n_eval: 6,
        ga_generations: Some(2),
        figures: false,
        ..McSettings::default()
    };
    let unit = gyrowheel_dynamics::Unit::design();
    let train = xtask::settings_file::read_train(&assets("train.ron")).unwrap();
    let inp = gyrowheel_studies::montecarlo::Inputs {
        unit: &unit,
        grid: gyrowheel_ratetable::Grid::Paper,
        campaign: &Default::default(),
        train: &train,
    };
    let s = MonteCarloStudy::check(s).unwrap();
    let a = MonteCarloStudy::run(&s, &inp, &Silent).unwrap();
    let b = MonteCarloStudy::run(&s, &inp, &Silent).unwrap();
    let ja = serde_json::to_string(&a).unwrap();
    assert_eq!(ja, serde_json::to_string(&b).unwrap());
    assert_eq!(a.units.len(), 2);
    assert_eq!(a.ga_generations, 2);
    for u in &a.units {
        assert!(u.max_deviation <= 0.10 && u.max_deviation > 0.0, "{u:?}");
        for sp in [u.eq14, u.networks] {
            assert!(sp.max_abs >= sp.p95_abs && sp.p95_abs >= 0.0, "{u:?}");
            assert!(sp.rms <= sp.max_abs, "{u:?}");
        }
        // A unit off its design values: Eq. (14) cannot know it (errors of order
        // 1e-4…1e-2 rad/s over the envelope).
        assert!(u.eq14.max_abs > 1e-5, "{u:?}");
    }
    assert_ne!(a.units[0].deviation, a.units[1].deviation);
    assert!(a.eq14_max.max >= a.eq14_max.median && a.eq14_max.median >= a.eq14_max.min);
    let dir = tempfile::tempdir().unwrap();
    gyrowheel_report::montecarlo::write(&a, &mut artifacts(dir.path())).unwrap();
    assert!(dir.path().join("montecarlo.json").exists());
    assert!(dir.path().join("montecarlo.md.meta.json").exists());
}
