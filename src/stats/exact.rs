//! Exact tests for small samples: p-values by complete enumeration, with no
//! resampling and no normal approximation.
//!
//! With 5 seeds a percentile bootstrap interval covers less than it claims
//! ([`super::coverage`] measures how much), and a row that holds on 4 wins
//! and 1 tie has an exact one-sided sign test p of 1/16 = 0.0625. These
//! functions give such a row its exact p:
//!
//! | function | test | reference |
//! |---|---|---|
//! | [`sign_flip_p`] | paired: the mean of the differences against its 2^n sign flips | `scipy.stats.permutation_test((d,), np.mean, permutation_type="samples", n_resamples=np.inf)` |
//! | [`sign_test_p`] | paired: the number of wins among wins and losses, ties dropped | `scipy.stats.binomtest(wins, wins + losses, 0.5, alternative="greater")` |
//! | [`permutation_p`] | unpaired: `mean(x) - mean(y)` against its `C(n + m, n)` splits | `scipy.stats.permutation_test((x, y), mean(x) - mean(y), permutation_type="independent", n_resamples=np.inf)` |
//! | [`mann_whitney_exact_p`] | unpaired: the Mann-Whitney U (mid-ranks) against its splits | `scipy.stats.mannwhitneyu(x, y, method="exact")` without ties, `method=PermutationMethod(n_resamples=np.inf)` with them |
//!
//! Each p is the fraction of the equally likely rearrangements whose
//! statistic is at least ([`Alternative::Greater`]) or at most
//! ([`Alternative::Less`]) the observed one; a rearrangement that ties the
//! observed statistic counts as extreme (conservative, as in scipy), and the
//! observed arrangement is always one of them, so p > 0. The two-sided p is
//! scipy's: twice the smaller one-sided p, at most 1. The count is an
//! integer and the p one division of two integers below 2^53, so it is the
//! reference's value bit for bit when the counts agree.
//!
//! # Exact sums, no tolerance
//!
//! The statistics are compared through sums, and the sums are exact: every
//! finite `f64` is an integer times a power of two, so the values of one
//! test are put on one grid, the smallest power of two among them, as
//! two's-complement integers wide enough for the sum of all of them
//! (`Grid`). Integer sums do not depend on their order, so the identity
//! rearrangement reproduces the observed sum exactly, a tie is a tie of the
//! values as given, and no tolerance is needed. The statistics are monotone
//! in these sums: the flipped mean is `T - 2 F` over `n`, with `T` the
//! observed sum and `F` the sum of the flipped differences, so it reaches
//! the observed mean exactly when `F <= 0`; and
//! `mean(x) - mean(y) = ((n + m) S - n T) / (n m)` rises with the sum `S`
//! of the x group (`T` the pooled sum, fixed).
//!
//! scipy instead compares floating-point statistics with a relative
//! tolerance of `100 eps |observed|`, so that values equal only in decimal
//! count as ties there (`0.1 + 0.2` against `0.3`), not here: as `f64`
//! they are different numbers. Scores that are decimal fractions (a success
//! rate of `k / 10`) keep such near ties; a caller that means them as ties
//! puts the scores on their own grid first (counts instead of rates). The
//! fixtures avoid near ties, and their generator checks that scipy and an
//! exact rational count agree on every case.
//!
//! Enumeration is bounded: at most [`MAX_SIGN_FLIP`] nonzero differences
//! (2^20 sign assignments) and at most [`MAX_PERMUTATION`] values in both
//! groups together (`C(24, 12)` = 2,704,156 splits); beyond that an exact
//! test is an error ([`StatsError::TooMany`]), not an approximation.

use super::{StatsError, check};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// Which side of the null hypothesis the test looks at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Alternative {
    /// The statistic is larger than under the null (`x` above `y`, or the
    /// differences above 0): p = P(statistic >= observed).
    Greater,
    /// The statistic is smaller: p = P(statistic <= observed).
    Less,
    /// Either way: `min(1, 2 min(p_greater, p_less))`, as scipy. For sign
    /// flips and for groups of equal size, whose null distributions are
    /// symmetric, this is P(|statistic| >= |observed|).
    TwoSided,
}

