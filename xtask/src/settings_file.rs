//! Reading settings files: one loader for every RON file, the message naming the file,
//! the line and the column, and one rule for the paths a file names: relative to the
//! file's own directory (so a command runs the same from any working directory).
use anyhow::Result;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// Parses the RON file at `path` as `T`; `what` names the settings in messages. A
/// byte-order mark is accepted; bytes that are not UTF-8 and syntax errors are named at
/// their line and column, in the file's terms (the one RON reader,
/// `gyrowheel_io::text::from_ron_bytes`).
pub fn read_ron<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let bytes = std::fs::read(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read the {what}: {e}", path.display()))?;
    gyrowheel_io::text::from_ron_bytes(&bytes)
        .map_err(|e| anyhow::anyhow!("{}:{}:{}: {what}: {e}", path.display(), e.line, e.column))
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

/// Reads GA/ANN settings from a RON file (the file named in errors, with the line and
/// column of a syntax error, as every settings file: [`read_ron`]).
pub fn read_train(path: &Path) -> Result<gyrowheel_gaann::TrainSettings> {
    read_ron(path, "training settings")
}

/// The file a settings file names in its field `field` (`p` as written, resolved by
/// [`resolve`]), checked to be readable: otherwise the message names the settings
/// file, the field, and whether the file wrote it or it is the default, so that a
/// missing file is never blamed on another one.
pub fn named_file(settings: &Path, field: &str, p: &Path) -> Result<PathBuf> {
    let r = resolve(settings, p);
    match std::fs::File::open(&r).and_then(|f| f.metadata()) {
        Ok(m) if !m.is_dir() => Ok(r),
        res => {
            let why = match res {
                Err(e) => e.to_string(),
                Ok(_) => "it is a folder".to_string(),
            };
            let written = std::fs::read(settings)
                .ok()
                .is_some_and(|t| writes_field(&String::from_utf8_lossy(&t), field));
            let how = if written {
                String::new()
            } else {
                format!(" (not set in the file: the default `{}`)", p.display())
            };
            anyhow::bail!(
                "{}: `{field}`{how}: cannot read {}: {why}",
                settings.display(),
                r.display()
            )
        }
    }
}

/// Whether RON text sets the field `field` (a `field:` outside comments and strings).
fn writes_field(text: &str, field: &str) -> bool {
    let b = text.as_bytes();
    let mut i = 0;
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
            }
            c if ident(c) => {
                let start = i;
                while i < b.len() && ident(b[i]) {
                    i += 1;
                }
                let mut j = i;
                while j < b.len() && b[j].is_ascii_whitespace() {
                    j += 1;
                }
                if &b[start..i] == field.as_bytes() && b.get(j) == Some(&b':') {
                    return true;
                }
            }
            _ => i += 1,
        }
    }
    false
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

pub use gyrowheel_io::settings::{FileFields, SettingsFile};

/// The file fields of a study that reads one unit (`unit`, default
/// `units/design.ron`).
#[derive(Debug, Clone)]
pub struct UnitFile {
    /// The unit file, as written.
    pub unit: PathBuf,
}

/// The file fields of a study that reads one unit and GA/ANN training settings
/// (`unit`, default `units/design.ron`; `train`, default `train.ron`).
#[derive(Debug, Clone)]
pub struct UnitTrainFiles {
    /// The unit file, as written.
    pub unit: PathBuf,
    /// The GA/ANN settings file, as written.
    pub train: PathBuf,
}

/// The file fields of a study that reads several units and training settings
/// (`units`, default `["units/design.ron", "units/unit-a.ron"]`; `train`, default
/// `train.ron`).
#[derive(Debug, Clone)]
pub struct UnitsTrainFiles {
    /// The unit files, as written.
    pub units: Vec<PathBuf>,
    /// The GA/ANN settings file, as written.
    pub train: PathBuf,
}

/// The default unit file of a settings file.
pub const DEFAULT_UNIT: &str = "units/design.ron";
/// The default GA/ANN settings file of a settings file.
pub const DEFAULT_TRAIN: &str = "train.ron";

impl Default for UnitFile {
    fn default() -> Self {
        UnitFile {
            unit: DEFAULT_UNIT.into(),
        }
    }
}

impl Default for UnitTrainFiles {
    fn default() -> Self {
        UnitTrainFiles {
            unit: DEFAULT_UNIT.into(),
            train: DEFAULT_TRAIN.into(),
        }
    }
}

impl Default for UnitsTrainFiles {
    fn default() -> Self {
        UnitsTrainFiles {
            units: vec![DEFAULT_UNIT.into(), "units/unit-a.ron".into()],
            train: DEFAULT_TRAIN.into(),
        }
    }
}

/// The file field of a study that reads training settings only (`train`, default
/// `train.ron`).
#[derive(Debug, Clone)]
pub struct TrainFile {
    /// The GA/ANN settings file, as written.
    pub train: PathBuf,
}

impl Default for TrainFile {
    fn default() -> Self {
        TrainFile {
            train: DEFAULT_TRAIN.into(),
        }
    }
}

pub(crate) use gyrowheel_io::file_fields;

file_fields!(UnitFile, unit);
file_fields!(UnitTrainFiles, unit, train);
file_fields!(UnitsTrainFiles, units, train);
file_fields!(TrainFile, train);
