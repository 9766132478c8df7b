//! The study's cells as the report holds them: grouped by (spec, variant),
//! compacted into the report directory, and checked before a number is
//! read from them.

use super::compact;
use super::error::{ReportError, Result};
use super::measure::CellData;
use crate::experiment::Staging;
use crate::study::{cell_state, ensure_same_spec, Cell, CellState, Study};
use std::collections::BTreeMap;
use std::path::Path;

/// Whether each cell with per-robot data collapsed (cells compacted before
/// per-robot curves were kept have no entry).
pub type CollapseByCell = BTreeMap<String, super::collapse::CellCollapse>;

/// The cells of each (spec, variant) group, in seed order.
pub(crate) fn groups(cells: &[Cell]) -> BTreeMap<String, Vec<&Cell>> {
    let mut g: BTreeMap<String, Vec<&Cell>> = BTreeMap::new();
    for c in cells {
        g.entry(c.group()).or_default().push(c);
    }
    g
}

/// Whether `a` and `b` name the same file or directory (both must exist).
pub(crate) fn same_place(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Cells of `dir` evaluated under another plan than the study's `eval`
/// (the study file changed after they ran) are refused, by name: counted,
/// they would mix two plans; left out, they would read as not run.
pub(crate) fn refuse_another_plan(study: &Study, cells: &[Cell], dir: &Path) -> Result<()> {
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
    if same_place(study_dir, out) {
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
        // Written beside the cell and renamed into place whole (one
        // staging rule for every output): a report that fails half-way (a
        // full disk) leaves no half-copied cell.
        let mut stage = Staging::new(&out.join("cells"));
        let staged = stage.dir(&c.name)?;
        if !c.trained_here() {
            // Evaluations only: the cell is its own compact form.
            compact::copy_recorded(&from, &staged).map_err(ReportError::within(format!("copying cell {} ({})", c.index, c.name)))?;
        } else if finished {
            compact::compact_cell(&from, &staged, block_for(block, c.spec.episode.episodes)).map_err(ReportError::within(format!("compacting cell {} ({})", c.index, c.name)))?;
        } else {
            compact::copy_compact(&from, &staged).map_err(ReportError::within(format!("copying compact cell {} ({})", c.index, c.name)))?;
        }
        stage.commit()?;
        n += 1;
    }
    Ok(n)
}

/// The evaluations every cell of a group carries (see
/// [`crate::study::eval_labels`]; `snapshots` where every cell keeps policy
/// snapshots), by group.
pub(crate) fn group_labels(study: &Study, cells: &[Cell]) -> BTreeMap<String, Vec<String>> {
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
pub(crate) fn check_curves_cover_the_run(d: &mut CellData, c: &Cell) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::block_for;

    #[test]
    fn every_run_has_twenty_blocks_of_at_least_two_episodes() {
        assert_eq!(block_for(50, 5000), 50);
        assert_eq!(block_for(50, 20), 2, "a block has at least 2 episodes");
        assert_eq!(block_for(1, 20), 1);
        assert_eq!(block_for(50, 400), 20, "at least 20 blocks a run");
    }
}
