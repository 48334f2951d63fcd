//! Figures as PNG with plotters (bitmap backend, the bundled DejaVu Sans font: no
//! system fonts are needed). Every figure is drawn to a temporary file beside the
//! target and renamed into place, so a failure never leaves a half-written PNG.
use crate::{anyhow, Context as _, Result};
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled font as "sans-serif" (once, shared by every figure).
pub fn font() -> Result<()> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| "assets/fonts/DejaVuSans.ttf: not a usable font".to_string())
    })
    .clone()
    .map_err(|e| anyhow!("{e}"))
}

/// One named curve or point group.
#[derive(Debug, Clone)]
pub struct Series {
    /// The legend entry.
    pub label: String,
    /// The (x, y) points in the axes' units, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// One panel of line plots.
#[derive(Debug, Clone)]
pub struct LinePanel {
    /// The panel's caption.
    pub title: String,
    /// The horizontal axis's description (with its unit).
    pub x_label: String,
    /// The vertical axis's description (with its unit).
    pub y_label: String,
    /// The curves, each in its own palette colour.
    pub series: Vec<Series>,
}

/// One histogram panel.
#[derive(Debug, Clone)]
pub struct HistPanel {
    /// The panel's caption.
    pub title: String,
    /// The horizontal axis's description (with its unit).
    pub x_label: String,
    /// The sample whose distribution is drawn.
    pub values: Vec<f64>,
    /// The number of equal-width bins between the sample's minimum and maximum.
    pub bins: usize,
}

/// One scatter panel (output against target, with the y = x line).
#[derive(Debug, Clone)]
pub struct ScatterPanel {
    /// The panel's caption.
    pub title: String,
    /// The horizontal axis's description: the target (with its unit).
    pub x_label: String,
    /// The vertical axis's description: the output (with its unit).
    pub y_label: String,
    /// The point groups (each a model or a data split), each in its own colour.
    pub groups: Vec<Series>,
}

/// The figures' palette.
pub const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(0, 0, 0),
];

/// The i-th colour of the palette (cyclic).
pub fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

/// The colour of item `i` of `n`, distinct for every item: the palette when it is
/// long enough, otherwise `n` hues evenly spaced around the colour wheel.
pub fn distinct(i: usize, n: usize) -> RGBColor {
    if n <= COLORS.len() {
        return COLORS[i % COLORS.len()];
    }
    let hsl = HSLColor(i as f64 / n as f64, 0.75, 0.42);
    let (r, g, b) = hsl.rgb();
    RGBColor(r, g, b)
}

/// A padded range of finite values (never empty).
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.06 * span
    } else {
        (lo.abs() * 0.1).max(1e-12)
    };
    (lo - pad, hi + pad)
}

fn tick(v: f64) -> String {
    if v.abs() < 1e-20 {
        "0".into()
    } else if (1e-2..1e3).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// `v`, or 0 when it is within a billionth of the axis' `span` of zero.
fn snap(v: f64, span: f64) -> f64 {
    if v.abs() <= 1e-9 * span.abs() {
        0.0
    } else {
        v
    }
}

fn tmp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "figure.png".into());
    let stem = name.trim_end_matches(".png");
    path.with_file_name(format!(".{stem}.tmp-{}.png", std::process::id()))
}

/// An 8-bit RGB image as PNG, encoded as plotters' file backend encodes it (through
/// the `image` crate: fast compression, adaptive filtering starting from `Sub`), so
/// that the figures are the same bytes without compiling `image` and its decoders.
fn write_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let fail = |e: &dyn std::fmt::Display| anyhow!("{}: cannot write the PNG: {e}", path.display());
    let file = std::fs::File::create(path)
        .with_context(|| format!("{}: cannot create", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    enc.set_filter(png::FilterType::Sub);
    enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut writer = enc.write_header().map_err(|e| fail(&e))?;
    writer.write_image_data(rgb).map_err(|e| fail(&e))?;
    writer.finish().map_err(|e| fail(&e))?;
    out.flush().map_err(|e| fail(&e))
}

/// Draws into a temporary PNG with `draw`, then renames it to `path`.
pub(crate) fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    font()?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    let tmp = tmp_path(path);
    let result = (|| -> Result<()> {
        let mut rgb = vec![0u8; 3 * size.0 as usize * size.1 as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
            draw(&root)?;
            root.present().map_err(|e| anyhow!("{e}"))?;
        }
        write_png(&tmp, size, &rgb)?;
        std::fs::rename(&tmp, path)
            .map_err(|e| anyhow!("{}: cannot rename into place: {e}", path.display()))?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e.context(format!("{}: cannot draw the figure", path.display())));
    }
    Ok(())
}

