//! The pipeline: reader thread, parts in parallel, writer thread.
use crate::part::{process, Counts, Layout, Part, PartIn, Stop};
use crate::{Job, RowsError, CHUNK_ROWS, PART_ROWS, PLAIN_BLOCK, PLAIN_PART, SYNC_BYTES};
use gyrowheel_io::plain::{LineStart, PlainBlocks};
use gyrowheel_io::{IoError, Provenance, RawRow, StreamWriter, TableReader};
use rayon::prelude::*;
use std::path::Path;
use std::sync::mpsc::{channel, sync_channel, SyncSender};

/// How the engine reads the input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Mode {
    /// Plain while the file allows (no quotes, no optional inputs), going on in
    /// [`Mode::Records`] from the first line it does not or a row is refused (the same
    /// pipeline and writer; the rows before are kept, not read again). The output is
    /// that of [`Mode::Records`], byte for byte.
    #[default]
    Auto,
    /// Plain only: [`RowsError::NotPlain`] when the file is not plain, has optional
    /// inputs, or has a row the plain parser refuses.
    Plain,
    /// CSV records (any CSV, quoted fields), every bad row named by line and column.
    Records,
}

/// The mode a run took.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Used {
    /// Blocks of whole lines of a plain file.
    Plain,
    /// CSV records.
    Records,
    /// Plain up to the line `line` (the first the plain parser refused), CSV records
    /// from it on ([`Mode::Auto`]): the rows before it were not read again.
    Switched {
        /// The first line read as CSV records (1-based).
        line: u64,
    },
}

/// The engine's options (batch sizes change the memory used, never the output).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct Options {
    /// How to read the input.
    pub mode: Mode,
    /// Rows per batch in the record mode.
    pub chunk_rows: usize,
    /// Bytes per batch in the plain mode.
    pub plain_block: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            mode: Mode::Auto,
            chunk_rows: CHUNK_ROWS,
            plain_block: PLAIN_BLOCK,
        }
    }
}

impl Options {
    /// These options in `mode`.
    pub fn with_mode(mut self, mode: Mode) -> Self {
        self.mode = mode;
        self
    }

    /// These options with `rows` rows per record batch (at least 1).
    pub fn with_chunk_rows(mut self, rows: usize) -> Self {
        self.chunk_rows = rows.max(1);
        self
    }

    /// These options with `bytes` per plain batch.
    pub fn with_plain_block(mut self, bytes: usize) -> Self {
        self.plain_block = bytes;
        self
    }
}

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct Summary {
    /// Rows estimated and written.
    pub rows: usize,
    /// The counts of flagged rows.
    pub counts: Counts,
    /// The mode that wrote the output.
    pub used: Used,
}

/// A batch from the reader.
enum Batch {
    /// Whole lines of a plain file and where they start.
    Plain(Vec<u8>, LineStart),
    Records(Vec<RawRow>, usize),
}

/// The reader of a mode.
enum Source {
    Plain(PlainBlocks),
    Records(TableReader),
}

/// Why a run of the pipeline over one source stopped before the end.
enum Halt {
    /// The input is not plain from this line on (a block, or a part of one, that the
    /// plain parser refuses): the rows before it are done. `None` from a record
    /// source (which refuses nothing as not plain).
    NotPlain(Option<LineStart>),
    /// An error naming the file, line and column.
    Io(IoError),
}

impl From<IoError> for Halt {
    fn from(e: IoError) -> Self {
        Halt::Io(e)
    }
}

impl Source {
    /// The next batch (`buf`, a spent batch, is reused); `None` at the end.
    fn next(&mut self, buf: Option<Batch>, chunk_rows: usize) -> Result<Option<Batch>, Halt> {
        match self {
            Source::Plain(blocks) => {
                let mut b = match buf {
                    Some(Batch::Plain(b, _)) => b,
                    _ => Vec::new(),
                };
                let at = blocks.at();
                match blocks.next_block(&mut b)? {
                    Some(true) => Ok(Some(Batch::Plain(b, at))),
                    Some(false) => Ok(None),
                    None => Err(Halt::NotPlain(Some(at))),
                }
            }
            Source::Records(reader) => {
                let mut rows = match buf {
                    Some(Batch::Records(r, _)) => r,
                    _ => Vec::new(),
                };
                match reader.read_chunk(&mut rows, chunk_rows)? {
                    0 => Ok(None),
                    n => Ok(Some(Batch::Records(rows, n))),
                }
            }
        }
    }
}

