//! The linearized baseline's parameter sensitivity: the paper's Table 2 (model.md §8).
//!
//! Eq. (14) is linear in the tilt: with T_c/h_s of Eq. (15) taken as known, the rate
//! error due to a parameter off its design value is the difference of the residual
//! terms, Δω = r(design) − r(true) with r = Eq. (14) at T_c = 0. For a tilt of
//! magnitude φ in direction λ, Δω(λ) = φ (A cos λ + B sin λ) where A, B are the errors
//! at a unit tilt along x and along y; its maximum over the direction is φ·hypot(A, B)
//! at λ = atan2(B, A) (exact, no grid). The spin range is searched on a grid that
//! includes its ends, and both signs of the deviation are tried.
//!
//! Reading B ("T_c known" instead of "T_c/h_s known") is computed beside it: the coil
//! torque is known, so a wrong h_s also scales the torque term; the rate applied is
//! then ±`rate` (the table's largest rate) and the direction is searched on a grid.
//!
//! Reading C reproduces the paper's I_rs row (the one row readings A and B do not):
//! as A, but with the true values' spring term K·φ/h_s kept over the *design* h_s
//! while the damping and dynamic-tuning terms go over the true h_s. The other rows are
//! the same as A's (their parameters do not change h_s, or, for I_gs, only through
//! I_gs/2 in h_s). The physics supports A: a wrong I_rs changes h_s, and Eq. (14)
//! divides every term by the one h_s the unit has, the spring term included.
use crate::kit::progress::Progress;
use crate::kit::study::{Checked, Study};
use gyrowheel_dynamics::linear::rates_eq14;
use gyrowheel_dynamics::{Params, Unit};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of the Table 2 computation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Table2Settings {
    /// Tilt magnitudes, degrees (the paper: 0.5° and 4°).
    pub tilts_deg: Vec<f64>,
    /// Fractional deviation of the one parameter (the paper: ±10 %).
    pub deviation: f64,
    /// Spin-rate grid points over the unit's spin range (ends included).
    pub spin_points: usize,
    /// Direction grid points over [0, 2π) for reading B.
    pub lambda_points: usize,
}

impl Default for Table2Settings {
    fn default() -> Self {
        Table2Settings {
            tilts_deg: vec![0.5, 4.0],
            deviation: 0.1,
            spin_points: 2001,
            lambda_points: 720,
        }
    }
}

/// The parameters of the paper's Table 2: (field name, label).
pub const TABLE2_PARAMS: [(&str, &str); 6] = [
    ("i_gt", "I_gt"),
    ("i_gs", "I_gs"),
    ("i_rs", "I_rs"),
    ("k_x", "K_x"),
    ("k_y", "K_y"),
    ("c_g", "C_g"),
];

/// Where one axis' maximum error was found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisMax {
    /// max |Δω|, rad/s.
    pub error: f64,
    /// Spin rate of the maximum, rad/s.
    pub omega_s: f64,
    /// Tilt direction of the maximum, degrees.
    pub lambda_deg: f64,
    /// Sign of the deviation at the maximum (+1 or −1).
    pub sign: f64,
}

/// One row of Table 2 at one tilt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table2Row {
    /// The deviated parameter's field name in the unit file (`i_gt`, `k_x`, …).
    pub parameter: String,
    /// The parameter as the paper's Table 2 prints it (I_gt, K_x, …).
    pub label: String,
    /// The tilt φ of the row, degrees.
    pub tilt_deg: f64,
    /// Reading A (model.md §8): T_c/h_s known.
    pub x: AxisMax,
    /// Reading A about y_c.
    pub y: AxisMax,
    /// Reading B: T_c known, rates ±`rate_b` applied on the measured axis.
    pub x_tc_known: f64,
    /// Reading B about y_c, rad/s.
    pub y_tc_known: f64,
    /// Reading C: as A, but the spring term K·φ/h_s of the true values kept over the
    /// design h_s (the damping and gyroscopic terms over the true h_s); max over spin
    /// and direction (exact), both signs.
    pub x_spring_design_h: f64,
    /// Reading C about y_c, rad/s.
    pub y_spring_design_h: f64,
}

/// Table 2 with its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table2 {
    /// The settings run.
    pub settings: Table2Settings,
    /// The smallest spin rate of the unit's envelope, rad/s (the maximum is taken over it).
    pub spin_min: f64,
    /// The largest spin rate of the unit's envelope, rad/s.
    pub spin_max: f64,
    /// Rate applied in reading B, rad/s.
    pub rate_b: f64,
    /// What reading A is, for people.
    pub reading_a: String,
    /// What reading B is, for people.
    pub reading_b: String,
    /// What reading C is, for people.
    pub reading_c: String,
    /// One row per parameter and tilt.
    pub rows: Vec<Table2Row>,
}

