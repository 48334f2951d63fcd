//! The evaluation's files: the error tables, `sweeps.csv`, `table2.csv`, the figures
//! of Figs. 3, 10 and 11, and `eval.json`.
use crate::{plot, Artifacts, Result};
use gyrowheel_io::{Cell, TableWriter};
use gyrowheel_studies::evaluate::{panel_point, table_name, Evaluation, Sweeps, PANELS};
use gyrowheel_studies::sample::Run;

/// Writes every file of the evaluation (the names `eval.json`'s `files` lists).
pub fn write(ev: &Evaluation, out: &mut Artifacts) -> Result<()> {
    let r = &ev.report;
    for m in &ev.modes {
        let mut t = TableWriter::new(&[
            "condition",
            "run",
            "phi_x",
            "phi_y",
            "omega_s",
            "omega_cx",
            "omega_cy",
            "i_x",
            "i_y",
            "net_omega_cx",
            "net_omega_cy",
            "net_err_x",
            "net_err_y",
            "eq14_omega_cx",
            "eq14_omega_cy",
            "eq14_err_x",
            "eq14_err_y",
            "in_envelope",
        ]);
        for (j, o) in m.jobs.iter().zip(&m.outs) {
            let c = &ev.conditions[j.0];
            let (nx, ny) = o.net_err();
            let (lx, ly) = o.eq14_err();
            t.push(&[
                Cell::U(j.0 as u64),
                Cell::S(j.1.name()),
                Cell::F(c.phi_x),
                Cell::F(c.phi_y),
                Cell::F(c.omega_s),
                Cell::F(o.omega_cx),
                Cell::F(o.omega_cy),
                Cell::F(o.i_x),
                Cell::F(o.i_y),
                Cell::F(o.net.0),
                Cell::F(o.net.1),
                Cell::F(nx),
                Cell::F(ny),
                Cell::F(o.eq14.0),
                Cell::F(o.eq14.1),
                Cell::F(lx),
                Cell::F(ly),
                Cell::B(o.in_envelope),
            ]);
        }
        out.table(table_name(m.mode), &t)?;
    }
    sweeps_table(ev, out)?;
    let mut t = TableWriter::new(&[
        "parameter",
        "tilt_deg",
        "reading",
        "d_omega_cx_max",
        "d_omega_cy_max",
    ]);
    for row in &r.table2.rows {
        t.push(&[
            Cell::S(&row.label),
            Cell::F(row.tilt_deg),
            Cell::S("Tc_over_hs_known"),
            Cell::F(row.x.error),
            Cell::F(row.y.error),
        ]);
        t.push(&[
            Cell::S(&row.label),
            Cell::F(row.tilt_deg),
            Cell::S("Tc_known"),
            Cell::F(row.x_tc_known),
            Cell::F(row.y_tc_known),
        ]);
        // reading C: the spring term over the design h_s (the one that reproduces
        // the paper's printed cells, see the report's Table 2)
        t.push(&[
            Cell::S(&row.label),
            Cell::F(row.tilt_deg),
            Cell::S("spring_over_design_hs"),
            Cell::F(row.x_spring_design_h),
            Cell::F(row.y_spring_design_h),
        ]);
    }
    out.table("table2.csv", &t)?;
    if r.settings.figures {
        figures(ev, out)?;
    }
    out.json("eval.json", r)
}

