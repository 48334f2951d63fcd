//! Progress reporting, argmin style: the library never prints; it calls an
//! [`Observer`] that the caller passes in (`cargo xtask train` renders progress bars).
use crate::settings::Init;

/// One progress event of the training of network `net` (0 = δ_rex, 1 = δ_rey,
/// 2 = k_tx, 3 = k_ty for the paper model).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// Training of a network starts.
    Started {
        init: Init,
        /// GA generations that will run (0 for `random`).
        generations: usize,
        /// trainbr epoch limit.
        epochs: u64,
    },
    /// One GA generation evaluated (generation 0 is the initial population).
    Generation {
        generation: usize,
        generations: usize,
        /// Best and mean MSE (Eq. 22, mapped units) of the population on the training set.
        best_mse: f64,
        mean_mse: f64,
    },
    /// One trainbr epoch done (epoch 0 is the starting point).
    Epoch {
        epoch: u64,
        epochs: u64,
        /// Training-set MSE (mapped units), γ and μ after the epoch.
        mse: f64,
        gamma: f64,
        mu: f64,
    },
    /// Training of a network finished.
    Finished {
        stop_reason: String,
        epochs_run: u64,
        /// Test-split MSE in mapped units (Table 5).
        test_mse_mapped: f64,
    },
    /// One restart of network `net` done (beyond the paper; restarts run in
    /// parallel, so these come in any order; the model does not depend on it).
    RestartFinished {
        restart: usize,
        restarts: usize,
        record: gyrowheel_estimator::model::RestartRecord,
    },
    /// The restart kept for network `net` (lowest validation MSE among the healthy).
    Chosen {
        restart: usize,
        restarts: usize,
        /// Restarts diagnosed as collapsed or failed.
        collapsed_restarts: usize,
        /// The kept one is collapsed too (every restart was).
        collapsed: bool,
        validation_mse_mapped: f64,
    },
    /// One cross-validation fold of the accuracy estimate done.
    Fold {
        fold: usize,
        folds: usize,
        held_out: String,
        max: f64,
    },
}

/// Receives progress events. Called from the training threads, serialized by the
/// library (never concurrently), so `&mut self` is fine.
pub trait Observer {
    fn observe(&mut self, net: usize, event: &Event);
}

/// The default observer: ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn observe(&mut self, _net: usize, _event: &Event) {}
}

impl<F: FnMut(usize, &Event)> Observer for F {
    fn observe(&mut self, net: usize, event: &Event) {
        self(net, event)
    }
}

/// Shares one observer between the networks trained in parallel.
pub(crate) struct Shared<'a, 'o>(pub &'a std::sync::Mutex<&'o mut (dyn Observer + Send)>);

impl Observer for Shared<'_, '_> {
    fn observe(&mut self, net: usize, event: &Event) {
        // A poisoned lock only means another observer call panicked; keep going.
        let mut g = match self.0.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        g.observe(net, event);
    }
}
