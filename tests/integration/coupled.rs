//! The coupled calibration end to end: a disc campaign about x, y and the diagonal, the coupled
//! calibration, and the coupled estimator on both rates at once over the full disc,
//! for the design unit and a unit with deviations, on conditions off the grid.
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::{RateEstimator, Telemetry};
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::{run_campaign, Axis, CampaignSettings, Grid, RawData, Silent};
use nalgebra::Vector3;
use std::path::PathBuf;

fn calibrated(unit: &Unit) -> Box<gyrowheel_estimator::coupled::CoupledEstimator> {
    let cs = CampaignSettings {
        axes: vec![Axis::X, Axis::Y, Axis::XY],
        ..CampaignSettings::default()
    };
    let c = run_campaign(unit, &Grid::Disc, &cs, &Silent).unwrap();
    let raw = RawData {
        path: PathBuf::from("disc"),
        lines: vec![0; c.raw.len()],
        rows: c.raw,
    };
    let (model, _) =
        gyrowheel_ratetable::coupled::calibrate(&raw, &SurfaceSettings::default(), "disc").unwrap();
    // the file round-trips through RON and the loader's checks
    let text = model.to_ron();
    let back = gyrowheel_estimator::coupled::file::CoupledModel::parse(
        std::path::Path::new("m.ron"),
        &text,
    )
    .unwrap();
    assert_eq!(back, model);
    back.compile(std::path::Path::new("m.ron")).unwrap()
}

#[test]
fn coupled_estimator_reads_both_rates_over_the_full_disc_within_1e7() {
    let units = [
        Unit::design(),
        Unit::load(crate::cli::assets().join("units/unit-a.ron")).unwrap(),
    ];
    for unit in &units {
        let est = calibrated(unit);
        let mut worst: f64 = 0.0;
        // Off-grid conditions: directions and magnitudes between grid points.
        for k in 0..60 {
            let phi = (0.07 + 3.9 * (k as f64 * 0.618_033_988_7).fract()).to_radians();
            let lam = std::f64::consts::TAU * (k as f64 * 0.414_213_562_4).fract();
            let ws = 133.52 + 47.12 * (k as f64 * 0.732_050_807_6).fract();
            let (wx, wy) = (
                0.05 * (k as f64 * 0.3).sin(),
                -0.05 * (k as f64 * 0.7).cos(),
            );
            let (fx, fy) = (phi * lam.cos(), phi * lam.sin());
            let s = steady_state(
                &unit.truth,
                &Condition {
                    phi_x: fx,
                    phi_y: fy,
                    omega_s: ws,
                    omega_c: Vector3::new(wx, wy, 0.0),
                },
            )
            .unwrap();
            let e = est.estimate(&Telemetry {
                phi_x: fx,
                phi_y: fy,
                omega_s: ws,
                i_x: s.i_x,
                i_y: s.i_y,
            });
            assert!(e.in_envelope, "condition {k} flagged out of the envelope");
            worst = worst
                .max((e.omega_cx - wx).abs())
                .max((e.omega_cy - wy).abs());
        }
        assert!(
            worst < 1e-7,
            "{}: worst both-rate error {worst:e} rad/s",
            unit.name
        );
    }
}

#[test]
fn coupled_envelope_flags_tilt_and_spin_outside_the_calibration() {
    let est = calibrated(&Unit::design());
    let t = |fx: f64, ws: f64| Telemetry {
        phi_x: fx,
        phi_y: 0.0,
        omega_s: ws,
        i_x: 0.0,
        i_y: 0.0,
    };
    assert!(!est.estimate(&t(5f64.to_radians(), 150.0)).in_envelope);
    assert!(!est.estimate(&t(0.01, 190.0)).in_envelope);
    assert!(
        est.estimate(&t(-0.01, 150.0)).in_envelope,
        "the disc calibration covers negative φx"
    );
}
