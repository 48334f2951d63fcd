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
