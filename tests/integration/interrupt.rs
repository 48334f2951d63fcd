//! An interrupt (SIGINT, SIGTERM) in the middle of writing leaves no temporary file,
//! and the previous output with its sidecar is intact.
//!
//! The command runs in a child process: this test binary re-runs itself with only
//! `interrupt_child` selected and the arguments in the environment; the parent waits
//! until the output's temporary is being written and sends the signal with `kill`.
use clap::Parser;
use std::path::Path;
use std::time::{Duration, Instant};

const ENV: &str = "GYROWHEEL_INTERRUPT_CHILD_ARGS";

/// Runs `cargo xtask <args>` in-process when started by the parent test.
#[test]
fn interrupt_child() {
    let Ok(line) = std::env::var(ENV) else {
        return; // not started by the parent: nothing to do
    };
    let cli =
        xtask::Cli::try_parse_from(std::iter::once("cargo xtask").chain(line.split_whitespace()))
            .unwrap();
    xtask::run(cli.command).unwrap();
}

fn hidden_leftovers(d: &Path) -> Vec<String> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with('.'))
        .collect()
}

#[test]
fn sigint_or_sigterm_mid_write_leaves_no_temporary_and_the_previous_output_intact() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let model = gyrowheel_estimator::synthetic::synthetic_model(3, 10);
    std::fs::write(
        d.join("m.ron"),
        ron::ser::to_string_pretty(&model, Default::default()).unwrap(),
    )
    .unwrap();
    // a previous output, from a small run
    std::fs::write(
        d.join("small.csv"),
        "phi_x,phi_y,omega_s,i_x,i_y\n0.01,0.01,150,1e-4,2e-4\n",
    )
    .unwrap();
    let line = |input: &str| {
        format!(
            "estimate --model {0}/m.ron --input {0}/{input} --output {0}/o.csv",
            d.display()
        )
    };
    let cli = xtask::Cli::try_parse_from(
        std::iter::once("cargo xtask").chain(line("small.csv").split_whitespace()),
    )
    .unwrap();
    xtask::run(cli.command).unwrap();
    let before = std::fs::read(d.join("o.csv")).unwrap();
    let before_side = std::fs::read(d.join("o.csv.meta.json")).unwrap();
    // a large telemetry file (a second or more to estimate and write)
    let mut s = String::from("note,phi_x,phi_y,omega_s,i_x,i_y\n");
    for k in 0..600_000u64 {
        let f = (k % 1000) as f64;
        s.push_str(&format!(
            "row {k},{:?},{:?},{:?},{:?},{:?}\n",
            1e-5 * f,
            -2e-5 * f,
            140.0 + 0.03 * f,
            1e-7 * f,
            -1e-7 * f
        ));
    }
    std::fs::write(d.join("big.csv"), s).unwrap();
    let exe = std::env::current_exe().unwrap();
    for signal in ["INT", "TERM"] {
        let mut child = std::process::Command::new(&exe)
            .args([
                "--exact",
                "interrupt::interrupt_child",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(ENV, line("big.csv"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // wait until the output's temporary exists and has data in it
        let t0 = Instant::now();
        let mut caught = false;
        while t0.elapsed() < Duration::from_secs(120) {
            let mid_write = std::fs::read_dir(d).unwrap().flatten().any(|e| {
                let n = e.file_name().into_string().unwrap();
                n.starts_with(".o.csv.tmp-") && e.metadata().map(|m| m.len() > 0).unwrap_or(false)
            });
            if mid_write {
                caught = true;
                break;
            }
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        assert!(
            caught,
            "SIG{signal}: the child finished before it could be interrupted"
        );
        let ok = std::process::Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
        let status = child.wait().unwrap();
        assert!(
            !status.success(),
            "SIG{signal}: the child was not interrupted"
        );
        let left = hidden_leftovers(d);
        assert!(left.is_empty(), "SIG{signal}: left behind: {left:?}");
        assert!(
            std::fs::read(d.join("o.csv")).unwrap() == before,
            "SIG{signal}: output changed"
        );
        assert!(
            std::fs::read(d.join("o.csv.meta.json")).unwrap() == before_side,
            "SIG{signal}: sidecar changed"
        );
    }
}
