//! Rate-table data: raw tests (`rate_table_raw.csv`), the fit of Eq. (20)
//! (`campaign.csv`), simulated campaigns, and CSV columns by name.
use crate::arrays::{columns, dict_of};
use crate::err;
use crate::unit::PyUnit;
use gyrowheel_io::{Cell, Table, TableWriter};
use gyrowheel_ratetable::raw::RAW_COLUMNS;
use gyrowheel_ratetable::{
    campaign_table, parse_raw, raw_table, read_raw as lib_read_raw, run_campaign, CampaignSettings,
    FitRow, Grid, Method, Observer, RawData,
};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};

/// Raw rate-table tests, one row per test: axis ("x", "y" or "xy"), condition
/// (phi_x, phi_y in rad, omega_s in rad/s), table_rate (rad/s) and the mean coil
/// currents i_x, i_y (A). Simulated or measured in a lab.
#[pyclass(name = "RawData", module = "gyrowheel", frozen)]
pub struct PyRawData {
    pub(crate) inner: RawData,
}

impl PyRawData {
    fn col(&self, f: impl Fn(&gyrowheel_ratetable::RawRow) -> f64) -> Vec<f64> {
        self.inner.rows.iter().map(f).collect()
    }
}

/// Checks a table through the library's raw-file reader, so that rows given as
/// arrays get exactly the checks (and messages) of a file.
fn raw_from_writer(name: &str, w: &TableWriter) -> PyResult<RawData> {
    parse_raw(name, w.to_text().as_bytes()).map_err(err)
}

