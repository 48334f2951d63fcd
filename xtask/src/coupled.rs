//! `cargo xtask coupled [--config assets/coupled.ron] --out DIR`: the study of issue 6.
//!
//! For each unit: a simulated rate-table campaign over the full disc with the table
//! about x_c, y_c and the diagonal (steady method), the coupled calibration, and the
//! paper's networks trained on the quadrant grid and on the disc grid (x and y tests,
//! Eq. 20). Then, on the same random conditions: the linearized Eq. (14), Eq. (18) with
//! *exact* coefficients (fitted by Eq. 20 at the evaluation condition itself: the floor
//! of the paper's model form, free of any network error), the paper's networks
//! (Eq. 28), and the coupled estimator; single-axis rates and both rates at once; the
//! paper's quadrant and the full disc. Writes coupled.json and coupled.md.
use anyhow::{Context, Result};
use gyrowheel_dynamics::linear::rates_from_currents;
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::{PaperEstimator, RateEstimator, Telemetry};
use gyrowheel_gaann::{NoObserver, TrainSettings};
use gyrowheel_io::{write_atomic, Provenance};
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::{
    run_campaign, Axis, CampaignSettings, Grid, RawData, Silent, TableRates,
};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, TAU};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Settings of the study (`assets/coupled.ron`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudySettings {
    /// Unit files, relative to the settings file (or absolute).
    pub units: Vec<PathBuf>,
    /// Table rates of every test.
    pub rates: TableRates,
    /// The surface fit.
    pub surfaces: SurfaceSettings,
    /// GA/ANN settings file for the paper's networks (relative to the settings file).
    pub train: PathBuf,
    /// Random conditions per (sector, mode).
    pub n_eval: usize,
    pub seed: u64,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings {
            units: vec![
                "assets/units/design.ron".into(),
                "assets/units/unit-a.ron".into(),
            ],
            rates: TableRates::default(),
            surfaces: SurfaceSettings::default(),
            train: "train.ron".into(),
            n_eval: 500,
            seed: 2017,
        }
    }
}

/// Arguments of `cargo xtask coupled`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study settings (RON).
    #[arg(long, default_value = "assets/coupled.ron")]
    pub config: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "results/coupled")]
    pub out: PathBuf,
}

/// Error statistics of one method on one set of conditions (rad/s, both axes pooled).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Stats {
    pub max: f64,
    pub p95: f64,
    pub rms: f64,
    /// Fraction of conditions with both axes within 1e-6 rad/s.
    pub within_1e6: f64,
}

fn stats(errs: &[f64]) -> Stats {
    // errs: per condition, the larger of the two axes' |error|
    let mut v: Vec<f64> = errs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len().max(1);
    Stats {
        max: v.last().copied().unwrap_or(0.0),
        p95: v[((0.95 * n as f64).ceil() as usize).clamp(1, n) - 1],
        rms: (v.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt(),
        within_1e6: v.iter().filter(|&&e| e <= 1e-6).count() as f64 / n as f64,
    }
}

/// One (unit, sector, mode) cell of the comparison.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Cell {
    pub unit: String,
    pub sector: String,
    pub mode: String,
    pub n: usize,
    pub eq14: Stats,
    pub eq18_exact: Stats,
    pub paper_networks: Stats,
    pub coupled: Stats,
    /// The same coupled model with its 12 coefficients learned by the GA-optimized
    /// networks (same scaled targets, same data) instead of Chebyshev surfaces.
    pub coupled_ann: Stats,
}

/// Per unit: what the calibration found.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct UnitSummary {
    pub unit: String,
    pub conditions: usize,
    pub kappa_true: f64,
    pub kappa_identified: f64,
    pub condition_fit_rms_max: f64,
    pub surface_residual_rel_max: f64,
    pub seconds: f64,
}

