//! The design unit calibrated from a lab-like campaign beside the clean one (beyond the
//! paper; docs/lab.md): the coupled estimator's calibration (cheap: no training), once
//! from the ideal steady campaign and once from the same campaign with the current
//! noise of a lab's table test (`campaign`'s lab-error model: the noise preset's
//! current channel at a stated dwell per test, seeded), each with its diagnostics
//! (the current noise inferred from the residuals, the mount's yaw), its accuracy
//! estimate with its band (`gyrowheel_ratetable::coupled_accuracy`) and its true
//! worst error over random conditions of the full disc with both rates at once and
//! over the envelope's extremes (`kit::truth::envelope_truth`).
//!
//! Randomness: the lab campaign's current noise on `seed` (ChaCha8, the lab's noise
//! stream), the estimate's bootstrap on `seed`, the evaluation conditions on
//! `seed + 1` (the planner's truth).
use crate::error::Result;
use crate::kit::progress::Progress;
use crate::kit::study::{Checked, Study};
use crate::kit::truth::{envelope_truth, truth, EstimatorKind, Truth};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::RateEstimator;
use gyrowheel_ratetable::coupled::{SurfaceSettings, YawCorrection};
use gyrowheel_ratetable::coupled_accuracy::{calibrate_and_estimate, AccuracySettings};
use gyrowheel_ratetable::lab::{CurrentNoise, LabErrors};
use gyrowheel_ratetable::{
    run_campaign, Axis, CampaignSettings, Grid, RawData, Silent, TableRates,
};
use serde::{Deserialize, Serialize};

/// Settings of the section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabCoupledSettings {
    /// Averaging time per test, s (the noise preset's current channel over it).
    pub dwell: f64,
    /// Seed of the lab campaign's noise and of the estimate's bootstrap.
    pub seed: u64,
    /// Random evaluation conditions (full disc, both rates in ±0.05 rad/s), beside
    /// the envelope's extremes.
    pub n_eval: usize,
    /// Bootstrap draws of the estimate's noise part.
    pub draws: usize,
}

impl Default for LabCoupledSettings {
    fn default() -> Self {
        LabCoupledSettings {
            dwell: 10.0,
            seed: 2017,
            n_eval: 250,
            draws: 4,
        }
    }
}

impl LabCoupledSettings {
    /// The values checked once (the field named): the settings [`LabCoupledStudy::run`]
    /// takes.
    pub fn check(self) -> Result<Checked<LabCoupledSettings>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    fn validate(&self) -> Result<()> {
        crate::error::ensure_setting!(
            self.dwell.is_finite() && self.dwell > 0.0,
            "dwell",
            "lab_coupled: `dwell` {} must be a positive number of seconds",
            self.dwell
        );
        crate::error::ensure_setting!(
            self.n_eval > 0 && self.draws > 0,
            "n_eval",
            "lab_coupled: `n_eval` and `draws` must be at least 1"
        );
        Ok(())
    }
}

/// One calibration of the section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabCoupledRow {
    /// `clean` or `lab`.
    pub campaign: String,
    /// The current noise per test mean configured, A (0 for the clean campaign; at the
    /// lowest spin rate, the noisiest, for the lab one).
    pub sigma_configured: f64,
    /// The current noise inferred from the residuals, A, and its degrees of freedom.
    pub sigma_inferred: f64,
    /// Degrees of freedom of the inferred noise (residuals less fitted coefficients).
    pub dof: usize,
    /// The mount's yaw read from the zero-tilt conditions, rad.
    pub yaw: f64,
    /// κ̂ of the calibration.
    pub kappa: f64,
    /// The true worst error over the evaluation, rad/s.
    pub true_max: f64,
    /// The accuracy estimate and its parts, rad/s.
    pub estimate: f64,
    /// The accuracy estimate's interpolation part (the model's error between grid points), rad/s.
    pub interpolation: f64,
    /// The accuracy estimate's current-noise part, rad/s.
    pub noise: f64,
    /// The accuracy estimate's part from the mount's yaw, rad/s.
    pub yaw_part: f64,
    /// The estimate's band: the true worst error's low end, rad/s.
    pub band_low: f64,
    /// The band's high end, rad/s.
    pub band_high: f64,
    /// The 1σ rate error per condition from the inferred noise, largest, rad/s.
    pub rate_sd_max: f64,
    /// The estimate over the true worst error (not written: it follows from the two).
    #[serde(skip)]
    pub estimate_ratio: f64,
}

/// The section's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabCoupled {
    /// The file format's name and version (`gyrowheel-lab-coupled-1`).
    pub format: String,
    /// The unit's name.
    pub unit: String,
    /// The settings run.
    pub settings: LabCoupledSettings,
    /// The conditions of the disc grid and the tests per condition.
    pub conditions: usize,
    /// The rate-table tests at each condition.
    pub tests_per_condition: usize,
    /// One row per campaign (the clean one, the lab one).
    pub rows: Vec<LabCoupledRow>,
}

