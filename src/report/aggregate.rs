//! `encircle study --aggregate`: a study's cells summarised with the
//! report's own measures and statistics, without a claims file. Each cell's
//! training log is cut into the report's blocks ([`super::block_for`] of
//! [`super::DEFAULT_BLOCK`]) exactly as its compact form would be, every
//! metric is a report [`Measure`], the summary over seeds is the report's
//! mean and IQM with stratified-bootstrap intervals, and the collapse mark
//! is the report's default [`CollapseRule`]: the aggregate and the report
//! agree on what every number means. (The report reads the compact files,
//! rounded to six decimals; the aggregate the full logs. Their numbers
//! agree to that rounding, and a robot within that of the collapse bound
//! could be marked by one and not the other.) It reads the cells' output
//! files alone, so its bytes do not depend on how, where or in which order
//! the cells ran. Cells are listed in cell order, groups in name order (the
//! report's), and a figure's reference levels are its first group's.
//!
//! Writes into `DIR/aggregate/`:
//! - `cells.csv`: one row per cell: its robots' training curves over the
//!   final 10 % of episodes (at least the last block), its learned policy's evaluation on the
//!   training motion (means over the episodes), and how many of its robots
//!   collapsed;
//! - `evals.csv`: every row of every cell's `eval_<label>.csv`, prefixed by
//!   the cell;
//! - `variants.csv` and `variants.md`: per (spec, variant), each metric of
//!   `cells.csv` over the seeds: mean and IQM, each with its bootstrap
//!   interval, min and max;
//! - `training_<spec>.png`: the report's training panels for every variant
//!   of the spec, the IQM over seeds with its pointwise band, one colour a
//!   variant, the seeds of collapsed cells dashed, and every robot's |e_rho|
//!   with the collapsed ones bold.

use super::claims::{BootstrapSpec, Measure, Per, Reduce};
use super::compact::Curves;
use super::collapse::{collapse_of, CollapseRule};
use super::error::{ReportError, Result};
use super::figure_data::group_figure;
use super::measure::{measure, CellData};
use super::{block_for, figures, CollapseByCell, DEFAULT_BLOCK};
use crate::experiment::{CsvSink, Fixed, Staging, F6};
use crate::stats::{stratified_bootstrap, BootstrapConfig, Estimate, Statistic};
use crate::study::{eval_labels, finished_cells, Cell, Study};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What [`aggregate`] wrote.
#[derive(Clone, Debug)]
pub struct AggregateReport {
    pub files: Vec<PathBuf>,
    /// Cells trained outside encircle, left out (they have no training
    /// log): `encircle report` decides claims on their evaluations.
    pub left_out: Vec<String>,
}

/// The bootstrap of the summary's intervals: `reproductions/claims.ron`'s.
/// Each (group, metric) draws from its own stream, named by both.
pub const AGGREGATE_BOOTSTRAP: BootstrapSpec = BootstrapSpec { seed: 12, resamples: 10_000, confidence_pct: 95.0 };

/// The final window of training, as a share of the episodes.
const FINAL_WINDOW: (f64, f64) = (0.9, 1.0);

/// The metrics of one cell, in `cells.csv` column order: training-curve
/// columns over the final window, then evaluation columns of the learned
/// controller on the training motion.
const METRICS: [(&str, Source); 10] = [
    ("train_final_abs_e_rho", Source::Training("final_abs_e_rho")),
    ("train_final_abs_e_phi", Source::Training("final_abs_e_phi")),
    ("train_final_abs_e_omega", Source::Training("final_abs_e_omega")),
    ("train_collisions", Source::Training("collisions")),
    ("train_reward", Source::Training("reward")),
    ("eval_final_abs_e_rho", Source::Eval("final_abs_e_rho")),
    ("eval_final_abs_e_phi", Source::Eval("final_abs_e_phi")),
    ("eval_final_abs_e_omega", Source::Eval("final_abs_e_omega")),
    ("eval_enclosure_rate", Source::Eval("enclosed")),
    ("eval_collisions_per_episode", Source::Eval("collisions")),
];

