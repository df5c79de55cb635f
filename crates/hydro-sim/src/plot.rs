//! The paper's figures (Figs. 3–9) drawn from recorded runs as SVG files.
//!
//! [`write_paper_figures`] takes the recordings of a comparison run
//! (`"ppf-rise-nn"`, `"rise-nn"`, `"rise"`) and writes one SVG per figure,
//! one subplot per joint stacked vertically. Drawing uses plotters' SVG
//! backend only: text is written as SVG `<text>` elements and laid out by
//! whatever renders the file, so no fonts are needed here.
//!
//! Every series is decimated to at most [`MAX_POINTS`] points (minimum and
//! maximum per bucket, so peaks survive) and clipped to its panel, so files
//! stay small whatever the run length. Non-finite samples break a line;
//! a series with no finite sample is skipped.

use std::io;
use std::path::Path;

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use crate::record::Recording;

/// Most points drawn per series (after min/max decimation).
pub const MAX_POINTS: usize = 4000;

const PPF: &str = "ppf-rise-nn";
const RISE_NN: &str = "rise-nn";
const RISE: &str = "rise";
/// Controllers in drawing and legend order.
const CONTROLLERS: [&str; 3] = [PPF, RISE_NN, RISE];

const WIDTH: u32 = 1000;
const PANEL_HEIGHT: u32 = 330;
const MIN_HEIGHT: u32 = 700;
const FONT: &str = "sans-serif";
const BLACK_ENV: RGBColor = RGBColor(0, 0, 0);

/// The colour of a controller, the same in every figure.
fn colour(name: &str) -> RGBColor {
    match name {
        PPF => RGBColor(214, 39, 40),
        RISE_NN => RGBColor(31, 119, 180),
        RISE => RGBColor(44, 160, 44),
        _ => RGBColor(110, 110, 110),
    }
}

/// One line of a panel.
struct Series<'a> {
    label: String,
    colour: RGBColor,
    dashed: bool,
    width: u32,
    t: &'a [f64],
    y: Vec<f64>,
}

/// One subplot.
struct Panel<'a> {
    caption: String,
    y_desc: String,
    series: Vec<Series<'a>>,
    /// Time window; the data's extent if `None`.
    x_range: Option<(f64, f64)>,
    /// Value range; the data's extent (within the time window) if `None`.
    y_range: Option<(f64, f64)>,
    /// Use a log y axis if the data is positive and spans decades.
    log_y_if_wide: bool,
    /// Draw a legend (zoom panels repeat the panel above and leave it out).
    legend: bool,
}

/// One SVG file.
struct Figure<'a> {
    file: String,
    title: String,
    panels: Vec<Panel<'a>>,
}

/// Writes the paper's figures for a comparison run into `dir` and returns the paths written.
/// `runs` holds (controller name, recording) pairs; names are "ppf-rise-nn", "rise-nn", "rise"
/// (any subset, any order; a figure whose controller is missing is skipped).
///
/// Files: `fig3_tracking.svg` (q and q_d of ppf-rise-nn), `fig{3+j}_errors_joint{j}.svg`
/// for each joint j (errors of all controllers with the envelope, plus a zoomed panel
/// over t ∈ [T/2, T]), `fig6_nn.svg` (Δ̂d against Δd), `fig7_inputs.svg` (u),
/// `fig8_rho.svg` (ρ) and `fig9_z1.svg` (z1). `dir` is created if needed.
///
/// # Errors
/// Any I/O error creating `dir` or writing a file, and any drawing error,
/// as [`io::Error`].
pub fn write_paper_figures(
    dir: &std::path::Path,
    runs: &[(&str, &crate::record::Recording)],
) -> std::io::Result<Vec<std::path::PathBuf>> {
    let find = |name: &str| runs.iter().find(|(n, _)| *n == name).map(|(_, r)| *r);
    let present: Vec<(&str, &Recording)> = CONTROLLERS
        .iter()
        .filter_map(|&c| find(c).map(|r| (c, r)))
        .collect();
    let ppf = find(PPF);

    let mut figures = Vec::new();
    if let Some(rec) = ppf {
        figures.push(fig_tracking(rec));
    }
    figures.extend(figs_errors(&present, ppf));
    if let Some(rec) = ppf {
        figures.push(fig_nn(rec, find(RISE_NN)));
    }
    if !present.is_empty() {
        figures.push(fig_inputs(&present));
    }
    if let Some(rec) = ppf {
        figures.push(fig_single(
            rec,
            "rho",
            "fig8_rho.svg",
            "Fig. 8: rho (ρ) of ppf-rise-nn",
            "ρ (1/rad)",
            true,
        ));
        figures.push(fig_single(
            rec,
            "z1",
            "fig9_z1.svg",
            "Fig. 9: transformed error z1 of ppf-rise-nn",
            "z1 (dimensionless)",
            false,
        ));
    }

    std::fs::create_dir_all(dir)?;
    let mut written = Vec::with_capacity(figures.len());
    for fig in &figures {
        let path = dir.join(&fig.file);
        render(&path, fig)?;
        written.push(path);
    }
    Ok(written)
}

