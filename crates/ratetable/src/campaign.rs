//! Campaigns: the test procedure of Section 4.2 at every condition of a grid, in
//! parallel (rayon), deterministic whatever the thread count.
use crate::error::RatetableError;
use crate::fit::{fit_raw, FitRow};
use crate::grid::{Grid, GridPoint};
use crate::raw::{Axis, RawProcedure, RawRow};
use crate::settings::{CampaignSettings, Method};
use crate::sim;
use gyrowheel_dynamics::steady::{steady_state_with, Condition};
use gyrowheel_dynamics::{Params, Unit};
use rayon::prelude::*;

pub use gyrowheel_io::observe::{Observer, Silent};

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
    /// The test procedure's columns of the raw file (turned tests, measured rates:
    /// `settings.lab`); empty unless asked for.
    pub procedure: RawProcedure,
}

/// The tests of Section 4.2 at one condition by the closed-loop method.
pub fn closed_loop_condition(
    unit: &Unit,
    point: &GridPoint,
    settings: &CampaignSettings,
    index: usize,
) -> Result<Vec<RawRow>, RatetableError> {
    let rates = settings.rates.values();
    let cl = &settings.closed_loop;
    let err = |message| RatetableError::Simulation {
        index,
        phi_x: point.phi_x,
        phi_y: point.phi_y,
        omega_s: point.omega_s,
        message,
    };
    let row = |axis: Axis, m: &sim::WindowMean| RawRow {
        axis,
        phi_x: point.phi_x,
        phi_y: point.phi_y,
        omega_s: point.omega_s,
        table_rate: m.table_rate,
        i_x: m.i_x,
        i_y: m.i_y,
    };
    let mut out = Vec::with_capacity(rates.len() * settings.axes.len());
    match cl.start {
        sim::Start::Rest => {
            for &axis in &settings.axes {
                let rng = sim::run_rng(settings.seed, index, axis);
                let means = sim::simulate_axis(unit, point, axis, &rates, cl, rng).map_err(err)?;
                out.extend(means.iter().map(|m| row(axis, m)));
            }
        }
        sim::Start::Steady => {
            // The axes in parallel (the rates of an axis are chained); collected in order.
            let means: Vec<Result<Vec<sim::WindowMean>, String>> = settings
                .axes
                .par_iter()
                .map(|&axis| {
                    let rng = |k: usize| sim::test_rng(settings.seed, index, axis, k);
                    sim::simulate_axis_from_steady(unit, point, axis, &rates, cl, &rng)
                })
                .collect();
            for (&axis, m) in settings.axes.iter().zip(means) {
                out.extend(m.map_err(err)?.iter().map(|m| row(axis, m)));
            }
        }
    }
    Ok(out)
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
    let lab = &settings.lab;
    // per axis the upright tests, then (lab.turned) the same rates turned
    let turns: &[bool] = if lab.turned { &[false, true] } else { &[false] };
    let per_condition = rates.len() * settings.axes.len() * turns.len();
    for (a, &axis) in settings.axes.iter().enumerate() {
        for (t, k, w) in turns
            .iter()
            .enumerate()
            .flat_map(|(t, _)| rates.iter().enumerate().map(move |(k, &w)| (t, k, w)))
        {
            // The true table motion (crate::lab): the indicated rate `w` is what is recorded.
            let test = (a * turns.len() + t) * rates.len() + k;
            let ripple = lab.ripple_offset(settings.seed, index * per_condition + test);
            let cond = Condition {
                phi_x: point.phi_x,
                phi_y: point.phi_y,
                omega_s: point.omega_s,
                omega_c: lab.true_rate_as(axis.direction(), w, ripple, turns[t]),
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
        Method::ClosedLoop => closed_loop_condition(unit, point, settings, index),
    }
}

/// Runs the campaign: every condition of the grid (in parallel), the laboratory
/// errors of `settings.lab` if any ([`crate::lab`], in test order), then the fit of
/// Eq. (20) per condition. Results are collected in grid order, and the noise of
/// each condition is seeded from (seed, condition index), so the output is
/// bit-identical whatever the number of threads.
pub fn run_campaign(
    unit: &Unit,
    grid: &Grid,
    settings: &CampaignSettings,
    observer: &dyn Observer,
) -> Result<CampaignResult, RatetableError> {
    settings.check()?;
    let points = grid.points();
    if points.is_empty() {
        return Err(RatetableError::EmptyGrid);
    }
    // the one envelope rule: every condition inside the unit's envelope, before any work
    for (index, p) in points.iter().enumerate() {
        crate::grid::check_point(unit, p).map_err(|source| RatetableError::Steady {
            index,
            phi_x: p.phi_x,
            phi_y: p.phi_y,
            omega_s: p.omega_s,
            source,
        })?;
    }
    let total = points.len();
    let per: Vec<Result<Vec<RawRow>, RatetableError>> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            if observer.cancelled() {
                return Err(RatetableError::Cancelled);
            }
            let r = run_condition(unit, p, settings, i);
            // One step per finished condition (the caller started the stage).
            observer.inc(1);
            r
        })
        .collect();
    let mut raw = Vec::with_capacity(total * settings.axes.len() * settings.rates.values().len());
    for r in per {
        raw.extend(r?);
    }
    let lab = &settings.lab;
    let mut procedure = RawProcedure::default();
    if lab.turned {
        let n = settings.rates.values().len();
        procedure.turned = (0..raw.len()).map(|i| (i / n) % 2 == 1).collect();
    }
    if let Some(m) = lab.measured_rates(settings.seed, &raw) {
        procedure.measured_rate = m;
    }
    if !lab.is_off() {
        lab.apply_to_currents(settings.seed, &mut raw)?;
    }
    let fits = fit_raw(&raw).map_err(|e| RatetableError::FitInMemory {
        source_name: "simulated campaign".into(),
        phi_x: e.phi_x,
        phi_y: e.phi_y,
        omega_s: e.omega_s,
        message: e.message,
    })?;
    Ok(CampaignResult {
        points,
        raw,
        fits,
        procedure,
    })
}

