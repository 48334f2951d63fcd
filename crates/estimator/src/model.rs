//! The model file: what the trainer (`gyrowheel-gaann`) writes and the runtime
//! estimator loads. RON, human-readable, with a format version.
//!
//! This module is the contract between the two crates. Field meanings:
//!
//! * Inputs of every network are `(φx, φy, ωs)` in rad, rad/s (in this order).
//! * Targets are SI: δ_rex, δ_rey in rad/s; k_tx, k_ty in (rad/s)/A (Eq. 18).
//! * Inputs and target are mapped to [−1, 1] by Eq. (23) (MATLAB's mapminmax):
//!   `y = 2 (x − xmin)/(xmax − xmin) − 1`; a constant range (xmax == xmin) maps with
//!   gain 1 to −1, as mapminmax does.
//! * The network is Eq. (21) with one hidden layer: tansig hidden (Eq. 27), purelin
//!   output. `w1` is hidden-major: `w1[j * n_inputs + i]` is ¹W_{i,j}, the weight from
//!   input i to hidden neuron j; `b1[j]` is ¹b_j; `w2[j]` is ²W_{j,1}; `b2` is ²b_1.
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Current model-file format version.
pub const FORMAT_VERSION: u32 = 1;

/// The `kind` of a model file implementing the paper's Eq. (28).
pub const KIND_PAPER: &str = "paper-eq28";

/// Min-max mapping of one variable to [−1, 1] (Eq. 23).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MinMax {
    /// The smallest value of the variable over the training data (maps to −1).
    pub xmin: f64,
    /// The largest value (maps to +1).
    pub xmax: f64,
}

/// One value per data split.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SplitValues {
    /// On the training rows.
    pub train: f64,
    /// On the validation rows.
    pub validation: f64,
    /// On the test rows (Table 5's column).
    pub test: f64,
}

/// Metrics of a trained network per split (Table 5, Fig. 9).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// MSE of Eq. (22) in mapped units ([−1, 1] targets), as the paper's Table 5.
    pub mse_mapped: SplitValues,
    /// MSE in physical (SI) units of the target.
    pub mse_physical: SplitValues,
    /// Correlation coefficient R between outputs and targets (Fig. 9).
    pub r: SplitValues,
}

/// How a network was trained.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Training {
    /// Initialization: `ga`, `random` (Nguyen–Widrow) or `memetic`.
    pub init: String,
    /// The seed of this network's random stream.
    pub seed: u64,
    /// trainbr epochs actually run.
    pub epochs_run: u64,
    /// Why trainbr stopped (`epochs`, `mu_max`, `min_grad`, `goal`).
    pub stop_reason: String,
    /// Final effective number of parameters γ of trainbr's Bayesian regularization.
    pub gamma: f64,
    /// Final weight-decay hyper-parameter α (the objective is β E_D + α E_W).
    pub alpha: f64,
    /// Final data hyper-parameter β.
    pub beta: f64,
    /// Final Levenberg–Marquardt μ.
    pub mu: f64,
    /// Wall time of this network's training (GA + trainbr), seconds. Written as 0 by
    /// this project's trainer, so that a seed fixes the model file bit for bit; the
    /// timings are in the provenance sidecar and the pipeline's timings.json.
    pub seconds: f64,
    /// Every restart of this network (beyond the paper: several trainbr runs from
    /// independent starts, the winner chosen by validation MSE). Empty in files written
    /// before restarts existed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub restarts: Vec<RestartRecord>,
    /// Index into `restarts` of the network kept.
    #[serde(default)]
    pub chosen_restart: usize,
    /// How many restarts were diagnosed as collapsed or failed.
    #[serde(default)]
    pub collapsed_restarts: usize,
    /// The kept network itself is diagnosed as collapsed (only when every restart was).
    #[serde(default)]
    pub collapsed: bool,
}

/// One restart of one network: its start, how trainbr ended, its metrics and the
/// collapse diagnosis (see `docs/gaann.md`, "Restarts and collapse detection").
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RestartRecord {
    /// Its index among the network's restarts, from 0.
    pub restart: usize,
    /// `ga`, `random` (Nguyen–Widrow) or `memetic`.
    pub init: String,
    /// Seed of this restart's random stream.
    pub seed: u64,
    /// trainbr epochs run.
    pub epochs_run: u64,
    /// Why trainbr stopped (`epochs`, `mu_max`, `min_grad`, `goal`).
    pub stop_reason: String,
    /// Final effective number of parameters γ.
    pub gamma: f64,
    /// MSE in mapped units per split (the winner is chosen on `validation` only).
    pub mse_mapped: SplitValues,
    /// Standard deviation of the network output over all rows divided by that of the
    /// target (mapped units): ≈ 0 for a constant output.
    pub output_spread: f64,
    /// Whether it was diagnosed as collapsed (a constant or failed output).
    pub collapsed: bool,
    /// Why it was diagnosed as collapsed (empty when healthy).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reasons: Vec<String>,
}

