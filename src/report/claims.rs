//! The claims file (`reproductions/claims.ron`), one to one: each claim of
//! the paper as tests, each test a measure, a criterion and the groups of
//! cells (readings) it is decided on.

pub use super::error::{ClaimsError, OfClaims};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A claims file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimsFile {
    /// The study whose cells decide the claims, relative to this file.
    pub study: String,
    pub bootstrap: BootstrapSpec,
    /// Episodes per block of the compact training curves.
    pub block: usize,
    /// When a robot counts as collapsed (PAPER.md, "Learner collapse").
    #[serde(default)]
    pub collapse: super::collapse::CollapseRule,
    /// REPORT.md's title.
    #[serde(default = "default_title")]
    pub title: String,
    /// What the rows' readings mean (REPORT.md's "Readings" paragraph;
    /// empty: none).
    #[serde(default)]
    pub readings: String,
    /// The columns of `summary.md` (the README's verdict table), in order.
    /// Given, every reading of a verdict row is in exactly one column;
    /// empty: one column per reading, in the order the rows first name them.
    #[serde(default)]
    pub summary: Vec<SummaryColumn>,
    /// Readings that each change one choice of another: REPORT.md sets each
    /// of their rows beside the base reading's row of the same test.
    #[serde(default)]
    pub variants: Vec<Variant>,
    /// Fewest usable seeds a row is decided on (default 5): below it the
    /// row reads "too few seeds", whatever its interval says, because a
    /// percentile bootstrap over so few seeds covers far less than it
    /// claims (REPORT.md quotes the simulated coverage).
    #[serde(default = "default_min_seeds")]
    pub min_seeds: usize,
    /// What the remedy costs: each remedied group against the printed group
    /// it remedies, on the seeds of both that did not collapse (REPORT.md,
    /// "What the remedy costs").
    #[serde(default)]
    pub costs: Vec<Cost>,
    /// The rows of some claims decided again at the paper's scale, on the
    /// cells of a second study (REPORT.md, "At the paper's scale").
    #[serde(default)]
    pub paper_scale: Option<PaperScale>,
    pub claims: Vec<Claim>,
}

/// A second study that trains as long as the paper, for some claims.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperScale {
    /// The study file, relative to the claims file.
    pub study: String,
    /// The directory holding its compact cells (in `cells/`), relative to
    /// the claims file.
    pub cells: String,
    /// The ids of the claims whose rows it decides.
    pub claims: Vec<String>,
}

/// A remedied group (`group`) and the printed group it changes (`of`),
/// compared on their healthy seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cost {
    pub group: String,
    pub of: String,
}

fn default_min_seeds() -> usize {
    5
}

/// One column of `summary.md`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummaryColumn {
    pub heading: String,
    /// The readings whose rows the column shows.
    pub readings: Vec<ColumnReading>,
}

/// A reading of a summary column, and the label its verdicts carry there
/// (`label: verdict`; empty: the verdict alone).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnReading {
    pub reading: String,
    #[serde(default)]
    pub label: String,
}

/// A sensitivity reading (`reading`) and the reading it varies (`of`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    pub reading: String,
    pub of: String,
}

impl ClaimsFile {
    /// Every reading of a row shown in the verdict tables (not by design),
    /// in the order the rows first name them.
    pub fn verdict_readings(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for r in self.claims.iter().flat_map(|c| &c.tests).flat_map(|t| &t.rows).filter(|r| r.by_design.is_none()) {
            if !out.contains(&r.reading.as_str()) {
                out.push(&r.reading);
            }
        }
        out
    }

    /// The reading `reading` varies, if it is a sensitivity reading.
    pub fn base_of(&self, reading: &str) -> Option<&str> {
        self.variants.iter().find(|v| v.reading == reading).map(|v| v.of.as_str())
    }
}

fn default_title() -> String {
    "The paper's claims, decided over seeds".into()
}

