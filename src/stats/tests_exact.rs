//! The exact tests ([`super::exact`]) against scipy and exact counts, and the
//! bootstrap's real coverage ([`super::coverage`]).

use super::bootstrap::Statistic;
use super::exact::{MAX_PERMUTATION, MAX_SIGN_FLIP, MAX_SIGN_TEST};
use super::tests::{close, exact, fixture_file, floats};
use super::*;
use crate::rng::bootstrap_stream;
use serde::Deserialize;

// ---- independent reference values (scipy; exact counts in Python integers) ----

#[derive(Deserialize)]
struct ExactFixtures {
    sign_flip: Vec<SampleCase>,
    sign_test: Vec<SignTestCase>,
    permutation: Vec<TwoSampleCase>,
    mann_whitney: Vec<TwoSampleCase>,
}

#[derive(Deserialize)]
struct SampleCase {
    name: String,
    d_bits: Vec<u64>,
    alternatives: Vec<AlternativeCase>,
}

#[derive(Deserialize)]
struct TwoSampleCase {
    name: String,
    x_bits: Vec<u64>,
    y_bits: Vec<u64>,
    ties: bool,
    alternatives: Vec<AlternativeCase>,
}

/// One alternative: the exact count of rearrangements at least as extreme
/// as the observed one, their number, and scipy's p (`None` where scipy
/// refuses a sample of one value).
#[derive(Deserialize)]
struct AlternativeCase {
    alternative: String,
    count: u64,
    total: u64,
    p_bits: Option<u64>,
}

#[derive(Deserialize)]
struct SignTestCase {
    wins: usize,
    losses: usize,
    /// The tail's exact ratio, correctly rounded (Python's `Fraction`).
    exact_bits: u64,
    /// `scipy.stats.binomtest(...).pvalue`.
    p_bits: u64,
}

/// The committed output of `tests/fixtures/stats/compute_exact_fixtures.py`.
fn fixtures() -> ExactFixtures {
    fixture_file("exact_fixtures.json")
}

impl AlternativeCase {
    fn alternative(&self) -> Alternative {
        match self.alternative.as_str() {
            "greater" => Alternative::Greater,
            "less" => Alternative::Less,
            "two-sided" => Alternative::TwoSided,
            other => panic!("unknown alternative {other}"),
        }
    }

    /// `got` is the exact count's ratio bit for bit, and scipy's p: bit for
    /// bit where scipy's p is itself a ratio of counts (`ratio`), within
    /// the suite's tolerance where scipy sums a distribution in floating point.
    fn check(&self, what: &str, got: f64, ratio: bool) {
        let what = format!("{what} {}", self.alternative);
        exact(&format!("{what} (exact count)"), got, (self.count as f64 / self.total as f64).to_bits());
        match self.p_bits {
            Some(p) if ratio => exact(&format!("{what} (scipy)"), got, p),
            Some(p) => close(&format!("{what} (scipy)"), got, p),
            None => {}
        }
    }
}

#[test]
fn sign_flip_p_matches_scipy_permutation_test_bit_for_bit() {
    let cases = fixtures().sign_flip;
    let sizes: std::collections::BTreeSet<usize> = cases.iter().map(|c| c.d_bits.len()).collect();
    assert!((1..=8).chain([20, 21]).all(|n| sizes.contains(&n)), "{sizes:?}");
    for c in cases {
        let d = floats(&c.d_bits);
        for a in &c.alternatives {
            a.check(&format!("sign flip {}", c.name), sign_flip_p(&d, a.alternative()).unwrap(), true);
        }
    }
}

#[test]
fn sign_test_p_is_the_exact_binomial_tail_and_matches_scipy_binomtest() {
    for c in fixtures().sign_test {
        let what = format!("sign test {} wins {} losses", c.wins, c.losses);
        let got = sign_test_p(c.wins, c.losses).unwrap();
        exact(&format!("{what} (exact)"), got, c.exact_bits);
        close(&format!("{what} (scipy)"), got, c.p_bits);
    }
}

