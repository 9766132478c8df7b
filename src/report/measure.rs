//! A test's measure on one cell: one value per stratum (per evaluation
//! label; one stratum for training-log measures), from the compact outputs.

use super::claims::{Against, Measure, Per, Reduce, Relative};
use super::compact::{curves_from_log, read_curves, read_robot_curves, robot_curves_from_log, sd_column, Curves, RobotCurves, Table, ROBOT_CURVES};
use crate::spec::Spec;
use super::error::{ReportError, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One row of the report's contact table (C6): a group's and controller's
/// means over its seeds of the training motion's evaluation episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactRow {
    pub group: String,
    pub controller: &'static str,
    /// Physical contacts per episode.
    pub contacts: f64,
    /// Share of episodes without a contact.
    pub contact_free: f64,
    /// Eq. 16's safe-distance violations per episode.
    pub violations: f64,
    /// Contacts at spawn, summed over each seed's episodes, then over seeds.
    pub spawn_contacts: f64,
    pub seeds: usize,
}

/// The contact table: per group (name order) and controller, the means over
/// the group's seeds with data of each seed's per-episode means.
pub fn contact_rows(groups: &BTreeMap<String, Vec<&crate::study::Cell>>, data: &mut BTreeMap<String, CellData>) -> Result<Vec<ContactRow>> {
    let mut out = Vec::new();
    for (g, cells) in groups {
        for controller in ["learned", "baseline", "do_nothing"] {
            let (mut contacts, mut free, mut viol, mut spawn, mut seeds) = (0.0, 0.0, 0.0, 0.0, 0usize);
            for c in cells {
                let Some(d) = data.get_mut(&c.name) else { continue };
                let t: &Table = d.eval("train")?;
                let rows: Vec<usize> = t.rows_where("controller", controller)?.collect();
                let n = rows.len() as f64;
                let (mut a, mut f, mut v, mut sp) = (0.0, 0.0, 0.0, 0.0);
                for &r in &rows {
                    let k = t.number(r, "contacts")?;
                    a += k;
                    f += (k == 0.0) as u8 as f64;
                    v += t.number(r, "collisions")?;
                    sp += t.number(r, "spawn_contacts")?;
                }
                contacts += a / n;
                free += f / n;
                viol += v / n;
                spawn += sp;
                seeds += 1;
            }
            if seeds == 0 {
                continue;
            }
            let k = seeds as f64;
            out.push(ContactRow { group: g.clone(), controller, contacts: contacts / k, contact_free: free / k, violations: viol / k, spawn_contacts: spawn, seeds });
        }
    }
    Ok(out)
}

/// What a cell's manifest says of where and how long it ran (for the
/// report's provenance section and `compute.md`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunFacts {
    /// The run's commit, then every stage's, sorted and deduplicated.
    pub commits: Vec<String>,
    /// Wall seconds of every stage, summed.
    pub wall_seconds: f64,
    /// Wall seconds x threads of every stage, summed.
    pub core_seconds: f64,
    /// Env steps of the training stage (0 without one).
    pub train_env_steps: u64,
}

/// [`RunFacts`] of every cell of `cells` whose compact directory under
/// `out` holds a readable manifest, by cell name.
pub fn run_facts(cells: &[crate::study::Cell], out: &Path) -> BTreeMap<String, RunFacts> {
    let mut facts = BTreeMap::new();
    for c in cells {
        let path = c.dir(out).join(crate::experiment::manifest::MANIFEST);
        let Some(m) = std::fs::read(&path).ok().and_then(|b| serde_json::from_slice::<crate::experiment::manifest::Manifest>(&b).ok()) else { continue };
        let mut commits: Vec<String> = std::iter::once(m.git_commit.clone()).chain(m.stages.values().filter_map(|s| s.git_commit.clone())).collect();
        commits.sort();
        commits.dedup();
        let wall_seconds = m.stages.values().map(|s| s.wall_seconds).sum();
        let core_seconds = m.stages.values().map(|s| s.wall_seconds * s.threads as f64).sum();
        let train_env_steps = m.stages.get("train").and_then(|s| s.env_steps).unwrap_or(0);
        facts.insert(c.name.clone(), RunFacts { commits, wall_seconds, core_seconds, train_env_steps });
    }
    facts
}

