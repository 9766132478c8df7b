//! The report's figures, drawn from [`super::figure_data`]'s numbers alone
//! (this module reads no file):
//! - `curves_<group>.png`: the paper's five training panels (Figs. 7, 8, 10,
//!   13 a-e), every seed thin, the seeds of collapsed cells dashed, the IQM
//!   over seeds bold (the statistic the threshold tests decide on) with its
//!   pointwise 95 % bootstrap interval as a band; on the error and
//!   violation panels the early-termination threshold and the baseline and
//!   do-nothing controllers' evaluation levels (mean over seeds) as
//!   horizontal lines; a sixth panel draws each robot's |e_rho| per seed,
//!   collapsed robots bold, so that one robot in a corner stands out
//!   instead of hiding in the robots' mean;
//! - `compare_<group>_vs_<other>.png`: the same for the two sides of a group
//!   comparison (C2: priority against flat), of the single seeds only the
//!   collapsed ones (dashed);
//! - `target_obstacles_<group>.png` (Sim III): the target's mean distance to
//!   the nearest obstacle at each policy snapshot, against its co-trained
//!   robots, per seed (collapsed seeds dashed) and the mean over seeds with
//!   its pointwise 95 % bootstrap band.
//!
//! Every panel is planned ([`PanelPlan`]) before it is drawn: its axis, its
//! series with their styles and bands, its legend. Legends go in a strip
//! below their panel, outside every plotting area, so that none covers
//! data. Every IQM or mean line says in its legend how many seeds it
//! aggregates and how many of them collapsed (the report's collapse rule,
//! passed in with the figure data, not decided here). An error panel whose
//! threshold and baseline level differ by [`LOG_RATIO`] or more (the larger
//! over the smaller) has a logarithmic y axis, on which values below a floor
//! are drawn at the floor and the legend says so; every other axis of a
//! quantity whose origin is 0 starts at 0 or carries a break mark (see
//! [`crate::plot::axis`]).

use super::figure_data::{FigureData, GroupCurves, Level, LevelKind, SnapshotSeries, PANELS};
use super::error::Result;
use crate::experiment::Staging;
use crate::plot::axis::{self, YAxis};
use crate::plot::legend::{self, Entry, Swatch};
use crate::plot::{darker, episode_panel, err, render_png, Canvas, PlotError};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

const W: u32 = 1500;
/// The title strip of a figure.
const TITLE: u32 = 50;
/// The chart of a training panel, without its legend strip.
const PANEL_H: u32 = 425;
/// The snapshot figure's chart, without its legend strip.
const SNAPSHOT: (u32, u32) = (1200, 750);

/// One colour per group of a figure (a study's aggregate may draw several).
const COLOURS: [RGBColor; 6] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(255, 127, 14), RGBColor(23, 190, 207), RGBColor(140, 86, 75), RGBColor(227, 119, 194)];

const THRESHOLD: RGBColor = RGBColor(0, 0, 0);
const BASELINE: RGBColor = RGBColor(44, 160, 44);
const DO_NOTHING: RGBColor = RGBColor(148, 103, 189);

/// A threshold and a baseline level that differ by this factor or more put
/// their panel on a logarithmic axis: on a linear one scaled to the curves
/// the two lines would lie on top of each other.
pub const LOG_RATIO: f64 = 5.0;

fn colour_of(kind: LevelKind) -> RGBColor {
    match kind {
        LevelKind::Threshold => THRESHOLD,
        LevelKind::Baseline => BASELINE,
        LevelKind::DoNothing => DO_NOTHING,
    }
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A seed whose cell did not collapse (or whose collapse is unknown): thin, faint.
    Seed,
    /// A seed of a collapsed cell: dashed, darker, opaque.
    CollapsedSeed,
    /// The IQM or mean over seeds: bold, over its band.
    Aggregate,
    /// A robot's curve (panel f): thin, faint.
    Robot,
    /// A collapsed robot's curve: bold.
    CollapsedRobot,
}

/// One drawn series of a panel, in the axis' values (clamped to its floor).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub points: Vec<(f64, f64)>,
    pub colour: RGBColor,
    pub style: Style,
    /// (x, lo, hi): the interval drawn as a band under the line; every
    /// [`Style::Aggregate`] series has one.
    pub band: Option<Vec<(f64, f64, f64)>>,
}

/// A marker (the snapshot figure's final robots against the untrained target).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Marker {
    pub at: (f64, f64),
    pub colour: RGBColor,
    /// Hollow for a collapsed seed.
    pub filled: bool,
}

/// Everything a panel draws, decided before it is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct PanelPlan {
    pub caption: String,
    pub y_desc: String,
    pub axis: YAxis,
    /// The axis does not hold 0 though the quantity's origin is 0: it gets
    /// the break mark.
    pub broken: bool,
    pub series: Vec<Series>,
    /// Horizontal reference lines on the axis: (value, colour).
    pub lines: Vec<(f64, RGBColor)>,
    pub markers: Vec<Marker>,
    pub legend: Vec<Entry>,
}

