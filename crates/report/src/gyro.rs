//! The "As a gyro" section and its files: `gyro.json` (the figures of every
//! estimator × filter), `gyro.md`, `gyro_response.csv` (the Bode data),
//! `gyro_step.csv` and `gyro_slew.csv` (the traces), and the figures `gyro_bode.png`,
//! `gyro_step.png`, `gyro_slew.png` (docs/gyro.md).
use crate::plot::{self, LinePanel, Series};
use crate::{anyhow, Artifacts, Result};
use gyrowheel_io::{Cell, TableWriter};
use gyrowheel_studies::dynamic::{ChannelResult, Filter, GyroStudy, Trace};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

fn ms(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}", v * 1e3)
    } else {
        "–".into()
    }
}

fn settling(v: f64) -> String {
    if v.is_nan() {
        "not within 2 %".into()
    } else {
        ms(v)
    }
}

fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "–".into()
    }
}

fn bw(c: &ChannelResult) -> String {
    c.worse.bandwidth.text()
}

/// The section as markdown; `prefix` is the figures' folder relative to the page.
pub fn markdown(st: &GyroStudy, prefix: &str) -> String {
    let s = &st.settings;
    let mut o = String::new();
    let _ = writeln!(o, "## As a gyro: bandwidth, delay, step and slew\n");
    let _ = writeln!(
        o,
        "The closed loop (spin and rebalance loops, the sensor model) of unit `{}` at φ = {:.2}°, λ = {:.1}°, ωs = {} rad/s (spin period T = {:.2} ms, {} samples per period, h = {:.1} µs), driven by a time-varying spacecraft rate; the estimators run online on the filtered sensor streams (tilts, spin rate, currents) at {:.0} Hz (every {} samples). Seed {}. Worst of the two axes; the filters are causal and act on the streams before the estimator.\n",
        st.unit,
        s.tilt.to_degrees(),
        s.lambda.to_degrees(),
        s.omega_s,
        st.spin_period * 1e3,
        s.steps_per_period,
        st.step_h * 1e6,
        1.0 / st.output_step,
        s.decimation,
        st.seed
    );
    let _ = writeln!(
        o,
        "| estimator | filter | −3 dB bandwidth (Hz) | group delay at DC (ms) | filter's own delay (ms) | rise 10–90 % (ms) | settling 2 % (ms) | overshoot (%) | noise + ripple at rest, RMS (rad/s) | slew max error (rad/s) | slew lag: measured / predicted (rad/s) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &st.channels {
        let w = &c.worse;
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {:.1} | {} | {} | {} / {} |",
            c.channel.estimator,
            c.channel.filter_name,
            bw(c),
            ms(w.group_delay),
            ms(c.filter_delay),
            ms(w.rise),
            settling(w.settling),
            w.overshoot,
            sci(w.rest_rms),
            sci(w.max_error),
            sci(w.slew_lag),
            sci(w.slew_lag_predicted),
        );
    }
    let _ = writeln!(o);
    let f0 = s.sine.frequencies.first().copied().unwrap_or(0.0);
    let _ = writeln!(
        o,
        "The −3 dB bandwidth is relative to each channel's gain at the lowest tested frequency ({f0} Hz; a scale-factor error does not move it): bracketed by the tested frequencies, then bisected with {} extra sine runs until the bracket is at most {} Hz wide, and interpolated in (ln f, dB) inside it (\"< f\": already 3 dB down at the second frequency; \"> f\": not 3 dB down up to the highest). The group delay at DC is τ₀ of the phase delay −φ/ω ≈ τ₀ + cω² through the two lowest frequencies (the phase is odd in ω); the group delay −dφ/dω against frequency (below) is the central difference of the phase between f(1 ± {}), {} extra runs.\n",
        st.bisection_runs,
        s.sine.bandwidth_tolerance,
        s.sine.delay_step,
        st.delay_runs
    );
    let second: Vec<String> = st
        .channels
        .iter()
        .filter_map(|c| {
            let b = c.bandwidth_check;
            let (Some(x), Some(y)) = (b[0], b[1]) else {
                return None;
            };
            Some(format!(
                "{} {}: {} against {:.2} / {:.2} (x / y)",
                c.channel.estimator,
                c.channel.filter_name,
                [0, 1].map(|a| c.bandwidth[a].text()).join(" / "),
                x,
                y
            ))
        })
        .collect();
    if !second.is_empty() {
        let _ = writeln!(
            o,
            "**The −3 dB point read a second way**: the unfiltered loop of the same estimator at every run within 10 % of the crossing, times the filter's exact |H(e^{{iωh}})|, fitted by a quadratic in ln f (Hz; the unfiltered channel's spin ripple limits this reading to about 0.01 Hz): {}.\n",
            second.join("; ")
        );
    }
    // The group delay against frequency (first estimator, worst axis).
    let first = first_estimator(st);
    if let Some((_, c0)) = first.first() {
        let _ = write!(
            o,
            "| group delay −dφ/dω (ms), {} | DC |",
            c0.channel.estimator
        );
        for p in &c0.delay[0] {
            let _ = write!(o, " {} Hz |", p.frequency);
        }
        let _ = writeln!(o);
        let _ = writeln!(o, "|---|---|{}", "---|".repeat(c0.delay[0].len()));
        for (_, c) in &first {
            let _ = write!(
                o,
                "| {} | {} |",
                c.channel.filter_name,
                ms(c.worse.group_delay)
            );
            for d in &c.worse.delay {
                let _ = write!(o, " {} |", ms(d.group_delay));
            }
            let _ = writeln!(o);
        }
        let _ = writeln!(o);
    }
    // What the loop does on its own, and the independent checks.
    let raw = st.channels.iter().find(|c| c.channel.filter == Filter::Raw);
    let ma = st
        .channels
        .iter()
        .find(|c| c.channel.filter == Filter::MovingAverage);
    if let Some(r) = raw {
        if let Some((peak_f, peak_db)) = r.worse.gain_peak {
            let _ = writeln!(
                o,
                "**The loop alone** (`raw`, no filter): the estimate follows the rebalance loop's closed-loop response, peaking at {:+.2} dB at {} Hz, −3 dB at {} Hz, group delay {} ms at DC (its phase is cubic at low frequency) rising to {} ms at {} Hz. Its spin-harmonic ripple (the 2ωs current ripple of the tilted rotor) is {} rad/s RMS at rest: the estimate needs a filter.\n",
                peak_db,
                peak_f,
                bw(r),
                ms(r.worse.group_delay),
                ms(r.group_delay_peak.1),
                r.group_delay_peak.0,
                sci(r.worse.rest_rms)
            );
        }
    }
    let checks: Vec<String> = st
        .channels
        .iter()
        .filter(|c| c.channel.filter != Filter::Raw)
        .filter_map(|c| {
            c.filter_check.map(|(db, ph)| {
                format!(
                    "{} {}: {:.3} dB, {:.2}°",
                    c.channel.estimator,
                    c.channel.filter_name,
                    db,
                    ph.to_degrees()
                )
            })
        })
        .collect();
    if !checks.is_empty() {
        let _ = writeln!(
            o,
            "**The filters inside the loop against their own transfer functions** (each channel's response divided by the unfiltered one of the same estimator, against the filter's exact H(e^{{iωh}}); |H| = |sin(πfT)/(πfT)| with delay T/2 for the moving average), largest difference over the tested frequencies with |H| > 0.1: {}.\n",
            checks.join("; ")
        );
    }
    if let Some(m) = ma {
        let _ = writeln!(
            o,
            "**Where the delay comes from.** With the spin-period moving average the group delay at DC is {} ms: the filter's own (T − h)/2 = {} ms plus {} ms of the loop. It is not a pure delay: the loop's group delay grows with frequency, and the phase lag with it (measured against a pure delay of τ₀, worst axis: {}). A case acceleration also leaks into the other axis' estimate as κ ω̇ with κ = {:.2e} / {:.2e} s (x, y driven), against J/H = {:.2e} s of the design: the inertia torque J ω̇ that Eq. (18) leaves out. Together they predict the slew's steady lag during the acceleration to within {:.0} % (−ω̇ τ_g + κ ω̇_other; the table's last column).\n",
            ms(m.worse.group_delay),
            ms(m.filter_delay),
            ms(m.worse.loop_delay),
            m.worse
                .phase_lag
                .iter()
                .skip(1)
                .map(|p| format!(
                    "{} Hz: {:.1}° against {:.1}°",
                    p.frequency,
                    p.measured.to_degrees(),
                    p.pure_delay.to_degrees()
                ))
                .collect::<Vec<_>>()
                .join("; "),
            m.cross_derivative[0],
            m.cross_derivative[1],
            st.inertia_ratio,
            100.0 * m.slew_lag_prediction_error
        );
    }
    let _ = writeln!(
        o,
        "Tests: sines of {} rad/s about one axis at a time at {} Hz (settle ≥ {} s, fit over ≥ {} s of whole periods); steps of {} rad/s about one axis at a time (ramp {} ms); a slew about both axes at once: rest {} s, ω̇ = ({}, {}) rad/s² for {} s, coast {} s, stop, rest {} s. Rise and settling are measured against the estimate's own final value; overshoot includes the loop's peaking. The slew's max error includes the transients at the corners of the profile; its lag is the mean error over the second half of the acceleration.\n",
        s.sine.amplitude,
        s.sine
            .frequencies
            .iter()
            .map(|f| format!("{f}"))
            .collect::<Vec<_>>()
            .join(", "),
        s.sine.settle,
        s.sine.fit_seconds,
        s.step.rate,
        s.step.rise * 1e3,
        s.slew.rest,
        s.slew.acceleration.0,
        s.slew.acceleration.1,
        s.slew.accelerate,
        s.slew.coast,
        s.slew.after
    );
    let _ = writeln!(
        o,
        "![Bode plot]({prefix}gyro_bode.png)\n\n![Step responses]({prefix}gyro_step.png)\n\n![Slew]({prefix}gyro_slew.png)\n"
    );
    let _ = writeln!(
        o,
        "Files: `{prefix}gyro.json` (every figure), `{prefix}gyro_response.csv` (gain and phase per estimator, filter, axis, frequency), `{prefix}gyro_step.csv`, `{prefix}gyro_slew.csv` (the traces). Method: docs/gyro.md.\n"
    );
    o
}