/// The most nonzero differences [`sign_flip_p`] enumerates (2^20 assignments).
pub const MAX_SIGN_FLIP: usize = 20;
/// The most values (both groups) [`permutation_p`] and
/// [`mann_whitney_exact_p`] enumerate (`C(24, 12)` splits at most).
pub const MAX_PERMUTATION: usize = 24;
/// The most wins and losses [`sign_test_p`] counts (2^127 fits a `u128`).
pub const MAX_SIGN_TEST: usize = 127;

/// Exact one-sided (or two-sided) sign-flip test of the mean of paired
/// differences `diffs` (`x_i - y_i`), the paired permutation test.
///
/// Under the null each difference is as likely positive as negative, so
/// the observed mean is ranked among the means of all 2^n sign assignments.
/// A zero difference is the same under both signs: it is dropped, which
/// halves the count and the total alike and leaves the p unchanged (scipy
/// enumerates it); only nonzero differences count toward
/// [`MAX_SIGN_FLIP`]. All zeros give p = 1. Ties and sums: see the module
/// documentation. Reference: `scipy.stats.permutation_test((d,), np.mean,
/// permutation_type="samples", n_resamples=np.inf, alternative=...)`.
pub fn sign_flip_p(diffs: &[f64], alternative: Alternative) -> Result<f64, StatsError> {
    check(diffs)?;
    let nonzero: Vec<f64> = diffs.iter().copied().filter(|&d| d != 0.0).collect();
    too_many(nonzero.len(), MAX_SIGN_FLIP)?;
    let grid = Grid::new(&nonzero);
    // A flipped set F reaches the observed sum T from above when
    // T - 2 sum(F) >= T, i.e. sum(F) <= 0; the empty F (the data as
    // observed) sums to exactly 0 and always counts.
    let by_sign = grid.subset_sums_against(None, &grid.zero());
    Ok(Tally { at_least: by_sign.below + by_sign.equal, at_most: by_sign.above + by_sign.equal, total: by_sign.total() }
        .p(alternative))
}

/// Exact one-sided binomial sign test: P(Binomial(wins + losses, 1/2) >=
/// wins), ties dropped before (4 wins and 1 tie: 1/16 = 0.0625). For the
/// other side, swap the counts. No wins or losses at all gives 1.
///
/// The tail is summed exactly in integers (a row of Pascal's triangle in
/// `u128`) and divided once by 2^(wins + losses), so the result is the
/// exact ratio correctly rounded. Reference: `scipy.stats.binomtest(wins,
/// wins + losses, 0.5, alternative="greater").pvalue`, which computes the
/// same tail in floating point (equal within 1e-12).
pub fn sign_test_p(wins: usize, losses: usize) -> Result<f64, StatsError> {
    let n = wins.saturating_add(losses);
    too_many(n, MAX_SIGN_TEST)?;
    let row = pascal_row(n);
    let tail: u128 = row[wins..].iter().sum();
    Ok(tail as f64 / (1u128 << n) as f64)
}

/// `C(n, 0), ..., C(n, n)` by additions only (no overflow for `n <= 127`).
fn pascal_row(n: usize) -> Vec<u128> {
    let mut row = vec![1u128];
    for _ in 0..n {
        let mut next = Vec::with_capacity(row.len() + 1);
        next.push(1);
        next.extend(row.windows(2).map(|w| w[0] + w[1]));
        next.push(1);
        row = next;
    }
    row
}

/// Exact two-sample permutation test of `mean(x) - mean(y)`: the observed
/// difference ranked among those of all `C(n + m, n)` ways to split the
/// pooled values into groups of the same sizes, at most [`MAX_PERMUTATION`]
/// values in all. Ties and sums: see the module documentation. Reference:
/// `scipy.stats.permutation_test((x, y), lambda x, y, axis: np.mean(x,
/// axis=axis) - np.mean(y, axis=axis), permutation_type="independent",
/// n_resamples=np.inf, alternative=...)`.
pub fn permutation_p(x: &[f64], y: &[f64], alternative: Alternative) -> Result<f64, StatsError> {
    check(x)?;
    check(y)?;
    too_many(x.len() + y.len(), MAX_PERMUTATION)?;
    Ok(split_tally(&[x, y].concat(), x.len()).p(alternative))
}

