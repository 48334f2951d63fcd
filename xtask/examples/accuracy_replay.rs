//! Measurement study (not a command): the accuracy estimate replayed on the runs that
//! `train_acceptance --save DIR` wrote (each run's campaign, the kept networks' values
//! at the audit's probes and at the truth conditions, the noise-free truth), with no
//! training. Prints per run the networks' true p95 and max |rate error|, the
//! reference surface's own true max, the estimate and its parts, and `--require`'s
//! decision against the truth.
//!
//!     cargo run --release -p xtask --example accuracy_replay -- DIR [--require 2e-6]
//!
//! With `--pairs`, no estimate: each noisy run is set beside the noise-free run of the
//! same unit and seed (the same truth conditions), and the networks' response to the
//! campaign's noise, the difference of their signed rate errors, is measured where the
//! noise-free networks err most (their three worst conditions) against its RMS over
//! all the truth conditions.
//!
//!     cargo run --release -p xtask --example accuracy_replay -- DIR --pairs
//!
//! Three more twin modes measure each part's noise model against the twin's response
//! (docs/lab.md, "Independent noise draws"): `--fold-pairs` (the interpolation part's
//! fold errors against their sd), `--net-pairs` (the networks at the truth conditions
//! against the noise part's sd, at the mean leverage and shaped by the reference's), and
//! `--audit-pairs` (the reference and the networks at the probes against the audit's
//! noise models). `--outliers` prints per run the largest externally studentized residual
//! of the campaign's values about the reference surface. Runs saved with the models'
//! response leverages (`lev_probes`, `lev_truth`: `gaann::response`) get one more column
//! in `--net-pairs` and `--audit-pairs`, the same responses against those, and
//! `--local` replays the estimate as `train` makes it, its noise from them; without it
//! the replay takes the mean leverage (the estimate's fallback).
use anyhow::{Context, Result};
use gyrowheel_dynamics::Unit;
use gyrowheel_gaann::accuracy::{
    fold_errors, noise_parts, probes, rate_errors, reference_basis, CampaignNoise, Reference,
    Smoothing,
};
use gyrowheel_gaann::response::ResponseLeverage;
use gyrowheel_gaann::FitResidual;
use gyrowheel_gaann::{
    decide, estimate_accuracy_at_probes, CampaignData, Requirement, TrainSettings,
};
use gyrowheel_ratetable::{run_campaign, CampaignSettings, CurrentNoise, Grid, LabErrors, Silent};
use gyrowheel_studies::kit::units::draw_deviations;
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