/// The most resamples a bootstrap may ask for (8 MB of f64 per interval).
pub const MAX_RESAMPLES: usize = 1_000_000;

/// The bootstrap of every interval in the report.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BootstrapSpec {
    /// Seed of the report's own streams (`rng::Purpose::Bootstrap`, index =
    /// a key of what the interval is of: the row's test and reading, a
    /// design, a figure's group; see `report::streams`).
    pub seed: u64,
    pub resamples: usize,
    pub confidence_pct: f64,
}

/// One sentence of the paper, as tests.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    pub id: String,
    pub title: String,
    /// The paper's words.
    pub quote: String,
    pub tests: Vec<Test>,
}

/// One checkable statement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Test {
    pub id: String,
    pub statement: String,
    /// Why the measure and criterion are a fair reading of the sentence.
    pub why: String,
    pub measure: Measure,
    pub decide: Decide,
    /// A rule that finds, per row, whether the row's spec or reward fixes
    /// the outcome (see [`FixedIf`]); such a row moves to the by-design
    /// section with the reason the rule computes.
    #[serde(default)]
    pub fixed_if: Option<FixedIf>,
    pub rows: Vec<Row>,
}

/// When a row's outcome is fixed before any robot learns, computed from
/// the row's group (its spec, its training curves), never typed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FixedIf {
    /// The dynamics cannot reach the |e_omega| threshold: with omega* rho*
    /// above what a robot on the ring can fly (`encircle check`'s orbit
    /// speed and acceleration), the smallest |e_omega| is above it.
    OmegaOutOfReach,
    /// Eq. 19's gate keeps r_omega closed: most of the group's robots end
    /// the test's window with |e_phi| above the gate, so the priority
    /// reward pays nothing for |e_omega| there.
    OmegaGateClosed,
}

/// A reading: the group of cells (`<spec file stem>-<variant>`, all its
/// seeds) the test is decided on, and for comparisons what it is compared with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    pub reading: String,
    pub group: String,
    #[serde(default)]
    pub against: Option<Against>,
    /// Why this row holds or fails by construction (the reward's design, a
    /// target the baseline itself cannot reach, an effect robots that do
    /// nothing show as well): it is decided and shown, but in its own
    /// section, never in the verdict table or the README's.
    #[serde(default)]
    pub by_design: Option<String>,
}

impl Row {
    /// The groups the row reads, with the field naming each: its `group`,
    /// and the compared group of a group comparison.
    pub fn groups(&self) -> impl Iterator<Item = (&'static str, &String)> {
        std::iter::once(("group", &self.group)).chain(match &self.against {
            Some(Against::Group(g)) => Some(("against", g)),
            _ => None,
        })
    }
}

/// What a `Lower` / `Higher` test compares a group with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Against {
    /// The same measure on another group's seeds.
    Group(String),
    /// The same measure of another controller (`baseline`, `do_nothing`)
    /// on the same cells and episodes.
    Controller(String),
    /// The same training measure over another window `[from, to)` of
    /// training on the same cells (e.g. the reward late against early).
    Window { from: f64, to: f64 },
    /// The same training measure over `length` of training from the block
    /// in which the learners' first update falls (the first probe of
    /// `learner_diagnostics.csv` with updates > 0), on the same cells: a
    /// rise measured against the first trained policies, not against the
    /// untrained ones of the warm-up, at any scale.
    FromFirstUpdate { length: f64 },
}

impl Against {
    /// Whether both sides are measured on the same cells, seed by seed, so
    /// that the comparison is paired.
    pub fn is_paired(&self) -> bool {
        !matches!(self, Against::Group(_))
    }
}

