//! What the report's figures show, computed once, in the measure and
//! statistics stages, before anything is drawn: the per-seed block curves
//! of each group with each seed's collapse mark (the report's collapse
//! rule, [`super::collapse`], as `COLLAPSE.md` and `collapse_cells.csv`
//! give it), the IQM over seeds with its pointwise bootstrap band, the
//! reference levels of each panel, every robot's |e_rho| curve with its
//! collapse mark, and Sim III's snapshot curves with the mean over seeds
//! and its pointwise bootstrap band. [`super::figures`] draws these numbers
//! and reads no file.

use super::claims::{Against, Per, Reduce};
use super::compact::Curves;
use super::measure::{eval_value, snapshot_curve, target_distances, CellData};
use super::{CollapseByCell, RowResult};
use crate::rng::bootstrap_stream;
use crate::stats::{stratified_bootstrap, BootstrapConfig, Statistic};
use crate::study::Cell;
use super::error::Result;
use std::collections::BTreeMap;

/// Resamples of the pointwise bands (each block of each panel).
const BAND_RESAMPLES: usize = 1000;

/// The stream of a group's pointwise bands of its training curves, named
/// by the group (see [`crate::rng::keyed_index`]): a figure does not change
/// when groups are added to the study or run.
pub(super) fn band_stream(group: &str) -> u32 {
    crate::rng::keyed_index(&format!("band\u{1f}{group}"))
}

/// The stream of a group's pointwise bands of its snapshot figure
/// (`target_obstacles_<group>.png`), named by the figure and the group
/// (group names hold no unit separator, so no group's training bands share it).
pub(super) fn snapshot_band_stream(group: &str) -> u32 {
    crate::rng::keyed_index(&format!("band\u{1f}target_obstacles\u{1f}{group}"))
}

/// The training panels (Figs. 7, 8, 10, 13 a-e): curve column, caption,
/// unit, and whether the quantity's natural origin is 0 (an error, a count;
/// not the reward), which decides how its axis may be cut
/// ([`crate::plot::axis`]).
pub const PANELS: [(&str, &str, &str, bool); 5] = [
    ("final_abs_e_rho", "(a) |rho - rho*| at episode end", "m", true),
    ("final_abs_e_phi", "(b) |phi - phi*| at episode end", "rad", true),
    ("final_abs_e_omega", "(c) |omega - omega*| at episode end", "rad/s", true),
    ("collisions", "(d) safe-distance violations per episode", "count", true),
    ("reward", "(e) cumulative reward per episode", "reward", false),
];

/// The unit of the early-termination threshold of each error panel.
const PANEL_THRESHOLD: [Option<Per>; 5] = [Some(Per::TerminateRho), Some(Per::TerminatePhi), Some(Per::TerminateOmega), None, None];

/// What a horizontal reference line stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelKind {
    /// The spec's early-termination threshold.
    Threshold,
    /// The baseline controller's evaluation level.
    Baseline,
    /// The do-nothing controller's evaluation level (may lie far off the
    /// curves: the figure gives its value instead of widening the scale).
    DoNothing,
}

/// A horizontal reference line of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    pub value: f64,
    pub label: String,
    pub kind: LevelKind,
}

/// One robot's block means of |e_rho| in one seed.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotLine {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub collapsed: bool,
}

/// One group's curves: x (block start), per-seed values and collapse
/// marks, IQM and band per panel, reference levels per panel and per-robot
/// lines.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupCurves {
    pub name: String,
    pub x: Vec<f64>,
    /// Panel -> seed -> block.
    pub seeds: Vec<Vec<Vec<f64>>>,
    /// Seed -> whether its cell collapsed (the report's collapse rule);
    /// `None` for a cell without per-robot curves, whose collapse is unknown.
    pub collapsed: Vec<Option<bool>>,
    /// Panel -> block: (IQM, lo, hi).
    pub band: Vec<Vec<(f64, f64, f64)>>,
    /// Panel -> reference lines.
    pub levels: Vec<Vec<Level>>,
    pub robots: Vec<RobotLine>,
}

