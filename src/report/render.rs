//! The report's text files: `REPORT.md`, `verdicts.csv`, `summary.md` (the
//! README's verdict table) and `compute.md` (wall times and core-hours).

use super::claims::{Against, ClaimsFile, ColumnReading, Decide, SummaryColumn};
use super::format::{md_escape, num, percent, verdict_word};
use super::RowResult;
use crate::experiment::{CsvSink, Staging};
use crate::study::{Cell, Study};
use super::error::Result;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Everything the writers need.
pub struct Context<'a> {
    pub claims: &'a ClaimsFile,
    pub study: &'a Study,
    pub study_file: &'a Path,
    /// The claims and study files as the report names them.
    pub places: &'a super::Places,
    pub cells: &'a [Cell],
    pub groups: &'a BTreeMap<String, Vec<&'a Cell>>,
    pub rows: &'a [RowResult],
    /// The collapse outcome of every group.
    pub collapse: &'a [super::collapse::GroupCollapse],
    /// The smallest effect each design decides.
    pub power: &'a super::Decidable,
    /// The contact table's rows (C6), by group and controller.
    pub contacts: &'a [super::measure::ContactRow],
    /// What the remedy costs, per remedied group and measure.
    pub costs: &'a [super::costs::CostRow],
    /// The rows decided again at the paper's scale.
    pub paper: Option<&'a super::paper_scale::PaperRows>,
    /// The IQM interval's simulated coverage, by seed count.
    pub coverage: &'a [(usize, f64)],
    /// Each cell's commits and compute, from its manifest.
    pub runs: &'a BTreeMap<String, super::measure::RunFacts>,
    /// The cells with compact outputs in the report directory.
    pub with_data: &'a std::collections::BTreeSet<String>,
}

/// The verdict with the seed count when some seeds are missing.
fn verdict_cell(r: &RowResult) -> String {
    let w = verdict_word(r);
    let bold = if r.verdict.is_some() { format!("**{w}**") } else { w };
    if r.seeds.0 > 0 && r.seeds.0 < r.seeds.1 {
        format!("{bold} ({} of {} seeds)", r.seeds.0, r.seeds.1)
    } else {
        bold
    }
}

fn against_name(a: &Against) -> String {
    match a {
        Against::Group(g) => format!("`{g}`"),
        Against::Controller(c) => format!("the {c} controller"),
        Against::Window { from, to } => format!("the same seeds over {}-{} % of training", num(from * 100.0), num(to * 100.0)),
        Against::FromFirstUpdate { length } => format!("the same seeds over {} % of training from the block of their first update", percent(*length)),
    }
}

/// The episodes a first-update window held, e.g. "episodes 150-249 on
/// every seed" or "episodes 150-249 to 200-299, by seed".
fn window_text(windows: &[(usize, usize)]) -> Option<String> {
    let (lo, hi) = (windows.iter().min()?, windows.iter().max()?);
    let span = |w: &(usize, usize)| format!("{}-{}", w.0, w.1 - 1);
    Some(if lo == hi { format!("episodes {} on every seed", span(lo)) } else { format!("episodes {} to {}, by seed", span(lo), span(hi)) })
}

fn criterion(r: &RowResult) -> String {
    match (r.decide, &r.against) {
        (Decide::AtMost(x), _) => format!("IQM <= {}{}", num(x), r.unit),
        (Decide::AtLeast(x), _) => format!("IQM >= {}{}", num(x), r.unit),
        (Decide::Lower, Some(a)) | (Decide::Higher, Some(a)) => {
            let word = if r.decide == Decide::Lower { "lower" } else { "higher" };
            let other = r.other_iqm.map(|v| format!(" (IQM {})", num(v))).unwrap_or_default();
            let held = window_text(&r.windows).map(|w| format!(": {w}")).unwrap_or_default();
            format!("{word} than {}{held}{other}", against_name(a))
        }
        _ => String::new(),
    }
}

