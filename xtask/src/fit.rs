//! `cargo xtask fit --raw R --output O [--target T] [--share S]`: the least-squares
//! fit of Eq. (20) to a raw rate-table file (simulated or measured in a lab, same
//! format: columns by name, extra columns allowed); writes campaign.csv and its
//! provenance sidecar, and beside it `<stem>.fit.json` (with its sidecar): the fit's
//! diagnostics (gyrowheel_ratetable::diagnostics, docs/lab.md) and the warnings
//! printed. A malformed file gets an error naming the file and the line, and nothing
//! is written.
use anyhow::{Context, Result};
use gyrowheel_io::Provenance;
use gyrowheel_ratetable::raw::read_raw_with_procedure;
use gyrowheel_ratetable::systematic::{fit_corrected, TableSpec};
use gyrowheel_ratetable::{campaign_table, FitDiagnostics, RawRow};
use std::path::{Path, PathBuf};

/// Arguments of `cargo xtask fit`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Raw rate-table measurements (CSV): axis, phi_x, phi_y, omega_s, table_rate, i_x, i_y.
    #[arg(long)]
    pub raw: PathBuf,
    /// Output campaign table (CSV).
    #[arg(long)]
    pub output: PathBuf,
    /// Target accuracy of the calibrated rate, rad/s (the warnings' reference).
    #[arg(long, default_value_t = 1e-6)]
    pub target: f64,
    /// Share of the target that the noise (or a structure in the residuals) may cost
    /// before a warning; also the budget of the table specification printed (the
    /// scale error and the axis tilt half of it each).
    #[arg(long, default_value_t = 0.25)]
    pub share: f64,
    /// Write the plain fit of Eq. (20): do not correct the mount yaw (corrected when
    /// the zero-tilt cross slopes show more than 1e-5 rad), the axis tilt (when the
    /// raw file has turned tests, column `turn`) or the table-rate scale error (when
    /// it has measured rates, column `measured_rate`); they are still estimated and
    /// reported.
    #[arg(long)]
    pub no_correct: bool,
}

/// What `fit` found and corrected of the systematic errors (docs/lab.md,
/// "Systematic errors").
#[derive(Debug, Clone, serde::Serialize)]
pub struct Systematic {
    /// The table-rate scale error from the measured rates (None without them).
    pub scale: Option<gyrowheel_ratetable::systematic::ScaleEstimate>,
    pub scale_corrected: bool,
    /// The axis tilt toward the spin axis from the turned tests (None without them).
    pub tilt: Option<gyrowheel_ratetable::systematic::TiltEstimate>,
    pub tilt_corrected: bool,
    /// The mount yaw γ = atan(diagnostics.yaw), rad (NaN without a zero tilt).
    pub yaw: f64,
    pub yaw_corrected: bool,
    /// The table specification for share × target.
    pub table_specification: gyrowheel_ratetable::systematic::TableSpec,
}

/// The printed lines of the systematic errors.
pub fn systematic_summary(s: &Systematic, target: f64, share: f64) -> String {
    let mut o = String::new();
    match &s.scale {
        Some(e) => {
            o += &format!(
                "fit: table-rate scale error from {} measured rates: {:.3e} (se {:.1e}){}\n",
                e.tests,
                e.scale,
                e.se,
                if s.scale_corrected {
                    "; corrected (each table rate / (1 + s))"
                } else {
                    "; not corrected (--no-correct)"
                }
            )
        }
        None => o += "fit: table-rate scale error: not revealed by this campaign (no `measured_rate` column); it is absorbed into k and delta\n",
    }
    match &s.tilt {
        Some(t) => {
            o += &format!(
                "fit: table axis tilt toward the spin axis from the turned tests: pitch (x_c tests) {:.3e} rad (se {:.1e}, {} condition(s)), roll (y_c tests) {:.3e} rad (se {:.1e}, {} condition(s)){}\n",
                t.pitch,
                t.pitch_se,
                t.pitch_pairs,
                t.roll,
                t.roll_se,
                t.roll_pairs,
                if s.tilt_corrected {
                    "; corrected (each table rate x (1 +/- phi eps))"
                } else {
                    "; not corrected (--no-correct)"
                }
            )
        }
        None => o += "fit: table axis tilt toward the spin axis: not revealed by this campaign (no turned tests, column `turn`); it is absorbed into k\n",
    }
    if s.yaw.is_finite() {
        o += &format!(
            "fit: mount yaw {:.3e} rad: {}\n",
            s.yaw,
            if s.yaw_corrected {
                "corrected (both mounts' slopes rotated back)"
            } else if s.yaw.abs() > gyrowheel_ratetable::systematic::YAW_THRESHOLD {
                "not corrected (--no-correct)"
            } else {
                "below 1e-5 rad, not corrected"
            }
        );
    }
    let spec = &s.table_specification;
    o += &format!(
        "fit: table specification for {:.0} % of the target {:.1e} rad/s: {}{}\n",
        100.0 * share,
        target,
        spec.describe(),
        match (s.scale.is_some(), s.tilt.is_some()) {
            (true, true) => "; both measured here",
            (true, false) => "; the scale measured here, the tilt not",
            (false, true) => "; the tilt measured here, the scale not",
            (false, false) => "; neither can be seen in this campaign",
        }
    );
    o
}

