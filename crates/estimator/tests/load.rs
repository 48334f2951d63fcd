//! Model files: round trip, and every malformed case refused with its error.
use gyrowheel_estimator::model::{PaperModel, FORMAT_VERSION, KIND_PAPER};
use gyrowheel_estimator::synthetic::synthetic_model;
use gyrowheel_estimator::*;
use std::path::PathBuf;

fn to_text(m: &PaperModel) -> String {
    ron::ser::to_string_pretty(m, ron::ser::PrettyConfig::default()).unwrap()
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn refuse(m: &PaperModel) -> LoadError {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "bad.ron", &to_text(m));
    let e = load(&p).unwrap_err();
    assert!(
        e.to_string().contains("bad.ron"),
        "error must name the file: {e}"
    );
    e
}

fn invalid(m: &PaperModel) -> ModelError {
    match refuse(m) {
        LoadError::Invalid { source, .. } => source,
        e => panic!("expected Invalid, got {e}"),
    }
}

#[test]
fn round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let m = synthetic_model(3, 10);
    let p = write(&dir, "m.ron", &to_text(&m));
    let back = load(&p).unwrap();
    assert_eq!(back, m);
    let loaded = load_estimator(&p).unwrap();
    assert_eq!(loaded.model, m);
    assert_eq!(loaded.estimator, PaperEstimator::from_model(&m).unwrap());
    assert_eq!(loaded.estimator.n_hidden(), [10; 4]);
    // with struct names too (another writer's choice), and compact
    let named =
        ron::ser::to_string_pretty(&m, ron::ser::PrettyConfig::default().struct_names(true))
            .unwrap();
    assert!(named.starts_with("PaperModel("));
    assert_eq!(parse("named.ron", &named).unwrap(), m);
    assert_eq!(
        parse("compact.ron", &ron::to_string(&m).unwrap()).unwrap(),
        m
    );
}

#[test]
fn unreadable_and_syntax_errors_name_file_line_column() {
    let e = load("/no/such/model.ron").unwrap_err();
    assert!(matches!(e, LoadError::Read { .. }) && e.to_string().contains("/no/such/model.ron"));
    let text = to_text(&synthetic_model(1, 4));
    // truncated at several places
    for cut in [0, 1, 10, text.len() / 3, text.len() / 2, text.len() - 2] {
        let e = parse("t.ron", &text[..cut]).unwrap_err();
        assert!(
            matches!(
                e,
                LoadError::Syntax { .. } | LoadError::MissingNetwork { .. }
            ),
            "cut {cut}: {e}"
        );
        assert!(e.to_string().starts_with("t.ron:"), "{e}");
    }
    // a bad token on a known line
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let k = lines.iter().position(|l| l.contains("b2:")).unwrap();
    lines[k] = "    b2: oops,".into();
    let e = parse("t.ron", &lines.join("\n")).unwrap_err();
    match &e {
        LoadError::Syntax { line, column, .. } => {
            assert_eq!(*line, k + 1, "{e}");
            assert!(*column > 1, "{e}");
        }
        _ => panic!("{e}"),
    }
    assert!(e.to_string().contains(&format!("t.ron:{}:", k + 1)), "{e}");
    // not RON at all / wrong types
    assert!(matches!(
        parse("t.ron", "phi_x,phi_y\n1,2\n"),
        Err(LoadError::Syntax { .. })
    ));
    let e = parse("t.ron", &text.replacen("n_hidden: 4", "n_hidden: -4", 1)).unwrap_err();
    assert!(matches!(e, LoadError::Syntax { .. }), "{e}");
}

