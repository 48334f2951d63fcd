//! `cargo xtask calibrate --raw R --output M`: the coupled second-order calibration, from rate-table tests about x_c, y_c and the diagonal `xy`
//! (`rate_table_raw.csv`, simulated or from a lab) to a model file of kind
//! `coupled-second-order`, which `cargo xtask estimate` reads like the paper's.
use anyhow::Result;
use gyrowheel_io::{write_set, Provenance};
use gyrowheel_ratetable::coupled::SurfaceSettings;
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
}

pub use gyrowheel_ratetable::coupled::calibrate;

pub fn run(args: Args) -> Result<()> {
    gyrowheel_io::check_distinct(&[("--raw", &args.raw)], &[("--output", &args.output)])?;
    let raw = read_raw(&args.raw)?;
    let settings = SurfaceSettings {
        deg_xy: args.deg_xy,
        deg_z: args.deg_z,
        kappa_scaling: !args.no_kappa,
    };
    let (model, fits) = calibrate(&raw, &settings, &args.raw.display().to_string())?;
    let provenance = Provenance {
        tool: "cargo xtask calibrate".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: None,
        inputs: vec![args.raw.display().to_string()],
        config: serde_json::to_value(settings)?,
    };
    write_set(&args.output, model.to_ron().as_bytes(), &provenance)?;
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
