//! Learner collapse as a measured outcome (PAPER.md, "Learner collapse").
//!
//! A robot has **collapsed** in a cell when its final |e_rho|, averaged
//! over the episodes of the last `window` share of training, exceeds
//! `factor` times the |e_rho| termination threshold (defaults: the last
//! 10 %, 10 x 0.025 m = 0.25 m = rho*: on average the robot ends its
//! episodes farther from the ring than the ring's own radius). Healthy
//! robots of the printed specs end at 1-5 x the threshold, a collapsed one
//! at about 30 x (it sits in a corner of the arena), so the rule does not
//! sit on a knife edge. A cell is collapsed when any of its robots is.
//!
//! The **onset** of a collapsed robot is the first block of the run of
//! blocks, ending with the last block, in which its |e_rho| stays above the
//! bound. Beside it stand the robot's learner diagnostics
//! (`learner_diagnostics.csv`): the share of saturated actor outputs and the
//! mean |pre-activation| at the probe nearest after the onset and at the end.
//!
//! The rate of a group (spec x variant) is the share of collapsed cells with
//! a Wilson score 95 % interval, which stays inside [0, 1] and is not
//! degenerate at 0 or n collapses, unlike the normal approximation.

use super::compact::{read_robot_curves, Curves, RobotCurves, Table, ROBOT_CURVES};
use crate::experiment::diagnostics::DIAGNOSTICS_FILE;
use crate::stats::{median, wilson_interval};
use crate::study::Cell;
use super::error::{ReportError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The collapse rule (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollapseRule {
    /// Bound on a robot's mean final |e_rho| over the window, in units of
    /// the spec's |e_rho| termination threshold. Default 10.
    pub factor: f64,
    /// Share of the training episodes, at the end, averaged. Default 0.1.
    pub window: f64,
}

impl Default for CollapseRule {
    fn default() -> Self {
        CollapseRule { factor: 10.0, window: 0.1 }
    }
}

/// One collapsed robot of a cell.
#[derive(Clone, Debug, PartialEq)]
pub struct CollapsedRobot {
    pub robot: usize,
    /// Its mean final |e_rho| over the window, m.
    pub final_abs_e_rho: f64,
    /// First episode of the block from which it stayed above the bound.
    pub onset: usize,
    /// Its learner's diagnostics at the first probe at or after the onset
    /// block's end once updates have begun, and at the last probe (absent
    /// without the file).
    pub at_onset: Option<Probe>,
    pub at_end: Option<Probe>,
}

/// One row of `learner_diagnostics.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    pub episode: usize,
    pub updates: u64,
    pub mean_action: [f64; 2],
    pub saturated_share: f64,
    pub mean_abs_preact: f64,
    pub actor_norm: f64,
}

/// The collapse outcome of one cell.
#[derive(Clone, Debug, PartialEq)]
pub struct CellCollapse {
    pub cell: String,
    pub seed: u64,
    /// Every robot's mean final |e_rho| over the window, m.
    pub robot_final_abs_e_rho: Vec<f64>,
    pub collapsed: Vec<CollapsedRobot>,
    /// The healthy robots' median saturated share at the last probe.
    pub healthy_saturated_share: Option<f64>,
}

impl CellCollapse {
    pub fn is_collapsed(&self) -> bool {
        !self.collapsed.is_empty()
    }
}

/// Episode-weighted mean of `column` over the blocks that start in the last
/// `window` share of `total` episodes (at least the last block).
fn window_mean(c: &Curves, column: &str, window: f64) -> Result<f64> {
    let values = c.column(column)?;
    let total = c.total();
    let from = total - ((total as f64 * window).ceil() as usize).clamp(1, total);
    let last_start = *c.block_start.last().ok_or_else(|| ReportError::Data("no blocks".into()))?;
    let (mut sum, mut n) = (0.0, 0usize);
    for ((&start, &eps), &v) in c.block_start.iter().zip(&c.episodes).zip(values) {
        if start >= from.min(last_start) {
            sum += v * eps as f64;
            n += eps;
        }
    }
    Ok(sum / n as f64)
}

/// First episode of the trailing run of blocks whose `column` exceeds `bound`.
fn onset(c: &Curves, column: &str, bound: f64) -> Result<usize> {
    let values = c.column(column)?;
    let mut k = values.len();
    while k > 0 && values[k - 1] > bound {
        k -= 1;
    }
    Ok(c.block_start[k.min(values.len() - 1)])
}

/// The rows of `learner_diagnostics.csv` of learner `robot`, in episode order.
fn probes(t: &Table, robot: usize) -> Result<Vec<Probe>> {
    let label = robot.to_string();
    t.rows_where("learner", &label)?
        .map(|r| {
            Ok(Probe {
                episode: t.get(r, "episode")?.parse().map_err(|e| ReportError::malformed(&t.file, format!("row {}: episode: {e}", r + 2)))?,
                updates: t.get(r, "updates")?.parse().map_err(|e| ReportError::malformed(&t.file, format!("row {}: updates: {e}", r + 2)))?,
                mean_action: [t.number(r, "mean_action_0")?, t.number(r, "mean_action_1")?],
                saturated_share: t.number(r, "saturated_share")?,
                mean_abs_preact: t.number(r, "mean_abs_preact")?,
                actor_norm: t.number(r, "actor_norm")?,
            })
        })
        .collect()
}

/// The collapse outcome of the compact cell in `dir` (its
/// `robot_curves.csv` and, if present, `learner_diagnostics.csv`).
pub fn cell_collapse(cell: &Cell, dir: &Path, rule: &CollapseRule) -> Result<CellCollapse> {
    let curves_path = dir.join(ROBOT_CURVES);
    if !curves_path.is_file() {
        return Err(ReportError::Data(format!("{} is missing: the cell has no per-robot curves (compacted before they were kept; run the cell again)", curves_path.display())));
    }
    let robots = read_robot_curves(&curves_path)?;
    let diagnostics = dir.join(DIAGNOSTICS_FILE);
    let table = if diagnostics.is_file() { Some(Table::read(&diagnostics)?) } else { None };
    collapse_of(cell, &robots, table.as_ref(), rule).map_err(ReportError::within(dir.display().to_string()))
}

/// The collapse outcome of `cell` from its per-robot curves and, if there
/// are any, its learner diagnostics.
pub fn collapse_of(cell: &Cell, robots: &RobotCurves, diagnostics: Option<&Table>, rule: &CollapseRule) -> Result<CellCollapse> {
    let bound = rule.factor * cell.spec.episode.terminate.rho;
    let mut out = CellCollapse { cell: cell.name.clone(), seed: cell.seed, robot_final_abs_e_rho: Vec::new(), collapsed: Vec::new(), healthy_saturated_share: None };
    let mut healthy_saturation = Vec::new();
    for (robot, c) in robots.robots.iter().enumerate() {
        let level = window_mean(c, "final_abs_e_rho", rule.window).map_err(ReportError::within(format!("{ROBOT_CURVES}: robot {robot}")))?;
        out.robot_final_abs_e_rho.push(level);
        let probes = match diagnostics {
            Some(t) => probes(t, robot).map_err(ReportError::within(format!("{DIAGNOSTICS_FILE}: robot {robot}")))?,
            None => Vec::new(),
        };
        if level > bound {
            let start = onset(c, "final_abs_e_rho", bound)?;
            let block_end = c.block_start.iter().zip(&c.episodes).find(|(s, _)| **s == start).map(|(s, e)| s + e).unwrap_or(start);
            out.collapsed.push(CollapsedRobot {
                robot,
                final_abs_e_rho: level,
                onset: start,
                at_onset: probes.iter().find(|p| p.episode >= block_end && p.updates > 0).copied(),
                at_end: probes.last().copied(),
            });
        } else if let Some(p) = probes.last() {
            healthy_saturation.push(p.saturated_share);
        }
    }
    out.healthy_saturated_share = median(&healthy_saturation);
    Ok(out)
}

/// The collapse outcome of one group (spec x variant) over its seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupCollapse {
    pub group: String,
    /// Seeds in the study.
    pub seeds: usize,
    /// The cells with data, in seed order.
    pub cells: Vec<CellCollapse>,
    /// Per healthy cell, the robot-mean window mean of each of
    /// [`HEALTHY_COLUMNS`] (`curves.csv`).
    pub healthy: Vec<[f64; HEALTHY_COLUMNS.len()]>,
    /// Cells with data but no per-robot curves (compacted before they were
    /// kept): not judged.
    pub without_robot_curves: usize,
}

