//! The raw rate-table file `rate_table_raw.csv` (README, "From a lab's rate table to flight code"): one row per test,
//! `axis, phi_x, phi_y, omega_s, table_rate, i_x, i_y`. Both currents are recorded in
//! every test. Simulated or from a lab: columns are found by name, extra columns are
//! allowed, every error names the file and the line.
use crate::error::RatetableError;
use gyrowheel_io::{Cell, IoError, Table, TableWriter};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The case-frame axis on the table's rotation axis (the mounting).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Axis {
    /// x_c on the table axis: ω_c = ω (1, 0, 0) (Eq. 19, k_ty and δ_rex).
    X,
    /// y_c on the table axis: ω_c = ω (0, 1, 0) (k_tx and δ_rey).
    Y,
    /// The diagonal between x_c and y_c (the unit mounted at 45°):
    /// ω_c = ω (1, 1, 0)/√2. Recorded and simulated; not used by Eq. (20).
    XY,
}

impl Axis {
    /// The name in `rate_table_raw.csv`.
    pub fn name(&self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::XY => "xy",
        }
    }

    /// Parses the `axis` column.
    pub fn parse(s: &str) -> Option<Axis> {
        match s {
            "x" | "X" => Some(Axis::X),
            "y" | "Y" => Some(Axis::Y),
            "xy" | "XY" => Some(Axis::XY),
            _ => None,
        }
    }

    /// The unit vector of the table axis in the case frame F_c: a table rate ω gives
    /// ω_c = ω · direction.
    pub fn direction(&self) -> Vector3<f64> {
        match self {
            Axis::X => Vector3::x(),
            Axis::Y => Vector3::y(),
            Axis::XY => Vector3::new(1.0, 1.0, 0.0) * std::f64::consts::FRAC_1_SQRT_2,
        }
    }
}

/// One rate-table test: the condition, the axis, the table rate and the mean currents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawRow {
    /// The case axis on the table's axis (x_c or y_c).
    pub axis: Axis,
    /// Commanded case-frame tilt φx, rad (model.md §4).
    pub phi_x: f64,
    /// Commanded case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// Table rate ω_k about the table axis, rad/s.
    pub table_rate: f64,
    /// Mean coil current i_x over whole spin periods, A.
    pub i_x: f64,
    /// Mean coil current i_y over whole spin periods, A.
    pub i_y: f64,
}

/// Raw rows read from a file, with the file line of each row (for messages).
#[derive(Debug, Clone, PartialEq)]
pub struct RawData {
    /// The file read, or for rows made in memory a name of their source.
    pub path: PathBuf,
    /// The tests, in the file's order.
    pub rows: Vec<RawRow>,
    /// The file line of each row; empty for rows made in memory (errors then give no
    /// line).
    pub lines: Vec<u64>,
}

/// The columns of `rate_table_raw.csv`, in the order written.
pub const RAW_COLUMNS: [&str; 7] = [
    "axis",
    "phi_x",
    "phi_y",
    "omega_s",
    "table_rate",
    "i_x",
    "i_y",
];

/// Reads a raw rate-table file.
pub fn read_raw(path: impl AsRef<Path>) -> Result<RawData, RatetableError> {
    let t = Table::read(path)?;
    raw_from_table(&t)
}

/// Parses raw rate-table CSV bytes; `name` names the source in errors.
pub fn parse_raw(name: impl AsRef<Path>, bytes: &[u8]) -> Result<RawData, RatetableError> {
    let t = Table::parse(name, bytes)?;
    raw_from_table(&t)
}

