//! `encircle report`: the claims of `reproductions/claims.ron` decided over
//! the seeds of a study, with bootstrap intervals, into `REPORT.md`.
//!
//! 1. Every finished cell of the study directory is compacted into
//!    `OUT/cells/<cell>/` ([`compact`]); cells already compacted there (the
//!    committed ones) are used as they are, so a study can be run and
//!    committed in several sittings, and `encircle report OUT` regenerates
//!    the report from the committed cells alone.
//! 2. Each test row gets one value per seed ([`measure`]), then the mean
//!    and IQM over seeds with stratified-bootstrap intervals and, for
//!    comparisons, the probability of improvement ([`crate::stats`]); the
//!    bootstrap of a row draws from `rng::bootstrap_stream(seed, id)`, its
//!    id keyed by the test and the reading ([`row_stream`]).
//! 3. `OUT/REPORT.md`, `verdicts.csv`, `summary.md` (the README's table) and
//!    the figures are written from those numbers alone: their bytes depend on
//!    the compact cells and the claims file, not on when or where cells ran.
//!    Wall times go to `compute.md`, which a re-run changes.

pub mod aggregate;
mod by_design;
pub mod claims;
pub mod collapse;
pub mod compact;
mod costs;
mod error;
mod exact;
mod figure_data;
mod figures;
pub mod measure;
mod paper_scale;
mod render;

pub use aggregate::{aggregate, AggregateReport};
pub use error::ReportError;
pub use render::verdict_word;

use crate::rng::bootstrap_stream;
use crate::stats::power::{smallest_decidable_effect, Design, PowerConfig};
use crate::stats::{self, BootstrapConfig, Direction, Estimate, Statistic, Verdict};
use crate::study::{cell_state, ensure_same_spec, load_study_at, Cell, CellState, Study};
use error::Result;
use claims::{Against, ClaimsFile, Decide, Test};
use measure::CellData;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What `encircle report` reads and where it writes.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// The study's output directory (`encircle study --out`), or a report
    /// directory holding compact cells.
    pub study_dir: PathBuf,
    pub claims: PathBuf,
    /// Replaces the study file the claims file names (e.g. a smoke study).
    pub study: Option<PathBuf>,
    pub out: PathBuf,
    /// The cells ran at the paper's scale (the study's `scale` dropped).
    pub paper_scale: bool,
    /// The output directory of the claims file's paper-scale study, whose
    /// finished cells are compacted beside the report's first.
    pub paper_runs: Option<PathBuf>,
}

/// The outcome of one test on one reading.
#[derive(Clone, Debug)]
pub struct RowResult {
    pub claim: String,
    pub test: String,
    pub statement: String,
    pub reading: String,
    pub group: String,
    pub decide: Decide,
    pub against: Option<Against>,
    pub unit: &'static str,
    /// Seeds with data / seeds in the study.
    pub seeds: (usize, usize),
    /// Seeds with data on the compared side (group comparisons).
    pub other_seeds: usize,
    /// Per seed, one value per stratum.
    pub values: Vec<Vec<f64>>,
    pub mean: Option<Estimate>,
    pub iqm: Option<Estimate>,
    /// The compared side's IQM (comparisons).
    pub other_iqm: Option<f64>,
    /// Probability of improvement (comparisons).
    pub poi: Option<Estimate>,
    pub verdict: Option<Verdict>,
    /// Why the row could not be decided.
    pub note: Option<String>,
    /// The collapsed cells among the seeds this row used (both sides of a
    /// comparison), by name.
    pub collapsed: Vec<String>,
    /// The same test over the seeds that did not collapse: a labelled
    /// secondary row beside this one, never in its place.
    pub healthy: Option<Box<RowResult>>,
    /// Why the row holds or fails by construction: the row's own words
    /// (see [`claims::Row`]) or the reason its test's rule computed
    /// ([`claims::FixedIf`]).
    pub by_design: Option<String>,
    /// Per seed, the episodes `[first, end)` the compared window averages
    /// ([`Against::FromFirstUpdate`] rows).
    pub windows: Vec<(usize, usize)>,
    /// The exact test's one-sided p of the claim (small: evidence that it
    /// holds) and of its opposite (small: evidence that it fails); see
    /// [`exact`].
    pub p_exact: Option<f64>,
    pub p_exact_against: Option<f64>,
}

