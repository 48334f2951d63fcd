//! `cargo xtask estimate --model M --input T --output O`: the spacecraft rates from
//! telemetry, with the paper's estimator (Eq. 28, kind `paper-eq28`, see
//! docs/estimator.md) or the coupled one (kind `coupled-second-order`),
//! chosen by the model file's `kind`.
//!
//! Reads telemetry columns `phi_x, phi_y, omega_s, i_x, i_y` (rad, rad/s, A; any order,
//! extra columns carried through), and for a coupled model with the terms, the optional
//! inputs `omega_cz` (rad/s, from another sensor) and `omega_dot_cx, omega_dot_cy`
//! (rad/s², e.g. the commanded acceleration); writes every input column in order, then
//! `omega_cx, omega_cy` (rad/s) and `in_envelope`. Input columns already named like an
//! output column are replaced (not duplicated). Rows outside the model's envelope are
//! computed and flagged `in_envelope = false`, never silently extrapolated. On any
//! error: a message naming the file (and line and column), a non-zero exit, and no
//! output file.
use anyhow::Result;
use gyrowheel_estimator::coupled::file::{CoupledModel, KIND_COUPLED};
use gyrowheel_estimator::coupled::{AuxRates, ExtendedCoupled};
use gyrowheel_estimator::model::KIND_PAPER;
use gyrowheel_estimator::{
    load_estimator, parse_header, EnvelopeFlags, RateColumns, RateEstimator, Telemetry,
    TelemetryColumns,
};
use gyrowheel_io::stream::{push_f64, push_field};
use gyrowheel_io::{IoError, Provenance, RawRow, StreamWriter, TableHeader, TableReader};
use rayon::prelude::*;
use std::path::PathBuf;

/// Arguments of `cargo xtask estimate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model file (RON) written by `cargo xtask train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Telemetry (CSV): phi_x, phi_y (rad), omega_s (rad/s), i_x, i_y (A).
    #[arg(long)]
    pub input: PathBuf,
    /// Output CSV: the input columns, then omega_cx, omega_cy (rad/s), in_envelope.
    #[arg(long)]
    pub output: PathBuf,
}

const INPUTS: [&str; 5] = ["phi_x", "phi_y", "omega_s", "i_x", "i_y"];
const OUTPUTS: [&str; 3] = ["omega_cx", "omega_cy", "in_envelope"];
/// Optional inputs of the extended coupled model: ω_cz, ω̇_cx, ω̇_cy.
const AUX: [&str; 3] = ["omega_cz", "omega_dot_cx", "omega_dot_cy"];

/// The extended coupled estimator and where its optional inputs are in the telemetry.
#[derive(Clone, Copy)]
struct AuxColumns<'a> {
    est: &'a ExtendedCoupled,
    omega_z: Option<usize>,
    omega_dot: Option<[usize; 2]>,
}

/// A loaded model of either kind, with what the provenance records of it.
struct Loaded {
    estimator: Box<dyn RateEstimator + Send + Sync>,
    /// The coupled model with its ω_cz and ω̇_c terms (coupled kind only).
    extended: Option<Box<ExtendedCoupled>>,
    envelope: gyrowheel_estimator::model::Envelope,
    info: serde_json::Value,
}

/// Loads a model file of kind `paper-eq28` (the paper's Eq. 28) or
/// `coupled-second-order`, dispatching on its `kind`.
fn load_any(path: &std::path::Path) -> Result<Loaded> {
    let text = gyrowheel_estimator::load::read_text(path)?;
    let header = parse_header(path, &text)?;
    if header.kind == KIND_COUPLED {
        let (m, est) = CoupledModel::load(path)?;
        let ext = m.compile_extended(path)?;
        return Ok(Loaded {
            estimator: est,
            envelope: m.envelope,
            info: serde_json::json!({
                "kind": m.kind,
                "format_version": m.format_version,
                "producer": m.producer,
                "data": m.data,
                "method": "coupled second-order current model, inverted for (omega_cx, omega_cy)",
                "omega_z_terms": ext.has_omega_z_terms(),
                "rate_derivative_term": ext.has_rate_derivative_term(),
            }),
            extended: Some(ext),
        });
    }
    // the paper's kind, or an error naming the unknown kind
    let loaded = load_estimator(path)?;
    let m = &loaded.model;
    debug_assert_eq!(m.kind, KIND_PAPER);
    Ok(Loaded {
        envelope: m.envelope,
        info: serde_json::json!({
            "kind": m.kind,
            "format_version": m.format_version,
            "producer": m.producer,
            "seed": m.seed,
            "data": m.data,
            "n_hidden": loaded.estimator.n_hidden(),
            "method": "Zhao et al. 2017 Eq. (28): omega_cx = -k_ty*i_y - delta_rex, omega_cy = k_tx*i_x - delta_rey, networks of Eq. (26)",
        }),
        estimator: Box::new(loaded.estimator),
        extended: None,
    })
}

/// Rows read, estimated and written per step (constant memory whatever the file).
pub const CHUNK_ROWS: usize = 1 << 14;
/// Rows per parallel task within a step.
const PART_ROWS: usize = 1 << 11;

/// Rows outside the envelope, by tilt, spin, sector, aux input; rows not computed (NaN
/// rates, flagged `NON_FINITE` or `RANGE`).
const N_COUNTS: usize = 6;
type Counts = [usize; N_COUNTS];