/// Checks a table and turns it into raw rows: every column present, every number
/// finite, `axis` one of x, y, xy, tilt below 45° (radians), spin rate positive.
pub fn raw_from_table(t: &Table) -> Result<RawData, RatetableError> {
    let idx: Vec<usize> = RAW_COLUMNS
        .iter()
        .map(|c| t.require(c))
        .collect::<Result<_, _>>()?;
    t.require_rows()?;
    let mut rows = Vec::with_capacity(t.len());
    let mut lines = Vec::with_capacity(t.len());
    for r in 0..t.len() {
        let a = t.cell(r, idx[0]);
        let axis = Axis::parse(a).ok_or_else(|| {
            IoError::bad_value(t, r, "axis", "the table axis must be `x`, `y` or `xy`")
        })?;
        let v: Vec<f64> = idx[1..]
            .iter()
            .map(|&c| t.f64_at(r, c))
            .collect::<Result<_, _>>()?;
        for (name, val) in [("phi_x", v[0]), ("phi_y", v[1])] {
            if val.abs() >= std::f64::consts::FRAC_PI_4 {
                return Err(IoError::bad_value(
                    t,
                    r,
                    name,
                    "tilt must be below 45° (0.785 rad); is it in degrees by mistake?",
                )
                .into());
            }
        }
        if v[2] <= 0.0 {
            return Err(
                IoError::bad_value(t, r, "omega_s", "spin rate must be positive (rad/s)").into(),
            );
        }
        rows.push(RawRow {
            axis,
            phi_x: v[0],
            phi_y: v[1],
            omega_s: v[2],
            table_rate: v[3],
            i_x: v[4],
            i_y: v[5],
        });
        lines.push(t.line(r));
    }
    Ok(RawData {
        path: t.path.clone(),
        rows,
        lines,
    })
}

/// The raw rows as a table (full round-trip precision).
pub fn raw_table(rows: &[RawRow]) -> TableWriter {
    let mut w = TableWriter::new(&RAW_COLUMNS);
    for r in rows {
        w.push(&[
            Cell::S(r.axis.name()),
            Cell::F(r.phi_x),
            Cell::F(r.phi_y),
            Cell::F(r.omega_s),
            Cell::F(r.table_rate),
            Cell::F(r.i_x),
            Cell::F(r.i_y),
        ]);
    }
    w
}

/// Writes `rate_table_raw.csv` atomically.
pub fn write_raw(path: impl AsRef<Path>, rows: &[RawRow]) -> Result<(), RatetableError> {
    raw_table(rows).write(path)?;
    Ok(())
}

/// The optional column `turn`: the unit's rotation about its spin axis z_c on the
/// fixture, degrees, 0 (upright) or 180 (turned). `table_rate` is always the rate about
/// the named case axis (+x_c or +y_c), whichever way the unit is turned.
pub const TURN_COLUMN: &str = "turn";
/// The optional column `measured_rate`: the table rate measured independently of the
/// table's own indication (its angle encoder timed by the lab's reference clock over
/// the test's averaging window), rad/s, with the sign of `table_rate`; an empty cell
/// where a test was not measured.
pub const MEASURED_RATE_COLUMN: &str = "measured_rate";

/// The test procedure's optional columns of `rate_table_raw.csv` (docs/lab.md,
/// "Systematic errors"): what reveals the errors the plain campaign absorbs into k
/// and δ. A file without them reads as before ([`read_raw`] ignores them; this reads
/// them).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RawProcedure {
    /// Per row: the unit turned 180° about z_c (column `turn`). Empty: no column,
    /// every test upright.
    pub turned: Vec<bool>,
    /// Per row: the independently measured table rate (column `measured_rate`), rad/s;
    /// NaN where the cell is empty. Empty: no column.
    pub measured_rate: Vec<f64>,
}

impl RawProcedure {
    /// True when the file had neither column.
    pub fn is_empty(&self) -> bool {
        self.turned.is_empty() && self.measured_rate.is_empty()
    }

    /// Whether row `i` was turned (false without the column).
    pub fn is_turned(&self, i: usize) -> bool {
        self.turned.get(i).copied().unwrap_or(false)
    }

    /// True when some test was turned.
    pub fn any_turned(&self) -> bool {
        self.turned.iter().any(|&t| t)
    }
}