fn sweeps_table(ev: &Evaluation, out: &mut Artifacts) -> Result<()> {
    let sw: &Sweeps = &ev.report.sweeps;
    let mut t = TableWriter::new(&[
        "panel",
        "omega_s",
        "tilt_deg",
        "phi_x",
        "phi_y",
        "omega_cx",
        "omega_cy",
        "i_x",
        "i_y",
        "net_err",
        "eq14_err",
        "in_envelope",
    ]);
    let np = sw.tilt_deg.len();
    for ((id, _, tilt_axis, err_axis), outs) in PANELS.iter().zip(&ev.sweep_runs) {
        let pick = |e: (f64, f64)| if *err_axis == "x" { e.0 } else { e.1 };
        for (k, chunk) in outs.chunks(np).enumerate() {
            for (j, o) in chunk.iter().enumerate() {
                let (px, py, _, _) =
                    panel_point(tilt_axis, err_axis, sw.tilt_deg[j].to_radians(), sw.rate);
                t.push(&[
                    Cell::S(id),
                    Cell::F(sw.spins[k]),
                    Cell::F(sw.tilt_deg[j]),
                    Cell::F(px),
                    Cell::F(py),
                    Cell::F(o.omega_cx),
                    Cell::F(o.omega_cy),
                    Cell::F(o.i_x),
                    Cell::F(o.i_y),
                    Cell::F(pick(o.net_err())),
                    Cell::F(pick(o.eq14_err())),
                    Cell::B(o.in_envelope),
                ]);
            }
        }
    }
    out.table("sweeps.csv", &t)
}

fn figures(ev: &Evaluation, out: &mut Artifacts) -> Result<()> {
    let sw = &ev.report.sweeps;
    let s = &ev.report.settings;
    for (name, caption, eq14) in [
        (
            "figures/fig3_eq14_error_vs_tilt.png",
            format!(
                "Fig. 3: Eq. (14) rate error vs tilt (single-axis rate {} rad/s)",
                sw.rate
            ),
            true,
        ),
        (
            "figures/fig10_ann_error_vs_tilt.png",
            format!(
                "Fig. 10: GA-ANN (Eq. 28) rate error vs tilt (single-axis rate {} rad/s)",
                sw.rate
            ),
            false,
        ),
    ] {
        let panels: Vec<plot::LinePanel> = sw
            .panels
            .iter()
            .map(|p| plot::LinePanel {
                title: p.title.clone(),
                x_label: format!("{}-axis tilt (deg)", p.tilt_axis),
                y_label: format!("{}-axis rate error (rad/s)", p.error_axis),
                series: sw
                    .spins
                    .iter()
                    .zip(if eq14 { &p.eq14 } else { &p.networks })
                    .map(|(ws, e)| plot::Series {
                        label: format!("ωs = {ws} rad/s"),
                        points: sw.tilt_deg.iter().copied().zip(e.iter().copied()).collect(),
                    })
                    .collect(),
            })
            .collect();
        out.figure(name, |p| plot::line_panels(p, &caption, &panels, 2))?;
    }
    for m in &ev.modes {
        let single = m.mode == gyrowheel_studies::evaluate::RateMode::SingleAxis;
        let pick = |run: Option<Run>, x: bool| -> Vec<f64> {
            m.jobs
                .iter()
                .zip(&m.outs)
                .filter(|(j, _)| run.is_none_or(|r| j.1 == r))
                .map(|(_, o)| if x { o.net_err().0 } else { o.net_err().1 })
                .collect()
        };
        let (ex, ey) = if single {
            (pick(Some(Run::X), true), pick(Some(Run::Y), false))
        } else {
            (pick(None, true), pick(None, false))
        };
        let name = if single {
            "figures/fig11_histograms_single.png"
        } else {
            "figures/fig11_histograms_both.png"
        };
        let n = ex.len();
        let panels = [
            plot::HistPanel {
                title: format!("(a) x-axis, {n} conditions"),
                x_label: "x-axis rate error (rad/s)".into(),
                values: ex,
                bins: s.histogram_bins,
            },
            plot::HistPanel {
                title: format!("(b) y-axis, {n} conditions"),
                x_label: "y-axis rate error (rad/s)".into(),
                values: ey,
                bins: s.histogram_bins,
            },
        ];
        out.figure(name, |p| {
            plot::histogram_panels(
                p,
                &format!(
                    "Fig. 11: GA-ANN rate error histograms, {}",
                    m.mode.long_name()
                ),
                &panels,
                2,
            )
        })?;
    }
    Ok(())
}
