//! The report's figures, drawn with plotters to PNG and SVG with a bundled
//! font (DejaVu Sans, so no system font is needed; the SVGs name it).
//! PNGs are drawn supersampled, so their lines are anti-aliased
//! ([`super::supersample`]).
//!
//! Each figure is one function generic over the backend, drawn twice by
//! [`Figure::write`].

use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use bn_sim::Method;
use bn_sim::eval::{EvalReport, TrialRecord};
use bn_sim::metrics::TrialSummary;
use bn_sim::scenario::Average;
use plotters::coord::Shift;
use plotters::prelude::*;

use bn_sim::experiments::Trajectory;

/// The bundled font's family name, as the SVGs ask for it.
pub(crate) const FONT: &str = "DejaVu Sans";
const FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Errors below this (m) are zero to the figures' precision: a log axis
/// cannot show them, so they are left out and named in the plot.
const ZERO_ERROR: f64 = 1e-4;

/// Registers the bundled font once per process.
pub(crate) fn register_font() -> Result<()> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .map_err(|_| anyhow!("the bundled font does not load"));
    });
    result
}

/// A method's colour, from its registry entry (the MCAP scene's too).
pub fn method_color(method: Method) -> RGBColor {
    let c = method.colour();
    RGBColor(c.0, c.1, c.2)
}

/// Colours for series that are not methods (noise levels).
const PALETTE: [RGBColor; 6] = [
    RGBColor(38, 160, 77),
    RGBColor(51, 115, 230),
    RGBColor(230, 102, 25),
    RGBColor(170, 51, 170),
    RGBColor(120, 120, 120),
    RGBColor(200, 170, 0),
];

type Area<DB> = DrawingArea<DB, Shift>;

fn draw_err<E: core::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e:?}")
}

/// A histogram's series: label, colour and the per-trial values.
pub type Histogram = (String, RGBColor, Vec<f64>);

/// One of the report's figures.
pub enum Figure<'a> {
    /// [`trajectory`].
    Trajectory(&'a Trajectory),
    /// [`sweep`].
    Sweep {
        /// The sweep's report.
        report: &'a EvalReport,
        /// Title prefix.
        title: &'a str,
    },
    /// [`fast`].
    Fast(&'a [(&'a str, &'a EvalReport)]),
    /// [`faults`].
    Faults(&'a [GridCurves<'a>]),
    /// [`targets`].
    Targets(&'a [GridCurves<'a>]),
    /// [`teams`].
    Teams {
        /// The team-size sweep.
        agents: &'a GridCurves<'a>,
        /// The message-loss sweeps, one per latency.
        loss: &'a [GridCurves<'a>],
        /// What the loss sweeps hold fixed (their row's title).
        loss_title: &'a str,
    },
    /// [`histograms`].
    Histograms {
        /// Title prefix.
        title: &'a str,
        /// Per-trial control errors per series.
        control: &'a [Histogram],
        /// Per-trial estimation errors per series.
        estimation: &'a [Histogram],
    },
}

impl Figure<'_> {
    fn draw<DB: DrawingBackend>(&self, area: &Area<DB>) -> Result<()> {
        match self {
            Self::Trajectory(t) => trajectory(area, t),
            Self::Sweep { report, title } => sweep(area, report, title),
            Self::Fast(reports) => fast(area, reports),
            Self::Faults(grids) => faults(area, grids),
            Self::Targets(grids) => targets(area, grids),
            Self::Teams {
                agents,
                loss,
                loss_title,
            } => teams(area, agents, loss, loss_title),
            Self::Histograms {
                title,
                control,
                estimation,
            } => histograms(area, title, control, estimation),
        }
    }

    /// Draws the figure into `<stem>.png` and `<stem>.svg`, `size` pixels.
    pub fn write(&self, stem: &Path, size: (u32, u32)) -> Result<()> {
        register_font()?;
        let png = stem.with_extension("png");
        super::supersample::write_png(&png, size, |root| {
            root.fill(&WHITE).map_err(draw_err)?;
            self.draw(root)
        })?;
        let svg = stem.with_extension("svg");
        {
            let root = SVGBackend::new(&svg, size).into_drawing_area();
            root.fill(&WHITE).map_err(draw_err)?;
            self.draw(&root)?;
            root.present().map_err(draw_err)?;
        }
        Ok(())
    }
}

