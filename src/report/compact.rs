//! A cell's compact outputs: what the report needs and what is committed,
//! instead of the full run (tens of MB of per-episode CSV and policies).
//!
//! `cells/<cell>/` holds
//! - `curves.csv`: the training log in blocks of `block` episodes, each
//!   column the mean over the robots and the block's episodes, and its
//!   `<column>_sd`: the population sd, over the block's episodes, of the
//!   episode's robot mean (the episode-to-episode spread a per-episode
//!   curve shows, which the block mean averages away);
//! - `eval_<label>_episodes.csv` and (Sim III) `eval_snapshots_episodes.csv`,
//!   copied: one row per controller and seeded evaluation episode;
//! - `spec.ron` and `manifest.json`, copied: the manifest holds the sha256 of
//!   every full output (`episodes.csv`, the policies), so whoever re-runs a
//!   cell can check its bytes against these.

use crate::experiment::diagnostics::DIAGNOSTICS_FILE;
use crate::experiment::{write_atomic, CsvSink, F6, Fixed};
use crate::stats::population_sd;
use super::error::{ReportError, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// The training-log columns kept in `curves.csv`, robots averaged.
pub const CURVE_COLUMNS: [&str; 6] = ["final_abs_e_rho", "final_abs_e_phi", "final_abs_e_omega", "collisions", "reward", "enclosed"];

/// The training-log columns kept per robot in `robot_curves.csv`.
pub const ROBOT_CURVE_COLUMNS: [&str; 4] = ["final_abs_e_rho", "final_abs_e_phi", "final_abs_e_omega", "collisions"];

/// The per-robot training curves of a cell.
pub const ROBOT_CURVES: &str = "robot_curves.csv";

/// One block of one robot in `robot_curves.csv`.
#[derive(serde::Serialize)]
struct RobotCurveRow {
    block_start: usize,
    episodes: usize,
    robot: usize,
    final_abs_e_rho: F6,
    final_abs_e_phi: F6,
    final_abs_e_omega: F6,
    collisions: F6,
}

/// Block means per robot: `robot -> Curves` with [`ROBOT_CURVE_COLUMNS`]
/// (no `_sd` columns).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobotCurves {
    pub robots: Vec<Curves>,
}

/// Block means of each robot's rows of a training log `episodes.csv`, in
/// the same blocks as [`curves_from_log`].
pub fn robot_curves_from_log(path: &Path, block: usize) -> Result<RobotCurves> {
    let (mut r, headers) = open_log(path)?;
    let col = |name: &str| headers.iter().position(|h| h == name).ok_or_else(|| ReportError::malformed(path.display(), format!("no column {name:?}")));
    let (episode, learner) = (col("episode")?, col("learner")?);
    let idx: Vec<usize> = ROBOT_CURVE_COLUMNS.iter().map(|c| col(c)).collect::<Result<_>>()?;
    // (robot, block start) -> column sums and rows, in a fixed order.
    let mut sums: BTreeMap<(usize, usize), ([f64; ROBOT_CURVE_COLUMNS.len()], usize)> = BTreeMap::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| ReportError::malformed(path.display(), format!("row {}: {e}", line + 2)))?;
        let Ok(robot) = rec[learner].parse::<usize>() else { continue };
        let ep: usize = rec[episode].parse().map_err(|e| ReportError::malformed(path.display(), format!("row {}: episode: {e}", line + 2)))?;
        let entry = sums.entry((robot, ep / block * block)).or_insert(([0.0; ROBOT_CURVE_COLUMNS.len()], 0));
        for (k, &i) in idx.iter().enumerate() {
            entry.0[k] += rec[i].parse::<f64>().map_err(|e| ReportError::malformed(path.display(), format!("row {}: {}: {e}", line + 2, ROBOT_CURVE_COLUMNS[k])))?;
        }
        entry.1 += 1;
    }
    let mut out = RobotCurves::default();
    for ((robot, start), (s, rows)) in sums {
        if out.robots.len() <= robot {
            out.robots.resize(robot + 1, Curves::default());
        }
        let c = &mut out.robots[robot];
        c.block_start.push(start);
        c.episodes.push(rows);
        for (k, name) in ROBOT_CURVE_COLUMNS.iter().enumerate() {
            c.columns.entry(name.to_string()).or_default().push(s[k] / rows as f64);
        }
    }
    if out.robots.is_empty() {
        return Err(ReportError::Data(format!("{} has no robot rows", path.display())));
    }
    Ok(out)
}

