//! Plain, strict file handling shared by the GyroWheel crates and `cargo xtask`.
//!
//! * [`Table`]: a CSV file with a header row. Columns are found by name (order is
//!   free, extra columns are carried through, rows keep their order). Every error
//!   names the file, the line and the column.
//! * [`TableReader`] / [`StreamWriter`] ([`stream`]): the same, row by row in
//!   constant memory.
//! * [`TableWriter`]: writes a table with full round-trip precision (`{:?}` of an
//!   `f64` is the shortest string that reads back as the same `f64`), atomically:
//!   to a temporary file in the same directory, then renamed into place, so a
//!   failure never leaves a half-written output. A non-finite number is refused.
//! * [`Provenance`]: the version, seed and configuration that produced a file,
//!   written beside it as `<file>.meta.json` (CSV stays plain for other tools);
//!   [`write_set`] and [`TableWriter::write_set`] write the pair both or neither
//!   ([`outputs`]), [`OutputDir`] a whole folder at once with a manifest.
//! * [`check_distinct`] ([`collide`]): no output is one of the inputs.
//! * [`temp`]: every temporary is removed on SIGINT/SIGTERM.
//! * [`observe`]: the one [`Observer`] every library reports its progress to.
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod collide;
mod identity;
pub mod observe;
pub mod outputs;
pub mod plain;
pub mod settings;
pub mod stream;
pub mod temp;
pub mod text;

pub use collide::check_distinct;
pub use observe::{Observer, Silent};
pub use outputs::{
    check_output_dir, check_output_file, seal, verify_dir, verify_set, write_set, ContentHash,
    Manifest, OutputDir, SetState,
};
pub use stream::{RawRow, StreamWriter, TableHeader, TableReader};
pub use temp::install_interrupt_cleanup;

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Errors of reading and writing project files. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// A file that cannot be read (absent, a folder, no permission).
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file that cannot be written (or its temporary renamed into place).
    #[error("{path}: cannot write: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A table file without even a header row.
    #[error("{path}: the file is empty (a header row is required)")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// A CSV syntax error the parser places on a line.
    #[error("{path}: line {line}: malformed CSV: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: u64,
        /// What is wrong, as the parser or the check says it.
        message: String,
    },
    /// A CSV syntax error the parser cannot place on a line.
    #[error("{path}: malformed CSV: {message}")]
    CsvNoLine {
        /// The file.
        path: PathBuf,
        /// What is wrong, as the parser or the check says it.
        message: String,
    },
    /// A column the reader needs is not in the header.
    #[error("{path}: line {line}: missing column `{column}` (header has: {header})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: u64,
        /// The column's name.
        column: String,
        /// The header's columns, comma-separated.
        header: String,
    },
    /// A column name given twice in the header.
    #[error("{path}: line {line}: column `{column}` appears more than once in the header")]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: u64,
        /// The column's name.
        column: String,
    },
    /// A cell that is not a value of its column (not a number, not finite, …).
    #[error("{path}: line {line}, column {col_index} `{column}`: {reason}: `{value}`")]
    BadValue {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: u64,
        /// The 1-based position of the column in the row.
        col_index: usize,
        /// The column's name.
        column: String,
        /// The value as found ([`cell_shown`]: a long one shortened).
        value: String,
        /// Why it is refused.
        reason: String,
    },
    /// A table with a header but no data rows where rows are needed.
    #[error("{path}: no data rows")]
    NoRows {
        /// The file.
        path: PathBuf,
    },
    /// A computed output that is not finite: the row's inputs are out of range; nothing is written.
    #[error("{path}: line {line}, column `{column}`: the computed value is {value}: the inputs of this row are out of range (the computation overflows); nothing written")]
    OutputOverflow {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: u64,
        /// The column's name.
        column: String,
        /// The value as found.
        value: f64,
    },
    /// A row with more or fewer cells than the header has columns.
    #[error("{path}: line {line}: {found} cells for {expected} columns")]
    RowLength {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: u64,
        /// Cells found in the row.
        found: usize,
        /// Columns of the header.
        expected: usize,
    },
    /// An output that is one of the inputs (the same file by another name included).
    #[error("{output_arg} {output} is the same file as {input_arg} {input}: the command would overwrite its own input; choose another output")]
    Collision {
        /// The argument naming the input (e.g. `--input`).
        input_arg: String,
        /// The input file.
        input: PathBuf,
        /// The argument naming the output (e.g. `--output`).
        output_arg: String,
        /// The output file.
        output: PathBuf,
    },
    /// A file that does not match what it must (a sidecar, a manifest, a header).
    #[error("{path}: {message}")]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// What is wrong, as the parser or the check says it.
        message: String,
    },
    /// An output the command refuses before any work: a folder or file it did not
    /// write, or a folder holding one of its inputs ([`outputs`]).
    #[error("{arg} {path}: {reason}")]
    OutputRefused {
        /// The argument naming the output (e.g. `--out`).
        arg: String,
        /// The file.
        path: PathBuf,
        /// Why it is refused.
        reason: String,
    },
    /// The SIGINT/SIGTERM handler that removes temporaries cannot be installed.
    #[error("cannot install the interrupt handler: {message}")]
    Signal {
        /// What is wrong, as the parser or the check says it.
        message: String,
    },
    /// A cell whose bytes are not UTF-8 text (`named` is `` `name` `` or empty).
    #[error("{path}: line {line}, column {col_index}{named}: not UTF-8 text (byte 0x{byte:02x} after {chars} character(s) of the cell); save the file as UTF-8")]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file.
        line: u64,
        /// The 1-based position of the column in the row.
        col_index: usize,
        /// `` `name` `` of the column, or empty when the header is not known.
        named: String,
        /// Characters of the cell before the bad byte.
        chars: usize,
        /// The first byte that is not UTF-8.
        byte: u8,
    },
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
            value: cell_shown(
                table.rows[row]
                    .get(col_index)
                    .map(String::as_str)
                    .unwrap_or_default(),
            ),
            reason: reason.into(),
        }
    }
}