/// Per σ: runs, ratio min and max, within 2x, wrong, undecided, above the requirement,
/// truth min and max.
type Row = (usize, f64, f64, usize, usize, usize, usize, f64, f64);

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
    let unit_seed: u64 = a
        .iter()
        .position(|x| x == "--unit-seed")
        .and_then(|i| a.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(777);
    if a.iter().any(|x| x == "--pairs") {
        return pairs(dir);
    }
    if a.iter().any(|x| x == "--audit-pairs") {
        return audit_pairs(dir);
    }
    if a.iter().any(|x| x == "--outliers") {
        return outliers(dir);
    }
    if a.iter().any(|x| x == "--fold-pairs") {
        return fold_pairs(dir);
    }
    if a.iter().any(|x| x == "--net-pairs") {
        return net_pairs(dir);
    }
    let settings = TrainSettings::from_ron(&std::fs::read_to_string("assets/train.ron")?)?;
    let mut files: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    println!(
        "run sigma | true max, the reference surface's | the estimate before (the sum of its parts) | the estimate, its band | --require | its parts | the inferred current noise | the collapse rule's target variance over the noise floor"
    );
    let mut summary: std::collections::BTreeMap<String, Row> = Default::default();
    for f in files {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&f)?)?;
        let mut data = campaign_of(&v)?;
        // old saved runs have no residuals (11 tests per condition assumed); a
        // regenerated campaign is used only with --regenerate
        if v.get("rms_x").is_some() || a.iter().any(|x| x == "--regenerate") {
            data.residuals = residuals(&v, &data, unit_seed)?;
        }
        let probes = rows::<4>(&v, "probes")?;
        let truth = rows::<7>(&v, "truth")?;
        let tc = rows::<4>(&v, "truth_coef")?;
        let mut e: Vec<f64> = truth.iter().zip(&tc).map(|(t, c)| err(*c, t)).collect();
        e.sort_by(f64::total_cmp);
        let all: Vec<usize> = (0..data.n_rows()).collect();
        let full = Reference::fit(&data, &all, reference_basis(&data)).context("reference")?;
        let ref_max = truth
            .iter()
            .map(|t| err(full.predict([t[0], t[1], t[2]]), t))
            .fold(0.0, f64::max);
        let est = estimate_accuracy_at_probes(&data, &probes, None, None, &settings)?;
        // `--local`: the networks' noise and the audit's from their responses (saved by
        // `train_acceptance`), as `train` counts them; else the mean leverage.
        let local = if a.iter().any(|x| x == "--local") {
            Some(local_of(&v, "lev_probes")?.context("--local: the run has no lev_probes")?)
        } else {
            None
        };
        let sm = smoothing_of(&v)?;
        let det = est.method.contains("determined");
        let noise = CampaignNoise::of(&data, &full, settings.accuracy.rate);
        let np = noise_parts(&data, &probes, sm, local.as_deref(), &noise, &settings, det)
            .context("noise parts")?;
        let new =
            estimate_accuracy_at_probes(&data, &probes, Some(sm), local.as_deref(), &settings)?;
        let tmax = e[e.len() - 1];
        let sigma = v["sigma"].as_f64().unwrap_or(f64::NAN);
        let learn = to_learn(&data)?;
        let bias = np.interp_max + np.audit_max;
        let decision = |r: f64| match decide(&new, r) {
            Requirement::Met => "accept",
            Requirement::NotMet => "refuse",
            _ => "undecided",
        };
        let wrong = |d: &str, r: f64| match d {
            "accept" if tmax > r => " WRONG",
            "refuse" if tmax <= r => " WRONG",
            _ => "",
        };
        let (low, high) = new
            .band
            .map(|b| (b.low, b.high))
            .unwrap_or((new.max, new.max));
        let d = decision(require);
        println!(
            "{} {:.1e} | true {:.2e} ref {:.2e} | before {:.2e} ({:.2}) | estimate {:.2e} ({:.2}) band {:.2e}..{:.2e} | --require {:.0e}: {}{} | bias {:.2e} (interp {:.2e} audit {:.2e} raw {:.2e}) sd {:.1e} m {:.0} edge {:.2} | sig_i {:.1e} {:.1e} | var/floor {:.1} {:.1} {:.1} {:.1}",
            f.file_stem().unwrap().to_string_lossy(),
            sigma,
            tmax,
            ref_max,
            np.interp_max + np.audit_max + np.noise_max,
            (np.interp_max + np.audit_max + np.noise_max).min(est.max) / tmax,
            new.max,
            new.max / tmax,
            low,
            high,
            require,
            d,
            wrong(d, require),
            bias,
            np.interp_max,
            np.audit_max,
            np.audit_raw_max,
            np.sd_max,
            np.independent,
            np.edge,
            np.current_var[0].sqrt(),
            np.current_var[1].sqrt(),
            learn[0],
            learn[1],
            learn[2],
            learn[3],
        );
        let e = summary.entry(format!("{sigma:.0e}")).or_insert((
            0,
            f64::INFINITY,
            0.0f64,
            0,
            0,
            0,
            0,
            f64::INFINITY,
            0.0f64,
        ));
        let ratio = new.max / tmax;
        e.0 += 1;
        e.1 = e.1.min(ratio);
        e.2 = e.2.max(ratio);
        e.3 += usize::from((0.5..=2.0).contains(&ratio));
        e.4 += usize::from(!wrong(d, require).is_empty());
        e.5 += usize::from(d == "undecided");
        e.6 += usize::from(tmax > require);
        e.7 = e.7.min(tmax);
        e.8 = e.8.max(tmax);
    }
    println!("\nsigma (A) | runs | true max | estimate / true | within 2x | --require {require:.0e}: wrong, undecided");
    for k in by_sigma(summary.keys()) {
        let e = summary[&k];
        println!(
            "{k} | {} | {:.2e}-{:.2e} ({} above) | {:.2}-{:.2} | {} of {} | {} wrong, {} undecided",
            e.0, e.7, e.8, e.6, e.1, e.2, e.3, e.0, e.4, e.5
        );
    }
    Ok(())
}