impl Batch {
    /// The batch cut into parts of a fixed size (never by thread); a plain batch that
    /// is not UTF-8 is not plain from its start.
    fn parts(&self) -> Result<Vec<PartIn<'_>>, Halt> {
        Ok(match self {
            Batch::Plain(b, at) => {
                let text = std::str::from_utf8(b).map_err(|_| Halt::NotPlain(Some(*at)))?;
                split_parts(text, PLAIN_PART)
                    .into_iter()
                    .map(PartIn::Plain)
                    .collect()
            }
            Batch::Records(rows, n) => rows[..*n].chunks(PART_ROWS).map(PartIn::Records).collect(),
        })
    }

    /// Where part `k` of [`Batch::parts`] starts (plain batches only).
    fn part_start(&self, parts: &[PartIn<'_>], k: usize) -> Option<LineStart> {
        match self {
            Batch::Plain(b, at) => {
                let before: usize = parts[..k]
                    .iter()
                    .map(|p| match p {
                        PartIn::Plain(t) => t.len(),
                        PartIn::Records(_) => 0,
                    })
                    .sum();
                Some(at.after(&b[..before]))
            }
            Batch::Records(..) => None,
        }
    }
}

/// `text` (whole lines) cut after a newline about every `part` bytes.
fn split_parts(text: &str, part: usize) -> Vec<&str> {
    let b = text.as_bytes();
    let mut out = Vec::with_capacity(b.len() / part + 1);
    let mut start = 0;
    while start < b.len() {
        let end = if b.len() - start <= part {
            b.len()
        } else {
            memchr::memchr(b'\n', &b[start + part..]).map_or(b.len(), |p| start + part + p + 1)
        };
        out.push(&text[start..end]);
        start = end;
    }
    out
}