/// A cell's text as an error message quotes it: whole up to 24 characters, else its
/// first 20 and how long it is (a fuzzed or corrupted cell can be a line long).
pub fn cell_shown(text: &str) -> String {
    let n = text.chars().count();
    if n <= 24 {
        text.to_string()
    } else {
        let head: String = text.chars().take(20).collect();
        format!("{head}… ({n} characters)")
    }
}

/// The largest magnitude accepted in an input cell: beyond it, squares and products
/// of the physics overflow long before a result could mean anything.
pub const INPUT_MAX: f64 = 1e150;

/// Parses a finite `f64`, telling apart what is wrong: not a number, NaN or an
/// infinity written as such, a number too large for an `f64` (`1e999`), or one beyond
/// [`INPUT_MAX`].
pub fn parse_finite(text: &str) -> Result<f64, String> {
    let v: f64 = text.parse().map_err(|_| "not a number".to_string())?;
    if v.is_nan() {
        return Err("not a finite number (NaN)".into());
    }
    if v.is_infinite() {
        let t = text.to_ascii_lowercase();
        return Err(if t.contains("inf") {
            "not a finite number".into()
        } else {
            "out of range: too large for a 64-bit float".into()
        });
    }
    if v.abs() > INPUT_MAX {
        return Err(format!(
            "out of range: magnitude too large (above {INPUT_MAX:e}) for any physical quantity here"
        ));
    }
    Ok(v)
}

pub(crate) fn reader_builder() -> csv::ReaderBuilder {
    let mut b = csv::ReaderBuilder::new();
    b.has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true);
    b
}

pub(crate) fn csv_error(path: &Path, e: csv::Error) -> IoError {
    let line = e.position().map(|p| p.line()).filter(|&l| l > 0);
    let message = match e.kind() {
        // the OS error alone: the path is already in the message
        csv::ErrorKind::Io(io) => io.to_string(),
        _ => e.to_string(),
    };
    match line {
        Some(line) => IoError::Csv {
            path: path.to_path_buf(),
            line,
            message,
        },
        None => {
            if let csv::ErrorKind::Io(_) = e.kind() {
                return IoError::Read {
                    path: path.to_path_buf(),
                    source: match e.into_kind() {
                        csv::ErrorKind::Io(io) => io,
                        _ => unreachable!("matched above"),
                    },
                };
            }
            IoError::CsvNoLine {
                path: path.to_path_buf(),
                message,
            }
        }
    }
}