/// A value per seed (cell), computed from the cell's compact outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Measure {
    /// The robots' mean of a training-log column over the episodes in the
    /// fraction `[from, to)` of training, divided by `per`.
    Training { column: String, from: f64, to: f64, per: Per },
    /// The first episode after which every later block mean of the column
    /// stays at or below `level` x `per` (the run's length if it never does).
    Settling { column: String, level: f64, per: Per },
    /// Over the blocks from the fraction `from` of training on: the
    /// episode-to-episode spread of the column (the within-block sd,
    /// `<column>_sd`) in the unit `relative_to`, divided by the same of
    /// `reference`.
    Oscillation { column: String, reference: String, from: f64, relative_to: Relative },
    /// An evaluation column of one controller over the episodes of each
    /// label (each label one stratum of the bootstrap), divided by `per`.
    Eval { labels: Vec<String>, controller: String, column: String, per: Per, reduce: Reduce },
    /// Mean over evaluation episodes of gap_ahead - gap_behind, rad.
    EvalGap { labels: Vec<String>, controller: String },
    /// The fraction of evaluation episodes that end with the target inside
    /// the robots' convex hull *and* every robot within `within` x `per` of
    /// the ring (its own final |e_rho|, from `eval_<label>_robots.csv`): a
    /// hull stretched by one robot far off the ring is no encirclement.
    EvalEnclosed { labels: Vec<String>, controller: String, within: f64, per: Per },
    /// How far the column still moves at the end of training: the change
    /// of its least-squares line over the blocks from the fraction `from`
    /// of training on, across that window, relative to the window's mean
    /// magnitude (absolute value; 0.1 = it moves by a tenth of its level).
    Drift { column: String, from: f64 },
    /// The final robots against the untrained and the trained target: the
    /// mean target-obstacle distance of the former minus the latter, m.
    TargetLearned,
}

/// The unit an oscillation is measured in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Relative {
    /// The column's own early-termination threshold (|e_rho|, |e_phi|,
    /// |e_omega| only): the spread in units of the error the paper accepts.
    Threshold,
    /// The block's own mean: the within-block coefficient of variation.
    Level,
}

/// How the per-episode values of an evaluation are reduced per seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Reduce {
    Mean,
    /// The fraction of episodes whose value is 0.
    ZeroRate,
}

/// The unit a value is expressed in, from the cell's spec.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Per {
    One,
    RhoStar,
    OmegaStar,
    TerminateRho,
    TerminatePhi,
    TerminateOmega,
}

impl Per {
    /// The divisor under `spec`.
    pub fn of(self, spec: &crate::spec::Spec) -> f64 {
        let t = &spec.episode.terminate;
        match self {
            Per::One => 1.0,
            Per::RhoStar => spec.formation.rho_star,
            Per::OmegaStar => spec.formation.omega_star,
            Per::TerminateRho => t.rho,
            Per::TerminatePhi => t.phi,
            Per::TerminateOmega => t.omega,
        }
    }

    /// How the unit reads in the report.
    pub fn unit(self) -> &'static str {
        match self {
            Per::One => "",
            Per::RhoStar => " x rho*",
            Per::OmegaStar => " x omega*",
            Per::TerminateRho | Per::TerminatePhi | Per::TerminateOmega => " x threshold",
        }
    }
}

/// The criterion a test's rows are decided by.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Decide {
    /// The IQM over seeds is at most this (its interval decides).
    AtMost(f64),
    AtLeast(f64),
    /// Lower than `against`, by the probability of improvement.
    Lower,
    Higher,
}

impl Decide {
    pub fn is_comparison(self) -> bool {
        matches!(self, Decide::Lower | Decide::Higher)
    }
}

/// The columns of `eval_<label>_episodes.csv` (see `experiment::eval`; a
/// test checks this list against a written file).
pub const EVAL_COLUMNS: [&str; 17] = [
    "steps",
    "terminated",
    "enclosed",
    "success",
    "final_abs_e_rho",
    "final_abs_e_phi",
    "final_abs_e_omega",
    "mean_abs_e_rho",
    "mean_abs_e_phi",
    "mean_abs_e_omega",
    "collisions",
    "min_separation",
    "contacts",
    "spawn_contacts",
    "gap_ahead",
    "gap_behind",
    "target_obstacle_distance",
];

