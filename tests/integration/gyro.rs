//! The GyroWheel as a gyro (gyrowheel-studies `dynamic`): the study's gain and phase
//! against a hand sine test (the same closed-loop run, a hand-written spin-period
//! moving average of the current, Eq. 18 by hand and a direct correlation at the test
//! frequency over the whole samples), and `cargo xtask gyro` on a very reduced
//! configuration writing its files.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::profile::TableProfile;
use gyrowheel_ratetable::sim::{ClosedLoopSettings, Segment, Sensors, Simulation};
use gyrowheel_ratetable::Axis;
use gyrowheel_studies::dynamic::{
    exact_estimator, run_rng, Dynamic, Filter, GyroSettings, Inputs, SineSettings, SlewSettings,
    StepSettings,
};
use gyrowheel_studies::kit::study::{Estimators, Study as _};
use std::f64::consts::TAU;

fn reduced() -> GyroSettings {
    GyroSettings {
        filters: vec![Filter::MovingAverage],
        settle_periods: 6,
        sine: SineSettings {
            frequencies: vec![0.2, 2.0, 8.0],
            settle: 0.4,
            fit_seconds: 1.0,
            min_periods: 1,
            ..SineSettings::default()
        },
        step: StepSettings {
            duration: 0.6,
            tail: 0.15,
            ..StepSettings::default()
        },
        slew: SlewSettings {
            rest: 0.2,
            acceleration: (0.04, -0.03),
            accelerate: 0.5,
            coast: 0.2,
            after: 0.2,
        },
        networks: false,
        coupled: false,
        ..GyroSettings::default()
    }
}

/// The hand sine test at the study's k-th frequency about x: gain and phase of ω̂_x
/// against ω_x.
fn hand_sine(s: &GyroSettings, unit: &Unit, k: usize) -> (f64, f64) {
    let f = s.sine.frequencies[k];
    let c = exact_estimator(s, unit).unwrap();
    let cl = ClosedLoopSettings {
        steps_per_period: s.steps_per_period,
        sensors: Sensors::Custom(s.sensors),
        ..ClosedLoopSettings::default()
    };
    // The study's run of this frequency and axis: its noise stream and its settling.
    let mut sim = Simulation::at_steady_state(
        unit,
        &s.point(),
        Axis::X,
        0.0,
        &cl,
        run_rng(s.seed, 2 * k as u64),
    )
    .unwrap();
    sim.run(&[Segment::Hold {
        rate: 0.0,
        periods: s.settle_periods,
        average: true,
    }])
    .unwrap();
    let prof = TableProfile::Sine {
        amplitude: (s.sine.amplitude, 0.0),
        frequency: f,
        phase: (0.0, 0.0),
    };
    let periods = ((s.sine.fit_seconds * f).ceil() as usize).max(s.sine.min_periods);
    let dur = s.sine.settle + periods as f64 / f;
    let (mut t, mut w, mut iy) = (vec![], vec![], vec![]);
    sim.run_table_profile(&prof, dur, &mut |x| {
        t.push(x.t);
        w.push(x.table_rate.0);
        iy.push(x.i_y);
    })
    .unwrap();
    // Moving average over one spin period: the mean of the last n readings.
    let n = s.steps_per_period;
    let h = sim.h;
    let start = (s.sine.settle / h).ceil() as usize;
    assert!(start >= n);
    let len = (periods as f64 / f / h).round() as usize;
    let (mut zw, mut ze) = (num(0.0, 0.0), num(0.0, 0.0));
    let mut sum: f64 = iy[start + 1 - n..=start].iter().sum();
    for j in start..(start + len).min(t.len()) {
        if j > start {
            sum += iy[j] - iy[j - n];
        }
        let est = -c.k_ty * (sum / n as f64) - c.delta_rex;
        let e = num((TAU * f * t[j]).cos(), -(TAU * f * t[j]).sin());
        zw = add(zw, scale(e, w[j]));
        ze = add(ze, scale(e, est));
    }
    // ratio of phasors; the mean of ω̂ (its offset) leaks by < 1/(number of samples)
    let g = (ze.0.hypot(ze.1)) / (zw.0.hypot(zw.1));
    let ph = ze.1.atan2(ze.0) - zw.1.atan2(zw.0);
    (
        g,
        (ph + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI,
    )
}

fn num(a: f64, b: f64) -> (f64, f64) {
    (a, b)
}
fn add(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0 + b.0, a.1 + b.1)
}
fn scale(a: (f64, f64), k: f64) -> (f64, f64) {
    (a.0 * k, a.1 * k)
}

