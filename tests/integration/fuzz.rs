//! Property-based fuzzing of the readers and loaders: arbitrary input never panics
//! or hangs, it parses or it is refused with an error. Case counts follow
//! `PROPTEST_CASES` (CI default below; the note in docs/robustness.md gives the
//! large runs made by hand).
use gyrowheel_dynamics::Unit;
use gyrowheel_io::Table;
use proptest::prelude::*;
use std::path::Path;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000)
}

fn design_text() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/units/design.ron"),
    )
    .unwrap()
}

/// CSV-like text: header words, separators, numbers of every kind.
fn csvish() -> impl Strategy<Value = String> {
    let cell = prop_oneof![
        Just("phi_x".to_string()),
        Just("phi_y".to_string()),
        Just("omega_s".to_string()),
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("-0".to_string()),
        Just("\"".to_string()),
        Just("#".to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        "[ -~]{0,6}",
    ];
    prop::collection::vec(prop::collection::vec(cell, 0..6), 0..6).prop_map(|rows| {
        rows.into_iter()
            .map(|r| r.join(","))
            .collect::<Vec<_>>()
            .join("\n")
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn csv_reader_never_panics_on_bytes(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        if let Ok(t) = Table::parse("f.csv", &bytes) {
            for h in t.headers.clone() {
                let _ = t.f64_column(&h);
            }
        }
    }

    #[test]
    fn csv_reader_never_panics_on_csvish_text(text in csvish()) {
        if let Ok(t) = Table::parse("f.csv", text.as_bytes()) {
            let _ = t.f64_column("phi_x");
            let _ = t.require_rows();
            let _ = gyrowheel_io::Table::parse("g.csv", text.as_bytes());
        }
    }

    #[test]
    fn unit_loader_never_panics_on_mutated_files(pos in 0usize..2000, byte in any::<u8>(), cut in 0usize..2000) {
        let mut b = design_text().into_bytes();
        let n = b.len();
        b[pos % n] = byte;
        b.truncate(n - (cut % n));
        let text = String::from_utf8_lossy(&b);
        if let Ok(u) = Unit::parse(Path::new("u.ron"), &text) {
            // whatever parses is valid
            prop_assert!(u.truth.check("u").is_ok());
        }
    }

    #[test]
    fn unit_loader_never_panics_on_values(v in any::<f64>(), field in 0usize..11) {
        let names = ["i_rt: 3.458e-3", "i_rs: 6.402e-3", "i_gt: 1.276e-5", "i_gs: 1.805e-5", "i_mt: 1.0e-5", "i_mz: 2.0e-5", "k_x: 0.092", "k_y: 0.092", "c_g: 3.1e-8", "k_c0: 0.05", "kappa: 20.0"];
        let key = names[field].split(':').next().unwrap();
        let text = design_text().replace(names[field], &format!("{key}: {v:?}"));
        let r = Unit::parse(Path::new("u.ron"), &text);
        let ok = v.is_finite() && (v > 0.0 || ((key == "c_g" || key == "kappa") && v >= 0.0));
        if !ok {
            prop_assert!(r.is_err(), "{key} = {v} accepted");
        }
    }
}

mod estimator {
    use super::cases;
    use gyrowheel_estimator::synthetic::synthetic_model;
    use gyrowheel_estimator::{PaperEstimator, Telemetry};
    use proptest::prelude::*;

    fn est() -> PaperEstimator {
        PaperEstimator::from_model(&synthetic_model(7, 10)).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, .. ProptestConfig::default() })]

        /// Any f64 telemetry (NaN, infinities, huge values included): no panic, and a
        /// non-finite or out-of-range row is flagged rather than silently returned.
        #[test]
        fn paper_estimator_never_panics_and_flags_what_it_cannot_trust(
            px in any::<f64>(), py in any::<f64>(), ws in any::<f64>(), ix in any::<f64>(), iy in any::<f64>()
        ) {
            let e = est().estimate(&Telemetry { phi_x: px, phi_y: py, omega_s: ws, i_x: ix, i_y: iy });
            if e.in_envelope {
                prop_assert!(px.hypot(py) <= 0.0699 && (133.0..=181.0).contains(&ws), "in envelope at {px} {py} {ws}");
                if ix.is_finite() && iy.is_finite() && ix.abs() < 1e6 && iy.abs() < 1e6 {
                    prop_assert!(e.omega_cx.is_finite() && e.omega_cy.is_finite());
                }
            }
        }

        /// Finite telemetry inside the envelope gives finite rates, and a batch equals
        /// the single estimates bit for bit.
        #[test]
        fn paper_estimator_batch_equals_single_on_finite_inputs(
            rows in prop::collection::vec((-0.07f64..0.07, -0.07f64..0.07, 130.0f64..185.0, -5.0f64..5.0, -5.0f64..5.0), 1..40)
        ) {
            let e = est();
            let t: Vec<Telemetry> = rows.iter().map(|&(a, b, c, d, f)| Telemetry { phi_x: a, phi_y: b, omega_s: c, i_x: d, i_y: f }).collect();
            let mut out = vec![Default::default(); t.len()];
            e.estimate_slice(&t, &mut out).unwrap();
            for (ti, o) in t.iter().zip(&out) {
                let s = e.estimate(ti);
                prop_assert_eq!(s.omega_cx.to_bits(), o.omega_cx.to_bits());
                prop_assert_eq!(s.omega_cy.to_bits(), o.omega_cy.to_bits());
                prop_assert!(s.omega_cx.is_finite() && s.omega_cy.is_finite());
            }
        }
    }
}

