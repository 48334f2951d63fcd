//! Beyond the table's range, end to end on a reduced configuration (one training
//! seed, 60 conditions per cell, three magnitudes): the coupled estimator stays exact
//! past the table's range, the networks' error grows, the wider table helps the
//! networks at 0.2 rad/s, ω_cz leaks in as φ·ω_cz and the ω_cz terms take it out.
use crate::cli::assets;
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::evaluate::RateMode;
use gyrowheel_studies::kit::study::Study as _;
use gyrowheel_studies::range::{Inputs, Range, RangeSettings, RangeStudy};
use gyrowheel_studies::Silent;

fn max(
    s: &RangeStudy,
    part: &str,
    cal: &str,
    est: &str,
    mode: RateMode,
    rate: f64,
    wz: f64,
) -> f64 {
    s.cell(part, cal, est, mode, rate, wz)
        .unwrap_or_else(|| panic!("no cell {part} {cal} {est} {mode} {rate} {wz}"))
        .spread(|st| st.max_abs)
        .1
}

#[test]
fn range_study_coupled_exact_past_the_table_networks_degrade_omega_z_corrected() {
    let train = xtask::settings_file::read_train(&assets().join("train.ron"))
        .unwrap()
        .check()
        .unwrap();
    let settings = RangeSettings {
        magnitudes: vec![0.05, 0.1, 0.2],
        omega_z: vec![0.0, 0.1],
        n_eval: 60,
        n_third: 10,
        network_seeds: 1,
        ..RangeSettings::default()
    };
    let unit = Unit::design();
    let s = Range::run(
        &settings.check().unwrap(),
        &Inputs {
            unit: &unit,
            train: &train,
        },
        &Silent,
    )
    .unwrap();
    let m = |part, cal, est, mode, rate, wz| max(&s, part, cal, est, mode, rate, wz);

    // At 0.05 rad/s both estimators read as today (rates uniform in ±0.05), within
    // the sampling: the same order of magnitude.
    for (est, mode) in [
        ("coupled", RateMode::SingleAxis),
        ("coupled", RateMode::Both),
        ("networks", RateMode::Both),
    ] {
        let (at, today) = (
            m("magnitude", "narrow", est, mode, 0.05, 0.0),
            m("within", "narrow", est, mode, 0.05, 0.0),
        );
        assert!(
            at > 0.5 * today && at < 2.0 * today,
            "{est} {mode}: {at:e} at 0.05 rad/s against {today:e} today"
        );
    }
    // The coupled model is exact for the ideal loop at any rate: calibrated on
    // ±0.05 rad/s it still reads 0.2 rad/s to the surface fit's level.
    for mode in [RateMode::SingleAxis, RateMode::Both] {
        let e = m("magnitude", "narrow", "coupled", mode, 0.2, 0.0);
        assert!(e < 1e-9, "coupled {mode} at 0.2 rad/s: {e:e}");
    }
    // The networks (Eq. 28, linear in i) degrade past the range, monotonically.
    for mode in [RateMode::SingleAxis, RateMode::Both] {
        let e: Vec<f64> = [0.05, 0.1, 0.2]
            .iter()
            .map(|&r| m("magnitude", "narrow", "networks", mode, r, 0.0))
            .collect();
        assert!(e[0] < e[1] && e[1] < e[2], "networks {mode}: {e:?}");
    }
    // The wider table beats today's at 0.2 rad/s (single-axis, where the fit of
    // Eq. 20 is what limits), and costs accuracy inside ±0.05.
    let (n02, w02) = (
        m(
            "magnitude",
            "narrow",
            "networks",
            RateMode::SingleAxis,
            0.2,
            0.0,
        ),
        m(
            "magnitude",
            "wide",
            "networks",
            RateMode::SingleAxis,
            0.2,
            0.0,
        ),
    );
    assert!(
        w02 < n02,
        "wide {w02:e} against narrow {n02:e} at 0.2 rad/s"
    );
    // The third and fourth orders are round-off; the second is not.
    for o in &s.orders {
        assert!(o.second.max_abs > 1e-7, "{o:?}");
        assert!(o.third.max_abs < 1e-12 && o.fourth.max_abs < 1e-12, "{o:?}");
    }
    // ω_cz: both estimators degrade by about φ·|ω_cz|; the ω_cz terms recover it.
    let phi_max = unit.envelope.tilt_max();
    for est in ["networks", "coupled"] {
        let e = m("omega_z", "narrow", est, RateMode::Both, 0.05, 0.1);
        assert!(e > 0.3 * phi_max * 0.1, "{est} at ω_cz = 0.1: {e:e}");
        let sens = m("sensitivity", "narrow", est, RateMode::Both, 0.05, 0.0);
        assert!(
            sens > 0.5 * phi_max && sens < 1.1 * phi_max,
            "{est}: |∂ω̂/∂ω_cz| {sens} against φ_max {phi_max}"
        );
    }
    let z = m("omega_z", "narrow", "coupled+z", RateMode::Both, 0.05, 0.1);
    assert!(z < 1e-9, "coupled with ω_cz given at ω_cz = 0.1: {z:e}");
    assert!(s.z_fit_rms_max < 1e-12, "{}", s.z_fit_rms_max);
}

#[test]
fn range_settings_file_loads_and_bad_values_name_the_file() {
    let f = xtask::range::load(&assets().join("range.ron")).unwrap();
    let s = &f.settings;
    let d = RangeSettings::default();
    assert_eq!(s.narrow, d.narrow);
    assert_eq!(s.wide, d.wide);
    assert_eq!(s.magnitudes, d.magnitudes);
    assert_eq!(s.omega_z, d.omega_z);
    assert!(
        f.files.unit.exists() && f.files.train.exists(),
        "{:?}",
        f.files
    );
    let dir = tempfile::tempdir().unwrap();
    crate::settings_files::with_default_files(dir.path());
    let bad = dir.path().join("bad-range.ron");
    std::fs::write(&bad, "(magnitudes: [0.05, -0.1])").unwrap();
    let msg = xtask::range::load(&bad).unwrap_err().to_string();
    assert!(
        msg.contains("bad-range.ron") && msg.contains("magnitudes"),
        "{msg}"
    );
}