/// A cell's compact outputs, read once.
pub struct CellData {
    pub dir: PathBuf,
    pub spec: Spec,
    curves: Option<Curves>,
    /// Per-robot curves computed from a full run's log ([`CellData::of_run`]);
    /// `None`: read from the compact cell's file.
    robot_curves: Option<RobotCurves>,
    tables: BTreeMap<String, Table>,
}

impl CellData {
    /// A compact cell in `dir`.
    pub fn new(dir: &Path, spec: &Spec) -> CellData {
        CellData { dir: dir.to_path_buf(), spec: spec.clone(), curves: None, robot_curves: None, tables: BTreeMap::new() }
    }

    /// A full run in `dir`: its training log's curves and per-robot curves
    /// in blocks of `block` episodes, exactly as its compact form would
    /// hold them, and its evaluation tables (the same files as there).
    pub fn of_run(dir: &Path, spec: &Spec, block: usize) -> Result<CellData> {
        let log = dir.join("episodes.csv");
        let mut d = CellData::new(dir, spec);
        d.curves = Some(curves_from_log(&log, block)?);
        d.robot_curves = Some(robot_curves_from_log(&log, block)?);
        Ok(d)
    }

    pub fn curves(&mut self) -> Result<&Curves> {
        if self.curves.is_none() {
            self.curves = Some(read_curves(&self.dir.join("curves.csv"))?);
        }
        Ok(self.curves.as_ref().expect("just read"))
    }

    /// `eval_<label>_episodes.csv` (label `snapshots`: the snapshot evaluation).
    pub fn eval(&mut self, label: &str) -> Result<&Table> {
        self.table(&format!("eval_{label}_episodes.csv"))
    }

    /// The table an evaluation column is in: `eval_<label>_contacts.csv`
    /// for the contact split, `eval_<label>_episodes.csv` otherwise.
    pub fn eval_with(&mut self, label: &str, column: &str) -> Result<&Table> {
        if super::claims::CONTACT_COLUMNS.contains(&column) {
            self.table(&format!("eval_{label}_contacts.csv"))
        } else {
            self.eval(label)
        }
    }

    /// `eval_<label>_robots.csv`: one row per controller, episode and robot.
    pub fn eval_robots(&mut self, label: &str) -> Result<&Table> {
        self.table(&format!("eval_{label}_robots.csv"))
    }

    /// `robot_curves.csv`, if the cell was compacted with per-robot curves.
    pub fn robot_curves(&self) -> Result<Option<RobotCurves>> {
        if let Some(r) = &self.robot_curves {
            return Ok(Some(r.clone()));
        }
        let path = self.dir.join(ROBOT_CURVES);
        if path.is_file() {
            Ok(Some(read_robot_curves(&path)?))
        } else {
            Ok(None)
        }
    }

    /// The learner diagnostics (`learner_diagnostics.csv`), if the cell has them.
    pub fn diagnostics(&mut self) -> Result<Option<&Table>> {
        let file = crate::experiment::diagnostics::DIAGNOSTICS_FILE;
        if !self.dir.join(file).is_file() {
            return Ok(None);
        }
        self.table(file).map(Some)
    }

    fn table(&mut self, file: &str) -> Result<&Table> {
        if !self.tables.contains_key(file) {
            let path = self.dir.join(file);
            // Named without the directory: the note lands in REPORT.md,
            // which must not depend on where the cells were reported from.
            if !path.is_file() {
                return Err(ReportError::Data(format!("the cell has no {file} (compacted before it was kept?)")));
            }
            let t = Table::read(&path)?;
            self.tables.insert(file.to_string(), t);
        }
        Ok(&self.tables[file])
    }
}

