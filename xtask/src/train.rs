//! `cargo xtask train`: reads `campaign.csv`, trains
//! the four GA-optimized networks of Eq. (26) with `gyrowheel-gaann`, writes the
//! model file (RON) and its provenance sidecar (with the model's content hash) as one
//! set.
use anyhow::Context as _;
use gyrowheel_gaann::{
    train_paper_model_full, CampaignData, CheckedSettings, Event, Init, Observer, OnEvent,
    TrainEvent, TrainSettings, TARGETS,
};
use std::path::PathBuf;

/// Arguments of `cargo xtask train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Campaign table (CSV with phi_x, phi_y, omega_s, k_tx, k_ty, delta_rex, delta_rey).
    #[arg(long)]
    pub data: PathBuf,
    /// GA/ANN settings (RON); without it `assets/train.ron` when that file exists,
    /// else the built-in defaults (the paper's Tables 3-4).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The model file to write (RON).
    #[arg(long)]
    pub output: PathBuf,
    /// Master seed.
    #[arg(long, default_value_t = 2017)]
    pub seed: u64,
    /// Initialization, overriding the settings file: ga | random | memetic.
    #[arg(long)]
    pub init: Option<String>,
    /// Restarts per network, overriding the settings file (`restarts`).
    #[arg(long)]
    pub restarts: Option<usize>,
    /// Exit non-zero when the accuracy estimate's max single-axis rate error (rad/s)
    /// is worse than this (overrides `accuracy.require`; implies the estimate).
    #[arg(long)]
    pub require: Option<f64>,
    /// Skip the accuracy estimate (cross-validation over the grid).
    #[arg(long)]
    pub no_accuracy: bool,
}

/// Checks the settings (once, here at the door), refuses settings the estimator
/// cannot load and warns when they do no training.
pub fn check_settings(settings: &TrainSettings, source: &str) -> anyhow::Result<CheckedSettings> {
    let checked = settings
        .check()
        .with_context(|| format!("{source}: bad settings"))?;
    if settings.n_hidden > gyrowheel_estimator::MAX_HIDDEN {
        anyhow::bail!(
            "{source}: n_hidden = {}: the estimator compiles at most {} hidden neurons (gyrowheel_estimator::MAX_HIDDEN); the model could not be loaded",
            settings.n_hidden,
            gyrowheel_estimator::MAX_HIDDEN
        );
    }
    let ga = settings.init != Init::Random && settings.ga.generations > 0;
    if !ga && settings.trainbr.epochs == 0 {
        eprintln!(
            "WARNING: {source}: {} and trainbr.epochs = 0: NO TRAINING will happen; the networks keep their initial weights",
            if settings.init == Init::Random {
                "init = random (Nguyen-Widrow)".to_string()
            } else {
                format!("ga.generations = {}", settings.ga.generations)
            }
        );
    }
    Ok(checked)
}

/// Reads a campaign table; errors name the file, line and column.
pub fn read_campaign(path: &std::path::Path) -> anyhow::Result<CampaignData> {
    let t = gyrowheel_io::Table::read(path)?;
    t.require_rows()?;
    Ok(CampaignData {
        source: path.display().to_string(),
        phi_x: t.f64_column("phi_x")?,
        phi_y: t.f64_column("phi_y")?,
        omega_s: t.f64_column("omega_s")?,
        delta_rex: t.f64_column("delta_rex")?,
        delta_rey: t.f64_column("delta_rey")?,
        k_tx: t.f64_column("k_tx")?,
        k_ty: t.f64_column("k_ty")?,
        residuals: gyrowheel_gaann::FitResidual::from_table(&t)?,
    })
}

/// Reads settings from a RON file.
pub fn read_settings(path: &std::path::Path) -> anyhow::Result<TrainSettings> {
    crate::settings_file::read_train(path)
}

/// One progress bar per network: its restarts done (they train in parallel).
struct Bars {
    bars: Vec<indicatif::ProgressBar>,
    done: std::sync::Mutex<Vec<u64>>,
}