/// The paper's Table 2 (Zhao et al. 2017): parameter, |Δω| at 0.5° and at 4° (the
/// x and y columns print the same values), rad/s.
pub const PAPER_TABLE2: [(&str, f64, f64); 6] = [
    ("I_gt", 3.137e-4, 2.510e-3),
    ("I_gs", 2.220e-4, 1.776e-3),
    ("I_rs", 1.019e-4, 8.150e-4),
    ("K_x", 4.690e-5, 3.752e-4),
    ("K_y", 4.690e-5, 3.752e-4),
    ("C_g", 4.220e-9, 3.376e-8),
];

/// (ours − paper) in units of the last digit of the paper's 4-digit value.
pub fn last_digit_units(ours: f64, paper: f64) -> f64 {
    let unit = 10f64.powi(paper.abs().log10().floor() as i32 - 3);
    (ours - paper) / unit
}

/// One row of our Table 2 beside the paper's printed cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2Cell {
    /// Index of the row in [`Table2::rows`].
    pub row: usize,
    /// The paper's value at the row's tilt (it prints 0.5° and 4° only).
    pub paper: Option<f64>,
    /// Reading A: max of the x and y errors, and (it − paper) in units of the paper's
    /// last printed digit.
    pub a: f64,
    /// (a − paper) in units of the paper's last printed digit (None: no paper cell).
    pub a_digits: Option<f64>,
    /// Reading C: max of the x and y errors, and its last-digit difference.
    pub c: f64,
    /// (c − paper) in units of the paper's last printed digit.
    pub c_digits: Option<f64>,
}

impl Table2Cell {
    /// Reading A within one unit of the paper's last printed digit (None: no paper cell).
    pub fn a_agrees(&self) -> Option<bool> {
        self.a_digits.map(|d| d.abs() <= 1.0)
    }

    /// Reading C within one unit of the paper's last printed digit.
    pub fn c_agrees(&self) -> Option<bool> {
        self.c_digits.map(|d| d.abs() <= 1.0)
    }
}

/// Our Table 2 against the paper's: the rows of its parameters in its order.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2Comparison {
    /// One cell per row of the paper's parameters, in its order.
    pub cells: Vec<Table2Cell>,
    /// The first I_rs cell and its reading A as a fraction of the paper's cell (of
    /// the paper's 0.5° cell when the row's tilt is not printed).
    pub i_rs: Option<(usize, f64, f64)>,
}

impl Table2Comparison {
    /// The comparison of `t` with [`PAPER_TABLE2`].
    pub fn of(t: &Table2) -> Table2Comparison {
        let mut cells = Vec::new();
        for (label, p05, p4) in PAPER_TABLE2 {
            for (i, r) in t.rows.iter().enumerate().filter(|(_, r)| r.label == label) {
                let paper = if (r.tilt_deg - 0.5).abs() < 1e-9 {
                    Some(p05)
                } else if (r.tilt_deg - 4.0).abs() < 1e-9 {
                    Some(p4)
                } else {
                    None
                };
                let a = r.x.error.max(r.y.error);
                let c = r.x_spring_design_h.max(r.y_spring_design_h);
                cells.push(Table2Cell {
                    row: i,
                    paper,
                    a,
                    a_digits: paper.map(|p| last_digit_units(a, p)),
                    c,
                    c_digits: paper.map(|p| last_digit_units(c, p)),
                });
            }
        }
        let i_rs = cells
            .iter()
            .position(|c| t.rows[c.row].parameter == "i_rs")
            .map(|k| {
                let paper = cells[k].paper.unwrap_or(PAPER_TABLE2[2].1);
                (k, paper, t.rows[cells[k].row].x.error / paper)
            });
        Table2Comparison { cells, i_rs }
    }

    /// The cells with a paper value whose reading A agrees (`true`) or differs.
    pub fn a_cells(&self, agree: bool) -> impl Iterator<Item = &Table2Cell> {
        self.cells
            .iter()
            .filter(move |c| c.a_agrees() == Some(agree))
    }

    /// (cells of reading C within a last digit, cells with a paper value).
    pub fn c_matches(&self) -> (usize, usize) {
        let v: Vec<bool> = self.cells.iter().filter_map(|c| c.c_agrees()).collect();
        (v.iter().filter(|b| **b).count(), v.len())
    }
}

