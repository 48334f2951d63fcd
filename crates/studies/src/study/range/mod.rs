//! Beyond the table's range: rates past ±0.05 rad/s, a rate about the spin axis
//! (ω_cz ≠ 0), a calibration over a wider table range, and a correction that uses
//! ω_cz from another sensor.
//!
//! Every calibration here is a simulated rate-table campaign (steady method) as today;
//! every evaluation is the exact periodic steady state of the ideal rebalance loop
//! ([`steady_state`], model.md §6) at random conditions from the one sampler
//! ([`Sampling`]), read by
//!
//! * the paper's networks (Eq. 28 = Eq. 18 with the networks, default training),
//!   trained on the paper's quadrant grid with x and y tests (Eq. 20), once per seed
//!   of `network_seeds` (the spread over seeds is reported); evaluated in their trained
//!   quadrant λ ∈ [0°, 90°];
//! * the coupled estimator (the second-order model i = b + A ω + Q(ω) inverted by
//!   Newton, `gyrowheel_estimator::coupled`), calibrated on the disc grid with x, y and
//!   diagonal tests; evaluated on the full disc;
//! * the coupled estimator extended by its ω_cz terms ([`ExtendedCoupled`], calibrated
//!   by the steady method from tests about axes with a spin-axis component) and ω_cz
//!   given.
//!
//! **Magnitude sweep**: at each |ω| of `magnitudes`, single-axis (ω about x_c at even
//! and y_c at odd indices, random sign; the error of the axis turned about) and both
//! rates at once (ω = |ω| (cos α, sin α), α uniform; the larger error of the two axes),
//! for the narrow (`narrow`) and the wide (`wide`) calibration on the same draws.
//! **ω_cz sweep**: ω_cx, ω_cy uniform in ± the narrow table's largest rate, ω_cz = ±v
//! (sign alternating with the index) for each v of `omega_z`. **Sensitivity**:
//! ∂ω̂/∂ω_cz at ω_cz = 0 by central differences (step [`DZ_STEP`]). **Third order**:
//! along random directions, the degree-4 polynomial through the steady currents at
//! t·r, t ∈ {−1, −½, 0, ½, 1}, r the largest magnitude; its t³ and t⁴ terms divided by
//! the rate gain √|det A| are the size, in rad/s at |ω| = r, of what a third- and a
//! fourth-order model would add.
pub mod closed_loop;

use crate::error::{ensure_setting, Context as _, Result};
use crate::kit::mode::RateMode;
use crate::kit::progress::Progress;
use crate::kit::sampling::Sampling;
use crate::kit::seeds::Stream;
pub use crate::kit::stats::Stats;
use crate::kit::study::Checked;
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::file::CoupledModel;
use gyrowheel_estimator::coupled::{AuxRates, CoupledEstimator, ExtendedCoupled};
use gyrowheel_estimator::{PaperEstimator, RateEstimator, Telemetry};
use gyrowheel_gaann::{CheckedSettings, TrainSettings};
use gyrowheel_ratetable::coupled::{
    extend_by_steady_method, ConditionFit, ExtensionSettings, SurfaceSettings,
};
use gyrowheel_ratetable::{run_campaign, CampaignSettings, Grid, Silent, TableRates};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Step of the central difference of ∂ω̂/∂ω_cz, rad/s.
pub const DZ_STEP: f64 = 1e-3;

/// Settings of the study (`assets/range.ron`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RangeSettings {
    /// Today's table rates (about x, y and, for the coupled model, the diagonal).
    pub narrow: TableRates,
    /// The wider table range.
    pub wide: TableRates,
    /// Table rates of the tests with a z component (about z_c, (x_c + z_c)/√2 and
    /// (y_c + z_c)/√2) that calibrate the ω_cz terms.
    pub z_rates: TableRates,
    /// The coupled model's surface fit (also used for the ω_cz terms).
    pub surfaces: SurfaceSettings,
    /// Rate magnitudes |ω| of the sweep, rad/s.
    pub magnitudes: Vec<f64>,
    /// |ω_cz| of the spin-axis sweep, rad/s.
    pub omega_z: Vec<f64>,
    /// Random conditions per cell.
    pub n_eval: usize,
    /// Conditions of the third-order probe.
    pub n_third: usize,
    /// Trainings of the paper's networks per calibration (seeds derived from `seed`).
    pub network_seeds: usize,
    /// The study's seed: the conditions' draws and, derived from it, the trainings' seeds.
    pub seed: u64,
    /// The closed-loop part ([`crate::range_loop`]; off unless `enabled`).
    pub closed_loop: closed_loop::LoopSettings,
}