#[test]
fn permutation_p_matches_scipy_permutation_test_bit_for_bit() {
    let cases = fixtures().permutation;
    assert!(cases.iter().any(|c| c.x_bits.len() + c.y_bits.len() == MAX_PERMUTATION));
    assert!(cases.iter().any(|c| c.x_bits.len() != c.y_bits.len()));
    for c in cases {
        let (x, y) = (floats(&c.x_bits), floats(&c.y_bits));
        for a in &c.alternatives {
            a.check(&format!("permutation {}", c.name), permutation_p(&x, &y, a.alternative()).unwrap(), true);
        }
    }
}

#[test]
fn mann_whitney_exact_p_matches_scipy_exact_and_its_permutation_method_with_ties() {
    let cases = fixtures().mann_whitney;
    assert!(cases.iter().any(|c| c.ties) && cases.iter().any(|c| !c.ties));
    for c in cases {
        let (x, y) = (floats(&c.x_bits), floats(&c.y_bits));
        for a in &c.alternatives {
            // Tie-free: scipy's method="exact" sums its distribution in
            // floating point; with ties its permutation method counts.
            a.check(&format!("mann-whitney {}", c.name), mann_whitney_exact_p(&x, &y, a.alternative()).unwrap(), c.ties);
        }
    }
}

// ---- conventions by hand ----

#[test]
fn four_wins_and_a_tie_give_one_sixteenth() {
    // The referee's row: 4 wins and 1 tie over 5 seeds.
    assert_eq!(sign_test_p(4, 0).unwrap(), 0.0625);
    assert_eq!(sign_flip_p(&[0.3, 0.1, 0.0, 0.7, 0.2], Alternative::Greater).unwrap(), 0.0625);
    assert_eq!(sign_test_p(5, 0).unwrap(), 0.03125);
    assert_eq!(sign_test_p(0, 4).unwrap(), 1.0);
    assert_eq!(sign_test_p(0, 0).unwrap(), 1.0, "no wins or losses: nothing against the null");
}

#[test]
fn zero_differences_leave_the_sign_flip_p_unchanged() {
    let d = [0.4, -0.1, 0.9, 0.25];
    let padded = [0.0, 0.4, 0.0, -0.1, 0.9, 0.0, 0.25];
    for alt in [Alternative::Greater, Alternative::Less, Alternative::TwoSided] {
        assert_eq!(sign_flip_p(&d, alt).unwrap(), sign_flip_p(&padded, alt).unwrap(), "{alt:?}");
        assert_eq!(sign_flip_p(&[0.0; 4], alt).unwrap(), 1.0, "{alt:?}: all zero");
    }
    // Only the nonzero differences count toward the limit.
    let mut many = vec![0.0; 30];
    many.extend((1..=MAX_SIGN_FLIP).map(|i| i as f64));
    assert_eq!(sign_flip_p(&many, Alternative::Greater).unwrap(), 1.0 / (1u64 << MAX_SIGN_FLIP) as f64);
    many.push(0.5);
    assert_eq!(sign_flip_p(&many, Alternative::Greater), Err(StatsError::TooMany { n: 21, max: 20 }));
}

#[test]
fn exact_ties_count_as_extreme_and_decimal_near_ties_do_not() {
    // 0.125 + 0.25 - 0.375 = 0 exactly: flipping those three ties the
    // observed mean and counts, with the data and the four flips whose
    // flipped set sums below 0: 5 of 16.
    assert_eq!(sign_flip_p(&[1.0, 0.125, 0.25, -0.375], Alternative::Greater).unwrap(), 5.0 / 16.0);
    // As f64, 0.1 + 0.2 - 0.3 is 2^-55 > 0, so the same flip falls short
    // of the observed mean: 4 of 16. (scipy's 100 eps relative tolerance
    // counts it as a tie and gives 5/16.)
    assert_eq!(sign_flip_p(&[1.0, 0.1, 0.2, -0.3], Alternative::Greater).unwrap(), 4.0 / 16.0);
}

