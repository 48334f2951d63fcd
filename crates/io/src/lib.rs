//! Plain, strict file handling shared by the GyroWheel crates and `cargo xtask`.
//!
//! * [`Table`]: a CSV file with a header row. Columns are found by name (order is
//!   free, extra columns are carried through, rows keep their order). Every error
//!   names the file, the line and the column.
//! * [`TableWriter`]: writes a table with full round-trip precision (`{:?}` of an
//!   `f64` is the shortest string that reads back as the same `f64`), atomically:
//!   to a temporary file in the same directory, then renamed into place, so a
//!   failure never leaves a half-written output.
//! * [`Provenance`]: the version, seed and configuration that produced a file,
//!   written beside it as `<file>.meta.json` (CSV stays plain for other tools).
#![forbid(unsafe_code)]

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Errors of reading and writing project files. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: the file is empty (a header row is required)")]
    Empty { path: PathBuf },
    #[error("{path}: line {line}: malformed CSV: {message}")]
    Csv {
        path: PathBuf,
        line: u64,
        message: String,
    },
    #[error("{path}: line {line}: missing column `{column}` (header has: {header})")]
    MissingColumn {
        path: PathBuf,
        line: u64,
        column: String,
        header: String,
    },
    #[error("{path}: line {line}: column `{column}` appears more than once in the header")]
    DuplicateColumn {
        path: PathBuf,
        line: u64,
        column: String,
    },
    #[error("{path}: line {line}, column {col_index} `{column}`: {reason}: `{value}`")]
    BadValue {
        path: PathBuf,
        line: u64,
        col_index: usize,
        column: String,
        value: String,
        reason: String,
    },
    #[error("{path}: no data rows")]
    NoRows { path: PathBuf },
}

impl IoError {
    /// A value error at a given cell, for checks done by the caller (e.g. a range).
    pub fn bad_value(table: &Table, row: usize, column: &str, reason: impl Into<String>) -> Self {
        let col_index = table.index_of(column).unwrap_or(0);
        IoError::BadValue {
            path: table.path.clone(),
            line: table.lines[row],
            col_index: col_index + 1,
            column: column.to_string(),
            value: table.rows[row].get(col_index).cloned().unwrap_or_default(),
            reason: reason.into(),
        }
    }
}

/// A CSV table read whole, with its header and the file line of every row.
#[derive(Debug, Clone)]
pub struct Table {
    /// The file it came from (or a name given to an in-memory source).
    pub path: PathBuf,
    /// Column names in file order.
    pub headers: Vec<String>,
    rows: Vec<Vec<String>>,
    lines: Vec<u64>,
    header_line: u64,
}