impl Default for RangeSettings {
    fn default() -> Self {
        RangeSettings {
            narrow: TableRates::default(),
            wide: TableRates::Even {
                count: 21,
                max: 0.2,
            },
            z_rates: TableRates::default(),
            surfaces: SurfaceSettings::default(),
            magnitudes: vec![0.05, 0.075, 0.1, 0.15, 0.2],
            omega_z: vec![0.0, 0.05, 0.1, 0.2],
            n_eval: 300,
            n_third: 100,
            network_seeds: 3,
            seed: 2017,
            closed_loop: closed_loop::LoopSettings::default(),
        }
    }
}

fn check_rates(name: &str, r: &TableRates) -> Result<()> {
    let v = r.values();
    ensure_setting!(
        v.iter().all(|x| x.is_finite()),
        name,
        "`{name}`: every table rate must be finite"
    );
    let mut d: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
    d.sort_unstable();
    d.dedup();
    ensure_setting!(
        d.len() >= 3,
        name,
        "`{name}`: at least 3 distinct table rates (the second-order fit needs 3 per axis)"
    );
    Ok(())
}

impl RangeSettings {
    /// Checks the values once (errors name the parameter): the settings [`Range`]
    /// runs on.
    pub fn check(self) -> Result<Checked<Self>> {
        self.check_values()?;
        Ok(Checked::new(self))
    }

    fn check_values(&self) -> Result<()> {
        check_rates("narrow", &self.narrow)?;
        check_rates("wide", &self.wide)?;
        check_rates("z_rates", &self.z_rates)?;
        ensure_setting!(
            !self.magnitudes.is_empty() && self.magnitudes.len() <= 64,
            "magnitudes",
            "`magnitudes`: 1 to 64 values"
        );
        ensure_setting!(
            self.magnitudes
                .iter()
                .all(|m| m.is_finite() && *m > 0.0 && *m <= 1.0),
            "magnitudes",
            "`magnitudes`: each in (0, 1] rad/s"
        );
        ensure_setting!(
            self.omega_z.len() <= 64
                && self
                    .omega_z
                    .iter()
                    .all(|m| m.is_finite() && *m >= 0.0 && *m <= 1.0),
            "omega_z",
            "`omega_z`: at most 64 values, each in [0, 1] rad/s"
        );
        for (name, n) in [("n_eval", self.n_eval), ("n_third", self.n_third)] {
            ensure_setting!(
                (1..=crate::MAX_CONDITIONS).contains(&n),
                format!("{name}"),
                "`{name}` = {n}: from 1 to {}",
                crate::MAX_CONDITIONS
            );
        }
        ensure_setting!(
            (1..=16).contains(&self.network_seeds),
            "network_seeds",
            "`network_seeds` = {}: from 1 to 16",
            self.network_seeds
        );
        self.closed_loop.check_values()?;
        Ok(())
    }
}

/// One evaluated cell.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Cell {
    /// `magnitude`, `within` (today's sampling: rates uniform in ± the narrow
    /// table's range), `omega_z` or `sensitivity` (|∂ω̂/∂ω_cz|, dimensionless).
    pub part: String,
    /// `narrow` or `wide`.
    pub calibration: String,
    /// `networks`, `coupled` or `coupled+z` (ω_cz given).
    pub estimator: String,
    /// `single-axis` or `both`.
    pub mode: RateMode,
    /// |ω| (magnitude part), or the largest |ω_cx|, |ω_cy| (others), rad/s.
    pub rate: f64,
    /// |ω_cz|, rad/s.
    pub omega_z: f64,
    /// One entry per training seed (networks) or one (coupled), rad/s (the
    /// sensitivity: rad/s per rad/s).
    pub stats: Vec<Stats>,
}

impl Cell {
    /// The smallest and largest over seeds of a statistic.
    pub fn spread(&self, f: impl Fn(&Stats) -> f64) -> (f64, f64) {
        crate::kit::stats::spread(&self.stats, f)
    }
}

/// The third- and fourth-order size, rad/s at |ω| = `rate`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Orders {
    /// `xy` (directions in the x–y plane) or `z` (about the spin axis).
    pub direction: String,
    /// The largest magnitude r of the sweep, rad/s.
    pub rate: f64,
    /// |quadratic term| / gain (for scale).
    pub second: Stats,
    /// |cubic term| / gain over the random directions, rad/s at |ω| = r.
    pub third: Stats,
    /// |quartic term| / gain over the random directions, rad/s at |ω| = r.
    pub fourth: Stats,
}