/// Where a metric comes from.
#[derive(Clone, Copy)]
enum Source {
    /// A column of the training curves.
    Training(&'static str),
    /// A column of the training motion's evaluation episodes.
    Eval(&'static str),
}

impl Source {
    /// The report's measure of this metric, over the training window that
    /// starts at the share `from` of the episodes.
    fn measure(self, from: f64) -> Measure {
        match self {
            Source::Training(column) => Measure::Training { column: column.into(), from, to: FINAL_WINDOW.1, per: Per::One },
            Source::Eval(column) => Measure::Eval { labels: vec!["train".into()], controller: "learned".into(), column: column.into(), per: Per::One, reduce: Reduce::Mean },
        }
    }
}

#[derive(serde::Serialize)]
struct CellRow<'a> {
    cell: usize,
    name: &'a str,
    spec: String,
    variant: &'a str,
    seed: u64,
    episodes: usize,
    /// Episodes per block of the training curves.
    block: usize,
    collapsed_robots: usize,
    train_final_abs_e_rho: F6,
    train_final_abs_e_phi: F6,
    train_final_abs_e_omega: F6,
    train_collisions: F6,
    train_reward: F6,
    eval_final_abs_e_rho: F6,
    eval_final_abs_e_phi: F6,
    eval_final_abs_e_omega: F6,
    eval_enclosure_rate: F6,
    eval_collisions_per_episode: F6,
}

#[derive(serde::Serialize)]
struct VariantRow<'a> {
    group: &'a str,
    metric: &'a str,
    seeds: usize,
    /// Seeds with a collapsed robot.
    collapsed_seeds: usize,
    mean: F6,
    mean_lo: F6,
    mean_hi: F6,
    iqm: F6,
    iqm_lo: F6,
    iqm_hi: F6,
    min: F6,
    max: F6,
}

/// One group's summary of one metric over its seeds.
struct Summary {
    mean: Estimate,
    iqm: Estimate,
    min: f64,
    max: f64,
}

/// Merges the cells of a study in `out` into `out/aggregate/`. Refuses,
/// naming them, when any cell is missing, unfinished, run under another
/// spec or changed since its run ([`finished_cells`]); nothing is written then.
pub fn aggregate(study: &Study, cells: &[Cell], out: &Path) -> Result<AggregateReport> {
    let finished = finished_cells(study, cells, out)?;
    let cells = finished.cells.as_slice();
    if cells.is_empty() {
        return Err(ReportError::Data(format!(
            "every cell of study {} is trained outside encircle: there is no training log to aggregate (`encircle report` decides claims on their evaluations)",
            study.name
        )));
    }
    let mut data: BTreeMap<String, CellData> = BTreeMap::new();
    let mut by_cell = CollapseByCell::new();
    let mut values = Vec::with_capacity(cells.len());
    for c in cells {
        let (d, collapse, v) = cell_summary(c, out).map_err(ReportError::within(format!("cell {} ({})", c.index, c.name)))?;
        by_cell.insert(c.name.clone(), collapse);
        data.insert(c.name.clone(), d);
        values.push(v);
    }
    let dir = out.join("aggregate");
    std::fs::create_dir_all(&dir).map_err(ReportError::io("create", &dir))?;
    let mut staged = Staging::new(&dir);
    write_cells(&mut staged, cells, &values, &by_cell)?;
    write_evals(&mut staged, study, cells, out)?;
    write_variants(&mut staged, study, cells, &values, &by_cell)?;
    let figures = write_figures(study, cells, &by_cell, &mut data, &dir)?;
    let mut files: Vec<PathBuf> = staged.commit()?.iter().map(|f| dir.join(f)).collect();
    files.extend(figures);
    Ok(AggregateReport { files, left_out: finished.left_out })
}

/// A cell's data, its collapse outcome and its metrics (see [`METRICS`]).
fn cell_summary(c: &Cell, out: &Path) -> Result<(CellData, super::collapse::CellCollapse, [f64; 10])> {
    let mut d = CellData::of_run(&c.dir(out), &c.spec, cell_block(c))?;
    let robots = d.robot_curves()?.expect("computed from the run's log");
    let collapse = collapse_of(c, &robots, d.diagnostics()?, &CollapseRule::default())?;
    let from = window_start(d.curves()?);
    let mut v = [0.0; 10];
    for (x, (_, source)) in v.iter_mut().zip(METRICS) {
        *x = measure(&source.measure(from), &mut d, None)?[0];
    }
    Ok((d, collapse, v))
}