/// `gyro_response.csv`.
pub fn response_csv(st: &GyroStudy) -> TableWriter {
    let mut w = TableWriter::new(&[
        "estimator",
        "filter",
        "axis",
        "frequency",
        "gain",
        "gain_db",
        "phase",
        "cross",
        "cross_phase",
    ]);
    for c in &st.channels {
        for (a, name) in ["x", "y"].iter().enumerate() {
            for p in &c.response[a] {
                w.push(&[
                    Cell::S(&c.channel.estimator),
                    Cell::S(c.channel.filter.key()),
                    Cell::S(name),
                    Cell::F(p.frequency),
                    Cell::F(p.gain),
                    Cell::F(p.gain_db),
                    Cell::F(p.phase),
                    Cell::F(p.cross),
                    Cell::F(p.cross_phase),
                ]);
            }
        }
    }
    w
}

fn column_names(st: &GyroStudy) -> Vec<String> {
    st.channels
        .iter()
        .map(|c| format!("{}_{}", c.channel.estimator, c.channel.filter.key()))
        .collect()
}

/// A trace as a wide table: t, the true rates, then each channel's estimates;
/// every `every`-th output sample.
fn trace_csv(st: &GyroStudy, traces: &[(&str, &Trace)], every: usize) -> TableWriter {
    let mut head = vec![
        "run".to_string(),
        "t".into(),
        "omega_x".into(),
        "omega_y".into(),
    ];
    for n in column_names(st) {
        head.push(format!("{n}_x"));
        head.push(format!("{n}_y"));
    }
    let mut w = TableWriter::new(&head);
    for (run, tr) in traces {
        for k in (0..tr.t.len()).step_by(every.max(1)) {
            let mut row = vec![
                Cell::S(run),
                Cell::F(tr.t[k]),
                Cell::F(tr.rate[k].0),
                Cell::F(tr.rate[k].1),
            ];
            for e in &tr.estimates {
                row.push(Cell::F(e[k].0));
                row.push(Cell::F(e[k].1));
            }
            w.push(&row);
        }
    }
    w
}

