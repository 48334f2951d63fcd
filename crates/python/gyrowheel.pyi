"""GyroWheel rate sensing (Zhao et al., Sensors 2017, 17, 1692) from Python.

Units, the sensor-mode steady state (model.md §6), simulated rate-table campaigns and
the fit of Eq. (20), the four GA-optimized networks of Eq. (26), both runtime
estimators (the paper's Eq. (28) and the coupled second-order model), the coupled
calibration, and the model files. SI units and radians throughout; float64.

Arguments typed ``ArrayLike`` take a number or a 1-D array-like; numbers and
length-1 arrays are repeated to the common length. Every library error is raised
as :class:`GyroWheelError` with the library's message, naming the file, line and
column or the parameter.

Where columns are taken, a table works too: a dict of arrays or a pandas DataFrame
(pandas is optional); a DataFrame in gives a DataFrame out, with its index. Units,
raw data and models pickle (multiprocessing, Dask). Long calls (``campaign``,
``train``) take ``progress``: a callable ``progress(stage, done, total)`` or True for
tqdm bars; Ctrl-C raises ``KeyboardInterrupt`` in them.
"""

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = Union[float, Sequence[float], npt.NDArray[np.floating]]
PathLike = Union[str, "os.PathLike[str]"]
FloatArray = npt.NDArray[np.float64]
# a dict of arrays or a pandas DataFrame (pandas optional)
Table = Union[Mapping[str, ArrayLike], Any]
Progress = Union[bool, None, Callable[[str, int, int], object]]

DEFAULT_STEADY_POINTS: int
"""Quadrature points per spin period of the steady state (model.md §6)."""
ENVELOPE_TILT: int
"""Flag bit: the tilt is beyond the model's tilt_max."""
ENVELOPE_SPIN: int
"""Flag bit: the spin rate is outside [spin_min, spin_max]."""
ENVELOPE_SECTOR: int
"""Flag bit: the tilt direction is outside the trained sector of directions."""
ENVELOPE_NON_FINITE: int
"""Flag bit: a telemetry value is NaN or infinite, or the rates did not come out
finite (e.g. a spin rate of 0); the rates are NaN."""
ENVELOPE_RANGE: int
"""Flag bit: not computed, the rates are NaN: a value beyond ±1e150 (the commands'
bound on any number) or a rate beyond the model's largest spin rate."""
MAX_STEADY_POINTS: int
"""Largest ``points`` of ``steady_state`` (as ``cargo xtask steady --points``)."""

class GyroWheelError(ValueError):
    """An error of the GyroWheel libraries; the message names the file, line and
    column, or the parameter."""

class Unit:
    """A checked GyroWheel unit: design values, deviations, true values
    (true = design × (1 + deviation)) and envelope, SI units."""

    @staticmethod
    def load(path: PathLike) -> "Unit":
        """Loads and checks a unit file (RON, e.g. ``assets/units/design.ron``)."""
    @staticmethod
    def parse(text: str, name: str = "<string>") -> "Unit":
        """Parses and checks unit-file text; ``name`` names it in error messages."""
    @staticmethod
    def design_unit() -> "Unit":
        """The design unit: Table 1 values, no deviation, the paper's envelope."""
    @property
    def name(self) -> str:
        """The unit's name."""
    @property
    def design(self) -> Dict[str, float]:
        """Design values by parameter name (i_rt, i_rs, i_gt, i_gs, i_mt, i_mz, k_x,
        k_y, c_g, k_c0, kappa)."""
    @property
    def truth(self) -> Dict[str, float]:
        """True values by parameter name (what the steady state simulates)."""
    @property
    def deviation(self) -> Dict[str, float]:
        """Fractional deviations of the true values from design."""
    @property
    def envelope(self) -> Dict[str, float]:
        """tilt_max_deg (degrees), tilt_max (rad), spin_min, spin_max (rad/s)."""
    @property
    def tuned_spin_rate(self) -> Optional[float]:
        """sqrt(K / (I_gt − I_gs/2)) of the true values, rad/s."""
    def to_ron(self) -> str:
        """The unit file's RON text."""
    def deviated(self, name: str, deviation: Dict[str, float]) -> "Unit":
        """This unit's design values and envelope with the fractional deviations
        ``deviation`` (by parameter name, a missing one 0), named ``name``."""

def load_unit(path: PathLike) -> Unit:
    """Loads and checks a unit file (RON); the same as ``Unit.load(path)``."""

