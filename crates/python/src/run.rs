//! Long calls (campaign, train): the work on its own thread without the GIL, while
//! the calling thread keeps Python's side: Ctrl-C (`KeyboardInterrupt`) and the
//! progress callback (a callable, or tqdm when asked), both on the calling thread.
use crate::err;
use pyo3::exceptions::PyImportError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// How often the calling thread looks at signals and progress.
const TICK: std::time::Duration = std::time::Duration::from_millis(20);

/// The latest progress of the work: stage, steps done, steps in the stage.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
struct State {
    stage: String,
    done: u64,
    total: u64,
}

/// The progress not yet shown: the last state of each stage that ended since the
/// calling thread last looked (so that no stage's end is skipped), and the latest.
#[derive(Default)]
struct Pending {
    ended: Vec<State>,
    now: Option<State>,
}

/// What the work and the calling thread share: the progress and the stop flag.
#[derive(Default)]
pub(crate) struct Shared {
    state: Mutex<Pending>,
    stop: AtomicBool,
}

/// The payload of the unwinding that stops a computation which has no cancellation
/// of its own (the trainer) when Python asked it to stop. Raised with
/// [`std::panic::resume_unwind`] (no panic hook, nothing printed) from an observer call
/// and caught at the join of the work's thread.
pub(crate) struct Stopped;

impl Shared {
    /// Reports `done` of `total` steps of `stage`.
    pub(crate) fn report(&self, stage: &str, done: u64, total: u64) {
        let mut g = match self.state.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        let next = State {
            stage: stage.to_string(),
            done: done.min(total),
            total,
        };
        if let Some(prev) = g.now.take_if(|p| p.stage != next.stage) {
            g.ended.push(prev);
        }
        g.now = Some(next);
    }

    /// The current stage is done (its steps all counted).
    pub(crate) fn finish_stage(&self) {
        let mut g = match self.state.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        if let Some(s) = g.now.as_mut() {
            s.done = s.total;
        }
    }

    /// The work is asked to stop (Ctrl-C, or the progress callback raised).
    pub(crate) fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Unwinds out of the work when it was asked to stop (see [`Stopped`]).
    pub(crate) fn unwind_if_stopped(&self) {
        if self.stopped() {
            std::panic::resume_unwind(Box::new(Stopped));
        }
    }

    /// The states to show since `last` (the last one shown): every stage's end that
    /// came since, then the latest state if it is new.
    fn take(&self, last: &mut Option<State>) -> Vec<State> {
        let mut g = match self.state.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        let mut out: Vec<State> = Vec::new();
        for s in std::mem::take(&mut g.ended)
            .into_iter()
            .chain(g.now.clone())
        {
            if last.as_ref() != Some(&s) {
                last.replace(s.clone());
                out.push(s);
            }
        }
        out
    }
}

/// Where progress goes: nothing, a callable `progress(stage, done, total)`, or tqdm
/// bars (one per stage).
pub(crate) enum Sink<'py> {
    None,
    Call(Bound<'py, PyAny>),
    Tqdm {
        class: Bound<'py, PyAny>,
        bar: Option<(String, Bound<'py, PyAny>)>,
    },
}

impl<'py> Sink<'py> {
    /// The `progress` parameter: None or False (nothing), True (tqdm, which must be
    /// installed), or a callable.
    pub(crate) fn of(py: Python<'py>, progress: Option<&Bound<'py, PyAny>>) -> PyResult<Self> {
        let Some(p) = progress else {
            return Ok(Sink::None);
        };
        if p.is_none() {
            return Ok(Sink::None);
        }
        if let Ok(b) = p.cast::<pyo3::types::PyBool>() {
            if !b.is_true() {
                return Ok(Sink::None);
            }
            let class = py
                .import("tqdm")
                .and_then(|m| m.getattr("tqdm"))
                .map_err(|_| {
                    PyImportError::new_err(
                        "parameter `progress` = True: progress bars need tqdm (pip install tqdm); or pass a callable progress(stage, done, total)",
                    )
                })?;
            return Ok(Sink::Tqdm { class, bar: None });
        }
        if !p.is_callable() {
            return Err(err(
                "parameter `progress`: expected None, a bool or a callable progress(stage, done, total)",
            ));
        }
        Ok(Sink::Call(p.clone()))
    }

    fn show(&mut self, py: Python<'py>, s: &State) -> PyResult<()> {
        match self {
            Sink::None => Ok(()),
            Sink::Call(f) => f.call1((s.stage.as_str(), s.done, s.total)).map(drop),
            Sink::Tqdm { class, bar } => {
                if bar.as_ref().is_none_or(|(stage, _)| *stage != s.stage) {
                    if let Some((_, old)) = bar.take() {
                        old.call_method0("close")?;
                    }
                    let kw = pyo3::types::PyDict::new(py);
                    kw.set_item("total", s.total)?;
                    kw.set_item("desc", s.stage.as_str())?;
                    *bar = Some((s.stage.clone(), class.call((), Some(&kw))?));
                }
                if let Some((_, b)) = bar {
                    b.setattr("total", s.total)?;
                    b.setattr("n", s.done)?;
                    b.call_method0("refresh")?;
                }
                Ok(())
            }
        }
    }

    fn close(&mut self) -> PyResult<()> {
        if let Sink::Tqdm { bar, .. } = self {
            if let Some((_, b)) = bar.take() {
                b.call_method0("close")?;
            }
        }
        Ok(())
    }
}

/// Runs `work` on its own thread without the GIL. Meanwhile this thread, every 20 ms,
/// hands the latest progress to `sink` and checks Python's signals. On Ctrl-C, or
/// when the callback raises, the work is told to stop ([`Shared::stopped`]), joined,
/// and the exception raised. The last progress is shown before the result returns.
pub(crate) fn interruptible<'py, T: Send>(
    py: Python<'py>,
    mut sink: Sink<'py>,
    work: impl FnOnce(&Shared) -> T + Send,
) -> PyResult<T> {
    let shared = Shared::default();
    let mut last = None;
    let out = std::thread::scope(|scope| {
        let h = scope.spawn(|| work(&shared));
        let failure = loop {
            let finished = h.is_finished();
            if let Some(e) = shared
                .take(&mut last)
                .iter()
                .find_map(|s| sink.show(py, s).err())
            {
                break Some(e);
            }
            if finished {
                break None;
            }
            if let Err(e) = py.check_signals() {
                break Some(e);
            }
            py.detach(|| std::thread::sleep(TICK));
        };
        match failure {
            Some(e) => {
                shared.stop.store(true, Ordering::Relaxed);
                // the work stops at its next check; its result (or unwinding) is dropped
                py.detach(|| drop(h.join()));
                Err(e)
            }
            None => h
                .join()
                .map_err(|_| err("internal error: the computation's thread stopped unexpectedly")),
        }
    });
    sink.close()?;
    out
}