/// What a remedy does to the seeds that did not collapse.
pub const HEALTHY_COLUMNS: [&str; 4] = ["final_abs_e_rho", "final_abs_e_phi", "final_abs_e_omega", "reward"];

impl GroupCollapse {
    pub fn collapsed(&self) -> usize {
        self.cells.iter().filter(|c| c.is_collapsed()).count()
    }
    pub fn interval(&self) -> (f64, f64) {
        wilson_interval(self.collapsed(), self.cells.len())
    }
}

/// Where `encircle collapse` reads and writes.
#[derive(Clone, Debug)]
pub struct CollapseOptions {
    pub study_dir: std::path::PathBuf,
    pub study: std::path::PathBuf,
    pub out: std::path::PathBuf,
    pub rule: CollapseRule,
}

/// The collapse outcome of every group of `cells` (groups in study
/// order) from the per-cell outcomes `by_cell`; the robot-mean curves of
/// the healthy cells are read from `dir/cells/`. Groups trained outside
/// encircle have no training curves and are left out.
pub fn collapse_groups(cells: &[Cell], dir: &Path, rule: &CollapseRule, by_cell: &super::CollapseByCell) -> Result<Vec<GroupCollapse>> {
    let mut order: Vec<String> = Vec::new();
    for c in cells.iter().filter(|c| c.trained_here()) {
        if !order.contains(&c.group()) {
            order.push(c.group());
        }
    }
    let mut out = Vec::new();
    for g in order {
        let members: Vec<&Cell> = cells.iter().filter(|c| c.group() == g).collect();
        let mut group = GroupCollapse { group: g, seeds: members.len(), cells: Vec::new(), healthy: Vec::new(), without_robot_curves: 0 };
        for c in members {
            let cell_dir = c.dir(dir);
            let Some(outcome) = by_cell.get(&c.name) else {
                group.without_robot_curves += cell_dir.join("curves.csv").is_file() as usize;
                continue;
            };
            if !outcome.is_collapsed() {
                let curves = super::compact::read_curves(&cell_dir.join("curves.csv"))?;
                let mut row = [0.0; HEALTHY_COLUMNS.len()];
                for (v, col) in row.iter_mut().zip(HEALTHY_COLUMNS) {
                    *v = window_mean(&curves, col, rule.window)?;
                }
                group.healthy.push(row);
            }
            group.cells.push(outcome.clone());
        }
        out.push(group);
    }
    Ok(out)
}

