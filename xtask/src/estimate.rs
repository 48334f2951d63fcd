//! `cargo xtask estimate --model M --input T --output O`: the spacecraft rates from
//! telemetry, with the paper's estimator (Eq. 28, kind `paper-eq28`, see
//! docs/estimator.md) or the coupled one of issue 6 (kind `coupled-second-order`),
//! chosen by the model file's `kind`.
//!
//! Reads telemetry columns `phi_x, phi_y, omega_s, i_x, i_y` (rad, rad/s, A; any order,
//! extra columns carried through), writes every input column in order, then
//! `omega_cx, omega_cy` (rad/s) and `in_envelope`. Input columns already named like an
//! output column are replaced (not duplicated). Rows outside the model's envelope are
//! computed and flagged `in_envelope = false`, never silently extrapolated. On any
//! error: a message naming the file (and line and column), a non-zero exit, and no
//! output file.
use anyhow::{Context, Result};
use gyrowheel_estimator::coupled::file::{CoupledModel, KIND_COUPLED};
use gyrowheel_estimator::model::KIND_PAPER;
use gyrowheel_estimator::{
    load_estimator, parse_header, EnvelopeFlags, RateColumns, RateEstimator, TelemetryColumns,
};
use gyrowheel_io::{Cell, Provenance, Table, TableWriter};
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

/// A loaded model of either kind, with what the provenance records of it.
struct Loaded {
    estimator: Box<dyn RateEstimator>,
    envelope: gyrowheel_estimator::model::Envelope,
    info: serde_json::Value,
}

/// Loads a model file of kind `paper-eq28` (the paper's Eq. 28) or
/// `coupled-second-order` (issue 6), dispatching on its `kind`.
fn load_any(path: &std::path::Path) -> Result<Loaded> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the model file", path.display()))?;
    let header = parse_header(path, &text)?;
    if header.kind == KIND_COUPLED {
        let (m, est) = CoupledModel::load(path)?;
        return Ok(Loaded {
            estimator: est,
            envelope: m.envelope,
            info: serde_json::json!({
                "kind": m.kind,
                "format_version": m.format_version,
                "producer": m.producer,
                "data": m.data,
                "method": "coupled second-order current model, inverted for (omega_cx, omega_cy) (issue 6)",
            }),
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
    })
}

pub fn run(args: Args) -> Result<()> {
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
        let mut cells: Vec<Cell<'_>> = carried.iter().map(|&i| Cell::S(table.cell(r, i))).collect();
        cells.push(Cell::F(omega_cx[r]));
        cells.push(Cell::F(omega_cy[r]));
        cells.push(Cell::B(flags[r].in_envelope()));
        w.push(&cells);
    }
    w.write(&args.output)?;

    let count = |f: EnvelopeFlags| flags.iter().filter(|x| x.contains(f)).count();
    let outside = flags.iter().filter(|x| !x.in_envelope()).count();
    let env = &loaded.envelope;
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
            "rows": n,
            "rows_outside_envelope": outside,
        }),
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use gyrowheel_estimator::synthetic::synthetic_model;
    use gyrowheel_estimator::{PaperEstimator, Telemetry};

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

    /// A coupled model (issue 6) whose currents are the rates (i = ω): the command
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
}
