//! `stats::describe` against numpy and scipy
//! (`tests/fixtures/stats/compute_describe_fixtures.py`).

use super::describe::*;
use super::tests::{close, fixture_file, floats};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixtures {
    arrays: Vec<ArrayCase>,
    lines: Vec<LineCase>,
    wilson: Vec<RateCase>,
}

#[derive(Deserialize)]
struct ArrayCase {
    name: String,
    x_bits: Vec<u64>,
    median_bits: u64,
    sd_bits: u64,
}

#[derive(Deserialize)]
struct LineCase {
    name: String,
    x_bits: Vec<u64>,
    y_bits: Vec<u64>,
    slope_bits: u64,
}

#[derive(Deserialize)]
struct RateCase {
    k: usize,
    n: usize,
    lo_bits: u64,
    hi_bits: u64,
}

fn fixtures() -> Fixtures {
    fixture_file("describe_fixtures.json")
}

#[test]
fn median_matches_numpy_bit_for_bit() {
    for c in fixtures().arrays {
        let got = median(&floats(&c.x_bits)).unwrap();
        assert_eq!(got.to_bits(), c.median_bits, "median {}: {got} vs {}", c.name, f64::from_bits(c.median_bits));
    }
    assert_eq!(median(&[]), None);
}

#[test]
fn population_sd_matches_numpy() {
    for c in fixtures().arrays {
        close(&format!("sd {}", c.name), population_sd(&floats(&c.x_bits)).unwrap(), c.sd_bits);
    }
    assert_eq!(population_sd(&[]), None);
}

#[test]
fn least_squares_slope_matches_scipy_linregress() {
    for c in fixtures().lines {
        let points: Vec<(f64, f64)> = floats(&c.x_bits).into_iter().zip(floats(&c.y_bits)).collect();
        close(&format!("slope {}", c.name), least_squares_slope(&points).unwrap(), c.slope_bits);
    }
    assert_eq!(least_squares_slope(&[(1.0, 2.0)]), None, "one point has no line");
}

#[test]
fn wilson_interval_matches_scipy() {
    for c in fixtures().wilson {
        let (lo, hi) = wilson_interval(c.k, c.n);
        close(&format!("wilson lo {}/{}", c.k, c.n), lo, c.lo_bits);
        close(&format!("wilson hi {}/{}", c.k, c.n), hi, c.hi_bits);
    }
    assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
}
