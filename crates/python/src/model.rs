//! Model files of both kinds, estimation, training (Eq. 26) and the coupled
//! calibration.
use crate::arrays::{columns, dict_of};
use crate::err;
use crate::frame::{required, table_in_first};
use crate::table::{raw_arg, PyFits};
use gyrowheel_estimator::coupled::file::{CoupledModel, KIND_COUPLED};
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::model::{Envelope, PaperModel};
use gyrowheel_estimator::{
    parse_header, EnvelopeFlags, PaperEstimator, RateColumns, RateEstimator, TelemetryColumns,
};
use gyrowheel_gaann::{CampaignData, Event, Init, Observer, TrainEvent, TrainSettings};
use gyrowheel_ratetable::coupled::SurfaceSettings;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A loaded model of either kind with its compiled estimator.
enum Kind {
    /// The paper's four networks, Eq. (28) (kind `paper-eq28`).
    Paper(Box<PaperModel>, Box<PaperEstimator>),
    /// The coupled second-order model (kind `coupled-second-order`).
    Coupled(Box<CoupledModel>, Box<CoupledEstimator>),
}

/// A rate-estimation model: the paper's networks (kind "paper-eq28", from `train`)
/// or the coupled second-order model (kind "coupled-second-order", from
/// `calibrate`). Loaded and checked whole; estimates like `cargo xtask estimate`.
#[pyclass(name = "Model", module = "gyrowheel", frozen)]
pub struct PyModel {
    kind: Kind,
}

impl PyModel {
    /// The estimator, shareable across threads (for the parallel column batch).
    fn estimator(&self) -> &(dyn RateEstimator + Sync) {
        match &self.kind {
            Kind::Paper(_, e) => e.as_ref(),
            Kind::Coupled(_, e) => e.as_ref(),
        }
    }

    fn paper(model: PaperModel, path: &Path) -> PyResult<Self> {
        let est = PaperEstimator::from_model(&model)
            .map_err(|e| err(format!("{}: {e}", path.display())))?;
        Ok(PyModel {
            kind: Kind::Paper(Box::new(model), Box::new(est)),
        })
    }

    fn coupled(model: CoupledModel, path: &Path) -> PyResult<Self> {
        let est = model.compile(path).map_err(err)?;
        Ok(PyModel {
            kind: Kind::Coupled(Box::new(model), est),
        })
    }

    fn envelope_of(&self) -> Envelope {
        match &self.kind {
            Kind::Paper(m, _) => m.envelope,
            Kind::Coupled(m, _) => m.envelope,
        }
    }
}

/// Parses model-file text of either kind, dispatching on its `kind` field.
fn parse_any(path: &Path, text: &str) -> PyResult<PyModel> {
    let header = parse_header(path, text).map_err(err)?;
    if header.kind == KIND_COUPLED {
        let m = CoupledModel::parse(path, text).map_err(err)?;
        return PyModel::coupled(m, path);
    }
    // the paper's kind, or an error naming the unknown kind
    let m = gyrowheel_estimator::parse(path, text).map_err(err)?;
    PyModel::paper(m, path)
}

