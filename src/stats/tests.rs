use super::bootstrap::{BootstrapConfig, Statistic};
use super::*;
use crate::rng::{self, bootstrap_stream};
use serde::Deserialize;

// ---- independent reference values (numpy / scipy) ----

// Every float is read from its IEEE-754 bits (`*_bits`), not its decimal, so
// no parser can move an input or an expected value by an ulp.

#[derive(Deserialize)]
struct Fixtures {
    arrays: Vec<ArrayCase>,
    poi: Vec<PoiCase>,
    paired_poi: Vec<PoiCase>,
}

#[derive(Deserialize)]
struct ArrayCase {
    name: String,
    x_bits: Vec<u64>,
    mean_bits: u64,
    iqm_bits: u64,
    percentiles: Vec<PercentileCase>,
}

#[derive(Deserialize)]
struct PercentileCase {
    p_bits: u64,
    value_bits: u64,
}

#[derive(Deserialize)]
struct PoiCase {
    name: String,
    x_bits: Vec<u64>,
    y_bits: Vec<u64>,
    poi_bits: u64,
}

pub(super) fn floats(bits: &[u64]) -> Vec<f64> {
    bits.iter().map(|&b| f64::from_bits(b)).collect()
}

/// The committed output of `tests/fixtures/stats/compute_fixtures.py`.
fn fixtures() -> Fixtures {
    fixture_file("fixtures.json")
}

/// The JSON file `name` of `tests/fixtures/stats/`.
pub(super) fn fixture_file<T: serde::de::DeserializeOwned>(name: &str) -> T {
    let path = format!("{}/tests/fixtures/stats/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("read {path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parse {path}: {e}"))
}

pub(super) const TOL: f64 = 1e-12;

pub(super) fn close(what: &str, got: f64, want_bits: u64) {
    let want = f64::from_bits(want_bits);
    assert!((got - want).abs() <= TOL, "{what}: got {got:?}, numpy/scipy {want:?}");
}

/// Same bits: for the functions that replicate the reference's arithmetic
/// step by step (numpy's `_lerp`; one division of an exact pair count).
pub(super) fn exact(what: &str, got: f64, want_bits: u64) {
    close(what, got, want_bits);
    assert_eq!(got.to_bits(), want_bits, "{what}: {got:?} vs {:?}", f64::from_bits(want_bits));
}

#[test]
fn mean_matches_numpy() {
    // numpy sums pairwise, this module left to right: equal within TOL.
    for c in fixtures().arrays {
        close(&format!("mean {}", c.name), mean(&floats(&c.x_bits)).unwrap(), c.mean_bits);
    }
}

#[test]
fn iqm_matches_scipy_trim_mean() {
    let f = fixtures();
    // The cases cover n = 1..7, 9, 10, 13, 22: n mod 4 takes every value.
    let mods: std::collections::BTreeSet<usize> = f.arrays.iter().map(|c| c.x_bits.len() % 4).collect();
    assert_eq!(mods.len(), 4);
    for c in f.arrays {
        close(&format!("iqm {}", c.name), iqm(&floats(&c.x_bits)).unwrap(), c.iqm_bits);
    }
}

#[test]
fn quantile_matches_numpy_percentile_bit_for_bit() {
    for c in fixtures().arrays {
        let x = floats(&c.x_bits);
        for p in &c.percentiles {
            let pv = f64::from_bits(p.p_bits);
            let what = format!("percentile {} p={pv}", c.name);
            exact(&what, percentile(&x, pv).unwrap(), p.value_bits);
            exact(&what, quantile(&x, pv / 100.0).unwrap(), p.value_bits);
        }
    }
}

#[test]
fn poi_matches_scipy_mann_whitney_bit_for_bit() {
    for c in fixtures().poi {
        let (x, y) = (floats(&c.x_bits), floats(&c.y_bits));
        exact(&format!("poi {}", c.name), probability_of_improvement(&x, &y).unwrap(), c.poi_bits);
    }
}

#[test]
fn paired_poi_matches_numpy_bit_for_bit() {
    let cases = fixtures().paired_poi;
    assert!(cases.len() >= 5);
    for c in cases {
        let (x, y) = (floats(&c.x_bits), floats(&c.y_bits));
        exact(&format!("paired poi {}", c.name), paired_probability_of_improvement(&x, &y).unwrap(), c.poi_bits);
    }
}

#[test]
fn paired_poi_bootstrap_resamples_seeds_not_values() {
    let cfg = BootstrapConfig { resamples: 500, confidence_pct: 95.0 };
    // x beats y on every seed although the sets overlap: pairing sees it
    // (P = 1, and every resample of seeds keeps it), the unpaired P does not.
    let x = [vec![1.0, 2.0, 3.0, 4.0, 5.0]];
    let y = [vec![0.5, 1.5, 2.5, 3.5, 4.5]];
    let e = paired_poi_bootstrap(&x, &y, &cfg, &mut bootstrap_stream(7, 0)).unwrap();
    assert_eq!((e.point, e.ci.lo, e.ci.hi), (1.0, 1.0, 1.0));
    assert!(stratified_poi(&x, &y).unwrap() < 0.7);
    // Reproducible from the stream; strata averaged in order.
    let x2 = [vec![1.0, 0.0, 1.0], vec![2.0]];
    let y2 = [vec![0.0, 1.0, 1.0], vec![3.0]];
    let a = paired_poi_bootstrap(&x2, &y2, &cfg, &mut bootstrap_stream(7, 1)).unwrap();
    let b = paired_poi_bootstrap(&x2, &y2, &cfg, &mut bootstrap_stream(7, 1)).unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.point, 0.25, "(1/2 + 0) / 2");
    assert!(a.ci.lo >= 0.0 && a.ci.hi <= 0.5 && a.ci.lo < a.ci.hi);
    // Sides that cannot be paired are refused.
    assert_eq!(
        paired_poi_bootstrap(&[vec![1.0, 2.0]], &[vec![1.0]], &cfg, &mut bootstrap_stream(7, 2)),
        Err(StatsError::PairMismatch { stratum: 0, x: 2, y: 1 })
    );
    assert_eq!(paired_probability_of_improvement(&[1.0], &[1.0, 2.0]), Err(StatsError::PairMismatch { stratum: 0, x: 1, y: 2 }));
}

// ---- conventions by hand ----

#[test]
fn iqm_truncates_fractional_cut_points() {
    // n = 5: drop 1 at each end; n = 7: drop 1; n = 8: drop 2.
    assert_eq!(iqm(&[5.0, 1.0, 4.0, 2.0, 3.0]).unwrap(), 3.0);
    assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0]).unwrap(), 4.0);
    assert_eq!(iqm(&[-50.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 50.0]).unwrap(), 2.5);
    assert_eq!(iqm(&[1.0, 9.0, 2.0]).unwrap(), 4.0); // n < 4: the mean
}

