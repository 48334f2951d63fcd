//! The coupled study: both rates at once, over the whole disc.
//!
//! For each unit: a simulated rate-table campaign over the full disc with the table
//! about x_c, y_c and the diagonal (steady method), the coupled calibration, and the
//! paper's networks trained on the quadrant grid and on the disc grid (x and y tests,
//! Eq. 20). Then, on the same random conditions: the linearized Eq. (14), Eq. (18) with
//! *exact* coefficients (fitted by Eq. 20 at the evaluation condition itself: the floor
//! of the paper's model form, free of any network error), the paper's networks
//! (Eq. 28), and the coupled estimator; single-axis rates and both rates at once; the
//! paper's quadrant and the full disc.
use crate::error::Result;
use crate::kit::mode::RateMode;
use crate::kit::progress::Progress;
use crate::kit::recipe::paper_networks;
pub use crate::kit::recipe::steady_disc_calibration;
use crate::kit::sampling::Sampling;
use crate::kit::seeds::Stream;
pub use crate::kit::stats::Stats;
use crate::kit::study::{Checked, UnitEstimators};
use gyrowheel_dynamics::linear::rates_from_currents;
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::{RateEstimator, Telemetry};
use gyrowheel_gaann::CheckedSettings;
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::{run_campaign, CampaignSettings, Grid, Silent, TableRates};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// Settings of the study (`assets/coupled.ron`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudySettings {
    /// Table rates of every test.
    pub rates: TableRates,
    /// The surface fit.
    pub surfaces: SurfaceSettings,
    /// Random conditions per (sector, mode).
    pub n_eval: usize,
    /// The study's seed: the evaluation conditions' draws.
    pub seed: u64,
    /// Also train the comparisons that need networks of their own: the paper's
    /// networks on the disc grid (for the disc cells; the quadrant cells use the
    /// pipeline's, or networks trained on the paper grid for further units) and the
    /// coupled model with GA-ANN coefficients. `false` leaves those columns empty and
    /// costs no training for the pipeline's unit.
    pub networks: bool,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings {
            rates: TableRates::default(),
            surfaces: SurfaceSettings::default(),
            n_eval: 500,
            seed: 2017,
            networks: true,
        }
    }
}

impl StudySettings {
    /// Checks the values once (errors name the parameter): the settings [`Coupled`]
    /// runs on.
    pub fn check(self) -> Result<Checked<Self>> {
        crate::kit::check::check_n_eval(self.n_eval)?;
        Ok(Checked::new(self))
    }
}

/// One (unit, sector, mode) cell of the comparison.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Cell {
    /// The unit's name.
    pub unit: String,
    /// The sector evaluated: `quadrant` (λ ∈ [0°, 90°]) or `disc`.
    pub sector: String,
    /// The rate mode (single-axis or both at once).
    pub mode: RateMode,
    /// Conditions evaluated.
    pub n: usize,
    /// Error of the linearized baseline, Eq. (14) with design values, rad/s.
    pub eq14: Stats,
    /// Error of Eq. (18) with the exact coefficients at each condition, rad/s.
    pub eq18_exact: Stats,
    /// The paper's networks (None: not trained, `networks: false`).
    pub paper_networks: Option<Stats>,
    /// Error of the coupled second-order estimator, rad/s.
    pub coupled: Stats,
    /// The same coupled model with its 12 coefficients learned by the GA-optimized
    /// networks (same scaled targets, same data) instead of Chebyshev surfaces (None:
    /// not trained, `networks: false`).
    pub coupled_ann: Option<Stats>,
}

/// Per unit: what the calibration found.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct UnitSummary {
    /// The unit's name.
    pub unit: String,
    /// Conditions of the disc grid calibrated.
    pub conditions: usize,
    /// The unit's true coil-constant loss κ (model.md §3), rad⁻².
    pub kappa_true: f64,
    /// The κ the calibration identified, rad⁻².
    pub kappa_identified: f64,
    /// Largest RMS residual of the per-condition second-order fit, A.
    pub condition_fit_rms_max: f64,
    /// Largest residual of the coefficient surfaces relative to each coefficient's range.
    pub surface_residual_rel_max: f64,
    /// Wall time (not written: the JSON is bit-identical for a seed).
    #[serde(skip)]
    pub seconds: f64,
}

/// The study's results.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Study {
    /// The file format's name and version (`gyrowheel-coupled/1`).
    pub format: String,
    /// The crate version that wrote it.
    pub version: String,
    /// The study's seed.
    pub seed: u64,
    /// Random conditions per (sector, mode).
    pub n_eval: usize,
    /// The largest table rate, rad/s.
    pub rate_max: f64,
    /// Whether the study trained networks of its own (its `networks` setting).
    pub networks: bool,
    /// What each unit's calibration found.
    pub units: Vec<UnitSummary>,
    /// The comparison's cells, one per (unit, sector, mode).
    pub cells: Vec<Cell>,
    /// The calibrated coupled model of each unit (written as `model-<unit>.ron`).
    #[serde(skip)]
    pub models: Vec<(String, gyrowheel_estimator::coupled::file::CoupledModel)>,
}

