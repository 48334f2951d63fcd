//! Model files of both kinds, estimation, training (Eq. 26) and the coupled
//! calibration.
use crate::arrays::{columns, dict_of};
use crate::err;
use crate::table::{raw_arg, PyFits};
use gyrowheel_estimator::coupled::file::{CoupledModel, KIND_COUPLED};
use gyrowheel_estimator::coupled::CoupledEstimator;
use gyrowheel_estimator::model::{Envelope, PaperModel};
use gyrowheel_estimator::{
    parse_header, EnvelopeFlags, PaperEstimator, RateColumns, RateEstimator, TelemetryColumns,
};
use gyrowheel_gaann::{CampaignData, Init, NoObserver, TrainSettings};
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::RawData;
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
    fn estimator(&self) -> &dyn RateEstimator {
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

    /// The settings recorded in the file, as key → value text.
    #[getter]
    fn settings(&self) -> BTreeMap<String, String> {
        match &self.kind {
            Kind::Paper(m, _) => m.settings.clone(),
            Kind::Coupled(m, _) => m.settings.clone(),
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
    fn estimate<'py>(
        &self,
        py: Python<'py>,
        phi_x: &Bound<'py, PyAny>,
        phi_y: &Bound<'py, PyAny>,
        omega_s: &Bound<'py, PyAny>,
        i_x: &Bound<'py, PyAny>,
        i_y: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let [px, py_, ws, ix, iy] = columns(
            ["phi_x", "phi_y", "omega_s", "i_x", "i_y"],
            [phi_x, phi_y, omega_s, i_x, i_y],
        )?;
        let n = px.len();
        let mut cx = vec![0.0; n];
        let mut cy = vec![0.0; n];
        let mut flags = vec![EnvelopeFlags::IN; n];
        self.estimator()
            .estimate_columns(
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
            .map_err(err)?;
        let inside: Vec<bool> = flags.iter().map(|f| f.in_envelope()).collect();
        let bits: Vec<u8> = flags.iter().map(|f| f.bits()).collect();
        let d = dict_of(py, vec![("omega_cx", cx), ("omega_cy", cy)])?;
        d.set_item("in_envelope", inside.into_pyarray(py))?;
        d.set_item("flags", bits.into_pyarray(py))?;
        Ok(d)
    }

    /// The four network outputs of Eq. (26) at (phi_x, phi_y, omega_s) (paper kind
    /// only; arrays or numbers, broadcast): dict of delta_rex, delta_rey (rad/s) and
    /// k_tx, k_ty ((rad/s)/A). No envelope check.
    fn coefficients<'py>(
        &self,
        py: Python<'py>,
        phi_x: &Bound<'py, PyAny>,
        phi_y: &Bound<'py, PyAny>,
        omega_s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let Kind::Paper(_, est) = &self.kind else {
            return Err(err(
                "coefficients: only a model of kind `paper-eq28` has the networks of Eq. (26)",
            ));
        };
        let [px, py_, ws] = columns(["phi_x", "phi_y", "omega_s"], [phi_x, phi_y, omega_s])?;
        let c: Vec<_> = (0..px.len())
            .map(|r| est.coefficients([px[r], py_[r], ws[r]]))
            .collect();
        dict_of(
            py,
            vec![
                ("delta_rex", c.iter().map(|c| c.delta_rex).collect()),
                ("delta_rey", c.iter().map(|c| c.delta_rey).collect()),
                ("k_tx", c.iter().map(|c| c.k_tx).collect()),
                ("k_ty", c.iter().map(|c| c.k_ty).collect()),
            ],
        )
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
    })
}

/// Trains the four GA-optimized networks of Eq. (26) (`cargo xtask train`) on a
/// campaign: `data` is a `Fits` or a path to a `campaign.csv` (phi_x, phi_y, omega_s,
/// k_tx, k_ty, delta_rex, delta_rey). `settings` is a GA/ANN settings file (RON, e.g.
/// assets/train.ron; default: the built-in defaults, the paper's Tables 3–4), `init`
/// ("ga", "random", "memetic") overrides it. A seed fixes the model bit for bit at any
/// thread count. Returns a Model of kind "paper-eq28" (without the cross-validated
/// accuracy estimate: the same model as `cargo xtask train --no-accuracy`).
#[pyfunction]
#[pyo3(signature = (data, settings = None, seed = 2017, init = None))]
pub fn train(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    settings: Option<PathBuf>,
    seed: u64,
    init: Option<&str>,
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
    // The accuracy estimate is the command's (`cargo xtask train`), not the trainer's.
    s.accuracy.enabled = false;
    s.accuracy.require = None;
    s.check().map_err(err)?;
    let campaign = if let Ok(f) = data.cast::<PyFits>() {
        let f = f.get();
        gyrowheel_studies::campaign_data(&f.rows, &f.source)
    } else {
        let p: PathBuf = data
            .extract()
            .map_err(|_| err("parameter `data`: expected a Fits or a path to campaign.csv"))?;
        read_campaign(&p)?
    };
    let source = campaign.source.clone();
    let model = py
        .detach(|| gyrowheel_gaann::train_paper_model(&campaign, &s, seed, &mut NoObserver))
        .map_err(|e| err(format!("training on {source}: {e}")))?;
    PyModel::paper(model, Path::new(&source))
}

/// The coupled second-order calibration (`cargo xtask calibrate`): from rate-table
/// tests about x, y and the diagonal xy (a `RawData` or a path to
/// `rate_table_raw.csv`) to a Model of kind "coupled-second-order". `deg_xy`, `deg_z`:
/// Chebyshev degrees in (phi_x, phi_y) and in omega_s; `kappa`: identify κ̂ and take
/// the coil factor out of the surfaces.
#[pyfunction]
// Literal defaults (shown by Python) = SurfaceSettings::default(), the command's;
// the tests compare `calibrate(raw)` with `cargo xtask calibrate`.
#[pyo3(signature = (raw, deg_xy = 7, deg_z = 3, kappa = true))]
pub fn calibrate(
    py: Python<'_>,
    raw: &Bound<'_, PyAny>,
    deg_xy: usize,
    deg_z: usize,
    kappa: bool,
) -> PyResult<PyModel> {
    let raw = raw_arg(raw)?;
    let settings = SurfaceSettings {
        deg_xy,
        deg_z,
        kappa_scaling: kappa,
    };
    let data = raw.path.display().to_string();
    let model = py.detach(|| coupled_model(&raw, &settings, &data))?;
    PyModel::coupled(model, Path::new(&data))
}

/// The coupled calibration of the library (per-condition fits, surfaces, the model).
fn coupled_model(raw: &RawData, settings: &SurfaceSettings, data: &str) -> PyResult<CoupledModel> {
    gyrowheel_ratetable::coupled::calibrate(raw, settings, data)
        .map(|(m, _)| m)
        .map_err(err)
}
