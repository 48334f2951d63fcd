//! Typed errors of the rate-table crate. Every variant that comes from a file names
//! the file and the line.
use gyrowheel_io::fmt_short as short;
use std::path::PathBuf;

/// Errors of campaigns, raw files and the fit of Eq. (20).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RatetableError {
    /// A file could not be read or written, or a CSV cell is malformed.
    #[error(transparent)]
    Io(#[from] gyrowheel_io::IoError),
    /// A row of a raw rate-table file (or of a conditions file) is not acceptable.
    #[error("{path}: line {line}: {message}")]
    Row {
        path: PathBuf,
        line: u64,
        message: String,
    },
    /// The fit of Eq. (20) is impossible for a condition.
    #[error("{path}: line {line}: condition (phi_x = {}, phi_y = {}, omega_s = {}): {message}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    Fit {
        path: PathBuf,
        line: u64,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
        message: String,
    },
    /// Settings that cannot be used.
    #[error("campaign settings: `{field}`: {message}")]
    Settings { field: String, message: String },
    /// A settings file whose value cannot be used.
    #[error("{path}: campaign settings: `{field}`: {message}")]
    SettingsValue {
        path: PathBuf,
        field: String,
        message: String,
    },
    /// A settings file that does not parse.
    #[error("{path}:{line}:{column}: campaign settings: {message}")]
    SettingsSyntax {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// The caller's observer asked the campaign to stop ([`crate::Observer::cancelled`]).
    #[error("the campaign was interrupted")]
    Cancelled,
    /// The steady-state solve refused a condition.
    #[error("condition {index} (phi_x = {}, phi_y = {}, omega_s = {}): {source}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    Steady {
        index: usize,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
        source: gyrowheel_dynamics::SteadyError,
    },
    /// The closed-loop simulation failed (diverged, singular mass matrix, bad input).
    #[error("closed-loop simulation at condition {index} (phi_x = {}, phi_y = {}, omega_s = {}): {message}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    Simulation {
        index: usize,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
        message: String,
    },
    /// The coupled calibration cannot be made from this data.
    #[error("{path}: coupled calibration: {message}")]
    Calibration { path: PathBuf, message: String },
    /// A campaign was asked of an empty grid.
    #[error("the grid has no conditions")]
    EmptyGrid,
    /// The fit of Eq. (20) (or the coupled calibration) is impossible for a condition
    /// of data computed in memory, not read from a file: `source` names it (e.g.
    /// `simulated campaign`), and no file line is given.
    #[error("{source_name}: condition (phi_x = {}, phi_y = {}, omega_s = {}): {message}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    FitInMemory {
        source_name: String,
        phi_x: f64,
        phi_y: f64,
        omega_s: f64,
        message: String,
    },
}