/// What the study reads: its units, each with the quadrant networks when they are
/// already trained (the first set of the unit's [`Estimators::paper`](crate::kit::study::Estimators::paper): the pipeline's
/// own, on the same campaign settings, not trained twice), and the training settings of
/// the networks it trains itself.
pub struct Inputs<'a> {
    /// The units, each with its estimators.
    pub units: &'a [UnitEstimators<'a>],
    /// The training settings of the networks the study trains itself, checked.
    pub train: &'a CheckedSettings,
}

/// The coupled study ([`crate::kit::study::Study`]): [`StudySettings`] and [`Inputs`]
/// in, [`Study`] out.
///
/// Settings are checked once, before anything runs (a full run calibrates each unit on
/// the disc and takes minutes: `cargo xtask coupled`):
///
/// ```
/// use gyrowheel_studies::coupled::{Coupled, StudySettings};
/// use gyrowheel_studies::kit::study::Study;
///
/// let ok = Coupled::check(StudySettings { n_eval: 10, ..StudySettings::default() }).unwrap();
/// assert_eq!(ok.n_eval, 10);
/// let e = Coupled::check(StudySettings { n_eval: 0, ..StudySettings::default() }).unwrap_err();
/// assert_eq!(e.setting_field(), Some("n_eval"));
/// ```
pub struct Coupled;

impl crate::kit::study::Study for Coupled {
    type Settings = StudySettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = Study;

    fn check(settings: StudySettings) -> Result<Checked<StudySettings>> {
        settings.check()
    }