/// A column of a signal, empty if the signal or joint is missing.
fn col(rec: &Recording, name: &str, joint: usize) -> Vec<f64> {
    rec.column(name, joint).unwrap_or_default()
}

fn series<'a>(
    rec: &'a Recording,
    signal: &str,
    joint: usize,
    label: String,
    c: RGBColor,
) -> Series<'a> {
    Series {
        label,
        colour: c,
        dashed: false,
        width: 2,
        t: rec.t(),
        y: col(rec, signal, joint),
    }
}

fn panel<'a>(caption: String, y_desc: &str, series: Vec<Series<'a>>) -> Panel<'a> {
    Panel {
        caption,
        y_desc: y_desc.to_owned(),
        series,
        x_range: None,
        y_range: None,
        log_y_if_wide: false,
        legend: true,
    }
}

fn fig_tracking(rec: &Recording) -> Figure<'_> {
    let panels = (0..rec.n)
        .map(|j| {
            let q = series(
                rec,
                "q",
                j,
                format!("q{} (ppf-rise-nn)", j + 1),
                colour(PPF),
            );
            let qd = Series {
                dashed: true,
                ..series(rec, "qd", j, format!("q_d{} (desired)", j + 1), BLACK_ENV)
            };
            panel(format!("joint {}", j + 1), "angle (rad)", vec![qd, q])
        })
        .collect();
    Figure {
        file: "fig3_tracking.svg".into(),
        title: "Fig. 3: joint tracking of ppf-rise-nn, q and q_d".into(),
        panels,
    }
}

/// Finite (min, max) of `y` over samples with `t` in `[lo, hi]`.
fn extent_in(t: &[f64], y: &[f64], lo: f64, hi: f64) -> Option<(f64, f64)> {
    t.iter()
        .zip(y)
        .filter(|(t, y)| **t >= lo && **t <= hi && y.is_finite())
        .fold(None, |acc, (_, &y)| match acc {
            None => Some((y, y)),
            Some((a, b)) => Some((a.min(y), b.max(y))),
        })
}

fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (Some((a0, a1)), Some((b0, b1))) => Some((a0.min(b0), a1.max(b1))),
        (x, None) | (None, x) => x,
    }
}

/// First and last finite time of a recording.
fn time_span(t: &[f64]) -> Option<(f64, f64)> {
    let first = t.iter().copied().find(|v| v.is_finite())?;
    let last = t.iter().rev().copied().find(|v| v.is_finite())?;
    Some((first.min(last), first.max(last)))
}

