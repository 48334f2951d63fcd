//! The pipeline end to end on a reduced configuration (a small grid, a short GA and
//! trainbr, few evaluation conditions), in a temporary directory: every file exists,
//! and the report's numbers are the model file's and eval.json's. Also: `evaluate`
//! is deterministic for a seed, its telemetry is the dynamics' steady state, and a
//! bad configuration is refused with the file named.
use gyrowheel_dynamics::steady::{steady_state_with, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::model::PaperModel;
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use gyrowheel_studies::ablation::Ablation;
use gyrowheel_studies::evaluate::{EvalReport, EvalSettings, ModeSel};
use std::path::{Path, PathBuf};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

/// A reduced pipeline: 21 conditions, GA 20 × 3 generations, 150 trainbr epochs,
/// 40 evaluation conditions, a one-seed ablation of the three initializations.
pub fn reduced_config(dir: &Path) -> PathBuf {
    let grid = dir.join("grid.csv");
    let mut g = String::from("phi_x,phi_y,omega_s\n");
    let mut tilts = vec![(0.0f64, 0.0f64)];
    for phi in [2.0f64, 4.0] {
        for lam in [0.0f64, 45.0, 90.0] {
            let (p, l) = (phi.to_radians(), lam.to_radians());
            let (x, y) = if lam == 90.0 {
                (0.0, p)
            } else {
                (p * l.cos(), p * l.sin())
            };
            tilts.push((x, y));
        }
    }
    for (x, y) in tilts {
        for w in [133.52, 157.08, 180.64] {
            g.push_str(&format!("{x:?},{y:?},{w:?}\n"));
        }
    }
    std::fs::write(&grid, g).unwrap();
    std::fs::write(
        dir.join("train.ron"),
        "(n_hidden: 6, ga: (population: 20, generations: 3), trainbr: (epochs: 150), memetic: (epochs: 5))",
    )
    .unwrap();
    let unit = assets().join("units/unit-a.ron");
    let cfg = format!(
        r#"(
    unit: "{}",
    grid: "grid.csv",
    train: "train.ron",
    seed: 7,
    eval_seed: 11,
    campaign: (rates: Even(count: 5, max: 0.05), steady_points: 32),
    eval: (n: 40, steady_points: 32, sweep: (points: 5, spins: [133.52, 180.64], rate: 0.02),
           table2: (tilts_deg: [0.5, 4.0], spin_points: 101, lambda_points: 36)),
    ablation: (enabled: true, arms: [(init: ga, seeds: 1), (init: random, seeds: 2), (init: memetic, seeds: 1)]),
)"#,
        unit.display()
    );
    let p = dir.join("pipeline.ron");
    std::fs::write(&p, cfg).unwrap();
    p
}

/// The numbers of the markdown table row whose first cells are `keys`.
/// Escaped pipes (`\|`) inside cells are kept inside their cell.
fn row(report: &str, keys: &[&str]) -> Vec<String> {
    let keys: Vec<String> = keys.iter().map(|k| k.replace("\\|", "¦")).collect();
    for line in report.lines() {
        let line = line.replace("\\|", "¦");
        let cells: Vec<String> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect();
        if cells.len() >= keys.len() && cells.iter().zip(&keys).all(|(c, k)| c == k) {
            return cells;
        }
    }
    panic!("no report row starting with {keys:?}");
}

fn num(cell: &str) -> f64 {
    let t = cell.trim().trim_end_matches('%').trim().trim_matches('*');
    let t = t.split_whitespace().next().unwrap_or(t);
    t.parse()
        .unwrap_or_else(|_| panic!("not a number: `{cell}`"))
}

/// `a` printed with 4 decimals of mantissa equals `b`.
fn close4(printed: f64, value: f64) {
    let tol = 6e-5 * value.abs().max(1e-300);
    assert!(
        (printed - value).abs() <= tol,
        "report says {printed:e}, the file {value:e}"
    );
}

