//! The least-squares fit of Eq. (20) (Section 4.2) and `campaign.csv`.
//!
//! x_c on the table (Eq. 19): ω_k = −k_ty i_yk − δ_rex, so with the regressor
//! u_k = −i_yk,
//!
//! k_ty = Σ(−i_yk + ī_y)(ω_k − ω̄) / Σ(−i_yk + ī_y)²,   δ_rex = −ω̄ − k_ty ī_y   (Eq. 20).
//!
//! y_c on the table: ω_k = k_tx i_xk − δ_rey (Eq. 18), u_k = i_xk,
//!
//! k_tx = Σ(i_xk − ī_x)(ω_k − ω̄) / Σ(i_xk − ī_x)²,   δ_rey = k_tx ī_x − ω̄.
//!
//! The residuals ω_k − (k u_k − δ) are reported as their RMS (rad/s). Both currents
//! are recorded in every test; the cross-axis slopes (i_x against the rate about x_c,
//! i_y against the rate about y_c) are fitted too and reported, since they cost nothing.
//! Rows on the `xy` axis are accepted and ignored by Eq. (20).
use crate::error::RatetableError;
use crate::raw::{Axis, RawData, RawRow};
use gyrowheel_io::{Cell, TableWriter};
use std::collections::HashMap;
use std::path::Path;

/// One line of `campaign.csv`: the identified torque factors and equivalent rates at
/// an operating condition (φx, φy, ωs), with the fit residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitRow {
    /// Case-frame tilt φx of the condition, rad.
    pub phi_x: f64,
    /// Case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// Torque factor k_tx, (rad/s)/A (y_c on the table, from i_x).
    pub k_tx: f64,
    /// Torque factor k_ty, (rad/s)/A (x_c on the table, from i_y).
    pub k_ty: f64,
    /// Equivalent rate δ_rex, rad/s.
    pub delta_rex: f64,
    /// Equivalent rate δ_rey, rad/s.
    pub delta_rey: f64,
    /// RMS residual of the x-axis fit (ω_k − (−k_ty i_yk − δ_rex)), rad/s.
    pub rms_x: f64,
    /// RMS residual of the y-axis fit (ω_k − (k_tx i_xk − δ_rey)), rad/s.
    pub rms_y: f64,
    /// Number of x-axis tests.
    pub n_x: usize,
    /// Number of y-axis tests.
    pub n_y: usize,
    /// Cross-axis slope d i_x / dω on the x-axis tests, A/(rad/s).
    pub cross_x: f64,
    /// Cross-axis slope d i_y / dω on the y-axis tests, A/(rad/s).
    pub cross_y: f64,
}

impl FitRow {
    /// The four coefficients of Eq. (26) this fit found; `.rates(i_x, i_y)` is Eq. (18).
    pub fn coefficients(&self) -> gyrowheel_estimator::Coefficients {
        gyrowheel_estimator::Coefficients {
            delta_rex: self.delta_rex,
            delta_rey: self.delta_rey,
            k_tx: self.k_tx,
            k_ty: self.k_ty,
        }
    }
}

/// The columns of `campaign.csv`, in the order written.
pub const CAMPAIGN_COLUMNS: [&str; 13] = [
    "phi_x",
    "phi_y",
    "omega_s",
    "k_tx",
    "k_ty",
    "delta_rex",
    "delta_rey",
    "rms_x",
    "rms_y",
    "n_x",
    "n_y",
    "cross_x",
    "cross_y",
];

/// A straight-line least-squares fit ω = k u − δ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// Slope k.
    pub k: f64,
    /// Offset δ (ω = k u − δ).
    pub delta: f64,
    /// RMS of the residuals ω_k − (k u_k − δ).
    pub rms: f64,
}

