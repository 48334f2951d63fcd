//! CSV read row by row and written row by row, in constant memory.
//!
//! [`TableReader`] reads the header (the same checks as [`crate::Table`]: BOM,
//! comments, trimmed fields, linear duplicate-column check) and then rows one at a
//! time, or in chunks of reused records; cells are read through its [`TableHeader`],
//! which is `Sync` so that chunks can be parsed on several threads, and every error
//! names the file, the line and the column. [`StreamWriter`] writes rows to a
//! temporary beside the destination and commits it with its provenance sidecar as one
//! set ([`crate::outputs`]); dropped before [`StreamWriter::finish`], it leaves nothing.
use crate::outputs::{commit_pair, ContentHash};
use crate::temp::TempFile;
use crate::{line_of, push_cell, Cell, Counting, IoError, Lines, Provenance};
use std::fs::File;
use std::io::{BufWriter, Read, Write as _};
use std::path::{Path, PathBuf};

/// The header of a table being streamed: file name, column names, header line.
#[derive(Debug, Clone)]
pub struct TableHeader {
    /// The file, as named by the caller.
    pub path: PathBuf,
    /// The column names, in file order.
    pub headers: Vec<String>,
    /// The 1-based line of the header row.
    pub header_line: u64,
}

/// The start of a line in a file: its byte offset and its line number (1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineStart {
    /// The byte offset of the line's first byte.
    pub byte: u64,
    /// The line number (1-based, every line counted).
    pub line: u64,
}

impl LineStart {
    /// The start of the line after the whole lines `text`, which start here.
    pub fn after(self, text: &[u8]) -> LineStart {
        LineStart {
            byte: self.byte + text.len() as u64,
            line: self.line + memchr::memchr_iter(b'\n', text).count() as u64,
        }
    }
}

/// One data row as read: the fields and the file line.
#[derive(Debug, Clone, Default)]
pub struct RawRow {
    rec: csv::ByteRecord,
    line: u64,
}

impl RawRow {
    /// The file line (1-based).
    pub fn line(&self) -> u64 {
        self.line
    }

    /// The raw bytes of field `col` (trimmed; valid UTF-8, checked on reading).
    pub fn field(&self, col: usize) -> &[u8] {
        &self.rec[col]
    }
}

impl TableHeader {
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

    /// Columns not in `known`, in file order.
    pub fn extra_columns(&self, known: &[&str]) -> Vec<usize> {
        (0..self.headers.len())
            .filter(|&i| !known.contains(&self.headers[i].as_str()))
            .collect()
    }

    /// The text of a cell.
    pub fn str_at<'r>(&self, row: &'r RawRow, col: usize) -> &'r str {
        // rows are checked to be UTF-8 when read
        std::str::from_utf8(&row.rec[col]).unwrap_or("")
    }

    /// A finite `f64` at a cell; NaN, infinities, out-of-range and non-numbers are
    /// errors naming the line and the column.
    pub fn f64_at(&self, row: &RawRow, col: usize) -> Result<f64, IoError> {
        let text = self.str_at(row, col);
        crate::parse_finite(text).map_err(|reason| self.bad_value(row, col, reason))
    }

    /// A value error at a cell, for checks done by the caller.
    pub fn bad_value(&self, row: &RawRow, col: usize, reason: impl Into<String>) -> IoError {
        IoError::BadValue {
            path: self.path.clone(),
            line: row.line,
            col_index: col + 1,
            column: self.headers.get(col).cloned().unwrap_or_default(),
            value: crate::cell_shown(self.str_at(row, col)),
            reason: reason.into(),
        }
    }
}

/// A CSV file read row by row.
pub struct TableReader<R: Read = File> {
    header: TableHeader,
    rdr: csv::Reader<Counting<R>>,
    lines: std::sync::Arc<std::sync::Mutex<Lines>>,
}

impl TableReader<File> {
    /// Opens a CSV file and reads its header.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, IoError> {
        let path = path.as_ref();
        let f = File::open(path).map_err(|source| IoError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        if f.metadata().map(|m| m.is_dir()).unwrap_or(false) {
            return Err(IoError::Read {
                path: path.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a directory"),
            });
        }
        TableReader::from_reader(path, f)
    }
}

