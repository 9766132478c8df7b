//! Stratified bootstrap percentile intervals (rliable's `StratifiedBootstrap`
//! and `StratifiedIndependentBootstrap`, Agarwal et al. 2021, Sec. 4 and
//! App. A).
//!
//! The data are *strata* (one per configuration or task), each a list of
//! per-seed scores. One resample draws, within every stratum independently,
//! as many seeds as it holds, uniformly with replacement; seeds never move
//! between strata, so a stratum of one value always contributes that value.
//! The statistic of each resample is collected over `R` resamples and the
//! interval is the pair of percentiles `(100 - c) / 2` and `100 - (100 - c) / 2`
//! of those `R` values, by [`super::percentile`] (numpy's default linear
//! interpolation; for `c = 95` exactly `numpy.percentile(stats, [2.5, 97.5])`).
//!
//! Draw order (this fixes the bytes): for resample `r = 0..R`, for each
//! stratum in the order given, for each of its `n` positions, one index
//! `crate::rng::below(rng, n)` (one `u64` each, also when `n = 1`). For
//! [`poi_bootstrap`], within each stratum the `x` side is drawn before the
//! `y` side; [`paired_poi_bootstrap`] draws one index per position and
//! takes both sides' values at it. Pass a fresh [`crate::rng::bootstrap_stream`] per interval, so
//! intervals do not depend on each other or on their order.

use super::{
    Estimate, Interval, StatsError, check_stratum, iqm_sorted, paired_poi_unchecked,
    poi_unchecked, quantile_sorted, sum,
};
use crate::rng::{self, Stream};
use serde::{Deserialize, Serialize};

/// The statistic of a pooled resample (all strata's resampled seeds together).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Statistic {
    /// [`super::mean`] of the pooled values (strata weighted by their size;
    /// with equal sizes, the mean of the stratum means).
    Mean,
    /// [`super::iqm`] of the pooled values, as rliable's `aggregate_iqm` over
    /// the flattened runs x tasks matrix.
    Iqm,
}

impl Statistic {
    /// The statistic of `values` (checked); sorts `values` for [`Statistic::Iqm`].
    fn of(self, values: &mut [f64]) -> f64 {
        match self {
            Statistic::Mean => sum(values) / values.len() as f64,
            Statistic::Iqm => {
                values.sort_unstable_by(f64::total_cmp);
                iqm_sorted(values)
            }
        }
    }
}

/// How many resamples and which confidence level.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BootstrapConfig {
    /// Number of bootstrap resamples `R` (at least 1).
    pub resamples: usize,
    /// Confidence level `c` in percent, in `(0, 100)`; 95 gives the 2.5th and
    /// 97.5th percentiles.
    pub confidence_pct: f64,
}

impl Default for BootstrapConfig {
    /// 10 000 resamples, 95 %.
    fn default() -> Self {
        BootstrapConfig { resamples: 10_000, confidence_pct: 95.0 }
    }
}

impl BootstrapConfig {
    fn check(&self) -> Result<(), StatsError> {
        if self.resamples == 0 {
            return Err(StatsError::NoResamples);
        }
        let c = self.confidence_pct;
        if c > 0.0 && c < 100.0 { Ok(()) } else { Err(StatsError::Confidence(c)) }
    }

    /// The percentile interval of the bootstrap statistics `stats` (sorted here).
    fn interval(&self, stats: &mut [f64]) -> Interval {
        stats.sort_unstable_by(f64::total_cmp);
        let tail = (100.0 - self.confidence_pct) / 2.0;
        Interval {
            lo: quantile_sorted(stats, tail / 100.0),
            hi: quantile_sorted(stats, (100.0 - tail) / 100.0),
        }
    }
}

/// Checks every stratum (non-empty, finite) and that there is at least one.
fn check_strata<S: AsRef<[f64]>>(strata: &[S]) -> Result<(), StatsError> {
    if strata.is_empty() {
        return Err(StatsError::Empty);
    }
    strata.iter().enumerate().try_for_each(|(i, s)| check_stratum(s.as_ref(), i))
}

/// Appends a with-replacement resample of `stratum` (same size) to `out`.
pub(super) fn resample_into(stratum: &[f64], rng: &mut Stream, out: &mut Vec<f64>) {
    let n = stratum.len();
    for _ in 0..n {
        out.push(stratum[rng::below(rng, n)]);
    }
}