/// The columns of `eval_<label>_contacts.csv` after controller and
/// episode (see `experiment::eval`; a test checks this list against a
/// written file): an `Eval` measure of one of them reads that file.
pub const CONTACT_COLUMNS: [&str; 5] = ["robot_robot", "robot_into_target", "robot_obstacle", "by_robots", "target_into_robot"];

/// The evaluation's controllers (`experiment::eval::Driver::name`).
pub const CONTROLLERS: [&str; 3] = ["learned", "baseline", "do_nothing"];

/// The 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> Option<usize> {
    text.find(needle).map(|at| text[..at].matches('\n').count() + 1)
}

/// A measure that names only columns and controllers the cells hold, and a
/// finite threshold: such mistakes would otherwise only show up as
/// undecided rows. Err: (field below the test, message).
pub(crate) fn check_measure(m: &Measure, decide: &Decide) -> Result<(), (String, String)> {
    let curve = |c: &str, field: &str| {
        if super::compact::CURVE_COLUMNS.contains(&c) {
            Ok(())
        } else {
            Err((field.to_string(), format!("{c:?} is not a training-curve column (one of {:?})", super::compact::CURVE_COLUMNS)))
        }
    };
    let controller = |c: &str| {
        if CONTROLLERS.contains(&c) {
            Ok(())
        } else {
            Err(("measure.controller".to_string(), format!("{c:?} is not a controller of the evaluation (one of {CONTROLLERS:?})")))
        }
    };
    if let Decide::AtMost(x) | Decide::AtLeast(x) = decide {
        if !x.is_finite() {
            return Err(("decide".into(), format!("the threshold must be a finite number (got {x})")));
        }
    }
    match m {
        Measure::Training { column, .. } | Measure::Drift { column, .. } => curve(column, "measure.column"),
        Measure::Settling { column, level, .. } => {
            curve(column, "measure.column")?;
            if level.is_finite() && *level > 0.0 {
                Ok(())
            } else {
                Err(("measure.level".into(), format!("must be a positive number (got {level})")))
            }
        }
        Measure::Oscillation { column, reference, .. } => curve(column, "measure.column").and(curve(reference, "measure.reference")),
        Measure::Eval { labels, controller: ctl, column, .. } => {
            if !EVAL_COLUMNS.contains(&column.as_str()) && !CONTACT_COLUMNS.contains(&column.as_str()) {
                return Err((
                    "measure.column".into(),
                    format!("{column:?} is not a column of eval_<label>_episodes.csv (one of {EVAL_COLUMNS:?}) or eval_<label>_contacts.csv (one of {CONTACT_COLUMNS:?})"),
                ));
            }
            no_labels(labels).and(controller(ctl))
        }
        Measure::EvalGap { labels, controller: ctl } | Measure::EvalEnclosed { labels, controller: ctl, .. } => no_labels(labels).and(controller(ctl)),
        Measure::TargetLearned => Ok(()),
    }
}

fn no_labels(labels: &[String]) -> Result<(), (String, String)> {
    if labels.is_empty() {
        Err(("measure.labels".into(), "names no evaluation label".into()))
    } else {
        Ok(())
    }
}

/// Every group a claims file names (a row's group or the group it is
/// compared with) must be one of the study's: a misspelt group would only
/// show up as a row noted "the study has no group".
pub fn check_groups(claims: &ClaimsFile, claims_path: &Path, groups: &[String]) -> Result<(), ClaimsError> {
    if let Some(n) = named_groups(claims).find(|n| !groups.contains(n.group)) {
        return Err(n.refuse(claims_path, &format!("the study has no group {:?} (its groups: {})", n.group, groups.join(", "))));
    }
    for (i, c) in claims.costs.iter().enumerate() {
        if let Some((field, g)) = [("group", &c.group), ("of", &c.of)].into_iter().find(|(_, g)| !groups.contains(g)) {
            let text = std::fs::read_to_string(claims_path).unwrap_or_default();
            return Err(ClaimsError::invalid(&format!("costs[{i}].{field}"), format!("the study has no group {g:?} (its groups: {})", groups.join(", ")))
                .in_file(&claims_path.display().to_string())
                .at(line_of(&text, &format!("{g:?}")).map(|l| (l, 1))));
        }
    }
    Ok(())
}