impl RowResult {
    /// How the row decides, for [`stats::power`]; `None` before it has data.
    pub fn design(&self) -> Option<Design> {
        if self.verdict.is_none() {
            return None;
        }
        let seeds = self.seeds.0;
        Some(match (&self.decide, &self.against) {
            (Decide::AtMost(_) | Decide::AtLeast(_), _) => Design::Threshold { seeds },
            (_, Some(Against::Group(_))) => Design::Groups { seeds, other: self.other_seeds },
            _ => Design::Paired { seeds },
        })
    }

    /// Whether the collapsed seeds decide this row: its verdict over the
    /// healthy seeds differs.
    pub fn decided_by_collapse(&self) -> bool {
        self.healthy.as_ref().is_some_and(|h| h.verdict.is_some() && h.verdict != self.verdict)
    }

    /// Whether the row was left undecided for its seed count.
    pub fn too_few_seeds(&self) -> bool {
        self.note.as_deref().is_some_and(|n| n.starts_with(exact::TOO_FEW))
    }
}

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

fn decidable_effects(claims: &ClaimsFile, rows: &[RowResult]) -> Result<Decidable> {
    let designs: std::collections::BTreeSet<Design> = rows.iter().filter_map(|r| r.design()).collect();
    let cfg = PowerConfig { bootstrap: BootstrapConfig { confidence_pct: claims.bootstrap.confidence_pct, ..POWER.bootstrap }, ..POWER };
    let mut out = Decidable::new();
    for d in designs {
        let mut rng = bootstrap_stream(claims.bootstrap.seed, power_stream(d));
        out.insert(d, smallest_decidable_effect(d, &cfg, &mut rng)?);
    }
    Ok(out)
}

/// The bootstrap stream of a design's power simulation, named by the
/// design (as the report describes it), not by its place among the
/// report's designs: the same design gets the same figure in every report
/// with the same bootstrap seed and confidence.
fn power_stream(d: Design) -> u32 {
    crate::rng::keyed_index(&format!("power\u{1f}{}", d.describe()))
}

/// The bootstrap stream of a test's row, named by the test's id and the
/// row's reading (and, for the healthy-seeds row beside it, that), not by
/// its position: adding a claim or a row leaves every other interval as it
/// was. The claims file's ids and readings are unique (checked at load).
fn row_stream(test: &str, reading: &str, healthy: bool) -> u32 {
    crate::rng::keyed_index(&format!("row\u{1f}{test}\u{1f}{reading}{}", if healthy { "\u{1f}healthy seeds" } else { "" }))
}

/// Whether each cell with per-robot data collapsed (cells compacted before
/// per-robot curves were kept have no entry).
pub type CollapseByCell = BTreeMap<String, collapse::CellCollapse>;

/// What the report wrote.
#[derive(Clone, Debug)]
pub struct ReportSummary {
    pub files: Vec<PathBuf>,
    pub compacted: usize,
    pub cells_with_data: usize,
    pub cells: usize,
    pub rows: Vec<RowResult>,
}