#[test]
fn wrong_version_and_kind() {
    let mut m = synthetic_model(1, 4);
    m.format_version = FORMAT_VERSION + 1;
    assert!(
        matches!(refuse(&m), LoadError::FormatVersion { found, .. } if found == u64::from(FORMAT_VERSION) + 1)
    );
    let mut m = synthetic_model(1, 4);
    m.kind = "cross-axis-v2".into();
    let e = refuse(&m);
    assert!(
        matches!(&e, LoadError::Kind { found, .. } if found == "cross-axis-v2"),
        "{e}"
    );
    assert!(e.to_string().contains(KIND_PAPER));
    // the header of any kind, with or without a struct name
    let h = parse_header(
        "c.ron",
        "CoupledModel(format_version: 1, kind: \"coupled-second-order\", deg_xy: 4)",
    )
    .unwrap();
    assert_eq!(
        (h.format_version, h.kind.as_str()),
        (1, "coupled-second-order")
    );
    let h = parse_header("c.ron", "  (kind: \"x\", format_version: 3)").unwrap();
    assert_eq!((h.format_version, h.kind.as_str()), (3, "x"));
    assert!(matches!(
        parse_header("c.ron", "(kind: 3)"),
        Err(LoadError::Syntax { .. })
    ));
    // the version is checked before the body: a future file with other fields
    let e = parse(
        "f.ron",
        "(format_version: 2, kind: \"paper-eq28\", something_new: [1, 2])",
    )
    .unwrap_err();
    assert!(
        matches!(e, LoadError::FormatVersion { found: 2, .. }),
        "{e}"
    );
}

#[test]
fn missing_network() {
    let text = to_text(&synthetic_model(1, 4));
    let cut = text.find("k_ty:").unwrap();
    let e = parse("m.ron", &format!("{})", &text[..cut])).unwrap_err();
    assert!(
        matches!(&e, LoadError::MissingNetwork { name, .. } if name == "k_ty"),
        "{e}"
    );
    let e = parse("m.ron", "(format_version: 1, kind: \"paper-eq28\")").unwrap_err();
    assert!(
        matches!(
            e,
            LoadError::Syntax { .. } | LoadError::MissingNetwork { .. }
        ),
        "{e}"
    );
}

#[test]
fn network_name_must_match_slot() {
    let mut m = synthetic_model(1, 4);
    m.k_tx.name = "k_ty".into();
    assert!(matches!(
        refuse(&m),
        LoadError::NetworkName {
            slot: NetId::KTx,
            ..
        }
    ));
    assert_eq!(
        PaperEstimator::from_model(&m).unwrap_err(),
        ModelError::NetworkName { slot: NetId::KTx }
    );
}

#[test]
fn inconsistent_sizes() {
    let base = synthetic_model(1, 10);
    let mut m = base.clone();
    m.delta_rey.w1.pop();
    assert_eq!(
        invalid(&m),
        ModelError::Length {
            net: NetId::DeltaRey,
            field: "w1",
            found: 29,
            expected: 30
        }
    );
    let mut m = base.clone();
    m.k_tx.b1.push(0.0);
    assert!(matches!(
        invalid(&m),
        ModelError::Length {
            net: NetId::KTx,
            field: "b1",
            ..
        }
    ));
    let mut m = base.clone();
    m.k_ty.w2.clear();
    assert!(matches!(
        invalid(&m),
        ModelError::Length {
            net: NetId::KTy,
            field: "w2",
            found: 0,
            ..
        }
    ));
    let mut m = base.clone();
    m.delta_rex.input_map.pop();
    assert!(matches!(
        invalid(&m),
        ModelError::Length {
            field: "input_map",
            found: 2,
            ..
        }
    ));
    let mut m = base.clone();
    m.delta_rex.n_inputs = 4;
    assert!(matches!(
        invalid(&m),
        ModelError::Inputs { n_inputs: 4, .. }
    ));
    let mut m = base.clone();
    m.delta_rex.n_hidden = 0;
    assert!(matches!(
        invalid(&m),
        ModelError::Hidden { n_hidden: 0, .. }
    ));
    let mut m = synthetic_model(1, MAX_HIDDEN + 1);
    m.format_version = FORMAT_VERSION;
    assert!(matches!(
        invalid(&m),
        ModelError::Hidden { n_hidden: 17, .. }
    ));
    // n_hidden consistent with itself but not with the vectors
    let mut m = base.clone();
    m.k_tx.n_hidden = 9;
    assert!(matches!(
        invalid(&m),
        ModelError::Length {
            net: NetId::KTx,
            field: "w1",
            ..
        }
    ));
}

