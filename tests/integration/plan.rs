//! The campaign planner (gyrowheel-studies `plan`, `cargo xtask plan`): its
//! predictions against what its own plans achieve when simulated with lab errors and
//! calibrated (a reduced version of `examples/plan_check`, docs/plan.md), and its
//! settings refused by name.
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::Study;
use gyrowheel_studies::plan::{
    check_candidate, truth, EstimatorKind, Inputs, NoiseSpec, PlanSettings, Planner, Search,
    TableSpec,
};

fn settings(estimator: EstimatorKind, grid: &str, density: f64) -> PlanSettings {
    PlanSettings {
        noise: NoiseSpec::Density(density),
        table: TableSpec {
            scale: 2e-5,
            tilt: 2e-4,
            // The coupled estimator reads a yaw γ as γ·ω (docs/plan.md): what is left
            // after the correction from the cross slopes.
            yaw: if estimator == EstimatorKind::Paper {
                2e-3
            } else {
                2e-5
            },
            ..TableSpec::default()
        },
        target: 2e-6,
        estimator,
        search: Search {
            grids: vec![grid.into()],
            dwells: vec![10.0],
            conditions: 60,
            draws: 2,
            ..Search::default()
        },
    }
}

fn train() -> gyrowheel_gaann::TrainSettings {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/train.ron"))
        .unwrap();
    let mut t = gyrowheel_gaann::TrainSettings::from_ron(&text).unwrap();
    t.restarts = 2;
    t
}

/// Each part of the prediction is there and the simulated campaign, calibrated, lands
/// within a factor 2 of the predicted worst error, for both estimators.
#[test]
fn planned_campaigns_achieve_their_predicted_accuracy_within_2x() {
    let unit = Unit::design();
    for (kind, grid, density) in [
        (EstimatorKind::Paper, "paper", 4e-5),
        (EstimatorKind::Coupled, "disc:12", 4e-5),
    ] {
        let s = Planner::check(settings(kind, grid, density)).unwrap();
        let p = Planner::run(&s, &Inputs { unit: &unit }, &gyrowheel_studies::Silent).unwrap();
        let c = p.best().clone();
        let pr = c.predicted;
        assert!(pr.interpolation > 0.0 && pr.noise > 0.0, "{grid}: {pr:?}");
        assert!(
            pr.scale > 0.0 && pr.tilt > 0.0 && pr.yaw > 0.0,
            "{grid}: {pr:?}"
        );
        // The scale part is s·ω_max (k and δ absorb the scale, model in the module docs).
        assert!(
            (pr.scale / (2e-5 * 0.05) - 1.0).abs() < 0.1,
            "{grid}: scale {}",
            pr.scale
        );
        // Table time: docs/grid.md's model.
        let tests = if kind == EstimatorKind::Paper {
            22.0
        } else {
            33.0
        };
        let h = c.conditions as f64 * (60.0 + tests * (10.0 + 10.0)) / 3600.0;
        assert!(
            (c.hours - h).abs() < 1e-9,
            "{grid}: {} h against {h} h",
            c.hours
        );
        let t = truth(&unit, kind, 60, 0.05, 99).unwrap();
        for seed in [1, 2] {
            let r = check_candidate(&unit, &s, &c, &t, &train(), seed).unwrap();
            assert!(
                (0.5..=2.0).contains(&r.ratio),
                "{grid}, seed {seed}: achieved {:.3e} against predicted {:.3e} (ratio {:.2})",
                r.achieved,
                r.predicted,
                r.ratio
            );
        }
    }
}

/// Bad planner settings name the file and the parameter, and nothing is planned.
#[test]
fn bad_plan_settings_name_the_file_and_parameter() {
    let dir = tempfile::tempdir().unwrap();
    crate::settings_files::with_default_files(dir.path());
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/plan.ron"))
        .unwrap();
    for (from, to, what) in [
        ("target: 2e-6", "target: -2e-6", "`target`"),
        ("grids: []", "grids: [\"disc\"]", "search.grids"),
        ("grids: []", "grids: [\"sector:x\"]", "sector:x"),
        ("tilt: 1e-4", "tilt: 5.0", "table.tilt"),
        ("max_rate: 0.05", "max_rate: 3.0e1", "table.max_rate"),
        ("noise: Preset", "noise: Density(13.0)", "Density"),
        ("draws: 4", "draws: 4, extra: 1", "extra"),
    ] {
        assert!(base.contains(from), "{from}");
        let p = dir.path().join("plan.ron");
        std::fs::write(&p, base.replacen(from, to, 1)).unwrap();
        let e = xtask::plan::load(&p).unwrap_err().to_string();
        assert!(e.contains("plan.ron") && e.contains(what), "{to}: {e}");
    }
}
