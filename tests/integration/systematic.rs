//! The systematic errors end to end through the commands (docs/lab.md, "Systematic
//! errors"): `campaign` with the lab-error model's mount yaw, axis tilt and scale
//! error and the test procedure that reveals them (turned tests, measured rates),
//! then `fit`, against the clean campaign; a clean campaign's table unchanged.
use std::path::Path;
use xtask::{run, Command};

fn campaign(dir: &Path, name: &str, lab: &str) -> std::path::PathBuf {
    let out = dir.join(name);
    let cfg = dir.join(format!("{name}.ron"));
    std::fs::write(&cfg, format!("({lab})")).unwrap();
    run(Command::Campaign(xtask::campaign::Args {
        unit: crate::cli::assets().join("units/design.ron"),
        grid: dir.join("grid.csv").display().to_string(),
        method: None,
        config: Some(cfg),
        seed: Some(7),
        out: out.clone(),
    }))
    .unwrap();
    out
}

fn fit(raw: &Path, output: &Path, no_correct: bool) {
    run(Command::Fit(xtask::fit::Args {
        raw: raw.into(),
        output: output.into(),
        target: 1e-6,
        share: 0.25,
        no_correct,
    }))
    .unwrap();
}

fn table(p: &Path) -> Vec<Vec<f64>> {
    let t = gyrowheel_io::Table::read(p).unwrap();
    (0..t.len())
        .map(|r| {
            (0..t.headers.len())
                .map(|c| t.f64_at(r, c).unwrap())
                .collect()
        })
        .collect()
}

/// The largest rate error at ±0.05 rad/s of a campaign table against the clean one.
fn worst(fits: &[Vec<f64>], clean: &[Vec<f64>]) -> f64 {
    // columns: phi_x phi_y omega_s k_tx k_ty delta_rex delta_rey ...
    let mut e = 0.0f64;
    for (f, c) in fits.iter().zip(clean) {
        for w in [-0.05, 0.05] {
            let iy = -(w + c[5]) / c[4];
            let ix = (w + c[6]) / c[3];
            e = e.max((-f[4] * iy - f[5] - w).abs());
            e = e.max((f[3] * ix - f[6] - w).abs());
        }
    }
    e
}

#[test]
fn fit_finds_and_corrects_what_the_procedure_reveals() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut g = String::from("phi_x,phi_y,omega_s\n");
    for w in [133.52, 157.08, 180.64] {
        for (x, y) in [(0.0, 0.0), (0.05, 0.02), (0.01, 0.06), (0.04, 0.04)] {
            g += &format!("{x},{y},{w}\n");
        }
    }
    std::fs::write(d.join("grid.csv"), g).unwrap();
    let clean = campaign(d, "clean", "");
    // clean: fit's table is the campaign's own, byte for byte
    fit(&clean.join("rate_table_raw.csv"), &d.join("c.csv"), false);
    assert_eq!(
        std::fs::read(d.join("c.csv")).unwrap(),
        std::fs::read(clean.join("campaign.csv")).unwrap()
    );
    let reference = table(&clean.join("campaign.csv"));
    // yaw 10 mrad, tilt 1 mrad, scale 1e-4, with turned tests and measured rates
    let lab = "lab: (scale: 1e-4, misalignment: (x: 1e-3, y: 1e-3, z: 1e-2), turned: true, measured_rate: Some(0.0))";
    let bad = campaign(d, "bad", lab);
    let raw = bad.join("rate_table_raw.csv");
    let head = std::fs::read_to_string(&raw).unwrap();
    assert!(head
        .lines()
        .next()
        .unwrap()
        .ends_with(",turn,measured_rate"));
    fit(&raw, &d.join("plain.csv"), true);
    fit(&raw, &d.join("fixed.csv"), false);
    let plain = worst(&table(&d.join("plain.csv")), &reference);
    let fixed = worst(&table(&d.join("fixed.csv")), &reference);
    // the plain fit: the scale alone costs 5e-6 rad/s
    assert!(plain > 4e-6, "{plain:e}");
    assert!(fixed < 2e-7, "corrected {fixed:e} (plain {plain:e})");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("fixed.fit.json")).unwrap()).unwrap();
    let s = &json["systematic"];
    assert!(
        (s["scale"]["scale"].as_f64().unwrap() / 1e-4 - 1.0).abs() < 1e-6,
        "{s}"
    );
    assert!(
        (s["yaw"].as_f64().unwrap() / 1e-2 - 1.0).abs() < 1e-3,
        "{s}"
    );
    assert!(
        (s["tilt"]["pitch"].as_f64().unwrap() / 1e-3 - 1.0).abs() < 0.05,
        "{s}"
    );
    assert!(
        (s["tilt"]["roll"].as_f64().unwrap() / 1e-3 - 1.0).abs() < 0.05,
        "{s}"
    );
    assert!(s["yaw_corrected"].as_bool().unwrap() && s["tilt_corrected"].as_bool().unwrap());
    let spec = &s["table_specification"];
    // ω_max of the corrected rates: 0.05 / (1 + s)
    assert!(
        (spec["scale_max"].as_f64().unwrap() / 2.5e-6 - 1.0).abs() < 1e-3,
        "{spec}"
    );
    // a bad turn cell: file, line and column named, nothing written
    let text = head.replacen(",180,", ",90,", 1);
    let bad_raw = d.join("bad_raw.csv");
    std::fs::write(&bad_raw, &text).unwrap();
    let line = text.lines().position(|l| l.contains(",90,")).unwrap() + 1;
    let out = d.join("never.csv");
    let e = crate::cli::must_fail(
        Command::Fit(xtask::fit::Args {
            raw: bad_raw.clone(),
            output: out.clone(),
            target: 1e-6,
            share: 0.25,
            no_correct: false,
        }),
        &[&out],
    );
    assert!(
        e.contains("bad_raw.csv") && e.contains(&format!("line {line}")) && e.contains("column 8"),
        "{e}"
    );
}
