//! `cargo xtask calibrate --raw R --output M`: the coupled second-order calibration, from rate-table tests about x_c, y_c and the diagonal `xy`
//! (`rate_table_raw.csv`, simulated or from a lab) to a model file of kind
//! `coupled-second-order`, which `cargo xtask estimate` reads like the paper's.
//!
//! `--extend-unit U` adds the ω_cz and ω̇_c terms by the steady method of the unit file
//! U (the tests about axes with a spin-axis component and the ramp tests, on the ideal
//! loop: simulation only, since `rate_table_raw.csv` does not carry those tests);
//! `--ramp SETTINGS` then calibrates the ω̇_c term from ramp tests in the closed loop
//! (`assets/ramp.ron`, docs/coupled.md).
//!
//! Beside the model it writes `<stem>.calibrate.json` (with its sidecar; the two as
//! one set under one lock): the calibration's diagnostics and accuracy estimate
//! (`gyrowheel_ratetable::coupled_accuracy`: per condition the residual RMS, the current
//! noise inferred, its rate cost through the coupled estimator, the mount's yaw; the
//! estimate's interpolation, noise and yaw parts) and the warnings printed. The
//! estimate and its band are also stored in the model file's settings. `--require E`
//! writes only when the band's high end is at most E rad/s; when its low end is above
//! E (not met) or the band straddles E (undecided: the dwell per test that would
//! decide it is named) nothing is written and the exit is non-zero. The mount's yaw
//! read at the zero-tilt conditions is undone in the tests' rate vectors when above
//! `fit`'s threshold (`--no-correct` keeps it; docs/lab.md §4).
use anyhow::{Context, Result};
use gyrowheel_estimator::model::Requirement;
use gyrowheel_io::{write_set, Provenance};
use gyrowheel_ratetable::coupled::{KappaSearch, SurfaceSettings, YawCorrection};
use gyrowheel_ratetable::coupled_accuracy::{
    calibrate_and_estimate, AccuracySettings, CoupledAccuracy, CoupledDiagnostics,
};
use gyrowheel_ratetable::read_raw;
use std::path::PathBuf;

/// Arguments of `cargo xtask calibrate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Rate-table measurements with axes x, y and xy (≥ 3 rates each per condition).
    #[arg(long)]
    pub raw: PathBuf,
    /// Output model file (RON), kind `coupled-second-order`.
    #[arg(long)]
    pub output: PathBuf,
    /// Total Chebyshev degree in (φx, φy).
    #[arg(long, default_value_t = SurfaceSettings::default().deg_xy)]
    pub deg_xy: usize,
    /// Chebyshev degree in ωs.
    #[arg(long, default_value_t = SurfaceSettings::default().deg_z)]
    pub deg_z: usize,
    /// Do not identify κ̂ and take the coil factor out of the surfaces.
    #[arg(long)]
    pub no_kappa: bool,
    /// Unit file whose ideal loop gives the ω_cz and ω̇_c terms (simulation).
    #[arg(long)]
    pub extend_unit: Option<PathBuf>,
    /// Calibrate the ω̇_c term from closed-loop ramp tests of `--extend-unit`, with these
    /// settings (RON, e.g. assets/ramp.ron).
    #[arg(long)]
    pub ramp: Option<PathBuf>,
    /// Target accuracy, rad/s (the warnings' reference and the table specification).
    #[arg(long, default_value_t = 1e-6)]
    pub target: f64,
    /// Share of the target the noise or the mount's yaw may cost before a warning.
    #[arg(long, default_value_t = 0.25)]
    pub share: f64,
    /// Write the model only when the estimate's band lies within this, rad/s: refused
    /// (nothing written, non-zero exit) when its low end is above it, undecided (the
    /// same, naming the dwell that would decide it) when the band straddles it.
    #[arg(long)]
    pub require: Option<f64>,
    /// Bootstrap draws of the estimate's noise part.
    #[arg(long, default_value_t = AccuracySettings::default().draws)]
    pub draws: usize,
    /// Seed of the estimate's bootstrap and evaluation conditions.
    #[arg(long, default_value_t = AccuracySettings::default().seed)]
    pub seed: u64,
    /// Keep the mount's yaw read from the zero-tilt conditions in the tests' rate
    /// vectors (by default a yaw above fit's threshold, 1e-5 rad, is undone).
    #[arg(long)]
    pub no_correct: bool,
}