/// Counts a row's flags.
fn tally(counts: &mut Counts, f: EnvelopeFlags) {
    counts[0] += usize::from(!f.in_envelope());
    counts[1] += usize::from(f.contains(EnvelopeFlags::TILT));
    counts[2] += usize::from(f.contains(EnvelopeFlags::SPIN));
    counts[3] += usize::from(f.contains(EnvelopeFlags::SECTOR));
    counts[4] +=
        usize::from(f.contains(EnvelopeFlags::NON_FINITE) || f.contains(EnvelopeFlags::RANGE));
    counts[5] += usize::from(f.contains(EnvelopeFlags::AUX));
}

/// The summary line of a run.
fn summary(total: usize, output: &std::path::Path, c: &Counts) -> String {
    let mut s = format!(
        "estimate: {total} rows -> {} ({} outside the envelope: tilt {}, spin {}, sector {}",
        output.display(),
        c[0],
        c[1],
        c[2],
        c[3],
    );
    if c[5] > 0 {
        s += &format!(", aux input outside its calibrated range {}", c[5]);
    }
    s.push(')');
    if c[4] > 0 {
        s += &format!(
            "; {} row(s) not computed (NaN rates, in_envelope false): a value or a rate no model gives (docs/robustness.md, \"One envelope rule\")",
            c[4]
        );
    }
    s
}

/// What a part of a chunk gives: its text, its envelope counts, or the first error.
struct Part {
    text: Vec<u8>,
    counts: Counts,
}

pub fn run(args: Args) -> Result<()> {
    match run_plain(&args, PLAIN_BLOCK) {
        Some(r) => r,
        None => run_chunked(args, CHUNK_ROWS),
    }
}

/// Bytes read per block on the plain path (constant memory whatever the file).
const PLAIN_BLOCK: usize = 1 << 21;
/// Bytes per parallel task within a block.
const PLAIN_PART: usize = 1 << 16;
/// The plain path writes its output to the disk every this many bytes, on the writer
/// thread, so that the final sync has little left.
const PLAIN_SYNC: u64 = 32 << 20;

/// What the plain path sends its writer: the texts of a block's parts, rows, counts.
type Batch = Vec<(Vec<u8>, usize, Counts)>;

/// The command on a plain file (no quotes, no lone carriage returns, UTF-8: see
/// `gyrowheel_io::plain`), in blocks of whole lines: a reader thread, the parts of a
/// block estimated in parallel, a writer thread. Its output is byte for byte that of
/// [`run_chunked`] (the same parser, the same batched estimate per row, the same
/// number text); on anything else (a file that is not plain, a bad row, any error)
/// it leaves nothing and says `None`, and [`run_chunked`] does the work again from the
/// start, giving its exact output or error. Only the last step's error, putting the
/// output in place, is its own (the same as the chunked path's there).
fn run_plain(args: &Args, block: usize) -> Option<Result<()>> {
    gyrowheel_io::check_distinct(
        &[("--model", &args.model), ("--input", &args.input)],
        &[("--output", &args.output)],
    )
    .ok()?;
    let _ = gyrowheel_io::install_interrupt_cleanup();
    let loaded = load_any(&args.model).ok()?;
    let head = TableReader::open(&args.input).ok()?.header().clone();
    if AUX.iter().any(|c| head.index_of(c).is_some()) {
        return None;
    }
    let idx: Vec<usize> = INPUTS
        .iter()
        .map(|c| head.require(c))
        .collect::<Result<_, _>>()
        .ok()?;
    let ncols = head.headers.len();
    let carried = head.extra_columns(&OUTPUTS);
    let mask: Vec<bool> = (0..ncols).map(|i| carried.contains(&i)).collect();
    let all_carried = carried.len() == ncols;
    let replaced: Vec<&str> = head
        .headers
        .iter()
        .map(String::as_str)
        .filter(|h| OUTPUTS.contains(h))
        .collect();
    let mut header: Vec<String> = carried.iter().map(|&i| head.headers[i].clone()).collect();
    header.extend(OUTPUTS.map(String::from));
    let mut blocks = gyrowheel_io::plain::PlainBlocks::open(&head, block).ok()??;
    let mut w = StreamWriter::create(&args.output, &header).ok()?;
    w.sync_every(PLAIN_SYNC);
    let est: &(dyn RateEstimator + Sync) = &*loaded.estimator;
    let layout = PlainLayout {
        ncols,
        idx: &idx,
        mask: &mask,
        all_carried,
    };

    let (w, total, counts) = std::thread::scope(|s| {
        let (block_tx, block_rx) = std::sync::mpsc::sync_channel::<Option<Vec<u8>>>(2);
        let (batch_tx, batch_rx) = std::sync::mpsc::sync_channel::<Batch>(2);
        // reader: blocks of whole lines; None when not plain or unreadable
        s.spawn(move || loop {
            let mut buf = Vec::new();
            let msg = match blocks.next_block(&mut buf) {
                Ok(Some(true)) => Some(buf),
                Ok(Some(false)) => break,
                _ => None,
            };
            let stop = msg.is_none();
            if block_tx.send(msg).is_err() || stop {
                break;
            }
        });
        // writer: the texts in order; the writer back, or None on a write error
        let writer = s.spawn(move || -> Option<(StreamWriter, usize, Counts)> {
            let mut total = 0usize;
            let mut counts = [0usize; N_COUNTS];
            while let Ok(batch) = batch_rx.recv() {
                for (text, rows, c) in batch {
                    w.write_text(&text, 0).ok()?;
                    total += rows;
                    for (a, b) in counts.iter_mut().zip(c) {
                        *a += b;
                    }
                }
            }
            Some((w, total, counts))
        });
        let mut ok = true;
        while let Ok(msg) = block_rx.recv() {
            let Some(buf) = msg else {
                ok = false;
                break;
            };
            let Ok(text) = std::str::from_utf8(&buf) else {
                ok = false;
                break;
            };
            let parts: Option<Batch> = split_parts(text, PLAIN_PART)
                .par_iter()
                .map(|part| estimate_plain_part(est, &layout, part))
                .collect();
            if parts.is_none_or(|b| batch_tx.send(b).is_err()) {
                ok = false;
                break;
            }
        }
        drop(block_rx);
        drop(batch_tx);
        let r = writer.join().ok().flatten();
        if ok {
            r
        } else {
            None
        }
    })?;
    if total == 0 {
        return None;
    }

    let outside = counts[0];
    let env = &loaded.envelope;
    let provenance = provenance(args, &loaded, env, total, outside);
    if !replaced.is_empty() {
        eprintln!(
            "estimate: input column(s) {} replaced by the estimate",
            replaced.join(", ")
        );
    }
    if let Err(e) = w.finish(&provenance) {
        return Some(Err(e.into()));
    }
    eprintln!("{}", summary(total, &args.output, &counts));
    Some(Ok(()))
}