/// Exact Mann-Whitney U test of `x` against `y` (the U of `x`: pairs with
/// `x_i > y_j`, ties counting 1/2), at most [`MAX_PERMUTATION`] values in all.
///
/// U is the sum of the mid-ranks of `x` in the pooled sample less
/// `n (n + 1) / 2`, so this is [`permutation_p`] on the mid-ranks (held
/// doubled, as integers). Without ties that is the exact null distribution
/// of U, scipy's `method="exact"`; with ties it is the exact permutation
/// distribution of U given the ties (scipy's `method="exact"` ignores
/// them, its `PermutationMethod(n_resamples=np.inf)` computes this).
pub fn mann_whitney_exact_p(x: &[f64], y: &[f64], alternative: Alternative) -> Result<f64, StatsError> {
    check(x)?;
    check(y)?;
    too_many(x.len() + y.len(), MAX_PERMUTATION)?;
    Ok(split_tally(&twice_midranks(&[x, y].concat()), x.len()).p(alternative))
}

/// Twice the mid-ranks (from 1) of `values`: a block of equal values at
/// positions `a..=b` (from 0) of the ascending order has ranks `a + 1` to
/// `b + 1`, and each gets twice their mean, `a + b + 2`. Equal means `==`,
/// so `-0.0` ties `0.0` (`total_cmp` puts them side by side).
fn twice_midranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
    let mut ranks = vec![0.0; values.len()];
    let mut a = 0;
    while a < order.len() {
        let mut b = a;
        while b + 1 < order.len() && values[order[b + 1]] == values[order[a]] {
            b += 1;
        }
        for &i in &order[a..=b] {
            ranks[i] = (a + b + 2) as f64;
        }
        a = b + 1;
    }
    ranks
}

/// The tally of the splits of `pooled` into its first `n` values and the
/// rest, by the sum of the first group against the observed one.
fn split_tally(pooled: &[f64], n: usize) -> Tally {
    let grid = Grid::new(pooled);
    let observed = grid.sum_of_first(n);
    let by_sum = grid.subset_sums_against(Some(n), &observed);
    Tally { at_least: by_sum.above + by_sum.equal, at_most: by_sum.below + by_sum.equal, total: by_sum.total() }
}

fn too_many(n: usize, max: usize) -> Result<(), StatsError> {
    if n > max { Err(StatsError::TooMany { n, max }) } else { Ok(()) }
}

/// How many rearrangements reach the observed statistic from each side.
struct Tally {
    at_least: u64,
    at_most: u64,
    total: u64,
}

impl Tally {
    /// The p of `alternative`: one division of integers below 2^53.
    fn p(&self, alternative: Alternative) -> f64 {
        let count = match alternative {
            Alternative::Greater => self.at_least,
            Alternative::Less => self.at_most,
            Alternative::TwoSided => (2 * self.at_least.min(self.at_most)).min(self.total),
        };
        count as f64 / self.total as f64
    }
}

/// Subsets by the sign of their sum less a target.
#[derive(Default)]
struct BySign {
    below: u64,
    equal: u64,
    above: u64,
}

impl BySign {
    fn total(&self) -> u64 {
        self.below + self.equal + self.above
    }
}

/// Finite values as exact integers on one grid.
///
/// A finite `f64` is `±m 2^e` with an integer `m < 2^53` (taken odd); the
/// grid's unit is `2^e0`, the smallest `e` among the nonzero values, and
/// each value is the integer `±m 2^(e - e0)` in two's complement, as
/// `width` little-endian 64-bit limbs: enough for the magnitude of the sum
/// of all the values plus a sign bit, so no sum of them overflows. For
/// scores within a few orders of magnitude that is two limbs; values
/// 2^1000 apart take more, and stay exact.
struct Grid {
    width: usize,
    /// Value `i` at `limbs[i * width..(i + 1) * width]`.
    limbs: Vec<u64>,
}

/// `x = ±m 2^e` with `m` odd (`m = 0` for zero): (negative, m, e).
fn decode(x: f64) -> (bool, u64, i32) {
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1u64 << 52) - 1);
    let (m, e) = if biased == 0 { (fraction, -1074) } else { (fraction | 1u64 << 52, biased - 1075) };
    if m == 0 {
        return (false, 0, 0);
    }
    let tz = m.trailing_zeros();
    (bits >> 63 == 1, m >> tz, e + tz as i32)
}

/// The number of bits of `v` (0 for 0).
fn bit_length(v: u64) -> i32 {
    64 - v.leading_zeros() as i32
}