/// Sim III's snapshot figure of one group: per seed, the target's mean
/// obstacle distance at each policy snapshot against its co-trained robots,
/// and the final robots' distance against the untrained target; each
/// seed's collapse mark; the mean over seeds at each snapshot with its
/// pointwise bootstrap band.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotSeries {
    pub group: String,
    pub per_seed: Vec<Vec<(usize, f64)>>,
    pub untrained: Vec<f64>,
    /// Seed -> whether its cell collapsed (`None`: unknown).
    pub collapsed: Vec<Option<bool>>,
    /// The snapshots every seed has (episodes behind both policies).
    pub x: Vec<f64>,
    /// Snapshot -> (mean over seeds, lo, hi).
    pub band: Vec<(f64, f64, f64)>,
}

/// Every number the report's figures draw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FigureData {
    /// The groups with training curves, in name order.
    pub curves: Vec<GroupCurves>,
    /// The group comparisons (C2) with data on both sides, in claims order.
    pub comparisons: Vec<(String, String)>,
    pub snapshots: Vec<SnapshotSeries>,
}

impl FigureData {
    /// The figure file names, in the order the report lists them.
    pub fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.curves.iter().map(|g| format!("curves_{}.png", g.name)).collect();
        v.extend(self.comparisons.iter().map(|(a, b)| format!("compare_{a}_vs_{b}.png")));
        v.extend(self.snapshots.iter().map(|s| format!("target_obstacles_{}.png", s.group)));
        v
    }

    /// The curves of group `name` (one of [`FigureData::curves`]).
    pub fn group(&self, name: &str) -> &GroupCurves {
        self.curves.iter().find(|g| g.name == name).expect("a comparison names groups with curves")
    }
}

/// What the figures need to know of the study and its verdicts.
pub struct Inputs<'a> {
    pub groups: &'a BTreeMap<String, Vec<&'a Cell>>,
    pub rows: &'a [RowResult],
    pub by_cell: &'a CollapseByCell,
    /// The claims file's bootstrap seed.
    pub seed: u64,
}

/// The figures' numbers from the cells' compact outputs.
pub fn figure_data(inputs: &Inputs<'_>, data: &mut BTreeMap<String, CellData>) -> Result<FigureData> {
    let with = groups_with_data(inputs.groups, data);
    let mut curves = Vec::with_capacity(with.len());
    for g in &with {
        curves.push(load_group(inputs, data, g)?);
    }
    let comparisons = comparisons(inputs.rows, &with);
    let mut snapshots = Vec::new();
    for g in &with {
        if let Some(s) = snapshot_series(g, &inputs.groups[g], inputs.by_cell, inputs.seed, data)? {
            snapshots.push(s);
        }
    }
    Ok(FigureData { curves, comparisons, snapshots })
}

/// Groups with training curves (trained by encircle, with data), in name order.
fn groups_with_data(groups: &BTreeMap<String, Vec<&Cell>>, data: &BTreeMap<String, CellData>) -> Vec<String> {
    groups.iter().filter(|(_, cells)| cells.iter().any(|c| c.trained_here() && data.contains_key(&c.name))).map(|(g, _)| g.clone()).collect()
}

/// Pairs (group, other) of the group comparisons with data on both sides.
fn comparisons(rows: &[RowResult], with_data: &[String]) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = Vec::new();
    for r in rows {
        if let Some(Against::Group(o)) = &r.against {
            let pair = (r.group.clone(), o.clone());
            if with_data.contains(&pair.0) && with_data.contains(&pair.1) && !v.contains(&pair) {
                v.push(pair);
            }
        }
    }
    v
}

/// Per-seed curves of every panel and the IQM over seeds with its
/// pointwise 95 % band, cut to the shortest seed.
fn group_curves(name: &str, curves: &[Curves], stream_index: u32, seed: u64) -> Result<GroupCurves> {
    let blocks = curves.iter().map(|c| c.block_start.len()).min().unwrap_or(0);
    let x: Vec<f64> = curves[0].block_start[..blocks].iter().map(|&b| b as f64).collect();
    let cfg = BootstrapConfig { resamples: BAND_RESAMPLES, confidence_pct: 95.0 };
    let mut rng = bootstrap_stream(seed, stream_index);
    let mut seeds = Vec::new();
    let mut band = Vec::new();
    for (col, _, _, _) in PANELS {
        let per_seed: Vec<Vec<f64>> = curves.iter().map(|c| c.column(col).map(|v| v[..blocks].to_vec())).collect::<Result<_>>()?;
        let mut b = Vec::with_capacity(blocks);
        for i in 0..blocks {
            let at: Vec<f64> = per_seed.iter().map(|s| s[i]).collect();
            let e = stratified_bootstrap(&[at], Statistic::Iqm, &cfg, &mut rng)?;
            b.push((e.point, e.ci.lo, e.ci.hi));
        }
        seeds.push(per_seed);
        band.push(b);
    }
    Ok(GroupCurves { name: name.to_string(), x, seeds, collapsed: Vec::new(), band, levels: (0..PANELS.len()).map(|_| Vec::new()).collect(), robots: Vec::new() })
}