/// How many seeds of a group there are, how many collapsed, and of how
/// many the collapse is unknown.
fn seed_counts(collapsed: &[Option<bool>]) -> (usize, usize, usize) {
    (collapsed.len(), collapsed.iter().filter(|c| **c == Some(true)).count(), collapsed.iter().filter(|c| c.is_none()).count())
}

/// "IQM over 10 seeds (3 collapsed) and its 95 % band", with `prefix`.
fn aggregate_label(prefix: &str, statistic: &str, collapsed: &[Option<bool>]) -> String {
    let (n, k, unknown) = seed_counts(collapsed);
    let of = match (k, unknown) {
        (0, 0) => "none collapsed".to_string(),
        (k, 0) => format!("{k} collapsed"),
        (k, u) => format!("{k} collapsed, {u} of unknown collapse"),
    };
    format!("{prefix}{statistic} over {n} seeds ({of}) and its 95 % band")
}

/// The legend entries of a group's single seeds: the healthy ones (if
/// drawn) and the collapsed ones (if any).
fn seed_entries(prefix: &str, c: RGBColor, collapsed: &[Option<bool>], healthy_drawn: bool) -> Vec<Entry> {
    let (n, k, _) = seed_counts(collapsed);
    let mut v = Vec::new();
    if healthy_drawn && n > k {
        v.push(Entry::new(Swatch::Line { colour: c, width: 1, alpha: 0.5 }, format!("{prefix}seed ({} of {n})", n - k)));
    }
    if k > 0 {
        v.push(Entry::new(Swatch::Dashed { colour: darker(c), width: 2, alpha: 0.9 }, format!("{prefix}collapsed seed ({k} of {n})")));
    }
    v
}

/// Whether a panel with `levels` gets a logarithmic axis: its threshold
/// and baseline levels differ by [`LOG_RATIO`] or more (a level at or below
/// 0 beside a positive one: infinitely).
pub fn wants_log(levels: &[Level]) -> bool {
    let of = |kind| levels.iter().find(|l| l.kind == kind).map(|l| l.value);
    match (of(LevelKind::Threshold), of(LevelKind::Baseline)) {
        (Some(t), Some(b)) if t.max(b) > 0.0 => t.min(b) <= 0.0 || t.max(b) / t.min(b) >= LOG_RATIO,
        _ => false,
    }
}

/// The y axis of a panel whose values span `values`: logarithmic (with
/// its floor) when `log`, else from 0 or with a break mark for a quantity
/// whose origin is 0, else the values' padded range.
fn y_axis(values: &[f64], zero_origin: bool, log: bool) -> (YAxis, bool, Option<f64>) {
    let finite = values.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if log {
        let (a, floor) = axis::log_range(lo, hi);
        return (a, false, Some(floor));
    }
    if zero_origin {
        let (a, broken) = axis::zero_origin_range(lo, hi);
        return (a, broken, None);
    }
    let (lo, hi) = crate::plot::range(&[values]);
    (YAxis::Linear { lo, hi }, false, None)
}

/// Values below `floor` (if any) drawn at it, and whether any was.
struct Floor {
    floor: Option<f64>,
    clamped: std::cell::Cell<bool>,
}

impl Floor {
    fn new(floor: Option<f64>) -> Floor {
        Floor { floor, clamped: std::cell::Cell::new(false) }
    }

    fn at(&self, v: f64) -> f64 {
        match self.floor {
            Some(f) if v < f => {
                self.clamped.set(true);
                f
            }
            _ => v,
        }
    }

    fn points(&self, x: &[f64], y: impl IntoIterator<Item = f64>) -> Vec<(f64, f64)> {
        x.iter().copied().zip(y).map(|(x, y)| (x, self.at(y))).collect()
    }

    fn band(&self, x: &[f64], band: &[(f64, f64, f64)]) -> Vec<(f64, f64, f64)> {
        x.iter().zip(band).map(|(&x, b)| (x, self.at(b.1), self.at(b.2))).collect()
    }

    /// The legend's note of the floor, if anything was drawn at it.
    fn note(&self, unit: &str) -> Option<Entry> {
        let f = self.floor.filter(|_| self.clamped.get())?;
        Some(Entry::new(Swatch::Note, format!("values below {f:.1e} {unit} drawn at {f:.1e} (log axis)")))
    }
}

/// The group's name and ": " on a figure of several groups, else nothing.
fn prefix(groups: &[&GroupCurves], g: &GroupCurves) -> String {
    if groups.len() > 1 { format!("{}: ", g.name) } else { String::new() }
}