/// One line of a line chart.
pub struct Series {
    /// What the line is (for the plot's notes).
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Mark each point.
    pub markers: bool,
    /// Per point (or empty): a lost trial, marked with a cross.
    pub lost: Vec<bool>,
    /// Draw the line dashed (a second set of curves in the same colours).
    pub dashed: bool,
}

fn padded(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let lo = lo.max(1e-4);
        let hi = hi.max(lo * 10.0);
        (lo / 1.5, hi * 1.5)
    } else {
        let span = (hi - lo).max(1e-6);
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for p in series.iter().flat_map(|s| &s.points) {
        if p.0.is_finite() && p.1.is_finite() {
            x = (x.0.min(p.0), x.1.max(p.0));
            y = (y.0.min(p.1), y.1.max(p.1));
        }
    }
    if !x.0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    (x, y)
}

/// A line chart with a title and axis labels, the y axis on a log scale.
/// Values below [`ZERO_ERROR`] (zero errors) are left out, and a note in the
/// plot names the series that had any; lost trials are marked with a cross
/// and counted in the note. The figure's legend strip names the series.
pub fn log_chart<DB: DrawingBackend>(
    area: &Area<DB>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
) -> Result<()> {
    let shown = |v: f64| v >= ZERO_ERROR && v.is_finite();
    let ((x0, x1), (_, y1)) = bounds(series);
    let (x0, x1) = padded(x0, x1, false);
    let lowest = series
        .iter()
        .flat_map(|s| &s.points)
        .map(|p| p.1)
        .filter(|v| shown(*v))
        .fold(f64::INFINITY, f64::min);
    let (y0, y1) = padded(lowest.min(y1), y1, true);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .y_label_formatter(&|v| tick(*v))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .draw()
        .map_err(draw_err)?;
    let mut zero: Vec<&str> = Vec::new();
    let mut lost = 0usize;
    for s in series {
        let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| shown(p.1)).collect();
        if pts.len() < s.points.iter().filter(|p| p.1.is_finite()).count() {
            zero.push(&s.label);
        }
        if s.markers {
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 3, s.color.filled())))
                .map_err(draw_err)?;
        }
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 10, 6, s.color.stroke_width(2)))
                .map_err(draw_err)?;
        } else {
            chart
                .draw_series(LineSeries::new(pts, s.color.stroke_width(2)))
                .map_err(draw_err)?;
        }
        let crosses: Vec<(f64, f64)> = s
            .points
            .iter()
            .zip(&s.lost)
            .filter(|(p, l)| **l && shown(p.1))
            .map(|(p, _)| *p)
            .collect();
        lost += crosses.len();
        chart
            .draw_series(
                crosses
                    .into_iter()
                    .map(|p| Cross::new(p, 7, s.color.stroke_width(2))),
            )
            .map_err(draw_err)?;
    }
    let mut notes = Vec::new();
    if lost > 0 {
        notes.push(format!("×: lost trial ({lost})"));
    }
    if !zero.is_empty() {
        notes.push(format!(
            "not drawn, below {} mm (zero): {}",
            ZERO_ERROR * 1e3,
            zero.join(", ")
        ));
    }
    let font = TextStyle::from((FONT, 13).into_font()).color(&RGBColor(90, 90, 90));
    for (i, note) in notes.into_iter().enumerate() {
        area.draw(&Text::new(note, (85, 44 + 16 * i as i32), font.clone()))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// A log axis' tick label: three significant digits at most, trailing
/// zeros dropped (`0.3`, not `0.30000000000000004`).
fn tick(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return format!("{v}");
    }
    let decimals = (2 - v.log10().floor() as i32).clamp(0, 12) as usize;
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// One legend row across the top of a figure: a line sample and a label
/// per entry, then an optional note.
fn legend_strip<DB: DrawingBackend>(
    area: &Area<DB>,
    entries: &[(String, ShapeStyle)],
    note: Option<&str>,
) -> Result<()> {
    let font = TextStyle::from((FONT, 16).into_font());
    let y = area.dim_in_pixel().1 as i32 / 2;
    let mut x = 20i32;
    for (label, style) in entries {
        area.draw(&PathElement::new(vec![(x, y), (x + 28, y)], *style))
            .map_err(draw_err)?;
        let text_x = x + 34;
        area.draw(&Text::new(label.clone(), (text_x, y - 9), font.clone()))
            .map_err(draw_err)?;
        let (w, _) = area.estimate_text_size(label, &font).map_err(draw_err)?;
        x = text_x + w as i32 + 28;
    }
    if let Some(note) = note {
        area.draw(&Text::new(
            note.to_string(),
            (x + 10, y - 9),
            font.color(&RGBColor(90, 90, 90)),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// Splits off the top strip for [`legend_strip`].
fn with_strip<DB: DrawingBackend>(area: &Area<DB>) -> (Area<DB>, Area<DB>) {
    area.split_vertically(40)
}

/// Series colours: by method when the runs are distinct methods of
/// distinct colours, else by position (pairs of one estimator with several
/// controllers share the estimator's colour).
fn colors(methods: &[Method]) -> Vec<RGBColor> {
    let by_method: Vec<RGBColor> = methods.iter().map(|&m| method_color(m)).collect();
    let distinct = bn_sim::experiments::distinct(methods)
        && by_method
            .iter()
            .enumerate()
            .all(|(i, c)| !by_method[..i].contains(c));
    if distinct {
        return by_method;
    }
    (0..methods.len())
        .map(|i| PALETTE[i % PALETTE.len()])
        .collect()
}

/// A bounding box of points.
struct Bounds {
    lo: [f32; 2],
    hi: [f32; 2],
}

impl Default for Bounds {
    fn default() -> Self {
        Self {
            lo: [f32::INFINITY; 2],
            hi: [f32::NEG_INFINITY; 2],
        }
    }
}

impl Bounds {
    fn grow(&mut self, p: &[f32; 2]) {
        if p[0].is_finite() && p[1].is_finite() {
            for (i, v) in p.iter().enumerate() {
                self.lo[i] = self.lo[i].min(*v);
                self.hi[i] = self.hi[i].max(*v);
            }
        }
    }
    fn span(&self) -> f32 {
        (self.hi[0] - self.lo[0]).max(self.hi[1] - self.lo[1])
    }
    fn centre(&self) -> [f32; 2] {
        [
            (self.lo[0] + self.hi[0]) / 2.0,
            (self.lo[1] + self.hi[1]) / 2.0,
        ]
    }
}

/// Trajectories (left) and the errors against time (right) of one
/// recorded trial: the paper's Figs. 3, 5, 7, 9 and 12.
pub fn trajectory<DB: DrawingBackend>(area: &Area<DB>, t: &Trajectory) -> Result<()> {
    let (strip, body) = with_strip(area);
    let (left, right) = body.split_horizontally(body.dim_in_pixel().1);
    let cols = colors(&t.runs.iter().map(|r| r.method).collect::<Vec<_>>());

    // Plot limits: the target's path and every run that stays near it. A
    // run whose agent leaves (a diverging method) is clipped, and its
    // legend says so.
    let target = &t.runs[0].target;
    let mut b = Bounds::default();
    target.iter().for_each(|p| b.grow(p));
    let reach = b.span().max(2.0 * t.d_star as f32) + 4.0 * t.d_star as f32;
    let centre = b.centre();
    let near =
        |p: &[f32; 2]| (p[0] - centre[0]).abs() <= reach && (p[1] - centre[1]).abs() <= reach;
    let mut leaves = Vec::new();
    for run in &t.runs {
        let stays = run.agent.iter().all(near);
        leaves.push(!stays);
        if stays {
            run.agent.iter().for_each(|p| b.grow(p));
            run.estimate
                .iter()
                .filter(|p| near(p))
                .for_each(|p| b.grow(p));
        }
    }
    let (lo, hi) = (b.lo, b.hi);
    // Square axes with a margin of d*/2.
    let half = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 2.0 + t.d_star as f32 / 2.0) as f64;
    let c = [
        ((lo[0] + hi[0]) / 2.0) as f64,
        ((lo[1] + hi[1]) / 2.0) as f64,
    ];
    let mut chart = ChartBuilder::on(&left)
        .caption(&t.title, (FONT, 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(c[0] - half..c[0] + half, c[1] - half..c[1] + half)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .draw()
        .map_err(draw_err)?;
    let inside = |p: &[f32; 2]| {
        (f64::from(p[0]) - c[0]).abs() <= half && (f64::from(p[1]) - c[1]).abs() <= half
    };
    let xy = |p: &[f32; 2]| (f64::from(p[0]), f64::from(p[1]));
    // Paths are cut where they leave the plot.
    let segments = |path: &[[f32; 2]]| -> Vec<Vec<(f64, f64)>> {
        let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for p in path {
            if inside(p) {
                if let Some(last) = out.last_mut() {
                    last.push(xy(p));
                }
            } else if out.last().is_some_and(|l| !l.is_empty()) {
                out.push(Vec::new());
            }
        }
        out.retain(|s| s.len() > 1);
        out
    };
    let mut entries = vec![("target".to_string(), BLACK.stroke_width(3))];
    for (i, (run, &color)) in t.runs.iter().zip(&cols).enumerate() {
        let label = if leaves[i] {
            format!("{} (leaves the plot)", run.label)
        } else {
            run.label.clone()
        };
        entries.push((label, color.stroke_width(3)));
        for seg in segments(&run.agent) {
            chart
                .draw_series(LineSeries::new(seg, color.stroke_width(2)))
                .map_err(draw_err)?;
        }
        for seg in segments(&run.estimate) {
            chart
                .draw_series(LineSeries::new(seg, color.mix(0.45).stroke_width(1)))
                .map_err(draw_err)?;
        }
        if let Some(p) = run.agent.last().filter(|p| inside(p)) {
            chart
                .draw_series(core::iter::once(Circle::new(xy(p), 6, color.filled())))
                .map_err(draw_err)?;
        }
        if let Some(p) = run.estimate.last().filter(|p| inside(p)) {
            chart
                .draw_series(core::iter::once(Cross::new(
                    xy(p),
                    6,
                    color.stroke_width(2),
                )))
                .map_err(draw_err)?;
        }
    }
    for seg in segments(target) {
        chart
            .draw_series(LineSeries::new(seg, BLACK.stroke_width(3)))
            .map_err(draw_err)?;
    }
    if let Some(p) = target.last().filter(|p| inside(p)) {
        chart
            .draw_series(core::iter::once(TriangleMarker::new(
                xy(p),
                8,
                BLACK.filled(),
            )))
            .map_err(draw_err)?;
    }
    legend_strip(
        &strip,
        &entries,
        Some(
            "thick: agent, thin: its estimate of the target; final positions: ● agent, × estimate, ▲ target",
        ),
    )?;

    // Errors against time.
    let panels = right.split_evenly((2, 1));
    for (panel, (name, pick)) in panels
        .iter()
        .zip([("Control error", 0usize), ("Estimation error", 1usize)])
    {
        let series: Vec<Series> = t
            .runs
            .iter()
            .zip(&cols)
            .map(|(run, &color)| {
                let values = if pick == 0 {
                    &run.control
                } else {
                    &run.estimation
                };
                Series {
                    label: run.label.clone(),
                    color,
                    points: values
                        .iter()
                        .enumerate()
                        .map(|(k, &v)| (k as f64 * t.dt, f64::from(v)))
                        .collect(),
                    markers: false,
                    lost: Vec::new(),
                    dashed: false,
                }
            })
            .collect();
        log_chart(
            panel,
            &format!("{name} per step"),
            "time (s)",
            &format!("{} (m, log scale)", name.to_lowercase()),
            &series,
        )?;
    }
    Ok(())
}

/// Per-trial errors against the swept value, per method: the paper's
/// Figs. 4 and 6 (the per-trial metric of the scenario, for sweeps the
/// mean over the last 5 s).
pub fn sweep<DB: DrawingBackend>(area: &Area<DB>, report: &EvalReport, title: &str) -> Result<()> {
    let x_desc = report.sweep_label.clone().unwrap_or_else(|| "trial".into());
    let average = report.average;
    let which = match average {
        Average::Whole => "whole-trial mean".to_string(),
        Average::Last => format!(
            "mean over the last {} steps",
            report.scenario.metric.last_steps
        ),
    };
    let (strip, body) = with_strip(area);
    method_strip(&strip, &report.methods)?;
    let panels = body.split_evenly((1, 2));
    for (panel, column) in panels.iter().zip(["control", "estimation"]) {
        let series = method_series(report, column, |t, _| {
            t.sweep_value.unwrap_or(t.index as f64)
        });
        log_chart(
            panel,
            &format!("{title}: {column} error ({which})"),
            &x_desc,
            &format!("{column} error (m, log scale)"),
            &series,
        )?;
    }
    Ok(())
}

/// One series per method of `report`: each trial's `column` error (the
/// report's per-trial average) against `x(trial, result)`.
fn method_series(
    report: &EvalReport,
    column: &str,
    x: impl Fn(&TrialRecord, &TrialSummary) -> f64,
) -> Vec<Series> {
    report
        .methods
        .iter()
        .enumerate()
        .map(|(m, &method)| Series {
            label: method.label().to_string(),
            color: method_color(method),
            lost: report.trials.iter().map(|t| t.results[m].lost).collect(),
            points: report
                .trials
                .iter()
                .map(|t| {
                    let res = &t.results[m];
                    let v = if column == "control" {
                        &res.control
                    } else {
                        &res.estimation
                    };
                    (x(t, res), v.get(report.average))
                })
                .collect(),
            markers: true,
            dashed: false,
        })
        .collect()
}

/// A legend strip of methods.
fn method_strip<DB: DrawingBackend>(strip: &Area<DB>, methods: &[Method]) -> Result<()> {
    let entries: Vec<(String, ShapeStyle)> = methods
        .iter()
        .map(|m| (m.label().to_string(), method_color(*m).stroke_width(3)))
        .collect();
    legend_strip(strip, &entries, None)
}

/// Fast target (the paper's Fig. 11): per pattern, each trial's errors
/// against `‖v_T‖ / k_t` (mean target speed over the trial).
pub fn fast<DB: DrawingBackend>(area: &Area<DB>, reports: &[(&str, &EvalReport)]) -> Result<()> {
    let (strip, body) = with_strip(area);
    if let Some((_, first)) = reports.first() {
        method_strip(&strip, &first.methods)?;
    }
    let rows = body.split_evenly((2, reports.len().max(1)));
    for (r, column) in ["control", "estimation"].into_iter().enumerate() {
        for (c, (title, report)) in reports.iter().enumerate() {
            let k_t = report.scenario.control.k_t;
            let series = method_series(report, column, |_, res| res.mean_target_speed / k_t);
            log_chart(
                &rows[r * reports.len() + c],
                &format!("{title}: {column} error"),
                "‖v_T‖ / k_t",
                &format!("{column} error (m, log scale)"),
                &series,
            )?;
        }
    }
    Ok(())
}

/// One stepped field's runs (a sensor-fault grid, or a several-targets
/// sweep), for [`faults`] and [`targets`].
pub struct GridCurves<'a> {
    /// The row's title (the fault, or the case).
    pub title: String,
    /// The x axis: the stepped field.
    pub parameter: String,
    /// Each value of the field with its run, in order.
    pub points: Vec<(f64, &'a EvalReport)>,
}

impl GridCurves<'_> {
    /// The methods of the grid's runs (its first run's), if it has any.
    fn methods(&self) -> Option<Vec<Method>> {
        self.points.first().map(|(_, r)| r.methods.clone())
    }
}

/// Sensor faults, one row per fault grid: against the fault's level, each
/// method's control and estimation error over the trials it kept (log
/// scale; [`EvalReport::tracked`]) and its loss rate.
pub fn faults<DB: DrawingBackend>(area: &Area<DB>, grids: &[GridCurves<'_>]) -> Result<()> {
    let (strip, body) = with_strip(area);
    let Some(methods) = grids.first().and_then(GridCurves::methods) else {
        return Ok(());
    };
    method_strip(&strip, &methods)?;
    let panels = body.split_evenly((grids.len(), 3));
    for (row, grid) in grids.iter().enumerate() {
        let series = |value: &dyn Fn(&EvalReport, usize) -> f64| -> Vec<Series> {
            methods
                .iter()
                .enumerate()
                .map(|(m, &method)| Series {
                    label: method.label().to_string(),
                    color: method_color(method),
                    points: grid.points.iter().map(|(x, r)| (*x, value(r, m))).collect(),
                    markers: true,
                    lost: Vec::new(),
                    dashed: false,
                })
                .collect()
        };
        let panel = |c: usize| &panels[row * 3 + c];
        log_chart(
            panel(0),
            &format!("{}: control error", grid.title),
            &grid.parameter,
            "m, kept tracks (log scale)",
            &series(&|r, m| r.tracked(m).0.mean),
        )?;
        log_chart(
            panel(1),
            &format!("{}: estimation error", grid.title),
            &grid.parameter,
            "m, kept tracks (log scale)",
            &series(&|r, m| r.tracked(m).1.mean),
        )?;
        percent_chart(
            panel(2),
            &format!("{}: trials lost", grid.title),
            &grid.parameter,
            &series(&|r, m| {
                r.summary
                    .get(m)
                    .map_or(f64::NAN, |s| 100.0 * s.lost_fraction)
            }),
        )?;
    }
    Ok(())
}

/// Several targets: each tracker's mean GOSPA against each grid's stepped
/// field (the clutter rate, the detection probability), one panel a grid.
pub fn targets<DB: DrawingBackend>(area: &Area<DB>, grids: &[GridCurves<'_>]) -> Result<()> {
    let (strip, body) = with_strip(area);
    let Some(methods) = grids.first().and_then(GridCurves::methods) else {
        return Ok(());
    };
    // `gnn-ekf` and `central:gnn-ekf` share the estimator's colour.
    let palette = colors(&methods);
    let entries: Vec<(String, ShapeStyle)> = methods
        .iter()
        .zip(&palette)
        .map(|(m, c)| (m.label().to_string(), c.stroke_width(3)))
        .collect();
    legend_strip(&strip, &entries, None)?;
    let panels = body.split_evenly((1, grids.len().max(1)));
    for (grid, panel) in grids.iter().zip(&panels) {
        let series: Vec<Series> = methods
            .iter()
            .zip(&palette)
            .enumerate()
            .map(|(m, (&method, &color))| Series {
                label: method.label().to_string(),
                color,
                points: grid
                    .points
                    .iter()
                    .map(|(x, r)| {
                        let gospa = r
                            .summary
                            .get(m)
                            .and_then(|s| s.targets.as_ref())
                            .map_or(f64::NAN, |t| t.gospa.mean);
                        (*x, gospa)
                    })
                    .collect(),
                markers: true,
                lost: Vec::new(),
                dashed: false,
            })
            .collect();
        log_chart(
            panel,
            &format!("{}: mean GOSPA", grid.title),
            &grid.parameter,
            "GOSPA (m, log scale)",
            &series,
        )?;
    }
    Ok(())
}

/// Teams: against the team's size (top row) and against the message
/// loss (bottom row, one line per method and latency: solid without it,
/// dashed with it), each method's control and estimation error over the
/// trials it kept (log scale; [`EvalReport::tracked`]) and its spacing
/// error over the last steps (the gaps' RMS deviation from the rule's,
/// mean over all trials; none for one agent). `loss` holds the latencies'
/// grids (each titled by its latency), the first solid, the rest dashed;
/// `loss_title` is what that row holds fixed.
pub fn teams<DB: DrawingBackend>(
    area: &Area<DB>,
    agents: &GridCurves<'_>,
    loss: &[GridCurves<'_>],
    loss_title: &str,
) -> Result<()> {
    let (strip, body) = with_strip(area);
    let Some(methods) = agents.methods() else {
        return Ok(());
    };
    // `bearing-nav` and its fused forms share the estimator's colour.
    let palette = colors(&methods);
    let entries: Vec<(String, ShapeStyle)> = methods
        .iter()
        .zip(&palette)
        .map(|(m, c)| (m.label().to_string(), c.stroke_width(3)))
        .collect();
    let note = loss
        .get(1)
        .map(|g| format!("bottom row: solid {}, dashed {}", loss[0].title, g.title));
    legend_strip(&strip, &entries, note.as_deref())?;
    let series = |grids: &[&GridCurves<'_>], value: &dyn Fn(&EvalReport, usize) -> f64| {
        grids
            .iter()
            .enumerate()
            .flat_map(|(g, grid)| {
                methods
                    .iter()
                    .zip(&palette)
                    .enumerate()
                    .map(move |(m, (&method, &color))| Series {
                        label: method.label().to_string(),
                        color,
                        points: grid.points.iter().map(|(x, r)| (*x, value(r, m))).collect(),
                        markers: true,
                        lost: Vec::new(),
                        dashed: g > 0,
                    })
            })
            .collect::<Vec<Series>>()
    };
    let spacing = |r: &EvalReport, m: usize| {
        r.summary
            .get(m)
            .and_then(|s| s.team.as_ref())
            .map_or(f64::NAN, |t| t.spacing_last_deg.mean)
    };
    let panels = body.split_evenly((2, 3));
    let rows: [(&str, &str, Vec<&GridCurves<'_>>); 2] = [
        (&agents.title, &agents.parameter, vec![agents]),
        (
            loss_title,
            loss.first().map_or("", |g| g.parameter.as_str()),
            loss.iter().collect(),
        ),
    ];
    for (row, (title, parameter, grids)) in rows.iter().enumerate() {
        if grids.is_empty() {
            continue;
        }
        let panel = |c: usize| &panels[row * 3 + c];
        log_chart(
            panel(0),
            &format!("{title}: control error"),
            parameter,
            "m, kept tracks (log scale)",
            &series(grids, &|r, m| r.tracked(m).0.mean),
        )?;
        log_chart(
            panel(1),
            &format!("{title}: estimation error"),
            parameter,
            "m, kept tracks (log scale)",
            &series(grids, &|r, m| r.tracked(m).1.mean),
        )?;
        log_chart(
            panel(2),
            &format!("{title}: spacing error"),
            parameter,
            "gap RMS deviation (°, log scale)",
            &series(grids, &spacing),
        )?;
    }
    Ok(())
}

/// A line chart of percentages (y from 0 to 100) with a title and axis
/// labels; the figure's legend strip names the series.
fn percent_chart<DB: DrawingBackend>(
    area: &Area<DB>,
    title: &str,
    x_desc: &str,
    series: &[Series],
) -> Result<()> {
    let ((x0, x1), _) = bounds(series);
    let (x0, x1) = padded(x0, x1, false);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, -3.0..103.0)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("% of trials")
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .draw()
        .map_err(draw_err)?;
    for s in series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.1.is_finite())
            .collect();
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 3, s.color.filled())))
            .map_err(draw_err)?;
        chart
            .draw_series(LineSeries::new(pts, s.color.stroke_width(2)))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// Histograms of per-trial errors (the paper's Figs. 8 and 10), one
/// outline per series: `(label, colour, values)`.
pub fn histograms<DB: DrawingBackend>(
    area: &Area<DB>,
    title: &str,
    control: &[Histogram],
    estimation: &[Histogram],
) -> Result<()> {
    let (strip, body) = with_strip(area);
    let entries: Vec<(String, ShapeStyle)> = control
        .iter()
        .map(|(label, color, _)| (label.clone(), color.stroke_width(3)))
        .collect();
    legend_strip(&strip, &entries, None)?;
    let panels = body.split_evenly((1, 2));
    for (panel, (column, sets)) in panels
        .iter()
        .zip([("control", control), ("estimation", estimation)])
    {
        let mut all: Vec<f64> = sets
            .iter()
            .flat_map(|s| s.2.iter().copied())
            .filter(|v| v.is_finite())
            .collect();
        all.sort_by(f64::total_cmp);
        // Bins up to 1.5 × the 90th percentile; larger values (lost
        // trials) go in the last bin.
        let p90 = all
            .get(((all.len() as f64 * 0.9) as usize).min(all.len().saturating_sub(1)))
            .copied()
            .unwrap_or(1.0);
        let top = (1.5 * p90).max(1e-3);
        let overflow = all.iter().filter(|v| **v > top).count();
        let bins = 50usize;
        let width = top / bins as f64;
        let mut series = Vec::new();
        let mut highest = 0usize;
        for (_, color, values) in sets {
            let mut counts = vec![0usize; bins];
            for v in values.iter().filter(|v| v.is_finite()) {
                let b = ((v / width) as usize).min(bins - 1);
                counts[b] += 1;
            }
            highest = highest.max(counts.iter().copied().max().unwrap_or(0));
            // A step outline.
            let mut points = vec![(0.0, 0.0)];
            for (b, &n) in counts.iter().enumerate() {
                points.push((b as f64 * width, n as f64));
                points.push(((b + 1) as f64 * width, n as f64));
            }
            points.push((top, 0.0));
            series.push(Series {
                label: String::new(),
                color: *color,
                points,
                markers: false,
                lost: Vec::new(),
                dashed: false,
            });
        }
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{title}: {column} error"), (FONT, 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..top * 1.02, 0.0..(highest as f64 * 1.1).max(1.0))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc(if overflow > 0 {
                format!("per-trial mean {column} error (m); the last bin also holds {overflow} larger values")
            } else {
                format!("per-trial mean {column} error (m)")
            })
            .y_desc("trials")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(draw_err)?;
        for s in series {
            chart
                .draw_series(LineSeries::new(s.points, s.color.stroke_width(2)))
                .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// Series colours for the noise levels, in order.
pub fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn log_ticks_keep_three_significant_digits() {
        assert_eq!(tick(0.300_000_000_000_000_04), "0.3");
        assert_eq!(tick(0.7), "0.7");
        assert_eq!(tick(1.0), "1");
        assert_eq!(tick(20.0), "20");
        assert_eq!(tick(0.012_34), "0.0123");
        assert_eq!(tick(1234.0), "1234");
    }
}