#[test]
fn gyro_study_matches_a_hand_sine_test_and_the_moving_average_at_low_frequency() {
    let unit = Unit::design();
    let s = reduced();
    // The study runs Eq. (18) with the exact coefficients (`eq18-exact`) alone.
    let st = Dynamic::run(
        &s.clone().check().unwrap(),
        &Inputs {
            unit: &unit,
            estimators: Estimators::none(),
        },
        &gyrowheel_studies::Silent,
    )
    .unwrap();
    let ch = &st.channels[0];
    for k in 0..s.sine.frequencies.len() {
        let (g, ph) = hand_sine(&s, &unit, k);
        let p = ch.response[0][k];
        assert!(
            (p.gain / g - 1.0).abs() < 2e-3,
            "{} Hz: study gain {} vs hand {g}",
            p.frequency,
            p.gain
        );
        let d = (p.phase - ph + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI;
        assert!(
            d.abs() < 3e-3,
            "{} Hz: study phase {} vs hand {ph} rad",
            p.frequency,
            p.phase
        );
    }
    // At the lowest frequency the response is the moving average's to within the
    // loop's share: |H| = |sin(πfT)/(πfT)| and the delay T/2 (the loop adds ≈ 1 ms).
    let t = st.spin_period;
    let p = ch.response[0][0];
    let u = std::f64::consts::PI * p.frequency * t;
    assert!((p.gain - (u.sin() / u).abs()).abs() < 0.01, "{p:?}");
    let delay = -p.phase / (TAU * p.frequency);
    assert!(
        delay > t / 2.0 - 1e-3 && delay < t / 2.0 + 0.1 * t,
        "phase delay {delay} s at {} Hz vs T/2 = {} s",
        p.frequency,
        t / 2.0
    );
}

/// The gyro settings `s` as a settings file naming the design unit of assets/ (the file
/// field beside the study's settings).
fn with_design_unit(s: &GyroSettings) -> String {
    let unit = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/units/design.ron");
    let text = ron::to_string(s).unwrap();
    format!("(unit: {:?}, {}", unit.display().to_string(), &text[1..])
}

#[test]
fn xtask_gyro_writes_its_section_figures_and_data() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = reduced();
    s.filters = vec![Filter::Raw, Filter::MovingAverage];
    let cfg = dir.path().join("gyro.ron");
    std::fs::write(&cfg, with_design_unit(&s)).unwrap();
    let out = dir.path().join("out");
    xtask::run(xtask::Command::Gyro(xtask::gyro::Args {
        config: Some(cfg.clone()),
        out: out.clone(),
        seed: None,
        quiet: true,
        envelope: None,
    }))
    .unwrap();
    for f in [
        "gyro.md",
        "gyro.json",
        "gyro_response.csv",
        "gyro_step.csv",
        "gyro_slew.csv",
        "gyro_bode.png",
        "gyro_step.png",
        "gyro_slew.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
        assert!(out.join(format!("{f}.meta.json")).is_file(), "{f} sidecar");
    }
    let md = std::fs::read_to_string(out.join("gyro.md")).unwrap();
    assert!(md.starts_with("## As a gyro"), "{md}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("gyro.json")).unwrap()).unwrap();
    assert_eq!(j["channels"].as_array().unwrap().len(), 2);
    // A bad setting is refused with the parameter named, and nothing is written.
    s.sine.amplitude = 1.0;
    std::fs::write(&cfg, with_design_unit(&s)).unwrap();
    let out2 = dir.path().join("out2");
    let e = xtask::run(xtask::Command::Gyro(xtask::gyro::Args {
        config: Some(cfg),
        out: out2.clone(),
        seed: None,
        quiet: true,
        envelope: None,
    }))
    .unwrap_err();
    assert!(format!("{e:#}").contains("sine.amplitude"), "{e:#}");
    assert!(!out2.exists());
}

/// `assets/gyro.ron` is the built-in default (its paths resolved), and the pipeline's
/// configuration names the reduced study, which loads.
#[test]
fn gyro_settings_files_are_the_default_and_the_pipeline_names_the_reduced_one() {
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let f = xtask::gyro::load(&assets.join("gyro.ron")).unwrap();
    let d = GyroSettings::default();
    assert_eq!(*f.settings, d);
    assert_eq!(f.files.unit, assets.join("units/design.ron"));
    assert_eq!(f.files.train, assets.join("train.ron"));
    let cfg = xtask::pipeline::load(&assets.join("pipeline.ron"), true).unwrap();
    let g = cfg.gyro.expect("pipeline.ron names the gyro study");
    assert!(g.sine.frequencies.len() < d.sine.frequencies.len());
    assert_eq!(g.sine.frequencies[..2], [0.2, 0.5]);
}

#[test]
fn gyro_envelope_scales_the_moving_average_with_the_spin_period() {
    // MA(T) with T = 2π/ωs: its own delay is (T − h)/2 exactly, and the measured
    // bandwidth must grow with the spin rate (the −3 dB point of the filter alone is
    // near 0.443/T, 1.35× higher at 180.64 than at 133.52 rad/s).
    use gyrowheel_studies::gyro_envelope::{EnvelopeSettings, GyroEnvelope, OperatingPoint};
    let unit = Unit::design();
    let base = GyroSettings {
        sine: SineSettings {
            frequencies: vec![0.2, 0.5, 5.0, 8.0, 10.0, 12.0, 15.0],
            settle: 0.4,
            fit_seconds: 0.5,
            min_periods: 1,
            ..SineSettings::default()
        },
        ..reduced()
    };
    let p = |omega_s| OperatingPoint {
        tilt_deg: 2.0,
        lambda_deg: 30.0,
        omega_s,
    };
    let s = EnvelopeSettings {
        conditions: vec![p(133.52), p(180.64)],
    };
    let checked_base = base.clone().check().unwrap();
    let e = GyroEnvelope::run(
        &s.check().unwrap(),
        &gyrowheel_studies::gyro_envelope::Inputs {
            unit: &unit,
            base: &checked_base,
            estimators: Estimators::none(),
        },
        &gyrowheel_studies::progress::Silent,
    )
    .unwrap();
    assert_eq!(e.rows.len(), 2);
    for r in &e.rows {
        let t = TAU / r.condition.omega_s;
        let h = t / base.steps_per_period as f64;
        assert!((r.spin_period - t).abs() < 1e-15);
        assert!(((r.filter_delay - (t - h) / 2.0) / t).abs() < 1e-9, "{r:?}");
        // at DC the loop adds no delay of its own (its phase is cubic at low
        // frequency): the group delay there is the filter's
        let loop_share = r.group_delay - r.filter_delay;
        assert!(loop_share.abs() < 0.02 * t, "{r:?}");
    }
    let (lo, hi) = (&e.rows[0], &e.rows[1]);
    let (blo, bhi) = (
        lo.bandwidth.frequency().unwrap(),
        hi.bandwidth.frequency().unwrap(),
    );
    let ratio = bhi / blo;
    assert!(
        ratio > 1.0 && ratio < 180.64 / 133.52 * 1.1,
        "{blo} Hz -> {bhi} Hz"
    );
    assert!(hi.group_delay < lo.group_delay);
}

#[test]
fn xtask_gyro_envelope_writes_its_table_and_refuses_a_condition_outside_the_envelope() {
    let dir = tempfile::tempdir().unwrap();
    let s = reduced();
    std::fs::write(dir.path().join("base.ron"), with_design_unit(&s)).unwrap();
    let env = dir.path().join("env.ron");
    let write_env = |omega_s: f64| {
        std::fs::write(
            &env,
            format!("(gyro: \"base.ron\", conditions: [(tilt_deg: 1.0, lambda_deg: 45.0, omega_s: {omega_s:?})])"),
        )
        .unwrap()
    };
    write_env(170.0);
    let out = dir.path().join("out");
    let args = |out: &std::path::Path| xtask::gyro::Args {
        config: None,
        out: out.to_path_buf(),
        seed: None,
        quiet: true,
        envelope: Some(env.clone()),
    };
    xtask::run(xtask::Command::Gyro(args(&out))).unwrap();
    for f in ["gyro-envelope.md", "gyro-envelope.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
        assert!(out.join(format!("{f}.meta.json")).is_file(), "{f} sidecar");
    }
    let md = std::fs::read_to_string(out.join("gyro-envelope.md")).unwrap();
    assert!(
        md.contains("| 1 | 45 | 170 |") && md.contains("MA(T)"),
        "{md}"
    );
    write_env(100.0);
    let out2 = dir.path().join("out2");
    let e = xtask::run(xtask::Command::Gyro(args(&out2))).unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("env.ron") && msg.contains("conditions[0].omega_s"),
        "{msg}"
    );
    assert!(!out2.exists());
}
