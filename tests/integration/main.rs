//! One integration-test binary for the workspace; each module guards one cross-crate
//! behaviour, and tests are named after what they guard.
mod bad_input;
mod cli;
mod coupled;
mod coupled_loop;
mod datasheet;
mod determinism;
mod envelope;
mod extension;
mod fuzz;
mod gyro;
mod interrupt;
mod lab_coupled;
mod longrun;
mod noise;
mod ownership;
mod pipeline;
mod plan;
mod range;
mod range_loop;
mod readme;
mod settings_files;
mod systematic;
