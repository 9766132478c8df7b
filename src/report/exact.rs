//! The exact test beside each row's bootstrap interval. A percentile
//! interval over 5 or 10 seeds covers less than its nominal level (REPORT.md
//! quotes the simulated coverage), so a row holds only if an exact test on
//! the same seeds agrees, and fails only if the exact test of the opposite
//! agrees; otherwise it is inconclusive. The tests (`stats::exact`):
//!
//! * a threshold row: the exact sign test of the seeds against the
//!   threshold (seeds on the claim's side are wins, ties dropped);
//! * a paired comparison (another controller or window on the same cells):
//!   the exact sign test of the seeds' wins and losses, the same counts the
//!   paired probability of improvement averages;
//! * two groups of seeds: the exact Mann-Whitney test, whose statistic the
//!   probability of improvement is.

use super::error::Result;
use super::format::num;
use crate::stats::exact::{mann_whitney_exact_p, sign_test_p, Alternative};
use crate::stats::Verdict;

/// The one-sided level an exact test must reach: the share the interval
/// leaves out, `1 - confidence` (0.05 at 95 %).
pub fn alpha(confidence_pct: f64) -> f64 {
    (100.0 - confidence_pct) / 100.0
}

/// Simulated studies and resamples of [`interval_coverage`].
pub const COVERAGE_STUDIES: usize = 1000;
pub const COVERAGE_RESAMPLES: usize = 1000;

/// The real coverage of the report's IQM interval at 5 and 10 seeds
/// (`stats::coverage`: standard-normal seeds, whose IQM is 0), each seed
/// count from its own stream named "coverage" and the count.
pub fn interval_coverage(seed: u64, confidence_pct: f64) -> Result<Vec<(usize, f64)>> {
    let mut out = Vec::new();
    for n in [5, 10] {
        let mut rng = crate::rng::bootstrap_stream(seed, crate::rng::keyed_index(&format!("coverage\u{1f}iqm\u{1f}{n}")));
        out.push((n, crate::stats::coverage::bootstrap_coverage(n, crate::stats::Statistic::Iqm, COVERAGE_STUDIES, COVERAGE_RESAMPLES, confidence_pct, &mut rng)?));
    }
    Ok(out)
}

/// REPORT.md's paragraph on the exact tests, quoting the simulated
/// coverage.
pub fn paragraph(coverage: &[(usize, f64)], confidence_pct: f64, min_seeds: usize) -> String {
    let quoted = coverage.iter().map(|(n, c)| format!("{:.1} % at {n} seeds", c * 100.0)).collect::<Vec<_>>().join(" and ");
    format!(
        "**Exact tests.** A percentile interval over few seeds covers less than it claims: in {COVERAGE_STUDIES} simulated studies of standard-normal seeds (whose IQM is 0, the favourable symmetric case), the {confidence_pct} % interval of the IQM ({COVERAGE_RESAMPLES} resamples) held the true IQM in {quoted} (`stats::coverage`). So every row is also decided by an exact test on the same seeds, and its verdict stands only where both agree at the one-sided level {} (else it is *inconclusive*): a threshold row by the exact sign test of its seeds against the threshold, a paired comparison (another controller or window on the same cells) by the exact sign test of its seeds' wins and losses (ties dropped), two groups by the exact Mann-Whitney test. The tables give the claim's p (`p`; `verdicts.csv`: `p_exact`, and `p_exact_against` for its opposite). A row with fewer than {min_seeds} usable seeds on either side reads *too few seeds*: at 5 seeds the smallest p a sign test can reach is 1/32.",
        num(alpha(confidence_pct))
    )
}

/// The one-sided sign-test p of `wins` against `losses` (1 with neither).
fn sign(wins: usize, losses: usize) -> f64 {
    sign_test_p(wins, losses).unwrap_or(1.0)
}

/// (p of the claim, p of its opposite) for seeds `values` against the
/// threshold `x`: below it is the claim's side when `at_most`.
pub fn threshold(values: &[f64], x: f64, at_most: bool) -> (f64, f64) {
    let below = values.iter().filter(|&&v| v < x).count();
    let above = values.iter().filter(|&&v| v > x).count();
    let (wins, losses) = if at_most { (below, above) } else { (above, below) };
    (sign(wins, losses), sign(losses, wins))
}

/// (p of the claim, p of its opposite) for paired seeds, `x` the side the
/// claim says is larger.
pub fn paired(x: &[f64], y: &[f64]) -> (f64, f64) {
    let wins = x.iter().zip(y).filter(|(a, b)| a > b).count();
    let losses = x.iter().zip(y).filter(|(a, b)| a < b).count();
    (sign(wins, losses), sign(losses, wins))
}

/// (p of the claim, p of its opposite) for two groups of seeds, `x` the
/// side the claim says is larger.
pub fn groups(x: &[f64], y: &[f64]) -> Result<(f64, f64)> {
    Ok((mann_whitney_exact_p(x, y, Alternative::Greater)?, mann_whitney_exact_p(x, y, Alternative::Less)?))
}

/// The interval's verdict where the exact test agrees at `alpha`, else
/// inconclusive.
pub fn confirmed(interval: Verdict, p: Option<f64>, p_against: Option<f64>, alpha: f64) -> Verdict {
    let within = |q: Option<f64>| q.is_some_and(|q| q <= alpha);
    match interval {
        Verdict::Holds if within(p) => Verdict::Holds,
        Verdict::Fails if within(p_against) => Verdict::Fails,
        _ => Verdict::Inconclusive,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The referee's case: 4 wins and 1 tie is p = 1/16 > 0.05, so an
    /// interval that says "holds" is overruled to inconclusive.
    #[test]
    fn four_wins_and_a_tie_do_not_hold() {
        let (p, q) = paired(&[2.0, 2.0, 2.0, 2.0, 1.0], &[1.0, 1.0, 1.0, 1.0, 1.0]);
        assert_eq!(p, 0.0625);
        assert_eq!(q, 1.0);
        assert_eq!(confirmed(Verdict::Holds, Some(p), Some(q), alpha(95.0)), Verdict::Inconclusive);
        let (p, _) = paired(&[2.0; 5], &[1.0; 5]);
        assert_eq!(p, 1.0 / 32.0);
        assert_eq!(confirmed(Verdict::Holds, Some(p), None, alpha(95.0)), Verdict::Holds);
    }

    #[test]
    fn a_threshold_row_counts_the_seeds_on_each_side() {
        let (p, q) = threshold(&[0.5, 0.6, 0.7, 0.8, 1.5], 1.0, true);
        assert_eq!((p, q), (sign(4, 1), sign(1, 4)));
        assert_eq!(confirmed(Verdict::Fails, Some(p), Some(q), 0.05), Verdict::Inconclusive, "a fail needs the opposite's p");
        let (p, q) = threshold(&[2.0; 6], 1.0, true);
        assert_eq!((p, q), (1.0, 1.0 / 64.0));
        assert_eq!(confirmed(Verdict::Fails, Some(p), Some(q), 0.05), Verdict::Fails);
    }
}