impl Grid {
    /// The finite `values` on their common grid.
    fn new(values: &[f64]) -> Grid {
        let decoded: Vec<(bool, u64, i32)> = values.iter().map(|&v| decode(v)).collect();
        let nonzero = decoded.iter().filter(|d| d.1 != 0);
        let lowest = nonzero.clone().map(|d| d.2).min().unwrap_or(0);
        let top = nonzero.map(|d| d.2 + bit_length(d.1)).max().unwrap_or(lowest);
        let bits = (top - lowest) + bit_length(values.len() as u64) + 1;
        let width = (bits as usize).div_ceil(64);
        let mut limbs = vec![0u64; values.len() * width];
        for (slot, &(negative, m, e)) in limbs.chunks_exact_mut(width).zip(&decoded) {
            if m != 0 {
                place(slot, m, (e - lowest) as usize);
            }
            if negative {
                negate(slot);
            }
        }
        Grid { width, limbs }
    }

    fn len(&self) -> usize {
        self.limbs.len() / self.width
    }

    fn value(&self, i: usize) -> &[u64] {
        &self.limbs[i * self.width..(i + 1) * self.width]
    }

    fn zero(&self) -> Vec<u64> {
        vec![0; self.width]
    }

    /// The exact sum of the first `n` values.
    fn sum_of_first(&self, n: usize) -> Vec<u64> {
        let mut total = self.zero();
        for i in 0..n {
            let acc = total.clone();
            add(&mut total, &acc, self.value(i));
        }
        total
    }

    /// Every subset of exactly `size` values (of any size for `None`),
    /// tallied by the sign of its exact sum less `target`.
    fn subset_sums_against(&self, size: Option<usize>, target: &[u64]) -> BySign {
        let mut walk = Walk { grid: self, target, sums: vec![0; (self.len() + 1) * self.width], tally: BySign::default() };
        walk.visit(0, size);
        walk.tally
    }
}

/// Puts the odd `m < 2^53`, shifted left by `shift` bits, into the zeroed `slot`.
fn place(slot: &mut [u64], m: u64, shift: usize) {
    let (limb, offset) = (shift / 64, shift % 64);
    slot[limb] = m << offset;
    if offset != 0 && limb + 1 < slot.len() {
        slot[limb + 1] = m >> (64 - offset);
    }
}

/// Two's-complement negation in place.
fn negate(v: &mut [u64]) {
    let mut carry = true;
    for limb in v {
        let (sum, overflow) = (!*limb).overflowing_add(carry as u64);
        *limb = sum;
        carry = overflow;
    }
}

/// `out = a + b`, modulo 2^(64 width) (exact: the grid leaves room).
fn add(out: &mut [u64], a: &[u64], b: &[u64]) {
    let mut carry = false;
    for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
        let (s1, c1) = x.overflowing_add(y);
        let (s2, c2) = s1.overflowing_add(carry as u64);
        *o = s2;
        carry = c1 || c2;
    }
}

/// Signed comparison of two's-complement integers of equal width.
fn compare(a: &[u64], b: &[u64]) -> Ordering {
    let top = a.len() - 1;
    (a[top] as i64).cmp(&(b[top] as i64)).then_with(|| a[..top].iter().rev().cmp(b[..top].iter().rev()))
}

/// Depth-first enumeration of subsets, one running sum per depth.
struct Walk<'a> {
    grid: &'a Grid,
    target: &'a [u64],
    /// The sum of the values chosen among the first `i` at `i * width`.
    sums: Vec<u64>,
    tally: BySign,
}