impl TableReader<File> {
    /// Goes on reading at `at`, the start of a data line (as
    /// [`crate::plain::PlainBlocks::at`] gives it, after the header): the rows from
    /// there on are read and named by line exactly as when read from the start.
    pub fn resume_at(&mut self, at: LineStart) -> Result<(), IoError> {
        let mut pos = csv::Position::new();
        pos.set_byte(at.byte).set_line(at.line);
        self.rdr
            .seek_raw(std::io::SeekFrom::Start(at.byte), pos)
            .map_err(|e| crate::csv_error(&self.header.path, e))?;
        let mut l = self.lines.lock().unwrap_or_else(|p| p.into_inner());
        l.line = at.line.saturating_sub(1);
        Ok(())
    }
}

impl<R: Read> TableReader<R> {
    /// Reads the header from `reader`; `name` names it in messages.
    pub fn from_reader(name: impl AsRef<Path>, reader: R) -> Result<Self, IoError> {
        let path = name.as_ref().to_path_buf();
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Lines::default()));
        let mut rdr = crate::reader_builder().from_reader(Counting {
            inner: reader,
            lines: lines.clone(),
        });
        let (headers, header_line) = crate::read_header(&path, &mut rdr, |b| line_of(&lines, b))?;
        Ok(TableReader {
            header: TableHeader {
                path,
                headers,
                header_line,
            },
            rdr,
            lines,
        })
    }

    /// The header (shareable across threads).
    pub fn header(&self) -> &TableHeader {
        &self.header
    }

    /// Reads the next non-blank data row into `row`; false at the end of the file.
    pub fn read_row(&mut self, row: &mut RawRow) -> Result<bool, IoError> {
        loop {
            let more = self
                .rdr
                .read_byte_record(&mut row.rec)
                .map_err(|e| crate::csv_error(&self.header.path, e))?;
            if !more {
                return Ok(false);
            }
            row.line = row
                .rec
                .position()
                .map(|p| line_of(&self.lines, p.byte()))
                .unwrap_or(0);
            if row.rec.iter().all(|f| f.is_empty()) {
                continue;
            }
            if row.rec.len() != self.header.headers.len() {
                return Err(IoError::Csv {
                    path: self.header.path.clone(),
                    line: row.line,
                    message: format!(
                        "row has {} fields but the header has {}",
                        row.rec.len(),
                        self.header.headers.len()
                    ),
                });
            }
            crate::utf8_fields(&self.header.path, &self.header.headers, &row.rec, row.line)?;
            return Ok(true);
        }
    }

    /// Reads up to `max` rows into `chunk` (reusing its records); returns how many.
    pub fn read_chunk(&mut self, chunk: &mut Vec<RawRow>, max: usize) -> Result<usize, IoError> {
        let mut n = 0;
        while n < max {
            if chunk.len() <= n {
                chunk.push(RawRow::default());
            }
            if !self.read_row(&mut chunk[n])? {
                break;
            }
            n += 1;
        }
        Ok(n)
    }
}

/// Formats one row of cells (CSV, full round-trip precision) onto `buf`.
pub fn format_row(buf: &mut Vec<u8>, cells: &[Cell<'_>]) {
    let mut s = String::new();
    for (i, c) in cells.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        push_cell(&mut s, c);
    }
    s.push('\n');
    buf.extend_from_slice(s.as_bytes());
}

/// Appends a text field, quoted if needed.
pub fn push_field(buf: &mut Vec<u8>, field: &[u8]) {
    if memchr::memchr3(b',', b'"', b'\n', field).is_some() || field.contains(&b'\r') {
        buf.push(b'"');
        for &b in field {
            if b == b'"' {
                buf.push(b'"');
            }
            buf.push(b);
        }
        buf.push(b'"');
    } else {
        buf.extend_from_slice(field);
    }
}

