//! `cargo xtask fit --raw R --output O`: the least-squares fit of Eq. (20) to a raw
//! rate-table file (simulated or measured in a lab, same format: columns by name,
//! extra columns allowed); writes campaign.csv and its provenance sidecar. A
//! malformed file gets an error naming the file and the line, and nothing is written.
use anyhow::Result;
use gyrowheel_io::Provenance;
use gyrowheel_ratetable::{campaign_table, read_raw};
use std::path::PathBuf;

/// Arguments of `cargo xtask fit`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Raw rate-table measurements (CSV): axis, phi_x, phi_y, omega_s, table_rate, i_x, i_y.
    #[arg(long)]
    pub raw: PathBuf,
    /// Output campaign table (CSV).
    #[arg(long)]
    pub output: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let data = read_raw(&args.raw)?;
    let fits = data.fit()?;
    let table = campaign_table(&fits);
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    table.write(&args.output)?;
    Provenance {
        tool: "cargo xtask fit".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: None,
        inputs: vec![args.raw.display().to_string()],
        config: serde_json::json!({
            "method": "least squares of Eq. (20) per condition (phi_x, phi_y, omega_s), grouped exactly",
            "rows": data.rows.len(),
            "conditions": fits.len(),
        }),
    }
    .write_for(&args.output)?;
    eprintln!(
        "fit: {} conditions from {} tests -> {}",
        fits.len(),
        data.rows.len(),
        args.output.display()
    );
    Ok(())
}
