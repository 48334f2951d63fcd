//! Measurement study (not a command): the accuracy estimate replayed on the runs that
//! `train_acceptance --save DIR` wrote (each run's campaign, the kept networks' values
//! at the audit's probes and at the truth conditions, the noise-free truth), with no
//! training. Prints per run the networks' true p95 and max |rate error|, the
//! reference surface's own true max, the estimate and its parts, and `--require`'s
//! decision against the truth.
//!
//!     cargo run --release -p xtask --example accuracy_replay -- DIR [--require 2e-6]
use anyhow::{Context, Result};
use gyrowheel_gaann::accuracy::{noise_parts, quantile, reference_basis, Reference, Smoothing};
use gyrowheel_gaann::{estimate_accuracy_at_probes, CampaignData, TrainSettings};
use serde_json::Value;

fn col(v: &Value, k: &str) -> Result<Vec<f64>> {
    v[k].as_array()
        .with_context(|| format!("no {k}"))?
        .iter()
        .map(|x| x.as_f64().context("not a number"))
        .collect()
}

fn rows<const N: usize>(v: &Value, k: &str) -> Result<Vec<[f64; N]>> {
    v[k].as_array()
        .with_context(|| format!("no {k}"))?
        .iter()
        .map(|r| {
            let a = r.as_array().context("not a row")?;
            let mut o = [0.0; N];
            for (i, x) in a.iter().enumerate().take(N) {
                o[i] = x.as_f64().context("not a number")?;
            }
            Ok(o)
        })
        .collect()
}

/// |ω̂ − ω| of Eq. (28) with coefficients c = (δ_rex, δ_rey, k_tx, k_ty) on a truth row
/// (φx, φy, ωs, i_x, i_y, axis, ω).
fn err(c: [f64; 4], t: &[f64; 7]) -> f64 {
    let w = if t[5] == 0.0 {
        -c[3] * t[4] - c[0]
    } else {
        c[2] * t[3] - c[1]
    };
    (w - t[6]).abs()
}

fn main() -> Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let dir = a
        .get(1)
        .context("usage: accuracy_replay DIR [--require R]")?;
    let require: f64 = a
        .iter()
        .position(|x| x == "--require")
        .and_then(|i| a.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(2e-6);
    let settings = TrainSettings::from_ron(&std::fs::read_to_string("assets/train.ron")?)?;
    let mut files: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    println!(
        "run sigma | true_p95 true_max ref_max | old_est | interp audit noise | est ratio | require {require:.0e}: accept/truth"
    );
    for f in files {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&f)?)?;
        let data = CampaignData {
            source: "replay".into(),
            phi_x: col(&v, "phi_x")?,
            phi_y: col(&v, "phi_y")?,
            omega_s: col(&v, "omega_s")?,
            delta_rex: col(&v, "delta_rex")?,
            delta_rey: col(&v, "delta_rey")?,
            k_tx: col(&v, "k_tx")?,
            k_ty: col(&v, "k_ty")?,
        };
        let probes = rows::<4>(&v, "probes")?;
        let truth = rows::<7>(&v, "truth")?;
        let tc = rows::<4>(&v, "truth_coef")?;
        let gamma = col(&v, "gamma")?;
        let n_train = v["n_train"].as_u64().context("n_train")? as usize;
        let mut e: Vec<f64> = truth.iter().zip(&tc).map(|(t, c)| err(*c, t)).collect();
        e.sort_by(f64::total_cmp);
        let all: Vec<usize> = (0..data.n_rows()).collect();
        let full = Reference::fit(&data, &all, reference_basis(&data)).context("reference")?;
        let ref_max = truth
            .iter()
            .map(|t| err(full.predict([t[0], t[1], t[2]]), t))
            .fold(0.0, f64::max);
        let est = estimate_accuracy_at_probes(&data, &probes, None, &settings)?;
        let sm = Smoothing {
            parameters: std::array::from_fn(|k| {
                gamma[k] + gyrowheel_estimator::baseline::BaselineKind::of_slot(k).len() as f64
            }),
            n_train,
        };
        let det = est.method.contains("determined");
        let np = noise_parts(&data, &probes, sm, &settings, det).context("noise parts")?;
        let new = estimate_accuracy_at_probes(&data, &probes, Some(sm), &settings)?;
        let quad = (np.interp_max.powi(2) + np.noise_max.powi(2)).sqrt() + np.audit_max;
        let tmax = e[e.len() - 1];
        println!(
            "{} {:.1e} | {:.2e} {:.2e} {:.2e} | {:.2e} ({:.2}) | {:.2e} {:.2e} {:.2e} | {:.2e} {:.2} q {:.2} | {}/{} {} | var {:.1e} {:.1e} {:.1e} {:.1e} g {:.0} {:.0} {:.0} {:.0}",
            f.file_stem().unwrap().to_string_lossy(),
            v["sigma"].as_f64().unwrap_or(f64::NAN),
            quantile(&e, 0.95),
            tmax,
            ref_max,
            est.max,
            est.max / tmax,
            np.interp_max,
            np.audit_max,
            np.noise_max,
            new.max,
            new.max / tmax,
            quad / tmax,
            if new.max <= require { "accept" } else { "reject" },
            if tmax <= require { "good" } else { "bad" },
            if (new.max <= require) == (tmax <= require) {
                "right"
            } else {
                "WRONG"
            },
            np.var[0].sqrt(),
            np.var[1].sqrt(),
            np.var[2].sqrt(),
            np.var[3].sqrt(),
            sm.parameters[0],
            sm.parameters[1],
            sm.parameters[2],
            sm.parameters[3],
        );
    }
    Ok(())
}