/// What each calibration found.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Calibration {
    /// The calibration's name (`narrow`, `wide`).
    pub name: String,
    /// The largest table rate of the calibration, rad/s.
    pub rate_max: f64,
    /// Largest RMS residual of the per-condition second-order fit, A.
    pub condition_fit_rms_max: f64,
    /// The coil-constant loss κ (model.md §3) the coupled calibration identified, rad⁻².
    pub kappa_identified: f64,
}

/// The study's results.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RangeStudy {
    /// The file format's name and version (`gyrowheel-range/1`).
    pub format: String,
    /// The crate version that wrote it.
    pub version: String,
    /// The unit's name.
    pub unit: String,
    /// The study's seed.
    pub seed: u64,
    /// Random conditions per cell.
    pub n_eval: usize,
    /// The seeds of the paper's networks' trainings, one per training.
    pub network_seeds: Vec<u64>,
    /// What each calibration found.
    pub calibrations: Vec<Calibration>,
    /// Largest RMS residual of the per-condition ω_cz fit, A.
    pub z_fit_rms_max: f64,
    /// Largest surface residual of the ω_cz coefficients relative to their range.
    pub z_surface_residual_rel_max: f64,
    /// The sweeps' cells: one per (sweep, value, estimator, calibration).
    pub cells: Vec<Cell>,
    /// The second-, third- and fourth-order sizes along random directions.
    pub orders: Vec<Orders>,
    /// The closed-loop part ([`crate::range_loop`]), when run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closed_loop: Option<closed_loop::RangeLoop>,
}

impl RangeStudy {
    /// The cell with these keys.
    pub fn cell(
        &self,
        part: &str,
        calibration: &str,
        estimator: &str,
        mode: RateMode,
        rate: f64,
        omega_z: f64,
    ) -> Option<&Cell> {
        self.cells.iter().find(|c| {
            c.part == part
                && c.calibration == calibration
                && c.estimator == estimator
                && c.mode == mode
                && c.rate == rate
                && c.omega_z == omega_z
        })
    }
}

/// The steady mean currents at a condition with case rate `w`.
fn currents(unit: &Unit, fx: f64, fy: f64, ws: f64, w: Vector3<f64>) -> Result<[f64; 2]> {
    let cond = Condition {
        phi_x: fx,
        phi_y: fy,
        omega_s: ws,
        omega_c: w,
    };
    // the one envelope rule: only conditions inside the unit's envelope
    let s = cond
        .check_for(unit)
        .and_then(|()| steady_state(&unit.truth, &cond))
        .with_context(|| format!("steady state at φx = {fx}, φy = {fy}, ωs = {ws}, ω_c = {w:?}"))?;
    Ok([s.i_x, s.i_y])
}

/// The coupled calibration on the disc grid with `rates` about x, y and the diagonal.
fn coupled_calibration(
    unit: &Unit,
    rates: &TableRates,
    surfaces: &SurfaceSettings,
    name: &str,
) -> Result<(
    Box<CoupledEstimator>,
    Vec<ConditionFit>,
    CoupledModel,
    Calibration,
)> {
    let label = format!("{}-{name}-disc-raw", unit.name);
    let (model, fits, _) =
        crate::kit::recipe::steady_disc_calibration(unit, rates, surfaces, &label)?;
    let est = model.compile(std::path::Path::new(&label))?;
    let cal = Calibration {
        name: name.into(),
        rate_max: rates.values().iter().fold(0.0f64, |a, r| a.max(r.abs())),
        condition_fit_rms_max: fits
            .iter()
            .map(|f| f.residual_rms[0].max(f.residual_rms[1]))
            .fold(0.0, f64::max),
        kappa_identified: model.kappa,
    };
    Ok((est, fits, model, cal))
}

/// The paper's networks on the quadrant grid with `rates` about x and y, one training
/// per seed.
fn networks(
    unit: &Unit,
    rates: &TableRates,
    train: &TrainSettings,
    seeds: &[u64],
    name: &str,
    progress: &dyn Progress,
) -> Result<Vec<PaperEstimator>> {
    let paper = run_campaign(
        unit,
        &Grid::Paper,
        &CampaignSettings {
            rates: rates.clone(),
            ..CampaignSettings::default()
        },
        &Silent,
    )
    .with_context(|| format!("{}: {name} paper-grid campaign", unit.name))?;
    let data = crate::kit::recipe::campaign_data(&paper.fits, &format!("{name} paper grid"));
    // The networks as trained by `train`; the campaign-only accuracy estimate (fold
    // networks that change no network of the model) is not needed here.
    let mut train = train.clone();
    train.accuracy.enabled = false;
    let train = &train.check()?;
    seeds
        .iter()
        .map(|&s| {
            let m = gyrowheel_gaann::train_paper_model(&data, train, s, &Silent)
                .with_context(|| format!("{name} networks, seed {s}"))?;
            progress.inc(1);
            Ok(PaperEstimator::from_model(&m)?)
        })
        .collect()
}

