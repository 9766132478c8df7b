//! Running one cell: train (or resume, or skip), then evaluate. Idempotent:
//! a finished cell is left alone, an interrupted one resumes from its
//! checkpoint to the bytes an uninterrupted run would have written.

use super::plan::{Cell, EvalPlan};
use crate::experiment::{evaluate, evaluate_snapshots, train, TrainOptions};
use crate::spec::TargetMotion;
use anyhow::{bail, Context, Result};
use std::path::Path;

/// Where a cell stands, judged from its directory alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellState {
    /// Nothing usable: train from scratch.
    Fresh,
    /// Interrupted with a checkpoint: resume.
    Interrupted,
    /// Trained, some evaluation missing.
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

/// Whether `cell` keeps policy snapshots of a learned target to evaluate.
pub fn has_snapshots(cell: &Cell) -> bool {
    cell.spec.episode.policy_snapshot_every > 0 && matches!(cell.spec.target_motion, TargetMotion::Learned)
}

/// The state of `cell`'s directory under `out`.
pub fn cell_state(cell: &Cell, out: &Path, plan: &EvalPlan) -> Result<CellState> {
    let dir = cell.dir(out);
    if dir.join("checkpoints/latest.ckpt").is_file() {
        return Ok(CellState::Interrupted);
    }
    if !(dir.join("episodes.csv").is_file() && dir.join("policies").is_dir()) {
        return Ok(CellState::Fresh);
    }
    let all_evals = eval_labels(plan, cell).iter().all(|l| dir.join(format!("eval_{l}.csv")).is_file())
        && (!has_snapshots(cell) || dir.join(SNAPSHOT_EVAL).is_file());
    Ok(if all_evals { CellState::Finished } else { CellState::Trained })
}

/// A cell directory that holds a run of another spec (the study file was
/// edited after the cell ran) is refused rather than mixed in.
pub fn ensure_same_spec(cell: &Cell, dir: &Path) -> Result<()> {
    let file = dir.join("spec.ron");
    if !file.is_file() {
        return Ok(());
    }
    let stored = crate::spec::load_file(&file)?;
    if stored != cell.spec {
        bail!(
            "{} was run under another spec than cell {} of this study now resolves to (was the study file edited?); delete the directory to run the cell again",
            dir.display(),
            cell.index
        );
    }
    Ok(())
}

/// Runs `cell` into `out/cells/<name>/` on `threads` threads: skips it if
/// finished, resumes it if interrupted, else trains it; then writes every
/// missing evaluation of `plan`.
pub fn run_cell(cell: &Cell, out: &Path, plan: &EvalPlan, threads: usize) -> Result<CellOutcome> {
    let dir = cell.dir(out);
    let state = cell_state(cell, out, plan)?;
    if state != CellState::Fresh {
        ensure_same_spec(cell, &dir)?;
    }
    if state == CellState::Finished {
        return Ok(CellOutcome::Skipped);
    }
    let resumed = state == CellState::Interrupted;
    if matches!(state, CellState::Fresh | CellState::Interrupted) {
        let opts = TrainOptions { out: dir.clone(), threads, progress: true, resume: resumed, force: !resumed };
        train(&cell.spec, &opts).with_context(|| format!("cell {} ({})", cell.index, cell.name))?;
    }
    let episodes = plan.episodes.unwrap_or(cell.spec.eval.episodes);
    for label in eval_labels(plan, cell) {
        if dir.join(format!("eval_{label}.csv")).is_file() {
            continue;
        }
        let motion: &TargetMotion = if label == "train" {
            &cell.spec.target_motion
        } else {
            &cell.spec.eval.paths.iter().find(|p| p.name == label).expect("checked when the study was loaded").motion
        };
        evaluate(&dir, &cell.spec, motion, &label, episodes).with_context(|| format!("cell {} ({}): eval {label}", cell.index, cell.name))?;
    }
    if has_snapshots(cell) && !dir.join(SNAPSHOT_EVAL).is_file() {
        evaluate_snapshots(&dir, &cell.spec, episodes).with_context(|| format!("cell {} ({}): eval of the policy snapshots", cell.index, cell.name))?;
    }
    Ok(CellOutcome::Ran { resumed })
}
