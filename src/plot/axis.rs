//! The y axes of the report's panels: linear or logarithmic with one
//! coordinate type (so that one drawing routine serves both), the range
//! rules for quantities whose natural origin is 0, and the broken-axis mark.
//!
//! **Truncated axes.** A quantity whose natural origin is 0 (a distance, an
//! error, a count) gets a linear axis that starts at 0 when its values reach
//! down to half their maximum or lower: then 0 costs at most half of the
//! panel's height. Otherwise its values are drawn on the range they span,
//! which does not hold 0, and the axis carries the standard break mark (two
//! short diagonal strokes across the axis near its foot, [`draw_break_mark`])
//! so that nobody reads the foot of the axis as 0. A logarithmic axis never
//! holds 0; it says "log scale" in its description instead.

use super::{err, Canvas};
use crate::math;
use super::error::Result;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::ops::Range;

/// A y axis of a panel, in its own units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum YAxis {
    Linear { lo: f64, hi: f64 },
    /// `lo` > 0.
    Log { lo: f64, hi: f64 },
}

impl YAxis {
    pub fn is_log(&self) -> bool {
        matches!(self, YAxis::Log { .. })
    }

    /// Whether `v` lies on the axis.
    pub fn holds(&self, v: f64) -> bool {
        let (lo, hi) = self.bounds();
        (lo..=hi).contains(&v)
    }

    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            YAxis::Linear { lo, hi } | YAxis::Log { lo, hi } => (lo, hi),
        }
    }
}

/// The ticks of a logarithmic axis from `lo` to `hi` (> 0): the densest of
/// the mantissa sets {1, 2, 5}, {1, 3}, {1} whose ticks number at most
/// `max` (every decade at least; all of 1-9 when the range spans less than
/// two ticks of {1, 2, 5}).
pub fn log_ticks(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    let ticks = |mantissas: &[f64]| -> Vec<f64> {
        let (first, last) = (math::log10(lo).floor() as i32, math::log10(hi).ceil() as i32);
        let mut v = Vec::new();
        for e in first..=last {
            for m in mantissas {
                // Written as m x 10^e, not m * 10f64.powi(e), so that 0.1
                // comes out as 0.1 and its label is "0.1".
                let t: f64 = format!("{m}e{e}").parse().expect("a number");
                if (lo..=hi).contains(&t) {
                    v.push(t);
                }
            }
        }
        v
    };
    let fine = ticks(&[1.0, 2.0, 5.0]);
    if fine.len() < 2 {
        return ticks(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    }
    for set in [fine, ticks(&[1.0, 3.0]), ticks(&[1.0])] {
        if set.len() <= max.max(2) {
            return set;
        }
    }
    ticks(&[1.0])
}

impl Ranged for YAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        match *self {
            YAxis::Linear { lo, hi } => RangedCoordf64::from(lo..hi).map(v, limit),
            YAxis::Log { lo, hi } => RangedCoordf64::from(math::ln(lo)..math::ln(hi)).map(&math::ln(v.max(f64::MIN_POSITIVE)), limit),
        }
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        match *self {
            YAxis::Linear { lo, hi } => RangedCoordf64::from(lo..hi).key_points(hint),
            YAxis::Log { lo, hi } => log_ticks(lo, hi, hint.max_num_points()),
        }
    }

    fn range(&self) -> Range<f64> {
        let (lo, hi) = self.bounds();
        lo..hi
    }
}

impl ValueFormatter<f64> for YAxis {
    fn format(v: &f64) -> String {
        <RangedCoordf64 as ValueFormatter<f64>>::format(v)
    }

    fn format_ext(&self, v: &f64) -> String {
        match self {
            YAxis::Linear { .. } => Self::format(v),
            // No trailing ".0" on 1, 10, 100, and no rounding of 0.0002.
            YAxis::Log { .. } => {
                let s = format!("{v}");
                if s.len() > 8 { format!("{v:e}") } else { s }
            }
        }
    }
}

