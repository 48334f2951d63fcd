//! Units (design values, deviations, envelope) and the sensor-mode steady state.
use crate::arrays::{columns, dict_of, or_zero};
use crate::err;
use gyrowheel_dynamics::steady::{
    steady_state_for, Condition, SteadyError, DEFAULT_POINTS, MAX_POINTS,
};
use gyrowheel_dynamics::{Deviation, Params, Unit};
use nalgebra::Vector3;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A checked GyroWheel unit: design values, deviations, true values
/// (true = design × (1 + deviation)) and envelope, SI units.
#[pyclass(name = "Unit", module = "gyrowheel", frozen)]
#[derive(Clone)]
pub struct PyUnit {
    pub(crate) inner: Unit,
}

fn params_dict<'py>(py: Python<'py>, p: &Params) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in p.fields() {
        d.set_item(k, v)?;
    }
    Ok(d)
}

#[pymethods]
impl PyUnit {
    /// Loads and checks a unit file (RON, e.g. assets/units/design.ron).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(PyUnit {
            inner: Unit::load(&path).map_err(err)?,
        })
    }

    /// Parses and checks unit-file text; `name` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn parse(text: &str, name: &str) -> PyResult<Self> {
        Ok(PyUnit {
            inner: Unit::parse(std::path::Path::new(name), text).map_err(err)?,
        })
    }

    /// The design unit: the paper's Table 1 values, no deviation, the paper's envelope.
    #[staticmethod]
    fn design_unit() -> Self {
        PyUnit {
            inner: Unit::design(),
        }
    }

    /// The unit's name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Design values (what the linearized Eq. (14) knows), SI: dict name → value.
    #[getter]
    fn design<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.inner.design)
    }

    /// True values (what the plant is, what the steady state simulates), SI.
    #[getter]
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.inner.truth)
    }

    /// Fractional deviations of the true values from design, by parameter name.
    #[getter]
    fn deviation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = &self.inner.deviation;
        let v = [
            d.i_rt, d.i_rs, d.i_gt, d.i_gs, d.i_mt, d.i_mz, d.k_x, d.k_y, d.c_g, d.k_c0, d.kappa,
        ];
        let out = PyDict::new(py);
        for ((k, _), x) in Params::DESIGN.fields().iter().zip(v) {
            out.set_item(*k, x)?;
        }
        Ok(out)
    }

    /// The envelope: tilt_max_deg (degrees), spin_min, spin_max (rad/s), and
    /// tilt_max (rad).
    #[getter]
    fn envelope<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = &self.inner.envelope;
        let d = PyDict::new(py);
        d.set_item("tilt_max_deg", e.tilt_max_deg)?;
        d.set_item("tilt_max", e.tilt_max())?;
        d.set_item("spin_min", e.spin_min)?;
        d.set_item("spin_max", e.spin_max)?;
        Ok(d)
    }

    /// The tuned spin rate sqrt(K / (I_gt − I_gs/2)) of the true values, rad/s, or
    /// None when I_gt ≤ I_gs/2.
    #[getter]
    fn tuned_spin_rate(&self) -> Option<f64> {
        self.inner.truth.tuned_spin_rate()
    }

    /// The unit file's RON text (loads back to an equal unit).
    fn to_ron(&self) -> PyResult<String> {
        ron::ser::to_string_pretty(&self.inner.to_file(), ron::ser::PrettyConfig::default())
            .map_err(err)
    }

    /// A unit of this unit's design values and envelope with the fractional
    /// deviations `deviation` (a dict by parameter name, as `.deviation`; a missing
    /// one is 0), named `name`; checked as a unit file.
    fn deviated(&self, name: &str, deviation: BTreeMap<String, f64>) -> PyResult<Self> {
        let mut d = Deviation::default();
        for (k, v) in &deviation {
            let slot = match k.as_str() {
                "i_rt" => &mut d.i_rt,
                "i_rs" => &mut d.i_rs,
                "i_gt" => &mut d.i_gt,
                "i_gs" => &mut d.i_gs,
                "i_mt" => &mut d.i_mt,
                "i_mz" => &mut d.i_mz,
                "k_x" => &mut d.k_x,
                "k_y" => &mut d.k_y,
                "c_g" => &mut d.c_g,
                "k_c0" => &mut d.k_c0,
                "kappa" => &mut d.kappa,
                other => {
                    return Err(err(format!(
                        "parameter `deviation`: no parameter `{other}` (expected the names of Unit.deviation)"
                    )))
                }
            };
            *slot = *v;
        }
        Ok(PyUnit {
            inner: self.inner.deviated(name, d).map_err(err)?,
        })
    }

    /// Pickling (multiprocessing, Dask): the unit file's text, checked again on load.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, String))> {
        let parse = slf.get_type().getattr("parse")?;
        Ok((parse, (slf.get().to_ron()?, slf.get().inner.name.clone())))
    }

    fn __repr__(&self) -> String {
        format!("Unit(name={:?})", self.inner.name)
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

/// Conditions per chunk of `steady_state` (Ctrl-C is checked between chunks).
const STEADY_CHUNK: usize = 256;

// The default of `points` in `steady_state` (a literal, so that Python shows it).
const _: () = assert!(DEFAULT_POINTS == 64);

/// Loads and checks a unit file (RON); the same as `Unit.load(path)`.
#[pyfunction]
pub fn load_unit(path: PathBuf) -> PyResult<PyUnit> {
    PyUnit::load(path)
}

/// The sensor-mode steady-state mean coil currents i_x, i_y (A) and motor torque
/// t_m (N·m) over one spin period (model.md §6), per condition: the numbers
/// `cargo xtask steady` writes. Inputs are arrays or numbers (broadcast): tilts
/// phi_x, phi_y (rad), spin rate omega_s (rad/s), case rates omega_cx, omega_cy
/// (rad/s, default 0). `params` is "truth" (the unit's true values, as the command)
/// or "design". Returns a dict of float64 arrays `i_x`, `i_y`, `t_m`.
#[pyfunction]
///
/// A table (a dict of arrays or a pandas DataFrame) in `phi_x` gives the columns
/// phi_x, phi_y, omega_s and, when present, omega_cx, omega_cy; a DataFrame gives a
/// DataFrame back, with its index.
#[pyo3(signature = (unit, phi_x, phi_y = None, omega_s = None, omega_cx = None, omega_cy = None, points = 64, params = "truth"))]
#[allow(clippy::too_many_arguments)]
pub fn steady_state<'py>(
    py: Python<'py>,
    unit: &PyUnit,
    phi_x: &Bound<'py, PyAny>,
    phi_y: Option<&Bound<'py, PyAny>>,
    omega_s: Option<&Bound<'py, PyAny>>,
    omega_cx: Option<&Bound<'py, PyAny>>,
    omega_cy: Option<&Bound<'py, PyAny>>,
    points: usize,
    params: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let table = crate::frame::table_in_first(phi_x, &[phi_y, omega_s, omega_cx, omega_cy])?;
    let d = match &table {
        Some(t) => {
            let col = |name: &str| -> PyResult<Option<Bound<'py, PyAny>>> {
                if t.has(name)? {
                    Ok(Some(t.column("phi_x", name)?))
                } else {
                    Ok(None)
                }
            };
            let (cx, cy) = (col("omega_cx")?, col("omega_cy")?);
            steady_columns(
                py,
                unit,
                &t.column("phi_x", "phi_x")?,
                &t.column("phi_x", "phi_y")?,
                &t.column("phi_x", "omega_s")?,
                cx.as_ref(),
                cy.as_ref(),
                points,
                params,
            )?
        }
        None => steady_columns(
            py,
            unit,
            phi_x,
            crate::frame::required("phi_y", phi_y)?,
            crate::frame::required("omega_s", omega_s)?,
            omega_cx,
            omega_cy,
            points,
            params,
        )?,
    };
    match table {
        Some(t) => t.result(d),
        None => Ok(d.into_any()),
    }
}