/// Where the plain path finds its inputs and what it carries.
struct PlainLayout<'a> {
    ncols: usize,
    /// the columns of `INPUTS`
    idx: &'a [usize],
    /// the carried columns
    mask: &'a [bool],
    /// every column is carried, in order
    all_carried: bool,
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
            memchr_newline(&b[start + part..]).map_or(b.len(), |p| start + part + p + 1)
        };
        out.push(&text[start..end]);
        start = end;
    }
    out
}

fn memchr_newline(b: &[u8]) -> Option<usize> {
    b.iter().position(|&c| c == b'\n')
}

/// Parses, estimates (one batched call) and formats the rows of a plain part, as
/// [`estimate_part`] does; `None` on anything that part would refuse.
fn estimate_plain_part(
    est: &(dyn RateEstimator + Sync),
    layout: &PlainLayout<'_>,
    text: &str,
) -> Option<(Vec<u8>, usize, Counts)> {
    let cap = text.len() / 64 + 1;
    let mut cols: [Vec<f64>; 5] = std::array::from_fn(|_| Vec::with_capacity(cap));
    let mut lines: Vec<(&str, bool)> = Vec::with_capacity(cap);
    let mut rows = gyrowheel_io::plain::PlainRows::new(text);
    let mut fields = Vec::with_capacity(layout.ncols);
    while let Some(row) = rows.next_row(layout.ncols, &mut fields) {
        let row = row?;
        for (col, &i) in cols.iter_mut().zip(layout.idx) {
            col.push(gyrowheel_io::parse_finite(fields[i]).ok()?);
        }
        lines.push((row.line, row.untrimmed));
    }
    let m = lines.len();
    let mut omega_cx = vec![0.0; m];
    let mut omega_cy = vec![0.0; m];
    let mut flags = vec![EnvelopeFlags::IN; m];
    estimate_into(est, &cols, &mut omega_cx, &mut omega_cy, &mut flags).ok()?;
    let mut out = Vec::with_capacity(text.len() + m * 48);
    let mut counts = [0usize; N_COUNTS];
    for (k, &(line, untrimmed)) in lines.iter().enumerate() {
        // rows not computed carry NaN rates, flagged (the one envelope rule)
        let (cx, cy) = (omega_cx[k], omega_cy[k]);
        if layout.all_carried && untrimmed {
            out.extend_from_slice(line.as_bytes());
            out.push(b',');
        } else {
            for (f, &keep) in line.split(',').zip(layout.mask) {
                if keep {
                    out.extend_from_slice(f.trim_ascii().as_bytes());
                    out.push(b',');
                }
            }
        }
        push_f64(&mut out, cx);
        out.push(b',');
        push_f64(&mut out, cy);
        let f = flags[k];
        out.extend_from_slice(if f.in_envelope() {
            b",true\n"
        } else {
            b",false\n"
        });
        tally(&mut counts, f);
    }
    Some((out, m, counts))
}

/// The provenance of an estimate run.
fn provenance(
    args: &Args,
    loaded: &Loaded,
    env: &gyrowheel_estimator::model::Envelope,
    total: usize,
    outside: usize,
) -> Provenance {
    Provenance {
        tool: "cargo xtask estimate".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: None,
        inputs: vec![
            args.model.display().to_string(),
            args.input.display().to_string(),
        ],
        config: serde_json::json!({
            "model": loaded.info,
            "envelope": {
                "tilt_max": env.tilt_max,
                "spin_min": env.spin_min,
                "spin_max": env.spin_max,
                "lambda_min": env.lambda_min,
                "lambda_max": env.lambda_max,
                "angle_tol": gyrowheel_estimator::ANGLE_TOL,
                "spin_rel_tol": gyrowheel_estimator::SPIN_REL_TOL,
            },
            "fused_multiply_add": gyrowheel_estimator::tanh::FUSED,
            "rows": total,
            "rows_outside_envelope": outside,
        }),
    }
}

