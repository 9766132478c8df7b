//! Which cells of a study are finished and still what their manifests say:
//! what a summary of the study's cells (`encircle study --aggregate`) may
//! count. It refuses, naming them, cells missing, unfinished, run under
//! another spec than the study now resolves to, or holding a file that no
//! longer matches the sha256 its manifest records.

use super::cell::{cell_state, cells_under_another_plan, eval_labels, same_spec, CellState};
use super::error::{Result, StudyError};
use super::plan::{Cell, Study};
use crate::experiment::intact::check_all;
use std::path::Path;

/// The cells a summary counts, and those it leaves out.
#[derive(Clone, Debug)]
pub struct FinishedCells {
    /// The cells encircle trained, every one finished and intact.
    pub cells: Vec<Cell>,
    /// Cells trained outside encircle, left out (they have no training
    /// log): `encircle report` decides claims on their evaluations.
    pub left_out: Vec<String>,
}

/// The study's cells in `out` if every cell encircle trains is finished
/// and intact; else an error naming each one that is not.
pub fn finished_cells(study: &Study, cells: &[Cell], out: &Path) -> Result<FinishedCells> {
    let left_out: Vec<String> = cells.iter().filter(|c| !c.trained_here()).map(|c| c.name.clone()).collect();
    let own: Vec<Cell> = cells.iter().filter(|c| c.trained_here()).cloned().collect();
    let mut unfinished = Vec::new();
    let stale = cells_under_another_plan(&study.eval, &own, out)?;
    for c in &own {
        let prefix = format!("cell {} ({}): ", c.index, c.name);
        if let Some(s) = stale.iter().find(|s| s.starts_with(&prefix)) {
            unfinished.push(format!("{s} (the study's eval plan changed after it ran: run it again with --cell {} or --jobs to re-evaluate it)", c.index));
            continue;
        }
        if !same_spec(c, &c.dir(out))? {
            unfinished.push(format!(
                "cell {} ({}): run under another spec than this study now resolves to (was the study file edited, or --paper-scale given or left out?)",
                c.index, c.name
            ));
            continue;
        }
        let why = match cell_state(c, out, &study.eval)? {
            CellState::Finished => continue,
            _ if crate::experiment::lock::in_use(&c.dir(out)) => "running now (an encircle process is writing it): aggregate once it has finished",
            CellState::Fresh if !c.dir(out).exists() => "not started",
            CellState::Fresh => "started, no checkpoint yet",
            CellState::Interrupted => "interrupted (resume it: it has a checkpoint)",
            CellState::Trained => "trained, evaluation missing",
        };
        unfinished.push(format!("cell {} ({}): {why}", c.index, c.name));
    }
    if !unfinished.is_empty() {
        return Err(StudyError::Unfinished { unfinished, cells: own.len(), out: out.to_path_buf() });
    }
    for c in &own {
        check_recorded(study, c, out)?;
    }
    Ok(FinishedCells { cells: own, left_out })
}

/// A finished cell must still hold the bytes its manifest records: the
/// files a summary reads (which must be recorded), and every other file
/// the manifest lists (the policies, ...), which a summary does not read
/// but vouches for by counting the cell.
fn check_recorded(study: &Study, c: &Cell, out: &Path) -> Result<()> {
    let mut files = vec!["episodes.csv".to_string()];
    for l in eval_labels(&study.eval, c) {
        files.push(format!("eval_{l}.csv"));
        files.push(format!("eval_{l}_episodes.csv"));
    }
    let inputs: Vec<&str> = files.iter().map(String::as_str).collect();
    check_all(&c.dir(out), &inputs).map_err(StudyError::cell(c.index, &c.name, String::new()))?;
    Ok(())
}