#[test]
fn reduced_pipeline_writes_everything_and_the_report_matches_the_files() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = reduced_config(tmp.path());
    let out = tmp.path().join("results");
    let outcome = xtask::pipeline::execute(&xtask::pipeline::Args {
        full: false,
        config: Some(cfg),
        out: Some(out.clone()),
        no_ablation: false,
        quiet: true,
    })
    .expect("the reduced pipeline runs");
    for f in [
        "rate_table_raw.csv",
        "campaign.csv",
        "model.ron",
        "eval.json",
        "report.md",
        "ablation.json",
        "timings.json",
        "errors_single.csv",
        "errors_both.csv",
        "sweeps.csv",
        "table2.csv",
        "figures/fig3_eq14_error_vs_tilt.png",
        "figures/fig9_correlation.png",
        "figures/fig10_ann_error_vs_tilt.png",
        "figures/fig11_histograms_single.png",
        "figures/fig11_histograms_both.png",
    ] {
        let p = out.join(f);
        let len = std::fs::metadata(&p)
            .unwrap_or_else(|_| panic!("{f} is missing"))
            .len();
        assert!(len > 0, "{f} is empty");
    }
    for f in [
        "rate_table_raw.csv",
        "campaign.csv",
        "model.ron",
        "eval.json",
        "report.md",
        "errors_single.csv",
    ] {
        assert!(
            out.join(format!("{f}.meta.json")).exists(),
            "{f} has no provenance"
        );
    }
    for png in [
        "figures/fig3_eq14_error_vs_tilt.png",
        "figures/fig11_histograms_single.png",
    ] {
        let b = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{png} is not a PNG");
    }
    assert_eq!(
        outcome
            .timings
            .iter()
            .map(|t| t.stage.as_str())
            .collect::<Vec<_>>(),
        ["campaign", "train", "evaluate", "ablation", "report"]
    );

    let model: PaperModel =
        gyrowheel_estimator::load(out.join("model.ron")).expect("model file loads");
    let eval: EvalReport =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    let abl: Ablation =
        serde_json::from_str(&std::fs::read_to_string(out.join("ablation.json")).unwrap()).unwrap();
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert_eq!(model, outcome.outcome.training.model);
    // eval.json holds what the run computed (serde_json may move a last digit).
    assert_eq!(
        eval.modes.len(),
        outcome.outcome.evaluation.report.modes.len()
    );
    assert_eq!(eval.files, outcome.outcome.evaluation.report.files);

    // Table 5: MSE per network and split, mapped, and R.
    for (k, net) in model.networks().iter().enumerate() {
        let m = &net.metrics;
        for (split, mse, r) in [
            ("training", m.mse_mapped.train, m.r.train),
            ("validation", m.mse_mapped.validation, m.r.validation),
            ("testing", m.mse_mapped.test, m.r.test),
        ] {
            let cells = row(&report, &[&(k + 1).to_string(), &net.name, split]);
            close4(num(&cells[4]), mse);
            assert!(
                (num(&cells[6]) - r).abs() <= 5e-9,
                "R of {} {split}",
                net.name
            );
        }
        // Table 6: the first hidden neuron's weights.
        let needle = format!("**ANN {} ({})**: ²b₁ = {:.4}", k + 1, net.name, net.b2);
        assert!(report.contains(&needle), "Table 6 header of {}", net.name);
    }
    // Paper values are the paper's.
    assert_eq!(
        row(&report, &["1", "delta_rex", "training"])[3],
        "1.1142e-8"
    );
    assert_eq!(row(&report, &["4", "k_ty", "testing"])[3], "1.2611e-9");

    // Acceptance statistics (single-axis).
    let a = eval.acceptance.as_ref().expect("single-axis ran");
    assert_eq!(a.mode, gyrowheel_studies::evaluate::RateMode::SingleAxis);
    let within = row(&report, &["fraction within 1e-6 rad/s"]);
    assert!((num(&within[1]) - 100.0 * a.fraction_within).abs() <= 0.051);
    let max = row(&report, &["max \\|error\\|"]);
    close4(num(&max[1]), a.max_abs_error);
    let beyond = row(&report, &["errors beyond 2e-6 rad/s"]);
    assert_eq!(beyond[1], format!("{} of {}", a.n_beyond_limit, a.n_errors));
    // The acceptance statistics are those of the single-axis on-axis errors.
    let single = eval
        .mode(gyrowheel_studies::evaluate::RateMode::SingleAxis)
        .unwrap();
    assert_eq!(a.n_errors, 2 * eval.settings.n);
    assert_eq!(a.max_abs_error, single.networks.pooled.max_abs);
    assert_eq!(a.max_abs_error, a.max_abs_x.max(a.max_abs_y));
    assert!(eval
        .mode(gyrowheel_studies::evaluate::RateMode::Both)
        .is_some());
    // The summary repeats the acceptance statistics.
    let summary = format!(
        "{:.1} % within 1e-6 rad/s, max {:.4e} rad/s",
        100.0 * a.fraction_within,
        a.max_abs_error
    );
    assert!(
        report.contains(&summary),
        "summary line `{summary}` missing"
    );
    assert!(
        report.contains("departures from the paper"),
        "the reduced run departs from the paper and must say so"
    );

    // Table 2 and Fig. 3 come from eval.json.
    for r in &eval.table2.rows {
        let cells = row(&report, &[&r.label, &format!("{}°", r.tilt_deg)]);
        close4(num(&cells[3]), r.x.error);
        close4(num(&cells[4]), r.y.error);
    }
    for p in &eval.sweeps.panels {
        let cells = row(&report, &[&p.title]);
        close4(num(&cells[1]), p.eq14_max_abs);
        close4(num(&cells[2]), p.networks_max_abs);
    }
    // Ablation rows from ablation.json.
    assert_eq!(abl.runs.len(), 4);
    for r in &abl.runs {
        let cells = row(&report, &[&r.init, &r.seed.to_string()]);
        assert_eq!(cells[2], r.restarts.to_string());
        close4(num(&cells[4]), r.mse_mapped[0].test);
        close4(num(&cells[8]), r.max_abs_error);
        assert!(out.join(&r.model).exists(), "{}", r.model);
    }
    // The pipeline's own GA model is the ablation's ga row at the training seed.
    let ga = abl
        .runs
        .iter()
        .find(|r| r.init == "ga" && r.seed == 7)
        .unwrap();
    assert_eq!(ga.max_abs_error, single.networks.pooled.max_abs);
    assert!(report.contains("single-axis") && report.contains("both-at-once"));
}