/// A group named by a row of a test: its `group`, or the group it is
/// compared with (`field`), at `claims[claim].tests[test].rows[row]`.
struct NamedGroup<'a> {
    at: (usize, usize, usize),
    test: &'a Test,
    field: &'static str,
    group: &'a String,
}

impl NamedGroup<'_> {
    /// The claims-file error at this row's field, on the line naming the group.
    fn refuse(&self, claims_path: &Path, message: &str) -> ClaimsError {
        let (i, j, k) = self.at;
        let text = std::fs::read_to_string(claims_path).unwrap_or_default();
        ClaimsError::invalid(&format!("claims[{i}].tests[{j}].rows[{k}].{}", self.field), format!("test {}: {message}", self.test.id))
            .in_file(&claims_path.display().to_string())
            .at(line_of(&text, &format!("{:?}", self.group)).map(|l| (l, 1)))
    }
}

/// Every group every row of the claims file names, in file order.
fn named_groups(claims: &ClaimsFile) -> impl Iterator<Item = NamedGroup<'_>> {
    claims.claims.iter().enumerate().flat_map(|(i, c)| {
        c.tests.iter().enumerate().flat_map(move |(j, t)| {
            t.rows.iter().enumerate().flat_map(move |(k, r)| r.groups().map(move |(field, group)| NamedGroup { at: (i, j, k), test: t, field, group }))
        })
    })
}

impl Measure {
    /// The evaluation labels of a measure that reads evaluations only (no
    /// training log, no policy snapshots: the only kind a cell trained
    /// outside encircle has); `None` for any other.
    pub fn eval_labels(&self) -> Option<&[String]> {
        match self {
            Measure::Eval { labels, .. } | Measure::EvalGap { labels, .. } | Measure::EvalEnclosed { labels, .. } => Some(labels),
            _ => None,
        }
    }
}

/// Refuses a test that needs training data on a group trained outside
/// encircle (`elsewhere`, whose cells hold evaluations only), as its row's
/// `group` or as the group it is compared with.
pub fn check_evaluation_only(claims: &ClaimsFile, claims_path: &Path, elsewhere: &[String]) -> Result<(), ClaimsError> {
    match named_groups(claims).find(|n| n.test.measure.eval_labels().is_none() && elsewhere.contains(n.group)) {
        Some(n) => Err(n.refuse(
            claims_path,
            &format!("group {:?} is trained outside encircle (its cells hold evaluations only), and this test's measure reads training data: use an Eval, EvalGap or EvalEnclosed measure", n.group),
        )),
        None => Ok(()),
    }
}

/// Refuses an evaluation measure naming a label (an evaluation path) that
/// some row's group does not carry (`labels`: by group, the evaluations
/// every cell of it writes): a misspelled path would otherwise leave the
/// row undecided.
pub fn check_labels(claims: &ClaimsFile, claims_path: &Path, labels: &BTreeMap<String, Vec<String>>) -> Result<(), ClaimsError> {
    for n in named_groups(claims) {
        let Some(named) = n.test.measure.eval_labels() else { continue };
        let carried = labels.get(n.group).map(Vec::as_slice).unwrap_or(&[]);
        if let Some((k, l)) = named.iter().enumerate().find(|(_, l)| !carried.contains(l)) {
            let text = std::fs::read_to_string(claims_path).unwrap_or_default();
            let (i, j, _) = n.at;
            let message = format!("test {}: group {:?} has no evaluation {l:?} (its cells evaluate: {})", n.test.id, n.group, carried.join(", "));
            return Err(ClaimsError::invalid(&format!("claims[{i}].tests[{j}].measure.labels[{k}]"), message)
                .in_file(&claims_path.display().to_string())
                .at(line_of(&text, &format!("{l:?}")).map(|l| (l, 1))));
        }
    }
    Ok(())
}

