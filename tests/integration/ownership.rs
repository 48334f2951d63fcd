//! Output folders and inputs: a command deletes or replaces only what it wrote itself
//! (a folder is the tool's when its manifest lists everything in it, a file when its
//! sidecar says so), never writes over one of its inputs (explicit, default, or named
//! inside a settings file), and every multi-file output appears as one complete set,
//! also under concurrent writers and interrupts. Each refusal comes before any work,
//! and the inputs and the user's files are checked unchanged afterwards.
//! docs/robustness.md, "Output folders and inputs", lists the cases.
use clap::Parser;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .canonicalize()
        .unwrap()
}

/// Runs `cargo xtask <line>` in-process; the error message on failure.
fn xt(line: &str) -> Result<(), String> {
    let cli =
        xtask::Cli::try_parse_from(std::iter::once("cargo xtask").chain(line.split_whitespace()))
            .unwrap_or_else(|e| panic!("{line}: {e}"));
    xtask::run(cli.command).map_err(|e| xtask::message(&e))
}

/// Every entry under `d` (not following links): a file's content hash, a folder, a
/// link's target.
fn snapshot(d: &Path) -> BTreeMap<String, String> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, String>) {
        let Ok(rd) = std::fs::read_dir(d) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            let rel = p.strip_prefix(root).unwrap().display().to_string();
            let m = std::fs::symlink_metadata(&p).unwrap();
            if m.file_type().is_symlink() {
                out.insert(
                    rel,
                    format!("link {}", std::fs::read_link(&p).unwrap().display()),
                );
            } else if m.is_dir() {
                out.insert(rel, "dir".into());
                walk(root, &p, out);
            } else {
                let b = std::fs::read(&p).unwrap();
                out.insert(rel, gyrowheel_io::ContentHash::of(&b));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(d, d, &mut out);
    out
}

fn hidden_temporaries(d: &Path) -> Vec<String> {
    snapshot(d)
        .into_keys()
        .filter(|k| k.contains(".tmp-"))
        .collect()
}

const GRID: &str = "phi_x,phi_y,omega_s\n0.01,0,150\n0,0.02,160\n";

/// A two-condition campaign of `unit` (a file name under assets/units) into `out`.
fn campaign(grid: &Path, unit: &str, out: &Path) -> String {
    format!(
        "campaign --unit {}/units/{unit} --grid {} --out {}",
        assets().display(),
        grid.display(),
        out.display()
    )
}

fn synthetic_model(d: &Path) -> PathBuf {
    let p = d.join("m.ron");
    let m = gyrowheel_estimator::synthetic::synthetic_model(3, 10);
    std::fs::write(
        &p,
        ron::ser::to_string_pretty(&m, Default::default()).unwrap(),
    )
    .unwrap();
    p
}

/// Every command that writes a folder, with `--out OUT` at the end.
fn folder_commands(d: &Path) -> Vec<String> {
    let a = assets().display().to_string();
    let m = synthetic_model(d);
    let series = d.join("series.csv");
    let mut s = String::from("time,w\n");
    for k in 0..64 {
        s.push_str(&format!("{},{}\n", k as f64 * 0.1, (k % 7) as f64 * 1e-4));
    }
    std::fs::write(&series, s).unwrap();
    let grid = d.join("grid.csv");
    std::fs::write(&grid, GRID).unwrap();
    vec![
        format!("pipeline --no-ablation --quiet --out"),
        format!(
            "campaign --unit {a}/units/design.ron --grid {} --out",
            grid.display()
        ),
        format!(
            "evaluate --model {} --unit {a}/units/design.ron --n 5 --out",
            m.display()
        ),
        format!("allan --input {} --out", series.display()),
        format!("allan --closed-loop --config {a}/allan.ron --out"),
        format!("coupled --config {a}/coupled-quick.ron --out"),
        format!("range --config {a}/range.ron --out"),
        format!("noise --config {a}/noise-quick.ron --out"),
        format!("montecarlo --config {a}/montecarlo-quick.ron --out"),
        format!("coupled-loop --config {a}/coupled-loop.ron --out"),
        format!("gyro --config {a}/gyro.ron --quiet --out"),
        format!("gyro --envelope {a}/gyro-envelope.ron --quiet --out"),
    ]
}

#[test]
fn a_folder_or_file_the_tool_did_not_write_is_refused_by_every_command_and_left_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cmds = folder_commands(d);
    // a user's folder: a CSV, a subfolder, a dotfile
    let user = d.join("user");
    std::fs::create_dir_all(user.join("sub")).unwrap();
    std::fs::write(user.join("notes.csv"), "a,b\n1,2\n").unwrap();
    std::fs::write(user.join("sub/keep.txt"), "mine").unwrap();
    std::fs::write(user.join(".hidden"), "secret").unwrap();
    // a regular file
    let file = d.join("file.txt");
    std::fs::write(&file, "not a folder").unwrap();
    let before = snapshot(d);
    for c in &cmds {
        let e = xt(&format!("{c} {}", user.display())).expect_err(c);
        assert!(
            e.contains("did not write") && e.contains("manifest") && e.contains("Choose"),
            "{c}: {e}"
        );
        let e = xt(&format!("{c} {}", file.display())).expect_err(c);
        assert!(e.contains("is a file, not a folder"), "{c}: {e}");
        assert_eq!(snapshot(d), before, "{c}: something changed");
    }
    // single-file outputs: a folder, and a file without a sidecar
    let a = assets().display().to_string();
    let raw = d.join("raw.csv");
    std::fs::write(
        &raw,
        "axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y\nx,0.01,0,150,-0.05,0.1,1.0\nx,0.01,0,150,0.05,0.1,-1.0\ny,0.01,0,150,-0.05,-1.0,0.2\ny,0.01,0,150,0.05,1.0,0.2\n",
    )
    .unwrap();
    let before = snapshot(d);
    for target in [&user, &user.join("notes.csv"), &file] {
        let t = target.display();
        for c in [
            format!("fit --raw {} --output {t}", raw.display()),
            format!(
                "estimate --model {} --input {} --output {t}",
                d.join("m.ron").display(),
                d.join("series.csv").display()
            ),
            format!(
                "steady --unit {a}/units/design.ron --input {} --output {t}",
                d.join("grid.csv").display()
            ),
            format!("calibrate --raw {} --output {t}", raw.display()),
        ] {
            let e = xt(&c).expect_err(&c);
            assert!(
                e.contains("is a folder") || e.contains("did not write it"),
                "{c}: {e}"
            );
        }
    }
    assert_eq!(snapshot(d), before);
}

