//! The GyroWheel's datasheet: the rate sensor characterized as gyro engineers do (the
//! test-report form of IEEE Std 952-1997 and IEEE Std 1554-2005, and IEEE Std 813-1988
//! for a dynamically tuned gyro where it fits; docs/datasheet.md), for one unit and one
//! estimator (the paper's networks, the coupled estimator, or Eq. (18) with the unit's
//! exact Eq. (20) coefficients).
//!
//! Every figure is computed here, in memory; the report renders it.
//!
//! * **Scale factor** over the rated range ±`range`: the estimate of each axis from the
//!   unit's true steady state (Eqs. 2–9 solved for the periodic state, the coil
//!   currents read through the converter: clipped at ±`current_full_scale`), fitted by
//!   least squares, o = b + S ω. Nonlinearity: the largest residual over S·range (ppm of
//!   full scale); asymmetry: (S₊ − S₋)/S of the fits over [0, range] and [−range, 0]
//!   (ppm). The curve continues past the range to `past_range`·range, where the
//!   converter clips (the rate at which a coil current reaches full scale is reported).
//! * **Cross-axis sensitivity** S_yx = ∂ω̂_y/∂ω_x and S_xy, and the sensing axes'
//!   misalignment m_x = atan2(S_yx, S_xx), m_y = atan2(−S_xy, S_yy) (a pure rotation α of
//!   both axes gives m_x = m_y = α), non-orthogonality m_x − m_y.
//! * **A second way** to the scale factor and cross-axis figures: the closed loop
//!   (`gyrowheel-ratetable`'s `Simulation`, the sensor model, spin-period means of the
//!   read currents) holding ±range and 0 on each axis, against the steady state's
//!   two-point figures at the same rates; repeated over `seeds` noise seeds, it gives
//!   the run-to-run repeatability of scale factor and bias.
//! * **Bias over the envelope**: the steady-state estimate at rest (and the two-point
//!   scale factor) at every tilt of `tilts` × spin rate of `spins`.
//! * **Unit-to-unit spread**: `units` units drawn about the unit (`deviation`, the Monte
//!   Carlo's uniform relative deviations of the 11 parameters), each calibrated on its
//!   own ([`UnitCalibration`], [`Recalibration`]: its own campaign and estimator):
//!   scale factor, bias and cross-axis over the fleet, and over units and seeds; apart,
//!   the same units read by the unit's estimator (the uncalibrated-unit sensitivity).
//! * **Dynamics**: the gyro study ([`crate::kit::gyro`]) with the one estimator and one
//!   filter: −3 dB bandwidth relative to the low-frequency gain (bisected), group delay
//!   against frequency and at DC, step response.
//! * **Noise**: a static closed-loop run of `allan_seconds`, one estimate per spin
//!   period, its overlapping Allan deviation and the five IEEE 952 Annex C terms
//!   ([`crate::kit::noise_terms::analyse`]), and its Welch PSD.
//!
//! Seeds: one named stream per purpose ([`Stream`]) of the master seed.
use crate::allan::AllanSettings;
use crate::error::{ensure_input, ensure_setting, ensure_solve, Context as _, Result, StudyError};
use crate::kit::grid::DiscGrid;
use crate::kit::gyro::{self, ChannelResult, Estimator, Filter, GyroSettings};
use crate::kit::noise_terms::{analyse, Analysis};
use crate::kit::progress::Progress;
use crate::kit::study::{Checked, Estimators, Study};
use gyrowheel_dynamics::steady::{steady_state_with, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_gaann::TrainSettings;
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::sim::{
    run_rng, ClosedLoopSettings, Segment, SensorModel, Sensors, Simulation,
};
use gyrowheel_ratetable::{run_campaign, Axis, CampaignSettings, Grid, GridPoint, RawData, Silent};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::path::PathBuf;

/// The named seed streams of the datasheet (each derived from the master seed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The static closed-loop run of the noise terms.
    Allan = 0xDA7A_0001,
    /// The closed-loop scale-factor runs, one per repeat seed.
    Repeat = 0xDA7A_0002,
    /// The deviations of the units of the unit-to-unit spread.
    Units = 0xDA7A_0003,
    /// The gyro study's runs (frequency response, step).
    Dynamic = 0xDA7A_0004,
    /// The training of each unit's own networks (one sub-stream per unit).
    Training = 0xDA7A_0005,
}

impl Stream {
    /// The stream's seed of the master seed `seed`.
    pub fn seed(self, seed: u64) -> u64 {
        crate::kit::seeds::derive(seed, self as u64)
    }
}

/// The datasheet's settings as read (`assets/datasheet.ron`), unchecked: every field
/// is optional. [`DatasheetSettings::check`] turns them into [`Checked`] once, at the
/// door; the study takes only the checked form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DatasheetSettings {
    /// The test condition: tilt φ (rad), its direction λ (rad), spin rate ωs (rad/s).
    pub tilt: f64,
    /// The test condition's tilt direction λ, rad.
    pub lambda: f64,
    /// The test condition's spin rate ωs, rad/s.
    pub omega_s: f64,
    /// The sensor model (docs/noise.md §1) of the closed-loop runs.
    pub sensors: SensorModel,
    /// The coil-current converter's full scale, A (the preset's 12-bit ADC over ±2 A).
    pub current_full_scale: f64,
    /// The rated range ±range, rad/s, and the points of the scale-factor curve over it
    /// (odd: 0 is one of them).
    pub range: f64,
    /// Points of the scale-factor curve over ±range (odd: 0 is one of them).
    pub rate_points: usize,
    /// The curve continues to ±past_range·range (≥ 1) in `past_points` more points a
    /// side.
    pub past_range: f64,
    /// Points a side of the curve past the range.
    pub past_points: usize,
    /// Quadrature points per spin period of the steady states.
    pub quadrature: usize,
    /// Bias over the envelope: tilts, degrees, and spin rates, rad/s (at λ).
    pub tilts_deg: Vec<f64>,
    /// Bias over the envelope: the spin rates, rad/s.
    pub spins: Vec<f64>,
    /// Unit-to-unit spread: units drawn, and the largest relative deviation of each
    /// parameter (uniform in ±deviation).
    pub units: usize,
    /// The largest relative deviation of each parameter (uniform in ±deviation; 0.1 = ±10 %).
    pub deviation: f64,
    /// How each unit of the unit-to-unit spread is calibrated on its own.
    pub recalibration: Recalibration,
    /// Closed-loop runs: RK4 steps per spin period, settling before each level (spin
    /// periods), spin periods averaged per level, and the repeat seeds.
    pub steps_per_period: usize,
    /// Closed-loop runs: settling before each level, spin periods.
    pub settle_periods: usize,
    /// Closed-loop runs: spin periods averaged per level.
    pub average_periods: usize,
    /// Closed-loop runs: the number of repeat seeds (each a run of the `Repeat` stream).
    pub seeds: usize,
    /// The static run of the noise terms, s.
    pub allan_seconds: f64,
    /// The dynamics: run the gyro study (frequency response, group delay, step) with
    /// this filter, these sine and step settings; `dynamic: false` leaves the rows out.
    pub dynamic: bool,
    /// The causal filter of the dynamics rows' channel.
    pub filter: Filter,
    /// The sine (frequency-response) tests of the dynamics rows.
    pub sine: gyro::SineSettings,
    /// The step tests of the dynamics rows.
    pub step: gyro::StepSettings,
    /// The datasheet's master seed (every named stream, [`Stream`], derives from it).
    pub seed: u64,
}