fn write_robot_curves(curves: &RobotCurves, path: &Path) -> Result<()> {
    let mut sink = CsvSink::for_rows(path)?;
    for (robot, c) in curves.robots.iter().enumerate() {
        let v = |name: &str, i: usize| Fixed(c.columns[name][i]);
        for i in 0..c.block_start.len() {
            sink.record(&RobotCurveRow {
                block_start: c.block_start[i],
                episodes: c.episodes[i],
                robot,
                final_abs_e_rho: v("final_abs_e_rho", i),
                final_abs_e_phi: v("final_abs_e_phi", i),
                final_abs_e_omega: v("final_abs_e_omega", i),
                collisions: v("collisions", i),
            })?;
        }
    }
    Ok(sink.finish()?)
}

/// Reads a `robot_curves.csv`, refusing what a compaction cannot have
/// written (as [`read_curves`]): every robot's blocks tile the run.
pub fn read_robot_curves(path: &Path) -> Result<RobotCurves> {
    let t = Table::read(path)?;
    let want: Vec<String> = ["block_start", "episodes", "robot"].iter().chain(ROBOT_CURVE_COLUMNS.iter()).map(|c| c.to_string()).collect();
    check_header(&t, &want)?;
    let mut out = RobotCurves::default();
    let mut lines: Vec<Vec<usize>> = Vec::new();
    for row in 0..t.rows.len() {
        let robot = block_field(&t, row, "robot")?;
        if out.robots.len() <= robot {
            out.robots.resize(robot + 1, Curves::default());
            lines.resize(robot + 1, Vec::new());
        }
        lines[robot].push(row + 2);
        let c = &mut out.robots[robot];
        c.block_start.push(block_field(&t, row, "block_start")?);
        c.episodes.push(block_field(&t, row, "episodes")?);
        for name in ROBOT_CURVE_COLUMNS {
            c.columns.entry(name.to_string()).or_default().push(curve_value(&t, row, name)?);
        }
    }
    for (robot, c) in out.robots.iter().enumerate() {
        if c.block_start.is_empty() {
            return Err(ReportError::Data(format!("{}: no rows of robot {robot}", t.file)));
        }
        let blocks: Vec<(usize, usize)> = c.block_start.iter().copied().zip(c.episodes.iter().copied()).collect();
        check_tiling(&t.file, &blocks, &lines[robot])?;
    }
    Ok(out)
}

/// One block of `curves.csv`.
#[derive(serde::Serialize)]
struct CurveRow {
    block_start: usize,
    episodes: usize,
    final_abs_e_rho: F6,
    final_abs_e_phi: F6,
    final_abs_e_omega: F6,
    collisions: F6,
    reward: F6,
    enclosed: F6,
    final_abs_e_rho_sd: F6,
    final_abs_e_phi_sd: F6,
    final_abs_e_omega_sd: F6,
    collisions_sd: F6,
    reward_sd: F6,
    enclosed_sd: F6,
}

/// The name of a curve column's within-block spread.
pub fn sd_column(column: &str) -> String {
    format!("{column}_sd")
}

/// Block means of a training log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curves {
    pub block_start: Vec<usize>,
    pub episodes: Vec<usize>,
    /// Column name -> one value per block.
    pub columns: BTreeMap<String, Vec<f64>>,
}

impl Curves {
    /// Training episodes in all.
    pub fn total(&self) -> usize {
        self.episodes.iter().sum()
    }

    pub fn column(&self, name: &str) -> Result<&[f64]> {
        self.columns.get(name).map(|v| v.as_slice()).ok_or_else(|| ReportError::Data(format!("curves.csv has no column {name:?} (it has {})", CURVE_COLUMNS.join(", "))))
    }
}

