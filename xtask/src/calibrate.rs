//! `cargo xtask calibrate --raw R --output M`: the coupled second-order calibration of
//! issue 6, from rate-table tests about x_c, y_c and the diagonal `xy`
//! (`rate_table_raw.csv`, simulated or from a lab) to a model file of kind
//! `coupled-second-order`, which `cargo xtask estimate` reads like the paper's.
use anyhow::{Context, Result};
use gyrowheel_estimator::coupled::file::{CoupledModel, Surface, KIND_COUPLED};
use gyrowheel_estimator::coupled::COEF_NAMES;
use gyrowheel_estimator::model::FORMAT_VERSION;
use gyrowheel_io::{write_set, Provenance};
use gyrowheel_ratetable::coupled::{fit_conditions, fit_surfaces, ConditionFit, SurfaceSettings};
use gyrowheel_ratetable::{read_raw, RawData};
use std::collections::BTreeMap;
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

/// The calibration: per-condition fits, surfaces, and the model file.
pub fn calibrate(
    raw: &RawData,
    settings: &SurfaceSettings,
    data: &str,
) -> Result<(CoupledModel, Vec<ConditionFit>)> {
    let fits = fit_conditions(raw)?;
    let px: Vec<f64> = fits.iter().map(|f| f.phi_x).collect();
    let py: Vec<f64> = fits.iter().map(|f| f.phi_y).collect();
    let ws: Vec<f64> = fits.iter().map(|f| f.omega_s).collect();
    let envelope = gyrowheel_gaann::envelope(&px, &py, &ws);
    anyhow::ensure!(
        envelope.tilt_max > 0.0 && envelope.spin_max > envelope.spin_min,
        "{}: the calibration needs tilted conditions and at least two spin rates",
        raw.path.display()
    );
    let s = fit_surfaces(
        &fits,
        settings,
        envelope.tilt_max,
        (envelope.spin_min, envelope.spin_max),
    )?;
    let mut map = BTreeMap::new();
    map.insert("deg_xy".into(), settings.deg_xy.to_string());
    map.insert("deg_z".into(), settings.deg_z.to_string());
    map.insert("kappa_scaling".into(), settings.kappa_scaling.to_string());
    map.insert("conditions".into(), fits.len().to_string());
    let worst = |k: usize| fits.iter().map(|f| f.residual_rms[k]).fold(0.0, f64::max);
    map.insert(
        "condition_fit_rms_max_i_x".into(),
        format!("{:e}", worst(0)),
    );
    map.insert(
        "condition_fit_rms_max_i_y".into(),
        format!("{:e}", worst(1)),
    );
    let model = CoupledModel {
        format_version: FORMAT_VERSION,
        kind: KIND_COUPLED.into(),
        producer: format!("gyrowheel xtask calibrate {}", env!("CARGO_PKG_VERSION")),
        data: data.into(),
        settings: map,
        envelope,
        deg_xy: s.basis.deg_xy,
        deg_z: s.basis.deg_z,
        tilt_max: s.scaling.tilt_max,
        spin_mid: s.scaling.spin_mid,
        spin_half: s.scaling.spin_half,
        kappa: s.scaling.kappa,
        surfaces: (0..COEF_NAMES.len())
            .map(|k| Surface {
                name: COEF_NAMES[k].into(),
                coef: s.coef[k].clone(),
                residual_max: s.residual_max[k],
                value_max: s.value_max[k],
            })
            .collect(),
    };
    // What is written must load: check it through the estimator's own loader.
    model
        .compile(&PathBuf::from(data))
        .context("the calibrated model does not compile")?;
    Ok((model, fits))
}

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
