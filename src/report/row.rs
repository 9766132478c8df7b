//! The outcome of one test on one reading: what [`super::decide`] fills in
//! and every writer of the report reads.

use super::claims::{Against, Decide};
use crate::stats::power::Design;
use crate::stats::{Estimate, Verdict};

/// The note of a row with fewer usable seeds than the claims file's
/// `min_seeds`: it gets no verdict.
pub const TOO_FEW: &str = "too few seeds";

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
    /// (see [`super::claims::Row`]) or the reason its test's rule computed
    /// ([`super::claims::FixedIf`]).
    pub by_design: Option<String>,
    /// Per seed, the episodes `[first, end)` the compared window averages
    /// ([`Against::FromFirstUpdate`] rows).
    pub windows: Vec<(usize, usize)>,
    /// The exact test's one-sided p of the claim (small: evidence that it
    /// holds) and of its opposite (small: evidence that it fails); see
    /// [`super::exact`].
    pub p_exact: Option<f64>,
    pub p_exact_against: Option<f64>,
}

impl RowResult {
    /// How the row decides, for [`crate::stats::power`]; `None` before it has data.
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
        self.note.as_deref().is_some_and(|n| n.starts_with(TOO_FEW))
    }
}
