//! The study-level tables and figures, computed from the cells' output files
//! alone (never from wall times or logs), in cell order, so their bytes do
//! not depend on how, where or in which order the cells ran.
//!
//! Writes into `DIR/aggregate/`:
//! - `cells.csv`: one row per cell, its training log's final window (the last
//!   10 % of episodes, robots averaged) and its learned policy's evaluation
//!   on the training motion;
//! - `evals.csv`: every row of every cell's `eval_<label>.csv`, prefixed by
//!   the cell;
//! - `variants.csv` and `variants.md`: per (spec, variant), each metric of
//!   `cells.csv` over the seeds: mean, sample standard deviation, min, max;
//! - `training_<spec>.png`: robot 1's training curves, mean over seeds, one
//!   line per variant.

use super::cell::{cell_state, eval_labels, same_spec, CellState};
use super::plan::{Cell, Study};
use crate::experiment::manifest::{read_manifest, read_recorded};
use crate::experiment::{CsvSink, Fixed, Staging, F6};
use super::error::{Result, StudyError};
use std::path::{Path, PathBuf};

/// What [`aggregate`] wrote.
#[derive(Clone, Debug)]
pub struct AggregateReport {
    pub files: Vec<PathBuf>,
    /// Cells trained outside encircle, left out (they have no training
    /// log): `encircle report` decides claims on their evaluations.
    pub left_out: Vec<String>,
}

/// The metrics of one cell, in `cells.csv` column order.
const METRICS: [&str; 10] = [
    "train_final_abs_e_rho",
    "train_final_abs_e_phi",
    "train_final_abs_e_omega",
    "train_collisions",
    "train_reward",
    "eval_final_abs_e_rho",
    "eval_final_abs_e_phi",
    "eval_final_abs_e_omega",
    "eval_enclosure_rate",
    "eval_collisions_per_episode",
];

#[derive(serde::Serialize)]
struct CellRow<'a> {
    cell: usize,
    name: &'a str,
    spec: String,
    variant: &'a str,
    seed: u64,
    episodes: usize,
    window: usize,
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
    mean: F6,
    sd: F6,
    min: F6,
    max: F6,
}

/// Merges the cells of a study in `out` into `out/aggregate/`. Refuses,
/// naming them, when any cell is missing, unfinished (by its manifest), run
/// under another spec than the study now resolves to, or holds a file that
/// no longer matches the sha256 its manifest records; nothing is written then.
pub fn aggregate(study: &Study, cells: &[Cell], out: &Path) -> Result<AggregateReport> {
    let left_out: Vec<String> = cells.iter().filter(|c| !c.trained_here()).map(|c| c.name.clone()).collect();
    let own: Vec<Cell> = cells.iter().filter(|c| c.trained_here()).cloned().collect();
    let cells = own.as_slice();
    let mut unfinished = Vec::new();
    for c in cells {
        if !same_spec(c, &c.dir(out))? {
            unfinished.push(format!(
                "cell {} ({}): run under another spec than this study now resolves to (was the study file edited, or --paper-scale given or left out?)",
                c.index, c.name
            ));
            continue;
        }
        let why = match cell_state(c, out, &study.eval)? {
            CellState::Finished => continue,
            CellState::Fresh if !c.dir(out).exists() => "not started",
            CellState::Fresh => "started, no checkpoint yet",
            CellState::Interrupted => "interrupted (resume it: it has a checkpoint)",
            CellState::Trained => "trained, evaluation missing",
        };
        unfinished.push(format!("cell {} ({}): {why}", c.index, c.name));
    }
    if !unfinished.is_empty() {
        return Err(StudyError::Unfinished { unfinished, cells: cells.len(), out: out.to_path_buf() });
    }
    for c in cells {
        check_recorded(study, c, out)?;
    }
    let values: Vec<[f64; 10]> = cells.iter().map(|c| cell_metrics(c, out)).collect::<Result<_>>()?;
    let dir = out.join("aggregate");
    std::fs::create_dir_all(&dir).map_err(StudyError::io("create", &dir))?;
    let mut staged = Staging::new(&dir);
    write_cells(&mut staged, cells, &values)?;
    write_evals(&mut staged, study, cells, out)?;
    write_variants(&mut staged, study, cells, &values)?;
    let figures = write_figures(study, cells, out, &dir)?;
    let mut files: Vec<PathBuf> = staged.commit()?.iter().map(|f| dir.join(f)).collect();
    files.extend(figures);
    Ok(AggregateReport { files, left_out })
}