#[pymethods]
impl PyRawData {
    /// Builds raw data from columns (arrays or numbers, broadcast; `axis` a sequence
    /// of "x", "y", "xy" or one of them). Checked like a file named `source`, whose
    /// line k + 2 is row k.
    #[new]
    #[pyo3(signature = (axis, phi_x, phi_y, omega_s, table_rate, i_x, i_y, source = "<arrays>"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        axis: &Bound<'_, PyAny>,
        phi_x: &Bound<'_, PyAny>,
        phi_y: &Bound<'_, PyAny>,
        omega_s: &Bound<'_, PyAny>,
        table_rate: &Bound<'_, PyAny>,
        i_x: &Bound<'_, PyAny>,
        i_y: &Bound<'_, PyAny>,
        source: &str,
    ) -> PyResult<Self> {
        let [px, py_, ws, tr, ix, iy] = columns(
            ["phi_x", "phi_y", "omega_s", "table_rate", "i_x", "i_y"],
            [phi_x, phi_y, omega_s, table_rate, i_x, i_y],
        )?;
        let axes: Vec<String> = if axis.is_instance_of::<PyString>() {
            vec![axis.extract()?; px.len()]
        } else {
            axis.extract()
                .map_err(|e| err(format!("parameter `axis`: expected strings: {e}")))?
        };
        if axes.len() != px.len() {
            return Err(err(format!(
                "parameter `axis` has {} elements, expected {}",
                axes.len(),
                px.len()
            )));
        }
        let mut w = TableWriter::new(&RAW_COLUMNS);
        for r in 0..px.len() {
            w.push(&[
                Cell::S(&axes[r]),
                Cell::F(px[r]),
                Cell::F(py_[r]),
                Cell::F(ws[r]),
                Cell::F(tr[r]),
                Cell::F(ix[r]),
                Cell::F(iy[r]),
            ]);
        }
        Ok(PyRawData {
            inner: raw_from_writer(source, &w)?,
        })
    }

    /// Reads a raw rate-table file (CSV: axis, phi_x, phi_y, omega_s, table_rate,
    /// i_x, i_y by name; extra columns allowed).
    #[staticmethod]
    fn read(path: PathBuf) -> PyResult<Self> {
        Ok(PyRawData {
            inner: lib_read_raw(&path).map_err(err)?,
        })
    }

    /// Parses raw rate-table CSV text; `name` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn parse(text: &str, name: &str) -> PyResult<Self> {
        Ok(PyRawData {
            inner: parse_raw(name, text.as_bytes()).map_err(err)?,
        })
    }

    /// Where the rows came from (a path, or a name such as "<arrays>").
    #[getter]
    fn source(&self) -> String {
        self.inner.path.display().to_string()
    }

    /// The table axis of each test: "x", "y" or "xy".
    #[getter]
    fn axis(&self) -> Vec<&'static str> {
        self.inner.rows.iter().map(|r| r.axis.name()).collect()
    }

    /// The file line of each row (for messages).
    #[getter]
    fn lines<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<u64>> {
        self.inner.lines.clone().into_pyarray(py)
    }

    /// The columns as a dict: axis (list of str), then float64 arrays phi_x, phi_y,
    /// omega_s, table_rate, i_x, i_y.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("axis", self.axis())?;
        let cols = dict_of(
            py,
            vec![
                ("phi_x", self.col(|r| r.phi_x)),
                ("phi_y", self.col(|r| r.phi_y)),
                ("omega_s", self.col(|r| r.omega_s)),
                ("table_rate", self.col(|r| r.table_rate)),
                ("i_x", self.col(|r| r.i_x)),
                ("i_y", self.col(|r| r.i_y)),
            ],
        )?;
        d.update(cols.as_mapping())?;
        Ok(d)
    }

    /// The columns as a pandas DataFrame (pandas must be installed).
    fn to_frame<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::frame::frame(self.to_dict(py)?, None)
    }

    /// Pickling: the rows as raw-file text with their source, read back with the
    /// file reader's checks.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, String))> {
        let parse = slf.get_type().getattr("parse")?;
        Ok((parse, (slf.get().to_csv(), slf.get().source())))
    }

    /// The rows as `rate_table_raw.csv` text (shortest round-trip numbers).
    fn to_csv(&self) -> String {
        raw_table(&self.inner.rows).to_text()
    }

    /// Writes `rate_table_raw.csv` and its provenance sidecar as one set; an existing
    /// file is replaced only when this tool wrote it.
    fn write(&self, path: PathBuf) -> PyResult<()> {
        let provenance = crate::output(&path, "RawData.write")?;
        raw_table(&self.inner.rows)
            .write_set(path, &provenance)
            .map_err(err)
    }

    /// The least-squares fit of Eq. (20) per condition (rows grouped by exact
    /// (phi_x, phi_y, omega_s); `xy` rows ignored).
    fn fit(&self) -> PyResult<PyFits> {
        Ok(PyFits {
            rows: self.inner.fit().map_err(err)?,
            source: self.source(),
        })
    }

    fn __len__(&self) -> usize {
        self.inner.rows.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "RawData({} tests from {:?})",
            self.inner.rows.len(),
            self.source()
        )
    }
}

/// The fit of Eq. (20) at each condition (one row of `campaign.csv` each): k_tx, k_ty
/// ((rad/s)/A), delta_rex, delta_rey (rad/s), the RMS residuals rms_x, rms_y (rad/s),
/// the test counts n_x, n_y and the cross-axis slopes cross_x, cross_y (A/(rad/s)).
#[pyclass(name = "Fits", module = "gyrowheel", frozen)]
pub struct PyFits {
    pub(crate) rows: Vec<FitRow>,
    pub(crate) source: String,
}

