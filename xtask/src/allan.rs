//! `cargo xtask allan`: the overlapping Allan deviation of rate time series
//! (gyrowheel-studies' [`allan`](gyrowheel_studies::allan); docs/allan.md).
//!
//! * `--input FILE`: any CSV with a time column (`--time`, default `time`, s) and one
//!   or more rate columns (`--rate NAME`, repeatable; default every other column),
//!   rad/s. The sampling must be uniform within `--tolerance` (relative to τ0); the
//!   command says how uniform it found it.
//! * `--closed-loop`: instead, a long static closed-loop run of the GyroWheel under
//!   the sensor preset (`--config`, default `assets/allan.ron`): the table at rest,
//!   the rate estimated every spin period by Eq. (18) with the unit's exact
//!   coefficients at the condition, written to `closed_loop.csv` and analysed; the
//!   angle random walk is set against the one the current-noise floor predicts.
//!
//! Writes, in `--out` (default `results-allan`): `allan.csv` (column, m, τ, σ, lower,
//! upper, EDF, noise type, tail flag), `allan_terms.json` (Q, N, B, K, R with their
//! intervals and bounds, in SI and datasheet units, and N from the PSD), `allan_psd.csv`
//! (the rate's Welch PSD), and `allan.png` (log-log), each with a `.meta.json`
//! provenance sidecar, as one folder
//! with its manifest (built beside `--out` and put in place whole). Bad input gets an
//! error naming the file, the line and the column, and nothing is written.
use anyhow::{anyhow, ensure, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_io::{fmt_f64, write_set, Cell, IoError, Provenance, Table, TableWriter};
use gyrowheel_studies::allan::{AllanSettings, ClusterTimes, NoiseModel, Reading, Term};
use gyrowheel_studies::allan_run::{analyse, AllanRun, ClosedLoopRun, ColumnTerms, Inputs};
use gyrowheel_studies::kit::study::Study as _;
use std::path::{Path, PathBuf};

/// Arguments of `cargo xtask allan`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Rate time series (CSV): a time column and rate columns (rad/s).
    #[arg(
        long,
        required_unless_present = "closed_loop",
        conflicts_with = "closed_loop"
    )]
    pub input: Option<PathBuf>,
    /// Name of the time column (s).
    #[arg(long, default_value = "time")]
    pub time: String,
    /// A rate column to analyse (repeatable); default: every column but the time.
    #[arg(long = "rate")]
    pub rates: Vec<String>,
    /// Cluster times: `octave`, `decade:K` (K per decade) or a comma-separated list of
    /// seconds.
    #[arg(long, default_value = "octave")]
    pub clusters: String,
    /// Two-sided confidence level of the intervals.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
    /// Largest allowed |Δt − τ0| / τ0 between consecutive time stamps.
    #[arg(long, default_value_t = 1e-3)]
    pub tolerance: f64,
    /// Simulate a long static closed-loop run instead of reading a file.
    #[arg(long)]
    pub closed_loop: bool,
    /// Settings of the closed-loop run.
    #[arg(long, default_value = "assets/allan.ron")]
    pub config: PathBuf,
    /// Override the closed-loop run's duration, s.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Override the closed-loop run's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory.
    #[arg(long, default_value = "results-allan")]
    pub out: PathBuf,
}

/// Parses `--clusters`.
pub fn parse_clusters(s: &str) -> Result<ClusterTimes> {
    let s = s.trim();
    if s == "octave" {
        return Ok(ClusterTimes::Octave);
    }
    if let Some(k) = s.strip_prefix("decade:") {
        let k: usize = k
            .parse()
            .map_err(|_| anyhow!("--clusters {s}: `decade:K` needs a whole K ≥ 1"))?;
        ensure!(k >= 1, "--clusters {s}: `decade:K` needs K ≥ 1");
        return Ok(ClusterTimes::PerDecade(k));
    }
    let v = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<std::result::Result<Vec<f64>, _>>()
        .map_err(|_| {
            anyhow!("--clusters {s}: expected `octave`, `decade:K` or seconds like `0.1,1,10`")
        })?;
    Ok(ClusterTimes::Seconds(v))
}

/// A uniformly sampled series read from a CSV file.
#[derive(Debug, Clone)]
pub struct Series {
    /// τ0 = (t_last − t_first)/(n − 1), s.
    pub tau0: f64,
    /// Largest |Δt − τ0| / τ0 found.
    pub jitter: f64,
    /// (column name, rates).
    pub columns: Vec<(String, Vec<f64>)>,
}

