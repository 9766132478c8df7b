//! `encircle report`: the claims of `reproductions/claims.ron` decided over
//! the seeds of a study, with bootstrap intervals, into `REPORT.md`.
//!
//! 1. Every finished cell of the study directory is compacted into
//!    `OUT/cells/<cell>/` ([`compact`]); cells already compacted there (the
//!    committed ones) are used as they are, so a study can be run and
//!    committed in several sittings, and `encircle report OUT` regenerates
//!    the report from the committed cells alone.
//! 2. Each test row gets one value per seed ([`measure`]), then the mean
//!    and IQM over seeds with stratified-bootstrap intervals and, for
//!    comparisons, the probability of improvement ([`crate::stats`]); the
//!    bootstrap of a row draws from `rng::bootstrap_stream(seed, id)`, its
//!    id keyed by the test and the reading ([`streams`]).
//! 3. `OUT/REPORT.md`, `verdicts.csv`, `summary.md` (the README's table) and
//!    the figures are written from those numbers alone: their bytes depend on
//!    the compact cells and the claims file, not on when or where cells ran.
//!    Wall times go to `compute.md`, which a re-run changes.

pub mod aggregate;
mod by_design;
mod cells;
pub mod claims;
pub mod collapse;
pub mod compact;
mod costs;
mod decide;
mod error;
mod exact;
mod figure_data;
mod figures;
mod format;
pub mod measure;
mod paper_scale;
mod places;
mod render;
mod row;
mod run;
mod streams;

pub use aggregate::{aggregate, AggregateReport};
pub use cells::{block_for, CollapseByCell, DEFAULT_BLOCK};
pub use decide::{Decidable, POWER};
pub use error::ReportError;
pub use places::Places;
pub use format::verdict_word;
pub use row::RowResult;
pub use run::{report, ReportOptions, ReportSummary};

pub(crate) use cells::{compact_finished, groups, has_data, refuse_another_plan};
pub(crate) use decide::seed_means;