/// The reference lines of each panel: the threshold of the error panels
/// (from the group's spec), and the baseline's and do-nothing's mean, over
/// the seeds, of the same column in the training-motion evaluation.
fn panel_levels(cells: &mut [&mut CellData]) -> Result<Vec<Vec<Level>>> {
    let mut levels: Vec<Vec<Level>> = (0..PANELS.len()).map(|_| Vec::new()).collect();
    let Some(first) = cells.first() else { return Ok(levels) };
    for (p, per) in PANEL_THRESHOLD.iter().enumerate() {
        if let Some(per) = per {
            levels[p].push(Level { value: per.of(&first.spec), label: "early-termination threshold".into(), kind: LevelKind::Threshold });
        }
    }
    for (controller, kind) in [("baseline", LevelKind::Baseline), ("do_nothing", LevelKind::DoNothing)] {
        for (p, (column, _, _, _)) in PANELS.iter().enumerate().take(4) {
            let mut values = Vec::new();
            for d in cells.iter_mut().filter(|d| d.dir.join("eval_train_episodes.csv").is_file()) {
                values.push(eval_value(d.eval("train")?, controller, column, Reduce::Mean)?);
            }
            if !values.is_empty() {
                let value = values.iter().sum::<f64>() / values.len() as f64;
                levels[p].push(Level { value, label: format!("{controller} (evaluation, mean of {} seeds)", values.len()), kind });
            }
        }
    }
    Ok(levels)
}

/// Every robot's |e_rho| curve of every cell with per-robot curves, marked
/// collapsed as the report's collapse rule found it.
fn robot_lines(by_cell: &CollapseByCell, cells: &[(&str, &CellData)]) -> Result<Vec<RobotLine>> {
    let mut out = Vec::new();
    for (name, d) in cells {
        let Some(rc) = d.robot_curves()? else { continue };
        let collapsed: Vec<usize> = by_cell.get(*name).map(|k| k.collapsed.iter().map(|c| c.robot).collect()).unwrap_or_default();
        for (robot, c) in rc.robots.iter().enumerate() {
            let x = c.block_start.iter().map(|&b| b as f64).collect();
            out.push(RobotLine { x, y: c.column("final_abs_e_rho")?.to_vec(), collapsed: collapsed.contains(&robot) });
        }
    }
    Ok(out)
}

fn load_group(inputs: &Inputs<'_>, data: &mut BTreeMap<String, CellData>, g: &str) -> Result<GroupCurves> {
    group_figure(g, &inputs.groups[g], inputs.by_cell, inputs.seed, data)
}

/// Whether cell `name` collapsed, as the report's collapse rule found it
/// (`None`: the cell has no per-robot curves to decide on).
fn cell_collapsed(by_cell: &CollapseByCell, name: &str) -> Option<bool> {
    by_cell.get(name).map(|k| k.is_collapsed())
}

