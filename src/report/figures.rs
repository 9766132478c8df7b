//! The report's figures, from the compact cells alone:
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

use super::claims::{Against, Per, Reduce};
use super::compact::Curves;
use super::measure::{eval_value, snapshot_curve, CellData};
use super::render::Context;
use crate::plot::{episode_panel, err, render_png, Canvas, PlotError};
use crate::rng::bootstrap_stream;
use crate::stats::{stratified_bootstrap, BootstrapConfig, Statistic};
use super::error::Result;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

const W: u32 = 1500;
const H: u32 = 900;
/// Resamples of the pointwise bands (each block of each panel).
const BAND_RESAMPLES: usize = 1000;
/// The stream of a group's pointwise bands, named by the group (see
/// [`crate::rng::keyed_index`]): a figure does not change when groups are
/// added to the study or run.
fn band_stream(group: &str) -> u32 {
    crate::rng::keyed_index(&format!("band\u{1f}{group}"))
}

const PANELS: [(&str, &str, &str); 5] = [
    ("final_abs_e_rho", "(a) |rho - rho*| at episode end", "m"),
    ("final_abs_e_phi", "(b) |phi - phi*| at episode end", "rad"),
    ("final_abs_e_omega", "(c) |omega - omega*| at episode end", "rad/s"),
    ("collisions", "(d) safe-distance violations per episode", "count"),
    ("reward", "(e) cumulative reward per episode", "reward"),
];

const COLOURS: [RGBColor; 2] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];

/// A horizontal reference line of a panel.
struct Level {
    value: f64,
    label: String,
    colour: RGBColor,
}

/// One robot's block means of |e_rho| in one seed.
struct RobotLine {
    x: Vec<f64>,
    y: Vec<f64>,
    collapsed: bool,
}

/// One group's curves: x (block start), per-seed values, IQM and band per
/// panel, reference levels per panel and per-robot lines.
struct GroupCurves {
    name: String,
    x: Vec<f64>,
    /// Panel -> seed -> block.
    seeds: Vec<Vec<Vec<f64>>>,
    /// Panel -> block: (IQM, lo, hi).
    band: Vec<Vec<(f64, f64, f64)>>,
    /// Panel -> reference lines.
    levels: Vec<Vec<Level>>,
    robots: Vec<RobotLine>,
}

const THRESHOLD: RGBColor = RGBColor(0, 0, 0);
const BASELINE: RGBColor = RGBColor(44, 160, 44);
const DO_NOTHING: RGBColor = RGBColor(148, 103, 189);

/// The unit of the early-termination threshold of each error panel.
const PANEL_THRESHOLD: [Option<Per>; 5] = [Some(Per::TerminateRho), Some(Per::TerminatePhi), Some(Per::TerminateOmega), None, None];

fn group_curves(name: &str, curves: &[Curves], stream_index: u32, seed: u64) -> Result<GroupCurves> {
    let blocks = curves.iter().map(|c| c.block_start.len()).min().unwrap_or(0);
    let x: Vec<f64> = curves[0].block_start[..blocks].iter().map(|&b| b as f64).collect();
    let cfg = BootstrapConfig { resamples: BAND_RESAMPLES, confidence_pct: 95.0 };
    let mut rng = bootstrap_stream(seed, stream_index);
    let mut seeds = Vec::new();
    let mut band = Vec::new();
    for (col, _, _) in PANELS {
        let per_seed: Vec<Vec<f64>> = curves.iter().map(|c| c.column(col).map(|v| v[..blocks].to_vec())).collect::<Result<_>>()?;
        let mut b = Vec::with_capacity(blocks);
        for i in 0..blocks {
            let at: Vec<f64> = per_seed.iter().map(|s| s[i]).collect();
            let e = stratified_bootstrap(&[at], Statistic::Iqm, &cfg, &mut rng)?;
            b.push((e.point, e.ci.lo, e.ci.hi));
        }
        seeds.push(per_seed);
        band.push(b);
    }
    Ok(GroupCurves { name: name.to_string(), x, seeds, band, levels: Vec::new(), robots: Vec::new() })
}