#[test]
fn a_folder_of_the_tool_with_anything_added_or_changed_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("grid.csv");
    std::fs::write(&grid, GRID).unwrap();
    let out = d.join("out");
    xt(&campaign(&grid, "design.ron", &out)).unwrap();
    let m1 = gyrowheel_io::verify_dir(&out).unwrap();
    // a rerun replaces the tool's own folder
    xt(&campaign(&grid, "unit-a.ron", &out)).unwrap();
    let m2 = gyrowheel_io::verify_dir(&out).unwrap();
    assert_ne!(m1.run, m2.run);
    // a file, a dotfile, an empty folder added, or a file changed: refused
    type Change<'a> = &'a dyn Fn(&Path);
    let cases: [(&str, Change); 4] = [
        ("mine.txt", &|o| {
            std::fs::write(o.join("mine.txt"), "x").unwrap()
        }),
        (".dot", &|o| std::fs::write(o.join(".dot"), "x").unwrap()),
        ("empty", &|o| std::fs::create_dir(o.join("empty")).unwrap()),
        ("campaign.csv", &|o| {
            let p = o.join("campaign.csv");
            let mut t = std::fs::read_to_string(&p).unwrap();
            t.push_str("# my note\n");
            std::fs::write(p, t).unwrap();
        }),
    ];
    for (name, change) in cases {
        let copy = d.join(format!("case-{}", name.trim_start_matches('.')));
        xt(&campaign(&grid, "design.ron", &copy)).unwrap();
        change(&copy);
        let before = snapshot(d);
        let e = xt(&campaign(&grid, "design.ron", &copy)).unwrap_err();
        assert!(e.contains(name) && e.contains("Choose"), "{name}: {e}");
        assert_eq!(snapshot(d), before, "{name}");
    }
    // another command's folder inside a folder of the tool: the outer one's rerun
    // (here the campaign) refuses, and the inner one stays
    let series = d.join("series.csv");
    let mut s = String::from("time,w\n");
    for k in 0..64 {
        s.push_str(&format!("{},{}\n", k as f64 * 0.1, (k % 5) as f64 * 1e-4));
    }
    std::fs::write(&series, s).unwrap();
    xt(&format!(
        "allan --input {} --out {}",
        series.display(),
        out.join("allan").display()
    ))
    .unwrap();
    let before = snapshot(d);
    let e = xt(&campaign(&grid, "design.ron", &out)).unwrap_err();
    assert!(e.contains("allan/"), "{e}");
    assert_eq!(snapshot(d), before);
    gyrowheel_io::verify_dir(out.join("allan")).unwrap();
}