fn figs_errors<'a>(
    present: &[(&str, &'a Recording)],
    ppf: Option<&'a Recording>,
) -> Vec<Figure<'a>> {
    let n = present.iter().map(|(_, r)| r.n).max().unwrap_or(0);
    // The envelope is the prescribed one of ppf-rise-nn; a baseline's copy if it is absent.
    let env_rec = ppf.or_else(|| present.first().map(|(_, r)| *r));
    (0..n)
        .filter_map(|j| {
            let errors = |zoomed: bool| -> Vec<Series<'a>> {
                let mut v: Vec<Series<'a>> = present
                    .iter()
                    .map(|&(name, rec)| Series {
                        width: if zoomed && name != PPF { 1 } else { 2 },
                        ..series(rec, "e", j, format!("e{} {name}", j + 1), colour(name))
                    })
                    .collect();
                if let Some(rec) = env_rec {
                    for (sig, label) in [("env_hi", "upper bound δ̄μ(t)"), ("env_lo", "lower bound −δμ(t)")] {
                        v.push(Series { dashed: true, ..series(rec, sig, j, label.into(), BLACK_ENV) });
                    }
                }
                v
            };
            let full = errors(false);
            if full.iter().all(|s| s.y.is_empty()) {
                return None;
            }
            let span = present.iter().filter_map(|(_, r)| time_span(r.t())).reduce(|a, b| union(Some(a), Some(b)).unwrap_or(a));
            let mut panels = vec![panel(format!("joint {}, whole run", j + 1), "e (rad)", full)];
            if let Some((t0, t1)) = span {
                let mid = t0 + 0.5 * (t1 - t0);
                let zoom_series = errors(true);
                // y range: the envelope and the ppf-rise-nn error; baselines are clipped.
                let mut y = None;
                for (i, s) in zoom_series.iter().enumerate() {
                    let is_ppf = present.get(i).is_some_and(|(name, _)| *name == PPF);
                    if s.dashed || is_ppf {
                        y = union(y, extent_in(s.t, &s.y, mid, t1));
                    }
                }
                let mut zoom = panel(
                    format!("joint {}, zoom on t in [T/2, T]: y range set by the envelope and ppf-rise-nn, other errors clipped (legend above)", j + 1),
                    "e (rad)",
                    zoom_series,
                );
                zoom.x_range = Some((mid, t1));
                zoom.legend = false;
                zoom.y_range = y.map(|(a, b)| padded(a, b, 0.08));
                panels.push(zoom);
            }
            let fig_no = 3 + j + 1;
            let title = if j < 2 {
                format!("Fig. {fig_no}: tracking error of joint {} with the prescribed envelope", j + 1)
            } else {
                format!("Fig. {fig_no} (as Figs. 4-5): tracking error of joint {} with the prescribed envelope", j + 1)
            };
            Some(Figure { file: format!("fig{fig_no}_errors_joint{}.svg", j + 1), title, panels })
        })
        .collect()
}

fn fig_nn<'a>(ppf: &'a Recording, rise_nn: Option<&'a Recording>) -> Figure<'a> {
    let runs: Vec<(&str, &Recording)> = std::iter::once((PPF, ppf))
        .chain(rise_nn.map(|r| (RISE_NN, r)))
        .collect();
    let panels = (0..ppf.n)
        .map(|j| {
            let mut v = Vec::new();
            for &(name, rec) in &runs {
                let c = colour(name);
                let dark = RGBColor(c.0 / 2, c.1 / 2, c.2 / 2);
                v.push(Series {
                    dashed: true,
                    ..series(rec, "delta", j, format!("Δd{} true, {name}", j + 1), dark)
                });
            }
            for &(name, rec) in &runs {
                v.push(Series {
                    width: 2,
                    ..series(
                        rec,
                        "delta_hat",
                        j,
                        format!("Δd{} NN estimate, {name}", j + 1),
                        colour(name),
                    )
                });
            }
            panel(format!("joint {}", j + 1), "Δd (N·m)", v)
        })
        .collect();
    Figure {
        file: "fig6_nn.svg".into(),
        title: "Fig. 6: NN estimate of Δd against the true lumped uncertainty Δd".into(),
        panels,
    }
}