fn grid_size(n: usize, cols: usize) -> (usize, usize) {
    let cols = cols.max(1).min(n.max(1));
    (n.div_ceil(cols).max(1), cols)
}

/// Where a line panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Legend {
    /// Inside, upper left.
    UpperLeft,
    /// Inside, lower right (curves that rise to the upper right: step responses).
    LowerRight,
    /// Upper left, above the data: the y axis is extended so that the legend covers
    /// no curve (curves that fill the panel's width).
    AboveData,
}

/// Panels of line plots on a grid with `cols` columns.
pub fn line_panels(path: &Path, caption: &str, panels: &[LinePanel], cols: usize) -> Result<()> {
    line_panels_with(path, caption, panels, cols, Legend::UpperLeft)
}

/// [`line_panels`] with the legend placed by `legend`.
pub fn line_panels_with(
    path: &Path,
    caption: &str,
    panels: &[LinePanel],
    cols: usize,
    legend: Legend,
) -> Result<()> {
    let (rows, cols) = grid_size(panels.len(), cols);
    let size = (620 * cols as u32, 460 * rows as u32 + 50);
    render(path, size, |root| {
        let (top, body) = root.split_vertically(50);
        top.titled(caption, ("sans-serif", 24))
            .map_err(|e| anyhow!("{e}"))?;
        let areas = body.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let (x0, x1) = range(
                panel
                    .series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.0)),
            );
            let (y0, y1) = range(
                panel
                    .series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.1)),
            );
            let y1 = if legend == Legend::AboveData {
                // The legend's rows (about 20 px each, of a plot about 370 px high)
                // above the data.
                let f = (20.0 * panel.series.len() as f64 + 24.0) / 370.0;
                y0 + (y1 - y0) / (1.0 - f).max(0.3)
            } else {
                y1
            };
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 17))
                .margin(12)
                .x_label_area_size(42)
                .y_label_area_size(78)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc(panel.x_label.as_str())
                .y_desc(panel.y_label.as_str())
                // A tick a rounding error off zero reads 0, not 3.5e-18.
                .x_label_formatter(&|v| tick(snap(*v, x1 - x0)))
                .y_label_formatter(&|v| tick(snap(*v, y1 - y0)))
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            for (k, s) in panel.series.iter().enumerate() {
                let c = color(k);
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(match legend {
                    Legend::LowerRight => SeriesLabelPosition::LowerRight,
                    Legend::UpperLeft | Legend::AboveData => SeriesLabelPosition::UpperLeft,
                })
                .label_font(("sans-serif", 13))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
        Ok(())
    })
}

/// Histogram counts of `values` over `bins` equal bins spanning their range:
/// (bin lower edge, bin upper edge, count).
pub fn histogram(values: &[f64], bins: usize) -> Vec<(f64, f64, usize)> {
    let bins = bins.max(1);
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in &finite {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return Vec::new();
    }
    if hi <= lo {
        let pad = (lo.abs() * 1e-3).max(1e-15);
        lo -= pad;
        hi += pad;
    }
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in finite {
        let k = (((v - lo) / w) as usize).min(bins - 1);
        counts[k] += 1;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(k, c)| (lo + k as f64 * w, lo + (k + 1) as f64 * w, c))
        .collect()
}

/// Histogram panels on a grid with `cols` columns.
pub fn histogram_panels(
    path: &Path,
    caption: &str,
    panels: &[HistPanel],
    cols: usize,
) -> Result<()> {
    let (rows, cols) = grid_size(panels.len(), cols);
    let size = (620 * cols as u32, 460 * rows as u32 + 50);
    render(path, size, |root| {
        let (top, body) = root.split_vertically(50);
        top.titled(caption, ("sans-serif", 24))
            .map_err(|e| anyhow!("{e}"))?;
        let areas = body.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let h = histogram(&panel.values, panel.bins);
            let (x0, x1) = range(h.iter().flat_map(|b| [b.0, b.1]));
            let ymax = h.iter().map(|b| b.2).max().unwrap_or(1).max(1) as f64 * 1.08;
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 17))
                .margin(12)
                .x_label_area_size(42)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, 0.0..ymax)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc(panel.x_label.as_str())
                .y_desc("number of conditions")
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style(("sans-serif", 13))
                .x_labels(6)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            let fill = color(0).mix(0.75).filled();
            chart
                .draw_series(
                    h.iter()
                        .map(|&(a, b, c)| Rectangle::new([(a, 0.0), (b, c as f64)], fill)),
                )
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(h.iter().map(|&(a, b, c)| {
                    Rectangle::new([(a, 0.0), (b, c as f64)], BLACK.stroke_width(1))
                }))
                .map_err(|e| anyhow!("{e}"))?;
        }
        Ok(())
    })
}

