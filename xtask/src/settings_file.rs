//! Reading settings files: one loader for every RON file, the message naming the file,
//! the line and the column, and one rule for the paths a file names: relative to the
//! file's own directory (so a command runs the same from any working directory).
use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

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

/// `p` as named by the settings file `file`: relative paths are relative to the
/// file's directory.
pub fn resolve(file: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        file.parent().unwrap_or(Path::new("")).join(p)
    }
}

/// The default settings file `assets/<name>`: of the current directory when it has
/// one, else of the workspace this binary was built from.
pub fn default_asset(name: &str) -> PathBuf {
    let local = Path::new("assets").join(name);
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .join(name)
}

/// Reads GA/ANN settings from a RON file (the file named in errors).
pub fn read_train(path: &Path) -> Result<gyrowheel_gaann::TrainSettings> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        anyhow::anyhow!("{}: cannot read the training settings: {e}", path.display())
    })?;
    let text = gyrowheel_io::text::strip_bom(&text);
    gyrowheel_gaann::TrainSettings::from_ron(text).with_context(|| path.display().to_string())
}

/// The files a run reads, explicit and implicit (defaults, files named inside
/// settings files): `(what, path)`, compared with its outputs before any work.
pub type Inputs = Vec<(String, PathBuf)>;

/// `inputs` as the `(argument, path)` pairs the output checks take.
pub fn pairs(inputs: &[(String, PathBuf)]) -> Vec<(&str, &Path)> {
    inputs
        .iter()
        .map(|(w, p)| (w.as_str(), p.as_path()))
        .collect()
}

/// The output folder `out` of a command, checked before any work
/// ([`gyrowheel_io::OutputDir::claim`]: absent, empty or the tool's, holding none of
/// `inputs`), then built beside `out` and swapped in whole by `commit` (with a
/// manifest naming the run): an interrupted or failed run leaves the previous folder
/// as it was.
pub fn output_folder(
    out: &Path,
    tool: &str,
    inputs: &[(String, PathBuf)],
) -> Result<gyrowheel_io::OutputDir> {
    Ok(gyrowheel_io::OutputDir::claim(
        ("--out", out),
        tool,
        &pairs(inputs),
    )?)
}

/// Checks, before any work, that the output files are distinct from every input and
/// are the tool's to replace ([`gyrowheel_io::check_distinct`]).
pub fn check_files(inputs: &[(String, PathBuf)], outputs: &[(&str, &Path)]) -> Result<()> {
    Ok(gyrowheel_io::check_distinct(&pairs(inputs), outputs)?)
}