/// The study's results.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Study {
    pub units: Vec<UnitSummary>,
    pub cells: Vec<Cell>,
    /// The calibrated coupled model of each unit (written as `model-<unit>.ron`).
    #[serde(skip)]
    pub models: Vec<(String, gyrowheel_estimator::coupled::file::CoupledModel)>,
}

fn resolve(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// Eq. (18) with the coefficients fitted by Eq. (20) at exactly this condition.
fn eq18_exact(
    unit: &Unit,
    fx: f64,
    fy: f64,
    ws: f64,
    rates: &[f64],
    ix: f64,
    iy: f64,
) -> Result<(f64, f64)> {
    let f = crate::noise::exact_coefficients(unit, fx, fy, ws, rates)?;
    Ok((-f.k_ty * iy - f.delta_rex, f.k_tx * ix - f.delta_rey))
}

/// The 12 coupled coefficients × (1 − κ̂ φ²), each learned by one GA-optimized
/// network (the paper's trainer and settings), for the side-by-side with the surfaces.
fn ann_surfaces(
    fits: &[gyrowheel_ratetable::coupled::ConditionFit],
    kappa: f64,
    train: &TrainSettings,
    seed: u64,
) -> Result<Vec<gyrowheel_gaann::FittedNetwork>> {
    let checked = train.check()?;
    let inputs = vec![
        fits.iter().map(|f| f.phi_x).collect::<Vec<_>>(),
        fits.iter().map(|f| f.phi_y).collect::<Vec<_>>(),
        fits.iter().map(|f| f.omega_s).collect::<Vec<_>>(),
    ];
    let mut rng = ChaCha12Rng::seed_from_u64(seed ^ 0xC0FFEE);
    let split = gyrowheel_gaann::Split::random(fits.len(), &train.split, &mut rng)?;
    (0..gyrowheel_estimator::coupled::N_COEF)
        .into_par_iter()
        .map(|k| {
            let target = fits
                .iter()
                .map(|f| f.model.c[k] * (1.0 - kappa * (f.phi_x * f.phi_x + f.phi_y * f.phi_y)))
                .collect();
            let data = gyrowheel_gaann::Dataset::new(
                &["phi_x", "phi_y", "omega_s"],
                inputs.clone(),
                gyrowheel_estimator::coupled::COEF_NAMES[k],
                target,
            );
            gyrowheel_gaann::fit_network(
                &checked,
                &data,
                &split,
                gyrowheel_gaann::derive_seed(seed, 100 + k as u64),
                k,
                &mut NoObserver,
            )
            .map_err(Into::into)
        })
        .collect()
}

fn ann_estimate(nets: &[gyrowheel_gaann::FittedNetwork], kappa: f64, t: &Telemetry) -> (f64, f64) {
    let f = 1.0 / (1.0 - kappa * (t.phi_x * t.phi_x + t.phi_y * t.phi_y));
    let mut c = [0.0; gyrowheel_estimator::coupled::N_COEF];
    for (k, n) in nets.iter().enumerate() {
        c[k] = n.predict(&[t.phi_x, t.phi_y, t.omega_s]) * f;
    }
    match (gyrowheel_estimator::coupled::SecondOrder { c }).invert([t.i_x, t.i_y]) {
        Some(w) => (w[0], w[1]),
        None => (f64::NAN, f64::NAN),
    }
}

/// Runs the whole study. `base` resolves relative paths of the settings.
pub fn study(settings: &StudySettings, base: &Path, progress: &dyn Fn(&str)) -> Result<Study> {
    let train_path = resolve(base, &settings.train);
    let train = TrainSettings::from_ron(
        &std::fs::read_to_string(&train_path)
            .with_context(|| format!("reading {}", train_path.display()))?,
    )
    .with_context(|| format!("{}", train_path.display()))?;
    let rates = settings.rates.values();
    let mut units = Vec::new();
    let mut cells = Vec::new();
    let mut models = Vec::new();
    for (ui, upath) in settings.units.iter().enumerate() {
        let t0 = Instant::now();
        let unit = Unit::load(resolve(base, upath))?;
        progress(&format!("{}: disc campaign (x, y, xy)", unit.name));
        let cs = CampaignSettings {
            rates: settings.rates.clone(),
            axes: vec![Axis::X, Axis::Y, Axis::XY],
            ..CampaignSettings::default()
        };
        let disc = run_campaign(&unit, &Grid::Disc, &cs, &Silent)?;
        let raw = RawData {
            path: PathBuf::from(format!("{}-disc-raw", unit.name)),
            lines: (0..disc.raw.len() as u64).map(|l| l + 2).collect(),
            rows: disc.raw.clone(),
        };
        progress(&format!("{}: coupled calibration", unit.name));
        let (model, fits) =
            crate::calibrate::calibrate(&raw, &settings.surfaces, &raw.path.display().to_string())?;
        let coupled: Box<CoupledEstimator> = model.compile(Path::new("coupled"))?;
        progress(&format!(
            "{}: GA-ANN coefficient networks (side by side)",
            unit.name
        ));
        let ann = ann_surfaces(&fits, model.kappa, &train, settings.seed)?;
        progress(&format!(
            "{}: paper networks (quadrant and disc)",
            unit.name
        ));
        let paper_q = run_campaign(
            &unit,
            &Grid::Paper,
            &CampaignSettings {
                rates: settings.rates.clone(),
                ..CampaignSettings::default()
            },
            &Silent,
        )?;
        let nets_q = gyrowheel_gaann::train_paper_model(
            &crate::pipeline::campaign_data(&paper_q.fits, "paper grid"),
            &train,
            settings.seed,
            &mut NoObserver,
        )?;
        let nets_d = gyrowheel_gaann::train_paper_model(
            &crate::pipeline::campaign_data(&disc.fits, "disc grid"),
            &train,
            settings.seed,
            &mut NoObserver,
        )?;
        let est_q = PaperEstimator::from_model(&nets_q)?;
        let est_d = PaperEstimator::from_model(&nets_d)?;
        models.push((unit.name.clone(), model.clone()));
        let surf_rel = model
            .surfaces
            .iter()
            .map(|s| s.residual_max / s.value_max.max(1e-300))
            .fold(0.0, f64::max);
        units.push(UnitSummary {
            unit: unit.name.clone(),
            conditions: fits.len(),
            kappa_true: unit.truth.kappa,
            kappa_identified: model.kappa,
            condition_fit_rms_max: fits
                .iter()
                .map(|f| f.residual_rms[0].max(f.residual_rms[1]))
                .fold(0.0, f64::max),
            surface_residual_rel_max: surf_rel,
            seconds: t0.elapsed().as_secs_f64(),
        });
        progress(&format!("{}: evaluation", unit.name));
        let env = unit.envelope;
        for (si, (sector, lam_max)) in [("quadrant", FRAC_PI_2), ("disc", TAU)]
            .into_iter()
            .enumerate()
        {
            for (mi, mode) in ["single-axis", "single-axis-cross", "both"]
                .into_iter()
                .enumerate()
            {
                // One named RNG draws every condition serially; evaluation runs in parallel.
                let stream = (ui as u64) * 16 + (si as u64) * 4 + mi as u64;
                let mut rng = ChaCha12Rng::seed_from_u64(
                    settings.seed ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(stream + 1)),
                );
                let rmax = rates.iter().fold(0.0f64, |a, r| a.max(r.abs()));
                let conds: Vec<(f64, f64, f64, f64, f64, usize)> = (0..settings.n_eval)
                    .map(|k| {
                        let phi = rng.random_range(0.0..=env.tilt_max());
                        let lam = rng.random_range(0.0..lam_max);
                        let ws = rng.random_range(env.spin_min..=env.spin_max);
                        let w = rng.random_range(-rmax..=rmax);
                        let w2 = rng.random_range(-rmax..=rmax);
                        let (wx, wy) = if mode == "both" {
                            (w, w2)
                        } else if k % 2 == 0 {
                            (w, 0.0)
                        } else {
                            (0.0, w)
                        };
                        (phi * lam.cos(), phi * lam.sin(), ws, wx, wy, k % 2)
                    })
                    .collect();
                let paper = if sector == "quadrant" { &est_q } else { &est_d };
                let errs: Vec<[f64; 5]> = conds
                    .par_iter()
                    .map(|&(fx, fy, ws, wx, wy, parity)| -> Result<[f64; 5]> {
                        let s = steady_state(
                            &unit.truth,
                            &Condition {
                                phi_x: fx,
                                phi_y: fy,
                                omega_s: ws,
                                omega_c: Vector3::new(wx, wy, 0.0),
                            },
                        )?;
                        // single-axis: the error of the axis turned about (as the table
                        // test reads it); single-axis-cross: the reading of the other
                        // axis, which should be 0; both: the larger of the two axes.
                        let e = |(ex, ey): (f64, f64)| {
                            let (dx, dy) = ((ex - wx).abs(), (ey - wy).abs());
                            match (mode, parity) {
                                ("single-axis", 0) | ("single-axis-cross", 1) => dx,
                                ("single-axis", _) | ("single-axis-cross", _) => dy,
                                _ => dx.max(dy),
                            }
                        };
                        let t = Telemetry {
                            phi_x: fx,
                            phi_y: fy,
                            omega_s: ws,
                            i_x: s.i_x,
                            i_y: s.i_y,
                        };
                        let p = paper.estimate(&t);
                        let c = coupled.estimate(&t);
                        let a = ann_estimate(&ann, model.kappa, &t);
                        Ok([
                            e(rates_from_currents(&unit.design, fx, fy, ws, s.i_x, s.i_y)),
                            e(eq18_exact(&unit, fx, fy, ws, &rates, s.i_x, s.i_y)?),
                            e((p.omega_cx, p.omega_cy)),
                            e((c.omega_cx, c.omega_cy)),
                            e(a),
                        ])
                    })
                    .collect::<Result<_>>()?;
                let col = |j: usize| stats(&errs.iter().map(|e| e[j]).collect::<Vec<_>>());
                cells.push(Cell {
                    unit: unit.name.clone(),
                    sector: sector.into(),
                    mode: mode.into(),
                    n: conds.len(),
                    eq14: col(0),
                    eq18_exact: col(1),
                    paper_networks: col(2),
                    coupled: col(3),
                    coupled_ann: col(4),
                });
            }
        }
    }
    Ok(Study {
        units,
        cells,
        models,
    })
}