/// The diagnostics file written beside `output`: `<stem>.fit.json`.
pub fn diagnostics_path(output: &Path) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "campaign".into());
    output.with_file_name(format!("{stem}.fit.json"))
}

/// The warnings of a campaign's diagnostics against a target accuracy (rad/s) and the
/// share of it the noise or a structure may cost. The noise's cost is 3 × the largest
/// per-condition 1σ rate error through Eq. (28) (a near-worst value over a grid of
/// conditions, before the networks smooth across them).
pub fn warnings(d: &FitDiagnostics, rows: &[RawRow], target: f64, share: f64) -> Vec<String> {
    let budget = share * target;
    let mut w = Vec::new();
    if 3.0 * d.rate_sd_max > budget {
        w.push(format!(
            "the current noise inferred from the residuals ({:.2e} A per test mean) costs up to {:.2e} rad/s (3 x {:.2e}, 1 sigma at the worst condition, through Eq. (28)) per condition: more than {:.0} % of the target {:.1e} rad/s; average longer per test (the noise falls as 1/sqrt(dwell)) or use more table rates",
            d.sigma_current,
            3.0 * d.rate_sd_max,
            d.rate_sd_max,
            100.0 * share,
            target
        ));
    }
    if d.nonlinearity_f > d.nonlinearity_threshold && d.nonlinearity_rms > budget {
        w.push(format!(
            "the residuals are not noise: a quadratic in the current explains them (F = {:.3e} > {:.2}), RMS {:.2e} rad/s, more than {:.0} % of the target; check the table rates' range and the rate scale",
            d.nonlinearity_f, d.nonlinearity_threshold, d.nonlinearity_rms, 100.0 * share
        ));
    }
    let big: Vec<_> = d
        .outliers
        .iter()
        .filter(|o| o.residual.abs() > 0.1 * target)
        .collect();
    if !big.is_empty() {
        let list: Vec<String> = big
            .iter()
            .take(5)
            .map(|o| {
                let r = &rows[o.row];
                format!(
                    "test {} ({} axis, phi_x {}, phi_y {}, omega_s {}, rate {}: residual {:.2e} rad/s, {:.0} sigma)",
                    o.row + 1,
                    r.axis.name(),
                    r.phi_x,
                    r.phi_y,
                    r.omega_s,
                    r.table_rate,
                    o.residual,
                    o.z
                )
            })
            .collect();
        w.push(format!(
            "{} test(s) far outside the noise (|z| > 5): {}; repeat them",
            big.len(),
            list.join("; ")
        ));
    }
    if d.drift_t.abs() > 5.0 {
        w.push(format!(
            "the residuals drift across the test order: {:.2e} A per test (t = {:.1}, {} condition-axes): the current offsets are not stable over a condition",
            d.drift_per_test, d.drift_t, d.drift_groups
        ));
    }
    // The mount's yaw: significant when the zero-tilt cross slopes agree.
    if d.yaw_conditions > 0 && d.yaw.abs() > 1e-5 {
        w.push(format!(
            "the zero-tilt cross slopes show a mount yaw of {:.2e} rad (sd {:.1e} over {} condition(s)): the unit is turned about its spin axis on the table",
            d.yaw, d.yaw_sd, d.yaw_conditions
        ));
    }
    w
}