#[allow(clippy::too_many_arguments)]
fn steady_columns<'py>(
    py: Python<'py>,
    unit: &PyUnit,
    phi_x: &Bound<'py, PyAny>,
    phi_y: &Bound<'py, PyAny>,
    omega_s: &Bound<'py, PyAny>,
    omega_cx: Option<&Bound<'py, PyAny>>,
    omega_cy: Option<&Bound<'py, PyAny>>,
    points: usize,
    params: &str,
) -> PyResult<Bound<'py, PyDict>> {
    if !(1..=MAX_POINTS).contains(&points) {
        return Err(err(format!(
            "parameter `points` = {points}: must be between 1 and {MAX_POINTS} (as `cargo xtask steady --points`)"
        )));
    }
    let p = match params {
        "truth" => unit.inner.truth,
        "design" => unit.inner.design,
        other => {
            return Err(err(format!(
                "parameter `params` = {other:?}: expected \"truth\" or \"design\""
            )))
        }
    };
    let (cx, cy) = (or_zero(py, omega_cx), or_zero(py, omega_cy));
    let [px, py_, ws, cx, cy] = columns(
        ["phi_x", "phi_y", "omega_s", "omega_cx", "omega_cy"],
        [phi_x, phi_y, omega_s, &cx, &cy],
    )?;
    let conds: Vec<Condition> = (0..px.len())
        .map(|r| Condition {
            phi_x: px[r],
            phi_y: py_[r],
            omega_s: ws[r],
            omega_c: Vector3::new(cx[r], cy[r], 0.0),
        })
        .collect();
    // the one envelope rule (as `cargo xtask steady`): every condition inside the
    // unit's envelope, before any work
    for (r, c) in conds.iter().enumerate() {
        c.check_for(&unit.inner)
            .map_err(|e| err(format!("row {r}: {e}")))?;
    }
    // the "design" parameters are simulated under the same rule (the unit's envelope)
    let mut sim_unit = unit.inner.clone();
    sim_unit.truth = p;
    // in chunks, with Ctrl-C honoured between them (the same numbers as one call)
    let mut res: Vec<Result<_, SteadyError>> = Vec::with_capacity(conds.len());
    for chunk in conds.chunks(STEADY_CHUNK) {
        py.check_signals()?;
        let part: Vec<_> = py.detach(|| {
            chunk
                .par_iter()
                .map(|c| steady_state_for(&sim_unit, c, points))
                .collect()
        });
        res.extend(part);
    }
    let n = conds.len();
    let (mut ix, mut iy, mut tm) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for (r, s) in res.into_iter().enumerate() {
        let s = s.map_err(|e| err(format!("row {r}: {e}")))?;
        ix.push(s.i_x);
        iy.push(s.i_y);
        tm.push(s.t_m);
    }
    dict_of(py, vec![("i_x", ix), ("i_y", iy), ("t_m", tm)])
}