/// Appends an `f64` with full round-trip precision: exactly the text of `{:?}`
/// (shortest round-trip digits; exponent notation below 1e-4 and from 1e16 on).
///
/// The digits come from `zmij` (shortest, correctly rounded, as the standard
/// library's) and are laid out as `{:?}` lays them out; any text of an unexpected shape
/// falls back to `{:?}` itself. The two algorithms differ only where two shortest texts
/// are equally close to the value (zmij then rounds to even, the standard library up).
/// Such a tie needs the value's exact decimal expansion to have at most 18 significant
/// digits; with `sb` significant bits and binary exponent `e` that expansion has at
/// least `sb − 1 − 0.69897·e` digits, so a tie needs `sb < 19 + 0.69897·e`: values
/// with that few bits (and all from 1e14 on, NaN, the infinities) go to `{:?}`.
/// Tested against `{:?}` on random bit patterns, short-mantissa values (the ties) and
/// the edge values.
pub fn push_f64(buf: &mut Vec<u8>, v: f64) {
    if !v.is_finite() || v.abs() >= 1e14 || may_tie(v) {
        return push_f64_std(buf, v);
    }
    let mut zb = zmij::Buffer::new();
    let s = zb.format_finite(v).as_bytes();
    let abs = v.abs();
    // the standard library's choice between the notations for `{:?}`
    let exponential = !(1e-4..1e16).contains(&abs) && abs != 0.0;
    if !exponential && !s.contains(&b'e') {
        // fixed notation: zmij's text is the standard library's
        buf.extend_from_slice(s);
        return;
    }
    if !relayout(buf, s, exponential) {
        push_f64_std(buf, v);
    }
}

/// Whether two shortest texts of `v` can be equally close to it (see [`push_f64`]).
fn may_tie(v: f64) -> bool {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i64;
    if biased == 0 {
        // zero and subnormals: zero has one text; a subnormal's exact expansion has
        // hundreds of digits
        return false;
    }
    let e = biased - 1023;
    let sig = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    let sb = 53 - i64::from(sig.trailing_zeros());
    // sb < 19 + 0.69897 e, with a margin
    1000 * (sb - 20) < 699 * e
}

fn push_f64_std(buf: &mut Vec<u8>, v: f64) {
    use std::io::Write as _;
    let _ = write!(buf, "{v:?}");
}