/// Every reader of the project, fed valid files mutated in hostile ways (bytes flipped,
/// the file cut short, hostile tokens inserted, a byte-order mark, brackets nested
/// hundreds deep, numbers replaced by huge ones): never a panic, and either a valid
/// result or a clean error — naming the file, at a line and column inside it where the
/// reader gives one, in the file's terms (no parser option, no fake location, no
/// 309-digit number).
mod readers {
    use super::cases;
    use proptest::prelude::*;
    use std::path::{Path, PathBuf};

    /// Tokens inserted into files: numbers of every wrong kind, brackets, quotes,
    /// comments, separators, a byte-order mark, bytes that are not UTF-8.
    const HOSTILE: &[&[u8]] = &[
        b"NaN",
        b"inf",
        b"-inf",
        b"1e400",
        b"1e308",
        b"-1e308",
        b"1e-320",
        b"4.5",
        b"-1",
        b"18446744073709551616",
        b"0x1F",
        b"\"",
        b"(",
        b")",
        b"[",
        b"]",
        b"{",
        b"}",
        b",",
        b":",
        b"//",
        b"/*",
        b"\n",
        b"\r",
        b"\xef\xbb\xbf",
        b"\xc3\xa9",
        b"\xff",
        b"\xc3",
        b"\0",
        b"#",
        b"Some(",
        b"None",
        b"true",
        b"_",
        b"\"\"",
        b" ",
    ];

    /// Numbers put in place of a number of the file.
    const HUGE: &[&str] = &[
        "1e308",
        "-1e308",
        "1e999",
        "1e-999",
        "1.7976931348623157e308",
        "NaN",
    ];