#[pymethods]
impl PyFits {
    /// The columns of `campaign.csv` as a dict of arrays (n_x, n_y int64, the rest
    /// float64).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = |f: fn(&FitRow) -> f64| self.rows.iter().map(f).collect::<Vec<f64>>();
        let d = dict_of(
            py,
            vec![
                ("phi_x", c(|r| r.phi_x)),
                ("phi_y", c(|r| r.phi_y)),
                ("omega_s", c(|r| r.omega_s)),
                ("k_tx", c(|r| r.k_tx)),
                ("k_ty", c(|r| r.k_ty)),
                ("delta_rex", c(|r| r.delta_rex)),
                ("delta_rey", c(|r| r.delta_rey)),
                ("rms_x", c(|r| r.rms_x)),
                ("rms_y", c(|r| r.rms_y)),
            ],
        )?;
        let n = |f: fn(&FitRow) -> usize| {
            self.rows
                .iter()
                .map(|r| f(r) as i64)
                .collect::<Vec<i64>>()
                .into_pyarray(py)
        };
        d.set_item("n_x", n(|r| r.n_x))?;
        d.set_item("n_y", n(|r| r.n_y))?;
        d.set_item("cross_x", c(|r| r.cross_x).into_pyarray(py))?;
        d.set_item("cross_y", c(|r| r.cross_y).into_pyarray(py))?;
        Ok(d)
    }

    /// The columns of `campaign.csv` as a pandas DataFrame (pandas must be installed).
    fn to_frame<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::frame::frame(self.to_dict(py)?, None)
    }

    /// The rows as `campaign.csv` text.
    fn to_csv(&self) -> String {
        campaign_table(&self.rows).to_text()
    }

    /// Writes `campaign.csv` and its provenance sidecar as one set; an existing file
    /// is replaced only when this tool wrote it.
    fn write(&self, path: PathBuf) -> PyResult<()> {
        let provenance = crate::output(&path, "Fits.write")?;
        campaign_table(&self.rows)
            .write_set(path, &provenance)
            .map_err(err)
    }

    /// Where the fitted data came from.
    #[getter]
    fn source(&self) -> &str {
        &self.source
    }

    fn __len__(&self) -> usize {
        self.rows.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Fits({} conditions from {:?})",
            self.rows.len(),
            self.source
        )
    }
}

/// Reads a raw rate-table file; the same as `RawData.read(path)`.
#[pyfunction]
pub fn read_raw(path: PathBuf) -> PyResult<PyRawData> {
    PyRawData::read(path)
}

/// Raw data from a `RawData` or from a path to a raw rate-table file.
pub(crate) fn raw_arg(raw: &Bound<'_, PyAny>) -> PyResult<RawData> {
    if let Ok(r) = raw.cast::<PyRawData>() {
        return Ok(r.get().inner.clone());
    }
    if let Some(t) = crate::frame::table_of(raw)? {
        return raw_of_table(&t);
    }
    let path: PathBuf = raw.extract().map_err(|_| {
        err("parameter `raw`: expected a RawData, a path, or a table (dict of arrays or DataFrame) of its columns")
    })?;
    lib_read_raw(&path).map_err(err)
}

/// Raw tests from a table of the raw file's columns (axis, phi_x, …, i_y), with the
/// checks of the file reader.
fn raw_of_table(t: &crate::frame::TableArg<'_>) -> PyResult<RawData> {
    let axis = t.column("raw", "axis")?;
    let c = |n: &str| t.column("raw", n);
    Ok(PyRawData::new(
        &axis,
        &c("phi_x")?,
        &c("phi_y")?,
        &c("omega_s")?,
        &c("table_rate")?,
        &c("i_x")?,
        &c("i_y")?,
        &t.name,
    )?
    .inner)
}

/// The fit of Eq. (20) (what `cargo xtask fit` writes) of a `RawData` or of a raw
/// rate-table file (a path).
#[pyfunction]
pub fn fit(raw: &Bound<'_, PyAny>) -> PyResult<PyFits> {
    let data = raw_arg(raw)?;
    Ok(PyFits {
        rows: data.fit().map_err(err)?,
        source: data.path.display().to_string(),
    })
}

/// The grid argument: "paper", "disc", a path to a CSV of conditions, or a tuple
/// (phi_x, phi_y, omega_s) of arrays.
fn grid_arg(grid: &Bound<'_, PyAny>) -> PyResult<Grid> {
    if let Ok(s) = grid.extract::<String>() {
        match s.as_str() {
            "paper" => return Ok(Grid::Paper),
            "disc" => return Ok(Grid::Disc),
            _ => {}
        }
    }
    if let Ok(p) = grid.extract::<PathBuf>() {
        return Grid::read_csv(&p).map_err(err);
    }
    let [px, py_, ws] = if let Some(t) = crate::frame::table_of(grid)? {
        t.columns("grid", ["phi_x", "phi_y", "omega_s"])?
    } else {
        let (a, b, c): (Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>) = grid.extract().map_err(|_| {
            err("parameter `grid`: expected \"paper\", \"disc\", a path, a tuple (phi_x, phi_y, omega_s) of arrays, or a table (dict of arrays or DataFrame) of those columns")
        })?;
        columns(["phi_x", "phi_y", "omega_s"], [&a, &b, &c])?
    };
    let mut w = TableWriter::new(&["phi_x", "phi_y", "omega_s"]);
    for r in 0..px.len() {
        w.push(&[Cell::F(px[r]), Cell::F(py_[r]), Cell::F(ws[r])]);
    }
    let t = Table::parse("<grid>", w.to_text().as_bytes()).map_err(err)?;
    Grid::from_table(&t).map_err(err)
}