#[pymethods]
impl PyModel {
    /// Loads and checks a model file (RON) of either kind.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let text = gyrowheel_estimator::load::read_text(&path).map_err(err)?;
        parse_any(&path, &text)
    }

    /// Parses and checks model-file text; `name` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn parse(text: &str, name: &str) -> PyResult<Self> {
        parse_any(Path::new(name), text)
    }

    /// "paper-eq28" or "coupled-second-order".
    #[getter]
    fn kind(&self) -> &str {
        match &self.kind {
            Kind::Paper(m, _) => &m.kind,
            Kind::Coupled(m, _) => &m.kind,
        }
    }

    /// The tool and version that wrote the model.
    #[getter]
    fn producer(&self) -> &str {
        match &self.kind {
            Kind::Paper(m, _) => &m.producer,
            Kind::Coupled(m, _) => &m.producer,
        }
    }

    /// The data the model was made from (a path as given).
    #[getter]
    fn data(&self) -> &str {
        match &self.kind {
            Kind::Paper(m, _) => &m.data,
            Kind::Coupled(m, _) => &m.data,
        }
    }

    /// The master seed of the training (paper kind), None for the coupled kind.
    #[getter]
    fn seed(&self) -> Option<u64> {
        match &self.kind {
            Kind::Paper(m, _) => Some(m.seed),
            Kind::Coupled(..) => None,
        }
    }

    /// The settings recorded in the file. A paper model: the training settings as a
    /// nested dict (``settings["ga"]["population"]``), as typed in the file; a file of
    /// the older form (settings as a key → value map) gives that map. A coupled model:
    /// its typed record as a nested dict (``settings["deg_xy"]``,
    /// ``settings["accuracy"]["estimate"]``); an older file's key → value map is read
    /// into that record, its unread entries under ``settings["legacy"]``.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.kind {
            Kind::Paper(m, _) if m.settings.is_legacy_map() => {
                let map: BTreeMap<String, String> = m.settings.read().map_err(err)?;
                Ok(map.into_pyobject(py)?.into_any())
            }
            Kind::Paper(m, _) => {
                let s = TrainSettings::recorded(m).map_err(err)?;
                let json = serde_json::to_string(&s).map_err(err)?;
                py.import("json")?.call_method1("loads", (json,))
            }
            Kind::Coupled(m, _) => {
                let json = serde_json::to_string(&m.settings).map_err(err)?;
                py.import("json")?.call_method1("loads", (json,))
            }
        }
    }

    /// The operating envelope: tilt_max (rad), spin_min, spin_max (rad/s), and the
    /// sector of tilt directions lambda_min, lambda_max (rad, in [0, 2π]).
    #[getter]
    fn envelope<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.envelope_of();
        let d = PyDict::new(py);
        d.set_item("tilt_max", e.tilt_max)?;
        d.set_item("spin_min", e.spin_min)?;
        d.set_item("spin_max", e.spin_max)?;
        d.set_item("lambda_min", e.lambda_min)?;
        d.set_item("lambda_max", e.lambda_max)?;
        Ok(d)
    }

    /// Per network of the paper's kind (delta_rex, delta_rey, k_tx, k_ty): its
    /// metrics (mse_mapped, mse_physical, r, each per split train/validation/test),
    /// n_hidden and trainbr's epochs_run and stop_reason. Empty for the coupled kind.
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let Kind::Paper(m, _) = &self.kind else {
            return Ok(out);
        };
        for net in [&m.delta_rex, &m.delta_rey, &m.k_tx, &m.k_ty] {
            let d = PyDict::new(py);
            let mt = &net.metrics;
            for (k, v) in [
                ("mse_mapped", mt.mse_mapped),
                ("mse_physical", mt.mse_physical),
                ("r", mt.r),
            ] {
                let s = PyDict::new(py);
                s.set_item("train", v.train)?;
                s.set_item("validation", v.validation)?;
                s.set_item("test", v.test)?;
                d.set_item(k, s)?;
            }
            d.set_item("n_hidden", net.n_hidden)?;
            d.set_item("epochs_run", net.training.epochs_run)?;
            d.set_item("stop_reason", &net.training.stop_reason)?;
            out.set_item(&net.name, d)?;
        }
        Ok(out)
    }

    /// The model file's RON text (what `save` writes; the paper's kind is written
    /// exactly as `cargo xtask train` writes it).
    fn to_ron(&self) -> PyResult<String> {
        match &self.kind {
            Kind::Paper(m, _) => gyrowheel_gaann::model_to_ron(m).map_err(err),
            Kind::Coupled(m, _) => Ok(m.to_ron()),
        }
    }

    /// Writes the model file and its provenance sidecar (`<path>.meta.json`, with the
    /// content hash) as one set, nothing half-written on error. As the command line,
    /// an existing file is replaced only when this tool wrote it (its sidecar says so):
    /// a file of the user's, or a folder, at `path` is refused and left as it is.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        let provenance = crate::output(&path, "Model.save")?;
        gyrowheel_io::write_set(&path, self.to_ron()?.as_bytes(), &provenance).map_err(err)
    }

    /// Rates from telemetry (arrays or numbers, broadcast): tilts phi_x, phi_y (rad),
    /// spin rate omega_s (rad/s), coil currents i_x, i_y (A). Returns a dict:
    /// omega_cx, omega_cy (float64, rad/s), in_envelope (bool) and flags (uint8 bits:
    /// ENVELOPE_TILT, ENVELOPE_SPIN, ENVELOPE_SECTOR, ENVELOPE_NON_FINITE). Rows outside
    /// the envelope are computed and flagged, never silently extrapolated.
    ///
    /// A table (a dict of arrays or a pandas DataFrame with those columns) in `phi_x`
    /// gives every column; a DataFrame gives a DataFrame back, with its index.
    #[pyo3(signature = (phi_x, phi_y = None, omega_s = None, i_x = None, i_y = None))]
    fn estimate<'py>(
        &self,
        py: Python<'py>,
        phi_x: &Bound<'py, PyAny>,
        phi_y: Option<&Bound<'py, PyAny>>,
        omega_s: Option<&Bound<'py, PyAny>>,
        i_x: Option<&Bound<'py, PyAny>>,
        i_y: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        const NAMES: [&str; 5] = ["phi_x", "phi_y", "omega_s", "i_x", "i_y"];
        let table = table_in_first(phi_x, &[phi_y, omega_s, i_x, i_y])?;
        let [px, py_, ws, ix, iy] = match &table {
            Some(t) => t.columns("phi_x", NAMES)?,
            None => columns(
                NAMES,
                [
                    phi_x,
                    required("phi_y", phi_y)?,
                    required("omega_s", omega_s)?,
                    required("i_x", i_x)?,
                    required("i_y", i_y)?,
                ],
            )?,
        };
        let n = px.len();
        let mut cx = vec![0.0; n];
        let mut cy = vec![0.0; n];
        let mut flags = vec![EnvelopeFlags::IN; n];
        // the row engine's column batch: parallel parts, the bits of one batched call
        // (as `cargo xtask estimate`), without the GIL
        let est = self.estimator();
        py.detach(|| {
            gyrowheel_rows::estimate_columns(
                est,
                TelemetryColumns {
                    phi_x: &px,
                    phi_y: &py_,
                    omega_s: &ws,
                    i_x: &ix,
                    i_y: &iy,
                },
                RateColumns {
                    omega_cx: &mut cx,
                    omega_cy: &mut cy,
                    flags: &mut flags,
                },
            )
        })
        .map_err(err)?;
        let inside: Vec<bool> = flags.iter().map(|f| f.in_envelope()).collect();
        let bits: Vec<u8> = flags.iter().map(|f| f.bits()).collect();
        let d = dict_of(py, vec![("omega_cx", cx), ("omega_cy", cy)])?;
        d.set_item("in_envelope", inside.into_pyarray(py))?;
        d.set_item("flags", bits.into_pyarray(py))?;
        match table {
            Some(t) => t.result(d),
            None => Ok(d.into_any()),
        }
    }

    /// The four network outputs of Eq. (26) at (phi_x, phi_y, omega_s) (paper kind
    /// only; arrays or numbers, broadcast): dict of delta_rex, delta_rey (rad/s) and
    /// k_tx, k_ty ((rad/s)/A). No envelope check.
    /// A table (dict of arrays or DataFrame) in `phi_x` gives the three columns; a
    /// DataFrame gives a DataFrame back.
    #[pyo3(signature = (phi_x, phi_y = None, omega_s = None))]
    fn coefficients<'py>(
        &self,
        py: Python<'py>,
        phi_x: &Bound<'py, PyAny>,
        phi_y: Option<&Bound<'py, PyAny>>,
        omega_s: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let Kind::Paper(_, est) = &self.kind else {
            return Err(err(
                "coefficients: only a model of kind `paper-eq28` has the networks of Eq. (26)",
            ));
        };
        const NAMES: [&str; 3] = ["phi_x", "phi_y", "omega_s"];
        let table = table_in_first(phi_x, &[phi_y, omega_s])?;
        let [px, py_, ws] = match &table {
            Some(t) => t.columns("phi_x", NAMES)?,
            None => columns(
                NAMES,
                [
                    phi_x,
                    required("phi_y", phi_y)?,
                    required("omega_s", omega_s)?,
                ],
            )?,
        };
        let c: Vec<_> = (0..px.len())
            .map(|r| est.coefficients([px[r], py_[r], ws[r]]))
            .collect();
        let d = dict_of(
            py,
            vec![
                ("delta_rex", c.iter().map(|c| c.delta_rex).collect()),
                ("delta_rey", c.iter().map(|c| c.delta_rey).collect()),
                ("k_tx", c.iter().map(|c| c.k_tx).collect()),
                ("k_ty", c.iter().map(|c| c.k_ty).collect()),
            ],
        )?;
        match table {
            Some(t) => t.result(d),
            None => Ok(d.into_any()),
        }
    }

    /// The accuracy estimate recorded in the model (paper kind, when `train` made
    /// one): method, rate, p95, max (rad/s, single-axis), raw_p95, raw_max, gap_order,
    /// n_errors, audit_p95, audit_max, n_probes and the folds (held_out, n_held_out,
    /// p95, max each). None otherwise.
    #[getter]
    fn accuracy<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Kind::Paper(m, _) = &self.kind else {
            return Ok(None);
        };
        let Some(a) = &m.accuracy else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("method", &a.method)?;
        for (k, v) in [
            ("rate", a.rate),
            ("p95", a.p95),
            ("max", a.max),
            ("raw_p95", a.raw_p95),
            ("raw_max", a.raw_max),
            ("gap_order", a.gap_order),
            ("audit_p95", a.audit_p95),
            ("audit_max", a.audit_max),
        ] {
            d.set_item(k, v)?;
        }
        d.set_item("n_errors", a.n_errors)?;
        d.set_item("n_probes", a.n_probes)?;
        let folds = pyo3::types::PyList::empty(py);
        for f in &a.folds {
            let fd = PyDict::new(py);
            fd.set_item("held_out", &f.held_out)?;
            fd.set_item("n_held_out", f.n_held_out)?;
            fd.set_item("p95", f.p95)?;
            fd.set_item("max", f.max)?;
            folds.append(fd)?;
        }
        d.set_item("folds", folds)?;
        Ok(Some(d))
    }

    /// Pickling (multiprocessing, Dask): the model file's text, parsed and checked
    /// again on the other side, so a copy estimates bit for bit as the original.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, String))> {
        let me = slf.get();
        let parse = slf.get_type().getattr("parse")?;
        Ok((parse, (me.to_ron()?, me.data().to_string())))
    }

    fn __repr__(&self) -> String {
        format!("Model(kind={:?}, data={:?})", self.kind(), self.data())
    }
}

