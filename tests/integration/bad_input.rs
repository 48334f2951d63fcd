//! Every malformed input we could think of, tried on the commands through the
//! command line: each gets an error naming the file (and line/column or parameter), and
//! no output file is written. The same list is docs/robustness.md; running this test
//! with `--nocapture` prints that table with the messages as they are now.
use clap::Parser;
use std::path::Path;

struct Case {
    what: &'static str,
    /// command line after `cargo xtask`; `{d}` is the case's directory
    args: &'static str,
    /// files written before the run: (name, content)
    files: Vec<(&'static str, String)>,
    /// outputs that must not exist afterwards
    outputs: &'static [&'static str],
    /// substrings the message must contain
    needles: &'static [&'static str],
}

fn design() -> String {
    std::fs::read_to_string(crate::cli::assets().join("units/design.ron")).unwrap()
}

const RAW_HEAD: &str = "axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y\n";

fn raw_ok() -> String {
    let mut s = String::from(RAW_HEAD);
    for axis in ["x", "y"] {
        for (k, w) in [-0.05, 0.0, 0.05].iter().enumerate() {
            s.push_str(&format!(
                "{axis},0.01,0.0,150.0,{w},{},{}\n",
                0.1 * k as f64,
                -0.2 * k as f64
            ));
        }
    }
    s
}

fn campaign_ok(rows: usize) -> String {
    let mut s = String::from("phi_x,phi_y,omega_s,k_tx,k_ty,delta_rex,delta_rey\n");
    for r in 0..rows {
        let f = r as f64;
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            0.001 * f,
            0.0005 * (f % 7.0),
            133.0 + f,
            0.05 + 1e-4 * f,
            0.05 - 1e-4 * f,
            1e-4 * f,
            -1e-4 * f
        ));
    }
    s
}

fn model_ok() -> String {
    ron::ser::to_string_pretty(
        &gyrowheel_estimator::synthetic::synthetic_model(3, 10),
        ron::ser::PrettyConfig::default(),
    )
    .unwrap()
}

const TEL_HEAD: &str = "phi_x,phi_y,omega_s,i_x,i_y\n";

/// In a case's file text, this private-use character is written as the byte 0xff
/// (never UTF-8): the files are text, a non-UTF-8 byte is spelled so.
const NOT_UTF8: char = '\u{e000}';

fn bytes_of(text: &str) -> Vec<u8> {
    let mut b = Vec::with_capacity(text.len());
    for c in text.chars() {
        if c == NOT_UTF8 {
            b.push(0xff);
        } else {
            b.extend_from_slice(c.encode_utf8(&mut [0; 4]).as_bytes());
        }
    }
    b
}

/// A coupled model file (the scaling's `tilt_max` 0.07, the envelope's 0.0698).
pub(crate) fn coupled_ok() -> String {
    use gyrowheel_estimator::coupled::file::{CoupledModel, Surface, KIND_COUPLED};
    use gyrowheel_estimator::coupled::COEF_NAMES;
    CoupledModel {
        format_version: gyrowheel_estimator::model::FORMAT_VERSION,
        kind: KIND_COUPLED.into(),
        producer: "test".into(),
        data: "".into(),
        settings: Default::default(),
        envelope: gyrowheel_estimator::model::Envelope {
            tilt_max: 0.0698,
            spin_min: 133.52,
            spin_max: 180.64,
            lambda_min: 0.0,
            lambda_max: std::f64::consts::FRAC_PI_2,
        },
        deg_xy: 1,
        deg_z: 1,
        tilt_max: 0.07,
        spin_mid: 157.08,
        spin_half: 23.56,
        kappa: 0.0,
        surfaces: COEF_NAMES
            .iter()
            .map(|n| Surface {
                name: n.to_string(),
                coef: vec![
                    if *n == "a_xy" || *n == "a_yx" {
                        1.0
                    } else {
                        0.0
                    };
                    6
                ],
                residual_max: 0.0,
                value_max: 1.0,
            })
            .collect(),
        omega_z_surfaces: vec![],
        rate_derivative_surfaces: vec![],
        rate_derivative_degrees: None,
        omega_z_max: None,
        omega_dot_max: None,
    }
    .to_ron()
}