#[test]
fn non_finite_weights() {
    let base = synthetic_model(1, 10);
    for (v, which) in [
        (f64::NAN, 0),
        (f64::INFINITY, 1),
        (f64::NEG_INFINITY, 2),
        (f64::NAN, 3),
    ] {
        let mut m = base.clone();
        match which {
            0 => m.delta_rex.w1[7] = v,
            1 => m.delta_rey.b1[2] = v,
            2 => m.k_tx.w2[9] = v,
            _ => m.k_ty.b2 = v,
        }
        let e = invalid(&m);
        assert!(matches!(e, ModelError::NonFinite { .. }), "{e}");
    }
    let mut m = base.clone();
    m.delta_rex.w1[7] = f64::NAN;
    assert!(matches!(
        invalid(&m),
        ModelError::NonFinite {
            net: NetId::DeltaRex,
            field: "w1",
            index: 7,
            ..
        }
    ));
    // a finite weight that overflows once the gain is folded in
    let mut m = base.clone();
    m.k_ty.input_map[0] = model::MinMax {
        xmin: 0.0,
        xmax: 1e-300,
    };
    m.k_ty.w1[0] = 1e300;
    let e = invalid(&m);
    assert!(
        matches!(
            e,
            ModelError::TooLarge {
                net: NetId::KTy,
                ..
            }
        ),
        "{e}"
    );
    let t = e.to_string();
    assert!(
        t.contains("= 1e300 is too large") && !t.contains("not finite"),
        "{t}"
    );
}

#[test]
fn bad_ranges_and_envelope() {
    let base = synthetic_model(1, 10);
    let mut m = base.clone();
    m.k_tx.input_map[1] = model::MinMax {
        xmin: 0.1,
        xmax: 0.0,
    };
    assert!(matches!(
        invalid(&m),
        ModelError::Range {
            net: NetId::KTx,
            input: Some(1),
            ..
        }
    ));
    let mut m = base.clone();
    m.delta_rey.target_map.xmin = f64::NAN;
    assert!(matches!(
        invalid(&m),
        ModelError::Range {
            net: NetId::DeltaRey,
            input: None,
            ..
        }
    ));
    let mut m = base.clone();
    m.delta_rey.input_map[2].xmax = f64::INFINITY;
    assert!(matches!(
        invalid(&m),
        ModelError::Range { input: Some(2), .. }
    ));
    let mut m = base.clone();
    m.delta_rey.target_map = model::MinMax {
        xmin: -1e308,
        xmax: 1e308,
    };
    let e = invalid(&m);
    assert!(matches!(e, ModelError::Range { .. }));
    let t = e.to_string();
    assert!(
        t.contains("xmin = -1e308, xmax = 1e308") && t.contains("too wide"),
        "{t}"
    );
    let mut m = base.clone();
    m.envelope.spin_min = 200.0;
    assert!(matches!(
        invalid(&m),
        ModelError::Envelope {
            field: "spin_min",
            ..
        }
    ));
    let mut m = base.clone();
    m.envelope.tilt_max = f64::NAN;
    assert!(matches!(
        invalid(&m),
        ModelError::Envelope {
            field: "tilt_max",
            ..
        }
    ));
    let mut m = base.clone();
    m.envelope.lambda_max = 10.0;
    let e = refuse(&m);
    assert!(e.to_string().contains("lambda_max"), "{e}");
    // check() gives the same answers in memory
    assert!(check_model(&base).is_ok());
    assert!(check_model(&m).is_err());
}