fn value_cells(r: &RowResult) -> (String, String) {
    let mean = r.mean.map(|m| format!("{} [{}, {}]", num(m.point), num(m.ci.lo), num(m.ci.hi))).unwrap_or_else(|| "-".into());
    let iqm = r.iqm.map(|e| format!("{} [{}, {}]", num(e.point), num(e.ci.lo), num(e.ci.hi))).unwrap_or_else(|| "-".into());
    let poi = r.poi.map(|p| format!("; P = {:.2} [{:.2}, {:.2}]", p.point, p.ci.lo, p.ci.hi)).unwrap_or_default();
    let exact = r.p_exact.map(|p| format!("; {}", p_text(p))).unwrap_or_default();
    (mean, format!("{iqm}{poi}{exact}"))
}

/// An exact p-value: `p = 0.031`, or `p < 0.001`.
fn p_text(p: f64) -> String {
    if p >= 0.001 { format!("p = {p:.3}") } else { "p < 0.001".into() }
}

/// Per-seed values, strata separated by `/`.
fn per_seed(r: &RowResult) -> String {
    r.values.iter().map(|v| v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(" / ")).collect::<Vec<_>>().join(", ")
}

/// The seeds of the collapsed cells a row used, e.g. "s2, s4".
fn collapsed_seeds(r: &RowResult) -> String {
    r.collapsed.iter().map(|c| c.rsplit('-').next().unwrap_or(c).to_string()).collect::<Vec<_>>().join(", ")
}

/// The primary verdict, marked when a collapsed seed took part, and more
/// strongly when it decides the row (the healthy seeds' verdict differs).
fn marked_verdict(r: &RowResult) -> String {
    match (r.collapsed.is_empty(), r.decided_by_collapse()) {
        (true, _) => verdict_cell(r),
        (false, true) => format!("{} (decided by collapsed {})", verdict_cell(r), collapsed_seeds(r)),
        (false, false) => format!("{} (collapsed {} included)", verdict_cell(r), collapsed_seeds(r)),
    }
}

fn verdict_table(ctx: &Context<'_>) -> String {
    let mut s = String::from("| test | statement | reading | seeds | mean [95 % CI] | IQM [95 % CI] | criterion | verdict |\n|---|---|---|---|---|---|---|---|\n");
    for r in ctx.rows.iter().filter(|r| r.by_design.is_none()) {
        let (mean, iqm) = value_cells(r);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {}/{} | {mean} | {iqm} | {} | {} |",
            r.test,
            md_escape(&r.statement),
            r.reading,
            r.seeds.0,
            r.seeds.1,
            md_escape(&criterion(r)),
            marked_verdict(r)
        );
        if let Some(h) = &r.healthy {
            let (mean, iqm) = value_cells(h);
            let _ = writeln!(
                s,
                "| {} | (secondary) the same, healthy seeds only | {} | {}/{} | {mean} | {iqm} | {} | {} |",
                r.test,
                r.reading,
                h.seeds.0,
                h.seeds.1,
                md_escape(&criterion(h)),
                verdict_cell(h)
            );
        }
    }
    s
}

/// The rows that hold or fail by construction, with why.
fn by_design_section(ctx: &Context<'_>) -> String {
    let mut s = String::from("These rows are decided like the others, but their outcome follows from how the task or the test is built, not from what the robots learned, so they are evidence about the construction and stay out of the verdict table and the README's.\n\n| test | statement | reading | IQM [95 % CI] | criterion | verdict | why by design |\n|---|---|---|---|---|---|---|\n");
    for r in ctx.rows {
        let Some(why) = &r.by_design else { continue };
        let (_, iqm) = value_cells(r);
        let _ = writeln!(s, "| {} | {} | {} | {iqm} | {} | {} | {} |", r.test, md_escape(&r.statement), r.reading, md_escape(&criterion(r)), verdict_cell(r), md_escape(why));
    }
    s
}