/// The measure's value on `cell`, one per evaluation label (one for the
/// training-log measures). `against` replaces the measure's controller
/// ([`Against::Controller`]) or its window ([`Against::Window`]) for the
/// compared side of a paired comparison; `None` or a group: as written.
pub fn measure(m: &Measure, cell: &mut CellData, against: Option<&Against>) -> Result<Vec<f64>> {
    let controller = match against {
        Some(Against::Controller(c)) => Some(c.as_str()),
        _ => None,
    };
    match m {
        Measure::Training { column, from, to, per } => {
            let (from, to) = match against {
                Some(Against::Window { from, to }) => (*from, *to),
                Some(Against::FromFirstUpdate { length }) => first_update_window(cell, *length)?,
                _ => (*from, *to),
            };
            let div = per.of(&cell.spec);
            let c = cell.curves()?;
            Ok(vec![window_mean(c, column, from, to)? / div])
        }
        Measure::Drift { column, from } => Ok(vec![drift(cell.curves()?, column, *from)?]),
        Measure::Settling { column, level, per } => {
            let bound = level * per.of(&cell.spec);
            Ok(vec![settling_episode(cell.curves()?, column, bound)? as f64])
        }
        Measure::Oscillation { column, reference, from, relative_to } => {
            let (unit_a, unit_b) = (oscillation_unit(column, *relative_to, &cell.spec)?, oscillation_unit(reference, *relative_to, &cell.spec)?);
            let c = cell.curves()?;
            let (a, b) = (oscillation(c, column, *from, *relative_to)? / unit_a, oscillation(c, reference, *from, *relative_to)? / unit_b);
            if !(b > 0.0) {
                return Err(ReportError::Data(format!("{}: the reference column {reference} does not vary over the window, the ratio is undefined", cell.dir.display())));
            }
            Ok(vec![a / b])
        }
        Measure::Eval { labels, controller: ctl, column, per, reduce } => {
            let div = per.of(&cell.spec);
            let ctl = controller.unwrap_or(ctl);
            labels.iter().map(|l| eval_value(cell.eval_with(l, column)?, ctl, column, *reduce).map(|v| v / div)).collect()
        }
        Measure::EvalGap { labels, controller: ctl } => {
            let ctl = controller.unwrap_or(ctl);
            labels.iter().map(|l| gap_difference(cell.eval(l)?, ctl)).collect()
        }
        Measure::EvalEnclosed { labels, controller: ctl, within, per } => {
            let bound = within * per.of(&cell.spec);
            let ctl = controller.unwrap_or(ctl);
            labels.iter().map(|l| enclosed_within(cell, l, ctl, bound)).collect()
        }
        Measure::TargetLearned => Ok(vec![target_learned(cell.eval("snapshots")?)?]),
    }
}

/// The change of the least-squares line through the block means whose
/// middle lies in `[from, 1)` of training, across that window, relative to
/// the mean magnitude there (absolute value).
pub fn drift(c: &Curves, column: &str, from: f64) -> Result<f64> {
    let values = c.column(column)?;
    let n = c.total() as f64;
    let points: Vec<(f64, f64)> = (0..values.len())
        .map(|i| (c.block_start[i] as f64 + c.episodes[i] as f64 / 2.0, values[i]))
        .filter(|&(x, _)| x >= from * n)
        .collect();
    if points.len() < 2 {
        return Err(ReportError::Data(format!("{column}: fewer than 2 training blocks lie within [{from}, 1) of {n} episodes, no line to fit")));
    }
    let k = points.len() as f64;
    let slope = crate::stats::least_squares_slope(&points).expect("at least 2 points");
    let level = points.iter().map(|p| p.1.abs()).sum::<f64>() / k;
    if !(level > 0.0) {
        return Err(ReportError::Data(format!("{column}: its mean magnitude over [{from}, 1) of training is {level}, a relative change is undefined")));
    }
    Ok((slope * n * (1.0 - from) / level).abs())
}

/// The fraction of `controller`'s evaluation episodes of `label` that end
/// enclosed with every robot's final |e_rho| at most `bound`.
fn enclosed_within(cell: &mut CellData, label: &str, controller: &str, bound: f64) -> Result<f64> {
    let robots = cell.eval_robots(label)?;
    let robots_file = robots.file.clone();
    let mut off_ring: BTreeMap<usize, bool> = BTreeMap::new();
    for r in robots.rows_where("controller", controller)? {
        let episode: usize = robots.get(r, "episode")?.parse().map_err(|e| ReportError::malformed(&robots.file, format!("episode: {e}")))?;
        let far = robots.number(r, "final_abs_e_rho")? > bound;
        *off_ring.entry(episode).or_insert(false) |= far;
    }
    let episodes = cell.eval(label)?;
    let (mut good, mut total) = (0usize, 0usize);
    for r in episodes.rows_where("controller", controller)? {
        let episode: usize = episodes.get(r, "episode")?.parse().map_err(|e| ReportError::malformed(&episodes.file, format!("episode: {e}")))?;
        let far = *off_ring.get(&episode).ok_or_else(|| ReportError::Data(format!("{robots_file} has no robot rows of {controller:?} episode {episode}")))?;
        total += 1;
        if episodes.number(r, "enclosed")? == 1.0 && !far {
            good += 1;
        }
    }
    if total == 0 {
        return Err(ReportError::Data(format!("{} has no rows of controller {controller:?}", episodes.file)));
    }
    Ok(good as f64 / total as f64)
}