/// The campaign's Eq. (20) residuals of a saved run: from the file when it has them,
/// else the run's campaign regenerated (the unit drawn as `train_acceptance` draws it,
/// the same campaign settings) and checked against the saved coefficients.
fn residuals(v: &Value, data: &CampaignData, unit_seed: u64) -> Result<Vec<FitResidual>> {
    if v.get("rms_x").is_some() {
        let (rx, ry) = (col(v, "rms_x")?, col(v, "rms_y")?);
        let (nx, ny) = (col(v, "n_x")?, col(v, "n_y")?);
        return Ok((0..rx.len())
            .map(|r| FitResidual {
                rms_x: rx[r],
                rms_y: ry[r],
                n_x: nx[r] as usize,
                n_y: ny[r] as usize,
            })
            .collect());
    }
    let name = v["unit"].as_str().context("unit")?;
    let ui: usize = name.trim_start_matches('u').parse()?;
    let seed = v["seed"].as_u64().context("seed")?;
    let sigma = v["sigma"].as_f64().context("sigma")?;
    // the unit as train_acceptance drew it (the Monte Carlo's ±10 % deviations)
    let dev = draw_deviations(ui + 1, 0.10, unit_seed)[ui];
    let unit = Unit::with_deviation(name, dev)?;
    let cs = CampaignSettings {
        seed,
        lab: LabErrors {
            noise: if sigma > 0.0 {
                CurrentNoise::Sigma(sigma)
            } else {
                CurrentNoise::Off
            },
            ..LabErrors::default()
        },
        ..CampaignSettings::default()
    };
    let camp = run_campaign(&unit, &Grid::Paper, &cs, &Silent)?;
    anyhow::ensure!(
        camp.fits.len() == data.n_rows()
            && camp
                .fits
                .iter()
                .zip(&data.delta_rex)
                .all(|(f, d)| f.delta_rex == *d),
        "the regenerated campaign of {name} differs from the saved one (wrong --unit-seed?)"
    );
    Ok(gyrowheel_studies::campaign_data(&camp.fits, "").residuals)
}

/// Per network: the target's variance about the physics baseline over the data's
/// noise floor (both mapped, on every row), what the collapse rules' "nothing to
/// learn" reads.
fn to_learn(data: &CampaignData) -> Result<[f64; 4]> {
    use gyrowheel_estimator::baseline::{self, BaselineKind};
    let inputs: Vec<[f64; 3]> = (0..data.n_rows())
        .map(|r| [data.phi_x[r], data.phi_y[r], data.omega_s[r]])
        .collect();
    let rows: Vec<usize> = (0..data.n_rows()).collect();
    let mut out = [0.0; 4];
    for (k, o) in out.iter_mut().enumerate() {
        let mut ds = data.dataset(k);
        let kind = BaselineKind::of_slot(k);
        let b = baseline::fit(kind, &inputs, &ds.target).context("baseline")?;
        let mut c = [0.0; baseline::N_BASE];
        c[..b.len()].copy_from_slice(&b);
        for (t, x) in ds.target.iter_mut().zip(&inputs) {
            *t -= baseline::eval(kind, &c, *x);
        }
        let im: Vec<_> = ds
            .inputs
            .iter()
            .map(|c| gyrowheel_gaann::fit_minmax(c))
            .collect();
        let tm = gyrowheel_gaann::fit_minmax(&ds.target);
        *o = gyrowheel_gaann::target_variance(&ds, &rows, &tm)
            / gyrowheel_gaann::noise_floor(&ds, &rows, &im, &tm);
    }
    Ok(out)
}

/// The σ labels ("1e-5", …) in the order of their values.
fn by_sigma<'a>(keys: impl Iterator<Item = &'a String>) -> Vec<String> {
    let mut k: Vec<String> = keys.cloned().collect();
    k.sort_by(|a, b| {
        a.parse::<f64>()
            .unwrap_or(0.0)
            .total_cmp(&b.parse::<f64>().unwrap_or(0.0))
    });
    k
}

/// The signed rate error of Eq. (28) on a truth row (see [`err`]).
fn signed_err(c: [f64; 4], t: &[f64; 7]) -> f64 {
    let w = if t[5] == 0.0 {
        -c[3] * t[4] - c[0]
    } else {
        c[2] * t[3] - c[1]
    };
    w - t[6]
}

