//! `cargo xtask steady --unit U --input C --output O`: the sensor-mode steady-state
//! mean coil currents (model.md §6) at each condition row.
use anyhow::Result;
use gyrowheel_dynamics::steady::{steady_state_with, Condition, SteadyError, DEFAULT_POINTS};
use gyrowheel_dynamics::Unit;
use gyrowheel_io::{Cell, IoError, Provenance, Table, TableWriter};
use nalgebra::Vector3;
use rayon::prelude::*;
use std::path::PathBuf;

/// Arguments of `cargo xtask steady`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Unit file (RON), e.g. assets/units/design.ron; the true values are simulated.
    #[arg(long)]
    pub unit: PathBuf,
    /// Conditions (CSV): phi_x, phi_y, omega_s, omega_cx, omega_cy (rad, rad/s).
    #[arg(long)]
    pub input: PathBuf,
    /// Output CSV: the condition columns, i_x, i_y, t_m, then any extra input columns
    /// (input columns named i_x, i_y or t_m are replaced by the computed values).
    #[arg(long)]
    pub output: PathBuf,
    /// Quadrature points per spin period.
    #[arg(long, default_value_t = DEFAULT_POINTS)]
    pub points: usize,
}

/// Upper bound of `--points` (the quadrature converges to round-off by 64).
pub const MAX_POINTS: usize = gyrowheel_dynamics::steady::MAX_POINTS;

const COLS: [&str; 5] = ["phi_x", "phi_y", "omega_s", "omega_cx", "omega_cy"];

pub fn run(args: Args) -> Result<()> {
    anyhow::ensure!(
        (1..=MAX_POINTS).contains(&args.points),
        "--points {}: must be between 1 and {MAX_POINTS}",
        args.points
    );
    gyrowheel_io::check_distinct(
        &[("--unit", &args.unit), ("--input", &args.input)],
        &[("--output", &args.output)],
    )?;
    let unit = Unit::load(&args.unit)?;
    let table = Table::read(&args.input)?;
    table.require_rows()?;
    let conds = read_conditions(&table, &unit)?;
    let results: Vec<_> = conds
        .par_iter()
        .map(|c| steady_state_with(&unit.truth, c, args.points))
        .collect();
    // Input columns named like an output (i_x, i_y, t_m, e.g. from an earlier run) are
    // replaced by the computed values rather than duplicated.
    let known: Vec<&str> = COLS.iter().copied().chain(["i_x", "i_y", "t_m"]).collect();
    let extra = table.extra_columns(&known);
    let mut header: Vec<String> = COLS.iter().map(|s| s.to_string()).collect();
    header.extend(["i_x", "i_y", "t_m"].map(String::from));
    header.extend(extra.iter().map(|&i| table.headers[i].clone()));
    let mut w = TableWriter::new(&header);
    for (r, (c, res)) in conds.iter().zip(&results).enumerate() {
        let s = match res {
            Ok(s) => s,
            Err(SteadyError::Condition {
                parameter, reason, ..
            }) => return Err(IoError::bad_value(&table, r, parameter, *reason).into()),
            Err(e) => return Err(IoError::bad_value(&table, r, "phi_x", e.to_string()).into()),
        };
        let mut cells = vec![
            Cell::F(c.phi_x),
            Cell::F(c.phi_y),
            Cell::F(c.omega_s),
            Cell::F(c.omega_c.x),
            Cell::F(c.omega_c.y),
            Cell::F(s.i_x),
            Cell::F(s.i_y),
            Cell::F(s.t_m),
        ];
        cells.extend(extra.iter().map(|&i| Cell::S(table.cell(r, i))));
        w.push(&cells);
    }
    let provenance = Provenance {
        tool: "cargo xtask steady".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: None,
        inputs: vec![
            args.unit.display().to_string(),
            args.input.display().to_string(),
        ],
        config: serde_json::json!({ "points": args.points, "unit": unit.name, "method": "sensor-mode steady state, periodic trapezoidal mean (model.md §6)" }),
    };
    w.write_set(&args.output, &provenance)?;
    eprintln!(
        "steady: {} conditions -> {}",
        conds.len(),
        args.output.display()
    );
    Ok(())
}

/// Reads and checks condition rows against `unit` ([`Condition::check_for`]: finite,
/// inside the envelope, k_c(φ) positive with margin), naming the line and column of
/// a bad value.
pub fn read_conditions(table: &Table, unit: &Unit) -> Result<Vec<Condition>, IoError> {
    let idx: Vec<usize> = COLS
        .iter()
        .map(|c| table.require(c))
        .collect::<Result<_, _>>()?;
    (0..table.len())
        .map(|r| {
            let v: Vec<f64> = idx
                .iter()
                .map(|&c| table.f64_at(r, c))
                .collect::<Result<_, _>>()?;
            let c = Condition {
                phi_x: v[0],
                phi_y: v[1],
                omega_s: v[2],
                omega_c: Vector3::new(v[3], v[4], 0.0),
            };
            c.check_for(unit).map_err(|e| match e {
                SteadyError::Condition {
                    parameter, reason, ..
                } => IoError::bad_value(table, r, parameter, reason),
                other => IoError::bad_value(table, r, "phi_x", other.to_string()),
            })?;
            Ok(c)
        })
        .collect()
}
