//! The claims at the paper's scale: the rows of some claims (the claims
//! file's `paper_scale.claims`) decided again on the cells of a second
//! study that trains as long as the paper did (`paper_scale.study`, its
//! compact cells in `paper_scale.cells`), set beside the study's own
//! verdicts in REPORT.md. A row is decided on the paper-scale group of the
//! same name; where the second study has no such group, it is left out.
//! With as few seeds as a paper-scale study affords, most rows read "too
//! few seeds": the per-seed values and which way they lean are what such a
//! column can show, and where they lean against the short runs' verdict
//! the report says so.

use super::claims::{ClaimsFile, Decide, PaperScale};
use super::error::{ReportError, Result};
use super::measure::CellData;
use super::format::{num, verdict_word};
use super::cells::check_curves_cover_the_run;
use super::decide::{decide_row, row_cells, RowInputs};
use super::row::RowResult;
use super::streams::paper_scale_row_stream;
use crate::stats::Verdict;
use crate::study::{ensure_same_spec, load_study_at, Cell};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};


/// The paper-scale rows, each beside the row of the study it repeats.
pub struct PaperRows {
    /// The paper-scale study's name and its cells' training length.
    pub study: String,
    pub episodes: Vec<usize>,
    /// Cells with data / cells in the study.
    pub cells: (usize, usize),
    /// (index of the study's row in the report's rows, the same test on
    /// the paper-scale group).
    pub rows: Vec<(usize, RowResult)>,
}

/// Where the paper-scale study's compact cells are: `paper.cells`, relative
/// to the claims file.
pub fn cells_dir(claims_path: &Path, paper: &PaperScale) -> PathBuf {
    claims_path.parent().unwrap_or(Path::new(".")).join(&paper.cells)
}

/// Decides the rows of `paper.claims` on the paper-scale study's cells.
/// `runs`: a directory whose finished cells of that study are compacted
/// into [`cells_dir`] first (as `encircle report` compacts its own).
pub fn decide(claims: &ClaimsFile, claims_path: &Path, paper: &PaperScale, rows: &[RowResult], runs: Option<&Path>) -> Result<PaperRows> {
    let base = claims_path.parent().unwrap_or(Path::new("."));
    let study_file = base.join(&paper.study);
    let (study, cells) = load_study_at(&study_file, false)?;
    let out = cells_dir(claims_path, paper);
    if let Some(runs) = runs {
        std::fs::create_dir_all(out.join("cells")).map_err(ReportError::io("create", out.join("cells")))?;
        super::compact_finished(&study, &cells, runs, &out, claims.block)?;
    }
    let mut data: BTreeMap<String, CellData> = BTreeMap::new();
    for c in &cells {
        if super::has_data(c, &out, &study.eval) {
            let dir = c.dir(&out);
            ensure_same_spec(c, &dir)?;
            super::compact::check_compact(&dir, &c.name, true)?;
            let mut d = CellData::new(&dir, &c.spec);
            check_curves_cover_the_run(&mut d, c).map_err(ReportError::within(format!("paper-scale cell {}", c.name)))?;
            data.insert(c.name.clone(), d);
        }
    }
    let collapses = super::collapse::cell_collapses(&cells, &out, &claims.collapse, true)?;
    let is_collapsed = |c: &Cell| collapses.get(&c.name).is_some_and(|k| k.is_collapsed());
    let groups = super::groups(&cells);
    let mut out_rows = Vec::new();
    for claim in claims.claims.iter().filter(|c| paper.claims.contains(&c.id)) {
        for test in &claim.tests {
            for row in &test.rows {
                let Some(at) = rows.iter().position(|r| r.test == test.id && r.reading == row.reading) else { continue };
                let against_present = row.groups().all(|(_, g)| groups.contains_key(g));
                if !against_present {
                    continue;
                }
                let inputs = RowInputs { claims, claim: &claim.id, test, row, groups: &groups, stream: paper_scale_row_stream(&test.id, &row.reading) };
                let mut r = decide_row(&inputs, &mut data);
                r.collapsed = row_cells(row, &groups).into_iter().filter(|c| data.contains_key(&c.name) && is_collapsed(c)).map(|c| c.name.clone()).collect();
                out_rows.push((at, r));
            }
        }
    }
    let mut episodes: Vec<usize> = cells.iter().map(|c| c.spec.episode.episodes).collect();
    episodes.sort_unstable();
    episodes.dedup();
    Ok(PaperRows { study: study.name.clone(), episodes, cells: (data.len(), cells.len()), rows: out_rows })
}

