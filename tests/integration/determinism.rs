//! A seed fixes every output bit for bit, whatever the number of threads.
//! The reduced pipeline runs in a rayon pool of 1 thread and in one of 2 threads; the
//! campaign, the model file, the evaluation and the report must be byte-identical.
use std::path::Path;

fn run_in_pool(threads: usize, dir: &Path) -> std::path::PathBuf {
    let cfg = crate::pipeline::reduced_config(dir);
    let out = dir.join(format!("results-{threads}"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        xtask::pipeline::execute(&xtask::pipeline::Args {
            full: false,
            config: Some(cfg),
            out: Some(out.clone()),
            no_ablation: true,
            quiet: true,
        })
        .expect("the reduced pipeline runs")
    });
    out
}

#[test]
fn pipeline_outputs_are_bit_identical_with_1_and_2_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let a = run_in_pool(1, tmp.path());
    let b = run_in_pool(2, tmp.path());
    for f in [
        "rate_table_raw.csv",
        "campaign.csv",
        "model.ron",
        "eval.json",
        "errors_single.csv",
        "errors_both.csv",
        "sweeps.csv",
        "table2.csv",
    ] {
        // The files name their inputs by path, and the two runs write to different
        // directories: compare with the directory names made equal.
        let read = |d: &Path| {
            std::fs::read_to_string(d.join(f))
                .unwrap()
                .replace(&d.display().to_string(), "OUT")
        };
        let (x, y) = (read(&a), read(&b));
        if x != y {
            let line = x
                .lines()
                .zip(y.lines())
                .position(|(p, q)| p != q)
                .unwrap_or(0);
            panic!(
                "{f} differs between 1 and 2 threads at line {}: {:?} vs {:?}",
                line + 1,
                x.lines().nth(line),
                y.lines().nth(line)
            );
        }
    }
    // and every output records what made it
    for f in ["campaign.csv", "model.ron", "eval.json"] {
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(gyrowheel_io::Provenance::sidecar_path(&a.join(f))).unwrap(),
        )
        .unwrap();
        assert_eq!(meta["version"], env!("CARGO_PKG_VERSION"), "{f}");
        assert!(
            meta.get("config").is_some(),
            "{f} sidecar has no configuration"
        );
    }
}