/// Stratified-bootstrap estimate of `statistic` over the pooled strata.
///
/// `point` is the statistic of all strata pooled as given; `ci` the
/// percentile interval of `cfg.resamples` stratified resamples drawn from
/// `rng` (see the module documentation for the draw order).
pub fn stratified_bootstrap<S: AsRef<[f64]>>(
    strata: &[S],
    statistic: Statistic,
    cfg: &BootstrapConfig,
    rng: &mut Stream,
) -> Result<Estimate, StatsError> {
    check_strata(strata)?;
    cfg.check()?;
    let mut pooled: Vec<f64> = strata.iter().flat_map(|s| s.as_ref().iter().copied()).collect();
    let point = statistic.of(&mut pooled);
    let mut stats = Vec::with_capacity(cfg.resamples);
    for _ in 0..cfg.resamples {
        pooled.clear();
        for s in strata {
            resample_into(s.as_ref(), rng, &mut pooled);
        }
        stats.push(statistic.of(&mut pooled));
    }
    Ok(Estimate { point, ci: cfg.interval(&mut stats) })
}

/// Checks both sides of a stratified comparison.
fn check_pairs<S: AsRef<[f64]>>(x: &[S], y: &[S]) -> Result<(), StatsError> {
    if x.len() != y.len() {
        return Err(StatsError::StrataMismatch { x: x.len(), y: y.len() });
    }
    check_strata(x)?;
    check_strata(y)
}

/// Probability of improvement over strata: the mean, over strata `i` in
/// order, of [`super::probability_of_improvement`]`(x[i], y[i])` (rliable
/// averages the per-task statistic over tasks the same way).
pub fn stratified_poi<S: AsRef<[f64]>>(x: &[S], y: &[S]) -> Result<f64, StatsError> {
    check_pairs(x, y)?;
    Ok(poi_of(x.iter().zip(y).map(|(a, b)| poi_unchecked(a.as_ref(), b.as_ref()))))
}

/// Mean of the per-stratum values, summed in stratum order.
fn poi_of(per_stratum: impl Iterator<Item = f64>) -> f64 {
    let (s, k) = per_stratum.fold((0.0, 0usize), |(s, k), p| (s + p, k + 1));
    s / k as f64
}

/// Stratified-bootstrap estimate of [`stratified_poi`].
///
/// Within each stratum, `x[i]` and `y[i]` are resampled independently (the
/// two sets come from different runs), as rliable's
/// `StratifiedIndependentBootstrap`; `x` is drawn before `y`.
pub fn poi_bootstrap<S: AsRef<[f64]>>(
    x: &[S],
    y: &[S],
    cfg: &BootstrapConfig,
    rng: &mut Stream,
) -> Result<Estimate, StatsError> {
    let point = stratified_poi(x, y)?;
    cfg.check()?;
    let (mut bx, mut by) = (Vec::new(), Vec::new());
    let mut stats = Vec::with_capacity(cfg.resamples);
    for _ in 0..cfg.resamples {
        let per_stratum = x.iter().zip(y).map(|(a, b)| {
            bx.clear();
            by.clear();
            resample_into(a.as_ref(), rng, &mut bx);
            resample_into(b.as_ref(), rng, &mut by);
            poi_unchecked(&bx, &by)
        });
        stats.push(poi_of(per_stratum));
    }
    Ok(Estimate { point, ci: cfg.interval(&mut stats) })
}

/// Checks a paired comparison: as many strata on each side, each pair of
/// strata of equal length.
fn check_paired<S: AsRef<[f64]>>(x: &[S], y: &[S]) -> Result<(), StatsError> {
    check_pairs(x, y)?;
    for (i, (a, b)) in x.iter().zip(y).enumerate() {
        if a.as_ref().len() != b.as_ref().len() {
            return Err(StatsError::PairMismatch { stratum: i, x: a.as_ref().len(), y: b.as_ref().len() });
        }
    }
    Ok(())
}

/// Stratified-bootstrap estimate of the paired probability of improvement:
/// the mean over strata of [`super::paired_probability_of_improvement`].
///
/// `x[i][j]` and `y[i][j]` are measured on the same seed `j`, so a resample
/// draws seeds, not values: within each stratum one index per position
/// (`crate::rng::below`), taking both sides at it (rliable's
/// `StratifiedBootstrap` over the pairs).
pub fn paired_poi_bootstrap<S: AsRef<[f64]>>(
    x: &[S],
    y: &[S],
    cfg: &BootstrapConfig,
    rng: &mut Stream,
) -> Result<Estimate, StatsError> {
    check_paired(x, y)?;
    cfg.check()?;
    let point = poi_of(x.iter().zip(y).map(|(a, b)| paired_poi_unchecked(a.as_ref(), b.as_ref())));
    let (mut bx, mut by) = (Vec::new(), Vec::new());
    let mut stats = Vec::with_capacity(cfg.resamples);
    for _ in 0..cfg.resamples {
        let per_stratum = x.iter().zip(y).map(|(a, b)| {
            let (a, b) = (a.as_ref(), b.as_ref());
            bx.clear();
            by.clear();
            for _ in 0..a.len() {
                let j = rng::below(rng, a.len());
                bx.push(a[j]);
                by.push(b[j]);
            }
            paired_poi_unchecked(&bx, &by)
        });
        stats.push(poi_of(per_stratum));
    }
    Ok(Estimate { point, ci: cfg.interval(&mut stats) })
}