/// A window `[from, to)` of training: `0 <= from < to <= 1`.
fn check_window(from: f64, to: f64) -> Result<(), String> {
    if (0.0..1.0).contains(&from) && to > from && to <= 1.0 {
        Ok(())
    } else {
        Err(format!("needs 0 <= from < to <= 1 (got {from}, {to})"))
    }
}

/// Reads a claims file; the study path it names comes back resolved.
pub fn load_claims(path: &Path) -> Result<(ClaimsFile, PathBuf), ClaimsError> {
    let file = path.display().to_string();
    let fail = |field: &str, message: String| ClaimsError::invalid(field, message).in_file(&file);
    let text = std::fs::read_to_string(path).map_err(|e| fail("", format!("cannot read the claims file: {e}")))?;
    let claims: ClaimsFile = ron::from_str(&text).map_err(|e| ClaimsError::unparsed(&file, &e))?;
    if claims.block == 0 {
        return Err(fail("block", "must be at least 1 episode".into()));
    }
    let b = &claims.bootstrap;
    if b.resamples == 0 || !(b.confidence_pct > 0.0 && b.confidence_pct < 100.0) {
        return Err(fail("bootstrap", "needs resamples >= 1 and 0 < confidence_pct < 100".into()));
    }
    if b.resamples > MAX_RESAMPLES {
        return Err(fail("bootstrap.resamples", format!("{} is more than {MAX_RESAMPLES}: each interval keeps every resample in memory, and its 95 % bounds settle long before (the committed reports use 10000)", b.resamples)));
    }
    if claims.min_seeds == 0 {
        return Err(fail("min_seeds", "must be at least 1 seed".into()));
    }
    let mut ids: Vec<&str> = Vec::new();
    for (i, c) in claims.claims.iter().enumerate() {
        for (j, t) in c.tests.iter().enumerate() {
            let field = format!("claims[{i}].tests[{j}]");
            let at = |e: ClaimsError| e.at(line_of(&text, &format!("id: {:?}", t.id)).map(|l| (l, 1)));
            check_measure(&t.measure, &t.decide).map_err(|(f, m)| at(fail(&format!("{field}.{f}"), format!("test {}: {m}", t.id))))?;
            if ids.contains(&t.id.as_str()) {
                return Err(fail(&field, format!("test id {:?} is used twice", t.id)));
            }
            ids.push(&t.id);
            if t.rows.is_empty() {
                return Err(fail(&field, "has no rows (readings)".into()));
            }
            for (k, r) in t.rows.iter().enumerate() {
                if t.decide.is_comparison() != r.against.is_some() {
                    return Err(fail(&format!("{field}.rows[{k}]"), "Lower / Higher need `against`, and only they take it".into()));
                }
                // A row's bootstrap stream is named by its test and reading.
                if t.rows[..k].iter().any(|q| q.reading == r.reading) {
                    return Err(fail(&format!("{field}.rows[{k}].reading"), format!("test {}: reading {:?} is used twice", t.id, r.reading)));
                }
            }
            if let Measure::Training { from, to, .. } = t.measure {
                check_window(from, to).map_err(|m| fail(&format!("{field}.measure"), m))?;
            }
            if let Measure::Drift { from, .. } = t.measure {
                check_window(from, 1.0).map_err(|m| fail(&format!("{field}.measure"), m))?;
            }
            if let Measure::EvalEnclosed { within, .. } = t.measure {
                if !(within.is_finite() && within > 0.0) {
                    return Err(fail(&format!("{field}.measure.within"), format!("must be a positive number (got {within})")));
                }
            }
            for (k, r) in t.rows.iter().enumerate() {
                if let Some(Against::FromFirstUpdate { length }) = r.against {
                    if !matches!(t.measure, Measure::Training { .. }) {
                        return Err(fail(&format!("{field}.rows[{k}].against"), "FromFirstUpdate compares two windows of a Training measure only".into()));
                    }
                    check_window(0.0, length).map_err(|m| fail(&format!("{field}.rows[{k}].against.length"), m))?;
                }
                if let Some(Against::Window { from, to }) = r.against {
                    if !matches!(t.measure, Measure::Training { .. }) {
                        return Err(fail(&format!("{field}.rows[{k}].against"), "Window compares two windows of a Training measure only".into()));
                    }
                    check_window(from, to).map_err(|m| fail(&format!("{field}.rows[{k}].against"), m))?;
                }
            }
        }
    }
    check_layout(&claims).map_err(|(field, message, section, string)| fail(&field, message).at(layout_line(&text, section, &string).map(|l| (l, 1))))?;
    let study = path.parent().unwrap_or(Path::new(".")).join(&claims.study);
    Ok((claims, study))
}