impl Default for DatasheetSettings {
    fn default() -> Self {
        DatasheetSettings {
            tilt: 2f64.to_radians(),
            lambda: 30f64.to_radians(),
            omega_s: 157.08,
            sensors: crate::kit::telemetry::preset(),
            current_full_scale: 2.0,
            range: 0.05,
            rate_points: 21,
            past_range: 3.0,
            past_points: 8,
            quadrature: 64,
            tilts_deg: vec![0.5, 1.0, 2.0, 3.0, 4.0],
            spins: vec![133.52, 157.08, 180.64],
            units: 20,
            deviation: 0.05,
            recalibration: Recalibration::default(),
            steps_per_period: 512,
            settle_periods: 60,
            average_periods: 50,
            seeds: 3,
            allan_seconds: 300.0,
            dynamic: true,
            filter: Filter::MovingAverage,
            sine: gyro::SineSettings {
                frequencies: vec![0.2, 0.5, 2.0, 5.0, 10.0, 15.0],
                amplitude: 0.02,
                settle: 0.5,
                fit_seconds: 0.5,
                min_periods: 1,
                ..Default::default()
            },
            step: gyro::StepSettings::default(),
            seed: 2017,
        }
    }
}

impl DatasheetSettings {
    /// A reduced configuration (seconds in release): coarse curves, 3 units, 2 seeds, a
    /// 20 s static run, two sine frequencies and no bisection to speak of.
    pub fn reduced() -> DatasheetSettings {
        DatasheetSettings {
            rate_points: 9,
            past_points: 4,
            quadrature: 32,
            tilts_deg: vec![1.0, 3.0],
            spins: vec![133.52, 180.64],
            units: 3,
            recalibration: Recalibration::reduced(),
            steps_per_period: 128,
            settle_periods: 40,
            average_periods: 20,
            seeds: 2,
            allan_seconds: 20.0,
            sine: gyro::SineSettings {
                frequencies: vec![0.2, 0.5, 15.0, 30.0],
                amplitude: 0.02,
                settle: 0.3,
                fit_seconds: 0.3,
                min_periods: 1,
                bandwidth_tolerance: 2.0,
                delay_step: 0.05,
            },
            step: gyro::StepSettings {
                duration: 0.5,
                tail: 0.2,
                ..Default::default()
            },
            ..DatasheetSettings::default()
        }
    }

    /// Checks every value once (errors name the parameter): the settings
    /// [`DatasheetStudy::run`] takes.
    pub fn check(self) -> Result<Checked<DatasheetSettings>> {
        let p = "datasheet";
        let pos = |name: &str, v: f64| -> Result<()> {
            ensure_setting!(
                v.is_finite() && v > 0.0,
                name,
                "{p}: `{name}` = {v}: must be a positive number"
            );
            Ok(())
        };
        ensure_setting!(
            self.tilt.is_finite() && (0.0..=0.1).contains(&self.tilt),
            "tilt",
            "{p}: `tilt` = {} rad: expected 0 … 0.1 rad (radians, not degrees)",
            self.tilt
        );
        ensure_setting!(
            self.lambda.is_finite(),
            "lambda",
            "{p}: `lambda` must be finite"
        );
        pos("omega_s", self.omega_s)?;
        pos("current_full_scale", self.current_full_scale)?;
        pos("range", self.range)?;
        ensure_setting!(
            self.range <= 1.0,
            "range",
            "{p}: `range` = {} rad/s: at most 1 rad/s",
            self.range
        );
        ensure_setting!(
            self.rate_points >= 5 && self.rate_points % 2 == 1 && self.rate_points <= 1001,
            "rate_points",
            "{p}: `rate_points` = {}: an odd number in 5 … 1001",
            self.rate_points
        );
        ensure_setting!(
            self.past_range.is_finite() && (1.0..=20.0).contains(&self.past_range),
            "past_range",
            "{p}: `past_range` = {}: expected 1 … 20",
            self.past_range
        );
        ensure_setting!(
            self.past_points <= 1000,
            "past_points",
            "{p}: `past_points` = {}: at most 1000",
            self.past_points
        );
        ensure_setting!(
            (8..=4096).contains(&self.quadrature),
            "quadrature",
            "{p}: `quadrature` = {}: must be in 8 … 4096",
            self.quadrature
        );
        ensure_setting!(
            !self.tilts_deg.is_empty(),
            "tilts_deg",
            "{p}: `tilts_deg` is empty"
        );
        for &t in &self.tilts_deg {
            ensure_setting!(
                t.is_finite() && t > 0.0 && t <= 5.0,
                "tilts_deg",
                "{p}: `tilts_deg` holds {t}: each tilt in (0, 5] degrees"
            );
        }
        ensure_setting!(!self.spins.is_empty(), "spins", "{p}: `spins` is empty");
        for &w in &self.spins {
            pos("spins", w)?;
        }
        ensure_setting!(
            self.units <= crate::MAX_UNITS,
            "units",
            "{p}: `units` = {}: at most {}",
            self.units,
            crate::MAX_UNITS
        );
        ensure_setting!(
            self.deviation.is_finite() && (0.0..=0.5).contains(&self.deviation),
            "deviation",
            "{p}: `deviation` = {}: expected 0 … 0.5",
            self.deviation
        );
        ensure_setting!(
            (16..=65536).contains(&self.steps_per_period),
            "steps_per_period",
            "{p}: `steps_per_period` = {}: must be in 16 … 65536",
            self.steps_per_period
        );
        ensure_setting!(
            (1..=100_000).contains(&self.settle_periods),
            "settle_periods",
            "{p}: `settle_periods` = {}: 1 … 100000",
            self.settle_periods
        );
        ensure_setting!(
            (1..=100_000).contains(&self.average_periods),
            "average_periods",
            "{p}: `average_periods` = {}: 1 … 100000",
            self.average_periods
        );
        ensure_setting!(
            (1..=100).contains(&self.seeds),
            "seeds",
            "{p}: `seeds` = {}: 1 … 100",
            self.seeds
        );
        ensure_setting!(
            self.allan_seconds.is_finite() && self.allan_seconds > 0.0 && self.allan_seconds <= 1e5,
            "allan_seconds",
            "{p}: `allan_seconds` = {}: expected 0 < seconds ≤ 1e5",
            self.allan_seconds
        );
        crate::kit::check::check_sensors(p, &self.sensors)?;
        self.recalibration.check()?;
        let checked = Checked::new(self);
        if checked.dynamic {
            checked
                .gyro_settings()
                .check()
                .context("datasheet: the dynamics' settings (`filter`, `sine`, `step`)")?;
        }
        Ok(checked)
    }
}

/// How each unit of the unit-to-unit spread is calibrated on its own (its own
/// campaign and estimator, as the paper calibrates each unit): the campaign's grid
/// about the test condition, the overrides of the paper's training (the networks of
/// each unit), and the coupled estimator's surfaces. Every field is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Recalibration {
    /// The calibration grid (tilt magnitudes in degrees with 0 once, directions λ over
    /// 360°, spin rates in rad/s): each unit's steady campaign runs on it.
    pub grid: DiscGrid,
    /// Quadrature points per spin period of the campaign's steady states.
    pub steady_points: usize,
    /// The paper's networks: restarts per network, GA generations and trainbr epochs
    /// in place of the training settings' (None keeps theirs).
    pub restarts: Option<usize>,
    /// GA generations in place of the training settings' (None keeps theirs).
    pub ga_generations: Option<usize>,
    /// trainbr epochs in place of the training settings' (None keeps theirs).
    pub trainbr_epochs: Option<u64>,
    /// The coupled estimator's surfaces (docs/coupled.md), fitted on the grid.
    pub surfaces: SurfaceSettings,
}