fn synthetic_model_file(dir: &Path) -> PathBuf {
    let m = gyrowheel_estimator::synthetic::synthetic_model(3, 10);
    let p = dir.join("synthetic.ron");
    std::fs::write(
        &p,
        ron::ser::to_string_pretty(&m, Default::default()).unwrap(),
    )
    .unwrap();
    p
}

fn small_eval() -> EvalSettings {
    let mut s = EvalSettings {
        n: 30,
        figures: false,
        ..EvalSettings::default()
    };
    s.sweep.points = 4;
    s.sweep.spins = vec![140.0];
    s.table2.spin_points = 51;
    s.table2.lambda_points = 16;
    s
}

fn evaluate(dir: &Path, model: &Path, seed: u64) -> EvalReport {
    evaluate_with(dir, model, seed, &small_eval())
}

/// The evaluation in memory, then its files written under `dir`, as the command does.
fn evaluate_with(dir: &Path, model: &Path, seed: u64, s: &EvalSettings) -> EvalReport {
    let loaded = gyrowheel_estimator::load(model).unwrap();
    let unit_path = assets().join("units/unit-a.ron");
    let unit = Unit::load(&unit_path).unwrap();
    use gyrowheel_studies::kit::study::Study as _;
    let ev = gyrowheel_studies::evaluate::Evaluate::run(
        &s.clone().check().unwrap(),
        &gyrowheel_studies::evaluate::Inputs {
            model_label: &model.display().to_string(),
            model: &loaded,
            unit_label: &unit_path.display().to_string(),
            unit: &unit,
            seed,
            table2: None,
        },
        &gyrowheel_studies::Silent,
    )
    .unwrap();
    let mut out = gyrowheel_report::Artifacts::new(
        dir,
        gyrowheel_report::provenance("test", Some(seed), vec![], serde_json::json!({})),
    );
    gyrowheel_report::eval::write(&ev, &mut out).unwrap();
    ev.report
}