/// The curves of group `name` (its `cells` with data in `data`): the
/// panels' per-seed curves with their IQM bands (streams seeded by
/// `seed`, keyed by the group), each seed and every robot's curve marked
/// collapsed as `by_cell` says, and the reference levels.
pub fn group_figure(name: &str, cells: &[&Cell], by_cell: &CollapseByCell, seed: u64, data: &mut BTreeMap<String, CellData>) -> Result<GroupCurves> {
    let mut curves = Vec::new();
    let mut collapsed = Vec::new();
    for c in cells {
        if let Some(d) = data.get_mut(&c.name) {
            curves.push(d.curves()?.clone());
            collapsed.push(cell_collapsed(by_cell, &c.name));
        }
    }
    let mut gc = group_curves(name, &curves, band_stream(name), seed)?;
    gc.collapsed = collapsed;
    let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).filter(|n| data.contains_key(*n)).collect();
    let mut with_data: Vec<&mut CellData> = data.iter_mut().filter(|(n, _)| names.contains(&n.as_str())).map(|(_, d)| d).collect();
    gc.levels = panel_levels(&mut with_data)?;
    let with_names: Vec<(&str, &CellData)> = names.iter().map(|n| (*n, &data[*n])).collect();
    gc.robots = robot_lines(by_cell, &with_names)?;
    Ok(gc)
}

/// The snapshot figure's numbers of group `g`, if any of its cells kept
/// policy snapshots (Sim III): each seed's curve and collapse mark (as
/// `by_cell` says), and the mean over seeds with its pointwise band (the
/// stream seeded by `seed`, keyed by the figure and the group).
fn snapshot_series(g: &str, cells: &[&Cell], by_cell: &CollapseByCell, seed: u64, data: &mut BTreeMap<String, CellData>) -> Result<Option<SnapshotSeries>> {
    let mut per_seed = Vec::new();
    let mut untrained = Vec::new();
    let mut collapsed = Vec::new();
    for c in cells {
        let Some(d) = data.get_mut(&c.name) else { continue };
        if !d.dir.join("eval_snapshots_episodes.csv").is_file() {
            continue;
        }
        let t = d.eval("snapshots")?;
        let curve = snapshot_curve(t)?;
        untrained.push(target_distances(t)?.0);
        per_seed.push(curve);
        collapsed.push(cell_collapsed(by_cell, &c.name));
    }
    if per_seed.is_empty() {
        return Ok(None);
    }
    let (x, band) = mean_band(&per_seed, snapshot_band_stream(g), seed)?;
    Ok(Some(SnapshotSeries { group: g.to_string(), per_seed, untrained, collapsed, x, band }))
}

/// The mean over seeds of `per_seed` at each snapshot every seed has (the
/// first seed's episodes), with its pointwise 95 % stratified-bootstrap
/// band drawn from stream `stream_index` of `seed`.
fn mean_band(per_seed: &[Vec<(usize, f64)>], stream_index: u32, seed: u64) -> Result<(Vec<f64>, Vec<(f64, f64, f64)>)> {
    let points = per_seed.iter().map(Vec::len).min().unwrap_or(0);
    let cfg = BootstrapConfig { resamples: BAND_RESAMPLES, confidence_pct: 95.0 };
    let mut rng = bootstrap_stream(seed, stream_index);
    let mut band = Vec::with_capacity(points);
    for i in 0..points {
        let at: Vec<f64> = per_seed.iter().map(|s| s[i].1).collect();
        let e = stratified_bootstrap(&[at], Statistic::Mean, &cfg, &mut rng)?;
        band.push((e.point, e.ci.lo, e.ci.hi));
    }
    Ok((per_seed[0][..points].iter().map(|p| p.0 as f64).collect(), band))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_snapshot_mean_has_its_band_from_its_own_stream() {
        let per_seed: Vec<Vec<(usize, f64)>> = vec![vec![(0, 0.4), (100, 0.5), (200, 0.6)], vec![(0, 0.5), (100, 0.6)], vec![(0, 0.6), (100, 0.4), (200, 0.5)]];
        let (x, band) = mean_band(&per_seed, snapshot_band_stream("g"), 7).unwrap();
        assert_eq!(x, vec![0.0, 100.0], "the snapshots every seed has");
        for (i, b) in band.iter().enumerate() {
            let mean = per_seed.iter().map(|s| s[i].1).sum::<f64>() / 3.0;
            assert!((b.0 - mean).abs() < 1e-12 && b.1 <= b.0 && b.0 <= b.2 && b.1 < b.2, "{b:?}");
        }
        assert_eq!(mean_band(&per_seed, snapshot_band_stream("g"), 7).unwrap().1, band, "the same stream each time");
        assert_ne!(snapshot_band_stream("g"), band_stream("g"), "the snapshot figure's band is not the training curves'");
    }
}