impl Default for Recalibration {
    fn default() -> Self {
        Recalibration {
            grid: DiscGrid::default(),
            steady_points: 64,
            restarts: None,
            ga_generations: None,
            trainbr_epochs: None,
            surfaces: SurfaceSettings::default(),
        }
    }
}

impl Recalibration {
    /// The reduced calibration (seconds per unit): 111 conditions (tilts 0, 1, 2, 3°
    /// in 12 directions at 3 spin rates), one training per network with 10 GA
    /// generations and 300 trainbr epochs, surfaces of degree 5 in (x, y) and 2 in ωs.
    pub fn reduced() -> Recalibration {
        Recalibration {
            grid: DiscGrid {
                tilts_deg: vec![0.0, 1.0, 2.0, 3.0],
                directions: 12,
                spin_rates: vec![133.52, 157.08, 180.64],
            },
            steady_points: 32,
            restarts: Some(1),
            ga_generations: Some(10),
            trainbr_epochs: Some(300),
            surfaces: SurfaceSettings {
                deg_xy: 5,
                deg_z: 2,
                kappa_scaling: true,
            },
        }
    }

    /// Errors name `recalibration.<field>`.
    fn check(&self) -> Result<()> {
        let p = "datasheet";
        crate::kit::grid::check(&self.grid, &self.surfaces)
            .context("datasheet: `recalibration`")?;
        ensure_setting!(
            (8..=4096).contains(&self.steady_points),
            "recalibration.steady_points",
            "{p}: `recalibration.steady_points` = {}: must be in 8 … 4096",
            self.steady_points
        );
        ensure_setting!(
            self.restarts.is_none_or(|r| (1..=64).contains(&r)),
            "recalibration.restarts",
            "{p}: `recalibration.restarts` = {:?}: 1 … 64",
            self.restarts
        );
        ensure_setting!(
            self.ga_generations.is_none_or(|g| g <= 100_000),
            "recalibration.ga_generations",
            "{p}: `recalibration.ga_generations` = {:?}: at most 100000",
            self.ga_generations
        );
        ensure_setting!(
            self.trainbr_epochs
                .is_none_or(|e| (1..=1_000_000).contains(&e)),
            "recalibration.trainbr_epochs",
            "{p}: `recalibration.trainbr_epochs` = {:?}: 1 … 1000000",
            self.trainbr_epochs
        );
        Ok(())
    }

    /// The training settings of each unit's networks: `train` with the overrides.
    pub fn train(&self, train: &TrainSettings) -> TrainSettings {
        let mut t = train.clone();
        if let Some(r) = self.restarts {
            t.restarts = r;
        }
        if let Some(g) = self.ga_generations {
            t.ga.generations = g;
        }
        if let Some(e) = self.trainbr_epochs {
            t.trainbr.epochs = e;
        }
        t
    }

    /// Whether the paper's training is reduced from the settings given.
    pub fn reduces_training(&self) -> bool {
        self.restarts.is_some() || self.ga_generations.is_some() || self.trainbr_epochs.is_some()
    }
}

/// How each unit of the unit-to-unit spread gets its own estimator (the datasheet's
/// estimator is calibrated on the datasheet's unit; each other unit is calibrated on
/// itself, the same way).
#[derive(Debug, Clone, Copy)]
pub enum UnitCalibration<'a> {
    /// Eq. (18) with the unit's own exact Eq. (20) coefficients at the test condition.
    Exact,
    /// The paper's networks (Eq. 28) trained on the unit's own steady campaign over
    /// [`Recalibration::grid`] with these training settings (and the overrides of
    /// [`Recalibration`]).
    Paper(&'a TrainSettings),
    /// The coupled estimator fitted on the unit's own steady campaign (tests about x_c,
    /// y_c and the 45° diagonal) over [`Recalibration::grid`] with
    /// [`Recalibration::surfaces`]. The ω_cz and ω̇_c terms are not fitted: the
    /// repeatability's tests hold a rate about x or y (ω_cz = 0, ω̇_c = 0).
    Coupled,
}

impl UnitCalibration<'_> {
    /// The calibration's name in the datasheet.
    pub fn name(&self) -> &'static str {
        match self {
            UnitCalibration::Exact => "eq18-exact",
            UnitCalibration::Paper(_) => "paper",
            UnitCalibration::Coupled => "coupled",
        }
    }
}

/// One unit's own estimator (owned; borrowed as an [`Estimator`]).
enum Calibrated {
    Exact(gyrowheel_estimator::Coefficients),
    Paper(Box<PaperEstimator>),
    Coupled(Box<CoupledEstimator>),
}

impl Calibrated {
    fn estimator(&self) -> Estimator<'_> {
        match self {
            Calibrated::Exact(c) => Estimator::Exact(*c),
            Calibrated::Paper(e) => Estimator::Paper(e),
            Calibrated::Coupled(e) => Estimator::Coupled(e),
        }
    }
}

/// Calibrates `unit` on itself the way `how` says (`index` names the unit and picks
/// its training sub-stream).
fn calibrate_unit(
    unit: &Unit,
    index: usize,
    how: UnitCalibration<'_>,
    s: &Checked<DatasheetSettings>,
) -> Result<Calibrated> {
    let st = s.get();
    let r = &st.recalibration;
    let p = s.point();
    let name = &unit.name;
    match how {
        UnitCalibration::Exact => {
            let c = crate::kit::telemetry::exact_coefficients(
                unit,
                p.phi_x,
                p.phi_y,
                p.omega_s,
                &gyrowheel_ratetable::TableRates::default().values(),
            )
            .with_context(|| format!("datasheet: unit {name}: exact coefficients"))?;
            Ok(Calibrated::Exact(c.coefficients()))
        }
        UnitCalibration::Paper(train) => {
            let cs = CampaignSettings {
                steady_points: r.steady_points,
                ..CampaignSettings::default()
            };
            let camp = run_campaign(unit, &Grid::Points(r.grid.points()), &cs, &Silent)
                .with_context(|| format!("datasheet: unit {name}: campaign"))?;
            let data = crate::kit::recipe::campaign_data(&camp.fits, &format!("{name}: campaign"));
            let seed = crate::kit::seeds::derive(Stream::Training.seed(st.seed), index as u64);
            let checked = r.train(train).check().with_context(|| {
                format!("datasheet: unit {name}: the recalibration's training settings")
            })?;
            let model = gyrowheel_gaann::train_paper_model(&data, &checked, seed, &Silent)
                .with_context(|| format!("datasheet: unit {name}: training"))?;
            let e = PaperEstimator::from_model(&model)
                .with_context(|| format!("datasheet: unit {name}: networks"))?;
            Ok(Calibrated::Paper(Box::new(e)))
        }
        UnitCalibration::Coupled => {
            let cs = CampaignSettings {
                steady_points: r.steady_points,
                axes: vec![Axis::X, Axis::Y, Axis::XY],
                ..CampaignSettings::default()
            };
            let camp = run_campaign(unit, &Grid::Points(r.grid.points()), &cs, &Silent)
                .with_context(|| format!("datasheet: unit {name}: coupled campaign"))?;
            let label = format!("{name}: coupled campaign");
            let raw = RawData {
                path: PathBuf::from(&label),
                lines: Vec::new(),
                rows: camp.raw,
            };
            let (model, _) = gyrowheel_ratetable::coupled::calibrate(&raw, &r.surfaces, &label)
                .with_context(|| format!("datasheet: unit {name}: coupled calibration"))?;
            let e = model
                .compile(std::path::Path::new(&label))
                .with_context(|| format!("datasheet: unit {name}: coupled model"))?;
            Ok(Calibrated::Coupled(e))
        }
    }
}

