//! Deciding a row: the per-seed values of its test on its group, the mean
//! and IQM over seeds with their bootstrap intervals, the comparison's
//! probability of improvement and the exact test that confirms it, and the
//! smallest effect each design can decide ([`POWER`]).

use super::claims::{self, Against, ClaimsFile, Decide, Test};
use super::error::{ReportError, Result};
use super::exact;
use super::measure::{self, CellData};
use super::row::{RowResult, TOO_FEW};
use super::streams::power_stream;
use crate::rng::bootstrap_stream;
use crate::stats::power::{smallest_decidable_effect, Design, PowerConfig};
use crate::stats::{self, BootstrapConfig, Direction, Statistic};
use crate::study::Cell;
use std::collections::BTreeMap;

/// The smallest effect each design among `rows` decides (see
/// [`stats::power`]): 80 % of 1,000 simulated studies, effects on a grid of
/// 0.05 sd up to 5 sd, 1,000 resamples each (the report's intervals use
/// the claims file's count; at 1,000 their bounds move in the second digit).
/// At 200 studies the share's standard error (2.8 points) moved a figure by
/// up to 0.2 sd between draws of the studies (the paired 10-seed design:
/// 1.25, 1.35 and 1.45 sd in three draws); at 1,000 it is 1.3 points.
pub const POWER: PowerConfig = PowerConfig {
    studies: 1000,
    power: 0.8,
    step: 0.05,
    max: 5.0,
    bootstrap: BootstrapConfig { resamples: 1000, confidence_pct: 95.0 },
};

/// The smallest decidable effect of every design the rows use, in sd of
/// the seeds (`None`: not within [`POWER`]'s grid).
pub type Decidable = BTreeMap<Design, Option<f64>>;

/// [`Decidable`] for the designs of `rows`, each simulation on its own
/// stream ([`power_stream`]).
pub(crate) fn decidable_effects(claims: &ClaimsFile, rows: &[RowResult]) -> Result<Decidable> {
    let designs: std::collections::BTreeSet<Design> = rows.iter().filter_map(|r| r.design()).collect();
    let cfg = PowerConfig { bootstrap: BootstrapConfig { confidence_pct: claims.bootstrap.confidence_pct, ..POWER.bootstrap }, ..POWER };
    let mut out = Decidable::new();
    for d in designs {
        let mut rng = bootstrap_stream(claims.bootstrap.seed, power_stream(d));
        out.insert(d, smallest_decidable_effect(d, &cfg, &mut rng)?);
    }
    Ok(out)
}

/// One row to decide and what it reads besides the cells' data.
pub(crate) struct RowInputs<'a, 'c> {
    pub claims: &'a ClaimsFile,
    pub claim: &'a str,
    pub test: &'a Test,
    pub row: &'a claims::Row,
    /// The groups the row's group and its compared group are taken from:
    /// every seed, or the seeds that did not collapse.
    pub groups: &'a BTreeMap<String, Vec<&'c Cell>>,
    /// The row's bootstrap stream ([`super::streams::row_stream`]).
    pub stream: u32,
}

/// The cells a row reads: its group's, and the compared group's.
pub(crate) fn row_cells<'a>(row: &claims::Row, groups: &BTreeMap<String, Vec<&'a Cell>>) -> Vec<&'a Cell> {
    let mut out: Vec<&Cell> = groups.get(&row.group).cloned().unwrap_or_default();
    if let Some(Against::Group(g)) = &row.against {
        out.extend(groups.get(g).cloned().unwrap_or_default());
    }
    out
}

/// Per-seed values of `test` on `group`, one per evaluation label (seeds
/// without data are skipped; a seed whose measure fails is an error naming
/// the cell). `against`: the compared side of a paired comparison.
fn group_values(test: &Test, group: &[&Cell], data: &mut BTreeMap<String, CellData>, against: Option<&Against>) -> Result<Vec<Vec<f64>>> {
    let mut out = Vec::new();
    for c in group {
        if let Some(d) = data.get_mut(&c.name) {
            out.push(measure::measure(&test.measure, d, against).map_err(ReportError::within(format!("test {} on cell {}", test.id, c.name)))?);
        }
    }
    Ok(out)
}

/// One value per seed, as the single stratum the bootstrap resamples: a
/// test on several evaluation paths takes each seed's mean over its paths,
/// because the same policies fly every path, so the paths of one seed are
/// not independent draws; resampling whole seeds keeps them together.
fn seed_stratum(values: &[Vec<f64>]) -> Vec<Vec<f64>> {
    vec![seed_means(values)]
}

/// Each seed's mean over its evaluation paths (its one value otherwise).
pub(crate) fn seed_means(values: &[Vec<f64>]) -> Vec<f64> {
    values.iter().map(|v| v.iter().sum::<f64>() / v.len() as f64).collect()
}

/// Per cell with data, the episodes the window of `length` from the first
/// update averages.
fn first_update_windows(group: &[&Cell], data: &mut BTreeMap<String, CellData>, length: f64) -> Result<Vec<(usize, usize)>> {
    let mut out = Vec::new();
    for c in group {
        let Some(d) = data.get_mut(&c.name) else { continue };
        let (from, to) = measure::first_update_window(d, length)?;
        let held = measure::window_episodes(d.curves()?, from, to).ok_or_else(|| ReportError::Data(format!("cell {}: no training block lies in the window from the first update", c.name)))?;
        out.push(held);
    }
    Ok(out)
}