/// Training panel `p` of `groups` (every seed if `show_seeds`, else only
/// the collapsed ones); the reference lines are the first group's.
pub fn curves_panel(groups: &[&GroupCurves], p: usize, show_seeds: bool) -> PanelPlan {
    let (_, caption, unit, zero_origin) = PANELS[p];
    let levels = &groups[0].levels[p];
    let log = wants_log(levels);
    // Every seed's curve and the threshold and baseline levels (not
    // do-nothing's, which can lie far off and would flatten the curves:
    // its legend gives the value).
    let mut values: Vec<f64> = groups.iter().flat_map(|g| g.seeds[p].iter().flatten().copied()).collect();
    values.extend(levels.iter().filter(|l| l.kind != LevelKind::DoNothing).map(|l| l.value));
    let (axis, broken, floor) = y_axis(&values, zero_origin, log);
    let floor = Floor::new(floor);
    let mut series = Vec::new();
    let mut legend = Vec::new();
    for (k, g) in groups.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let prefix = prefix(groups, g);
        for (s, collapsed) in g.seeds[p].iter().zip(&g.collapsed) {
            let style = if *collapsed == Some(true) { Style::CollapsedSeed } else { Style::Seed };
            if show_seeds || style == Style::CollapsedSeed {
                series.push(Series { points: floor.points(&g.x, s.iter().copied()), colour: c, style, band: None });
            }
        }
        let band = &g.band[p];
        series.push(Series { points: floor.points(&g.x, band.iter().map(|b| b.0)), colour: c, style: Style::Aggregate, band: Some(floor.band(&g.x, band)) });
        legend.push(Entry::new(Swatch::Band { colour: c }, aggregate_label(&prefix, "IQM", &g.collapsed)));
        legend.extend(seed_entries(&prefix, c, &g.collapsed, show_seeds));
    }
    // The lines of the first group only: both sides of a comparison share
    // the spec's threshold, and two sets of levels would clutter.
    let mut lines = Vec::new();
    for l in levels {
        let colour = colour_of(l.kind);
        let value = if axis.is_log() { floor.at(l.value) } else { l.value };
        // A level off the scale gets its legend entry and value, no line.
        let on = axis.holds(value);
        let label = if on { l.label.clone() } else { format!("{}: {} (off the scale)", l.label, super::format::num(l.value)) };
        if on {
            lines.push((value, colour));
        }
        legend.push(Entry::new(Swatch::Dashed { colour, width: 2, alpha: 1.0 }, label));
    }
    legend.extend(floor.note(unit));
    let y_desc = if axis.is_log() { format!("{unit}, log scale") } else { unit.to_string() };
    PanelPlan { caption: caption.to_string(), y_desc, axis, broken, series, lines, markers: Vec::new(), legend }
}

/// Panel (f): each robot's |e_rho| in each seed, thin; a collapsed robot
/// bold and opaque. `None` when no cell has per-robot curves.
pub fn robots_panel(groups: &[&GroupCurves]) -> Option<PanelPlan> {
    let values: Vec<f64> = groups.iter().flat_map(|g| g.robots.iter().flat_map(|r| r.y.iter().copied())).collect();
    if values.is_empty() {
        return None;
    }
    let (axis, broken, _) = y_axis(&values, true, false);
    let collapsed = match groups.iter().map(|g| g.robots.iter().filter(|r| r.collapsed).count()).sum::<usize>() {
        0 => "none collapsed".to_string(),
        k => format!("{k} collapsed (bold)"),
    };
    let mut series = Vec::new();
    let mut legend = Vec::new();
    for (k, g) in groups.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        for r in &g.robots {
            let style = if r.collapsed { Style::CollapsedRobot } else { Style::Robot };
            series.push(Series { points: r.x.iter().copied().zip(r.y.iter().copied()).collect(), colour: c, style, band: None });
        }
        let (n, k) = (g.robots.len(), g.robots.iter().filter(|r| r.collapsed).count());
        let prefix = prefix(groups, g);
        if n > k {
            legend.push(Entry::new(Swatch::Line { colour: c, width: 1, alpha: 0.5 }, format!("{prefix}robot ({} of {n})", n - k)));
        }
        if k > 0 {
            legend.push(Entry::new(Swatch::Line { colour: c, width: 4, alpha: 1.0 }, format!("{prefix}collapsed robot ({k} of {n})")));
        }
    }
    Some(PanelPlan {
        caption: format!("(f) each robot's |rho - rho*|, {collapsed}"),
        y_desc: "m".into(),
        axis,
        broken,
        series,
        lines: Vec::new(),
        markers: Vec::new(),
        legend,
    })
}