#[test]
fn study_defaults_do_not_collide_with_the_pipeline_folder() {
    let outs = [
        ("allan --input x.csv", "results-allan"),
        ("coupled", "results-coupled"),
        ("range", "results-range"),
        ("noise", "results-noise"),
        ("montecarlo", "results-montecarlo"),
        ("coupled-loop", "results-coupled-loop"),
        ("gyro", "results-gyro"),
    ];
    for (line, want) in outs {
        let cli = xtask::Cli::try_parse_from(
            std::iter::once("cargo xtask").chain(line.split_whitespace()),
        )
        .unwrap();
        let out = match cli.command {
            xtask::Command::Allan(a) => a.out,
            xtask::Command::Coupled(a) => a.out,
            xtask::Command::Range(a) => a.out,
            xtask::Command::Noise(a) => a.out,
            xtask::Command::Montecarlo(a) => a.out,
            xtask::Command::CoupledLoop(a) => a.out,
            xtask::Command::Gyro(a) => a.out,
            _ => unreachable!(),
        };
        assert_eq!(out, PathBuf::from(want), "{line}");
        assert!(!out.starts_with("results"), "{line}: {}", out.display());
    }
}

#[test]
fn an_input_inside_the_output_folder_is_refused_also_when_a_settings_file_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = assets().display().to_string();
    let grid = d.join("grid.csv");
    std::fs::write(&grid, GRID).unwrap();
    let out = d.join("out");
    xt(&campaign(&grid, "design.ron", &out)).unwrap();
    // a pipeline whose grid (named in its settings) is a file of the output folder:
    // by its path, and by a hard link of it outside the folder
    let linked = d.join("linked-grid.csv");
    std::fs::hard_link(out.join("campaign.csv"), &linked).unwrap();
    for g in [out.join("campaign.csv"), linked.clone()] {
        let cfg = d.join("p.ron");
        std::fs::write(
            &cfg,
            format!(
                "(unit: \"{a}/units/design.ron\", grid: \"{}\", train: \"{a}/train.ron\", seed: 1, noise: Some(\"{a}/noise-quick.ron\"))",
                g.display()
            ),
        )
        .unwrap();
        let before = snapshot(d);
        let e = xt(&format!(
            "pipeline --config {} --no-ablation --quiet --out {}",
            cfg.display(),
            out.display()
        ))
        .unwrap_err();
        assert!(e.contains("holds the input grid"), "{e}");
        assert_eq!(snapshot(d), before);
        // the campaign with the same grid file
        let e = xt(&format!(
            "campaign --unit {a}/units/design.ron --grid {} --out {}",
            g.display(),
            out.display()
        ))
        .unwrap_err();
        assert!(e.contains("holds the input --grid"), "{e}");
        assert_eq!(snapshot(d), before);
    }
    // allan's --input inside its --out
    let x = d.join("x");
    std::fs::create_dir(&x).unwrap();
    let mut s = String::from("time,w\n");
    for k in 0..64 {
        s.push_str(&format!("{},{}\n", k as f64 * 0.1, (k % 3) as f64 * 1e-4));
    }
    std::fs::write(x.join("series.csv"), s).unwrap();
    let before = snapshot(d);
    let e = xt(&format!(
        "allan --input {} --out {}",
        x.join("series.csv").display(),
        x.display()
    ))
    .unwrap_err();
    assert!(e.contains("series.csv"), "{e}");
    assert_eq!(snapshot(d), before);
}

#[test]
fn explicit_and_implicit_inputs_are_never_written_over() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = assets().display().to_string();
    let unit = d.join("u.ron");
    std::fs::copy(format!("{a}/units/design.ron"), &unit).unwrap();
    let ramp = d.join("ramp.ron");
    std::fs::copy(format!("{a}/ramp.ron"), &ramp).unwrap();
    let raw = d.join("raw.csv");
    std::fs::write(&raw, "axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y\n").unwrap();
    let before = snapshot(d);
    // --extend-unit's unit, spelled with ./, and --ramp's settings
    for (line, arg) in [
        (
            format!(
                "calibrate --raw {} --extend-unit {} --output {}/./u.ron",
                raw.display(),
                unit.display(),
                d.display()
            ),
            "--extend-unit",
        ),
        (
            format!(
                "calibrate --raw {} --extend-unit {} --ramp {} --output {}",
                raw.display(),
                unit.display(),
                ramp.display(),
                ramp.display()
            ),
            "--ramp",
        ),
        (
            format!(
                "fit --raw {} --output {}/sub/../raw.csv",
                raw.display(),
                d.display()
            ),
            "--raw",
        ),
    ] {
        let e = xt(&line).unwrap_err();
        assert!(e.contains(arg) && e.contains("same file"), "{line}: {e}");
        assert_eq!(snapshot(d), before, "{line}");
    }
}