#[test]
fn quantile_ends_and_midpoints() {
    let x = [3.0, 1.0, 2.0, 4.0];
    assert_eq!(quantile(&x, 0.0).unwrap(), 1.0);
    assert_eq!(quantile(&x, 1.0).unwrap(), 4.0);
    assert_eq!(quantile(&x, 0.5).unwrap(), 2.5);
    assert_eq!(quantile(&[7.0], 0.3).unwrap(), 7.0);
}

#[test]
fn poi_counts_ties_as_half_and_is_complementary() {
    let (x, y) = ([1.0, 2.0, 3.0], [2.0, 2.0]);
    assert_eq!(probability_of_improvement(&x, &y).unwrap(), 0.5);
    let (a, b) = ([0.3, 1.2, 5.0, 5.0], [5.0, 0.1, 2.2]);
    let sum = probability_of_improvement(&a, &b).unwrap() + probability_of_improvement(&b, &a).unwrap();
    assert_eq!(sum, 1.0);
}

// ---- errors, never panics ----

#[test]
fn empty_and_non_finite_inputs_are_errors() {
    let cfg = BootstrapConfig::default();
    let mut r = bootstrap_stream(0, 0);
    assert_eq!(mean(&[]), Err(StatsError::Empty));
    assert_eq!(iqm(&[]), Err(StatsError::Empty));
    assert_eq!(quantile(&[], 0.5), Err(StatsError::Empty));
    assert_eq!(percentile(&[], 50.0), Err(StatsError::Empty));
    assert_eq!(probability_of_improvement(&[], &[1.0]), Err(StatsError::Empty));
    assert_eq!(probability_of_improvement(&[1.0], &[]), Err(StatsError::Empty));
    assert_eq!(mean(&[1.0, f64::NAN]), Err(StatsError::NonFinite { stratum: 0, index: 1 }));
    assert_eq!(iqm(&[f64::INFINITY]), Err(StatsError::NonFinite { stratum: 0, index: 0 }));
    let none: [Vec<f64>; 0] = [];
    assert_eq!(stratified_bootstrap(&none, Statistic::Mean, &cfg, &mut r), Err(StatsError::Empty));
    let holed = [vec![1.0], vec![]];
    assert_eq!(
        stratified_bootstrap(&holed, Statistic::Iqm, &cfg, &mut r),
        Err(StatsError::EmptyStratum(1))
    );
    let nan = [vec![1.0], vec![2.0, f64::NAN]];
    assert_eq!(
        stratified_bootstrap(&nan, Statistic::Mean, &cfg, &mut r),
        Err(StatsError::NonFinite { stratum: 1, index: 1 })
    );
    assert_eq!(stratified_poi(&none, &none), Err(StatsError::Empty));
    assert_eq!(
        poi_bootstrap(&[vec![1.0]], &holed, &cfg, &mut r),
        Err(StatsError::StrataMismatch { x: 1, y: 2 })
    );
}