fn fig_inputs<'a>(present: &[(&str, &'a Recording)]) -> Figure<'a> {
    let n = present.iter().map(|(_, r)| r.n).max().unwrap_or(0);
    let panels = (0..n)
        .map(|j| {
            let v = present
                .iter()
                .map(|&(name, rec)| Series {
                    width: 1,
                    ..series(rec, "u", j, format!("u{} {name}", j + 1), colour(name))
                })
                .collect();
            panel(format!("joint {}", j + 1), "u (V)", v)
        })
        .collect();
    Figure {
        file: "fig7_inputs.svg".into(),
        title: "Fig. 7: control inputs u".into(),
        panels,
    }
}

fn fig_single<'a>(
    rec: &'a Recording,
    signal: &str,
    file: &str,
    title: &str,
    y_desc: &str,
    log: bool,
) -> Figure<'a> {
    let panels = (0..rec.n)
        .map(|j| {
            let s = series(
                rec,
                signal,
                j,
                format!(
                    "{} ppf-rise-nn",
                    y_desc.split(" (").next().unwrap_or(signal)
                ),
                colour(PPF),
            );
            Panel {
                log_y_if_wide: log,
                ..panel(format!("joint {}", j + 1), y_desc, vec![s])
            }
        })
        .collect();
    Figure {
        file: file.into(),
        title: title.into(),
        panels,
    }
}

/// `[lo, hi]` widened by `frac` of its span on each side, never of zero height.
fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    let (a, b) = if span.is_nan() || span <= 1e-12 * scale || span <= f64::MIN_POSITIVE {
        let d = if scale > 1e-300 { 0.05 * scale } else { 1.0 };
        (lo - d, hi + d)
    } else {
        (lo - frac * span, hi + frac * span)
    };
    if b > a && a.is_finite() && b.is_finite() {
        (a, b)
    } else {
        (-1.0, 1.0)
    }
}

/// The points of `(t, y)` with `t` in `[lo, hi]` (plus one neighbour each side, so lines
/// reach the panel edge), reduced to at most `max_points` by keeping each bucket's
/// minimum and maximum in time order. A bucket without finite values yields a break (NaN).
fn decimate(t: &[f64], y: &[f64], lo: f64, hi: f64, max_points: usize) -> Vec<(f64, f64)> {
    let len = t.len().min(y.len());
    let (t, y) = (&t[..len], &y[..len]);
    // t is increasing in a recording; partition_point tolerates anything else.
    let start = t.partition_point(|v| *v < lo).saturating_sub(1);
    let end = (t.partition_point(|v| *v <= hi) + 1).min(len);
    if start >= end {
        return Vec::new();
    }
    let count = end - start;
    if count <= max_points {
        return (start..end).map(|k| (t[k], y[k])).collect();
    }
    let buckets = (max_points / 2).max(1);
    let mut out = Vec::with_capacity(2 * buckets);
    for b in 0..buckets {
        let k0 = start + b * count / buckets;
        let k1 = start + (b + 1) * count / buckets;
        let mut lo_k: Option<usize> = None;
        let mut hi_k: Option<usize> = None;
        for k in k0..k1 {
            if !y[k].is_finite() || !t[k].is_finite() {
                continue;
            }
            if lo_k.is_none_or(|m| y[k] < y[m]) {
                lo_k = Some(k);
            }
            if hi_k.is_none_or(|m| y[k] > y[m]) {
                hi_k = Some(k);
            }
        }
        match (lo_k, hi_k) {
            (Some(a), Some(b)) => {
                let (a, b) = (a.min(b), a.max(b));
                out.push((t[a], y[a]));
                if b != a {
                    out.push((t[b], y[b]));
                }
            }
            _ => out.push((t[k0], f64::NAN)),
        }
    }
    out
}

/// Clips the segment `a`–`b` to the rectangle (Liang–Barsky).
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    r: (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (x0, x1, y0, y1) = r;
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut u0, mut u1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let u = q / p;
            if p < 0.0 {
                u0 = u0.max(u);
            } else {
                u1 = u1.min(u);
            }
        }
    }
    (u0 <= u1).then_some({
        (
            (a.0 + u0 * dx, a.1 + u0 * dy),
            (a.0 + u1 * dx, a.1 + u1 * dy),
        )
    })
}

