//! `gyrowheel-gaann`: the GA-optimized neural network trainer of Zhao et al., "Angular
//! Rate Sensing with GyroWheel Using Genetic Algorithm Optimized Neural Networks",
//! Sensors 2017, Section 4.3 (Tables 3–5).
//!
//! * [`mlp`]: the one-hidden-layer MLP (Eq. 21), tansig (Eq. 27), gene order, the
//!   Eqs. (24)–(25) check, Nguyen–Widrow initialization.
//! * [`data`]: the min-max mapping (Eq. 23, mapminmax) and the random split (dividerand).
//! * [`ga`]: the genetic algorithm (Fig. 6, Table 3) with batched population fitness.
//! * [`trainbr`]: Bayesian-regularized Levenberg–Marquardt (MATLAB trainbr, Table 4).
//! * [`reference`](mod@reference): the reference surface, a second model of the campaign that audits
//!   the networks and chooses among their restarts.
//! * [`response`]: the networks' and the reference's linearized response to the campaign's values.
//! * [`fit_network`]: one network end to end; [`train_paper_model`]: the four networks
//!   of Eq. (26) in parallel, as a [`gyrowheel_estimator::model::PaperModel`].
//!
//! The library never prints: progress goes to an [`Observer`]. Every random number
//! comes serially from a named ChaCha12 stream ([`derive_seed`]), so a seed fixes the
//! model bit for bit whatever `RAYON_NUM_THREADS` is (except the wall time
//! `training.seconds`). See `docs/gaann.md`.

//!
//! The four networks of Eq. (26) from a campaign (here the synthetic one, a short
//! training), then the runtime estimator of Eq. (28) built from the model:
//!
//! ```
//! use gyrowheel_gaann::{synthetic_campaign, train_paper_model, Silent, TrainSettings};
//!
//! let data = synthetic_campaign(); // the paper grid's 287 conditions
//! let mut s = TrainSettings::default();
//! s.ga.population = 10;
//! s.ga.generations = 2;
//! s.trainbr.epochs = 20;
//! let checked = s.check().unwrap(); // every setting checked once, errors name it
//! let model = train_paper_model(&data, &checked, 2017, &Silent).unwrap();
//! let est = gyrowheel_estimator::PaperEstimator::from_model(&model).unwrap();
//! let c = est.coefficients([data.phi_x[5], data.phi_y[5], data.omega_s[5]]);
//! assert!(c.k_tx.is_finite() && c.delta_rex.is_finite());
//! ```

#![warn(missing_docs)]
// Index loops mirror the paper's subscripts; NaN-aware negated comparisons are deliberate.
#![allow(
    clippy::needless_range_loop,
    clippy::neg_cmp_op_on_partial_ord,
    clippy::too_many_arguments,
    clippy::manual_is_multiple_of
)]

pub mod accuracy;
mod campaign;
pub mod data;
pub mod dense;
pub mod error;
mod fit;
pub mod ga;
pub mod mlp;
pub mod observer;
mod paper;
pub mod reference;
pub mod response;
pub mod settings;
pub mod simd;
pub mod trainbr;

pub use accuracy::{
    decide, estimate_accuracy, estimate_accuracy_at_probes, estimate_accuracy_by_method,
    estimate_accuracy_retrain, Reference, Requirement,
};
pub use data::{fit_minmax, map_value, unmap_value, Dataset, MappedSet, Split};
pub use error::GaannError;
pub use fit::{
    diagnose, diagnose_with_floor, diagnose_with_noise, fit_network, noise_floor, nothing_to_learn,
    output_spread, pearson, split_metrics, target_variance, FittedNetwork, NOISE_FLOOR_FACTOR,
    NOTHING_TO_LEARN_FACTOR,
};
pub use gyrowheel_estimator::model::{AccuracyBand, AccuracyEstimate, FoldRecord, RestartRecord};
pub use mlp::{hidden_neuron_check, Layout, Warning};
pub use observer::{Event, Observer, OnEvent, Silent, TrainEvent};
pub use paper::{
    choose_restart, derive_seed, envelope, model_to_ron, predict_target, restart_seed,
    synthetic_campaign, synthetic_point, train_candidates, train_networks, train_paper_model,
    train_paper_model_full, CampaignData, FitResidual, PaperTraining, TrainedNetwork, INPUTS,
    SPLIT_STREAM, TARGETS,
};
pub use settings::{
    AccuracyMethod, AccuracySettings, Baseline, CheckedSettings, CollapseSettings, GaSettings,
    Init, MemeticSettings, RestartChoice, SplitRatios, TrainSettings, TrainbrSettings,
    DEFAULT_RESTARTS,
};

impl CheckedSettings {
    /// linfa-style entry: trains one network (see [`fit_network`]).
    pub fn fit(
        &self,
        data: &Dataset,
        split: &Split,
        net_seed: u64,
        observer: &dyn Observer,
    ) -> Result<FittedNetwork, GaannError> {
        fit_network(self, data, split, net_seed, 0, observer)
    }
}
