//! The datasheet (gyrowheel-studies `study::datasheet`, `cargo xtask datasheet`): the
//! command end to end on the reduced configuration, and its scale-factor and
//! cross-axis figures against a second way to the same numbers.
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::{Estimators, NetworksMade, PaperNetworks, Study};
use gyrowheel_studies::study::datasheet::{
    DatasheetSettings, DatasheetStudy, Inputs, Recalibration,
};
use gyrowheel_studies::Silent;

fn design() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/units/design.ron")
}

/// The scale factor and cross-axis of Eq. (18) with the unit's exact coefficients, three
/// ways: the least-squares line of the steady-state curve, its two-point figures at
/// ±range, and the closed loop (a time simulation with the sensor noise, spin-period
/// means) holding ±range. And the steady-state figures against the Eq. (20) fit of the
/// unit's own steady states, which the exact estimator inverts: S = 1 within the fit's
/// residual.
#[test]
fn scale_factor_and_cross_axis_agree_with_the_closed_loop_and_the_model() {
    let unit = Unit::load(design()).unwrap();
    let s = DatasheetSettings {
        dynamic: false,
        ..DatasheetSettings::reduced()
    }
    .check()
    .unwrap();
    let d = DatasheetStudy::run(
        &s,
        &Inputs {
            unit: &unit,
            estimators: Estimators::none(),
            train: None,
        },
        &Silent,
    )
    .unwrap();
    for (a, sf) in d.scale.iter().enumerate() {
        // The exact coefficients are the Eq. (20) line of these steady states: S = 1
        // up to the curve's own nonlinearity.
        assert!(
            (sf.scale_factor - 1.0).abs() < 2e-4,
            "axis {a}: S = {}",
            sf.scale_factor
        );
        // The two-point figure and the LS slope differ by the curvature only.
        assert!(
            (sf.two_point - sf.scale_factor).abs() <= 2.0 * sf.nonlinearity_ppm * 1e-6 + 1e-9,
            "axis {a}: {sf:?}"
        );
        for chk in &d.loop_checks {
            // The closed loop: the noise of 20 averaged periods (≈ 1e-6 relative at
            // ±0.05 rad/s) and the loop's own tilt error.
            assert!(
                (chk.scale_factor[a] - sf.two_point).abs() < 5e-4,
                "axis {a}: loop {} vs steady {}",
                chk.scale_factor[a],
                sf.two_point
            );
            assert!(
                (chk.cross_axis[a] - sf.two_point_cross).abs() < 5e-4,
                "axis {a}: loop cross {} vs steady {}",
                chk.cross_axis[a],
                sf.two_point_cross
            );
        }
        // Past the converter's limit the reading clips: the last point's output falls
        // short of S·rate.
        let last = sf.curve.last().unwrap();
        if last.rate > sf.clip_rate * 1.05 {
            assert!(last.clipped, "{last:?}");
            assert!(last.output.abs() < 0.99 * last.rate.abs(), "{last:?}");
        }
    }
    // Misalignment from the cross-axis figures.
    let m = &d.misalignment;
    assert!((m.x - d.scale[0].cross_axis.atan2(d.scale[0].scale_factor)).abs() < 1e-15);
    assert_eq!(d.units.len(), 3);
    assert_eq!(d.loop_checks.len(), 2);
    // A seed fixes every result.
    let d2 = DatasheetStudy::run(
        &s,
        &Inputs {
            unit: &unit,
            estimators: Estimators::none(),
            train: None,
        },
        &Silent,
    )
    .unwrap();
    assert_eq!(
        serde_json::to_string(&d).unwrap(),
        serde_json::to_string(&d2).unwrap()
    );
}