/// The linear range of a quantity whose natural origin is 0 spanning
/// `lo..=hi` (see the module doc): from 0 when `lo` <= `hi` / 2 (or the
/// values reach 0 or below), else the values' own range, padded by 5 %;
/// and whether the axis needs the break mark.
pub fn zero_origin_range(lo: f64, hi: f64) -> (YAxis, bool) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (YAxis::Linear { lo: 0.0, hi: 1.0 }, false);
    }
    if lo <= 0.0 || lo <= hi / 2.0 {
        let lo = lo.min(0.0);
        let pad = ((hi - lo) * 0.05).max(1e-6);
        return (YAxis::Linear { lo: if lo < 0.0 { lo - pad } else { 0.0 }, hi: hi + pad }, false);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (YAxis::Linear { lo: lo - pad, hi: hi + pad }, true)
}

/// Values at or below `hi` x this are drawn at that floor on a log axis
/// (an error of exactly 0 has no place on it).
pub const LOG_FLOOR: f64 = 1e-4;

/// A logarithmic axis for positive values spanning `lo..=hi` (`lo` the
/// smallest value, which may be 0): the floor below which values are drawn
/// at the floor (`hi` x [`LOG_FLOOR`]), and the axis from the floor or the
/// smallest value, whichever is larger, to `hi`, padded by 5 % of its
/// decades at either end.
pub fn log_range(lo: f64, hi: f64) -> (YAxis, f64) {
    let hi = if hi > 0.0 && hi.is_finite() { hi } else { 1.0 };
    let floor = hi * LOG_FLOOR;
    let lo = if lo.is_finite() { lo.max(floor) } else { floor };
    let pad = (math::ln(hi / lo) * 0.05).max(0.05);
    (YAxis::Log { lo: lo * math::exp(-pad), hi: hi * math::exp(pad) }, floor)
}

/// Draws the break mark on the y axis of the plotting area `plot` (its
/// backend pixel range) onto `area`, which holds it and its label area:
/// the axis is interrupted near its foot, and two short parallel diagonal
/// strokes cross it there.
pub fn draw_break_mark(area: &Canvas<'_>, plot: &(Range<i32>, Range<i32>)) -> Result<()> {
    let (base_x, base_y) = area.get_base_pixel();
    let x = plot.0.start - base_x;
    let foot = plot.1.end - base_y;
    let (upper, lower) = (foot - 22, foot - 14);
    area.draw(&Rectangle::new([(x - 4, upper), (x + 4, lower)], WHITE.filled())).map_err(err)?;
    for y in [upper, lower] {
        area.draw(&PathElement::new(vec![(x - 8, y + 4), (x + 8, y - 4)], BLACK.stroke_width(2))).map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_are_round_and_fit_the_hint() {
        assert_eq!(log_ticks(0.003, 0.9, 6), vec![0.003, 0.01, 0.03, 0.1, 0.3]);
        assert_eq!(log_ticks(0.003, 0.9, 10), vec![0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5]);
        assert_eq!(log_ticks(1e-5, 10.0, 3), vec![1e-5, 1e-4, 1e-3, 0.01, 0.1, 1.0, 10.0], "every decade at least");
        assert_eq!(log_ticks(0.12, 0.45, 6), vec![0.2, 0.3, 0.4], "1-9 where 1-2-5 gives one tick");
    }

    #[test]
    fn a_zero_origin_quantity_starts_at_zero_or_gets_the_break_mark() {
        assert_eq!(zero_origin_range(0.2, 0.8), (YAxis::Linear { lo: 0.0, hi: 0.8 + 0.04 }, false));
        let (axis, broken) = zero_origin_range(0.45, 0.53);
        assert!(broken && !axis.holds(0.0), "{axis:?}");
        assert!(axis.holds(0.45) && axis.holds(0.53));
        assert!(!zero_origin_range(-0.1, 0.5).1, "a range through 0 needs no mark");
    }

    #[test]
    fn a_log_axis_clamps_zero_to_its_floor() {
        let (axis, floor) = log_range(0.0, 0.8);
        assert_eq!(floor, 0.8 * LOG_FLOOR);
        assert!(axis.is_log() && axis.holds(floor) && axis.holds(0.8) && !axis.holds(0.0));
        let (axis, _) = log_range(0.004, 0.8);
        let (lo, hi) = axis.bounds();
        let pad = math::ln(0.8f64 / 0.004) * 0.05;
        assert!((lo - 0.004 * math::exp(-pad)).abs() < 1e-12 && (hi - 0.8 * math::exp(pad)).abs() < 1e-12, "5 % of the decades either side: {axis:?}");
    }
}