/// Episode-weighted mean of the blocks whose middle lies in `[from, to)`
/// of training.
pub fn window_mean(c: &Curves, column: &str, from: f64, to: f64) -> Result<f64> {
    let values = c.column(column)?;
    window_mean_by(c, from, to, |i| Ok(values[i]))
}

/// The episode at which the block holding the learners' first update
/// starts: the probe of `learner_diagnostics.csv` before the first one that
/// counts updates (0 if that is the first probe). Probes come every
/// [`crate::experiment::diagnostics::DIAGNOSTICS_EVERY`] episodes, the
/// report's block, so the start is a block boundary.
pub fn first_update_episode(cell: &mut CellData) -> Result<usize> {
    let t = cell.diagnostics()?.ok_or_else(|| ReportError::Data(format!("the cell has no {}: the first update cannot be dated", crate::experiment::diagnostics::DIAGNOSTICS_FILE)))?;
    let mut probes: Vec<(usize, bool)> = Vec::with_capacity(t.rows.len());
    for row in 0..t.rows.len() {
        probes.push((t.count(row, "episode")?, t.number(row, "updates")? > 0.0));
    }
    let first = probes.iter().filter(|p| p.1).map(|p| p.0).min().ok_or_else(|| ReportError::Data(format!("{}: no learner ever updated", t.file)))?;
    Ok(probes.iter().map(|p| p.0).filter(|&e| e < first).max().unwrap_or(0))
}

/// The window `[from, to)` (fractions of training) of `length` of training
/// from the block in which the first update falls ([`first_update_episode`]).
pub fn first_update_window(cell: &mut CellData, length: f64) -> Result<(f64, f64)> {
    let start = first_update_episode(cell)? as f64;
    let n = cell.curves()?.total() as f64;
    let from = start / n;
    if from + length > 1.0 {
        return Err(ReportError::Data(format!("the first update falls at episode {start} of {n}: {length} of training from there runs past the end")));
    }
    Ok((from, from + length))
}

/// The episodes `[first, end)` of the blocks whose middle lies in `[from,
/// to)` of training (what a window's mean averages), `None` if none does.
pub fn window_episodes(c: &Curves, from: f64, to: f64) -> Option<(usize, usize)> {
    let n = c.total() as f64;
    let inside: Vec<usize> = (0..c.block_start.len()).filter(|&i| (from * n..to * n).contains(&(c.block_start[i] as f64 + c.episodes[i] as f64 / 2.0))).collect();
    Some((c.block_start[*inside.first()?], c.block_start[*inside.last()?] + c.episodes[*inside.last()?]))
}

/// Episode-weighted mean of `value(block)` over the blocks whose middle
/// lies in `[from, to)` of training.
fn window_mean_by(c: &Curves, from: f64, to: f64, value: impl Fn(usize) -> Result<f64>) -> Result<f64> {
    let n = c.total() as f64;
    let (mut sum, mut weight) = (0.0, 0.0);
    for (i, &start) in c.block_start.iter().enumerate() {
        let s = start as f64 + c.episodes[i] as f64 / 2.0;
        if s >= from * n && s < to * n {
            sum += value(i)? * c.episodes[i] as f64;
            weight += c.episodes[i] as f64;
        }
    }
    if weight == 0.0 {
        return Err(ReportError::Data(format!("no training block lies within [{from}, {to}) of {n} episodes")));
    }
    Ok(sum / weight)
}