/// Scatter panels (with the y = x line) on a grid with `cols` columns.
pub fn scatter_panels(
    path: &Path,
    caption: &str,
    panels: &[ScatterPanel],
    cols: usize,
) -> Result<()> {
    let (rows, cols) = grid_size(panels.len(), cols);
    let size = (620 * cols as u32, 500 * rows as u32 + 50);
    render(path, size, |root| {
        let (top, body) = root.split_vertically(50);
        top.titled(caption, ("sans-serif", 24))
            .map_err(|e| anyhow!("{e}"))?;
        let areas = body.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let all = || {
                panel
                    .groups
                    .iter()
                    .flat_map(|s| s.points.iter().flat_map(|p| [p.0, p.1]))
            };
            let (lo, hi) = range(all());
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(42)
                .y_label_area_size(78)
                .build_cartesian_2d(lo..hi, lo..hi)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc(panel.x_label.as_str())
                .y_desc(panel.y_label.as_str())
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .label_style(("sans-serif", 13))
                .x_labels(5)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.stroke_width(1)))
                .map_err(|e| anyhow!("{e}"))?
                .label("y = x")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
            for (k, g) in panel.groups.iter().enumerate() {
                let c = color(k);
                chart
                    .draw_series(
                        g.points
                            .iter()
                            .map(|&p| Circle::new(p, 3, c.mix(0.8).filled())),
                    )
                    .map_err(|e| anyhow!("{e}"))?
                    .label(g.label.as_str())
                    .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font(("sans-serif", 13))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
        Ok(())
    })
}

fn e<E: std::fmt::Display>(err: E) -> crate::ReportError {
    anyhow!("{err}")
}

/// Writes one histogram of `values` (`bins` equal bins, counts as whole numbers) to
/// `path` as a PNG, with a dashed vertical line and a legend entry for each `(label, x)`
/// of `marks` (a median, a quantile, the paper's value); the x range widens to show every
/// mark.
pub fn histogram_with_marks(
    path: &Path,
    caption: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
    marks: &[(String, f64)],
) -> Result<()> {
    let h = histogram(values, bins);
    let mut lo = h.first().map(|b| b.0).unwrap_or(-1.0);
    let mut hi = h.last().map(|b| b.1).unwrap_or(1.0);
    for (_, m) in marks {
        lo = lo.min(*m);
        hi = hi.max(*m);
    }
    let pad = 0.05 * (hi - lo).max(1e-300);
    let (lo, hi) = (lo - pad, hi + pad);
    // A whole-number counts axis: its ticks are whole numbers, each labelled once.
    let ymax = (h.iter().map(|b| b.2).max().unwrap_or(1).max(1) as f64 * 1.12).ceil() as u32;
    render(path, (900, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, 0u32..ymax)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("number of runs")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| format!("{v}"))
            .label_style(("sans-serif", 14))
            .x_labels(7)
            .draw()
            .map_err(e)?;
        let fill = color(0).mix(0.7).filled();
        chart
            .draw_series(
                h.iter()
                    .map(|&(a, b, c)| Rectangle::new([(a, 0), (b, c as u32)], fill)),
            )
            .map_err(e)?;
        for (k, (label, x)) in marks.iter().enumerate() {
            let c = color(1 + k / 2);
            let x = *x;
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x, 0), (x, ymax)],
                    8,
                    5,
                    c.stroke_width(2),
                ))
                .map_err(e)?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        if !marks.is_empty() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(e)?;
        }
        Ok(())
    })
}

/// One named curve of a log-log plot; `dashed` for a model line, else points joined.
pub struct Curve {
    /// The legend entry.
    pub label: String,
    /// The (x, y) points, both positive (the axes are logarithmic).
    pub points: Vec<(f64, f64)>,
    /// `true` draws a dashed line (a model); `false` joins the points (a measurement).
    pub dashed: bool,
    /// Hollow rings at the points, wider than the line: a curve that a later one may
    /// lie on stays visible around it.
    pub ring: bool,
}