/// The row decided over the cells of `data`; what keeps it from a verdict
/// (no data yet, too few seeds, a measure that failed) is its note.
pub(crate) fn decide_row(i: &RowInputs<'_, '_>, data: &mut BTreeMap<String, CellData>) -> RowResult {
    let (test, row) = (i.test, i.row);
    let unit = match &test.measure {
        claims::Measure::Training { per, .. } | claims::Measure::Eval { per, .. } => per.unit(),
        _ => "",
    };
    let group = i.groups.get(&row.group).map(|g| g.as_slice()).unwrap_or(&[]);
    let mut r = RowResult {
        claim: i.claim.to_string(),
        test: test.id.clone(),
        statement: test.statement.clone(),
        reading: row.reading.clone(),
        group: row.group.clone(),
        decide: test.decide,
        against: row.against.clone(),
        unit,
        seeds: (0, group.len()),
        other_seeds: 0,
        values: Vec::new(),
        mean: None,
        iqm: None,
        other_iqm: None,
        poi: None,
        verdict: None,
        note: None,
        collapsed: Vec::new(),
        healthy: None,
        by_design: row.by_design.clone(),
        windows: Vec::new(),
        p_exact: None,
        p_exact_against: None,
    };
    if group.is_empty() {
        r.note = Some(format!("the study has no group {:?}", row.group));
        return r;
    }
    if let Err(e) = fill_row(&mut r, i, group, data) {
        r.note = Some(crate::error::Chain(&e).to_string());
        r.verdict = None;
    }
    r
}

fn fill_row(r: &mut RowResult, i: &RowInputs<'_, '_>, group: &[&Cell], data: &mut BTreeMap<String, CellData>) -> Result<()> {
    let test = i.test;
    r.values = group_values(test, group, data, None)?;
    r.seeds.0 = r.values.len();
    if r.values.is_empty() {
        r.note = Some("pending: no cell of this group has run yet".into());
        return Ok(());
    }
    let b = &i.claims.bootstrap;
    let cfg = BootstrapConfig { resamples: b.resamples, confidence_pct: b.confidence_pct };
    let mut rng = bootstrap_stream(b.seed, i.stream);
    let this = seed_stratum(&r.values);
    r.mean = Some(stats::stratified_bootstrap(&this, Statistic::Mean, &cfg, &mut rng)?);
    let iqm = stats::stratified_bootstrap(&this, Statistic::Iqm, &cfg, &mut rng)?;
    r.iqm = Some(iqm);
    let interval_verdict = match test.decide {
        Decide::AtMost(x) => stats::verdict(iqm.ci, x, Direction::AtMost),
        Decide::AtLeast(x) => stats::verdict(iqm.ci, x, Direction::AtLeast),
        Decide::Lower | Decide::Higher => {
            let against = i.row.against.as_ref().expect("checked when the claims were loaded");
            let other = match against {
                Against::Group(g) => {
                    let cells = i.groups.get(g).ok_or_else(|| ReportError::Data(format!("the study has no group {g:?} to compare with")))?;
                    group_values(test, cells, data, None)?
                }
                Against::Controller(_) | Against::Window { .. } | Against::FromFirstUpdate { .. } => group_values(test, group, data, Some(against))?,
            };
            // Another controller or window on the same cells: seed j of one
            // side is seed j of the other, so the comparison is paired.
            let paired = against.is_paired();
            if other.is_empty() {
                r.note = Some("pending: the compared group has not run yet".into());
                return Ok(());
            }
            r.other_seeds = other.len();
            if let Against::FromFirstUpdate { length } = against {
                r.windows = first_update_windows(group, data, *length)?;
            }
            let other = seed_stratum(&other);
            r.other_iqm = Some(stats::stratified_bootstrap(&other, Statistic::Iqm, &cfg, &mut rng)?.point);
            // P(X > Y): X is the side the claim says is larger.
            let (x, y) = if test.decide == Decide::Lower { (&other, &this) } else { (&this, &other) };
            let poi = if paired { stats::paired_poi_bootstrap(x, y, &cfg, &mut rng)? } else { stats::poi_bootstrap(x, y, &cfg, &mut rng)? };
            r.poi = Some(poi);
            let (p, q) = if paired { exact::paired(&x[0], &y[0]) } else { exact::groups(&x[0], &y[0])? };
            (r.p_exact, r.p_exact_against) = (Some(p), Some(q));
            stats::poi_verdict(poi)
        }
    };
    if let Decide::AtMost(x) | Decide::AtLeast(x) = test.decide {
        let (p, q) = exact::threshold(&this[0], x, test.decide == Decide::AtMost(x));
        (r.p_exact, r.p_exact_against) = (Some(p), Some(q));
    }
    let fewest = if test.decide.is_comparison() { r.seeds.0.min(r.other_seeds) } else { r.seeds.0 };
    if fewest < i.claims.min_seeds {
        r.note = Some(format!("{}: {fewest} usable, the report decides on at least {}", TOO_FEW, i.claims.min_seeds));
        return Ok(());
    }
    r.verdict = Some(exact::confirmed(interval_verdict, r.p_exact, r.p_exact_against, exact::alpha(b.confidence_pct)));
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::stats::{self, Estimate, Interval, Verdict};

    #[test]
    fn comparisons_hold_above_one_half_and_fail_below() {
        let p = |lo, hi| Estimate { point: (lo + hi) / 2.0, ci: Interval { lo, hi } };
        assert_eq!(stats::poi_verdict(p(0.6, 1.0)), Verdict::Holds);
        assert_eq!(stats::poi_verdict(p(0.5, 1.0)), Verdict::Inconclusive, "an interval touching 1/2 is no evidence");
        assert_eq!(stats::poi_verdict(p(0.0, 0.4)), Verdict::Fails);
    }
}