/// The reference lines of each panel: the threshold of the error panels
/// (from the group's spec), and the baseline's and do-nothing's mean, over
/// the seeds, of the same column in the training-motion evaluation.
fn panel_levels(cells: &mut [&mut CellData]) -> Result<Vec<Vec<Level>>> {
    let mut levels: Vec<Vec<Level>> = (0..PANELS.len()).map(|_| Vec::new()).collect();
    let Some(first) = cells.first() else { return Ok(levels) };
    for (p, per) in PANEL_THRESHOLD.iter().enumerate() {
        if let Some(per) = per {
            levels[p].push(Level { value: per.of(&first.spec), label: "early-termination threshold".into(), colour: THRESHOLD });
        }
    }
    for (controller, colour) in [("baseline", BASELINE), ("do_nothing", DO_NOTHING)] {
        for (p, (column, _, _)) in PANELS.iter().enumerate().take(4) {
            let mut values = Vec::new();
            for d in cells.iter_mut().filter(|d| d.dir.join("eval_train_episodes.csv").is_file()) {
                values.push(eval_value(d.eval("train")?, controller, column, Reduce::Mean)?);
            }
            if !values.is_empty() {
                let value = values.iter().sum::<f64>() / values.len() as f64;
                levels[p].push(Level { value, label: format!("{controller} (evaluation, mean of {} seeds)", values.len()), colour });
            }
        }
    }
    Ok(levels)
}

/// Every robot's |e_rho| curve of every cell with per-robot curves, marked
/// collapsed as the report's collapse rule found it.
fn robot_lines(ctx: &Context<'_>, cells: &[(&str, &CellData)]) -> Result<Vec<RobotLine>> {
    let mut out = Vec::new();
    for (name, d) in cells {
        let Some(rc) = d.robot_curves()? else { continue };
        let collapsed: Vec<usize> = ctx.by_cell.get(*name).map(|k| k.collapsed.iter().map(|c| c.robot).collect()).unwrap_or_default();
        for (robot, c) in rc.robots.iter().enumerate() {
            let x = c.block_start.iter().map(|&b| b as f64).collect();
            out.push(RobotLine { x, y: c.column("final_abs_e_rho")?.to_vec(), collapsed: collapsed.contains(&robot) });
        }
    }
    Ok(out)
}

