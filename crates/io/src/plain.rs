//! Plain CSV read in large blocks of whole lines, for the fast path of streaming
//! commands.
//!
//! A file is *plain* when it has no quote character, no carriage return other than
//! one just before a newline, and is valid UTF-8. For such a file the csv crate's
//! records (as [`crate::stream::TableReader`] reads them: comment lines starting with
//! `#`, blank lines and rows of empty fields skipped, fields trimmed of ASCII
//! whitespace) are the lines split at commas, which [`PlainRows`] does. [`PlainBlocks`]
//! gives the data lines after the header in blocks of whole lines; it says `None`
//! (not plain) as soon as it meets anything else, and the caller then reads the file
//! with [`crate::stream::TableReader`], which gives the exact records and errors. Line
//! numbers are not tracked here: a caller that meets a bad row falls back the same way.
pub use crate::stream::LineStart;
use crate::stream::TableHeader;
use crate::IoError;
use std::fs::File;
use std::io::Read;

/// The data lines of a plain CSV file, in blocks of whole lines.
pub struct PlainBlocks {
    file: File,
    path: std::path::PathBuf,
    /// bytes read past the last newline of the previous block
    carry: Vec<u8>,
    block: usize,
    eof: bool,
    /// where `carry` starts in the file
    at: LineStart,
}

impl PlainBlocks {
    /// Opens the file of `header` (already read by [`crate::stream::TableReader`]) and
    /// places the reader after the header line; `None` if the lines up to the header
    /// are not plain or do not give exactly `header`. `block` is the size of a block
    /// in bytes (at least 4 KiB are read at a time).
    pub fn open(header: &TableHeader, block: usize) -> Result<Option<Self>, IoError> {
        let path = header.path.clone();
        let file = File::open(&path).map_err(|source| IoError::Read {
            path: path.clone(),
            source,
        })?;
        let mut me = PlainBlocks {
            file,
            path,
            carry: Vec::new(),
            block: block.max(1 << 12),
            eof: false,
            at: LineStart { byte: 0, line: 1 },
        };
        // the lines up to and including the header line
        let want = usize::try_from(header.header_line).unwrap_or(usize::MAX);
        let mut start = 0usize;
        let mut seen = 0usize;
        let mut header_start = 0usize;
        loop {
            match memchr::memchr(b'\n', &me.carry[start..]) {
                Some(p) => {
                    seen += 1;
                    if seen == want {
                        let line = &me.carry[header_start..start + p];
                        if !header_matches(line, want == 1, &header.headers)
                            || !plain_bytes(&me.carry[..start + p + 1])
                        {
                            return Ok(None);
                        }
                        me.carry.drain(..start + p + 1);
                        me.at = LineStart {
                            byte: (start + p + 1) as u64,
                            line: want as u64 + 1,
                        };
                        return Ok(Some(me));
                    }
                    start += p + 1;
                    header_start = start;
                }
                None => {
                    start = me.carry.len();
                    if me.eof || me.carry.len() > (1 << 20) {
                        // the header is the last line, or far down: not for this path
                        return Ok(None);
                    }
                    me.fill(1 << 16)?;
                }
            }
        }
    }

    /// Reads at least `min` more bytes (fewer at the end of the file) onto `carry`.
    fn fill(&mut self, min: usize) -> Result<(), IoError> {
        let target = self.carry.len() + min;
        while !self.eof && self.carry.len() < target {
            let want = (target - self.carry.len()) as u64;
            self.carry.reserve(want as usize);
            // into the spare capacity, without clearing it first
            match (&mut self.file).take(want).read_to_end(&mut self.carry) {
                Ok(0) => self.eof = true,
                Ok(_) => {}
                Err(source) => {
                    return Err(IoError::Read {
                        path: self.path.clone(),
                        source,
                    })
                }
            }
        }
        Ok(())
    }

    /// Where the next block starts (the line after the last block given, or after the
    /// header).
    pub fn at(&self) -> LineStart {
        self.at
    }

    /// The next block of whole lines (the last may lack its newline at the end of the
    /// file) into `out` (replaced): `Some(true)` for a block, `Some(false)` at the end
    /// of the file, `None` if the block is not plain.
    pub fn next_block(&mut self, out: &mut Vec<u8>) -> Result<Option<bool>, IoError> {
        out.clear();
        loop {
            if self.carry.len() < self.block && !self.eof {
                let min = self.block - self.carry.len();
                self.fill(min)?;
            }
            if self.carry.is_empty() {
                return Ok(Some(false));
            }
            let cut = if self.eof {
                Some(self.carry.len())
            } else {
                memchr::memrchr(b'\n', &self.carry).map(|p| p + 1)
            };
            match cut {
                Some(cut) => {
                    // `out` takes the whole lines, `carry` keeps the rest
                    let rest = self.carry.split_off(cut);
                    std::mem::swap(out, &mut self.carry);
                    self.carry = rest;
                    self.at = self.at.after(out);
                    if !plain_bytes(out) {
                        return Ok(None);
                    }
                    return Ok(Some(true));
                }
                None => {
                    // a line longer than a block: read on
                    let more = self.block;
                    self.fill(more)?;
                }
            }
        }
    }
}

/// Whether `b` (whole lines) is plain: UTF-8, no quote, a carriage return only just
/// before a newline.
pub fn plain_bytes(b: &[u8]) -> bool {
    if memchr::memchr(b'"', b).is_some() {
        return false;
    }
    for p in memchr::memchr_iter(b'\r', b) {
        if b.get(p + 1) != Some(&b'\n') {
            return false;
        }
    }
    std::str::from_utf8(b).is_ok()
}