/// A simulated rate-table campaign (Section 4.2; `cargo xtask campaign`): at each
/// condition of `grid` ("paper": 287 conditions, "disc": 903, a CSV path, or a tuple
/// of arrays phi_x, phi_y, omega_s), each axis and table rate, the mean currents of
/// the unit's true parameters, then the fit of Eq. (20). `settings` is a campaign
/// settings file (RON, e.g. assets/campaign.ron; default: the built-in defaults),
/// `method` ("steady" or "closed-loop") and `seed` override it. Deterministic for a
/// seed at any thread count. Returns (RawData, Fits).
///
/// `progress`: a callable `progress(stage, done, total)` called on this thread as
/// conditions finish (stage "campaign"), or True for a tqdm bar (tqdm installed).
/// Ctrl-C stops the campaign before its next condition with `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (unit, grid = None, method = None, settings = None, seed = None, progress = None))]
pub fn campaign<'py>(
    py: Python<'py>,
    unit: &PyUnit,
    grid: Option<&Bound<'py, PyAny>>,
    method: Option<&str>,
    settings: Option<PathBuf>,
    seed: Option<u64>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<(PyRawData, PyFits)> {
    let sink = crate::run::Sink::of(py, progress)?;
    let mut s = match &settings {
        Some(p) => CampaignSettings::load(p).map_err(err)?,
        None => CampaignSettings::default(),
    };
    if let Some(m) = method {
        s.method = m
            .parse::<Method>()
            .map_err(|e| err(format!("parameter `method`: {e}")))?;
    }
    if let Some(seed) = seed {
        s.seed = seed;
    }
    s.check().map_err(err)?;
    let grid = match grid {
        Some(g) => grid_arg(g)?,
        None => Grid::Paper,
    };
    let u = &unit.inner;
    let r = crate::run::interruptible(py, sink, |shared| {
        let total = grid.points().len() as u64;
        run_campaign(
            u,
            &grid,
            &s,
            &CampaignProgress(shared, Default::default(), total),
        )
    })?
    .map_err(err)?;
    let n = r.raw.len() as u64;
    let name = "<campaign>";
    Ok((
        PyRawData {
            inner: RawData {
                path: PathBuf::from(name),
                rows: r.raw,
                lines: (2..n + 2).collect(),
            },
        },
        PyFits {
            rows: r.fits,
            source: name.into(),
        },
    ))
}

/// A campaign's progress to Python, and its stop when Python asks (Ctrl-C).
/// Holds the conditions done and the grid's total.
struct CampaignProgress<'a>(&'a crate::run::Shared, std::sync::atomic::AtomicU64, u64);

impl Observer for CampaignProgress<'_> {
    fn inc(&self, n: u64) {
        let done = self.1.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
        self.0.report("campaign", done, self.2);
    }
    fn cancelled(&self) -> bool {
        self.0.stopped()
    }
}

/// Reads float columns of a CSV file by name (any order, extra columns ignored), with
/// the parser of the commands: errors name the file, line and column. Returns a dict
/// of float64 arrays.
#[pyfunction]
pub fn read_columns<'py>(
    py: Python<'py>,
    path: PathBuf,
    columns: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let t = Table::read(Path::new(&path)).map_err(err)?;
    let d = PyDict::new(py);
    for c in &columns {
        d.set_item(c, t.f64_column(c).map_err(err)?.into_pyarray(py))?;
    }
    Ok(d)
}