def steady_state(
    unit: Unit,
    phi_x: Union[ArrayLike, Table],
    phi_y: Optional[ArrayLike] = None,
    omega_s: Optional[ArrayLike] = None,
    omega_cx: Optional[ArrayLike] = None,
    omega_cy: Optional[ArrayLike] = None,
    points: int = 64,
    params: str = "truth",
) -> Union[Dict[str, FloatArray], Any]:
    """Sensor-mode steady-state mean coil currents ``i_x``, ``i_y`` (A) and motor
    torque ``t_m`` (N·m) per condition (model.md §6), as ``cargo xtask steady``.

    Tilts in rad, rates in rad/s; ``omega_cx``/``omega_cy`` default to 0. ``params``
    is ``"truth"`` (the unit's true values, as the command) or ``"design"``. A
    condition outside the unit's envelope, or ``points`` outside 1 …
    ``MAX_STEADY_POINTS``, raises ``GyroWheelError``; ``None``, strings, complex or
    object arrays raise ``TypeError``; Ctrl-C interrupts between chunks of conditions.
    A table in ``phi_x`` gives phi_x, phi_y, omega_s (and omega_cx, omega_cy when
    present); a DataFrame gives a DataFrame back.
    """

def draw_deviations(n: int, deviation: float = 0.1, seed: int = 2017) -> List[Dict[str, float]]:
    """The Monte Carlo's deviations of ``n`` units (as ``cargo xtask montecarlo``)."""

def derive_seed(seed: int, stream: int) -> int:
    """Seed of stream ``stream`` of master seed ``seed`` (the trainer's)."""

class RawData:
    """Raw rate-table tests: axis ("x", "y", "xy"), phi_x, phi_y (rad), omega_s,
    table_rate (rad/s), mean coil currents i_x, i_y (A). Simulated or from a lab."""

    def __init__(
        self,
        axis: Union[str, Sequence[str]],
        phi_x: ArrayLike,
        phi_y: ArrayLike,
        omega_s: ArrayLike,
        table_rate: ArrayLike,
        i_x: ArrayLike,
        i_y: ArrayLike,
        source: str = "<arrays>",
    ) -> None:
        """Builds raw data from columns, checked like a file named ``source`` whose
        line k + 2 is row k."""
    @staticmethod
    def read(path: PathLike) -> "RawData":
        """Reads ``rate_table_raw.csv`` (columns by name, extra columns allowed)."""
    @staticmethod
    def parse(text: str, name: str = "<string>") -> "RawData":
        """Parses raw rate-table CSV text."""
    @property
    def source(self) -> str:
        """Where the rows came from."""
    @property
    def axis(self) -> List[str]:
        """The table axis of each test."""
    @property
    def lines(self) -> npt.NDArray[np.uint64]:
        """The file line of each row."""
    def to_dict(self) -> Dict[str, Union[List[str], FloatArray]]:
        """Columns: axis (list of str) and float64 arrays."""
    def to_frame(self) -> Any:
        """The columns as a pandas DataFrame (pandas installed)."""
    def to_csv(self) -> str:
        """The rows as ``rate_table_raw.csv`` text."""
    def write(self, path: PathLike) -> None:
        """Writes ``rate_table_raw.csv`` atomically."""
    def fit(self) -> "Fits":
        """The least-squares fit of Eq. (20) per condition."""
    def __len__(self) -> int: ...

class Fits:
    """The fit of Eq. (20) per condition: one row of ``campaign.csv`` each."""

    def to_dict(self) -> Dict[str, npt.NDArray[np.generic]]:
        """phi_x, phi_y, omega_s, k_tx, k_ty, delta_rex, delta_rey, rms_x, rms_y,
        n_x, n_y (int64), cross_x, cross_y."""
    def to_frame(self) -> Any:
        """The columns of ``campaign.csv`` as a pandas DataFrame (pandas installed)."""
    def to_csv(self) -> str:
        """The rows as ``campaign.csv`` text."""
    def write(self, path: PathLike) -> None:
        """Writes ``campaign.csv`` atomically."""
    @property
    def source(self) -> str:
        """Where the fitted data came from."""
    def __len__(self) -> int: ...

def read_raw(path: PathLike) -> RawData:
    """Reads a raw rate-table file; the same as ``RawData.read(path)``."""

def fit(raw: Union[RawData, PathLike, Table]) -> Fits:
    """The fit of Eq. (20) (what ``cargo xtask fit`` writes) of raw data or a file."""

def campaign(
    unit: Unit,
    grid: Union[str, PathLike, Tuple[ArrayLike, ArrayLike, ArrayLike], Table, None] = None,
    method: Optional[str] = None,
    settings: Optional[PathLike] = None,
    seed: Optional[int] = None,
    progress: Progress = None,
) -> Tuple[RawData, Fits]:
    """A simulated rate-table campaign (Section 4.2), as ``cargo xtask campaign``.

    ``grid``: ``"paper"`` (default, 287 conditions), ``"disc"`` (903), a CSV path, or
    a tuple of arrays (phi_x, phi_y, omega_s). ``settings``: a campaign settings file
    (RON); ``method`` (``"steady"``, ``"closed-loop"``) and ``seed`` override it.
    A condition outside the unit's envelope raises ``GyroWheelError``; Ctrl-C stops
    the campaign before its next condition and raises ``KeyboardInterrupt``.
    ``progress``: ``progress("campaign", done, total)`` per finished condition, on
    the calling thread, or True for a tqdm bar.
    """

