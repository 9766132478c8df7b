//! Legends drawn in a strip of their own, outside every plotting area, so
//! that no legend covers data: entries flow left to right and wrap at the
//! strip's width; a figure measures its entries first, to give each panel a
//! strip tall enough for the most entries any of its panels has.

use super::{err, Canvas};
use super::error::Result;
use plotters::prelude::*;
use std::ops::Range;

/// An entry's sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Swatch {
    Line { colour: RGBColor, width: u32, alpha: f64 },
    Dashed { colour: RGBColor, width: u32, alpha: f64 },
    /// A bold line over its shaded band (an IQM or mean with its interval).
    Band { colour: RGBColor },
    Dot { colour: RGBColor, filled: bool },
    /// None: the entry is a note.
    Note,
}

/// One entry of a legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub swatch: Swatch,
    pub label: String,
}

impl Entry {
    pub fn new(swatch: Swatch, label: impl Into<String>) -> Entry {
        Entry { swatch, label: label.into() }
    }
}

const FONT: u32 = 12;
const SWATCH: i32 = 26;
const GAP: i32 = 6;
/// Between two entries of a row.
const SPACING: u32 = 22;
const ROW: u32 = 17;
const PAD: u32 = 6;

fn font() -> TextStyle<'static> {
    ("sans-serif", FONT).into_font().into()
}

/// Each entry's width in pixels (sample, gap, label), in the embedded font.
pub fn widths(entries: &[Entry]) -> Result<Vec<u32>> {
    super::register_font();
    entries.iter().map(|e| Ok((SWATCH + GAP) as u32 + font().font.box_size(&e.label).map_err(err)?.0)).collect()
}

/// Where each entry of `widths` goes in a strip `width` wide: (x, row).
/// An entry wider than the strip gets a row of its own.
pub fn flow(widths: &[u32], width: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::with_capacity(widths.len());
    let (mut x, mut row) = (PAD, 0);
    for &w in widths {
        if x > PAD && x + w + PAD > width {
            x = PAD;
            row += 1;
        }
        out.push((x, row));
        x += w + SPACING;
    }
    out
}

/// The rows `widths` take in a strip `width` wide.
pub fn rows(widths: &[u32], width: u32) -> u32 {
    flow(widths, width).last().map_or(0, |p| p.1 + 1)
}

/// The height of a strip of `rows` rows.
pub fn height(rows: u32) -> u32 {
    rows * ROW + 2 * PAD
}

/// Draws `entries` into `strip`, flowed as [`flow`] places them; returns
/// the backend pixel range they cover (x, y).
pub fn draw(strip: &Canvas<'_>, entries: &[Entry]) -> Result<(Range<i32>, Range<i32>)> {
    let widths = widths(entries)?;
    let places = flow(&widths, strip.dim_in_pixel().0);
    let (x0, y0) = strip.get_base_pixel();
    let mut right = 0;
    for ((e, &(x, row)), w) in entries.iter().zip(&places).zip(&widths) {
        let (x, y) = (x as i32, (PAD + row * ROW) as i32);
        let mid = y + FONT as i32 / 2 + 1;
        draw_swatch(strip, e.swatch, x, mid)?;
        strip.draw(&Text::new(e.label.clone(), (x + SWATCH + GAP, y), font())).map_err(err)?;
        right = right.max(x + *w as i32);
    }
    let bottom = height(places.last().map_or(0, |p| p.1 + 1)) as i32;
    Ok((x0..x0 + right + PAD as i32, y0..y0 + bottom))
}

fn draw_swatch(strip: &Canvas<'_>, swatch: Swatch, x: i32, y: i32) -> Result<()> {
    let line = |style: ShapeStyle| strip.draw(&PathElement::new(vec![(x, y), (x + SWATCH, y)], style)).map_err(err);
    match swatch {
        Swatch::Line { colour, width, alpha } => line(colour.mix(alpha).stroke_width(width)),
        Swatch::Dashed { colour, width, alpha } => {
            for start in (0..SWATCH).step_by(9) {
                let end = (start + 5).min(SWATCH);
                strip.draw(&PathElement::new(vec![(x + start, y), (x + end, y)], colour.mix(alpha).stroke_width(width))).map_err(err)?;
            }
            Ok(())
        }
        Swatch::Band { colour } => {
            strip.draw(&Rectangle::new([(x, y - 6), (x + SWATCH, y + 6)], colour.mix(0.2).filled())).map_err(err)?;
            line(colour.stroke_width(3))
        }
        Swatch::Dot { colour, filled } => {
            let style = if filled { colour.filled() } else { colour.stroke_width(2) };
            strip.draw(&Circle::new((x + SWATCH / 2, y), 5, style)).map_err(err)
        }
        Swatch::Note => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_flow_and_wrap_at_the_strip_width() {
        let places = flow(&[100, 100, 100, 400], 300);
        assert_eq!(places, vec![(PAD, 0), (PAD + 100 + SPACING, 0), (PAD, 1), (PAD, 2)]);
        assert_eq!(rows(&[100, 100, 100, 400], 300), 3);
        assert_eq!(rows(&[], 300), 0);
        assert_eq!(flow(&[500], 300), vec![(PAD, 0)], "too wide for the strip: a row of its own");
    }
}