const CHILD: &str = "GYROWHEEL_OWNERSHIP_CHILD";

/// Runs `cargo xtask <args>` in a working directory, when started by a test below:
/// `<dir>\t<args>` in the environment; exits 0 or 1 with the message on stderr.
#[test]
fn ownership_child() {
    let Ok(spec) = std::env::var(CHILD) else {
        return;
    };
    let (cwd, line) = spec.split_once('\t').unwrap();
    std::env::set_current_dir(cwd).unwrap();
    match xt(line) {
        Ok(()) => std::process::exit(0),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1)
        }
    }
}

fn child(cwd: &Path, line: &str) -> std::process::Command {
    let mut c = std::process::Command::new(std::env::current_exe().unwrap());
    c.args([
        "--exact",
        "ownership::ownership_child",
        "--nocapture",
        "--test-threads=1",
    ])
    .env(CHILD, format!("{}\t{line}", cwd.display()));
    c
}

const TINY_TRAIN: &str = "(n_hidden: 3, restarts: 1, extra_restarts: 0, accuracy: (enabled: false), ga: (population: 8, generations: 1), trainbr: (epochs: 3))";

#[test]
fn train_without_config_never_writes_over_the_default_settings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("assets")).unwrap();
    std::fs::write(d.join("assets/train.ron"), TINY_TRAIN).unwrap();
    std::fs::write(d.join("campaign.csv"), "x\n").unwrap();
    let before = snapshot(d);
    for output in [
        "assets/train.ron",
        "./assets/train.ron",
        "assets/../assets/train.ron",
    ] {
        let o = child(d, &format!("train --data campaign.csv --output {output}"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{output}: accepted");
        assert!(
            err.contains("the default settings") && err.contains("same file"),
            "{output}: {err}"
        );
        assert_eq!(snapshot(d), before, "{output}");
    }
}

#[test]
fn symbolic_links_are_written_through_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("grid.csv");
    std::fs::write(&grid, GRID).unwrap();
    // a link to a folder of the tool, and a dangling link to a folder not there yet
    let real = d.join("real");
    xt(&campaign(&grid, "design.ron", &real)).unwrap();
    let link = d.join("link");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    xt(&campaign(&grid, "unit-a.ron", &link)).unwrap();
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read_link(&link).unwrap(), real);
    let m = gyrowheel_io::verify_dir(&real).unwrap();
    assert!(m.run.contains("campaign"));
    let side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(real.join("campaign.csv.meta.json")).unwrap())
            .unwrap();
    assert_eq!(side["config"]["unit"], "unit-a");
    let dangling = d.join("dangling");
    std::os::unix::fs::symlink("later", &dangling).unwrap();
    xt(&campaign(&grid, "design.ron", &dangling)).unwrap();
    assert!(std::fs::symlink_metadata(&dangling)
        .unwrap()
        .file_type()
        .is_symlink());
    gyrowheel_io::verify_dir(d.join("later")).unwrap();
    // a link to a user's folder is judged by what it points to
    let user = d.join("user");
    std::fs::create_dir(&user).unwrap();
    std::fs::write(user.join("mine.txt"), "x").unwrap();
    let ulink = d.join("ulink");
    std::os::unix::fs::symlink(&user, &ulink).unwrap();
    let before = snapshot(d);
    assert!(xt(&campaign(&grid, "design.ron", &ulink)).is_err());
    assert_eq!(snapshot(d), before);
    // a file output through a link: the target is replaced, the link stays
    let raw = real.join("rate_table_raw.csv");
    let target = d.join("fit-target.csv");
    let flink = d.join("fit.csv");
    xt(&format!(
        "fit --raw {} --output {}",
        raw.display(),
        target.display()
    ))
    .unwrap();
    std::os::unix::fs::symlink(&target, &flink).unwrap();
    std::fs::copy(
        gyrowheel_io::Provenance::sidecar_path(&target),
        gyrowheel_io::Provenance::sidecar_path(&flink),
    )
    .unwrap();
    xt(&format!(
        "fit --raw {} --output {}",
        raw.display(),
        flink.display()
    ))
    .unwrap();
    assert!(std::fs::symlink_metadata(&flink)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(
        gyrowheel_io::verify_set(&flink).unwrap(),
        gyrowheel_io::SetState::Consistent
    );
    assert!(hidden_temporaries(d).is_empty());
}