/// Where the final window starts, as a share of training: the last 10 %
/// of the episodes, or the last block where that holds no block's middle
/// (a run of a few episodes, such as a smoke test's).
fn window_start(c: &Curves) -> f64 {
    let total = c.total() as f64;
    let last_middle = match (c.block_start.last(), c.episodes.last()) {
        (Some(&s), Some(&e)) => s as f64 + e as f64 / 2.0,
        _ => return FINAL_WINDOW.0,
    };
    FINAL_WINDOW.0.min(last_middle / total)
}

/// Episodes per block of a cell's training curves.
fn cell_block(c: &Cell) -> usize {
    block_for(DEFAULT_BLOCK, c.spec.episode.episodes)
}

fn collapsed_robots(by_cell: &CollapseByCell, c: &Cell) -> usize {
    by_cell.get(&c.name).map_or(0, |k| k.collapsed.len())
}

fn write_cells(staged: &mut Staging, cells: &[Cell], values: &[[f64; 10]], by_cell: &CollapseByCell) -> Result<()> {
    let mut csv = staged.rows("cells.csv")?;
    for (c, v) in cells.iter().zip(values) {
        let f = |i: usize| Fixed(v[i]);
        csv.record(&CellRow {
            cell: c.index,
            name: &c.name,
            spec: c.spec_stem(),
            variant: &c.variant,
            seed: c.seed,
            episodes: c.spec.episode.episodes,
            block: cell_block(c),
            collapsed_robots: collapsed_robots(by_cell, c),
            train_final_abs_e_rho: f(0),
            train_final_abs_e_phi: f(1),
            train_final_abs_e_omega: f(2),
            train_collisions: f(3),
            train_reward: f(4),
            eval_final_abs_e_rho: f(5),
            eval_final_abs_e_phi: f(6),
            eval_final_abs_e_omega: f(7),
            eval_enclosure_rate: f(8),
            eval_collisions_per_episode: f(9),
        })?;
    }
    Ok(csv.close()?)
}

/// Every cell's eval tables in one long table: `cell, name, label` and the
/// table's own columns.
fn write_evals(staged: &mut Staging, study: &Study, cells: &[Cell], out: &Path) -> Result<()> {
    let mut sink: Option<CsvSink> = None;
    for c in cells {
        for label in eval_labels(&study.eval, c) {
            let file = c.dir(out).join(format!("eval_{label}.csv"));
            let csv_err = |source| ReportError::Csv { path: file.clone(), source };
            let mut r = csv::Reader::from_path(&file).map_err(csv_err)?;
            let headers = r.headers().map_err(csv_err)?.clone();
            if sink.is_none() {
                let mut header = vec!["cell".to_string(), "name".into(), "label".into()];
                header.extend(headers.iter().map(str::to_string));
                let h: Vec<&str> = header.iter().map(String::as_str).collect();
                sink = Some(staged.table("evals.csv", &h)?);
            }
            for rec in r.records() {
                let rec = rec.map_err(|e| ReportError::malformed(file.display(), format!("bad row: {e}")))?;
                let mut row = vec![c.index.to_string(), c.name.clone(), label.clone()];
                row.extend(rec.iter().map(str::to_string));
                sink.as_mut().expect("created above").row(&row)?;
            }
        }
    }
    Ok(sink.expect("a study has at least one cell").close()?)
}

/// The stream of a (group, metric) summary (see [`crate::rng::keyed_index`]).
fn summary_stream(group: &str, metric: &str) -> u32 {
    crate::rng::keyed_index(&format!("aggregate\u{1f}{group}\u{1f}{metric}"))
}