/// Block means of the robots' rows of a training log `episodes.csv`
/// (the learned target's rows are left out).
pub fn curves_from_log(path: &Path, block: usize) -> Result<Curves> {
    let (mut r, headers) = open_log(path)?;
    let col = |name: &str| headers.iter().position(|h| h == name).ok_or_else(|| ReportError::malformed(path.display(), format!("no column {name:?}")));
    let episode = col("episode")?;
    let learner = col("learner")?;
    let idx: Vec<usize> = CURVE_COLUMNS.iter().map(|c| col(c)).collect::<Result<_>>()?;
    let mut curves = Curves::default();
    let mut block_acc = BlockAcc::default();
    let mut episode_acc = EpisodeAcc::default();
    let (mut current, mut last_episode) = (usize::MAX, usize::MAX);
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| ReportError::malformed(path.display(), format!("row {}: {e}", line + 2)))?;
        if rec[learner].parse::<usize>().is_err() {
            continue; // the learned target
        }
        let ep: usize = rec[episode].parse().map_err(|e| ReportError::malformed(path.display(), format!("row {}: episode: {e}", line + 2)))?;
        if ep != last_episode {
            episode_acc.flush_into(&mut block_acc);
            last_episode = ep;
        }
        let b = ep / block * block;
        if b != current {
            block_acc.flush_into(&mut curves, current);
            current = b;
        }
        for (k, &i) in idx.iter().enumerate() {
            let v = rec[i].parse::<f64>().map_err(|e| ReportError::malformed(path.display(), format!("row {}: {}: {e}", line + 2, CURVE_COLUMNS[k])))?;
            block_acc.sums[k] += v;
            episode_acc.sums[k] += v;
        }
        block_acc.rows += 1;
        episode_acc.rows += 1;
    }
    episode_acc.flush_into(&mut block_acc);
    block_acc.flush_into(&mut curves, current);
    if curves.block_start.is_empty() {
        return Err(ReportError::Data(format!("{} has no robot rows", path.display())));
    }
    Ok(curves)
}

/// The robot rows of the current episode.
#[derive(Default)]
struct EpisodeAcc {
    sums: [f64; CURVE_COLUMNS.len()],
    rows: usize,
}

impl EpisodeAcc {
    /// Adds the episode's robot means to the block and starts a new episode.
    fn flush_into(&mut self, block: &mut BlockAcc) {
        if self.rows == 0 {
            return;
        }
        for (k, s) in self.sums.iter().enumerate() {
            block.episode_means[k].push(s / self.rows as f64);
        }
        *self = EpisodeAcc::default();
    }
}

/// The robot rows and episode means of the current block.
#[derive(Default)]
struct BlockAcc {
    sums: [f64; CURVE_COLUMNS.len()],
    rows: usize,
    episode_means: [Vec<f64>; CURVE_COLUMNS.len()],
}

impl BlockAcc {
    /// Appends the block starting at `start` to `curves` and starts a new one.
    /// The mean is over the block's robot rows (every episode has the same
    /// robots, so it equals the mean of the episode means).
    fn flush_into(&mut self, curves: &mut Curves, start: usize) {
        if self.rows == 0 {
            return;
        }
        curves.block_start.push(start);
        curves.episodes.push(self.episode_means[0].len());
        for (k, c) in CURVE_COLUMNS.iter().enumerate() {
            curves.columns.entry(c.to_string()).or_default().push(self.sums[k] / self.rows as f64);
            curves.columns.entry(sd_column(c)).or_default().push(population_sd(&self.episode_means[k]).expect("a block holds at least one episode"));
        }
        *self = BlockAcc::default();
    }
}

