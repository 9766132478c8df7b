//! The report's figures, drawn from [`super::figure_data`]'s numbers alone
//! (this module reads no file):
//! - `curves_<group>.png`: the paper's five training panels (Figs. 7, 8, 10,
//!   13 a-e), every seed thin, the IQM over seeds bold (the statistic the
//!   threshold tests decide on) with its pointwise 95 % bootstrap interval
//!   as a band; on the error and violation panels the early-termination
//!   threshold and the baseline and do-nothing controllers' evaluation
//!   levels (mean over seeds) as horizontal lines; a sixth panel draws each
//!   robot's |e_rho| per seed, collapsed robots bold, so that one robot in a
//!   corner stands out instead of hiding in the robots' mean;
//! - `compare_<group>_vs_<other>.png`: the same for the two sides of a group
//!   comparison (C2: priority against flat), without the single seeds;
//! - `target_obstacles_<group>.png` (Sim III): the target's mean distance to
//!   the nearest obstacle at each policy snapshot, against its co-trained
//!   robots, per seed and mean.

use super::figure_data::{FigureData, GroupCurves, LevelKind, SnapshotSeries, PANELS};
use crate::plot::{episode_panel, err, render_png, Canvas, PlotError};
use super::error::Result;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const W: u32 = 1500;
const H: u32 = 900;

/// One colour per group of a figure (a study's aggregate may draw several).
const COLOURS: [RGBColor; 6] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(255, 127, 14), RGBColor(23, 190, 207), RGBColor(140, 86, 75), RGBColor(227, 119, 194)];

const THRESHOLD: RGBColor = RGBColor(0, 0, 0);
const BASELINE: RGBColor = RGBColor(44, 160, 44);
const DO_NOTHING: RGBColor = RGBColor(148, 103, 189);

fn colour_of(kind: LevelKind) -> RGBColor {
    match kind {
        LevelKind::Threshold => THRESHOLD,
        LevelKind::Baseline => BASELINE,
        LevelKind::DoNothing => DO_NOTHING,
    }
}

/// The y range of every seed's curve of `panel` in `groups`, widened to
/// hold the threshold and the baseline's level (not do-nothing's, which can
/// lie far off and would flatten the curves: its legend gives the value).
fn range(groups: &[&GroupCurves], panel: usize) -> (f64, f64) {
    let levels: Vec<Vec<f64>> = groups.iter().map(|g| g.levels[panel].iter().filter(|l| l.kind != LevelKind::DoNothing).map(|l| l.value).collect()).collect();
    let series: Vec<&[f64]> = groups.iter().flat_map(|g| g.seeds[panel].iter().map(|s| s.as_slice())).chain(levels.iter().map(|l| l.as_slice())).collect();
    crate::plot::range(&series)
}

fn draw_curves(root: &Canvas<'_>, groups: &[&GroupCurves], title: &str, show_seeds: bool) -> Result<(), PlotError> {
    let (top, body) = root.split_vertically(50);
    top.draw(&Text::new(title.to_string(), (20, 12), ("sans-serif", 24).into_font())).map_err(err)?;
    let (row1, row2) = body.split_vertically((H - 50) / 2);
    let mut areas = row1.split_evenly((1, 3));
    areas.extend(row2.split_evenly((1, 3)));
    let x_max = groups.iter().filter_map(|g| g.x.last().copied()).fold(1.0, f64::max);
    for (p, area) in areas.iter().take(PANELS.len()).enumerate() {
        let (lo, hi) = range(groups, p);
        let mut chart = episode_panel(area, (PANELS[p].1, 18), PANELS[p].2, x_max, (lo, hi))?;
        for (k, g) in groups.iter().enumerate() {
            let c = COLOURS[k % COLOURS.len()];
            let band = &g.band[p];
            let mut poly: Vec<(f64, f64)> = g.x.iter().zip(band).map(|(&x, b)| (x, b.2)).collect();
            poly.extend(g.x.iter().zip(band).rev().map(|(&x, b)| (x, b.1)));
            chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled()))).map_err(err)?;
            if show_seeds {
                for s in &g.seeds[p] {
                    chart.draw_series(LineSeries::new(g.x.iter().copied().zip(s.iter().copied()), c.mix(0.35))).map_err(err)?;
                }
            }
            let line = chart.draw_series(LineSeries::new(g.x.iter().copied().zip(band.iter().map(|b| b.0)), c.stroke_width(3))).map_err(err)?;
            let name = if groups.len() > 1 { format!("{}: IQM", g.name) } else { "IQM over seeds".to_string() };
            line.label(name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            // The lines of the first group only: both sides of a comparison
            // share the spec's threshold, and two sets of levels would clutter.
            if k == 0 {
                for l in &g.levels[p] {
                    let colour = colour_of(l.kind);
                    // A level off the scale gets its legend entry and value, no line.
                    let on = (lo..=hi).contains(&l.value);
                    let label = if on { l.label.clone() } else { format!("{}: {} (off the scale)", l.label, super::render::num(l.value)) };
                    let points = if on { vec![(0.0, l.value), (x_max, l.value)] } else { Vec::new() };
                    chart
                        .draw_series(DashedLineSeries::new(points, 8, 5, colour.stroke_width(2)))
                        .map_err(err)?
                        .label(label)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
                }
            }
        }
        chart.configure_series_labels().position(SeriesLabelPosition::UpperRight).label_font(("sans-serif", 12)).background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    }
    draw_robots(&areas[PANELS.len()], groups, x_max)
}