/// The 1-2-5 values of every decade within `lo..hi` (the ticks of a log axis that
/// spans less than a few decades; plotters alone labels the powers of ten only).
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut v = Vec::new();
    if !(lo > 0.0 && hi > lo && lo.is_finite() && hi.is_finite()) {
        return v;
    }
    let mut e = lo.log10().floor() as i32;
    while 10f64.powi(e) <= hi {
        for m in [1.0, 2.0, 5.0] {
            let t = m * 10f64.powi(e);
            if t >= lo && t <= hi {
                v.push(t);
            }
        }
        e += 1;
    }
    v
}

/// A log axis' tick label: the value with its significant digits, no trailing zeros.
fn log_tick(v: f64) -> String {
    if (1e-3..1e4).contains(&v.abs()) {
        let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        tick(v)
    }
}

/// A log-log line plot.
pub fn loglog(
    path: &Path,
    caption: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<()> {
    let pos = |f: fn(&(f64, f64)) -> f64| {
        curves
            .iter()
            .flat_map(|c| c.points.iter().map(f))
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)))
    };
    let (x0, x1) = pos(|p| p.0);
    let (y0, y1) = pos(|p| p.1);
    if !(x0.is_finite() && y0.is_finite()) {
        return Err(anyhow!("nothing positive to plot"));
    }
    let (x0, x1) = (x0 / 1.3, x1 * 1.3);
    let (y0, y1) = (y0 / 2.0, y1 * 2.0);
    // Ticks at 1, 2 and 5 of each decade when the axis spans few decades, else at the
    // powers of ten only.
    let x_ticks: Vec<f64> = {
        let all = log_ticks(x0, x1);
        if all.len() > 12 {
            all.into_iter()
                .filter(|t| (t.log10() - t.log10().round()).abs() < 1e-9)
                .collect()
        } else {
            all
        }
    };
    // The legend in the corner with the fewest points under it (a box of about its
    // size: 30 % of the width, a row of about 4.5 % of the height per curve), the
    // upper right first.
    let legend = {
        let (lx0, lx1, ly0, ly1) = (x0.ln(), x1.ln(), y0.ln(), y1.ln());
        let h = (0.045 * curves.len() as f64 + 0.04).min(0.9);
        let under = |right: bool, upper: bool| {
            curves
                .iter()
                .flat_map(|c| c.points.iter())
                .filter(|p| p.0 > 0.0 && p.1 > 0.0)
                .filter(|p| {
                    let u = (p.0.ln() - lx0) / (lx1 - lx0);
                    let v = (p.1.ln() - ly0) / (ly1 - ly0);
                    (if right { u >= 0.7 } else { u <= 0.3 })
                        && (if upper { v >= 1.0 - h } else { v <= h })
                })
                .count()
        };
        [
            (SeriesLabelPosition::UpperRight, under(true, true)),
            (SeriesLabelPosition::UpperLeft, under(false, true)),
            (SeriesLabelPosition::LowerRight, under(true, false)),
            (SeriesLabelPosition::LowerLeft, under(false, false)),
        ]
        .into_iter()
        .min_by_key(|c| c.1)
        .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
    };
    render(path, (900, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (x0..x1).log_scale().with_key_points(x_ticks.clone()),
                (y0..y1).log_scale(),
            )
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|v| log_tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        for (k, c) in curves.iter().enumerate() {
            let col = color(k);
            let pts: Vec<(f64, f64)> = c
                .points
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
                .collect();
            if c.ring {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 6, col.stroke_width(2))))
                    .map_err(e)?;
            }
            let ring = c.ring;
            if c.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 8, 5, col.stroke_width(2)))
                    .map_err(e)?
                    .label(c.label.as_str())
                    .legend(move |(x, y)| {
                        let mark = col.mix(if ring { 1.0 } else { 0.0 }).stroke_width(2);
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (20, 0)], col.stroke_width(2))
                            + Circle::new((10, 0), 5, mark)
                    });
            } else {
                chart
                    .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                    .map_err(e)?
                    .label(c.label.as_str())
                    .legend(move |(x, y)| {
                        let mark = col.mix(if ring { 1.0 } else { 0.0 }).stroke_width(2);
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (20, 0)], col.stroke_width(2))
                            + Circle::new((10, 0), 5, mark)
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(e)?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(legend)
            .draw()
            .map_err(e)?;
        Ok(())
    })
}