fn header_matches(line: &[u8], first_line: bool, headers: &[String]) -> bool {
    let mut line = line.strip_suffix(b"\r").unwrap_or(line);
    if first_line {
        line = line.strip_prefix(b"\xef\xbb\xbf").unwrap_or(line);
    }
    let mut n = 0;
    for (k, f) in line.split(|&c| c == b',').enumerate() {
        match headers.get(k) {
            Some(h) if h.as_bytes() == f.trim_ascii() => n += 1,
            _ => return false,
        }
    }
    n == headers.len()
}

/// The rows of a plain block (see [`PlainBlocks`]), as the csv crate reads them.
pub struct PlainRows<'a> {
    rest: &'a str,
}

/// One row of a plain block.
pub struct PlainRow<'a> {
    /// The line without its line ending.
    pub line: &'a str,
    /// Whether every field is the text between its commas as it stands (nothing to
    /// trim).
    pub untrimmed: bool,
}

impl<'a> PlainRows<'a> {
    /// The rows of `block` (whole lines, checked plain).
    pub fn new(block: &'a str) -> Self {
        PlainRows { rest: block }
    }

    /// The next row, its `ncols` trimmed fields in `fields` (replaced); `Some(None)`
    /// for a row whose field count is not `ncols` (the caller falls back), `None` at
    /// the end.
    pub fn next_row(
        &mut self,
        ncols: usize,
        fields: &mut Vec<&'a str>,
    ) -> Option<Option<PlainRow<'a>>> {
        loop {
            if self.rest.is_empty() {
                return None;
            }
            let line = match memchr::memchr(b'\n', self.rest.as_bytes()) {
                Some(p) => {
                    let (line, rest) = (&self.rest[..p], &self.rest[p + 1..]);
                    self.rest = rest;
                    line
                }
                None => std::mem::take(&mut self.rest),
            };
            let line = line.strip_suffix('\r').unwrap_or(line);
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            fields.clear();
            let mut untrimmed = true;
            let mut all_empty = true;
            let mut start = 0;
            let b = line.as_bytes();
            for end in memchr::memchr_iter(b',', b).chain(std::iter::once(b.len())) {
                let f = &line[start..end];
                start = end + 1;
                let t = f.trim_ascii();
                untrimmed &= t.len() == f.len();
                all_empty &= t.is_empty();
                fields.push(t);
            }
            if all_empty {
                continue;
            }
            if fields.len() != ncols {
                return Some(None);
            }
            return Some(Some(PlainRow { line, untrimmed }));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stream::{RawRow, TableReader};

    /// Rows as the csv-based reader gives them.
    fn csv_rows(path: &std::path::Path) -> Vec<Vec<String>> {
        let mut r = TableReader::open(path).unwrap();
        let mut row = RawRow::default();
        let n = r.header().headers.len();
        let mut out = Vec::new();
        while r.read_row(&mut row).unwrap() {
            out.push(
                (0..n)
                    .map(|i| r.header().str_at(&row, i).to_string())
                    .collect(),
            );
        }
        out
    }

    fn plain_rows(path: &std::path::Path, block: usize) -> Option<Vec<Vec<String>>> {
        let r = TableReader::open(path).unwrap();
        let n = r.header().headers.len();
        let mut b = PlainBlocks::open(r.header(), block).unwrap()?;
        let mut out = Vec::new();
        let mut buf = Vec::new();
        while b.next_block(&mut buf).unwrap()? {
            let text = std::str::from_utf8(&buf).unwrap();
            let mut rows = PlainRows::new(text);
            let mut fields = Vec::new();
            while let Some(row) = rows.next_row(n, &mut fields) {
                row?;
                out.push(fields.iter().map(|s| s.to_string()).collect());
            }
        }
        Some(out)
    }

    /// The plain reader gives the csv reader's rows on plain files (comments, blank
    /// lines, CRLF, a BOM, whitespace, rows of empty fields, no final newline, a
    /// header after comments) at any block size, and says not plain otherwise.
    #[test]
    fn plain_rows_are_the_csv_rows() {
        let d = tempfile::tempdir().unwrap();
        let cases = [
            "a,b,c\n1,2,3\n4,5,6\n",
            "\u{feff}a, b ,c\r\n1,2,3\r\n\r\n# x,y\n  7 ,\t8,9 \r\n,,\n   \n10,11,12",
            "# lead\n\n a ,b,c\n1,2,3\n#\n4,5,6\n",
            "a,b,c\n1,2,é\n",
        ];
        for (k, text) in cases.iter().enumerate() {
            let p = d.path().join(format!("c{k}.csv"));
            std::fs::write(&p, text).unwrap();
            let want = csv_rows(&p);
            for block in [1, 5, 4096, 1 << 20] {
                assert_eq!(plain_rows(&p, block), Some(want.clone()), "case {k}");
            }
        }
        for (k, text) in [
            "a,b,c\n1,\"2\",3\n",
            "a,b,c\n1,2\r3\n",
            "\"a\",b,c\n1,2,3\n",
            "a,b,c\n1,2\n",
        ]
        .iter()
        .enumerate()
        {
            let p = d.path().join(format!("n{k}.csv"));
            std::fs::write(&p, text).unwrap();
            assert_eq!(plain_rows(&p, 4096), None, "case {k}");
        }
        let p = d.path().join("bad-utf8.csv");
        std::fs::write(&p, b"a,b,c\n1,2,\xff\n").unwrap();
        assert_eq!(plain_rows(&p, 4096), None);
    }
}
