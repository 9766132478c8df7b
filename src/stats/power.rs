//! The smallest effect a test can decide at its seed count.
//!
//! A verdict is only as sharp as the seeds behind it: with 5 seeds a
//! bootstrap interval is wide, and an effect smaller than that width comes
//! out inconclusive however real it is. This module finds, by simulation,
//! the smallest effect (in units of the seeds' own standard deviation) that
//! the report's tests decide in at least `power` of simulated studies, so
//! that an inconclusive row can be read as "no effect of at least this size
//! was there to find", not as "no effect".
//!
//! Each simulated study draws its seeds' values from normal distributions
//! ([`crate::rng::normal`]) shifted by the effect and decides them with the
//! report's own procedure ([`super::bootstrap`]). Every effect on the grid
//! meets the same draws and the same resample indices (common random
//! numbers), so the fraction decided grows with the effect and the
//! smallest one is found by bisection over the grid.

use super::bootstrap::{paired_poi_bootstrap, poi_bootstrap, stratified_bootstrap, BootstrapConfig, Statistic};
use super::StatsError;
use crate::rng::{normal, Stream};

/// How a test decides, as far as its power is concerned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Design {
    /// The IQM's interval against a threshold; the effect is the distance
    /// of the seeds' centre from the threshold.
    Threshold { seeds: usize },
    /// The probability of improvement of one group's seeds against
    /// another's (unpaired); the effect is the shift between the groups.
    Groups { seeds: usize, other: usize },
    /// The paired probability of improvement (two controllers or windows
    /// on the same seeds); the effect is the mean paired difference.
    Paired { seeds: usize },
}

impl Design {
    /// How the design reads in the report.
    pub fn describe(self) -> String {
        match self {
            Design::Threshold { seeds } => format!("threshold test, {seeds} seeds"),
            Design::Groups { seeds, other } => format!("two groups, {seeds} against {other} seeds"),
            Design::Paired { seeds } => format!("paired comparison, {seeds} seeds"),
        }
    }
}

/// The simulation's size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PowerConfig {
    /// Simulated studies per effect.
    pub studies: usize,
    /// The share of them that must be decided.
    pub power: f64,
    /// The grid of effects: `step, 2 step, ..., max` (sd units).
    pub step: f64,
    pub max: f64,
    /// The bootstrap of each simulated study.
    pub bootstrap: BootstrapConfig,
}

/// The smallest effect on the grid that `design` decides in at least
/// `cfg.power` of `cfg.studies` simulated studies, or `None` if even
/// `cfg.max` is not enough.
pub fn smallest_decidable_effect(design: Design, cfg: &PowerConfig, rng: &mut Stream) -> Result<Option<f64>, StatsError> {
    let studies: Vec<Study> = (0..cfg.studies).map(|_| Study::draw(design, rng)).collect();
    let steps = (cfg.max / cfg.step).round() as usize;
    let decided_share = |k: usize| -> Result<f64, StatsError> {
        let effect = k as f64 * cfg.step;
        let mut decided = 0usize;
        for s in &studies {
            decided += s.decided(design, effect, &cfg.bootstrap)? as usize;
        }
        Ok(decided as f64 / studies.len() as f64)
    };
    if steps == 0 || decided_share(steps)? < cfg.power {
        return Ok(None);
    }
    // The smallest k in 1..=steps whose share reaches the power.
    let (mut lo, mut hi) = (0usize, steps);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if decided_share(mid)? >= cfg.power {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some(hi as f64 * cfg.step))
}

/// One simulated study: its seeds' unshifted values and the state of the
/// resampling stream it starts from.
struct Study {
    x: Vec<f64>,
    y: Vec<f64>,
    resampling: Stream,
}