/// Reads `path`: the time column must increase with uniform steps within `tolerance`.
pub fn read_series(path: &Path, time: &str, rates: &[String], tolerance: f64) -> Result<Series> {
    ensure!(
        tolerance.is_finite() && tolerance >= 0.0,
        "--tolerance {tolerance}: must be a non-negative number"
    );
    let table = Table::read(path)?;
    table.require_rows()?;
    let t = table.f64_column(time)?;
    ensure!(
        t.len() >= 3,
        "{}: {} data rows; the Allan deviation needs at least 3",
        path.display(),
        t.len()
    );
    let names: Vec<String> = if rates.is_empty() {
        table
            .headers
            .iter()
            .filter(|h| h.as_str() != time)
            .cloned()
            .collect()
    } else {
        rates.to_vec()
    };
    ensure!(
        !names.is_empty(),
        "{}: no rate column (the header has only `{time}`)",
        path.display()
    );
    let n = t.len();
    let tau0 = (t[n - 1] - t[0]) / (n - 1) as f64;
    for k in 1..n {
        if t[k] <= t[k - 1] {
            return Err(IoError::bad_value(
                &table,
                k,
                time,
                format!(
                    "time does not increase (previous row {})",
                    fmt_f64(t[k - 1])
                ),
            )
            .into());
        }
    }
    // The typical step, the median (a gap or a burst does not move it): a step away
    // from it is reported at its own row, with its size. (τ0 itself stays the mean
    // step, checked below.)
    let mut steps: Vec<f64> = (1..n).map(|k| t[k] - t[k - 1]).collect();
    steps.sort_by(f64::total_cmp);
    let typical = steps[(steps.len() - 1) / 2];
    // six significant digits (a step of `0.1 s`, not `0.09999999999999964 s`)
    let sig = |v: f64| fmt_f64(format!("{v:.5e}").parse().unwrap_or(v));
    for k in 1..n {
        let step = t[k] - t[k - 1];
        if (step - typical).abs() / typical > tolerance {
            let ratio = step / typical;
            let what = if step > typical {
                let missing = (ratio.round() - 1.0).max(1.0);
                format!(
                    "a gap in the time stamps at t = {} s: {} s since the previous row (t = {} s), {} times the typical step {} s (about {missing:.0} sample(s) missing)",
                    fmt_f64(t[k]),
                    sig(step),
                    fmt_f64(t[k - 1]),
                    sig(ratio),
                    sig(typical)
                )
            } else {
                format!(
                    "a short step at t = {} s: {} s since the previous row, {} times the typical step {} s",
                    fmt_f64(t[k]),
                    sig(step),
                    sig(ratio),
                    sig(typical)
                )
            };
            return Err(IoError::bad_value(
                &table,
                k,
                time,
                format!("not uniformly sampled: {what} (tolerance {tolerance:e}; see --tolerance)"),
            )
            .into());
        }
    }
    let mut jitter = 0.0f64;
    for k in 1..n {
        let d = ((t[k] - t[k - 1]) - tau0).abs() / tau0;
        if d > tolerance {
            return Err(IoError::bad_value(
                &table,
                k,
                time,
                format!(
                    "not uniformly sampled: step {} s against τ0 = {} s ({:.2e} relative, tolerance {tolerance:e}; see --tolerance)",
                    fmt_f64(t[k] - t[k - 1]),
                    fmt_f64(tau0),
                    d
                ),
            )
            .into());
        }
        jitter = jitter.max(d);
    }
    let mut columns = Vec::with_capacity(names.len());
    for c in names {
        ensure!(
            c != time,
            "{}: `--rate {c}` is the time column",
            path.display()
        );
        let v = table.f64_column(&c)?;
        columns.push((c, v));
    }
    Ok(Series {
        tau0,
        jitter,
        columns,
    })
}

/// Reads the closed-loop run's settings file: the unit file it names (resolved relative
/// to it, checked to be readable) and the run's settings, unchecked (`run` checks them
/// once, with the command line's overrides).
pub fn load_closed_loop(path: &Path) -> Result<(PathBuf, ClosedLoopRun)> {
    let f: crate::settings_file::SettingsFile<crate::settings_file::UnitFile, ClosedLoopRun> =
        crate::settings_file::read_ron(path, "Allan closed-loop settings")?;
    let unit = crate::settings_file::named_file(path, "unit", &f.files.unit)?;
    Ok((unit, f.settings))
}