/// Mean and IQM over the seeds with their bootstrap intervals, min and max.
fn summarise(xs: &[f64], group: &str, metric: &str) -> Result<Summary> {
    let b = AGGREGATE_BOOTSTRAP;
    let cfg = BootstrapConfig { resamples: b.resamples, confidence_pct: b.confidence_pct };
    let mut rng = crate::rng::bootstrap_stream(b.seed, summary_stream(group, metric));
    let seeds = [xs.to_vec()];
    let mean = stratified_bootstrap(&seeds, Statistic::Mean, &cfg, &mut rng)?;
    let iqm = stratified_bootstrap(&seeds, Statistic::Iqm, &cfg, &mut rng)?;
    let min = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Ok(Summary { mean, iqm, min, max })
}

fn write_variants(staged: &mut Staging, study: &Study, cells: &[Cell], values: &[[f64; 10]], by_cell: &CollapseByCell) -> Result<()> {
    let mut csv = staged.rows("variants.csv")?;
    let mut md = format!(
        "# Study {}: per variant over seeds\n\nIQM over the seeds [its {:.0} % bootstrap interval] (mean, then min to max, in `variants.csv`), the report's statistics. Training columns: the robots' training curves over the last 10 % of episodes; evaluation: the learned policies on the training motion, mean over episodes. Collapsed: seeds with a robot in collapse (the report's default rule).\n\n| spec-variant | seeds | collapsed |",
        study.name, AGGREGATE_BOOTSTRAP.confidence_pct
    );
    for (m, _) in METRICS {
        md.push_str(&format!(" {m} |"));
    }
    md.push_str("\n|---|---|---|");
    md.push_str(&"---|".repeat(METRICS.len()));
    md.push('\n');
    let by_name: BTreeMap<&str, &[f64; 10]> = cells.iter().map(|c| c.name.as_str()).zip(values).collect();
    for (group, members) in super::groups(cells) {
        let collapsed_seeds = members.iter().filter(|c| collapsed_robots(by_cell, c) > 0).count();
        md.push_str(&format!("| {group} | {} | {collapsed_seeds} |", members.len()));
        for (m, (metric, _)) in METRICS.iter().enumerate() {
            let xs: Vec<f64> = members.iter().map(|c| by_name[c.name.as_str()][m]).collect();
            let s = summarise(&xs, &group, metric)?;
            csv.record(&VariantRow {
                group: &group,
                metric,
                seeds: xs.len(),
                collapsed_seeds,
                mean: Fixed(s.mean.point),
                mean_lo: Fixed(s.mean.ci.lo),
                mean_hi: Fixed(s.mean.ci.hi),
                iqm: Fixed(s.iqm.point),
                iqm_lo: Fixed(s.iqm.ci.lo),
                iqm_hi: Fixed(s.iqm.ci.hi),
                min: Fixed(s.min),
                max: Fixed(s.max),
            })?;
            md.push_str(&format!(" {} [{}, {}] |", super::format::num(s.iqm.point), super::format::num(s.iqm.ci.lo), super::format::num(s.iqm.ci.hi)));
        }
        md.push('\n');
    }
    csv.close()?;
    Ok(staged.write("variants.md", md.as_bytes())?)
}

