//! `train --require` decides on both sides for the paper's networks, in a reduced
//! configuration (seconds in release): on a campaign whose truth is known (the
//! synthetic campaign of `gyrowheel_gaann::synthetic_point`), the estimate is within a
//! factor 2 of the networks' true worst single-axis error off the grid; a requirement
//! above the truth accepts and writes the model, one below it rejects and writes
//! nothing; and a bad calibration (too few epochs, no physics baseline) is rejected at
//! a requirement the good one meets.
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use gyrowheel_gaann::{synthetic_campaign, synthetic_point};
use std::path::{Path, PathBuf};
use xtask::{run, Command};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "gyrowheel-train-require-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The synthetic campaign as campaign.csv (noise-free: zero residuals, 11 tests).
fn write_campaign(path: &Path) {
    let d = synthetic_campaign();
    let mut s =
        String::from("phi_x,phi_y,omega_s,k_tx,k_ty,delta_rex,delta_rey,rms_x,rms_y,n_x,n_y\n");
    for r in 0..d.n_rows() {
        s += &format!(
            "{:e},{:e},{:e},{:e},{:e},{:e},{:e},0,0,11,11\n",
            d.phi_x[r],
            d.phi_y[r],
            d.omega_s[r],
            d.k_tx[r],
            d.k_ty[r],
            d.delta_rex[r],
            d.delta_rey[r]
        );
    }
    std::fs::write(path, s).unwrap();
}

fn train(data: &Path, config: &Path, output: &Path, require: Option<f64>) -> anyhow::Result<()> {
    run(Command::Train(xtask::train::Args {
        data: data.into(),
        config: Some(config.into()),
        output: output.into(),
        seed: 5,
        init: None,
        restarts: None,
        require,
        no_accuracy: false,
    }))
}

/// The model's true worst single-axis error off the grid (Eq. 28 inverted for the
/// currents at the synthetic truth), and its accuracy estimate.
fn truth_and_estimate(model: &Path) -> (f64, f64) {
    let m = gyrowheel_estimator::load::load(model).unwrap();
    let est = m.accuracy.as_ref().expect("an accuracy estimate").max;
    let e = PaperEstimator::from_model(&m).unwrap();
    let mut worst = 0.0f64;
    // off-grid: between the directions (22.5° apart), tilts and spin rates
    for a in 0..9 {
        let phi = (0.2 + 0.45 * a as f64).min(3.9).to_radians();
        for l in 0..9 {
            let lam = (5.0 + 10.0 * l as f64).to_radians();
            for ws in [137.0, 153.0, 169.0, 177.0] {
                let (px, py) = (phi * lam.cos(), phi * lam.sin());
                let t = synthetic_point(px, py, ws);
                for w in [-0.05, 0.05] {
                    let i_y = -(w + t[0]) / t[3];
                    let i_x = (w + t[1]) / t[2];
                    let r = e.estimate(&Telemetry {
                        phi_x: px,
                        phi_y: py,
                        omega_s: ws,
                        i_x: 0.0,
                        i_y,
                    });
                    worst = worst.max((r.omega_cx - w).abs());
                    let r = e.estimate(&Telemetry {
                        phi_x: px,
                        phi_y: py,
                        omega_s: ws,
                        i_x,
                        i_y: 0.0,
                    });
                    worst = worst.max((r.omega_cy - w).abs());
                }
            }
        }
    }
    (worst, est)
}

const GOOD: &str = "(baseline: physics, restarts: 2, extra_restarts: 1, ga: (population: 10, generations: 2), trainbr: (epochs: 300))";
const BAD: &str = "(baseline: none, restarts: 1, extra_restarts: 0, ga: (population: 6, generations: 1), trainbr: (epochs: 2))";

#[test]
fn require_accepts_a_good_calibration_and_rejects_a_bad_one_writing_nothing() {
    let d = dir("both");
    let data = d.join("campaign.csv");
    write_campaign(&data);
    let (good, bad) = (d.join("good.ron"), d.join("bad.ron"));
    std::fs::write(&good, GOOD).unwrap();
    std::fs::write(&bad, BAD).unwrap();

    // the good calibration: its estimate within 2x of its truth
    let free = d.join("free.ron");
    train(&data, &good, &free, None).unwrap();
    let (truth, est) = truth_and_estimate(&free);
    assert!(
        est >= 0.5 * truth && est <= 2.0 * truth,
        "estimate {est:.3e} against true worst {truth:.3e}"
    );
    // a requirement the truth meets with room: accepted, written
    let ok = d.join("ok.ron");
    let req = 2.0 * truth.max(est);
    train(&data, &good, &ok, Some(req)).unwrap();
    assert!(ok.exists());
    // a requirement the truth misses: rejected, nothing written
    let no = d.join("no.ron");
    let e = train(&data, &good, &no, Some(0.5 * truth.min(est))).unwrap_err();
    assert!(
        format!("{e:#}").contains("required accuracy not met"),
        "{e:#}"
    );
    assert!(!no.exists(), "written although rejected");
    assert!(!gyrowheel_io::Provenance::sidecar_path(&no).exists());
    // a requirement at the estimate itself, inside the band the bias' own spread
    // leaves on a noise-free campaign: undecided, no dwell decides it, nothing written
    let open = d.join("open.ron");
    let e = train(&data, &good, &open, Some(est)).unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("required accuracy undecided") && msg.contains("no dwell decides it"),
        "{msg}"
    );
    assert!(!open.exists(), "written although undecided");

    // the bad calibration: far worse in truth, rejected at the same requirement
    let b = d.join("b-free.ron");
    train(&data, &bad, &b, None).unwrap();
    let (bad_truth, bad_est) = truth_and_estimate(&b);
    assert!(
        bad_truth > req,
        "the bad calibration is not bad: {bad_truth:.3e}"
    );
    assert!(
        bad_est > req,
        "estimate {bad_est:.3e} of a bad calibration (truth {bad_truth:.3e})"
    );
    let bo = d.join("b.ron");
    let e = train(&data, &bad, &bo, Some(req)).unwrap_err();
    assert!(
        format!("{e:#}").contains("required accuracy not met"),
        "{e:#}"
    );
    assert!(!bo.exists(), "written although rejected");
    let _ = std::fs::remove_dir_all(&d);
}