/// One evaluation condition.
#[derive(Debug, Clone, Copy)]
struct Eval {
    fx: f64,
    fy: f64,
    ws: f64,
    w: Vector3<f64>,
    /// 0: the error of ω_cx, 1: of ω_cy, 2: the larger of the two.
    metric: usize,
}

impl Eval {
    fn error(&self, e: (f64, f64)) -> f64 {
        let (dx, dy) = ((e.0 - self.w.x).abs(), (e.1 - self.w.y).abs());
        let d = match self.metric {
            0 => dx,
            1 => dy,
            _ => dx.max(dy),
        };
        if d.is_nan() {
            f64::INFINITY
        } else {
            d
        }
    }
    fn telemetry(&self, i: [f64; 2]) -> Telemetry {
        Telemetry {
            phi_x: self.fx,
            phi_y: self.fy,
            omega_s: self.ws,
            i_x: i[0],
            i_y: i[1],
        }
    }
}

/// The estimators of one sector.
struct Readers<'a> {
    /// (calibration name, networks per seed).
    nets: Vec<(&'a str, &'a [PaperEstimator])>,
    /// (calibration name, coupled estimator, ω_cz correction).
    coupled: Vec<(&'a str, &'a CoupledEstimator, Option<&'a ExtendedCoupled>)>,
}

/// Errors of every estimator at `evals`: (calibration, estimator, per-seed errors).
type Columns = Vec<(String, String, Vec<Vec<f64>>)>;

