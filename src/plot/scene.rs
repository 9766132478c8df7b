//! Figures of the arena drawn from `trajectory_<label>.csv`: snapshot
//! sequences of an enclosing process (Figs. 9, 11, 14) and whole
//! trajectories of robots and target (Fig. 12).

use super::{err, render_png};
use crate::math;
use super::error::{PlotError, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

pub(super) type P = (f64, f64);

/// One recorded episode: positions per step of the target and each robot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Track {
    pub episode: usize,
    pub time: Vec<f64>,
    pub target: Vec<P>,
    pub robots: Vec<Vec<P>>,
    pub target_radius: f64,
    pub robot_radius: f64,
    /// Centre and radius of each obstacle.
    pub obstacles: Vec<(P, f64)>,
}

impl Track {
    pub fn steps(&self) -> usize {
        self.time.len()
    }
}

/// Reads every episode of a trajectory CSV (the `TrajectoryRow` columns of `experiment::eval`).
pub fn read_trajectory_csv(path: &Path) -> Result<Vec<Track>> {
    let (mut r, h) = super::open_csv(path)?;
    let col = |name: &str| super::column(path, &h, name);
    let (ep_c, st_c, t_c, body_c, x_c, y_c, r_c) = (col("episode")?, col("step")?, col("time")?, col("body")?, col("x")?, col("y")?, col("radius")?);
    let mut tracks: Vec<Track> = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| PlotError::malformed(path, format!("bad row {}: {e}", line + 2)))?;
        let num = |i: usize| -> Result<f64> {
            super::number(path, line, &h[i], &rec[i])
        };
        let episode = num(ep_c)? as usize;
        let step = num(st_c)? as usize;
        if tracks.last().is_none_or(|t| t.episode != episode) {
            tracks.push(Track { episode, ..Track::default() });
        }
        let t = tracks.last_mut().expect("pushed above");
        let p = (num(x_c)?, num(y_c)?);
        let radius = num(r_c)?;
        let body = &rec[body_c];
        if body == "target" {
            if step != t.time.len() {
                return Err(PlotError::malformed(path, format!("row {}: episode {episode} step {step} out of order", line + 2)));
            }
            t.time.push(num(t_c)?);
            t.target.push(p);
            t.target_radius = radius;
        } else if let Some(i) = body.strip_prefix("robot_") {
            let i: usize = i.parse().map_err(|e| PlotError::malformed(path, format!("row {}: bad body {body:?}: {e}", line + 2)))?;
            if t.robots.len() <= i {
                t.robots.resize(i + 1, Vec::new());
            }
            t.robots[i].push(p);
            t.robot_radius = radius;
        } else if body.starts_with("obstacle_") {
            t.obstacles.push((p, radius));
        } else {
            return Err(PlotError::malformed(path, format!("row {}: unknown body {body:?}", line + 2)));
        }
    }
    if tracks.is_empty() {
        return Err(PlotError::malformed(path, "no trajectory rows"));
    }
    for t in &tracks {
        if t.robots.iter().any(|r| r.len() != t.steps()) {
            return Err(PlotError::malformed(path, format!("episode {}: robots and target have different numbers of steps", t.episode)));
        }
    }
    Ok(tracks)
}

/// Robot colours (tab10 without red, which is the target's).
pub(super) const ROBOT_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];
pub(super) const TARGET_COLOUR: RGBColor = RGBColor(214, 39, 40);
pub(super) const OBSTACLE_COLOUR: RGBColor = RGBColor(150, 150, 150);
pub(super) const RING_COLOUR: RGBColor = RGBColor(120, 120, 120);

/// A circle in data coordinates as a closed polygon.
pub(super) fn circle_points(c: P, r: f64) -> Vec<P> {
    (0..=64)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 64.0;
            (c.0 + r * math::cos(a), c.1 + r * math::sin(a))
        })
        .collect()
}

/// What the scene figures need from the run's spec.
#[derive(Clone, Copy, Debug)]
pub struct SceneGeometry {
    /// Half the arena side, m.
    pub half: f64,
    /// Desired encirclement radius, m.
    pub rho_star: f64,
}

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn arena_chart<'a, 'b>(area: &DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>, caption: &str, g: SceneGeometry) -> Result<Chart<'a, 'b>>
where
    'b: 'a,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 17))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(44)
        .build_cartesian_2d(-g.half..g.half, -g.half..g.half)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .x_labels(5)
        .y_labels(5)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

fn draw_obstacles(chart: &mut Chart<'_, '_>, t: &Track) -> Result<()> {
    for &(c, r) in &t.obstacles {
        chart.draw_series(std::iter::once(Polygon::new(circle_points(c, r), OBSTACLE_COLOUR.filled()))).map_err(err)?;
    }
    Ok(())
}

fn draw_disc(chart: &mut Chart<'_, '_>, c: P, r: f64, colour: RGBColor) -> Result<()> {
    chart.draw_series(std::iter::once(Polygon::new(circle_points(c, r), colour.filled()))).map_err(err)?;
    Ok(())
}

