//! `cargo xtask train`: reads `campaign.csv`, trains
//! the four GA-optimized networks of Eq. (26) with `gyrowheel-gaann`, writes the
//! model file (RON) atomically and its provenance sidecar.
use anyhow::Context as _;
use gyrowheel_gaann::{
    train_paper_model_full, CampaignData, Event, Init, Observer, TrainSettings, TARGETS,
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
    })
}

/// Reads settings from a RON file.
pub fn read_settings(path: &std::path::Path) -> anyhow::Result<TrainSettings> {
    crate::settings_file::read_train(path)
}

/// One progress bar per network (GA generations + trainbr epochs).
struct Bars {
    bars: Vec<indicatif::ProgressBar>,
    ga_len: u64,
}

impl Observer for Bars {
    fn observe(&mut self, net: usize, ev: &Event) {
        let Some(pb) = self.bars.get(net) else { return };
        match ev {
            Event::Started {
                generations,
                epochs,
                ..
            } => {
                self.ga_len = *generations as u64 + u64::from(*generations > 0);
                pb.set_length(self.ga_len + epochs);
                pb.set_position(0);
            }
            Event::Generation {
                generation,
                best_mse,
                ..
            } => {
                pb.set_position(*generation as u64 + 1);
                pb.set_message(format!("{} GA {:.2e}", TARGETS[net], best_mse));
            }
            Event::Epoch { epoch, mse, .. } => {
                pb.set_position(self.ga_len + epoch);
                if epoch % 20 == 0 {
                    pb.set_message(format!("{} BR {:.2e}", TARGETS[net], mse));
                }
            }
            Event::Finished {
                test_mse_mapped,
                stop_reason,
                ..
            } => {
                pb.finish_with_message(format!(
                    "{} test {:.2e} ({stop_reason})",
                    TARGETS[net], test_mse_mapped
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
    let mut settings = match &config_path {
        Some(p) => read_settings(p)?,
        None => TrainSettings::default(),
    };
    if let Some(i) = &args.init {
        settings.init = i.parse::<Init>()?;
    }
    settings.check()?;
    let data = read_campaign(&args.data)?;
    let multi = indicatif::MultiProgress::new();
    let bars = (0..4)
        .map(|k| multi.add(crate::progress::bar(1, TARGETS[k])))
        .collect();
    let mut obs = Bars { bars, ga_len: 0 };
    let trained = train_paper_model_full(&data, &settings, args.seed, &mut obs)
        .with_context(|| format!("training on {}", args.data.display()))?;
    let text = gyrowheel_gaann::model_to_ron(&trained.model)?;
    gyrowheel_io::write_atomic(&args.output, text.as_bytes())?;
    let mut config = serde_json::Map::new();
    for (k, v) in &trained.model.settings {
        config.insert(k.clone(), serde_json::Value::String(v.clone()));
    }
    let prov = gyrowheel_io::Provenance {
        tool: "gyrowheel xtask train".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(args.seed),
        inputs: std::iter::once(args.data.display().to_string())
            .chain(config_path.iter().map(|p| p.display().to_string()))
            .collect(),
        config: serde_json::Value::Object(config),
    };
    prov.write_for(&args.output)?;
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
    }
    Ok(())
}