/// The collapse outcome of every cell of `cells` that has a compact cell
/// in `dir/cells/`; one without per-robot curves is an error naming it,
/// unless `allow_missing` (a report over cells compacted before they were
/// kept), which leaves it out.
pub fn cell_collapses(cells: &[Cell], dir: &Path, rule: &CollapseRule, allow_missing: bool) -> Result<super::CollapseByCell> {
    let mut out = super::CollapseByCell::new();
    for c in cells {
        let cell_dir = c.dir(dir);
        if !cell_dir.join("curves.csv").is_file() || (allow_missing && !cell_dir.join(ROBOT_CURVES).is_file()) {
            continue;
        }
        out.insert(c.name.clone(), cell_collapse(c, &cell_dir, rule).map_err(ReportError::within(format!("cell {} ({})", c.index, c.name)))?);
    }
    Ok(out)
}

fn f3(x: f64) -> String {
    format!("{x:.3}")
}

/// `median [min, max]` of `xs`, or a dash.
fn spread(xs: Vec<f64>) -> String {
    let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    match median(&xs) {
        Some(m) => format!("{} [{}, {}]", f3(m), f3(lo), f3(hi)),
        None => "-".into(),
    }
}

/// The collapse tables in markdown: per group, then per collapsed robot.
pub fn render_collapse(groups: &[GroupCollapse], rule: &CollapseRule) -> String {
    let mut md = format!(
        "A robot has collapsed when its final |e_rho|, averaged over the last {:.0} % of training, exceeds {} x the |e_rho| termination threshold; a cell has collapsed when any of its robots has (PAPER.md, \"Learner collapse\"). Rates carry a Wilson 95 % interval. The healthy seeds' columns are the median [min, max] over the cells that did not collapse, of the robot mean over the same window.\n\n",
        100.0 * rule.window,
        rule.factor
    );
    md.push_str("| group | seeds run | collapsed cells | rate [95 % CI] | robots collapsed | healthy: final \\|e_rho\\| (m) | healthy: final \\|e_phi\\| (rad) | healthy: final \\|e_omega\\| (rad/s) | healthy: reward |\n|---|---|---|---|---|---|---|---|---|\n");
    for g in groups {
        let n = g.cells.len();
        let rate = if n == 0 {
            "-".to_string()
        } else {
            let (lo, hi) = g.interval();
            format!("{:.0} % [{:.0}, {:.0}]", 100.0 * g.collapsed() as f64 / n as f64, 100.0 * lo, 100.0 * hi)
        };
        let robots: usize = g.cells.iter().map(|c| c.collapsed.len()).sum();
        let col = |k: usize| spread(g.healthy.iter().map(|h| h[k]).collect());
        let legacy = if g.without_robot_curves > 0 { format!(" ({} more without per-robot curves)", g.without_robot_curves) } else { String::new() };
        md.push_str(&format!("| {} | {n} of {}{legacy} | {} | {rate} | {robots} | {} | {} | {} | {} |\n", g.group, g.seeds, g.collapsed(), col(0), col(1), col(2), col(3)));
    }
    let collapsed: Vec<(&GroupCollapse, &CellCollapse, &CollapsedRobot)> =
        groups.iter().flat_map(|g| g.cells.iter().flat_map(move |c| c.collapsed.iter().map(move |r| (g, c, r)))).collect();
    md.push_str("\nEvery collapsed robot: from which block it stayed off the ring (0: it never came near it), its actor's saturation (share of action components with |pre-activation| >= 3, i.e. 1 - tanh^2 < 0.01; for a linear actor, at or beyond the bound) at the first probe after the onset once updates had begun and at the end, its mean action at the end (a corner of the action box, (+-1, +-1), is a constant heading), beside the median saturation of the same cell's healthy robots at the end.\n\n");
    if collapsed.is_empty() {
        md.push_str("No robot collapsed.\n");
        return md;
    }
    md.push_str("| cell | robot | final \\|e_rho\\| (m) | off the ring from episode | saturated at onset | mean \\|z\\| at onset | saturated at end | mean \\|z\\| at end | mean action at end | actor norm at end | healthy robots saturated at end |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    let probe = |p: Option<Probe>, f: fn(&Probe) -> f64| p.map(|p| f3(f(&p))).unwrap_or_else(|| "-".into());
    for (_, c, r) in collapsed {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.cell,
            r.robot,
            f3(r.final_abs_e_rho),
            r.onset,
            probe(r.at_onset, |p| p.saturated_share),
            probe(r.at_onset, |p| p.mean_abs_preact),
            probe(r.at_end, |p| p.saturated_share),
            probe(r.at_end, |p| p.mean_abs_preact),
            r.at_end.map(|p| format!("({:+.2}, {:+.2})", p.mean_action[0], p.mean_action[1])).unwrap_or_else(|| "-".into()),
            probe(r.at_end, |p| p.actor_norm),
            c.healthy_saturated_share.map(f3).unwrap_or_else(|| "-".into()),
        ));
    }
    md
}