/// Frames shown per episode: the start, one and two thirds, and the end.
fn frame_steps(steps: usize) -> [usize; 4] {
    let last = steps.saturating_sub(1);
    [0, last / 3, 2 * last / 3, last]
}

/// Trail length in steps (the last second at the usual 0.1 s step).
const TRAIL: usize = 10;

/// Snapshot sequences (Figs. 9, 11, 14): one row per recorded episode
/// (different initial target positions), four frames per row. Each frame
/// shows obstacles, the rho* ring around the target, the robots and the
/// target, and their trails over the last [`TRAIL`] steps.
pub fn plot_snapshots(tracks: &[Track], g: SceneGeometry, title: &str, out: &Path) -> Result<()> {
    let rows = tracks.len() as u32;
    let (w, h) = (1400u32, 60 + 345 * rows);
    render_png(out, (w, h), |root| {
        let (top, body) = root.split_vertically(60);
        top.draw(&Text::new(title.to_string(), (16, 8), ("sans-serif", 22).into_font())).map_err(err)?;
        let legend = "red: target; coloured: robots; grey: obstacles; circle: rho* ring; lines: last 1 s";
        top.draw(&Text::new(legend, (16, 36), ("sans-serif", 15).into_font())).map_err(err)?;
        let areas = body.split_evenly((rows as usize, 4));
        for (row, t) in tracks.iter().enumerate() {
            for (k, &s) in frame_steps(t.steps()).iter().enumerate() {
                let caption = format!("episode {}, t = {:.1} s", t.episode, t.time[s]);
                let mut chart = arena_chart(&areas[row * 4 + k], &caption, g)?;
                draw_obstacles(&mut chart, t)?;
                let ring = circle_points(t.target[s], g.rho_star);
                chart.draw_series(LineSeries::new(ring, RING_COLOUR.stroke_width(1))).map_err(err)?;
                let from = s.saturating_sub(TRAIL);
                chart.draw_series(LineSeries::new(t.target[from..=s].iter().copied(), TARGET_COLOUR.stroke_width(2))).map_err(err)?;
                for (i, r) in t.robots.iter().enumerate() {
                    let c = ROBOT_COLOURS[i % ROBOT_COLOURS.len()];
                    chart.draw_series(LineSeries::new(r[from..=s].iter().copied(), c.stroke_width(2))).map_err(err)?;
                    draw_disc(&mut chart, r[s], t.robot_radius, c)?;
                }
                draw_disc(&mut chart, t.target[s], t.target_radius, TARGET_COLOUR)?;
            }
        }
        Ok(())
    })
}

/// Whole trajectories (Fig. 12): one panel per recorded episode with the
/// target's path (red) and each robot's (coloured); hollow markers at the
/// start, discs at the end, and the rho* ring around the final target.
pub fn plot_paths(tracks: &[Track], g: SceneGeometry, title: &str, out: &Path) -> Result<()> {
    let cols = tracks.len() as u32;
    let (w, h) = (40 + 440 * cols, 540u32);
    render_png(out, (w, h), |root| {
        let (top, body) = root.split_vertically(60);
        top.draw(&Text::new(title.to_string(), (16, 8), ("sans-serif", 22).into_font())).map_err(err)?;
        let legend = "red: target; coloured: robots; o: start; disc: end; circle: rho* ring at the end";
        top.draw(&Text::new(legend, (16, 36), ("sans-serif", 15).into_font())).map_err(err)?;
        let areas = body.split_evenly((1, cols as usize));
        for (t, area) in tracks.iter().zip(areas.iter()) {
            let last = t.steps() - 1;
            let caption = format!("episode {}, 0 to {:.1} s", t.episode, t.time[last]);
            let mut chart = arena_chart(area, &caption, g)?;
            draw_obstacles(&mut chart, t)?;
            chart.draw_series(LineSeries::new(t.target.iter().copied(), TARGET_COLOUR.stroke_width(2))).map_err(err)?;
            for (i, r) in t.robots.iter().enumerate() {
                let c = ROBOT_COLOURS[i % ROBOT_COLOURS.len()];
                chart.draw_series(LineSeries::new(r.iter().copied(), c.stroke_width(1))).map_err(err)?;
                chart.draw_series(std::iter::once(Circle::new(r[0], 5, c.stroke_width(2)))).map_err(err)?;
                draw_disc(&mut chart, r[last], t.robot_radius, c)?;
            }
            let ring = circle_points(t.target[last], g.rho_star);
            chart.draw_series(LineSeries::new(ring, RING_COLOUR.stroke_width(1))).map_err(err)?;
            chart.draw_series(std::iter::once(Circle::new(t.target[0], 6, TARGET_COLOUR.stroke_width(2)))).map_err(err)?;
            draw_disc(&mut chart, t.target[last], t.target_radius, TARGET_COLOUR)?;
        }
        Ok(())
    })
}