/// The printed summary of the diagnostics.
pub fn summary(d: &FitDiagnostics) -> String {
    let mut s = format!(
        "fit: current noise inferred {:.2e} A per test mean ({} degrees of freedom); 1 sigma rate error through Eq. (28) per condition: max {:.2e}, RMS {:.2e} rad/s\n",
        d.sigma_current, d.dof, d.rate_sd_max, d.rate_sd_rms
    );
    s += &format!(
        "fit: residual structure: quadratic part RMS {:.2e} rad/s (F = {:.3e}, noise would give < {:.2}); {} test(s) beyond 5 sigma of the noise (largest residual {:.2e} rad/s); ",
        d.nonlinearity_rms,
        d.nonlinearity_f,
        d.nonlinearity_threshold,
        d.n_outliers,
        d.outliers.first().map_or(0.0, |o| o.residual.abs())
    );
    if d.drift_groups > 0 {
        s += &format!(
            "drift {:.2e} A per test (t = {:.1})\n",
            d.drift_per_test, d.drift_t
        );
    } else {
        s += "drift not testable (every condition's rates run in monotonic order: a linear drift is absorbed into k)\n";
    }
    if d.yaw_conditions > 0 {
        s += &format!(
            "fit: mount yaw from the zero-tilt cross slopes {:.2e} rad (sd {:.1e}, {} condition(s))\n",
            d.yaw, d.yaw_sd, d.yaw_conditions
        );
    }
    s
}