/// The learner-collapse section: the rule, the table per group, and what
/// the collapsed seeds decide.
fn collapse_section(ctx: &Context<'_>) -> String {
    let judged: usize = ctx.collapse.iter().map(|g| g.cells.len()).sum();
    let legacy: usize = ctx.collapse.iter().map(|g| g.without_robot_curves).sum();
    let mut s = String::new();
    if judged == 0 {
        let _ = writeln!(
            s,
            "No cell here has per-robot training curves ({legacy} cells were compacted before they were kept), so no cell can be judged for learner collapse and no verdict carries a healthy-seeds row. Re-run the cells to judge them (PAPER.md, \"Learner collapse\")."
        );
        return s;
    }
    let _ = writeln!(s, "{}", super::collapse::render_collapse(ctx.collapse, &ctx.claims.collapse));
    let decided: Vec<String> = ctx.rows.iter().filter(|r| r.decided_by_collapse()).map(|r| format!("{} ({})", r.test, r.reading)).collect();
    let touched = ctx.rows.iter().filter(|r| !r.collapsed.is_empty()).count();
    let _ = writeln!(
        s,
        "{touched} verdict rows include a collapsed seed; each has a secondary row over the healthy seeds below it in the verdict table (never in its place). Rows whose verdict the collapsed seeds decide (it differs over the healthy seeds): {}.",
        if decided.is_empty() { "none".to_string() } else { decided.join(", ") }
    );
    s
}

/// The commits a compact cell's manifest records (the run's, then every
/// stage's), sorted and deduplicated; `None` without a readable manifest.
fn cell_commits<'a>(ctx: &'a Context<'_>, cell: &Cell) -> Option<&'a [String]> {
    ctx.runs.get(&cell.name).map(|f| f.commits.as_slice())
}

/// A commit as 12 hex digits, keeping the `-dirty` mark.
fn short_commit(k: &str) -> String {
    k.chars().take(12).collect::<String>() + if k.ends_with("-dirty") { "-dirty" } else { "" }
}

/// Cells built from a dirty tree or whose stages ran on different commits,
/// marked; every cell's commits are listed in `compute.md`.
fn provenance_section(ctx: &Context<'_>) -> String {
    let mut rows = Vec::new();
    let mut clean = 0;
    for c in ctx.cells.iter().filter(|c| ctx.with_data.contains(&c.name)) {
        let Some(commits) = cell_commits(ctx, c) else {
            rows.push(format!("| {} | (no readable manifest) | **unknown** |", c.name));
            continue;
        };
        let dirty = commits.iter().any(|k| !crate::study::provenance::is_clean(k));
        let mark = match (dirty, commits.len() > 1) {
            (false, false) => {
                clean += 1;
                continue;
            }
            (true, false) => "**dirty**",
            (false, true) => "**mixed commits**",
            (true, true) => "**dirty, mixed commits**",
        };
        rows.push(format!("| {} | {} | {mark} |", c.name, commits.iter().map(|k| short_commit(k)).collect::<Vec<_>>().join(", ")));
    }
    let mut s = format!(
        "{clean} cells ran every stage on one clean commit (each cell's commits are listed in `compute.md` and recorded in its `manifest.json`); {} are marked below: *dirty* cells were built from a tree with uncommitted changes, so their code cannot be checked out again, and *mixed* cells ran their stages on different commits.\n",
        rows.len()
    );
    if !rows.is_empty() {
        s.push_str("\n| cell | commits | mark |\n|---|---|---|\n");
        for r in rows {
            let _ = writeln!(s, "{r}");
        }
    }
    s
}

fn sensitivity_table(ctx: &Context<'_>) -> String {
    let mut s = String::from("| test | variant | verdict | verdict under the base reading | does the verdict change? |\n|---|---|---|---|---|\n");
    let mut any = false;
    for r in ctx.rows {
        let Some(base) = ctx.claims.base_of(&r.reading) else { continue };
        // Only variant rows of the same test whose base reading is a row too.
        let Some(b) = ctx.rows.iter().find(|b| b.test == r.test && b.reading == base) else { continue };
        any = true;
        use crate::stats::Verdict::{Fails, Holds, Inconclusive};
        let flips = match (r.verdict, b.verdict) {
            (Some(x), Some(y)) if x == y => "no",
            (Some(Holds), Some(Fails)) | (Some(Fails), Some(Holds)) => "**reversed**",
            (Some(Inconclusive), Some(_)) => "undecided under the variant",
            (Some(_), Some(Inconclusive)) => "decided under the variant",
            _ => "-",
        };
        let _ = writeln!(s, "| {} {} | {} | {} | {} | {flips} |", r.test, md_escape(&r.statement), r.reading, verdict_cell(r), verdict_cell(b));
    }
    if any { s } else { String::new() }
}

