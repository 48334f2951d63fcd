//! Campaigns: the test procedure of Section 4.2 at every condition of a grid, in
//! parallel (rayon), deterministic whatever the thread count.
use crate::error::RatetableError;
use crate::fit::{fit_raw, FitRow};
use crate::grid::{Grid, GridPoint};
use crate::raw::RawRow;
use crate::settings::{CampaignSettings, Method};
use gyrowheel_dynamics::steady::{steady_state_with, Condition};
use gyrowheel_dynamics::{Params, Unit};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Progress of a campaign, reported once per finished condition (from any thread;
/// the library never prints).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Conditions finished so far.
    pub done: usize,
    /// Conditions in the grid.
    pub total: usize,
}

/// Receives progress reports. Called from rayon worker threads, so it must be `Sync`.
pub trait Observer: Sync {
    fn progress(&self, p: Progress);
}

/// An observer that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Observer for Silent {
    fn progress(&self, _p: Progress) {}
}

impl<F: Fn(Progress) + Sync> Observer for F {
    fn progress(&self, p: Progress) {
        self(p)
    }
}

/// What a campaign produced: every test (both currents) and the fit of Eq. (20).
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignResult {
    /// The conditions, in grid order.
    pub points: Vec<GridPoint>,
    /// One row per condition, axis and table rate, in grid order, then axis order,
    /// then rate order.
    pub raw: Vec<RawRow>,
    /// One row per condition, in grid order.
    pub fits: Vec<FitRow>,
}

/// The tests of Section 4.2 at one condition by the steady method: for each axis and
/// table rate, the sensor-mode steady-state mean currents (model.md §6) of the true
/// parameters at ω_c = ω · axis direction.
pub fn steady_condition(
    truth: &Params,
    point: &GridPoint,
    settings: &CampaignSettings,
    index: usize,
) -> Result<Vec<RawRow>, RatetableError> {
    let rates = settings.rates.values();
    let mut out = Vec::with_capacity(rates.len() * settings.axes.len());
    for &axis in &settings.axes {
        for &w in &rates {
            let cond = Condition {
                phi_x: point.phi_x,
                phi_y: point.phi_y,
                omega_s: point.omega_s,
                omega_c: axis.direction() * w,
            };
            let s = steady_state_with(truth, &cond, settings.steady_points).map_err(|source| {
                RatetableError::Steady {
                    index,
                    phi_x: point.phi_x,
                    phi_y: point.phi_y,
                    omega_s: point.omega_s,
                    source,
                }
            })?;
            out.push(RawRow {
                axis,
                phi_x: point.phi_x,
                phi_y: point.phi_y,
                omega_s: point.omega_s,
                table_rate: w,
                i_x: s.i_x,
                i_y: s.i_y,
            });
        }
    }
    Ok(out)
}

/// The tests at one condition by the configured method (`index` seeds the noise of
/// the closed loop: the RNG of condition `index` is derived from (seed, index)).
pub fn run_condition(
    unit: &Unit,
    point: &GridPoint,
    settings: &CampaignSettings,
    index: usize,
) -> Result<Vec<RawRow>, RatetableError> {
    match settings.method {
        Method::Steady => steady_condition(&unit.truth, point, settings, index),
        Method::ClosedLoop => crate::sim::closed_loop_condition(unit, point, settings, index),
    }
}

/// Runs the campaign: every condition of the grid (in parallel), then the fit of
/// Eq. (20) per condition. Results are collected in grid order, and the noise of
/// each condition is seeded from (seed, condition index), so the output is
/// bit-identical whatever the number of threads.
pub fn run_campaign(
    unit: &Unit,
    grid: &Grid,
    settings: &CampaignSettings,
    observer: &dyn Observer,
) -> Result<CampaignResult, RatetableError> {
    settings.validate()?;
    let points = grid.points();
    if points.is_empty() {
        return Err(RatetableError::EmptyGrid);
    }
    let total = points.len();
    let done = AtomicUsize::new(0);
    let per: Vec<Result<Vec<RawRow>, RatetableError>> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let r = run_condition(unit, p, settings, i);
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            observer.progress(Progress { done: d, total });
            r
        })
        .collect();
    let mut raw = Vec::with_capacity(total * settings.axes.len() * settings.rates.values().len());
    for r in per {
        raw.extend(r?);
    }
    let fits = fit_raw(&raw).map_err(|e| RatetableError::Fit {
        path: "(campaign)".into(),
        line: 0,
        phi_x: e.phi_x,
        phi_y: e.phi_y,
        omega_s: e.omega_s,
        message: e.message,
    })?;
    Ok(CampaignResult { points, raw, fits })
}