impl Walk<'_> {
    /// Decides values `i..` with the running sum at depth `i`; `need` is how
    /// many more must be chosen (`None`: any number).
    fn visit(&mut self, i: usize, need: Option<usize>) {
        let n = self.grid.len();
        if need == Some(0) || i == n {
            if need.unwrap_or(0) == 0 {
                self.count(i);
            }
            return;
        }
        if need.is_some_and(|k| k > n - i) {
            return;
        }
        let w = self.grid.width;
        let (done, rest) = self.sums.split_at_mut((i + 1) * w);
        let here = &done[i * w..];
        rest[..w].copy_from_slice(here);
        self.visit(i + 1, need);
        let (done, rest) = self.sums.split_at_mut((i + 1) * w);
        add(&mut rest[..w], &done[i * w..], self.grid.value(i));
        self.visit(i + 1, need.map(|k| k - 1));
    }

    fn count(&mut self, depth: usize) {
        let w = self.grid.width;
        match compare(&self.sums[depth * w..(depth + 1) * w], self.target) {
            Ordering::Less => self.tally.below += 1,
            Ordering::Equal => self.tally.equal += 1,
            Ordering::Greater => self.tally.above += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grid's integer of `v` back as an `i128` (widths of 1 or 2 limbs).
    fn as_i128(g: &Grid, i: usize) -> i128 {
        let v = g.value(i);
        match v.len() {
            1 => v[0] as i64 as i128,
            2 => ((v[1] as u128) << 64 | v[0] as u128) as i128,
            w => panic!("width {w}"),
        }
    }

    #[test]
    fn the_grid_holds_values_as_integers_of_one_unit() {
        // 0.75 = 3 * 2^-2, -2 = -1 * 2^1, 0.125 = 1 * 2^-3: the unit is 2^-3.
        let g = Grid::new(&[0.75, -2.0, 0.125, 0.0]);
        assert_eq!(g.width, 1);
        assert_eq!((0..4).map(|i| as_i128(&g, i)).collect::<Vec<_>>(), [6, -16, 1, 0]);
        // 0.1 is the odd 3602879701896397 * 2^-55, which sets the unit, and
        // 1000 = 125 * 2^3 is 1000 * 2^55 units: 65 bits with the sign and
        // the room for the sum, two limbs.
        let g = Grid::new(&[0.1, 1000.0]);
        assert_eq!(g.width, 2);
        assert_eq!(as_i128(&g, 0), 3602879701896397);
        assert_eq!(as_i128(&g, 1), 1000i128 << 55);
    }

    #[test]
    fn sums_are_exact_where_floating_point_rounds() {
        // 0.1 + 0.2 != 0.3 in floating point, and also exactly: the grid
        // keeps the difference. 1e300 + 1 - 1e300 is 1 exactly.
        let g = Grid::new(&[0.1, 0.2, 0.3]);
        assert_eq!(compare(&g.sum_of_first(2), g.value(2)), Ordering::Greater);
        let g = Grid::new(&[1e300, 1.0, -1e300, 1.0]);
        assert!(g.width > 15, "1e300 is about 2^997: {} limbs", g.width);
        let three = g.sum_of_first(3);
        assert_eq!(compare(&three, g.value(3)), Ordering::Equal);
        // Subnormals are on the grid too.
        let tiny = f64::from_bits(1);
        let g = Grid::new(&[tiny, -tiny, 2.0 * tiny]);
        assert_eq!((0..3).map(|i| as_i128(&g, i)).collect::<Vec<_>>(), [1, -1, 2]);
    }

    #[test]
    fn subsets_are_tallied_by_the_sign_of_their_sum() {
        // Subsets of {1, -1, 2} against 0: sums 0, 1, -1, 2, 0, 3, 1, 2.
        let g = Grid::new(&[1.0, -1.0, 2.0]);
        let all = g.subset_sums_against(None, &g.zero());
        assert_eq!((all.below, all.equal, all.above), (1, 2, 5));
        // Pairs against 1: sums 0, 3, 1.
        let target = g.sum_of_first(1);
        let pairs = g.subset_sums_against(Some(2), &target);
        assert_eq!((pairs.below, pairs.equal, pairs.above), (1, 1, 1));
        assert_eq!(g.subset_sums_against(Some(0), &target).below, 1, "the empty subset only");
    }

    #[test]
    fn twice_midranks_share_ranks_within_ties() {
        assert_eq!(twice_midranks(&[3.0, 1.0, 2.0]), [6.0, 2.0, 4.0]);
        // 1, 2.5, 2.5, 4 (and -0.0 == 0.0 is a tie).
        assert_eq!(twice_midranks(&[5.0, 0.0, -0.0, -1.0]), [8.0, 5.0, 5.0, 2.0]);
        assert_eq!(twice_midranks(&[7.0; 3]), [4.0; 3]);
    }

    #[test]
    fn pascal_rows_sum_to_powers_of_two() {
        assert_eq!(pascal_row(4), [1, 4, 6, 4, 1]);
        assert_eq!(pascal_row(MAX_SIGN_TEST).iter().sum::<u128>(), 1u128 << MAX_SIGN_TEST);
    }
}