/// The snapshot figure's one panel.
pub fn snapshot_panel(s: &SnapshotSeries) -> PanelPlan {
    let values: Vec<f64> = s.per_seed.iter().flatten().map(|p| p.1).chain(s.untrained.iter().copied()).collect();
    let (axis, broken, _) = y_axis(&values, true, false);
    let c = COLOURS[0];
    let mut series = Vec::new();
    for (seed, collapsed) in s.per_seed.iter().zip(&s.collapsed) {
        let style = if *collapsed == Some(true) { Style::CollapsedSeed } else { Style::Seed };
        series.push(Series { points: seed.iter().map(|&(x, y)| (x as f64, y)).collect(), colour: c, style, band: None });
    }
    let band = s.x.iter().zip(&s.band).map(|(&x, b)| (x, b.1, b.2)).collect();
    series.push(Series { points: s.x.iter().zip(&s.band).map(|(&x, b)| (x, b.0)).collect(), colour: c, style: Style::Aggregate, band: Some(band) });
    let x_max = snapshot_x_max(s);
    let red = COLOURS[1];
    let markers = s.untrained.iter().zip(&s.collapsed).map(|(&y, k)| Marker { at: (x_max, y), colour: red, filled: *k != Some(true) }).collect();
    let mut legend = vec![Entry::new(Swatch::Band { colour: c }, aggregate_label("co-trained robots and target: ", "mean", &s.collapsed))];
    legend.extend(seed_entries("", c, &s.collapsed, true));
    legend.push(Entry::new(Swatch::Dot { colour: red, filled: true }, "final robots against the untrained target (per seed)"));
    if seed_counts(&s.collapsed).1 > 0 {
        legend.push(Entry::new(Swatch::Dot { colour: red, filled: false }, "the same, a collapsed seed"));
    }
    PanelPlan {
        caption: String::new(),
        y_desc: "target's mean distance to the nearest obstacle (m)".into(),
        axis,
        broken,
        series,
        lines: Vec::new(),
        markers,
        legend,
    }
}

fn snapshot_x_max(s: &SnapshotSeries) -> f64 {
    s.per_seed.iter().flatten().map(|p| p.0 as f64).fold(1.0, f64::max)
}

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, YAxis>>;

/// Draws `plan`'s series onto `chart`: bands, then single seeds and robots,
/// then collapsed ones, then the reference lines, then the IQM or mean
/// lines on top, then markers.
fn draw_plan(chart: &mut Chart<'_, '_>, plan: &PanelPlan, x_max: f64) -> Result<(), PlotError> {
    for s in &plan.series {
        if let Some(band) = &s.band {
            let mut poly: Vec<(f64, f64)> = band.iter().map(|b| (b.0, b.2)).collect();
            poly.extend(band.iter().rev().map(|b| (b.0, b.1)));
            chart.draw_series(std::iter::once(Polygon::new(poly, s.colour.mix(0.2).filled()))).map_err(err)?;
        }
    }
    let of = |style: Style| plan.series.iter().filter(move |s| s.style == style);
    for s in of(Style::Seed) {
        chart.draw_series(LineSeries::new(s.points.iter().copied(), s.colour.mix(0.35))).map_err(err)?;
    }
    for s in of(Style::Robot) {
        chart.draw_series(LineSeries::new(s.points.iter().copied(), s.colour.mix(0.3))).map_err(err)?;
    }
    for s in of(Style::CollapsedSeed) {
        chart.draw_series(DashedLineSeries::new(s.points.iter().copied(), 5, 4, darker(s.colour).mix(0.9).stroke_width(2))).map_err(err)?;
    }
    for s in of(Style::CollapsedRobot) {
        chart.draw_series(LineSeries::new(s.points.iter().copied(), s.colour.stroke_width(4))).map_err(err)?;
    }
    for &(value, colour) in &plan.lines {
        chart.draw_series(DashedLineSeries::new(vec![(0.0, value), (x_max, value)], 8, 5, colour.stroke_width(2))).map_err(err)?;
    }
    for s in of(Style::Aggregate) {
        chart.draw_series(LineSeries::new(s.points.iter().copied(), s.colour.stroke_width(3))).map_err(err)?;
    }
    for m in &plan.markers {
        let style = if m.filled { m.colour.filled() } else { m.colour.stroke_width(2) };
        chart.draw_series(std::iter::once(Circle::new(m.at, 6, style))).map_err(err)?;
    }
    Ok(())
}

/// Where a panel, its plotting area and its legend lie, in pixels (x, y).
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    pub panel: (Range<i32>, Range<i32>),
    pub plot: (Range<i32>, Range<i32>),
    pub legend: (Range<i32>, Range<i32>),
}

/// The height of the legend strip below each panel: the most rows any of
/// `plans` needs at `width`.
fn strip_height(plans: &[&PanelPlan], width: u32) -> Result<u32, PlotError> {
    let mut rows = 1;
    for p in plans {
        rows = rows.max(legend::rows(&legend::widths(&p.legend)?, width));
    }
    Ok(legend::height(rows))
}

/// A training figure's panels, planned: (a)-(e), and (f) if any cell has
/// per-robot curves.
fn curves_plans(groups: &[&GroupCurves], show_seeds: bool) -> (Vec<PanelPlan>, Option<PanelPlan>) {
    ((0..PANELS.len()).map(|p| curves_panel(groups, p, show_seeds)).collect(), robots_panel(groups))
}