/// Hand-edited and damaged files: random edits of a valid file are refused or
/// accepted, never a panic; an accepted one gives a working estimator.
#[test]
fn mutated_files_never_panic() {
    let text = to_text(&synthetic_model(2, 3));
    let bytes = text.as_bytes();
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = |n: usize| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % n as u64) as usize
    };
    let alphabet = b"()[]{},:.-+eE0123456789 \n\"abNaninf_";
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..3000 {
        let mut b = bytes.to_vec();
        for _ in 0..1 + rnd(3) {
            let i = rnd(b.len());
            match rnd(3) {
                0 => b[i] = alphabet[rnd(alphabet.len())],
                1 => {
                    let j = (i + rnd(20)).min(b.len());
                    b.drain(i..j);
                }
                _ => b.insert(i, alphabet[rnd(alphabet.len())]),
            }
            if b.is_empty() {
                break;
            }
        }
        let Ok(t) = std::str::from_utf8(&b) else {
            continue;
        };
        match parse("mut.ron", t) {
            Ok(m) => {
                ok += 1;
                let est = PaperEstimator::from_model(&m).expect("a loaded model compiles");
                let _ = est.estimate(&Telemetry {
                    phi_x: 0.01,
                    phi_y: 0.01,
                    omega_s: 150.0,
                    i_x: 0.0,
                    i_y: 0.0,
                });
            }
            Err(e) => {
                refused += 1;
                assert!(e.to_string().starts_with("mut.ron"), "{e}");
            }
        }
    }
    assert!(refused > 1000, "{ok} accepted, {refused} refused");
}

/// A coupled model file with malformed extension surfaces (a missing, misnamed or extra
/// surface, a wrong length, a coefficient beyond any current, degrees beyond the
/// storage) is refused with the file named, never a panic; without extension fields it
/// compiles with no terms.
#[test]
fn coupled_extension_surfaces_are_checked() {
    use gyrowheel_estimator::coupled::file::{CoupledModel, Surface};
    use gyrowheel_estimator::coupled::{COEF_NAMES, EXT_NAMES};
    let surf = |name: &str, n: usize, v: f64| Surface {
        name: name.into(),
        coef: vec![v; n],
        residual_max: 0.0,
        value_max: 1.0,
    };
    let base = CoupledModel {
        format_version: gyrowheel_estimator::model::FORMAT_VERSION,
        kind: gyrowheel_estimator::coupled::file::KIND_COUPLED.into(),
        producer: "test".into(),
        data: "".into(),
        settings: Default::default(),
        envelope: gyrowheel_estimator::model::Envelope {
            tilt_max: 0.07,
            spin_min: 130.0,
            spin_max: 190.0,
            lambda_min: 0.0,
            lambda_max: std::f64::consts::TAU,
        },
        deg_xy: 1,
        deg_z: 1,
        tilt_max: 0.07,
        spin_mid: 160.0,
        spin_half: 30.0,
        kappa: 0.0,
        surfaces: COEF_NAMES
            .iter()
            .map(|n| {
                surf(
                    n,
                    6,
                    if *n == "a_xy" || *n == "a_yx" {
                        1.0
                    } else {
                        0.0
                    },
                )
            })
            .collect(),
        omega_z_surfaces: vec![],
        rate_derivative_surfaces: vec![],
        rate_derivative_degrees: None,
        omega_z_max: None,
        omega_dot_max: None,
    };
    let path = std::path::Path::new("ext.ron");
    let plain = base.compile_extended(path).unwrap();
    assert!(!plain.has_omega_z_terms() && !plain.has_rate_derivative_term());
    // a round trip keeps the optional fields out of a plain file
    assert!(!base.to_ron().contains("omega_z_surfaces"));
    let z = |n: usize| {
        EXT_NAMES[..8]
            .iter()
            .map(|k| surf(k, n, 0.1))
            .collect::<Vec<_>>()
    };
    let d = |n: usize| {
        EXT_NAMES[8..]
            .iter()
            .map(|k| surf(k, n, 0.07))
            .collect::<Vec<_>>()
    };
    let good = CoupledModel {
        omega_z_surfaces: z(6),
        rate_derivative_surfaces: d(1),
        rate_derivative_degrees: Some((0, 0)),
        omega_z_max: None,
        omega_dot_max: None,
        ..base.clone()
    };
    let e = good.compile_extended(path).unwrap();
    assert!(e.has_omega_z_terms() && e.has_rate_derivative_term());
    assert_eq!(e.rate_derivative(0.0, 0.0, 160.0).unwrap()[0][0], 0.07);
    let back = CoupledModel::parse(path, &good.to_ron()).unwrap();
    assert_eq!(back, good);
    let bad = |m: CoupledModel, want: &str| {
        let msg = m.compile_extended(path).unwrap_err().to_string();
        assert!(
            msg.contains("ext.ron") && msg.contains(want),
            "{want}: {msg}"
        );
    };
    let mut m = good.clone();
    m.omega_z_surfaces.pop();
    bad(m, "(missing)");
    let mut m = good.clone();
    m.omega_z_surfaces[3].name = "q_xxz".into();
    bad(m, "q_xxz");
    let mut m = good.clone();
    m.rate_derivative_surfaces.push(surf("d_zz", 1, 0.0));
    bad(m, "d_zz");
    let mut m = good.clone();
    m.omega_z_surfaces[0].coef.pop();
    bad(m, "a_xz");
    let mut m = good.clone();
    m.rate_derivative_surfaces[1].coef[0] = 1e9;
    bad(m, "d_yx");
    let mut m = good.clone();
    m.rate_derivative_degrees = Some((40, 0));
    bad(m, "deg_xy");
    let mut m = good.clone();
    m.rate_derivative_degrees = None; // the model's (1, 1): 6 values each, not 1
    bad(m, "d_xx");
}

