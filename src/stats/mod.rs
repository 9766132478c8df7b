//! Statistics over seeds for deciding claims, in the style of rliable
//! (Agarwal, Schwarzer, Castro, Courville and Bellemare, "Deep Reinforcement
//! Learning at the Edge of the Statistical Precipice", NeurIPS 2021).
//!
//! * [`mean`] and [`iqm`] (interquartile mean) of per-seed scores;
//! * [`quantile`] / [`percentile`] with numpy's default convention;
//! * [`probability_of_improvement`] P(X > Y) (the Mann-Whitney statistic);
//! * [`bootstrap`]: stratified-bootstrap percentile intervals of these, from
//!   one seeded stream ([`crate::rng::bootstrap_stream`]), byte-reproducible;
//! * [`verdict`]: `Holds` / `Fails` / `Inconclusive` for an interval against
//!   a threshold;
//! * [`exact`]: exact p-values for small samples by complete enumeration
//!   (sign flips, the sign test, two-sample permutations, Mann-Whitney);
//! * [`coverage`]: how often the bootstrap interval contains the truth, by
//!   simulation;
//! * [`describe`]: the median, the population sd, a least-squares slope and
//!   Wilson's interval of a rate, which the report prints beside its intervals.
//!
//! Conventions (each matches the reference implementation named, and is
//! checked against values that implementation computed, in
//! `tests/fixtures/stats/`):
//!
//! | function | convention | reference |
//! |---|---|---|
//! | [`mean`] | sum in input order, divided by `n` | `numpy.mean` |
//! | [`iqm`] | sort, drop `floor(n / 4)` values at each end, mean of the rest; no fractional weights | `scipy.stats.trim_mean(x, 0.25)`, rliable's `aggregate_iqm` |
//! | [`quantile`] | linear interpolation between order statistics at `h = (n - 1) q` (Hyndman & Fan type 7) | `numpy.quantile(x, q)`, default `method="linear"` |
//! | [`percentile`] | `quantile(x, p / 100)` | `numpy.percentile(x, p)` |
//! | [`probability_of_improvement`] | fraction of pairs `(x_i, y_j)` with `x_i > y_j`, ties counting 1/2 | `scipy.stats.mannwhitneyu(x, y).statistic / (n m)`, rliable's `probability_of_improvement` |
//! | [`paired_probability_of_improvement`] | fraction of positions `i` with `x_i > y_i`, ties counting 1/2 (the two sides measured on the same seeds) | `numpy.mean((x > y) + 0.5 (x == y))` |
//! | [`sign_flip_p`] | fraction of the 2^n sign assignments of the differences whose mean is `>=` (`<=`) the observed one, ties counting, compared exactly (integer sums); zeros dropped; at most 20 nonzero differences | `scipy.stats.permutation_test((d,), np.mean, permutation_type="samples", n_resamples=np.inf)` |
//! | [`sign_test_p`] | P(Binomial(wins + losses, 1/2) >= wins), ties dropped; exact integer tail, one division | `scipy.stats.binomtest(wins, wins + losses, 0.5, alternative="greater")` |
//! | [`permutation_p`] | fraction of the `C(n + m, n)` splits of the pooled values whose `mean(x) - mean(y)` is `>=` (`<=`) the observed one, ties counting, compared exactly; at most 24 values; two-sided `min(1, 2 min(p_greater, p_less))` | `scipy.stats.permutation_test((x, y), ..., permutation_type="independent", n_resamples=np.inf)` |
//! | [`mann_whitney_exact_p`] | [`permutation_p`] on the pooled mid-ranks (the exact distribution of U; with ties, exact given the ties) | `scipy.stats.mannwhitneyu(x, y, method="exact")`; with ties `method=PermutationMethod(n_resamples=np.inf)` |
//! | [`median`] | middle of the sorted sample, mean of the two middle values for even `n` | `numpy.median` |
//! | [`population_sd`] | `sqrt(mean((x - mean(x))^2))`, two passes in input order | `numpy.std(x, ddof=0)` |
//! | [`least_squares_slope`] | `sxy / sxx` about the means, sums in input order | `scipy.stats.linregress(x, y).slope` |
//! | [`wilson_interval`] | Wilson's score interval at z = 1.959963984540054, clipped to [0, 1] | `scipy.stats.binomtest(k, n).proportion_ci(0.95, method="wilson")` |
//! | [`bootstrap_coverage`] | share of simulated standard-normal samples whose [`stratified_bootstrap`] interval (one stratum) contains the population value 0 | by simulation (no reference; pinned) |
//!
//! Every function is deterministic: sorting uses `f64::total_cmp`, sums run
//! in a fixed order (the exact tests sum in integers, where order does not
//! matter), no transcendental function is called but through `libm` (the
//! simulations' normal draws, [`crate::rng::normal`]), and the only
//! randomness is the [`crate::rng::Stream`] the caller passes to
//! [`bootstrap`], [`power`] or [`coverage`]. Inputs must be finite; empty
//! inputs are an error ([`StatsError`]), never a panic.

