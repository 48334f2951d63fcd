//! Reading a RON settings file: one place for the message that names the file, the
//! line and the column.
use anyhow::Result;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Parses the RON file at `path` as `T`; `what` names the settings in messages.
pub fn read_ron<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read the {what}: {e}", path.display()))?;
    let text = gyrowheel_io::text::strip_bom(&text);
    ron::from_str(text).map_err(|e| {
        anyhow::anyhow!(
            "{}:{}:{}: {what}: {}",
            path.display(),
            e.span.start.line,
            e.span.start.col,
            gyrowheel_io::text::explain_syntax(
                text,
                e.span.start.line,
                e.span.start.col,
                &e.code.to_string()
            )
        )
    })
}