/// Splits a curve where it leaves [lo, hi] (no line drawn across the frame).
fn inside(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for &p in points {
        if p.1 >= lo && p.1 <= hi {
            out.last_mut().expect("a run").push(p);
        } else if out.last().is_some_and(|r| !r.is_empty()) {
            out.push(Vec::new());
        }
    }
    out.retain(|r| r.len() > 1);
    out
}

/// The Bode plot: gain (dB), phase (°) and group delay (ms) against frequency on a
/// log axis, for both sensing axes (columns x and y): the measured response of the
/// first estimator per filter (points joined), each filter's own transfer function
/// (dashed), and the refined −3 dB points (crosses).
pub fn bode(st: &GyroStudy, path: &Path) -> Result<()> {
    let chans: Vec<&ChannelResult> = first_estimator(st).into_iter().map(|p| p.1).collect();
    let est = chans
        .first()
        .map(|c| c.channel.estimator.clone())
        .unwrap_or_default();
    let (x0, x1) = st.response_span;
    let (mut g_lo, mut g_hi, mut p_lo, mut d_hi) = (-6.0f64, 3.0f64, -90.0f64, 10.0f64);
    for c in &chans {
        for a in 0..2 {
            for p in &c.response[a] {
                g_lo = g_lo.min(p.gain_db);
                g_hi = g_hi.max(p.gain_db);
                p_lo = p_lo.min(p.phase.to_degrees());
            }
            for d in &c.delay[a] {
                d_hi = d_hi.max(d.group_delay * 1e3);
            }
        }
    }
    let (g_lo, g_hi, p_lo) = ((g_lo - 3.0).max(-80.0), g_hi + 1.0, p_lo - 20.0);
    let d_hi = d_hi * 1.5; // room for the legend above the curves
    let d_lo = chans
        .iter()
        .flat_map(|c| c.delay.iter().flatten())
        .map(|d| d.group_delay * 1e3)
        .fold(0.0f64, f64::min)
        * 1.15
        - 2.0;
    let e = |e: DrawingAreaErrorKind<_>| anyhow!("{e}");
    plot::render(path, (1300, 1200), |root| {
        let (top, body) = root.split_vertically(46);
        top.titled(
            &format!("Frequency response of the estimate ({est}): measured (points), the filter alone (dashed), −3 dB points (×)"),
            ("sans-serif", 18),
        )
        .map_err(e)?;
        let panels = body.split_evenly((3, 2));
        for (pi, area) in panels.iter().enumerate() {
            let (row, axis) = (pi / 2, pi % 2);
            let an = ["x", "y"][axis];
            let (y0, y1, ylab) = match row {
                0 => (g_lo, g_hi, format!("gain, ω̂_{an}/ω_{an} (dB)")),
                1 => (p_lo, 10.0, format!("phase, ω̂_{an} against ω_{an} (°)")),
                _ => (d_lo, d_hi, format!("group delay −dφ/dω, {an} (ms)")),
            };
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(42)
                .y_label_area_size(64)
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(e)?;
            chart
                .configure_mesh()
                .x_desc("frequency (Hz)")
                .y_desc(ylab)
                .x_label_formatter(&|v| format!("{v:.1}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(e)?;
            for (i, c) in chans.iter().enumerate() {
                let col = plot::color(i);
                let pts: Vec<(f64, f64)> = match row {
                    0 => c.response[axis]
                        .iter()
                        .map(|p| (p.frequency, p.gain_db))
                        .collect(),
                    1 => c.response[axis]
                        .iter()
                        .map(|p| (p.frequency, p.phase.to_degrees()))
                        .collect(),
                    _ => c.delay[axis]
                        .iter()
                        .map(|d| (d.frequency, d.group_delay * 1e3))
                        .collect(),
                };
                chart
                    .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                    .map_err(e)?
                    .label(format!("{} (measured)", c.channel.filter_name))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(e)?;
                if row == 0 {
                    if let Some(fb) = c.bandwidth[axis].frequency() {
                        let yb = c.reference_db[axis] - 3.0;
                        chart
                            .draw_series(std::iter::once(Cross::new(
                                (fb, yb),
                                7,
                                col.stroke_width(2),
                            )))
                            .map_err(e)?;
                    }
                }
                let theory = st
                    .filter_response
                    .iter()
                    .find(|(f, _)| *f == c.channel.filter)
                    .filter(|_| row < 2);
                if let Some((_, segs)) = theory {
                    for seg in segs {
                        let th: Vec<(f64, f64)> = seg
                            .iter()
                            .map(|&(f, g, ph)| (f, if row == 0 { g } else { ph }))
                            .collect();
                        for run in inside(&th, y0, y1) {
                            chart
                                .draw_series(DashedLineSeries::new(
                                    run,
                                    6,
                                    4,
                                    col.mix(0.7).stroke_width(1),
                                ))
                                .map_err(e)?;
                        }
                    }
                }
            }
            chart
                .configure_series_labels()
                .position(if row == 2 {
                    SeriesLabelPosition::UpperLeft
                } else {
                    SeriesLabelPosition::LowerLeft
                })
                .label_font(("sans-serif", 12))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(e)?;
        }
        Ok(())
    })
}

fn first_estimator(st: &GyroStudy) -> Vec<(usize, &ChannelResult)> {
    let est = st
        .channels
        .first()
        .map(|c| c.channel.estimator.as_str())
        .unwrap_or("");
    st.channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.channel.estimator == est)
        .collect()
}

/// The step responses (first estimator, every filter but `raw`, whose spin ripple
/// would hide the others; it is in `gyro_step.csv`).
pub fn step_figure(st: &GyroStudy, path: &Path) -> Result<()> {
    let s = &st.settings.step;
    let (t0, t1) = (s.at - 0.05, (s.at + 0.6).min(s.duration));
    let panels: Vec<LinePanel> = (0..2)
        .map(|a| {
            let tr = &st.step_trace[a];
            let comp = |p: &(f64, f64)| if a == 0 { p.0 } else { p.1 };
            let pick = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
                tr.t.iter()
                    .zip(v)
                    .filter(|(t, _)| **t >= t0 && **t <= t1)
                    .map(|(t, p)| (*t, comp(p)))
                    .collect()
            };
            let mut series = vec![Series {
                label: "true rate".into(),
                points: pick(&tr.rate),
            }];
            for (ci, c) in first_estimator(st) {
                if c.channel.filter == Filter::Raw {
                    continue;
                }
                series.push(Series {
                    label: format!("{} {}", c.channel.estimator, c.channel.filter_name),
                    points: pick(&tr.estimates[ci]),
                });
            }
            LinePanel {
                title: format!("step of {} rad/s about {}", s.rate, ["x", "y"][a]),
                x_label: "t (s)".into(),
                y_label: format!("ω_{} and its estimate (rad/s)", ["x", "y"][a]),
                series,
            }
        })
        .collect();
    // The estimates rise to the upper right: the legend in the lower right covers none.
    plot::line_panels_with(
        path,
        "Step responses (one axis at a time)",
        &panels,
        2,
        plot::Legend::LowerRight,
    )
}