#[test]
fn bad_parameters_are_errors() {
    let x = [1.0, 2.0];
    assert_eq!(quantile(&x, 1.5), Err(StatsError::QuantileRange(1.5)));
    assert_eq!(quantile(&x, -0.1), Err(StatsError::QuantileRange(-0.1)));
    assert!(matches!(quantile(&x, f64::NAN), Err(StatsError::QuantileRange(_))));
    assert_eq!(percentile(&x, 101.0), Err(StatsError::QuantileRange(1.01)));
    let mut r = bootstrap_stream(0, 0);
    let strata = [x.to_vec()];
    for c in [0.0, 100.0, -5.0] {
        let cfg = BootstrapConfig { resamples: 10, confidence_pct: c };
        assert_eq!(
            stratified_bootstrap(&strata, Statistic::Mean, &cfg, &mut r),
            Err(StatsError::Confidence(c))
        );
    }
    let cfg = BootstrapConfig { resamples: 0, confidence_pct: 95.0 };
    assert_eq!(stratified_bootstrap(&strata, Statistic::Mean, &cfg, &mut r), Err(StatsError::NoResamples));
    assert_eq!(poi_bootstrap(&strata, &strata, &cfg, &mut r), Err(StatsError::NoResamples));
}

// ---- verdicts ----

#[test]
fn verdicts_at_least_and_at_most() {
    let ci = |lo, hi| Interval { lo, hi };
    use Direction::*;
    use Verdict::*;
    assert_eq!(verdict(ci(0.6, 0.9), 0.5, AtLeast), Holds);
    assert_eq!(verdict(ci(0.5, 0.9), 0.5, AtLeast), Holds); // boundary allowed
    assert_eq!(verdict(ci(0.1, 0.4), 0.5, AtLeast), Fails);
    assert_eq!(verdict(ci(0.4, 0.6), 0.5, AtLeast), Inconclusive);
    assert_eq!(verdict(ci(0.1, 0.5), 0.5, AtLeast), Inconclusive);
    assert_eq!(verdict(ci(0.1, 0.4), 0.5, AtMost), Holds);
    assert_eq!(verdict(ci(0.1, 0.5), 0.5, AtMost), Holds);
    assert_eq!(verdict(ci(0.6, 0.9), 0.5, AtMost), Fails);
    assert_eq!(verdict(ci(0.5, 0.9), 0.5, AtMost), Inconclusive);
    assert_eq!(verdict(ci(0.4, 0.6), f64::NAN, AtLeast), Inconclusive);
    assert_eq!(verdict(ci(0.4, 0.6), f64::NAN, AtMost), Inconclusive);
}

// ---- the bootstrap, by its properties ----

fn strata_example() -> Vec<Vec<f64>> {
    vec![vec![0.9, 0.2, 0.55, 0.71, 0.3], vec![1.4, 1.1, 0.8, 1.25, 1.25], vec![0.05, 0.4, 0.33]]
}

fn bits(e: &Estimate) -> [u64; 3] {
    [e.point.to_bits(), e.ci.lo.to_bits(), e.ci.hi.to_bits()]
}