/// The design values with one parameter scaled by (1 + d).
fn deviated(design: &Params, name: &str, d: f64) -> crate::error::Result<Params> {
    let mut p = *design;
    let f = match name {
        "i_gt" => &mut p.i_gt,
        "i_gs" => &mut p.i_gs,
        "i_rs" => &mut p.i_rs,
        "k_x" => &mut p.k_x,
        "k_y" => &mut p.k_y,
        "c_g" => &mut p.c_g,
        _ => {
            return Err(crate::error::StudyError::input(
                "parameter",
                format!("table2: unknown parameter `{name}`"),
            ))
        }
    };
    *f *= 1.0 + d;
    Ok(p)
}

fn linspace(a: f64, b: f64, n: usize) -> impl Iterator<Item = f64> {
    let n = n.max(2);
    (0..n).map(move |k| {
        if k + 1 == n {
            b
        } else {
            a + (b - a) * k as f64 / (n - 1) as f64
        }
    })
}

/// The residual terms of Eq. (14) (T_c = 0) at a tilt.
fn residual(p: &Params, px: f64, py: f64, ws: f64) -> (f64, f64) {
    rates_eq14(p, px, py, ws, 0.0, 0.0)
}

/// Reading C's residual of the true values: the spring term K·φ over the design h_s,
/// the dynamic-tuning (gyroscopic) term (I_gt − I_gs/2) ωs² φ and the damping term
/// C_g ωs φ over the true h_s.
fn residual_c(design: &Params, truth: &Params, px: f64, py: f64, ws: f64) -> (f64, f64) {
    let (hd, ht) = (design.h_s(ws), truth.h_s(ws));
    let spring = 0.5 * (truth.k_x + truth.k_y);
    let dynamic = (truth.i_gt - 0.5 * truth.i_gs) * ws * ws;
    let cg = truth.c_g * ws;
    (
        spring * py / hd - dynamic * py / ht - cg * px / ht,
        -spring * px / hd + dynamic * px / ht - cg * py / ht,
    )
}

/// Reading B at one condition: the coil torque that holds true rate `w` on one axis
/// by the true Eq. (14), then the design Eq. (14) from that torque; the error.
fn tc_known_error(
    design: &Params,
    truth: &Params,
    px: f64,
    py: f64,
    ws: f64,
    w: f64,
    axis_x: bool,
) -> f64 {
    let (wx, wy) = if axis_x { (w, 0.0) } else { (0.0, w) };
    // Eq. (14) inverted with the true values: T_cy = −h ω_cx + r_x h, T_cx = h ω_cy − r_y h
    // where (r_x, r_y) are the residual terms: ω = (−T_cy, T_cx)/h + r.
    let h = truth.h_s(ws);
    let (rx, ry) = residual(truth, px, py, ws);
    let t_cy = -h * (wx - rx);
    let t_cx = h * (wy - ry);
    let (ex, ey) = rates_eq14(design, px, py, ws, t_cx, t_cy);
    if axis_x {
        ex - wx
    } else {
        ey - wy
    }
}

impl Table2Settings {
    /// Checks the values once (errors name the parameter): the settings
    /// [`Table2Study::run`] takes.
    pub fn check(self) -> crate::error::Result<Checked<Table2Settings>> {
        self.validate()?;
        Ok(Checked::new(self))
    }

    /// The checks of [`Table2Settings::check`] (the evaluation's check runs them on
    /// its `table2`).
    pub(crate) fn validate(&self) -> crate::error::Result<()> {
        let s = self;
        crate::error::ensure_setting!(
            s.deviation.is_finite() && s.deviation > 0.0 && s.deviation < 1.0,
            "table2.deviation",
            "table2.deviation = {}: must be a fraction in (0, 1)",
            s.deviation
        );
        crate::error::ensure_setting!(
            s.spin_points >= 2,
            "table2.spin_points",
            "table2.spin_points = {}: at least 2",
            s.spin_points
        );
        crate::error::ensure_setting!(
            s.lambda_points >= 4,
            "table2.lambda_points",
            "table2.lambda_points = {}: at least 4",
            s.lambda_points
        );
        for &t in &s.tilts_deg {
            crate::error::ensure_setting!(
                t.is_finite() && t > 0.0 && t < 45.0,
                "table2.tilts_deg",
                "table2.tilts_deg: {t}: must be in (0, 45)"
            );
        }
        Ok(())
    }
}

/// What Table 2 reads beyond its settings.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// The unit: its design values and spin range.
    pub unit: &'a Unit,
    /// The rate of reading B (the table's largest rate), rad/s.
    pub rate_b: f64,
}