/// A byte-order mark is accepted (as in every settings file); bytes that are not
/// UTF-8, a fraction for an integer and brackets nested too deep are
/// named at their line and column in the file's terms, in both kinds of model file.
#[test]
fn model_file_text_in_the_files_terms() {
    use gyrowheel_estimator::coupled::file::CoupledModel;
    let dir = tempfile::tempdir().unwrap();
    let m = synthetic_model(3, 6);
    let text = to_text(&m);
    let p = write(&dir, "bom.ron", &format!("\u{feff}{text}"));
    assert_eq!(load(&p).unwrap(), m);
    assert_eq!(load::read_text(&p).unwrap(), text);
    let mut bytes = text.clone().into_bytes();
    let at = text.find("producer").unwrap();
    bytes.insert(at, 0xff);
    let p = dir.path().join("bytes.ron");
    std::fs::write(&p, &bytes).unwrap();
    let (line, col) = {
        let before = &text[..at];
        (
            before.matches('\n').count() + 1,
            before.rsplit('\n').next().unwrap().chars().count() + 1,
        )
    };
    let e = load(&p).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:{line}:{col}: ", p.display())) && e.contains("not UTF-8"),
        "{e}"
    );
    let e = parse(
        "frac.ron",
        &text.replacen("n_hidden: 6", "n_hidden: 4.5", 1),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("expected an integer") && e.contains("`4.5`"),
        "{e}"
    );
    let i = text.find("w1: [").unwrap() + 5;
    let e = parse("deep.ron", &format!("{}{}", &text[..i], "[".repeat(200)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("nested too deeply") && !e.contains("ron::") && !e.contains("recursion"),
        "{e}"
    );
    let e = CoupledModel::parse(
        std::path::Path::new("c.ron"),
        "\u{feff}(format_version: 1.5)",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("c.ron:1:") && e.contains("expected an integer"),
        "{e}"
    );
}