#[test]
fn bootstrap_is_byte_reproducible_and_seed_dependent() {
    let s = strata_example();
    let cfg = BootstrapConfig { resamples: 2000, confidence_pct: 95.0 };
    for stat in [Statistic::Mean, Statistic::Iqm] {
        let a = stratified_bootstrap(&s, stat, &cfg, &mut bootstrap_stream(11, 0)).unwrap();
        let b = stratified_bootstrap(&s, stat, &cfg, &mut bootstrap_stream(11, 0)).unwrap();
        let c = stratified_bootstrap(&s, stat, &cfg, &mut bootstrap_stream(12, 0)).unwrap();
        let d = stratified_bootstrap(&s, stat, &cfg, &mut bootstrap_stream(11, 1)).unwrap();
        assert_eq!(bits(&a), bits(&b), "{stat:?}");
        assert_eq!(a.point, c.point);
        assert_ne!((a.ci.lo, a.ci.hi), (c.ci.lo, c.ci.hi), "{stat:?}: another seed");
        assert_ne!((a.ci.lo, a.ci.hi), (d.ci.lo, d.ci.hi), "{stat:?}: another index");
        assert!(a.ci.lo <= a.ci.hi);
    }
    // Many distinct values, so that another stream moves the interval.
    let mut data = rng::stream(4, rng::Purpose::Env, 77);
    let mut draw = |mu: f64| -> Vec<f64> { (0..15).map(|_| mu + rng::normal(&mut data)).collect() };
    let (x, y) = ([draw(0.3), draw(1.0)], [draw(0.0), draw(1.2)]);
    let (x, y) = (&x[..], &y[..]);
    let a = poi_bootstrap(x, y, &cfg, &mut bootstrap_stream(11, 0)).unwrap();
    let b = poi_bootstrap(x, y, &cfg, &mut bootstrap_stream(11, 0)).unwrap();
    let c = poi_bootstrap(x, y, &cfg, &mut bootstrap_stream(12, 0)).unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_ne!((a.ci.lo, a.ci.hi), (c.ci.lo, c.ci.hi));
}

#[test]
fn bootstrap_point_is_the_pooled_statistic() {
    let s = strata_example();
    let pooled: Vec<f64> = s.concat();
    let cfg = BootstrapConfig { resamples: 50, confidence_pct: 90.0 };
    let m = stratified_bootstrap(&s, Statistic::Mean, &cfg, &mut bootstrap_stream(1, 0)).unwrap();
    let q = stratified_bootstrap(&s, Statistic::Iqm, &cfg, &mut bootstrap_stream(1, 0)).unwrap();
    assert_eq!(m.point, mean(&pooled).unwrap());
    assert_eq!(q.point, iqm(&pooled).unwrap());
    let p = poi_bootstrap(&s[..2], &s[1..], &cfg, &mut bootstrap_stream(1, 0)).unwrap();
    let want = (probability_of_improvement(&s[0], &s[1]).unwrap()
        + probability_of_improvement(&s[1], &s[2]).unwrap())
        / 2.0;
    assert_eq!(p.point, want);
    assert_eq!(stratified_poi(&s[..2], &s[1..]).unwrap(), want);
}

/// Pins the draw order: a change here changes every committed interval.
#[test]
fn bootstrap_known_interval_pins_the_draw_order() {
    let s = strata_example();
    let cfg = BootstrapConfig { resamples: 1000, confidence_pct: 95.0 };
    let e = stratified_bootstrap(&s, Statistic::Iqm, &cfg, &mut bootstrap_stream(2021, 0)).unwrap();
    assert_eq!(bits(&e), PINNED, "{e:?}");
}
const PINNED: [u64; 3] = [4604338717321020609, 4602858963157741731, 4605844528025000702];

#[test]
fn bootstrap_of_constant_strata_collapses() {
    let s = [vec![0.6; 5], vec![0.6; 3]];
    let cfg = BootstrapConfig { resamples: 500, confidence_pct: 95.0 };
    for stat in [Statistic::Mean, Statistic::Iqm] {
        let e = stratified_bootstrap(&s, stat, &cfg, &mut bootstrap_stream(3, 0)).unwrap();
        assert_eq!((e.point, e.ci.lo, e.ci.hi), (0.6, 0.6, 0.6), "{stat:?}");
    }
    let e = poi_bootstrap(&s, &s, &cfg, &mut bootstrap_stream(3, 0)).unwrap();
    assert_eq!((e.point, e.ci.lo, e.ci.hi), (0.5, 0.5, 0.5));
}

#[test]
fn resampling_stays_within_strata() {
    // Pooled resampling of {0, 1} would give means 0, 1/2 and 1; within strata
    // of one value each, every resample's mean is exactly 1/2.
    let s = [vec![0.0], vec![1.0]];
    let cfg = BootstrapConfig { resamples: 400, confidence_pct: 99.0 };
    for stat in [Statistic::Mean, Statistic::Iqm] {
        let e = stratified_bootstrap(&s, stat, &cfg, &mut bootstrap_stream(5, 0)).unwrap();
        assert_eq!((e.ci.lo, e.ci.hi), (0.5, 0.5), "{stat:?}");
    }
    // A one-value stratum alongside a varied one never changes: strata with
    // disjoint ranges keep their values apart in every resample.
    let mut r = bootstrap_stream(5, 1);
    let varied = [10.0, 11.0, 12.0, 13.0];
    let mut out = Vec::new();
    for _ in 0..200 {
        out.clear();
        bootstrap::resample_into(&[7.0], &mut r, &mut out);
        bootstrap::resample_into(&varied, &mut r, &mut out);
        assert_eq!(out[0], 7.0);
        assert!(out[1..].iter().all(|v| varied.contains(v)));
    }
    let e = poi_bootstrap(&[vec![1.0]], &[vec![0.0]], &cfg, &mut bootstrap_stream(5, 2)).unwrap();
    assert_eq!((e.point, e.ci.lo, e.ci.hi), (1.0, 1.0, 1.0));
}