/// The first episode from which every block mean of `column` is <= `bound`;
/// the number of training episodes if the last block is above it.
pub fn settling_episode(c: &Curves, column: &str, bound: f64) -> Result<usize> {
    let values = c.column(column)?;
    match values.iter().rposition(|&v| v > bound) {
        None => Ok(0),
        Some(i) if i + 1 == values.len() => Ok(c.total()),
        Some(i) => Ok(c.block_start[i + 1]),
    }
}

/// The episode-to-episode spread of `column` from the fraction `from` of
/// training on, episode-weighted over the blocks: the within-block sd
/// ([`Relative::Threshold`]; divide by [`oscillation_unit`]), or the
/// within-block sd / block mean ([`Relative::Level`]).
pub fn oscillation(c: &Curves, column: &str, from: f64, relative_to: Relative) -> Result<f64> {
    let sd = c.column(&sd_column(column))?;
    match relative_to {
        Relative::Threshold => window_mean_by(c, from, 1.0, |i| Ok(sd[i])),
        Relative::Level => {
            let mean = c.column(column)?;
            window_mean_by(c, from, 1.0, |i| {
                if !(mean[i] > 0.0) {
                    return Err(ReportError::Data(format!("{column}: block from episode {} has mean {}, its coefficient of variation is undefined", c.block_start[i], mean[i])));
                }
                Ok(sd[i] / mean[i])
            })
        }
    }
}

/// What [`oscillation`] of `column` is divided by: the column's own
/// termination threshold ([`Relative::Threshold`]; the three errors only),
/// or 1 ([`Relative::Level`], already relative).
pub fn oscillation_unit(column: &str, relative_to: Relative, spec: &Spec) -> Result<f64> {
    let per = match (relative_to, column) {
        (Relative::Level, _) => Per::One,
        (Relative::Threshold, "final_abs_e_rho") => Per::TerminateRho,
        (Relative::Threshold, "final_abs_e_phi") => Per::TerminatePhi,
        (Relative::Threshold, "final_abs_e_omega") => Per::TerminateOmega,
        (Relative::Threshold, _) => return Err(ReportError::Data(format!("column {column:?} has no termination threshold: measure its oscillation relative_to: Level"))),
    };
    Ok(per.of(spec))
}

pub(crate) fn eval_value(t: &Table, controller: &str, column: &str, reduce: Reduce) -> Result<f64> {
    let rows: Vec<usize> = t.rows_where("controller", controller)?.collect();
    if rows.is_empty() {
        return Err(ReportError::Data(format!("{} has no rows of controller {controller:?}", t.file)));
    }
    let values: Vec<f64> = rows.iter().map(|&r| t.number(r, column)).collect::<Result<_>>()?;
    let n = values.len() as f64;
    Ok(match reduce {
        Reduce::Mean => values.iter().sum::<f64>() / n,
        Reduce::ZeroRate => values.iter().filter(|&&v| v == 0.0).count() as f64 / n,
    })
}

fn gap_difference(t: &Table, controller: &str) -> Result<f64> {
    let mut diffs = Vec::new();
    for r in t.rows_where("controller", controller)? {
        let (a, b) = (t.get(r, "gap_ahead")?, t.get(r, "gap_behind")?);
        if !a.is_empty() && !b.is_empty() {
            diffs.push(t.number(r, "gap_ahead")? - t.number(r, "gap_behind")?);
        }
    }
    if diffs.is_empty() {
        return Err(ReportError::Data(format!("{}: the target never moved in the episodes of {controller:?}; no gap ahead of it", t.file)));
    }
    Ok(diffs.iter().sum::<f64>() / diffs.len() as f64)
}

/// Mean obstacle distance of the untrained target minus the trained one,
/// both against the final robots.
fn target_learned(t: &Table) -> Result<f64> {
    let (untrained, trained) = target_distances(t)?;
    Ok(untrained - trained)
}