#[test]
fn staging_folders_of_dead_runs_are_removed_by_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("grid.csv");
    std::fs::write(&grid, GRID).unwrap();
    let out = d.join("out");
    // pid_max is at most 2^22 on Linux: no process has this id
    let dead = d.join(".out.tmp-4194999-0");
    std::fs::create_dir(&dead).unwrap();
    std::fs::write(dead.join("campaign.csv"), "half").unwrap();
    let dead_file = d.join(".out.tmp-4194999-1");
    std::fs::write(&dead_file, "x").unwrap();
    // one of a live process (this one) and a user's look-alike stay
    let live = d.join(format!(".out.tmp-{}-999999", std::process::id()));
    std::fs::create_dir(&live).unwrap();
    let alike = d.join(".out.tmp-notes");
    std::fs::write(&alike, "mine").unwrap();
    xt(&campaign(&grid, "design.ron", &out)).unwrap();
    assert!(!dead.exists() && !dead_file.exists());
    assert!(live.exists() && alike.exists());
    std::fs::remove_dir(&live).unwrap();
    // a run killed by SIGKILL mid-run leaves its staging folder; the next run removes it
    let m = synthetic_model(d);
    let ev = d.join("ev");
    let line = format!(
        "evaluate --model {} --unit {}/units/design.ron --n 200000 --mode single --out {}",
        m.display(),
        assets().display(),
        ev.display()
    );
    let mut c = child(d, &line)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !d
        .read_dir()
        .unwrap()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().starts_with(".ev.tmp-"))
    {
        assert!(
            c.try_wait().unwrap().is_none(),
            "finished before it was killed"
        );
        assert!(t0.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(2));
    }
    c.kill().unwrap();
    c.wait().unwrap();
    assert!(
        !hidden_temporaries(d).is_empty(),
        "SIGKILL left nothing to clean"
    );
    xt(&format!(
        "evaluate --model {} --unit {}/units/design.ron --n 5 --mode single --out {}",
        m.display(),
        assets().display(),
        ev.display()
    ))
    .unwrap();
    let left = hidden_temporaries(d);
    assert!(
        left.iter().all(|l| l.starts_with(".out.tmp-notes")),
        "{left:?}"
    );
    gyrowheel_io::verify_dir(&ev).unwrap();
}

#[test]
fn sigterm_mid_write_leaves_the_previous_complete_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let m = synthetic_model(d);
    let ev = d.join("ev");
    let line = |n: usize| {
        format!(
            "evaluate --model {} --unit {}/units/design.ron --n {n} --out {}",
            m.display(),
            assets().display(),
            ev.display()
        )
    };
    xt(&line(5)).unwrap();
    let previous = gyrowheel_io::verify_dir(&ev).unwrap();
    let before = snapshot(&ev);
    let mut caught_mid_write = 0;
    for _ in 0..3 {
        let mut c = child(d, &line(40))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // wait until the new folder is being written (files in its staging folder)
        let t0 = Instant::now();
        let mut caught = false;
        while t0.elapsed() < Duration::from_secs(120) {
            let writing = d.read_dir().unwrap().flatten().any(|e| {
                e.file_name().to_string_lossy().starts_with(".ev.tmp-")
                    && std::fs::read_dir(e.path())
                        .map(|r| r.count() > 0)
                        .unwrap_or(false)
            });
            if writing {
                caught = true;
                break;
            }
            if c.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let ok = std::process::Command::new("kill")
            .args(["-TERM", &c.id().to_string()])
            .status()
            .unwrap();
        let status = c.wait().unwrap();
        assert!(ok.success() || status.success());
        // the previous complete set untouched, or the new complete set: never a mix
        let now = gyrowheel_io::verify_dir(&ev).unwrap();
        if now.run == previous.run {
            assert_eq!(now, previous);
            assert_eq!(snapshot(&ev), before);
            assert!(!status.success());
            caught_mid_write += usize::from(caught);
        } else {
            assert_ne!(now.files, previous.files);
        }
        assert!(
            hidden_temporaries(d).is_empty(),
            "{:?}",
            hidden_temporaries(d)
        );
    }
    assert!(caught_mid_write > 0, "never interrupted mid-write");
}

