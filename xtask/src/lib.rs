//! `cargo xtask …`: the front door that chains the GyroWheel crates (also a library,
//! so that the command-line tests can drive the commands in-process).
//!
//! Each command lives in its own module: its arguments, its settings file (every path
//! in it relative to the file), progress bars, and the call into the libraries
//! (`gyrowheel-studies` computes, `gyrowheel-report` writes). The libraries return
//! typed errors and this binary turns them into messages (with a non-zero exit).
use clap::{Parser, Subcommand};

pub mod allan;
pub mod calibrate;
pub mod campaign;
pub mod coupled;
pub mod coupled_loop;
pub mod estimate;
pub mod evaluate;
pub mod fit;
pub mod gyro;
pub mod montecarlo;
pub mod noise;
pub mod pipeline;
pub mod plan;
pub mod progress;
pub mod range;
pub mod settings_file;
pub mod steady;
pub mod train;

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    version,
    about = "GyroWheel rate sensing: model, calibrate, train, estimate"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Sensor-mode steady-state mean coil currents for conditions (model.md §6).
    Steady(steady::Args),
    /// Simulated rate-table campaign over a grid (Section 4.2).
    Campaign(campaign::Args),
    /// Fit Eq. (20) to rate-table measurements (simulated or from a lab).
    Fit(fit::Args),
    /// Beyond the paper: calibrate the coupled second-order model (x, y, xy tests).
    Calibrate(calibrate::Args),
    /// Beyond the paper: the coupled study (Eq. 14, the paper's estimator and the
    /// coupled one, single-axis and both rates, quadrant and disc, two units).
    Coupled(coupled::Args),
    /// Beyond the table's range: rates past ±0.05 rad/s, ω_cz ≠ 0, a wider table
    /// range, and ω_cz from another sensor.
    Range(range::Args),
    /// Train the four GA-optimized networks of Eq. (26).
    Train(train::Args),
    /// Estimate rates from telemetry with a model file (Eq. 28).
    Estimate(estimate::Args),
    /// Evaluate a model against a unit: error tables, figures, eval.json.
    Evaluate(evaluate::Args),
    /// Sensor-noise study: the rate error under a realistic sensor preset against the
    /// floor the coil-current noise imposes after averaging.
    Noise(noise::Args),
    /// Monte Carlo over units: deviations within ±10 %, each unit calibrated on its own
    /// simulated table and evaluated; Eq. (14) beside the networks.
    Montecarlo(montecarlo::Args),
    /// The whole job: campaign, training, evaluation and the report.
    Pipeline(pipeline::Args),
    /// Overlapping Allan deviation of rate series (CSV, or a static closed-loop run).
    Allan(allan::Args),
    /// The GyroWheel as a gyro in time: frequency response, bandwidth, group delay,
    /// step and slew of the estimators run online through causal filters.
    Gyro(gyro::Args),
    /// The coupled estimator calibrated from closed-loop campaigns and tested on
    /// closed-loop telemetry under the noise preset, both rates at once, and in a slew.
    CoupledLoop(coupled_loop::Args),
    /// Plan a rate-table campaign for a target accuracy: grid, rates, dwell, table time, predicted error.
    Plan(plan::Args),
}

/// Runs one parsed command.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Steady(a) => steady::run(a),
        Command::Campaign(a) => campaign::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Coupled(a) => coupled::run(a),
        Command::Range(a) => range::run(a),
        Command::Train(a) => train::run(a),
        Command::Estimate(a) => estimate::run(a),
        Command::Evaluate(a) => evaluate::run(a),
        Command::Noise(a) => noise::run(a),
        Command::Montecarlo(a) => montecarlo::run(a),
        Command::Pipeline(a) => pipeline::run(a),
        Command::Allan(a) => allan::run(a),
        Command::Gyro(a) => gyro::run(a),
        Command::CoupledLoop(a) => coupled_loop::run(a),
        Command::Plan(a) => plan::run(a),
    }
}

/// The binary's entry: parse, run, report an error with a non-zero exit.
pub fn cli_main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli.command) {
        eprintln!("error: {}", message(&e));
        std::process::exit(1);
    }
}

/// The message of an error and its causes, each said once: a cause whose text is
/// already part of the message so far (an error that prints its source, an OS error
/// repeated) is left out.
pub fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if out.contains(&s) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&s);
    }
    out
}
