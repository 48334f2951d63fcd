//! The commands driven in-process as a user would: good input works, bad input gets a
//! clear error naming the file, line and column (or parameter), and nothing is written.
use std::path::{Path, PathBuf};
use xtask::{run, Command};

pub fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

/// Runs a command that must fail; returns its message and checks no output appeared.
pub fn must_fail(cmd: Command, outputs: &[&Path]) -> String {
    let e = run(cmd).expect_err("command should fail");
    for o in outputs {
        assert!(
            !o.exists(),
            "{} was written despite the error `{e:#}`",
            o.display()
        );
        let meta = gyrowheel_io::Provenance::sidecar_path(o);
        assert!(
            !meta.exists(),
            "{} was written despite the error",
            meta.display()
        );
    }
    // and no temporary file left beside them
    if let Some(dir) = outputs.first().and_then(|o| o.parent()) {
        if dir.exists() {
            for f in std::fs::read_dir(dir).unwrap() {
                let name = f.unwrap().file_name().to_string_lossy().into_owned();
                assert!(!name.contains(".tmp-"), "temporary file {name} left behind");
            }
        }
    }
    format!("{e:#}")
}

fn steady(unit: &Path, input: &Path, output: &Path) -> Command {
    Command::Steady(xtask::steady::Args {
        unit: unit.into(),
        input: input.into(),
        output: output.into(),
        points: 64,
    })
}

#[test]
fn steady_command_matches_golden_probe_and_records_provenance() {
    let dir = tempfile::tempdir().unwrap();
    let golden =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates/dynamics/testdata/steady_probe.csv");
    let out = dir.path().join("out.csv");
    run(steady(&assets().join("units/design.ron"), &golden, &out)).unwrap();
    let got = gyrowheel_io::Table::read(&out).unwrap();
    let want = gyrowheel_io::Table::read(&golden).unwrap();
    for col in ["i_x", "i_y"] {
        for (a, b) in got
            .f64_column(col)
            .unwrap()
            .iter()
            .zip(want.f64_column(col).unwrap())
        {
            assert!((a - b).abs() <= 1e-9 * b.abs() + 1e-15, "{col}: {a} vs {b}");
        }
    }
    // the golden file's extra column T_m is carried through
    assert!(got.index_of("T_m").is_some());
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(gyrowheel_io::Provenance::sidecar_path(&out)).unwrap(),
    )
    .unwrap();
    assert_eq!(meta["version"], env!("CARGO_PKG_VERSION"));
}

#[test]
fn steady_command_refuses_bad_rows_and_units_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let design = assets().join("units/design.ron");
    let out = d.join("out.csv");
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "missing.csv",
            "phi_x,phi_y,omega_s,omega_cx\n0,0,150,0\n",
            &["missing column `omega_cy`", "line 1"],
        ),
        (
            "dup.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy,phi_x\n0,0,150,0,0,0\n",
            &["more than once", "phi_x"],
        ),
        (
            "nan.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n0,NaN,150,0,0\n",
            &["line 3", "`phi_y`", "finite"],
        ),
        (
            "inf.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,inf,0,0\n",
            &["line 2", "`omega_s`"],
        ),
        (
            "deg.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy\n4,0,150,0,0\n",
            &["line 2", "`phi_x`", "degrees"],
        ),
        (
            "neg.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,-150,0,0\n",
            &["line 2", "`omega_s`", "positive"],
        ),
        ("empty.csv", "", &["empty"]),
        (
            "header_only.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy\n",
            &["no data rows"],
        ),
        (
            "ragged.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0\n",
            &["line 2"],
        ),
        (
            "text.csv",
            "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,zero,150,0,0\n",
            &["line 2", "`phi_y`", "not a number"],
        ),
    ];
    for (name, text, needles) in cases {
        let input = d.join(name);
        std::fs::write(&input, text).unwrap();
        let msg = must_fail(steady(&design, &input, &out), &[&out]);
        assert!(msg.contains(name), "message must name the file: {msg}");
        for n in *needles {
            assert!(msg.contains(n), "`{n}` not in: {msg}");
        }
    }
    let good = d.join("good.csv");
    std::fs::write(
        &good,
        "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n",
    )
    .unwrap();
    let base = std::fs::read_to_string(&design).unwrap();
    let units: &[(&str, String, &[&str])] = &[
        (
            "neg_inertia.ron",
            base.replace("i_rt: 3.458e-3", "i_rt: -3.458e-3"),
            &["`i_rt`", "positive"],
        ),
        (
            "zero_k.ron",
            base.replace("k_x: 0.092", "k_x: 0.0"),
            &["`k_x`"],
        ),
        (
            "no_coil.ron",
            base.replace("k_c0: 0.05", "k_c0: 0.0"),
            &["`k_c0`"],
        ),
        (
            "nan.ron",
            base.replace("c_g: 3.1e-8", "c_g: NaN"),
            &["`c_g`", "finite"],
        ),
        (
            "spin.ron",
            base.replace("spin_max: 180.64", "spin_max: 100.0"),
            &["`spin_max`"],
        ),
        (
            "tilt.ron",
            base.replace("tilt_max_deg: 4.0", "tilt_max_deg: 0.0"),
            &["`tilt_max_deg`"],
        ),
        (
            "truncated.ron",
            base[..base.len() / 2].to_string(),
            &["truncated.ron:"],
        ),
        ("typo.ron", base.replace("i_gs:", "i_gss:"), &["i_gss"]),
        (
            "big_dev.ron",
            base.replace("deviation: ()", "deviation: (i_rs: -1.2)"),
            &["`i_rs`", "deviation"],
        ),
    ];
    for (name, text, needles) in units {
        let unit = d.join(name);
        std::fs::write(&unit, text).unwrap();
        let msg = must_fail(steady(&unit, &good, &out), &[&out]);
        assert!(msg.contains(name), "message must name the file: {msg}");
        for n in *needles {
            assert!(msg.contains(n), "`{n}` not in: {msg}");
        }
    }
    let msg = must_fail(steady(&d.join("nope.ron"), &good, &out), &[&out]);
    assert!(msg.contains("nope.ron"), "{msg}");
}