impl Job<'_> {
    /// Estimates every row and writes the output at `output` (a temporary beside it,
    /// put in place with the provenance `provenance` gives from the run's summary only
    /// when everything succeeded). An existing file there is replaced only when this
    /// tool wrote it (its sidecar says so); a file of the user's, or a folder, is
    /// refused before any work. On any error nothing is left at `output`.
    pub fn write(
        &self,
        output: impl AsRef<Path>,
        options: &Options,
        provenance: impl FnOnce(&Summary) -> Provenance,
    ) -> Result<Summary, RowsError> {
        let output = output.as_ref();
        gyrowheel_io::check_output_file("output", output)?;
        let not_plain = || RowsError::NotPlain {
            path: self.input.clone(),
        };
        let plain = match options.mode {
            Mode::Records => None,
            Mode::Auto | Mode::Plain if self.aux.is_some() => None,
            Mode::Auto | Mode::Plain => PlainBlocks::open(&self.head, options.plain_block)?,
        };
        let source = match plain {
            Some(blocks) => Source::Plain(blocks),
            None if options.mode == Mode::Plain => return Err(not_plain()),
            None => Source::Records(TableReader::open(&self.input)?),
        };
        let (w, summary) = self.stream(output, options, source).map_err(|h| match h {
            Halt::Io(e) => RowsError::Io(e),
            Halt::NotPlain(_) => not_plain(),
        })?;
        w.finish(&provenance(&summary))?;
        Ok(summary)
    }

    /// The pipeline from `source`: the written (unfinished) output and the summary.
    /// In [`Mode::Auto`], where a plain source stops being plain the same pipeline
    /// goes on with a record source from that line: the parts done are kept, the
    /// writer is the same, nothing is read or estimated twice.
    fn stream(
        &self,
        output: &Path,
        options: &Options,
        source: Source,
    ) -> Result<(StreamWriter, Summary), Halt> {
        let ncols = self.head.headers.len();
        let layout = Layout {
            est: &*self.model.estimator,
            aux: self.aux,
            head: &self.head,
            ncols,
            idx: self.idx,
            carried: &self.carried,
            mask: (0..ncols).map(|i| self.carried.contains(&i)).collect(),
            all_carried: self.carried.len() == ncols,
        };
        let header = self.output_header();
        let chunk_rows = options.chunk_rows.max(1);
        let plain_start = match &source {
            Source::Plain(blocks) => Some(blocks.at()),
            Source::Records(_) => None,
        };

        let (w, rows, counts, switched) = std::thread::scope(|s| {
            let (parts_tx, parts_rx) = sync_channel::<Vec<Part>>(2);
            // writer: created at the first part (no output for a file without rows),
            // the texts in order, whatever source they came from
            let writer = s.spawn(
                move || -> Result<Option<(StreamWriter, usize, Counts)>, IoError> {
                    let mut out: Option<(StreamWriter, usize, Counts)> = None;
                    while let Ok(parts) = parts_rx.recv() {
                        let (w, rows, counts) = match &mut out {
                            Some(o) => o,
                            None => {
                                let mut w = StreamWriter::create(output, &header)?;
                                w.sync_every(SYNC_BYTES);
                                out.insert((w, 0, Counts::default()))
                            }
                        };
                        for p in parts {
                            w.write_text(&p.text, 0)?;
                            *rows += p.rows;
                            counts.add(&p.counts);
                        }
                    }
                    Ok(out)
                },
            );
            let mut source = source;
            let mut sent = 0usize;
            // where the record source took over from the plain one
            let mut switched: Option<LineStart> = None;
            let work = loop {
                let plain = matches!(source, Source::Plain(_));
                let r = self.run_source(s, source, &layout, chunk_rows, &parts_tx, &mut sent);
                // a plain file whose blocks hold no row: the record mode says why
                let r = match (r, plain_start) {
                    (Ok(()), Some(at)) if plain && sent == 0 => Err(Halt::NotPlain(Some(at))),
                    (r, _) => r,
                };
                match r {
                    Err(Halt::NotPlain(Some(at))) if plain && options.mode == Mode::Auto => {
                        let mut reader = match TableReader::open(&self.input) {
                            Ok(r) => r,
                            Err(e) => break Err(Halt::Io(e)),
                        };
                        if let Err(e) = reader.resume_at(at) {
                            break Err(Halt::Io(e));
                        }
                        switched = Some(at);
                        source = Source::Records(reader);
                    }
                    r => break r,
                }
            };
            drop(parts_tx);
            let written = writer.join().expect("the writer thread does not panic");
            work?;
            Ok::<_, Halt>((written?, switched))
        })
        .map(|(w, sw)| match w {
            Some((w, r, c)) => (Some(w), r, c, sw),
            None => (None, 0, Counts::default(), sw),
        })?;
        let w = match (w, rows) {
            (Some(w), 1..) => w,
            _ => {
                return Err(Halt::Io(IoError::NoRows {
                    path: self.input.clone(),
                }))
            }
        };
        let used = match (switched, plain_start) {
            (None, Some(_)) => Used::Plain,
            (Some(at), Some(first)) if at != first => Used::Switched { line: at.line },
            _ => Used::Records,
        };
        Ok((w, Summary { rows, counts, used }))
    }

    /// Reads `source` to its end (or to where it stops being plain) on a reader
    /// thread, and sends the parts, processed in parallel, to the writer in order.
    /// `sent` counts the rows sent.
    fn run_source<'scope>(
        &self,
        s: &'scope std::thread::Scope<'scope, '_>,
        mut source: Source,
        layout: &Layout<'_>,
        chunk_rows: usize,
        parts_tx: &SyncSender<Vec<Part>>,
        sent: &mut usize,
    ) -> Result<(), Halt> {
        let (batch_tx, batch_rx) = sync_channel::<Result<Option<Batch>, Halt>>(1);
        let (spent_tx, spent_rx) = channel::<Batch>();
        // reader: the batches in order, then None (or the first stop); it ends when
        // the batches are no longer wanted
        s.spawn(move || loop {
            let r = source.next(spent_rx.try_recv().ok(), chunk_rows);
            let more = matches!(r, Ok(Some(_)));
            if batch_tx.send(r).is_err() || !more {
                break;
            }
        });
        while let Ok(msg) = batch_rx.recv() {
            let Some(batch) = msg? else { break };
            let inputs = batch.parts()?;
            // every part's result, then the first stop in row order
            let mut results = inputs
                .par_iter()
                .map(|p| process(layout, *p))
                .collect::<Vec<Result<Part, Stop>>>();
            let bad = results.iter().position(|r| r.is_err());
            let halt = match bad {
                Some(k) => match results.swap_remove(k) {
                    Err(Stop::Io(e)) => Some(Halt::Io(e)),
                    Err(Stop::NotPlain) => Some(Halt::NotPlain(batch.part_start(&inputs, k))),
                    Ok(_) => None,
                },
                None => None,
            };
            // the parts before the first stop are done: they are kept
            results.truncate(bad.unwrap_or(results.len()));
            let parts: Vec<Part> = results.into_iter().filter_map(Result::ok).collect();
            *sent += parts.iter().map(|p| p.rows).sum::<usize>();
            if !parts.is_empty() && parts_tx.send(parts).is_err() {
                // the writer stopped: its error follows
                return Ok(());
            }
            if let Some(h) = halt {
                return Err(h);
            }
            drop(inputs);
            spent_tx.send(batch).ok();
        }
        Ok(())
    }
}
