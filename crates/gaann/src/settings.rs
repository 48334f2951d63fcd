//! Trainer settings: the paper's Tables 3 and 4, MATLAB `trainbr` defaults
//! (docs/gaann.md, "trainbr"), and the choices made where the paper is silent. They
//! (de)serialize from `assets/train.ron`; every field has a default, so a file may
//! give only what it changes.
//!
//! linfa style: [`TrainSettings`] is unchecked; [`TrainSettings::check`] validates it
//! into [`CheckedSettings`], whose `fit` trains (see [`crate::fit_network`]).
use crate::error::GaannError;
use serde::{Deserialize, Serialize};

/// How the initial weights given to trainbr are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// The paper's method (Fig. 6): the GA's best chromosome.
    #[default]
    Ga,
    /// Nguyen–Widrow (MATLAB `initnw`), MATLAB's default, the baseline.
    Random,
    /// GA in which each chromosome gets a short trainbr run before its fitness.
    Memetic,
}

impl Init {
    /// The name as written in a settings file (`ga`, `random`, `memetic`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Init::Ga => "ga",
            Init::Random => "random",
            Init::Memetic => "memetic",
        }
    }
}

impl std::fmt::Display for Init {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Init {
    type Err = GaannError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "ga" => Ok(Init::Ga),
            "random" => Ok(Init::Random),
            "memetic" => Ok(Init::Memetic),
            _ => Err(GaannError::setting(
                "init",
                s,
                "expected `ga`, `random` or `memetic`",
            )),
        }
    }
}

/// What the networks learn (beyond the paper; see `gyrowheel_estimator::baseline`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Baseline {
    /// The paper: each network learns its target (δ or k) directly.
    #[default]
    None,
    /// A physics-shaped baseline (the shapes of Eqs. 15–16 and the cubic tilt terms,
    /// coefficients fitted by least squares on the data) under each network; the
    /// network learns the residual.
    Physics,
}

impl Baseline {
    /// The name as written in a settings file (`none`, `physics`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Baseline::None => "none",
            Baseline::Physics => "physics",
        }
    }
}

/// Division of the rows (MATLAB `dividerand`): fractions of training, validation,
/// test. The paper: 80/10/10 (287 rows → 229/29/29).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SplitRatios {
    /// Fraction of the rows the networks are trained on (the paper: 0.8).
    pub train: f64,
    /// Fraction held out for the validation MSE (the paper: 0.1).
    pub validation: f64,
    /// Fraction held out for the test MSE of Table 5 (the paper: 0.1).
    pub test: f64,
}

impl Default for SplitRatios {
    fn default() -> Self {
        SplitRatios {
            train: 0.8,
            validation: 0.1,
            test: 0.1,
        }
    }
}

/// Genetic algorithm (Fig. 6, Table 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaSettings {
    /// Population size (Table 3: 100).
    pub population: usize,
    /// Generations after the initial population (Table 3 "iterations": 50).
    pub generations: usize,
    /// Probability that a selected pair is crossed (Table 3: 60 %).
    pub crossover: f64,
    /// Probability that a gene mutates (Table 3: 0.5 %).
    pub mutation: f64,
    /// Best chromosomes copied unchanged into the next generation (paper silent: 1).
    pub elitism: usize,
    /// Initial genes are uniform in [−init_range, init_range] (paper silent: 1).
    pub init_range: f64,
    /// A mutated gene gets N(0, mutation_sigma²) added (paper silent: 0.1).
    pub mutation_sigma: f64,
}

impl Default for GaSettings {
    fn default() -> Self {
        GaSettings {
            population: 100,
            generations: 50,
            crossover: 0.6,
            mutation: 0.005,
            elitism: 1,
            init_range: 1.0,
            mutation_sigma: 0.1,
        }
    }
}