/// The cells of each (spec, variant) group, in seed order.
pub(crate) fn groups(cells: &[Cell]) -> BTreeMap<String, Vec<&Cell>> {
    let mut g: BTreeMap<String, Vec<&Cell>> = BTreeMap::new();
    for c in cells {
        g.entry(c.group()).or_default().push(c);
    }
    g
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Cells of `dir` evaluated under another plan than the study's `eval`
/// (the study file changed after they ran) are refused, by name: counted,
/// they would mix two plans; left out, they would read as not run.
fn refuse_another_plan(study: &Study, cells: &[Cell], dir: &Path) -> Result<()> {
    let stale = crate::study::cells_under_another_plan(&study.eval, cells, dir)?;
    if stale.is_empty() {
        return Ok(());
    }
    Err(ReportError::Data(format!(
        "{} of the cells in {} were evaluated under another plan than the study's `eval` (run them again with `encircle study ... --cell K` or `--jobs`, which re-evaluates them, then report again): {}",
        stale.len(),
        dir.display(),
        stale.join("; ")
    )))
}

/// Compacts every finished cell of `study_dir` into `out/cells/`, and
/// copies the cells `study_dir` already holds in compact form (a committed
/// report used as the study directory); returns how many cells it wrote.
pub(crate) fn compact_finished(study: &Study, cells: &[Cell], study_dir: &Path, out: &Path, block: usize) -> Result<usize> {
    if same_dir(study_dir, out) {
        return Ok(0);
    }
    refuse_another_plan(study, cells, study_dir)?;
    let mut n = 0;
    for c in cells {
        let (from, to) = (c.dir(study_dir), c.dir(out));
        let finished = cell_state(c, study_dir, &study.eval)? == CellState::Finished;
        if !finished && (!c.trained_here() || !compact::is_compact(&from)) {
            continue;
        }

        // Both ends must be this cell under this study: neither a stale run
        // nor a committed cell of another study is mixed in or overwritten.
        ensure_same_spec(c, &from)?;
        ensure_same_spec(c, &to).map_err(ReportError::within("the report directory holds this cell under another spec: delete it there to replace it".into()))?;
        // Written beside the cell and renamed into place whole: a report
        // that fails half-way (a full disk) leaves no half-copied cell.
        let staged = out.join("cells").join(format!(".{}.partial", c.name));
        let written = remove_stale(&staged).and_then(|()| {
            if !c.trained_here() {
                // Evaluations only: the cell is its own compact form.
                compact::copy_recorded(&from, &staged).map_err(ReportError::within(format!("copying cell {} ({})", c.index, c.name)))
            } else if finished {
                compact::compact_cell(&from, &staged, block_for(block, c.spec.episode.episodes)).map_err(ReportError::within(format!("compacting cell {} ({})", c.index, c.name)))
            } else {
                compact::copy_compact(&from, &staged).map_err(ReportError::within(format!("copying compact cell {} ({})", c.index, c.name)))
            }
        });
        if let Err(e) = written.and_then(|()| replace_dir(&staged, &to)) {
            let _ = std::fs::remove_dir_all(&staged);
            return Err(e);
        }
        n += 1;
    }
    Ok(n)
}

/// The evaluations every cell of a group carries (see
/// [`crate::study::eval_labels`]; `snapshots` where every cell keeps policy
/// snapshots), by group.
fn group_labels(study: &Study, cells: &[Cell]) -> BTreeMap<String, Vec<String>> {
    let mut out: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for (g, cs) in groups(cells) {
        let of = |c: &Cell| {
            let mut l = crate::study::eval_labels(&study.eval, c);
            if crate::study::has_snapshots(c) {
                l.push("snapshots".to_string());
            }
            l
        };
        let first = of(cs[0]);
        out.insert(g, first.into_iter().filter(|l| cs.iter().all(|c| of(c).contains(l))).collect());
    }
    out
}

/// `path` relative to the repository holding it (the nearest directory
/// above it with `Cargo.toml` and `reproductions/`), so that the report
/// names files the same wherever it is run from; else as given.
pub(crate) fn repo_relative(path: &Path) -> String {
    let abs = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let root = abs.ancestors().skip(1).find(|d| d.join("Cargo.toml").is_file() && d.join("reproductions").is_dir());
    match root.and_then(|r| abs.strip_prefix(r).ok()) {
        Some(rel) => rel.display().to_string(),
        None => path.display().to_string(),
    }
}

/// The claims file, the study file and its directory, relative to the
/// repository holding them (REPORT.md names them so, wherever it is run).
pub struct Places {
    pub claims: String,
    pub study: String,
    pub study_dir: String,
}

impl Places {
    fn of(claims: &Path, study: &Path) -> Places {
        Places { claims: repo_relative(claims), study: repo_relative(study), study_dir: repo_relative(study.parent().unwrap_or(Path::new(""))) }
    }
}

/// Removes what a crashed report left at `path`, if anything.
fn remove_stale(path: &Path) -> Result<()> {
    if path.exists() {
        std::fs::remove_dir_all(path).map_err(ReportError::io("remove the stale", path))?;
    }
    Ok(())
}

/// Puts the directory `staged` in the place of `to` (removed first if it
/// exists: a rename cannot replace a non-empty directory).
fn replace_dir(staged: &Path, to: &Path) -> Result<()> {
    remove_stale(to)?;
    std::fs::rename(staged, to).map_err(|source| ReportError::Move { from: staged.to_path_buf(), to: to.to_path_buf(), source })
}

/// Episodes per block of the compact curves when no claims file says
/// (`encircle collapse`); the claims file's `block` is the same.
pub const DEFAULT_BLOCK: usize = 50;

/// Episodes per block of a run of `episodes` episodes: the claims file's
/// `block`, smaller for short runs so that every curve has 20 blocks, but
/// at least 2 (unless `block` is 1), so that every block has a spread.
pub fn block_for(block: usize, episodes: usize) -> usize {
    block.min(episodes / 20).max(block.min(2))
}

/// Whether the report directory `out` holds `cell`'s compact outputs: its
/// training curves or manifest, or for a cell trained outside encircle,
/// every evaluation of the study's plan (by its manifest).
pub(crate) fn has_data(cell: &Cell, out: &Path, plan: &crate::study::EvalPlan) -> bool {
    if cell.trained_here() {
        // A compact cell (a manifest, no full log) without its curves is
        // not "not run": it is checked, and refused for its missing curves.
        let dir = cell.dir(out);
        dir.join("curves.csv").is_file() || (dir.join("manifest.json").is_file() && !dir.join("episodes.csv").exists())
    } else {
        matches!(cell_state(cell, out, plan), Ok(CellState::Finished))
    }
}

/// Reads the cell's curves (and its per-robot curves, if kept) and checks
/// that their blocks cover every episode its spec trains: a file cut short
/// at a block boundary tiles a shorter run.
fn check_curves_cover_the_run(d: &mut CellData, c: &Cell) -> Result<()> {
    let want = c.spec.episode.episodes;
    let total = d.curves()?.total();
    if total != want {
        return Err(ReportError::Data(format!("curves.csv covers {total} training episodes, its spec trains {want} (a truncated file)")));
    }
    if let Some(robots) = d.robot_curves()? {
        if let Some((robot, r)) = robots.robots.iter().enumerate().find(|(_, r)| r.total() != want) {
            return Err(ReportError::Data(format!("{} covers {} training episodes of robot {robot}, its spec trains {want} (a truncated file)", compact::ROBOT_CURVES, r.total())));
        }
    }
    Ok(())
}

/// Runs the report (see the module doc).
pub fn report(opts: &ReportOptions) -> Result<ReportSummary> {
    let (claims, named_study) = claims::load_claims(&opts.claims)?;
    let study_file = opts.study.clone().unwrap_or(named_study.clone());
    // Whether the cells are the claims file's own study's (not a smoke study).
    let own_study = same_dir(&study_file, &named_study);
    let (study, cells) = load_study_at(&study_file, opts.paper_scale)?;
    // The input is checked before anything runs: a claims file naming a
    // group the study lacks is bad input (a ClaimsError, exit status 2).
    claims::check_groups(&claims, &opts.claims, &groups(&cells).into_keys().collect::<Vec<_>>())?;
    let elsewhere: Vec<String> = groups(&cells).into_iter().filter(|(_, cs)| cs.iter().any(|c| !c.trained_here())).map(|(g, _)| g).collect();
    claims::check_evaluation_only(&claims, &opts.claims, &elsewhere)?;
    claims::check_labels(&claims, &opts.claims, &group_labels(&study, &cells))?;
    let created = !opts.out.exists();
    std::fs::create_dir_all(&opts.out).map_err(ReportError::io("create", &opts.out))?;
    let result = decide_and_write(opts, &claims, &study_file, &study, &cells, own_study);
    if result.is_err() && created {
        // A refused report leaves no empty directory behind (remove_dir
        // removes only empty ones: nothing written is lost).
        let _ = std::fs::remove_dir(opts.out.join("cells"));
        let _ = std::fs::remove_dir(&opts.out);
    }
    result
}

/// [`report`] once its input files are loaded and checked.
fn decide_and_write(opts: &ReportOptions, claims: &ClaimsFile, study_file: &Path, study: &Study, cells: &[Cell], own_study: bool) -> Result<ReportSummary> {
    let compacted = compact_finished(&study, &cells, &opts.study_dir, &opts.out, claims.block)?;
    refuse_another_plan(study, cells, &opts.out)?;
    let mut data: BTreeMap<String, CellData> = BTreeMap::new();
    for c in cells {
        let dir = c.dir(&opts.out);
        if has_data(c, &opts.out, &study.eval) {
            // A compact cell of an earlier study file or another scale is
            // refused, not mixed in; one whose files changed after its run too.
            ensure_same_spec(c, &dir)?;
            compact::check_compact(&dir, &c.name, c.trained_here())?;
            // The derived curves have no digest: read them now, so that a
            // bad value fails the report instead of leaving a row undecided.
            let mut d = CellData::new(&dir, &c.spec);
            if c.trained_here() {
                check_curves_cover_the_run(&mut d, c).map_err(ReportError::within(format!("cell {}", c.name)))?;
            }
            data.insert(c.name.clone(), d);
        }
    }
    let collapses = collapse::cell_collapses(&cells, &opts.out, &claims.collapse, true)?;
    let groups = groups(&cells);
    let is_collapsed = |c: &Cell| collapses.get(&c.name).is_some_and(|k| k.is_collapsed());
    let healthy_groups: BTreeMap<String, Vec<&Cell>> = groups.iter().map(|(g, cs)| (g.clone(), cs.iter().copied().filter(|c| !is_collapsed(c)).collect())).collect();
    let mut rows = Vec::new();
    for claim in &claims.claims {
        for test in &claim.tests {
            for row in &test.rows {
                let index = row_stream(&test.id, &row.reading, false);
                let mut r = decide_row(&claims, claim.id.as_str(), test, row, &groups, &mut data, index);
                if let (Some(rule), Some(group)) = (test.fixed_if, groups.get(&row.group)) {
                    if let Some(why) = by_design::fixed_reason(rule, test, group, &mut data).map_err(ReportError::within(format!("test {} on group {}", test.id, row.group)))? {
                        r.by_design = Some(why);
                    }
                }
                r.collapsed = row_cells(row, &groups).into_iter().filter(|c| data.contains_key(&c.name) && is_collapsed(c)).map(|c| c.name.clone()).collect();
                if !r.collapsed.is_empty() {
                    r.healthy = Some(Box::new(decide_row(&claims, claim.id.as_str(), test, row, &healthy_groups, &mut data, row_stream(&test.id, &row.reading, true))));
                }
                rows.push(r);
            }
        }
    }
    let healthy_with_data: BTreeMap<String, Vec<&Cell>> = healthy_groups.iter().map(|(g, cs)| (g.clone(), cs.iter().copied().filter(|c| data.contains_key(&c.name)).collect())).collect();
    let costs = costs::cost_rows(&claims.costs, &healthy_with_data, &mut data)?;
    let collapse_groups = collapse::collapse_groups(&cells, &opts.out, &claims.collapse, &collapses)?;
    // The paper-scale rows stand beside the claims file's own study only:
    // a report over another study (a smoke study) has none.
    let paper = match &claims.paper_scale {
        Some(p) if own_study => Some(paper_scale::decide(claims, &opts.claims, p, &rows, opts.paper_runs.as_deref())?),
        _ => None,
    };
    let power = decidable_effects(&claims, &rows)?;
    let coverage = exact::interval_coverage(claims.bootstrap.seed, claims.bootstrap.confidence_pct)?;
    let contacts = measure::contact_rows(&groups, &mut data)?;
    let figure_inputs = figure_data::Inputs { groups: &groups, rows: &rows, by_cell: &collapses, seed: claims.bootstrap.seed };
    let figures = figure_data::figure_data(&figure_inputs, &mut data)?;
    let runs = measure::run_facts(cells, &opts.out);
    let with_data: std::collections::BTreeSet<String> = data.keys().cloned().collect();
    let places = Places::of(&opts.claims, study_file);
    let staging = fresh_staging(&opts.out)?;
    let ctx = render::Context {
        claims: &claims,
        study: &study,
        study_file: &study_file,
        places: &places,
        cells: &cells,
        groups: &groups,
        rows: &rows,
        collapse: &collapse_groups,
        power: &power,
        contacts: &contacts,
        costs: &costs,
        paper: paper.as_ref(),
        coverage: &coverage,
        runs: &runs,
        with_data: &with_data,
        write_to: &staging,
    };
    let written = (|| -> Result<Vec<PathBuf>> {
        let mut files = render::write_all(&ctx, &figures.names())?;
        crate::experiment::Faults::from_env().in_report()?;
        files.extend(figures::write_all(&staging, &figures)?);
        Ok(files)
    })();
    let files = match written {
        Ok(files) => move_report_into_place(&staging, &opts.out, &files)?,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    Ok(ReportSummary { files, compacted, cells_with_data: data.len(), cells: cells.len(), rows })
}

/// The directory under `--out` a report writes its files into before any
/// of them replaces the previous report's: a report that fails half-way
/// (a full disk, a figure that cannot be drawn, a crash) leaves the
/// previous REPORT.md, tables and figures as they were. A stale one from a
/// crashed report is removed when the next report starts.
pub const REPORT_STAGING: &str = ".report.partial";

/// Creates the report's staging directory empty.
fn fresh_staging(out: &Path) -> Result<PathBuf> {
    let staging = out.join(REPORT_STAGING);
    remove_stale(&staging)?;
    std::fs::create_dir_all(&staging).map_err(ReportError::io("create", &staging))?;
    Ok(staging)
}

/// Renames every staged file into `out` (each rename atomic), removes the
/// staging directory and returns the final paths.
fn move_report_into_place(staging: &Path, out: &Path, staged: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut done = Vec::with_capacity(staged.len());
    for file in staged {
        let name = file.file_name().expect("a staged file has a name");
        let to = out.join(name);
        std::fs::rename(file, &to).map_err(|source| ReportError::Move { from: file.clone(), to: to.clone(), source })?;
        done.push(to);
    }
    std::fs::remove_dir(staging).map_err(ReportError::io("remove", staging))?;
    Ok(done)
}

/// The cells a row reads: its group's, and the compared group's.
fn row_cells<'a>(row: &claims::Row, groups: &BTreeMap<String, Vec<&'a Cell>>) -> Vec<&'a Cell> {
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

fn decide_row(
    claims: &ClaimsFile,
    claim: &str,
    test: &Test,
    row: &claims::Row,
    groups: &BTreeMap<String, Vec<&Cell>>,
    data: &mut BTreeMap<String, CellData>,
    index: u32,
) -> RowResult {
    let unit = match &test.measure {
        claims::Measure::Training { per, .. } | claims::Measure::Eval { per, .. } => per.unit(),
        _ => "",
    };
    let group = groups.get(&row.group).map(|g| g.as_slice()).unwrap_or(&[]);
    let mut r = RowResult {
        claim: claim.to_string(),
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
    if let Err(e) = fill_row(&mut r, claims, test, row, group, groups, data, index) {
        r.note = Some(crate::error::Chain(&e).to_string());
        r.verdict = None;
    }
    r
}

#[allow(clippy::too_many_arguments)]
fn fill_row(
    r: &mut RowResult,
    claims: &ClaimsFile,
    test: &Test,
    row: &claims::Row,
    group: &[&Cell],
    groups: &BTreeMap<String, Vec<&Cell>>,
    data: &mut BTreeMap<String, CellData>,
    index: u32,
) -> Result<()> {
    r.values = group_values(test, group, data, None)?;
    r.seeds.0 = r.values.len();
    if r.values.is_empty() {
        r.note = Some("pending: no cell of this group has run yet".into());
        return Ok(());
    }
    let b = &claims.bootstrap;
    let cfg = BootstrapConfig { resamples: b.resamples, confidence_pct: b.confidence_pct };
    let mut rng = bootstrap_stream(b.seed, index);
    let this = seed_stratum(&r.values);
    r.mean = Some(stats::stratified_bootstrap(&this, Statistic::Mean, &cfg, &mut rng)?);
    let iqm = stats::stratified_bootstrap(&this, Statistic::Iqm, &cfg, &mut rng)?;
    r.iqm = Some(iqm);
    let interval_verdict = match test.decide {
        Decide::AtMost(x) => stats::verdict(iqm.ci, x, Direction::AtMost),
        Decide::AtLeast(x) => stats::verdict(iqm.ci, x, Direction::AtLeast),
        Decide::Lower | Decide::Higher => {
            let against = row.against.as_ref().expect("checked when the claims were loaded");
            let other = match against {
                Against::Group(g) => {
                    let cells = groups.get(g).ok_or_else(|| ReportError::Data(format!("the study has no group {g:?} to compare with")))?;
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
            let (p, q) = if paired { exact::paired(&x[0], &y[0])? } else { exact::groups(&x[0], &y[0])? };
            (r.p_exact, r.p_exact_against) = (Some(p), Some(q));
            stats::poi_verdict(poi)
        }
    };
    if let Decide::AtMost(x) | Decide::AtLeast(x) = test.decide {
        let (p, q) = exact::threshold(&this[0], x, test.decide == Decide::AtMost(x));
        (r.p_exact, r.p_exact_against) = (Some(p), Some(q));
    }
    let fewest = if test.decide.is_comparison() { r.seeds.0.min(r.other_seeds) } else { r.seeds.0 };
    if fewest < claims.min_seeds {
        r.note = Some(format!("{}: {fewest} usable, the report decides on at least {}", exact::TOO_FEW, claims.min_seeds));
        return Ok(());
    }
    r.verdict = Some(exact::confirmed(interval_verdict, r.p_exact, r.p_exact_against, exact::alpha(b.confidence_pct)));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::Interval;

    /// Every interval of the committed claims reports draws its own stream:
    /// rows and their healthy-seeds rows by test and reading, power
    /// simulations by design, figure bands by figure and group; none shares a
    /// stream.
    #[test]
    fn every_stream_of_the_claims_report_is_its_own() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for file in ["reproductions/claims.ron", "examples/python/sb3_td3_claims.ron"] {
            streams_are_distinct(&claims::load_claims(&root.join(file)).unwrap().0);
        }
    }

    fn streams_are_distinct(claims: &ClaimsFile) {
        let mut all = Vec::new();
        let mut groups = std::collections::BTreeSet::new();
        for t in claims.claims.iter().flat_map(|c| &c.tests) {
            for r in &t.rows {
                all.push(row_stream(&t.id, &r.reading, false));
                all.push(row_stream(&t.id, &r.reading, true));
                groups.insert(r.group.as_str());
            }
        }
        all.extend(groups.iter().map(|g| figure_data::band_stream(g)));
        all.extend(groups.iter().map(|g| figure_data::snapshot_band_stream(g)));
        for seeds in 1..=20 {
            all.push(power_stream(Design::Threshold { seeds }));
            all.push(power_stream(Design::Paired { seeds }));
            all.extend((1..=20).map(|other| power_stream(Design::Groups { seeds, other })));
        }
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n, "two intervals of {:?} would share a stream", claims.title);
    }

    #[test]
    fn comparisons_hold_above_one_half_and_fail_below() {
        let p = |lo, hi| Estimate { point: (lo + hi) / 2.0, ci: Interval { lo, hi } };
        assert_eq!(stats::poi_verdict(p(0.6, 1.0)), Verdict::Holds);
        assert_eq!(stats::poi_verdict(p(0.5, 1.0)), Verdict::Inconclusive, "an interval touching 1/2 is no evidence");
        assert_eq!(stats::poi_verdict(p(0.0, 0.4)), Verdict::Fails);
        assert_eq!(block_for(50, 5000), 50);
        assert_eq!(block_for(50, 20), 2, "a block has at least 2 episodes");
        assert_eq!(block_for(1, 20), 1);
        assert_eq!(block_for(50, 400), 20, "at least 20 blocks a run");
    }
}
