//! Renders GyroWheel studies from their outcome in memory: the markdown report
//! (`report.md`, the paper's numbers beside ours), the figures (plotters, the bundled
//! font) and every artifact with its provenance sidecar, each file written once.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use gyrowheel_report::Artifacts;
//! use gyrowheel_io::Provenance;
//! let prov = Provenance {
//!     tool: "my tool".into(),
//!     version: "0.1.0".into(),
//!     seed: Some(1),
//!     inputs: vec![],
//!     config: serde_json::json!({}),
//! };
//! let mut out = Artifacts::new("results", prov);
//! out.text("notes.md", "# notes\n")?;
//! # Ok(()) }
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod allan;
pub mod coupled;
pub mod coupled_loop;
pub mod datasheet;
pub mod eval;
pub mod gyro;
pub mod lab_coupled;
pub mod montecarlo;
pub mod noise;
pub mod pipeline;
pub mod plot;
pub mod range;

use gyrowheel_io::Provenance;
use std::fmt;
use std::path::{Path, PathBuf};

/// Errors of rendering and writing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A file could not be read or written (the path is in the error).
    #[error(transparent)]
    Io(#[from] gyrowheel_io::IoError),
    /// A study refused its settings or failed while running.
    #[error(transparent)]
    Study(#[from] gyrowheel_studies::StudyError),
    /// The rate estimator's model was invalid (a network of the wrong shape, a bad field).
    #[error(transparent)]
    Model(#[from] gyrowheel_estimator::ModelError),
    /// The GA-ANN trainer failed.
    #[error(transparent)]
    Gaann(#[from] gyrowheel_gaann::GaannError),
    /// The rate-table campaign or a calibration failed.
    #[error(transparent)]
    Ratetable(#[from] gyrowheel_ratetable::RatetableError),
    /// JSON rendering failed (a value serde cannot write).
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A figure could not be drawn, or a markdown line written.
    #[error("{0}")]
    Render(String),
    /// Another error, with what was being done when it happened (a file, a figure).
    #[error("{context}: {source}")]
    Context {
        /// What was being done, for people ("writing fig-3.png").
        context: String,
        /// The error underneath.
        #[source]
        source: Box<ReportError>,
    },
}

impl From<fmt::Error> for ReportError {
    fn from(e: fmt::Error) -> Self {
        ReportError::Render(e.to_string())
    }
}

impl ReportError {
    /// The error with what was being done on top.
    pub fn context(self, c: impl fmt::Display) -> Self {
        ReportError::Context {
            context: c.to_string(),
            source: Box::new(self),
        }
    }
}

/// `Result` of the report crate.
pub type Result<T, E = ReportError> = std::result::Result<T, E>;

/// Adds what was being done to an error.
pub trait Context<T> {
    /// Wraps the error, if any, with the context `f` makes (called only on an error).
    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<ReportError>> Context<T> for std::result::Result<T, E> {
    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| e.into().context(f()))
    }
}

impl<T> Context<T> for std::result::Result<T, std::io::Error> {
    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| ReportError::Render(format!("{}: {e}", f())))
    }
}

/// A [`ReportError::Render`] from a format string.
macro_rules! anyhow {
    ($($t:tt)*) => { $crate::ReportError::Render(format!($($t)*)) };
}
pub(crate) use anyhow;

/// Files written into one folder, each with its provenance sidecar
/// (`<file>.meta.json`), each written once; the names written are kept in order.
pub struct Artifacts {
    dir: PathBuf,
    prov: Provenance,
    written: Vec<String>,
}

impl Artifacts {
    /// Artifacts under `dir` (created on the first write) made by `prov`.
    pub fn new(dir: impl Into<PathBuf>, prov: Provenance) -> Artifacts {
        Artifacts {
            dir: dir.into(),
            prov,
            written: Vec::new(),
        }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The provenance the next files get.
    pub fn provenance_mut(&mut self) -> &mut Provenance {
        &mut self.prov
    }

    /// The files written so far, relative to the folder.
    pub fn written(&self) -> &[String] {
        &self.written
    }

    fn path(&self, rel: &str) -> Result<PathBuf> {
        let p = self.dir.join(rel);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| anyhow!("{}: cannot create the folder: {e}", parent.display()))?;
        }
        Ok(p)
    }

    fn done(&mut self, rel: &str, p: &Path) -> Result<()> {
        // the sidecar carries the figure's length and content hash
        gyrowheel_io::seal(p, &self.prov)?;
        self.written.push(rel.to_string());
        Ok(())
    }

    /// Writes `bytes` to `rel` and its sidecar as one set (both or neither).
    pub fn bytes(&mut self, rel: &str, bytes: &[u8]) -> Result<()> {
        let p = self.path(rel)?;
        gyrowheel_io::write_set(&p, bytes, &self.prov)?;
        self.written.push(rel.to_string());
        Ok(())
    }

    /// Writes text.
    pub fn text(&mut self, rel: &str, text: &str) -> Result<()> {
        self.bytes(rel, text.as_bytes())
    }

    /// Writes a value as pretty JSON.
    pub fn json<T: serde::Serialize>(&mut self, rel: &str, v: &T) -> Result<()> {
        let t = serde_json::to_string_pretty(v)?;
        self.bytes(rel, t.as_bytes())
    }

    /// Writes a table (CSV, round-trip f64; every value checked finite) and its
    /// sidecar as one set.
    pub fn table(&mut self, rel: &str, t: &gyrowheel_io::TableWriter) -> Result<()> {
        let p = self.path(rel)?;
        t.write_set(&p, &self.prov)?;
        self.written.push(rel.to_string());
        Ok(())
    }

    /// Draws a figure with `draw(path)` (to a temporary file, then renamed), then
    /// writes its sidecar; if the sidecar cannot be written the figure is removed.
    pub fn figure(&mut self, rel: &str, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
        let p = self.path(rel)?;
        draw(&p)?;
        if let Err(e) = self.done(rel, &p) {
            let _ = std::fs::remove_file(&p);
            return Err(e);
        }
        Ok(())
    }
}