/// The closed-loop campaign beside the steady one on the same grid: both fit tables
/// (k_tx, k_ty, δ_rex, δ_rey per condition) and their largest differences.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodComparison {
    /// The conditions, in grid order.
    pub points: Vec<GridPoint>,
    /// The fit of Eq. (20) by the steady method (the ideal loop, model.md §6).
    pub steady: Vec<FitRow>,
    /// The fit of Eq. (20) by the closed-loop simulation.
    pub closed_loop: Vec<FitRow>,
    /// Largest |Δδ| over δ_rex and δ_rey and the conditions, rad/s.
    pub max_abs_delta: f64,
    /// Largest relative |Δk| over k_tx and k_ty and the conditions.
    pub max_rel_k: f64,
    /// Largest |Δi| over every test (i_x and i_y), A.
    pub max_abs_current: f64,
    /// Index (in `points`) of the condition with the largest |Δδ|.
    pub worst_delta_at: usize,
    /// Index (in `points`) of the condition with the largest relative |Δk|.
    pub worst_k_at: usize,
}

/// Runs the campaign on `grid` by both methods with the same `settings` (its
/// `method` is ignored) and compares them; the report shows this on a reduced grid
/// ([`Grid::paper_every`]). Progress is that of the closed loop.
pub fn compare_methods(
    unit: &Unit,
    grid: &Grid,
    settings: &CampaignSettings,
    observer: &dyn Observer,
) -> Result<MethodComparison, RatetableError> {
    let with = |method| CampaignSettings {
        method,
        ..settings.clone()
    };
    let st = run_campaign(unit, grid, &with(Method::Steady), &Silent)?;
    let cl = run_campaign(unit, grid, &with(Method::ClosedLoop), observer)?;
    let mut c = MethodComparison {
        points: st.points,
        steady: st.fits,
        closed_loop: cl.fits,
        max_abs_delta: 0.0,
        max_rel_k: 0.0,
        max_abs_current: 0.0,
        worst_delta_at: 0,
        worst_k_at: 0,
    };
    for (i, (a, b)) in c.closed_loop.iter().zip(&c.steady).enumerate() {
        let dd = (a.delta_rex - b.delta_rex)
            .abs()
            .max((a.delta_rey - b.delta_rey).abs());
        let dk = ((a.k_tx - b.k_tx) / b.k_tx)
            .abs()
            .max(((a.k_ty - b.k_ty) / b.k_ty).abs());
        if dd > c.max_abs_delta {
            (c.max_abs_delta, c.worst_delta_at) = (dd, i);
        }
        if dk > c.max_rel_k {
            (c.max_rel_k, c.worst_k_at) = (dk, i);
        }
    }
    for (a, b) in cl.raw.iter().zip(&st.raw) {
        let di = (a.i_x - b.i_x).abs().max((a.i_y - b.i_y).abs());
        c.max_abs_current = c.max_abs_current.max(di);
    }
    Ok(c)
}