pub fn run(args: Args) -> Result<()> {
    for (name, v) in [("--target", args.target), ("--share", args.share)] {
        if !(v.is_finite() && v > 0.0) {
            anyhow::bail!("{name} {v}: must be a positive finite number");
        }
    }
    let diag_path = diagnostics_path(&args.output);
    gyrowheel_io::check_distinct(
        &[("--raw", &args.raw)],
        &[("--output", &args.output), ("--output", &diag_path)],
    )?;
    let (data, procedure) = read_raw_with_procedure(&args.raw)?;
    // the systematic errors the data reveal, estimated and corrected (docs/lab.md,
    // "Systematic errors"); a plain campaign's fits are exactly Eq. (20)'s
    let c = fit_corrected(&data, &procedure, !args.no_correct)?;
    let (fits, diag) = (&c.fits, &c.diagnostics);
    let (scale_corrected, tilt_corrected, yaw_corrected, yaw) =
        (c.scale_corrected, c.tilt_corrected, c.yaw_corrected, c.yaw);
    let (omega_max, _) = gyrowheel_ratetable::systematic::extent(&c.rows);
    let systematic = Systematic {
        scale: c.scale,
        scale_corrected,
        tilt: c.tilt,
        tilt_corrected,
        yaw,
        yaw_corrected,
        table_specification: TableSpec::for_budget(
            args.share * args.target,
            omega_max,
            gyrowheel_ratetable::systematic::phi_max(fits),
        ),
    };
    let table = campaign_table(fits);
    let mut warns = warnings(diag, &c.rows, args.target, args.share);
    if yaw_corrected {
        if let Some(w) = warns.iter_mut().find(|w| w.contains("mount yaw")) {
            w.push_str(&format!(
                "; corrected in {} (--no-correct keeps it)",
                args.output.display()
            ));
        }
    }
    // the diagnostics name the campaign table they belong to (its content hash), so
    // that a pair from two runs can be told apart
    let campaign_hash = gyrowheel_io::ContentHash::of(table.to_text().as_bytes());
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "campaign_hash": campaign_hash,
        "target": args.target,
        "share": args.share,
        "warnings": warns,
        "diagnostics": diag,
        "systematic": systematic,
    }))
    .context("diagnostics serialize")?;
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the output directory", dir.display()))?;
    }
    let mut config = serde_json::json!({
        "method": "least squares of Eq. (20) per condition (phi_x, phi_y, omega_s), grouped exactly",
        "rows": data.rows.len(),
        "conditions": fits.len(),
    });
    // only a campaign that was corrected says so (a plain one keeps its record of before)
    let mut corrected = serde_json::Map::new();
    if let (Some(e), true) = (&systematic.scale, scale_corrected) {
        corrected.insert("table_rate_scale".into(), serde_json::json!(e.scale));
    }
    if let (Some(t), true) = (&systematic.tilt, tilt_corrected) {
        let (pitch, roll) = t.or_zero();
        corrected.insert(
            "axis_tilt".into(),
            serde_json::json!({ "pitch": pitch, "roll": roll }),
        );
    }
    if yaw_corrected {
        corrected.insert("mount_yaw".into(), serde_json::json!(yaw));
    }
    if !corrected.is_empty() {
        config["corrected"] = serde_json::Value::Object(corrected);
    }
    let provenance = Provenance {
        tool: "cargo xtask fit".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: None,
        inputs: vec![args.raw.display().to_string()],
        config,
    };
    // the two files as one set: concurrent fits to one output serialize on a lock of
    // the pair (each file keeps its own lock inside), so the last leaves both of its
    // files; the table goes first, the diagnostics (naming its hash) second
    let _pair = gyrowheel_io::outputs::OutputLock::acquire(&diag_path.with_extension("pair"))?;
    table.write_set(&args.output, &provenance)?;
    gyrowheel_io::write_set(&diag_path, json.as_bytes(), &provenance)?;
    eprintln!(
        "fit: {} conditions from {} tests -> {} (diagnostics: {})",
        fits.len(),
        data.rows.len(),
        args.output.display(),
        diag_path.display()
    );
    eprint!("{}", summary(diag));
    eprint!(
        "{}",
        systematic_summary(&systematic, args.target, args.share)
    );
    for w in &warns {
        eprintln!("fit: WARNING: {w}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh directory under the system temporary directory (no tempfile in xtask).
    struct Tmp(PathBuf);
    impl Tmp {
        fn new() -> Tmp {
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "xtask-fit-test-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p).unwrap();
            Tmp(p)
        }
        fn path(&self) -> &std::path::Path {
            &self.0
        }
    }
    impl Drop for Tmp {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn write(dir: &std::path::Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const GOOD: &str = "axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y,lab_note\n\
        x,0.01,0,150,-0.05,0.1,1.0,a\nx,0.01,0,150,0.05,0.1,-1.0,b\n\
        y,0.01,0,150,-0.05,-1.0,0.2,c\ny,0.01,0,150,0.05,1.0,0.2,d\n";

    #[test]
    fn fit_writes_campaign_and_sidecar() {
        let d = Tmp::new();
        let raw = write(d.path(), "raw.csv", GOOD);
        let out = d.path().join("sub/campaign.csv");
        run(Args {
            raw,
            output: out.clone(),
            target: 1e-6,
            share: 0.25,
            no_correct: false,
        })
        .unwrap();
        assert!(d.path().join("sub/campaign.fit.json").exists());
        let t = gyrowheel_io::Table::read(&out).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(t.f64_column("k_ty").unwrap()[0], 0.05);
        assert!(Provenance::sidecar_path(&out).exists());
    }

    #[test]
    fn malformed_raw_files_write_nothing() {
        let cases = [
            ("missing column", GOOD.replace(",i_y,", ",current,")),
            ("nan", GOOD.replace("0.1,1.0,a", "NaN,1.0,a")),
            ("inf", GOOD.replace("-1.0,0.2,c", "-inf,0.2,c")),
            (
                "axis",
                GOOD.replace("y,0.01,0,150,0.05", "z,0.01,0,150,0.05"),
            ),
            (
                "one rate",
                GOOD.replace("y,0.01,0,150,-0.05", "y,0.01,0,150,0.05"),
            ),
            ("one axis", GOOD.replace("y,0.01", "x,0.01")),
            ("empty", String::new()),
        ];
        for (what, text) in cases {
            let d = Tmp::new();
            let raw = write(d.path(), "raw.csv", &text);
            let out = d.path().join("out/campaign.csv");
            let e = run(Args {
                raw,
                output: out.clone(),
                target: 1e-6,
                share: 0.25,
                no_correct: false,
            })
            .unwrap_err()
            .to_string();
            assert!(e.contains("raw.csv"), "{what}: {e}");
            assert!(
                !d.path().join("out").exists(),
                "{what}: output directory created"
            );
        }
    }
}