/// A finished cell must still hold the bytes its manifest records: the
/// files the aggregate reads (which must be recorded), and every other file
/// the manifest lists (`eval_train_episodes.csv`, the policies, ...), which
/// the aggregate does not read but vouches for by counting the cell.
fn check_recorded(study: &Study, c: &Cell, out: &Path) -> Result<()> {
    let dir = c.dir(out);
    let m = read_manifest(&dir)?.ok_or_else(|| StudyError::NoManifest { index: c.index, name: c.name.clone() })?;
    let mut files = vec!["episodes.csv".to_string()];
    files.extend(eval_labels(&study.eval, c).iter().map(|l| format!("eval_{l}.csv")));
    files.extend(m.files.keys().filter(|f| !files.contains(f)).cloned().collect::<Vec<_>>());
    for f in files {
        read_recorded(&m, &dir, &f).map_err(StudyError::cell(c.index, &c.name, String::new()))?;
    }
    Ok(())
}

/// Episodes in a training log's final window: the last 10 %, at least one.
fn window(episodes: usize) -> usize {
    (episodes / 10).max(1)
}

/// A cell's metrics (see [`METRICS`]).
fn cell_metrics(c: &Cell, out: &Path) -> Result<[f64; 10]> {
    let dir = c.dir(out);
    let train = train_window(&dir.join("episodes.csv"), c.spec.episode.episodes)?;
    let eval = learned_eval(&dir.join("eval_train.csv"))?;
    Ok([train[0], train[1], train[2], train[3], train[4], eval[0], eval[1], eval[2], eval[3], eval[4]])
}

/// Means over the final window of (final |e_rho|, |e_phi|, |e_omega|,
/// collisions, reward), each first averaged over the robots of an episode.
fn train_window(path: &Path, episodes: usize) -> Result<[f64; 5]> {
    let (mut r, h) = open_csv(path)?;
    let col = |n: &str| h.iter().position(|c| c == n).ok_or_else(|| malformed(path, format!("no column {n:?}")));
    let cols = [col("final_abs_e_rho")?, col("final_abs_e_phi")?, col("final_abs_e_omega")?, col("collisions")?, col("reward")?];
    let (ep, learner) = (col("episode")?, col("learner")?);
    let first = episodes - window(episodes);
    let (mut sums, mut rows) = ([0.0f64; 5], 0usize);
    for rec in r.records() {
        let rec = rec.map_err(|e| malformed(path, format!("bad row: {e}")))?;
        if &rec[learner] == "target" || rec[ep].parse::<usize>().map(|e| e < first).unwrap_or(true) {
            continue;
        }
        for (s, &i) in sums.iter_mut().zip(&cols) {
            *s += rec[i].parse::<f64>().map_err(|e| malformed(path, format!("column {:?} is not a number: {e}", &h[i])))?;
        }
        rows += 1;
    }
    if rows == 0 {
        return Err(malformed(path, format!("no robot rows in the final {} episodes", window(episodes))));
    }
    Ok(sums.map(|s| s / rows as f64))
}

/// The learned controller's row of an eval table: final |e_rho|, |e_phi|,
/// |e_omega|, enclosure rate, collisions per episode.
fn learned_eval(path: &Path) -> Result<[f64; 5]> {
    let (mut r, h) = open_csv(path)?;
    let col = |n: &str| h.iter().position(|c| c == n).ok_or_else(|| malformed(path, format!("no column {n:?}")));
    let cols = [col("final_abs_e_rho")?, col("final_abs_e_phi")?, col("final_abs_e_omega")?, col("enclosure_rate")?, col("collisions_per_episode")?];
    let ctl = col("controller")?;
    for rec in r.records() {
        let rec = rec.map_err(|e| malformed(path, format!("bad row: {e}")))?;
        if &rec[ctl] == "learned" {
            let mut v = [0.0; 5];
            for (x, &i) in v.iter_mut().zip(&cols) {
                *x = rec[i].parse().map_err(|e| malformed(path, format!("column {:?} is not a number: {e}", &h[i])))?;
            }
            return Ok(v);
        }
    }
    Err(malformed(path, "no row for the learned controller".into()))
}

fn write_cells(staged: &mut Staging, cells: &[Cell], values: &[[f64; 10]]) -> Result<()> {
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
            window: window(c.spec.episode.episodes),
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
            let (mut r, headers) = open_csv(&file)?;
            if sink.is_none() {
                let mut header = vec!["cell".to_string(), "name".into(), "label".into()];
                header.extend(headers.iter().map(str::to_string));
                let h: Vec<&str> = header.iter().map(String::as_str).collect();
                sink = Some(staged.table("evals.csv", &h)?);
            }
            for rec in r.records() {
                let rec = rec.map_err(|e| malformed(&file, format!("bad row: {e}")))?;
                let mut row = vec![c.index.to_string(), c.name.clone(), label.clone()];
                row.extend(rec.iter().map(str::to_string));
                sink.as_mut().expect("created above").row(&row)?;
            }
        }
    }
    Ok(sink.expect("a study has at least one cell").close()?)
}

/// A cell's CSV output opened for reading, with its header.
fn open_csv(path: &Path) -> Result<(csv::Reader<std::fs::File>, csv::StringRecord)> {
    let csv_err = |source| StudyError::Csv { path: path.to_path_buf(), source };
    let mut r = csv::Reader::from_path(path).map_err(csv_err)?;
    let h = r.headers().map_err(csv_err)?.clone();
    Ok((r, h))
}

