//! # gyrowheel-rows
//!
//! The streaming row engine: spacecraft rates from telemetry, a CSV file in and a CSV
//! file out, with a model of either kind (the paper's Eq. (28), kind `paper-eq28`, or
//! the coupled second-order model, kind `coupled-second-order`), in constant memory
//! whatever the size of the file.
//!
//! One pipeline, three stages on their own threads:
//!
//! 1. **reader**: the input in batches, either blocks of whole lines of a *plain*
//!    file (no quotes, see `gyrowheel_io::plain`) or chunks of CSV records
//!    (`gyrowheel_io::TableReader`, any CSV);
//! 2. **parts**, in parallel (rayon): each batch cut into parts of a fixed size; each
//!    part parsed into telemetry columns, estimated in one batched call (row by row
//!    with the coupled model's optional inputs `omega_cz`, `omega_dot_cx`,
//!    `omega_dot_cy`) and formatted as output text;
//! 3. **writer**: the parts' texts in order, into a temporary beside the destination,
//!    put in place with its provenance sidecar only when everything succeeded
//!    (`gyrowheel_io::StreamWriter`).
//!
//! The two readers are two [`Mode`]s of the same pipeline. [`Mode::Auto`] reads a
//! plain file as plain and, from the first block or part that turns out not to be
//! plain or holds a row the plain parser refuses, goes on in the record mode: the
//! same pipeline and writer, a record reader placed at that line
//! (`gyrowheel_io::TableReader::resume_at`), the parts before kept and never read
//! again ([`Used::Switched`] says from which line). Every error comes from the record
//! mode with its file, line and column. Both modes give
//! the same bytes: the same parser per field, the same batched estimate per row, the
//! same number text (`gyrowheel_io::stream::push_f64`, the text of `{:?}`). The parts
//! are cut at fixed sizes, not by thread, and every row's estimate depends on that row
//! alone, so the output is bit for bit the same whatever the number of threads.
//!
//! Output columns: every input column in order (input columns named like an output
//! column are replaced, not duplicated), then `omega_cx`, `omega_cy` (rad/s) and
//! `in_envelope`. Rows outside the model's envelope are computed and flagged
//! `in_envelope = false`, never silently extrapolated; rows that cannot be computed
//! carry NaN rates, flagged.
//!
//! [`estimate_columns`] is the in-memory form of the parts stage: columns in, columns
//! out, in parallel parts, the same bits as one batched call (Python's
//! `Model.estimate` uses it). The C interface's batch functions are the same batched
//! estimate without threads or files: a firmware caller hands its rows in steps of a
//! fixed size to the estimator of the model, as one part of this engine does.
//!
//! The library never prints: what a caller may want to tell (replaced columns, the
//! optional inputs used, inputs without a calibrated range, the counts of flagged
//! rows) is in [`Job`] and [`Summary`].
//!
//! ```no_run
//! use gyrowheel_rows::{Job, Model, Options};
//! # fn main() -> Result<(), gyrowheel_rows::RowsError> {
//! let model = Model::load("model.ron")?;
//! let job = Job::open(&model, "telemetry.csv")?;
//! let summary = job.write("rates.csv", &Options::default(), |s| {
//!     gyrowheel_io::Provenance {
//!         tool: "example".into(),
//!         version: "0".into(),
//!         seed: None,
//!         inputs: vec!["model.ron".into(), "telemetry.csv".into()],
//!         config: serde_json::json!({ "rows": s.rows }),
//!     }
//! })?;
//! println!("{} rows, {} outside the envelope", summary.rows, summary.counts.outside);
//! # Ok(())
//! # }
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod columns;
mod engine;
mod error;
mod job;
mod model;
mod part;

pub use columns::estimate_columns;
pub use engine::{Mode, Options, Summary, Used};
pub use error::RowsError;
pub use job::Job;
pub use model::Model;
pub use part::Counts;

/// The telemetry columns every row needs: tilts (rad), spin rate (rad/s), coil
/// currents (A).
pub const INPUTS: [&str; 5] = ["phi_x", "phi_y", "omega_s", "i_x", "i_y"];
/// The columns the engine appends.
pub const OUTPUTS: [&str; 3] = ["omega_cx", "omega_cy", "in_envelope"];
/// Optional inputs of the extended coupled model: ω_cz (rad/s), ω̇_cx, ω̇_cy (rad/s²).
pub const AUX: [&str; 3] = ["omega_cz", "omega_dot_cx", "omega_dot_cy"];

/// Rows read per batch in the record mode (constant memory whatever the file).
pub const CHUNK_ROWS: usize = 1 << 14;
/// Rows per parallel part in the record mode, and in [`estimate_columns`].
pub const PART_ROWS: usize = 1 << 11;
/// Bytes read per batch in the plain mode.
pub const PLAIN_BLOCK: usize = 1 << 21;
/// Bytes per parallel part in the plain mode.
pub const PLAIN_PART: usize = 1 << 16;
/// The output is written to the disk every this many bytes, on the writer's thread,
/// so that the final sync has little left.
pub const SYNC_BYTES: u64 = 32 << 20;