/// The accuracy estimate from the calibration data alone (beyond the paper):
/// cross-validation over the campaign grid, the held-out conditions' predicted δ and
/// k turned into single-axis rate errors through Eq. (28) at the table rates.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AccuracyEstimate {
    /// How it was made, e.g. `leave-one-direction-out + leave-one-spin-rate-out`.
    pub method: String,
    /// Table rates the errors are evaluated at (±rate, rad/s).
    pub rate: f64,
    /// The estimate: 95th percentile and maximum of |single-axis rate error| over all
    /// folds, rad/s, each fold's errors scaled by 2^−`gap_order` (a fold doubles the
    /// grid gap the networks interpolate across; error ∝ gap^gap_order).
    pub p95: f64,
    /// The maximum, as `p95`, rad/s.
    pub max: f64,
    /// The 95th percentile without the gap scaling (the fold errors themselves:
    /// conservative), rad/s.
    #[serde(default)]
    pub raw_p95: f64,
    /// The maximum without the gap scaling, rad/s.
    #[serde(default)]
    pub raw_max: f64,
    /// The assumed order of the interpolation error in the grid gap.
    #[serde(default)]
    pub gap_order: f64,
    /// Number of rate errors pooled.
    pub n_errors: usize,
    /// GA generations used for the fold networks.
    pub ga_generations: usize,
    /// trainbr restarts per fold network.
    pub restarts: usize,
    /// Each fold: what it held out and its errors.
    pub folds: Vec<FoldRecord>,
    /// The networks' departure from the reference surface over the probe lattice
    /// (95th percentile and maximum of the rate difference, Eq. 28 at ±rate), rad/s;
    /// part of `p95` and `max` (reference-surface method only).
    #[serde(default)]
    pub audit_p95: f64,
    /// The maximum of that departure, rad/s.
    #[serde(default)]
    pub audit_max: f64,
    /// Probe conditions of the audit.
    #[serde(default)]
    pub n_probes: usize,
    /// The reference model (reference-surface method only).
    #[serde(default)]
    pub reference: String,
    /// The band the true worst error lies in given the campaign's noise, and the
    /// parts it is made of (reference-surface method with the noise-aware estimate;
    /// absent in model files written before it, where `max` alone is the estimate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band: Option<AccuracyBand>,
}

/// The band of an [`AccuracyEstimate`] (beyond the paper): the networks' worst error
/// over the evaluation is taken as the largest of m independent noise values of
/// standard deviation σ_net, one of which sits on the bias b (the error the networks
/// make between grid values without noise). `max` is the median of that largest
/// value; the band runs from its 10th percentile with the bias at its low end to its
/// 90th with the bias at its high end and the noise at the envelope's edge.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AccuracyBand {
    /// b: interpolation between grid values plus the networks' departure from the
    /// reference surface, each counted above the noise it carries, rad/s.
    pub bias: f64,
    /// σ_net: the networks' own noise (a rate, rad/s): with `sd_bias`, the one sd that
    /// gives the values that do not carry the bias their median largest (from the
    /// networks' responses to the campaign's values); without, the probes' largest
    /// from the mean leverage of their effective parameters.
    pub sd: f64,
    /// m: the networks' independent values (their effective parameters, summed).
    pub independent: f64,
    /// The noise at the envelope's edge over σ_net (√ of the reference surface's
    /// largest leverage over its mean, or with `sd_bias` √ of it over σ_net).
    pub edge: f64,
    /// The sd of the value that carries the bias when it is not σ_net: the networks'
    /// noise where it is largest, from their responses to the campaign's values
    /// (the other values then count with σ_net, the one sd that gives their median
    /// largest). Absent: σ_net for every value (files written before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sd_bias: Option<f64>,
    /// The campaign's current noise inferred per axis (x, y), A per test mean.
    pub current_sigma: [f64; 2],
    /// The band's low end, rad/s.
    pub low: f64,
    /// The band's high end, rad/s.
    pub high: f64,
}