#[test]
fn concurrent_campaigns_into_one_folder_end_with_one_consistent_set() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("grid.csv");
    std::fs::write(&grid, GRID).unwrap();
    let out = d.join("out");
    for round in 0..6 {
        let lines = [
            campaign(&grid, "design.ron", &out),
            campaign(&grid, "unit-a.ron", &out),
        ];
        std::thread::scope(|s| {
            let hs: Vec<_> = lines.iter().map(|l| s.spawn(move || xt(l))).collect();
            for h in hs {
                h.join().unwrap().unwrap();
            }
        });
        gyrowheel_io::verify_dir(&out).unwrap_or_else(|e| panic!("round {round}: {e}"));
        let unit = |f: &str| -> serde_json::Value {
            let s: serde_json::Value =
                serde_json::from_slice(&std::fs::read(out.join(format!("{f}.meta.json"))).unwrap())
                    .unwrap();
            s["config"]["unit"].clone()
        };
        assert_eq!(
            unit("rate_table_raw.csv"),
            unit("campaign.csv"),
            "round {round}"
        );
        for f in ["rate_table_raw.csv", "campaign.csv"] {
            assert_eq!(
                gyrowheel_io::verify_set(out.join(f)).unwrap(),
                gyrowheel_io::SetState::Consistent
            );
        }
    }
    assert!(hidden_temporaries(d).is_empty());
}

#[test]
fn concurrent_trainings_to_one_model_leave_its_sidecar_and_hash() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = assets().display().to_string();
    let camp = d.join("camp");
    xt(&format!(
        "campaign --unit {a}/units/design.ron --out {}",
        camp.display()
    ))
    .unwrap();
    let cfg = d.join("tiny.ron");
    std::fs::write(&cfg, TINY_TRAIN).unwrap();
    let model = d.join("model.ron");
    for round in 0..3 {
        let lines: Vec<String> = [11, 12]
            .iter()
            .map(|seed| {
                format!(
                    "train --data {} --config {} --seed {seed} --output {}",
                    camp.join("campaign.csv").display(),
                    cfg.display(),
                    model.display()
                )
            })
            .collect();
        std::thread::scope(|s| {
            let hs: Vec<_> = lines.iter().map(|l| s.spawn(move || xt(l))).collect();
            for h in hs {
                h.join().unwrap().unwrap();
            }
        });
        assert_eq!(
            gyrowheel_io::verify_set(&model).unwrap(),
            gyrowheel_io::SetState::Consistent,
            "round {round}"
        );
    }
    let side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("model.ron.meta.json")).unwrap()).unwrap();
    assert!(side["data_hash"].is_string());
    assert!(hidden_temporaries(d).is_empty());
}

#[test]
fn train_records_what_it_did_in_the_model_and_its_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = assets().display().to_string();
    let camp = d.join("camp");
    xt(&format!(
        "campaign --unit {a}/units/design.ron --out {}",
        camp.display()
    ))
    .unwrap();
    let cfg = d.join("tiny.ron");
    // choose: validation, so that the rule recorded is not the default's
    std::fs::write(
        &cfg,
        TINY_TRAIN.replace("restarts: 1,", "restarts: 2, choose: validation,"),
    )
    .unwrap();
    let model = d.join("model.ron");
    xt(&format!(
        "train --data {} --config {} --seed 7 --output {}",
        camp.join("campaign.csv").display(),
        cfg.display(),
        model.display()
    ))
    .unwrap();
    let side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("model.ron.meta.json")).unwrap()).unwrap();
    let run = &side["config"]["run"];
    assert_eq!(run["seed"], 7);
    assert_eq!(run["restarts_per_network"], 2);
    assert_eq!(run["settings_from"], cfg.display().to_string());
    let rule = gyrowheel_gaann::RestartChoice::Validation.rule();
    assert_eq!(run["kept_by"], rule);
    assert_eq!(
        run["accuracy_estimate"],
        "not run (accuracy.enabled: false)"
    );
    let nets = run["networks"].as_array().unwrap();
    assert_eq!(nets.len(), 4);
    for n in nets {
        assert_eq!(n["restarts_trained"], 2);
        assert!(n["kept_restart"].as_u64().unwrap() < 2);
    }
    assert_eq!(run["version"], env!("CARGO_PKG_VERSION"));
    // the model file records the same choice, in its typed settings
    let text = std::fs::read_to_string(&model).unwrap();
    assert!(text.contains("choose: validation,"), "{text}");
}
