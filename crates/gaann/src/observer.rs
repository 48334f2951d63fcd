//! Progress reporting: the library never prints; it reports to the workspace's one
//! [`Observer`] (gyrowheel-io's) that the caller passes in: each [`Event`] as a
//! [`TrainEvent`] through [`Observer::event`], and every GA generation and trainbr epoch
//! as one step (`cargo xtask train` renders progress bars).
use crate::settings::Init;

/// One progress event of the training of network `net` (0 = δ_rex, 1 = δ_rey,
/// 2 = k_tx, 3 = k_ty for the paper model).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// Training of a network starts.
    Started {
        /// How its starting weights are made.
        init: Init,
        /// GA generations that will run (0 for `random`).
        generations: usize,
        /// trainbr epoch limit.
        epochs: u64,
    },
    /// One GA generation evaluated (generation 0 is the initial population).
    Generation {
        /// The generation, from 0.
        generation: usize,
        /// Generations in all.
        generations: usize,
        /// Best MSE (Eq. 22, mapped units) of the population on the training set.
        best_mse: f64,
        /// Mean MSE of the population on the training set, mapped units.
        mean_mse: f64,
    },
    /// One trainbr epoch done (epoch 0 is the starting point).
    Epoch {
        /// The epoch, from 0.
        epoch: u64,
        /// The epoch limit.
        epochs: u64,
        /// Training-set MSE (mapped units) after the epoch.
        mse: f64,
        /// The effective number of parameters γ after the epoch.
        gamma: f64,
        /// Levenberg–Marquardt's μ after the epoch.
        mu: f64,
    },
    /// Training of a network finished.
    Finished {
        /// Why trainbr stopped (`epochs`, `mu_max`, `min_grad`, `goal`).
        stop_reason: String,
        /// trainbr epochs run.
        epochs_run: u64,
        /// Test-split MSE in mapped units (Table 5).
        test_mse_mapped: f64,
    },
    /// One restart of network `net` done (beyond the paper; restarts run in
    /// parallel, so these come in any order; the model does not depend on it).
    RestartFinished {
        /// The restart, from 0.
        restart: usize,
        /// Restarts in all.
        restarts: usize,
        /// Its record, as the model file keeps it.
        record: gyrowheel_estimator::model::RestartRecord,
    },
    /// The restart [`crate::choose_restart`] keeps for network `net` (the lowest
    /// validation MSE among the healthy; with `choose: reference` the model may keep
    /// another afterwards, by the reference surface).
    Chosen {
        /// The restart kept, from 0.
        restart: usize,
        /// Restarts in all.
        restarts: usize,
        /// Restarts diagnosed as collapsed or failed.
        collapsed_restarts: usize,
        /// The kept one is collapsed too (every restart was).
        collapsed: bool,
        /// Its validation MSE, mapped units.
        validation_mse_mapped: f64,
    },
    /// One cross-validation fold of the accuracy estimate done.
    Fold {
        /// The fold, from 0.
        fold: usize,
        /// Folds in all.
        folds: usize,
        /// What it held out (e.g. `lambda=0.3927`).
        held_out: String,
        /// The largest |single-axis rate error| of its held-out conditions, rad/s.
        max: f64,
    },
}

pub use gyrowheel_io::observe::{Observer, Silent};

/// An [`Event`] of network `net` (0 = δ_rex, 1 = δ_rey, 2 = k_tx, 3 = k_ty for the
/// paper model): what the trainer hands to [`Observer::event`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainEvent {
    /// The network's index (0 = δ_rex, 1 = δ_rey, 2 = k_tx, 3 = k_ty).
    pub net: usize,
    /// What happened.
    pub event: Event,
}

/// Reports `event` of network `net` to `observer`; a GA generation and a trainbr
/// epoch are also one progress step ([`Observer::inc`]).
pub(crate) fn emit(observer: &dyn Observer, net: usize, event: Event) {
    if let Event::Generation { .. } | Event::Epoch { .. } = event {
        observer.inc(1);
    }
    observer.event(&TrainEvent { net, event });
}

/// Serializes the events of the networks trained in parallel: the observer sees one
/// call at a time.
pub(crate) struct Shared<'a> {
    pub lock: &'a std::sync::Mutex<()>,
    pub observer: &'a dyn Observer,
}

impl Observer for Shared<'_> {
    fn inc(&self, n: u64) {
        let _g = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        self.observer.inc(n);
    }
    fn note(&self, line: &str) {
        let _g = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        self.observer.note(line);
    }
    fn event(&self, event: &dyn std::any::Any) {
        // A poisoned lock only means another observer call panicked; keep going.
        let _g = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        self.observer.event(event);
    }
    fn cancelled(&self) -> bool {
        self.observer.cancelled()
    }
}

/// An observer of the training events alone: hands every [`TrainEvent`] to `f` (from
/// the training threads, one call at a time), e.g. `&OnEvent(|net, ev| …)`.
pub struct OnEvent<F>(pub F);

impl<F: Fn(usize, &Event) + Sync> Observer for OnEvent<F> {
    fn event(&self, event: &dyn std::any::Any) {
        if let Some(t) = event.downcast_ref::<TrainEvent>() {
            (self.0)(t.net, &t.event);
        }
    }
}