/// `--pairs`: per noisy run with a noise-free sibling (same unit, same seed), the
/// networks' response to the noise d = e_noisy − e_clean over the truth conditions:
/// its RMS, its largest value, and its value at the noise-free run's three worst
/// conditions, signed so that positive adds to the noise-free error there. Per σ: the
/// RMS of those values over their count, in units of each run's overall RMS (1 if the
/// response were as large there as anywhere), and their mean (0 if it were noise alone).
fn pairs(dir: &str) -> Result<()> {
    let runs = load_runs(dir)?;
    let errs = |v: &Value| -> Result<Vec<f64>> {
        let truth = rows::<7>(v, "truth")?;
        let tc = rows::<4>(v, "truth_coef")?;
        Ok(truth
            .iter()
            .zip(&tc)
            .map(|(t, c)| signed_err(*c, t))
            .collect())
    };
    println!("run sigma | true max: clean, noisy | response RMS, max, max/RMS | at the clean worst three / RMS");
    let mut per_sigma: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for (unit, seed, sigma, v, c) in with_twins(&runs) {
        anyhow::ensure!(
            v["truth"] == c["truth"],
            "{unit} seed {seed}: the noisy and the noise-free runs have different truth conditions"
        );
        let (en, ec) = (errs(v)?, errs(c)?);
        let d: Vec<f64> = en.iter().zip(&ec).map(|(a, b)| a - b).collect();
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
        let dmax = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mut idx: Vec<usize> = (0..ec.len()).collect();
        idx.sort_by(|&i, &j| ec[j].abs().total_cmp(&ec[i].abs()));
        let at: Vec<f64> = idx
            .iter()
            .take(3)
            .map(|&i| d[i] * ec[i].signum() / rms)
            .collect();
        let tmax = |e: &[f64]| e.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        println!(
            "{unit}-s{seed} {sigma} | {:.2e} {:.2e} | {:.2e} {:.2e} {:.2} | {:+.2} {:+.2} {:+.2}",
            tmax(&ec),
            tmax(&en),
            rms,
            dmax,
            dmax / rms,
            at[0],
            at[1],
            at[2]
        );
        per_sigma.entry(sigma.clone()).or_default().extend(at);
    }
    println!("\nsigma (A) | values | at the clean worst conditions: RMS / overall RMS, mean / overall RMS");
    for k in by_sigma(per_sigma.keys()) {
        let v = &per_sigma[&k];
        let n = v.len().max(1) as f64;
        println!(
            "{k} | {} | {:.2} | {:+.2}",
            v.len(),
            (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
            v.iter().sum::<f64>() / n
        );
    }
    Ok(())
}

fn campaign_of(v: &Value) -> Result<CampaignData> {
    Ok(CampaignData {
        source: "replay".into(),
        phi_x: col(v, "phi_x")?,
        phi_y: col(v, "phi_y")?,
        omega_s: col(v, "omega_s")?,
        delta_rex: col(v, "delta_rex")?,
        delta_rey: col(v, "delta_rey")?,
        k_tx: col(v, "k_tx")?,
        k_ty: col(v, "k_ty")?,
        residuals: Vec::new(),
    })
}

/// `--audit-pairs`: per noisy run with a noise-free twin, the audit's noise at the
/// probes measured: the reference's response n_ref = ref_noisy − ref_clean and the
/// networks' n_net = net_noisy − net_clean (single-axis rate errors, Eq. 28), against
/// the model's sd (leverage: vr; the networks' mean leverage: vn).
fn audit_pairs(dir: &str) -> Result<()> {
    let (_, rate, runs) = twin_setup(dir)?;
    println!("run sigma | rms n_ref/sd_r, rms n_net/sd_n, corr | rms (n_net-n_ref)/sqrt(vr-vn), /sqrt(vr), /sqrt(vr+vn) | sup of the same three | response leverage: rms n_net/sd, rms and sup (n_net-n_ref)/sd of the difference");
    for (unit, seed, sigma, v, c) in with_twins(&runs) {
        let (dn, rn, noise) = fitted(v, rate)?;
        let (_, rc, _) = fitted(c, rate)?;
        let (pn, pc) = (rows::<4>(v, "probes")?, rows::<4>(c, "probes")?);
        let g = smoothing_of(v)?.mean_leverage();
        let xs = probes(&dn);
        let (mut a, mut b, mut ab, mut q1, mut q2, mut q3) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut s1, mut s2, mut s3) = (0.0f64, 0.0f64, 0.0f64);
        let mut n = 0.0f64;
        let local = local_of(v, "lev_probes")?;
        let (mut l1, mut l2, mut l3) = (0.0f64, 0.0f64, 0.0f64);
        for (i, &x) in xs.iter().enumerate() {
            let nr = rate_errors(rn.predict(x), rc.predict(x), rate);
            let nn = rate_errors(pn[i], pc[i], rate);
            let r = rn.predict(x);
            let vr = noise.rate_var(rn.leverage(x), [r[2], r[3]]);
            let vn = noise.rate_var(g, [r[2], r[3]]);
            for j in 0..4 {
                let d = nn[j] - nr[j];
                a += nr[j] * nr[j] / vr[j];
                b += nn[j] * nn[j] / vn[j];
                ab += nr[j] * nn[j] / (vr[j] * vn[j]).sqrt();
                let (v1, v2, v3) = ((vr[j] - vn[j]).abs(), vr[j], vr[j] + vn[j]);
                q1 += d * d / v1;
                q2 += d * d / v2;
                q3 += d * d / v3;
                s1 = s1.max(d.abs() / v1.sqrt());
                s2 = s2.max(d.abs() / v2.sqrt());
                s3 = s3.max(d.abs() / v3.sqrt());
                n += 1.0;
                if let Some(l) = &local {
                    let vl = noise.rate_var(l[i].network, [r[2], r[3]])[j];
                    let vd = noise.rate_var(l[i].difference, [r[2], r[3]])[j];
                    l1 += nn[j] * nn[j] / vl;
                    l2 += d * d / vd;
                    l3 = l3.max(d.abs() / vd.sqrt());
                }
            }
        }
        let lt = if local.is_some() {
            format!(" | {:.2} {:.2} {:.2}", (l1 / n).sqrt(), (l2 / n).sqrt(), l3)
        } else {
            String::new()
        };
        println!(
            "{unit}-s{seed} {sigma} | {:.2} {:.2} {:.2} | {:.2} {:.2} {:.2} | {:.2} {:.2} {:.2}{lt}",
            (a / n).sqrt(),
            (b / n).sqrt(),
            ab / (a * b).sqrt(),
            (q1 / n).sqrt(),
            (q2 / n).sqrt(),
            (q3 / n).sqrt(),
            s1,
            s2,
            s3
        );
    }
    Ok(())
}

