//! Descriptive statistics the report prints beside its intervals: the
//! median, the population sd, the slope of a least-squares line and
//! Wilson's score interval of a rate. Each sums in input order (two passes
//! where a mean comes first) and is checked against numpy or scipy in
//! `tests/fixtures/stats/describe_fixtures.json`.

/// The median: the middle value of the sorted sample, the mean of the two
/// middle ones for an even count (`numpy.median`); `None` when empty.
pub fn median(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    let mut xs = xs.to_vec();
    xs.sort_by(f64::total_cmp);
    let m = xs.len() / 2;
    Some(if xs.len() % 2 == 1 { xs[m] } else { 0.5 * (xs[m - 1] + xs[m]) })
}

/// The population sd, sqrt(mean((x - mean(x))^2)), two passes in input
/// order (`numpy.std(x, ddof=0)`); `None` when empty.
pub fn population_sd(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    Some((xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n).sqrt())
}

/// The slope of the least-squares line through `points` (x, y), sxy / sxx
/// about the means (`scipy.stats.linregress(x, y).slope`); `None` for fewer
/// than 2 points (no line to fit).
pub fn least_squares_slope(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let k = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / k;
    let my = points.iter().map(|p| p.1).sum::<f64>() / k;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    Some(sxy / sxx)
}

/// z of a two-sided 95 % normal interval, `scipy.stats.norm.ppf(0.975)`.
const Z_95: f64 = 1.959_963_984_540_054;

/// Wilson's score interval of `k` successes in `n` trials at 95 %, clipped
/// to [0, 1] (`scipy.stats.binomtest(k, n).proportion_ci(0.95, "wilson")`);
/// (0, 1) when there are no trials.
pub fn wilson_interval(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n, z) = (k as f64, n as f64, Z_95);
    let p = k / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}