fn write_curves(curves: &Curves, path: &Path) -> Result<()> {
    let mut sink = CsvSink::for_rows(path)?;
    let c = |name: &str, i: usize| Fixed(curves.columns[name][i]);
    for i in 0..curves.block_start.len() {
        sink.record(&CurveRow {
            block_start: curves.block_start[i],
            episodes: curves.episodes[i],
            final_abs_e_rho: c("final_abs_e_rho", i),
            final_abs_e_phi: c("final_abs_e_phi", i),
            final_abs_e_omega: c("final_abs_e_omega", i),
            collisions: c("collisions", i),
            reward: c("reward", i),
            enclosed: c("enclosed", i),
            final_abs_e_rho_sd: c("final_abs_e_rho_sd", i),
            final_abs_e_phi_sd: c("final_abs_e_phi_sd", i),
            final_abs_e_omega_sd: c("final_abs_e_omega_sd", i),
            collisions_sd: c("collisions_sd", i),
            reward_sd: c("reward_sd", i),
            enclosed_sd: c("enclosed_sd", i),
        })?;
    }
    Ok(sink.finish()?)
}

/// The columns of `curves.csv`, in the order [`write_curves`] writes them.
fn curve_file_columns() -> Vec<String> {
    let mut cols = vec!["block_start".to_string(), "episodes".to_string()];
    cols.extend(CURVE_COLUMNS.iter().map(|c| c.to_string()));
    cols.extend(CURVE_COLUMNS.iter().map(|c| sd_column(c)));
    cols
}

/// The range a curve column's block means can take: `enclosed` is a
/// fraction, the reward has any sign, everything else is a magnitude or a
/// count. `None`: unbounded.
fn curve_range(column: &str) -> Option<(f64, f64)> {
    match column {
        "reward" => None,
        "enclosed" => Some((0.0, 1.0)),
        // Errors, collisions and every within-block sd.
        _ => Some((0.0, f64::INFINITY)),
    }
}

/// A derived curves file (which no digest covers: it is written by the
/// compaction, not copied from the run) must be exactly what
/// [`write_curves`] or [`write_robot_curves`] writes: its header, and
/// blocks that start at episode 0 and follow each other without a gap.
fn check_header(t: &Table, want: &[String]) -> Result<()> {
    if t.headers != want {
        return Err(ReportError::Data(format!("{}: its columns are {:?}, not the {:?} a compaction writes", t.file, t.headers, want)));
    }
    Ok(())
}

/// A block column, parsed; a block of no episodes is an error.
fn block_field(t: &Table, row: usize, column: &str) -> Result<usize> {
    let v = t.get(row, column)?;
    let n: usize = v.parse().map_err(|e| ReportError::malformed(&t.file, format!("line {}, column {column}: {v:?} is not a count: {e}", row + 2)))?;
    if column == "episodes" && n == 0 {
        return Err(ReportError::Data(format!("{}: line {}: a block of 0 episodes", t.file, row + 2)));
    }
    Ok(n)
}

/// Blocks `(start, episodes)` in file order must tile `[0, total)`; the
/// rows are numbered by `lines` (file lines, for the message).
fn check_tiling(file: &str, blocks: &[(usize, usize)], lines: &[usize]) -> Result<()> {
    let mut next = 0;
    for (&(start, episodes), &line) in blocks.iter().zip(lines) {
        if start != next {
            return Err(ReportError::Data(format!("{file}: line {line}: a block starting at episode {start} where {next} was due (a truncated or edited file)")));
        }
        next = start + episodes;
    }
    Ok(())
}

/// The column's value in `row`, finite and within [`curve_range`].
fn curve_value(t: &Table, row: usize, column: &str) -> Result<f64> {
    let x = t.number(row, column)?;
    if let Some((lo, hi)) = curve_range(column) {
        if !(lo..=hi).contains(&x) {
            return Err(ReportError::Data(format!("{}: line {}, column {column}: {x} lies outside [{lo}, {hi}]", t.file, row + 2)));
        }
    }
    Ok(x)
}

