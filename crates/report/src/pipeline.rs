//! `report.md`: the paper's results beside ours. Every number of ours comes from the
//! run's outcome in memory (the same values its `model.ron`, `eval.json`,
//! `ablation.json` and `campaign.csv` hold); the only numbers written here are the
//! paper's printed values, labelled as the paper's.
use crate::plot::{scatter_panels, ScatterPanel, Series};
use crate::Result;
use gyrowheel_estimator::model::PaperModel;
use gyrowheel_studies::ablation::{Ablation, AblationSummary, GaFinding};
use gyrowheel_studies::evaluate::RateMode;
use gyrowheel_studies::evaluate::{AxisErrors, EvalReport};
use gyrowheel_studies::pipeline::Dominance;
use gyrowheel_studies::pipeline::{Config, Outcome, StageTime};
use gyrowheel_studies::stats::Range3;
use gyrowheel_studies::Stats;
use std::fmt::Write as _;
use std::path::Path;

pub use gyrowheel_studies::table2::PAPER_TABLE2;

/// The paper's Table 5: MSE training, validation, testing for ANN 1–4 (δ_rex, δ_rey,
/// k_tx, k_ty).
pub const PAPER_TABLE5: [[f64; 3]; 4] = [
    [1.1142e-8, 7.3956e-9, 1.5940e-8],
    [7.7689e-9, 1.6244e-8, 1.0707e-8],
    [1.7201e-9, 9.4487e-10, 7.4277e-10],
    [5.8538e-10, 8.4108e-10, 1.2611e-9],
];

/// The paper's Table 6 output biases ²b₁ of ANN 1–4.
pub const PAPER_TABLE6_B2: [f64; 4] = [3.7141, -2.1126, 0.8952, 1.0207];

/// The paper's Table 1 (design values).
pub const PAPER_TABLE1: [(&str, &str, &str); 8] = [
    ("i_rt", "I_rt", "3.458e-3 kg·m²"),
    ("i_rs", "I_rs", "6.402e-3 kg·m²"),
    ("i_gt", "I_gt", "1.276e-5 kg·m²"),
    ("i_gs", "I_gs", "1.805e-5 kg·m²"),
    ("k_x", "K_x", "0.092 N·m/rad"),
    ("k_y", "K_y", "0.092 N·m/rad"),
    ("c_g", "C_g", "3.100e-8 N·m/(rad/s)"),
    ("", "", ""),
];

/// What the report is made from: the pipeline's settings and its outcome, in memory.
pub struct Inputs<'a> {
    /// How the report names the configuration (its file, as given).
    pub config_label: &'a str,
    /// The pipeline's settings, as run (every study's settings, the seed, the unit).
    pub config: &'a Config,
    /// The pipeline's outcome in memory: every study's result the report renders.
    pub outcome: &'a Outcome,
    /// Every stage's time, the report's excluded.
    pub timings: &'a [StageTime],
}

/// Formats a number as the report does: 4 decimals of mantissa.
pub fn e4(v: f64) -> String {
    format!("{v:.4e}")
}

fn pct(v: f64) -> String {
    format!("{:.1} %", 100.0 * v)
}

/// A difference in units of the paper's last printed digit, signed, 2 decimals.
fn digits(d: f64) -> String {
    format!("{d:+.2}")
}

const NET_NAMES: [&str; 4] = ["δ_rex", "δ_rey", "k_tx", "k_ty"];

/// The pipeline's report: `report.md`'s text (the studies beyond the paper
/// appended), written by [`write_pipeline`] with Fig. 9.
pub fn markdown(inp: &Inputs<'_>) -> Result<String> {
    let o = inp.outcome;
    let mut md = render(
        inp,
        &o.training.model,
        &o.evaluation.report,
        o.ablation.as_ref().map(|a| &a.0),
    )?;
    if let Some(c) = &o.coupled {
        md.push('\n');
        md.push_str(&crate::coupled::markdown(c));
        md.push_str("Files: `coupled/coupled.json`, the coupled model files `coupled/model-<unit>.ron` (read by `cargo xtask estimate`).\n");
    }
    if let Some(n) = &o.noise {
        md.push('\n');
        md.push_str(&crate::noise::markdown(n, "noise/"));
    }
    if let Some(m) = &o.montecarlo {
        md.push('\n');
        md.push_str(&crate::montecarlo::markdown(m, "montecarlo/"));
    }
    if let Some(g) = &o.gyro {
        md.push('\n');
        md.push_str(&crate::gyro::markdown(g, "gyro/"));
    }
    if let Some(l) = &o.lab_coupled {
        md.push('\n');
        md.push_str(&crate::lab_coupled::markdown(l, "lab/"));
    }
    md.push_str(&crate::datasheet::pipeline_section(o.datasheet.as_ref()));
    Ok(md)
}

/// Fig. 9 of the pipeline's model into `path`.
pub fn fig9_file(inp: &Inputs<'_>, path: &Path) -> Result<()> {
    fig9(inp, path)
}

fn fig9(inp: &Inputs<'_>, p: &Path) -> Result<()> {
    let d = &inp.outcome.data;
    let split = &inp.outcome.training.split;
    let targets = [&d.delta_rex, &d.delta_rey, &d.k_tx, &d.k_ty];
    let units = ["rad/s", "rad/s", "(rad/s)/A", "(rad/s)/A"];
    // The outputs as the runtime estimator computes them from the model file (with its
    // baseline, if the model has one), and their R per split.
    let f = &inp.outcome.findings;
    let out = &f.outputs;
    let panels: Vec<ScatterPanel> = (0..4)
        .map(|k| {
            let [train, validation, test] = f.full_target_one_minus_r[k];
            let group = |label: &str, rows: &[usize]| Series {
                label: label.to_string(),
                points: rows.iter().map(|&i| (targets[k][i], out[i][k])).collect(),
            };
            ScatterPanel {
                title: format!(
                    "ANN {} ({}): 1 − R train {:.1e}, val {:.1e}, test {:.1e}",
                    k + 1,
                    NET_NAMES[k],
                    train,
                    validation,
                    test
                ),
                x_label: format!("target ({})", units[k]),
                y_label: format!("output ({})", units[k]),
                groups: vec![
                    group("training", &split.train),
                    group("validation", &split.validation),
                    group("test", &split.test),
                ],
            }
        })
        .collect();
    scatter_panels(
        p,
        "Fig. 9: GA-ANN outputs against targets (campaign data)",
        &panels,
        2,
    )?;
    Ok(())
}

