//! Why a report or a collapse count could not be made. A claims file that
//! is wrong is a [`ClaimsError`] (file, line:column, field) and a bad study
//! file a [`crate::study::StudyError`]: bad input, exit status 2. A cell
//! whose data cannot be read or measured names the file and line, and
//! the cell and test it was read for (a measure's failure lands, as its
//! chain, in the report's note for that row).

use crate::error::{ExitCode, FileError, FileKind, BAD_INPUT, FAILED};
use crate::experiment::ExperimentError;
use crate::plot::PlotError;
use crate::stats::StatsError;
use crate::study::StudyError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Claims(#[from] ClaimsError),
    #[error(transparent)]
    Study(#[from] StudyError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    Stats(#[from] StatsError),
    #[error("cannot {action} {}", path.display())]
    Io { action: &'static str, path: PathBuf, source: std::io::Error },
    #[error("cannot move {} to {}", from.display(), to.display())]
    Move { from: PathBuf, to: PathBuf, source: std::io::Error },
    #[error("cannot read {}", path.display())]
    Csv { path: PathBuf, source: csv::Error },
    /// A CSV file (a training log, a compact cell's curves, an eval table)
    /// that does not hold what the report reads; `reason` says where.
    #[error("{file}: {reason}")]
    Malformed { file: String, reason: String },
    /// Data the report cannot use as it is (a file missing or changed, a
    /// measure undefined on these values); the message names it.
    #[error("{0}")]
    Data(String),
    /// What the report was doing (a cell, a test on a cell) when `source` failed.
    #[error("{context}")]
    In { context: String, source: Box<ReportError> },
}

impl ReportError {
    /// An io error on `path` while doing `action`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| ReportError::Io { action, path, source }
    }

    /// A malformed CSV file `file`.
    pub fn malformed(file: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        ReportError::Malformed { file: file.to_string(), reason: reason.into() }
    }

    /// `context` around a failure (of any of the report's error types).
    pub fn within<E: Into<ReportError>>(context: String) -> impl FnOnce(E) -> Self {
        move |e| ReportError::In { context, source: Box::new(e.into()) }
    }
}

impl ExitCode for ReportError {
    fn exit_code(&self) -> i32 {
        match self {
            ReportError::Claims(_) => BAD_INPUT,
            ReportError::Study(e) => e.exit_code(),
            ReportError::Experiment(e) => e.exit_code(),
            ReportError::Plot(e) => e.exit_code(),
            ReportError::In { source, .. } => source.exit_code(),
            _ => FAILED,
        }
    }
}

/// The report module's results.
pub type Result<T, E = ReportError> = std::result::Result<T, E>;

/// A claims file that could not be read, parsed or checked (against its
/// study's groups too): bad input, exit status 2. Every message names the
/// file, the field (e.g. `claims[0].tests[1].rows[2].group`) and, where
/// the parser or a search found it, the line.
pub type ClaimsError = FileError<OfClaims>;

/// The kind of a [`ClaimsError`]'s file: a claims file.
pub enum OfClaims {}

impl FileKind for OfClaims {
    const ERROR: &'static str = "ClaimsError";
}