impl Observer for Bars {
    fn event(&self, ev: &dyn std::any::Any) {
        let Some(TrainEvent { net, event: ev }) = ev.downcast_ref::<TrainEvent>() else {
            return;
        };
        let net = *net;
        let Some(pb) = self.bars.get(net) else { return };
        match ev {
            Event::Generation { generation, .. } if *generation == 0 => {
                pb.set_message(format!("{} GA", TARGETS[net]));
            }
            Event::RestartFinished {
                restart,
                restarts,
                record,
            } => {
                let done = {
                    let mut d = self.done.lock().unwrap_or_else(|p| p.into_inner());
                    d[net] += 1;
                    d[net]
                };
                pb.set_length(*restarts as u64);
                pb.set_position(done);
                pb.set_message(format!(
                    "{} restart {restart}: val {:.2e}, {} epochs ({}){}",
                    TARGETS[net],
                    record.mse_mapped.validation,
                    record.epochs_run,
                    record.stop_reason,
                    if record.collapsed { " COLLAPSED" } else { "" }
                ));
            }
            Event::Chosen {
                restart,
                restarts,
                collapsed_restarts,
                validation_mse_mapped,
                ..
            } => {
                pb.finish_with_message(format!(
                    "{} kept restart {restart}/{restarts}: val {validation_mse_mapped:.2e}; {collapsed_restarts} collapsed",
                    TARGETS[net]
                ));
            }
            _ => {}
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let default_config = PathBuf::from("assets/train.ron");
    let config_path = args
        .config
        .clone()
        .or_else(|| default_config.exists().then_some(default_config));
    // every input, the default settings file included, against the model file
    let mut inputs: crate::settings_file::Inputs = vec![("--data".into(), args.data.clone())];
    if let Some(c) = &config_path {
        let what = if args.config.is_some() {
            "--config"
        } else {
            "the default settings"
        };
        inputs.push((what.into(), c.clone()));
    }
    crate::settings_file::check_files(&inputs, &[("--output", &args.output)])?;
    let mut settings = match &config_path {
        Some(p) => read_settings(p)?,
        None => TrainSettings::default(),
    };
    if let Some(i) = &args.init {
        settings.init = i.parse::<Init>()?;
    }
    if let Some(r) = args.restarts {
        settings.restarts = r;
    }
    if let Some(r) = args.require {
        settings.accuracy.require = Some(r);
        settings.accuracy.enabled = true;
    }
    if args.no_accuracy {
        if settings.accuracy.require.is_some() {
            anyhow::bail!("--no-accuracy: a required accuracy (--require or accuracy.require) needs the estimate");
        }
        settings.accuracy.enabled = false;
    }
    let source = config_path
        .as_ref()
        .map_or("built-in settings".to_string(), |p| p.display().to_string());
    let settings = check_settings(&settings, &source)?;
    let data = read_campaign(&args.data)?;
    let multi = indicatif::MultiProgress::new();
    let bars = (0..4)
        .map(|k| multi.add(crate::progress::bar(1, TARGETS[k])))
        .collect();
    let obs = Bars {
        bars,
        done: std::sync::Mutex::new(vec![0; 4]),
    };
    let mut trained = train_paper_model_full(&data, &settings, args.seed, &obs)
        .with_context(|| format!("training on {}", args.data.display()))?;
    // What the accuracy estimate did, for the provenance.
    let mut accuracy_run = if settings.accuracy.enabled {
        String::new()
    } else if args.no_accuracy {
        "not run (--no-accuracy)".to_string()
    } else {
        "not run (accuracy.enabled: false)".to_string()
    };
    if settings.accuracy.enabled {
        let pb = multi.add(crate::progress::bar(1, "accuracy estimate"));
        let fold_obs = OnEvent(|_: usize, ev: &Event| {
            if let Event::Fold {
                fold,
                folds,
                held_out,
                max,
            } = ev
            {
                pb.set_length(*folds as u64);
                pb.set_position(*fold as u64 + 1);
                pb.set_message(format!("fold {held_out}: max {max:.2e} rad/s"));
            }
        });
        let acc = gyrowheel_gaann::estimate_accuracy_by_method(
            &data, &trained, &settings, args.seed, &fold_obs,
        )
        .with_context(|| format!("accuracy estimate on {}", args.data.display()));
        pb.finish_and_clear();
        match acc {
            Ok(a) => {
                accuracy_run = format!(
                    "ran: method {}, {} folds, single-axis max {:e} rad/s at ±{} rad/s",
                    a.method,
                    a.folds.len(),
                    a.max,
                    a.rate
                );
                trained.model.accuracy = Some(a)
            }
            // Without a requirement a grid the estimate cannot use is not an error.
            Err(e) if settings.accuracy.require.is_none() => {
                accuracy_run = format!("failed, left out of the model: {e:#}");
                eprintln!("warning: no accuracy estimate: {e:#}")
            }
            Err(e) => return Err(e),
        }
    }
    let text = gyrowheel_gaann::model_to_ron(&trained.model)?;
    let mut config = serde_json::Map::new();
    config.insert(
        "settings".into(),
        serde_json::to_value(settings.get()).context("training settings")?,
    );
    let spec = table_specification(
        &data,
        trained.model.accuracy.as_ref().map(|a| (a.max, a.rate)),
        settings.accuracy.require,
    );
    if let Some((s, _)) = &spec {
        config.insert(
            "table_specification".into(),
            serde_json::to_value(s).context("table specification")?,
        );
    }
    config.insert(
        "run".into(),
        run_record(&args, &settings, &trained.model, &source, &accuracy_run),
    );
    let prov = gyrowheel_io::Provenance {
        tool: "gyrowheel xtask train".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(args.seed),
        inputs: std::iter::once(args.data.display().to_string())
            .chain(config_path.iter().map(|p| p.display().to_string()))
            .collect(),
        config: serde_json::Value::Object(config),
    };
    for n in &trained.networks {
        for w in &n.warnings {
            eprintln!("warning: {w}");
        }
    }
    for (net, fitted) in [
        &trained.model.delta_rex,
        &trained.model.delta_rey,
        &trained.model.k_tx,
        &trained.model.k_ty,
    ]
    .into_iter()
    .zip(&trained.networks)
    {
        let m = net.metrics.mse_mapped;
        eprintln!(
            "{:>10}: MSE mapped train {:.3e} val {:.3e} test {:.3e}; R test {:.6}; {} epochs ({}), {:.1} s",
            net.name, m.train, m.validation, m.test, net.metrics.r.test, net.training.epochs_run, net.training.stop_reason, fitted.training.seconds
        );
        let t = &net.training;
        eprintln!(
            "{:>10}  restart {} of {} kept ({}); {} collapsed",
            "",
            t.chosen_restart,
            t.restarts.len(),
            settings.choose.rule(),
            t.collapsed_restarts,
        );
        for r in t.restarts.iter().filter(|r| r.collapsed) {
            eprintln!(
                "{:>10}  COLLAPSED restart {} ({} epochs, {}): {}",
                "",
                r.restart,
                r.epochs_run,
                r.stop_reason,
                r.reasons.join("; ")
            );
        }
        if t.collapsed {
            eprintln!(
                "WARNING: {}: EVERY restart collapsed; the network kept is not trustworthy (raise `restarts` or check the data)",
                net.name
            );
        }
    }
    let total: usize = [
        &trained.model.delta_rex,
        &trained.model.delta_rey,
        &trained.model.k_tx,
        &trained.model.k_ty,
    ]
    .iter()
    .map(|n| n.training.collapsed_restarts)
    .sum();
    eprintln!("collapsed restarts: {total} of {}", 4 * settings.restarts);
    if let Some(a) = &trained.model.accuracy {
        if a.reference.is_empty() {
            eprintln!(
                "accuracy estimate (calibration data only, networks retrained on {} folds, {} errors at ±{} rad/s): single-axis p95 {:.2e} rad/s, max {:.2e} rad/s (fold errors x 2^-{}; unscaled: p95 {:.2e}, max {:.2e})",
                a.folds.len(),
                a.n_errors,
                a.rate,
                a.p95,
                a.max,
                a.gap_order,
                a.raw_p95,
                a.raw_max
            );
        } else {
            eprintln!(
                "accuracy estimate (calibration data only, at ±{} rad/s): single-axis p95 {:.2e} rad/s, max {:.2e} rad/s = reference surface between grid values (p95 {:.2e}, max {:.2e}: {} folds x 2^-{}) + networks' departure from it (p95 {:.2e}, max {:.2e} over {} probes)",
                a.rate,
                a.p95,
                a.max,
                a.raw_p95 * 0.5f64.powf(a.gap_order),
                a.raw_max * 0.5f64.powf(a.gap_order),
                a.folds.len(),
                a.gap_order,
                a.audit_p95,
                a.audit_max,
                a.n_probes
            );
        }
        if let Some((_, line)) = &spec {
            eprintln!("{line}");
        }
        if let Some(b) = &a.band {
            eprintln!(
                "accuracy band given the campaign's noise (current noise inferred {:.1e} A (x), {:.1e} A (y) per test mean): the true max lies in {:.2e} .. {:.2e} rad/s (bias {:.2e}, the networks' noise {:.1e} rad/s over {:.0} independent values, {:.1}x at the envelope's edge)",
                b.current_sigma[0], b.current_sigma[1], b.low, b.high, b.bias, b.sd, b.independent, b.edge
            );
        }
        if let Some(req) = settings.accuracy.require {
            let band = a
                .band
                .map(|b| format!(" (band {:.2e} .. {:.2e})", b.low, b.high))
                .unwrap_or_default();
            match gyrowheel_gaann::decide(a, req) {
                gyrowheel_gaann::Requirement::Met => eprintln!(
                    "required accuracy met: estimated max {:.2e}{band} <= {:.2e} rad/s",
                    a.max, req
                ),
                gyrowheel_gaann::Requirement::Undecided { dwell } => {
                    let how = match dwell {
                        Some(f) => format!(
                            "a campaign with each test's dwell {f:.1}x longer (the noise down by its square root) would decide it"
                        ),
                        None => "no dwell decides it: the grid's interpolation alone leaves the band across the requirement (a denser grid: `cargo xtask plan`)".to_string(),
                    };
                    anyhow::bail!(
                        "required accuracy undecided: estimated max single-axis rate error {:.3e} rad/s{band}, required {:.3e} rad/s: the campaign's noise leaves the true max on either side; {how}; nothing was written ({} not created or replaced; run without --require to inspect the model)",
                        a.max,
                        req,
                        args.output.display()
                    );
                }
                _ => anyhow::bail!(
                    "required accuracy not met: estimated max single-axis rate error {:.3e} rad/s{band} > required {:.3e} rad/s; nothing was written ({} not created or replaced)",
                    a.max,
                    req,
                    args.output.display()
                ),
            }
        }
    }
    // the model and its sidecar (with the model's content hash) as one set, only once
    // the required accuracy (if any) is met
    gyrowheel_io::write_set(&args.output, text.as_bytes(), &prov)?;
    Ok(())
}

/// The table specification the calibration needs for the errors no campaign without
/// measured rates and turned tests can show (gyrowheel_ratetable::systematic,
/// docs/lab.md "Systematic errors"): with a required accuracy, the room it leaves
/// above the accuracy estimate; without one, the estimate itself (the table's errors
/// at most doubling it). `accuracy` is (estimated max, rate of the estimate). None
/// without an estimate.
pub fn table_specification(
    data: &gyrowheel_gaann::CampaignData,
    accuracy: Option<(f64, f64)>,
    require: Option<f64>,
) -> Option<(gyrowheel_ratetable::systematic::TableSpec, String)> {
    let (max, rate) = accuracy?;
    if !(max.is_finite() && rate > 0.0) {
        return None;
    }
    let phi_max = data
        .phi_x
        .iter()
        .zip(&data.phi_y)
        .fold(0.0f64, |p, (x, y)| p.max(x.hypot(*y)));
    let (budget, what) = match require {
        Some(r) if r > max => (
            r - max,
            format!("the required {r:.2e} rad/s less the estimate {max:.2e}"),
        ),
        Some(r) => {
            return Some((
                gyrowheel_ratetable::systematic::TableSpec::for_budget(0.0, rate, phi_max),
                format!("table specification: none (the estimate {max:.2e} rad/s leaves no room under the required {r:.2e} rad/s for table errors)"),
            ))
        }
        None => (max, format!("the estimate {max:.2e} rad/s (no --require)")),
    };
    let spec = gyrowheel_ratetable::systematic::TableSpec::for_budget(budget, rate, phi_max);
    let line = format!(
        "table specification (errors the plain campaign cannot show; `fit` measures and corrects them only with measured rates and turned tests) for {budget:.2e} rad/s, {what}: {}",
        spec.describe()
    );
    Some((spec, line))
}

/// What `train` did, for the provenance: the settings' source and the command line's
/// departures from it, the seed, the restarts trained and kept per network by which
/// rule, whether the accuracy estimate ran and by which method, and the version.
fn run_record(
    args: &Args,
    settings: &TrainSettings,
    model: &gyrowheel_estimator::model::PaperModel,
    source: &str,
    accuracy: &str,
) -> serde_json::Value {
    let mut overrides = Vec::new();
    if let Some(i) = &args.init {
        overrides.push(format!("--init {i}"));
    }
    if let Some(r) = args.restarts {
        overrides.push(format!("--restarts {r}"));
    }
    if let Some(r) = args.require {
        overrides.push(format!("--require {r:e}"));
    }
    if args.no_accuracy {
        overrides.push("--no-accuracy".into());
    }
    let networks: Vec<serde_json::Value> = model
        .networks()
        .iter()
        .map(|n| {
            let t = &n.training;
            serde_json::json!({
                "network": n.name,
                "restarts_trained": t.restarts.len(),
                "kept_restart": t.chosen_restart,
                "collapsed_restarts": t.collapsed_restarts,
                "every_restart_collapsed": t.collapsed,
                "epochs_run": t.epochs_run,
                "stop_reason": t.stop_reason,
            })
        })
        .collect();
    serde_json::json!({
        "settings_from": source,
        "command_line_overrides": overrides,
        "seed": args.seed,
        "init": settings.init.as_str(),
        "restarts_per_network": settings.restarts,
        "kept_by": settings.choose.rule(),
        "networks": networks,
        "accuracy_estimate": accuracy,
        "version": env!("CARGO_PKG_VERSION"),
    })
}

#[cfg(test)]
mod tests {
    use super::table_specification;

    /// A campaign of two conditions: the largest tilt is |(0.03, 0.04)| = 0.05 rad.
    fn data() -> gyrowheel_gaann::CampaignData {
        gyrowheel_gaann::CampaignData {
            source: "mem".into(),
            phi_x: vec![0.0, 0.03],
            phi_y: vec![0.0, 0.04],
            omega_s: vec![150.0, 150.0],
            delta_rex: vec![0.0; 2],
            delta_rey: vec![0.0; 2],
            k_tx: vec![1.0; 2],
            k_ty: vec![1.0; 2],
            residuals: Vec::new(),
        }
    }

    /// The specification `train` prints and records in the provenance: the room the
    /// requirement leaves above the estimate, half of it to each error; without a
    /// requirement the estimate itself; none when the estimate is at or over it.
    #[test]
    fn the_table_specification_is_the_room_under_the_requirement() {
        let d = data();
        let (s, line) = table_specification(&d, Some((4e-7, 0.05)), Some(1e-6)).unwrap();
        assert!((s.budget - 6e-7).abs() < 1e-18, "{s:?}");
        assert!((s.phi_max - 0.05).abs() < 1e-15 && s.omega_max == 0.05);
        assert!((s.scale_max - 0.5 * 6e-7 / 0.05).abs() < 1e-15, "{s:?}");
        assert!(
            (s.tilt_max - 0.5 * 6e-7 / (0.05 * 0.05)).abs() < 1e-12,
            "{s:?}"
        );
        assert!(
            line.contains(&s.describe()) && line.contains("6.00e-7"),
            "{line}"
        );
        // what is recorded is the same specification, by field
        let j = serde_json::to_value(s).unwrap();
        assert_eq!(j["scale_max"].as_f64(), Some(s.scale_max));
        assert_eq!(j["tilt_max"].as_f64(), Some(s.tilt_max));
        // no requirement: the estimate is the budget
        let (s, line) = table_specification(&d, Some((4e-7, 0.05)), None).unwrap();
        assert_eq!(s.budget, 4e-7);
        assert!(line.contains("no --require"), "{line}");
        // no room: a zero budget and a line that says so
        let (s, line) = table_specification(&d, Some((2e-6, 0.05)), Some(1e-6)).unwrap();
        assert_eq!((s.budget, s.scale_max, s.tilt_max), (0.0, 0.0, 0.0));
        assert!(line.contains("none"), "{line}");
        // no estimate, or one that is not a number: nothing
        assert!(table_specification(&d, None, Some(1e-6)).is_none());
        assert!(table_specification(&d, Some((f64::NAN, 0.05)), None).is_none());
    }
}
