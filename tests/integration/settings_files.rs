//! Every settings file in assets/ loads with its command's loader; the files a
//! settings file names are the command line's (resolved relative to the file), the
//! study's settings hold none.
use std::path::{Path, PathBuf};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

fn same(a: &Path, b: &Path) -> bool {
    a.canonicalize().unwrap() == b.canonicalize().unwrap()
}

fn ok<E: std::fmt::Debug>(name: &str, r: Result<(), E>) {
    if let Err(e) = r {
        panic!("{name}: {e:?}");
    }
}

#[test]
fn every_settings_file_in_assets_loads_with_its_loader() {
    let a = assets();
    let unit = a.join("units/design.ron");
    let train = a.join("train.ron");
    let mut seen = Vec::new();
    for e in std::fs::read_dir(&a).unwrap().flatten() {
        let p = e.path();
        let Some(name) = p.file_name().and_then(|n| n.to_str()).map(str::to_string) else {
            continue;
        };
        if !name.ends_with(".ron") {
            continue;
        }
        let load = |r: Result<(), _>| ok(&name, r);
        match name.as_str() {
            n if n.starts_with("noise") => load(xtask::noise::load(&p).map(|f| {
                assert!(same(&f.files.unit, &unit) && same(&f.files.train, &train));
            })),
            n if n.starts_with("montecarlo") => load(xtask::montecarlo::load(&p).map(|f| {
                assert!(same(&f.files.train, &train));
            })),
            "gyro-envelope.ron" => load(
                xtask::gyro::load_envelope(&p)
                    .and_then(|f| xtask::gyro::load(&f.files).map(|_| ())),
            ),
            n if n.starts_with("gyro") => load(xtask::gyro::load(&p).map(|f| {
                assert!(same(&f.files.unit, &unit), "{n}");
            })),
            "coupled-loop.ron" => load(xtask::coupled_loop::load(&p).map(|f| {
                assert_eq!(f.files.units.len(), 2);
                assert!(same(&f.files.units[0], &unit) && same(&f.files.train, &train));
            })),
            n if n.starts_with("coupled") => load(
                xtask::coupled::load(&p)
                    .and_then(|f| xtask::coupled::units(&f.files))
                    .map(|_| ()),
            ),
            "range.ron" => load(xtask::range::load(&p).map(|f| {
                assert!(same(&f.files.unit, &unit) && same(&f.files.train, &train));
            })),
            n if n.starts_with("plan") => load(xtask::plan::load(&p).map(|_| ())),
            "allan.ron" => load(xtask::allan::load_closed_loop(&p).and_then(|(u, s)| {
                assert!(same(&u, &unit));
                Ok(s.check().map(|_| ())?)
            })),
            "datasheet.ron" => {
                load(xtask::datasheet::read_settings(&p).and_then(|s| Ok(s.check().map(|_| ())?)))
            }
            n if n.starts_with("pipeline") => load(
                xtask::pipeline::load(&p, false)
                    .and_then(|cfg| xtask::pipeline::inputs(&p, &cfg).map(|_| ())),
            ),
            _ => continue,
        }
        seen.push(name);
    }
    // Every study's settings file was met.
    for n in [
        "noise.ron",
        "montecarlo.ron",
        "gyro.ron",
        "gyro-envelope.ron",
        "coupled.ron",
        "coupled-loop.ron",
        "range.ron",
        "plan.ron",
        "allan.ron",
        "datasheet.ron",
        "pipeline.ron",
    ] {
        assert!(seen.iter().any(|s| s == n), "{n} not loaded: {seen:?}");
    }
}

#[test]
fn file_fields_are_read_beside_the_settings_and_errors_keep_their_place() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("units")).unwrap();
    std::fs::copy(assets().join("units/design.ron"), d.join("units/u.ron")).unwrap();
    std::fs::copy(assets().join("train.ron"), d.join("t.ron")).unwrap();
    let w = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    // The file fields anywhere among the settings, with the struct's name written.
    let p = w(
        "a.ron",
        "NoiseSettings(n_conditions: 7, unit: \"units/u.ron\", seed: 3, train: \"t.ron\")",
    );
    let f = xtask::noise::load(&p).unwrap();
    assert_eq!(f.files.unit, d.join("units/u.ron"));
    assert_eq!(f.files.train, d.join("t.ron"));
    assert_eq!((f.settings.n_conditions, f.settings.seed), (7, 3));
    // An unknown field is named at its line and column.
    let p = w("b.ron", "(\n  unit: \"units/u.ron\",\n  colour: 1,\n)");
    let e = format!("{:#}", xtask::noise::load(&p).unwrap_err());
    assert!(e.contains("b.ron:3:") && e.contains("colour"), "{e}");
    // A file field given twice is refused.
    let p = w("c.ron", "(unit: \"units/u.ron\", unit: \"units/u.ron\")");
    let e = format!("{:#}", xtask::noise::load(&p).unwrap_err());
    assert!(e.contains("c.ron") && e.contains("unit"), "{e}");
    // A missing named file names the settings file and the field.
    let p = w("d.ron", "(unit: \"units/none.ron\", networks: false)");
    let e = format!("{:#}", xtask::noise::load(&p).unwrap_err());
    assert!(e.contains("d.ron") && e.contains("`unit`"), "{e}");
    // A bad value names the file and the field, once the files are resolved.
    let p = w(
        "e.ron",
        "(units: [\"units/u.ron\"], train: \"t.ron\", n_eval: 1)",
    );
    let e = format!("{:#}", xtask::coupled_loop::load(&p).unwrap_err());
    assert!(e.contains("e.ron") && e.contains("n_eval"), "{e}");
    // The planner's unit is required.
    let p = w("f.ron", "(noise: Preset, target: 1e-6, estimator: Paper)");
    let e = format!("{:#}", xtask::plan::load(&p).unwrap_err());
    assert!(e.contains("f.ron") && e.contains("unit"), "{e}");
}

/// Copies the files the asset settings name by default (`units/design.ron`,
/// `units/unit-a.ron`, `train.ron`) into `dir`, so that a settings file written there
/// finds them (the files are resolved, and checked readable, before the values).
pub fn with_default_files(dir: &Path) {
    std::fs::create_dir_all(dir.join("units")).unwrap();
    for f in ["units/design.ron", "units/unit-a.ron", "train.ron"] {
        std::fs::copy(assets().join(f), dir.join(f)).unwrap();
    }
}