/// A time series for `allan`: 200 samples every 0.1 s, `gap` samples missing after
/// the 100th, the rate `rate(k)`.
fn series(gap: usize, rate: impl Fn(usize) -> f64) -> String {
    let mut s = String::from("time,w\n");
    for k in 0..200 {
        let t = if k < 100 { k } else { k + gap } as f64 * 0.1;
        s.push_str(&format!("{t:?},{:?}\n", rate(k)));
    }
    s
}

fn cases() -> Vec<Case> {
    let m = model_ok();
    vec![
        Case {
            what: "unit: negative inertia",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/o.csv",
            files: vec![
                (
                    "u.ron",
                    design().replace("i_rt: 3.458e-3", "i_rt: -3.458e-3"),
                ),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n".into(),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["u.ron", "`i_rt`", "positive"],
        },
        Case {
            what: "unit: truncated file",
            args: "campaign --unit {d}/u.ron --out {d}/out",
            files: vec![("u.ron", design()[..300].to_string())],
            outputs: &["out/campaign.csv", "out/rate_table_raw.csv"],
            needles: &["u.ron:"],
        },
        Case {
            what: "unit: empty spin range",
            args: "campaign --unit {d}/u.ron --out {d}/out",
            files: vec![(
                "u.ron",
                design().replace("spin_max: 180.64", "spin_max: 133.0"),
            )],
            outputs: &["out/campaign.csv"],
            needles: &["u.ron", "`spin_max`"],
        },
        Case {
            what: "grid CSV: tilt in degrees",
            args: "campaign --unit {d}/u.ron --grid {d}/g.csv --out {d}/out",
            files: vec![
                ("u.ron", design()),
                ("g.csv", "phi_x,phi_y,omega_s\n2.0,0,150\n".into()),
            ],
            outputs: &["out/campaign.csv", "out/rate_table_raw.csv"],
            needles: &["g.csv", "line 2"],
        },
        Case {
            what: "grid CSV: missing column",
            args: "campaign --unit {d}/u.ron --grid {d}/g.csv --out {d}/out",
            files: vec![("u.ron", design()), ("g.csv", "phi_x,phi_y\n0,0\n".into())],
            outputs: &["out/campaign.csv"],
            needles: &["g.csv", "omega_s"],
        },
        Case {
            what: "raw: missing column",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![(
                "r.csv",
                raw_ok()
                    .replace(",i_y\n", "\n")
                    .lines()
                    .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string() + "\n")
                    .collect::<String>()
                    .replacen(
                        "axis,phi_x,phi_y,omega_s,table_rate\n",
                        "axis,phi_x,phi_y,omega_s,table_rate,i_x\n",
                        1,
                    ),
            )],
            outputs: &["c.csv"],
            needles: &["r.csv", "i_y"],
        },
        Case {
            what: "raw: duplicated column",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![(
                "r.csv",
                raw_ok()
                    .replacen("i_y\n", "i_y,i_x\n", 1)
                    .lines()
                    .enumerate()
                    .map(|(k, l)| {
                        if k == 0 {
                            l.to_string() + "\n"
                        } else {
                            l.to_string() + ",0\n"
                        }
                    })
                    .collect(),
            )],
            outputs: &["c.csv"],
            needles: &["r.csv", "more than once"],
        },
        Case {
            what: "raw: NaN current",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![("r.csv", raw_ok().replacen(",0.1,", ",NaN,", 1))],
            outputs: &["c.csv"],
            needles: &["r.csv", "line"],
        },
        Case {
            what: "raw: infinite rate",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![("r.csv", raw_ok().replacen(",0.05,", ",inf,", 1))],
            outputs: &["c.csv"],
            needles: &["r.csv", "line"],
        },
        Case {
            what: "raw: unknown axis",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![("r.csv", raw_ok().replacen("\nx,", "\nz,", 1))],
            outputs: &["c.csv"],
            needles: &["r.csv", "line 2", "axis"],
        },
        Case {
            what: "raw: a condition with one rate",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![(
                "r.csv",
                format!("{RAW_HEAD}x,0.01,0,150,0.05,0.1,0.2\ny,0.01,0,150,0.05,0.1,0.2\n"),
            )],
            outputs: &["c.csv"],
            needles: &["r.csv", "line"],
        },
        Case {
            what: "raw: a condition with one axis only",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![(
                "r.csv",
                raw_ok()
                    .lines()
                    .filter(|l| !l.starts_with("y,"))
                    .map(|l| l.to_string() + "\n")
                    .collect(),
            )],
            outputs: &["c.csv"],
            needles: &["r.csv"],
        },
        Case {
            what: "raw: empty file",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![("r.csv", String::new())],
            outputs: &["c.csv"],
            needles: &["r.csv", "empty"],
        },
        Case {
            what: "campaign: fewer rows than the split needs",
            args: "train --data {d}/c.csv --output {d}/m.ron",
            files: vec![("c.csv", campaign_ok(4))],
            outputs: &["m.ron"],
            needles: &["c.csv"],
        },
        Case {
            what: "campaign: a constant column",
            args: "train --data {d}/c.csv --output {d}/m.ron",
            files: vec![("c.csv", {
                let mut s = String::from("phi_x,phi_y,omega_s,k_tx,k_ty,delta_rex,delta_rey\n");
                for r in 0..40 {
                    s.push_str(&format!(
                        "{},{},150.0,0.05,{},{},{}\n",
                        0.001 * r as f64,
                        0.0002 * r as f64,
                        0.05 + 1e-5 * r as f64,
                        1e-5 * r as f64,
                        2e-5 * r as f64
                    ));
                }
                s
            })],
            outputs: &["m.ron"],
            needles: &["omega_s", "constant"],
        },
        Case {
            what: "campaign: NaN",
            args: "train --data {d}/c.csv --output {d}/m.ron",
            files: vec![("c.csv", campaign_ok(40).replacen("0.05,", "NaN,", 1))],
            outputs: &["m.ron"],
            needles: &["c.csv", "line"],
        },
        Case {
            what: "model: truncated",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", m[..m.len() / 2].to_string()),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron:"],
        },
        Case {
            what: "model: wrong format version",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                (
                    "m.ron",
                    m.replacen("format_version: 1", "format_version: 99", 1),
                ),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "format_version"],
        },
        Case {
            what: "model: hand-edited weight to NaN",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", {
                    let i = m.find("b2: ").unwrap();
                    let j = i + m[i..].find(',').unwrap();
                    format!("{}b2: NaN{}", &m[..i], &m[j..])
                }),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "b2"],
        },
        Case {
            what: "model: wrong kind",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", m.replacen("paper-eq28", "something-else", 1)),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "kind"],
        },
        Case {
            what: "telemetry: missing column",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", m.clone()),
                ("t.csv", "phi_x,phi_y,omega_s,i_x\n0,0,150,0\n".into()),
            ],
            outputs: &["o.csv"],
            needles: &["t.csv", "i_y"],
        },
        Case {
            what: "telemetry: infinite current",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", m.clone()),
                ("t.csv", format!("{TEL_HEAD}0,0,150,inf,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["t.csv", "line 2", "i_x"],
        },
        Case {
            what: "telemetry: header only",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![("m.ron", m.clone()), ("t.csv", TEL_HEAD.into())],
            outputs: &["o.csv"],
            needles: &["t.csv"],
        },
        Case {
            what: "evaluate: model missing",
            args: "evaluate --model {d}/nope.ron --unit {d}/u.ron --out {d}/ev",
            files: vec![("u.ron", design())],
            outputs: &["ev/eval.json"],
            needles: &["nope.ron"],
        },
        Case {
            what: "calibrate: no diagonal tests",
            args: "calibrate --raw {d}/r.csv --output {d}/m.ron",
            files: vec![("r.csv", raw_ok())],
            outputs: &["m.ron"],
            needles: &["r.csv", "xy"],
        },
        Case {
            what: "raw: 200 000 columns, one twice (the check is linear)",
            args: "fit --raw {d}/r.csv --output {d}/c.csv",
            files: vec![("r.csv", {
                let mut h: Vec<String> = (0..200_000).map(|i| format!("c{i}")).collect();
                h.push("c7".into());
                h.join(",") + "\n"
            })],
            outputs: &["c.csv"],
            needles: &["r.csv", "line 1", "`c7`", "more than once"],
        },
        Case {
            what: "fit: output is the raw input",
            args: "fit --raw {d}/r.csv --output {d}/r.csv",
            files: vec![("r.csv", raw_ok())],
            outputs: &[],
            needles: &["--output", "--raw", "r.csv", "same file"],
        },
        Case {
            what: "steady: output is the condition input",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/c.csv",
            files: vec![
                ("u.ron", design()),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n".into(),
                ),
            ],
            outputs: &[],
            needles: &["--output", "--input", "c.csv", "same file"],
        },
        Case {
            what: "steady: output is the unit file",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/./u.ron",
            files: vec![
                ("u.ron", design()),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n".into(),
                ),
            ],
            outputs: &[],
            needles: &["--output", "--unit", "same file"],
        },
        Case {
            what: "estimate: output is the model file",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/m.ron",
            files: vec![
                ("m.ron", m.clone()),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &[],
            needles: &["--output", "--model", "same file"],
        },
        Case {
            what: "campaign: grid file is where an output goes",
            args: "campaign --unit {d}/u.ron --grid {d}/campaign.csv --out {d}",
            files: vec![
                ("u.ron", design()),
                ("campaign.csv", "phi_x,phi_y,omega_s\n0,0,150\n".into()),
            ],
            outputs: &["rate_table_raw.csv"],
            needles: &["--out", "holds the input"],
        },
        Case {
            what: "calibrate: output is the raw input",
            args: "calibrate --raw {d}/r.csv --output {d}/r.csv",
            files: vec![("r.csv", raw_ok())],
            outputs: &[],
            needles: &["--output", "--raw", "same file"],
        },
        Case {
            what: "telemetry: a finite but extreme current (1e308)",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", m.clone()),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n0,0,150,1e308,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["t.csv", "line 3", "`i_x`", "out of range"],
        },
        Case {
            what: "telemetry: a number beyond f64 (1e999)",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", m.clone()),
                ("t.csv", format!("{TEL_HEAD}0,0,1e999,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["t.csv", "line 2", "`omega_s`", "too large"],
        },
        Case {
            what: "telemetry file missing",
            args: "estimate --model {d}/m.ron --input {d}/nope.csv --output {d}/o.csv",
            files: vec![("m.ron", m.clone())],
            outputs: &["o.csv"],
            needles: &["nope.csv: cannot read: No such file"],
        },
        Case {
            what: "steady: a condition outside the unit's tilt envelope",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/o.csv",
            files: vec![
                ("u.ron", design()),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n0.0873,0,150,0,0\n".into(),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["c.csv", "line 3", "`phi_x`", "envelope"],
        },
        Case {
            what: "steady: a spin rate outside the unit's envelope",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/o.csv",
            files: vec![
                ("u.ron", design()),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,400,0,0\n".into(),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["c.csv", "line 2", "`omega_s`", "envelope"],
        },
        Case {
            what: "steady: k_c(φ) near zero inside the envelope (κ = 195 rad⁻²)",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/o.csv",
            files: vec![
                ("u.ron", design().replace("kappa: 20.0", "kappa: 195.0")),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0.069,0,150,0,0\n".into(),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["c.csv", "line 2", "k_c"],
        },
        Case {
            what: "campaign: paper grid on a unit with a 2° envelope",
            args: "campaign --unit {d}/u.ron --out {d}/out",
            files: vec![(
                "u.ron",
                design().replace("tilt_max_deg: 4.0", "tilt_max_deg: 2.0"),
            )],
            outputs: &["out/campaign.csv", "out/rate_table_raw.csv"],
            needles: &["grid `paper`", "envelope", "design"],
        },
        Case {
            what: "campaign settings: 10^18 table rates",
            args: "campaign --unit {d}/u.ron --config {d}/c.ron --out {d}/out",
            files: vec![
                ("u.ron", design()),
                (
                    "c.ron",
                    "(rates: Even(count: 1000000000000000000, max: 0.05))".into(),
                ),
            ],
            outputs: &["out/campaign.csv"],
            needles: &["c.ron", "rates.count", "limit of 1001"],
        },
        Case {
            what: "campaign settings: 10^9 steps per period",
            args: "campaign --unit {d}/u.ron --config {d}/c.ron --out {d}/out --method closed-loop",
            files: vec![
                ("u.ron", design()),
                (
                    "c.ron",
                    "(closed_loop: (steps_per_period: 1000000000))".into(),
                ),
            ],
            outputs: &["out/campaign.csv"],
            needles: &["c.ron", "closed_loop.steps_per_period", "limit"],
        },
        Case {
            what: "campaign settings: a fraction for an integer",
            args: "campaign --unit {d}/u.ron --config {d}/c.ron --out {d}/out",
            files: vec![
                ("u.ron", design()),
                ("c.ron", "(steady_points: 4.5)".into()),
            ],
            outputs: &["out/campaign.csv"],
            needles: &["c.ron:1:", "expected an integer", "4.5"],
        },
        Case {
            what: "unit file with a byte-order mark: read, its bad value named",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/o.csv",
            files: vec![
                (
                    "u.ron",
                    format!("\u{feff}{}", design().replace("k_c0: 0.05", "k_c0: -0.05")),
                ),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n".into(),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["u.ron", "`k_c0`"],
        },
        Case {
            what: "model: an absurdly wide envelope (tilt_max = 1e300)",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", {
                    let i = m.find("tilt_max: ").unwrap();
                    let j = i + m[i..].find(',').unwrap();
                    format!("{}tilt_max: 1e300{}", &m[..i], &m[j..])
                }),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "envelope.tilt_max"],
        },
        Case {
            what: "model: a weight making outputs of 1e305",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", {
                    let i = m.find("b2: ").unwrap();
                    let j = i + m[i..].find(',').unwrap();
                    format!("{}b2: 1e305{}", &m[..i], &m[j..])
                }),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "network `", "1e6"],
        },
        Case {
            what: "pipeline: configuration with an unknown field",
            args: "pipeline --config {d}/p.ron --out {d}/res",
            files: vec![(
                "p.ron",
                "(unit: \"u.ron\", grid: \"paper\", train: \"t.ron\", seed: 1, colour: 3)".into(),
            )],
            outputs: &["res/report.md", "res/campaign.csv"],
            needles: &["p.ron", "colour"],
        },
        Case {
            what: "model: a weight of 1e308 (finite, overflowing once scaled)",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", {
                    let i = m.find("w1: [").unwrap() + 5;
                    let j = i + m[i..].find(',').unwrap();
                    format!("{}1e308{}", &m[..i], &m[j..])
                }),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "`w1[0]` = 1e308", "too large"],
        },
        Case {
            what: "model: a min-max range too wide for a 64-bit float",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", {
                    let i = m.find("target_map: (").unwrap() + 13;
                    let j = i + m[i..].find(')').unwrap();
                    format!("{}xmin: -1e308, xmax: 1e308{}", &m[..i], &m[j..])
                }),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "`target_map`", "too wide"],
        },
        Case {
            what: "model file with a byte-order mark: read, its bad value named",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", {
                    let i = m.find("b2: ").unwrap();
                    let j = i + m[i..].find(',').unwrap();
                    format!("\u{feff}{}b2: NaN{}", &m[..i], &m[j..])
                }),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "`b2[0]` = NaN"],
        },
        Case {
            what: "train settings: a fraction for n_hidden",
            args: "train --data {d}/c.csv --config {d}/t.ron --output {d}/m.ron",
            files: vec![
                ("c.csv", campaign_ok(40)),
                ("t.ron", "(n_hidden: 4.5)".into()),
            ],
            outputs: &["m.ron"],
            needles: &["t.ron:1:", "training settings", "an integer", "`4.5`"],
        },
        Case {
            what: "campaign: table rates too small to move the currents (a fit in memory)",
            args: "campaign --unit {d}/u.ron --grid {d}/g.csv --config {d}/c.ron --out {d}/out",
            files: vec![
                ("u.ron", design()),
                ("g.csv", "phi_x,phi_y,omega_s\n0.01,0,150\n".into()),
                ("c.ron", "(rates: List([1e-300, 2e-300]))".into()),
            ],
            outputs: &["out/campaign.csv", "out/rate_table_raw.csv"],
            needles: &[
                "simulated campaign: condition (phi_x = 0.01",
                "does not vary",
            ],
        },
        Case {
            what: "range settings naming a missing unit, no train.ron beside them",
            args: "range --config {d}/r.ron --out {d}/out",
            files: vec![("r.ron", "(unit: \"nope.ron\")".into())],
            outputs: &["out/range.md"],
            needles: &["r.ron: `unit`: cannot read", "nope.ron"],
        },
        Case {
            what: "coupled model: NaN for the scaling's tilt_max",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                (
                    "m.ron",
                    coupled_ok().replacen("tilt_max: 0.07,", "tilt_max: NaN,", 1),
                ),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron", "`tilt_max` = NaN"],
        },
        Case {
            what: "model: brackets nested 300 deep",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", {
                    let i = m.find("producer:").unwrap();
                    format!("{}notes: {}", &m[..i], "[".repeat(300))
                }),
                ("t.csv", format!("{TEL_HEAD}0,0,150,0,0\n")),
            ],
            outputs: &["o.csv"],
            needles: &["m.ron:", "nested too deeply"],
        },
        Case {
            what: "telemetry: a byte that is not UTF-8",
            args: "estimate --model {d}/m.ron --input {d}/t.csv --output {d}/o.csv",
            files: vec![
                ("m.ron", m.clone()),
                (
                    "t.csv",
                    format!("{TEL_HEAD}0,0,150,0,0\n0,é{NOT_UTF8},150,0,0\n"),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["t.csv: line 3, column 2 `phi_y`", "not UTF-8", "0xff"],
        },
        Case {
            what: "unit file: a byte that is not UTF-8",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/o.csv",
            files: vec![
                (
                    "u.ron",
                    design().replacen("name: \"", &format!("name: \"é{NOT_UTF8}"), 1),
                ),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n".into(),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["u.ron:", "not UTF-8"],
        },
        Case {
            what: "allan: a gap of 5 samples in the time stamps",
            args: "allan --input {d}/s.csv --out {d}/out",
            files: vec![("s.csv", series(5, |k| (k as f64 * 1.7).sin()))],
            outputs: &[
                "out/allan.csv",
                "out/allan_terms.json",
                "out/allan_psd.csv",
                "out/allan.png",
            ],
            needles: &[
                "s.csv: line 102, column 1 `time`",
                "a gap",
                "at t = 10.5 s",
                "5 sample(s) missing",
            ],
        },
        Case {
            what: "allan: a constant series",
            args: "allan --input {d}/s.csv --out {d}/out",
            files: vec![("s.csv", series(0, |_| 0.5))],
            outputs: &[
                "out/allan.csv",
                "out/allan_terms.json",
                "out/allan_psd.csv",
                "out/allan.png",
            ],
            needles: &["s.csv", "`w`", "constant"],
        },
        Case {
            what: "unit: an inertia of 1e308",
            args: "steady --unit {d}/u.ron --input {d}/c.csv --output {d}/o.csv",
            files: vec![
                ("u.ron", design().replace("i_rt: 3.458e-3", "i_rt: 1e308")),
                (
                    "c.csv",
                    "phi_x,phi_y,omega_s,omega_cx,omega_cy\n0,0,150,0,0\n".into(),
                ),
            ],
            outputs: &["o.csv"],
            needles: &["u.ron", "`i_rt` = 1e308", "too large"],
        },
    ]
}

#[test]
fn every_malformed_input_is_refused_naming_the_file_and_nothing_is_written() {
    let mut table = String::from("| input | command | error |\n|---|---|---|\n");
    for c in cases() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for (name, text) in &c.files {
            std::fs::write(d.join(name), bytes_of(text)).unwrap();
        }
        let line = c.args.replace("{d}", &d.display().to_string());
        let argv: Vec<&str> = std::iter::once("cargo xtask")
            .chain(line.split_whitespace())
            .collect();
        let cli = xtask::Cli::try_parse_from(argv).unwrap_or_else(|e| panic!("{}: {e}", c.what));
        let err = match xtask::run(cli.command) {
            Ok(()) => panic!("{}: accepted", c.what),
            Err(e) => xtask::message(&e),
        };
        for n in c.needles {
            assert!(
                err.contains(n),
                "{}: `{n}` not in the message: {err}",
                c.what
            );
        }
        for (name, text) in &c.files {
            let now = std::fs::read(d.join(name)).unwrap_or_default();
            assert!(
                now == bytes_of(text),
                "{}: input {name} was changed",
                c.what
            );
        }
        // in the file's terms: no library option or fake location, no 309-digit number
        for bad in [
            "ron::",
            "recursion_limit",
            "line 0",
            "byte index",
            "(campaign)",
        ] {
            assert!(
                !err.contains(bad),
                "{}: `{bad}` in the message: {err}",
                c.what
            );
        }
        let digits = err
            .split(|ch: char| !ch.is_ascii_digit())
            .map(str::len)
            .max()
            .unwrap_or(0);
        assert!(digits <= 20, "{}: a {digits}-digit number: {err}", c.what);
        for o in c.outputs {
            let p = d.join(o);
            assert!(!p.exists(), "{}: {} was written", c.what, p.display());
            assert!(
                !gyrowheel_io::Provenance::sidecar_path(&p).exists(),
                "{}: sidecar of {o} written",
                c.what
            );
        }
        let leftovers: Vec<_> = walk(d)
            .into_iter()
            .filter(|p| p.contains(".tmp-"))
            .collect();
        assert!(
            leftovers.is_empty(),
            "{}: temporary files left: {leftovers:?}",
            c.what
        );
        let cmd = c.args.split_whitespace().next().unwrap();
        table.push_str(&format!(
            "| {} | `{}` | {} |\n",
            c.what,
            cmd,
            err.replace(&d.display().to_string(), "DIR")
                .replace('|', "\\|")
                .replace('\n', " ")
        ));
    }
    eprintln!("{table}");
}

