//! The real coverage of the report's bootstrap interval, by simulation.
//!
//! A 95 % percentile bootstrap interval over few seeds contains the true
//! value less often than 95 %: resampling 5 values cannot show more spread
//! than those 5 have, and their spread underestimates the population's.
//! [`bootstrap_coverage`] measures the shortfall: it draws many samples
//! of `n` seeds from a distribution whose statistic is known, computes each
//! one's interval exactly as the report does ([`stratified_bootstrap`] over
//! one stratum), and counts the intervals that contain the truth.
//!
//! The distribution is the standard normal ([`crate::rng::normal`], Box-Muller
//! through `libm`). It is symmetric, so its mean, median and interquartile
//! mean are all 0, and so is the population value of any trimmed mean: the
//! IQM's truth does not depend on how many values the sample IQM trims
//! (`floor(n / 4)`, 1 of 5 at each end: 20 %, not 25 %), and the estimators
//! are unbiased. That makes it the favourable case: skewed scores, whose
//! sample IQM is biased at small `n`, cover less still.

use super::StatsError;
use super::bootstrap::{BootstrapConfig, Statistic, stratified_bootstrap};
use crate::rng::{Stream, normal};

/// The share of `studies` simulated samples of `n` standard-normal values
/// whose percentile interval of `statistic` (`resamples` resamples,
/// `confidence_pct` %) contains the population value 0, ends included.
///
/// Draw order: for each study in turn, its `n` values
/// ([`crate::rng::normal`], two `u64` each), then its resamples
/// ([`stratified_bootstrap`]'s order), all from `rng`; the same stream
/// gives the same share to the bit. `n = 0` or `studies = 0` is
/// [`StatsError::Empty`]; a bad `resamples` or `confidence_pct` is the
/// bootstrap's own error.
pub fn bootstrap_coverage(
    n: usize,
    statistic: Statistic,
    studies: usize,
    resamples: usize,
    confidence_pct: f64,
    rng: &mut Stream,
) -> Result<f64, StatsError> {
    if n == 0 || studies == 0 {
        return Err(StatsError::Empty);
    }
    let cfg = BootstrapConfig { resamples, confidence_pct };
    let mut sample = vec![0.0; n];
    let mut covered = 0usize;
    for _ in 0..studies {
        sample.iter_mut().for_each(|v| *v = normal(rng));
        let ci = stratified_bootstrap(&[&sample[..]], statistic, &cfg, rng)?.ci;
        covered += (ci.lo <= 0.0 && 0.0 <= ci.hi) as usize;
    }
    Ok(covered as f64 / studies as f64)
}