/// The paper's Table 2: [`Table2Settings`] → [`Checked`] → [`Table2Study::run`] →
/// [`Table2`].
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_studies::kit::study::Study;
/// use gyrowheel_studies::table2::{Inputs, Table2Settings, Table2Study};
///
/// // A coarse spin grid: six parameters × two tilts, in a moment.
/// let s = Table2Settings { spin_points: 11, lambda_points: 8, ..Table2Settings::default() };
/// let unit = Unit::design();
/// let t = Table2Study::run(
///     &Table2Study::check(s).unwrap(),
///     &Inputs { unit: &unit, rate_b: 0.05 },
///     &gyrowheel_studies::Silent,
/// )
/// .unwrap();
/// assert_eq!(t.rows.len(), 12);
/// ```
pub struct Table2Study;

impl Study for Table2Study {
    type Settings = Table2Settings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = Table2;

    fn check(settings: Table2Settings) -> crate::error::Result<Checked<Table2Settings>> {
        settings.check()
    }

    /// Computes the table (no progress is reported: it takes a moment).
    fn run(
        s: &Checked<Table2Settings>,
        inputs: &Inputs<'_>,
        _progress: &dyn Progress,
    ) -> crate::error::Result<Table2> {
        table2(inputs.unit, s, inputs.rate_b)
    }
}