/// Per-unit bars on a log scale: for each unit index and each group, a vertical line
/// from p95 to max with a marker at p95 and at max.
pub struct UnitBars {
    /// The legend entry (the estimator).
    pub label: String,
    /// (p95, max) per unit.
    pub values: Vec<(f64, f64)>,
}

/// The Monte Carlo figure: per-unit p95..max of |error| of each estimator, log scale.
pub fn unit_bars(path: &Path, caption: &str, y_label: &str, groups: &[UnitBars]) -> Result<()> {
    let n = groups.iter().map(|g| g.values.len()).max().unwrap_or(0);
    if n == 0 {
        return Err(anyhow!("no units to plot"));
    }
    let all: Vec<f64> = groups
        .iter()
        .flat_map(|g| g.values.iter().flat_map(|v| [v.0, v.1]))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    if all.is_empty() {
        return Err(anyhow!("nothing positive to plot"));
    }
    let y0 = all.iter().copied().fold(f64::INFINITY, f64::min) / 3.0;
    let y1 = all.iter().copied().fold(0.0, f64::max) * 30.0;
    let ng = groups.len().max(1) as f64;
    render(path, (1000, 620), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), (y0..y1).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("unit")
            .y_desc(y_label)
            .x_label_formatter(&|v| format!("{}", v.round() as i64 + 1))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        for (gi, g) in groups.iter().enumerate() {
            let col = color(gi);
            let off = (gi as f64 - (ng - 1.0) / 2.0) * 0.25;
            let pos: Vec<(f64, (f64, f64))> = g
                .values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.0 > 0.0 && v.1 > 0.0 && v.1.is_finite())
                .map(|(k, &v)| (k as f64 + off, v))
                .collect();
            chart
                .draw_series(pos.iter().map(|&(x, (a, b))| {
                    PathElement::new(vec![(x, a), (x, b)], col.stroke_width(2))
                }))
                .map_err(e)?
                .label(format!("{} (● p95 … ▲ max)", g.label))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3))
                });
            chart
                .draw_series(
                    pos.iter()
                        .map(|&(x, (a, _))| Circle::new((x, a), 4, col.filled())),
                )
                .map_err(e)?;
            chart
                .draw_series(
                    pos.iter()
                        .map(|&(x, (_, b))| TriangleMarker::new((x, b), 6, col.filled())),
                )
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        Ok(())
    })
}

/// A log-log scatter of estimated against true values with the lines y = x, y = 2x and
/// y = x/2 (a factor-of-2 band): one colour per group.
pub fn estimate_vs_truth(
    path: &Path,
    caption: &str,
    x_label: &str,
    y_label: &str,
    groups: &[Series],
) -> Result<()> {
    let vals = || {
        groups
            .iter()
            .flat_map(|g| g.points.iter().flat_map(|p| [p.0, p.1]))
            .filter(|v| v.is_finite() && *v > 0.0)
    };
    let lo = vals().fold(f64::INFINITY, f64::min) / 2.5;
    let hi = vals().fold(0.0f64, f64::max) * 2.5;
    if !(lo.is_finite() && hi > lo) {
        return Err(anyhow!("nothing positive to plot"));
    }
    render(path, (760, 680), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d((lo..hi).log_scale(), (lo..hi).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.stroke_width(1)))
            .map_err(e)?
            .label("estimate = truth")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(DashedLineSeries::new(
                [(lo, 2.0 * lo), (hi / 2.0, hi)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(e)?
            .label("factor 2")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], grey));
        chart
            .draw_series(DashedLineSeries::new(
                [(2.0 * lo, lo), (hi, hi / 2.0)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(e)?;
        for (k, g) in groups.iter().enumerate() {
            let c = color(k);
            chart
                .draw_series(
                    g.points
                        .iter()
                        .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
                        .map(|&p| Circle::new(p, 3, c.mix(0.8).filled())),
                )
                .map_err(e)?
                .label(g.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_counts_every_finite_value_once() {
        let v = [0.0, 1.0, 2.0, 3.0, f64::NAN, 3.0];
        let h = histogram(&v, 3);
        assert_eq!(h.len(), 3);
        assert_eq!(h.iter().map(|b| b.2).sum::<usize>(), 5);
        assert_eq!((h[0].2, h[1].2, h[2].2), (1, 1, 3));
    }
}
