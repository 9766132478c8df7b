//! Running one cell: train (or resume, or skip), then evaluate. Idempotent:
//! a finished cell is left alone, an interrupted one resumes from its
//! checkpoint to the bytes an uninterrupted run would have written.

use super::plan::{Cell, EvalPlan};
use crate::experiment::manifest::{read_manifest, stage_finished, Manifest};
use crate::experiment::{evaluate, evaluate_snapshots, train, TrainOptions};
use crate::spec::TargetMotion;
use super::error::{Result, StudyError};
use std::path::Path;

/// Where a cell stands, judged from its directory alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellState {
    /// Nothing usable: train from scratch.
    Fresh,
    /// Interrupted with a checkpoint: resume.
    Interrupted,
    /// Trained, some evaluation missing or run under another plan than
    /// the study's (see [`stale_evaluations`]).
    Trained,
    /// Trained and every evaluation of the plan written.
    Finished,
}

/// What [`run_cell`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellOutcome {
    Skipped,
    Ran { resumed: bool },
}

/// Labels of the evaluations `cell` carries: the training motion, then the
/// plan's paths that its spec defines.
pub fn eval_labels(plan: &EvalPlan, cell: &Cell) -> Vec<String> {
    let defined = |p: &&String| cell.spec.eval.paths.iter().any(|q| &q.name == *p);
    std::iter::once("train".to_string()).chain(plan.paths.iter().filter(defined).cloned()).collect()
}

/// The evaluation of the policy snapshots (see [`evaluate_snapshots`]).
pub const SNAPSHOT_EVAL: &str = "eval_snapshots_episodes.csv";

/// Whether `cell` keeps policy snapshots of a learned target to evaluate
/// (only encircle's own training writes them).
pub fn has_snapshots(cell: &Cell) -> bool {
    cell.trained_here() && cell.spec.episode.policy_snapshot_every > 0 && cell.spec.target_motion.is_learned()
}

/// The manifest stages a finished cell holds after training: one
/// evaluation per label, and the snapshots' if it keeps any.
pub fn eval_stages(plan: &EvalPlan, cell: &Cell) -> Vec<String> {
    let mut v: Vec<String> = eval_labels(plan, cell).iter().map(|l| format!("eval_{l}")).collect();
    if has_snapshots(cell) {
        v.push("eval_snapshots".to_string());
    }
    v
}

/// The state of `cell`'s directory under `out`, from its manifest: a stage
/// counts only when the manifest records it with every file it wrote (see
/// [`stage_finished`]), never from the presence of one file.
pub fn cell_state(cell: &Cell, out: &Path, plan: &EvalPlan) -> Result<CellState> {
    let dir = cell.dir(out);
    if crate::experiment::checkpoint::latest_path(&dir).is_file() {
        return Ok(CellState::Interrupted);
    }
    let m = read_manifest(&dir).map_err(StudyError::cell(cell.index, &cell.name, String::new()))?;
    Ok(state_from(cell, &dir, plan, m.as_ref()))
}

fn state_from(cell: &Cell, dir: &Path, plan: &EvalPlan, m: Option<&Manifest>) -> CellState {
    // A cell trained outside encircle has no train stage: its evaluations
    // are all there is.
    let Some(m) = m.filter(|m| !cell.trained_here() || finished(m, dir, "train")) else { return CellState::Fresh };
    if eval_stages(plan, cell).iter().all(|s| evaluated(m, dir, s, plan, cell)) { CellState::Finished } else { CellState::Trained }
}

/// Episodes per controller the plan evaluates `cell` with.
pub fn plan_episodes(plan: &EvalPlan, cell: &Cell) -> usize {
    plan.episodes.unwrap_or(cell.spec.eval.episodes)
}

/// Whether evaluation stage `stage` is finished under `plan`: recorded with
/// its files, and with the plan's episodes (a stage that does not record
/// them predates the record, and ran the plan its study says).
fn evaluated(m: &Manifest, dir: &Path, stage: &str, plan: &EvalPlan, cell: &Cell) -> bool {
    finished(m, dir, stage) && m.stages[stage].eval_episodes.is_none_or(|n| n == plan_episodes(plan, cell))
}

/// The evaluations of the plan that `m` (the manifest of `cell`) records
/// under another plan, each as "eval_train ran 2 episodes, the study's plan
/// is 5": a study whose plan changed after its cells finished.
pub fn stale_evaluations(plan: &EvalPlan, cell: &Cell, m: &Manifest) -> Vec<String> {
    let want = plan_episodes(plan, cell);
    eval_stages(plan, cell)
        .into_iter()
        .filter_map(|s| match m.stages.get(&s).and_then(|st| st.eval_episodes) {
            Some(n) if n != want => Some(format!("{s} ran {n} episodes, the study's plan is {want}")),
            _ => None,
        })
        .collect()
}

/// The cells of `cells` whose directories under `out` hold evaluations run
/// under another plan than `plan`, each named with what differs; empty when
/// none does.
pub fn cells_under_another_plan(plan: &EvalPlan, cells: &[Cell], out: &Path) -> Result<Vec<String>> {
    let mut stale = Vec::new();
    for c in cells {
        let m = read_manifest(&c.dir(out)).map_err(StudyError::cell(c.index, &c.name, String::new()))?;
        let s = m.map(|m| stale_evaluations(plan, c, &m)).unwrap_or_default();
        if !s.is_empty() {
            stale.push(format!("cell {} ({}): {}", c.index, c.name, s.join("; ")));
        }
    }
    Ok(stale)
}