/// Where the newlines of the bytes read so far are (those not yet passed), and the
/// first byte of each line, to give every row its file line: the csv crate's own
/// count skips blank and comment lines.
#[derive(Debug, Default)]
pub(crate) struct Lines {
    /// (offset of a newline, the byte after it, known)
    pending: std::collections::VecDeque<(u64, u8, bool)>,
    offset: u64,
    /// lines passed
    line: u64,
    /// first byte of the current line
    first: Option<u8>,
    /// the next read starts a line after a seek ([`crate::TableReader::resume_at`])
    resumed: bool,
}

/// A reader that notes where its newlines are.
pub(crate) struct Counting<R> {
    pub(crate) inner: R,
    pub(crate) lines: std::sync::Arc<std::sync::Mutex<Lines>>,
}

impl<R: std::io::Read> std::io::Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        let mut l = self.lines.lock().unwrap_or_else(|p| p.into_inner());
        if n > 0 {
            if l.offset == 0 {
                let bom = buf[..n].starts_with(b"\xef\xbb\xbf");
                l.first = buf[..n].get(if bom { 3 } else { 0 }).copied();
            } else if l.resumed {
                l.first = Some(buf[0]);
            }
            l.resumed = false;
            if let Some(last) = l.pending.back_mut() {
                if !last.2 {
                    *last = (last.0, buf[0], true);
                }
            }
        }
        let base = l.offset;
        for i in memchr_all(&buf[..n]) {
            let next = buf.get(i + 1).copied();
            l.pending
                .push_back((base + i as u64, next.unwrap_or(0), next.is_some()));
        }
        l.offset += n as u64;
        Ok(n)
    }
}

impl<R: std::io::Seek> std::io::Seek for Counting<R> {
    /// Seeks the inner reader; the newlines noted so far are dropped and the count
    /// goes on from the new offset (its line is set by the caller).
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        let at = self.inner.seek(pos)?;
        let mut l = self.lines.lock().unwrap_or_else(|p| p.into_inner());
        l.pending.clear();
        l.offset = at;
        l.resumed = true;
        Ok(at)
    }
}

fn memchr_all(b: &[u8]) -> impl Iterator<Item = usize> + '_ {
    memchr::memchr_iter(b'\n', b)
}

/// The file line (1-based) of a record whose scan started at `byte`: blank and comment
/// lines before it are passed.
pub(crate) fn line_of(lines: &std::sync::Mutex<Lines>, byte: u64) -> u64 {
    let mut l = lines.lock().unwrap_or_else(|p| p.into_inner());
    while let Some(&(o, next, _)) = l.pending.front() {
        if o >= byte {
            break;
        }
        l.pending.pop_front();
        l.line += 1;
        l.first = Some(next);
    }
    // pass blank and comment lines
    while matches!(l.first, Some(b'\n' | b'\r' | b'#')) {
        match l.pending.pop_front() {
            Some((_, next, _)) => {
                l.line += 1;
                l.first = Some(next);
            }
            None => break,
        }
    }
    l.line + 1
}

/// The fields of a record as text, or the first field that is not UTF-8 as an error
/// at its line and column (named from `headers` when known), with the characters
/// before the bad byte.
pub(crate) fn utf8_record(
    path: &Path,
    headers: &[String],
    rec: &csv::ByteRecord,
    line: u64,
) -> Result<csv::StringRecord, IoError> {
    utf8_fields(path, headers, rec, line)?;
    // the fields as trimmed by the reader (ASCII whitespace, as the streamed and plain
    // paths trim them: the three read the same cells)
    csv::StringRecord::from_byte_record(rec.clone()).map_err(|e| IoError::Csv {
        path: path.to_path_buf(),
        line,
        message: e.to_string(),
    })
}