/// `--net-pairs`: per noisy run with a noise-free twin, the networks' response at the
/// truth conditions against two models of its sd: the mean leverage p/n everywhere, and
/// p/n shaped by the reference's leverage over its mean (rank/rows).
fn net_pairs(dir: &str) -> Result<()> {
    let (_, rate, runs) = twin_setup(dir)?;
    println!("run sigma | mean model: rms, max | shaped: rms, max | at the clean worst: d/sd_mean, d/sd_shaped, shape ratio | response leverage: rms, max, at the clean worst, its sd over the mean model's");
    for (unit, seed, sigma, v, c) in with_twins(&runs) {
        let (dn, rn, noise) = fitted(v, rate)?;
        let g = smoothing_of(v)?.mean_leverage();
        let rank = rn.rank();
        let lm: [f64; 4] = std::array::from_fn(|k| rank[k] as f64 / dn.n_rows() as f64);
        let truth = rows::<7>(v, "truth")?;
        let (tn, tc) = (rows::<4>(v, "truth_coef")?, rows::<4>(c, "truth_coef")?);
        let (mut q1, mut q2, mut m1, mut m2, mut n) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut worst, mut wi) = (0.0f64, 0usize);
        let mut per = Vec::new();
        let local = local_of(v, "lev_truth")?;
        let (mut q3, mut m3) = (0.0f64, 0.0f64);
        let mut per3 = Vec::new();
        for (i, t) in truth.iter().enumerate() {
            let ec = signed_err(tc[i], t);
            let d = signed_err(tn[i], t) - ec;
            let x = [t[0], t[1], t[2]];
            let r = rn.predict(x);
            let lev = rn.leverage(x);
            let sh: [f64; 4] = std::array::from_fn(|k| g[k] * lev[k] / lm[k]);
            let j = if t[5] == 0.0 { 0 } else { 2 };
            let s1 = noise.rate_var(g, [r[2], r[3]])[j].sqrt();
            let s2 = noise.rate_var(sh, [r[2], r[3]])[j].sqrt();
            q1 += (d / s1).powi(2);
            q2 += (d / s2).powi(2);
            m1 = m1.max((d / s1).abs());
            m2 = m2.max((d / s2).abs());
            n += 1.0;
            if ec.abs() > worst {
                worst = ec.abs();
                wi = i;
            }
            per.push((d * ec.signum() / s1, d * ec.signum() / s2, s2 / s1));
            if let Some(l) = &local {
                let s3 = noise.rate_var(l[i].network, [r[2], r[3]])[j].sqrt();
                q3 += (d / s3).powi(2);
                m3 = m3.max((d / s3).abs());
                per3.push((d * ec.signum() / s3, s3 / s1));
            }
        }
        let w = per[wi];
        let w3 = per3
            .get(wi)
            .map(|w3| {
                format!(
                    " | {:.2} {:.2} {:+.2} {:.2}",
                    (q3 / n).sqrt(),
                    m3,
                    w3.0,
                    w3.1
                )
            })
            .unwrap_or_default();
        println!(
            "{unit}-s{seed} {sigma} | {:.2} {:.2} | {:.2} {:.2} | {:+.2} {:+.2} {:.2}{w3}",
            (q1 / n).sqrt(),
            m1,
            (q2 / n).sqrt(),
            m2,
            w.0,
            w.1,
            w.2
        );
    }
    Ok(())
}