impl Study {
    fn draw(design: Design, rng: &mut Stream) -> Study {
        let (n, m) = match design {
            Design::Threshold { seeds } | Design::Paired { seeds } => (seeds, 0),
            Design::Groups { seeds, other } => (seeds, other),
        };
        let x = (0..n).map(|_| normal(rng)).collect();
        let y = (0..m).map(|_| normal(rng)).collect();
        // The study resamples from here on; the caller's stream jumps far
        // past that (2^40 words, more than any bootstrap draws), so the
        // next study's values and resamples never overlap these.
        let resampling = rng.clone();
        rng.set_word_pos(rng.get_word_pos() + (1u128 << 40));
        Study { x, y, resampling }
    }

    /// Whether the report's procedure decides this study with the effect
    /// added to its x side (one direction; the other is its mirror image).
    fn decided(&self, design: Design, effect: f64, cfg: &BootstrapConfig) -> Result<bool, StatsError> {
        let mut rng = self.resampling.clone();
        let x: Vec<f64> = self.x.iter().map(|v| v + effect).collect();
        Ok(match design {
            Design::Threshold { .. } => stratified_bootstrap(&[x], Statistic::Iqm, cfg, &mut rng)?.ci.lo > 0.0,
            Design::Groups { .. } => poi_bootstrap(&[x], &[self.y.clone()], cfg, &mut rng)?.ci.lo > 0.5,
            Design::Paired { .. } => paired_poi_bootstrap(&[x], &[vec![0.0; self.x.len()]], cfg, &mut rng)?.ci.lo > 0.5,
        })
    }
}

/// The standard error of a share `p` of `studies` simulated studies (a
/// binomial proportion), sqrt(p (1 - p) / studies): how far a power figure
/// moves between draws of its studies.
pub fn share_standard_error(p: f64, studies: usize) -> f64 {
    (p * (1.0 - p) / studies as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::bootstrap_stream;

    fn cfg() -> PowerConfig {
        PowerConfig { studies: 100, power: 0.8, step: 0.1, max: 6.0, bootstrap: BootstrapConfig { resamples: 500, confidence_pct: 95.0 } }
    }

    #[test]
    fn more_seeds_decide_smaller_effects() {
        let at = |d| smallest_decidable_effect(d, &cfg(), &mut bootstrap_stream(1, 0)).unwrap().expect("decidable within 6 sd");
        let (t5, t10, t20) = (at(Design::Threshold { seeds: 5 }), at(Design::Threshold { seeds: 10 }), at(Design::Threshold { seeds: 20 }));
        assert!(t5 > t10 && t10 > t20, "threshold: {t5} {t10} {t20}");
        let (g5, g10) = (at(Design::Groups { seeds: 5, other: 5 }), at(Design::Groups { seeds: 10, other: 10 }));
        assert!(g5 > g10, "groups: {g5} {g10}");
        // Two groups each with their own spread need a larger shift than
        // one group against a fixed threshold.
        assert!(g10 > t10, "{g10} vs {t10}");
        let (p5, p10) = (at(Design::Paired { seeds: 5 }), at(Design::Paired { seeds: 10 }));
        assert!(p5 > p10, "paired: {p5} {p10}");
    }

    #[test]
    fn the_simulation_is_reproducible_and_bounded() {
        let d = Design::Threshold { seeds: 5 };
        let a = smallest_decidable_effect(d, &cfg(), &mut bootstrap_stream(3, 7)).unwrap();
        let b = smallest_decidable_effect(d, &cfg(), &mut bootstrap_stream(3, 7)).unwrap();
        assert_eq!(a, b);
        let tiny = PowerConfig { max: 0.2, ..cfg() };
        assert_eq!(smallest_decidable_effect(d, &tiny, &mut bootstrap_stream(3, 7)).unwrap(), None, "5 seeds cannot decide 0.2 sd");
        // One seed: every resample is that seed, P is 1 whenever its
        // difference is positive, so an effect of about 0.85 sd decides
        // 80 % of the studies.
        let one = smallest_decidable_effect(Design::Paired { seeds: 1 }, &cfg(), &mut bootstrap_stream(3, 7)).unwrap();
        assert!(one.is_some());
    }
}