/// Panel (f): each robot's |e_rho| in each seed, thin; a collapsed robot
/// bold and opaque.
fn draw_robots(area: &Canvas<'_>, groups: &[&GroupCurves], x_max: f64) -> Result<(), PlotError> {
    let series: Vec<&[f64]> = groups.iter().flat_map(|g| g.robots.iter().map(|r| r.y.as_slice())).collect();
    if series.is_empty() {
        area.draw(&Text::new("(f) no per-robot curves in these cells", (20, 30), ("sans-serif", 18).into_font())).map_err(err)?;
        return Ok(());
    }
    let (lo, hi) = crate::plot::range(&series);
    let collapsed = groups.iter().map(|g| g.robots.iter().filter(|r| r.collapsed).count()).sum::<usize>();
    let caption = format!("(f) each robot's |rho - rho*|, {collapsed} collapsed (bold)");
    let mut chart = episode_panel(area, (&caption, 18), "m", x_max, (lo, hi))?;
    for (k, g) in groups.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        for r in g.robots.iter().filter(|r| !r.collapsed) {
            chart.draw_series(LineSeries::new(r.x.iter().copied().zip(r.y.iter().copied()), c.mix(0.3))).map_err(err)?;
        }
        for r in g.robots.iter().filter(|r| r.collapsed) {
            chart.draw_series(LineSeries::new(r.x.iter().copied().zip(r.y.iter().copied()), c.stroke_width(4))).map_err(err)?;
        }
    }
    Ok(())
}

fn draw_snapshots(root: &Canvas<'_>, per_seed: &[Vec<(usize, f64)>], untrained: &[f64], title: &str) -> Result<(), PlotError> {
    let (top, body) = root.split_vertically(50);
    top.draw(&Text::new(title.to_string(), (20, 12), ("sans-serif", 22).into_font())).map_err(err)?;
    let all: Vec<f64> = per_seed.iter().flatten().map(|p| p.1).chain(untrained.iter().copied()).collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.1).max(1e-3);
    let x_max = per_seed.iter().flatten().map(|p| p.0 as f64).fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(&body)
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x_max * 1.02, (lo - pad)..(hi + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("training episodes behind both policies")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_desc("target's mean distance to the nearest obstacle (m)")
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    let c = COLOURS[0];
    for s in per_seed {
        chart.draw_series(LineSeries::new(s.iter().map(|&(x, y)| (x as f64, y)), c.mix(0.4))).map_err(err)?;
    }
    let n = per_seed.len() as f64;
    let points = per_seed.first().map(|s| s.len()).unwrap_or(0);
    let mean: Vec<(f64, f64)> = (0..points).map(|i| (per_seed[0][i].0 as f64, per_seed.iter().map(|s| s[i].1).sum::<f64>() / n)).collect();
    chart.draw_series(LineSeries::new(mean, c.stroke_width(3))).map_err(err)?.label("co-trained robots and target (mean over seeds)").legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    let red = COLOURS[1];
    chart
        .draw_series(untrained.iter().map(|&y| Circle::new((x_max, y), 6, red.filled())))
        .map_err(err)?
        .label("final robots against the untrained target (per seed)")
        .legend(move |(x, y)| Circle::new((x + 10, y), 6, red.filled()));
    // Lower left: the per-seed markers sit on the right edge, where the
    // default (middle right) legend hid one.
    chart.configure_series_labels().position(SeriesLabelPosition::LowerLeft).label_font(("sans-serif", 16)).background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    Ok(())
}

/// Draws every figure of `figures` into `dir`, in [`FigureData::names`]
/// order; returns their paths.
pub fn write_all(dir: &Path, figures: &FigureData) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for gc in &figures.curves {
        let out = dir.join(format!("curves_{}.png", gc.name));
        let title = format!("{}: {} seeds (thin), IQM over seeds (bold) and its 95 % interval", gc.name, gc.seeds[0].len());
        render_png(&out, (W, H), |root| draw_curves(root, &[gc], &title, true))?;
        files.push(out);
    }
    for (a, b) in &figures.comparisons {
        let out = dir.join(format!("compare_{a}_vs_{b}.png"));
        let title = format!("{a} vs {b}: IQM over seeds and its 95 % interval");
        render_png(&out, (W, H), |root| draw_curves(root, &[figures.group(a), figures.group(b)], &title, false))?;
        files.push(out);
    }
    for s in &figures.snapshots {
        files.push(write_snapshots(dir, s)?);
    }
    Ok(files)
}

/// The groups' IQM curves and bands on one figure (no single seeds), the
/// first group's reference levels: a study's per-spec aggregate figure.
pub fn write_groups(path: &Path, groups: &[&GroupCurves], title: &str) -> Result<()> {
    Ok(render_png(path, (W, H), |root| draw_curves(root, groups, title, false))?)
}

fn write_snapshots(dir: &Path, s: &SnapshotSeries) -> Result<PathBuf> {
    let out = dir.join(format!("target_obstacles_{}.png", s.group));
    let title = format!("{}: does the escaping target learn to seek obstacles? ({} seeds)", s.group, s.per_seed.len());
    render_png(&out, (1200, 800), |root| draw_snapshots(root, &s.per_seed, &s.untrained, &title))?;
    Ok(out)
}