/// `--fold-pairs`: the fold errors' response to the noise (the noisy run's signed fold
/// errors against its noise-free twin's at the same held-out conditions), in units of
/// the sd the estimate gives them (`gaann::accuracy::fold_errors`): RMS and largest, for
/// the direction folds at the tilt degree their directions determine; and the largest
/// scaled fold error of the noisy run and of its twin, with its response in sd.
fn fold_pairs(dir: &str) -> Result<()> {
    let (settings, rate, runs) = twin_setup(dir)?;
    println!("run sigma | response / sd: RMS, largest | largest scaled fold error: noisy, noise-free, its response / sd");
    for (unit, seed, sigma, v, c) in with_twins(&runs) {
        let (dn, _, noise) = fitted(v, rate)?;
        let (dc, _, noise_c) = fitted(c, rate)?;
        let fn_ = fold_errors(&dn, &noise, &settings, true).context("folds")?;
        let fc = fold_errors(&dc, &noise_c, &settings, true).context("folds")?;
        let (mut q, mut mx, mut n) = (0.0f64, 0.0f64, 0.0f64);
        let (mut big_n, mut big_c, mut big_d) = (0.0f64, 0.0f64, 0.0f64);
        for (a, b) in fn_.iter().zip(&fc) {
            anyhow::ensure!(a.row == b.row, "{unit} seed {seed}: the folds differ");
            for i in 0..4 {
                let d = (a.error[i] - b.error[i]) / a.sd[i];
                q += d * d;
                mx = mx.max(d.abs());
                n += 1.0;
                if a.factor * a.error[i].abs() > big_n {
                    big_n = a.factor * a.error[i].abs();
                    big_d = d * a.error[i].signum();
                }
                big_c = big_c.max(b.factor * b.error[i].abs());
            }
        }
        println!(
            "{unit}-s{seed} {sigma} | {:.2} {:.2} | {:.2e} {:.2e} {:+.2}",
            (q / n).sqrt(),
            mx,
            big_n,
            big_c,
            big_d
        );
    }
    Ok(())
}

/// `--outliers`: per run, the largest externally studentized residual of the campaign's
/// values (δ_rex, δ_rey, k_tx, k_ty) about the reference surface, its target and
/// condition.
fn outliers(dir: &str) -> Result<()> {
    let mut files: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    for f in files {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&f)?)?;
        let d = campaign_of(&v)?;
        let all: Vec<usize> = (0..d.n_rows()).collect();
        let full = Reference::fit(&d, &all, reference_basis(&d)).context("reference")?;
        let s2 = full.residual_variance();
        let rank = full.rank();
        let n = d.n_rows() as f64;
        let mut best = (0.0f64, 0usize, 0usize);
        let mut tops = Vec::new();
        for r in 0..d.n_rows() {
            let x = [d.phi_x[r], d.phi_y[r], d.omega_s[r]];
            let p = full.predict(x);
            let h = full.leverage(x);
            let t = [d.delta_rex[r], d.delta_rey[r], d.k_tx[r], d.k_ty[r]];
            for k in 0..4 {
                let e = t[k] - p[k];
                let dof = n - rank[k] as f64;
                let sd2 = ((dof * s2[k] - e * e / (1.0 - h[k])) / (dof - 1.0)).max(1e-300);
                let z = e / (sd2 * (1.0 - h[k])).sqrt();
                tops.push(z.abs());
                if z.abs() > best.0 {
                    best = (z.abs(), k, r);
                }
            }
        }
        tops.sort_by(f64::total_cmp);
        let (z, k, r) = best;
        println!(
            "{} | max t {:.2} target {} at phi ({:.4}, {:.4}) ws {:.1} lev {:.3} | 2nd {:.2}",
            f.file_stem().unwrap().to_string_lossy(),
            z,
            k,
            d.phi_x[r],
            d.phi_y[r],
            d.omega_s[r],
            full.leverage([d.phi_x[r], d.phi_y[r], d.omega_s[r]])[k],
            tops[tops.len() - 2]
        );
    }
    Ok(())
}

