//! `cargo xtask calibrate --raw R --output M`: the coupled second-order calibration, from rate-table tests about x_c, y_c and the diagonal `xy`
//! (`rate_table_raw.csv`, simulated or from a lab) to a model file of kind
//! `coupled-second-order`, which `cargo xtask estimate` reads like the paper's.
//!
//! `--extend-unit U` adds the ω_cz and ω̇_c terms by the steady method of the unit file
//! U (the tests about axes with a spin-axis component and the ramp tests, on the ideal
//! loop: simulation only, since `rate_table_raw.csv` does not carry those tests);
//! `--ramp SETTINGS` then calibrates the ω̇_c term from ramp tests in the closed loop
//! (`assets/ramp.ron`, docs/coupled.md).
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
    /// Unit file whose ideal loop gives the ω_cz and ω̇_c terms (simulation).
    #[arg(long)]
    pub extend_unit: Option<PathBuf>,
    /// Calibrate the ω̇_c term from closed-loop ramp tests of `--extend-unit`, with these
    /// settings (RON, e.g. assets/ramp.ron).
    #[arg(long)]
    pub ramp: Option<PathBuf>,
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
    crate::settings_file::check_files(&inputs, &[("--output", &args.output)])?;
    if args.ramp.is_some() && args.extend_unit.is_none() {
        anyhow::bail!("--ramp needs --extend-unit: the unit whose closed loop runs the ramp tests");
    }
    let ramp_settings = match &args.ramp {
        None => None,
        Some(p) => {
            let s: gyrowheel_studies::ramp::RampSettings =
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
    let (mut model, fits) = calibrate(&raw, &settings, &args.raw.display().to_string())?;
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
            let r = gyrowheel_studies::ramp::calibrate_closed_loop(
                rs,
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
        seed: None,
        inputs,
        config: serde_json::json!({
            "surfaces": settings,
            "extension": unit.as_ref().map(|_| gyrowheel_ratetable::coupled::ExtensionSettings::default()),
            "ramp": ramp_settings,
        }),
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
