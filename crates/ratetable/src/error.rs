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
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: u64,
        /// What is wrong there.
        message: String,
    },
    /// The fit of Eq. (20) is impossible for a condition.
    #[error("{path}: line {line}: condition (phi_x = {}, phi_y = {}, omega_s = {}): {message}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    Fit {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: u64,
        /// The condition's tilt φx, rad.
        phi_x: f64,
        /// Its tilt φy, rad.
        phi_y: f64,
        /// Its spin rate ωs, rad/s.
        omega_s: f64,
        /// What is wrong there.
        message: String,
    },
    /// Settings that cannot be used.
    #[error("campaign settings: `{field}`: {message}")]
    Settings {
        /// The setting, by its name in the settings file.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A settings file whose value cannot be used.
    #[error("{path}: campaign settings: `{field}`: {message}")]
    SettingsValue {
        /// The file.
        path: PathBuf,
        /// The setting, as the file spells it.
        field: String,
        /// What is wrong there.
        message: String,
    },
    /// A settings file that does not parse.
    #[error("{path}:{line}:{column}: campaign settings: {message}")]
    SettingsSyntax {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong there.
        message: String,
    },
    /// The caller's observer asked the campaign to stop ([`crate::Observer::cancelled`]).
    #[error("the campaign was interrupted")]
    Cancelled,
    /// The steady-state solve refused a condition.
    #[error("condition {index} (phi_x = {}, phi_y = {}, omega_s = {}): {source}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    Steady {
        /// The condition's index in the grid, from 0.
        index: usize,
        /// The condition's tilt φx, rad.
        phi_x: f64,
        /// Its tilt φy, rad.
        phi_y: f64,
        /// Its spin rate ωs, rad/s.
        omega_s: f64,
        /// The underlying error.
        source: gyrowheel_dynamics::SteadyError,
    },
    /// The closed-loop simulation failed (diverged, singular mass matrix, bad input).
    #[error("closed-loop simulation at condition {index} (phi_x = {}, phi_y = {}, omega_s = {}): {message}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    Simulation {
        /// The condition's index in the grid, from 0.
        index: usize,
        /// The condition's tilt φx, rad.
        phi_x: f64,
        /// Its tilt φy, rad.
        phi_y: f64,
        /// Its spin rate ωs, rad/s.
        omega_s: f64,
        /// What is wrong there.
        message: String,
    },
    /// The coupled calibration cannot be made from this data.
    #[error("{path}: coupled calibration: {message}")]
    Calibration {
        /// The data's file (or the name of its source in memory).
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// A campaign was asked of an empty grid.
    #[error("the grid has no conditions")]
    EmptyGrid,
    /// The fit of Eq. (20) (or the coupled calibration) is impossible for a condition
    /// of data computed in memory, not read from a file: `source` names it (e.g.
    /// `simulated campaign`), and no file line is given.
    #[error("{source_name}: condition (phi_x = {}, phi_y = {}, omega_s = {}): {message}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    FitInMemory {
        /// Where the data came from (e.g. `simulated campaign`).
        source_name: String,
        /// The condition's tilt φx, rad.
        phi_x: f64,
        /// Its tilt φy, rad.
        phi_y: f64,
        /// Its spin rate ωs, rad/s.
        omega_s: f64,
        /// What is wrong there.
        message: String,
    },
    /// Settings of the closed-loop ramp tests ([`crate::ramp`]) that cannot be used.
    #[error("ramp settings: `{field}`: {message}")]
    RampSettings {
        /// The setting, by its name in the settings file.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A ramp test ([`crate::ramp`]) failed at a condition: the steady state, the
    /// closed-loop simulation or the surface fit refused it.
    #[error("ramp test at condition (phi_x = {}, phi_y = {}, omega_s = {}): {message}", short(*.phi_x), short(*.phi_y), short(*.omega_s))]
    Ramp {
        /// The condition's tilt φx, rad.
        phi_x: f64,
        /// Its tilt φy, rad.
        phi_y: f64,
        /// Its spin rate ωs, rad/s.
        omega_s: f64,
        /// What is wrong there.
        message: String,
    },
}