/// What a required accuracy says of an estimate with a band: the three-way decision
/// both the networks' `train --require` and the coupled calibration's
/// `calibrate --require` take ([`decide_band`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Requirement {
    /// The band's high end (or, without a band, the estimate) is within the
    /// requirement.
    Met,
    /// The band's low end (or, without a band, the estimate) is over it, or the
    /// estimate is not a number.
    NotMet,
    /// The band straddles the requirement: the campaign's noise leaves the decision
    /// open. `dwell`: the factor by which each test's dwell must grow (the noise
    /// falling as its square root) for the band to clear the requirement on the side
    /// of the estimate; None when no dwell does (the grid's interpolation alone leaves
    /// the band across it: a denser grid is needed).
    Undecided {
        /// Dwell per test, as a multiple of the campaign's.
        dwell: Option<f64>,
    },
}

/// The three-way decision on `require` of an estimate `estimate` with the band
/// `band` = (low, high) (None: decided on the estimate alone): [`Requirement::Met`]
/// when high ≤ `require`, [`Requirement::NotMet`] when low > `require` (or the
/// estimate is NaN), else [`Requirement::Undecided`] with the dwell factor 1/f² for
/// the largest share f of today's noise at which `band_at(f)` (the band with the
/// noise at f × today's, shrinking with f) clears `require`, found by bisection: on
/// the estimate's side (`toward_met` false: the networks', whose band keeps the
/// bias's spread as the noise falls), or below it (`toward_met` true: the coupled
/// estimator's, whose error falls with the noise to its interpolation part, so that a
/// longer dwell can only meet a requirement).
pub fn decide_band(
    estimate: f64,
    band: Option<(f64, f64)>,
    require: f64,
    toward_met: bool,
    band_at: impl Fn(f64) -> (f64, f64),
) -> Requirement {
    if estimate.is_nan() {
        return Requirement::NotMet;
    }
    let Some((low, high)) = band else {
        return if estimate <= require {
            Requirement::Met
        } else {
            Requirement::NotMet
        };
    };
    if high <= require {
        return Requirement::Met;
    }
    if low > require {
        return Requirement::NotMet;
    }
    let clears = |f: f64| {
        let (lo, hi) = band_at(f);
        if toward_met || estimate <= require {
            hi <= require
        } else {
            lo > require
        }
    };
    if !clears(0.0) {
        return Requirement::Undecided { dwell: None };
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let f = 0.5 * (lo + hi);
        if clears(f) {
            lo = f;
        } else {
            hi = f;
        }
    }
    Requirement::Undecided {
        dwell: (lo > 0.0).then(|| 1.0 / (lo * lo)),
    }
}

/// One cross-validation fold of an [`AccuracyEstimate`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FoldRecord {
    /// e.g. `lambda=0.3927` or `omega_s=149.23`.
    pub held_out: String,
    /// Conditions held out.
    pub n_held_out: usize,
    /// 95th percentile of the held-out conditions' |single-axis rate error|, rad/s.
    pub p95: f64,
    /// Their maximum, rad/s.
    pub max: f64,
    /// Collapsed restarts over the fold's four networks.
    pub collapsed_restarts: usize,
}

/// A trained 1-hidden-layer network with its mappings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Network {
    /// Which quantity it predicts: `delta_rex`, `delta_rey`, `k_tx`, `k_ty`.
    pub name: String,
    /// Inputs (3: φx, φy, ωs, in that order).
    pub n_inputs: usize,
    /// Hidden neurons (the paper: 10).
    pub n_hidden: usize,
    /// One Eq. (23) mapping per input.
    pub input_map: Vec<MinMax>,
    /// The Eq. (23) mapping of the target, undone on the output.
    pub target_map: MinMax,
    /// Input weights ¹W of Eq. (21), hidden-major: `w1[j * n_inputs + i]` is ¹W_{i,j}.
    pub w1: Vec<f64>,
    /// Hidden biases ¹b_j.
    pub b1: Vec<f64>,
    /// Output weights ²W_{j,1}.
    pub w2: Vec<f64>,
    /// Output bias ²b₁.
    pub b2: f64,
    /// Beyond the paper (optional): coefficients of the physics-shaped baseline under
    /// the network (`gyrowheel_estimator::baseline`); the target is baseline + network,
    /// and the network (its maps and metrics) is fitted to the residual. Empty (the
    /// default, and what the paper's method writes): no baseline.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub baseline: Vec<f64>,
    /// Its MSE and R per split.
    pub metrics: Metrics,
    /// How it was trained.
    pub training: Training,
}

/// The operating envelope the networks were trained on. Angles in rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Largest tilt magnitude φ = sqrt(φx² + φy²).
    pub tilt_max: f64,
    /// Lowest spin rate ωs, rad/s.
    pub spin_min: f64,
    /// Highest spin rate ωs, rad/s.
    pub spin_max: f64,
    /// Start of the sector of tilt directions λ = atan2(φy, φx), taken in [0, 2π):
    /// the paper's grid is [0, π/2]; the full disc is [0, 2π].
    pub lambda_min: f64,
    /// End of the sector of tilt directions.
    pub lambda_max: f64,
}