/// Lays the digits of `s` (zmij's text of a finite non-zero value) out in `{:?}`'s
/// notation; false (nothing appended) when `s` is not of an expected shape.
fn relayout(buf: &mut Vec<u8>, s: &[u8], exponential: bool) -> bool {
    let (neg, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    let (mant, e10) = match s.iter().position(|&c| c == b'e') {
        Some(p) => {
            let (sign, digits) = match s.get(p + 1) {
                Some(b'-') => (-1, &s[p + 2..]),
                Some(b'+') => (1, &s[p + 2..]),
                _ => (1, &s[p + 1..]),
            };
            if digits.is_empty() || digits.len() > 4 || !digits.iter().all(u8::is_ascii_digit) {
                return false;
            }
            let e = digits
                .iter()
                .fold(0i32, |a, &c| a * 10 + i32::from(c - b'0'));
            (&s[..p], sign * e)
        }
        None => (s, 0),
    };
    let mut d = [0u8; 40];
    let mut n = 0usize;
    let mut point = None;
    for &c in mant {
        if c == b'.' && point.is_none() {
            point = Some(n);
        } else if c.is_ascii_digit() && n < d.len() {
            d[n] = c;
            n += 1;
        } else {
            return false;
        }
    }
    let point = point.unwrap_or(n);
    let lead = d[..n].iter().take_while(|&&c| c == b'0').count();
    let mut end = n;
    while end > lead && d[end - 1] == b'0' {
        end -= 1;
    }
    let digits = &d[lead..end];
    if digits.is_empty() {
        return false;
    }
    // the value is 0.digits × 10^exp
    let exp = point as i32 - lead as i32 + e10;
    let len = digits.len() as i32;
    if neg {
        buf.push(b'-');
    }
    if exponential {
        buf.push(digits[0]);
        if digits.len() > 1 {
            buf.push(b'.');
            buf.extend_from_slice(&digits[1..]);
        }
        buf.push(b'e');
        let e = exp - 1;
        if e < 0 {
            buf.push(b'-');
        }
        let mut t = [0u8; 4];
        let mut k = t.len();
        let mut u = e.unsigned_abs();
        loop {
            k -= 1;
            t[k] = b'0' + (u % 10) as u8;
            u /= 10;
            if u == 0 || k == 0 {
                break;
            }
        }
        buf.extend_from_slice(&t[k..]);
    } else if exp <= 0 {
        buf.extend_from_slice(b"0.");
        buf.resize(buf.len() + (-exp) as usize, b'0');
        buf.extend_from_slice(digits);
    } else if exp < len {
        let (a, b) = digits.split_at(exp as usize);
        buf.extend_from_slice(a);
        buf.push(b'.');
        buf.extend_from_slice(b);
    } else {
        buf.extend_from_slice(digits);
        buf.resize(buf.len() + (exp - len) as usize, b'0');
        buf.extend_from_slice(b".0");
    }
    true
}

/// A CSV output written row by row to a temporary beside its destination.
pub struct StreamWriter {
    tmp: TempFile,
    out: BufWriter<File>,
    hash: ContentHash,
    headers: Vec<String>,
    rows: u64,
    line_buf: Vec<u8>,
    /// the data is written to the disk every this many bytes, on `syncer`'s thread
    /// (see [`StreamWriter::sync_every`])
    sync_every: Option<u64>,
    unsynced: u64,
    syncer: Option<Syncer>,
}

/// A thread that writes a file's data to the disk when told, while the writer goes on.
struct Syncer {
    tick: std::sync::mpsc::SyncSender<()>,
    thread: std::thread::JoinHandle<std::io::Result<()>>,
}

impl StreamWriter {
    /// Starts `dest` with the given header.
    pub fn create<S: AsRef<str>>(dest: impl AsRef<Path>, headers: &[S]) -> Result<Self, IoError> {
        let dest = dest.as_ref();
        let (tmp, f) = TempFile::beside(dest)?;
        let headers: Vec<String> = headers.iter().map(|h| h.as_ref().to_string()).collect();
        let mut w = StreamWriter {
            tmp,
            out: BufWriter::with_capacity(1 << 20, f),
            hash: ContentHash::default(),
            headers,
            rows: 0,
            line_buf: Vec::new(),
            sync_every: None,
            unsynced: 0,
            syncer: None,
        };
        let mut head = Vec::new();
        for (i, h) in w.headers.iter().enumerate() {
            if i > 0 {
                head.push(b',');
            }
            push_field(&mut head, h.as_bytes());
        }
        head.push(b'\n');
        w.write_text(&head, 0)?;
        Ok(w)
    }

    fn werr(&self, source: std::io::Error) -> IoError {
        IoError::Write {
            path: self.tmp.dest().to_path_buf(),
            source,
        }
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        self.tmp.dest()
    }

    /// Appends pre-formatted rows (`rows` of them, each ending in a newline). The
    /// caller has checked their values (see [`check_finite`]).
    pub fn write_text(&mut self, text: &[u8], rows: u64) -> Result<(), IoError> {
        self.hash.update(text);
        self.rows += rows;
        self.out.write_all(text).map_err(|e| self.werr(e))?;
        if let (Some(every), Some(syncer)) = (self.sync_every, &self.syncer) {
            self.unsynced += text.len() as u64;
            if self.unsynced >= every {
                self.unsynced = 0;
                // a tick while the last sync is still running is not needed
                let _ = syncer.tick.try_send(());
            }
        }
        Ok(())
    }

    /// Has the data written to the disk every `bytes` bytes as it goes, on a thread of
    /// its own (the writer does not wait; the final sync of [`StreamWriter::finish`]
    /// then has little left to do), so that the disk works while the rows are
    /// computed. The file is still put in place only by `finish`, which reports any
    /// error of those syncs. Without a second handle on the file, nothing changes.
    pub fn sync_every(&mut self, bytes: u64) {
        if self.syncer.is_some() {
            return;
        }
        let Ok(file) = self.out.get_ref().try_clone() else {
            return;
        };
        let (tick, ticks) = std::sync::mpsc::sync_channel::<()>(1);
        let thread = std::thread::spawn(move || -> std::io::Result<()> {
            while ticks.recv().is_ok() {
                file.sync_data()?;
            }
            Ok(())
        });
        self.sync_every = Some(bytes.max(1));
        self.syncer = Some(Syncer { tick, thread });
    }

    /// Appends one row; a non-finite number is refused, naming the output's line and
    /// column.
    pub fn write_row(&mut self, cells: &[Cell<'_>]) -> Result<(), IoError> {
        if cells.len() != self.headers.len() {
            return Err(IoError::RowLength {
                path: self.dest().to_path_buf(),
                line: self.rows + 2,
                found: cells.len(),
                expected: self.headers.len(),
            });
        }
        for (i, c) in cells.iter().enumerate() {
            if let Cell::F(v) = c {
                check_finite(self.dest(), self.rows + 2, &self.headers[i], *v)?;
            }
        }
        let mut buf = std::mem::take(&mut self.line_buf);
        buf.clear();
        format_row(&mut buf, cells);
        let r = self.write_text(&buf, 1);
        self.line_buf = buf;
        r
    }

    /// Data rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn flush_sync(mut self) -> Result<(TempFile, ContentHash), IoError> {
        let dest = self.tmp.dest().to_path_buf();
        let werr = |source| IoError::Write {
            path: dest.clone(),
            source,
        };
        if let Some(Syncer { tick, thread }) = self.syncer.take() {
            drop(tick);
            match thread.join() {
                Ok(r) => r.map_err(werr)?,
                Err(_) => return Err(werr(std::io::Error::other("the sync thread failed"))),
            }
        }
        let f = self.out.into_inner().map_err(|e| werr(e.into_error()))?;
        f.sync_all().map_err(werr)?;
        Ok((self.tmp, self.hash))
    }

    /// Completes the file and puts it in place together with its provenance sidecar
    /// (both or neither).
    pub fn finish(self, provenance: &Provenance) -> Result<(), IoError> {
        let (tmp, hash) = self.flush_sync()?;
        commit_pair(tmp, &hash, provenance)
    }

    /// Completes the file and puts it in place, without a sidecar.
    pub fn finish_plain(self) -> Result<(), IoError> {
        let (tmp, _) = self.flush_sync()?;
        tmp.persist()
    }
}

/// Errors with [`IoError::OutputOverflow`] when a computed value is not finite:
/// `line` and `column` of the output, `path` the output file.
pub fn check_finite(path: &Path, line: u64, column: &str, v: f64) -> Result<(), IoError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(IoError::OutputOverflow {
            path: path.to_path_buf(),
            line,
            column: column.to_string(),
            value: v,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(v: f64) {
        let mut b = Vec::new();
        push_f64(&mut b, v);
        assert_eq!(
            std::str::from_utf8(&b).unwrap(),
            format!("{v:?}"),
            "bits {:#018x}",
            v.to_bits()
        );
    }

    /// `push_f64` writes the text of `{:?}`: on random bit patterns (every exponent),
    /// random values of the sizes the estimates have, and the edges of the notations.
    #[test]
    fn push_f64_is_debug_text() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..400_000 {
            check(f64::from_bits(next()));
            // few significant bits: where two shortest texts can tie
            let r = next();
            let sb = 1 + (r % 53) as u32;
            let e = ((r >> 8) % 200) as i32 - 120;
            let m = (next() >> (64 - sb)) | (1u64 << (sb - 1));
            check(m as f64 * 2f64.powi(e - sb as i32 + 1));
            check(-(m as f64) * 2f64.powi(e - sb as i32 + 1));
            let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
            check(u);
            check(-1e-3 * u);
            check(1e-6 * u);
            check(200.0 * u - 100.0);
        }
        let mut edges = vec![
            0.0,
            -0.0,
            1.0,
            0.1,
            0.5,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            1e-4,
            1e16,
            1e15,
            9007199254740992.0,
            9007199254740993.0,
            123456789012345680.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for e in -330..=310 {
            let p = 10f64.powi(e);
            edges.extend([p, 2.0 * p, 5.0 * p, 1.5 * p, 9.999999999999999 * p]);
        }
        for e in -1075..=1024 {
            edges.push(2f64.powi(e));
        }
        for v in edges {
            for w in [
                v,
                -v,
                f64::from_bits(v.to_bits().wrapping_add(1)),
                f64::from_bits(v.to_bits().wrapping_sub(1)),
            ] {
                check(w);
            }
        }
    }
}