/// The diagnostics file written beside `output`: `<stem>.calibrate.json`.
pub fn diagnostics_path(output: &std::path::Path) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "coupled".into());
    output.with_file_name(format!("{stem}.calibrate.json"))
}

/// The warnings of a coupled calibration's diagnostics and estimate against a target
/// (rad/s) and the share of it the noise or the yaw may cost.
pub fn warnings(
    d: &CoupledDiagnostics,
    a: &CoupledAccuracy,
    target: f64,
    share: f64,
) -> Vec<String> {
    let budget = share * target;
    let mut w = Vec::new();
    if a.noise > budget {
        w.push(format!(
            "the current noise inferred from the residuals ({:.2e} A per test mean) costs {:.2e} rad/s at worst through the calibration (bootstrap): more than {:.0} % of the target {:.1e} rad/s; average longer per test (the noise falls as 1/sqrt(dwell)) or use more table rates (cargo xtask plan)",
            d.sigma_current, a.noise, 100.0 * share, target
        ));
    }
    if d.yaw_conditions > 0 && d.yaw_significant && d.yaw_corrected == 0.0 {
        w.push(format!(
            "the zero-tilt conditions show a mount yaw of {:.2e} rad (sd {:.1e} over {} condition(s)), not corrected (--no-correct): the coupled estimator reads it as a rotation of the rate, up to {:.2e} rad/s at the table's largest rate; calibrate without --no-correct or correct the mount",
            d.yaw, d.yaw_sd, d.yaw_conditions, d.yaw_rate_error
        ));
    }
    if a.interpolation > budget {
        w.push(format!(
            "the surfaces do not interpolate the conditions to the target: held-out conditions err up to {:.2e} rad/s beyond their noise (more than {:.0} % of the target); use a denser grid (disc) or lower surface degrees",
            a.interpolation,
            100.0 * share
        ));
    }
    w
}

/// The printed summary of the diagnostics and the estimate.
pub fn summary(
    d: &CoupledDiagnostics,
    a: &CoupledAccuracy,
    kappa: Option<KappaSearch>,
    target: f64,
    tilt_max: f64,
) -> String {
    let mut s = format!(
        "calibrate: current noise inferred {:.2e} A per test mean ({} degrees of freedom); 1 sigma rate error per condition through the coupled estimator: max {:.2e}, RMS {:.2e} rad/s\n",
        d.sigma_current, d.dof, d.rate_sd_max, d.rate_sd_rms
    );
    if d.yaw_conditions > 0 && d.yaw_corrected != 0.0 {
        s += &format!(
            "calibrate: mount yaw from the zero-tilt conditions {:.2e} rad (standard error {:.1e} from the noise, sd {:.1e}, {} condition(s)): above {:.0e} rad and {:.0} standard errors, corrected in the tests' rate vectors (--no-correct keeps it); {:.2e} rad/s at {} rad/s left\n",
            d.yaw, d.yaw_se, d.yaw_sd, d.yaw_conditions, gyrowheel_ratetable::systematic::YAW_THRESHOLD, gyrowheel_ratetable::coupled::YAW_SIGNIFICANCE, d.yaw_rate_error, d.rate_max
        );
    } else if d.yaw_conditions > 0 {
        s += &format!(
            "calibrate: mount yaw from the zero-tilt conditions {:.2e} rad (standard error {:.1e} from the noise, sd {:.1e}, {} condition(s)): {}; {:.2e} rad/s at {} rad/s, not corrected\n",
            d.yaw,
            d.yaw_se,
            d.yaw_sd,
            d.yaw_conditions,
            if d.yaw_significant {
                "significant"
            } else {
                "not significant (at most 1e-5 rad or 3 standard errors: the noise's)"
            },
            d.yaw_rate_error,
            d.rate_max
        );
    }
    s += &format!(
        "calibrate: accuracy estimate (both rates in +-{} rad/s over the envelope): worst error {:.2e} rad/s = rss of interpolation {:.2e} (twice the held-out conditions' {:.2e} for between them, {} of {} above their noise; the Lebesgue bound {:.2e}), noise {:.2e} (the geometric mean of {} bootstrap draws' worst differences; smallest {:.2e}, largest {:.2e}; kappa sd {:.2} over them) and yaw {:.2e}\ncalibrate: the true worst error lies in {:.2e} .. {:.2e} rad/s (interpolation {:.2e} .. {:.2e}: the surfaces' own error at the grid's conditions to the Lebesgue bound; noise {:.2e} .. {:.2e}: one more draw, 80 % prediction interval of the draws)\n",
        a.rate_max,
        a.estimate,
        a.interpolation,
        a.interpolation_held_out,
        a.interpolation_significant,
        a.interpolation_points,
        (1.0 + a.lebesgue) * a.interpolation_held_out,
        a.noise,
        a.settings.draws,
        a.noise_min,
        a.noise_max,
        a.kappa_sd,
        a.yaw,
        a.band.low,
        a.band.high,
        a.band.interpolation_low,
        a.band.interpolation_high,
        a.band.noise_low,
        a.band.noise_high
    );
    if let Some(k) = kappa.filter(|k| k.at_bracket) {
        s += &format!(
            "calibrate: kappa is not determined by the surfaces' residual: its search ended on its bracket ({:.3} in [{:.3}, {:.3}]); the rate gain's reading {:.3} is kept (the surfaces' own phi^2 terms take up the rest; the bootstrap repeats the search, so what it costs is in the noise part)\n",
            k.searched, k.bracket[0], k.bracket[1], k.gain
        );
    }
    // the same specification `fit` and `train` state: half the target to each error
    let spec = gyrowheel_ratetable::systematic::TableSpec::for_budget(target, a.rate_max, tilt_max);
    s += &format!(
        "calibrate: not visible in the data (absorbed into the coefficients): the table's rate scale error and its axis tilt toward the spin axis; the target {target:.1e} rad/s needs {}\n",
        spec.describe()
    );
    s
}