fn walk(d: &Path) -> Vec<String> {
    let mut v = Vec::new();
    if let Ok(rd) = std::fs::read_dir(d) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                v.extend(walk(&p));
            } else {
                v.push(p.display().to_string());
            }
        }
    }
    v
}

#[test]
fn out_of_envelope_telemetry_is_flagged_not_extrapolated_silently() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("m.ron"), model_ok()).unwrap();
    // 5° tilt (beyond 4°), 200 rad/s (beyond 180.64), a direction outside the quadrant
    std::fs::write(d.join("t.csv"), format!("{TEL_HEAD}0.0873,0,150,0,0\n0.01,0.01,200,0,0\n-0.02,-0.02,150,0,0\n0.01,0.01,150,0,0\n")).unwrap();
    let line = format!(
        "estimate --model {0}/m.ron --input {0}/t.csv --output {0}/o.csv",
        d.display()
    );
    let cli =
        xtask::Cli::try_parse_from(std::iter::once("cargo xtask").chain(line.split_whitespace()))
            .unwrap();
    xtask::run(cli.command).unwrap();
    let t = gyrowheel_io::Table::read(d.join("o.csv")).unwrap();
    assert_eq!(
        t.str_column("in_envelope").unwrap(),
        vec!["false", "false", "false", "true"]
    );
}