pub mod bootstrap;
pub mod coverage;
pub mod describe;
pub mod exact;
pub mod power;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_describe;
#[cfg(test)]
mod tests_exact;

pub use bootstrap::{
    BootstrapConfig, Statistic, paired_poi_bootstrap, poi_bootstrap, stratified_bootstrap,
    stratified_poi,
};
pub use coverage::bootstrap_coverage;
pub use describe::{least_squares_slope, median, population_sd, wilson_interval};
pub use exact::{Alternative, mann_whitney_exact_p, permutation_p, sign_flip_p, sign_test_p};

use serde::{Deserialize, Serialize};

/// Why a statistic could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// No values (or no strata) at all.
    #[error("no values")]
    Empty,
    /// The stratum at this position (from 0) has no values.
    #[error("stratum {0} has no values")]
    EmptyStratum(usize),
    /// A NaN or infinite value; flat inputs report `stratum: 0`.
    #[error("value {index} of stratum {stratum} is not finite")]
    NonFinite { stratum: usize, index: usize },
    /// A quantile outside `[0, 1]` (a percentile outside `[0, 100]`, divided by 100).
    #[error("quantile {0} is outside [0, 1]")]
    QuantileRange(f64),
    /// A confidence level outside `(0, 100)` percent.
    #[error("confidence {0} % is outside (0, 100)")]
    Confidence(f64),
    /// A bootstrap with zero resamples.
    #[error("the bootstrap needs at least one resample")]
    NoResamples,
    /// The two sides of a comparison have different numbers of strata.
    #[error("x has {x} strata but y has {y}")]
    StrataMismatch { x: usize, y: usize },
    /// A paired comparison whose two sides differ in length (in this stratum).
    #[error("stratum {stratum}: x has {x} values but y has {y}, so they cannot be paired")]
    PairMismatch { stratum: usize, x: usize, y: usize },
    /// An exact test asked to enumerate more values than it does (nonzero
    /// differences, values of both groups, or wins and losses).
    #[error("{n} values are more than the {max} this exact test enumerates")]
    TooMany { n: usize, max: usize },
}

/// A closed interval `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

/// A point estimate with its confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The statistic of the data as observed.
    pub point: f64,
    /// The bootstrap percentile interval.
    pub ci: Interval,
}

/// Which side of the threshold a claim asserts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// The claim is "the quantity is at least the threshold" (`>=`).
    AtLeast,
    /// The claim is "the quantity is at most the threshold" (`<=`).
    AtMost,
}

/// The outcome of a claim decided on an interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// The whole interval is on the claimed side.
    Holds,
    /// The whole interval is strictly on the other side.
    Fails,
    /// The interval straddles the threshold (or the threshold is NaN).
    Inconclusive,
}

/// Decides a claim "quantity `direction` `threshold`" on the interval `ci`.
///
/// `AtLeast`: `Holds` if `lo >= threshold`, `Fails` if `hi < threshold`.
/// `AtMost`: `Holds` if `hi <= threshold`, `Fails` if `lo > threshold`.
/// Otherwise (the threshold lies inside the interval, excluding the boundary
/// that the claim allows) `Inconclusive`, as in rliable's reading of an
/// interval that contains the threshold.
pub fn verdict(ci: Interval, threshold: f64, direction: Direction) -> Verdict {
    let (holds, fails) = match direction {
        Direction::AtLeast => (ci.lo >= threshold, ci.hi < threshold),
        Direction::AtMost => (ci.hi <= threshold, ci.lo > threshold),
    };
    if holds {
        Verdict::Holds
    } else if fails {
        Verdict::Fails
    } else {
        Verdict::Inconclusive
    }
}

/// A comparison holds when the probability of improvement's interval lies
/// above 1/2, fails when it lies below.
pub fn poi_verdict(poi: Estimate) -> Verdict {
    if poi.ci.lo > 0.5 {
        Verdict::Holds
    } else if poi.ci.hi < 0.5 {
        Verdict::Fails
    } else {
        Verdict::Inconclusive
    }
}

/// Checks that the flat input `xs` is non-empty and finite.
fn check(xs: &[f64]) -> Result<(), StatsError> {
    if xs.is_empty() {
        return Err(StatsError::Empty);
    }
    check_finite(xs, 0)
}

/// Checks that stratum `stratum` is non-empty and finite.
fn check_stratum(xs: &[f64], stratum: usize) -> Result<(), StatsError> {
    if xs.is_empty() {
        return Err(StatsError::EmptyStratum(stratum));
    }
    check_finite(xs, stratum)
}

fn check_finite(xs: &[f64], stratum: usize) -> Result<(), StatsError> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(StatsError::NonFinite { stratum, index }),
        None => Ok(()),
    }
}

/// Sum in input order (not pairwise), so the bits depend on the order only.
fn sum(xs: &[f64]) -> f64 {
    xs.iter().fold(0.0, |s, &x| s + x)
}

/// Arithmetic mean: the sum in input order divided by `n`.
pub fn mean(xs: &[f64]) -> Result<f64, StatsError> {
    check(xs)?;
    Ok(sum(xs) / xs.len() as f64)
}