/// The contact table (C6) from [`super::measure::contact_rows`], computed
/// with the other measures.
fn contact_table(ctx: &Context<'_>) -> String {
    let mut s = String::from(
        "| group | controller | contacts / episode | contact-free episodes | safe-distance violations / episode | contacts at spawn (all episodes) | seeds |\n|---|---|---|---|---|---|---|\n",
    );
    for r in ctx.contacts {
        let _ = writeln!(s, "| `{}` | {} | {} | {:.0} % | {} | {:.0} | {} |", r.group, r.controller, num(r.contacts), 100.0 * r.contact_free, num(r.violations), r.spawn_contacts, r.seeds);
    }
    s
}

/// `value` of every group, worded once if all groups share it, else as
/// "a (groups), b (groups)" in value order.
fn per_group<T: Ord + Clone>(ctx: &Context<'_>, value: impl Fn(&Cell) -> T, word: impl Fn(&T) -> String) -> String {
    let mut by: BTreeMap<T, Vec<String>> = BTreeMap::new();
    for (g, cells) in ctx.groups {
        if let Some(c) = cells.first() {
            let names = by.entry(value(c)).or_default();
            if !names.contains(g) {
                names.push(g.clone());
            }
        }
    }
    if by.len() == 1 {
        return by.keys().next().map(&word).unwrap_or_default();
    }
    by.iter().map(|(v, groups)| format!("{} ({})", word(v), groups.join(", "))).collect::<Vec<_>>().join(", ")
}

/// The seeds of `cell`'s group.
fn seeds_of(ctx: &Context<'_>, cell: &Cell) -> Vec<u64> {
    ctx.groups.get(&cell.group()).map(|cs| cs.iter().map(|c| c.seed).collect()).unwrap_or_default()
}

/// The cells' training episodes, as the report words it.
fn episodes_per_cell(ctx: &Context<'_>) -> String {
    per_group(ctx, |c| c.spec.episode.episodes, |e| e.to_string())
}

/// The study file's name (the report lives elsewhere than the study file).
fn study_file_name(ctx: &Context<'_>) -> String {
    ctx.study_file.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()
}

fn scale_text(ctx: &Context<'_>) -> String {
    let st = ctx.study;
    let episodes = episodes_per_cell(ctx);
    let warmup = if st.scale.is_some() || st.spec_set.iter().any(|s| s.scale.is_some()) {
        format!("; updates start after {} transitions per learner", per_group(ctx, |c| c.spec.learner.warmup.unwrap_or(0), |w| w.to_string()))
    } else {
        String::new()
    };
    let eval = st.eval.episodes.map(|e| e.to_string()).unwrap_or_else(|| "each spec's number of".into());
    let note = if st.note.is_empty() { String::new() } else { format!(" {}", st.note.trim()) };
    format!(
        "**Scale.** {episodes} training episodes per cell{warmup} (the study file `{}` in `{}/`).{note} {} per group. After training, every cell evaluates its learned policies, the classical baseline and a do-nothing controller on the same {eval} seeded episodes of each motion, one row per episode and controller.",
        study_file_name(ctx),
        ctx.places.study_dir,
        per_group(ctx, |c| seeds_of(ctx, c), |s| format!("{} seeds ({})", s.len(), s.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", "))),
    )
}

fn statistics_text(ctx: &Context<'_>) -> String {
    let b = &ctx.claims.bootstrap;
    format!(
        "**Statistics.** Each test turns a cell into one number (its *measure*; see the test). Over a group's \
         seeds: the mean and the interquartile mean (IQM: the mean of the middle half of the sorted values, \
         for 5 seeds the middle 3; a test on several evaluation paths first takes each seed's mean over its \
         paths, because the same policies fly every path), each with a {}% bootstrap percentile interval over \
         seeds ({} resamples of whole seeds; each row draws from the bootstrap stream of seed {} named by \
         its test and reading, so the report is byte-reproducible and a row added to the claims moves no \
         other interval). A threshold test **holds** when the IQM's interval \
         lies wholly on the claimed side of the threshold, **fails** when it lies wholly on the other side, \
         and is **inconclusive** when it straddles it. A comparison uses the probability of improvement P \
         (the chance that a seed of this side does better than one of the other, ties counting 1/2): it holds \
         when P's interval lies above 1/2 and fails when it lies below. The IQM rather than the mean decides, \
         because one collapsed learner can drag a mean over 5 seeds across any threshold; the IQM's value is \
         robust to one such seed, but its interval is not: a resample that draws the outlying seed twice or \
         more (about a quarter of resamples for 5 seeds) moves the IQM towards it, so one outlier can widen \
         the interval across the threshold and leave a test inconclusive (the per-seed values are listed \
         under each test). Threshold tests count the threshold itself as holding (`AtMost`: hi <= threshold); \
         comparisons need P strictly above or below 1/2. Between two groups, P compares every seed of one \
         with every seed of the other (unpaired); between two controllers, which ran on the same cells and \
         episodes, or two windows of the same training runs, it is paired: the fraction of seeds on which \
         this side does better than the other on the same cell, with seeds (not values) resampled.",
        b.confidence_pct, b.resamples, b.seed
    )
}