/// Bayesian-regularized Levenberg–Marquardt (MATLAB `trainbr`, Foresee & Hagan 1997).
/// The loop is the 2010-and-later release's; defaults are the current documentation's
/// except `epochs` (Table 4: 2000).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainbrSettings {
    /// Maximum epochs (Table 4: 2000; trainbr default 1000).
    pub epochs: u64,
    /// Initial μ (0.005).
    pub mu: f64,
    /// μ multiplier after a successful step (0.1).
    pub mu_dec: f64,
    /// μ multiplier after a failed step (10).
    pub mu_inc: f64,
    /// Stop when μ exceeds this (1e10).
    pub mu_max: f64,
    /// Stop when ‖Jᵀe‖ ≤ min_grad (current docs 1e-7; 2010: 1e-5; help text: 1e-10).
    pub min_grad: f64,
    /// Stop when the training MSE ≤ goal (0).
    pub goal: f64,
    /// Return the epoch with the lowest E_D (2008 release) instead of the last (2010+).
    pub return_best: bool,
    /// Fold the validation rows into training (2010 release). Off by default: the
    /// paper trains on 229 rows and reports a separate validation MSE.
    pub fold_validation: bool,
}

impl Default for TrainbrSettings {
    fn default() -> Self {
        TrainbrSettings {
            epochs: 2000,
            mu: 0.005,
            mu_dec: 0.1,
            mu_inc: 10.0,
            mu_max: 1e10,
            min_grad: 1e-7,
            goal: 0.0,
            return_best: false,
            fold_validation: false,
        }
    }
}

/// The memetic variant: each chromosome's fitness is taken after a short trainbr run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MemeticSettings {
    /// trainbr epochs per chromosome and generation (20).
    pub epochs: u64,
    /// Lamarckian (the trained weights replace the genes, default) or Baldwinian
    /// (only the fitness benefits).
    pub lamarckian: bool,
}

impl Default for MemeticSettings {
    fn default() -> Self {
        MemeticSettings {
            epochs: 20,
            lamarckian: true,
        }
    }
}

/// Beyond the paper: when a trained network counts as collapsed or failed (see
/// `docs/gaann.md`, "Restarts and collapse detection", for the measurements behind
/// the defaults). A collapsed restart never wins while a healthy one exists.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollapseSettings {
    /// γ (effective number of parameters) below this: the regularization has
    /// switched the network off (1.0: less than one parameter in use).
    pub gamma_min: f64,
    /// Output standard deviation over all rows / target standard deviation below
    /// this: an (almost) constant output (0.1).
    pub output_spread_min: f64,
    /// trainbr stopping on μ > μ_max within this many epochs: failed (50).
    pub early_epochs: u64,
    /// Validation MSE / training MSE above this: failed to generalize (100).
    pub validation_ratio_max: f64,
    /// Training MSE (mapped, targets in [−1, 1]) above this: did not fit (1e-3).
    pub train_mse_max: f64,
}

impl Default for CollapseSettings {
    fn default() -> Self {
        CollapseSettings {
            gamma_min: 1.0,
            output_spread_min: 0.1,
            early_epochs: 50,
            validation_ratio_max: 100.0,
            train_mse_max: 1e-3,
        }
    }
}

/// Beyond the paper: the accuracy estimate from the calibration data alone
/// ([`crate::estimate_accuracy`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AccuracySettings {
    /// Compute it after training (`cargo xtask train` stores it in the model file).
    pub enabled: bool,
    /// `reference` (default): cross-validation of a reference surface plus the
    /// networks' departure from it, no retraining ([`crate::estimate_accuracy`]);
    /// `retrain`: the networks themselves retrained on every fold, about 8 × the
    /// training ([`crate::estimate_accuracy_retrain`]).
    pub method: AccuracyMethod,
    /// `retrain` only: GA generations of the fold networks (None: as `ga.generations`).
    pub ga_generations: Option<usize>,
    /// `retrain` only: restarts of the fold networks (None: as `restarts`).
    pub restarts: Option<usize>,
    /// Table rate (±rate, rad/s) at which the held-out δ, k become rate errors.
    pub rate: f64,
    /// Order p of the interpolation error in the grid gap: a fold doubles the gap,
    /// so its errors are scaled by 2^−p for the estimate (3: an interpolant exact on
    /// quadratics; measured in `docs/gaann.md`).
    pub gap_order: f64,
    /// Refuse the calibration (xtask: non-zero exit) when the estimated max single-axis
    /// rate error exceeds this (rad/s). None: no requirement.
    pub require: Option<f64>,
}