/// The slew: the rates with the moving average's estimates, then the error of each
/// filter per axis (first estimator), with the delay-and-coupling model of the
/// moving average.
pub fn slew_figure(st: &GyroStudy, path: &Path) -> Result<()> {
    let tr = &st.slew_trace;
    let chans = first_estimator(st);
    let every = 4;
    let idx: Vec<usize> = (0..tr.t.len()).step_by(every).collect();
    let comp = |p: &(f64, f64), a: usize| if a == 0 { p.0 } else { p.1 };
    let mut rates = vec![];
    for a in 0..2 {
        rates.push(Series {
            label: format!("ω_{}", ["x", "y"][a]),
            points: idx
                .iter()
                .map(|&k| (tr.t[k], comp(&tr.rate[k], a)))
                .collect(),
        });
    }
    let mut panels = vec![LinePanel {
        title: format!(
            "slew about both axes: ω̇ = ({}, {}) rad/s²",
            st.settings.slew.acceleration.0, st.settings.slew.acceleration.1
        ),
        x_label: "t (s)".into(),
        y_label: "rate (rad/s)".into(),
        series: rates,
    }];
    for a in 0..2 {
        let mut series = Vec::new();
        if let Some(m) = &st.slew_model {
            series.push(Series {
                label: format!(
                    "model −ω̇τ_g + κω̇_other (MA, τ_g = {:.1} ms)",
                    m.group_delay[a] * 1e3
                ),
                points: idx
                    .iter()
                    .map(|&k| (tr.t[k], comp(&m.error[k], a)))
                    .collect(),
            });
        }
        for &(ci, c) in &chans {
            if c.channel.filter == Filter::Raw {
                continue;
            }
            series.push(Series {
                label: format!("{} {}", c.channel.estimator, c.channel.filter_name),
                points: idx
                    .iter()
                    .map(|&k| (tr.t[k], comp(&st.slew_error[ci][k], a)))
                    .collect(),
            });
        }
        panels.push(LinePanel {
            title: format!("error of ω̂_{}", ["x", "y"][a]),
            x_label: "t (s)".into(),
            y_label: "estimate − true (rad/s)".into(),
            series,
        });
    }
    plot::line_panels_with(
        path,
        "Slew: rates and estimation errors",
        &panels,
        3,
        plot::Legend::AboveData,
    )
}