/// The size of a training figure of `plans` with legend strips `strip` high.
fn curves_size(strip: u32) -> (u32, u32) {
    (W, TITLE + 2 * (PANEL_H + strip))
}

/// Splits a panel's `area` into its chart and its legend strip `strip` high.
fn split<'b>(area: &Canvas<'b>, strip: u32) -> (Canvas<'b>, Canvas<'b>) {
    let h = area.dim_in_pixel().1;
    area.split_vertically(h.saturating_sub(strip))
}

fn draw_curves(root: &Canvas<'_>, groups: &[&GroupCurves], title: &str, plans: &(Vec<PanelPlan>, Option<PanelPlan>), strip: u32) -> Result<Vec<Geometry>, PlotError> {
    let (top, body) = root.split_vertically(TITLE);
    top.draw(&Text::new(title.to_string(), (20, 12), ("sans-serif", 24).into_font())).map_err(err)?;
    let (row1, row2) = body.split_vertically(PANEL_H + strip);
    let mut areas = row1.split_evenly((1, 3));
    areas.extend(row2.split_evenly((1, 3)));
    let x_max = groups.iter().filter_map(|g| g.x.last().copied()).fold(1.0, f64::max);
    let mut out = Vec::new();
    for (plan, area) in plans.0.iter().chain(&plans.1).zip(&areas) {
        let (chart_area, strip_area) = split(area, strip);
        let mut chart = episode_panel(&chart_area, (&plan.caption, 18), &plan.y_desc, x_max, plan.axis)?;
        draw_plan(&mut chart, plan, x_max)?;
        let plot = chart.plotting_area().get_pixel_range();
        if plan.broken {
            axis::draw_break_mark(&chart_area, &plot)?;
        }
        out.push(Geometry { panel: area.get_pixel_range(), plot, legend: legend::draw(&strip_area, &plan.legend)? });
    }
    if plans.1.is_none() {
        areas[PANELS.len()].draw(&Text::new("(f) no per-robot curves in these cells", (20, 30), ("sans-serif", 18).into_font())).map_err(err)?;
    }
    Ok(out)
}

fn draw_snapshots(root: &Canvas<'_>, s: &SnapshotSeries, plan: &PanelPlan, title: &str, strip: u32) -> Result<Geometry, PlotError> {
    let (top, body) = root.split_vertically(TITLE);
    top.draw(&Text::new(title.to_string(), (20, 12), ("sans-serif", 22).into_font())).map_err(err)?;
    let (chart_area, strip_area) = split(&body, strip);
    let x_max = snapshot_x_max(s);
    let mut chart = ChartBuilder::on(&chart_area).margin(20).x_label_area_size(50).y_label_area_size(80).build_cartesian_2d(0.0..x_max * 1.02, plan.axis).map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("training episodes behind both policies")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_desc(plan.y_desc.as_str())
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    draw_plan(&mut chart, plan, x_max)?;
    let plot = chart.plotting_area().get_pixel_range();
    if plan.broken {
        axis::draw_break_mark(&chart_area, &plot)?;
    }
    let strip_area = strip_area.margin(0, 0, 20, 20);
    Ok(Geometry { panel: body.get_pixel_range(), plot, legend: legend::draw(&strip_area, &plan.legend)? })
}

/// Plans and draws a training figure of `groups` into `path`.
fn write_curves(path: &Path, groups: &[&GroupCurves], title: &str, show_seeds: bool) -> Result<()> {
    let plans = curves_plans(groups, show_seeds);
    let strip = strip_height(&plans.0.iter().chain(&plans.1).collect::<Vec<_>>(), W / 3)?;
    render_png(path, curves_size(strip), |root| draw_curves(root, groups, title, &plans, strip).map(|_| ()))?;
    Ok(())
}

/// Draws every figure of `figures` into `dir`, in [`FigureData::names`]
/// order; returns their paths.
pub fn write_all(staging: &mut Staging, figures: &FigureData) -> Result<()> {
    for gc in &figures.curves {
        let out = staging.path(&format!("curves_{}.png", gc.name));
        let (n, k, _) = seed_counts(&gc.collapsed);
        let collapsed = if k == 0 { "none collapsed".to_string() } else { format!("{k} collapsed, dashed") };
        let title = format!("{}: {n} seeds (thin; {collapsed}), IQM over seeds (bold) and its 95 % interval", gc.name);
        write_curves(&out, &[gc], &title, true)?;
    }
    for (a, b) in &figures.comparisons {
        let out = staging.path(&format!("compare_{a}_vs_{b}.png"));
        let title = format!("{a} vs {b}: IQM over seeds and its 95 % interval, collapsed seeds dashed");
        write_curves(&out, &[figures.group(a), figures.group(b)], &title, false)?;
    }
    for s in &figures.snapshots {
        write_snapshots(&staging.path(&format!("target_obstacles_{}.png", s.group)), s)?;
    }
    Ok(())
}