impl Table {
    /// Reads a CSV file. Lines starting with `#` are comments.
    pub fn read(path: impl AsRef<Path>) -> Result<Table, IoError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| IoError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Table::parse(path, &bytes)
    }

    /// Parses CSV bytes; `name` is used in error messages as the file name.
    pub fn parse(name: impl AsRef<Path>, bytes: &[u8]) -> Result<Table, IoError> {
        let path = name.as_ref().to_path_buf();
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(bytes);
        let csv_err = |path: &PathBuf, e: csv::Error| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            IoError::Csv {
                path: path.clone(),
                line,
                message: e.to_string(),
            }
        };
        let header_rec = rdr.headers().map_err(|e| csv_err(&path, e))?.clone();
        let header_line = header_rec.position().map(|p| p.line()).unwrap_or(1).max(1);
        if header_rec.is_empty() || header_rec.iter().all(|h| h.is_empty()) {
            return Err(IoError::Empty { path });
        }
        let headers: Vec<String> = header_rec.iter().map(|s| s.to_string()).collect();
        for (i, h) in headers.iter().enumerate() {
            if headers[..i].contains(h) {
                return Err(IoError::DuplicateColumn {
                    path,
                    line: header_line,
                    column: h.clone(),
                });
            }
        }
        let mut rows = Vec::new();
        let mut lines = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| csv_err(&path, e))?;
            let line = rec.position().map(|p| p.line()).unwrap_or(0);
            if rec.iter().all(|f| f.is_empty()) {
                continue;
            }
            if rec.len() != headers.len() {
                return Err(IoError::Csv {
                    path,
                    line,
                    message: format!(
                        "row has {} fields but the header has {}",
                        rec.len(),
                        headers.len()
                    ),
                });
            }
            rows.push(rec.iter().map(|s| s.to_string()).collect());
            lines.push(line);
        }
        Ok(Table {
            path,
            headers,
            rows,
            lines,
            header_line,
        })
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True when the table has no data rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Errors with [`IoError::NoRows`] when the table has no data rows.
    pub fn require_rows(&self) -> Result<(), IoError> {
        if self.rows.is_empty() {
            Err(IoError::NoRows {
                path: self.path.clone(),
            })
        } else {
            Ok(())
        }
    }

    /// The file line (1-based) of data row `row`.
    pub fn line(&self, row: usize) -> u64 {
        self.lines[row]
    }

    /// Index of a column, if present.
    pub fn index_of(&self, column: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == column)
    }

    /// Index of a required column.
    pub fn require(&self, column: &str) -> Result<usize, IoError> {
        self.index_of(column).ok_or_else(|| IoError::MissingColumn {
            path: self.path.clone(),
            line: self.header_line,
            column: column.to_string(),
            header: self.headers.join(","),
        })
    }

    /// The raw text of a cell.
    pub fn cell(&self, row: usize, col: usize) -> &str {
        &self.rows[row][col]
    }

    /// All cells of a row, in header order.
    pub fn row(&self, row: usize) -> &[String] {
        &self.rows[row]
    }

    /// A finite `f64` at a cell; NaN, infinities and non-numbers are errors.
    pub fn f64_at(&self, row: usize, col: usize) -> Result<f64, IoError> {
        let text = &self.rows[row][col];
        let bad = |reason: &str| IoError::BadValue {
            path: self.path.clone(),
            line: self.lines[row],
            col_index: col + 1,
            column: self.headers[col].clone(),
            value: text.clone(),
            reason: reason.to_string(),
        };
        let v: f64 = text.parse().map_err(|_| bad("not a number"))?;
        if !v.is_finite() {
            return Err(bad("not a finite number"));
        }
        Ok(v)
    }

    /// A whole required column of finite `f64`.
    pub fn f64_column(&self, column: &str) -> Result<Vec<f64>, IoError> {
        let c = self.require(column)?;
        (0..self.len()).map(|r| self.f64_at(r, c)).collect()
    }

    /// A whole required column as text.
    pub fn str_column(&self, column: &str) -> Result<Vec<&str>, IoError> {
        let c = self.require(column)?;
        Ok((0..self.len()).map(|r| self.rows[r][c].as_str()).collect())
    }

    /// Columns not in `known`, in file order: carried through to outputs.
    pub fn extra_columns(&self, known: &[&str]) -> Vec<usize> {
        (0..self.headers.len())
            .filter(|&i| !known.contains(&self.headers[i].as_str()))
            .collect()
    }
}

/// Formats an `f64` with full round-trip precision.
pub fn fmt_f64(v: f64) -> String {
    format!("{v:?}")
}

/// A table built in memory and written atomically.
#[derive(Debug, Clone, Default)]
pub struct TableWriter {
    headers: Vec<String>,
    body: String,
    n_rows: usize,
}

/// One cell of an output row.
#[derive(Debug, Clone)]
pub enum Cell<'a> {
    F(f64),
    S(&'a str),
    B(bool),
    U(u64),
}

impl TableWriter {
    /// A writer with the given header.
    pub fn new<S: AsRef<str>>(headers: &[S]) -> Self {
        TableWriter {
            headers: headers.iter().map(|s| s.as_ref().to_string()).collect(),
            body: String::new(),
            n_rows: 0,
        }
    }

    /// Appends a row; it must have one cell per header column.
    pub fn push(&mut self, cells: &[Cell<'_>]) {
        assert_eq!(
            cells.len(),
            self.headers.len(),
            "row length must match header"
        );
        for (i, c) in cells.iter().enumerate() {
            if i > 0 {
                self.body.push(',');
            }
            match c {
                Cell::F(v) => {
                    let _ = write!(self.body, "{v:?}");
                }
                Cell::S(s) => self.body.push_str(&quote(s)),
                Cell::B(b) => self.body.push_str(if *b { "true" } else { "false" }),
                Cell::U(u) => {
                    let _ = write!(self.body, "{u}");
                }
            }
        }
        self.body.push('\n');
        self.n_rows += 1;
    }

    /// Number of rows pushed.
    pub fn len(&self) -> usize {
        self.n_rows
    }

    /// True when no row was pushed.
    pub fn is_empty(&self) -> bool {
        self.n_rows == 0
    }

    /// The whole file as text.
    pub fn to_text(&self) -> String {
        let mut s = self
            .headers
            .iter()
            .map(|h| quote(h))
            .collect::<Vec<_>>()
            .join(",");
        s.push('\n');
        s.push_str(&self.body);
        s
    }

    /// Writes the table to `path` atomically.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), IoError> {
        write_atomic(path, self.to_text().as_bytes())
    }
}

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes bytes to `path` through a temporary file in the same directory and a
/// rename, so that `path` is either the old file, absent, or the complete new one.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), IoError> {
    let path = path.as_ref();
    let err = |source| IoError::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let fname = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{fname}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    Ok(())
}