/// Writes gyro.json, gyro.md, the CSV files and the figures (each with its sidecar).
pub fn write(st: &GyroStudy, out: &mut Artifacts) -> Result<()> {
    out.json("gyro.json", st)?;
    out.text("gyro.md", &markdown(st, ""))?;
    out.table("gyro_response.csv", &response_csv(st))?;
    out.table(
        "gyro_step.csv",
        &trace_csv(
            st,
            &[("step_x", &st.step_trace[0]), ("step_y", &st.step_trace[1])],
            1,
        ),
    )?;
    out.table(
        "gyro_slew.csv",
        &trace_csv(st, &[("slew", &st.slew_trace)], 4),
    )?;
    out.figure("gyro_bode.png", |p| bode(st, p))?;
    out.figure("gyro_step.png", |p| step_figure(st, p))?;
    out.figure("gyro_slew.png", |p| slew_figure(st, p))?;
    Ok(())
}

/// The envelope study (the gyro study at several operating conditions) as markdown.
pub fn envelope_markdown(e: &gyrowheel_studies::gyro_envelope::Envelope) -> String {
    let mut m = String::new();
    m.push_str("## As a gyro across the envelope\n\n");
    m.push_str(&format!(
        "Unit `{}`. The gyro study (sine tests at {:?} Hz, amplitude {} rad/s; steps of {} rad/s; a two-axis slew at ({}, {}) rad/s²; sensors of the noise preset) repeated at each operating condition below; Eq. (18) with the exact coefficients at each condition, and the paper's networks and the coupled estimator calibrated once for the unit. The spin-period moving average MA(T) has its own delay (T − h)/2 and its −3 dB point near 0.443/T, so both scale with 1/ωs; the filter's delay is beside the measured one.\n\n",
        e.unit,
        e.base.sine.frequencies,
        e.base.sine.amplitude,
        e.base.step.rate,
        e.base.slew.acceleration.0,
        e.base.slew.acceleration.1
    ));
    m.push_str("| φ (°) | λ (°) | ωs (rad/s) | T (ms) | estimator | filter | −3 dB (Hz) | group delay (ms) | filter delay (ms) | rise (ms) | settling 2 % (ms) | overshoot (%) | slew lag (rad/s) | predicted |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &e.rows {
        let c = &r.condition;
        let ms = |v: f64| {
            if v.is_nan() {
                "—".to_string()
            } else {
                format!("{:.1}", v * 1e3)
            }
        };
        m.push_str(&format!(
            "| {} | {} | {} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {:.2e} | {:.2e} |\n",
            c.tilt_deg,
            c.lambda_deg,
            c.omega_s,
            r.spin_period * 1e3,
            r.estimator,
            r.filter,
            r.bandwidth.text(),
            ms(r.group_delay),
            ms(r.filter_delay),
            ms(r.rise),
            ms(r.settling),
            r.overshoot,
            r.slew_lag,
            r.slew_lag_predicted
        ));
    }
    m.push('\n');
    m
}

/// Writes `gyro-envelope.md` and `gyro-envelope.json` (with sidecars).
pub fn write_envelope(
    e: &gyrowheel_studies::gyro_envelope::Envelope,
    out: &mut Artifacts,
) -> Result<()> {
    out.json("gyro-envelope.json", e)?;
    out.text("gyro-envelope.md", &envelope_markdown(e))?;
    Ok(())
}
