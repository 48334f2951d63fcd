//! Reading a RON settings file: one place for the message that names the file, the
//! line and the column.
use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

/// Parses the RON file at `path` as `T`; `what` names the settings in messages.
pub fn read_ron<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the {what}", path.display()))?;
    ron::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}:{}:{}: {what}: {}",
            path.display(),
            e.span.start.line,
            e.span.start.col,
            e.code
        )
    })
}