/// The study as a markdown section.
pub fn markdown(s: &Study, settings: &StudySettings) -> String {
    let mut m = String::new();
    m.push_str("## Beyond the paper: both rates at once, over the whole disc (issue 6)\n\n");
    m.push_str("The paper's Eq. (18) reads ω_cx from i_y alone and ω_cy from i_x alone. With the rotor tilted, each current answers to both rates and to their squares; the steady currents of the ideal loop are *exactly* i = b + A ω + (q_xx ωx² + q_yy ωy² + q_xy ωx ωy) (docs/coupled.md). ");
    m.push_str("The coupled calibration fits that model at every condition of the disc grid (903 conditions) from tests about x_c, y_c and the 45° diagonal, represents each of its 12 coefficients × (1 − κ̂ φ²) by a Chebyshev surface, and inverts the model by Newton's method at run time.\n\n");
    m.push_str(&format!(
        "Evaluation: {} random conditions per cell, φ uniform in [0, 4°], λ uniform in the sector, ωs uniform in the spin range, rates uniform in ±{} rad/s; *single-axis* = one rate at a time (as on the table), *both* = ω_cx and ω_cy drawn together. Error, rad/s: for *single-axis*, |estimated − true| of the axis turned about (as the table test reads it); for *single-axis-cross*, the same tests' reading of the other axis, which should be 0 (the cross-coupling Eq. 18 leaves out); for *both*, the larger of the two axes' errors. `Eq. 18 exact` uses k, δ fitted by Eq. (20) at the evaluation condition itself: the floor of the paper's model form, with no network error. The paper's networks are trained (GA + trainbr, assets/train.ron) on the quadrant grid for the quadrant cells and on the disc grid for the disc cells.\n\n",
        settings.n_eval,
        settings.rates.values().iter().fold(0.0f64, |a, r| a.max(r.abs()))
    ));
    m.push_str("| unit | sector | rates | Eq. 14 max | Eq. 18 exact max | paper networks max | paper networks ≤1e-6 | coupled, GA-ANN coefficients max | coupled, Chebyshev max | coupled, Chebyshev p95 | coupled, Chebyshev ≤1e-6 |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in &s.cells {
        m.push_str(&format!(
            "| {} | {} | {} | {:.2e} | {:.2e} | {:.2e} | {:.1} % | {:.2e} | {:.2e} | {:.2e} | {:.1} % |\n",
            c.unit,
            c.sector,
            c.mode,
            c.eq14.max,
            c.eq18_exact.max,
            c.paper_networks.max,
            100.0 * c.paper_networks.within_1e6,
            c.coupled_ann.max,
            c.coupled.max,
            c.coupled.p95,
            100.0 * c.coupled.within_1e6
        ));
    }
    m.push_str("\n| unit | conditions | κ true | κ̂ identified | per-condition fit RMS max (A) | surface residual (rel. max) | time (s) |\n|---|---|---|---|---|---|---|\n");
    for u in &s.units {
        m.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.1e} | {:.1e} | {:.1} |\n",
            u.unit,
            u.conditions,
            u.kappa_true,
            u.kappa_identified,
            u.condition_fit_rms_max,
            u.surface_residual_rel_max,
            u.seconds
        ));
    }
    m.push('\n');
    m
}