fn report_md(ctx: &Context<'_>, figures: &[String]) -> Result<String> {
    let done = ctx.cells.iter().filter(|c| ctx.with_data.contains(&c.name)).count();
    let mut s = String::new();
    let _ = writeln!(s, "# {}\n", ctx.claims.title);
    let _ = writeln!(
        s,
        "Generated by `encircle report` from `{}` and the cells of study `{}`: {done} of {} cells have run. Every number below comes from the compact cell outputs in `cells/` (training curves in blocks of {} episodes (fewer for runs under 1,000 episodes: 20 blocks a run, with at least 2 episodes a block), per-episode evaluation rows, and each cell's manifest with the sha256 of its full logs).\n",
        ctx.places.claims,
        ctx.study.name,
        ctx.cells.len(),
        ctx.claims.block
    );
    let pending = |here: bool| -> Vec<String> { ctx.cells.iter().filter(|c| c.trained_here() == here && !ctx.with_data.contains(&c.name)).map(|c| c.index.to_string()).collect() };
    let (to_run, to_evaluate) = (pending(true), pending(false));
    if !to_run.is_empty() {
        let _ = writeln!(
            s,
            "**Cells still to run** (their rows are *pending* or count fewer seeds): {}. Run each with `encircle study {} --out runs/claims --cell K` (the committed cells need not run again), then `encircle report runs/claims`, which adds them to the committed ones.\n",
            to_run.join(", "),
            ctx.places.study
        );
    }
    if !to_evaluate.is_empty() {
        let _ = writeln!(
            s,
            "**Cells trained outside encircle, not evaluated yet** (their rows are *pending* or count fewer seeds): {}. Train each where its variant's `trained_by` says, and write its evaluations with `encircle.evaluate_cell` into the study directory, then report it again.\n",
            to_evaluate.join(", ")
        );
    }
    if !ctx.claims.readings.is_empty() {
        let _ = writeln!(s, "**Readings.** {}\n", ctx.claims.readings.trim());
    }
    let _ = writeln!(s, "{}\n", scale_text(ctx));
    let _ = writeln!(s, "{}\n", statistics_text(ctx));
    let _ = writeln!(s, "{}\n", super::exact::paragraph(ctx.coverage, ctx.claims.bootstrap.confidence_pct, ctx.claims.min_seeds));
    let _ = writeln!(s, "## Verdicts\n\n{}", verdict_table(ctx));
    if let Some(p) = ctx.paper {
        let _ = writeln!(s, "## At the paper's scale\n\n{}", super::paper_scale::section(p, ctx.rows, ctx.groups));
    }
    let _ = writeln!(s, "## What the seeds can decide\n\n{}", power_section(ctx));
    if ctx.rows.iter().any(|r| r.by_design.is_some()) {
        let _ = writeln!(s, "## Rows that hold or fail by design\n\n{}", by_design_section(ctx));
    }
    let _ = writeln!(s, "## Learner collapse\n\n{}", collapse_section(ctx));
    if !ctx.costs.is_empty() {
        let _ = writeln!(s, "## What the remedy costs\n\n{}", super::costs::section(ctx.costs));
    }
    let sens = sensitivity_table(ctx);
    if !sens.is_empty() {
        let _ = writeln!(s, "## Sensitivity: does a verdict flip?\n\n{sens}");
    }
    let _ = writeln!(s, "## The claims, their tests and the per-seed values\n");
    for claim in &ctx.claims.claims {
        let _ = writeln!(s, "### {}: {}\n\n> {}\n", claim.id, claim.title, claim.quote);
        for t in &claim.tests {
            let _ = writeln!(s, "- **{}** {}. {}", t.id, t.statement, t.why);
            for r in ctx.rows.iter().filter(|r| r.test == t.id) {
                let values = if r.values.is_empty() { "none yet".to_string() } else { per_seed(r) };
                let note = r.note.as_ref().map(|n| format!(" ({n})")).unwrap_or_default();
                let _ = writeln!(s, "  - {}: {} per seed: {values}{note}{}", r.reading, verdict_word(r), decidable_note(ctx, r));
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Physical contacts and safe-distance violations (C6)\n\nOn the training motion's evaluation episodes, means over each group's seeds. A *contact* is a pair of surfaces touching (within 1 micrometre) after a step; a *violation* is eq. 16's count of safe radii overlapping, summed over robots and steps, which the spawn can force (robots start as close as 0.15 m to the target, inside the 0.2 m of the two safe radii).\n\n{}", contact_table(ctx));
    let _ = writeln!(s, "## Provenance\n\n{}", provenance_section(ctx));
    if !figures.is_empty() {
        let _ = writeln!(s, "## Figures\n");
        for f in figures {
            let _ = writeln!(s, "![{f}]({f})\n");
        }
    }
    Ok(s)
}

fn effect_text(e: Option<f64>) -> String {
    e.map(|e| format!("{e:.2} sd")).unwrap_or_else(|| format!("more than {} sd", num(super::POWER.max)))
}

/// The smallest decidable effect of every design, and what it means.
fn power_section(ctx: &Context<'_>) -> String {
    let p = &super::POWER;
    let mut s = format!(
        "A verdict is only as sharp as its seeds: an effect smaller than its interval's width comes out inconclusive however real it is. Below, the smallest effect each kind of test decides in {} % of {} simulated studies at its seed count (seeds' values drawn from normal distributions shifted by the effect, decided by the same bootstrap, {} resamples; `stats::power`, one stream per design). The figure is an estimate too: the decided share of {} studies has a standard error of {:.1} percentage points, on a grid of {} sd. The effect is in units of the seeds' own standard deviation: for a threshold test, the distance of the seeds' centre from the threshold; for two groups, the shift between them; for a paired comparison, the mean paired difference. Each row of the claims below repeats its own figure with its seeds' sd. An inconclusive row says that no effect of at least this size was there to find, not that there is none.\n\n| design | smallest decidable effect |\n|---|---|\n",
        format!("{:.0}", p.power * 100.0),
        p.studies,
        p.bootstrap.resamples,
        p.studies,
        100.0 * crate::stats::power::share_standard_error(p.power, p.studies),
        p.step
    );
    for (d, e) in ctx.power {
        let _ = writeln!(s, "| {} | {} |", d.describe(), effect_text(*e));
    }
    s
}

/// Population sd of a row's per-seed values (each seed's mean over paths).
fn seed_sd(r: &RowResult) -> Option<f64> {
    let v = super::seed_means(&r.values);
    if v.len() < 2 {
        return None;
    }
    crate::stats::population_sd(&v)
}

/// "; decidable from 1.20 sd (here 0.35)" for a row with data.
fn decidable_note(ctx: &Context<'_>, r: &RowResult) -> String {
    let Some(e) = r.design().and_then(|d| ctx.power.get(&d)) else { return String::new() };
    let here = match (e, seed_sd(r)) {
        (Some(_), Some(sd)) if r.decide.is_comparison() => format!(" (the seeds' sd here: {})", num(sd)),
        (Some(e), Some(sd)) => format!(" (here {}{})", num(e * sd), r.unit),
        _ => String::new(),
    };
    format!("; smallest decidable effect at these seeds: {}{here}", effect_text(*e))
}

/// The README's verdict table: one row per test, one column per entry of
/// the claims file's `summary` (or per reading).
fn summary_md(ctx: &Context<'_>) -> String {
    let columns = summary_columns(ctx.claims);
    let mut s = String::from("| test | statement |");
    for c in &columns {
        let _ = write!(s, " {} |", md_escape(&c.heading));
    }
    let _ = writeln!(s, "\n|---|---|{}", "---|".repeat(columns.len()));
    let mut tests: Vec<&str> = Vec::new();
    for r in ctx.rows {
        if !tests.contains(&r.test.as_str()) {
            tests.push(&r.test);
        }
    }
    let short = |r: &RowResult| {
        let v = r.iqm.map(|e| format!(" ({})", num(e.point))).unwrap_or_default();
        let p = r.poi.map(|p| format!(" (P = {:.2})", p.point)).unwrap_or_default();
        let seeds = if r.seeds.0 > 0 && r.seeds.0 < r.seeds.1 { format!(", {}/{} seeds", r.seeds.0, r.seeds.1) } else { String::new() };
        format!("{}{}{seeds}", verdict_word(r), if r.poi.is_some() { p } else { v })
    };
    for t in tests {
        let rows: Vec<&RowResult> = ctx.rows.iter().filter(|r| r.test == t && r.by_design.is_none()).collect();
        if rows.is_empty() {
            continue;
        }
        let _ = write!(s, "| {t} | {} |", md_escape(&rows[0].statement));
        for c in &columns {
            let cell: Vec<String> = rows
                .iter()
                .filter_map(|r| c.readings.iter().find(|cr| cr.reading == r.reading).map(|cr| (cr, r)))
                .map(|(cr, r)| if cr.label.is_empty() { short(r) } else { format!("{}: {}", md_escape(&cr.label), short(r)) })
                .collect();
            let _ = write!(s, " {} |", cell.join("; "));
        }
        s.push('\n');
    }
    // The table travels alone (into the README): it carries the study's
    // note on what its training length can judge.
    let _ = write!(s, "\n**Scale.** {} training episodes per cell. {}\n", episodes_per_cell(ctx), ctx.study.note.trim());
    s
}

/// The claims file's summary columns, or one per reading.
fn summary_columns(claims: &ClaimsFile) -> Vec<SummaryColumn> {
    if !claims.summary.is_empty() {
        return claims.summary.clone();
    }
    let column = |r: &str| SummaryColumn { heading: r.to_string(), readings: vec![ColumnReading { reading: r.to_string(), label: String::new() }] };
    claims.verdict_readings().into_iter().map(column).collect()
}

/// One row of `verdicts.csv`.
#[derive(serde::Serialize)]
struct VerdictRow<'a> {
    claim: &'a str,
    test: &'a str,
    reading: &'a str,
    group: &'a str,
    seeds: usize,
    mean: Option<String>,
    iqm: Option<String>,
    iqm_lo: Option<String>,
    iqm_hi: Option<String>,
    poi: Option<String>,
    poi_lo: Option<String>,
    poi_hi: Option<String>,
    /// The exact test's one-sided p of the claim, and of its opposite.
    p_exact: Option<String>,
    p_exact_against: Option<String>,
    verdict: String,
    /// `all` (the primary row) or `healthy` (the secondary row over the
    /// seeds that did not collapse).
    seeds_used: &'static str,
    /// Collapsed cells among the seeds of the primary row, `;`-separated.
    collapsed: String,
    /// 1: the row holds or fails by construction (REPORT.md's own section).
    by_design: u8,
}

fn verdicts_csv(ctx: &Context<'_>, mut sink: CsvSink) -> Result<()> {
    let f = |v: f64| format!("{v:.6}");
    for primary in ctx.rows {
        let secondary = primary.healthy.as_deref().map(|h| (h, "healthy"));
        for (r, seeds_used) in std::iter::once((primary, "all")).chain(secondary) {
            sink.record(&VerdictRow {
                claim: &r.claim,
                test: &r.test,
                reading: &r.reading,
                group: &r.group,
                seeds: r.seeds.0,
                mean: r.mean.map(|e| f(e.point)),
                iqm: r.iqm.map(|e| f(e.point)),
                iqm_lo: r.iqm.map(|e| f(e.ci.lo)),
                iqm_hi: r.iqm.map(|e| f(e.ci.hi)),
                poi: r.poi.map(|e| f(e.point)),
                poi_lo: r.poi.map(|e| f(e.ci.lo)),
                poi_hi: r.poi.map(|e| f(e.ci.hi)),
                p_exact: r.p_exact.map(f),
                p_exact_against: r.p_exact_against.map(f),
                verdict: verdict_word(r),
                seeds_used,
                collapsed: primary.collapsed.join(";"),
                by_design: primary.by_design.is_some() as u8,
            })?;
        }
    }
    Ok(sink.close()?)
}

/// Wall time and core-hours per simulation, from the cells' manifests.
fn compute_md(ctx: &Context<'_>) -> String {
    // Per simulation: (cell wall seconds, core-seconds, training env-steps).
    let mut by_sim: BTreeMap<String, (Vec<f64>, f64, u64)> = BTreeMap::new();
    for c in ctx.cells {
        let Some(f) = ctx.runs.get(&c.name) else { continue };
        let (wall, core, steps) = (f.wall_seconds, f.core_seconds, f.train_env_steps);
        let sim = c.spec_stem().split('_').next().unwrap_or("").to_string();
        let e = by_sim.entry(sim).or_default();
        e.0.push(wall);
        e.1 += core;
        e.2 += steps;
    }
    let mut s = String::from(
        "# Compute of the claims study\n\n\
         Wall seconds and core-seconds (wall seconds x threads) of every stage (training and evaluation) recorded in the cells' manifests, \
         on the machines that ran them; a resumed cell counts its training up to its last checkpoint once. \
         The study's own wall time is the wall-hours divided by the number of cells run at a time.\n\n\
         | simulation | cells | training env-steps | wall-hours | core-hours | wall per cell, min / median / max (minutes) |\n|---|---|---|---|---|---|\n",
    );
    let (mut wall_total, mut core_total, mut cells) = (0.0, 0.0, 0);
    for (sim, (walls, core, steps)) in &mut by_sim {
        walls.sort_by(f64::total_cmp);
        let wall: f64 = walls.iter().sum();
        let _ = writeln!(
            s,
            "| {sim} | {} | {steps} | {:.2} | {:.2} | {:.1} / {:.1} / {:.1} |",
            walls.len(),
            wall / 3600.0,
            *core / 3600.0,
            walls[0] / 60.0,
            crate::stats::quantile(walls, 0.5).unwrap_or(f64::NAN) / 60.0,
            walls[walls.len() - 1] / 60.0
        );
        wall_total += wall;
        core_total += *core;
        cells += walls.len();
    }
    let _ = writeln!(s, "| all | {cells} | | {:.2} | {:.2} | |", wall_total / 3600.0, core_total / 3600.0);
    let _ = writeln!(s, "\n## Commits\n\nThe commits each cell's manifest records (its training and every stage); `-dirty`: built from a tree with uncommitted changes.\n\n| cell | commits |\n|---|---|");
    for c in ctx.cells {
        if let Some(commits) = cell_commits(ctx, c) {
            let _ = writeln!(s, "| {} | {} |", c.name, commits.iter().map(|k| short_commit(k)).collect::<Vec<_>>().join(", "));
        }
    }
    s
}

/// Writes the text files (REPORT.md lists `figures`, the file names the
/// figures are written under); returns their paths.
pub fn write_all(ctx: &Context<'_>, figures: &[String], staging: &mut Staging) -> Result<()> {
    staging.write("REPORT.md", report_md(ctx, figures)?.as_bytes())?;
    staging.write("summary.md", summary_md(ctx).as_bytes())?;
    verdicts_csv(ctx, staging.rows("verdicts.csv")?)?;
    staging.write("compute.md", compute_md(ctx).as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The claims file's layout is the table's; without one, each verdict
    /// reading is a column of its own, headed by its name.
    #[test]
    fn without_a_layout_each_verdict_reading_is_a_column_of_its_own() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/claims.ron");
        let (mut claims, _) = super::super::claims::load_claims(&path).unwrap();
        assert_eq!(summary_columns(&claims), claims.summary);
        claims.summary.clear();
        let columns = summary_columns(&claims);
        let readings = claims.verdict_readings();
        assert_eq!(columns.len(), readings.len());
        for (c, r) in columns.iter().zip(&readings) {
            assert_eq!(c.heading, *r);
            assert_eq!(c.readings, [ColumnReading { reading: r.to_string(), label: String::new() }]);
        }
    }
}