/// Splits a polyline into the pieces inside the rectangle; non-finite points break it.
fn clip_polyline(points: &[(f64, f64)], r: (f64, f64, f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let mut pieces = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for w in points.windows(2) {
        let clipped = if finite(&w[0]) && finite(&w[1]) {
            clip_segment(w[0], w[1], r)
        } else {
            None
        };
        match clipped {
            Some((c, d)) => {
                if cur.last() != Some(&c) && !cur.is_empty() {
                    pieces.push(std::mem::take(&mut cur));
                }
                if cur.is_empty() {
                    cur.push(c);
                }
                cur.push(d);
            }
            None => {
                if !cur.is_empty() {
                    pieces.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        pieces.push(cur);
    }
    if pieces.is_empty() {
        // A single finite point inside the rectangle still deserves a mark.
        if let [p] = points {
            if finite(p) && p.0 >= r.0 && p.0 <= r.1 && p.1 >= r.2 && p.1 <= r.3 {
                pieces.push(vec![*p, *p]);
            }
        }
    }
    pieces
}

/// Tick label: short, with an exponent for very small or large magnitudes.
fn tick(v: f64, span: f64) -> String {
    if v == 0.0 || v.abs() < 1e-9 * span.abs() {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        let s = format!("{v:.2e}");
        match s.split_once('e') {
            Some((m, e)) => {
                let m = if m.contains('.') {
                    m.trim_end_matches('0').trim_end_matches('.')
                } else {
                    m
                };
                format!("{m}e{e}")
            }
            None => s,
        }
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    }
}

fn to_io<E: std::fmt::Display>(e: E) -> io::Error {
    io::Error::other(format!("plotting failed: {e}"))
}

fn render(path: &Path, fig: &Figure<'_>) -> io::Result<()> {
    let panels = fig.panels.len().max(1);
    let height = (70 + PANEL_HEIGHT * panels as u32).max(MIN_HEIGHT);
    let root = SVGBackend::new(path, (WIDTH, height)).into_drawing_area();
    root.fill(&WHITE).map_err(to_io)?;
    let body = root.titled(&fig.title, (FONT, 26)).map_err(to_io)?;
    for (area, panel) in body.split_evenly((panels, 1)).iter().zip(&fig.panels) {
        draw_panel(area, panel).map_err(to_io)?;
    }
    root.present().map_err(to_io)?;
    Ok(())
}

/// The panel's time window and value range, and whether its y axis is logarithmic.
fn panel_ranges(panel: &Panel<'_>) -> ((f64, f64), (f64, f64), bool) {
    let x = panel
        .x_range
        .or_else(|| {
            panel
                .series
                .iter()
                .filter_map(|s| time_span(s.t))
                .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
        })
        .map(|(a, b)| if b > a { (a, b) } else { padded(a, b, 0.0) })
        .unwrap_or((0.0, 1.0));
    let data = panel
        .series
        .iter()
        .fold(None, |acc, s| union(acc, extent_in(s.t, &s.y, x.0, x.1)));
    if let Some(y) = panel.y_range {
        return (x, y, false);
    }
    match data {
        Some((lo, hi)) if panel.log_y_if_wide && lo > 0.0 && hi / lo >= 100.0 => {
            (x, (lo / 1.3, hi * 1.3), true)
        }
        Some((lo, hi)) => (x, padded(lo, hi, 0.05), false),
        None => (x, (-1.0, 1.0), false),
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel<'_>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (x, y, log) = panel_ranges(panel);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&panel.caption, (FONT, 18))
        .margin(10)
        .margin_right(20)
        .x_label_area_size(45)
        .y_label_area_size(85);
    if log {
        let mut chart = builder.build_cartesian_2d(x.0..x.1, (y.0..y.1).log_scale())?;
        draw_chart(&mut chart, panel, x, y)
    } else {
        let mut chart = builder.build_cartesian_2d(x.0..x.1, y.0..y.1)?;
        draw_chart(&mut chart, panel, x, y)
    }
}

fn draw_chart<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    panel: &Panel<'_>,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let (x_span, y_span) = (x.1 - x.0, y.1 - y.0);
    let fx = move |v: &f64| tick(*v, x_span);
    let fy = move |v: &f64| tick(*v, y_span);
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(panel.y_desc.as_str())
        .x_labels(10)
        .y_labels(8)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200))
        .draw()?;

    let rect = (x.0, x.1, y.0, y.1);
    // Draw the first-listed series last, so it lies on top (ppf-rise-nn, q_d, Δd)...
    let mut drawn = vec![false; panel.series.len()];
    for (i, s) in panel.series.iter().enumerate().rev() {
        let points = decimate(s.t, &s.y, x.0, x.1, MAX_POINTS);
        if !points.iter().any(|p| p.0.is_finite() && p.1.is_finite()) {
            continue; // nothing drawable: skip the series, legend entry included
        }
        drawn[i] = true;
        let style = s.colour.stroke_width(s.width);
        for piece in clip_polyline(&points, rect) {
            if s.dashed {
                chart.draw_series(DashedLineSeries::new(piece, 6, 4, style))?;
            } else {
                chart.draw_series(LineSeries::new(piece, style))?;
            }
        }
    }
    // ...and list the legend in the given order, with entries even for series
    // clipped out of the panel.
    let mut labelled = false;
    let listed = panel
        .series
        .iter()
        .zip(&drawn)
        .filter(|(_, d)| panel.legend && **d);
    for (s, _) in listed {
        let style = s.colour.stroke_width(s.width.max(2));
        let dashed = s.dashed;
        chart
            .draw_series(LineSeries::new(Vec::<(f64, f64)>::new(), style))?
            .label(s.label.as_str())
            .legend(move |(px, py)| {
                let pts = vec![(px, py), (px + 24, py)];
                if dashed {
                    DashedPathElement::new(pts, 6, 3, style).into_dyn()
                } else {
                    PathElement::new(pts, style).into_dyn()
                }
            });
        labelled = true;
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .margin(8)
            .legend_area_size(30)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(120, 120, 120))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// A synthetic two-joint run of sines whose error shrinks by `scale`.
    fn synth(n: usize, rows: usize, scale: f64) -> Recording {
        let mut r = Recording::with_capacity(n, rows);
        for k in 0..rows {
            let t = k as f64 * 10.0 / rows as f64;
            r.signal_mut("t").push(t);
            for j in 0..n {
                let w = 1.0 + j as f64;
                let mu = 0.05 * (-t).exp() + 0.002;
                let e = scale * mu * 0.8 * (7.0 * t + j as f64).sin();
                let qd = 0.5 * (w * t).sin();
                r.signal_mut("q").push(qd + e);
                r.signal_mut("qd").push(qd);
                r.signal_mut("e").push(e);
                r.signal_mut("env_lo").push(-mu);
                r.signal_mut("env_hi").push(mu);
                r.signal_mut("u").push(2.0 * (w * t).cos() / scale);
                r.signal_mut("p1").push(5e6);
                r.signal_mut("p2").push(4e6);
                r.signal_mut("delta_hat")
                    .push(100.0 * (w * t).sin() * (1.0 - (-t).exp()));
                r.signal_mut("delta").push(100.0 * (w * t).sin());
                r.signal_mut("rho").push(1.0 / mu);
                r.signal_mut("z1").push(0.5 * (7.0 * t).sin());
                r.signal_mut("z2").push(0.0);
                r.signal_mut("z3").push(0.0);
            }
        }
        r
    }

    fn temp_dir(tag: &str) -> PathBuf {
        std::env::temp_dir().join(format!("hydro-plot-{tag}-{}", std::process::id()))
    }

    #[test]
    fn writes_every_figure_with_title() {
        let ppf = synth(2, 400, 1.0);
        let rise_nn = synth(2, 400, 10.0);
        let rise = synth(2, 400, 12.0);
        let dir = temp_dir("all");
        let _ = std::fs::remove_dir_all(&dir);
        // Any order of names.
        let runs = [
            ("rise", &rise),
            ("ppf-rise-nn", &ppf),
            ("rise-nn", &rise_nn),
        ];
        let written = write_paper_figures(&dir, &runs).unwrap();
        let expected = [
            ("fig3_tracking.svg", "Fig. 3"),
            ("fig4_errors_joint1.svg", "Fig. 4"),
            ("fig5_errors_joint2.svg", "Fig. 5"),
            ("fig6_nn.svg", "Fig. 6"),
            ("fig7_inputs.svg", "Fig. 7"),
            ("fig8_rho.svg", "Fig. 8"),
            ("fig9_z1.svg", "Fig. 9"),
        ];
        assert_eq!(written.len(), expected.len());
        for (file, title) in expected {
            let path = dir.join(file);
            assert!(written.contains(&path), "{file} not reported");
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(!text.is_empty(), "{file} empty");
            assert!(text.contains("<svg"), "{file} not SVG");
            assert!(text.contains("<text"), "{file} has no text");
            assert!(text.contains(title), "{file} lacks its title");
            assert!(text.len() < 1 << 20, "{file} too large");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn missing_controllers_skip_their_figures() {
        let rise = synth(3, 50, 10.0);
        let dir = temp_dir("subset");
        let _ = std::fs::remove_dir_all(&dir);
        let written = write_paper_figures(&dir, &[("rise", &rise)]).unwrap();
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "fig4_errors_joint1.svg",
                "fig5_errors_joint2.svg",
                "fig6_errors_joint3.svg",
                "fig7_inputs.svg"
            ]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn long_runs_stay_small_and_nan_or_empty_do_not_panic() {
        let mut ppf = synth(2, 200_000, 1.0);
        for v in ppf.signal_mut("e").iter_mut().skip(1000).take(5000) {
            *v = f64::NAN;
        }
        ppf.signal_mut("rho").iter_mut().for_each(|v| *v = f64::NAN);
        ppf.signal_mut("delta_hat").clear();
        let empty = Recording::with_capacity(2, 0);
        let dir = temp_dir("long");
        let _ = std::fs::remove_dir_all(&dir);
        let written =
            write_paper_figures(&dir, &[("ppf-rise-nn", &ppf), ("rise", &empty)]).unwrap();
        assert_eq!(written.len(), 7);
        for p in &written {
            let size = std::fs::metadata(p).unwrap().len();
            assert!(
                size > 0 && size < 1 << 20,
                "{} is {size} bytes",
                p.display()
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn decimation_keeps_peaks_and_bounds_points() {
        let t: Vec<f64> = (0..100_000).map(|k| k as f64).collect();
        let mut y = vec![0.0; t.len()];
        y[54_321] = 7.0;
        y[12_345] = -3.0;
        let d = decimate(&t, &y, 0.0, 1e9, MAX_POINTS);
        assert!(d.len() <= MAX_POINTS);
        assert!(d.contains(&(54_321.0, 7.0)) && d.contains(&(12_345.0, -3.0)));
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn clipping_stays_inside_and_ranges_are_never_empty() {
        let pts = [
            (0.0, 0.0),
            (1.0, 10.0),
            (2.0, 0.0),
            (3.0, f64::NAN),
            (4.0, 0.5),
        ];
        let pieces = clip_polyline(&pts, (0.0, 4.0, -1.0, 1.0));
        assert!(pieces
            .iter()
            .flatten()
            .all(|p| p.1 >= -1.0 && p.1 <= 1.0 + 1e-12));
        assert_eq!(pieces.len(), 2);
        let (a, b) = padded(3.0, 3.0, 0.05);
        assert!(b > a);
        let (a, b) = padded(0.0, 0.0, 0.05);
        assert!(b > a);
    }
}