/// Which way a row's values lean, whatever its verdict: the IQM on the
/// claim's side of a threshold, the probability of improvement above or
/// below 1/2.
fn leaning(r: &RowResult) -> Option<bool> {
    match r.decide {
        Decide::AtMost(x) => r.iqm.map(|e| e.point <= x),
        Decide::AtLeast(x) => r.iqm.map(|e| e.point >= x),
        Decide::Lower | Decide::Higher => r.poi.and_then(|p| if p.point == 0.5 { None } else { Some(p.point > 0.5) }),
    }
}

/// Whether the paper-scale row leans against the study's verdict.
fn disagrees(short: &RowResult, paper: &RowResult) -> bool {
    match (short.verdict, leaning(paper)) {
        (Some(Verdict::Holds), Some(false)) | (Some(Verdict::Fails), Some(true)) => true,
        _ => paper.verdict.is_some_and(|v| short.verdict.is_some_and(|s| s != v)),
    }
}

/// REPORT.md's "At the paper's scale" section.
pub fn section(p: &PaperRows, rows: &[RowResult], groups: &BTreeMap<String, Vec<&Cell>>) -> String {
    let lengths = p.episodes.iter().map(|e| e.to_string()).collect::<Vec<_>>().join(", ");
    let mut s = format!(
        "The rows of these claims decided again on the cells of study `{}` ({lengths} training episodes a cell, the specs' own warm-up and noise schedule; {} of {} cells have run), each beside this study's verdict on its own cells (their training length in brackets). A paper-scale row has the seeds a paper-scale run affords, so it is mostly *too few seeds*; its per-seed values, its IQM and which way it leans (the IQM's side of the threshold, or P above or below 1/2) are what it shows. **disagrees** marks a row that leans against this study's verdict, or is decided otherwise.\n\n| test | reading | this study | paper scale: seeds, per-seed values | paper scale: IQM | paper scale: verdict | agree? |\n|---|---|---|---|---|---|---|\n",
        p.study, p.cells.0, p.cells.1
    );
    for (at, r) in &p.rows {
        let short = &rows[*at];
        let episodes = groups.get(&short.group).and_then(|g| g.first()).map(|c| format!("; {} episodes", c.spec.episode.episodes)).unwrap_or_default();
        let values = if r.values.is_empty() { "-".to_string() } else { r.values.iter().map(|v| num(super::seed_means(std::slice::from_ref(v))[0])).collect::<Vec<_>>().join(", ") };
        let iqm = r.iqm.map(|e| num(e.point)).unwrap_or_else(|| "-".into());
        let poi = r.poi.map(|e| format!("; P = {:.2}", e.point)).unwrap_or_default();
        let short_text = format!("{} (IQM {}{episodes})", verdict_word(short), short.iqm.map(|e| num(e.point)).unwrap_or_else(|| "-".into()));
        let mark = if disagrees(short, r) { "**disagrees**" } else { "" };
        let collapsed = if r.collapsed.is_empty() { String::new() } else { format!(" (collapsed: {})", r.collapsed.len()) };
        let _ = writeln!(s, "| {} | {} | {short_text} | {}: {values}{collapsed} | {iqm}{poi} | {} | {mark} |", r.test, r.reading, r.values.len(), verdict_word(r));
    }
    s
}