/// Loads and checks a model file of either kind; the same as `Model.load(path)`.
#[pyfunction]
pub fn load_model(path: PathBuf) -> PyResult<PyModel> {
    PyModel::load(path)
}

/// A campaign table (`campaign.csv`) read into the trainer's columns; errors name the
/// file, line and column.
fn read_campaign(path: &Path) -> PyResult<CampaignData> {
    let t = gyrowheel_io::Table::read(path).map_err(err)?;
    t.require_rows().map_err(err)?;
    let c = |name: &str| t.f64_column(name).map_err(err);
    Ok(CampaignData {
        source: path.display().to_string(),
        phi_x: c("phi_x")?,
        phi_y: c("phi_y")?,
        omega_s: c("omega_s")?,
        delta_rex: c("delta_rex")?,
        delta_rey: c("delta_rey")?,
        k_tx: c("k_tx")?,
        k_ty: c("k_ty")?,
        residuals: gyrowheel_gaann::FitResidual::from_table(&t).map_err(err)?,
    })
}

/// Trains the four GA-optimized networks of Eq. (26) (`cargo xtask train`) on a
/// campaign: `data` is a `Fits`, a path to a `campaign.csv` or a table of its columns
/// (a dict of arrays or a pandas DataFrame: phi_x, phi_y, omega_s, k_tx, k_ty,
/// delta_rex, delta_rey). `settings` is a GA/ANN settings file (RON, e.g.
/// assets/train.ron; default: the built-in defaults, the paper's Tables 3–4), `init`
/// ("ga", "random", "memetic") overrides it. A seed fixes the model bit for bit at any
/// thread count.
///
/// The accuracy estimate from the campaign alone runs as in the command (the
/// settings' `accuracy`): the model is the file `cargo xtask train` writes for the
/// same data path, settings and seed, byte for byte. `accuracy=False` skips it (as
/// `--no-accuracy`); `require` (rad/s, as `--require`) implies it and raises
/// `GyroWheelError` when the estimated max single-axis rate error is worse (the
/// model is the exception's `model` attribute, for inspection). Without a
/// requirement, an estimate the grid cannot give is a warning, as in the command.
///
/// `progress`: a callable `progress(stage, done, total)` called on this thread (stage
/// "train": network restarts finished; "accuracy": cross-validation folds), or True
/// for tqdm bars (tqdm installed). Ctrl-C stops the training within a GA generation
/// or trainbr epoch with `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (data, settings = None, seed = 2017, init = None, accuracy = None, require = None, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn train<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    settings: Option<PathBuf>,
    seed: u64,
    init: Option<&str>,
    accuracy: Option<bool>,
    require: Option<f64>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<PyModel> {
    let mut s = match &settings {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| err(format!("{}: cannot read: {e}", p.display())))?;
            TrainSettings::from_ron(&text)
                .map_err(|e| err(format!("{}: bad settings: {e}", p.display())))?
        }
        None => TrainSettings::default(),
    };
    if let Some(i) = init {
        s.init = i.parse::<Init>().map_err(err)?;
    }
    // the command's rules: --require implies the estimate, --no-accuracy refuses one
    if let Some(r) = require {
        s.accuracy.require = Some(r);
        s.accuracy.enabled = true;
    }
    match accuracy {
        Some(false) if s.accuracy.require.is_some() => {
            return Err(err(
                "parameter `accuracy` = False: a required accuracy (`require` or accuracy.require in the settings) needs the estimate",
            ))
        }
        Some(a) => s.accuracy.enabled = a,
        None => {}
    }
    let s = s.check().map_err(err)?;
    let campaign = campaign_arg(data)?;
    let sink = crate::run::Sink::of(py, progress)?;
    let source = campaign.source.clone();
    let (model, warning) = crate::run::interruptible(py, sink, |shared| {
        train_as_command(&campaign, &s, seed, shared)
    })??;
    if let Some(w) = warning {
        let warnings = py.import("warnings")?;
        warnings.call_method1("warn", (w,))?;
    }
    let met = match (&model.accuracy, s.accuracy.require) {
        (Some(a), Some(req)) => match gyrowheel_gaann::decide(a, req) {
            gyrowheel_gaann::Requirement::Met => None,
            gyrowheel_gaann::Requirement::Undecided { dwell } => Some(format!(
                "required accuracy undecided: estimated max single-axis rate error {:.3e} rad/s, required {:.3e} rad/s: the campaign's noise leaves the true max on either side ({}) (the model is this exception's `model`)",
                a.max,
                req,
                match dwell {
                    Some(f) => format!("each test's dwell {f:.1}x longer would decide it"),
                    None => "no dwell decides it: a denser grid is needed".to_string(),
                }
            )),
            _ => Some(format!(
                "required accuracy not met: estimated max single-axis rate error {:.3e} rad/s > required {:.3e} rad/s (the model is this exception's `model`)",
                a.max, req
            )),
        },
        _ => None,
    };
    let model = PyModel::paper(model, Path::new(&source))?;
    if let Some(msg) = met {
        let e = crate::GyroWheelError::new_err(msg);
        e.value(py).setattr("model", Py::new(py, model)?)?;
        return Err(e);
    }
    Ok(model)
}