/// A coupled model file written before the settings were recorded typed (the bench's
/// file: settings as a `{"key": "value"}` map) still loads, its settings read into the
/// typed record; written again it records them typed, and that text loads back to the
/// same model and compiles to the same estimator.
#[test]
fn coupled_settings_old_map_loads_and_is_written_typed() {
    use gyrowheel_estimator::coupled::file::{
        AccuracyRecord, CoupledModel, CoupledSettings, OmegaZTerms, RateDerivativeTerm,
    };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/data/coupled.ron");
    let (old, est) = CoupledModel::load(&path).unwrap();
    let s = &old.settings;
    assert_eq!(
        (s.deg_xy, s.deg_z, s.kappa_scaling, s.conditions),
        (7, 3, true, 903)
    );
    assert_eq!(
        s.condition_fit_rms_max,
        [
            "3.733641569114609e-15".parse().unwrap(),
            "3.57083360615831e-15".parse().unwrap()
        ]
    );
    assert!(s.legacy.is_empty() && s.accuracy.is_none() && s.mount_yaw_corrected.is_none());
    let text = old.to_ron();
    assert!(
        text.contains("settings: (") && text.contains("condition_fit_rms_max: ("),
        "{text}"
    );
    assert!(!text.contains("\"deg_xy\""));
    let again = CoupledModel::parse(&path, &text).unwrap();
    assert_eq!(again, old);
    let est2 = again.compile(&path).unwrap();
    let t = Telemetry {
        phi_x: 0.01,
        phi_y: 0.02,
        omega_s: 150.0,
        i_x: 1e-3,
        i_y: -2e-3,
    };
    assert_eq!(est.estimate(&t), est2.estimate(&t));

    // every key an old file could hold, typed where it has a field, kept where not
    let map = [
        ("mount_yaw_corrected", "1e-3"),
        ("omega_z_terms", "steady method, tests about z, (x+z)/sqrt2, (y+z)/sqrt2 at [-0.05, -0.025, 0.025, 0.05] rad/s"),
        ("rate_derivative_term", "steady method: the held motion's inertia torque per unit case acceleration, averaged over a spin period"),
        ("accuracy_estimate", "2e-9"),
        ("accuracy_interpolation", "1e-9"),
        ("accuracy_noise", "1.5e-9"),
        ("accuracy_yaw", "0e0"),
        ("sigma_current", "3e-6"),
        ("mount_yaw", "1e-3"),
        ("kappa_search", "undetermined: ..."),
        ("deg_xy", "seven"),
    ]
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .into_iter()
    .collect();
    let s = CoupledSettings::from_legacy_map(map);
    assert_eq!(s.mount_yaw_corrected, Some(1e-3));
    assert_eq!(
        s.omega_z_terms,
        Some(OmegaZTerms::Steady {
            rates: vec![-0.05, -0.025, 0.025, 0.05]
        })
    );
    assert_eq!(s.rate_derivative_term, Some(RateDerivativeTerm::Steady));
    assert_eq!(
        s.accuracy,
        Some(AccuracyRecord {
            estimate: 2e-9,
            interpolation: 1e-9,
            noise: 1.5e-9,
            yaw: 0.0,
            sigma_current: 3e-6,
            mount_yaw: 1e-3,
            band: None,
        })
    );
    assert_eq!(s.legacy.len(), 2, "{:?}", s.legacy);
    assert_eq!(s.legacy["deg_xy"], "seven");

    // a typed record with a field of the wrong type is refused at the file's settings
    let bad = text.replacen(
        "deg_xy: 7,\n        deg_z",
        "deg_xy: \"7\",\n        deg_z",
        1,
    );
    assert_ne!(bad, text);
    let e = CoupledModel::parse(&path, &bad).unwrap_err().to_string();
    assert!(e.contains("coupled.ron") && e.contains("settings"), "{e}");
}