    /// Runs the whole study on the inputs' units.
    fn run(
        settings: &Checked<StudySettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<Study> {
        study(settings, inputs.units, inputs.train, progress)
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
    Ok(
        crate::kit::telemetry::exact_coefficients(unit, fx, fy, ws, rates)?
            .coefficients()
            .rates(ix, iy),
    )
}

/// The 12 coupled coefficients × (1 − κ̂ φ²), each learned by one GA-optimized
/// network (the paper's trainer and settings), for the side-by-side with the surfaces.
fn ann_surfaces(
    fits: &[gyrowheel_ratetable::coupled::ConditionFit],
    kappa: f64,
    checked: &CheckedSettings,
    seed: u64,
) -> Result<Vec<gyrowheel_gaann::FittedNetwork>> {
    let inputs = vec![
        fits.iter().map(|f| f.phi_x).collect::<Vec<_>>(),
        fits.iter().map(|f| f.phi_y).collect::<Vec<_>>(),
        fits.iter().map(|f| f.omega_s).collect::<Vec<_>>(),
    ];
    let mut rng = ChaCha12Rng::seed_from_u64(Stream::CoupledSplit.seed(seed));
    let split = gyrowheel_gaann::Split::random(fits.len(), &checked.split, &mut rng)?;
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
                checked,
                &data,
                &split,
                Stream::CoupledNetworks.seed_at(seed, k as u64),
                k,
                &Silent,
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

/// The study on `units_in` with the paper's networks trained by `train`.
fn study(
    settings: &StudySettings,
    units_in: &[UnitEstimators<'_>],
    train: &CheckedSettings,
    progress: &dyn Progress,
) -> Result<Study> {
    let rates = settings.rates.values();
    let rmax = rates.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let mut units = Vec::new();
    let mut cells = Vec::new();
    let mut models = Vec::new();
    // Per unit: campaign, calibration, two networks, evaluation.
    progress.start("coupled", 5 * units_in.len() as u64);
    for (ui, su) in units_in.iter().enumerate() {
        let unit = su.unit;
        let t0 = Instant::now();
        let (model, fits, disc_fits) = steady_disc_calibration(
            unit,
            &settings.rates,
            &settings.surfaces,
            &format!("{}-disc-raw", unit.name),
        )?;
        progress.inc(1);
        let coupled: Box<CoupledEstimator> = model.compile(Path::new("coupled"))?;
        progress.inc(1);
        let ann = if settings.networks {
            Some(ann_surfaces(&fits, model.kappa, train, settings.seed)?)
        } else {
            None
        };
        progress.inc(1);
        let trained_q;
        let est_q = match su.estimators.first_paper().map(|n| n.estimator) {
            Some(e) => Some(e),
            None if !settings.networks => None,
            None => {
                let paper_q = run_campaign(
                    unit,
                    &Grid::Paper,
                    &CampaignSettings {
                        rates: settings.rates.clone(),
                        ..CampaignSettings::default()
                    },
                    &Silent,
                )?;
                trained_q = paper_networks(
                    &paper_q.fits,
                    "paper grid",
                    train,
                    settings.seed,
                    None,
                    &crate::kit::progress::Silent,
                )?;
                Some(&trained_q)
            }
        };
        let est_d = if settings.networks {
            Some(paper_networks(
                &disc_fits,
                "disc grid",
                train,
                settings.seed,
                None,
                &crate::kit::progress::Silent,
            )?)
        } else {
            None
        };
        progress.inc(1);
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
        for (si, (sector, lam_max_deg)) in [("quadrant", 90.0), ("disc", 360.0)]
            .into_iter()
            .enumerate()
        {
            let domain = Sampling {
                lambda_max_deg: lam_max_deg,
                ..Sampling::of_unit(unit, rmax)
            };
            for (mi, mode) in [
                RateMode::SingleAxis,
                RateMode::SingleAxisCross,
                RateMode::Both,
            ]
            .into_iter()
            .enumerate()
            {
                // The one sampler, on a named stream of the study's seed; the
                // single-axis modes turn about x at even and about y at odd indices.
                let stream = (ui as u64) * 16 + (si as u64) * 4 + mi as u64;
                let conds: Vec<(f64, f64, f64, f64, f64, usize)> = domain
                    .draw(
                        settings.n_eval,
                        Stream::CoupledConditions.seed_at(settings.seed, stream),
                    )
                    .iter()
                    .enumerate()
                    .map(|(k, c)| {
                        let (wx, wy) = if mode == RateMode::Both {
                            (c.w_x, c.w_y)
                        } else if k % 2 == 0 {
                            (c.w_x, 0.0)
                        } else {
                            (0.0, c.w_y)
                        };
                        (c.phi_x, c.phi_y, c.omega_s, wx, wy, k % 2)
                    })
                    .collect();
                let paper = if sector == "quadrant" {
                    est_q
                } else {
                    est_d.as_ref()
                };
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
                                (RateMode::SingleAxis, 0) | (RateMode::SingleAxisCross, 1) => dx,
                                (RateMode::SingleAxis, _) | (RateMode::SingleAxisCross, _) => dy,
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
                        let c = coupled.estimate(&t);
                        let p = paper.map_or(f64::NAN, |n| {
                            let p = n.estimate(&t);
                            e((p.omega_cx, p.omega_cy))
                        });
                        let a = ann
                            .as_ref()
                            .map_or(f64::NAN, |a| e(ann_estimate(a, model.kappa, &t)));
                        Ok([
                            e(rates_from_currents(&unit.design, fx, fy, ws, s.i_x, s.i_y)),
                            e(eq18_exact(unit, fx, fy, ws, &rates, s.i_x, s.i_y)?),
                            p,
                            e((c.omega_cx, c.omega_cy)),
                            a,
                        ])
                    })
                    .collect::<Result<_>>()?;
                let col = |j: usize| Stats::plain(&errs.iter().map(|e| e[j]).collect::<Vec<_>>());
                cells.push(Cell {
                    unit: unit.name.clone(),
                    sector: sector.into(),
                    mode,
                    n: conds.len(),
                    eq14: col(0),
                    eq18_exact: col(1),
                    paper_networks: paper.map(|_| col(2)),
                    coupled: col(3),
                    coupled_ann: ann.as_ref().map(|_| col(4)),
                });
            }
        }
        progress.inc(1);
    }
    progress.finish();
    Ok(Study {
        format: "gyrowheel-coupled/1".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: settings.seed,
        n_eval: settings.n_eval,
        rate_max: rmax,
        networks: settings.networks,
        units,
        cells,
        models,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq18_exact_reads_the_axis_turned_about_at_a_grid_rate() {
        // At a table rate of the fit itself, Eq. (18) with the exact coefficients
        // reproduces the rate to the Eq. (20) residual (≪ 1e-6 rad/s at 2°).
        let unit = Unit::design();
        let rates = TableRates::default().values();
        let (fx, fy, ws) = (0.02, 0.02, 157.08);
        let w = rates[7];
        let s = steady_state(
            &unit.truth,
            &Condition {
                phi_x: fx,
                phi_y: fy,
                omega_s: ws,
                omega_c: Vector3::new(w, 0.0, 0.0),
            },
        )
        .unwrap();
        let (ex, _) = eq18_exact(&unit, fx, fy, ws, &rates, s.i_x, s.i_y).unwrap();
        assert!((ex - w).abs() < 1e-6, "{ex} vs {w}");
        assert!(StudySettings {
            n_eval: 0,
            ..StudySettings::default()
        }
        .check()
        .is_err());
        assert!(StudySettings::default().check().is_ok());
    }
}