/// Reads a `curves.csv`, refusing a header, block layout or value that a
/// compaction cannot have written.
pub fn read_curves(path: &Path) -> Result<Curves> {
    let t = Table::read(path)?;
    check_header(&t, &curve_file_columns())?;
    let mut curves = Curves::default();
    for row in 0..t.rows.len() {
        curves.block_start.push(block_field(&t, row, "block_start")?);
        curves.episodes.push(block_field(&t, row, "episodes")?);
    }
    let blocks: Vec<(usize, usize)> = curves.block_start.iter().copied().zip(curves.episodes.iter().copied()).collect();
    check_tiling(&t.file, &blocks, &(2..t.rows.len() + 2).collect::<Vec<_>>())?;
    for c in curve_file_columns().into_iter().skip(2) {
        let values = (0..t.rows.len()).map(|row| curve_value(&t, row, &c)).collect::<Result<_>>()?;
        curves.columns.insert(c, values);
    }
    Ok(curves)
}

/// A CSV file held as text, by header name.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub file: String,
    pub headers: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn read(path: &Path) -> Result<Table> {
        let (r, headers) = open_log(path)?;
        Table::from_reader(r, headers, path)
    }

    /// A table from the bytes of the file `path` (already read, e.g. for
    /// its digest).
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Table> {
        let mut r = csv::Reader::from_reader(bytes);
        let headers = r.headers().map_err(csv_error(path))?.clone();
        Table::from_reader(r, headers, path)
    }

    fn from_reader<R: std::io::Read>(mut r: csv::Reader<R>, headers: csv::StringRecord, path: &Path) -> Result<Table> {
        let headers = headers.iter().map(str::to_string).collect();
        let rows = r.records().map(|rec| rec.map(|r| r.iter().map(str::to_string).collect())).collect::<Result<_, _>>().map_err(csv_error(path))?;
        Ok(Table { file: path.display().to_string(), headers, rows })
    }

    fn index(&self, column: &str) -> Result<usize> {
        self.headers.iter().position(|h| h == column).ok_or_else(|| ReportError::Data(format!("{} has no column {column:?}", self.file)))
    }

    pub fn get(&self, row: usize, column: &str) -> Result<&str> {
        Ok(&self.rows[row][self.index(column)?])
    }

    /// The column's value in `row` as a finite number; empty, NaN and
    /// infinite values are errors naming the file, line and column.
    pub fn number(&self, row: usize, column: &str) -> Result<f64> {
        let v = self.get(row, column)?;
        let x: f64 = v.parse().map_err(|e| ReportError::malformed(&self.file, format!("line {}, column {column}: {v:?} is not a number: {e}", row + 2)))?;
        if !x.is_finite() {
            return Err(ReportError::Data(format!("{}: line {}, column {column}: {v:?} is not a finite number", self.file, row + 2)));
        }
        Ok(x)
    }

    /// The column's value in `row` as a count (snapshot episodes).
    pub fn count(&self, row: usize, column: &str) -> Result<usize> {
        let v = self.get(row, column)?;
        v.parse().map_err(|e| ReportError::malformed(&self.file, format!("line {}, column {column}: {v:?} is not a count: {e}", row + 2)))
    }

    /// Rows whose `column` equals `value`.
    pub fn rows_where<'a>(&'a self, column: &str, value: &'a str) -> Result<impl Iterator<Item = usize> + 'a> {
        let i = self.index(column)?;
        Ok((0..self.rows.len()).filter(move |&r| self.rows[r][i] == value))
    }
}

/// A CSV file opened for reading, with its header.
fn open_log(path: &Path) -> Result<(csv::Reader<std::fs::File>, csv::StringRecord)> {
    let mut r = csv::Reader::from_path(path).map_err(csv_error(path))?;
    let h = r.headers().map_err(csv_error(path))?.clone();
    Ok((r, h))
}

fn csv_error(path: &Path) -> impl Fn(csv::Error) -> ReportError + '_ {
    move |source| ReportError::Csv { path: path.to_path_buf(), source }
}

/// Whether a file of a full cell is copied into its compact directory.
fn is_copied(name: &str) -> bool {
    name.starts_with("eval_") && ["_episodes.csv", "_robots.csv", "_contacts.csv"].iter().any(|end| name.ends_with(end))
        || [DIAGNOSTICS_FILE, "spec.ron", "manifest.json"].contains(&name)
}