/// One row of `collapse_cells.csv`: one per cell and robot.
#[derive(serde::Serialize)]
struct CollapseCellRow<'a> {
    group: &'a str,
    cell: &'a str,
    seed: u64,
    robot: usize,
    final_abs_e_rho: crate::experiment::F6,
    collapsed: u8,
    onset: Option<usize>,
}

/// `encircle collapse`: compacts the study's finished cells into
/// `out/cells/` and writes `out/COLLAPSE.md` and `out/collapse_cells.csv`.
pub fn collapse_report(opts: &CollapseOptions) -> Result<(usize, Vec<GroupCollapse>, Vec<std::path::PathBuf>)> {
    let (study, cells) = crate::study::load_study(&opts.study)?;
    let block = super::block_for(super::DEFAULT_BLOCK, cells.iter().map(|c| c.spec.episode.episodes).min().unwrap_or(1));
    let compacted = super::compact_finished(&study, &cells, &opts.study_dir, &opts.out, block)?;
    // Cells re-evaluated under another plan are refused here too, not
    // counted under the study's name.
    super::refuse_another_plan(&study, &cells, &opts.out)?;
    let by_cell = cell_collapses(&cells, &opts.out, &opts.rule, false)?;
    let groups = collapse_groups(&cells, &opts.out, &opts.rule, &by_cell)?;
    let md = format!("# Learner collapse: {}\n\n{}\n\n{}", study.name, study.note, render_collapse(&groups, &opts.rule));
    // Both tables are renamed into place together, once both are written.
    let mut staging = crate::experiment::Staging::new(&opts.out);
    staging.write("COLLAPSE.md", md.as_bytes())?;
    let mut sink = staging.rows("collapse_cells.csv")?;
    for g in &groups {
        for c in &g.cells {
            for (robot, &level) in c.robot_final_abs_e_rho.iter().enumerate() {
                let hit = c.collapsed.iter().find(|r| r.robot == robot);
                sink.record(&CollapseCellRow {
                    group: &g.group,
                    cell: &c.cell,
                    seed: c.seed,
                    robot,
                    final_abs_e_rho: crate::experiment::Fixed(level),
                    collapsed: hit.is_some() as u8,
                    onset: hit.map(|r| r.onset),
                })?;
            }
        }
    }
    sink.close()?;
    let files = staging.commit()?.into_iter().map(|name| opts.out.join(name)).collect();
    Ok((compacted, groups, files))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curves(starts: &[usize], values: &[f64]) -> Curves {
        let mut c = Curves { block_start: starts.to_vec(), episodes: vec![10; starts.len()], ..Default::default() };
        c.columns.insert("final_abs_e_rho".into(), values.to_vec());
        c
    }

    #[test]
    fn the_window_is_the_last_tenth_and_the_onset_the_trailing_run() {
        let starts: Vec<usize> = (0..20).map(|b| b * 10).collect();
        let mut v = vec![0.05; 20];
        v[3] = 0.9; // an early excursion that came back
        for x in &mut v[8..] {
            *x = 0.8;
        }
        let c = curves(&starts, &v);
        assert_eq!(window_mean(&c, "final_abs_e_rho", 0.1).unwrap(), 0.8, "the last 20 of 200 episodes: 2 blocks");
        assert_eq!(onset(&c, "final_abs_e_rho", 0.25).unwrap(), 80, "from block 8 on, not the excursion at 30");
        let healthy = curves(&starts, &[0.05; 20]);
        assert_eq!(onset(&healthy, "final_abs_e_rho", 0.25).unwrap(), 190, "no trailing run: the last block");
    }
}
