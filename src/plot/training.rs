use super::{err, moving_average, render_png, Canvas, TrainingSeries};
use super::error::Result;
use plotters::prelude::*;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use std::path::Path;

const W: u32 = 1500;
const H: u32 = 900;

/// At most this many raw points per series.
const RAW_POINTS: usize = 2500;

/// `c` darkened: a moving-average line's colour from its raw values', and
/// (in the report's figures) a collapsed seed's from its group's.
pub(crate) fn darker(c: RGBColor) -> RGBColor {
    RGBColor((c.0 as u16 * 3 / 5) as u8, (c.1 as u16 * 3 / 5) as u8, (c.2 as u16 * 3 / 5) as u8)
}

/// Moving-average window: 1 % of the run, at least 10 episodes.
fn window(n: usize) -> usize {
    (n / 100).max(10)
}

struct Panel<'a> {
    label: &'a str,
    y_desc: &'a str,
    pick: fn(&TrainingSeries) -> &[f64],
}

const PANELS: [Panel<'static>; 5] = [
    Panel { label: "(a) |rho - rho*|", y_desc: "m", pick: |s| &s.e_rho },
    Panel { label: "(b) |phi - phi*|", y_desc: "rad", pick: |s| &s.e_phi },
    Panel { label: "(c) |omega - omega*|", y_desc: "rad/s", pick: |s| &s.e_omega },
    Panel { label: "(d) collisions per episode", y_desc: "contacts", pick: |s| &s.collisions },
    Panel { label: "(e) cumulative reward per episode", y_desc: "reward", pick: |s| &s.reward },
];

/// A training-curve panel: episodes on x from 0 to `x_max`, `y` on y (a
/// range, or a [`super::axis::YAxis`]), its axes and light grid drawn;
/// `caption` with its font size.
pub(crate) fn episode_panel<'a, 'b, Y>(
    area: &'a Canvas<'b>,
    caption: (&str, u32),
    unit: &str,
    x_max: f64,
    y: Y,
) -> Result<ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, Y::CoordDescType>>>
where
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption.0, ("sans-serif", caption.1))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, y)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("episode")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_desc(unit)
        .x_labels(6)
        .y_labels(6)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// The y range of `series` with 5 % padding ((0, 1) when empty).
pub(crate) fn range(series: &[&[f64]]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in series {
        for &v in *s {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// The paper's five-panel training figure (Figs. 7, 8, 10, 13): raw values
/// faint, moving average on top; several runs overlay in different colours.
fn draw(runs: &[(&str, &TrainingSeries)], title: &str, out: &Path) -> Result<()> {
    render_png(out, (W, H), |root| draw_on(root, runs, title))
}

fn draw_on(root: &Canvas<'_>, runs: &[(&str, &TrainingSeries)], title: &str) -> Result<()> {
    let (top, body) = root.split_vertically(50);
    top.draw(&Text::new(title.to_string(), (20, 12), ("sans-serif", 26).into_font())).map_err(err)?;
    let (row1, row2) = body.split_vertically((H - 50) / 2);
    let mut areas = row1.split_evenly((1, 3));
    areas.extend(row2.split_evenly((1, 2)));
    let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44)];
    for (panel, area) in PANELS.iter().zip(areas.iter()) {
        let all: Vec<&[f64]> = runs.iter().map(|(_, s)| (panel.pick)(s)).collect();
        let (lo, hi) = range(&all);
        let x_max = runs.iter().map(|(_, s)| s.episode.last().copied().unwrap_or(1.0)).fold(1.0, f64::max);
        let mut chart = episode_panel(area, (panel.label, 20), panel.y_desc, x_max, lo..hi)?;
        for (k, (_, s)) in runs.iter().enumerate() {
            // Raw values: every `stride`-th episode, faint, so that tens of
            // thousands of episodes do not paint the panel solid.
            let c = colours[k % colours.len()];
            let ys = (panel.pick)(s);
            let stride = ys.len().div_ceil(RAW_POINTS).max(1);
            let raw = s.episode.iter().copied().zip(ys.iter().copied()).step_by(stride);
            chart.draw_series(LineSeries::new(raw, c.mix(0.15))).map_err(err)?;
        }
        for (k, (name, s)) in runs.iter().enumerate() {
            let c = darker(colours[k % colours.len()]);
            let ys = (panel.pick)(s);
            let avg = moving_average(ys, window(ys.len()));
            let line = chart.draw_series(LineSeries::new(s.episode.iter().copied().zip(avg), c.stroke_width(3))).map_err(err)?;
            if runs.len() > 1 {
                line.label(*name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
        }
        if runs.len() > 1 {
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 14))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(err)?;
        }
    }
    Ok(())
}

/// One run's training figure.
pub fn plot_training(s: &TrainingSeries, title: &str, out: &Path) -> Result<()> {
    draw(&[("", s)], title, out)
}

/// Several runs on the same axes (Sim I: flat vs priority reward).
pub fn plot_comparison(runs: &[(&str, &TrainingSeries)], title: &str, out: &Path) -> Result<()> {
    draw(runs, title, out)
}