impl Default for AccuracySettings {
    fn default() -> Self {
        AccuracySettings {
            enabled: true,
            method: AccuracyMethod::Reference,
            ga_generations: None,
            restarts: None,
            rate: 0.05,
            gap_order: 3.0,
            require: None,
        }
    }
}

/// How the accuracy estimate is made ([`AccuracySettings::method`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccuracyMethod {
    /// A reference surface cross-validated over the grid, plus the networks'
    /// departure from it.
    Reference,
    /// The networks retrained on every cross-validation fold.
    Retrain,
}

/// All trainer settings (`assets/train.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainSettings {
    /// Hidden neurons n_h (Table 4: 10; Eqs. 24–25 checked, see [`crate::hidden_neuron_check`]).
    pub n_hidden: usize,
    /// Division of the rows into training, validation and test (`dividerand`).
    pub split: SplitRatios,
    /// How trainbr's initial weights are found (the paper: the GA, Fig. 6).
    pub init: Init,
    /// The genetic algorithm (Table 3).
    pub ga: GaSettings,
    /// Bayesian-regularized Levenberg–Marquardt (Table 4).
    pub trainbr: TrainbrSettings,
    /// The memetic variant's local training (used with `init: memetic`).
    pub memetic: MemeticSettings,
    /// Beyond the paper: a physics-shaped baseline under each network.
    pub baseline: Baseline,
    /// Beyond the paper: independent trainings (starts) per network, the winner chosen
    /// by validation MSE among the healthy ones. 1 = the paper (one training).
    pub restarts: usize,
    /// Beyond the paper: how the kept restart is chosen among the healthy ones.
    pub choose: RestartChoice,
    /// Beyond the paper: when every restart of a network collapsed, up to this many
    /// further restarts are trained, one after the other, until one is healthy.
    pub extra_restarts: usize,
    /// Beyond the paper: collapse detection thresholds.
    pub collapse: CollapseSettings,
    /// Beyond the paper: the accuracy estimate from the calibration data.
    pub accuracy: AccuracySettings,
}

/// How the kept restart is chosen among the healthy ones ([`TrainSettings::choose`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RestartChoice {
    /// The lowest validation MSE (mapped).
    Validation,
    /// The smallest largest departure from the reference surface
    /// ([`crate::accuracy::Reference`], fitted on the training and validation rows;
    /// never the test split) over the probe lattice, in rate units: the restart that
    /// interpolates between the grid values most like a smooth model of the same data.
    Reference,
}

impl RestartChoice {
    /// The rule of the choice in words (what the model file and `train` say).
    pub fn rule(self) -> &'static str {
        match self {
            RestartChoice::Validation => "lowest validation MSE (mapped) among healthy restarts",
            RestartChoice::Reference => "smallest largest departure from the reference surface (training and validation rows; test split unused) among healthy restarts",
        }
    }
}

/// Default of [`TrainSettings::restarts`] (measurements in `docs/gaann.md`).
pub const DEFAULT_RESTARTS: usize = 4;

impl Default for TrainSettings {
    fn default() -> Self {
        TrainSettings {
            n_hidden: 10,
            split: SplitRatios::default(),
            init: Init::Ga,
            ga: GaSettings::default(),
            trainbr: TrainbrSettings::default(),
            memetic: MemeticSettings::default(),
            baseline: Baseline::None,
            restarts: DEFAULT_RESTARTS,
            choose: RestartChoice::Reference,
            extra_restarts: 4,
            collapse: CollapseSettings::default(),
            accuracy: AccuracySettings::default(),
        }
    }
}