/// Reads a study settings file; relative paths in it are relative to its directory
/// (returned as the base).
pub fn load_settings(path: &Path) -> Result<(StudySettings, PathBuf)> {
    let settings: StudySettings = crate::settings_file::read_ron(path, "coupled-study settings")?;
    anyhow::ensure!(
        settings.n_eval >= 1,
        "{}: `n_eval` must be at least 1",
        path.display()
    );
    anyhow::ensure!(
        !settings.units.is_empty(),
        "{}: `units` must name at least one unit file",
        path.display()
    );
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    Ok((settings, base))
}

/// Writes coupled.json, coupled.md and one coupled model file per unit into `dir`,
/// each with its provenance.
pub fn write_outputs(s: &Study, settings: &StudySettings, config: &Path, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let prov = Provenance {
        tool: "cargo xtask coupled".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(settings.seed),
        inputs: std::iter::once(config.display().to_string())
            .chain(settings.units.iter().map(|p| p.display().to_string()))
            .collect(),
        config: serde_json::to_value(settings)?,
    };
    let json = dir.join("coupled.json");
    write_atomic(&json, serde_json::to_string_pretty(s)?.as_bytes())?;
    prov.write_for(&json)?;
    let md = dir.join("coupled.md");
    write_atomic(&md, markdown(s, settings).as_bytes())?;
    prov.write_for(&md)?;
    for (name, m) in &s.models {
        let p = dir.join(format!("model-{name}.ron"));
        write_atomic(&p, m.to_ron().as_bytes())?;
        prov.write_for(&p)?;
    }
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    let (settings, base) = load_settings(&args.config)?;
    let t0 = Instant::now();
    let s = study(&settings, &base, &|msg| {
        eprintln!("coupled: {msg} ({:.1} s)", t0.elapsed().as_secs_f64())
    })?;
    write_outputs(&s, &settings, &args.config, &args.out)?;
    eprintln!(
        "coupled: done in {:.1} s -> {}",
        t0.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
