//! One envelope rule for every path that computes (docs/robustness.md, "One envelope
//! rule"): the command line gives the rates and flags of the library (what the C
//! interface and the Python package call) for the same hostile row, refuses only text
//! that is not a finite number in range, never computes an absurd row into an absurd
//! rate; the simulations refuse conditions outside the unit's envelope; the extended
//! coupled model flags aux inputs outside their calibrated range.
use crate::cli::{assets, must_fail};
use gyrowheel_estimator::coupled::file::CoupledModel;
use gyrowheel_estimator::coupled::{AuxRates, COEF_NAMES, EXT_NAMES};
use gyrowheel_estimator::{load_estimator, EnvelopeFlags, RateEstimator, Telemetry};
use gyrowheel_studies::kit::study::{Estimators, Study, UnitEstimators};
use std::path::{Path, PathBuf};
use xtask::{run, Command};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../crates/estimator/benches/data")
        .join(name)
}

fn estimate(model: &Path, input: &Path, output: &Path) -> Command {
    Command::Estimate(xtask::estimate::Args {
        model: model.into(),
        input: input.into(),
        output: output.into(),
    })
}

/// Rows the command line parses (every value a finite number within ±1e150), chosen
/// to be hostile: (φx, φy, ωs, i_x, i_y).
const PARSED: [[f64; 5]; 12] = [
    [0.01, 0.02, 157.08, 1e-3, -2e-3], // inside
    [0.01, 0.02, 0.0, 1e-3, -2e-3],    // spin 0: a term ∝ 1/ωs
    [0.01, 0.02, 1e-300, 1e-3, -2e-3], // spin 1e-300: 1e299 rad/s
    [0.01, 0.02, -157.08, 1e-3, -2e-3],
    [0.01, 0.02, 157.08, 1e100, -2e-3], // a current of 1e100 A
    [0.01, 0.02, 157.08, 1e150, 1e150], // at the readers' bound
    [0.5, 0.0, 157.08, 1e-3, -2e-3],    // 29° of tilt
    [0.01, 0.02, 1e150, 1e-3, -2e-3],
    [1e-200, -1e-200, 133.52, 0.0, 0.0],
    [0.0, 0.0, 180.64, -4e-3, 4e-3],
    [-0.03, 0.04, 140.0, 2e-3, 1e-3], // outside the paper's sector
    [0.07, 0.0, 157.08, 5e-3, 5e-3],
];

