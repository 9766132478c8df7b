//! The claims file (`reproductions/claims.ron`), one to one: each claim of
//! the paper as tests, each test a measure, a criterion and the groups of
//! cells (readings) it is decided on.

use crate::spec::SpecError;
use serde::{Deserialize, Serialize};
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
    pub claims: Vec<Claim>,
}

/// The bootstrap of every interval in the report.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BootstrapSpec {
    /// Seed of the report's own streams (`rng::Purpose::Bootstrap`, index =
    /// the row's position in the report).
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
    pub rows: Vec<Row>,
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

/// What a `Lower` / `Higher` test compares a group with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Against {
    /// The same measure on another group's seeds.
    Group(String),
    /// The same measure of another controller (`baseline`, `do_nothing`)
    /// on the same cells and episodes.
    Controller(String),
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

/// Reads a claims file; the study path it names comes back resolved.
pub fn load_claims(path: &Path) -> Result<(ClaimsFile, PathBuf), SpecError> {
    let file = path.display().to_string();
    let fail = |field: &str, message: String| SpecError { file: file.clone(), position: None, field: field.to_string(), message };
    let text = std::fs::read_to_string(path).map_err(|e| fail("", format!("cannot read the claims file: {e}")))?;
    let claims: ClaimsFile = ron::from_str(&text).map_err(|e| SpecError {
        file: file.clone(),
        position: Some((e.span.start.line, e.span.start.col)),
        field: String::new(),
        message: e.code.to_string(),
    })?;
    if claims.block == 0 {
        return Err(fail("block", "must be at least 1 episode".into()));
    }
    let b = &claims.bootstrap;
    if b.resamples == 0 || !(b.confidence_pct > 0.0 && b.confidence_pct < 100.0) {
        return Err(fail("bootstrap", "needs resamples >= 1 and 0 < confidence_pct < 100".into()));
    }
    let mut ids: Vec<&str> = Vec::new();
    for (i, c) in claims.claims.iter().enumerate() {
        for (j, t) in c.tests.iter().enumerate() {
            let field = format!("claims[{i}].tests[{j}]");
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
            }
            if let Measure::Training { from, to, .. } = t.measure {
                if !(0.0..1.0).contains(&from) || !(to > from && to <= 1.0) {
                    return Err(fail(&format!("{field}.measure"), format!("needs 0 <= from < to <= 1 (got {from}, {to})")));
                }
            }
        }
    }
    let study = path.parent().unwrap_or(Path::new(".")).join(&claims.study);
    Ok((claims, study))
}