/// Fraction of `reps` seeded normal samples whose 95 % interval of the mean
/// covers the true mean; the strata have means `mus` and `n` seeds each.
fn coverage(mus: &[f64], n: usize, stat: Statistic, reps: u64) -> f64 {
    let truth = mus.iter().sum::<f64>() / mus.len() as f64;
    let cfg = BootstrapConfig { resamples: 1000, confidence_pct: 95.0 };
    let mut hits = 0;
    for rep in 0..reps {
        let mut data = rng::stream(rep, rng::Purpose::Env, 77);
        let strata: Vec<Vec<f64>> =
            mus.iter().map(|mu| (0..n).map(|_| mu + rng::normal(&mut data)).collect()).collect();
        let e = stratified_bootstrap(&strata, stat, &cfg, &mut bootstrap_stream(rep, 0)).unwrap();
        hits += (e.ci.lo <= truth && truth <= e.ci.hi) as u32;
    }
    hits as f64 / reps as f64
}

#[test]
fn bootstrap_interval_covers_the_true_mean_about_95_percent() {
    // 400 repetitions: the standard error of a 95 % coverage is about 1.1 %.
    // Percentile intervals undercover slightly at small n, hence [0.90, 0.98].
    for (mus, n, stat) in [
        (&[2.0][..], 30, Statistic::Mean),
        (&[1.0, 3.0][..], 20, Statistic::Mean),
        (&[0.5, -0.5][..], 25, Statistic::Iqm), // symmetric: the true IQM is the mean
    ] {
        let c = coverage(mus, n, stat, 400);
        assert!((0.90..=0.98).contains(&c), "{stat:?} over {mus:?}, n = {n}: coverage {c}");
    }
}

/// The module documentation's draw order and percentile rule, re-done by
/// hand: the replicates drawn as documented, then `percentile` at 2.5 and
/// 97.5 (numpy's `percentile(stats, [2.5, 97.5])`), give the same bits.
#[test]
fn bootstrap_follows_the_documented_draw_order_and_percentiles() {
    let s = strata_example();
    let cfg = BootstrapConfig { resamples: 300, confidence_pct: 95.0 };
    let mut r = bootstrap_stream(8, 3);
    let mut means = Vec::new();
    let mut iqms = Vec::new();
    for _ in 0..cfg.resamples {
        let mut pooled = Vec::new();
        for st in &s {
            for _ in 0..st.len() {
                pooled.push(st[rng::below(&mut r, st.len())]);
            }
        }
        means.push(mean(&pooled).unwrap());
        iqms.push(iqm(&pooled).unwrap());
    }
    let e = stratified_bootstrap(&s, Statistic::Mean, &cfg, &mut bootstrap_stream(8, 3)).unwrap();
    assert_eq!(e.ci, Interval { lo: percentile(&means, 2.5).unwrap(), hi: percentile(&means, 97.5).unwrap() });
    let e = stratified_bootstrap(&s, Statistic::Iqm, &cfg, &mut bootstrap_stream(8, 3)).unwrap();
    assert_eq!(e.ci, Interval { lo: percentile(&iqms, 2.5).unwrap(), hi: percentile(&iqms, 97.5).unwrap() });

    // Probability of improvement: per stratum, x drawn before y.
    let (x, y) = (&s[..2], &s[1..]);
    let mut r = bootstrap_stream(8, 4);
    let mut pois = Vec::new();
    let draw = |v: &[f64], r: &mut rng::Stream| -> Vec<f64> { (0..v.len()).map(|_| v[rng::below(r, v.len())]).collect() };
    for _ in 0..cfg.resamples {
        let mut total = 0.0;
        for (a, b) in x.iter().zip(y) {
            let ra = draw(a, &mut r);
            let rb = draw(b, &mut r);
            total += probability_of_improvement(&ra, &rb).unwrap();
        }
        pois.push(total / x.len() as f64);
    }
    let e = poi_bootstrap(x, y, &cfg, &mut bootstrap_stream(8, 4)).unwrap();
    assert_eq!(e.ci, Interval { lo: percentile(&pois, 2.5).unwrap(), hi: percentile(&pois, 97.5).unwrap() });
}
