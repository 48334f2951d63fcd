//! `cargo xtask montecarlo [--config assets/montecarlo.ron] [--out results/montecarlo]`
//! (issue 7): a Monte Carlo over units.
//!
//! N units, each with every parameter deviation drawn uniformly in ±`deviation`
//! (model.md §5: up to ±10 % between true and design values); each unit is
//! calibrated on its own simulated rate table (steady method, paper grid, Eq. 20),
//! its own networks trained (the paper's GA-ANN, `assets/train.ron`), and both are
//! evaluated on random operating conditions (single-axis, model.md §9) against the
//! linearized Eq. (14) with design values, which cannot be calibrated. Per unit: the
//! RMS, 95th percentile and maximum of |error|.
//!
//! Every random number is drawn serially before any work starts (deviations from one
//! ChaCha12 stream, conditions from another, training seeds derived from the master
//! seed and the unit index); units are then processed in parallel (rayon) and
//! collected in order, so the output is bit-identical for a seed whatever
//! RAYON_NUM_THREADS is.
use crate::noise::{campaign_data, draw, load_train, plot, Cond, Stats};
use anyhow::{ensure, Context, Result};
use gyrowheel_dynamics::linear::rates_from_currents;
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::{Deviation, Unit};
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use gyrowheel_gaann::{derive_seed, NoObserver, TrainSettings};
use gyrowheel_io::{write_atomic, Provenance};
use gyrowheel_ratetable::{run_campaign, CampaignSettings, Grid, Silent};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cargo xtask montecarlo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Monte Carlo settings (RON).
    #[arg(long, default_value = "assets/montecarlo.ron")]
    pub config: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "results/montecarlo")]
    pub out: PathBuf,
    /// Override the number of units.
    #[arg(long)]
    pub units: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

/// Settings (`assets/montecarlo.ron`); every field is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct McSettings {
    /// Number of units.
    pub n_units: usize,
    /// Every deviation is uniform in ±deviation (relative; 0.10 = ±10 %).
    pub deviation: f64,
    pub seed: u64,
    /// GA/ANN settings file.
    pub train: PathBuf,
    /// Overrides the GA generations of the training settings (None: as in the file).
    pub ga_generations: Option<usize>,
    /// Random conditions per unit (each: ω_cx alone, then ω_cy alone).
    pub n_eval: usize,
    /// Rates uniform in ±rate_max, rad/s.
    pub rate_max: f64,
    pub figures: bool,
}

impl Default for McSettings {
    fn default() -> Self {
        McSettings {
            n_units: 20,
            deviation: 0.10,
            seed: 2017,
            train: "assets/train.ron".into(),
            ga_generations: None,
            n_eval: 250,
            rate_max: 0.05,
            figures: true,
        }
    }
}

impl McSettings {
    /// Reads and checks a settings file; errors name the file and the parameter.
    pub fn load(path: &Path) -> Result<Self> {
        let s: McSettings = crate::settings_file::read_ron(path, "Monte Carlo settings")?;
        s.check().with_context(|| path.display().to_string())?;
        Ok(s)
    }

    pub fn check(&self) -> Result<()> {
        ensure!(self.n_units >= 1, "`n_units` must be at least 1");
        ensure!(
            self.deviation.is_finite() && (0.0..0.5).contains(&self.deviation),
            "`deviation` = {}: must be in [0, 0.5) (a fraction: 0.10 = ±10 %)",
            self.deviation
        );
        ensure!(self.n_eval >= 1, "`n_eval` must be at least 1");
        ensure!(
            self.rate_max.is_finite() && self.rate_max > 0.0 && self.rate_max <= 1.0,
            "`rate_max` = {}: must be in (0, 1] rad/s (degrees by mistake?)",
            self.rate_max
        );
        if let Some(g) = self.ga_generations {
            ensure!(g >= 1, "`ga_generations` must be at least 1");
        }
        Ok(())
    }
}

/// Per-unit |error| statistics of one estimator (single-axis, x and y pooled), rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub rms: f64,
    pub p95_abs: f64,
    pub max_abs: f64,
}

impl From<Stats> for Spread {
    fn from(s: Stats) -> Self {
        Spread {
            rms: s.rms,
            p95_abs: s.p95_abs,
            max_abs: s.max_abs,
        }
    }
}

