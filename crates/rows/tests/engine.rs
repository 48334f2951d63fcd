//! The engine against the outputs of the command before it moved here (files in
//! `tests/data/expected`, written by `cargo xtask estimate` when the engine was the
//! command's own code), in every mode, batch size and number of threads.
use gyrowheel_estimator::{EnvelopeFlags, RateColumns, TelemetryColumns};
use gyrowheel_io::Provenance;
use gyrowheel_rows::{estimate_columns, Job, Mode, Model, Options, RowsError, Used};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn bench_model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../estimator/benches/data")
        .join(name)
}

fn provenance(s: &gyrowheel_rows::Summary) -> Provenance {
    Provenance {
        tool: "gyrowheel-rows test".into(),
        version: "0".into(),
        seed: None,
        inputs: Vec::new(),
        config: serde_json::json!({ "rows": s.rows }),
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// (model, telemetry, expected output, whether the file is plain)
fn cases() -> Vec<(PathBuf, PathBuf, PathBuf, bool)> {
    vec![
        (
            bench_model("model.ron"),
            data("tel-plain.csv"),
            data("expected/paper-plain.csv"),
            true,
        ),
        (
            bench_model("coupled.ron"),
            data("tel-plain.csv"),
            data("expected/coupled-plain.csv"),
            true,
        ),
        (
            bench_model("model.ron"),
            data("tel-quoted.csv"),
            data("expected/paper-quoted.csv"),
            false,
        ),
        (
            bench_model("coupled.ron"),
            data("tel-quoted.csv"),
            data("expected/coupled-quoted.csv"),
            false,
        ),
        (
            data("coupled-ext.ron"),
            data("tel-aux.csv"),
            data("expected/coupled-aux.csv"),
            false,
        ),
    ]
}

/// The coupled estimator's twelve surfaces were later evaluated as one
/// matrix-vector product, which moves its rates by at most 2.8e-17 rad/s (bounded by a
/// test of the estimator crate against the chunked evaluation's stored rates). A
/// coupled output may therefore differ from the stored one only in `omega_cx` and
/// `omega_cy`, by at most 5e-17 rad/s; every other field byte for byte.
fn same_but_coupled_rates(got: &[u8], want: &[u8], expected: &Path) -> bool {
    let name = expected.file_name().unwrap().to_string_lossy();
    if !name.starts_with("coupled") {
        return false;
    }
    let (got, want) = (String::from_utf8_lossy(got), String::from_utf8_lossy(want));
    let (mut g, mut w) = (got.lines(), want.lines());
    let header = match (g.next(), w.next()) {
        (Some(a), Some(b)) if a == b => a.to_string(),
        _ => return false,
    };
    let cols = fields(&header);
    let (mut rows, mut moved) = (0usize, 0usize);
    loop {
        match (g.next(), w.next()) {
            (None, None) => break,
            (Some(a), Some(b)) => {
                rows += 1;
                if a == b {
                    continue;
                }
                moved += 1;
                let (fa, fb) = (fields(a), fields(b));
                if fa.len() != fb.len() || fa.len() != cols.len() {
                    return false;
                }
                for ((x, y), c) in fa.iter().zip(&fb).zip(&cols) {
                    if x == y {
                        continue;
                    }
                    let rate = *c == "omega_cx" || *c == "omega_cy";
                    match (x.parse::<f64>(), y.parse::<f64>()) {
                        (Ok(p), Ok(q)) if rate && (p - q).abs() <= 5e-17 => {}
                        _ => return false,
                    }
                }
            }
            _ => return false,
        }
    }
    rows > 0 && moved <= rows
}

/// The fields of a CSV line (commas inside double quotes kept in their field).
fn fields(line: &str) -> Vec<&str> {
    let (mut out, mut start, mut quoted) = (Vec::new(), 0, false);
    for (i, c) in line.char_indices() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => {
                out.push(&line[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&line[start..]);
    out
}

/// Byte for byte the command's previous output, for both model kinds, in every mode
/// that reads the file, at 1 and 3 threads and batch sizes from one row or one block
/// of 4 KiB up.
#[test]
fn output_is_the_previous_commands_byte_for_byte() {
    let d = tempfile::tempdir().unwrap();
    for (model, input, expected, plain) in cases() {
        let want = std::fs::read(&expected).unwrap();
        let m = Model::load(&model).unwrap();
        let job = Job::open(&m, &input).unwrap();
        let mut options = vec![
            (
                Options::default(),
                if plain { Used::Plain } else { Used::Records },
            ),
            (Options::default().with_mode(Mode::Records), Used::Records),
            (
                Options::default()
                    .with_mode(Mode::Records)
                    .with_chunk_rows(1),
                Used::Records,
            ),
            (
                Options::default()
                    .with_mode(Mode::Records)
                    .with_chunk_rows(7),
                Used::Records,
            ),
        ];
        if plain {
            options.push((
                Options::default()
                    .with_mode(Mode::Plain)
                    .with_plain_block(1),
                Used::Plain,
            ));
        }
        for threads in [1, 3] {
            for (k, (o, used)) in options.iter().enumerate() {
                let out = d.path().join(format!("out-{threads}-{k}.csv"));
                let s = pool(threads)
                    .install(|| job.write(&out, o, provenance))
                    .unwrap();
                assert_eq!(s.used, *used, "{} {o:?}", expected.display());
                let got = std::fs::read(&out).unwrap();
                assert!(
                    got == want || same_but_coupled_rates(&got, &want, &expected),
                    "{} {o:?} at {threads} threads",
                    expected.display()
                );
                assert!(Provenance::sidecar_path(&out).exists());
            }
        }
        if !plain {
            let out = d.path().join("plain-only.csv");
            let e = job
                .write(&out, &Options::default().with_mode(Mode::Plain), provenance)
                .unwrap_err();
            assert!(matches!(e, RowsError::NotPlain { .. }), "{e}");
            assert!(!out.exists());
        }
    }
}

/// A bad value far down a plain file: the default mode falls back to the records and
/// names the line and the column; nothing is written, a previous output of the tool
/// stays as it was, no temporary is left.
#[test]
fn a_bad_row_names_its_line_and_column_and_leaves_nothing() {
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(data("tel-plain.csv")).unwrap();
    let n = text.lines().position(|l| l.starts_with("r100,")).unwrap();
    let bad: String = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k == n {
                l.replacen("r100,", "r100,x", 1)
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let input = d.path().join("bad.csv");
    std::fs::write(&input, bad).unwrap();
    let m = Model::load(bench_model("model.ron")).unwrap();
    let out = d.path().join("out.csv");
    let good = Job::open(&m, data("tel-plain.csv")).unwrap();
    good.write(&out, &Options::default(), provenance).unwrap();
    let before = std::fs::read(&out).unwrap();
    let job = Job::open(&m, &input).unwrap();
    for o in [
        Options::default(),
        Options::default().with_mode(Mode::Records),
    ] {
        let e = job.write(&out, &o, provenance).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, RowsError::Io(_)), "{msg}");
        assert!(
            msg.contains(&format!("line {}", n + 1)) && msg.contains("`phi_x`"),
            "{msg}"
        );
        assert!(std::fs::read(&out).unwrap() == before);
    }
    let left: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// A file the tool did not write is never replaced.
#[test]
fn a_file_of_the_users_is_not_overwritten() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("mine.csv");
    std::fs::write(&out, "mine\n").unwrap();
    let m = Model::load(bench_model("model.ron")).unwrap();
    let job = Job::open(&m, data("tel-plain.csv")).unwrap();
    assert!(job.write(&out, &Options::default(), provenance).is_err());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine\n");
}

/// The parallel column batch gives the bits of one batched call, for both kinds, at
/// 1 and 3 threads; columns of different lengths are refused.
#[test]
fn parallel_columns_are_the_batched_call_bit_for_bit() {
    let n = 5 * gyrowheel_rows::PART_ROWS + 17;
    let mut x: u64 = 99;
    let mut u = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let cols: Vec<Vec<f64>> = [0.15, 0.15, 60.0, 2e-3, 2e-3]
        .iter()
        .enumerate()
        .map(|(k, s)| {
            (0..n)
                .map(|_| s * u() + if k == 2 { 157.0 } else { 0.0 })
                .collect()
        })
        .collect();
    let input = TelemetryColumns {
        phi_x: &cols[0],
        phi_y: &cols[1],
        omega_s: &cols[2],
        i_x: &cols[3],
        i_y: &cols[4],
    };
    for model in ["model.ron", "coupled.ron"] {
        let m = Model::load(bench_model(model)).unwrap();
        let run = |par: bool| {
            let mut cx = vec![0.0; n];
            let mut cy = vec![0.0; n];
            let mut f = vec![EnvelopeFlags::IN; n];
            let out = RateColumns {
                omega_cx: &mut cx,
                omega_cy: &mut cy,
                flags: &mut f,
            };
            if par {
                estimate_columns(&*m.estimator, input, out).unwrap();
            } else {
                m.estimator.estimate_columns(input, out).unwrap();
            }
            let bits: Vec<(u64, u64, u8)> = (0..n)
                .map(|k| (cx[k].to_bits(), cy[k].to_bits(), f[k].bits()))
                .collect();
            bits
        };
        let want = run(false);
        for threads in [1, 3] {
            assert!(pool(threads).install(|| run(true)) == want, "{model}");
        }
        let mut cx = vec![0.0; n - 1];
        let mut cy = vec![0.0; n];
        let mut f = vec![EnvelopeFlags::IN; n];
        let e = estimate_columns(
            &*m.estimator,
            input,
            RateColumns {
                omega_cx: &mut cx,
                omega_cy: &mut cy,
                flags: &mut f,
            },
        );
        assert!(e.is_err());
    }
}

/// `tel-plain.csv` with its data lines repeated twelve times (some 150 KB, more than
/// the plain reader's first read of 64 KiB), the line starting `r100,` of the tenth
/// copy changed by `edit`, a comment and a blank line after it, written at `path`;
/// the changed line's number (1-based).
fn edited(path: &Path, edit: impl Fn(&str) -> String) -> usize {
    let text = std::fs::read_to_string(data("tel-plain.csv")).unwrap();
    let all: Vec<&str> = text.lines().collect();
    let head = all.iter().position(|l| l.starts_with("note,")).unwrap() + 1;
    let mut lines: Vec<String> = all[..head].iter().map(|l| l.to_string()).collect();
    for _ in 0..12 {
        lines.extend(all[head..].iter().map(|l| l.to_string()));
    }
    let n = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.starts_with("r100,"))
        .nth(9)
        .unwrap()
        .0;
    lines[n] = edit(&lines[n]);
    lines.insert(n + 1, "# a comment after the quoted row".into());
    lines.insert(n + 2, String::new());
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
    n + 1
}

/// A quoted field far down a plain file: the default mode reads the file as plain
/// up to the block holding it and goes on from there in the record mode, in the same
/// run (the summary says from which line: the rows before are not read again); the
/// output is the record mode's byte for byte, at 1 and 3 threads; a bad value after
/// the switch is named by its true line and column.
#[test]
fn the_fallback_goes_on_from_where_the_plain_reading_stopped() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("quoted-far-down.csv");
    let quoted = edited(&input, |l| l.replacen("r100,", "\"r100\",", 1));
    let m = Model::load(bench_model("model.ron")).unwrap();
    let job = Job::open(&m, &input).unwrap();
    let records = d.path().join("records.csv");
    let s = job
        .write(
            &records,
            &Options::default().with_mode(Mode::Records),
            provenance,
        )
        .unwrap();
    assert_eq!(s.used, Used::Records);
    let want = std::fs::read(&records).unwrap();
    for threads in [1, 3] {
        let out = d.path().join(format!("auto-{threads}.csv"));
        let o = Options::default().with_plain_block(1);
        let s = pool(threads)
            .install(|| job.write(&out, &o, provenance))
            .unwrap();
        match s.used {
            // the switch is at the start of the 4 KiB block (some 40 lines) holding the
            // quote, far below the first read of 64 KiB
            Used::Switched { line } => {
                assert!(
                    line as usize <= quoted && line as usize + 100 > quoted,
                    "{line}"
                )
            }
            u => panic!("{u:?}"),
        }
        assert!(std::fs::read(&out).unwrap() == want, "{threads} threads");
        // the plain-only mode refuses the file and leaves nothing
        let plain = d.path().join(format!("plain-{threads}.csv"));
        let e = job
            .write(&plain, &o.with_mode(Mode::Plain), provenance)
            .unwrap_err();
        assert!(matches!(e, RowsError::NotPlain { .. }), "{e}");
        assert!(!plain.exists());
    }
    // the same with a bad value ten lines below the quote
    let bad_input = d.path().join("bad-far-down.csv");
    let text = std::fs::read_to_string(&input).unwrap();
    let bad_line = quoted + 12;
    let text: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k + 1 == bad_line {
                let (label, rest) = l.split_once(',').unwrap();
                format!("{label},x{rest}")
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(&bad_input, text.join("\n") + "\n").unwrap();
    let job = Job::open(&m, &bad_input).unwrap();
    let out = d.path().join("bad.csv");
    let e = job
        .write(&out, &Options::default().with_plain_block(1), provenance)
        .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("line {bad_line}")) && msg.contains("`phi_x`"),
        "{msg}"
    );
    assert!(!out.exists());
}