/// The names of the baseline's features of network `k` (docs of the estimator's
/// `baseline` module, in its order).
fn baseline_feature_names(k: usize) -> Vec<String> {
    if k < 2 {
        let mut v = Vec::new();
        for a in ["φx", "φy"] {
            for g in ["1/w", "w"] {
                v.push(format!("{a}·{g}"));
                v.push(format!("{a}·{g}·p"));
                v.push(format!("{a}·{g}·p²"));
            }
        }
        v.push("1".into());
        v
    } else {
        ["1/w", "p/w", "p²/w", "1", "w", "q/w", "q·w", "p·w"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
}

/// Figs. 3 and 10 on log axes: |error| against tilt for both methods, the largest
/// over the spin rates, per panel.
pub fn log_overlay(eval: &EvalReport, path: &Path) -> Result<()> {
    let sw = &eval.sweeps;
    let mut curves = Vec::new();
    for (k, p) in sw.panels.iter().enumerate() {
        // Eq. (14)'s error in (a) can lie on (b)'s, and (c)'s on (d)'s (a unit
        // symmetric in x and y): rings on the first of each pair keep it visible.
        for (label, e, dashed, ring) in [
            ("Eq. (14)", &p.eq14_max_over_spins, true, k % 2 == 0),
            ("networks", &p.networks_max_over_spins, false, false),
        ] {
            let pts = sw
                .tilt_deg
                .iter()
                .zip(e)
                .map(|(&t, &v)| (t, v))
                .filter(|(t, v)| *t > 0.0 && *v > 0.0)
                .collect();
            curves.push(crate::plot::Curve {
                label: format!("{} {label}", &p.title[..3]),
                points: pts,
                dashed,
                ring,
            });
        }
    }
    crate::plot::loglog(
        path,
        &format!(
            "Figs. 3 and 10: |rate error| against tilt, single-axis rate {} rad/s (max over spin rates)",
            sw.rate
        ),
        "tilt (deg)",
        "|estimate − true rate| (rad/s)",
        &curves,
    )
}

fn stats_row(name: &str, s: &Stats) -> String {
    format!(
        "| {name} | {} | {} | {} | {} | {} | {} |\n",
        s.n,
        e4(s.max_abs),
        e4(s.rms),
        e4(s.p95_abs),
        pct(s.frac_within),
        s.n_beyond_limit
    )
}

fn axis_table(out: &mut String, e: &AxisErrors, single: bool) {
    out.push_str("| errors | n | max abs (rad/s) | rms (rad/s) | 95 % of abs (rad/s) | within 1e-6 | beyond 2e-6 |\n|---|---|---|---|---|---|---|\n");
    out.push_str(&stats_row("x", &e.x));
    out.push_str(&stats_row("y", &e.y));
    out.push_str(&stats_row("x and y", &e.pooled));
    if single {
        if let Some(c) = &e.cross_in_x_run {
            out.push_str(&stats_row("off-axis: ω_cy with ω_cx alone", c));
        }
        if let Some(c) = &e.cross_in_y_run {
            out.push_str(&stats_row("off-axis: ω_cx with ω_cy alone", c));
        }
    }
}

/// What every section of the report reads.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    inp: &'a Inputs<'a>,
    cfg: &'a Config,
    model: &'a PaperModel,
    eval: &'a EvalReport,
    ablation: Option<&'a Ablation>,
}

/// The report on the paper's results, section by section.
fn render(
    inp: &Inputs<'_>,
    model: &PaperModel,
    eval: &EvalReport,
    ablation: Option<&Ablation>,
) -> Result<String> {
    let c = Ctx {
        inp,
        cfg: inp.config,
        model,
        eval,
        ablation,
    };
    type Section = fn(&mut String, &Ctx<'_>) -> Result<()>;
    let sections: [Section; 16] = [
        section_head,
        section_conditions,
        section_table1,
        section_table2,
        section_closed_loop,
        section_fig3,
        section_table5,
        section_fig9,
        section_table6,
        section_fig10,
        section_fig11,
        section_acceptance,
        section_where_errors,
        section_mode_effect,
        section_ablation,
        section_files,
    ];
    let mut s = String::new();
    for section in sections {
        section(&mut s, &c)?;
    }
    Ok(s)
}

/// The title, the summary and the run table with the stage timings.
fn section_head(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx {
        inp,
        cfg,
        model,
        eval,
        ..
    } = *c;
    let unit = &cfg.unit;
    let data = &inp.outcome.data;
    writeln!(
        w,
        "# GyroWheel rate sensing with GA-optimized neural networks: reproduction report\n"
    )?;
    writeln!(w, "Reproduces Zhao et al., \"Angular Rate Sensing with GyroWheel Using Genetic Algorithm Optimized Neural Networks\", *Sensors* 2017, 17, 1692, Sections 3–4. Written by `cargo xtask pipeline` from this run's results; every number marked *paper* is the paper's printed value, every other number comes from this run, and is in its `model.ron`, `eval.json`, `ablation.json` and `campaign.csv`.\n")?;
    summary(w, c)?;
    writeln!(w, "## The run\n")?;
    writeln!(w, "| item | value |\n|---|---|")?;
    writeln!(w, "| configuration | `{}` |", inp.config_label)?;
    writeln!(w, "| unit | `{}` (`{}`) |", unit.name, cfg.unit_label)?;
    writeln!(
        w,
        "| campaign | grid `{}`, {} conditions, method `{}`, {} table rates in ±{} rad/s |",
        cfg.grid_label,
        data.n_rows(),
        cfg.campaign.method.name(),
        cfg.campaign.rates.values().len(),
        inp.outcome.findings.largest_table_rate
    )?;
    let st = &cfg.train;
    let split = model.split_rows.map_or("?".to_string(), |r| {
        format!("{}/{}/{}", r.train, r.validation, r.test)
    });
    writeln!(w, "| training | init `{}`, GA population {}, generations {}, crossover {:?}, mutation {:?}; trainbr epochs {}; split {} (train/val/test); `{}` |", st.init, st.ga.population, st.ga.generations, st.ga.crossover, st.ga.mutation, st.trainbr.epochs, split, cfg.train_label)?;
    writeln!(
        w,
        "| seeds | training {}, evaluation {} |",
        model.seed, eval.seed
    )?;
    let departures = departures(cfg);
    writeln!(
        w,
        "| departures from the paper's settings | {} |",
        if departures.is_empty() {
            "none".to_string()
        } else {
            format!("**{}**", departures.join("; "))
        }
    )?;
    writeln!(w, "| producer | {} |", model.producer)?;
    writeln!(
        w,
        "| studies beyond the paper | {} |",
        studies_run(cfg, inp.outcome)
    )?;
    writeln!(w)?;
    writeln!(w, "Stage timings (wall, this machine; information only):\n")?;
    writeln!(w, "| stage | seconds |\n|---|---|")?;
    for t in inp.timings {
        writeln!(w, "| {} | {:.2} |", t.stage, t.seconds)?;
    }
    writeln!(
        w,
        "| total before the report | {:.2} |\n",
        inp.outcome.total_seconds
    )?;
    Ok(())
}

/// The evaluation conditions.
fn section_conditions(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { eval, .. } = *c;
    // Evaluation conditions.
    let sm = &eval.sampling;
    writeln!(
        w,
        "## Evaluation conditions (stated, because they change the answer)\n"
    )?;
    writeln!(w, "{} random operating conditions (seed {}): tilt φ uniform in [0, {:.4}°], direction λ uniform in [{:.4}°, {:.4}°] (the model's trained sector), spin rate uniform in [{}, {}] rad/s, rates uniform in ±{} rad/s (the table's range). Telemetry: the sensor-mode steady-state mean coil currents of the unit's TRUE parameters (`gyrowheel-dynamics`, {} quadrature points per spin period). Eq. (14) uses the design values with T_c = k_c(φ)·i known.\n", eval.settings.n, eval.seed, sm.tilt_max_deg, sm.lambda_min_deg, sm.lambda_max_deg, sm.spin_min, sm.spin_max, sm.rate_max, eval.settings.steady_points)?;
    for m in &eval.modes {
        writeln!(w, "- **{}**: {}.", m.mode.long_name(), m.description)?;
    }
    writeln!(w)?;
    Ok(())
}

/// Table 1: the unit as simulated.
fn section_table1(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { cfg, .. } = *c;
    let unit = &cfg.unit;
    // Table 1.
    writeln!(w, "## Table 1: the unit as simulated\n")?;
    writeln!(w, "| parameter | paper (design) | design here | true value of this unit | deviation |\n|---|---|---|---|---|")?;
    let paper1: std::collections::HashMap<&str, &str> = PAPER_TABLE1
        .iter()
        .filter(|r| !r.0.is_empty())
        .map(|r| (r.0, r.2))
        .collect();
    let dev = unit.to_file().deviation;
    let devs = [
        dev.i_rt, dev.i_rs, dev.i_gt, dev.i_gs, dev.i_mt, dev.i_mz, dev.k_x, dev.k_y, dev.c_g,
        dev.k_c0, dev.kappa,
    ];
    for (((name, d), (_, t)), dv) in unit
        .design
        .fields()
        .iter()
        .zip(unit.truth.fields().iter())
        .zip(devs)
    {
        let paper = paper1.get(name).copied().unwrap_or("— (model.md §5)");
        writeln!(
            w,
            "| {name} | {paper} | {} | {} | {:+.1} % |",
            e4(*d),
            e4(*t),
            100.0 * dv
        )?;
    }
    let env = unit.envelope;
    writeln!(
        w,
        "| tilt range | 0 ≤ φ ≤ 4° | 0 ≤ φ ≤ {}° | | |",
        env.tilt_max_deg
    )?;
    writeln!(
        w,
        "| spin range | 133.52 … 180.64 rad/s | {} … {} rad/s | | |",
        env.spin_min, env.spin_max
    )?;
    if let Some(tw) = unit.truth.tuned_spin_rate() {
        writeln!(
            w,
            "\nTuned spin rate of the true unit sqrt(K/(I_gt − I_gs/2)) = {tw:.3} rad/s."
        )?;
    }
    writeln!(w)?;
    Ok(())
}

/// Table 2: the rate errors of Eq. (14), readings A, B and C.
fn section_table2(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { eval, .. } = *c;
    // Table 2.
    let t2 = &eval.table2;
    writeln!(
        w,
        "## Table 2: rate errors of Eq. (14) from ±{:.0} % single-parameter errors\n",
        100.0 * t2.settings.deviation
    )?;
    writeln!(w, "Reading used (model.md §8): {}. Spin range [{}, {}] rad/s ({} points). Our x and y columns come out equal, as the paper's.\n", t2.reading_a, t2.spin_min, t2.spin_max, t2.settings.spin_points)?;
    writeln!(w, "| parameter | tilt | paper \\|Δω_cxm\\| = \\|Δω_cym\\| | ours \\|Δω_cxm\\| | ours \\|Δω_cym\\| | ours − paper, in units of the paper's last digit | at ωs (rad/s), sign | reading B (T_c known, ±{} rad/s) | reading C (spring term over the design h_s) | C − paper, last digits |\n|---|---|---|---|---|---|---|---|---|---|", t2.rate_b)?;
    let cmp = &c.inp.outcome.findings.table2;
    for cell in &cmp.cells {
        let r = &t2.rows[cell.row];
        let (ps, rs, cs) = match (cell.paper, cell.a_digits, cell.c_digits) {
            (Some(p), Some(a), Some(cd)) => (format!("{p:.3e}"), digits(a), digits(cd)),
            _ => ("—".into(), "—".into(), "—".into()),
        };
        writeln!(
            w,
            "| {} | {}° | {} | {} | {} | {} | {}, {:+} | {} | {} | {} |",
            r.label,
            r.tilt_deg,
            ps,
            e4(r.x.error),
            e4(r.y.error),
            rs,
            r.x.omega_s,
            r.x.sign,
            e4(r.x_tc_known),
            e4(cell.c),
            cs
        )?;
    }
    if let Some((k, paper, ratio)) = cmp.i_rs {
        let cell = &cmp.cells[k];
        let r = &t2.rows[cell.row];
        let (matched, printed) = cmp.c_matches();
        let c_says = if matched == printed && printed == 12 {
            "**Reading C reproduces all twelve printed cells**, the I_rs row included".to_string()
        } else if matched == printed {
            format!("**Reading C reproduces all {printed} printed cells**, the I_rs row included")
        } else {
            format!("**Reading C reproduces {matched} of the {printed} printed cells**")
        };
        writeln!(w, "\n**The I_rs row.** With reading A, I_rs enters Eq. (14) only through h_s in the residual terms, whose bracket vanishes at the tuned speed; the largest error is at the lowest spin rate ({} rad/s): {} rad/s at {}°, {:.3} of the paper's {:.3e}. Reading B (the coil torque known, so a wrong h_s also scales the torque term) gives {} rad/s, dominated by 10 % of the applied rate, and does not scale with the tilt as the paper's row does. {c_says} ({} rad/s at {}°): the true values' spring term K·φ/h_s kept over the *design* h_s while the damping and dynamic-tuning terms go over the true h_s. The physics supports reading A: a unit with a wrong I_rs has one h_s, and Eq. (14) divides every term by it, the spring term included; reading C is what a computation that normalized the spring term once, with the design h_s, would print. We report reading A as our Table 2 and C beside it.", r.x.omega_s, e4(r.x.error), r.tilt_deg, ratio, paper, e4(r.x_tc_known), e4(cell.c), r.tilt_deg)?;
    }
    writeln!(w)?;
    Ok(())
}

/// The closed-loop campaign beside the steady one (when it ran).
fn section_closed_loop(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { inp, cfg, .. } = *c;
    if let (Some(c), Some(f)) = (&inp.outcome.closed_loop, &inp.outcome.findings.closed_loop) {
        closed_loop_section(w, c, f, &cfg.campaign)?;
    }
    Ok(())
}

/// Fig. 3 and where Eq. (14) beats the networks.
fn section_fig3(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { inp, eval, .. } = *c;
    // Fig. 3.
    let sw = &eval.sweeps;
    writeln!(w, "## Fig. 3: Eq. (14) rate error against tilt\n")?;
    writeln!(w, "![Fig. 3](figures/fig3_eq14_error_vs_tilt.png)\n")?;
    writeln!(w, "Single-axis rate {} rad/s on the axis whose error is shown; tilt along x (λ = 0) or y (λ = 90°) from 0 to {:.4}°; spin rates {:?} rad/s. *Paper*: errors up to about 1e-2 rad/s at 4°.\n", sw.rate, sw.tilt_deg.last().copied().unwrap_or(0.0), sw.spins)?;
    writeln!(w, "| panel | ours: max \\|error\\| of Eq. (14) (rad/s) | ours: max \\|error\\| of the networks (rad/s) |\n|---|---|---|")?;
    for p in &sw.panels {
        writeln!(
            w,
            "| {} | {} | {} |",
            p.title,
            e4(p.eq14_max_abs),
            e4(p.networks_max_abs)
        )?;
    }
    let eq14_wins: Vec<&str> = inp
        .outcome
        .findings
        .eq14_beats
        .iter()
        .map(|&k| sw.panels[k].title.as_str())
        .collect();
    if eq14_wins.is_empty() {
        writeln!(w, "\nThe networks beat Eq. (14) in every panel.")?;
    } else {
        writeln!(w, "\n**Where Eq. (14) beats the networks:** {}. Along a tilt axis the on-axis error of Eq. (14) is its small cubic term only (the tilt along x does not enter ω_cx's linear residual), so at this single rate it is below the networks' error floor; the networks win where Eq. (14)'s first-order terms act (the cross panels) and over the whole quadrant (Fig. 11). The log plot below shows both on every panel.", eq14_wins.join("; "))?;
    }
    writeln!(
        w,
        "\n![Figs. 3 and 10 on log axes](figures/fig3_10_log_overlay.png)\n"
    )?;
    Ok(())
}

/// Table 5: the MSE of the four networks.
fn section_table5(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { model, cfg, .. } = *c;
    // Table 5.
    writeln!(w, "## Table 5: MSE of the four networks\n")?;
    writeln!(w, "MSE of Eq. (22) on targets mapped to [−1, 1] by Eq. (23) (as the paper's Table 5; the physical-unit MSE is given beside).\n")?;
    if let Some(b) = Some(cfg.train.baseline.as_str()).filter(|b| *b != "none") {
        writeln!(w, "**This model departs from the paper: baseline `{b}`** — each network learns what a fitted physics-shaped baseline leaves (docs/gaann.md), so its MSE is measured on a different, much smaller target and is not comparable with the paper's entry by entry; the rate errors below are the comparable result.\n")?;
    }
    writeln!(w, "| ANN | target | split | paper MSE | ours MSE (mapped) | ours MSE (SI) | ours R |\n|---|---|---|---|---|---|---|")?;
    for (k, net) in model.networks().iter().enumerate() {
        let m = &net.metrics;
        for (j, (split, ours, phys, r)) in [
            (
                "training",
                m.mse_mapped.train,
                m.mse_physical.train,
                m.r.train,
            ),
            (
                "validation",
                m.mse_mapped.validation,
                m.mse_physical.validation,
                m.r.validation,
            ),
            ("testing", m.mse_mapped.test, m.mse_physical.test, m.r.test),
        ]
        .into_iter()
        .enumerate()
        {
            writeln!(
                w,
                "| {} | {} | {} | {} | {} | {} | {:.8} |",
                k + 1,
                net.name,
                split,
                e4(PAPER_TABLE5[k][j]),
                e4(ours),
                e4(phys),
                r
            )?;
        }
    }
    writeln!(
        w,
        "\nTraining record: {}.\n",
        model
            .networks()
            .iter()
            .map(|n| format!(
                "{} {} epochs ({}), γ = {:.2}",
                n.name, n.training.epochs_run, n.training.stop_reason, n.training.gamma
            ))
            .collect::<Vec<_>>()
            .join("; ")
    )?;
    Ok(())
}

/// Fig. 9: the correlation of outputs and targets.
fn section_fig9(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { inp, model, .. } = *c;
    // Fig. 9.
    writeln!(w, "## Fig. 9: correlation of outputs and targets\n")?;
    writeln!(w, "![Fig. 9](figures/fig9_correlation.png)\n")?;
    writeln!(
        w,
        "*Paper*: R close to 1 on all splits (no over-fitting). Ours (from the model file):\n"
    )?;
    let has_base = model.networks().iter().any(|n| !n.baseline.is_empty());
    let full = &inp.outcome.findings.full_target_r;
    writeln!(
        w,
        "| ANN | R training | R validation | R test | what R is of | R of the full target (train, val, test) |\n|---|---|---|---|---|---|"
    )?;
    for (k, net) in model.networks().iter().enumerate() {
        writeln!(
            w,
            "| {} ({}) | {:.8} | {:.8} | {:.8} | {} | {:.10}, {:.10}, {:.10} |",
            k + 1,
            net.name,
            net.metrics.r.train,
            net.metrics.r.validation,
            net.metrics.r.test,
            if net.baseline.is_empty() {
                "the full target"
            } else {
                "the network's residual target (target − baseline)"
            },
            full[k][0],
            full[k][1],
            full[k][2]
        )?;
    }
    if has_base {
        writeln!(w, "\nThe figure plots the full target against baseline + network (what Eq. 28 uses); its panel titles give the R of what they plot, the last column here.")?;
    }
    writeln!(w)?;
    Ok(())
}

/// Table 6: the trained weights and biases.
fn section_table6(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { model, .. } = *c;
    // Table 6.
    writeln!(w, "## Table 6: trained weights and biases\n")?;
    writeln!(w, "Networks of Eq. (26) on inputs (φx, φy, ωs) and targets mapped to [−1, 1]; with a baseline, each target of Eq. (28) is Σ c_j f_j(φx, φy, ωs) + the network, and both parts are printed, so Eq. (28) can be rebuilt from this table. Weights of different training runs are not comparable entry by entry (any permutation of hidden neurons and sign flip is the same network); the paper's output biases ²b₁ are given for reference only.\n")?;
    for (k, net) in model.networks().iter().enumerate() {
        writeln!(w, "**ANN {} ({})**: ²b₁ = {:.4} (*paper*: {:.4}); input ranges {}; target range [{:e}, {:e}].\n", k + 1, net.name, net.b2, PAPER_TABLE6_B2[k], net.input_map.iter().map(|m| format!("[{:e}, {:e}]", m.xmin, m.xmax)).collect::<Vec<_>>().join(", "), net.target_map.xmin, net.target_map.xmax)?;
        if !net.baseline.is_empty() {
            let names = baseline_feature_names(k);
            writeln!(w, "Baseline under this network (its output adds to the network's, unmapped, SI units; features with w = ωs/{} rad/s, p = (φx² + φy²)/{:e} rad², q = φx²/{:e} rad²):\n", gyrowheel_estimator::baseline::OMEGA_REF, gyrowheel_estimator::baseline::PHI2_REF, gyrowheel_estimator::baseline::PHI2_REF)?;
            writeln!(w, "| feature | coefficient |\n|---|---|")?;
            for (n, c) in names.iter().zip(&net.baseline) {
                writeln!(w, "| {n} | {c:e} |")?;
            }
            writeln!(w)?;
        }
        writeln!(w, "| j | ¹W(φx, j) | ¹W(φy, j) | ¹W(ωs, j) | ¹b_j | ²W(j, 1) |\n|---|---|---|---|---|---|")?;
        for j in 0..net.n_hidden {
            let wj = &net.w1[j * net.n_inputs..(j + 1) * net.n_inputs];
            writeln!(
                w,
                "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
                j + 1,
                wj[0],
                wj[1],
                wj[2],
                net.b1[j],
                net.w2[j]
            )?;
        }
        writeln!(w)?;
    }
    Ok(())
}

/// Fig. 10: the networks' rate error against tilt.
fn section_fig10(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let (eq14_max, networks_max) = c.inp.outcome.findings.sweep_max;
    // Fig. 10.
    writeln!(w, "## Fig. 10: network rate error against tilt\n")?;
    writeln!(w, "![Fig. 10](figures/fig10_ann_error_vs_tilt.png)\n")?;
    writeln!(w, "Same conditions as Fig. 3. *Paper*: the GA-ANN method improves the accuracy markedly over Eq. (14), even at 4° (its Fig. 10 gives no number in the text). Ours: max |error| per panel in the Fig. 3 table above; over all panels, networks {} rad/s against Eq. (14) {} rad/s.\n", e4(networks_max), e4(eq14_max))?;
    Ok(())
}

/// Fig. 11: the rate errors of every mode.
fn section_fig11(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { eval, .. } = *c;
    // Fig. 11 and the modes.
    writeln!(
        w,
        "## Fig. 11: rate errors over {} random operating conditions\n",
        eval.settings.n
    )?;
    writeln!(w, "*Paper*: the rate sensing accuracy reaches about 1e-6 rad/s (500 conditions; the mode is not stated, the paper's data are single-axis rate-table tests).\n")?;
    for m in &eval.modes {
        let single = m.mode == RateMode::SingleAxis;
        let fig = if single {
            "fig11_histograms_single.png"
        } else {
            "fig11_histograms_both.png"
        };
        writeln!(
            w,
            "### {} ({} conditions, {} flagged out of envelope)\n",
            m.mode.long_name(),
            m.n_conditions,
            m.out_of_envelope
        )?;
        writeln!(w, "![Fig. 11 {}](figures/{fig})\n", m.mode.long_name())?;
        writeln!(w, "GA-ANN networks (Eq. 28):\n")?;
        axis_table(w, &m.networks, single);
        writeln!(w, "\nEq. (14) with design values, same telemetry:\n")?;
        axis_table(w, &m.eq14, single);
        writeln!(w)?;
    }
    Ok(())
}

/// The acceptance statistics (single-axis).
fn section_acceptance(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { eval, .. } = *c;
    if let Some(a) = &eval.acceptance {
        writeln!(
            w,
            "### Acceptance statistics (single-axis, on-axis errors of the networks)\n"
        )?;
        writeln!(w, "| statistic | value | required |\n|---|---|---|")?;
        writeln!(
            w,
            "| fraction within {:e} rad/s | {} (x {}, y {}) | ≥ {} |",
            a.within,
            pct(a.fraction_within),
            pct(a.fraction_within_x),
            pct(a.fraction_within_y),
            pct(a.required_fraction)
        )?;
        writeln!(
            w,
            "| max \\|error\\| | {} rad/s (x {}, y {}) | ≤ {:e} rad/s |",
            e4(a.max_abs_error),
            e4(a.max_abs_x),
            e4(a.max_abs_y),
            a.limit
        )?;
        writeln!(
            w,
            "| errors beyond {:e} rad/s | {} of {} | 0 |",
            a.limit, a.n_beyond_limit, a.n_errors
        )?;
        writeln!(
            w,
            "| including the off-axis outputs | {} within, max {} rad/s | (information) |",
            pct(a.fraction_within_all_outputs),
            e4(a.max_abs_all_outputs)
        )?;
        writeln!(
            w,
            "| verdict on our own telemetry | **{}** | |\n",
            if a.pass { "pass" } else { "fail" }
        )?;
    }
    Ok(())
}

/// Where the single-axis errors are.
fn section_where_errors(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Some(we) = &c.inp.outcome.findings.where_errors else {
        return Ok(());
    };
    writeln!(w, "### Where the single-axis errors are\n")?;
    writeln!(w, "The campaign measured {} tilt directions ({}°). Errors of the networks (on-axis, single-axis runs) by distance to those directions and by tilt:\n", we.directions.len(), we.directions.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "))?;
    writeln!(w, "| distance of λ to the nearest campaign direction | n | max abs (rad/s) | rms (rad/s) | within 1e-6 |\n|---|---|---|---|---|")?;
    for b in &we.by_distance {
        let st = &b.stats;
        writeln!(
            w,
            "| {}° … {}° | {} | {} | {} | {} |",
            b.lo,
            b.hi,
            st.n,
            e4(st.max_abs),
            e4(st.rms),
            pct(st.frac_within)
        )?;
    }
    writeln!(
        w,
        "\n| tilt φ | n | max abs (rad/s) | rms (rad/s) | within 1e-6 |\n|---|---|---|---|---|"
    )?;
    for b in &we.by_tilt {
        let st = &b.stats;
        writeln!(
            w,
            "| {:.2}° … {:.2}° | {} | {} | {} | {} |",
            b.lo,
            b.hi,
            st.n,
            e4(st.max_abs),
            e4(st.rms),
            pct(st.frac_within)
        )?;
    }
    w.push('\n');
    Ok(())
}

/// Why the mode changes the answer (both modes ran).
fn section_mode_effect(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { inp, eval, .. } = *c;
    let sm = &eval.sampling;
    let f = &inp.outcome.findings;
    if let (Some(s1), Some(b), Some((dx, dy)), Some(cp)) = (
        eval.mode(RateMode::SingleAxis),
        eval.mode(RateMode::Both),
        f.mode_effect,
        f.coupling,
    ) {
        let cross = f.cross;
        let cross = (
            cross.max_cross_x,
            cross.max_cross_y,
            cross.max_rate_per_rate,
        );
        writeln!(w, "### Why the mode changes the answer\n")?;
        writeln!(w, "The torque factors and equivalent rates are identified one axis at a time on the table (Eq. 19): with x_c on the table only ω_cx is applied and only i_y is fitted. When both rates act together, a rate about one axis also shifts the other coil's current at a tilt (gyroscopic coupling through the tilted rotor); Eq. (28) has no term for it. In this run's campaign the cross-axis slopes are up to {} A/(rad/s) (d i_x/dω with x_c on the table) and {} A/(rad/s) (d i_y/dω with y_c on the table); times the torque factors that is up to {} rad/s of error per rad/s of the other axis' rate, i.e. up to {} rad/s at {} rad/s.\n", e4(cross.0), e4(cross.1), e4(cross.2), e4(cp.at_rate_max), sm.rate_max)?;
        writeln!(w, "Measured on the same conditions: adding the other rate changes the networks' x-axis error by up to {} rad/s and the y-axis error by up to {} rad/s (both-at-once minus single-axis, per condition) — against an accuracy target of {:e} rad/s. Max |error| single-axis {} rad/s, both at once {} rad/s ({:.2}×): in this run {}.\n", e4(dx), e4(dy), eval.settings.accuracy.within, e4(s1.networks.pooled.max_abs), e4(b.networks.pooled.max_abs), cp.ratio, match cp.dominance {
            Dominance::OwnError => "the networks' own (single-axis) error dominates the coupling",
            Dominance::Coupling => "the coupling dominates the networks' own (single-axis) error",
            Dominance::SameSize => "the coupling and the networks' own error are of the same size",
        })?;
    }
    Ok(())
}

/// The ablation of the initial weights.
fn section_ablation(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { inp, ablation, .. } = *c;
    // Ablation.
    writeln!(
        w,
        "## Ablation: GA-optimized against other initial weights, with and without the baseline\n"
    )?;
    match ablation {
        None => writeln!(
            w,
            "Not run (disabled in the configuration or `--no-ablation`).\n"
        )?,
        Some(a) => {
            let Some(summary) = &inp.outcome.findings.ablation else {
                return Ok(());
            };
            writeln!(w, "Same campaign data, split and trainbr settings; only the initial weights differ: `ga` (the paper: GA best chromosome), `random` (Nguyen–Widrow, MATLAB's default), `memetic` (GA with a short trainbr run per chromosome). Seeds {:?}; rate errors single-axis on the evaluation's {} conditions. *Paper*: the GA is added \"to avoid local minima\"; it gives no comparison.\n", a.seeds, a.eval_conditions)?;
            writeln!(w, "Test MSE in each network's own mapping: of the residual target (target − baseline) for arms with the physics baseline, of the full target for `baseline none` (the paper's method), so the two kinds of rows are not comparable column by column; the rate errors are.\n")?;
            writeln!(w, "| init | seed | trainings per network | MSE of | test MSE δ_rex | test MSE δ_rey | test MSE k_tx | test MSE k_ty | max \\|rate error\\| (rad/s) | rms (rad/s) | within {:e} | estimated max (campaign only) | collapsed restarts | training time (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|", a.within)?;
            for r in &a.runs {
                let m: Vec<String> = r.mse_mapped.iter().map(|v| e4(v.test)).collect();
                writeln!(
                    w,
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {}{} | {:.2} |",
                    r.init,
                    r.seed,
                    r.restarts,
                    if summary
                        .arms
                        .iter()
                        .find(|arm| arm.label == r.init)
                        .is_some_and(|arm| arm.baseline == gyrowheel_gaann::Baseline::None)
                    {
                        "full target"
                    } else {
                        "residual"
                    },
                    m[0],
                    m[1],
                    m[2],
                    m[3],
                    e4(r.max_abs_error),
                    e4(r.rms_error),
                    pct(r.fraction_within),
                    r.estimated_max.map(e4).unwrap_or_else(|| "–".into()),
                    r.collapsed_restarts,
                    if r.collapsed_kept {
                        " (**a kept network collapsed**)"
                    } else {
                        ""
                    },
                    r.train_seconds
                )?;
            }
            writeln!(w, "\nSpread over seeds (min / median / max; a median alone would hide a failed seed):\n")?;
            writeln!(w, "| init | max \\|rate error\\| (rad/s) | rms (rad/s) | within | median training time (s) |\n|---|---|---|---|---|")?;
            let spread = |r: &Range3, fmt: &dyn Fn(f64) -> String| {
                format!("{} / {} / {}", fmt(r.min), fmt(r.median), fmt(r.max))
            };
            for arm in &summary.arms {
                writeln!(
                    w,
                    "| {} | {} | {} | {} | {:.2} |",
                    arm.label,
                    spread(&arm.max_abs_error, &e4),
                    spread(&arm.rms_error, &e4),
                    spread(&arm.fraction_within, &pct),
                    arm.train_seconds_median
                )?;
            }
            writeln!(w)?;
            writeln!(w, "{}\n", ga_verdict(summary))?;
        }
    }
    Ok(())
}

/// The name of an initialization in a sentence.
fn init_words(i: gyrowheel_gaann::Init) -> &'static str {
    match i {
        gyrowheel_gaann::Init::Ga => "GA",
        gyrowheel_gaann::Init::Random => "random (Nguyen–Widrow)",
        gyrowheel_gaann::Init::Memetic => "memetic",
    }
}

/// "Does the GA help?" in words, from the ablation's verdicts.
fn ga_verdict(s: &AblationSummary) -> String {
    let mut v = Vec::new();
    for g in &s.verdicts {
        let (ga, o) = (&s.arms[g.ga], &s.arms[g.other]);
        let (x, y) = (&ga.max_abs_error, &o.max_abs_error);
        let sp = |r: &Range3| {
            format!(
                "{}–{} rad/s (median {})",
                e4(r.min),
                e4(r.max),
                e4(r.median)
            )
        };
        let seeds = if ga.runs == o.runs {
            format!("{} seeds each", ga.runs)
        } else {
            format!("{} and {} seeds", ga.runs, o.runs)
        };
        let other = o.init.as_str();
        let answer = match g.finding {
            GaFinding::BetterAtEverySeed => format!("**yes on this run**: the GA's worst seed is better than the best seed of {other} starts"),
            GaFinding::WorseAtEverySeed => format!("**no on this run**: the GA's best seed is worse than the worst seed of {other} starts"),
            GaFinding::Overlap { ga_median_lower } => format!(
                "**not shown by this run**: the spreads overlap, and the median favours {}",
                if ga_median_lower { "the GA".to_string() } else { format!("{other} starts") }
            ),
        };
        v.push(format!(
            "Does the GA help against {} starts (`{}` against `{}`, {seeds})? The largest single-axis rate error is {} with the GA and {} with {other} starts — {answer}.",
            init_words(o.init), ga.label, o.label, sp(x), sp(y)
        ));
    }
    if v.is_empty() {
        v.push("Does the GA help? No verdict: this ablation has no GA arm beside random or memetic starts of the same baseline and restarts.".into());
    }
    if !s.memetic_run {
        v.push("Memetic starts were not run in this configuration (the ablation's `arms`).".into());
    }
    v.join(" ")
}

/// The files of the run.
fn section_files(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx { eval, .. } = *c;
    writeln!(w, "## Files\n")?;
    writeln!(w, "`rate_table_raw.csv`, `campaign.csv` (campaign), `model.ron` (the four networks), `eval.json` and {} (evaluation), `ablation.json` and `ablation/` (ablation), `timings.json`, `manifest.json` (the run that made the folder, every file with its size and hash); each data file has a `.meta.json` provenance sidecar.", eval.files.iter().filter(|f| f.as_str() != "eval.json").map(|f| format!("`{f}`")).collect::<Vec<_>>().join(", "))?;
    Ok(())
}

/// The paper's Tables 3 and 4 and its grid, against this run's settings.
fn departures(cfg: &Config) -> Vec<String> {
    let mut d = Vec::new();
    if cfg.grid_label != "paper" {
        d.push(format!(
            "grid `{}` (paper: the 287-condition grid)",
            cfg.grid_label
        ));
    }
    // (setting, the paper's value: Table 3 GA, Table 4 ANN)
    let st = &cfg.train;
    let mut differs = |k: &str, v: String, paper: &str| {
        if v != paper {
            d.push(format!("{k} = {v} (paper: {paper})"));
        }
    };
    differs("n_hidden", st.n_hidden.to_string(), "10");
    differs("trainbr.epochs", st.trainbr.epochs.to_string(), "2000");
    differs("ga.population", st.ga.population.to_string(), "100");
    differs("ga.generations", st.ga.generations.to_string(), "50");
    differs("ga.crossover", format!("{:?}", st.ga.crossover), "0.6");
    differs("ga.mutation", format!("{:?}", st.ga.mutation), "0.005");
    differs("init", st.init.to_string(), "ga");
    differs("baseline", st.baseline.as_str().to_string(), "none");
    d
}

/// The closed-loop campaign beside the steady one (reduced grid).
/// What this run's configuration runs beyond the paper, at what size, and what it
/// leaves out (the quick default leaves out the Monte Carlo).
fn studies_run(cfg: &Config, o: &Outcome) -> String {
    let mut v = Vec::new();
    if let Some((a, _)) = &o.ablation {
        v.push(format!(
            "ablation: {} arms, {} trainings",
            a.inits.len(),
            a.runs.len()
        ));
    } else {
        v.push("ablation: not run".into());
    }
    match (&cfg.coupled, &o.coupled) {
        (Some((c, _)), Some(study)) => v.push(format!(
            "coupled: {} unit{}, {} conditions per cell{}",
            study.units.len(),
            if study.units.len() == 1 { "" } else { "s" },
            c.n_eval,
            if c.networks {
                ""
            } else {
                ", no networks of its own"
            }
        )),
        _ => v.push("coupled: not run".into()),
    }
    match &cfg.noise {
        Some(n) => v.push(format!(
            "noise: {} closed-loop runs, window sweep {} runs",
            n.runs(),
            n.window_runs()
        )),
        None => v.push("noise: not run".into()),
    }
    match &cfg.montecarlo {
        Some(m) => v.push(format!("Monte Carlo: {} units", m.n_units)),
        None => v.push("**Monte Carlo over units: not run** (`cargo xtask pipeline --full`: 10 units; `cargo xtask montecarlo`: 100)".into()),
    }
    v.push(match cfg.closed_loop_check {
        Some(n) => format!("closed-loop check: every {} condition", ordinal(n)),
        None => "closed-loop check: not run".into(),
    });
    v.push(if cfg.gyro.is_some() {
        "gyro: run".into()
    } else {
        "gyro: not run".into()
    });
    v.join("; ")
}

/// `n` as an English ordinal: 1st, 2nd, 3rd, 4th, 11th, 12th, 13th, 21st, 41st, …
fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

fn closed_loop_section(
    w: &mut String,
    c: &gyrowheel_ratetable::MethodComparison,
    f: &gyrowheel_studies::pipeline::ClosedLoopFinding,
    cs: &gyrowheel_ratetable::CampaignSettings,
) -> Result<()> {
    let (dd, dk) = (
        gyrowheel_studies::pipeline::CLOSED_LOOP_MAX_DELTA,
        gyrowheel_studies::pipeline::CLOSED_LOOP_MAX_REL_K,
    );
    writeln!(
        w,
        "## The closed-loop campaign beside the steady method
"
    )?;
    writeln!(w, "The campaign above uses the steady method: the exact periodic steady state of the ideal rebalance loop (model.md §6). The closed-loop method simulates the table test as a lab runs it: the spin-rate and rebalance loops, the sensors and the 3-body dynamics integrated by RK4 at {} steps per spin period, each test settling from the previous rate's state and averaging whole spin periods. Here both run on {} conditions of the grid (every n-th), with the same table rates, and the Eq. (20) fits are compared: largest |Δδ| = {} rad/s (acceptance ≤ {:e}), largest relative |Δk| = {} (≤ {:e}), largest |Δi| over every test {} A: **{}**.\n", cs.closed_loop.steps_per_period, c.points.len(), e4(c.max_abs_delta), dd, e4(c.max_rel_k), dk, e4(c.max_abs_current), if f.agree { "the two methods agree" } else { "the methods differ beyond the acceptance" })?;
    writeln!(w, "| φx (°) | φy (°) | ωs (rad/s) | δ_rex steady (rad/s) | Δδ_rex closed − steady | δ_rey steady | Δδ_rey | k_tx steady ((rad/s)/A) | Δk_tx / k_tx | k_ty steady | Δk_ty / k_ty |\n|---|---|---|---|---|---|---|---|---|---|---|")?;
    for ((p, d), b) in c.points.iter().zip(&f.differences).zip(&c.steady) {
        writeln!(
            w,
            "| {:.3} | {:.3} | {:.2} | {} | {:.2e} | {} | {:.2e} | {} | {:.2e} | {} | {:.2e} |",
            p.phi_x.to_degrees(),
            p.phi_y.to_degrees(),
            p.omega_s,
            e4(b.delta_rex),
            d[0],
            e4(b.delta_rey),
            d[1],
            e4(b.k_tx),
            d[2],
            e4(b.k_ty),
            d[3]
        )?;
    }
    writeln!(w)?;
    Ok(())
}

/// The headline numbers, each from the files of the run.
fn summary(w: &mut String, c: &Ctx<'_>) -> Result<()> {
    let Ctx {
        inp,
        cfg,
        model,
        eval,
        ablation,
    } = *c;
    writeln!(w, "## Summary\n")?;
    let f = &inp.outcome.findings;
    // First what the paper's own method reaches here, against its claim.
    // The paper's method as printed: the first `ga, baseline none` arm (with the
    // training's restarts, or one start per network).
    if let (Some(sum), Some(_)) = (&f.ablation, ablation) {
        if let Some((k, reached)) = sum.paper_arm {
            let arm = &sum.arms[k];
            let restarts = arm.restarts;
            let how = if restarts == 1 {
                "one training per network, as the paper trains".to_string()
            } else {
                format!(
                    "{restarts} trainings per network, the kept one {}",
                    match cfg.train.choose {
                        gyrowheel_gaann::RestartChoice::Validation => "by validation MSE",
                        _ => "the closest to the reference surface (docs/gaann.md)",
                    }
                )
            };
            let (w0, w1) = (arm.fraction_within.min, arm.fraction_within.max);
            let (m0, m1) = (arm.max_abs_error.min, arm.max_abs_error.max);
            writeln!(w, "- **The paper's method as printed** (GA + trainbr with Tables 3–4, the networks learning δ and k directly; {how}), {} training seeds on this run's campaign: {}–{} of single-axis errors within {:e} rad/s, worst error {}–{} rad/s over {} random conditions, against the paper's claim of about 1e-6 rad/s: **{}**.{}", arm.runs, pct(w0), pct(w1), eval.settings.accuracy.within, e4(m0), e4(m1), eval.settings.n, if reached { "reached" } else { "not reached here" }, if restarts == 1 { " With restarts (the full configuration) it does better but still misses (docs/gaann.md)." } else { " Trained once (one start per network) it does worse (the ablation below and docs/gaann.md)." })?;
        }
        writeln!(w, "- {}", ga_verdict(sum))?;
    }
    if let Some(a) = &eval.acceptance {
        writeln!(w, "- **What the default adds** ({}): single-axis, {} random conditions: {} within {:e} rad/s, max {} rad/s — the acceptance asks ≥ {} within and none above {:e} rad/s: **{}** (*paper*: about 1e-6 rad/s).", departures(cfg).join(", "), eval.settings.n, pct(a.fraction_within), a.within, e4(a.max_abs_error), pct(a.required_fraction), a.limit, if a.pass { "pass" } else { "fail" })?;
        if let (Some(acc), Some(ratio)) = (&model.accuracy, f.accuracy_ratio) {
            writeln!(w, "- **Accuracy estimate from the campaign alone** (what a user without truth gets, docs/gaann.md): max {} rad/s, p95 {} rad/s, against the true max {} rad/s on the random conditions (ratio {:.2}).", e4(acc.max), e4(acc.p95), e4(a.max_abs_error), ratio)?;
        }
    }
    let h = &f.health;
    let (abl_collapsed, abl_bad) = f
        .ablation
        .as_ref()
        .map_or((0, 0), |a| (a.collapsed_restarts, a.collapsed_kept_runs));
    writeln!(w, "- Training health: {} of {} restarts of the model's networks collapsed (detected, not kept){}; in the ablation {abl_collapsed} restarts collapsed and {abl_bad} runs kept a collapsed network.", h.collapsed, h.restarts, if h.kept_collapsed > 0 { format!(", **{} kept networks are collapsed (every restart failed)**", h.kept_collapsed) } else { ", every kept network healthy".into() })?;
    let beats: Vec<String> = f
        .eq14_beats
        .iter()
        .map(|&k| {
            let p = &eval.sweeps.panels[k];
            format!(
                "{} (Eq. 14 {} against the networks' {})",
                p.title,
                e4(p.eq14_max_abs),
                e4(p.networks_max_abs)
            )
        })
        .collect();
    if !beats.is_empty() {
        writeln!(w, "- Where Eq. (14) beats the networks: {} — along a tilt axis the rate about that same axis is read almost exactly by the linearized model, while the networks carry their interpolation error everywhere (Figs. 3/10 on log axes: `figures/fig3_10_log_overlay.png`).", beats.join("; "))?;
    }
    let t2 = &f.table2;
    let cells = |agree: bool| -> Vec<String> {
        t2.a_cells(agree)
            .map(|c| {
                let r = &eval.table2.rows[c.row];
                format!(
                    "{} at {}° ({})",
                    r.label,
                    r.tilt_deg,
                    digits(c.a_digits.unwrap_or(f64::NAN))
                )
            })
            .collect()
    };
    let (agree, differ) = (cells(true), cells(false));
    let (c_matched, c_printed) = t2.c_matches();
    writeln!(w, "- Table 2 (Eq. 14, ±10 % parameter errors), reading A: within one unit of the paper's last printed digit: {}; different: {}. Reading C (the spring term over the design h_s) matches {} of the {} printed cells (section Table 2 says which reading the physics supports).", if agree.is_empty() { "none".into() } else { agree.join(", ") }, if differ.is_empty() { "none".into() } else { differ.join(", ") }, c_matched, c_printed)?;
    writeln!(w, "- Fig. 3: Eq. (14)'s error reaches {} rad/s at {:.1}° (*paper*: up to about 1e-2 rad/s at 4°).", e4(f.sweep_max.0), eval.sweeps.tilt_deg.last().copied().unwrap_or(0.0))?;
    let t5: Vec<String> = model
        .networks()
        .iter()
        .enumerate()
        .map(|(k, n)| {
            format!(
                "{} {} (*paper* {})",
                n.name,
                e4(n.metrics.mse_mapped.test),
                e4(PAPER_TABLE5[k][2])
            )
        })
        .collect();
    writeln!(w, "- Table 5, test MSE (mapped): {}.", t5.join(", "))?;
    if let Some(b) = &f.both_rates {
        let beside = match (b.eq18_exact_max, b.coupled_max) {
            (Some(floor), Some(coupled)) => format!(" This is the floor of the networks' model form, not of the training: Eq. (18) with k and δ fitted exactly at each condition errs up to {floor:.2e} rad/s with both rates (the coupled study's quadrant cells); the coupled estimator, whose model answers to both rates in both currents, reads them to {coupled:.2e} rad/s max on the same cells (section \"both rates at once, over the whole disc\" below)."),
            _ => " The coupled estimator, whose model answers to both rates in both currents, is the one for both rates (`cargo xtask coupled`; not run here).".to_string(),
        };
        writeln!(
            w,
            "- Both rates at once, the paper's networks (Eq. 28 reads each rate as if it acted alone): {} within {:e} rad/s, max {} rad/s.{beside}",
            pct(b.networks.frac_within),
            eval.settings.accuracy.within,
            e4(b.networks.max_abs)
        )?;
    }
    let dep = departures(cfg);
    writeln!(
        w,
        "- Settings: {}.\n",
        if dep.is_empty() {
            "the paper's (grid, Tables 3 and 4)".to_string()
        } else {
            format!("departures from the paper: {}", dep.join("; "))
        }
    )?;
    Ok(())
}

/// Writes the whole pipeline's results under `out.dir()`: the campaign, the model,
/// the evaluation, the ablation, the studies beyond the paper, Fig. 9, `report.md`
/// and `timings.json`, each file once and each with its sidecar.
pub fn write_pipeline(inp: &Inputs<'_>, out: &mut crate::Artifacts) -> Result<()> {
    let o = inp.outcome;
    let cfg = inp.config;
    let base = out.provenance_mut().clone();
    let with = |tool: &str, seed: u64| gyrowheel_io::Provenance {
        tool: format!("{} ({tool})", base.tool),
        seed: Some(seed),
        ..base.clone()
    };
    *out.provenance_mut() = with("campaign", cfg.campaign.seed);
    crate::write_campaign(out, &o.campaign)?;
    *out.provenance_mut() = with("train", cfg.seed);
    crate::write_model(out, "model.ron", &o.training.model)?;
    *out.provenance_mut() = with("evaluate", cfg.eval_seed);
    crate::eval::write(&o.evaluation, out)?;
    if let Some((a, models)) = &o.ablation {
        *out.provenance_mut() = with("ablation", cfg.seed);
        for m in models {
            crate::write_model(out, &format!("ablation/model-{}.ron", m.stem), &m.model)?;
            let mut sub = crate::Artifacts::new(
                out.dir().join(format!("ablation/eval-{}", m.stem)),
                with("ablation evaluate", cfg.eval_seed),
            );
            crate::eval::write(&m.eval, &mut sub)?;
        }
        out.json("ablation.json", a)?;
    }
    if let Some(c) = &o.coupled {
        let mut sub = crate::Artifacts::new(out.dir().join("coupled"), with("coupled", c.seed));
        crate::coupled::write(c, &mut sub)?;
    }
    if let Some(n) = &o.noise {
        let mut sub = crate::Artifacts::new(out.dir().join("noise"), with("noise", n.seed));
        crate::noise::write(n, &mut sub)?;
    }
    if let Some(m) = &o.montecarlo {
        let mut sub =
            crate::Artifacts::new(out.dir().join("montecarlo"), with("montecarlo", m.seed));
        crate::montecarlo::write(m, &mut sub)?;
    }
    if let Some(g) = &o.gyro {
        let mut sub = crate::Artifacts::new(out.dir().join("gyro"), with("gyro", g.seed));
        crate::gyro::write(g, &mut sub)?;
    }
    if let Some(l) = &o.lab_coupled {
        let mut sub =
            crate::Artifacts::new(out.dir().join("lab"), with("lab-coupled", l.settings.seed));
        crate::lab_coupled::write(l, &mut sub)?;
    }
    *out.provenance_mut() = with("report", cfg.seed);
    out.figure("figures/fig9_correlation.png", |p| fig9_file(inp, p))?;
    out.figure("figures/fig3_10_log_overlay.png", |p| {
        log_overlay(&o.evaluation.report, p)
    })?;
    let md = markdown(inp)?;
    out.text("report.md", &md)?;
    out.json("timings.json", &inp.timings)?;
    *out.provenance_mut() = base;
    Ok(())
}