/// Checks that every field of a record is UTF-8 text (each on its own: a character
/// split between two fields is refused too); see [`utf8_record`].
pub(crate) fn utf8_fields(
    path: &Path,
    headers: &[String],
    rec: &csv::ByteRecord,
    line: u64,
) -> Result<(), IoError> {
    for (i, f) in rec.iter().enumerate() {
        if let Err(e) = std::str::from_utf8(f) {
            let good = std::str::from_utf8(&f[..e.valid_up_to()]).unwrap_or("");
            return Err(IoError::NotUtf8 {
                path: path.to_path_buf(),
                line,
                col_index: i + 1,
                named: headers
                    .get(i)
                    .map(|h| format!(" `{h}`"))
                    .unwrap_or_default(),
                chars: good.chars().count(),
                byte: f[e.valid_up_to()],
            });
        }
    }
    Ok(())
}

/// Reads and checks the header: not empty, not other than UTF-8, no column twice (a
/// linear check).
pub(crate) fn read_header<R: std::io::Read>(
    path: &Path,
    rdr: &mut csv::Reader<R>,
    line_of: impl FnOnce(u64) -> u64,
) -> Result<(Vec<String>, u64), IoError> {
    let bytes = rdr.byte_headers().map_err(|e| csv_error(path, e))?.clone();
    let header_line = bytes
        .position()
        .map(|p| line_of(p.byte()))
        .unwrap_or(1)
        .max(1);
    let header_rec = utf8_record(path, &[], &bytes, header_line)?;
    if header_rec.is_empty() || header_rec.iter().all(|h| h.is_empty()) {
        return Err(IoError::Empty {
            path: path.to_path_buf(),
        });
    }
    let headers: Vec<String> = header_rec.iter().map(|s| s.to_string()).collect();
    let mut seen = std::collections::HashSet::with_capacity(headers.len());
    for h in &headers {
        if !seen.insert(h.as_str()) {
            return Err(IoError::DuplicateColumn {
                path: path.to_path_buf(),
                line: header_line,
                column: h.clone(),
            });
        }
    }
    Ok((headers, header_line))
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
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Lines::default()));
        let mut rdr = reader_builder().from_reader(Counting {
            inner: bytes,
            lines: lines.clone(),
        });
        let (headers, header_line) = read_header(&path, &mut rdr, |b| line_of(&lines, b))?;
        let mut rows = Vec::new();
        let mut lines_of_rows = Vec::new();
        for rec in rdr.byte_records() {
            let rec = rec.map_err(|e| csv_error(&path, e))?;
            let line = rec
                .position()
                .map(|p| line_of(&lines, p.byte()))
                .unwrap_or(0);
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
            let rec = utf8_record(&path, &headers, &rec, line)?;
            rows.push(rec.iter().map(|s| s.to_string()).collect());
            lines_of_rows.push(line);
        }
        Ok(Table {
            path,
            headers,
            rows,
            lines: lines_of_rows,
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
        parse_finite(text).map_err(|reason| IoError::BadValue {
            path: self.path.clone(),
            line: self.lines[row],
            col_index: col + 1,
            column: self.headers[col].clone(),
            value: cell_shown(text),
            reason,
        })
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

/// An `f64` for a message: its shortest round-trip digits, as written by people —
/// plain (`150`, `0.01`) between 1e-5 and 1e16, with an exponent beyond (`1e308`, not
/// a 309-digit number; `1e-300`, not 300 zeros).
pub fn fmt_short(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:?}")
    }
}

/// A table built in memory and written atomically.
#[derive(Debug, Clone, Default)]
pub struct TableWriter {
    headers: Vec<String>,
    body: String,
    n_rows: usize,
    /// The first non-finite number pushed: (data row, column).
    non_finite: Option<(usize, usize, f64)>,
}

/// One cell of an output row.
#[derive(Debug, Clone)]
pub enum Cell<'a> {
    /// A number, written with full round-trip precision (`{:?}`); non-finite refused.
    F(f64),
    /// Text, quoted when CSV needs it.
    S(&'a str),
    /// `true` or `false`.
    B(bool),
    /// A whole number.
    U(u64),
}

