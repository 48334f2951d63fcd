//! # gyrowheel-python
//!
//! The Python module `gyrowheel` (pyo3, numpy arrays in and out) over the library
//! crates: units ([`gyrowheel_dynamics::Unit`]), the sensor-mode steady state
//! (model.md §6), the simulated rate-table campaign and the fit of Eq. (20)
//! (`gyrowheel-ratetable`), the four GA-optimized networks of Eq. (26)
//! (`gyrowheel-gaann`), both runtime estimators (the paper's Eq. (28) and the coupled
//! second-order model, `gyrowheel-estimator`), the coupled calibration, and the model
//! files.
//!
//! Every library error becomes a `gyrowheel.GyroWheelError` (a `ValueError`) carrying
//! the library's message, which names the file, line and column or the parameter.
//! Long computations release the GIL. Built as an extension module by maturin
//! (`pip install ./crates/python`); the Python-side documentation is the stub
//! `gyrowheel.pyi` and docs/python.md.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use pyo3::prelude::*;

mod arrays;
mod frame;
mod model;
mod run;
mod table;
mod unit;

pyo3::create_exception!(
    gyrowheel,
    GyroWheelError,
    pyo3::exceptions::PyValueError,
    "An error of the GyroWheel libraries: bad input (its message names the file, line and column, or the parameter), or a computation that cannot be done."
);

/// The library's error message as a Python exception.
pub(crate) fn err(e: impl std::fmt::Display) -> PyErr {
    GyroWheelError::new_err(e.to_string())
}

/// Where a write may go (as the command line: absent, or a file this tool wrote, by
/// its sidecar), and the provenance written beside it.
pub(crate) fn output(path: &std::path::Path, what: &str) -> PyResult<gyrowheel_io::Provenance> {
    gyrowheel_io::check_output_file("path", path).map_err(err)?;
    Ok(gyrowheel_io::Provenance {
        tool: format!("gyrowheel python {what}"),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: None,
        inputs: Vec::new(),
        config: Default::default(),
    })
}

/// GyroWheel rate sensing (Zhao et al., Sensors 2017): units, steady state, rate-table
/// campaigns and the fit of Eq. (20), training, estimation, calibration, model files.
#[pymodule]
fn gyrowheel(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Ctrl-C belongs to Python (KeyboardInterrupt), not to the command line's watcher
    // that removes temporaries and ends the process
    gyrowheel_io::temp::disable_interrupt_cleanup();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("GyroWheelError", m.py().get_type::<GyroWheelError>())?;
    m.add(
        "DEFAULT_STEADY_POINTS",
        gyrowheel_dynamics::steady::DEFAULT_POINTS,
    )?;
    m.add(
        "ENVELOPE_TILT",
        gyrowheel_estimator::EnvelopeFlags::TILT.bits(),
    )?;
    m.add(
        "ENVELOPE_SPIN",
        gyrowheel_estimator::EnvelopeFlags::SPIN.bits(),
    )?;
    m.add(
        "ENVELOPE_SECTOR",
        gyrowheel_estimator::EnvelopeFlags::SECTOR.bits(),
    )?;
    m.add(
        "ENVELOPE_NON_FINITE",
        gyrowheel_estimator::EnvelopeFlags::NON_FINITE.bits(),
    )?;
    m.add(
        "ENVELOPE_RANGE",
        gyrowheel_estimator::EnvelopeFlags::RANGE.bits(),
    )?;
    m.add("MAX_STEADY_POINTS", gyrowheel_dynamics::steady::MAX_POINTS)?;
    m.add_class::<unit::PyUnit>()?;
    m.add_function(wrap_pyfunction!(unit::load_unit, m)?)?;
    m.add_function(wrap_pyfunction!(unit::steady_state, m)?)?;
    m.add_function(wrap_pyfunction!(unit::draw_deviations, m)?)?;
    m.add_function(wrap_pyfunction!(unit::derive_seed, m)?)?;
    m.add_class::<table::PyRawData>()?;
    m.add_class::<table::PyFits>()?;
    m.add_function(wrap_pyfunction!(table::read_raw, m)?)?;
    m.add_function(wrap_pyfunction!(table::fit, m)?)?;
    m.add_function(wrap_pyfunction!(table::campaign, m)?)?;
    m.add_function(wrap_pyfunction!(table::read_columns, m)?)?;
    m.add_class::<model::PyModel>()?;
    m.add_function(wrap_pyfunction!(model::load_model, m)?)?;
    m.add_function(wrap_pyfunction!(model::train, m)?)?;
    m.add_function(wrap_pyfunction!(model::calibrate, m)?)?;
    Ok(())
}
