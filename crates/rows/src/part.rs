//! One part of a batch: parsed into telemetry columns, estimated, formatted.
use crate::job::AuxColumns;
use gyrowheel_estimator::coupled::AuxRates;
use gyrowheel_estimator::{EnvelopeFlags, RateColumns, RateEstimator, Telemetry, TelemetryColumns};
use gyrowheel_io::plain::PlainRows;
use gyrowheel_io::stream::{push_f64, push_field};
use gyrowheel_io::{IoError, RawRow, TableHeader};

/// The counts of flagged rows of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct Counts {
    /// Rows outside the envelope (`in_envelope = false`), for any reason.
    pub outside: usize,
    /// Rows outside the tilt range.
    pub tilt: usize,
    /// Rows outside the spin range.
    pub spin: usize,
    /// Rows outside the sector.
    pub sector: usize,
    /// Rows not computed (NaN rates): a value or a rate no model gives.
    pub not_computed: usize,
    /// Rows whose optional input is outside its calibrated range.
    pub aux: usize,
}

impl Counts {
    /// Counts a row's flags.
    fn tally(&mut self, f: EnvelopeFlags) {
        self.outside += usize::from(!f.in_envelope());
        self.tilt += usize::from(f.contains(EnvelopeFlags::TILT));
        self.spin += usize::from(f.contains(EnvelopeFlags::SPIN));
        self.sector += usize::from(f.contains(EnvelopeFlags::SECTOR));
        self.not_computed +=
            usize::from(f.contains(EnvelopeFlags::NON_FINITE) || f.contains(EnvelopeFlags::RANGE));
        self.aux += usize::from(f.contains(EnvelopeFlags::AUX));
    }

    /// Adds another part's counts.
    pub(crate) fn add(&mut self, o: &Counts) {
        self.outside += o.outside;
        self.tilt += o.tilt;
        self.spin += o.spin;
        self.sector += o.sector;
        self.not_computed += o.not_computed;
        self.aux += o.aux;
    }
}

/// Where a part finds its inputs and what it carries (fixed for a run).
pub(crate) struct Layout<'a> {
    pub(crate) est: &'a (dyn RateEstimator + Sync),
    pub(crate) aux: Option<AuxColumns<'a>>,
    pub(crate) head: &'a TableHeader,
    pub(crate) ncols: usize,
    /// the columns of `INPUTS`
    pub(crate) idx: [usize; 5],
    /// the carried columns
    pub(crate) carried: &'a [usize],
    /// whether each column is carried
    pub(crate) mask: Vec<bool>,
    /// every column is carried, in order
    pub(crate) all_carried: bool,
}