/// The Monte Carlo's units' deviations (`cargo xtask montecarlo`, the studies'
/// `draw_deviations`): `n` dicts (by parameter name) each uniform in ±`deviation`,
/// from the seeded stream of `seed`; `Unit.deviated` makes the units.
#[pyfunction]
#[pyo3(signature = (n, deviation = 0.1, seed = 2017))]
pub fn draw_deviations(
    py: Python<'_>,
    n: usize,
    deviation: f64,
    seed: u64,
) -> PyResult<Vec<Bound<'_, PyDict>>> {
    if !(deviation.is_finite() && (0.0..0.5).contains(&deviation)) {
        return Err(err(format!(
            "parameter `deviation` = {deviation}: must be in [0, 0.5) (a fraction: 0.10 = ±10 %)"
        )));
    }
    if n > gyrowheel_studies::MAX_UNITS {
        return Err(err(format!(
            "parameter `n` = {n}: at most {}",
            gyrowheel_studies::MAX_UNITS
        )));
    }
    gyrowheel_studies::montecarlo::draw_deviations(n, deviation, seed)
        .iter()
        .map(|d| {
            let u = PyUnit {
                inner: Unit::design().deviated("d", *d).map_err(err)?,
            };
            u.deviation(py)
        })
        .collect()
}

/// Seed of stream `stream` of master seed `seed` (the trainer's `derive_seed`): the
/// Monte Carlo trains unit `i` (from 0) with `derive_seed(seed, 1000 + i)`.
#[pyfunction]
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    gyrowheel_gaann::derive_seed(seed, stream)
}