/// Fits ω = k u − δ by least squares in the centred form of Eq. (20). `None` when
/// fewer than two points or the regressor does not vary.
pub fn fit_line(u: &[f64], w: &[f64]) -> Option<LineFit> {
    let n = u.len();
    if n < 2 || w.len() != n {
        return None;
    }
    let ub = u.iter().sum::<f64>() / n as f64;
    let wb = w.iter().sum::<f64>() / n as f64;
    let (mut suw, mut suu) = (0.0, 0.0);
    for (&ui, &wi) in u.iter().zip(w) {
        suw += (ui - ub) * (wi - wb);
        suu += (ui - ub) * (ui - ub);
    }
    if suu.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !suu.is_finite() {
        return None;
    }
    let k = suw / suu;
    let delta = k * ub - wb;
    let ss: f64 = u
        .iter()
        .zip(w)
        .map(|(&ui, &wi)| {
            let r = wi - (k * ui - delta);
            r * r
        })
        .sum();
    Some(LineFit {
        k,
        delta,
        rms: (ss / n as f64).sqrt(),
    })
}

/// The slope of y against x by least squares (cross-axis responses); NaN-free: 0 when
/// x does not vary.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let xb = x.iter().sum::<f64>() / n;
    let yb = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (&a, &b) in x.iter().zip(y) {
        sxy += (a - xb) * (b - yb);
        sxx += (a - xb) * (a - xb);
    }
    if sxx > 0.0 {
        sxy / sxx
    } else {
        0.0
    }
}

/// Why a condition cannot be fitted; `row` indexes the rows given to [`fit_raw`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("row {row}: condition (phi_x = {}, phi_y = {}, omega_s = {}): {message}", gyrowheel_io::fmt_short(*.phi_x), gyrowheel_io::fmt_short(*.phi_y), gyrowheel_io::fmt_short(*.omega_s))]
pub struct FitIssue {
    /// The row (index into the rows given, from 0) where the problem shows: the
    /// first of the condition, or of its tests on the axis concerned.
    pub row: usize,
    /// Its tilt φx, rad.
    pub phi_x: f64,
    /// Its tilt φy, rad.
    pub phi_y: f64,
    /// Its spin rate ωs, rad/s.
    pub omega_s: f64,
    /// What is wrong with it.
    pub message: String,
}

/// The grouping key of a condition: the exact values (−0 taken as +0).
fn key(r: &RawRow) -> [u64; 3] {
    [
        (r.phi_x + 0.0).to_bits(),
        (r.phi_y + 0.0).to_bits(),
        (r.omega_s + 0.0).to_bits(),
    ]
}

/// Groups raw rows by condition (φx, φy, ωs), exactly, in order of first appearance,
/// and fits Eq. (20) on each: x-axis tests give k_ty, δ_rex; y-axis tests k_tx, δ_rey.
///
/// Every condition needs both axes, each with at least two distinct table rates and
/// currents that vary.
pub fn fit_raw(rows: &[RawRow]) -> Result<Vec<FitRow>, FitIssue> {
    groups(rows)
        .iter()
        .map(|g| fit_condition(rows, g))
        .collect()
}

/// The rows of each condition (φx, φy, ωs), grouped exactly, in order of first
/// appearance (the order of [`fit_raw`]'s output).
pub(crate) fn groups(rows: &[RawRow]) -> Vec<Vec<usize>> {
    let mut order: Vec<Vec<usize>> = Vec::new();
    let mut index: HashMap<[u64; 3], usize> = HashMap::new();
    for (i, r) in rows.iter().enumerate() {
        let g = *index.entry(key(r)).or_insert_with(|| {
            order.push(Vec::new());
            order.len() - 1
        });
        order[g].push(i);
    }
    order
}