#[test]
fn exact_p_does_not_depend_on_the_order_of_the_values() {
    // Integer sums: the order of summation cannot move a near tie.
    let d = [0.1, 0.2, -0.3, 1e-17, 0.7, -0.05];
    let mut r = d;
    r.reverse();
    let (x, y) = ([0.1, 0.7, 0.2], [0.3, 0.05, 0.65, 0.0]);
    let (rx, ry) = ([0.2, 0.1, 0.7], [0.0, 0.65, 0.3, 0.05]);
    for alt in [Alternative::Greater, Alternative::Less, Alternative::TwoSided] {
        assert_eq!(sign_flip_p(&d, alt).unwrap(), sign_flip_p(&r, alt).unwrap(), "{alt:?}");
        assert_eq!(permutation_p(&x, &y, alt).unwrap(), permutation_p(&rx, &ry, alt).unwrap(), "{alt:?}");
    }
}

#[test]
fn the_alternatives_mirror_each_other() {
    let d = [0.8, -0.2, 1.1, 0.4, -0.6, 0.3];
    let neg: Vec<f64> = d.iter().map(|v| -v).collect();
    assert_eq!(sign_flip_p(&d, Alternative::Greater).unwrap(), sign_flip_p(&neg, Alternative::Less).unwrap());
    let (x, y) = ([1.5, 0.2, 2.2], [0.1, -0.4, 0.9, 0.3]);
    assert_eq!(permutation_p(&x, &y, Alternative::Greater).unwrap(), permutation_p(&y, &x, Alternative::Less).unwrap());
    assert_eq!(mann_whitney_exact_p(&x, &y, Alternative::Greater).unwrap(), mann_whitney_exact_p(&y, &x, Alternative::Less).unwrap());
}

#[test]
fn two_sided_p_of_equal_groups_is_the_share_of_differences_as_large() {
    // Splits of {1, 2, 3, 4} into pairs: x sums 3, 4, 5, 5, 6, 7, so
    // mean(x) - mean(y) is -2, -1, 0, 0, 1, 2; observed x = {3, 4}: 2.
    let (x, y) = ([3.0, 4.0], [1.0, 2.0]);
    assert_eq!(permutation_p(&x, &y, Alternative::Greater).unwrap(), 1.0 / 6.0);
    assert_eq!(permutation_p(&x, &y, Alternative::Less).unwrap(), 1.0);
    assert_eq!(permutation_p(&x, &y, Alternative::TwoSided).unwrap(), 2.0 / 6.0, "|d| >= 2: 2 of 6");
    // The same splits ranked: U of x is 4, reached by 1 split of 6.
    assert_eq!(mann_whitney_exact_p(&x, &y, Alternative::Greater).unwrap(), 1.0 / 6.0);
    // Identical groups: every split ties, p = 1 every way.
    for alt in [Alternative::Greater, Alternative::Less, Alternative::TwoSided] {
        assert_eq!(permutation_p(&[0.6; 3], &[0.6; 2], alt).unwrap(), 1.0);
        assert_eq!(mann_whitney_exact_p(&[0.6; 3], &[0.6; 2], alt).unwrap(), 1.0);
    }
}

// ---- errors, never panics ----