/// The trainer's data from a `Fits`, a path to a campaign table, or a table of its
/// columns (dict of arrays or DataFrame).
fn campaign_arg(data: &Bound<'_, PyAny>) -> PyResult<CampaignData> {
    if let Ok(f) = data.cast::<PyFits>() {
        let f = f.get();
        return Ok(gyrowheel_studies::campaign_data(&f.rows, &f.source));
    }
    if let Some(t) = crate::frame::table_of(data)? {
        let [phi_x, phi_y, omega_s, delta_rex, delta_rey, k_tx, k_ty] = t.columns(
            "data",
            [
                "phi_x",
                "phi_y",
                "omega_s",
                "delta_rex",
                "delta_rey",
                "k_tx",
                "k_ty",
            ],
        )?;
        return Ok(CampaignData {
            source: t.name.clone(),
            phi_x,
            phi_y,
            omega_s,
            delta_rex,
            delta_rey,
            k_tx,
            k_ty,
            residuals: Vec::new(),
        });
    }
    let p: PathBuf = data.extract().map_err(|_| {
        err("parameter `data`: expected a Fits, a path to campaign.csv, or a table (dict of arrays or DataFrame) of its columns")
    })?;
    read_campaign(&p)
}

/// Progress of the training to Python, and its stop: the trainer has no cancellation
/// of its own, so an observer call unwinds out of it when Python asked to stop.
struct TrainProgress<'a> {
    shared: &'a crate::run::Shared,
    /// Restarts done, and planned.
    count: std::sync::Mutex<(u64, u64)>,
}