def read_columns(path: PathLike, columns: Sequence[str]) -> Dict[str, FloatArray]:
    """Float columns of a CSV file by name, with the commands' parser."""

class Model:
    """A rate-estimation model: the paper's networks (kind ``"paper-eq28"``) or the
    coupled second-order model (kind ``"coupled-second-order"``)."""

    @staticmethod
    def load(path: PathLike) -> "Model":
        """Loads and checks a model file (RON) of either kind."""
    @staticmethod
    def parse(text: str, name: str = "<string>") -> "Model":
        """Parses and checks model-file text."""
    @property
    def kind(self) -> str:
        """``"paper-eq28"`` or ``"coupled-second-order"``."""
    @property
    def producer(self) -> str:
        """The tool and version that wrote the model."""
    @property
    def data(self) -> str:
        """The data the model was made from."""
    @property
    def seed(self) -> Optional[int]:
        """The training seed (paper kind), else None."""
    @property
    def settings(self) -> Dict[str, Any]:
        """The settings recorded in the file, as a nested dict of their typed record
        (paper kind: the training settings, ``settings["ga"]["population"]``; coupled
        kind: the calibration's, ``settings["deg_xy"]``,
        ``settings["accuracy"]["estimate"]``). An older file's key -> value text map is
        given as that map (paper kind) or read into the typed record (coupled kind)."""
    @property
    def envelope(self) -> Dict[str, float]:
        """tilt_max (rad), spin_min, spin_max (rad/s), lambda_min, lambda_max (rad)."""
    def metrics(self) -> Dict[str, Dict[str, object]]:
        """Per network (paper kind): mse_mapped, mse_physical, r per split, n_hidden,
        epochs_run, stop_reason."""
    def to_ron(self) -> str:
        """The model file's RON text."""
    def save(self, path: PathLike) -> None:
        """Writes the model file atomically."""
    @property
    def accuracy(self) -> Optional[Dict[str, object]]:
        """The accuracy estimate in the model (paper kind, from ``train``): method,
        rate, p95, max (rad/s), raw_p95, raw_max, gap_order, n_errors, audit_p95,
        audit_max, n_probes, folds. None when there is none."""
    def estimate(
        self,
        phi_x: Union[ArrayLike, Table],
        phi_y: Optional[ArrayLike] = None,
        omega_s: Optional[ArrayLike] = None,
        i_x: Optional[ArrayLike] = None,
        i_y: Optional[ArrayLike] = None,
    ) -> Union[Dict[str, npt.NDArray[np.generic]], Any]:
        """Rates from telemetry, as ``cargo xtask estimate``: omega_cx, omega_cy
        (rad/s), in_envelope (bool), flags (uint8 ENVELOPE_* bits). NaN rates always
        carry ENVELOPE_NON_FINITE or ENVELOPE_RANGE (the one envelope rule). A table
        in ``phi_x`` gives every column; a DataFrame gives a DataFrame back."""
    def coefficients(
        self,
        phi_x: Union[ArrayLike, Table],
        phi_y: Optional[ArrayLike] = None,
        omega_s: Optional[ArrayLike] = None,
    ) -> Union[Dict[str, FloatArray], Any]:
        """The networks of Eq. (26) (paper kind): delta_rex, delta_rey, k_tx, k_ty."""

def load_model(path: PathLike) -> Model:
    """Loads and checks a model file of either kind."""

def train(
    data: Union[Fits, PathLike, Table],
    settings: Optional[PathLike] = None,
    seed: int = 2017,
    init: Optional[str] = None,
    accuracy: Optional[bool] = None,
    require: Optional[float] = None,
    progress: Progress = None,
) -> Model:
    """The four GA-optimized networks of Eq. (26) and the accuracy estimate: the file
    ``cargo xtask train`` writes for the same data path, settings and seed.

    ``data``: Fits, a ``campaign.csv`` path or a table of its columns; ``settings``:
    a RON settings file (default: the paper's Tables 3–4); ``init`` (``"ga"``,
    ``"random"``, ``"memetic"``) overrides it. A seed fixes the model bit for bit.
    ``accuracy=False`` skips the estimate (``--no-accuracy``); ``require`` (rad/s,
    ``--require``) raises ``GyroWheelError`` when it is not met (the model is the
    exception's ``model``). ``progress``: stages ``"train"`` (restarts) and
    ``"accuracy"`` (folds); Ctrl-C raises ``KeyboardInterrupt``.
    """

def calibrate(
    raw: Union[RawData, PathLike, Table],
    deg_xy: int = 7,
    deg_z: int = 3,
    kappa: bool = True,
    accuracy: bool = True,
    draws: int = 4,
    seed: int = 1,
) -> Model:
    """The coupled second-order calibration (``cargo xtask calibrate``) from tests
    about x, y and xy; with ``accuracy`` its accuracy estimate and diagnostics
    (``draws`` bootstrap draws under ``seed``) recorded in the model's settings, as the
    command records them."""