/// The command, reading, estimating and writing `chunk_rows` rows at a time; rows stay
/// in order and every bit of the output is that of one batched estimate per row.
pub fn run_chunked(args: Args, chunk_rows: usize) -> Result<()> {
    gyrowheel_io::check_distinct(
        &[("--model", &args.model), ("--input", &args.input)],
        &[("--output", &args.output)],
    )?;
    let _ = gyrowheel_io::install_interrupt_cleanup();
    let loaded = load_any(&args.model)?;
    let mut reader = TableReader::open(&args.input)?;
    let head = reader.header().clone();
    let idx: Vec<usize> = INPUTS
        .iter()
        .map(|c| head.require(c))
        .collect::<Result<_, _>>()?;
    let aux = aux_columns(&args, &loaded, &head)?;

    // every input column in order, except ones named like an output (replaced)
    let carried = head.extra_columns(&OUTPUTS);
    let replaced: Vec<&str> = head
        .headers
        .iter()
        .map(String::as_str)
        .filter(|h| OUTPUTS.contains(h))
        .collect();
    let mut header: Vec<String> = carried.iter().map(|&i| head.headers[i].clone()).collect();
    header.extend(OUTPUTS.map(String::from));

    let mut first: Vec<RawRow> = Vec::new();
    let n0 = reader.read_chunk(&mut first, chunk_rows)?;
    if n0 == 0 {
        return Err(IoError::NoRows {
            path: args.input.clone(),
        }
        .into());
    }
    if !replaced.is_empty() {
        eprintln!(
            "estimate: input column(s) {} replaced by the estimate",
            replaced.join(", ")
        );
    }
    let mut w = StreamWriter::create(&args.output, &header)?;
    let est: &(dyn RateEstimator + Sync) = &*loaded.estimator;
    let mut total = 0usize;
    // outside, tilt, spin, sector
    let mut counts = [0usize; N_COUNTS];
    // The next chunk is read on its own thread while this one is estimated and
    // written; two chunk buffers go round.
    std::thread::scope(|s| -> Result<()> {
        let (full_tx, full_rx) =
            std::sync::mpsc::sync_channel::<Result<(Vec<RawRow>, usize), IoError>>(1);
        let (empty_tx, empty_rx) = std::sync::mpsc::channel::<Vec<RawRow>>();
        empty_tx.send(Vec::new()).ok();
        s.spawn(move || {
            while let Ok(mut buf) = empty_rx.recv() {
                let r = reader.read_chunk(&mut buf, chunk_rows);
                let done = !matches!(r, Ok(n) if n > 0);
                if full_tx.send(r.map(|n| (buf, n))).is_err() || done {
                    break;
                }
            }
        });
        let mut chunk = first;
        let mut n = n0;
        loop {
            let parts: Vec<Result<Part, IoError>> = chunk[..n]
                .par_chunks(PART_ROWS)
                .map(|rows| estimate_part(est, aux, &head, &idx, &carried, rows))
                .collect();
            for p in parts {
                let p = p?;
                w.write_text(&p.text, 0)?;
                for (c, k) in counts.iter_mut().zip(p.counts) {
                    *c += k;
                }
            }
            total += n;
            let (next, m) = match full_rx.recv() {
                Ok(r) => r?,
                Err(_) => break,
            };
            if m == 0 {
                break;
            }
            empty_tx.send(chunk).ok();
            chunk = next;
            n = m;
        }
        Ok(())
    })?;

    let outside = counts[0];
    let provenance = provenance(&args, &loaded, &loaded.envelope, total, outside);
    w.finish(&provenance)?;
    eprintln!("{}", summary(total, &args.output, &counts));
    Ok(())
}

/// The optional inputs of the telemetry, checked against the model: both ω̇ columns or
/// neither, and a coupled model with the terms of every one given.
fn aux_columns<'a>(
    args: &Args,
    loaded: &'a Loaded,
    head: &TableHeader,
) -> Result<Option<AuxColumns<'a>>> {
    let [z, dx, dy] = AUX.map(|c| head.index_of(c));
    if z.is_none() && dx.is_none() && dy.is_none() {
        return Ok(None);
    }
    let given: Vec<&str> = AUX
        .iter()
        .zip([z, dx, dy])
        .filter(|(_, i)| i.is_some())
        .map(|(c, _)| *c)
        .collect();
    let Some(est) = loaded.extended.as_deref() else {
        anyhow::bail!(
            "{}: column(s) {} are inputs of the coupled model only; {} is a model of kind `{KIND_PAPER}`",
            args.input.display(),
            given.join(", "),
            args.model.display()
        );
    };
    let omega_dot = match (dx, dy) {
        (Some(a), Some(b)) => Some([a, b]),
        (None, None) => None,
        (Some(_), None) | (None, Some(_)) => anyhow::bail!(
            "{}: the angular acceleration needs both columns omega_dot_cx and omega_dot_cy (rad/s²); only {} is present",
            args.input.display(),
            if dx.is_some() { "omega_dot_cx" } else { "omega_dot_cy" }
        ),
    };
    if z.is_some() && !est.has_omega_z_terms() {
        anyhow::bail!(
            "{}: column omega_cz is given, but the coupled model {} has no omega_cz terms (calibrate it with omega_z tests)",
            args.input.display(),
            args.model.display()
        );
    }
    if omega_dot.is_some() && !est.has_rate_derivative_term() {
        anyhow::bail!(
            "{}: columns omega_dot_cx, omega_dot_cy are given, but the coupled model {} has no omega-dot term (calibrate it with ramp tests)",
            args.input.display(),
            args.model.display()
        );
    }
    eprintln!(
        "estimate: using {} (the coupled model's extension terms)",
        given.join(", ")
    );
    let lim = est.aux_limits();
    let unranged: Vec<&str> = [
        (z.is_some() && lim.omega_z_max.is_none(), "omega_cz"),
        (
            omega_dot.is_some() && lim.omega_dot_max.is_none(),
            "omega_dot_cx, omega_dot_cy",
        ),
    ]
    .into_iter()
    .filter(|(b, _)| *b)
    .map(|(_, c)| c)
    .collect();
    if !unranged.is_empty() {
        eprintln!(
            "estimate: the model {} records no calibrated range for {} (a file from before the range was stored): every row flagged in_envelope = false",
            args.model.display(),
            unranged.join(" and ")
        );
    }
    Ok(Some(AuxColumns {
        est,
        omega_z: z,
        omega_dot,
    }))
}