#[test]
fn xtask_datasheet_writes_its_report_and_refuses_bad_settings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    xtask::run(xtask::Command::Datasheet(xtask::datasheet::Args {
        unit: design(),
        model: None,
        coupled: None,
        train: None,
        config: None,
        reduced: true,
        out: out.clone(),
        seed: None,
        quiet: true,
    }))
    .unwrap();
    for f in [
        "datasheet.md",
        "datasheet.json",
        "datasheet_scale.png",
        "datasheet_response.png",
        "datasheet_step.png",
        "datasheet_allan.png",
        "datasheet_psd.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
        assert!(out.join(format!("{f}.meta.json")).is_file(), "{f} sidecar");
    }
    let md = std::fs::read_to_string(out.join("datasheet.md")).unwrap();
    figures_exist_and_are_referenced(&out, &md);
    for section in [
        "## 1. Test conditions",
        "## 2. Input range and scale factor",
        "## 3. Cross-axis sensitivity and misalignment",
        "## 6. Frequency response",
        "## 7. Noise",
        "## 9. Rows the model does not cover",
        "temperature",
        "IEEE Std 952",
    ] {
        assert!(md.contains(section), "{section} missing:\n{md}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("datasheet.json")).unwrap())
            .unwrap();
    assert_eq!(j["format"], "gyrowheel-datasheet/1");
    assert_eq!(j["datasheet"]["seed"], 2017);
    assert!(j["datasheet"]["version"].is_string());
    assert!(j["datasheet"]["settings"]["range"].is_number());
    // A bad setting is refused with the parameter and the file named, and nothing is
    // written.
    let cfg = dir.path().join("ds.ron");
    std::fs::write(&cfg, "(rate_points: 4)").unwrap();
    let out2 = dir.path().join("out2");
    let e = xtask::run(xtask::Command::Datasheet(xtask::datasheet::Args {
        unit: design(),
        model: None,
        coupled: None,
        train: None,
        config: Some(cfg),
        reduced: false,
        out: out2.clone(),
        seed: None,
        quiet: true,
    }))
    .unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("rate_points") && msg.contains("ds.ron"),
        "{msg}"
    );
    assert!(!out2.exists());
}

/// Every figure written is embedded in datasheet.md, and every figure embedded exists.
fn figures_exist_and_are_referenced(out: &std::path::Path, md: &str) {
    let written: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png"))
        .collect();
    assert!(written.len() >= 4, "{written:?}");
    for f in &written {
        assert!(md.contains(&format!("]({f})")), "{f} is not referenced");
    }
    for (k, _) in md.match_indices("](") {
        let rest = &md[k + 2..];
        let name = &rest[..rest.find(')').unwrap()];
        assert!(out.join(name).is_file(), "{name} is referenced but missing");
    }
}

/// A fleet about the design unit, each unit calibrated on its own (its own campaign
/// and its own networks, the reduced training): the calibrated scale factor stays near
/// 1 on every unit, and its spread over the units is a small fraction of the spread of
/// the same units read by the design unit's networks (not recalibrated), which the
/// parameters' ±5 % deviations move by thousands of ppm.
#[test]
fn each_unit_is_calibrated_on_its_own() {
    let unit = Unit::load(design()).unwrap();
    let rec = Recalibration::reduced();
    let train = rec.train(
        &gyrowheel_gaann::TrainSettings::from_ron(
            &std::fs::read_to_string(
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/train.ron"),
            )
            .unwrap(),
        )
        .unwrap(),
    );
    let s = DatasheetSettings {
        dynamic: false,
        units: 4,
        ..DatasheetSettings::reduced()
    }
    .check()
    .unwrap();
    // The design unit's networks, calibrated the way each unit is.
    let cs = gyrowheel_ratetable::CampaignSettings {
        steady_points: rec.steady_points,
        ..Default::default()
    };
    let camp = gyrowheel_ratetable::run_campaign(
        &unit,
        &gyrowheel_ratetable::Grid::Points(rec.grid.points()),
        &cs,
        &gyrowheel_ratetable::Silent,
    )
    .unwrap();
    let est = gyrowheel_studies::kit::recipe::paper_networks(
        &camp.fits, "design", &train, 7, None, &Silent,
    )
    .unwrap();
    let made = NetworksMade::default();
    let paper = [PaperNetworks {
        estimator: &est,
        made: &made,
    }];
    let d = DatasheetStudy::run(
        &s,
        &Inputs {
            unit: &unit,
            estimators: Estimators {
                paper: &paper,
                coupled: None,
            },
            train: Some(&train),
        },
        &Silent,
    )
    .unwrap();
    assert_eq!(d.units.len(), 4);
    assert_eq!(d.unit_calibration, "paper");
    assert!(d.reduced_training);
    // The bound: 50 ppm on the scale factor and 1 °/h on the bias at rest, what the
    // reduced training's networks keep at the test condition (the design unit's own
    // networks here: the same order).
    const SF_PPM: f64 = 50.0;
    const BIAS: f64 = 1.0 / (3600.0 * 180.0 / std::f64::consts::PI);
    for u in &d.units {
        for (a, (sf, b)) in [
            (u.calibrated.scale_factor.0, u.calibrated.bias.0),
            (u.calibrated.scale_factor.1, u.calibrated.bias.1),
        ]
        .into_iter()
        .enumerate()
        {
            assert!(
                ((sf - 1.0) * 1e6).abs() < SF_PPM,
                "{} axis {a}: S − 1 = {} ppm",
                u.name,
                (sf - 1.0) * 1e6
            );
            assert!(b.abs() < BIAS, "{} axis {a}: bias {b} rad/s", u.name);
        }
    }
    for a in 0..2 {
        let (cal, unc) = (d.unit_spread[2 + a].std, d.uncalibrated_spread[2 + a].std);
        assert!(unc > 1000.0, "axis {a}: uncalibrated spread {unc} ppm");
        assert!(
            cal < 1e-2 * unc,
            "axis {a}: calibrated {cal} ppm, uncalibrated {unc} ppm"
        );
        // Over units and seeds: the two spreads in quadrature.
        let r = d.repeatability[2 + a];
        assert!(
            (r * r - cal * cal - d.seed_spread[2 + a].std.powi(2)).abs() <= 1e-9 * r * r,
            "axis {a}: {r}"
        );
    }
}