/// Settings that passed [`TrainSettings::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedSettings(pub(crate) TrainSettings);

impl CheckedSettings {
    /// The settings.
    pub fn get(&self) -> &TrainSettings {
        &self.0
    }

    /// The settings, no longer marked as checked.
    pub fn into_inner(self) -> TrainSettings {
        self.0
    }
}

impl std::ops::Deref for CheckedSettings {
    type Target = TrainSettings;
    fn deref(&self) -> &TrainSettings {
        &self.0
    }
}

fn prob(name: &str, p: f64) -> Result<(), GaannError> {
    if (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(GaannError::setting(
            name,
            p,
            "a probability must be in [0, 1]",
        ))
    }
}

fn pos_finite(name: &str, v: f64) -> Result<(), GaannError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(GaannError::setting(name, v, "must be finite and > 0"))
    }
}

impl TrainSettings {
    /// Parses RON text (e.g. `assets/train.ron`; a leading byte-order mark accepted).
    /// A syntax error names its line and column, in the file's terms (an integer
    /// expected, nested too deeply: the one RON reader, `gyrowheel_io::text::from_ron`).
    pub fn from_ron(text: &str) -> Result<Self, GaannError> {
        gyrowheel_io::text::from_ron(text).map_err(|e| {
            GaannError::setting(
                "settings file",
                format!("line {}, column {}", e.line, e.column),
                &e.message,
            )
        })
    }