pub fn run(args: Args) -> Result<()> {
    ensure!(
        args.confidence > 0.0 && args.confidence < 1.0,
        "--confidence {}: must lie strictly between 0 and 1",
        args.confidence
    );
    let settings = AllanSettings {
        clusters: parse_clusters(&args.clusters)?,
        confidence: args.confidence,
        noise: NoiseModel::Auto,
    };
    let mut closed = None;
    let staging;
    let (series, tau0, inputs, source, seed) = if args.closed_loop {
        let (unit_path, mut run) = load_closed_loop(&args.config)?;
        if let Some(s) = args.seconds {
            run.seconds = s;
        }
        if let Some(s) = args.seed {
            run.seed = s;
        }
        let run = run
            .check()
            .map_err(|e| anyhow!("{}: {e}", args.config.display()))?;
        let unit = Unit::load(&unit_path)?;
        staging = Some(crate::settings_file::output_folder(
            &args.out,
            "cargo xtask allan",
            &[
                ("--config".into(), args.config.clone()),
                ("unit".into(), unit_path.clone()),
            ],
        )?);
        let t0 = std::time::Instant::now();
        let r = AllanRun::run(&run, &Inputs { unit: &unit }, &gyrowheel_studies::Silent)?;
        let (res, wx, wy) = (r.result, r.omega_x, r.omega_y);
        eprintln!(
            "allan: closed loop, {} spin periods ({:.1} s simulated) in {:.1} s",
            res.periods,
            res.periods as f64 * res.tau0,
            t0.elapsed().as_secs_f64()
        );
        let tau0 = res.tau0;
        let seed = run.seed;
        closed = Some(res);
        (
            vec![("omega_x".to_string(), wx), ("omega_y".to_string(), wy)],
            tau0,
            vec![args.config.display().to_string()],
            format!("closed loop ({})", args.config.display()),
            Some(seed),
        )
    } else {
        let input = args.input.as_ref().expect("clap requires --input");
        let s = read_series(input, &args.time, &args.rates, args.tolerance)?;
        staging = Some(crate::settings_file::output_folder(
            &args.out,
            "cargo xtask allan",
            &[("--input".into(), input.clone())],
        )?);
        eprintln!(
            "allan: {}: {} samples, τ0 = {} s, uniform to {:.1e} (tolerance {:.1e})",
            input.display(),
            s.columns[0].1.len(),
            fmt_f64(s.tau0),
            s.jitter,
            args.tolerance
        );
        (
            s.columns,
            s.tau0,
            vec![input.display().to_string()],
            input.display().to_string(),
            None,
        )
    };
    let an = analyse(&series, tau0, &settings, &source)?;
    // Everything is computed; now write into the staging folder, put in place whole.
    let staging = staging.expect("the output folder is claimed on both paths");
    let dir = staging.path().to_path_buf();
    let config = serde_json::json!({
        "estimator": "overlapping Allan deviation (IEEE 952/1554; NIST SP 1065)",
        "clusters": args.clusters,
        "confidence": args.confidence,
        "edf": "Howe/Allan/Barnes 1981 (NIST SP 1065 Table 5), noise type from a fit over four octaves, the smallest rate-noise EDF past T/10",
        "terms": "joint EDF-weighted non-negative least squares of 3Q²/τ² + N²/τ + (2 ln 2/π)B² + K²τ/3 + R²τ²/2",
        "psd": "Welch, Hann window, 50 % overlap, one-sided; N² = S₁/2",
        "tau0": tau0,
        "closed_loop": closed.as_ref().map(|c| serde_json::to_value(&c.settings).unwrap_or_default()),
    });
    let prov = Provenance {
        tool: "cargo xtask allan".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed,
        inputs: inputs.clone(),
        config: config.clone(),
    };
    if args.closed_loop {
        let p = dir.join("closed_loop.csv");
        let mut w = TableWriter::new(&["time", "omega_x", "omega_y"]);
        for k in 0..series[0].1.len() {
            w.push(&[
                Cell::F(k as f64 * tau0),
                Cell::F(series[0].1[k]),
                Cell::F(series[1].1[k]),
            ]);
        }
        w.write_set(&p, &prov)?;
    }
    let csv = dir.join("allan.csv");
    gyrowheel_report::allan::csv_of(&an).write_set(&csv, &prov)?;
    let psd_path = dir.join("allan_psd.csv");
    let mut w = TableWriter::new(&["column", "frequency", "psd_one_sided", "psd_two_sided"]);
    for ((name, _, _), p) in an.curves.iter().zip(&an.psd) {
        for (&f, &v) in p.frequency.iter().zip(&p.one_sided) {
            w.push(&[Cell::S(name), Cell::F(f), Cell::F(v), Cell::F(0.5 * v)]);
        }
    }
    w.write_set(&psd_path, &prov)?;
    let json = dir.join("allan_terms.json");
    let terms: Vec<&ColumnTerms> = an.curves.iter().map(|c| &c.2).collect();
    let doc = serde_json::json!({
        "format": "gyrowheel-allan/2",
        "tau0": an.tau0,
        "samples": an.curves.first().map(|c| c.1.samples),
        "confidence": args.confidence,
        "terms": terms,
        "closed_loop": closed,
    });
    write_set(&json, serde_json::to_string_pretty(&doc)?.as_bytes(), &prov)?;
    let png = dir.join("allan.png");
    gyrowheel_report::allan::plot(
        &png,
        &format!("Overlapping Allan deviation: {source}"),
        &an.curves,
    )?;
    gyrowheel_io::seal(&png, &prov)?;
    staging.commit()?;
    for c in &an.curves {
        let t = &c.2;
        let show = |name: &str, x: &Term, d: &gyrowheel_studies::allan_run::Datasheet, si: &str| {
            if x.reading == Reading::Estimate {
                format!(
                    "{name} = {:.3e} {si} [{:.3e}, {:.3e}] = {:.3e} {}",
                    x.value, x.lower, x.upper, d.value, d.unit
                )
            } else {
                format!("{name} ≤ {:.3e} {si} = {:.3e} {}", x.bound, d.bound, d.unit)
            }
        };
        eprintln!(
            "allan: {}: {}; {}; {}; {}; {}",
            t.column,
            show("Q", &t.quantization, &t.quantization_datasheet, "rad"),
            show("N", &t.arw, &t.arw_datasheet, "rad/√s"),
            show(
                "B",
                &t.bias_instability,
                &t.bias_instability_datasheet,
                "rad/s"
            ),
            show("K", &t.rrw, &t.rrw_datasheet, "rad/s/√s"),
            show("R", &t.rate_ramp, &t.rate_ramp_datasheet, "rad/s²"),
        );
        if let Some(n) = t.arw_psd {
            eprintln!(
                "allan: {}: N from the PSD (√(S₁/2)) = {n:.3e} rad/√s",
                t.column
            );
        }
        let tail = c.1.points.iter().filter(|p| p.tail).count();
        if tail > 0 {
            eprintln!(
                "allan: {}: {tail} point(s) past T/10 (flagged `tail`, conservative EDF)",
                t.column
            );
        }
    }
    if let Some(c) = &closed {
        for (name, floor) in [("omega_x", c.arw_floor_x), ("omega_y", c.arw_floor_y)] {
            if let Some(t) = an.curves.iter().find(|k| k.0 == name) {
                eprintln!(
                    "allan: {name}: N / N_floor = {:.3} [{:.3}, {:.3}] (N_floor = k σ_eff √h = {:.3e} rad/√s)",
                    t.2.arw.value / floor,
                    t.2.arw.lower / floor,
                    t.2.arw.upper / floor,
                    floor
                );
            }
        }
    }
    eprintln!("allan: wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha12Rng;
    use rand_distr::{Distribution, StandardNormal};
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh directory under the system temporary directory.
    struct Tmp(PathBuf);
    impl Tmp {
        fn new() -> Tmp {
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "xtask-allan-test-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p).unwrap();
            Tmp(p)
        }
    }
    impl Drop for Tmp {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn args(input: &Path, out: &Path) -> Args {
        Args {
            input: Some(input.to_path_buf()),
            time: "t".into(),
            rates: vec![],
            clusters: "octave".into(),
            confidence: 0.95,
            tolerance: 1e-3,
            closed_loop: false,
            config: PathBuf::from("assets/allan.ron"),
            seconds: None,
            seed: None,
            out: out.to_path_buf(),
        }
    }

    #[test]
    fn recovers_known_arw_and_rrw_from_a_csv() {
        // White rate noise N = 1e-4 rad/√s plus a rate random walk K with the
        // crossover √3 N/K at 30 s, τ0 = 0.1 s, 2^17 samples; a bias of 0.01 rad/s and
        // time stamps printed to 1e-9 s.
        let dir = Tmp::new();
        let (tau0, n_arw) = (0.1f64, 1e-4f64);
        let k = 3f64.sqrt() * n_arw / 30.0;
        let mut rng = ChaCha12Rng::seed_from_u64(14);
        let mut walk = 0.0;
        let mut text = String::from("t,gyro_x,note\n");
        for i in 0..(1usize << 17) {
            let a: f64 = StandardNormal.sample(&mut rng);
            let b: f64 = StandardNormal.sample(&mut rng);
            walk += k * tau0.sqrt() * b;
            let w = 0.01 + n_arw / tau0.sqrt() * a + walk;
            text.push_str(&format!("{:.9},{w:e},{}\n", i as f64 * tau0 + 1000.0, 7));
        }
        let input = dir.0.join("series.csv");
        std::fs::write(&input, text).unwrap();
        let out = dir.0.join("out");
        let mut a = args(&input, &out);
        a.rates = vec!["gyro_x".into()];
        run(a).unwrap();
        let doc: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("allan_terms.json")).unwrap()).unwrap();
        let t: ColumnTerms = serde_json::from_value(doc["terms"][0].clone()).unwrap();
        assert_eq!(t.arw.reading, Reading::Estimate);
        assert!(t.arw.lower <= n_arw && n_arw <= t.arw.upper, "{:?}", t.arw);
        assert_eq!(t.rrw.reading, Reading::Estimate);
        assert!(t.rrw.lower <= k && k <= t.rrw.upper, "{:?} vs {k}", t.rrw);
        for f in [
            "allan.csv",
            "allan_terms.json",
            "allan_psd.csv",
            "allan.png",
        ] {
            assert!(out.join(f).is_file(), "{f}");
            assert!(
                Provenance::sidecar_path(&out.join(f)).is_file(),
                "{f} sidecar"
            );
        }
        let csv = Table::read(out.join("allan.csv")).unwrap();
        assert_eq!(csv.str_column("column").unwrap()[0], "gyro_x");
    }

    #[test]
    fn bad_series_name_file_line_and_column_and_write_nothing() {
        let dir = Tmp::new();
        let out = dir.0.join("out");
        let case = |name: &str, text: &str, rates: &[&str]| -> String {
            let p = dir.0.join(name);
            std::fs::write(&p, text).unwrap();
            let mut a = args(&p, &out);
            a.rates = rates.iter().map(|s| s.to_string()).collect();
            let e = format!("{:#}", run(a).unwrap_err());
            assert!(!out.join("allan.csv").exists(), "{name}: output written");
            assert!(e.contains(name), "{name}: {e}");
            e
        };
        let e = case("jitter.csv", "t,w\n0,1\n1,2\n2.5,3\n3,4\n", &[]);
        assert!(
            e.contains("line 4") && e.contains("`t`") && e.contains("uniformly"),
            "{e}"
        );
        let e = case("back.csv", "t,w\n0,1\n1,2\n0.5,3\n", &[]);
        assert!(
            e.contains("line 4") && e.contains("does not increase"),
            "{e}"
        );
        let e = case("nan.csv", "t,w\n0,1\n1,NaN\n2,3\n", &[]);
        assert!(e.contains("line 3") && e.contains("`w`"), "{e}");
        let e = case("missing.csv", "t,w\n0,1\n1,2\n2,3\n", &["gyro"]);
        assert!(e.contains("gyro"), "{e}");
        let e = case("short.csv", "t,w\n0,1\n1,2\n", &[]);
        assert!(e.contains("at least 3"), "{e}");
        let e = case("notime.csv", "time,w\n0,1\n1,2\n2,3\n", &[]);
        assert!(e.contains("`t`"), "{e}");
    }

    #[test]
    fn cluster_option() {
        assert_eq!(parse_clusters("octave").unwrap(), ClusterTimes::Octave);
        assert_eq!(
            parse_clusters("decade:5").unwrap(),
            ClusterTimes::PerDecade(5)
        );
        assert_eq!(
            parse_clusters("0.1, 1,10").unwrap(),
            ClusterTimes::Seconds(vec![0.1, 1.0, 10.0])
        );
        assert!(parse_clusters("decade:x").is_err());
        assert!(parse_clusters("fast").is_err());
    }
}