impl Observer for TrainProgress<'_> {
    fn event(&self, ev: &dyn std::any::Any) {
        let Some(TrainEvent { event: ev, .. }) = ev.downcast_ref::<TrainEvent>() else {
            return;
        };
        self.shared.unwind_if_stopped();
        match ev {
            Event::RestartFinished { .. } => {
                let (done, total) = {
                    let mut c = self.count.lock().unwrap_or_else(|p| p.into_inner());
                    c.0 += 1;
                    c.1 = c.1.max(c.0);
                    *c
                };
                self.shared.report("train", done, total);
            }
            Event::Fold { fold, folds, .. } => {
                self.shared
                    .report("accuracy", *fold as u64 + 1, *folds as u64);
            }
            _ => {}
        }
    }
}

/// Training and the accuracy estimate exactly as `cargo xtask train` runs them (the
/// same library calls in the same order): the model, and the warning of an estimate
/// the grid cannot give when none is required.
fn train_as_command(
    data: &CampaignData,
    s: &gyrowheel_gaann::CheckedSettings,
    seed: u64,
    shared: &crate::run::Shared,
) -> PyResult<(PaperModel, Option<String>)> {
    let total = 4 * s.restarts.max(1) as u64;
    let obs = TrainProgress {
        shared,
        count: std::sync::Mutex::new((0, total)),
    };
    shared.report("train", 0, total);
    let mut trained = gyrowheel_gaann::train_paper_model_full(data, s, seed, &obs)
        .map_err(|e| err(format!("training on {}: {e}", data.source)))?;
    shared.finish_stage();
    let mut warning = None;
    if s.accuracy.enabled {
        shared.report("accuracy", 0, 1);
        match gyrowheel_gaann::estimate_accuracy_by_method(data, &trained, s, seed, &obs) {
            Ok(a) => trained.model.accuracy = Some(a),
            Err(e) if s.accuracy.require.is_none() => {
                warning = Some(format!(
                    "no accuracy estimate: accuracy estimate on {}: {e}",
                    data.source
                ))
            }
            Err(e) => return Err(err(format!("accuracy estimate on {}: {e}", data.source))),
        }
        shared.finish_stage();
    }
    Ok((trained.model, warning))
}