/// What the datasheet derives from its checked settings.
impl Checked<DatasheetSettings> {
    /// The checked values.
    pub fn get(&self) -> &DatasheetSettings {
        self.settings()
    }

    /// The test condition.
    pub fn point(&self) -> GridPoint {
        let s = self.settings();
        GridPoint {
            phi_x: s.tilt * s.lambda.cos(),
            phi_y: s.tilt * s.lambda.sin(),
            omega_s: s.omega_s,
        }
    }

    /// The gyro study's settings for the dynamics rows.
    pub fn gyro_settings(&self) -> GyroSettings {
        let s = self.settings();
        GyroSettings {
            tilt: s.tilt,
            lambda: s.lambda,
            omega_s: s.omega_s,
            sensors: s.sensors,
            steps_per_period: s.steps_per_period,
            settle_periods: 12,
            decimation: (s.steps_per_period / 32).max(1),
            filters: vec![s.filter],
            sine: s.sine.clone(),
            step: s.step.clone(),
            slew: gyro::SlewSettings {
                rest: 0.1,
                acceleration: (0.01, -0.01),
                accelerate: 0.2,
                coast: 0.1,
                after: 0.1,
            },
            networks: false,
            ga_generations: None,
            coupled: false,
            seed: Stream::Dynamic.seed(s.seed),
        }
    }
}

/// A least-squares line o = intercept + slope·x.
fn line(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let slope = sxy / sxx;
    (my - slope * mx, slope)
}

/// One point of a scale-factor curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// The input rate about the axis, rad/s.
    pub rate: f64,
    /// The estimate about the axis and about the other axis, rad/s.
    pub output: f64,
    /// The estimate about the other axis, rad/s.
    pub cross: f64,
    /// The true coil currents (x, y), A, before the converter.
    pub current: (f64, f64),
    /// A current past the converter's full scale (read clipped).
    pub clipped: bool,
    /// The scale-factor error here, (estimate − S·rate − b) / (S·range): a fraction
    /// of full scale (not written: it follows from the curve and the fit).
    #[serde(skip)]
    pub error_fs: f64,
    /// The estimate about the other axis over the range: a fraction of full scale
    /// (not written: it follows from `cross`).
    #[serde(skip)]
    pub cross_fs: f64,
}

/// The scale-factor figures of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaleFactor {
    /// `x` or `y`.
    pub axis: String,
    /// The least-squares scale factor S over the range (estimate per input, 1 ideal).
    pub scale_factor: f64,
    /// (S − 1), ppm.
    pub scale_factor_error_ppm: f64,
    /// The fit's intercept, rad/s (the bias at the condition).
    pub bias: f64,
    /// Largest residual over S·range, ppm of full scale.
    pub nonlinearity_ppm: f64,
    /// (S₊ − S₋)/S, ppm.
    pub asymmetry_ppm: f64,
    /// The cross-axis sensitivity: the other axis' estimate per input (LS slope).
    pub cross_axis: f64,
    /// The rate at which a coil current reaches the converter's full scale (from the
    /// currents' line over the range), rad/s.
    pub clip_rate: f64,
    /// The two-point figures at ±range (the closed-loop check's definition).
    pub two_point: f64,
    /// The two-point cross-axis slope at ±range (the other axis' estimate per input).
    pub two_point_cross: f64,
    /// The curve over the range and past it.
    pub curve: Vec<CurvePoint>,
    /// The smallest |rate| of the curve read clipped, rad/s (`None`: none is; not
    /// written: it follows from the curve).
    #[serde(skip)]
    pub first_clipped: Option<f64>,
}

/// Misalignment of the sensing axes, rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Misalignment {
    /// m_x = atan2(S_yx, S_xx), m_y = atan2(−S_xy, S_yy).
    pub x: f64,
    /// m_y = atan2(−S_xy, S_yy), rad.
    pub y: f64,
    /// m_x − m_y.
    pub non_orthogonality: f64,
}

/// The closed loop at ±range and 0 about each axis for one seed (the second way, and
/// the run-to-run repeatability).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopCheck {
    /// The seed of the runs (of the `Repeat` stream).
    pub seed: u64,
    /// Two-point scale factor (mean at +range − mean at −range)/(2·range), per axis.
    pub scale_factor: [f64; 2],
    /// The other axis' two-point slope, per axis.
    pub cross_axis: [f64; 2],
    /// The mean estimate at rest, per axis (x from the x run, y from the y run), rad/s.
    pub bias: [f64; 2],
}

/// Bias and scale factor at one envelope condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvelopePoint {
    /// Tilt φ (rad), spin rate ωs (rad/s).
    pub tilt: f64,
    /// The spin rate ωs, rad/s.
    pub omega_s: f64,
    /// The estimate at rest (x, y), rad/s.
    pub bias: (f64, f64),
    /// Two-point scale factors at ±range (x, y).
    pub scale_factor: (f64, f64),
}

/// Spread of a set of values: mean, standard deviation (n − 1), min, max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (n − 1; 0 for one value).
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Number of values.
    pub count: usize,
}

impl Spread {
    /// The spread of `v` (NaN figures when empty; std 0 for one value).
    pub fn of(v: &[f64]) -> Spread {
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Spread {
            mean,
            std,
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            count: n,
        }
    }
}

/// One unit of the unit-to-unit spread.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UnitPoint {
    /// Two-point scale factors (x, y), bias at rest (x, y), rad/s, cross-axis (S_yx, S_xy).
    pub scale_factor: (f64, f64),
    /// Bias at rest (x, y), rad/s.
    pub bias: (f64, f64),
    /// Cross-axis sensitivities (S_yx, S_xy).
    pub cross_axis: (f64, f64),
}

/// One unit of the unit-to-unit spread: its figures with its own calibration, and with
/// the datasheet unit's estimator (not recalibrated: the sensitivity of an
/// uncalibrated unit to the parameters' deviations).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetUnit {
    /// The unit's name (`<unit>-unit<k>`).
    pub name: String,
    /// The unit's own estimator (calibrated on itself).
    pub calibrated: UnitPoint,
    /// The datasheet unit's estimator.
    pub uncalibrated: UnitPoint,
}

/// The dynamics rows (from the gyro study).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Dynamics {
    /// The channel (the estimator through the filter).
    pub channel: ChannelResult,
    /// Sine and step runs, and the bisection and group-delay runs.
    pub runs: usize,
    /// The gyro study itself, for its step traces (the step figure; not serialized:
    /// the channel above has every figure).
    #[serde(skip)]
    pub study: Option<Box<gyro::GyroStudy>>,
}