#[test]
fn empty_non_finite_and_oversized_inputs_of_exact_tests_are_errors() {
    use Alternative::Greater;
    assert_eq!(sign_flip_p(&[], Greater), Err(StatsError::Empty));
    assert_eq!(permutation_p(&[], &[1.0], Greater), Err(StatsError::Empty));
    assert_eq!(permutation_p(&[1.0], &[], Greater), Err(StatsError::Empty));
    assert_eq!(mann_whitney_exact_p(&[1.0], &[], Greater), Err(StatsError::Empty));
    assert_eq!(sign_flip_p(&[1.0, f64::NAN], Greater), Err(StatsError::NonFinite { stratum: 0, index: 1 }));
    assert_eq!(permutation_p(&[1.0], &[f64::INFINITY], Greater), Err(StatsError::NonFinite { stratum: 0, index: 0 }));
    assert_eq!(mann_whitney_exact_p(&[f64::NEG_INFINITY], &[1.0], Greater), Err(StatsError::NonFinite { stratum: 0, index: 0 }));
    let (x, y) = (vec![1.0; 12], vec![2.0; MAX_PERMUTATION - 11]);
    assert_eq!(permutation_p(&x, &y, Greater), Err(StatsError::TooMany { n: 25, max: 24 }));
    assert_eq!(mann_whitney_exact_p(&x, &y, Greater), Err(StatsError::TooMany { n: 25, max: 24 }));
    assert_eq!(sign_test_p(100, MAX_SIGN_TEST - 99), Err(StatsError::TooMany { n: 128, max: 127 }));
    assert_eq!(sign_test_p(usize::MAX, 1), Err(StatsError::TooMany { n: usize::MAX, max: 127 }));
    assert!(sign_test_p(MAX_SIGN_TEST, 0).unwrap() > 0.0, "2^-127 is a normal f64");
}

// ---- the bootstrap's real coverage ----

#[test]
fn bootstrap_coverage_falls_short_of_95_percent_at_five_seeds() {
    // 1,000 studies of standard-normal seeds, 1,000 resamples each: the
    // standard error of a coverage near 90 % is about 1 %.
    let at = |n, stat| bootstrap_coverage(n, stat, 1000, 1000, 95.0, &mut bootstrap_stream(2021, n as u32)).unwrap();
    let (mean5, iqm5, mean10, iqm10) = (at(5, Statistic::Mean), at(5, Statistic::Iqm), at(10, Statistic::Mean), at(10, Statistic::Iqm));
    // Measured: the mean's interval covers 84.2 % at 5 seeds and 89.6 % at
    // 10; the IQM's (the middle 3 of 5, the middle 6 of 10) 90.1 % and 93.1 %.
    assert!(mean5 < 0.87 && iqm5 < 0.92, "5 seeds: mean {mean5}, IQM {iqm5}, claimed 0.95");
    assert!(mean5 < mean10 && mean10 < 0.95, "mean: 5 seeds {mean5}, 10 seeds {mean10}");
    assert!(iqm5 < iqm10 && iqm10 < 0.95, "IQM: 5 seeds {iqm5}, 10 seeds {iqm10}");
    // Pinned: the simulation is deterministic, so a change is seen.
    assert_eq!([mean5, iqm5, mean10, iqm10], PINNED_COVERAGE);
}
const PINNED_COVERAGE: [f64; 4] = [0.842, 0.901, 0.896, 0.931];

#[test]
fn bootstrap_coverage_is_reproducible_and_checks_its_arguments() {
    let run = |seed| bootstrap_coverage(5, Statistic::Iqm, 50, 100, 90.0, &mut bootstrap_stream(seed, 0)).unwrap();
    assert_eq!(run(4).to_bits(), run(4).to_bits());
    let mut r = bootstrap_stream(4, 1);
    assert_eq!(bootstrap_coverage(0, Statistic::Mean, 10, 10, 95.0, &mut r), Err(StatsError::Empty));
    assert_eq!(bootstrap_coverage(5, Statistic::Mean, 0, 10, 95.0, &mut r), Err(StatsError::Empty));
    assert_eq!(bootstrap_coverage(5, Statistic::Mean, 10, 0, 95.0, &mut r), Err(StatsError::NoResamples));
    assert_eq!(bootstrap_coverage(5, Statistic::Mean, 10, 10, 100.0, &mut r), Err(StatsError::Confidence(100.0)));
    // One seed: every resample is that seed, the interval is a point and
    // never contains 0.
    assert_eq!(bootstrap_coverage(1, Statistic::Mean, 20, 10, 95.0, &mut r).unwrap(), 0.0);
}