/// One figure per spec: every variant's curves (see the module doc).
fn write_figures(study: &Study, cells: &[Cell], by_cell: &CollapseByCell, data: &mut BTreeMap<String, CellData>, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut specs: Vec<String> = Vec::new();
    for s in cells.iter().map(Cell::spec_stem) {
        if !specs.contains(&s) {
            specs.push(s);
        }
    }
    for spec in specs {
        let mut groups = Vec::new();
        for (group, members) in super::groups(cells).into_iter().filter(|(_, m)| m[0].spec_stem() == spec) {
            groups.push(group_figure(&group, &members, by_cell, AGGREGATE_BOOTSTRAP.seed, data)?);
        }
        let refs: Vec<_> = groups.iter().collect();
        let path = dir.join(format!("training_{spec}.png"));
        let title = format!("study {}: {spec}, IQM over seeds and its 95 % interval, one colour a variant", study.name);
        figures::write_groups(&path, &refs, &title)?;
        files.push(path);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_metric_is_a_measure_the_claims_file_accepts() {
        for (name, source) in METRICS {
            let checked = super::super::claims::check_measure(&source.measure(FINAL_WINDOW.0), &super::super::claims::Decide::AtMost(1.0));
            assert!(checked.is_ok(), "{name}: {checked:?}");
        }
    }

    /// The aggregate's numbers of a full run are the report's numbers of the
    /// same run compacted (to the compact files' six decimals).
    #[test]
    fn a_run_summarised_in_full_is_its_compact_cell_measured_by_the_report() {
        let run = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/quick/sim1_priority");
        let spec = crate::spec::load_file(&run.join("spec.ron")).unwrap();
        let block = block_for(DEFAULT_BLOCK, spec.episode.episodes);
        let compact = std::env::temp_dir().join(format!("encircle-aggregate-compact-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&compact);
        super::super::compact::compact_cell(&run, &compact, block).unwrap();
        let mut full = CellData::of_run(&run, &spec, block).unwrap();
        let mut small = CellData::new(&compact, &spec);
        let from = window_start(full.curves().unwrap());
        for (name, source) in METRICS {
            let a = measure(&source.measure(from), &mut full, None).unwrap()[0];
            let b = measure(&source.measure(from), &mut small, None).unwrap()[0];
            assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "{name}: {a} in full, {b} compacted");
        }
        let (a, b) = (full.robot_curves().unwrap().unwrap(), small.robot_curves().unwrap().unwrap());
        assert_eq!(a.robots.len(), b.robots.len());
        for (x, y) in a.robots.iter().zip(&b.robots) {
            assert_eq!(x.block_start, y.block_start);
            let (x, y) = (x.column("final_abs_e_rho").unwrap(), y.column("final_abs_e_rho").unwrap());
            assert!(x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 1e-6), "robot curves differ");
        }
        std::fs::remove_dir_all(&compact).unwrap();
    }

    /// `write_cells` fills the metric columns by position: they must be
    /// [`METRICS`], in its order.
    #[test]
    fn the_cells_table_names_its_metric_columns_as_metrics_does() {
        let row = CellRow { cell: 0, name: "c", spec: "s".into(), variant: "v", seed: 1, episodes: 1, block: 1, collapsed_robots: 0,
            train_final_abs_e_rho: Fixed(0.0), train_final_abs_e_phi: Fixed(0.0), train_final_abs_e_omega: Fixed(0.0), train_collisions: Fixed(0.0), train_reward: Fixed(0.0),
            eval_final_abs_e_rho: Fixed(0.0), eval_final_abs_e_phi: Fixed(0.0), eval_final_abs_e_omega: Fixed(0.0), eval_enclosure_rate: Fixed(0.0), eval_collisions_per_episode: Fixed(0.0) };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(&row).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let names: Vec<&str> = METRICS.iter().map(|m| m.0).collect();
        assert_eq!(&header[header.len() - METRICS.len()..], names.as_slice());
    }

    #[test]
    fn the_final_window_is_the_last_tenth_or_at_least_the_last_block() {
        let curves = |blocks: &[(usize, usize)]| Curves { block_start: blocks.iter().map(|b| b.0).collect(), episodes: blocks.iter().map(|b| b.1).collect(), ..Curves::default() };
        let long: Vec<(usize, usize)> = (0..100).map(|i| (i * 50, 50)).collect();
        assert_eq!(window_start(&curves(&long)), 0.9);
        // Three blocks of two episodes: the last block's middle is episode 5 of 6.
        assert_eq!(window_start(&curves(&[(0, 2), (2, 2), (4, 2)])), 5.0 / 6.0);
    }

    #[test]
    fn a_summary_is_the_reports_mean_and_iqm_and_its_stream_is_named() {
        let xs = [1.0, 2.0, 3.0, 4.0, 100.0];
        let s = summarise(&xs, "g", "m").unwrap();
        assert_eq!((s.min, s.max), (1.0, 100.0));
        assert_eq!(s.mean.point, 22.0);
        assert_eq!(s.iqm.point, crate::stats::iqm(&xs).unwrap());
        assert!(s.iqm.ci.lo <= s.iqm.point && s.iqm.point <= s.iqm.ci.hi);
        assert_eq!(summarise(&xs, "g", "m").unwrap().iqm.ci.lo, s.iqm.ci.lo, "the same stream each time");
        assert_ne!(summary_stream("g", "m"), summary_stream("g", "n"));
    }
}