/// A sorted copy (`f64::total_cmp`, ascending).
fn sorted(xs: &[f64]) -> Vec<f64> {
    let mut v = xs.to_vec();
    v.sort_unstable_by(f64::total_cmp);
    v
}

/// Interquartile mean: the mean of the middle 50 % of the values.
///
/// Convention of `scipy.stats.trim_mean(x, 0.25)` (used by rliable's
/// `aggregate_iqm`): with `n` values sorted ascending, `k = floor(n / 4)`
/// values are dropped at each end and the remaining `n - 2k` are averaged
/// with equal weights. Fractional cut points are truncated, not weighted:
/// for `n = 5`, `k = 1` and the middle 3 values are averaged; for `n < 4`,
/// nothing is dropped and the IQM is the mean.
pub fn iqm(xs: &[f64]) -> Result<f64, StatsError> {
    check(xs)?;
    Ok(iqm_sorted(&sorted(xs)))
}

/// [`iqm`] of values already sorted ascending and checked.
fn iqm_sorted(s: &[f64]) -> f64 {
    let k = s.len() / 4;
    let middle = &s[k..s.len() - k];
    sum(middle) / middle.len() as f64
}

/// The `q`-quantile, `q` in `[0, 1]`, by numpy's default (`method="linear"`,
/// Hyndman & Fan type 7).
///
/// With `n` values sorted ascending as `s[0..n]`: `h = (n - 1) q`,
/// `i = floor(h)`, `g = h - i`; the result is `s[n - 1]` when `i >= n - 1`,
/// else the interpolation between `a = s[i]` and `b = s[i + 1]` computed as
/// numpy's `_lerp` does: `a + (b - a) g` when `g < 0.5`, `b - (b - a)(1 - g)`
/// otherwise (so the bits match numpy's, not only the value).
pub fn quantile(xs: &[f64], q: f64) -> Result<f64, StatsError> {
    check(xs)?;
    check_q(q)?;
    Ok(quantile_sorted(&sorted(xs), q))
}

/// The `p`-th percentile, `p` in `[0, 100]`: [`quantile`] at `p / 100`, as
/// `numpy.percentile(x, p)`.
pub fn percentile(xs: &[f64], p: f64) -> Result<f64, StatsError> {
    quantile(xs, p / 100.0)
}

fn check_q(q: f64) -> Result<(), StatsError> {
    if (0.0..=1.0).contains(&q) { Ok(()) } else { Err(StatsError::QuantileRange(q)) }
}

/// [`quantile`] of values already sorted ascending and checked, `q` checked.
fn quantile_sorted(s: &[f64], q: f64) -> f64 {
    let last = s.len() - 1;
    let h = last as f64 * q;
    let i = h as usize; // h >= 0: truncation is floor
    if i >= last {
        return s[last];
    }
    let g = h - i as f64;
    let (a, b) = (s[i], s[i + 1]);
    let d = b - a;
    if g >= 0.5 { b - d * (1.0 - g) } else { a + d * g }
}

/// Probability of improvement P(X > Y) of scores `x` over scores `y`: the
/// fraction of the `n m` pairs `(x_i, y_j)` with `x_i > y_j`, a tie counting
/// 1/2. This is the Mann-Whitney U statistic of `x` divided by `n m`, as
/// rliable's `probability_of_improvement` computes it per task.
///
/// Counted exactly in integers (twice the statistic), then divided once, so
/// the result does not depend on the order of the inputs.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> Result<f64, StatsError> {
    check(x)?;
    check(y)?;
    Ok(poi_unchecked(x, y))
}

/// P(X > Y) for paired scores: the fraction of positions `i` with
/// `x[i] > y[i]`, ties counting 1/2, for two measures taken on the same
/// seeds (e.g. two controllers on the same cells and episodes).
///
/// Counted exactly in integers (twice the statistic), then divided once.
pub fn paired_probability_of_improvement(x: &[f64], y: &[f64]) -> Result<f64, StatsError> {
    check(x)?;
    check(y)?;
    if x.len() != y.len() {
        return Err(StatsError::PairMismatch { stratum: 0, x: x.len(), y: y.len() });
    }
    Ok(paired_poi_unchecked(x, y))
}

/// [`paired_probability_of_improvement`] of checked inputs of equal length.
fn paired_poi_unchecked(x: &[f64], y: &[f64]) -> f64 {
    let twice: u64 = x.iter().zip(y).map(|(&a, &b)| if a > b { 2 } else if a == b { 1 } else { 0 }).sum();
    twice as f64 / (2 * x.len() as u64) as f64
}

/// [`probability_of_improvement`] of checked inputs.
fn poi_unchecked(x: &[f64], y: &[f64]) -> f64 {
    let mut twice: u64 = 0;
    for &a in x {
        for &b in y {
            twice += if a > b { 2 } else if a == b { 1 } else { 0 };
        }
    }
    twice as f64 / (2 * x.len() as u64 * y.len() as u64) as f64
}