/// The target's mean obstacle distance against the final robots: untrained
/// (the target of episode 0), then trained (the final target).
pub fn target_distances(t: &Table) -> Result<(f64, f64)> {
    let robots_at: Vec<usize> = (0..t.rows.len()).map(|r| t.count(r, "robots_at")).collect::<Result<_>>()?;
    let last = robots_at.iter().copied().max().ok_or_else(|| ReportError::Data(format!("{} is empty", t.file)))?;
    let mean_at = |target_at: usize| -> Result<f64> {
        let mut xs = Vec::new();
        for r in 0..t.rows.len() {
            if robots_at[r] == last && t.count(r, "target_at")? == target_at {
                xs.push(t.number(r, "target_obstacle_distance")?);
            }
        }
        if xs.is_empty() {
            return Err(ReportError::Data(format!("{} has no rows of the final robots against the target of episode {target_at}", t.file)));
        }
        Ok(xs.iter().sum::<f64>() / xs.len() as f64)
    };
    Ok((mean_at(0)?, mean_at(last)?))
}

/// The snapshot curve: (training episode, mean target-obstacle distance) of
/// the co-trained pairs.
pub fn snapshot_curve(t: &Table) -> Result<Vec<(usize, f64)>> {
    let mut by: BTreeMap<usize, (f64, usize)> = BTreeMap::new();
    for r in 0..t.rows.len() {
        let (a, b) = (t.count(r, "robots_at")?, t.count(r, "target_at")?);
        if a == b {
            let e = by.entry(a).or_insert((0.0, 0));
            e.0 += t.number(r, "target_obstacle_distance")?;
            e.1 += 1;
        }
    }
    Ok(by.into_iter().map(|(k, (s, n))| (k, s / n as f64)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::compact::CURVE_COLUMNS;

    fn curves(values: &[f64], block: usize) -> Curves {
        let mut c = Curves::default();
        for (i, &v) in values.iter().enumerate() {
            c.block_start.push(i * block);
            c.episodes.push(block);
            c.columns.entry("x".into()).or_default().push(v);
            c.columns.entry("y".into()).or_default().push(1.0 + (i % 2) as f64 * 0.1);
            c.columns.entry("x_sd".into()).or_default().push(v / 2.0);
            c.columns.entry("final_abs_e_phi".into()).or_default().push(1.0);
            c.columns.entry("final_abs_e_phi_sd".into()).or_default().push(0.1 * i as f64);
        }
        c
    }

    #[test]
    fn windows_settling_and_spread_by_hand() {
        let c = curves(&[5.0, 3.0, 1.0, 0.5, 2.0, 0.4, 0.3, 0.2, 0.1, 0.1], 10);
        assert_eq!(window_mean(&c, "x", 0.9, 1.0).unwrap(), 0.1);
        assert_eq!(window_mean(&c, "x", 0.0, 0.2).unwrap(), 4.0);
        // The last block above 1.0 is block 4 (2.0): settled from episode 50.
        assert_eq!(settling_episode(&c, "x", 1.0).unwrap(), 50);
        assert_eq!(settling_episode(&c, "x", 10.0).unwrap(), 0);
        assert_eq!(settling_episode(&c, "x", 0.05).unwrap(), 100, "never settles: the run's length");
    }

    #[test]
    fn oscillation_is_the_within_block_spread_in_threshold_or_level_units() {
        let c = curves(&[5.0, 3.0, 1.0, 0.5, 2.0, 0.4, 0.3, 0.2, 0.1, 0.1], 10);
        let spec = crate::spec::load_file(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/reproductions/sim1_no_priority.ron"))).unwrap();
        // x_sd = x / 2 in every block: coefficient of variation 1/2 throughout.
        assert_eq!(oscillation(&c, "x", 0.5, Relative::Level).unwrap(), 0.5);
        assert_eq!(oscillation_unit("x", Relative::Level, &spec).unwrap(), 1.0);
        // phi's sd over blocks 5..9 is 0.5..0.9, mean 0.7, in units of the phi threshold.
        let expected = (0.5 + 0.6000000000000001 + 0.7000000000000001 + 0.8 + 0.9) / 5.0 / spec.episode.terminate.phi;
        let phi = oscillation(&c, "final_abs_e_phi", 0.5, Relative::Threshold).unwrap() / oscillation_unit("final_abs_e_phi", Relative::Threshold, &spec).unwrap();
        assert!((phi - expected).abs() < 1e-12);
        let e = oscillation_unit("x", Relative::Threshold, &spec).unwrap_err().to_string();
        assert!(e.contains("no termination threshold"), "{e}");
        assert!(oscillation(&c, "y", 0.5, Relative::Level).is_err(), "y has no sd column");
    }

    #[test]
    fn drift_is_the_fitted_change_across_the_window_relative_to_its_level() {
        // Blocks of 10 episodes with middles 5, 15, ..., 95; the last 20 %
        // holds the middles 85 and 95.
        let c = curves(&[5.0, 3.0, 1.0, 0.5, 2.0, 0.4, 0.3, 0.2, 10.0, 12.0], 10);
        // Slope 0.2 per episode, times 20 episodes, over the level 11.
        assert!((drift(&c, "x", 0.8).unwrap() - 4.0 / 11.0).abs() < 1e-12);
        let flat = curves(&[1.0; 10], 10);
        assert_eq!(drift(&flat, "x", 0.5).unwrap(), 0.0);
        let falling = curves(&[10.0, 9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0], 10);
        // A fall counts like a rise: slope -0.1, over 50 episodes, level 3.
        assert!((drift(&falling, "x", 0.5).unwrap() - 5.0 / 3.0).abs() < 1e-12);
        assert!(drift(&c, "x", 0.95).unwrap_err().to_string().contains("fewer than 2"));
        let zero = curves(&[0.0; 10], 10);
        assert!(drift(&zero, "x", 0.5).unwrap_err().to_string().contains("undefined"));
    }

    #[test]
    fn a_target_counts_as_enclosed_only_with_every_robot_near_the_ring() {
        let dir = std::env::temp_dir().join(format!("encircle-enclosed-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("eval_circle_episodes.csv"), "controller,episode,enclosed\nlearned,0,1\nlearned,1,1\nlearned,2,0\nlearned,3,1\nbaseline,0,1\n").unwrap();
        // Episode 1: robot 1 is 0.3 m off the ring, so its hull is no encirclement.
        let robots = "controller,episode,robot,final_abs_e_rho\nlearned,0,0,0.01\nlearned,0,1,0.02\nlearned,1,0,0.01\nlearned,1,1,0.3\nlearned,2,0,0.01\nlearned,2,1,0.01\nlearned,3,0,0.1\nlearned,3,1,0.0\nbaseline,0,0,0.0\nbaseline,0,1,0.0\n";
        std::fs::write(dir.join("eval_circle_robots.csv"), robots).unwrap();
        let spec = crate::spec::load_file(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/reproductions/sim2_moving.ron"))).unwrap();
        let mut cell = CellData::new(&dir, &spec);
        assert_eq!(enclosed_within(&mut cell, "circle", "learned", 0.125).unwrap(), 0.5);
        assert_eq!(enclosed_within(&mut cell, "circle", "learned", 1.0).unwrap(), 0.75, "the hull alone");
        let m = Measure::EvalEnclosed { labels: vec!["circle".into()], controller: "learned".into(), within: 0.5, per: Per::RhoStar };
        assert_eq!(measure(&m, &mut cell, None).unwrap(), [0.5], "rho*/2 = 0.125 m");
        assert_eq!(measure(&m, &mut cell, Some(&Against::Controller("baseline".into()))).unwrap(), [1.0]);
        std::fs::write(dir.join("eval_circle_robots.csv"), "controller,episode,robot,final_abs_e_rho\nlearned,0,0,0.01\n").unwrap();
        let mut cell = CellData::new(&dir, &spec);
        let e = enclosed_within(&mut cell, "circle", "learned", 0.125).unwrap_err().to_string();
        assert!(e.contains("eval_circle_robots.csv has no robot rows of \"learned\" episode 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_window_against_replaces_the_training_window() {
        let dir = std::env::temp_dir().join(format!("encircle-window-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let c = curves(&[5.0, 3.0, 1.0, 0.5, 2.0, 0.4, 0.3, 0.2, 0.1, 0.1], 10);
        // curves.csv with every column; the reward carries x, the rest 0.
        let names: Vec<String> = CURVE_COLUMNS.iter().map(|c| c.to_string()).chain(CURVE_COLUMNS.iter().map(|c| sd_column(c))).collect();
        let mut text = format!("block_start,episodes,{}\n", names.join(","));
        for i in 0..10 {
            let values: Vec<String> = names.iter().map(|n| if n == "reward" { c.columns["x"][i].to_string() } else { "0".into() }).collect();
            text += &format!("{},{},{}\n", c.block_start[i], c.episodes[i], values.join(","));
        }
        std::fs::write(dir.join("curves.csv"), text).unwrap();
        let spec = crate::spec::load_file(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/reproductions/sim1_no_priority.ron"))).unwrap();
        let mut cell = CellData::new(&dir, &spec);
        let m = Measure::Training { column: "reward".into(), from: 0.9, to: 1.0, per: Per::One };
        assert_eq!(measure(&m, &mut cell, None).unwrap(), [0.1]);
        assert_eq!(measure(&m, &mut cell, Some(&Against::Window { from: 0.0, to: 0.2 })).unwrap(), [4.0]);
        assert_eq!(measure(&m, &mut cell, Some(&Against::Group("other".into()))).unwrap(), [0.1], "a group is measured as written");
        // Probes every 10 episodes; the learners first count updates at
        // the probe after episode 30, so the first update falls in the
        // block of episodes 20-29, and a window of 20 % from there holds
        // episodes 20-39 (the rise is measured from the first trained
        // policies, not from the warm-up's).
        let probes = "episode,learner,updates\n10,0,0\n10,1,0\n20,0,0\n20,1,0\n30,0,12\n30,1,12\n40,0,50\n40,1,50\n";
        std::fs::write(dir.join(crate::experiment::diagnostics::DIAGNOSTICS_FILE), probes).unwrap();
        let mut cell = CellData::new(&dir, &spec);
        assert_eq!(first_update_episode(&mut cell).unwrap(), 20);
        let from_update = Against::FromFirstUpdate { length: 0.2 };
        assert_eq!(measure(&m, &mut cell, Some(&from_update)).unwrap(), [0.75]);
        let (from, to) = first_update_window(&mut cell, 0.2).unwrap();
        assert_eq!(window_episodes(cell.curves().unwrap(), from, to), Some((20, 40)));
        assert!(first_update_window(&mut cell, 0.9).is_err(), "a window past the end of training is an error");
        std::fs::write(dir.join(crate::experiment::diagnostics::DIAGNOSTICS_FILE), "episode,learner,updates\n10,0,0\n").unwrap();
        let mut cell = CellData::new(&dir, &spec);
        assert!(first_update_episode(&mut cell).unwrap_err().to_string().contains("no learner ever updated"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn eval_reductions_and_the_gap() {
        let t = Table {
            file: "t".into(),
            headers: ["controller", "contacts", "gap_ahead", "gap_behind"].map(String::from).to_vec(),
            rows: [["learned", "0", "2.0", "1.0"], ["learned", "3", "", ""], ["learned", "0", "1.0", "1.5"], ["baseline", "1", "1", "1"]]
                .map(|r| r.map(String::from).to_vec())
                .to_vec(),
        };
        assert_eq!(eval_value(&t, "learned", "contacts", Reduce::Mean).unwrap(), 1.0);
        assert_eq!(eval_value(&t, "learned", "contacts", Reduce::ZeroRate).unwrap(), 2.0 / 3.0);
        assert_eq!(gap_difference(&t, "learned").unwrap(), 0.25, "episodes without a heading are skipped");
        assert!(eval_value(&t, "do_nothing", "contacts", Reduce::Mean).is_err());
    }

    #[test]
    fn the_target_gain_compares_untrained_and_final_target_against_the_final_robots() {
        let rows = [["0", "0", "9.0"], ["10", "10", "0.2"], ["10", "10", "0.4"], ["10", "0", "0.5"], ["10", "0", "0.7"], ["5", "5", "1.0"]];
        let t = Table {
            file: "s".into(),
            headers: ["robots_at", "target_at", "target_obstacle_distance"].map(String::from).to_vec(),
            rows: rows.map(|r| r.map(String::from).to_vec()).to_vec(),
        };
        // Untrained target 0.6 m from obstacles on average, trained 0.3 m.
        assert!((target_learned(&t).unwrap() - 0.3).abs() < 1e-12);
        assert_eq!(snapshot_curve(&t).unwrap(), [(0, 9.0), (5, 1.0), (10, 0.30000000000000004)]);
    }
}