/// Files copied from a full cell into its compact directory.
fn copied_files(run: &Path) -> Result<Vec<String>> {
    let mut names: Vec<String> = std::fs::read_dir(run)
        .map_err(ReportError::io("list", run))?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| is_copied(n))
        .collect();
    names.sort();
    Ok(names)
}

/// Columns of the copied tables that may be negative (a mean action, a
/// value estimate, a separation between overlapping bodies) or that hold
/// text; every other column is a count, an error magnitude, a distance or
/// a norm.
const SIGNED_COLUMNS: [&str; 4] = ["mean_action_0", "mean_action_1", "mean_q", "min_separation"];
const TEXT_COLUMNS: [&str; 2] = ["controller", "learner"];
/// Columns that are fractions or flags, in [0, 1].
const UNIT_COLUMNS: [&str; 4] = ["enclosed", "success", "terminated", "saturated_share"];

/// Every value of a copied table is a finite number in its column's range
/// (an empty field is a value that does not apply, e.g. the gap ahead of a
/// target that never moved). The digests prove a file is what the run
/// wrote; this refuses a file whose digest was forged along with it, and
/// names the line and column.
fn check_values(t: &Table, cell: &str) -> Result<()> {
    for (row, fields) in t.rows.iter().enumerate() {
        for (h, v) in t.headers.iter().zip(fields) {
            if v.is_empty() || TEXT_COLUMNS.contains(&h.as_str()) {
                continue;
            }
            let bad = |why: String| ReportError::Data(format!("cell {cell}: {}: line {}, column {h}: {why}", t.file, row + 2));
            let x: f64 = v.parse().map_err(|_| bad(format!("{v:?} is not a number")))?;
            let (lo, hi) = if SIGNED_COLUMNS.contains(&h.as_str()) {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else if UNIT_COLUMNS.contains(&h.as_str()) {
                (0.0, 1.0)
            } else {
                (0.0, f64::INFINITY)
            };
            if !x.is_finite() || !(lo..=hi).contains(&x) {
                return Err(bad(format!("{x} is not finite or lies outside [{lo}, {hi}]")));
            }
        }
    }
    Ok(())
}

/// Checks a compact cell before any of its numbers is read: its manifest
/// exists, every file copied from the full run matches the sha256 the
/// manifest recorded for it, and the derived curves are there (`curves`:
/// for a cell encircle trained). A file edited after the run (a value
/// changed, a line dropped) would otherwise move a verdict silently.
pub fn check_compact(dir: &Path, cell: &str, curves: bool) -> Result<()> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|e| ReportError::Data(format!("cell {cell}: cannot read its manifest {}: {e}", path.display())))?;
    let manifest: serde_json::Value = serde_json::from_str(&text).map_err(|e| ReportError::Data(format!("cell {cell}: {} is not a manifest: {e}", path.display())))?;
    let digests = manifest.get("files").and_then(|f| f.as_object()).ok_or_else(|| ReportError::Data(format!("cell {cell}: {} records no files", path.display())))?;
    // Every derived curve and every file the compaction copies that the run
    // recorded must be there: a deleted file would silently drop a seed or
    // turn a row undecided.
    let derived = if curves { vec!["curves.csv".to_string(), ROBOT_CURVES.to_string()] } else { Vec::new() };
    let recorded = digests.keys().filter(|n| is_copied(n)).cloned();
    if let Some(missing) = derived.into_iter().chain(recorded).find(|n| !dir.join(n).is_file()) {
        return Err(ReportError::Data(format!("cell {cell}: {} is missing (its manifest records it, or the compaction writes it)", dir.join(missing).display())));
    }
    if curves {
        check_derived(dir, cell, &manifest)?;
    }
    for name in copied_files(dir)?.into_iter().filter(|n| n != "manifest.json") {
        let want = digests.get(&name).and_then(|d| d.as_str()).ok_or_else(|| ReportError::Data(format!("cell {cell}: {name} is not recorded in its manifest")))?;
        let bytes = std::fs::read(dir.join(&name)).map_err(|e| ReportError::Data(format!("cell {cell}: cannot read {name}: {e}")))?;
        if crate::experiment::digest::sha256_hex(&bytes) != want {
            return Err(ReportError::Data(format!("cell {cell}: {} differs from the sha256 its manifest recorded: it was changed after the run", dir.join(&name).display())));
        }
        if name.ends_with(".csv") {
            check_values(&Table::parse(&bytes, &dir.join(&name))?, cell)?;
        }
    }
    if !dir.join("spec.ron").is_file() {
        return Err(ReportError::Data(format!("cell {cell}: {} is missing", dir.join("spec.ron").display())));
    }
    Ok(())
}