/// [`stage_finished`], and for a stage recorded by an encircle that did not
/// list each stage's files yet, the files whose presence marked it finished
/// then (its stage record was always written last).
fn finished(m: &Manifest, dir: &Path, stage: &str) -> bool {
    match m.stages.get(stage) {
        Some(s) if s.files.is_empty() => legacy_files(stage).iter().all(|f| dir.join(f).is_file()),
        _ => stage_finished(m, dir, stage),
    }
}

fn legacy_files(stage: &str) -> Vec<String> {
    match stage {
        "train" => vec!["episodes.csv".to_string(), "policies/robot_0.bin".to_string()],
        "eval_snapshots" => vec![SNAPSHOT_EVAL.to_string()],
        eval => vec![format!("{eval}.csv")],
    }
}

/// A cell directory that holds a run of another spec (the study file was
/// edited after the cell ran) is refused rather than mixed in.
pub fn ensure_same_spec(cell: &Cell, dir: &Path) -> Result<()> {
    if !same_spec(cell, dir)? {
        return Err(StudyError::OtherSpec { dir: dir.to_path_buf(), index: cell.index });
    }
    Ok(())
}

/// Whether the cell directory `dir` holds no run yet, or a run of exactly
/// the spec `cell` resolves to.
pub fn same_spec(cell: &Cell, dir: &Path) -> Result<bool> {
    let file = dir.join("spec.ron");
    if !file.is_file() {
        return Ok(true);
    }
    Ok(crate::spec::load_file(&file).map_err(StudyError::CellSpec)? == cell.spec)
}

/// The evaluations of `plan` that `cell`'s directory under `out` does not
/// hold yet (by its manifest), each with its target motion, in plan order:
/// what `run_cell` (or, for a cell trained outside encircle,
/// `encircle.evaluate_cell`) still has to write.
pub fn missing_evaluations<'c>(cell: &'c Cell, out: &Path, plan: &EvalPlan) -> Result<Vec<(String, &'c TargetMotion)>> {
    let dir = cell.dir(out);
    let m = read_manifest(&dir).map_err(StudyError::cell(cell.index, &cell.name, String::new()))?;
    let mut missing = Vec::new();
    for label in eval_labels(plan, cell) {
        if m.as_ref().is_some_and(|m| evaluated(m, &dir, &format!("eval_{label}"), plan, cell)) {
            continue;
        }
        let motion = if label == "train" { &cell.spec.target_motion } else { cell.spec.eval.path_motion(&label).expect("checked when the study was loaded") };
        missing.push((label, motion));
    }
    Ok(missing)
}

/// The `encircle study` command line that runs `action` (`--cell K`,
/// `--jobs J`) of the study file `study` into `out`, with the flags it ran under.
pub fn study_command_line(study: &Path, out: &Path, paper_scale: bool, allow_dirty: bool, action: &str) -> String {
    let flags: String = [(paper_scale, " --paper-scale"), (allow_dirty, " --allow-dirty")].iter().filter(|f| f.0).map(|f| f.1).collect();
    format!("encircle study {}{flags} --out {} {action}", study.display(), out.display())
}

/// Runs `cell` into `out/cells/<name>/` on `threads` threads: skips it if
/// finished, resumes it if interrupted, else trains it; then writes every
/// missing evaluation of `plan`. `resume_with` is the command a signal's
/// message names (see [`study_command_line`]).
pub fn run_cell(cell: &Cell, out: &Path, plan: &EvalPlan, threads: usize, resume_with: &str) -> Result<CellOutcome> {
    let dir = cell.dir(out);
    let state = cell_state(cell, out, plan)?;
    if state != CellState::Fresh {
        ensure_same_spec(cell, &dir)?;
    }
    if state == CellState::Finished {
        return Ok(CellOutcome::Skipped);
    }
    if let Some(by) = &cell.trained_by {
        return Err(StudyError::TrainedElsewhere { index: cell.index, name: cell.name.clone(), by: by.clone() });
    }
    let resumed = state == CellState::Interrupted;
    if matches!(state, CellState::Fresh | CellState::Interrupted) {
        let opts = TrainOptions { out: dir.clone(), threads, progress: true, resume: resumed, force: !resumed, resume_with: Some(resume_with.to_string()) };
        let r = train(&cell.spec, &opts).map_err(StudyError::cell(cell.index, &cell.name, String::new()))?;
        if let Some(w) = r.warning {
            eprintln!("warning: cell {} ({}): {w}", cell.index, cell.name);
        }
    }
    let episodes = plan_episodes(plan, cell);
    let done = |stage: &str| -> Result<bool> { Ok(read_manifest(&dir).map_err(StudyError::cell(cell.index, &cell.name, String::new()))?.is_some_and(|m| evaluated(&m, &dir, stage, plan, cell))) };
    for (label, motion) in missing_evaluations(cell, out, plan)? {
        evaluate(&dir, &cell.spec, motion, &label, episodes).map_err(StudyError::cell(cell.index, &cell.name, format!(": eval {label}")))?;
    }
    if has_snapshots(cell) && !done("eval_snapshots")? {
        evaluate_snapshots(&dir, &cell.spec, episodes).map_err(StudyError::cell(cell.index, &cell.name, ": eval of the policy snapshots".into()))?;
    }
    Ok(CellOutcome::Ran { resumed })
}