pub(crate) fn push_cell(s: &mut String, c: &Cell<'_>) {
    match c {
        Cell::F(v) => {
            let _ = write!(s, "{v:?}");
        }
        Cell::S(t) => s.push_str(&quote(t)),
        Cell::B(b) => s.push_str(if *b { "true" } else { "false" }),
        Cell::U(u) => {
            let _ = write!(s, "{u}");
        }
    }
}

impl TableWriter {
    /// A writer with the given header.
    pub fn new<S: AsRef<str>>(headers: &[S]) -> Self {
        TableWriter {
            headers: headers.iter().map(|s| s.as_ref().to_string()).collect(),
            body: String::new(),
            n_rows: 0,
            non_finite: None,
        }
    }

    /// Appends a row; it must have one cell per header column. A non-finite number
    /// is recorded and makes [`TableWriter::write`] refuse the table, naming its row
    /// and column.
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
            if let Cell::F(v) = c {
                if !v.is_finite() && self.non_finite.is_none() {
                    self.non_finite = Some((self.n_rows, i, *v));
                }
            }
            push_cell(&mut self.body, c);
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

    /// Errors with [`IoError::OutputOverflow`] (naming the output line and column)
    /// when a non-finite number was pushed.
    pub fn check_finite(&self, path: &Path) -> Result<(), IoError> {
        match self.non_finite {
            Some((row, col, v)) => Err(IoError::OutputOverflow {
                path: path.to_path_buf(),
                line: row as u64 + 2,
                column: self.headers[col].clone(),
                value: v,
            }),
            None => Ok(()),
        }
    }

