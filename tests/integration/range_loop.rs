//! The range study's closed-loop part (gyrowheel-studies' range_loop) on a reduced
//! configuration: the design unit, the narrow coupled calibration of the range study,
//! 4 disc conditions per (mode, |ω|), |ω| ∈ {0.05, 0.1, 0.2} rad/s, the default loop
//! timing (24 periods of settling, 25 of averaging, 512 steps per period). At 0.05 rad/s
//! the loop adds what coupled_loop measured (~1e-9 rad/s), the loop's share grows with
//! |ω|, the held tilt stays held, and the result is the same bits at 1 and 2 threads.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::TableRates;
use gyrowheel_studies::evaluate::RateMode;
use gyrowheel_studies::kit::study::Study as _;
use gyrowheel_studies::range_loop::{ClosedLoop, Inputs, LoopReaders, LoopSettings, RangeLoop};
use gyrowheel_studies::sample::Sampling;
use gyrowheel_studies::Silent;

fn run(
    unit: &Unit,
    est: &gyrowheel_estimator::coupled::CoupledEstimator,
    threads: usize,
) -> RangeLoop {
    let s = LoopSettings {
        enabled: true,
        magnitudes: vec![0.05, 0.1, 0.2],
        n_conditions: 4,
        ..LoopSettings::default()
    }
    .check()
    .unwrap();
    let quadrant = Sampling::of_unit(unit, 1.0);
    let disc = Sampling {
        lambda_max_deg: 360.0,
        ..quadrant.clone()
    };
    let inputs = Inputs {
        unit,
        seed: 2017,
        quadrant: &quadrant,
        disc: &disc,
        readers: LoopReaders {
            networks: vec![],
            coupled: vec![("narrow", est)],
        },
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| ClosedLoop::run(&s, &inputs, &Silent).unwrap())
}

#[test]
fn range_loop_matches_coupled_loop_at_005_share_grows_with_rate_same_bits_any_threads() {
    let unit = Unit::design();
    let (model, _, _) = gyrowheel_studies::coupled::steady_disc_calibration(
        &unit,
        &TableRates::default(),
        &SurfaceSettings::default(),
        "range-loop-test",
    )
    .unwrap();
    let est = model
        .compile(std::path::Path::new("range-loop-test"))
        .unwrap();
    let a = run(&unit, &est, 2);
    for b in &a.behaviour {
        eprintln!(
            "{} {}: share rms {:.3e} max {:.3e}; rate part rms {:.3e} max {:.3e}; k·Δī rms {:.3e}; tilt {:.3e} (noisy {:.3e}); peak {:.3} A; settling {:.3e}",
            b.mode, b.rate, b.share.rms, b.share.max_abs, b.share_increment.rms,
            b.share_increment.max_abs, b.share_gain.rms, b.tilt_deviation_max,
            b.tilt_deviation_max_noisy, b.peak_current, b.settling.max_abs
        );
    }
    let b = |mode: RateMode, r: f64| a.behaviour(mode, r).expect("behaviour");
    let cell = |est: &str, cal: &str, mode: RateMode, r: f64, t: &str| {
        a.cell(est, cal, mode, r, t)
            .unwrap_or_else(|| panic!("no cell {est} {cal} {mode} {r} {t}"))
            .stats[0]
    };
    for mode in [RateMode::SingleAxis, RateMode::Both] {
        // At 0.05 rad/s the loop adds what coupled_loop measured on its 200 runs
        // (noise-free exact inverse 9.0e-10 RMS, 2.8e-9 max): ~1e-9, within 1e-8.
        let share = b(mode, 0.05).share;
        assert!(
            share.rms > 1e-10 && share.rms < 5e-9 && share.max_abs < 1e-8,
            "{mode}: loop share at 0.05 rad/s {share:?}"
        );
        let d = cell("coupled", "narrow", mode, 0.05, "loop-minus-steady");
        assert!(
            d.max_abs < 1e-8,
            "{mode}: loop − steady at 0.05 rad/s {d:?}"
        );
        // The part of the share that depends on the rate grows with |ω|.
        let inc: Vec<f64> = [0.05, 0.1, 0.2]
            .iter()
            .map(|&r| b(mode, r).share_increment.rms)
            .collect();
        assert!(
            inc[0] < inc[1] && inc[1] < inc[2],
            "{mode}: rate part {inc:?}"
        );
        for r in [0.05, 0.1, 0.2] {
            let x = b(mode, r);
            // The loop settles and holds the tilt at every rate.
            assert!(x.settling.max_abs < 1e-11, "{mode} {r}: {x:?}");
            assert!(
                x.tilt_deviation_max < 1e-7 && x.tilt_mean_max < 1e-9,
                "{mode} {r}: {x:?}"
            );
        }
        // The coil currents grow with the rate (H ω / k_c): past the preset's ±2 A
        // converter at 0.2 rad/s, where the clipped readings lose the rate; inside it
        // at 0.05 rad/s, where clipping changes nothing.
        let (lo, hi) = (b(mode, 0.05), b(mode, 0.2));
        assert!(
            lo.peak_current < 2.0 && hi.steady_mean_current_max > 2.0,
            "{lo:?} {hi:?}"
        );
        assert_eq!(lo.runs_beyond_full_scale, 0);
        assert_eq!(
            cell("coupled", "narrow", mode, 0.05, "preset"),
            cell("coupled", "narrow", mode, 0.05, "preset-clipped")
        );
        let clipped = cell("coupled", "narrow", mode, 0.2, "preset-clipped");
        assert!(
            clipped.max_abs > 1e-3,
            "{mode}: clipped at 0.2 rad/s {clipped:?}"
        );
    }
    // Under the preset the exact inverse sits near the current-noise floor at every
    // rate (single-axis: one axis per run; 4 runs, so a wide sampling band).
    for r in [0.05, 0.1, 0.2] {
        let floor = a
            .floor
            .iter()
            .find(|f| f.0 == RateMode::SingleAxis && f.1 == r)
            .unwrap()
            .2;
        let rms = cell("exact-inverse", "truth", RateMode::SingleAxis, r, "preset").rms;
        assert!(
            rms > 0.4 * floor && rms < 2.5 * floor,
            "{r}: RMS {rms:e} against the floor {floor:e}"
        );
    }
    // Same bits at 1 thread.
    let one = run(&unit, &est, 1);
    assert_eq!(one, a);
}

#[test]
fn range_loop_settings_in_the_file_and_bad_values_name_the_field() {
    let s = xtask::range::load(&crate::cli::assets().join("range.ron"))
        .unwrap()
        .settings;
    assert!(s.closed_loop.enabled, "{:?}", s.closed_loop);
    assert_eq!(s.closed_loop.magnitudes, vec![0.05, 0.1, 0.15, 0.2]);
    let dir = tempfile::tempdir().unwrap();
    crate::settings_files::with_default_files(dir.path());
    let bad = dir.path().join("bad-loop.ron");
    std::fs::write(&bad, "(closed_loop: (enabled: true, adc_full_scale: -2.0))").unwrap();
    let msg = xtask::range::load(&bad).unwrap_err().to_string();
    assert!(
        msg.contains("bad-loop.ron") && msg.contains("closed_loop.adc_full_scale"),
        "{msg}"
    );
    std::fs::write(&bad, "(closed_loop: (n_runs: 3))").unwrap();
    let msg = xtask::range::load(&bad).unwrap_err().to_string();
    assert!(msg.contains("n_runs"), "{msg}");
}