/// `datasheet --coupled`: a coupled model of the design unit (the reduced calibration's
/// grid and surfaces), its datasheet end to end, each unit with its own coupled
/// calibration.
#[test]
fn xtask_datasheet_coupled() {
    let unit = Unit::load(design()).unwrap();
    let rec = Recalibration::reduced();
    let cs = gyrowheel_ratetable::CampaignSettings {
        steady_points: rec.steady_points,
        axes: vec![
            gyrowheel_ratetable::Axis::X,
            gyrowheel_ratetable::Axis::Y,
            gyrowheel_ratetable::Axis::XY,
        ],
        ..Default::default()
    };
    let camp = gyrowheel_ratetable::run_campaign(
        &unit,
        &gyrowheel_ratetable::Grid::Points(rec.grid.points()),
        &cs,
        &gyrowheel_ratetable::Silent,
    )
    .unwrap();
    let raw = gyrowheel_ratetable::RawData {
        path: "design".into(),
        lines: vec![0; camp.raw.len()],
        rows: camp.raw,
    };
    let (model, _) =
        gyrowheel_ratetable::coupled::calibrate(&raw, &rec.surfaces, "design").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("coupled.ron");
    std::fs::write(&file, model.to_ron()).unwrap();
    let out = dir.path().join("out");
    xtask::run(xtask::Command::Datasheet(xtask::datasheet::Args {
        unit: design(),
        model: None,
        coupled: Some(file),
        train: None,
        config: None,
        reduced: true,
        out: out.clone(),
        seed: None,
        quiet: true,
    }))
    .unwrap();
    let md = std::fs::read_to_string(out.join("datasheet.md")).unwrap();
    assert!(md.contains("estimator `coupled`"), "{md}");
    assert!(md.contains("its own coupled calibration"), "{md}");
    figures_exist_and_are_referenced(&out, &md);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("datasheet.json")).unwrap())
            .unwrap();
    let d = &j["datasheet"];
    assert_eq!(d["estimator"], "coupled");
    assert_eq!(d["unit_calibration"], "coupled");
    // The coupled estimator on its own unit: S = 1 within 10 ppm (the surfaces' fit at
    // the test condition, off the grid), and so on every unit with its own calibration;
    // the uncalibrated units apart by thousands of ppm.
    for a in 0..2 {
        let sf = d["scale"][a]["scale_factor"].as_f64().unwrap();
        assert!(((sf - 1.0) * 1e6).abs() < 10.0, "axis {a}: S = {sf}");
        let cal = d["unit_spread"][2 + a]["std"].as_f64().unwrap();
        let unc = d["uncalibrated_spread"][2 + a]["std"].as_f64().unwrap();
        assert!(unc > 1000.0 && cal < 1e-2 * unc, "axis {a}: {cal} vs {unc}");
    }
    for u in d["units"].as_array().unwrap() {
        for a in 0..2 {
            let sf = u["calibrated"]["scale_factor"][a].as_f64().unwrap();
            assert!(((sf - 1.0) * 1e6).abs() < 10.0, "{u}: axis {a}");
        }
    }
    // The dynamics ran: a bandwidth and the step figure.
    assert!(
        d["dynamics"]["channel"]["step"][0]["rise"]
            .as_f64()
            .unwrap()
            > 0.0
    );
}