pub use gyrowheel_ratetable::coupled::calibrate;

pub fn run(args: Args) -> Result<()> {
    let mut inputs: crate::settings_file::Inputs = vec![("--raw".into(), args.raw.clone())];
    inputs.extend(
        args.extend_unit
            .iter()
            .map(|p| ("--extend-unit".into(), p.clone())),
    );
    inputs.extend(args.ramp.iter().map(|p| ("--ramp".into(), p.clone())));
    for (name, v) in [("--target", args.target), ("--share", args.share)]
        .into_iter()
        .chain(args.require.map(|r| ("--require", r)))
    {
        if !(v.is_finite() && v > 0.0) {
            anyhow::bail!("{name} {v}: must be a positive finite number");
        }
    }
    if args.draws == 0 {
        anyhow::bail!("--draws 0: the estimate needs at least one bootstrap draw");
    }
    let diag_path = diagnostics_path(&args.output);
    crate::settings_file::check_files(
        &inputs,
        &[("--output", &args.output), ("--output", &diag_path)],
    )?;
    if args.ramp.is_some() && args.extend_unit.is_none() {
        anyhow::bail!("--ramp needs --extend-unit: the unit whose closed loop runs the ramp tests");
    }
    let ramp_settings = match &args.ramp {
        None => None,
        Some(p) => {
            let s: gyrowheel_ratetable::ramp::RampSettings =
                crate::settings_file::read_ron(p, "ramp settings")?;
            s.check()
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            Some(s)
        }
    };
    let unit = match &args.extend_unit {
        Some(p) => Some(gyrowheel_dynamics::Unit::load(p)?),
        None => None,
    };
    let raw = read_raw(&args.raw)?;
    let settings = SurfaceSettings {
        deg_xy: args.deg_xy,
        deg_z: args.deg_z,
        kappa_scaling: !args.no_kappa,
    };
    let acc_settings = AccuracySettings {
        draws: args.draws,
        seed: args.seed,
        ..AccuracySettings::default()
    };
    let out = calibrate_and_estimate(
        &raw,
        &settings,
        &args.raw.display().to_string(),
        if args.no_correct {
            YawCorrection::Off
        } else {
            YawCorrection::Auto
        },
        &acc_settings,
    )?;
    let kappa_search = out.calibration.kappa_search;
    let (mut model, fits, diag, acc) = (
        out.calibration.model,
        out.calibration.fits,
        out.diagnostics,
        out.accuracy,
    );
    let warns = warnings(&diag, &acc, args.target, args.share);
    eprint!(
        "{}",
        summary(&diag, &acc, kappa_search, args.target, model.tilt_max)
    );
    for w in &warns {
        eprintln!("calibrate: WARNING: {w}");
    }
    gyrowheel_ratetable::coupled_accuracy::record(&mut model, &diag, &acc);
    if let Some(req) = args.require {
        let band = format!(" (band {:.2e} .. {:.2e})", acc.band.low, acc.band.high);
        // the model's own record decides (a NaN estimate is not met)
        match model
            .settings
            .accuracy
            .map(|a| a.decide(req))
            .unwrap_or(Requirement::NotMet)
        {
            Requirement::Met => eprintln!(
                "calibrate: required accuracy met: estimated worst error {:.2e}{band} <= {:.2e} rad/s",
                acc.estimate, req
            ),
            Requirement::Undecided { dwell } => {
                let how = match dwell {
                    Some(f) => format!(
                        "a campaign with each test's dwell {f:.2}x longer (the noise part down by its square root) would meet it"
                    ),
                    None => "no dwell meets it: the interpolation part alone leaves the band across the requirement (a denser grid: `cargo xtask plan`)".to_string(),
                };
                anyhow::bail!(
                    "required accuracy undecided: the estimated worst error {:.2e} rad/s{band}, --require {:.2e} rad/s: the campaign's noise leaves the true worst error on either side; {how}; no model written ({} untouched)",
                    acc.estimate,
                    req,
                    args.output.display()
                );
            }
            _ => anyhow::bail!(
                "required accuracy not met: the estimated worst error {:.2e} rad/s{band} is above --require {:.2e} rad/s: no model written ({} untouched)",
                acc.estimate,
                req,
                args.output.display()
            ),
        }
    }
    let mut inputs = vec![args.raw.display().to_string()];
    if let Some(unit) = &unit {
        let ext = gyrowheel_ratetable::coupled::ExtensionSettings::default();
        let f = gyrowheel_ratetable::coupled::extend_by_steady_method(
            &mut model,
            &fits,
            &unit.truth,
            &ext,
        )?;
        inputs.push(args.extend_unit.as_ref().unwrap().display().to_string());
        eprintln!(
            "calibrate: ω_cz and ω̇_c terms of {} (steady method), largest ω_cz fit residual {:.2e} A",
            unit.name, f.omega_z_fit_rms_max
        );
        if let Some(rs) = &ramp_settings {
            let r = gyrowheel_ratetable::ramp::calibrate_closed_loop(
                rs,
                &gyrowheel_studies::coupled_loop::CoupledLoopSettings::default().ramp_test(),
                unit,
                &mut model,
                &crate::progress::Bars::new(false),
            )?;
            let worst = r
                .points
                .iter()
                .map(|p| {
                    (p.d_loop[0][0] / p.d_steady[0][0] - 1.0)
                        .abs()
                        .max((p.d_loop[1][1] / p.d_steady[1][1] - 1.0).abs())
                })
                .fold(0.0, f64::max);
            eprintln!(
                "calibrate: ω̇_c term from {} closed-loop ramp conditions (loop over steady method up to {:.1} % on the diagonal), surface residual {:.2e} A/(rad/s²)",
                r.points.len(),
                100.0 * worst,
                r.surface_residual_max
            );
        }
    }
    let provenance = Provenance {
        tool: "cargo xtask calibrate".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(args.seed),
        inputs,
        config: serde_json::json!({
            "surfaces": settings,
            "accuracy": acc_settings,
            "yaw_correction": if args.no_correct { "off" } else { "auto" },
            "extension": unit.as_ref().map(|_| gyrowheel_ratetable::coupled::ExtensionSettings::default()),
            "ramp": ramp_settings,
        }),
    };
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "model_hash": gyrowheel_io::ContentHash::of(model.to_ron().as_bytes()),
        "target": args.target,
        "share": args.share,
        "require": args.require,
        "warnings": warns,
        "accuracy": acc,
        "diagnostics": diag,
        "kappa_search": kappa_search,
    }))
    .context("diagnostics serialize")?;
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the output directory", dir.display()))?;
    }
    // the model and its diagnostics as one set (the diagnostics name the model's hash)
    let _pair = gyrowheel_io::outputs::OutputLock::acquire(&diag_path.with_extension("pair"))?;
    write_set(&args.output, model.to_ron().as_bytes(), &provenance)?;
    write_set(&diag_path, json.as_bytes(), &provenance)?;
    eprintln!(
        "calibrate: {} conditions, κ̂ = {:.4}, degree ({}, {}) -> {}",
        fits.len(),
        model.kappa,
        model.deg_xy,
        model.deg_z,
        args.output.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use gyrowheel_ratetable::coupled_accuracy::{accuracy, diagnose};
    use gyrowheel_ratetable::lab::{CurrentNoise, LabErrors, Misalignment};
    use gyrowheel_ratetable::{run_campaign, Axis, CampaignSettings, Grid, RawData, Silent};
    use std::sync::atomic::{AtomicUsize, Ordering};

    struct Tmp(PathBuf);
    impl Tmp {
        fn new() -> Tmp {
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "xtask-calibrate-test-{}-{}",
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

    /// The design unit's disc campaign (x, y, xy, 11 rates) with lab errors.
    fn lab_campaign(sigma: f64, yaw: f64, seed: u64) -> RawData {
        let cs = CampaignSettings {
            axes: vec![Axis::X, Axis::Y, Axis::XY],
            seed,
            lab: LabErrors {
                noise: CurrentNoise::Sigma(sigma),
                misalignment: Misalignment {
                    x: 0.0,
                    y: 0.0,
                    z: yaw,
                },
                ..LabErrors::default()
            },
            ..CampaignSettings::default()
        };
        let c = run_campaign(
            &gyrowheel_dynamics::Unit::design(),
            &Grid::Disc,
            &cs,
            &Silent,
        )
        .unwrap();
        RawData {
            path: "lab".into(),
            lines: Vec::new(),
            rows: c.raw,
        }
    }

    #[test]
    fn coupled_diagnostics_and_estimate_read_a_noisy_yawed_campaign() {
        let unit = gyrowheel_dynamics::Unit::design();
        let raw = lab_campaign(3e-6, 1e-4, 5);
        let s = SurfaceSettings::default();
        let (model, fits) = calibrate(&raw, &s, "lab").unwrap();
        let d = diagnose(&raw, &fits);
        // the noise configured, read back from the residuals (2 × 903 × 27 dof)
        assert!(
            (d.sigma_current / 3e-6 - 1.0).abs() < 0.03,
            "{}",
            d.sigma_current
        );
        // the yaw, from the 7 zero-tilt conditions
        assert_eq!(d.yaw_conditions, 7);
        assert!((d.yaw - 1e-4).abs() < 3e-6, "{}", d.yaw);
        let a = accuracy(&raw, &fits, &model, &s, &d, &AccuracySettings::default()).unwrap();
        assert!((a.yaw / (1e-4 * 0.05) - 1.0).abs() < 0.05, "{a:?}");
        // the true worst error, both rates at once over the disc, unseen conditions
        let t = gyrowheel_studies::plan::truth(
            &unit,
            gyrowheel_studies::plan::EstimatorKind::Coupled,
            100,
            0.05,
            99,
        )
        .unwrap();
        // and the envelope's extremes, where the noise is largest
        let mut t = t;
        t.runs.extend_from_slice(
            &gyrowheel_studies::kit::truth::envelope_truth(&unit, 0.05)
                .unwrap()
                .runs,
        );
        let est = model.compile(std::path::Path::new("lab")).unwrap();
        let (worst, _) = gyrowheel_studies::lab_coupled::true_error(&*est, &t);
        let ratio = a.estimate / worst;
        assert!((0.5..=2.0).contains(&ratio), "{a:?} true {worst:e}");
        assert!(
            a.band.low <= a.estimate && a.estimate <= a.band.high,
            "{a:?}"
        );
        // the yaw dominates here; without it the noise part alone is the estimate
        assert!(a.noise > 1e-8 && a.noise < a.yaw, "{a:?}");
        assert!(a.interpolation < 0.5 * a.noise, "{a:?}");
    }

    /// The mount's yaw undone in the rate vectors (the default): a clean campaign's
    /// calibration is bit for bit the plain one; a yawed campaign's is corrected, its
    /// true worst error back at the noise's and the estimate tracking it.
    #[test]
    fn the_mount_yaw_is_corrected_and_clean_campaigns_are_unchanged() {
        use gyrowheel_ratetable::coupled_accuracy::calibrate_and_estimate;
        let unit = gyrowheel_dynamics::Unit::design();
        let s = SurfaceSettings::default();
        let a = AccuracySettings {
            draws: 2,
            ..AccuracySettings::default()
        };
        let clean = lab_campaign(0.0, 0.0, 3);
        let on = calibrate_and_estimate(&clean, &s, "lab", YawCorrection::Auto, &a).unwrap();
        let off = calibrate_and_estimate(&clean, &s, "lab", YawCorrection::Off, &a).unwrap();
        let (plain, _) = calibrate(&clean, &s, "lab").unwrap();
        assert_eq!(on.calibration.correction.yaw, 0.0);
        assert_eq!(on.calibration.model.to_ron(), plain.to_ron());
        assert_eq!(off.calibration.model.to_ron(), plain.to_ron());
        let json = |e: &gyrowheel_ratetable::coupled_accuracy::Estimated| {
            serde_json::to_string(&(&e.diagnostics, &e.accuracy)).unwrap()
        };
        assert_eq!(json(&on), json(&off));
        assert!(!json(&on).contains("yaw_corrected"));
        let t = gyrowheel_studies::plan::truth(
            &unit,
            gyrowheel_studies::plan::EstimatorKind::Coupled,
            100,
            0.05,
            99,
        )
        .unwrap();
        // the truth over the envelope: the random conditions and its extremes
        let mut envelope = t.clone();
        envelope.runs.extend_from_slice(
            &gyrowheel_studies::kit::truth::envelope_truth(&unit, 0.05)
                .unwrap()
                .runs,
        );
        let worst_over = |e: &gyrowheel_ratetable::coupled_accuracy::Estimated,
                          t: &gyrowheel_studies::plan::Truth| {
            let est = e
                .calibration
                .model
                .compile(std::path::Path::new("lab"))
                .unwrap();
            gyrowheel_studies::lab_coupled::true_error(&*est, t).0
        };
        let worst = |e: &gyrowheel_ratetable::coupled_accuracy::Estimated| worst_over(e, &t);
        let worst_envelope =
            |e: &gyrowheel_ratetable::coupled_accuracy::Estimated| worst_over(e, &envelope);
        let yawed = lab_campaign(3e-6, 1e-3, 3);
        let on = calibrate_and_estimate(&yawed, &s, "lab", YawCorrection::Auto, &a).unwrap();
        let off = calibrate_and_estimate(&yawed, &s, "lab", YawCorrection::Off, &a).unwrap();
        let d = &on.diagnostics;
        assert!((d.yaw_corrected - 1e-3).abs() < 3e-6, "{d:?}");
        assert_eq!(d.yaw, d.yaw_corrected);
        assert!(on.accuracy.yaw < 1e-9, "{:?}", on.accuracy);
        assert!(on.calibration.model.settings.mount_yaw_corrected == Some(d.yaw_corrected));
        let (w_on, w_off) = (worst(&on), worst(&off));
        // plain: the rotation, |γ| ω_max = 5e-5 rad/s; corrected: the noise's ~2e-7
        assert!(w_off > 4e-5, "{w_off:e}");
        assert!(w_on < 5e-7, "{w_on:e}");
        // the estimate against the worst over the envelope
        let (w_on, w_off) = (worst_envelope(&on), worst_envelope(&off));
        let ratio = on.accuracy.estimate / w_on;
        assert!(
            (0.5..=2.0).contains(&ratio),
            "{:?} true {w_on:e}",
            on.accuracy
        );
        let ratio = off.accuracy.estimate / w_off;
        assert!(
            (0.5..=2.0).contains(&ratio),
            "{:?} true {w_off:e}",
            off.accuracy
        );
        // the command says which it did
        let w = warnings(&off.diagnostics, &off.accuracy, 1e-6, 0.25);
        assert!(w.iter().any(|w| w.contains("--no-correct")), "{w:?}");
        let w = warnings(&on.diagnostics, &on.accuracy, 1e-6, 0.25);
        assert!(!w.iter().any(|w| w.contains("yaw")), "{w:?}");
        assert!(summary(&on.diagnostics, &on.accuracy, None, 1e-6, 0.07).contains("corrected in"));
    }

    #[test]
    fn require_refuses_and_writes_nothing_or_writes_the_set() {
        let tmp = Tmp::new();
        let raw_path = tmp.0.join("raw.csv");
        gyrowheel_ratetable::write_raw(&raw_path, &lab_campaign(3e-6, 0.0, 7).rows).unwrap();
        let args = |out: &std::path::Path, require: Option<f64>| Args {
            raw: raw_path.clone(),
            output: out.to_path_buf(),
            deg_xy: 7,
            deg_z: 3,
            no_kappa: false,
            extend_unit: None,
            ramp: None,
            target: 1e-6,
            share: 0.25,
            require,
            draws: 2,
            seed: 1,
            no_correct: false,
        };
        let out = tmp.0.join("refused/coupled.ron");
        let e = run(args(&out, Some(1e-9))).unwrap_err().to_string();
        assert!(
            e.contains("not met") && e.contains("--require") && e.contains("no model written"),
            "{e}"
        );
        assert!(!tmp.0.join("refused").exists());
        // the band straddles a requirement at the estimate itself: undecided, the
        // longer dwell that would decide it named, nothing written
        let a = calibrate_and_estimate(
            &read_raw(&raw_path).unwrap(),
            &SurfaceSettings::default(),
            &raw_path.display().to_string(),
            YawCorrection::Auto,
            &AccuracySettings {
                draws: 2,
                seed: 1,
                ..AccuracySettings::default()
            },
        )
        .unwrap()
        .accuracy;
        assert!(a.band.low < a.estimate && a.estimate < a.band.high, "{a:?}");
        let out = tmp.0.join("open/coupled.ron");
        let e = run(args(&out, Some(a.estimate))).unwrap_err().to_string();
        assert!(
            e.contains("undecided") && e.contains("dwell") && e.contains("no model written"),
            "{e}"
        );
        assert!(!tmp.0.join("open").exists());
        let out = tmp.0.join("kept/coupled.ron");
        run(args(&out, Some(1.01 * a.band.high))).unwrap();
        let j: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(tmp.0.join("kept/coupled.calibrate.json")).unwrap(),
        )
        .unwrap();
        let est = j["accuracy"]["estimate"].as_f64().unwrap();
        assert!(est > 1e-8 && est < 1e-6, "{est}");
        // (serde_json's parse is exact to the last bit or one off)
        assert!((est / a.estimate - 1.0).abs() < 1e-15, "{est} {a:?}");
        let high = j["accuracy"]["band"]["high"].as_f64().unwrap();
        assert!((high / a.band.high - 1.0).abs() < 1e-15, "{high} {a:?}");
        let sigma = j["diagnostics"]["sigma_current"].as_f64().unwrap();
        assert!((sigma / 3e-6 - 1.0).abs() < 0.03, "{sigma}");
        let text = std::fs::read_to_string(&out).unwrap();
        // the model records its accuracy and band in its typed settings, and decides
        // on them as the command did
        assert!(text.contains("accuracy: Some("), "{text}");
        assert!(text.contains("band: Some("), "{text}");
        let m = gyrowheel_estimator::coupled::file::CoupledModel::parse(&out, &text).unwrap();
        let rec = m.settings.accuracy.unwrap();
        assert_eq!(rec.decide(1.01 * a.band.high), Requirement::Met);
        assert!(matches!(
            rec.decide(a.estimate),
            Requirement::Undecided { dwell: Some(_) }
        ));
        assert!(Provenance::sidecar_path(&out).exists());
        assert!(Provenance::sidecar_path(&tmp.0.join("kept/coupled.calibrate.json")).exists());
        // bad numbers are refused by name
        let e = run(Args {
            require: Some(-1.0),
            ..args(&tmp.0.join("bad/coupled.ron"), None)
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("--require"), "{e}");
    }
}