/// The noise rows.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Noise {
    /// Spin periods recorded; τ0 (one spin period), s.
    pub periods: usize,
    /// τ0 = one spin period, s.
    pub tau0: f64,
    /// The mean estimate over the record (x, y), rad/s.
    pub mean: (f64, f64),
    /// The Allan deviations, terms and PSDs of ω̂_x and ω̂_y.
    pub analysis: AnalysisRecord,
    /// The record's length, `periods` × τ0, s (not written: it follows from both).
    #[serde(skip)]
    pub seconds: f64,
}

/// [`Analysis`] in a serializable form.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AnalysisRecord {
    /// The basic averaging time τ0 (one spin period), s.
    pub tau0: f64,
    /// The names of the series analysed (ω̂_x, ω̂_y).
    pub columns: Vec<String>,
    /// The Allan deviation of each series, in `columns` order.
    pub adev: Vec<crate::allan::AllanDeviation>,
    /// The noise terms (angle random walk, bias instability, …) fitted to each series.
    pub terms: Vec<crate::kit::noise_terms::ColumnTerms>,
    /// The power spectral densities of the series.
    pub psd: Vec<crate::allan::Psd>,
    /// Each series' two-sided PSD, (f Hz, S₁/2) (not written: it follows from `psd`).
    #[serde(skip)]
    pub psd_two_sided: Vec<Vec<(f64, f64)>>,
}

impl From<Analysis> for AnalysisRecord {
    fn from(a: Analysis) -> Self {
        let mut r = AnalysisRecord {
            tau0: a.tau0,
            columns: vec![],
            adev: vec![],
            terms: vec![],
            psd_two_sided: a
                .psd
                .iter()
                .map(|p| {
                    p.frequency
                        .iter()
                        .zip(&p.one_sided)
                        .map(|(&f, &s)| (f, 0.5 * s))
                        .collect()
                })
                .collect(),
            psd: a.psd,
        };
        for (name, adev, t) in a.curves {
            r.columns.push(name);
            r.adev.push(adev);
            r.terms.push(t);
        }
        r
    }
}

/// The datasheet of one unit and one estimator.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Datasheet {
    /// The crate's version, the unit's name, the estimator's name and the settings.
    pub version: String,
    /// The unit's name.
    pub unit: String,
    /// The estimator's name.
    pub estimator: String,
    /// The settings run.
    pub settings: DatasheetSettings,
    /// The seed run.
    pub seed: u64,
    /// Spin period, s.
    pub spin_period: f64,
    /// Scale factor per axis (x, y).
    pub scale: [ScaleFactor; 2],
    /// The misalignment of the sensing axes.
    pub misalignment: Misalignment,
    /// The closed-loop runs, one per repeat seed (the first is the second way).
    pub loop_checks: Vec<LoopCheck>,
    /// Bias and scale factor over the envelope.
    pub envelope: Vec<EnvelopePoint>,
    /// Over the envelope: bias x, y (rad/s), scale factor x, y (ppm from 1).
    pub envelope_spread: [Spread; 4],
    /// Over the repeat seeds: bias x, y (rad/s), scale factor x, y (ppm from 1).
    pub seed_spread: [Spread; 4],
    /// How each unit was calibrated on its own: the estimator's kind, and whether its
    /// training was reduced from the settings given (the paper's networks only).
    pub unit_calibration: String,
    /// Whether the units' training was reduced from the settings given.
    pub reduced_training: bool,
    /// The units, each calibrated on its own and not.
    pub units: Vec<FleetUnit>,
    /// Over the units, each with its own calibration: bias x, y (rad/s), scale factor
    /// x, y (ppm from 1), cross-axis S_yx, S_xy.
    pub unit_spread: [Spread; 6],
    /// The same with the datasheet unit's estimator on every unit (not recalibrated).
    pub uncalibrated_spread: [Spread; 6],
    /// Repeatability over units and seeds: √(σ²_units + σ²_seeds) of bias x, y (rad/s)
    /// and scale factor x, y (ppm), the calibrated units' spread with the run-to-run
    /// spread of the closed loop.
    pub repeatability: [f64; 4],
    /// The dynamics rows (`None`: `dynamic: false`).
    pub dynamics: Option<Dynamics>,
    /// The noise rows (the static run).
    pub noise: Noise,
}

/// The estimator's cost per sample as measured by the command (wall clock on the
/// machine of the run: the one figure a seed does not fix; the benches of
/// `gyrowheel-estimator` are the reference).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// Estimates timed.
    pub samples: usize,
    /// The estimator's time per estimate, ns.
    pub ns_per_sample: f64,
    /// Eq. (18) with fixed coefficients (two multiply-adds) on the same samples, ns.
    pub reference_ns_per_sample: f64,
}

impl Cost {
    /// The estimator's time per estimate over Eq. (18)'s.
    ///
    /// ```
    /// use gyrowheel_studies::study::datasheet::Cost;
    /// let c = Cost { samples: 10, ns_per_sample: 30.0, reference_ns_per_sample: 1.5 };
    /// assert_eq!(c.relative(), 20.0);
    /// ```
    pub fn relative(&self) -> f64 {
        self.ns_per_sample / self.reference_ns_per_sample
    }
}

/// The estimate from the telemetry [φx, φy, ωs, i_x, i_y], the currents read through a
/// converter of full scale `fs` (clipped).
fn read(est: &Estimator<'_>, p: &GridPoint, i: (f64, f64), fs: f64) -> ((f64, f64), bool) {
    let clipped = i.0.abs() > fs || i.1.abs() > fs;
    let s = [
        p.phi_x,
        p.phi_y,
        p.omega_s,
        i.0.clamp(-fs, fs),
        i.1.clamp(-fs, fs),
    ];
    (est.estimate(&s), clipped)
}

/// The unit's true steady-state coil currents at `p` with the case rate `w` (x, y).
fn currents(unit: &Unit, p: &GridPoint, w: (f64, f64), quadrature: usize) -> Result<(f64, f64)> {
    let cond = Condition {
        phi_x: p.phi_x,
        phi_y: p.phi_y,
        omega_s: p.omega_s,
        omega_c: Vector3::new(w.0, w.1, 0.0),
    };
    let ss = steady_state_with(&unit.truth, &cond, quadrature).with_context(|| {
        format!(
            "datasheet: steady state of {} at φx = {}, φy = {}, ωs = {}, ω = ({}, {})",
            unit.name, p.phi_x, p.phi_y, p.omega_s, w.0, w.1
        )
    })?;
    Ok((ss.i_x, ss.i_y))
}

fn on_axis(axis: usize, r: f64) -> (f64, f64) {
    if axis == 0 {
        (r, 0.0)
    } else {
        (0.0, r)
    }
}

fn pick(axis: usize, v: (f64, f64)) -> f64 {
    if axis == 0 {
        v.0
    } else {
        v.1
    }
}

/// Two-point scale factors and cross-axis at ±r, and the bias at rest, of `unit` at `p`.
fn two_point(
    unit: &Unit,
    est: &Estimator<'_>,
    p: &GridPoint,
    r: f64,
    s: &DatasheetSettings,
) -> Result<UnitPoint> {
    let mut sf = [0.0; 2];
    let mut cross = [0.0; 2];
    for axis in 0..2 {
        let hi = read(
            est,
            p,
            currents(unit, p, on_axis(axis, r), s.quadrature)?,
            s.current_full_scale,
        )
        .0;
        let lo = read(
            est,
            p,
            currents(unit, p, on_axis(axis, -r), s.quadrature)?,
            s.current_full_scale,
        )
        .0;
        sf[axis] = (pick(axis, hi) - pick(axis, lo)) / (2.0 * r);
        cross[axis] = (pick(1 - axis, hi) - pick(1 - axis, lo)) / (2.0 * r);
    }
    let b = read(
        est,
        p,
        currents(unit, p, (0.0, 0.0), s.quadrature)?,
        s.current_full_scale,
    )
    .0;
    Ok(UnitPoint {
        scale_factor: (sf[0], sf[1]),
        bias: b,
        cross_axis: (cross[0], cross[1]),
    })
}