/// What produced an output file: written beside it as `<file>.meta.json`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct Provenance {
    /// The producing tool, e.g. `gyrowheel xtask campaign`.
    pub tool: String,
    /// The workspace version.
    pub version: String,
    /// The seed, where randomness was involved.
    pub seed: Option<u64>,
    /// The inputs read (paths as given).
    pub inputs: Vec<String>,
    /// The configuration, as structured data.
    pub config: serde_json::Value,
}

impl Provenance {
    /// The sidecar path of an output file.
    pub fn sidecar_path(output: &Path) -> PathBuf {
        let mut s = output.as_os_str().to_os_string();
        s.push(".meta.json");
        PathBuf::from(s)
    }

    /// Writes the sidecar of `output` atomically.
    pub fn write_for(&self, output: impl AsRef<Path>) -> Result<(), IoError> {
        let p = Self::sidecar_path(output.as_ref());
        let text = serde_json::to_string_pretty(self).expect("provenance serializes");
        write_atomic(p, text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_by_name_in_any_order_and_extra_columns_kept() {
        let t = Table::parse("t.csv", b"b,a,note\n2,1.5,x\n4,3,y\n").unwrap();
        assert_eq!(t.f64_column("a").unwrap(), vec![1.5, 3.0]);
        assert_eq!(t.f64_column("b").unwrap(), vec![2.0, 4.0]);
        assert_eq!(t.extra_columns(&["a", "b"]), vec![2]);
    }

    #[test]
    fn missing_column_names_file_and_column() {
        let t = Table::parse("t.csv", b"a\n1\n").unwrap();
        let e = t.f64_column("phi_x").unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("phi_x"), "{e}");
    }

    #[test]
    fn nan_names_line_and_column() {
        let t = Table::parse("t.csv", b"a,b\n1,2\n3,NaN\n").unwrap();
        let e = t.f64_column("b").unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("`b`") && e.contains("finite"),
            "{e}"
        );
        let t = Table::parse("t.csv", b"a,b\n1,2\n3,inf\n").unwrap();
        assert!(t.f64_column("b").is_err());
        let t = Table::parse("t.csv", b"a,b\n1,abc\n").unwrap();
        assert!(t
            .f64_column("b")
            .unwrap_err()
            .to_string()
            .contains("line 2"));
    }

    #[test]
    fn duplicate_and_empty_refused() {
        assert!(matches!(
            Table::parse("t.csv", b"a,a\n1,2\n"),
            Err(IoError::DuplicateColumn { .. })
        ));
        assert!(Table::parse("t.csv", b"").is_err());
        let t = Table::parse("t.csv", b"a,b\n").unwrap();
        assert!(t.require_rows().is_err());
    }

    #[test]
    fn ragged_row_refused_with_line() {
        let e = Table::parse("t.csv", b"a,b\n1,2\n3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3"), "{e}");
    }

    #[test]
    fn f64_round_trips_through_writer() {
        let vals = [
            0.1,
            1e-300,
            -2.2250738585072014e-308,
            1.0 / 3.0,
            157.08,
            6.02e23,
        ];
        let mut w = TableWriter::new(&["v", "s"]);
        for v in vals {
            w.push(&[Cell::F(v), Cell::S("a,b")]);
        }
        let t = Table::parse("w.csv", w.to_text().as_bytes()).unwrap();
        let back = t.f64_column("v").unwrap();
        for (a, b) in vals.iter().zip(&back) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(t.str_column("s").unwrap()[0], "a,b");
    }

    #[test]
    fn atomic_write_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("o.csv");
        write_atomic(&p, b"x\n").unwrap();
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1);
        assert!(write_atomic(dir.path().join("no/such/dir/o.csv"), b"x").is_err());
    }
}