fn malformed(path: &Path, reason: String) -> StudyError {
    StudyError::Malformed { path: path.to_path_buf(), reason }
}

/// Mean, sample standard deviation (0 for one seed), min and max.
pub fn describe(xs: &[f64]) -> (f64, f64, f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let ss: f64 = xs.iter().map(|x| (x - mean) * (x - mean)).sum();
    let sd = if xs.len() > 1 { (ss / (n - 1.0)).sqrt() } else { 0.0 };
    (mean, sd, xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// The (spec, variant) groups in cell order, each with its cells' indices.
fn groups(cells: &[Cell]) -> Vec<(String, Vec<usize>)> {
    let mut g: Vec<(String, Vec<usize>)> = Vec::new();
    for c in cells {
        match g.iter_mut().find(|(name, _)| *name == c.group()) {
            Some((_, v)) => v.push(c.index),
            None => g.push((c.group(), vec![c.index])),
        }
    }
    g
}

fn write_variants(staged: &mut Staging, study: &Study, cells: &[Cell], values: &[[f64; 10]]) -> Result<()> {
    let mut csv = staged.rows("variants.csv")?;
    let mut md = format!(
        "# Study {}: per variant over seeds\n\nMean ± sample standard deviation over the seeds (min to max in brackets). Training columns: the last 10 % of episodes, robots averaged; evaluation: the learned policies on the training motion.\n\n| spec-variant | seeds |",
        study.name
    );
    for m in METRICS {
        md.push_str(&format!(" {m} |"));
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---|".repeat(METRICS.len()));
    md.push('\n');
    for (group, members) in groups(cells) {
        md.push_str(&format!("| {group} | {} |", members.len()));
        for (m, metric) in METRICS.iter().enumerate() {
            let xs: Vec<f64> = members.iter().map(|&i| values[i][m]).collect();
            let (mean, sd, min, max) = describe(&xs);
            csv.record(&VariantRow { group: &group, metric, seeds: xs.len(), mean: Fixed(mean), sd: Fixed(sd), min: Fixed(min), max: Fixed(max) })?;
            md.push_str(&format!(" {mean:.4} ± {sd:.4} [{min:.4}, {max:.4}] |"));
        }
        md.push('\n');
    }
    csv.close()?;
    Ok(staged.write("variants.md", md.as_bytes())?)
}

/// Element-wise mean of several runs' series (cut to the shortest).
fn mean_series(runs: &[crate::plot::TrainingSeries]) -> crate::plot::TrainingSeries {
    let n = runs.iter().map(|s| s.episode.len()).min().unwrap_or(0);
    let k = runs.len() as f64;
    let avg = |f: fn(&crate::plot::TrainingSeries) -> &Vec<f64>| (0..n).map(|i| runs.iter().map(|s| f(s)[i]).sum::<f64>() / k).collect();
    crate::plot::TrainingSeries {
        episode: runs[0].episode[..n].to_vec(),
        e_rho: avg(|s| &s.e_rho),
        e_phi: avg(|s| &s.e_phi),
        e_omega: avg(|s| &s.e_omega),
        collisions: avg(|s| &s.collisions),
        reward: avg(|s| &s.reward),
    }
}

fn write_figures(study: &Study, cells: &[Cell], out: &Path, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut specs: Vec<String> = cells.iter().map(Cell::spec_stem).collect();
    specs.dedup();
    for spec in specs {
        let mut lines = Vec::new();
        for (group, members) in groups(cells).into_iter().filter(|(_, m)| cells[m[0]].spec_stem() == spec) {
            let runs: Vec<_> = members.iter().map(|&i| crate::plot::read_training_csv(&cells[i].dir(out).join("episodes.csv"), "0")).collect::<Result<_, _>>()?;
            lines.push((format!("{} ({} seeds)", group, runs.len()), mean_series(&runs)));
        }
        let refs: Vec<(&str, &crate::plot::TrainingSeries)> = lines.iter().map(|(n, s)| (n.as_str(), s)).collect();
        let path = dir.join(format!("training_{spec}.png"));
        crate::plot::plot_comparison(&refs, &format!("study {}: {spec}, robot 1 in training, mean over seeds", study.name), &path)?;
        files.push(path);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn describe_by_hand() {
        let (mean, sd, min, max) = describe(&[1.0, 2.0, 6.0]);
        assert_eq!((mean, min, max), (3.0, 1.0, 6.0));
        assert!((sd - (7.0f64).sqrt()).abs() < 1e-12, "sample sd of 1, 2, 6 is sqrt(7): {sd}");
        assert_eq!(describe(&[4.0]), (4.0, 0.0, 4.0, 4.0));
    }

    #[test]
    fn the_final_window_is_a_tenth_and_never_empty() {
        assert_eq!((window(5000), window(9), window(1)), (500, 1, 1));
    }
}