/// The input of a part, in the reader's form.
#[derive(Clone, Copy)]
pub(crate) enum PartIn<'a> {
    /// Whole lines of a plain file.
    Plain(&'a str),
    /// CSV records.
    Records(&'a [RawRow]),
}

/// Why a part stopped.
pub(crate) enum Stop {
    /// The plain parser refuses the part (the record mode reads it and names the
    /// line and column).
    NotPlain,
    /// An error naming the file, line and column.
    Io(IoError),
}

impl From<IoError> for Stop {
    fn from(e: IoError) -> Self {
        Stop::Io(e)
    }
}

/// A part's output text, its row count and its counts.
pub(crate) struct Part {
    pub(crate) text: Vec<u8>,
    pub(crate) rows: usize,
    pub(crate) counts: Counts,
}

/// The rows of a part as the formatter copies their carried fields.
enum Lines<'a> {
    /// The lines of a plain part, each with whether its fields need no trimming.
    Plain(Vec<(&'a str, bool)>),
    /// The records.
    Records(&'a [RawRow]),
}

/// Parses, estimates (one batched call; row by row with the extended coupled model
/// when the telemetry has its optional inputs) and formats a part.
pub(crate) fn process(layout: &Layout<'_>, input: PartIn<'_>) -> Result<Part, Stop> {
    let (cols, lines) = match input {
        PartIn::Plain(text) => {
            let (cols, lines) = parse_plain(layout, text).ok_or(Stop::NotPlain)?;
            (cols, Lines::Plain(lines))
        }
        PartIn::Records(rows) => (parse_records(layout, rows)?, Lines::Records(rows)),
    };
    let m = cols[0].len();
    let mut omega_cx = vec![0.0; m];
    let mut omega_cy = vec![0.0; m];
    let mut flags = vec![EnvelopeFlags::IN; m];
    match (&lines, layout.aux) {
        (Lines::Records(rows), Some(a)) => estimate_aux(
            layout.head,
            a,
            &cols,
            rows,
            &mut omega_cx,
            &mut omega_cy,
            &mut flags,
        )?,
        _ => estimate_into(layout.est, &cols, &mut omega_cx, &mut omega_cy, &mut flags).map_err(
            |e| match &lines {
                Lines::Plain(_) => Stop::NotPlain,
                Lines::Records(rows) => Stop::Io(IoError::Csv {
                    path: layout.head.path.clone(),
                    line: rows[0].line(),
                    message: format!("estimating: {e}"),
                }),
            },
        )?,
    }
    let mut text = Vec::with_capacity(m * 96);
    let mut counts = Counts::default();
    for k in 0..m {
        // rows not computed carry NaN rates, flagged (the one envelope rule)
        match &lines {
            Lines::Plain(l) => carry_plain(layout, l[k], &mut text),
            Lines::Records(rows) => {
                for &i in layout.carried {
                    push_field(&mut text, rows[k].field(i));
                    text.push(b',');
                }
            }
        }
        push_f64(&mut text, omega_cx[k]);
        text.push(b',');
        push_f64(&mut text, omega_cy[k]);
        let f = flags[k];
        text.extend_from_slice(if f.in_envelope() {
            b",true\n"
        } else {
            b",false\n"
        });
        counts.tally(f);
    }
    Ok(Part {
        text,
        rows: m,
        counts,
    })
}

type Columns = [Vec<f64>; 5];

/// The telemetry columns of plain lines and the lines; `None` for anything the
/// record mode would refuse or read otherwise (a field count, a bad number).
fn parse_plain<'t>(layout: &Layout<'_>, text: &'t str) -> Option<(Columns, Vec<(&'t str, bool)>)> {
    let cap = text.len() / 64 + 1;
    let mut cols: Columns = std::array::from_fn(|_| Vec::with_capacity(cap));
    let mut lines = Vec::with_capacity(cap);
    let mut rows = PlainRows::new(text);
    let mut fields = Vec::with_capacity(layout.ncols);
    while let Some(row) = rows.next_row(layout.ncols, &mut fields) {
        let row = row?;
        for (col, &i) in cols.iter_mut().zip(&layout.idx) {
            col.push(gyrowheel_io::parse_finite(fields[i]).ok()?);
        }
        lines.push((row.line, row.untrimmed));
    }
    Some((cols, lines))
}

/// The telemetry columns of records; a bad value names its file, line and column.
fn parse_records(layout: &Layout<'_>, rows: &[RawRow]) -> Result<Columns, IoError> {
    let mut cols: Columns = std::array::from_fn(|_| Vec::with_capacity(rows.len()));
    for r in rows {
        for (col, &i) in cols.iter_mut().zip(&layout.idx) {
            col.push(layout.head.f64_at(r, i)?);
        }
    }
    Ok(cols)
}

/// The carried fields of a plain line, each followed by a comma: the line itself when
/// every column is carried and nothing needs trimming (the same bytes).
fn carry_plain(layout: &Layout<'_>, (line, untrimmed): (&str, bool), out: &mut Vec<u8>) {
    if layout.all_carried && untrimmed {
        out.extend_from_slice(line.as_bytes());
        out.push(b',');
    } else {
        for (f, &keep) in line.split(',').zip(&layout.mask) {
            if keep {
                out.extend_from_slice(f.trim_ascii().as_bytes());
                out.push(b',');
            }
        }
    }
}

/// One batched estimate of the telemetry columns (phi_x, phi_y, omega_s, i_x, i_y).
pub(crate) fn estimate_into(
    est: &(dyn RateEstimator + Sync),
    cols: &[Vec<f64>; 5],
    omega_cx: &mut [f64],
    omega_cy: &mut [f64],
    flags: &mut [EnvelopeFlags],
) -> Result<(), gyrowheel_estimator::BatchError> {
    est.estimate_columns(
        TelemetryColumns {
            phi_x: &cols[0],
            phi_y: &cols[1],
            omega_s: &cols[2],
            i_x: &cols[3],
            i_y: &cols[4],
        },
        RateColumns {
            omega_cx,
            omega_cy,
            flags,
        },
    )
}

/// Row by row with the extended coupled model and the telemetry's optional inputs.
fn estimate_aux(
    head: &TableHeader,
    a: AuxColumns<'_>,
    cols: &Columns,
    rows: &[RawRow],
    omega_cx: &mut [f64],
    omega_cy: &mut [f64],
    flags: &mut [EnvelopeFlags],
) -> Result<(), IoError> {
    for (k, r) in rows.iter().enumerate() {
        let ar = AuxRates {
            omega_z: a.omega_z.map(|i| head.f64_at(r, i)).transpose()?,
            omega_dot: match a.omega_dot {
                Some([i, j]) => Some([head.f64_at(r, i)?, head.f64_at(r, j)?]),
                None => None,
            },
        };
        let t = Telemetry {
            phi_x: cols[0][k],
            phi_y: cols[1][k],
            omega_s: cols[2][k],
            i_x: cols[3][k],
            i_y: cols[4][k],
        };
        // The terms were checked against the columns when the job was opened.
        let e = a.est.estimate_with(&t, &ar).map_err(|e| IoError::Csv {
            path: head.path.clone(),
            line: r.line(),
            message: format!("estimating: {e}"),
        })?;
        omega_cx[k] = e.omega_cx;
        omega_cy[k] = e.omega_cy;
        flags[k] = e.flags;
    }
    Ok(())
}