#[test]
fn evaluate_is_deterministic_for_a_seed_and_its_telemetry_is_the_steady_state() {
    let tmp = tempfile::tempdir().unwrap();
    let model = synthetic_model_file(tmp.path());
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    let ra = evaluate(&a, &model, 42);
    let rb = evaluate(&b, &model, 42);
    let rc = evaluate(&c, &model, 43);
    assert_eq!(ra, rb);
    for f in [
        "eval.json",
        "errors_single.csv",
        "errors_both.csv",
        "sweeps.csv",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs for the same seed"
        );
    }
    assert_ne!(
        std::fs::read(a.join("errors_single.csv")).unwrap(),
        std::fs::read(c.join("errors_single.csv")).unwrap()
    );
    assert_ne!(ra.modes, rc.modes);

    // Recompute some rows independently: the true unit's steady state, then Eq. (28).
    let unit = Unit::load(assets().join("units/unit-a.ron")).unwrap();
    let est = PaperEstimator::from_model(&gyrowheel_estimator::load(&model).unwrap()).unwrap();
    let t = gyrowheel_io::Table::read(a.join("errors_single.csv")).unwrap();
    assert_eq!(t.len(), 2 * 30);
    let col = |n: &str| t.f64_column(n).unwrap();
    let (px, py, ws, wx, wy, ix, iy, ex, ey) = (
        col("phi_x"),
        col("phi_y"),
        col("omega_s"),
        col("omega_cx"),
        col("omega_cy"),
        col("i_x"),
        col("i_y"),
        col("net_err_x"),
        col("net_err_y"),
    );
    let env = ra.sampling.clone();
    for k in 0..t.len() {
        assert!(px[k].hypot(py[k]) <= env.tilt_max_deg.to_radians() + 1e-15);
        assert!(
            px[k] >= -1e-15 && py[k] >= -1e-15,
            "inside the paper's sector"
        );
        assert!((env.spin_min..=env.spin_max).contains(&ws[k]));
        // Single-axis: exactly one rate is applied.
        assert!(
            (wx[k] == 0.0) != (wy[k] == 0.0),
            "row {k}: one rate at a time"
        );
    }
    for k in [0, 1, 17, 59] {
        let cond = Condition {
            phi_x: px[k],
            phi_y: py[k],
            omega_s: ws[k],
            omega_c: [wx[k], wy[k], 0.0].into(),
        };
        let s =
            steady_state_with(&unit.truth, &cond, EvalSettings::default().steady_points).unwrap();
        assert_eq!(
            (s.i_x, s.i_y),
            (ix[k], iy[k]),
            "row {k}: telemetry is the true unit's steady state"
        );
        let r = est.estimate(&Telemetry {
            phi_x: px[k],
            phi_y: py[k],
            omega_s: ws[k],
            i_x: ix[k],
            i_y: iy[k],
        });
        assert_eq!((r.omega_cx - wx[k], r.omega_cy - wy[k]), (ex[k], ey[k]));
    }
    // Fewer modes: only what was asked.
    let mut s = small_eval();
    s.mode = ModeSel::Both;
    let r = evaluate_with(&tmp.path().join("d"), &model, 42, &s);
    assert!(r.acceptance.is_none());
    assert_eq!(r.modes.len(), 1);
    // The both-at-once conditions are the single-axis ones with both rates.
    let both = gyrowheel_io::Table::read(tmp.path().join("d/errors_both.csv")).unwrap();
    assert_eq!(both.f64_column("phi_x").unwrap()[0], px[0]);
    assert_eq!(both.f64_column("omega_cx").unwrap()[0], wx[0]);
    assert_eq!(both.f64_column("omega_cy").unwrap()[0], wy[1]);
}

#[test]
fn a_bad_pipeline_configuration_is_refused_naming_the_file_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = reduced_config(tmp.path());
    let text = std::fs::read_to_string(&cfg).unwrap();
    let out = tmp.path().join("results");
    for (bad, what) in [
        (text.replace("seed: 7,", "seed: 7, colour: 3,"), "colour"),
        (text.replace("n: 40,", "n: 0,"), "n = 0"),
        (
            text.replace(
                "rates: Even(count: 5, max: 0.05)",
                "rates: Even(count: 1, max: 0.05)",
            ),
            "rates.count",
        ),
        (
            text.replace("grid.csv", "no-such-grid.csv"),
            "no-such-grid.csv",
        ),
    ] {
        std::fs::write(&cfg, &bad).unwrap();
        let err = xtask::pipeline::execute(&xtask::pipeline::Args {
            full: false,
            config: Some(cfg.clone()),
            out: Some(out.clone()),
            no_ablation: true,
            quiet: true,
        })
        .err()
        .expect("a bad configuration is refused");
        let msg = format!("{err:#}");
        assert!(msg.contains(what), "`{what}` not named in: {msg}");
        if what != "no-such-grid.csv" {
            assert!(
                msg.contains("pipeline.ron"),
                "the file is not named in: {msg}"
            );
        }
        assert!(
            !out.join("model.ron").exists(),
            "nothing is trained on a bad configuration"
        );
    }
}

#[test]
fn shipped_pipeline_configurations_load_quick_and_full() {
    // The default run is the quick one: the paper's chain as in the full run, the
    // studies smaller, the Monte Carlo left to the full run; both files must load.
    let a = assets();
    let quick = xtask::pipeline::load(&a.join("pipeline.ron"), false).unwrap();
    let full = xtask::pipeline::load(&a.join("pipeline-full.ron"), false).unwrap();
    assert_eq!(quick.grid_label, full.grid_label);
    assert_eq!(quick.train, full.train);
    assert_eq!(quick.eval, full.eval);
    assert_eq!(quick.campaign, full.campaign);
    assert!(quick.montecarlo.is_none() && full.montecarlo.is_some());
    let (qc, _) = quick.coupled.as_ref().unwrap();
    let (fc, fmore) = full.coupled.as_ref().unwrap();
    assert!(!qc.networks && fc.networks && !fmore.is_empty());
    assert!(quick
        .ablation
        .arms
        .iter()
        .all(|a| a.restarts == Some(1) && a.seeds >= 3));
    assert!(full
        .ablation
        .arms
        .iter()
        .all(|a| a.restarts.is_none() && a.seeds == 5));
    let (qn, fnz) = (quick.noise.as_ref().unwrap(), full.noise.as_ref().unwrap());
    assert!(qn.n_conditions < fnz.n_conditions && qn.sensors == fnz.sensors);
}