/// One unit's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitResult {
    pub index: usize,
    pub name: String,
    pub deviation: Deviation,
    /// Largest |deviation| of the unit.
    pub max_deviation: f64,
    /// The unit's tuned spin rate (rad/s), if it has one.
    pub tuned_spin_rate: Option<f64>,
    /// Training seed.
    pub train_seed: u64,
    /// Largest RMS residual of the Eq. (20) fits of its campaign, rad/s.
    pub fit_rms_max: f64,
    pub eq14: Spread,
    pub networks: Spread,
    pub out_of_envelope: usize,
    /// Wall time (not written: the JSON is bit-identical for a seed).
    #[serde(skip)]
    pub seconds: f64,
}

/// Across units: min, median and max of a per-unit number.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range3 {
    pub min: f64,
    pub median: f64,
    pub max: f64,
}

impl Range3 {
    fn of(v: impl Iterator<Item = f64>) -> Range3 {
        let mut a: Vec<f64> = v.collect();
        a.sort_by(f64::total_cmp);
        Range3 {
            min: a.first().copied().unwrap_or(f64::NAN),
            median: crate::noise::quantile(&a, 0.5),
            max: a.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The Monte Carlo.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonteCarlo {
    pub format: String,
    pub tool: String,
    pub version: String,
    pub seed: u64,
    pub settings: McSettings,
    /// GA generations actually used.
    pub ga_generations: usize,
    pub n_conditions: usize,
    pub units: Vec<UnitResult>,
    /// Across units: per-unit p95 and max of |error|.
    pub eq14_p95: Range3,
    pub eq14_max: Range3,
    pub networks_p95: Range3,
    pub networks_max: Range3,
    /// Units whose networks' max |error| is below Eq. (14)'s.
    pub networks_better: usize,
    /// For reference: Eq. (14) on the design unit itself (no deviation) at the same
    /// conditions: its linearization error alone.
    pub eq14_design_unit: Spread,
}

/// Draws the deviations of `n` units serially (field order of [`Deviation`]).
pub fn draw_deviations(n: usize, d: f64, seed: u64) -> Vec<Deviation> {
    let mut rng = ChaCha12Rng::seed_from_u64(derive_seed(seed, 0xDE71));
    let mut u = || d * (2.0 * rng.random::<f64>() - 1.0);
    (0..n)
        .map(|_| Deviation {
            i_rt: u(),
            i_rs: u(),
            i_gt: u(),
            i_gs: u(),
            i_mt: u(),
            i_mz: u(),
            k_x: u(),
            k_y: u(),
            c_g: u(),
            k_c0: u(),
            kappa: u(),
        })
        .collect()
}

fn max_dev(d: &Deviation) -> f64 {
    [
        d.i_rt, d.i_rs, d.i_gt, d.i_gs, d.i_mt, d.i_mz, d.k_x, d.k_y, d.c_g, d.k_c0, d.kappa,
    ]
    .iter()
    .fold(0.0f64, |a, v| a.max(v.abs()))
}

fn one_unit(
    index: usize,
    dev: &Deviation,
    conds: &[Cond],
    train: &TrainSettings,
    seed: u64,
) -> Result<UnitResult> {
    let t0 = Instant::now();
    let name = format!("mc-{:03}", index + 1);
    let unit = Unit::with_deviation(&name, *dev).with_context(|| format!("unit {name}"))?;
    let camp = run_campaign(&unit, &Grid::Paper, &CampaignSettings::default(), &Silent)
        .with_context(|| format!("unit {name}: campaign"))?;
    let train_seed = derive_seed(seed, 1000 + index as u64);
    let model = gyrowheel_gaann::train_paper_model(
        &campaign_data(&camp.fits, &format!("{name}: steady campaign, paper grid")),
        train,
        train_seed,
        &mut NoObserver,
    )
    .with_context(|| format!("unit {name}: training"))?;
    let est = PaperEstimator::from_model(&model).with_context(|| format!("unit {name}"))?;
    let (mut e14, mut en, mut out) = (Vec::new(), Vec::new(), 0usize);
    for c in conds {
        for k in 0..2 {
            let (wx, wy) = if k == 0 { (c.w_x, 0.0) } else { (0.0, c.w_y) };
            let s = steady_state(
                &unit.truth,
                &Condition {
                    phi_x: c.phi_x,
                    phi_y: c.phi_y,
                    omega_s: c.omega_s,
                    omega_c: nalgebra::Vector3::new(wx, wy, 0.0),
                },
            )
            .with_context(|| format!("unit {name}: steady state"))?;
            let r = est.estimate(&Telemetry {
                phi_x: c.phi_x,
                phi_y: c.phi_y,
                omega_s: c.omega_s,
                i_x: s.i_x,
                i_y: s.i_y,
            });
            out += usize::from(!r.in_envelope);
            let l = rates_from_currents(&unit.design, c.phi_x, c.phi_y, c.omega_s, s.i_x, s.i_y);
            if k == 0 {
                en.push(r.omega_cx - wx);
                e14.push(l.0 - wx);
            } else {
                en.push(r.omega_cy - wy);
                e14.push(l.1 - wy);
            }
        }
    }
    Ok(UnitResult {
        index,
        name,
        deviation: *dev,
        max_deviation: max_dev(dev),
        tuned_spin_rate: unit.truth.tuned_spin_rate(),
        train_seed,
        fit_rms_max: camp
            .fits
            .iter()
            .map(|f| f.rms_x.max(f.rms_y))
            .fold(0.0, f64::max),
        eq14: Stats::of(&e14).into(),
        networks: Stats::of(&en).into(),
        out_of_envelope: out,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Runs the Monte Carlo; `progress(done, total)` after each unit.
pub fn monte_carlo(s: &McSettings, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<MonteCarlo> {
    s.check()?;
    let train = load_train(&s.train, s.ga_generations)?;
    let devs = draw_deviations(s.n_units, s.deviation, s.seed);
    let conds = draw(
        &Unit::design(),
        s.n_eval,
        s.rate_max,
        derive_seed(s.seed, 0xC04D),
    );
    let total = devs.len() as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    progress(0, total);
    let units: Vec<UnitResult> = devs
        .par_iter()
        .enumerate()
        .map(|(i, d)| {
            let r = one_unit(i, d, &conds, &train, s.seed);
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n, total);
            r
        })
        .collect::<Result<_>>()?;
    let design = Unit::design();
    let mut e14 = Vec::with_capacity(2 * conds.len());
    for c in &conds {
        for k in 0..2 {
            let (wx, wy) = if k == 0 { (c.w_x, 0.0) } else { (0.0, c.w_y) };
            let st = steady_state(
                &design.truth,
                &Condition {
                    phi_x: c.phi_x,
                    phi_y: c.phi_y,
                    omega_s: c.omega_s,
                    omega_c: nalgebra::Vector3::new(wx, wy, 0.0),
                },
            )?;
            let l =
                rates_from_currents(&design.design, c.phi_x, c.phi_y, c.omega_s, st.i_x, st.i_y);
            e14.push(if k == 0 { l.0 - wx } else { l.1 - wy });
        }
    }
    Ok(MonteCarlo {
        eq14_design_unit: Stats::of(&e14).into(),
        format: "gyrowheel-montecarlo/1".into(),
        tool: "cargo xtask montecarlo".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: s.seed,
        settings: s.clone(),
        ga_generations: train.ga.generations,
        n_conditions: conds.len(),
        eq14_p95: Range3::of(units.iter().map(|u| u.eq14.p95_abs)),
        eq14_max: Range3::of(units.iter().map(|u| u.eq14.max_abs)),
        networks_p95: Range3::of(units.iter().map(|u| u.networks.p95_abs)),
        networks_max: Range3::of(units.iter().map(|u| u.networks.max_abs)),
        networks_better: units
            .iter()
            .filter(|u| u.networks.max_abs < u.eq14.max_abs)
            .count(),
        units,
    })
}

fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "–".into()
    }
}

/// The Monte Carlo as a markdown section.
pub fn markdown(m: &MonteCarlo) -> String {
    use std::fmt::Write as _;
    let s = &m.settings;
    let mut o = String::new();
    let _ = writeln!(o, "## Monte Carlo over units\n");
    let _ = writeln!(
        o,
        "{} units, every parameter deviation (the 11 of model.md §5) uniform in ±{:.0} %, seed {}. Each unit: its own simulated rate table (steady method, paper grid, Eq. 20), its own networks ({}, {} GA generations), then {} random conditions × 2 (ω_cx alone, ω_cy alone; φ ≤ 4°, λ in the trained quadrant, noise-free steady telemetry). Eq. (14) uses the design values: it cannot be calibrated.\n",
        m.units.len(), 100.0 * s.deviation, m.seed, s.train.display(), m.ga_generations, m.n_conditions
    );
    let _ = writeln!(o, "| across units | Eq. (14) p95 | Eq. (14) max | networks p95 | networks max |\n|---|---|---|---|---|");
    for (name, f) in [
        ("min", (|r: &Range3| r.min) as fn(&Range3) -> f64),
        ("median", |r| r.median),
        ("max", |r| r.max),
    ] {
        let _ = writeln!(
            o,
            "| {name} | {} | {} | {} | {} |",
            sci(f(&m.eq14_p95)),
            sci(f(&m.eq14_max)),
            sci(f(&m.networks_p95)),
            sci(f(&m.networks_max))
        );
    }
    let _ = writeln!(
        o,
        "\nThe networks' max |error| is below Eq. (14)'s on {} of {} units (rad/s throughout). For reference, Eq. (14) on the design unit itself (no deviation) at the same conditions: p95 {}, max {}: most of Eq. (14)'s error is its linearization (tilt), the deviations add to it.\n",
        m.networks_better,
        m.units.len(),
        sci(m.eq14_design_unit.p95_abs),
        sci(m.eq14_design_unit.max_abs)
    );
    let _ = writeln!(o, "| unit | max \\|dev\\| | tuned ωs (rad/s) | Eq. (14) RMS | p95 | max | networks RMS | p95 | max | out of envelope |\n|---|---|---|---|---|---|---|---|---|---|");
    for u in &m.units {
        let _ = writeln!(
            o,
            "| {} | {:.1} % | {} | {} | {} | {} | {} | {} | {} | {} |",
            u.name,
            100.0 * u.max_deviation,
            u.tuned_spin_rate
                .map(|w| format!("{w:.1}"))
                .unwrap_or_else(|| "–".into()),
            sci(u.eq14.rms),
            sci(u.eq14.p95_abs),
            sci(u.eq14.max_abs),
            sci(u.networks.rms),
            sci(u.networks.p95_abs),
            sci(u.networks.max_abs),
            u.out_of_envelope
        );
    }
    if s.figures {
        let _ = writeln!(o, "\n![per-unit errors](montecarlo.png)\n");
    }
    o
}

/// Writes montecarlo.json, montecarlo.md (with provenance) and the figure.
pub fn write(m: &MonteCarlo, out: &Path, config: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let json = out.join("montecarlo.json");
    write_atomic(&json, serde_json::to_string_pretty(m)?.as_bytes())?;
    let md = out.join("montecarlo.md");
    write_atomic(&md, markdown(m).as_bytes())?;
    let prov = Provenance {
        tool: "cargo xtask montecarlo".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: Some(m.seed),
        inputs: vec![
            config.display().to_string(),
            m.settings.train.display().to_string(),
        ],
        config: serde_json::to_value(&m.settings)?,
    };
    prov.write_for(&json)?;
    prov.write_for(&md)?;
    if m.settings.figures {
        let fig = out.join("montecarlo.png");
        plot::unit_bars(
            &fig,
            &format!(
                "{} units, deviations ±{:.0} %: per-unit |rate error| (single-axis)",
                m.units.len(),
                100.0 * m.settings.deviation
            ),
            "|estimate − true rate| (rad/s)",
            &[
                plot::UnitBars {
                    label: "Eq. (14), design values".into(),
                    values: m
                        .units
                        .iter()
                        .map(|u| (u.eq14.p95_abs, u.eq14.max_abs))
                        .collect(),
                },
                plot::UnitBars {
                    label: "networks, calibrated per unit".into(),
                    values: m
                        .units
                        .iter()
                        .map(|u| (u.networks.p95_abs, u.networks.max_abs))
                        .collect(),
                },
            ],
        )?;
        prov.write_for(&fig)?;
    }
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    let mut s = McSettings::load(&args.config)?;
    if let Some(n) = args.units {
        s.n_units = n;
    }
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    s.check()
        .with_context(|| "command-line overrides".to_string())?;
    let t0 = Instant::now();
    let bar = crate::progress::bar(s.n_units as u64, "montecarlo: units");
    let m = monte_carlo(&s, &|d, _| bar.set_position(d))?;
    bar.finish_and_clear();
    write(&m, &args.out, &args.config)?;
    eprintln!(
        "montecarlo: {} units; max |error| per unit: Eq. (14) {:.2e}…{:.2e}, networks {:.2e}…{:.2e} rad/s; {:.1} s -> {}",
        m.units.len(),
        m.eq14_max.min,
        m.eq14_max.max,
        m.networks_max.min,
        m.networks_max.max,
        t0.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