    /// RON text of these settings.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* {e} */"))
    }

    /// Validates every setting; errors name the parameter.
    pub fn check(&self) -> Result<CheckedSettings, GaannError> {
        if self.n_hidden == 0 {
            return Err(GaannError::setting(
                "n_hidden",
                0,
                "at least one hidden neuron is needed",
            ));
        }
        if self.restarts == 0 {
            return Err(GaannError::setting(
                "restarts",
                0,
                "at least one training per network is needed",
            ));
        }
        // Upper bounds on every count, checked before anything is sized from them.
        for (name, v, max) in [
            ("n_hidden", self.n_hidden as u64, 1024),
            ("restarts", self.restarts as u64, 1000),
            ("extra_restarts", self.extra_restarts as u64, 1000),
            ("ga.population", self.ga.population as u64, 1_000_000),
            ("ga.generations", self.ga.generations as u64, 10_000_000),
            ("ga.elitism", self.ga.elitism as u64, 1_000_000),
            ("trainbr.epochs", self.trainbr.epochs, 100_000_000),
            ("memetic.epochs", self.memetic.epochs, 1_000_000),
        ] {
            if v > max {
                return Err(GaannError::setting(
                    name,
                    v,
                    match max {
                        1024 => "at most 1024 (the runtime estimator compiles at most 16)",
                        1000 => "at most 1000",
                        1_000_000 => "at most 1000000",
                        10_000_000 => "at most 10000000",
                        _ => "at most 100000000",
                    },
                ));
            }
        }
        if let Some(r) = self.accuracy.restarts {
            if r > 1000 {
                return Err(GaannError::setting("accuracy.restarts", r, "at most 1000"));
            }
        }
        if self.accuracy.restarts == Some(0) {
            return Err(GaannError::setting(
                "accuracy.restarts",
                0,
                "at least one training per network is needed",
            ));
        }
        pos_finite("accuracy.rate", self.accuracy.rate)?;
        if !(self.accuracy.gap_order.is_finite() && self.accuracy.gap_order >= 0.0) {
            return Err(GaannError::setting(
                "accuracy.gap_order",
                self.accuracy.gap_order,
                "must be finite and ≥ 0",
            ));
        }
        if let Some(r) = self.accuracy.require {
            pos_finite("accuracy.require", r)?;
        }
        let c = &self.collapse;
        for (n, v) in [
            ("collapse.gamma_min", c.gamma_min),
            ("collapse.output_spread_min", c.output_spread_min),
            ("collapse.validation_ratio_max", c.validation_ratio_max),
            ("collapse.train_mse_max", c.train_mse_max),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(GaannError::setting(n, v, "must be finite and ≥ 0"));
            }
        }
        let s = &self.split;
        for (n, v) in [
            ("split.train", s.train),
            ("split.validation", s.validation),
            ("split.test", s.test),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(GaannError::setting(n, v, "must be finite and ≥ 0"));
            }
        }
        if s.train <= 0.0 {
            return Err(GaannError::setting(
                "split.train",
                s.train,
                "the training fraction must be > 0",
            ));
        }
        let g = &self.ga;
        if g.population < 2 {
            return Err(GaannError::setting(
                "ga.population",
                g.population,
                "at least 2 chromosomes are needed",
            ));
        }
        prob("ga.crossover", g.crossover)?;
        prob("ga.mutation", g.mutation)?;
        if g.elitism > g.population {
            return Err(GaannError::setting(
                "ga.elitism",
                g.elitism,
                "cannot exceed ga.population",
            ));
        }
        pos_finite("ga.init_range", g.init_range)?;
        if !(g.mutation_sigma.is_finite() && g.mutation_sigma >= 0.0) {
            return Err(GaannError::setting(
                "ga.mutation_sigma",
                g.mutation_sigma,
                "must be finite and ≥ 0",
            ));
        }
        let t = &self.trainbr;
        pos_finite("trainbr.mu", t.mu)?;
        if !(t.mu_dec > 0.0 && t.mu_dec < 1.0) {
            return Err(GaannError::setting(
                "trainbr.mu_dec",
                t.mu_dec,
                "must be in (0, 1)",
            ));
        }
        if !(t.mu_inc > 1.0 && t.mu_inc.is_finite()) {
            return Err(GaannError::setting(
                "trainbr.mu_inc",
                t.mu_inc,
                "must be finite and > 1",
            ));
        }
        if !(t.mu_max >= t.mu) || t.mu_max.is_nan() {
            return Err(GaannError::setting(
                "trainbr.mu_max",
                t.mu_max,
                "must be ≥ trainbr.mu",
            ));
        }
        if !(t.min_grad >= 0.0) {
            return Err(GaannError::setting(
                "trainbr.min_grad",
                t.min_grad,
                "must be ≥ 0",
            ));
        }
        if !(t.goal >= 0.0) {
            return Err(GaannError::setting("trainbr.goal", t.goal, "must be ≥ 0"));
        }
        Ok(CheckedSettings(self.clone()))
    }

    /// The settings a model file records (its `settings` field, written by
    /// [`crate::train_paper_model`]), read back typed; a field the file leaves out takes
    /// its default. A file written before the settings were recorded typed holds a
    /// `{"key": "value"}` map instead: [`GaannError::SettingsRecord`] with `legacy`
    /// set (the caller names the file). The record is what was trained with, returned
    /// as read (a record, not settings to train with: [`TrainSettings::check`] them
    /// for that).
    ///
    /// ```
    /// use gyrowheel_estimator::model::RecordedSettings;
    /// use gyrowheel_gaann::TrainSettings;
    /// let s = TrainSettings { n_hidden: 7, ..TrainSettings::default() };
    /// let mut model = gyrowheel_estimator::synthetic::synthetic_model(1, 7);
    /// model.settings = RecordedSettings::of(&s).unwrap();
    /// assert_eq!(TrainSettings::recorded(&model).unwrap(), s);
    /// ```
    pub fn recorded(
        model: &gyrowheel_estimator::model::PaperModel,
    ) -> Result<TrainSettings, GaannError> {
        let r = &model.settings;
        if r.is_legacy_map() {
            return Err(GaannError::SettingsRecord {
                legacy: true,
                reason: String::new(),
            });
        }
        let s: TrainSettings = r.read().map_err(|e| GaannError::SettingsRecord {
            legacy: false,
            reason: e.to_string(),
        })?;
        Ok(s)
    }
}
