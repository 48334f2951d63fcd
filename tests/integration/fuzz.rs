//! Property-based fuzzing of the readers and loaders: arbitrary input never panics
//! or hangs, it parses or it is refused with an error. Case counts follow
//! `PROPTEST_CASES` (CI default below; the note in docs/robustness.md gives the
//! large runs made by hand).
use gyrowheel_dynamics::Unit;
use gyrowheel_io::Table;
use proptest::prelude::*;
use std::path::Path;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(2000)
}

fn design_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/units/design.ron")).unwrap()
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
    prop::collection::vec(prop::collection::vec(cell, 0..6), 0..6).prop_map(|rows| rows.into_iter().map(|r| r.join(",")).collect::<Vec<_>>().join("\n"))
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
            prop_assert!(u.truth.validate("u").is_ok());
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