/// The groups' IQM curves and bands on one figure (of the single seeds the
/// collapsed ones), the first group's reference levels: a study's per-spec
/// aggregate figure.
pub fn write_groups(path: &Path, groups: &[&GroupCurves], title: &str) -> Result<()> {
    write_curves(path, groups, title, false)
}

fn write_snapshots(out: &Path, s: &SnapshotSeries) -> Result<()> {
    let title = format!("{}: does the escaping target learn to seek obstacles? ({} seeds)", s.group, s.per_seed.len());
    let plan = snapshot_panel(s);
    let strip = strip_height(&[&plan], SNAPSHOT.0 - 40)?;
    Ok(render_png(out, (SNAPSHOT.0, TITLE + SNAPSHOT.1 + strip), |root| draw_snapshots(root, s, &plan, &title, strip).map(|_| ()))?)
}

#[cfg(test)]
mod tests {
    use super::super::figure_data::RobotLine;
    use super::*;

    fn level(value: f64, kind: LevelKind) -> Level {
        Level { value, label: format!("{kind:?}"), kind }
    }

    /// A group of three seeds over ten blocks, seed 2 collapsed, whose
    /// panel (a) has the threshold `t` and the baseline level `b`.
    fn group(name: &str, t: f64, b: f64) -> GroupCurves {
        let x: Vec<f64> = (0..10).map(|i| (i * 50) as f64).collect();
        let seed = |k: usize, p: usize| -> Vec<f64> { (0..10).map(|i| (1.0 + p as f64) * (0.02 + 0.3 / (1.0 + i as f64)) * (1.0 + k as f64 * if k == 1 { 10.0 } else { 0.1 })).collect() };
        let seeds: Vec<Vec<Vec<f64>>> = (0..PANELS.len()).map(|p| (0..3).map(|k| seed(k, p)).collect()).collect();
        let band = seeds.iter().map(|s| (0..10).map(|i| (s[0][i], s[0][i] * 0.9, s[2][i])).collect()).collect();
        let mut levels: Vec<Vec<Level>> = (0..PANELS.len()).map(|_| Vec::new()).collect();
        levels[0] = vec![level(t, LevelKind::Threshold), level(b, LevelKind::Baseline), level(50.0, LevelKind::DoNothing)];
        levels[1] = vec![level(0.1, LevelKind::Threshold), level(0.09, LevelKind::Baseline)];
        let robots = (0..9).map(|r| RobotLine { x: x.clone(), y: seed(r / 3, 0), collapsed: r == 4 }).collect();
        GroupCurves { name: name.into(), x, seeds, collapsed: vec![Some(false), Some(true), Some(false)], band, levels, robots }
    }

    fn snapshots() -> SnapshotSeries {
        let per_seed: Vec<Vec<(usize, f64)>> = (0..3).map(|k| (0..5).map(|i| (i * 1250, 0.45 + 0.01 * (i + k) as f64)).collect()).collect();
        let band = (0..5).map(|i| (0.46 + 0.01 * i as f64, 0.455 + 0.01 * i as f64, 0.465 + 0.01 * i as f64)).collect();
        SnapshotSeries { group: "g".into(), per_seed, untrained: vec![0.5, 0.48, 0.47], collapsed: vec![Some(false), Some(false), Some(true)], x: (0..5).map(|i| (i * 1250) as f64).collect(), band }
    }

    fn overlaps(a: &(Range<i32>, Range<i32>), b: &(Range<i32>, Range<i32>)) -> bool {
        a.0.start < b.0.end && b.0.start < a.0.end && a.1.start < b.1.end && b.1.start < a.1.end
    }

