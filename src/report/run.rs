//! `encircle report` from end to end: the claims and study files loaded and
//! checked, the finished cells compacted ([`super::cells`]), every row
//! decided ([`super::decide`]) and the report's files written together.

use super::cells::{check_curves_cover_the_run, compact_finished, group_labels, groups, has_data, refuse_another_plan, same_place};
use super::claims::{self, ClaimsFile};
use super::compact;
use super::decide::{decidable_effects, decide_row, row_cells, RowInputs};
use super::error::{ReportError, Result};
use super::measure::{self, CellData};
use super::places::Places;
use super::row::RowResult;
use super::streams::row_stream;
use super::{by_design, collapse, costs, exact, figure_data, figures, paper_scale, render};
use crate::experiment::Staging;
use crate::study::{ensure_same_spec, load_study_at, Cell, Study};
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

/// What the report wrote.
#[derive(Clone, Debug)]
pub struct ReportSummary {
    pub files: Vec<PathBuf>,
    pub compacted: usize,
    pub cells_with_data: usize,
    pub cells: usize,
    pub rows: Vec<RowResult>,
}

/// Runs the report (see the module doc).
pub fn report(opts: &ReportOptions) -> Result<ReportSummary> {
    let (claims, named_study) = claims::load_claims(&opts.claims)?;
    let study_file = opts.study.clone().unwrap_or(named_study.clone());
    // Whether the cells are the claims file's own study's (not a smoke study).
    let own_study = same_place(&study_file, &named_study);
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
    let compacted = compact_finished(study, cells, &opts.study_dir, &opts.out, claims.block)?;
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
    let collapses = collapse::cell_collapses(cells, &opts.out, &claims.collapse, true)?;
    let groups = groups(cells);
    let is_collapsed = |c: &Cell| collapses.get(&c.name).is_some_and(|k| k.is_collapsed());
    let healthy_groups: BTreeMap<String, Vec<&Cell>> = groups.iter().map(|(g, cs)| (g.clone(), cs.iter().copied().filter(|c| !is_collapsed(c)).collect())).collect();
    let mut rows = Vec::new();
    for claim in &claims.claims {
        for test in &claim.tests {
            for row in &test.rows {
                let inputs = RowInputs { claims, claim: claim.id.as_str(), test, row, groups: &groups, stream: row_stream(&test.id, &row.reading, false) };
                let mut r = decide_row(&inputs, &mut data);
                if let (Some(rule), Some(group)) = (test.fixed_if, groups.get(&row.group)) {
                    if let Some(why) = by_design::fixed_reason(rule, test, group, &mut data).map_err(ReportError::within(format!("test {} on group {}", test.id, row.group)))? {
                        r.by_design = Some(why);
                    }
                }
                r.collapsed = row_cells(row, &groups).into_iter().filter(|c| data.contains_key(&c.name) && is_collapsed(c)).map(|c| c.name.clone()).collect();
                if !r.collapsed.is_empty() {
                    let healthy = RowInputs { groups: &healthy_groups, stream: row_stream(&test.id, &row.reading, true), ..inputs };
                    r.healthy = Some(Box::new(decide_row(&healthy, &mut data)));
                }
                rows.push(r);
            }
        }
    }
    let healthy_with_data: BTreeMap<String, Vec<&Cell>> = healthy_groups.iter().map(|(g, cs)| (g.clone(), cs.iter().copied().filter(|c| data.contains_key(&c.name)).collect())).collect();
    let costs = costs::cost_rows(&claims.costs, &healthy_with_data, &mut data)?;
    let collapse_groups = collapse::collapse_groups(cells, &opts.out, &claims.collapse, &collapses)?;
    // The paper-scale rows stand beside the claims file's own study only:
    // a report over another study (a smoke study) has none.
    let paper = match &claims.paper_scale {
        Some(p) if own_study => Some(paper_scale::decide(claims, &opts.claims, p, &rows, opts.paper_runs.as_deref())?),
        _ => None,
    };
    let power = decidable_effects(claims, &rows)?;
    let coverage = exact::interval_coverage(claims.bootstrap.seed, claims.bootstrap.confidence_pct)?;
    let contacts = measure::contact_rows(&groups, &mut data)?;
    let figure_inputs = figure_data::Inputs { groups: &groups, rows: &rows, by_cell: &collapses, seed: claims.bootstrap.seed };
    let figures = figure_data::figure_data(&figure_inputs, &mut data)?;
    let runs = measure::run_facts(cells, &opts.out);
    let with_data: std::collections::BTreeSet<String> = data.keys().cloned().collect();
    let places = Places::of(&opts.claims, study_file);
    // Every file is written under its `.partial` name and renamed into
    // place with the rest only once all are written: a report that fails
    // half-way (a full disk, a figure that cannot be drawn, a crash) leaves
    // the previous REPORT.md, tables and figures as they were.
    let mut staging = Staging::sweeping(&opts.out)?;
    let ctx = render::Context {
        claims,
        study,
        study_file,
        places: &places,
        cells,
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
    };
    render::write_all(&ctx, &figures.names(), &mut staging)?;
    crate::experiment::Faults::from_env().in_report()?;
    figures::write_all(&mut staging, &figures)?;
    let files = staging.commit()?.into_iter().map(|name| opts.out.join(name)).collect();
    Ok(ReportSummary { files, compacted, cells_with_data: data.len(), cells: cells.len(), rows })
}
