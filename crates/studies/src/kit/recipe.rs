//! The recipes every study repeats: a simulated campaign with its progress reported,
//! its fits as the trainer's data, the paper's networks trained on them, and the
//! coupled model of the ideal loop on the disc.
use crate::error::{Context as _, Result};
use crate::kit::progress::Progress;
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_gaann::{CampaignData, TrainSettings};
use gyrowheel_ratetable::{
    run_campaign, Axis, CampaignResult, CampaignSettings, FitRow, Grid, RawData, Silent, TableRates,
};
use std::path::PathBuf;

/// The campaign's fits as the trainer's data (Eq. 20 results → the targets of Eq. 26).
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_ratetable::TableRates;
/// use gyrowheel_studies::kit::recipe::campaign_data;
/// use gyrowheel_studies::kit::telemetry::exact_coefficients;
///
/// let unit = Unit::design();
/// let fits = [
///     exact_coefficients(&unit, 0.0, 0.0, 157.08, &TableRates::default().values()).unwrap(),
///     exact_coefficients(&unit, 0.03, 0.01, 150.0, &TableRates::default().values()).unwrap(),
/// ];
/// let d = campaign_data(&fits, "two conditions");
/// assert_eq!(d.source, "two conditions");
/// assert_eq!((d.phi_x[1], d.omega_s[1]), (0.03, 150.0));
/// assert_eq!((d.k_tx[0], d.delta_rey[1]), (fits[0].k_tx, fits[1].delta_rey));
/// assert_eq!(d.residuals.len(), 2);
/// ```
pub fn campaign_data(fits: &[FitRow], source: &str) -> CampaignData {
    CampaignData {
        source: source.to_string(),
        phi_x: fits.iter().map(|f| f.phi_x).collect(),
        phi_y: fits.iter().map(|f| f.phi_y).collect(),
        omega_s: fits.iter().map(|f| f.omega_s).collect(),
        delta_rex: fits.iter().map(|f| f.delta_rex).collect(),
        delta_rey: fits.iter().map(|f| f.delta_rey).collect(),
        k_tx: fits.iter().map(|f| f.k_tx).collect(),
        k_ty: fits.iter().map(|f| f.k_ty).collect(),
        residuals: fits
            .iter()
            .map(|f| gyrowheel_gaann::FitResidual {
                rms_x: f.rms_x,
                rms_y: f.rms_y,
                n_x: f.n_x,
                n_y: f.n_y,
            })
            .collect(),
    }
}

/// A simulated rate-table campaign (Section 4.2) with its progress reported.
pub fn campaign(
    unit: &Unit,
    grid: &Grid,
    settings: &CampaignSettings,
    progress: &dyn Progress,
) -> Result<CampaignResult> {
    progress.start(
        &format!("campaign ({})", settings.method.name()),
        grid.points().len() as u64,
    );
    let r = gyrowheel_ratetable::run_campaign(unit, grid, settings, progress)?;
    progress.finish();
    Ok(r)
}

/// The closed-loop campaign beside the steady one on `grid` (the closed loop's
/// progress reported).
pub fn compare_methods(
    unit: &Unit,
    grid: &Grid,
    settings: &CampaignSettings,
    progress: &dyn Progress,
) -> Result<gyrowheel_ratetable::MethodComparison> {
    progress.start("closed-loop check", grid.points().len() as u64);
    let r = gyrowheel_ratetable::compare_methods(unit, grid, settings, progress)?;
    progress.finish();
    Ok(r)
}

/// The number of progress steps of one training (four networks, each restart): the
/// trainer reports one step per GA generation and per trainbr epoch.
///
/// ```
/// use gyrowheel_gaann::TrainSettings;
/// use gyrowheel_studies::kit::recipe::training_steps;
/// let mut s = TrainSettings::default();
/// s.ga.generations = 10;
/// s.trainbr.epochs = 20;
/// s.restarts = 3;
/// // Four networks × three restarts × (10 + 20 + 2).
/// assert_eq!(training_steps(&s), 4 * 3 * 32);
/// ```
pub fn training_steps(s: &TrainSettings) -> u64 {
    (s.ga.generations as u64)
        .saturating_add(s.trainbr.epochs)
        .saturating_add(2)
        .saturating_mul(4)
        .saturating_mul(s.restarts.max(1) as u64)
}

/// The paper's networks (Eq. 28) trained by `train` with `seed` on a campaign's
/// `fits` (named `source` in the model): campaign → [`campaign_data`] →
/// `train_paper_model` → `PaperEstimator::from_model`. With `stage`, the training is
/// reported to `progress` as that stage ([`training_steps`] steps); without, silently.
pub fn paper_networks(
    fits: &[FitRow],
    source: &str,
    train: &TrainSettings,
    seed: u64,
    stage: Option<&str>,
    progress: &dyn Progress,
) -> Result<PaperEstimator> {
    let data = campaign_data(fits, source);
    if let Some(stage) = stage {
        progress.start(stage, training_steps(train));
    }
    let model = gyrowheel_gaann::train_paper_model(&data, &train.check()?, seed, progress);
    if stage.is_some() {
        progress.finish();
    }
    Ok(PaperEstimator::from_model(&model?)?)
}

/// The coupled model of `unit` from the ideal loop: a steady campaign (model.md §6) on
/// the disc grid with tests about x_c, y_c and the 45° diagonal at `rates`, fitted per
/// condition and by `surfaces` (docs/coupled.md), extended by the ω_cz and ω̇_c terms
/// of the same ideal loop (`ExtensionSettings::default()`, docs/coupled.md). `label`
/// names the campaign's rows in the model file and in messages. Returns the model, its per-condition fits and the
/// campaign's Eq. (20) fits (what the paper's networks train on).
pub fn steady_disc_calibration(
    unit: &Unit,
    rates: &TableRates,
    surfaces: &gyrowheel_ratetable::coupled::SurfaceSettings,
    label: &str,
) -> Result<(
    gyrowheel_estimator::coupled::file::CoupledModel,
    Vec<gyrowheel_ratetable::coupled::ConditionFit>,
    Vec<gyrowheel_ratetable::FitRow>,
)> {
    let cs = CampaignSettings {
        rates: rates.clone(),
        axes: vec![Axis::X, Axis::Y, Axis::XY],
        ..CampaignSettings::default()
    };
    let disc = run_campaign(unit, &Grid::Disc, &cs, &Silent)
        .with_context(|| format!("{label}: steady disc campaign"))?;
    let raw = RawData {
        path: PathBuf::from(label),
        lines: Vec::new(),
        rows: disc.raw,
    };
    let (mut model, fits) = gyrowheel_ratetable::coupled::calibrate(&raw, surfaces, label)?;
    gyrowheel_ratetable::coupled::extend_by_steady_method(
        &mut model,
        &fits,
        &unit.truth,
        &gyrowheel_ratetable::coupled::ExtensionSettings::default(),
    )
    .with_context(|| format!("{label}: omega_z and omega-dot terms"))?;
    Ok((model, fits, disc.fits))
}