/// The coupled second-order calibration (`cargo xtask calibrate`): from rate-table
/// tests about x, y and the diagonal xy (a `RawData` or a path to
/// `rate_table_raw.csv`) to a Model of kind "coupled-second-order". `deg_xy`, `deg_z`:
/// Chebyshev degrees in (phi_x, phi_y) and in omega_s; `kappa`: identify κ̂ and take
/// the coil factor out of the surfaces. `accuracy`: compute the calibration's accuracy
/// estimate and diagnostics (`gyrowheel_ratetable::coupled_accuracy`, `draws` bootstrap
/// draws under `seed`) and record them in the model's settings, as the command does.
#[pyfunction]
// Literal defaults (shown by Python) = SurfaceSettings::default() and
// AccuracySettings::default(), the command's; the tests compare `calibrate(raw)` with
// `cargo xtask calibrate`.
#[pyo3(signature = (raw, deg_xy = 7, deg_z = 3, kappa = true, accuracy = true, draws = 4, seed = 1))]
#[allow(clippy::too_many_arguments)]
pub fn calibrate(
    py: Python<'_>,
    raw: &Bound<'_, PyAny>,
    deg_xy: usize,
    deg_z: usize,
    kappa: bool,
    accuracy: bool,
    draws: usize,
    seed: u64,
) -> PyResult<PyModel> {
    let raw = raw_arg(raw)?;
    if accuracy && draws == 0 {
        return Err(err(
            "draws = 0: the accuracy estimate needs at least one bootstrap draw",
        ));
    }
    let settings = SurfaceSettings {
        deg_xy,
        deg_z,
        kappa_scaling: kappa,
    };
    let data = raw.path.display().to_string();
    let model = py.detach(|| -> PyResult<CoupledModel> {
        use gyrowheel_ratetable::coupled::{calibrate_with, YawCorrection};
        use gyrowheel_ratetable::coupled_accuracy as ca;
        // as the command: the mount's yaw corrected when significant (above fit's
        // threshold and 3 standard errors)
        if !accuracy {
            return Ok(calibrate_with(&raw, &settings, &data, YawCorrection::Auto)
                .map_err(err)?
                .model);
        }
        let acc_settings = ca::AccuracySettings {
            draws,
            seed,
            ..ca::AccuracySettings::default()
        };
        let out =
            ca::calibrate_and_estimate(&raw, &settings, &data, YawCorrection::Auto, &acc_settings)
                .map_err(err)?;
        let mut model = out.calibration.model;
        ca::record(&mut model, &out.diagnostics, &out.accuracy);
        Ok(model)
    })?;
    PyModel::coupled(model, Path::new(&data))
}