impl Envelope {
    /// The operating envelope of the data: tilt_max = max √(φx² + φy²); spin range; the
    /// λ sector: directions λ = atan2(φy, φx) in [0, 2π) of the rows with φ > 1e-12·tilt_max
    /// (λ of a zero tilt is undefined); the sector is the complement of the largest
    /// circular gap between sorted directions. If that gap is smaller than π (the data
    /// covers more than a half-plane) or no row is tilted, the full disc [0, 2π] is
    /// recorded. The model file (and the estimator's check) requires
    /// 0 ≤ lambda_min ≤ lambda_max ≤ 2π, so a sector that wraps through λ = 0 cannot be
    /// written: it is recorded as the full disc too (a known limitation of the contract).
    /// Directions within 1e-9 rad of 2π count as 0.
    pub fn of_data(phi_x: &[f64], phi_y: &[f64], omega_s: &[f64]) -> Envelope {
        let tilt: Vec<f64> = phi_x.iter().zip(phi_y).map(|(x, y)| x.hypot(*y)).collect();
        let tilt_max = tilt.iter().cloned().fold(0.0, f64::max);
        let spin_min = omega_s.iter().cloned().fold(f64::INFINITY, f64::min);
        let spin_max = omega_s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mut lam: Vec<f64> = phi_x
            .iter()
            .zip(phi_y)
            .zip(&tilt)
            .filter(|(_, &t)| t > 1e-12 * tilt_max && t > 0.0)
            .map(|((x, y), _)| {
                let mut l = y.atan2(*x);
                if l < 0.0 {
                    l += 2.0 * PI;
                }
                if l >= 2.0 * PI - 1e-9 {
                    l = 0.0;
                }
                l
            })
            .collect();
        let full = Envelope {
            tilt_max,
            spin_min,
            spin_max,
            lambda_min: 0.0,
            lambda_max: 2.0 * PI,
        };
        if lam.is_empty() {
            return full;
        }
        lam.sort_by(f64::total_cmp);
        // Largest gap, including the wrap-around gap from the last to the first + 2π.
        let mut gap = lam[0] + 2.0 * PI - lam[lam.len() - 1];
        let mut after = 0; // the sector starts at lam[after]
        for k in 1..lam.len() {
            let g = lam[k] - lam[k - 1];
            if g > gap {
                gap = g;
                after = k;
            }
        }
        if gap < PI || after != 0 {
            // `after != 0`: the sector lam[after] → lam[after − 1] wraps through 0.
            return full;
        }
        let lambda_min = lam[after];
        let lambda_max = if after == 0 {
            lam[lam.len() - 1]
        } else {
            lam[after - 1]
        };
        Envelope {
            lambda_min,
            lambda_max,
            ..full
        }
    }
}

/// Rows of the training data in each part of the split ([`PaperModel::split_rows`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitRows {
    /// Rows the networks were trained on.
    pub train: usize,
    /// Rows of the validation MSE.
    pub validation: usize,
    /// Rows of the test MSE (Table 5).
    pub test: usize,
}

/// The settings record of a model file: the RON text of the settings struct that
/// produced it, kept as written.
///
/// The runtime estimator never interprets it: the settings are the trainer's type,
/// and this crate does not depend on the trainer. [`RecordedSettings::of`] writes a
/// typed value, [`RecordedSettings::read`] reads one back; the default is `()` (no
/// settings recorded, as in synthetic models).
///
/// ```
/// use gyrowheel_estimator::model::RecordedSettings;
/// let r = RecordedSettings::of(&(3u32, true)).unwrap();
/// assert_eq!(r.ron(), "(3, true)");
/// assert_eq!(r.read::<(u32, bool)>().unwrap(), (3, true));
/// assert!(!r.is_legacy_map());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RecordedSettings(Box<ron::value::RawValue>);

impl RecordedSettings {
    /// The RON form of `value`, laid out as a field of a model file (pretty, its
    /// lines indented one level, as the rest of the file).
    pub fn of<T: Serialize>(value: &T) -> Result<Self, ron::Error> {
        let text = ron::ser::to_string_pretty(value, ron::ser::PrettyConfig::default())?;
        let text = text.replace('\n', "\n    ");
        ron::value::RawValue::from_boxed_ron(text.into_boxed_str())
            .map(RecordedSettings)
            .map_err(|e| e.code)
    }