/// A layout error: the field, the message, and where its text is (the
/// section, `summary` or `variants`, and which occurrence of which string
/// in it; no string: the section's own line).
type LayoutError = (String, String, &'static str, Option<(String, usize)>);

/// The summary's columns and the variants name readings the rows use:
/// a misspelled one would drop a verdict from the README's table, or a
/// sensitivity row from REPORT.md's.
fn check_layout(claims: &ClaimsFile) -> Result<(), LayoutError> {
    let readings = claims.verdict_readings();
    let listed = readings.iter().map(|r| format!("{r:?}")).collect::<Vec<_>>().join(", ");
    // `nth`: how many times the same string came earlier in the section.
    let unknown = |r: &str, field: String, section, nth| -> LayoutError {
        (field, format!("no verdict row has the reading {r:?} (by-design rows are not shown; the readings: {listed})"), section, Some((r.to_string(), nth)))
    };
    let mut placed: Vec<(&str, &str)> = Vec::new();
    let mut headings: Vec<&str> = Vec::new();
    for (i, c) in claims.summary.iter().enumerate() {
        if headings.contains(&c.heading.as_str()) {
            return Err((format!("summary[{i}].heading"), format!("the heading {:?} is used twice", c.heading), "summary", Some((c.heading.clone(), 1))));
        }
        headings.push(&c.heading);
        if c.readings.is_empty() {
            return Err((format!("summary[{i}].readings"), format!("the column {:?} shows no reading", c.heading), "summary", Some((c.heading.clone(), 0))));
        }
        for (j, r) in c.readings.iter().enumerate() {
            let field = format!("summary[{i}].readings[{j}].reading");
            let earlier = placed.iter().filter(|(p, _)| *p == r.reading).count();
            if !readings.contains(&r.reading.as_str()) {
                return Err(unknown(&r.reading, field, "summary", earlier));
            }
            if let Some((_, other)) = placed.iter().find(|(p, _)| *p == r.reading) {
                return Err((field, format!("reading {:?} is already in the column {other:?}", r.reading), "summary", Some((r.reading.clone(), earlier))));
            }
            placed.push((&r.reading, &c.heading));
        }
    }
    if !claims.summary.is_empty() {
        if let Some(r) = readings.iter().find(|r| !placed.iter().any(|(p, _)| p == *r)) {
            return Err(("summary".into(), format!("reading {r:?} is in no column, so its verdicts would be missing from summary.md"), "summary", None));
        }
    }
    let mut named: Vec<&str> = Vec::new();
    for (i, v) in claims.variants.iter().enumerate() {
        let earlier = |s: &str, named: &[&str]| named.iter().filter(|n| **n == s).count();
        for (field, r) in [("reading", &v.reading), ("of", &v.of)] {
            if !readings.contains(&r.as_str()) {
                return Err(unknown(r, format!("variants[{i}].{field}"), "variants", earlier(r, &named)));
            }
        }
        let at = Some((v.reading.clone(), earlier(&v.reading, &named)));
        if v.of == v.reading {
            return Err((format!("variants[{i}].of"), format!("reading {:?} cannot vary itself", v.reading), "variants", at));
        }
        if claims.variants[..i].iter().any(|w| w.reading == v.reading) {
            return Err((format!("variants[{i}].reading"), format!("reading {:?} is a variant twice", v.reading), "variants", at));
        }
        let together = claims.claims.iter().flat_map(|c| &c.tests).any(|t| t.rows.iter().any(|r| r.reading == v.reading) && t.rows.iter().any(|r| r.reading == v.of));
        if !together {
            return Err((format!("variants[{i}]"), format!("no test has rows of both {:?} and {:?}, so REPORT.md could set none side by side", v.reading, v.of), "variants", at));
        }
        named.push(&v.reading);
        named.push(&v.of);
    }
    Ok(())
}

/// The line of a layout error's text: the `nth` (from 0) quoted `string`
/// after the line that opens `section` (`section: [`), or that line itself.
fn layout_line(text: &str, section: &str, string: &Option<(String, usize)>) -> Option<usize> {
    let opens = format!("{section}:");
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        if line.trim_start().starts_with(&opens) {
            break;
        }
        at += line.len();
    }
    if at >= text.len() {
        return None;
    }
    if let Some((s, nth)) = string {
        let quoted = format!("{s:?}");
        for _ in 0..=*nth {
            at += text[at..].find(&quoted)? + quoted.len();
        }
    }
    Some(text[..at].matches('\n').count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header of a committed smoke cell's evaluation file, after
    /// controller and episode.
    fn written_columns(file: &str) -> Vec<String> {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/quick/claims/cells/sim1_no_priority-base-s1").join(file);
        let header = std::fs::read_to_string(path).unwrap();
        header.lines().next().unwrap().split(',').filter(|c| !["controller", "episode"].contains(c)).map(String::from).collect()
    }

    #[test]
    fn the_eval_columns_are_those_an_evaluation_writes() {
        assert_eq!(written_columns("eval_train_episodes.csv"), EVAL_COLUMNS);
        assert_eq!(written_columns("eval_train_contacts.csv"), CONTACT_COLUMNS);
    }

    /// The committed claims file lays every verdict reading out once, and
    /// a file without a layout gets one column per reading, by-design rows
    /// left out (they have their own section).
    #[test]
    fn every_verdict_reading_has_one_summary_column() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/claims.ron");
        let (claims, _) = load_claims(&path).unwrap();
        let readings = claims.verdict_readings();
        assert_eq!(&readings[..4], ["printed", "remedied", "remedied, screening seeds", "feasible"], "in the order the rows first name them");
        for r in &readings {
            let columns = claims.summary.iter().filter(|c| c.readings.iter().any(|cr| cr.reading == *r)).count();
            assert_eq!(columns, 1, "{r}");
        }
        assert_eq!(claims.base_of("printed, steep slopes"), Some("printed"));
        assert_eq!(claims.base_of("printed"), None);
        let mut bare = claims.clone();
        bare.summary.clear();
        bare.claims[0].tests[0].rows[0].by_design = Some("why".into());
        bare.claims.truncate(1);
        bare.claims[0].tests.truncate(1);
        assert_eq!(bare.verdict_readings(), ["remedied", "remedied, screening seeds", "feasible", "printed, steep slopes"], "the by-design row's reading is not a verdict reading");
        let (field, message, ..) = check_layout(&bare).unwrap_err();
        assert_eq!(field, "variants[0].of", "{message}: \"printed\" now reads by design only");
        bare.variants.clear();
        assert!(check_layout(&bare).is_ok(), "no layout and no variants: nothing to check");
    }

    #[test]
    fn a_line_is_counted_from_one() {
        assert_eq!(line_of("a\nb\nid: \"x\"\n", "id: \"x\""), Some(3));
        assert_eq!(line_of("a", "b"), None);
    }
}