/// Computes Table 2 for a unit's design values and spin range (the settings checked).
pub(crate) fn table2(unit: &Unit, s: &Table2Settings, rate_b: f64) -> crate::error::Result<Table2> {
    let design = unit.design;
    let (smin, smax) = (unit.envelope.spin_min, unit.envelope.spin_max);
    // One row per (parameter, tilt), computed in parallel, collected in table order.
    let jobs: Vec<(&str, &str, f64)> = TABLE2_PARAMS
        .iter()
        .flat_map(|&(name, label)| s.tilts_deg.iter().map(move |&t| (name, label, t)))
        .collect();
    let rows = jobs
        .par_iter()
        .map(
            |&(name, label, tilt_deg)| -> crate::error::Result<Table2Row> {
                let truths = [
                    (1.0, deviated(&design, name, s.deviation)?),
                    (-1.0, deviated(&design, name, -s.deviation)?),
                ];
                let phi = tilt_deg.to_radians();
                let mut x = AxisMax {
                    error: -1.0,
                    omega_s: 0.0,
                    lambda_deg: 0.0,
                    sign: 0.0,
                };
                let mut y = x;
                let (mut xb, mut yb) = (0.0f64, 0.0f64);
                let (mut xc, mut yc) = (0.0f64, 0.0f64);
                for &(sign, truth) in &truths {
                    for ws in linspace(smin, smax, s.spin_points) {
                        let (dx0, dy0) = residual(&design, 1.0, 0.0, ws);
                        let (tx0, ty0) = residual_c(&design, &truth, 1.0, 0.0, ws);
                        let (dx1, dy1) = residual(&design, 0.0, 1.0, ws);
                        let (tx1, ty1) = residual_c(&design, &truth, 0.0, 1.0, ws);
                        xc = xc.max(phi * (dx0 - tx0).hypot(dx1 - tx1));
                        yc = yc.max(phi * (dy0 - ty0).hypot(dy1 - ty1));
                    }
                    for ws in linspace(smin, smax, s.spin_points) {
                        // Unit tilts along x and y (Eq. 14 is linear in the tilt).
                        let (dx0, dy0) = residual(&design, 1.0, 0.0, ws);
                        let (tx0, ty0) = residual(&truth, 1.0, 0.0, ws);
                        let (dx1, dy1) = residual(&design, 0.0, 1.0, ws);
                        let (tx1, ty1) = residual(&truth, 0.0, 1.0, ws);
                        let (ax, bx) = (dx0 - tx0, dx1 - tx1);
                        let (ay, by) = (dy0 - ty0, dy1 - ty1);
                        let ex = phi * ax.hypot(bx);
                        if ex > x.error {
                            x = AxisMax {
                                error: ex,
                                omega_s: ws,
                                lambda_deg: bx.atan2(ax).to_degrees(),
                                sign,
                            };
                        }
                        let ey = phi * ay.hypot(by);
                        if ey > y.error {
                            y = AxisMax {
                                error: ey,
                                omega_s: ws,
                                lambda_deg: by.atan2(ay).to_degrees(),
                                sign,
                            };
                        }
                    }
                    for ws in linspace(smin, smax, 201) {
                        for k in 0..s.lambda_points {
                            let lam = std::f64::consts::TAU * k as f64 / s.lambda_points as f64;
                            let (px, py) = (phi * lam.cos(), phi * lam.sin());
                            for w in [rate_b, -rate_b] {
                                xb = xb.max(
                                    tc_known_error(&design, &truth, px, py, ws, w, true).abs(),
                                );
                                yb = yb.max(
                                    tc_known_error(&design, &truth, px, py, ws, w, false).abs(),
                                );
                            }
                        }
                    }
                }
                Ok(Table2Row {
                    parameter: name.to_string(),
                    label: label.to_string(),
                    tilt_deg,
                    x,
                    y,
                    x_tc_known: xb,
                    y_tc_known: yb,
                    x_spring_design_h: xc,
                    y_spring_design_h: yc,
                })
            },
        )
        .collect::<crate::error::Result<Vec<_>>>()?;
    Ok(Table2 {
        settings: s.clone(),
        spin_min: smin,
        spin_max: smax,
        rate_b,
        reading_a: "T_c/h_s of Eq. (15) known; error = residual terms of Eq. (14) with design values minus with true values; max over the spin range (grid, ends included), the tilt direction (exact) and the sign of the deviation".into(),
        reading_b: "T_c = k_c·i known (not T_c/h_s): a wrong h_s also scales the torque term; true rate ±rate_b on the measured axis; max over spin (201 points), direction (grid) and sign".into(),
        reading_c: "as A, but the true spring term K·φ kept over the design h_s (the damping and gyroscopic terms over the true h_s)".into(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn i_gt_row_matches_the_closed_form() {
        let unit = Unit::design();
        let s = Table2Settings {
            tilts_deg: vec![0.5],
            lambda_points: 8,
            ..Default::default()
        };
        let t = table2(&unit, &s, 0.05).unwrap();
        let row = t.rows.iter().find(|r| r.parameter == "i_gt").unwrap();
        // ΔI_gt ωs² φ / h_s at the top of the spin range.
        let p = Params::DESIGN;
        let ws = 180.64;
        let want = 0.1 * p.i_gt * ws * ws * 0.5f64.to_radians() / p.h_s(ws);
        assert!(
            (row.x.error - want).abs() < 1e-9 * want,
            "{} vs {want}",
            row.x.error
        );
        assert!((row.y.error - want).abs() < 1e-9 * want);
    }

    #[test]
    fn the_comparison_counts_last_digits_of_the_paper() {
        let unit = Unit::design();
        let s = Table2Settings {
            tilts_deg: vec![0.5, 1.0],
            spin_points: 11,
            lambda_points: 8,
            ..Default::default()
        };
        let mut t = table2(&unit, &s, 0.05).unwrap();
        // I_gt at 0.5° one half last digit above the paper, K_x two digits below.
        for r in &mut t.rows {
            let (a, c) = match (r.label.as_str(), r.tilt_deg == 0.5) {
                ("I_gt", true) => (3.1375e-4, 3.1375e-4),
                ("K_x", true) => (4.688e-5, 4.690e-5),
                _ => continue,
            };
            r.x.error = a;
            r.y.error = a;
            r.x_spring_design_h = c;
            r.y_spring_design_h = c;
        }
        let cmp = Table2Comparison::of(&t);
        assert_eq!(cmp.cells.len(), 12);
        let gt = &cmp.cells[0];
        assert_eq!(t.rows[gt.row].label, "I_gt");
        assert!((gt.a_digits.unwrap() - 0.5).abs() < 1e-6);
        assert_eq!(gt.a_agrees(), Some(true));
        // the 1° rows have no paper cell
        assert_eq!(cmp.cells[1].paper, None);
        assert_eq!(cmp.cells[1].a_agrees(), None);
        let kx = cmp
            .cells
            .iter()
            .find(|c| t.rows[c.row].label == "K_x" && c.paper.is_some())
            .unwrap();
        assert!((kx.a_digits.unwrap() + 2.0).abs() < 1e-6);
        assert!(cmp.a_cells(false).any(|c| c.row == kx.row));
        assert_eq!(kx.c_agrees(), Some(true));
        let (matched, printed) = cmp.c_matches();
        assert_eq!(printed, 6);
        assert!(matched >= 2);
        let (k, paper, ratio) = cmp.i_rs.unwrap();
        assert_eq!(t.rows[cmp.cells[k].row].parameter, "i_rs");
        assert_eq!(paper, 1.019e-4);
        assert!(ratio > 0.0);
    }
}