/// The y range of every seed's curve of `panel` in `groups`, widened to
/// hold the threshold and the baseline's level (not do-nothing's, which can
/// lie far off and would flatten the curves: its legend gives the value).
fn range(groups: &[&GroupCurves], panel: usize) -> (f64, f64) {
    let levels: Vec<Vec<f64>> = groups.iter().map(|g| g.levels[panel].iter().filter(|l| l.colour != DO_NOTHING).map(|l| l.value).collect()).collect();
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
                    let colour = l.colour;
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

/// Groups with training curves (trained by encircle, with data), in name order.
fn groups_with_data(ctx: &Context<'_>, data: &BTreeMap<String, CellData>) -> Vec<String> {
    ctx.groups.iter().filter(|(_, cells)| cells.iter().any(|c| c.trained_here() && data.contains_key(&c.name))).map(|(g, _)| g.clone()).collect()
}

/// Pairs (group, other) of the group comparisons with data on both sides.
fn comparisons(ctx: &Context<'_>, with_data: &[String]) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = Vec::new();
    for r in ctx.rows {
        if let Some(Against::Group(o)) = &r.against {
            let pair = (r.group.clone(), o.clone());
            if with_data.contains(&pair.0) && with_data.contains(&pair.1) && !v.contains(&pair) {
                v.push(pair);
            }
        }
    }
    v
}

fn snapshot_groups(ctx: &Context<'_>, data: &BTreeMap<String, CellData>) -> Vec<String> {
    groups_with_data(ctx, data)
        .into_iter()
        .filter(|g| ctx.groups[g].iter().any(|c| data.get(&c.name).is_some_and(|d| d.dir.join("eval_snapshots_episodes.csv").is_file())))
        .collect()
}

/// The figure file names the report will hold, in order.
pub fn names(ctx: &Context<'_>, data: &mut BTreeMap<String, CellData>) -> Result<Vec<String>> {
    let with = groups_with_data(ctx, data);
    let mut v: Vec<String> = with.iter().map(|g| format!("curves_{g}.png")).collect();
    v.extend(comparisons(ctx, &with).iter().map(|(a, b)| format!("compare_{a}_vs_{b}.png")));
    v.extend(snapshot_groups(ctx, data).iter().map(|g| format!("target_obstacles_{g}.png")));
    Ok(v)
}

fn load_group(ctx: &Context<'_>, data: &mut BTreeMap<String, CellData>, g: &str) -> Result<GroupCurves> {
    let mut curves = Vec::new();
    for c in &ctx.groups[g] {
        if let Some(d) = data.get_mut(&c.name) {
            curves.push(d.curves()?.clone());
        }
    }
    let mut gc = group_curves(g, &curves, band_stream(g), ctx.claims.bootstrap.seed)?;
    let names: Vec<&str> = ctx.groups[g].iter().map(|c| c.name.as_str()).filter(|n| data.contains_key(*n)).collect();
    let mut cells: Vec<&mut CellData> = data.iter_mut().filter(|(n, _)| names.contains(&n.as_str())).map(|(_, d)| d).collect();
    gc.levels = panel_levels(&mut cells)?;
    let with_names: Vec<(&str, &CellData)> = names.iter().map(|n| (*n, &data[*n])).collect();
    gc.robots = robot_lines(ctx, &with_names)?;
    Ok(gc)
}

/// Draws every figure of [`names`]; returns their paths.
pub fn write_all(ctx: &Context<'_>, data: &mut BTreeMap<String, CellData>) -> Result<Vec<PathBuf>> {
    let with = groups_with_data(ctx, data);
    let mut loaded: BTreeMap<String, GroupCurves> = BTreeMap::new();
    for g in &with {
        loaded.insert(g.clone(), load_group(ctx, data, g)?);
    }
    let mut files = Vec::new();
    for g in &with {
        let out = ctx.write_to.join(format!("curves_{g}.png"));
        let gc = &loaded[g];
        let title = format!("{g}: {} seeds (thin), IQM over seeds (bold) and its 95 % interval", gc.seeds[0].len());
        render_png(&out, (W, H), |root| draw_curves(root, &[gc], &title, true))?;
        files.push(out);
    }
    for (a, b) in comparisons(ctx, &with) {
        let out = ctx.write_to.join(format!("compare_{a}_vs_{b}.png"));
        let title = format!("{a} vs {b}: IQM over seeds and its 95 % interval");
        render_png(&out, (W, H), |root| draw_curves(root, &[&loaded[&a], &loaded[&b]], &title, false))?;
        files.push(out);
    }
    for g in snapshot_groups(ctx, data) {
        let mut per_seed = Vec::new();
        let mut untrained = Vec::new();
        for c in &ctx.groups[&g] {
            let Some(d) = data.get_mut(&c.name) else { continue };
            if !d.dir.join("eval_snapshots_episodes.csv").is_file() {
                continue;
            }
            let t = d.eval("snapshots")?;
            let curve = snapshot_curve(t)?;
            let last = curve.last().map(|p| p.1).unwrap_or(0.0);
            let gain = super::measure::measure(&super::claims::Measure::TargetLearned, d, None)?[0];
            untrained.push(last + gain);
            per_seed.push(curve);
        }
        let out = ctx.write_to.join(format!("target_obstacles_{g}.png"));
        let title = format!("{g}: does the escaping target learn to seek obstacles? ({} seeds)", per_seed.len());
        render_png(&out, (1200, 800), |root| draw_snapshots(root, &per_seed, &untrained, &title))?;
        files.push(out);
    }
    Ok(files)
}