fn fit_condition(rows: &[RawRow], group: &[usize]) -> Result<FitRow, FitIssue> {
    let first = &rows[group[0]];
    let issue = |row: usize, message: String| FitIssue {
        row,
        phi_x: first.phi_x,
        phi_y: first.phi_y,
        omega_s: first.omega_s,
        message,
    };
    let pick = |axis: Axis| -> Vec<usize> {
        group
            .iter()
            .copied()
            .filter(|&i| rows[i].axis == axis)
            .collect()
    };
    let xs = pick(Axis::X);
    let ys = pick(Axis::Y);
    for (axis, sel, other) in [(Axis::X, &xs, Axis::Y), (Axis::Y, &ys, Axis::X)] {
        if sel.is_empty() {
            return Err(issue(
                group[0],
                format!(
                    "no test with the {} axis on the table (only `{}`): Eq. (20) needs both x and y",
                    axis.name(),
                    other.name()
                ),
            ));
        }
        let mut rates: Vec<f64> = sel.iter().map(|&i| rows[i].table_rate).collect();
        rates.sort_by(f64::total_cmp);
        rates.dedup();
        if rates.len() < 2 {
            return Err(issue(
                sel[0],
                format!(
                    "fewer than two distinct table rates on the {} axis ({} test(s) at {} rad/s): the fit of Eq. (20) needs at least two",
                    axis.name(),
                    sel.len(),
                    rates[0]
                ),
            ));
        }
    }
    let wx: Vec<f64> = xs.iter().map(|&i| rows[i].table_rate).collect();
    let ux: Vec<f64> = xs.iter().map(|&i| -rows[i].i_y).collect();
    let wy: Vec<f64> = ys.iter().map(|&i| rows[i].table_rate).collect();
    let uy: Vec<f64> = ys.iter().map(|&i| rows[i].i_x).collect();
    let fx = fit_line(&ux, &wx).ok_or_else(|| {
        issue(
            xs[0],
            "the current i_y does not vary with the table rate on the x axis".into(),
        )
    })?;
    let fy = fit_line(&uy, &wy).ok_or_else(|| {
        issue(
            ys[0],
            "the current i_x does not vary with the table rate on the y axis".into(),
        )
    })?;
    let cix: Vec<f64> = xs.iter().map(|&i| rows[i].i_x).collect();
    let ciy: Vec<f64> = ys.iter().map(|&i| rows[i].i_y).collect();
    Ok(FitRow {
        phi_x: first.phi_x,
        phi_y: first.phi_y,
        omega_s: first.omega_s,
        k_tx: fy.k,
        k_ty: fx.k,
        delta_rex: fx.delta,
        delta_rey: fy.delta,
        rms_x: fx.rms,
        rms_y: fy.rms,
        n_x: xs.len(),
        n_y: ys.len(),
        cross_x: slope(&wx, &cix),
        cross_y: slope(&wy, &ciy),
    })
}

impl RawData {
    /// [`fit_raw`] with errors naming this file and the line (or, for rows made in
    /// memory, the source's name only: [`RawData::fit_error`]).
    pub fn fit(&self) -> Result<Vec<FitRow>, RatetableError> {
        fit_raw(&self.rows)
            .map_err(|e| self.fit_error(e.row, e.phi_x, e.phi_y, e.omega_s, e.message))
    }

    /// The error of a condition whose first row is `row`: at its file line when the
    /// rows were read from a file, else naming the source without a location.
    pub fn fit_error(
        &self,
        row: usize,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
        message: String,
    ) -> RatetableError {
        match self.lines.get(row) {
            Some(&line) => RatetableError::Fit {
                path: self.path.clone(),
                line,
                phi_x,
                phi_y,
                omega_s,
                message,
            },
            None => RatetableError::FitInMemory {
                source_name: self.path.display().to_string(),
                phi_x,
                phi_y,
                omega_s,
                message,
            },
        }
    }
}

/// The fit rows as a `campaign.csv` table.
pub fn campaign_table(fits: &[FitRow]) -> TableWriter {
    let mut w = TableWriter::new(&CAMPAIGN_COLUMNS);
    for f in fits {
        w.push(&[
            Cell::F(f.phi_x),
            Cell::F(f.phi_y),
            Cell::F(f.omega_s),
            Cell::F(f.k_tx),
            Cell::F(f.k_ty),
            Cell::F(f.delta_rex),
            Cell::F(f.delta_rey),
            Cell::F(f.rms_x),
            Cell::F(f.rms_y),
            Cell::U(f.n_x as u64),
            Cell::U(f.n_y as u64),
            Cell::F(f.cross_x),
            Cell::F(f.cross_y),
        ]);
    }
    w
}

/// Writes `campaign.csv` atomically.
pub fn write_campaign(path: impl AsRef<Path>, fits: &[FitRow]) -> Result<(), RatetableError> {
    campaign_table(fits).write(path)?;
    Ok(())
}