/// The derived curves of a compact cell match the sha256 its compaction
/// recorded ([`DERIVED`]): a changed digit in them would move a verdict.
fn check_derived(dir: &Path, cell: &str, manifest: &serde_json::Value) -> Result<()> {
    let recorded = manifest.get("derived").and_then(|d| d.as_object());
    for name in DERIVED {
        let want = recorded.and_then(|d| d.get(name)).and_then(|d| d.as_str()).ok_or_else(|| {
            ReportError::Data(format!("cell {cell}: its manifest records no sha256 of {name} (compacted before the curves had digests: compact it again from its full run)"))
        })?;
        let bytes = std::fs::read(dir.join(name)).map_err(|e| ReportError::Data(format!("cell {cell}: cannot read {name}: {e}")))?;
        if crate::experiment::digest::sha256_hex(&bytes) != want {
            return Err(ReportError::Data(format!("cell {cell}: {} differs from the sha256 its compaction recorded: it was changed after the cell was compacted", dir.join(name).display())));
        }
    }
    Ok(())
}

/// Whether `dir` holds a compact cell (its curves, without the full log).
pub fn is_compact(dir: &Path) -> bool {
    dir.join("curves.csv").is_file() && !dir.join("episodes.csv").exists()
}

/// Copies the compact cell `from` into `to`, file by file (a cell trained
/// outside encircle has no curves: its evaluations, spec and manifest are
/// its compact form).
pub fn copy_compact(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).map_err(ReportError::io("create", to))?;
    let curves = ["curves.csv", ROBOT_CURVES].into_iter().filter(|f| from.join(f).is_file()).map(String::from);
    for name in curves.chain(copied_files(from)?) {
        let bytes = std::fs::read(from.join(&name)).map_err(ReportError::io("read", from.join(&name)))?;
        write_atomic(&to.join(&name), &bytes)?;
    }
    Ok(())
}

/// Copies a cell trained outside encircle (evaluations only: a few hundred
/// kB) whole: every file its manifest records, and the manifest, so that
/// the copy is finished by the same test as the original.
pub fn copy_recorded(from: &Path, to: &Path) -> Result<()> {
    let path = from.join("manifest.json");
    let m = crate::experiment::manifest::read_manifest(from)
        .map_err(|e| ReportError::Data(format!("{}: {}", path.display(), crate::error::Chain(&e))))?
        .ok_or_else(|| ReportError::Data(format!("{} is missing", path.display())))?;
    std::fs::create_dir_all(to).map_err(ReportError::io("create", to))?;
    for name in m.files.keys().map(String::as_str).chain(["manifest.json"]) {
        let bytes = std::fs::read(from.join(name)).map_err(ReportError::io("read", from.join(name)))?;
        write_atomic(&to.join(name), &bytes)?;
    }
    Ok(())
}

/// Writes the compact outputs of the finished run `run` into `out`.
pub fn compact_cell(run: &Path, out: &Path, block: usize) -> Result<()> {
    check_full_run(run)?;
    std::fs::create_dir_all(out).map_err(ReportError::io("create", out))?;
    let curves = curves_from_log(&run.join("episodes.csv"), block)?;
    write_curves(&curves, &out.join("curves.csv"))?;
    write_robot_curves(&robot_curves_from_log(&run.join("episodes.csv"), block)?, &out.join(ROBOT_CURVES))?;
    for name in copied_files(run)? {
        let bytes = std::fs::read(run.join(&name)).map_err(ReportError::io("read", run.join(&name)))?;
        write_atomic(&out.join(&name), &bytes)?;
    }
    record_derived(out)
}

