//! The drawing of `encircle replay`: recorded evaluation episodes as an
//! animated GIF (and one frame of it for the Python binding's `render`).
//!
//! The episodes are recorded by `experiment::record_eval_episode` on the
//! loop `encircle eval` scores (`crate::replay` runs them); this module
//! only draws them. Each frame shows the
//! arena and obstacles, the target with its velocity arrow, the robots with
//! fading trails, the rho* ring, this step's contacts within safe radii in
//! red, and a header line with the errors, the contacts so far and whether
//! the target is enclosed. The static parts are drawn once; the palette is
//! fixed and the font embedded, so the bytes are the same on every CPU.

use super::gif_writer::{GifWriter, Palette};
use super::scene::{circle_points, SceneGeometry, OBSTACLE_COLOUR, P, RING_COLOUR, ROBOT_COLOURS, TARGET_COLOUR};
use super::{err, register_font};
use crate::experiment::{Driver, RecordedEpisode, StepRecord};
use crate::math::{quarter_turn, Pos2, Vec2};
use crate::spec::Spec;
use super::error::{PlotError, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// An argument that names something the run does not have (the CLI exits
/// with code 2, as for an invalid spec).
#[derive(Debug)]
pub struct BadArgument(pub String);

impl std::fmt::Display for BadArgument {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadArgument {}

pub(crate) fn bad(msg: String) -> PlotError {
    BadArgument(msg).into()
}

/// The frame delay in hundredths of a second: `100 / fps` rounded, or real
/// time (`stride` steps of `dt`) by default. GIF delays are whole hundredths
/// and viewers slow anything below 2 down to 10, so 2 is the shortest
/// accepted: an fps above 50 or below 100/65535 is refused, not rounded
/// into range.
pub fn frame_delay(dt: f64, stride: usize, fps: Option<f64>) -> Result<u16> {
    if stride == 0 {
        return Err(bad("--stride 0: a frame must advance at least 1 step".into()));
    }
    let out_of_range = |asked: String| bad(format!("{asked}: GIF frames last 2 to 65535 hundredths of a second, so fps must be within 0.00153 (100/65535) to 50"));
    let cs = match fps {
        Some(f) if !(f.is_finite() && f > 0.0) => return Err(bad(format!("--fps {f}: must be a positive number"))),
        // The fps itself is checked, so that none is rounded into range.
        Some(f) if !(100.0 / 65535.0..=50.0).contains(&f) => return Err(out_of_range(format!("--fps {f}"))),
        Some(f) => (100.0 / f).round(),
        None => (100.0 * dt * stride as f64).round().max(2.0),
    };
    if cs > 65535.0 {
        return Err(out_of_range(format!("--stride {stride} (x world.dt {dt} s)")));
    }
    Ok(cs as u16)
}

/// Panel size: a 540 x 540 px arena under a two-line header, over a legend.
const PANEL_W: u32 = 600;
const TOP: u32 = 52;
const CHART_H: u32 = 588;
const LEGEND_H: u32 = 20;
const PANEL_H: u32 = TOP + CHART_H + LEGEND_H;
/// Trails fade toward white in this many steps.
const FADES: u32 = 4;
/// Trail length and velocity-arrow scale, s.
const TRAIL_SECONDS: f64 = 2.0;
const ARROW_SECONDS: f64 = 1.0;
/// The last frame stays this long (hundredths of a second) before the loop restarts.
const FINAL_HOLD_CS: u16 = 100;
const CONTACT_COLOUR: RGBColor = RGBColor(255, 0, 0);

/// What every frame shares: geometry, names and trail length.
struct Style {
    g: SceneGeometry,
    name: String,
    label: String,
    trail_steps: usize,
}

impl Style {
    fn new(spec: &Spec, label: &str) -> Self {
        let trail_steps = ((TRAIL_SECONDS / spec.world.dt).round() as usize).max(1);
        Style { g: SceneGeometry { half: spec.world.arena_size / 2.0, rho_star: spec.formation.rho_star }, name: spec.name.clone(), label: label.to_string(), trail_steps }
    }
}

/// `c` moved `k / FADES` of the way to white, in integers.
fn fade(c: RGBColor, k: u32) -> RGBColor {
    let f = |v: u8| (v as u32 + (255 - v as u32) * k / FADES) as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// The fixed palette: a grey ramp (text and axes are anti-aliased greys),
/// the scene greys, each body colour at every fade level, and contact red.
fn palette() -> Palette {
    let mut c: Vec<[u8; 3]> = (0..16u32).map(|k| [(k * 17) as u8; 3]).collect();
    for g in [OBSTACLE_COLOUR, RING_COLOUR] {
        c.push([g.0, g.1, g.2]);
    }
    for base in ROBOT_COLOURS.iter().chain([&TARGET_COLOUR]) {
        c.extend((0..FADES).map(|k| fade(*base, k)).map(|f| [f.0, f.1, f.2]));
    }
    c.push([CONTACT_COLOUR.0, CONTACT_COLOUR.1, CONTACT_COLOUR.2]);
    Palette::new(c)
}

/// Step indices drawn: every `stride`-th from 0, and always the last.
fn frame_steps(len: usize, stride: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (0..len).step_by(stride).collect();
    if len > 0 && v.last() != Some(&(len - 1)) {
        v.push(len - 1);
    }
    v
}

/// Draws `episodes` side by side (learned first) as the GIF `out`: every
/// `stride`-th step, `delay_cs` hundredths of a second a frame. Returns the
/// frame count, the image size and the file size.
pub fn write_replay_gif(episodes: &[RecordedEpisode], spec: &Spec, label: &str, stride: usize, delay_cs: u16, out: &Path) -> Result<(usize, (u32, u32), u64)> {
    render_gif(episodes, &Style::new(spec, label), stride, delay_cs, out)
}

/// Renders every frame into one RGB buffer (static parts copied from a
/// background drawn once) and appends it to the GIF. Returns the frame
/// count, the image size and the file size.
fn render_gif(eps: &[RecordedEpisode], style: &Style, stride: usize, delay: u16, out: &Path) -> Result<(usize, (u32, u32), u64)> {
    register_font();
    let size = (PANEL_W * eps.len() as u32, PANEL_H);
    let mut background = vec![255u8; 3 * (size.0 * size.1) as usize];
    draw_on(&mut background, size, |panels| eps.iter().zip(panels).try_for_each(|(e, p)| draw_static(p, e, style)))?;
    let longest = eps.iter().map(|e| e.steps.len()).max().unwrap_or(0);
    let steps = frame_steps(longest, stride);
    let mut gif = GifWriter::create(out, size, palette())?;
    let mut buf = background.clone();
    for (k, &s) in steps.iter().enumerate() {
        buf.copy_from_slice(&background);
        let since = if k == 0 { 0 } else { steps[k - 1] + 1 };
        draw_on(&mut buf, size, |panels| eps.iter().zip(panels).try_for_each(|(e, p)| draw_step(p, e, style, since, s)))?;
        let hold = if k + 1 == steps.len() { delay.saturating_add(FINAL_HOLD_CS) } else { delay };
        gif.frame(&buf, hold)?;
    }
    Ok((steps.len(), size, gif.finish()?))
}

/// The frame `encircle replay` draws for step `s` of `e` (one panel, the
/// step's own contacts) under `title`, as RGB bytes row by row, with its
/// size (width, height). The Python binding's `render()` returns it.
pub fn render_frame(spec: &Spec, label: &str, title: &str, e: &RecordedEpisode, s: usize) -> Result<(Vec<u8>, (u32, u32))> {
    register_font();
    let style = Style::new(spec, label);
    let size = (PANEL_W, PANEL_H);
    let mut buf = vec![255u8; 3 * (size.0 * size.1) as usize];
    draw_on(&mut buf, size, |panels| panels.into_iter().try_for_each(|p| draw_static_titled(p.clone(), e, &style, title.to_string()).and_then(|()| draw_step(p, e, &style, s, s))))?;
    Ok((buf, size))
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws on `buf` with one drawing area per panel, side by side.
fn draw_on(buf: &mut [u8], size: (u32, u32), draw: impl FnOnce(Vec<Area<'_>>) -> Result<()>) -> Result<()> {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    let panels = root.split_evenly((1, (size.0 / PANEL_W) as usize));
    draw(panels)?;
    root.present().map_err(err)
}

/// The panel's header strip, arena chart and legend strip.
fn split_panel<'a>(p: &Area<'a>) -> (Area<'a>, Area<'a>, Area<'a>) {
    let (top, rest) = p.split_vertically(TOP);
    let (chart, legend) = rest.split_vertically(CHART_H);
    (top, chart, legend)
}

/// The arena's coordinates on `area` (the mesh itself is in the background).
fn chart<'a, 'b>(area: &Area<'b>, g: SceneGeometry) -> Result<Chart<'a, 'b>>
where
    'b: 'a,
{
    ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(44)
        .build_cartesian_2d(-g.half..g.half, -g.half..g.half)
        .map_err(err)
}

fn driver_title(d: Driver) -> &'static str {
    match d {
        Driver::Learned => "learned policies",
        Driver::Baseline => "classical baseline",
        Driver::DoNothing => "do nothing",
    }
}

/// What does not move: title, axes, arena border, obstacles, legend.
fn draw_static(p: Area<'_>, e: &RecordedEpisode, style: &Style) -> Result<()> {
    let title = format!("{}, {} motion, evaluation episode {}: {}", style.name, style.label, e.episode, driver_title(e.driver));
    draw_static_titled(p, e, style, title)
}

fn draw_static_titled(p: Area<'_>, e: &RecordedEpisode, style: &Style, title: String) -> Result<()> {
    let (top, area, legend) = split_panel(&p);
    top.draw(&Text::new(title, (10, 6), ("sans-serif", 16).into_font())).map_err(err)?;
    let text = "red: target, arrow = velocity x 1 s; ring: ρ*; trails: last 2 s; red circle: contact";
    legend.draw(&Text::new(text, (10, 2), ("sans-serif", 12).into_font())).map_err(err)?;
    let mut c = chart(&area, style.g)?;
    c.configure_mesh()
        .x_labels(5)
        .y_labels(5)
        .label_style(("sans-serif", 12))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    let h = style.g.half;
    c.draw_series(std::iter::once(Rectangle::new([(-h, -h), (h, h)], BLACK.stroke_width(1)))).map_err(err)?;
    for &(o, r) in &e.obstacles {
        disc(&mut c, o, r, OBSTACLE_COLOUR)?;
    }
    Ok(())
}

fn pt(p: Pos2) -> P {
    (p.x, p.y)
}

fn disc(c: &mut Chart<'_, '_>, at: Pos2, r: f64, colour: RGBColor) -> Result<()> {
    c.draw_series(std::iter::once(Polygon::new(circle_points(pt(at), r), colour.filled()))).map_err(err)?;
    Ok(())
}

/// The header line of step `r`.
fn header(r: &StepRecord) -> String {
    format!(
        "t = {:.1} s   mean |eρ| {:.3} m   |eφ| {:.3} rad   |eω| {:.2} rad/s   contacts {}   enclosed {}",
        r.time,
        r.mean_abs_e_rho,
        r.mean_abs_e_phi,
        r.mean_abs_e_omega,
        r.contacts_so_far,
        if r.enclosed { "yes" } else { "no" }
    )
}

/// Step `s` of `e` (held at its last step if `e` ended earlier). Robots in
/// contact at any step since the previous frame (`since..=s`) are ringed
/// in red; this step's contacts are joined to what they touch.
fn draw_step(p: Area<'_>, e: &RecordedEpisode, style: &Style, since: usize, s: usize) -> Result<()> {
    let s = s.min(e.steps.len() - 1);
    let r = &e.steps[s];
    let (top, area, _) = split_panel(&p);
    top.draw(&Text::new(header(r), (10, 29), ("sans-serif", 13).into_font())).map_err(err)?;
    let mut c = chart(&area, style.g)?;
    c.draw_series(LineSeries::new(circle_points(pt(r.target), style.g.rho_star), RING_COLOUR.stroke_width(1))).map_err(err)?;
    let from = s.saturating_sub(style.trail_steps);
    let window = &e.steps[from..=s];
    trail(&mut c, window.iter().map(|w| pt(w.target)), style.trail_steps, TARGET_COLOUR)?;
    for i in 0..r.robots.len() {
        trail(&mut c, window.iter().map(|w| pt(w.robots[i])), style.trail_steps, robot_colour(i))?;
    }
    for (i, &at) in r.robots.iter().enumerate() {
        disc(&mut c, at, e.robot_radius, robot_colour(i))?;
        let label = Text::new(format!("{}", i + 1), (at.x + 0.06, at.y + 0.04), ("sans-serif", 13).into_font().color(&robot_colour(i)));
        c.draw_series(std::iter::once(label)).map_err(err)?;
    }
    disc(&mut c, r.target, e.target_radius, TARGET_COLOUR)?;
    arrow(&mut c, r.target, r.target_vel * ARROW_SECONDS)?;
    contacts(&mut c, e, since.min(s), s)
}

fn robot_colour(i: usize) -> RGBColor {
    ROBOT_COLOURS[i % ROBOT_COLOURS.len()]
}

/// A trail over `pts` (oldest first), each segment faded by its age:
/// consecutive segments of one fade level are drawn as one polyline.
fn trail(c: &mut Chart<'_, '_>, pts: impl Iterator<Item = P>, trail_steps: usize, colour: RGBColor) -> Result<()> {
    let pts: Vec<P> = pts.collect();
    let segments = pts.len().saturating_sub(1);
    let level = |j: usize| (((segments - 1 - j) * FADES as usize) / trail_steps).min(FADES as usize - 1) as u32;
    let mut j = 0;
    while j < segments {
        let k = level(j);
        let end = (j..segments).find(|&m| level(m) != k).unwrap_or(segments);
        c.draw_series(LineSeries::new(pts[j..=end].iter().copied(), fade(colour, k).stroke_width(2))).map_err(err)?;
        j = end;
    }
    Ok(())
}

/// The target's velocity as an arrow of length |v| x 1 s from its centre.
fn arrow(c: &mut Chart<'_, '_>, from: Pos2, d: Vec2) -> Result<()> {
    let len = d.norm();
    if len < 0.005 {
        return Ok(());
    }
    let tip = from + d;
    let u = d / len;
    let head = (0.5 * len).min(0.04);
    let back = tip - u * head;
    let wing = quarter_turn(u) * (0.5 * head);
    c.draw_series(std::iter::once(PathElement::new(vec![pt(from), pt(back)], TARGET_COLOUR.stroke_width(2)))).map_err(err)?;
    c.draw_series(std::iter::once(Polygon::new(vec![pt(tip), pt(back + wing), pt(back - wing)], TARGET_COLOUR.filled()))).map_err(err)?;
    Ok(())
}

/// Red safe-radius rings around the robots in contact at any step of
/// `since..=s`, and red lines from each robot to what it touches at `s`.
fn contacts(c: &mut Chart<'_, '_>, e: &RecordedEpisode, since: usize, s: usize) -> Result<()> {
    let now = &e.steps[s];
    let mut flagged = vec![false; now.robots.len()];
    for st in &e.steps[since..=s] {
        for k in &st.contacts {
            flagged[k.robot] = true;
        }
    }
    for k in &now.contacts {
        let line = PathElement::new(vec![pt(now.robots[k.robot]), pt(k.other)], CONTACT_COLOUR.stroke_width(2));
        c.draw_series(std::iter::once(line)).map_err(err)?;
    }
    for (i, _) in flagged.iter().enumerate().filter(|(_, f)| **f) {
        let ring = circle_points(pt(now.robots[i]), e.robot_safe_radius);
        c.draw_series(LineSeries::new(ring, CONTACT_COLOUR.stroke_width(2))).map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_take_every_stride_and_the_last_step() {
        assert_eq!(frame_steps(7, 3), vec![0, 3, 6]);
        assert_eq!(frame_steps(8, 3), vec![0, 3, 6, 7]);
        assert_eq!(frame_steps(3, 1), vec![0, 1, 2]);
    }

    #[test]
    fn default_delay_is_real_time_and_fps_is_checked() {
        assert_eq!(frame_delay(0.1, 1, None).unwrap(), 10);
        assert_eq!(frame_delay(0.1, 3, None).unwrap(), 30);
        assert_eq!(frame_delay(0.1, 1, Some(25.0)).unwrap(), 4);
        assert_eq!(frame_delay(0.1, 1, Some(50.0)).unwrap(), 2);
        assert_eq!(frame_delay(0.1, 1, Some(100.0 / 65535.0)).unwrap(), 65535);
        for bad in [Some(0.0), Some(-1.0), Some(f64::NAN), Some(100.0), Some(50.5), Some(66.0), Some(0.0015), Some(0.001525)] {
            assert!(matches!(frame_delay(0.1, 1, bad).unwrap_err(), PlotError::BadArgument(_)), "{bad:?}");
        }
        assert!(matches!(frame_delay(0.1, 0, None).unwrap_err(), PlotError::BadArgument(_)));
        assert!(frame_delay(0.1, 10_000, None).unwrap_err().to_string().contains("--stride 10000"));
        // The defaults are real time: one frame lasts one step of world.dt.
        let d = crate::replay::ReplayOptions::default();
        for (dt, cs) in [(0.1, 10), (0.05, 5), (0.25, 25)] {
            assert_eq!(frame_delay(dt, d.stride, d.fps).unwrap(), cs, "world.dt {dt} s");
        }
    }

    #[test]
    fn fades_reach_toward_white_in_integers() {
        assert_eq!(fade(RGBColor(0, 100, 255), 0), RGBColor(0, 100, 255));
        assert_eq!(fade(RGBColor(0, 100, 255), 2), RGBColor(127, 177, 255));
        assert!(palette().transparent() as usize <= 255);
    }
}