    /// Writes the table to `path` atomically (refused if a number is not finite).
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), IoError> {
        self.check_finite(path.as_ref())?;
        write_atomic(path, self.to_text().as_bytes())
    }

    /// Writes the table and its provenance sidecar as one set ([`write_set`]).
    pub fn write_set(
        &self,
        path: impl AsRef<Path>,
        provenance: &Provenance,
    ) -> Result<(), IoError> {
        self.check_finite(path.as_ref())?;
        write_set(path, self.to_text().as_bytes(), provenance)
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
/// The temporary is removed on error and on SIGINT/SIGTERM ([`temp`]).
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), IoError> {
    let path = path.as_ref();
    let (tmp, mut f) = temp::TempFile::beside(path)?;
    (|| {
        f.write_all(bytes)?;
        f.sync_all()
    })()
    .map_err(|source| IoError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    drop(f);
    tmp.persist()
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

    #[test]
    fn duplicate_check_is_linear_on_a_wide_header() {
        // 200 000 columns, the last one repeating the first: found, and quickly
        // (a quadratic check takes tens of seconds here; no timing is asserted)
        let mut head: Vec<String> = (0..200_000).map(|i| format!("c{i}")).collect();
        head.push("c0".into());
        let text = head.join(",") + "\n";
        match Table::parse("w.csv", text.as_bytes()) {
            Err(IoError::DuplicateColumn { column, .. }) => assert_eq!(column, "c0"),
            other => panic!("{other:?}"),
        }
        let text = head[..200_000].join(",") + "\n";
        assert_eq!(
            Table::parse("w.csv", text.as_bytes())
                .unwrap()
                .headers
                .len(),
            200_000
        );
    }

    #[test]
    fn extreme_values_are_out_of_range_not_not_finite() {
        let t = Table::parse("t.csv", b"a\n1e308\n1e999\n-1e200\n1e150\n").unwrap();
        let e = t.f64_at(0, 0).unwrap_err().to_string();
        assert!(
            e.contains("out of range") && !e.contains("not finite"),
            "{e}"
        );
        let e = t.f64_at(1, 0).unwrap_err().to_string();
        assert!(e.contains("too large for a 64-bit float"), "{e}");
        assert!(t.f64_at(2, 0).is_err());
        assert_eq!(t.f64_at(3, 0).unwrap(), 1e150);
        let t = Table::parse("t.csv", b"a\nNaN\n-inf\n").unwrap();
        assert!(t.f64_at(0, 0).unwrap_err().to_string().contains("NaN"));
        assert!(t
            .f64_at(1, 0)
            .unwrap_err()
            .to_string()
            .contains("not a finite number"));
    }

    #[test]
    fn no_line_zero_and_os_errors_name_the_path_once() {
        let e = Table::read("/no/such/file.csv").unwrap_err().to_string();
        assert!(e.starts_with("/no/such/file.csv: cannot read: "), "{e}");
        assert_eq!(e.matches("os error").count(), 1, "{e}");
        let e = Table::parse("t.csv", b"a,b\n1,2\n\xff\xfe,3\n")
            .unwrap_err()
            .to_string();
        assert!(!e.contains("line 0"), "{e}");
    }

    #[test]
    fn bytes_that_are_not_utf8_are_named_by_line_and_column() {
        // a header cell, a data cell (whole and streamed), a character split between
        // two cells (each on its own is not UTF-8)
        let e = Table::parse("t.csv", b"a,b\xff\n1,2\n")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "t.csv: line 1, column 2: not UTF-8 text (byte 0xff after 1 character(s) of the cell); save the file as UTF-8"
        );
        let text = b"# c\na,b\n1,2\n3,\xc3\xa9\xfe\n";
        let e = Table::parse("t.csv", text).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "t.csv: line 4, column 2 `b`: not UTF-8 text (byte 0xfe after 1 character(s)"
            ),
            "{e}"
        );
        let mut r = TableReader::from_reader("t.csv", &text[..]).unwrap();
        let mut row = RawRow::default();
        assert!(r.read_row(&mut row).unwrap());
        assert_eq!(r.read_row(&mut row).unwrap_err().to_string(), e);
        let split = b"a,b\n\xc3,\xa9\n";
        let e = Table::parse("t.csv", split).unwrap_err().to_string();
        assert!(e.contains("line 2, column 1 `a`"), "{e}");
        let mut r = TableReader::from_reader("t.csv", &split[..]).unwrap();
        assert_eq!(r.read_row(&mut row).unwrap_err().to_string(), e);
    }

    #[test]
    fn short_numbers_for_messages() {
        assert_eq!(fmt_short(150.0), "150");
        assert_eq!(fmt_short(-0.003458), "-0.003458");
        assert_eq!(fmt_short(1e308), "1e308");
        assert_eq!(fmt_short(-1e-300), "-1e-300");
        assert_eq!(fmt_short(f64::NAN), "NaN");
        assert_eq!(fmt_short(0.0), "0");
    }

    #[test]
    fn non_finite_output_is_refused_naming_line_and_column() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("o.csv");
        let mut w = TableWriter::new(&["a", "b"]);
        w.push(&[Cell::F(1.0), Cell::F(2.0)]);
        w.push(&[Cell::F(1.0), Cell::F(f64::INFINITY)]);
        let e = w.write(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("`b`") && e.contains("out of range"),
            "{e}"
        );
        assert!(!p.exists());
    }

    #[test]
    fn stream_reader_reads_what_table_reads() {
        let text = b"\xef\xbb\xbf# comment\nb , a,note\n2,1.5,x\n\n4,3,\"y,z\"\n";
        let t = Table::parse("t.csv", text).unwrap();
        let mut r = TableReader::from_reader("t.csv", &text[..]).unwrap();
        assert_eq!(r.header().headers, t.headers);
        let h = r.header().clone();
        let (a, note) = (h.require("a").unwrap(), h.require("note").unwrap());
        let mut row = RawRow::default();
        let mut k = 0;
        while r.read_row(&mut row).unwrap() {
            assert_eq!(row.line(), t.line(k));
            assert_eq!(h.f64_at(&row, a).unwrap(), t.f64_at(k, a).unwrap());
            assert_eq!(h.str_at(&row, note), t.cell(k, note));
            k += 1;
        }
        assert_eq!(k, 2);
        let lines = |s: &[u8]| {
            let t = Table::parse("t.csv", s).unwrap();
            (0..t.len()).map(|k| t.line(k)).collect::<Vec<_>>()
        };
        assert_eq!(lines(b"a\n1\n\n2\n"), [2, 4]);
        assert_eq!(lines(b"#c\na\n1\n2\n"), [3, 4]);
        assert_eq!(lines(b"a\n1\n#c\n\n2\n"), [2, 5]);
        assert_eq!(lines(b"a\n\"x\ny\"\n2\n"), [2, 4]);
        let e = h.require("zz").unwrap_err().to_string();
        assert!(e.contains("t.csv: line 2: missing column `zz`"), "{e}");
        let mut r = TableReader::from_reader("t.csv", &b"a,b\n1,2\n3,x\n4\n"[..]).unwrap();
        let h = r.header().clone();
        let mut chunk = Vec::new();
        assert_eq!(
            r.read_chunk(&mut chunk, 10).unwrap_err().to_string(),
            "t.csv: line 4: malformed CSV: row has 1 fields but the header has 2"
        );
        let e = h.f64_at(&chunk[1], 1).unwrap_err().to_string();
        assert!(e.contains("line 3, column 2 `b`: not a number"), "{e}");
    }

    #[test]
    fn a_long_bad_cell_is_quoted_shortened_by_both_readers() {
        let cell = "(1.184467440737095516167976931348623157e308";
        let text = format!("a,b\n1,{cell}\n");
        let mut r = TableReader::from_reader("t.csv", text.as_bytes()).unwrap();
        let h = r.header().clone();
        let mut chunk = Vec::new();
        r.read_chunk(&mut chunk, 10).unwrap();
        let streamed = h.f64_at(&chunk[0], 1).unwrap_err().to_string();
        assert_eq!(
            streamed,
            "t.csv: line 2, column 2 `b`: not a number: `(1.18446744073709551… (43 characters)`"
        );
        assert_eq!(cell_shown("1.5"), "1.5");
        assert_eq!(cell_shown(&"é".repeat(24)), "é".repeat(24));
        assert_eq!(
            cell_shown(&"é".repeat(25)),
            format!("{}… (25 characters)", "é".repeat(20))
        );
    }

    #[test]
    fn stream_writer_round_trips_and_leaves_nothing_when_dropped() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("o.csv");
        let prov = Provenance {
            tool: "t".into(),
            version: "0".into(),
            seed: None,
            inputs: vec![],
            config: serde_json::json!({}),
        };
        let mut w = StreamWriter::create(&p, &["v", "s"]).unwrap();
        w.write_row(&[Cell::F(0.1), Cell::S("a,\"b")]).unwrap();
        let e = w
            .write_row(&[Cell::F(f64::NAN), Cell::S("")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("`v`"), "{e}");
        drop(w);
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
        let mut w = StreamWriter::create(&p, &["v", "s"]).unwrap();
        w.write_row(&[Cell::F(1.0 / 3.0), Cell::S("a,\"b")])
            .unwrap();
        w.finish(&prov).unwrap();
        let mut tw = TableWriter::new(&["v", "s"]);
        tw.push(&[Cell::F(1.0 / 3.0), Cell::S("a,\"b")]);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), tw.to_text());
        assert_eq!(verify_set(&p).unwrap(), SetState::Consistent);
        let mut names: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["o.csv", "o.csv.meta.json"]);
    }

    fn prov(tag: &str) -> Provenance {
        Provenance {
            tool: tag.into(),
            version: "0".into(),
            seed: None,
            inputs: vec![],
            config: serde_json::json!({ "tag": tag }),
        }
    }

    #[test]
    fn a_set_is_both_or_neither() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("o.csv");
        write_set(&p, b"old\n", &prov("old")).unwrap();
        assert_eq!(verify_set(&p).unwrap(), SetState::Consistent);
        // the sidecar cannot be put in place (a non-empty folder has its name)
        let side = Provenance::sidecar_path(&p);
        std::fs::remove_file(&side).unwrap();
        std::fs::create_dir(&side).unwrap();
        std::fs::write(side.join("x"), "").unwrap();
        assert!(write_set(&p, b"new\n", &prov("new")).is_err());
        assert_eq!(
            std::fs::read(&p).unwrap(),
            b"old\n",
            "the previous data is back"
        );
        // and with no previous data: nothing left
        let q = d.path().join("q.csv");
        let qs = Provenance::sidecar_path(&q);
        std::fs::create_dir(&qs).unwrap();
        std::fs::write(qs.join("x"), "").unwrap();
        assert!(write_set(&q, b"new\n", &prov("new")).is_err());
        assert!(!q.exists());
        let left: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(left.is_empty(), "{left:?}");
        // a sidecar describing other data is told apart
        write_set(q.with_extension("b"), b"1\n", &prov("b")).unwrap();
        std::fs::write(q.with_extension("b"), b"2\n").unwrap();
        assert_eq!(
            verify_set(q.with_extension("b")).unwrap(),
            SetState::Mismatch
        );
    }

    #[test]
    fn racing_writers_leave_one_consistent_set() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("o.csv");
        for round in 0..20 {
            let handles: Vec<_> = (0..2)
                .map(|k| {
                    let p = p.clone();
                    std::thread::spawn(move || {
                        let data = format!("writer {k} round {round}\n").repeat(2000 * (k + 1));
                        write_set(&p, data.as_bytes(), &prov(&format!("w{k}"))).unwrap();
                    })
                })
                .collect();
            for h in handles {
                h.join().unwrap();
            }
            assert_eq!(
                verify_set(&p).unwrap(),
                SetState::Consistent,
                "round {round}"
            );
            let side: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(Provenance::sidecar_path(&p)).unwrap(),
            )
            .unwrap();
            let data = std::fs::read_to_string(&p).unwrap();
            let tag = side["tool"].as_str().unwrap();
            assert!(data.starts_with(&format!("writer {}", &tag[1..])), "{tag}");
        }
        let n = std::fs::read_dir(d.path()).unwrap().count();
        assert_eq!(n, 2, "only the pair remains (no lock or temporary file)");
    }

    #[test]
    fn an_output_folder_appears_whole_with_its_manifest() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("results");
        let o = OutputDir::create(&dest, "test run").unwrap();
        std::fs::write(o.path().join("a.csv"), "1\n").unwrap();
        std::fs::create_dir(o.path().join("fig")).unwrap();
        std::fs::write(o.path().join("fig/b.png"), "png").unwrap();
        assert!(!dest.exists(), "nothing at the destination before commit");
        let m1 = o.commit().unwrap();
        assert_eq!(verify_dir(&dest).unwrap(), m1);
        assert_eq!(m1.files.len(), 2);
        // a second run that fails: the first folder is untouched, no temporary left
        let o = OutputDir::create(&dest, "test run").unwrap();
        std::fs::write(o.path().join("other.csv"), "2\n").unwrap();
        drop(o);
        assert_eq!(verify_dir(&dest).unwrap().run, m1.run);
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
        // a second run that succeeds replaces the whole folder: old files are gone
        let o = OutputDir::create(&dest, "test run").unwrap();
        std::fs::write(o.path().join("other.csv"), "2\n").unwrap();
        let m2 = o.commit().unwrap();
        assert_ne!(m2.run, m1.run);
        assert!(!dest.join("a.csv").exists());
        assert_eq!(verify_dir(&dest).unwrap(), m2);
        // a file changed afterwards is named
        std::fs::write(dest.join("other.csv"), "3\n").unwrap();
        let e = verify_dir(&dest).unwrap_err().to_string();
        assert!(e.contains("other.csv"), "{e}");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
    }

    #[test]
    fn content_hash_does_not_depend_on_the_split() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 7 % 251) as u8).collect();
        let whole = ContentHash::of(&data);
        for split in [1, 3, 7, 8, 9, 500] {
            let mut h = ContentHash::default();
            for c in data.chunks(split) {
                h.update(c);
            }
            assert_eq!(h.hex(), whole);
        }
        assert_ne!(ContentHash::of(b"a"), ContentHash::of(b"a\0"));
    }

    #[test]
    fn temporaries_are_registered_until_persisted_or_dropped() {
        let d = tempfile::tempdir().unwrap();
        let (t, _f) = temp::TempFile::beside(&d.path().join("x")).unwrap();
        let p = t.path().to_path_buf();
        assert!(temp::live_temporaries().contains(&p));
        drop(t);
        assert!(!p.exists() && !temp::live_temporaries().contains(&p));
    }
}