/// The files a compaction derives from the log, whose digests the compact
/// manifest records ([`crate::experiment::manifest::Manifest::derived`]).
pub const DERIVED: [&str; 2] = ["curves.csv", ROBOT_CURVES];

/// Records the sha256 of the derived curves in the compact cell's manifest.
fn record_derived(out: &Path) -> Result<()> {
    use crate::experiment::manifest::{read_manifest, write_manifest};
    let mut m = read_manifest(out).map_err(|e| ReportError::Data(format!("{}: {}", out.display(), crate::error::Chain(&e))))?.ok_or_else(|| ReportError::Data(format!("{} has no manifest.json", out.display())))?;
    for name in DERIVED {
        let bytes = std::fs::read(out.join(name)).map_err(ReportError::io("read", out.join(name)))?;
        m.derived.insert(name.to_string(), crate::experiment::digest::sha256_hex(&bytes));
    }
    write_manifest(out, &m).map_err(|e| ReportError::Data(format!("{}: {}", out.display(), crate::error::Chain(&e))))
}

/// Checks a full run before it is compacted: its log and every file the
/// compaction copies match the sha256 its manifest recorded, so that an
/// edited log is refused instead of entering the compact cell under the
/// original digest.
fn check_full_run(run: &Path) -> Result<()> {
    let copied: Vec<String> = copied_files(run)?.into_iter().filter(|n| n != "manifest.json").collect();
    let inputs: Vec<&str> = std::iter::once("episodes.csv").chain(copied.iter().map(String::as_str)).collect();
    crate::experiment::intact::check_inputs(run, &inputs).map_err(|e| ReportError::Data(crate::error::Chain(&e).to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_average_the_robots_and_skip_the_target() {
        let dir = std::env::temp_dir().join(format!("encircle-compact-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("episodes.csv");
        let mut text = String::from("episode,learner,final_abs_e_rho,final_abs_e_phi,final_abs_e_omega,collisions,reward,enclosed\n");
        for ep in 0..5 {
            for (l, rho) in [("0", 1.0), ("1", 3.0), ("target", 100.0)] {
                text.push_str(&format!("{ep},{l},{},{ep},0,1,-2,1\n", rho * (ep + 1) as f64));
            }
        }
        std::fs::write(&log, text).unwrap();
        let c = curves_from_log(&log, 2).unwrap();
        assert_eq!(c.block_start, [0, 2, 4]);
        assert_eq!(c.episodes, [2, 2, 1]);
        // Block 0: episodes 0, 1; robots' rho 1, 3 then 2, 6 -> mean 3.
        assert_eq!(c.column("final_abs_e_rho").unwrap(), [3.0, 7.0, 10.0]);
        assert_eq!(c.column("final_abs_e_phi").unwrap(), [0.5, 2.5, 4.0]);
        // Episode means of rho: 2, 4 | 6, 8 | 10 -> population sd 1, 1, 0.
        assert_eq!(c.column("final_abs_e_rho_sd").unwrap(), [1.0, 1.0, 0.0]);
        assert_eq!(c.column("collisions_sd").unwrap(), [0.0, 0.0, 0.0]);
        assert_eq!(c.total(), 5);
        write_curves(&c, &dir.join("curves.csv")).unwrap();
        assert_eq!(read_curves(&dir.join("curves.csv")).unwrap(), c);
        // Per robot: robot 0's rho is ep + 1, robot 1's 3 (ep + 1).
        let rc = robot_curves_from_log(&log, 2).unwrap();
        assert_eq!(rc.robots.len(), 2, "the target has no robot curve");
        assert_eq!(rc.robots[0].column("final_abs_e_rho").unwrap(), [1.5, 3.5, 5.0]);
        assert_eq!(rc.robots[1].column("final_abs_e_rho").unwrap(), [4.5, 10.5, 15.0]);
        assert_eq!(rc.robots[1].episodes, [2, 2, 1]);
        write_robot_curves(&rc, &dir.join(ROBOT_CURVES)).unwrap();
        assert_eq!(read_robot_curves(&dir.join(ROBOT_CURVES)).unwrap(), rc);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