    #[derive(Debug, Clone)]
    enum Op {
        Flip(usize, u8),
        Cut(usize),
        Insert(usize, usize),
        Bom,
        Nest(usize, usize, bool),
        Huge(usize, usize),
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Op::Flip(p, b)),
            any::<usize>().prop_map(Op::Cut),
            (any::<usize>(), 0..HOSTILE.len()).prop_map(|(p, t)| Op::Insert(p, t)),
            Just(Op::Bom),
            (any::<usize>(), 100usize..400, any::<bool>()).prop_map(|(p, d, b)| Op::Nest(p, d, b)),
            (any::<usize>(), 0..HUGE.len()).prop_map(|(p, t)| Op::Huge(p, t)),
        ]
    }

    fn ops() -> impl Strategy<Value = Vec<Op>> {
        prop::collection::vec(op(), 0..4)
    }

    fn mutate(base: &[u8], ops: &[Op]) -> Vec<u8> {
        let mut b = base.to_vec();
        for o in ops {
            let at = |p: usize, b: &Vec<u8>| if b.is_empty() { 0 } else { p % (b.len() + 1) };
            match *o {
                Op::Flip(p, v) => {
                    if !b.is_empty() {
                        let n = b.len();
                        b[p % n] = v;
                    }
                }
                Op::Cut(p) => {
                    let k = at(p, &b);
                    b.truncate(k);
                }
                Op::Insert(p, t) => {
                    let k = at(p, &b);
                    b.splice(k..k, HOSTILE[t].iter().copied());
                }
                Op::Bom => {
                    b.splice(0..0, *b"\xef\xbb\xbf");
                }
                Op::Nest(p, d, square) => {
                    let k = at(p, &b);
                    let c = if square { b'[' } else { b'(' };
                    b.splice(k..k, std::iter::repeat_n(c, d));
                }
                Op::Huge(p, t) => {
                    // the first number at or after p (wrapping)
                    let n = b.len();
                    if let Some(s) = (0..n).map(|i| (p % n.max(1) + i) % n).find(|&i| {
                        b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric())
                    }) {
                        let mut e = s;
                        while e < n
                            && (b[e].is_ascii_digit()
                                || matches!(b[e], b'.' | b'e' | b'E' | b'-' | b'+'))
                        {
                            e += 1;
                        }
                        b.splice(s..e, HUGE[t].bytes());
                    }
                }
            }
        }
        b
    }

    /// The checks on an error message from reading `path`, whose bytes are `bytes`.
    fn clean_error(path: &Path, bytes: &[u8], msg: &str) -> Result<(), TestCaseError> {
        let name = path.display().to_string();
        prop_assert!(msg.contains(&name), "the file is not named: {msg}");
        for bad in [
            "ron::",
            "recursion_limit",
            "serde_stacker",
            "line 0",
            "byte index",
            ":0:",
            "(campaign)",
        ] {
            prop_assert!(!msg.contains(bad), "`{bad}` in: {msg}");
        }
        let digits = msg
            .split(|c: char| !c.is_ascii_digit())
            .map(str::len)
            .max()
            .unwrap_or(0);
        prop_assert!(digits <= 24, "a {digits}-digit number in: {msg}");
        let text = String::from_utf8_lossy(bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes));
        let n_lines = text.split('\n').count();
        // `path:L:C:` (settings, unit and model files)
        if let Some(rest) = msg.strip_prefix(&format!("{name}:")) {
            let mut it = rest.splitn(3, ':');
            if let (Some(l), Some(c), Some(_)) = (it.next(), it.next(), it.next()) {
                if let (Ok(l), Ok(c)) = (l.parse::<usize>(), c.parse::<usize>()) {
                    prop_assert!(l >= 1 && l <= n_lines, "line {l} of {n_lines}: {msg}");
                    let width = text.split('\n').nth(l - 1).map_or(0, |s| s.chars().count());
                    prop_assert!(c >= 1 && c <= width + 1, "column {c} of {width}: {msg}");
                }
            }
        }
        // `path: line L` (CSV tables)
        if let Some(rest) = msg.strip_prefix(&format!("{name}: line ")) {
            let l: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            let l: usize = l.parse().unwrap_or(0);
            prop_assert!(l >= 1 && l <= n_lines, "line {l} of {n_lines}: {msg}");
        }
        Ok(())
    }

    /// A folder with every asset (units, settings) linked in, so that the names a
    /// settings file gives resolve; the fuzzed file is written into it.
    struct Place {
        _dir: tempfile::TempDir,
        root: PathBuf,
    }

    fn place() -> Place {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().to_path_buf();
        for e in std::fs::read_dir(crate::cli::assets()).unwrap().flatten() {
            std::os::unix::fs::symlink(e.path(), root.join(e.file_name())).unwrap();
        }
        Place { _dir: dir, root }
    }

    fn asset(name: &str) -> Vec<u8> {
        std::fs::read(crate::cli::assets().join(name)).unwrap()
    }

    /// Writes the bytes as `name` in the place and reads them with `read`: a panic
    /// fails the case, an error must be clean.
    fn try_read(
        place: &Place,
        name: &str,
        bytes: &[u8],
        read: impl FnOnce(&Path) -> Result<(), String>,
    ) -> Result<(), TestCaseError> {
        let p = place.root.join(name);
        std::fs::write(&p, bytes).unwrap();
        match read(&p) {
            Ok(()) => Ok(()),
            Err(msg) => clean_error(&p, bytes, &msg),
        }
    }

    fn model_text() -> Vec<u8> {
        ron::ser::to_string_pretty(
            &gyrowheel_estimator::synthetic::synthetic_model(3, 6),
            ron::ser::PrettyConfig::default(),
        )
        .unwrap()
        .into_bytes()
    }

    fn raw_text() -> Vec<u8> {
        let mut s = String::from("axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y\n");
        for axis in ["x", "y", "xy"] {
            for (k, w) in [-0.05, 0.0, 0.05].iter().enumerate() {
                s.push_str(&format!(
                    "{axis},0.01,0.0,150.0,{w},{},{}\n",
                    0.1 * k as f64,
                    -0.2 * k as f64
                ));
            }
        }
        s.into_bytes()
    }

    fn msg(e: impl std::fmt::Display) -> String {
        e.to_string()
    }

    fn settings_file() -> impl Strategy<Value = (&'static str, Vec<Op>)> {
        (
            prop::sample::select(vec![
                "pipeline.ron",
                "train.ron",
                "campaign.ron",
                "noise.ron",
                "range.ron",
                "gyro.ron",
                "coupled.ron",
                "coupled-loop.ron",
                "montecarlo.ron",
                "eval.ron",
                "allan.ron",
            ]),
            ops(),
        )
    }

    /// Reads settings of the kind of asset `kind` with the loader its command uses.
    fn read_settings(kind: &str, p: &Path) -> Result<(), String> {
        use xtask::settings_file::read_ron;
        match kind {
            "pipeline.ron" => xtask::pipeline::load(p, false)
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "train.ron" => xtask::train::read_settings(p)
                .and_then(|s| xtask::train::check_settings(&s, &p.display().to_string()))
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "campaign.ron" => gyrowheel_ratetable::CampaignSettings::load(p)
                .map(|_| ())
                .map_err(msg),
            "noise.ron" => xtask::noise::load(p)
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "range.ron" => xtask::range::load(p)
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "gyro.ron" => xtask::gyro::load(p)
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "coupled.ron" => xtask::coupled::load(p)
                .and_then(|f| xtask::coupled::units(&f.files))
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "coupled-loop.ron" => xtask::coupled_loop::load(p)
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "montecarlo.ron" => xtask::montecarlo::load(p)
                .map(|_| ())
                .map_err(|e| xtask::message(&e)),
            "eval.ron" => {
                read_ron::<gyrowheel_studies::evaluate::EvalSettings>(p, "evaluation settings")
                    .map_err(|e| xtask::message(&e))?
                    .check()
                    .map(|_| ())
                    .map_err(|e| xtask::short_numbers(&format!("{}: {e}", p.display())))
            }
            "allan.ron" => read_ron::<gyrowheel_studies::allan_run::ClosedLoopRun>(
                p,
                "Allan closed-loop settings",
            )
            .map_err(|e| xtask::message(&e))?
            .check()
            .map(|_| ())
            .map_err(|e| xtask::short_numbers(&format!("{}: {e}", p.display()))),
            other => unreachable!("{other}"),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases() / 2, failure_persistence: None, .. ProptestConfig::default() })]

        /// Unit files (the loader of every command).
        #[test]
        fn unit_files(ops in ops()) {
            let pl = place();
            let b = mutate(&asset("units/design.ron"), &ops);
            try_read(&pl, "fuzzed-unit.ron", &b, |p| gyrowheel_dynamics::Unit::load(p).map(|_| ()).map_err(msg))?;
        }

        /// Settings files of every command, each through its command's loader (the
        /// files they name included).
        #[test]
        fn settings_files((kind, ops) in settings_file()) {
            let pl = place();
            let b = mutate(&asset(kind), &ops);
            try_read(&pl, &format!("fuzzed-{kind}"), &b, |p| read_settings(kind, p))?;
        }

        /// Model files of the paper's kind: loaded, checked and compiled, one row
        /// estimated.
        #[test]
        fn paper_model_files(ops in ops()) {
            let pl = place();
            let b = mutate(&model_text(), &ops);
            try_read(&pl, "fuzzed-model.ron", &b, |p| {
                let m = gyrowheel_estimator::load_estimator(p).map_err(msg)?;
                let _ = m.estimator.estimate(&gyrowheel_estimator::Telemetry { phi_x: 0.01, phi_y: 0.0, omega_s: 150.0, i_x: 1e-3, i_y: -1e-3 });
                Ok(())
            })?;
        }

        /// Coupled model files with their extension terms.
        #[test]
        fn coupled_model_files(ops in ops()) {
            let pl = place();
            let b = mutate(crate::bad_input::coupled_ok().as_bytes(), &ops);
            try_read(&pl, "fuzzed-coupled.ron", &b, |p| {
                gyrowheel_estimator::coupled::file::CoupledModel::load_extended(p).map(|_| ()).map_err(msg)
            })?;
        }

        /// CSV tables: read whole and streamed (the same cells, lines and errors), and
        /// as rate-table raw files (read and fitted).
        #[test]
        fn csv_tables(ops in ops()) {
            let pl = place();
            let b = mutate(&raw_text(), &ops);
            try_read(&pl, "fuzzed-raw.csv", &b, |p| {
                let whole = gyrowheel_io::Table::read(p).map_err(msg);
                let mut streamed = Vec::new();
                let s = (|| {
                    let mut r = gyrowheel_io::TableReader::open(p)?;
                    let h = r.header().clone();
                    let mut row = gyrowheel_io::RawRow::default();
                    while r.read_row(&mut row)? {
                        let cells: Vec<Option<f64>> = (0..h.headers.len()).map(|c| h.f64_at(&row, c).ok()).collect();
                        streamed.push((row.line(), cells));
                    }
                    Ok::<_, gyrowheel_io::IoError>(h.headers)
                })()
                .map_err(msg);
                match (&whole, &s) {
                    (Ok(t), Ok(headers)) => {
                        assert_eq!(&t.headers, headers);
                        assert_eq!(t.len(), streamed.len());
                        for (k, (line, cells)) in streamed.iter().enumerate() {
                            assert_eq!(t.line(k), *line);
                            for (c, v) in cells.iter().enumerate() {
                                assert_eq!(t.f64_at(k, c).ok().map(f64::to_bits), v.map(f64::to_bits));
                            }
                        }
                    }
                    (Err(a), Err(b)) => assert_eq!(a, b, "whole and streamed errors differ"),
                    (a, b) => panic!("whole {a:?} but streamed {b:?}"),
                }
                whole?;
                let raw = gyrowheel_ratetable::raw::read_raw(p).map_err(msg)?;
                raw.fit().map_err(msg)?;
                gyrowheel_ratetable::coupled::fit_conditions(&raw).map_err(msg)?;
                Ok(())
            })?;
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases() / 10, failure_persistence: None, .. ProptestConfig::default() })]

        /// Telemetry through `estimate` itself (the plain path and the chunked one):
        /// an error is clean and nothing is written; otherwise one row out per row in.
        #[test]
        fn telemetry_through_estimate(ops in ops()) {
            let pl = place();
            let model = pl.root.join("model.ron");
            std::fs::write(&model, model_text()).unwrap();
            let mut tel = String::from("phi_x,phi_y,omega_s,i_x,i_y\n");
            for k in 0..6 {
                tel.push_str(&format!("0.0{k},0.01,15{k}.5,1e-3,-2e-3\n"));
            }
            let b = mutate(tel.as_bytes(), &ops);
            let out = pl.root.join("rates.csv");
            try_read(&pl, "fuzzed-telemetry.csv", &b, |p| {
                let line = format!("estimate --model {} --input {} --output {}", model.display(), p.display(), out.display());
                let cli = <xtask::Cli as clap::Parser>::try_parse_from(std::iter::once("cargo xtask").chain(line.split_whitespace())).unwrap();
                match xtask::run(cli.command) {
                    Ok(()) => {
                        let t = gyrowheel_io::Table::read(p).unwrap();
                        let o = gyrowheel_io::Table::read(&out).unwrap();
                        assert_eq!(t.len(), o.len());
                        std::fs::remove_file(&out).unwrap();
                        Ok(())
                    }
                    Err(e) => {
                        assert!(!out.exists(), "output written on error");
                        Err(xtask::message(&e))
                    }
                }
            })?;
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, .. ProptestConfig::default() })]

        /// The two copies of the text rules (settings files; model files) agree.
        #[test]
        fn the_text_rules_of_settings_and_model_files_agree(
            bytes in prop::collection::vec(prop::sample::select(b"ab\n\xff\xc3\xa9\xef\xbb\xbf(:4.5e)".to_vec()), 0..40),
            line in 0usize..5,
            col in 0usize..12,
            m in prop::sample::select(vec![
                "Expected comma",
                "Invalid digit 'e' for base 10 integers",
                "Integer is out of bounds",
                "Exceeded recursion limit, try increasing `ron::Options::recursion_limit` and using `serde_stacker` to protect against a stack overflow",
                "Unexpected field named `x` in `T`, expected `y` instead",
                "Unexpected missing field named `y` in `T`",
                "Unexpected duplicate field named `y`",
                "Unexpected end of RON",
            ]),
        ) {
            use gyrowheel_estimator::text as e;
            use gyrowheel_io::text as i;
            match (i::decode(&bytes), e::decode(&bytes)) {
                (Ok(a), Ok(b)) => {
                    prop_assert_eq!(a, b);
                    prop_assert_eq!(i::explain_syntax(a, line, col, m), e::explain_syntax(b, line, col, m));
                }
                (Err(a), Err(b)) => prop_assert_eq!((a.line, a.column, a.byte, a.to_string()), (b.line, b.column, b.byte, b.to_string())),
                (a, b) => prop_assert!(false, "{a:?} vs {b:?}"),
            }
        }
    }
}