/// Reads the optional procedure columns of a raw table (the rows must be those of
/// [`raw_from_table`] of the same table). `turn` must be 0 or 180; `measured_rate`
/// finite or empty, of the sign of `table_rate` and within 10 % of it (a rate in
/// degrees per second or of the other axis is refused), each error naming the file,
/// the line and the column.
pub fn procedure_from_table(t: &Table) -> Result<RawProcedure, RatetableError> {
    let mut p = RawProcedure::default();
    if let Some(c) = t.index_of(TURN_COLUMN) {
        for r in 0..t.len() {
            let turned = match t.cell(r, c).trim() {
                "0" | "0.0" => false,
                "180" | "180.0" => true,
                _ => {
                    return Err(IoError::bad_value(
                        t,
                        r,
                        TURN_COLUMN,
                        "the unit's turn about its spin axis must be 0 or 180 (degrees)",
                    )
                    .into())
                }
            };
            p.turned.push(turned);
        }
    }
    if let Some(c) = t.index_of(MEASURED_RATE_COLUMN) {
        let rate = t.require("table_rate")?;
        for r in 0..t.len() {
            if t.cell(r, c).trim().is_empty() {
                p.measured_rate.push(f64::NAN);
                continue;
            }
            let m = t.f64_at(r, c)?;
            let w = t.f64_at(r, rate)?;
            if (m - w).abs() > 0.1 * w.abs() + 1e-3 {
                return Err(IoError::bad_value(
                    t,
                    r,
                    MEASURED_RATE_COLUMN,
                    format!(
                        "the measured rate differs from table_rate ({w}) by more than 10 % (+ 1e-3 rad/s): rad/s about the same case axis, with its sign, is expected"
                    ),
                )
                .into());
            }
            p.measured_rate.push(m);
        }
    }
    Ok(p)
}

/// Reads a raw rate-table file with its procedure columns.
pub fn read_raw_with_procedure(
    path: impl AsRef<Path>,
) -> Result<(RawData, RawProcedure), RatetableError> {
    let t = Table::read(path)?;
    Ok((raw_from_table(&t)?, procedure_from_table(&t)?))
}

/// Parses raw rate-table CSV bytes with their procedure columns.
pub fn parse_raw_with_procedure(
    name: impl AsRef<Path>,
    bytes: &[u8],
) -> Result<(RawData, RawProcedure), RatetableError> {
    let t = Table::parse(name, bytes)?;
    Ok((raw_from_table(&t)?, procedure_from_table(&t)?))
}

/// The raw rows as a table with the procedure's columns after the seven of
/// [`RAW_COLUMNS`] (only those the procedure has: an empty procedure gives exactly
/// [`raw_table`]).
pub fn raw_table_with(rows: &[RawRow], procedure: &RawProcedure) -> TableWriter {
    if procedure.is_empty() {
        return raw_table(rows);
    }
    let mut cols: Vec<&str> = RAW_COLUMNS.to_vec();
    let turn = !procedure.turned.is_empty();
    let measured = !procedure.measured_rate.is_empty();
    if turn {
        cols.push(TURN_COLUMN);
    }
    if measured {
        cols.push(MEASURED_RATE_COLUMN);
    }
    let mut w = TableWriter::new(&cols);
    for (i, r) in rows.iter().enumerate() {
        let mut cells = vec![
            Cell::S(r.axis.name()),
            Cell::F(r.phi_x),
            Cell::F(r.phi_y),
            Cell::F(r.omega_s),
            Cell::F(r.table_rate),
            Cell::F(r.i_x),
            Cell::F(r.i_y),
        ];
        if turn {
            cells.push(Cell::U(if procedure.is_turned(i) { 180 } else { 0 }));
        }
        if measured {
            match procedure.measured_rate.get(i) {
                Some(m) if m.is_finite() => cells.push(Cell::F(*m)),
                _ => cells.push(Cell::S("")),
            }
        }
        w.push(&cells);
    }
    w
}