/// The campaign's files: `rate_table_raw.csv` and `campaign.csv`.
pub fn write_campaign(out: &mut Artifacts, r: &gyrowheel_ratetable::CampaignResult) -> Result<()> {
    let raw = gyrowheel_ratetable::raw_table(&r.raw);
    let camp = gyrowheel_ratetable::campaign_table(&r.fits);
    out.table("rate_table_raw.csv", &raw)?;
    out.table("campaign.csv", &camp)
}

/// A model file (RON) of the paper's networks.
pub fn write_model(
    out: &mut Artifacts,
    rel: &str,
    model: &gyrowheel_estimator::model::PaperModel,
) -> Result<()> {
    let text = gyrowheel_gaann::model_to_ron(model)?;
    out.text(rel, &text)
}

/// The provenance of a pipeline output: tool, version, seed, inputs, configuration.
pub fn provenance(
    tool: &str,
    seed: Option<u64>,
    inputs: Vec<String>,
    config: serde_json::Value,
) -> Provenance {
    Provenance {
        tool: tool.into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed,
        inputs,
        config,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_artifact_gets_its_sidecar_and_is_listed_once() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = Artifacts::new(
            dir.path().join("out"),
            provenance(
                "test",
                Some(3),
                vec!["in.csv".into()],
                serde_json::json!({"k": 1}),
            ),
        );
        a.text("a/b.md", "x").unwrap();
        a.json("c.json", &vec![1.5f64]).unwrap();
        assert_eq!(a.written(), ["a/b.md", "c.json"]);
        for f in ["a/b.md", "a/b.md.meta.json", "c.json", "c.json.meta.json"] {
            assert!(dir.path().join("out").join(f).exists(), "{f}");
        }
        let meta: serde_json::Value = serde_json::from_slice(
            &std::fs::read(dir.path().join("out/c.json.meta.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(meta["seed"], 3);
        // A figure that fails to draw leaves neither the figure nor its sidecar.
        let e = a.figure("f.png", |_| Err(anyhow!("no")));
        assert!(e.is_err());
        assert!(!dir.path().join("out/f.png.meta.json").exists());
    }
}