    /// Draws with `draw` on a `size` canvas in memory; the pixels.
    fn render(size: (u32, u32), draw: impl FnOnce(&Canvas<'_>) -> Vec<Geometry>) -> (Vec<u8>, Vec<Geometry>) {
        crate::plot::register_font();
        let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
        let geometry = {
            let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
            root.fill(&WHITE).unwrap();
            let g = draw(&root);
            root.present().unwrap();
            g
        };
        (buf, geometry)
    }

    fn assert_legends_outside(geometry: &[Geometry], size: (u32, u32), what: &str) {
        for (i, g) in geometry.iter().enumerate() {
            assert!(!g.legend.0.is_empty() && !g.legend.1.is_empty(), "{what}: panel {i} drew no legend");
            for (j, other) in geometry.iter().enumerate() {
                assert!(!overlaps(&g.legend, &other.plot), "{what}: panel {i}'s legend {:?} covers panel {j}'s plotting area {:?}", g.legend, other.plot);
            }
            let inside = |r: &Range<i32>, of: &Range<i32>| of.start <= r.start && r.end <= of.end;
            assert!(inside(&g.legend.0, &g.panel.0) && inside(&g.legend.1, &g.panel.1), "{what}: panel {i}'s legend {:?} leaves its panel {:?}", g.legend, g.panel);
            assert!(g.panel.0.end <= size.0 as i32 && g.panel.1.end <= size.1 as i32, "{what}: panel {i} leaves the figure");
        }
    }

    #[test]
    fn no_legend_lies_over_a_plotting_area() {
        let (a, b) = (group("a", 0.025, 0.004), group("b", 0.025, 0.004));
        for (groups, show_seeds) in [(vec![&a], true), (vec![&a, &b], false)] {
            let plans = curves_plans(&groups, show_seeds);
            let strip = strip_height(&plans.0.iter().chain(&plans.1).collect::<Vec<_>>(), W / 3).unwrap();
            let size = curves_size(strip);
            let (_, geometry) = render(size, |root| draw_curves(root, &groups, "t", &plans, strip).unwrap());
            assert_eq!(geometry.len(), 6);
            assert_legends_outside(&geometry, size, &format!("{} groups", groups.len()));
        }
        let s = snapshots();
        let plan = snapshot_panel(&s);
        let strip = strip_height(&[&plan], SNAPSHOT.0 - 40).unwrap();
        let size = (SNAPSHOT.0, TITLE + SNAPSHOT.1 + strip);
        let (_, geometry) = render(size, |root| vec![draw_snapshots(root, &s, &plan, "t", strip).unwrap()]);
        assert_legends_outside(&geometry, size, "snapshots");
    }

    #[test]
    fn a_threshold_and_baseline_five_times_apart_get_a_log_axis() {
        let levels = |t, b| vec![level(t, LevelKind::Threshold), level(b, LevelKind::Baseline), level(1000.0, LevelKind::DoNothing)];
        assert!(wants_log(&levels(0.025, 0.005)), "ratio 5");
        assert!(wants_log(&levels(0.15, 0.83)), "ratio 5.5, baseline above");
        assert!(!wants_log(&levels(0.025, 0.0051)), "ratio 4.9");
        assert!(!wants_log(&levels(0.1, 0.095)));
        assert!(wants_log(&levels(0.025, 0.0)), "a baseline at 0");
        assert!(!wants_log(&[level(0.025, LevelKind::Threshold)]), "no baseline");
        let g = group("a", 0.025, 0.004);
        let plans: Vec<PanelPlan> = (0..PANELS.len()).map(|p| curves_panel(&[&g], p, true)).collect();
        assert!(plans[0].axis.is_log() && plans[0].y_desc.contains("log scale"), "{:?}", plans[0].axis);
        assert!(plans.iter().skip(1).all(|p| !p.axis.is_log()), "ratio 1.1 and panels without a threshold stay linear");
        let g = group("a", 0.025, 0.01);
        assert!(!curves_panel(&[&g], 0, true).axis.is_log(), "ratio 2.5");
    }

    #[test]
    fn values_below_a_log_axis_floor_are_drawn_at_it_and_said_so() {
        let mut g = group("a", 0.025, 0.004);
        g.seeds[0][0][3] = 0.0;
        g.band[0][3].1 = 0.0;
        let plan = curves_panel(&[&g], 0, true);
        let (lo, _) = plan.axis.bounds();
        assert!(lo > 0.0);
        for s in &plan.series {
            assert!(s.points.iter().all(|p| plan.axis.holds(p.1)), "{:?}", s.style);
            assert!(s.band.iter().flatten().all(|b| plan.axis.holds(b.1)));
        }
        assert!(plan.legend.iter().any(|e| e.label.starts_with("values below") && e.label.contains("drawn at")), "{:?}", plan.legend);
        assert!(!group_plan_notes(&group("a", 0.025, 0.004)), "nothing clamped, no note");
    }

    fn group_plan_notes(g: &GroupCurves) -> bool {
        curves_panel(&[g], 0, true).legend.iter().any(|e| e.label.starts_with("values below"))
    }

    #[test]
    fn collapsed_seeds_and_robots_carry_the_collapsed_style_and_legend() {
        let (a, b) = (group("a", 0.025, 0.004), group("b", 0.025, 0.004));
        let plan = curves_panel(&[&a], 1, true);
        let styles: Vec<Style> = plan.series.iter().map(|s| s.style).collect();
        assert_eq!(styles, vec![Style::Seed, Style::CollapsedSeed, Style::Seed, Style::Aggregate]);
        let labels: Vec<&str> = plan.legend.iter().map(|e| e.label.as_str()).collect();
        assert!(labels.contains(&"IQM over 3 seeds (1 collapsed) and its 95 % band"), "{labels:?}");
        assert!(labels.contains(&"collapsed seed (1 of 3)") && labels.contains(&"seed (2 of 3)"), "{labels:?}");
        // A comparison draws the collapsed seeds alone, per group.
        let plan = curves_panel(&[&a, &b], 1, false);
        let styles: Vec<Style> = plan.series.iter().map(|s| s.style).collect();
        assert_eq!(styles, vec![Style::CollapsedSeed, Style::Aggregate, Style::CollapsedSeed, Style::Aggregate]);
        assert!(plan.legend.iter().any(|e| e.label == "b: collapsed seed (1 of 3)" && matches!(e.swatch, Swatch::Dashed { .. })), "{:?}", plan.legend);
        let robots = robots_panel(&[&a]).unwrap();
        assert_eq!(robots.series.iter().filter(|s| s.style == Style::CollapsedRobot).count(), 1);
        assert!(robots.legend.iter().any(|e| e.label == "collapsed robot (1 of 9)"));
        let s = snapshot_panel(&snapshots());
        assert_eq!(s.series.iter().map(|s| s.style).collect::<Vec<_>>(), vec![Style::Seed, Style::Seed, Style::CollapsedSeed, Style::Aggregate]);
        assert_eq!(s.markers.iter().map(|m| m.filled).collect::<Vec<_>>(), vec![true, true, false]);
        assert!(s.legend.iter().any(|e| e.label.contains("mean over 3 seeds (1 collapsed)")));
        // A cell without per-robot curves is not counted as healthy.
        let mut unknown = a.clone();
        unknown.collapsed[0] = None;
        assert!(curves_panel(&[&unknown], 1, true).legend.iter().any(|e| e.label.contains("1 collapsed, 1 of unknown collapse")));
    }

    #[test]
    fn every_mean_or_iqm_line_has_its_band() {
        let (a, b) = (group("a", 0.025, 0.004), group("b", 0.025, 0.004));
        let mut plans: Vec<PanelPlan> = (0..PANELS.len()).flat_map(|p| [curves_panel(&[&a], p, true), curves_panel(&[&a, &b], p, false)]).collect();
        plans.push(snapshot_panel(&snapshots()));
        for plan in &plans {
            let aggregates: Vec<&Series> = plan.series.iter().filter(|s| s.style == Style::Aggregate).collect();
            assert!(!aggregates.is_empty(), "{}", plan.caption);
            for s in aggregates {
                let band = s.band.as_ref().unwrap_or_else(|| panic!("{}: a line without its band", plan.caption));
                assert_eq!(band.len(), s.points.len());
                assert!(band.iter().zip(&s.points).all(|(b, p)| b.0 == p.0 && b.1 <= p.1 && p.1 <= b.2), "{}", plan.caption);
            }
            assert!(plan.series.iter().filter(|s| s.style != Style::Aggregate).all(|s| s.band.is_none()));
        }
    }

    #[test]
    fn a_cut_axis_of_a_zero_origin_quantity_is_marked_and_others_start_at_zero() {
        let s = snapshot_panel(&snapshots());
        assert!(s.broken && !s.axis.holds(0.0), "0.45-0.53 m: cut, with the break mark");
        let g = group("a", 0.025, 0.004);
        for p in 1..4 {
            let plan = curves_panel(&[&g], p, true);
            assert!(!plan.broken && plan.axis.bounds().0 == 0.0, "{}: {:?}", plan.caption, plan.axis);
        }
        assert!(!curves_panel(&[&g], 4, true).broken, "the reward has no natural origin");
        // The mark is drawn: the foot of the axis holds black strokes off the axis line.
        let plan = snapshot_panel(&snapshots());
        let strip = strip_height(&[&plan], SNAPSHOT.0 - 40).unwrap();
        let size = (SNAPSHOT.0, TITLE + SNAPSHOT.1 + strip);
        let unbroken = PanelPlan { broken: false, ..plan.clone() };
        let (with, g1) = render(size, |root| vec![draw_snapshots(root, &snapshots(), &plan, "t", strip).unwrap()]);
        let (without, _) = render(size, |root| vec![draw_snapshots(root, &snapshots(), &unbroken, "t", strip).unwrap()]);
        let (x, y) = (g1[0].plot.0.start, g1[0].plot.1.end);
        let differs = (y - 30..y).any(|yy| (x - 8..x + 8).any(|xx| {
            let i = ((yy as u32 * size.0 + xx as u32) * 3) as usize;
            with[i..i + 3] != without[i..i + 3]
        }));
        assert!(differs, "no break mark near the axis' foot");
    }

    #[test]
    fn a_figure_draws_the_same_pixels_every_time() {
        let a = group("a", 0.025, 0.004);
        let plans = curves_plans(&[&a], true);
        let strip = strip_height(&plans.0.iter().chain(&plans.1).collect::<Vec<_>>(), W / 3).unwrap();
        let once = || render(curves_size(strip), |root| draw_curves(root, &[&a], "t", &plans, strip).unwrap()).0;
        assert!(once() == once());
    }
}