/// A saved run's campaign, its reference surface on every row, and the campaign's
/// noise inferred from it.
fn fitted(v: &Value, rate: f64) -> Result<(CampaignData, Reference, CampaignNoise)> {
    let d = campaign_of(v)?;
    let all: Vec<usize> = (0..d.n_rows()).collect();
    let full = Reference::fit(&d, &all, reference_basis(&d)).context("reference")?;
    let noise = CampaignNoise::of(&d, &full, rate);
    Ok((d, full, noise))
}

/// The kept networks' [`Smoothing`] of a saved run: per network trainbr's γ plus the
/// physics baseline's features, over the training rows.
fn smoothing_of(v: &Value) -> Result<Smoothing> {
    let gamma = col(v, "gamma")?;
    anyhow::ensure!(gamma.len() == 4, "gamma: 4 networks expected");
    Ok(Smoothing {
        parameters: std::array::from_fn(|k| {
            gamma[k] + gyrowheel_estimator::baseline::BaselineKind::of_slot(k).len() as f64
        }),
        n_train: v["n_train"].as_u64().context("n_train")? as usize,
    })
}

/// The networks' and the reference's response leverages of a saved run at the probes
/// (`lev_probes`) or the truth conditions (`lev_truth`), None in runs saved before
/// `train_acceptance` wrote them.
fn local_of(v: &Value, key: &str) -> Result<Option<Vec<ResponseLeverage>>> {
    if v.get(key).is_none() {
        return Ok(None);
    }
    Ok(Some(
        rows::<12>(v, key)?
            .into_iter()
            .map(|r| ResponseLeverage {
                network: std::array::from_fn(|k| r[k]),
                difference: std::array::from_fn(|k| r[4 + k]),
                reference: std::array::from_fn(|k| r[8 + k]),
            })
            .collect(),
    ))
}

/// What every twin mode starts from: the training settings (`assets/train.ron`), their
/// accuracy rate, and the saved runs of `dir`.
fn twin_setup(dir: &str) -> Result<(TrainSettings, f64, Runs)> {
    let settings = TrainSettings::from_ron(&std::fs::read_to_string("assets/train.ron")?)?;
    let rate = settings.accuracy.rate;
    Ok((settings, rate, load_runs(dir)?))
}

/// The saved runs of `dir` by (unit, seed, σ as printed).
type Runs = std::collections::BTreeMap<(String, u64, String), Value>;

fn load_runs(dir: &str) -> Result<Runs> {
    let mut runs: Runs = Default::default();
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        if p.extension().is_some_and(|e| e == "json") {
            let v: Value = serde_json::from_str(&std::fs::read_to_string(&p)?)?;
            let key = (
                v["unit"].as_str().context("unit")?.to_string(),
                v["seed"].as_u64().context("seed")?,
                format!("{:.0e}", v["sigma"].as_f64().context("sigma")?),
            );
            runs.insert(key, v);
        }
    }
    Ok(runs)
}

/// The noisy runs of `runs` with their noise-free twins (same unit and seed, σ = 0):
/// (unit, seed, σ, the noisy run, its twin).
fn with_twins(runs: &Runs) -> impl Iterator<Item = (&String, u64, &String, &Value, &Value)> {
    runs.iter().filter_map(|((unit, seed, sigma), v)| {
        if sigma == "0e0" {
            return None;
        }
        let c = runs.get(&(unit.clone(), *seed, "0e0".to_string()))?;
        Some((unit, *seed, sigma, v, c))
    })
}