fn scale_factor(
    unit: &Unit,
    est: &Estimator<'_>,
    p: &GridPoint,
    axis: usize,
    s: &DatasheetSettings,
) -> Result<ScaleFactor> {
    let r = s.range;
    let n = s.rate_points;
    let inside: Vec<f64> = (0..n)
        .map(|k| r * (2 * k as i64 - (n as i64 - 1)) as f64 / (n - 1) as f64)
        .collect();
    let past: Vec<f64> = (1..=s.past_points)
        .map(|k| r * (1.0 + (s.past_range - 1.0) * k as f64 / s.past_points as f64))
        .collect();
    let mut rates: Vec<f64> = past.iter().rev().map(|v| -v).collect();
    rates.extend(&inside);
    rates.extend(&past);
    let curve = rates
        .par_iter()
        .map(|&w| {
            let i = currents(unit, p, on_axis(axis, w), s.quadrature)?;
            let (o, clipped) = read(est, p, i, s.current_full_scale);
            Ok(CurvePoint {
                rate: w,
                output: pick(axis, o),
                cross: pick(1 - axis, o),
                current: i,
                clipped,
                error_fs: f64::NAN,
                cross_fs: f64::NAN,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let within: Vec<&CurvePoint> = curve
        .iter()
        .filter(|c| c.rate.abs() <= r * (1.0 + 1e-12))
        .collect();
    let x: Vec<f64> = within.iter().map(|c| c.rate).collect();
    let y: Vec<f64> = within.iter().map(|c| c.output).collect();
    let (bias, sf) = line(&x, &y);
    let nonlin = within
        .iter()
        .map(|c| (c.output - bias - sf * c.rate).abs())
        .fold(0.0, f64::max)
        / (sf.abs() * r);
    let half = |pos: bool| {
        let (hx, hy): (Vec<f64>, Vec<f64>) = within
            .iter()
            .filter(|c| if pos { c.rate >= 0.0 } else { c.rate <= 0.0 })
            .map(|c| (c.rate, c.output))
            .unzip();
        line(&hx, &hy).1
    };
    let asym = (half(true) - half(false)) / sf;
    let cy: Vec<f64> = within.iter().map(|c| c.cross).collect();
    let cross = line(&x, &cy).1;
    // The rate at which a coil current reaches full scale, from each current's line.
    let fs = s.current_full_scale;
    let clip_rate = [0usize, 1]
        .iter()
        .map(|&k| {
            let iv: Vec<f64> = within.iter().map(|c| pick(k, c.current)).collect();
            let (i0, di) = line(&x, &iv);
            if di.abs() > 0.0 {
                ((fs - i0.abs()) / di.abs()).max(0.0)
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min);
    let end = |sign: f64| {
        within
            .iter()
            .find(|c| (c.rate - sign * r).abs() <= 1e-12 * r)
            .map(|c| (c.output, c.cross))
            .expect("±range is on the curve")
    };
    let (hi, lo) = (end(1.0), end(-1.0));
    let mut curve = curve;
    for c in &mut curve {
        c.error_fs = (c.output - bias - sf * c.rate) / (sf * r);
        c.cross_fs = c.cross / r;
    }
    Ok(ScaleFactor {
        axis: ["x", "y"][axis].to_string(),
        scale_factor: sf,
        scale_factor_error_ppm: (sf - 1.0) * 1e6,
        bias,
        nonlinearity_ppm: nonlin * 1e6,
        asymmetry_ppm: asym * 1e6,
        cross_axis: cross,
        clip_rate,
        two_point: (hi.0 - lo.0) / (2.0 * r),
        two_point_cross: (hi.1 - lo.1) / (2.0 * r),
        first_clipped: Some(
            curve
                .iter()
                .filter(|c| c.clipped)
                .map(|c| c.rate.abs())
                .fold(f64::INFINITY, f64::min),
        )
        .filter(|v| v.is_finite()),
        curve,
    })
}

fn loop_settings(s: &DatasheetSettings) -> ClosedLoopSettings {
    ClosedLoopSettings {
        steps_per_period: s.steps_per_period,
        settle_periods: s.settle_periods,
        average_periods: 1,
        sensors: Sensors::Custom(s.sensors),
        ..ClosedLoopSettings::default()
    }
}

/// The closed loop about `axis` holding +range, 0, −range: the mean estimates.
fn loop_levels(
    unit: &Unit,
    est: &Estimator<'_>,
    s: &Checked<DatasheetSettings>,
    axis: usize,
    seed: u64,
) -> Result<[(f64, f64); 3]> {
    let st = s.get();
    let p = s.point();
    let levels = [st.range, 0.0, -st.range];
    let mut profile = Vec::new();
    let mut prev = 0.0;
    for &l in &levels {
        profile.push(Segment::Ramp {
            from: prev,
            to: l,
            periods: 4,
        });
        profile.push(Segment::Hold {
            rate: l,
            periods: st.settle_periods,
            average: false,
        });
        profile.extend((0..st.average_periods).map(|_| Segment::Hold {
            rate: l,
            periods: 1,
            average: true,
        }));
        prev = l;
    }
    let ax = if axis == 0 { Axis::X } else { Axis::Y };
    let mut sim = Simulation::new(unit, &p, ax, &loop_settings(st), run_rng(seed, axis, ax));
    let means = sim
        .run(&profile)
        .map_err(|m| StudyError::solve(format!("datasheet: closed loop at {p:?}"), m))?;
    ensure_solve!(
        means.len() == 3 * st.average_periods,
        "datasheet: the closed loop",
        "datasheet: the simulation returned {} windows, not {}",
        means.len(),
        3 * st.average_periods
    );
    let mut out = [(0.0, 0.0); 3];
    for (k, o) in out.iter_mut().enumerate() {
        let w = &means[k * st.average_periods..(k + 1) * st.average_periods];
        let n = w.len() as f64;
        let (mut a, mut b) = (0.0, 0.0);
        for m in w {
            let e = read(est, &p, (m.i_x, m.i_y), st.current_full_scale).0;
            a += e.0;
            b += e.1;
        }
        *o = (a / n, b / n);
    }
    Ok(out)
}

/// The static closed-loop run: one estimate per spin period.
fn static_series(
    unit: &Unit,
    est: &Estimator<'_>,
    s: &Checked<DatasheetSettings>,
) -> Result<(usize, f64, Vec<f64>, Vec<f64>)> {
    let st = s.get();
    let p = s.point();
    let tau0 = TAU / st.omega_s;
    let periods = ((st.allan_seconds / tau0).round() as usize).max(16);
    let mut profile = vec![Segment::Hold {
        rate: 0.0,
        periods: st.settle_periods.max(120),
        average: false,
    }];
    profile.extend((0..periods).map(|_| Segment::Hold {
        rate: 0.0,
        periods: 1,
        average: true,
    }));
    let seed = Stream::Allan.seed(st.seed);
    let mut sim = Simulation::new(
        unit,
        &p,
        Axis::X,
        &loop_settings(st),
        run_rng(seed, 0, Axis::X),
    );
    let means = sim
        .run(&profile)
        .map_err(|m| StudyError::solve(format!("datasheet: static run at {p:?}"), m))?;
    ensure_solve!(
        means.len() == periods,
        "datasheet: the closed loop",
        "datasheet: the static run returned {} windows",
        means.len()
    );
    let (mut wx, mut wy) = (Vec::with_capacity(periods), Vec::with_capacity(periods));
    for m in &means {
        let e = read(est, &p, (m.i_x, m.i_y), st.current_full_scale).0;
        wx.push(e.0);
        wy.push(e.1);
    }
    Ok((periods, tau0, wx, wy))
}

/// What the datasheet reads beyond its settings.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// The unit the datasheet is of.
    pub unit: &'a Unit,
    /// The estimator: the first set of the paper's networks if any (each unit of the
    /// unit-to-unit spread gets its own networks, trained with `train`), else the
    /// coupled estimator (each unit its own calibration), else Eq. (18) with the unit's
    /// exact Eq. (20) coefficients at the test condition (each unit its own).
    pub estimators: Estimators<'a>,
    /// The training settings of each unit's own networks (needed with the paper's
    /// networks only).
    pub train: Option<&'a TrainSettings>,
}

impl<'a> Inputs<'a> {
    /// The datasheet's estimator, its name in the datasheet and how each unit of the
    /// spread is calibrated, as [`Inputs::estimators`] says.
    pub fn estimator(
        &self,
        s: &Checked<DatasheetSettings>,
    ) -> Result<(&'static str, Estimator<'a>, UnitCalibration<'a>)> {
        if let Some(n) = self.estimators.first_paper() {
            let train = self.train.ok_or_else(|| {
                StudyError::input(
                    "train",
                    "datasheet: the paper's networks need the training settings of each unit's own networks",
                )
            })?;
            return Ok((
                "paper",
                Estimator::Paper(n.estimator),
                UnitCalibration::Paper(train),
            ));
        }
        if let Some(c) = self.estimators.coupled {
            return Ok(("coupled", Estimator::Coupled(c), UnitCalibration::Coupled));
        }
        let p = s.point();
        let exact = crate::kit::telemetry::exact_coefficients(
            self.unit,
            p.phi_x,
            p.phi_y,
            p.omega_s,
            &gyrowheel_ratetable::TableRates::default().values(),
        )
        .context("datasheet: the exact coefficients at the test condition")?
        .coefficients();
        Ok((
            "eq18-exact",
            Estimator::Exact(exact),
            UnitCalibration::Exact,
        ))
    }
}

/// The unit's datasheet in the form of a gyro test report (docs/datasheet.md):
/// [`DatasheetSettings`] → [`Checked`] → [`DatasheetStudy::run`] → [`Datasheet`].
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::kit::study::{Estimators, Study};
/// use gyrowheel_studies::study::datasheet::{DatasheetSettings, DatasheetStudy, Inputs};
///
/// // The reference estimator (Eq. 18, exact), no dynamics, one unit about, a short
/// // static run.
/// let s = DatasheetSettings {
///     dynamic: false,
///     units: 1,
///     seeds: 1,
///     rate_points: 5,
///     past_points: 0,
///     tilts_deg: vec![2.0],
///     spins: vec![157.08],
///     allan_seconds: 2.0,
///     ..DatasheetSettings::reduced()
/// };
/// let unit = Unit::design();
/// let inputs = Inputs { unit: &unit, estimators: Estimators::none(), train: None };
/// let d = DatasheetStudy::run(&DatasheetStudy::check(s).unwrap(), &inputs, &gyrowheel_studies::Silent).unwrap();
/// assert_eq!(d.estimator, "eq18-exact");
/// ```
pub struct DatasheetStudy;

impl Study for DatasheetStudy {
    type Settings = DatasheetSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = Datasheet;

    fn check(settings: DatasheetSettings) -> Result<Checked<DatasheetSettings>> {
        settings.check()
    }

    /// Writes the datasheet; `progress` counts its stages.
    fn run(
        s: &Checked<DatasheetSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<Datasheet> {
        let (name, est, calibration) = inputs.estimator(s)?;
        datasheet(s, inputs.unit, est, name, calibration, progress)
    }
}

/// The datasheet of `unit` with the estimator `est` (named `name`); each unit of the
/// unit-to-unit spread is calibrated on its own as `calibration` says (the same kind
/// of estimator as `est`).
fn datasheet(
    s: &Checked<DatasheetSettings>,
    unit: &Unit,
    est: Estimator<'_>,
    name: &str,
    calibration: UnitCalibration<'_>,
    progress: &dyn Progress,
) -> Result<Datasheet> {
    let st = s.get();
    let p = s.point();
    ensure_input!(
        matches!(
            (&est, &calibration),
            (Estimator::Exact(_), UnitCalibration::Exact)
                | (Estimator::Paper(_), UnitCalibration::Paper(_))
                | (Estimator::Coupled(_), UnitCalibration::Coupled)
        ),
        "estimators",
        "datasheet: the units' calibration ({}) is not of the estimator's kind",
        calibration.name()
    );
    progress.start("datasheet (steady states)", 4);
    let scale = [
        scale_factor(unit, &est, &p, 0, st)?,
        scale_factor(unit, &est, &p, 1, st)?,
    ];
    progress.inc(1);
    let (sxx, syx) = (scale[0].scale_factor, scale[0].cross_axis);
    let (syy, sxy) = (scale[1].scale_factor, scale[1].cross_axis);
    let mx = syx.atan2(sxx);
    let my = (-sxy).atan2(syy);
    let misalignment = Misalignment {
        x: mx,
        y: my,
        non_orthogonality: mx - my,
    };
    // Bias and scale factor over the envelope.
    let conds: Vec<(f64, f64)> = st
        .tilts_deg
        .iter()
        .flat_map(|&t| st.spins.iter().map(move |&w| (t.to_radians(), w)))
        .collect();
    let envelope = conds
        .par_iter()
        .map(|&(tilt, w)| {
            let q = GridPoint {
                phi_x: tilt * st.lambda.cos(),
                phi_y: tilt * st.lambda.sin(),
                omega_s: w,
            };
            let u = two_point(unit, &est, &q, st.range, st)?;
            Ok(EnvelopePoint {
                tilt,
                omega_s: w,
                bias: u.bias,
                scale_factor: u.scale_factor,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    progress.inc(1);
    let ppm = |v: f64| (v - 1.0) * 1e6;
    let spread4 = |b: &dyn Fn(usize) -> (f64, f64, f64, f64), n: usize| {
        let v: Vec<(f64, f64, f64, f64)> = (0..n).map(b).collect();
        [
            Spread::of(&v.iter().map(|x| x.0).collect::<Vec<_>>()),
            Spread::of(&v.iter().map(|x| x.1).collect::<Vec<_>>()),
            Spread::of(&v.iter().map(|x| x.2).collect::<Vec<_>>()),
            Spread::of(&v.iter().map(|x| x.3).collect::<Vec<_>>()),
        ]
    };
    let envelope_spread = spread4(
        &|k| {
            let e = &envelope[k];
            (
                e.bias.0,
                e.bias.1,
                ppm(e.scale_factor.0),
                ppm(e.scale_factor.1),
            )
        },
        envelope.len(),
    );
    // Units about the unit: each calibrated on its own (its own campaign and
    // estimator), and, apart, the unit's estimator on each (not recalibrated).
    let devs =
        crate::kit::units::draw_deviations(st.units, st.deviation, Stream::Units.seed(st.seed));
    let units = devs
        .par_iter()
        .enumerate()
        .map(|(k, d)| {
            let u = unit
                .deviated(&format!("{}-unit{k}", unit.name), *d)
                .with_context(|| format!("datasheet: unit {k}"))?;
            let own = calibrate_unit(&u, k, calibration, s)?;
            Ok(FleetUnit {
                name: u.name.clone(),
                calibrated: two_point(&u, &own.estimator(), &p, st.range, st)?,
                uncalibrated: two_point(&u, &est, &p, st.range, st)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let spread6 = |pick: &dyn Fn(&FleetUnit) -> UnitPoint| {
        let v: Vec<UnitPoint> = units.iter().map(pick).collect();
        let col = |f: &dyn Fn(&UnitPoint) -> f64| Spread::of(&v.iter().map(f).collect::<Vec<_>>());
        [
            col(&|u| u.bias.0),
            col(&|u| u.bias.1),
            col(&|u| ppm(u.scale_factor.0)),
            col(&|u| ppm(u.scale_factor.1)),
            col(&|u| u.cross_axis.0),
            col(&|u| u.cross_axis.1),
        ]
    };
    let unit_spread = spread6(&|u| u.calibrated);
    let uncalibrated_spread = spread6(&|u| u.uncalibrated);
    progress.inc(1);
    // The closed loop: the second way and the repeat seeds (one job per seed and axis).
    let jobs: Vec<(usize, usize)> = (0..st.seeds).flat_map(|k| [(k, 0), (k, 1)]).collect();
    let levels = jobs
        .par_iter()
        .map(|&(k, axis)| {
            let seed = crate::kit::seeds::derive(Stream::Repeat.seed(st.seed), k as u64);
            loop_levels(unit, &est, s, axis, seed)
        })
        .collect::<Result<Vec<_>>>()?;
    let r = st.range;
    let loop_checks: Vec<LoopCheck> = (0..st.seeds)
        .map(|k| {
            let (x, y) = (&levels[2 * k], &levels[2 * k + 1]);
            LoopCheck {
                seed: crate::kit::seeds::derive(Stream::Repeat.seed(st.seed), k as u64),
                scale_factor: [(x[0].0 - x[2].0) / (2.0 * r), (y[0].1 - y[2].1) / (2.0 * r)],
                cross_axis: [(x[0].1 - x[2].1) / (2.0 * r), (y[0].0 - y[2].0) / (2.0 * r)],
                bias: [x[1].0, y[1].1],
            }
        })
        .collect();
    let seed_spread = spread4(
        &|k| {
            let c = &loop_checks[k];
            (
                c.bias[0],
                c.bias[1],
                ppm(c.scale_factor[0]),
                ppm(c.scale_factor[1]),
            )
        },
        loop_checks.len(),
    );
    // Over units and seeds: the two independent spreads added in quadrature (a unit
    // with fewer than two values contributes 0).
    let rss = |a: &Spread, b: &Spread| (a.std * a.std + b.std * b.std).sqrt();
    let repeatability = [
        rss(&unit_spread[0], &seed_spread[0]),
        rss(&unit_spread[1], &seed_spread[1]),
        rss(&unit_spread[2], &seed_spread[2]),
        rss(&unit_spread[3], &seed_spread[3]),
    ];
    progress.inc(1);
    progress.finish();
    // The static run: noise terms and PSD.
    progress.start("datasheet (static run)", 1);
    let (periods, tau0, wx, wy) = static_series(unit, &est, s)?;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let mean_xy = (mean(&wx), mean(&wy));
    let analysis = analyse(
        &[("x".to_string(), wx), ("y".to_string(), wy)],
        tau0,
        &AllanSettings::default(),
        "datasheet static run",
    )?;
    progress.inc(1);
    progress.finish();
    let dynamics = if st.dynamic {
        let gs = s.gyro_settings();
        let g = gyro::study(&gs, unit, &[(name.to_string(), est)], progress)?;
        let runs = 2 * gs.sine.frequencies.len() + 3 + g.delay_runs + g.bisection_runs;
        let channel = g
            .channels
            .first()
            .cloned()
            .context("datasheet: the gyro study returned no channel")?;
        Some(Dynamics {
            channel,
            runs,
            study: Some(Box::new(g)),
        })
    } else {
        None
    };
    Ok(Datasheet {
        version: env!("CARGO_PKG_VERSION").to_string(),
        unit: unit.name.clone(),
        estimator: name.to_string(),
        settings: st.clone(),
        seed: st.seed,
        spin_period: TAU / st.omega_s,
        scale,
        misalignment,
        loop_checks,
        envelope,
        envelope_spread,
        seed_spread,
        unit_calibration: calibration.name().to_string(),
        reduced_training: matches!(calibration, UnitCalibration::Paper(_))
            && st.recalibration.reduces_training(),
        units,
        unit_spread,
        uncalibrated_spread,
        repeatability,
        dynamics,
        noise: Noise {
            periods,
            tau0,
            mean: mean_xy,
            analysis: analysis.into(),
            seconds: periods as f64 * tau0,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_checked_once_and_name_the_parameter() {
        let e = DatasheetSettings {
            rate_points: 4,
            ..DatasheetSettings::reduced()
        }
        .check()
        .unwrap_err();
        assert!(e.to_string().contains("`rate_points`"), "{e}");
        let e = DatasheetSettings {
            tilt: 2.0,
            ..DatasheetSettings::default()
        }
        .check()
        .unwrap_err();
        assert!(e.to_string().contains("`tilt`"), "{e}");
        let mut r = DatasheetSettings::reduced();
        r.recalibration.restarts = Some(0);
        let e = r.check().unwrap_err();
        assert!(e.to_string().contains("`recalibration.restarts`"), "{e}");
        let mut r = DatasheetSettings::reduced();
        r.recalibration.grid.directions = 4;
        let e = format!("{:#}", r.check().unwrap_err());
        assert!(
            e.contains("recalibration") && e.contains("directions"),
            "{e}"
        );
        assert!(DatasheetSettings::default().check().is_ok());
        assert!(DatasheetSettings::reduced().check().is_ok());
    }

    #[test]
    fn streams_are_distinct() {
        let s = [
            Stream::Allan,
            Stream::Repeat,
            Stream::Units,
            Stream::Dynamic,
            Stream::Training,
        ]
        .map(|k| k.seed(2017));
        for i in 0..5 {
            for j in 0..i {
                assert_ne!(s[i], s[j]);
            }
        }
    }

    #[test]
    fn line_fit_and_spread() {
        let (b, s) = line(&[-1.0, 0.0, 1.0, 2.0], &[-1.0, 1.0, 3.0, 5.0]);
        assert!((b - 1.0).abs() < 1e-12 && (s - 2.0).abs() < 1e-12);
        let sp = Spread::of(&[1.0, 2.0, 3.0]);
        assert_eq!((sp.mean, sp.std, sp.min, sp.max), (2.0, 1.0, 1.0, 3.0));
    }
}