    /// The recorded value as `T`.
    pub fn read<T: serde::de::DeserializeOwned>(&self) -> Result<T, ron::error::SpannedError> {
        ron::from_str(self.0.get_ron())
    }

    /// The RON text as recorded.
    pub fn ron(&self) -> &str {
        self.0.get_ron()
    }

    /// Whether this is the `{"key": "value"}` map of files written before the
    /// settings were recorded typed.
    pub fn is_legacy_map(&self) -> bool {
        self.0.get_ron().trim_start().starts_with('{')
    }
}

impl Default for RecordedSettings {
    fn default() -> Self {
        RecordedSettings::of(&()).expect("() serializes")
    }
}

/// A model file of kind [`KIND_PAPER`]: the four networks of Eq. (26).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperModel {
    /// The file format's version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// What the file holds: [`KIND_PAPER`].
    pub kind: String,
    /// Tool and version that wrote it, e.g. `gyrowheel-gaann 0.1.0`.
    pub producer: String,
    /// The master seed.
    pub seed: u64,
    /// The trainer settings the networks were trained with: the trainer's typed
    /// settings struct (`gyrowheel_gaann::TrainSettings`) as RON, read back typed by
    /// `gyrowheel_gaann::TrainSettings::recorded`. Files written before the settings
    /// were recorded typed hold a `{"key": "value"}` map here; they still load (the
    /// estimator never reads the settings), and the typed reader names them.
    pub settings: RecordedSettings,
    /// The training data it was made from (path as given).
    pub data: String,
    /// Rows of the training data in the training, validation and test parts of the
    /// split (the paper: 229/29/29 of 287). Absent in files written before it was
    /// recorded here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split_rows: Option<SplitRows>,
    /// The operating envelope of the training data (tilt, spin rate, tilt direction).
    pub envelope: Envelope,
    /// The network of δ_rex (rad/s), Eq. (26).
    pub delta_rex: Network,
    /// The network of δ_rey (rad/s), Eq. (26).
    pub delta_rey: Network,
    /// The network of k_tx ((rad/s)/A), Eq. (26).
    pub k_tx: Network,
    /// The network of k_ty ((rad/s)/A), Eq. (26).
    pub k_ty: Network,
    /// Beyond the paper (optional): the accuracy estimate from the calibration data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<AccuracyEstimate>,
}

#[cfg(test)]
mod decide_tests {
    use super::*;

    /// A band whose both ends scale with the noise share f about a fixed bias.
    fn band(f: f64) -> (f64, f64) {
        (1.0 + 0.5 * f, 2.0 + 1.0 * f)
    }

    #[test]
    fn toward_met_names_the_dwell_that_meets_it() {
        // the estimate over R: a dwell long enough brings the high end 2 + f under 2.5
        let (lo, hi) = band(1.0);
        let Requirement::Undecided { dwell: Some(d) } =
            decide_band(2.9, Some((lo, hi)), 2.5, true, band)
        else {
            panic!("undecided with a dwell expected");
        };
        assert!((d - 4.0).abs() < 1e-9, "{d}");
        // the bias alone over R: no dwell
        assert_eq!(
            decide_band(2.9, Some((lo, hi)), 1.9, true, band),
            Requirement::Undecided { dwell: None }
        );
    }

    #[test]
    fn the_three_outcomes_and_the_dwell_that_decides() {
        let (lo, hi) = band(1.0);
        assert_eq!(
            decide_band(2.0, Some((lo, hi)), 3.5, false, band),
            Requirement::Met
        );
        assert_eq!(
            decide_band(2.0, Some((lo, hi)), 1.0, false, band),
            Requirement::NotMet
        );
        assert_eq!(
            decide_band(f64::NAN, Some((lo, hi)), 10.0, false, band),
            Requirement::NotMet
        );
        // without a band: the estimate alone
        assert_eq!(decide_band(2.0, None, 2.0, false, band), Requirement::Met);
        assert_eq!(
            decide_band(2.0, None, 1.9, false, band),
            Requirement::NotMet
        );
        // straddled, the estimate within: the high end 2 + f clears 2.5 at f = 0.5,
        // a dwell 4× as long
        let Requirement::Undecided { dwell: Some(d) } =
            decide_band(2.0, Some((lo, hi)), 2.5, false, band)
        else {
            panic!("undecided with a dwell expected");
        };
        assert!((d - 4.0).abs() < 1e-9, "{d}");
        // straddled, the estimate over: the low end 1 + f/2 falls to 1 with the noise
        // and never clears 1.6: no dwell decides it (the bias alone)
        assert_eq!(
            decide_band(1.7, Some((lo, hi)), 1.6, false, band),
            Requirement::Undecided { dwell: None }
        );
    }
}