/// The true error of an estimator over the truth's runs (both rates): the worst
/// |ω̂ − ω| over the runs and the two rates, and the RMS over them, rad/s.
pub fn true_error<E: RateEstimator + ?Sized>(est: &E, t: &Truth) -> (f64, f64) {
    let (mut worst, mut ss) = (0.0f64, 0.0);
    for r in &t.runs {
        let e = est.estimate(&gyrowheel_estimator::Telemetry {
            phi_x: r[0],
            phi_y: r[1],
            omega_s: r[2],
            i_x: r[5],
            i_y: r[6],
        });
        let (dx, dy) = (e.omega_cx - r[3], e.omega_cy - r[4]);
        worst = worst.max(dx.abs()).max(dy.abs());
        ss += dx * dx + dy * dy;
    }
    (worst, (ss / (2 * t.runs.len()).max(1) as f64).sqrt())
}

/// What the section reads beyond its settings.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// The unit calibrated (it calibrates its own coupled estimator: no estimator is
    /// read).
    pub unit: &'a Unit,
}

/// The coupled calibration from a lab-like campaign beside the clean one:
/// [`LabCoupledSettings`] → [`Checked`] → [`LabCoupledStudy::run`] → [`LabCoupled`].
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::kit::study::Study;
/// use gyrowheel_studies::lab_coupled::{Inputs, LabCoupledSettings, LabCoupledStudy};
///
/// let s = LabCoupledSettings { n_eval: 10, draws: 1, ..LabCoupledSettings::default() };
/// let unit = Unit::design();
/// let out = LabCoupledStudy::run(
///     &LabCoupledStudy::check(s).unwrap(),
///     &Inputs { unit: &unit },
///     &gyrowheel_studies::Silent,
/// )
/// .unwrap();
/// assert_eq!(out.rows.len(), 2); // clean, lab
/// ```
pub struct LabCoupledStudy;

impl Study for LabCoupledStudy {
    type Settings = LabCoupledSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = LabCoupled;

    fn check(settings: LabCoupledSettings) -> Result<Checked<LabCoupledSettings>> {
        settings.check()
    }

    /// Runs the section (no progress is reported: no training, a few campaigns).
    fn run(
        s: &Checked<LabCoupledSettings>,
        inputs: &Inputs<'_>,
        _progress: &dyn Progress,
    ) -> Result<LabCoupled> {
        study(inputs.unit, s)
    }
}

fn study(unit: &Unit, s: &LabCoupledSettings) -> Result<LabCoupled> {
    let mut t = truth(unit, EstimatorKind::Coupled, s.n_eval, 0.05, s.seed + 1)?;
    t.runs.extend_from_slice(&envelope_truth(unit, 0.05)?.runs);
    let surfaces = SurfaceSettings::default();
    let mut rows = Vec::new();
    let (mut conditions, mut tests) = (0, 0);
    for (name, lab) in [
        ("clean", LabErrors::default()),
        (
            "lab",
            LabErrors {
                noise: CurrentNoise::Preset,
                dwell: s.dwell,
                ..LabErrors::default()
            },
        ),
    ] {
        let cs = CampaignSettings {
            rates: TableRates::Even {
                count: 11,
                max: 0.05,
            },
            axes: vec![Axis::X, Axis::Y, Axis::XY],
            seed: s.seed,
            lab,
            ..CampaignSettings::default()
        };
        let camp = run_campaign(unit, &Grid::Disc, &cs, &Silent)?;
        conditions = camp.points.len();
        tests = camp.raw.len() / conditions.max(1);
        let label = format!("{}-{name}", unit.name);
        let raw = RawData {
            path: label.clone().into(),
            lines: Vec::new(),
            rows: camp.raw,
        };
        // as `cargo xtask calibrate` does by default (the yaw corrected above fit's
        // threshold: never on these campaigns, which have no mount errors)
        let out = calibrate_and_estimate(
            &raw,
            &surfaces,
            &label,
            YawCorrection::Auto,
            &AccuracySettings {
                draws: s.draws,
                conditions: s.n_eval,
                seed: s.seed,
            },
        )?;
        let (model, diag, acc) = (&out.calibration.model, &out.diagnostics, &out.accuracy);
        let est = model.compile(std::path::Path::new(&label))?;
        let (worst, _) = true_error(&*est, &t);
        rows.push(LabCoupledRow {
            campaign: name.into(),
            sigma_configured: lab.sigma(unit.envelope.spin_min)?,
            sigma_inferred: diag.sigma_current,
            dof: diag.dof,
            yaw: diag.yaw,
            kappa: model.kappa,
            true_max: worst,
            estimate_ratio: acc.estimate / worst,
            estimate: acc.estimate,
            interpolation: acc.interpolation,
            noise: acc.noise,
            yaw_part: acc.yaw,
            band_low: acc.band.low,
            band_high: acc.band.high,
            rate_sd_max: diag.rate_sd_max,
        });
    }
    Ok(LabCoupled {
        format: "gyrowheel-lab-coupled-1".into(),
        unit: unit.name.clone(),
        settings: *s,
        conditions,
        tests_per_condition: tests,
        rows,
    })
}
