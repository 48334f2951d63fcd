//! The coupled estimator calibrated from a closed-loop campaign and tested on
//! independent closed-loop telemetry (gyrowheel-studies' coupled_loop), on a reduced
//! configuration: the design unit, a coarse disc grid (φ ∈ {0, 2, 4}°, 8 directions,
//! 2 spin rates, 3 table rates per axis), surfaces of degree 3/1 without κ̂, 16 evaluation runs
//! under the noise preset, a short slew; the spread over evaluation seeds and the paper's
//! networks scored inside the envelope they were trained on.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::TableRates;
use gyrowheel_studies::coupled_loop::{
    network_seed, CoupledLoop, CoupledLoopSettings, CoupledLoopStudy, DiscGrid, Inputs,
};
use gyrowheel_studies::kit::study::{
    Estimators, NetworksMade, PaperNetworks, Study as _, UnitEstimators,
};

/// The paper's networks of one evaluation seed, with how they were made.
struct Networks {
    estimator: gyrowheel_estimator::PaperEstimator,
    made: NetworksMade,
}

/// One unit with its network sets (one per evaluation seed, or none).
struct StudyUnit<'a> {
    unit: &'a Unit,
    networks: &'a [Networks],
}

/// The study on `units`, its settings checked here.
fn study(
    s: &CoupledLoopSettings,
    units: &[StudyUnit<'_>],
    progress: &dyn gyrowheel_studies::Progress,
) -> gyrowheel_studies::Result<CoupledLoopStudy> {
    let paper: Vec<Vec<PaperNetworks<'_>>> = units
        .iter()
        .map(|u| {
            u.networks
                .iter()
                .map(|n| PaperNetworks {
                    estimator: &n.estimator,
                    made: &n.made,
                })
                .collect()
        })
        .collect();
    let su: Vec<UnitEstimators<'_>> = units
        .iter()
        .zip(&paper)
        .map(|(u, p)| UnitEstimators {
            unit: u.unit,
            estimators: Estimators {
                paper: p,
                coupled: None,
            },
        })
        .collect();
    CoupledLoop::run(&s.clone().check()?, &Inputs { units: &su }, progress)
}
use gyrowheel_studies::dynamic::SlewSettings;

fn reduced(seed: u64) -> CoupledLoopSettings {
    CoupledLoopSettings {
        rates: TableRates::Even {
            count: 3,
            max: 0.05,
        },
        grid: DiscGrid {
            tilts_deg: vec![0.0, 2.0, 4.0],
            directions: 8,
            spin_rates: vec![133.52, 180.64],
        },
        // Without κ̂ (identified by a nonlinear search on the surface residual, which
        // the loop's irregular share moves: see docs/coupled.md), the surfaces are a
        // linear fit of the data, the same for both calibrations.
        surfaces: SurfaceSettings {
            deg_xy: 3,
            deg_z: 1,
            kappa_scaling: false,
        },
        n_eval: 16,
        slew: SlewSettings {
            rest: 0.2,
            acceleration: (0.008, -0.006),
            accelerate: 1.0,
            coast: 0.2,
            after: 0.1,
        },
        ramp_periods: 40,
        ramp_average_periods: 20,
        networks: false,
        seed,
        ..CoupledLoopSettings::default()
    }
}

#[test]
fn coupled_loop_reads_at_the_floor_and_measures_the_rate_derivative_term() {
    let unit = Unit::design();
    let s = reduced(2017);
    let su = [StudyUnit {
        unit: &unit,
        networks: &[],
    }];
    let st = study(&s, &su, &gyrowheel_studies::Silent).unwrap();
    assert_eq!(st.units[0].seeds.len(), 1);
    let u = &st.units[0].seeds[0];
    let row = |name: &str| {
        u.estimators
            .iter()
            .find(|e| e.name.starts_with(name))
            .unwrap_or_else(|| panic!("{name} in {:?}", u.estimators))
    };
    let exact = row("exact inverse");
    let ideal = row("coupled, ideal loop");
    // (1) Without noise, what the closed loop adds to the ideal loop (the exact
    // inverse of the ideal map on noise-free closed-loop telemetry: RK4 and the
    // harmonics the resonators do not hold) is below 1 % of the current-noise floor,
    // and the closed-loop-calibrated estimator's own excess under noise (against the
    // exact inverse on the same runs) stays far below the floor even with these coarse
    // surfaces' model error removed from the comparison: the steady- and the
    // closed-loop-calibrated estimators of the same grid differ by less than 5 % of it.
    let steady = row("coupled, steady");
    let cl = row("coupled, closed-loop");
    assert!(u.loop_share_rms > 0.0 && u.loop_share_rms < 0.01 * u.floor);
    assert!(
        (u.loop_share_after_rms - u.loop_share_rms).abs() < 0.05 * u.floor,
        "loop share {:.3e} -> {:.3e}",
        u.loop_share_rms,
        u.loop_share_after_rms
    );
    assert!((steady.noise_free_rms - cl.noise_free_rms).abs() < 0.05 * u.floor);
    // (2) Paired against the floor on the same noisy runs: the exact inverse's RMS is
    // the floor within its sampling (the 95 % interval of 32 errors, ±35 %) and the
    // tilt and spin sensors' ~10 % share; the ideal-loop-calibrated coupled estimator
    // adds less than 5 % of the floor to it.
    assert!(
        exact.ratio_low < 1.15 && exact.ratio_high > 0.95,
        "exact inverse {:.3} ({:.3}–{:.3})",
        exact.ratio,
        exact.ratio_low,
        exact.ratio_high
    );
    assert!(
        ideal.excess_rms < 0.05 * u.floor,
        "ideal-loop coupled excess {:.3e} against the floor {:.3e}",
        ideal.excess_rms,
        u.floor
    );
    assert!((ideal.ratio - exact.ratio).abs() < 0.05);
    // (3) The ω̇_c term: the diagonal is the inertia torque J/k_c within 10 %, and as a
    // rate error the off-diagonal is κ = J/H within 10 % (docs/gyro.md measured
    // 3.6e-3 s against 3.44e-3 s).
    let sl = st.slew.as_ref().unwrap();
    let t = &sl.term;
    for k in 0..2 {
        assert!(
            (t.d[k][k] / t.inertia_only - 1.0).abs() < 0.1,
            "D = {:?} against J/k_c = {}",
            t.d,
            t.inertia_only
        );
        assert!(
            (t.rate_equivalent[k][1 - k].abs() / t.kappa - 1.0).abs() < 0.1,
            "A⁻¹D = {:?} against κ = {}",
            t.rate_equivalent,
            t.kappa
        );
    }
}

/// The reduced configuration cut further (10 calibration conditions, surfaces 1/1,
/// `n_eval` runs per seed).
fn tiny(seed: u64, eval_seeds: &[u64], n_eval: usize) -> CoupledLoopSettings {
    CoupledLoopSettings {
        grid: DiscGrid {
            tilts_deg: vec![0.0, 4.0],
            directions: 4,
            spin_rates: vec![133.52, 180.64],
        },
        surfaces: SurfaceSettings {
            deg_xy: 1,
            deg_z: 1,
            kappa_scaling: false,
        },
        n_eval,
        eval_seeds: eval_seeds.to_vec(),
        ..reduced(seed)
    }
}

fn run_at(threads: usize, s: &CoupledLoopSettings, networks: &[Networks]) -> CoupledLoopStudy {
    let unit = Unit::design();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let su = [StudyUnit {
        unit: &unit,
        networks,
    }];
    pool.install(|| study(s, &su, &gyrowheel_studies::Silent))
        .unwrap()
}

macro_rules! json {
    ($v:expr) => {
        serde_json::to_string($v).unwrap()
    };
}

#[test]
fn coupled_loop_is_deterministic_at_any_thread_count() {
    // Two evaluation seeds on the calibrations of seed 3: the same bits at 1 and 2
    // threads.
    let two = run_at(1, &tiny(3, &[3, 4], 3), &[]);
    assert_eq!(json!(&two), json!(&run_at(2, &tiny(3, &[3, 4], 3), &[])));
    let u = &two.units[0];
    assert_eq!(u.seeds.len(), 2);
    assert_eq!((u.seeds[0].seed, u.seeds[1].seed), (3, 4));
    // The seeds draw other conditions and noise.
    assert_ne!(u.seeds[0].floor, u.seeds[1].floor);
    for (a, b) in u.seeds[0].estimators.iter().zip(&u.seeds[1].estimators) {
        assert_ne!(a.rms, b.rms, "{}", a.name);
    }
    // Per seed, a 2-seed run is the 1-seed runs bit for bit (the calibrations are
    // shared, the evaluation of a seed depends on that seed alone); no `eval_seeds` is
    // the one seed `seed`.
    let one3 = run_at(2, &tiny(3, &[3], 3), &[]);
    let one4 = run_at(1, &tiny(3, &[4], 3), &[]);
    let none = run_at(2, &tiny(3, &[], 3), &[]);
    assert_eq!(json!(&u.seeds[0]), json!(&one3.units[0].seeds[0]));
    assert_eq!(json!(&u.seeds[1]), json!(&one4.units[0].seeds[0]));
    assert_eq!(json!(&none.units[0].seeds), json!(&one3.units[0].seeds));
    assert_eq!(json!(&u.calibrations), json!(&one4.units[0].calibrations));
    // The spread: per estimator the ratio of every seed, in order, and min ≤ median ≤ max
    // of them (the median of two is their mean).
    assert_eq!(u.spread.len(), u.seeds[0].estimators.len());
    for (j, sp) in u.spread.iter().enumerate() {
        let r = [
            u.seeds[0].estimators[j].ratio,
            u.seeds[1].estimators[j].ratio,
        ];
        assert_eq!(sp.ratio, r.to_vec(), "{}", sp.name);
        assert_eq!(sp.seeds, vec![3, 4]);
        assert_eq!(sp.ratio_min, r[0].min(r[1]));
        assert_eq!(sp.ratio_max, r[0].max(r[1]));
        assert_eq!(sp.ratio_median, 0.5 * (r[0] + r[1]));
        assert_eq!(sp.runs, 6);
    }
}

/// The paper's networks of the design unit on the paper's quadrant grid (λ in [0°,
/// 90°]), 1 GA generation, one training per network (fast).
fn quadrant_networks(seed: u64) -> Networks {
    let unit = Unit::design();
    let camp = gyrowheel_ratetable::run_campaign(
        &unit,
        &gyrowheel_ratetable::Grid::Paper,
        &Default::default(),
        &gyrowheel_ratetable::Silent,
    )
    .unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/train.ron");
    let mut t = xtask::settings_file::read_train(&path).unwrap();
    t.ga.generations = 1;
    t.restarts = 1;
    t.accuracy.enabled = false;
    let m = gyrowheel_gaann::train_paper_model(
        &gyrowheel_studies::campaign_data(&camp.fits, "paper"),
        &t.check().unwrap(),
        seed,
        &gyrowheel_gaann::Silent,
    )
    .unwrap();
    Networks {
        estimator: gyrowheel_estimator::PaperEstimator::from_model(&m).unwrap(),
        made: NetworksMade {
            campaign: "steady campaign, paper grid".into(),
            training_seed: seed,
            ..NetworksMade::default()
        },
    }
}

#[test]
fn coupled_loop_scores_the_networks_inside_their_trained_quadrant_per_seed() {
    let seeds = [3, 4];
    let nets: Vec<Networks> = seeds
        .iter()
        .map(|&e| quadrant_networks(network_seed(e)))
        .collect();
    let s = tiny(3, &seeds, 12);
    // One network set per evaluation seed, or none.
    let unit = Unit::design();
    let e = study(
        &s,
        &[StudyUnit {
            unit: &unit,
            networks: &nets[..1],
        }],
        &gyrowheel_studies::Silent,
    )
    .expect_err("one network set for two seeds is refused")
    .to_string();
    assert!(e.contains("eval_seeds"), "{e}");
    let st = run_at(2, &s, &nets);
    let u = &st.units[0];
    for (k, sd) in u.seeds.iter().enumerate() {
        let info = sd.networks.as_ref().unwrap();
        assert_eq!(info.training_seed, network_seed(seeds[k]));
        assert!(!info.full_disc);
        let net = sd
            .estimators
            .iter()
            .find(|r| r.name.starts_with("paper networks"))
            .unwrap();
        // Trained on the quadrant, scored on the runs drawn inside it only: some of the
        // full disc's 12, not all; everything else on every run, against the floor of
        // its own runs.
        assert!(
            net.runs > 0 && net.runs < sd.n_runs,
            "seed {}: {} of {} runs",
            sd.seed,
            net.runs,
            sd.n_runs
        );
        for r in sd.estimators.iter().filter(|r| r.name != net.name) {
            assert_eq!(r.runs, sd.n_runs, "{}", r.name);
            assert_eq!(r.floor, sd.floor, "{}", r.name);
        }
        assert!(net.ratio.is_finite() && net.ratio > 0.0);
    }
    // Each seed its own networks and draws; the networks' spread over both seeds.
    let rows: Vec<_> = u
        .seeds
        .iter()
        .map(|sd| sd.estimators.last().unwrap().clone())
        .collect();
    assert_ne!(rows[0].rms, rows[1].rms);
    let sp = u.spread.last().unwrap();
    assert!(sp.name.starts_with("paper networks"));
    assert_eq!(sp.ratio, vec![rows[0].ratio, rows[1].ratio]);
    assert_eq!(sp.runs, rows[0].runs + rows[1].runs);
    // A seed's networks row is that of its 1-seed run with its own networks.
    let one = run_at(1, &tiny(3, &[4], 12), &nets[1..]);
    assert_eq!(json!(&u.seeds[1]), json!(&one.units[0].seeds[0]));
}

#[test]
fn coupled_loop_settings_file_loads_with_three_seeds_and_the_networks() {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/coupled-loop.ron");
    let s = xtask::coupled_loop::load(&p).unwrap().settings;
    assert_eq!(s.evaluation_seeds(), vec![2017, 2018, 2019]);
    assert!(s.networks && s.noisy_calibration);
    assert_eq!(s.n_eval, 200);
    // A seed given twice is refused, the file and the field named.
    let dir = tempfile::tempdir().unwrap();
    crate::settings_files::with_default_files(dir.path());
    let bad = dir.path().join("bad.ron");
    std::fs::write(&bad, "(eval_seeds: [1, 2, 1])").unwrap();
    let e = format!("{:#}", xtask::coupled_loop::load(&bad).unwrap_err());
    assert!(e.contains("eval_seeds") && e.contains("bad.ron"), "{e}");
}