fn evaluate(unit: &Unit, evals: &[Eval], r: &Readers<'_>) -> Result<Columns> {
    // Per condition, in a fixed order: for each network calibration its seeds, then
    // for each coupled calibration the plain estimate and (if any) the ω_cz one.
    let rows: Vec<Vec<f64>> = evals
        .par_iter()
        .map(|e| -> Result<Vec<f64>> {
            let t = e.telemetry(currents(unit, e.fx, e.fy, e.ws, e.w)?);
            let mut out = Vec::new();
            for (_, nets) in &r.nets {
                for n in nets.iter() {
                    let p = n.estimate(&t);
                    out.push(e.error((p.omega_cx, p.omega_cy)));
                }
            }
            for (_, c, z) in &r.coupled {
                let p = c.estimate(&t);
                out.push(e.error((p.omega_cx, p.omega_cy)));
                if let Some(z) = z {
                    let aux = AuxRates {
                        omega_z: Some(e.w.z),
                        omega_dot: None,
                    };
                    let w = z
                        .estimate_with(&t, &aux)
                        .map_or((f64::NAN, f64::NAN), |p| (p.omega_cx, p.omega_cy));
                    out.push(e.error(w));
                }
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let mut cols: Columns = Vec::new();
    let mut j = 0;
    let take = |j: &mut usize| -> Vec<f64> {
        let v = rows.iter().map(|r| r[*j]).collect();
        *j += 1;
        v
    };
    for (name, nets) in &r.nets {
        let per = (0..nets.len()).map(|_| take(&mut j)).collect();
        cols.push((name.to_string(), "networks".into(), per));
    }
    for (name, _, z) in &r.coupled {
        cols.push((name.to_string(), "coupled".into(), vec![take(&mut j)]));
        if z.is_some() {
            cols.push((name.to_string(), "coupled+z".into(), vec![take(&mut j)]));
        }
    }
    Ok(cols)
}

/// |∂ω̂/∂ω_cz| (the larger of the two axes) at ω_cz = 0 by central differences.
fn sensitivity(unit: &Unit, evals: &[Eval], r: &Readers<'_>) -> Result<Columns> {
    let h = DZ_STEP;
    let rows: Vec<Vec<f64>> = evals
        .par_iter()
        .map(|e| -> Result<Vec<f64>> {
            let at = |dz: f64| -> Result<Telemetry> {
                let w = Vector3::new(e.w.x, e.w.y, dz);
                Ok(e.telemetry(currents(unit, e.fx, e.fy, e.ws, w)?))
            };
            let (tp, tm) = (at(h)?, at(-h)?);
            let d = |p: (f64, f64), m: (f64, f64)| {
                let s = ((p.0 - m.0) / (2.0 * h))
                    .abs()
                    .max(((p.1 - m.1) / (2.0 * h)).abs());
                if s.is_nan() {
                    f64::INFINITY
                } else {
                    s
                }
            };
            let mut out = Vec::new();
            for (_, nets) in &r.nets {
                for n in nets.iter() {
                    let (p, m) = (n.estimate(&tp), n.estimate(&tm));
                    out.push(d((p.omega_cx, p.omega_cy), (m.omega_cx, m.omega_cy)));
                }
            }
            for (_, c, _) in &r.coupled {
                let (p, m) = (c.estimate(&tp), c.estimate(&tm));
                out.push(d((p.omega_cx, p.omega_cy), (m.omega_cx, m.omega_cy)));
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let mut cols: Columns = Vec::new();
    let mut j = 0;
    for (name, nets) in &r.nets {
        let per = (0..nets.len())
            .map(|s| rows.iter().map(|r| r[j + s]).collect())
            .collect();
        j += nets.len();
        cols.push((name.to_string(), "networks".into(), per));
    }
    for (name, _, _) in &r.coupled {
        cols.push((
            name.to_string(),
            "coupled".into(),
            vec![rows.iter().map(|r| r[j]).collect()],
        ));
        j += 1;
    }
    Ok(cols)
}

/// The degree-4 polynomial through f(t) at t = −1, −½, 0, ½, 1: coefficients of
/// t⁰ … t⁴.
pub fn quartic_through(f: [f64; 5]) -> [f64; 5] {
    let [fm1, fmh, f0, fph, fp1] = f;
    // Even part e(t) = c0 + c2 t² + c4 t⁴, odd part o(t) = c1 t + c3 t³.
    let (e1, eh) = (0.5 * (fp1 + fm1), 0.5 * (fph + fmh));
    let (o1, oh) = (0.5 * (fp1 - fm1), 0.5 * (fph - fmh));
    let c0 = f0;
    // c2 + c4 = e1 − c0 and c2/4 + c4/16 = eh − c0.
    let c4 = 4.0 / 3.0 * ((e1 - c0) - 4.0 * (eh - c0));
    let c2 = (e1 - c0) - c4;
    // c1 + c3 = o1 and c1/2 + c3/8 = oh.
    let c3 = 4.0 / 3.0 * (o1 - 2.0 * oh);
    let c1 = o1 - c3;
    [c0, c1, c2, c3, c4]
}

/// The size of the second-, third- and fourth-order terms along random directions at
/// |ω| = `rate`, in rad/s (each term of both currents through the rate gain).
fn orders(
    unit: &Unit,
    coupled: &CoupledEstimator,
    domain: &Sampling,
    n: usize,
    rate: f64,
    seed: u64,
) -> Result<Vec<Orders>> {
    let conds = domain.draw(n, seed);
    let mut out = Vec::new();
    for (di, dir) in ["xy", "z"].into_iter().enumerate() {
        let rows: Vec<[f64; 3]> = conds
            .par_iter()
            .map(|c| -> Result<[f64; 3]> {
                let a = std::f64::consts::PI * c.w_x;
                let d = if di == 0 {
                    Vector3::new(a.cos(), a.sin(), 0.0)
                } else {
                    Vector3::z()
                };
                let mut f = [[0.0; 5]; 2];
                for (k, t) in [-1.0, -0.5, 0.0, 0.5, 1.0].into_iter().enumerate() {
                    let i = currents(unit, c.phi_x, c.phi_y, c.omega_s, d * (t * rate))?;
                    f[0][k] = i[0];
                    f[1][k] = i[1];
                }
                let m = coupled.coefficients(c.phi_x, c.phi_y, c.omega_s).c;
                let g = (m[2] * m[5] - m[4] * m[3]).abs().sqrt();
                let (px, py) = (quartic_through(f[0]), quartic_through(f[1]));
                let size = |j: usize| px[j].abs().max(py[j].abs()) / g;
                Ok([size(2), size(3), size(4)])
            })
            .collect::<Result<_>>()?;
        let col = |j: usize| Stats::plain(&rows.iter().map(|r| r[j]).collect::<Vec<_>>());
        out.push(Orders {
            direction: dir.into(),
            rate,
            second: col(0),
            third: col(1),
            fourth: col(2),
        });
    }
    Ok(out)
}

/// Draws the conditions of one cell: `mode` 0 single-axis at |ω| = `rate`, 1 both at
/// |ω| = `rate`, 2 today's sampling (uniform in ± `rate` per axis, both), 3 today's
/// sampling single-axis; ω_cz = ±`omega_z`, alternating.
fn draws(
    domain: &Sampling,
    n: usize,
    seed: u64,
    mode: usize,
    rate: f64,
    omega_z: f64,
) -> Vec<Eval> {
    let dom = Sampling {
        rate_max: 1.0,
        ..domain.clone()
    };
    dom.draw(n, seed)
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let wz = if k % 2 == 0 { omega_z } else { -omega_z };
            let (w, metric) = match mode {
                0 if k % 2 == 0 => (Vector3::new(rate * c.w_x.signum(), 0.0, 0.0), 0),
                0 => (Vector3::new(0.0, rate * c.w_y.signum(), 0.0), 1),
                1 => {
                    let a = std::f64::consts::PI * c.w_x;
                    (Vector3::new(rate * a.cos(), rate * a.sin(), 0.0), 2)
                }
                3 if k % 2 == 0 => (Vector3::new(rate * c.w_x, 0.0, 0.0), 0),
                3 => (Vector3::new(0.0, rate * c.w_y, 0.0), 1),
                _ => (Vector3::new(rate * c.w_x, rate * c.w_y, 0.0), 2),
            };
            Eval {
                fx: c.phi_x,
                fy: c.phi_y,
                ws: c.omega_s,
                w: Vector3::new(w.x, w.y, wz),
                metric,
            }
        })
        .collect()
}

/// What the study reads: the unit and the training settings of the paper's networks
/// it trains (per calibration, `network_seeds` of them).
pub struct Inputs<'a> {
    /// The unit calibrated and simulated.
    pub unit: &'a Unit,
    /// The training settings of the paper's networks, checked.
    pub train: &'a CheckedSettings,
}

/// Accuracy against the calibrated range ([`crate::kit::study::Study`]):
/// [`RangeSettings`] and [`Inputs`] in, [`RangeStudy`] out.
///
/// Settings are checked once, before anything runs (a full run trains networks per
/// calibration and takes minutes: `cargo xtask range`):
///
/// ```
/// use gyrowheel_studies::kit::study::Study;
/// use gyrowheel_studies::range::{Range, RangeSettings};
///
/// let d = RangeSettings::default();
/// assert!(Range::check(d.clone()).is_ok());
/// let e = Range::check(RangeSettings { magnitudes: vec![], ..d }).unwrap_err();
/// assert_eq!(e.setting_field(), Some("magnitudes"));
/// ```
pub struct Range;

impl crate::kit::study::Study for Range {
    type Settings = RangeSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = RangeStudy;

    fn check(settings: RangeSettings) -> Result<Checked<RangeSettings>> {
        settings.check()
    }

    fn run(
        settings: &Checked<RangeSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<RangeStudy> {
        study(settings, inputs.unit, inputs.train, progress)
    }
}

fn study(
    settings: &RangeSettings,
    unit: &Unit,
    train: &TrainSettings,
    progress: &dyn Progress,
) -> Result<RangeStudy> {
    let nseeds = settings.network_seeds;
    let seeds: Vec<u64> = (0..nseeds as u64)
        .map(|k| Stream::RangeNetworks.seed_at(settings.seed, k))
        .collect();
    let steps = 2 * nseeds as u64 + 4;
    progress.start("range: calibrations", steps);
    let (c_narrow, fits_narrow, mut model_narrow, cal_n) =
        coupled_calibration(unit, &settings.narrow, &settings.surfaces, "narrow")?;
    progress.inc(1);
    let (c_wide, _, _, cal_w) =
        coupled_calibration(unit, &settings.wide, &settings.surfaces, "wide")?;
    progress.inc(1);
    let zfit = extend_by_steady_method(
        &mut model_narrow,
        &fits_narrow,
        &unit.truth,
        &ExtensionSettings {
            omega_z_rates: settings.z_rates.values(),
            omega_z: true,
            rate_derivative: false,
            ..ExtensionSettings::default()
        },
    )?;
    let (z_fit_rms_max, z_rel) = (zfit.omega_z_fit_rms_max, zfit.surface_residual_rel_max);
    let zc = model_narrow.compile_extended(std::path::Path::new(&model_narrow.data))?;
    progress.inc(1);
    let n_narrow = networks(unit, &settings.narrow, train, &seeds, "narrow", progress)?;
    let n_wide = networks(unit, &settings.wide, train, &seeds, "wide", progress)?;
    progress.finish();

    let quadrant = Sampling::of_unit(unit, 1.0);
    let disc = Sampling {
        lambda_max_deg: 360.0,
        ..quadrant.clone()
    };
    let narrow_max = cal_n.rate_max;
    let quad_readers = Readers {
        nets: vec![("narrow", &n_narrow), ("wide", &n_wide)],
        coupled: vec![],
    };
    let disc_readers = Readers {
        nets: vec![],
        coupled: vec![("narrow", &c_narrow, None), ("wide", &c_wide, None)],
    };
    let z_quad = Readers {
        nets: vec![("narrow", &n_narrow)],
        coupled: vec![],
    };
    let z_disc = Readers {
        nets: vec![],
        coupled: vec![("narrow", &c_narrow, Some(&*zc))],
    };
    let mut cells = Vec::new();
    let mut push = |part: &str, mode: RateMode, rate: f64, wz: f64, cols: Columns| {
        for (cal, est, per) in cols {
            cells.push(Cell {
                part: part.into(),
                calibration: cal,
                estimator: est,
                mode,
                rate,
                omega_z: wz,
                stats: per.iter().map(|e| Stats::plain(e)).collect(),
            });
        }
    };
    let n = settings.n_eval;
    let jobs = 2 * (settings.magnitudes.len() + 1) + settings.omega_z.len() + 2;
    progress.start("range: evaluation", jobs as u64);
    // Named streams: sector s (0 quadrant, 1 disc), part p, index i, mode m.
    let stream = |s: u64, p: u64, i: u64, m: u64| (s << 16) + (p << 12) + (i << 4) + m;
    for (mi, mode) in [RateMode::SingleAxis, RateMode::Both]
        .into_iter()
        .enumerate()
    {
        for (s, (dom, rd)) in [(&quadrant, &quad_readers), (&disc, &disc_readers)]
            .into_iter()
            .enumerate()
        {
            let today = if mi == 0 { 3 } else { 2 };
            let ev = draws(
                dom,
                n,
                Stream::RangeConditions.seed_at(settings.seed, stream(s as u64, 0, 0, mi as u64)),
                today,
                narrow_max,
                0.0,
            );
            push("within", mode, narrow_max, 0.0, evaluate(unit, &ev, rd)?);
        }
        progress.inc(1);
        for (ri, &r) in settings.magnitudes.iter().enumerate() {
            for (s, (dom, rd)) in [(&quadrant, &quad_readers), (&disc, &disc_readers)]
                .into_iter()
                .enumerate()
            {
                let seed = Stream::RangeConditions
                    .seed_at(settings.seed, stream(s as u64, 1, ri as u64, mi as u64));
                let ev = draws(dom, n, seed, mi, r, 0.0);
                push("magnitude", mode, r, 0.0, evaluate(unit, &ev, rd)?);
            }
            progress.inc(1);
        }
    }
    for (zi, &wz) in settings.omega_z.iter().enumerate() {
        for (s, (dom, rd)) in [(&quadrant, &z_quad), (&disc, &z_disc)]
            .into_iter()
            .enumerate()
        {
            let seed =
                Stream::RangeConditions.seed_at(settings.seed, stream(s as u64, 2, zi as u64, 1));
            let ev = draws(dom, n, seed, 2, narrow_max, wz);
            push(
                "omega_z",
                RateMode::Both,
                narrow_max,
                wz,
                evaluate(unit, &ev, rd)?,
            );
        }
        progress.inc(1);
    }
    for (s, (dom, rd)) in [(&quadrant, &z_quad), (&disc, &z_disc)]
        .into_iter()
        .enumerate()
    {
        let seed = Stream::RangeConditions.seed_at(settings.seed, stream(s as u64, 3, 0, 1));
        let ev = draws(dom, n, seed, 2, narrow_max, 0.0);
        push(
            "sensitivity",
            RateMode::Both,
            narrow_max,
            0.0,
            sensitivity(unit, &ev, rd)?,
        );
    }
    progress.inc(1);
    let rate_top = settings.magnitudes.iter().fold(0.0f64, |a, &b| a.max(b));
    let orders = orders(
        unit,
        &c_narrow,
        &disc,
        settings.n_third,
        rate_top,
        Stream::RangeConditions.seed_at(settings.seed, stream(1, 4, 0, 0)),
    )?;
    progress.inc(1);
    progress.finish();
    Ok(RangeStudy {
        format: "gyrowheel-range/1".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        unit: unit.name.clone(),
        seed: settings.seed,
        n_eval: n,
        network_seeds: seeds,
        calibrations: vec![cal_n, cal_w],
        z_fit_rms_max,
        z_surface_residual_rel_max: z_rel,
        cells,
        orders,
        closed_loop: part(
            settings,
            unit,
            &quadrant,
            &disc,
            [("narrow", &n_narrow[..]), ("wide", &n_wide[..])],
            [("narrow", &*c_narrow), ("wide", &*c_wide)],
            progress,
        )?,
    })
}

/// The part as [`Range`] runs it (`None` unless
/// `closed_loop.enabled`): the narrow and wide networks in the quadrant, the narrow and
/// wide coupled estimators on the disc.
pub(crate) fn part(
    settings: &RangeSettings,
    unit: &Unit,
    quadrant: &Sampling,
    disc: &Sampling,
    networks: [(&str, &[PaperEstimator]); 2],
    coupled: [(&str, &CoupledEstimator); 2],
    progress: &dyn Progress,
) -> Result<Option<closed_loop::RangeLoop>> {
    if !settings.closed_loop.enabled {
        return Ok(None);
    }
    // Checked with the range study's settings.
    let s = Checked::new(settings.closed_loop.clone());
    let inputs = closed_loop::Inputs {
        unit,
        seed: settings.seed,
        quadrant,
        disc,
        readers: closed_loop::LoopReaders {
            networks: networks.to_vec(),
            coupled: coupled.to_vec(),
        },
    };
    <closed_loop::ClosedLoop as crate::kit::study::Study>::run(&s, &inputs, progress).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gyrowheel_ratetable::{Axis, RawData};

    #[test]
    fn range_settings_check_the_closed_loop_part() {
        let s = RangeSettings {
            closed_loop: closed_loop::LoopSettings {
                n_conditions: 0,
                ..Default::default()
            },
            ..Default::default()
        };
        assert!(s
            .check()
            .unwrap_err()
            .to_string()
            .contains("closed_loop.n_conditions"));
    }

    #[test]
    fn quartic_through_recovers_a_polynomial() {
        let c = [0.3, -1.2, 0.7, 2.5, -0.4];
        let f = [-1.0, -0.5, 0.0, 0.5, 1.0]
            .map(|t: f64| c[0] + c[1] * t + c[2] * t * t + c[3] * t.powi(3) + c[4] * t.powi(4));
        let g = quartic_through(f);
        for k in 0..5 {
            assert!((g[k] - c[k]).abs() < 1e-14, "{k}: {g:?}");
        }
    }

    #[test]
    fn settings_are_checked() {
        assert!(RangeSettings::default().check().is_ok());
        for bad in [
            RangeSettings {
                n_eval: 0,
                ..RangeSettings::default()
            },
            RangeSettings {
                magnitudes: vec![],
                ..RangeSettings::default()
            },
            RangeSettings {
                magnitudes: vec![-0.1],
                ..RangeSettings::default()
            },
            RangeSettings {
                omega_z: vec![f64::NAN],
                ..RangeSettings::default()
            },
            RangeSettings {
                wide: TableRates::List(vec![0.1, 0.1, 0.0]),
                ..RangeSettings::default()
            },
            RangeSettings {
                network_seeds: 0,
                ..RangeSettings::default()
            },
        ] {
            assert!(bad.clone().check().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn steady_currents_are_quadratic_in_omega_z() {
        // The body rates are affine in ω_c (Eqs. 2–4): the held currents are a
        // quadratic in ω_cz too; the per-condition ω_cz fit leaves round-off only.
        let unit = Unit::design();
        let rates = TableRates::default().values();
        let cs = CampaignSettings {
            axes: vec![Axis::X, Axis::Y, Axis::XY],
            ..CampaignSettings::default()
        };
        let p = gyrowheel_ratetable::grid::GridPoint {
            phi_x: 0.03,
            phi_y: -0.02,
            omega_s: 160.0,
        };
        let r = run_campaign(&unit, &Grid::Points(vec![p]), &cs, &Silent).unwrap();
        let raw = RawData {
            path: "t".into(),
            lines: (0..r.raw.len() as u64).collect(),
            rows: r.raw,
        };
        let fit = gyrowheel_ratetable::coupled::fit_conditions(&raw).unwrap()[0];
        let (c, rms) =
            gyrowheel_ratetable::coupled::steady_omega_z_terms(&unit.truth, &fit, &rates).unwrap();
        let scale = fit.model.c[2].abs() * 0.05;
        assert!(rms < 1e-9 * scale, "rms {rms} vs current scale {scale}");
        // ω_cz does enter the currents (it is not a null effect).
        assert!(c[0].abs() + c[1].abs() > 0.0);
        // And the fitted terms predict a test at a larger ω_cz, off the fit's rates.
        let w = Vector3::new(0.02, -0.03, 0.2);
        let i = currents(&unit, p.phi_x, p.phi_y, p.omega_s, w).unwrap();
        let mut e = [0.0; gyrowheel_estimator::coupled::N_EXT];
        e[..8].copy_from_slice(&c);
        let folded = ExtendedCoupled::fold(&fit.model, &e, w.z);
        let pred = folded.currents([w.x, w.y]);
        for k in 0..2 {
            assert!(
                (pred[k] - i[k]).abs() < 1e-9 * scale,
                "{k}: {pred:?} vs {i:?}"
            );
        }
        let back = folded.invert(i).unwrap();
        assert!(
            (back[0] - w.x).abs() < 1e-9 && (back[1] - w.y).abs() < 1e-9,
            "{back:?}"
        );
    }
}