/// One batched estimate of the telemetry columns (phi_x, phi_y, omega_s, i_x, i_y).
fn estimate_into(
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

/// Parses, estimates (one batched call; row by row with the extended coupled model
/// when the telemetry has its optional inputs) and formats a run of rows.
fn estimate_part(
    est: &(dyn RateEstimator + Sync),
    aux: Option<AuxColumns<'_>>,
    head: &TableHeader,
    idx: &[usize],
    carried: &[usize],
    rows: &[RawRow],
) -> Result<Part, IoError> {
    let m = rows.len();
    let mut cols: [Vec<f64>; 5] = std::array::from_fn(|_| Vec::with_capacity(m));
    for r in rows {
        for (col, &i) in cols.iter_mut().zip(idx) {
            col.push(head.f64_at(r, i)?);
        }
    }
    let mut omega_cx = vec![0.0; m];
    let mut omega_cy = vec![0.0; m];
    let mut flags = vec![EnvelopeFlags::IN; m];
    if let Some(a) = aux {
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
            // The terms were checked against the columns in `aux_columns`.
            let e = a.est.estimate_with(&t, &ar).map_err(|e| IoError::Csv {
                path: head.path.clone(),
                line: r.line(),
                message: format!("estimating: {e}"),
            })?;
            omega_cx[k] = e.omega_cx;
            omega_cy[k] = e.omega_cy;
            flags[k] = e.flags;
        }
    } else {
        estimate_into(est, &cols, &mut omega_cx, &mut omega_cy, &mut flags).map_err(|e| {
            IoError::Csv {
                path: head.path.clone(),
                line: rows[0].line(),
                message: format!("estimating: {e}"),
            }
        })?;
    }
    let mut text = Vec::with_capacity(m * 96);
    let mut counts = [0usize; N_COUNTS];
    for (k, r) in rows.iter().enumerate() {
        // rows not computed carry NaN rates, flagged (the one envelope rule)
        for &i in carried {
            push_field(&mut text, r.field(i));
            text.push(b',');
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
        tally(&mut counts, f);
    }
    Ok(Part { text, counts })
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context as _;
    use gyrowheel_estimator::synthetic::synthetic_model;
    use gyrowheel_estimator::{PaperEstimator, Telemetry};
    use gyrowheel_io::{Cell, Table, TableWriter};

    /// The implementation before streaming (the whole file in memory), kept to check
    /// the streamed output against it bit for bit.
    fn run_in_memory(args: Args) -> Result<()> {
        let loaded = load_any(&args.model)?;
        let table = Table::read(&args.input)?;
        table.require_rows()?;
        let cols: Vec<Vec<f64>> = INPUTS
            .iter()
            .map(|c| table.f64_column(c))
            .collect::<Result<_, _>>()?;
        let n = table.len();
        let mut omega_cx = vec![0.0; n];
        let mut omega_cy = vec![0.0; n];
        let mut flags = vec![EnvelopeFlags::IN; n];
        loaded
            .estimator
            .estimate_columns(
                TelemetryColumns {
                    phi_x: &cols[0],
                    phi_y: &cols[1],
                    omega_s: &cols[2],
                    i_x: &cols[3],
                    i_y: &cols[4],
                },
                RateColumns {
                    omega_cx: &mut omega_cx,
                    omega_cy: &mut omega_cy,
                    flags: &mut flags,
                },
            )
            .context("estimating")?;

        // every input column in order, except ones named like an output (replaced)
        let carried = table.extra_columns(&OUTPUTS);
        let replaced: Vec<&str> = table
            .headers
            .iter()
            .map(String::as_str)
            .filter(|h| OUTPUTS.contains(h))
            .collect();
        if !replaced.is_empty() {
            eprintln!(
                "estimate: input column(s) {} replaced by the estimate",
                replaced.join(", ")
            );
        }
        let mut header: Vec<String> = carried.iter().map(|&i| table.headers[i].clone()).collect();
        header.extend(OUTPUTS.map(String::from));
        let mut w = TableWriter::new(&header);
        for r in 0..n {
            let mut cells: Vec<Cell<'_>> =
                carried.iter().map(|&i| Cell::S(table.cell(r, i))).collect();
            cells.push(Cell::F(omega_cx[r]));
            cells.push(Cell::F(omega_cy[r]));
            cells.push(Cell::B(flags[r].in_envelope()));
            w.push(&cells);
        }
        w.write(&args.output)?;

        let count = |f: EnvelopeFlags| flags.iter().filter(|x| x.contains(f)).count();
        let outside = flags.iter().filter(|x| !x.in_envelope()).count();
        super::provenance(&args, &loaded, &loaded.envelope, n, outside)
            .write_for(&args.output)
            .context("writing the provenance sidecar")?;
        eprintln!(
            "estimate: {n} rows -> {} ({outside} outside the envelope: tilt {}, spin {}, sector {})",
            args.output.display(),
            count(EnvelopeFlags::TILT),
            count(EnvelopeFlags::SPIN),
            count(EnvelopeFlags::SECTOR),
        );
        Ok(())
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("xtask-estimate-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn write_model(d: &std::path::Path) -> (PathBuf, PaperEstimator) {
        let m = synthetic_model(5, 10);
        let p = d.join("model.ron");
        std::fs::write(
            &p,
            ron::ser::to_string_pretty(&m, Default::default()).unwrap(),
        )
        .unwrap();
        (p, PaperEstimator::from_model(&m).unwrap())
    }

    #[test]
    fn estimates_carry_columns_and_flag_envelope() {
        let d = dir("ok");
        let (model, est) = write_model(&d);
        let input = d.join("tel.csv");
        std::fs::write(
            &input,
            "note,i_y,phi_x,phi_y,omega_s,i_x,omega_cx\n\
             a,-0.002,0.01,0.02,157.08,0.001,1.5\n\
             \"b,c\",0.003,-0.05,0.0,157.08,0.001,2.5\n\
             d,0,0.0,0.0,100,0,3.5\n",
        )
        .unwrap();
        let output = d.join("out.csv");
        run(Args {
            model,
            input,
            output: output.clone(),
        })
        .unwrap();
        let t = Table::read(&output).unwrap();
        assert_eq!(
            t.headers,
            [
                "note",
                "i_y",
                "phi_x",
                "phi_y",
                "omega_s",
                "i_x",
                "omega_cx",
                "omega_cy",
                "in_envelope"
            ]
        );
        assert_eq!(t.str_column("note").unwrap(), ["a", "b,c", "d"]);
        assert_eq!(
            t.str_column("in_envelope").unwrap(),
            ["true", "false", "false"]
        );
        let cx = t.f64_column("omega_cx").unwrap();
        let cy = t.f64_column("omega_cy").unwrap();
        let rows = [
            (0.01, 0.02, 157.08, 0.001, -0.002),
            (-0.05, 0.0, 157.08, 0.001, 0.003),
            (0.0, 0.0, 100.0, 0.0, 0.0),
        ];
        for (k, &(phi_x, phi_y, omega_s, i_x, i_y)) in rows.iter().enumerate() {
            let e = est.estimate(&Telemetry {
                phi_x,
                phi_y,
                omega_s,
                i_x,
                i_y,
            });
            assert_eq!(cx[k].to_bits(), e.omega_cx.to_bits());
            assert_eq!(cy[k].to_bits(), e.omega_cy.to_bits());
        }
        assert!(Provenance::sidecar_path(&output).exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn errors_leave_no_output() {
        let d = dir("bad");
        let (model, _) = write_model(&d);
        let output = d.join("out.csv");
        let input = d.join("tel.csv");
        std::fs::write(&input, "phi_x,phi_y,omega_s,i_x\n0.01,0.02,157.08,0.001\n").unwrap();
        let e = run(Args {
            model: model.clone(),
            input: input.clone(),
            output: output.clone(),
        })
        .unwrap_err();
        assert!(e.to_string().contains("i_y"), "{e}");
        std::fs::write(
            &input,
            "phi_x,phi_y,omega_s,i_x,i_y\n0.01,0.02,157.08,0.001,nan\n",
        )
        .unwrap();
        let e = run(Args {
            model: model.clone(),
            input: input.clone(),
            output: output.clone(),
        })
        .unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let bad = d.join("bad.ron");
        std::fs::write(&bad, "(format_version: 1, kind: \"paper-eq28\"").unwrap();
        let e = run(Args {
            model: bad,
            input,
            output: output.clone(),
        })
        .unwrap_err();
        assert!(e.to_string().contains("bad.ron:1:"), "{e}");
        assert!(!output.exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A coupled model whose currents are the rates (i = ω): the command
    /// dispatches on the kind and inverts it.
    #[test]
    fn coupled_kind_is_dispatched() {
        let d = dir("coupled");
        let names = gyrowheel_estimator::coupled::COEF_NAMES;
        let surfaces: Vec<String> = names
            .iter()
            .map(|n| {
                let v = if *n == "a_xx" || *n == "a_yy" {
                    1.0
                } else {
                    0.0
                };
                format!("(name: \"{n}\", coef: [{v:?}], residual_max: 0.0, value_max: 1.0)")
            })
            .collect();
        let text = format!(
            "(format_version: 1, kind: \"{KIND_COUPLED}\", producer: \"test\", data: \"\", settings: {{}}, \
             envelope: (tilt_max: 0.07, spin_min: 130.0, spin_max: 190.0, lambda_min: 0.0, lambda_max: 6.283185307179586), \
             deg_xy: 0, deg_z: 0, tilt_max: 0.07, spin_mid: 160.0, spin_half: 30.0, kappa: 0.0, surfaces: [{}])",
            surfaces.join(", ")
        );
        let model = d.join("coupled.ron");
        std::fs::write(&model, text).unwrap();
        let input = d.join("tel.csv");
        std::fs::write(
            &input,
            "phi_x,phi_y,omega_s,i_x,i_y\n0.01,-0.02,150,1e-4,-2e-4\n",
        )
        .unwrap();
        let output = d.join("out.csv");
        run(Args {
            model,
            input,
            output: output.clone(),
        })
        .unwrap();
        let t = Table::read(&output).unwrap();
        let cx = t.f64_column("omega_cx").unwrap()[0];
        let cy = t.f64_column("omega_cy").unwrap()[0];
        assert!(
            (cx - 1e-4).abs() < 1e-12 && (cy + 2e-4).abs() < 1e-12,
            "{cx} {cy}"
        );
        assert_eq!(t.str_column("in_envelope").unwrap(), ["true"]);
        let _ = std::fs::remove_dir_all(&d);
    }

    /// The coupled model i = ω + (1.5 ω_cz, −0.5 ω_cz) + 0.07 ω̇ (constant ω_cz and ω̇_c
    /// surfaces): with the columns `omega_cz`, `omega_dot_cx`, `omega_dot_cy` the command
    /// removes those terms; without them it reads them as rate; refused cleanly when a
    /// column is missing its partner or the model lacks the terms.
    #[test]
    fn coupled_extension_columns_are_used() {
        let d = dir("coupled-ext");
        let surf = |names: &[&str], v: &dyn Fn(&str) -> f64| -> String {
            names
                .iter()
                .map(|n| {
                    format!(
                        "(name: \"{n}\", coef: [{:?}], residual_max: 0.0, value_max: 1.0)",
                        v(n)
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let base = surf(&gyrowheel_estimator::coupled::COEF_NAMES, &|n| {
            f64::from(u8::from(n == "a_xx" || n == "a_yy"))
        });
        let ext = gyrowheel_estimator::coupled::EXT_NAMES;
        let z = surf(&ext[..8], &|n| match n {
            "a_xz" => 1.5,
            "a_yz" => -0.5,
            _ => 0.0,
        });
        let dd = surf(&ext[8..], &|n| {
            if n == "d_xx" || n == "d_yy" {
                0.07
            } else {
                0.0
            }
        });
        let head = format!(
            "(format_version: 1, kind: \"{KIND_COUPLED}\", producer: \"test\", data: \"\", settings: {{}}, \
             envelope: (tilt_max: 0.07, spin_min: 130.0, spin_max: 190.0, lambda_min: 0.0, lambda_max: 6.283185307179586), \
             deg_xy: 0, deg_z: 0, tilt_max: 0.07, spin_mid: 160.0, spin_half: 30.0, kappa: 0.0, surfaces: [{base}]"
        );
        let full = d.join("full.ron");
        std::fs::write(
            &full,
            format!("{head}, omega_z_surfaces: [{z}], rate_derivative_surfaces: [{dd}])"),
        )
        .unwrap();
        let plain = d.join("plain.ron");
        std::fs::write(&plain, format!("{head})")).unwrap();
        let (wx, wy, wz, ax, ay) = (1e-4, -2e-4, 0.03, 0.01, -0.02);
        let (ix, iy) = (wx + 1.5 * wz + 0.07 * ax, wy - 0.5 * wz + 0.07 * ay);
        let input = d.join("tel.csv");
        std::fs::write(
            &input,
            format!("phi_x,phi_y,omega_s,i_x,i_y,omega_cz,omega_dot_cx,omega_dot_cy\n0.01,-0.02,150,{ix:?},{iy:?},{wz:?},{ax:?},{ay:?}\n"),
        )
        .unwrap();
        let output = d.join("out.csv");
        run(Args {
            model: full.clone(),
            input: input.clone(),
            output: output.clone(),
        })
        .unwrap();
        let t = Table::read(&output).unwrap();
        let cx = t.f64_column("omega_cx").unwrap()[0];
        let cy = t.f64_column("omega_cy").unwrap()[0];
        assert!(
            (cx - wx).abs() < 1e-15 && (cy - wy).abs() < 1e-15,
            "{cx} {cy}"
        );
        assert_eq!(t.f64_column("omega_cz").unwrap(), [wz]);
        std::fs::remove_file(&output).unwrap();
        // a model without the terms: refused, naming the column and the model
        let e = run(Args {
            model: plain.clone(),
            input: input.clone(),
            output: output.clone(),
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("omega_cz") && e.contains("plain.ron"), "{e}");
        assert!(!output.exists());
        // half an acceleration: refused
        let half = d.join("half.csv");
        std::fs::write(
            &half,
            format!(
                "phi_x,phi_y,omega_s,i_x,i_y,omega_dot_cx\n0.01,-0.02,150,{ix:?},{iy:?},{ax:?}\n"
            ),
        )
        .unwrap();
        let e = run(Args {
            model: full.clone(),
            input: half,
            output: output.clone(),
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("omega_dot_cy"), "{e}");
        assert!(!output.exists());
        // a bad aux value names the line and the column
        let bad = d.join("bad.csv");
        std::fs::write(
            &bad,
            format!("phi_x,phi_y,omega_s,i_x,i_y,omega_cz\n0.01,-0.02,150,{ix:?},{iy:?},{wz:?}\n0.01,-0.02,150,{ix:?},{iy:?},x\n"),
        )
        .unwrap();
        let e = run(Args {
            model: full,
            input: bad,
            output: output.clone(),
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 3") && e.contains("omega_cz"), "{e}");
        assert!(!output.exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    /// The streamed command writes, bit for bit, what the in-memory implementation
    /// wrote, at any chunk size (rows across chunk and part boundaries, quoted and
    /// replaced columns, rows in and out of the envelope).
    #[test]
    fn streamed_output_is_bit_for_bit_the_in_memory_output() {
        let d = dir("stream");
        let (model, _) = write_model(&d);
        let input = d.join("tel.csv");
        let mut s = String::from("note,phi_x,omega_cy,phi_y,omega_s,i_x,i_y\n");
        let mut x: u64 = 12345;
        let mut u = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..5000 {
            let note = match k % 3 {
                0 => format!("r{k}"),
                1 => format!("\"a,{k}\""),
                _ => String::new(),
            };
            s.push_str(&format!(
                "{note},{:?},9,{:?},{:?},{:?},{:?}\n",
                0.12 * u(),
                0.12 * u(),
                157.0 + 60.0 * u(),
                1e-3 * u(),
                1e-3 * u()
            ));
            if k % 977 == 0 {
                s.push_str("\n# a comment\n");
            }
        }
        std::fs::write(&input, s).unwrap();
        let reference = d.join("ref.csv");
        run_in_memory(Args {
            model: model.clone(),
            input: input.clone(),
            output: reference.clone(),
        })
        .unwrap();
        let want = std::fs::read(&reference).unwrap();
        for chunk in [1, 7, 2048, 3000, CHUNK_ROWS] {
            let out = d.join(format!("o{chunk}.csv"));
            run_chunked(
                Args {
                    model: model.clone(),
                    input: input.clone(),
                    output: out.clone(),
                },
                chunk,
            )
            .unwrap();
            assert!(std::fs::read(&out).unwrap() == want, "chunk {chunk}");
            assert_eq!(
                gyrowheel_io::verify_set(&out).unwrap(),
                gyrowheel_io::SetState::Consistent
            );
        }
        // a bad row far down: refused with its line, nothing written, the previous
        // output intact
        let text = std::fs::read_to_string(&input).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        lines[4000] = "x,0.01,9,0.0,150,1e308,0";
        let bad = lines.join("\n") + "\n";
        std::fs::write(&input, bad).unwrap();
        let e = run_chunked(
            Args {
                model,
                input,
                output: reference.clone(),
            },
            7,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("line 4001") && e.contains("`i_x`") && e.contains("out of range"),
            "{e}"
        );
        assert!(std::fs::read(&reference).unwrap() == want);
        let names: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(names.is_empty(), "{names:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// The plain path (files without quotes) writes, bit for bit, what the in-memory
    /// implementation wrote, at any block size: CRLF and LF lines, comments, blank
    /// lines, fields padded with spaces, a replaced column, rows in and out of the
    /// envelope. A file with a quote is left to the chunked path, and a bad row in a
    /// plain file is refused with its line and column.
    #[test]
    fn plain_path_is_bit_for_bit_the_in_memory_output() {
        let d = dir("plain");
        let (model, _) = write_model(&d);
        let input = d.join("tel.csv");
        let mut s = String::from("# telemetry\nnote,phi_x,omega_cy,phi_y,omega_s,i_x,i_y\n");
        let mut x: u64 = 777;
        let mut u = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..3000 {
            let end = if k % 5 == 0 { "\r\n" } else { "\n" };
            let pad = if k % 7 == 0 { " " } else { "" };
            s.push_str(&format!(
                "r{k},{pad}{:?}{pad},9,{:?},{:?},{:e},{:?}{end}",
                0.12 * u(),
                0.12 * u(),
                157.0 + 60.0 * u(),
                1e-3 * u(),
                1e-7 * u()
            ));
            if k % 977 == 0 {
                s.push_str("\n# a comment\n , ,\n");
            }
        }
        std::fs::write(&input, &s).unwrap();
        let reference = d.join("ref.csv");
        run_in_memory(Args {
            model: model.clone(),
            input: input.clone(),
            output: reference.clone(),
        })
        .unwrap();
        let want = std::fs::read(&reference).unwrap();
        for block in [1, 5000, PLAIN_BLOCK] {
            let out = d.join(format!("p{block}.csv"));
            let args = Args {
                model: model.clone(),
                input: input.clone(),
                output: out.clone(),
            };
            assert!(
                run_plain(&args, block).is_some_and(|r| r.is_ok()),
                "block {block}"
            );
            assert!(std::fs::read(&out).unwrap() == want, "block {block}");
            assert_eq!(
                gyrowheel_io::verify_set(&out).unwrap(),
                gyrowheel_io::SetState::Consistent
            );
        }
        // a quote: not for the plain path, and nothing left behind
        let quoted = d.join("quoted.csv");
        std::fs::write(&quoted, s.replacen("r5,", "\"r,5\",", 1)).unwrap();
        let out = d.join("q.csv");
        let args = Args {
            model: model.clone(),
            input: quoted,
            output: out.clone(),
        };
        assert!(run_plain(&args, PLAIN_BLOCK).is_none());
        assert!(!out.exists());
        run(args).unwrap();
        // a bad row far down: refused with its line and column
        let bad = s.replacen("r2500,", "r2500,x", 1);
        let line = bad.lines().position(|l| l.starts_with("r2500,")).unwrap() + 1;
        std::fs::write(&input, bad).unwrap();
        let e = run(Args {
            model,
            input,
            output: d.join("bad.csv"),
        })
        .unwrap_err()
        .to_string();
        assert!(
            e.contains(&format!("line {line}")) && e.contains("`phi_x`"),
            "{e}"
        );
        assert!(!d.join("bad.csv").exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn output_over_an_input_is_refused_before_any_work() {
        let d = dir("collide");
        let (model, _) = write_model(&d);
        let input = d.join("tel.csv");
        std::fs::write(&input, "phi_x,phi_y,omega_s,i_x,i_y\n0,0,150,0,0\n").unwrap();
        for out in [input.clone(), model.clone()] {
            let e = run(Args {
                model: model.clone(),
                input: input.clone(),
                output: out,
            })
            .unwrap_err()
            .to_string();
            assert!(e.contains("--output") && e.contains("same file"), "{e}");
        }
        assert_eq!(
            std::fs::read_to_string(&input).unwrap(),
            "phi_x,phi_y,omega_s,i_x,i_y\n0,0,150,0,0\n"
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
