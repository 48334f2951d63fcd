//! The truth an estimator is judged against: random conditions (the quadrant for the
//! paper's networks, single-axis; the disc for the coupled estimator, both rates at
//! once) with the unit's true steady currents there.
use crate::error::{Context as _, Result};
use crate::kit::sampling::{Sample, Sampling};
use gyrowheel_dynamics::steady::{steady_state_with, Condition, DEFAULT_POINTS};
use gyrowheel_dynamics::Unit;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which estimator a campaign calibrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EstimatorKind {
    /// The paper's networks (Eq. 28), single-axis, over the quadrant λ ∈ [0°, 90°].
    Paper,
    /// The coupled second-order estimator, both rates at once, over the disc.
    Coupled,
}

/// The evaluation conditions of an estimator and their true currents.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// The estimator these conditions evaluate (the networks or the coupled estimator).
    pub estimator: EstimatorKind,
    /// (φx, φy, ωs, ω_cx, ω_cy, i_x, i_y) per run: single-axis x then y runs per
    /// condition for the networks, both rates for the coupled estimator.
    pub runs: Vec<[f64; 7]>,
}

/// The evaluation: `n` random conditions (the quadrant for the networks, single-axis;
/// the disc for the coupled estimator, both rates at once), ±`rate_max`.
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::kit::truth::{truth, EstimatorKind};
/// let unit = Unit::design();
/// let t = truth(&unit, EstimatorKind::Paper, 2, 0.05, 7).unwrap();
/// // The networks: a run about x, then about y, per condition.
/// assert_eq!(t.runs.len(), 4);
/// assert_eq!((t.runs[0][4], t.runs[1][3]), (0.0, 0.0));
/// assert_eq!(t, truth(&unit, EstimatorKind::Paper, 2, 0.05, 7).unwrap());
/// // The coupled estimator: both rates at once, one run per condition.
/// let c = truth(&unit, EstimatorKind::Coupled, 2, 0.05, 7).unwrap();
/// assert!(c.runs.len() == 2 && c.runs.iter().all(|r| r[3] != 0.0 && r[4] != 0.0));
/// ```
pub fn truth(
    unit: &Unit,
    kind: EstimatorKind,
    n: usize,
    rate_max: f64,
    seed: u64,
) -> Result<Truth> {
    let mut s = Sampling::of_unit(unit, rate_max);
    if kind == EstimatorKind::Coupled {
        s.lambda_max_deg = 360.0;
    }
    let conds: Vec<Sample> = s.draw(n, seed);
    let pts: Vec<[f64; 5]> = conds
        .iter()
        .flat_map(|c| match kind {
            EstimatorKind::Paper => vec![
                [c.phi_x, c.phi_y, c.omega_s, c.w_x, 0.0],
                [c.phi_x, c.phi_y, c.omega_s, 0.0, c.w_y],
            ],
            EstimatorKind::Coupled => vec![[c.phi_x, c.phi_y, c.omega_s, c.w_x, c.w_y]],
        })
        .collect();
    Ok(Truth {
        estimator: kind,
        runs: steady_runs(unit, &pts, "plan: evaluation steady state")?,
    })
}

/// The unit's true steady currents at each (φx, φy, ωs, ω_cx, ω_cy) of `pts`, in
/// parallel (each run independent, so the result does not depend on the threads), as
/// the runs of a [`Truth`]; `what` names the evaluation in an error.
fn steady_runs(unit: &Unit, pts: &[[f64; 5]], what: &'static str) -> Result<Vec<[f64; 7]>> {
    let runs: Vec<Result<[f64; 7]>> = pts
        .par_iter()
        .map(|&[px, py, ws, wx, wy]| {
            let cond = Condition {
                phi_x: px,
                phi_y: py,
                omega_s: ws,
                omega_c: Vector3::new(wx, wy, 0.0),
            };
            let ss = steady_state_with(&unit.truth, &cond, DEFAULT_POINTS).context(what)?;
            Ok([px, py, ws, wx, wy, ss.i_x, ss.i_y])
        })
        .collect();
    runs.into_iter().collect()
}

/// The coupled estimator's evaluation at the envelope's extremes
/// ([`gyrowheel_ratetable::coupled_accuracy::envelope_extremes`]: the rim tilt at 96
/// directions over the full disc × the spin-rate ends × the 8 boundary points of the
/// rate square ±`rate_max`, 1536 runs), with the unit's true steady currents there.
/// No seed: added to [`truth`]'s random conditions it makes the worst error over the
/// envelope depend little on the random draw.
pub fn envelope_truth(unit: &Unit, rate_max: f64) -> Result<Truth> {
    let pts = gyrowheel_ratetable::coupled_accuracy::envelope_extremes(
        unit.envelope.tilt_max(),
        [0.0, std::f64::consts::TAU],
        [unit.envelope.spin_min, unit.envelope.spin_max],
        rate_max,
    );
    Ok(Truth {
        estimator: EstimatorKind::Coupled,
        runs: steady_runs(unit, &pts, "truth: steady state at the envelope's extremes")?,
    })
}