fn write_rows(path: &Path, rows: &[[f64; 5]]) {
    let mut text = String::from("phi_x,phi_y,omega_s,i_x,i_y\n");
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        text += &cells.join(",");
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// The output's rates and flags, NaN read as NaN.
fn read_output(path: &Path) -> Vec<(f64, f64, bool)> {
    let t = gyrowheel_io::Table::read(path).unwrap();
    let p = |s: &str| s.parse::<f64>().unwrap();
    let cx = t.str_column("omega_cx").unwrap();
    let cy = t.str_column("omega_cy").unwrap();
    let inside = t.str_column("in_envelope").unwrap();
    (0..t.len())
        .map(|r| (p(cx[r]), p(cy[r]), inside[r] == "true"))
        .collect()
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// The rule on one estimate: NaN rates exactly when flagged NON_FINITE or RANGE, and
/// never a finite rate beyond the model's largest spin rate.
fn check_rule(e: &gyrowheel_estimator::RateEstimate, rate_max: f64, row: usize) {
    let nan = e.omega_cx.is_nan() || e.omega_cy.is_nan();
    let not_computed =
        e.flags.contains(EnvelopeFlags::NON_FINITE) || e.flags.contains(EnvelopeFlags::RANGE);
    assert_eq!(nan, not_computed, "row {row}: {e:?}");
    if nan {
        assert!(e.omega_cx.is_nan() && e.omega_cy.is_nan() && !e.in_envelope);
    } else {
        assert!(
            e.omega_cx.abs() <= rate_max && e.omega_cy.abs() <= rate_max,
            "row {row}: {e:?}"
        );
    }
}

fn cli_matches_library(model: &Path, est: &dyn RateEstimator, d: &Path) {
    let input = d.join("t.csv");
    let output = d.join("o.csv");
    write_rows(&input, &PARSED);
    let before = std::fs::read(&input).unwrap();
    run(estimate(model, &input, &output)).unwrap();
    assert_eq!(std::fs::read(&input).unwrap(), before, "input unchanged");
    let got = read_output(&output);
    let rate_max = est.envelope().rate_max();
    for (k, (r, g)) in PARSED.iter().zip(&got).enumerate() {
        let e = est.estimate(&Telemetry {
            phi_x: r[0],
            phi_y: r[1],
            omega_s: r[2],
            i_x: r[3],
            i_y: r[4],
        });
        check_rule(&e, rate_max, k);
        assert!(
            same(g.0, e.omega_cx) && same(g.1, e.omega_cy) && g.2 == e.in_envelope,
            "row {k}: command line {g:?}, library {e:?}"
        );
    }
    // the rows named above: inside; spin 0 and 1e-300 not computed (never 1e299); the
    // current of 1e100 A not computed
    assert!(got[0].2 && got[0].0.is_finite());
    for k in [1, 2, 4, 5] {
        assert!(got[k].0.is_nan() && !got[k].2, "row {k}: {:?}", got[k]);
    }
    std::fs::remove_file(&output).ok();
}

#[test]
fn command_line_and_library_agree_on_hostile_rows() {
    let d = tempfile::tempdir().unwrap();
    let paper = fixture("model.ron");
    let loaded = load_estimator(&paper).unwrap();
    cli_matches_library(&paper, &loaded.estimator, d.path());
    let coupled = fixture("coupled.ron");
    let (_, est) = CoupledModel::load(&coupled).unwrap();
    cli_matches_library(&coupled, &*est, d.path());

    // text that is not a finite number in range: the command line refuses the file
    // naming the line and column; the library (C, Python) flags the same value
    for (cell, flag) in [
        ("NaN", EnvelopeFlags::NON_FINITE),
        ("inf", EnvelopeFlags::NON_FINITE),
        ("1e308", EnvelopeFlags::RANGE),
    ] {
        let input = d.path().join("bad.csv");
        std::fs::write(
            &input,
            format!("phi_x,phi_y,omega_s,i_x,i_y\n0.01,0.02,157.08,1e-3,-2e-3\n0.01,0.02,157.08,{cell},-2e-3\n"),
        )
        .unwrap();
        let output = d.path().join("bad-out.csv");
        let e = must_fail(estimate(&paper, &input, &output), &[&output]);
        assert!(e.contains("line 3, column 4 `i_x`"), "{e}");
        let v: f64 = cell.parse().unwrap();
        let r = loaded.estimator.estimate(&Telemetry {
            phi_x: 0.01,
            phi_y: 0.02,
            omega_s: 157.08,
            i_x: v,
            i_y: -2e-3,
        });
        assert!(
            r.omega_cx.is_nan() && r.flags.contains(flag),
            "{cell}: {r:?}"
        );
    }
}

/// An extended coupled model (degree 0: exact) with or without the aux envelope.
fn extended_model(d: &Path, aux_envelope: bool) -> PathBuf {
    let surf = |names: &[&str], v: &dyn Fn(&str) -> f64| -> String {
        names
            .iter()
            .map(|n| {
                format!(
                    "(name: \"{n}\", coef: [{:?}], residual_max: 0.0, value_max: 1.0)",
                    v(n)
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let base = surf(&COEF_NAMES, &|n| {
        f64::from(u8::from(n == "a_xx" || n == "a_yy"))
    });
    let z = surf(&EXT_NAMES[..8], &|n| match n {
        "a_xz" => 1.5,
        "a_yz" => -0.5,
        _ => 0.0,
    });
    let dd = surf(&EXT_NAMES[8..], &|n| {
        if n == "d_xx" || n == "d_yy" {
            0.07
        } else {
            0.0
        }
    });
    let limits = if aux_envelope {
        ", omega_z_max: Some(0.05), omega_dot_max: Some(0.02)"
    } else {
        ""
    };
    let text = format!(
        "(format_version: 1, kind: \"coupled-second-order\", producer: \"test\", data: \"\", settings: {{}}, \
         envelope: (tilt_max: 0.07, spin_min: 130.0, spin_max: 190.0, lambda_min: 0.0, lambda_max: 6.283185307179586), \
         deg_xy: 0, deg_z: 0, tilt_max: 0.07, spin_mid: 160.0, spin_half: 30.0, kappa: 0.0, surfaces: [{base}], \
         omega_z_surfaces: [{z}], rate_derivative_surfaces: [{dd}]{limits})"
    );
    let p = d.join(if aux_envelope {
        "ext.ron"
    } else {
        "ext-old.ron"
    });
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn aux_inputs_outside_their_calibrated_range_are_flagged() {
    let d = tempfile::tempdir().unwrap();
    // (ω_cz, ω̇_cx, ω̇_cy, expected AUX)
    let rows = [
        (0.03, 0.01, -0.02, false),
        (0.05, 0.02, 0.0, false), // on the limits
        (5.0, 0.01, 0.01, true),  // ω_cz 100× the calibrated range
        (0.01, 2.0, 0.0, true),   // ω̇ 100×
        (0.0, 0.0, -0.03, true),
    ];
    let mut text = String::from("phi_x,phi_y,omega_s,i_x,i_y,omega_cz,omega_dot_cx,omega_dot_cy\n");
    for (wz, ax, ay, _) in rows {
        text += &format!("0.01,-0.02,150,1e-4,-2e-4,{wz:?},{ax:?},{ay:?}\n");
    }
    let input = d.path().join("tel.csv");
    std::fs::write(&input, &text).unwrap();
    for with_envelope in [true, false] {
        let model = extended_model(d.path(), with_envelope);
        let output = d.path().join("out.csv");
        run(estimate(&model, &input, &output)).unwrap();
        let got = read_output(&output);
        let (_, est) = CoupledModel::load_extended(&model).unwrap();
        for (k, ((wz, ax, ay, aux), g)) in rows.iter().zip(&got).enumerate() {
            let t = Telemetry {
                phi_x: 0.01,
                phi_y: -0.02,
                omega_s: 150.0,
                i_x: 1e-4,
                i_y: -2e-4,
            };
            let e = est
                .estimate_with(
                    &t,
                    &AuxRates {
                        omega_z: Some(*wz),
                        omega_dot: Some([*ax, *ay]),
                    },
                )
                .unwrap();
            // flagged outside (every row when the file records no range), and computed
            let want_aux = *aux || !with_envelope;
            assert_eq!(e.flags.contains(EnvelopeFlags::AUX), want_aux, "row {k}");
            assert!(e.omega_cx.is_finite(), "row {k}: computed");
            assert!(same(g.0, e.omega_cx) && same(g.1, e.omega_cy), "row {k}");
            assert_eq!(g.2, !want_aux, "row {k}");
        }
        std::fs::remove_file(&output).unwrap();
    }
    // the range is refused when it is not a positive number
    let bad = std::fs::read_to_string(extended_model(d.path(), true))
        .unwrap()
        .replace("omega_z_max: Some(0.05)", "omega_z_max: Some(-1.0)");
    let p = d.path().join("bad.ron");
    std::fs::write(&p, bad).unwrap();
    let e = CoupledModel::load_extended(&p).unwrap_err().to_string();
    assert!(e.contains("omega_z_max") && e.contains("bad.ron"), "{e}");
}

#[test]
fn simulations_refuse_conditions_outside_the_unit_envelope() {
    use gyrowheel_ratetable::{run_campaign, CampaignSettings, Grid, GridPoint, Silent};
    let unit = gyrowheel_dynamics::Unit::load(assets().join("units/design.ron")).unwrap();
    let tilt_max = unit.envelope.tilt_max_deg.to_radians();
    // the campaign (either method), from the library: 5° on a 4° unit, and a spin rate
    // beyond the envelope
    for p in [
        GridPoint {
            phi_x: 1.25 * tilt_max,
            phi_y: 0.0,
            omega_s: 157.08,
        },
        GridPoint {
            phi_x: 0.0,
            phi_y: 0.0,
            omega_s: 400.0,
        },
    ] {
        let e = run_campaign(
            &unit,
            &Grid::Points(vec![p]),
            &CampaignSettings::default(),
            &Silent,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("envelope"), "{e}");
    }
    // the closed-loop simulation: every run refused
    let p = GridPoint {
        phi_x: 1.25 * tilt_max,
        phi_y: 0.0,
        omega_s: 157.08,
    };
    let cl = gyrowheel_ratetable::sim::ClosedLoopSettings::default();
    let e = gyrowheel_ratetable::sim::simulate_axis(
        &unit,
        &p,
        gyrowheel_ratetable::Axis::X,
        &[0.01],
        &cl,
        <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1),
    )
    .unwrap_err();
    assert!(
        e.contains("envelope") && e.contains("cannot be simulated"),
        "{e}"
    );
    // the gyro study (closed loop) and the Allan closed-loop run
    let g = gyrowheel_studies::dynamic::GyroSettings {
        tilt: 1.25 * tilt_max,
        ..Default::default()
    };
    let e = match g.check() {
        Err(e) => e.to_string(),
        Ok(g) => <gyrowheel_studies::dynamic::Dynamic as Study>::run(
            &g,
            &gyrowheel_studies::dynamic::Inputs {
                unit: &unit,
                estimators: Estimators::none(),
            },
            &gyrowheel_studies::Silent,
        )
        .expect_err("refused")
        .to_string(),
    };
    assert!(e.contains("envelope"), "{e}");
    let a = gyrowheel_studies::allan_run::ClosedLoopRun {
        omega_s: 400.0,
        ..Default::default()
    };
    let e = <gyrowheel_studies::allan_run::AllanRun as gyrowheel_studies::kit::study::Study>::run(
        &a.check().unwrap(),
        &gyrowheel_studies::allan_run::Inputs { unit: &unit },
        &gyrowheel_studies::Silent,
    )
    .expect_err("refused")
    .to_string();
    assert!(e.contains("envelope"), "{e}");
    // coupled-loop: a calibration grid reaching 9° on the 4° unit
    let mut c = gyrowheel_studies::coupled_loop::CoupledLoopSettings::default();
    c.grid.tilts_deg = vec![0.0, 3.0, 5.0, 7.0, 9.0];
    let units = [UnitEstimators {
        unit: &unit,
        estimators: Estimators::none(),
    }];
    let e = match c.check() {
        Err(e) => e.to_string(),
        Ok(c) => <gyrowheel_studies::coupled_loop::CoupledLoop as Study>::run(
            &c,
            &gyrowheel_studies::coupled_loop::Inputs { units: &units },
            &gyrowheel_studies::Silent,
        )
        .expect_err("refused")
        .to_string(),
    };
    assert!(e.contains("envelope"), "{e}");
}

#[test]
fn steady_refuses_outside_the_envelope_from_the_library_entry_point() {
    use gyrowheel_dynamics::steady::{steady_state_for, Condition, MAX_POINTS};
    let unit = gyrowheel_dynamics::Unit::load(assets().join("units/design.ron")).unwrap();
    let c = |fx: f64, ws: f64| Condition {
        phi_x: fx,
        phi_y: 0.0,
        omega_s: ws,
        omega_c: nalgebra::Vector3::zeros(),
    };
    assert!(steady_state_for(&unit, &c(0.02, 157.08), 64).is_ok());
    for (cond, n) in [
        (c(0.09, 157.08), 64),
        (c(0.02, 400.0), 64),
        (c(0.02, 157.08), MAX_POINTS + 1),
        (c(0.02, 157.08), 0),
    ] {
        assert!(steady_state_for(&unit, &cond, n).is_err(), "{cond:?} {n}");
    }
}
