//! Why a figure or replay could not be made: a CSV that does not hold what
//! the figure reads, a drawing or encoding failure, a file that cannot be
//! written, or (for `replay`) an argument the run cannot honour.

use crate::error::{ExitCode, BAD_INPUT, FAILED};
use crate::experiment::ExperimentError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// An argument the run cannot honour (exit status 2).
    #[error(transparent)]
    BadArgument(#[from] super::BadArgument),
    #[error("cannot read {}", path.display())]
    Csv { path: PathBuf, source: csv::Error },
    /// A CSV file without the column, row or value a figure needs.
    #[error("{}: {reason}", path.display())]
    Malformed { path: PathBuf, reason: String },
    /// plotters failed to draw (its errors carry no file).
    #[error("plotting failed: {0}")]
    Draw(String),
    /// plotters failed to draw or write the figure `path` (a full disk, a
    /// missing directory): a [`PlotError::Draw`] with the file it was for.
    #[error("cannot draw {}: {reason}", path.display())]
    Render { path: PathBuf, reason: String },
    #[error("cannot {action} {}", path.display())]
    Io { action: &'static str, path: PathBuf, source: std::io::Error },
    #[error("cannot move {} to {}", from.display(), to.display())]
    Move { from: PathBuf, to: PathBuf, source: std::io::Error },
    #[error("cannot write {}", path.display())]
    Gif { path: PathBuf, source: gif::EncodingError },
    #[error("GIF {0} above 65535")]
    GifSize(&'static str),
    /// The replay's episodes, lock or manifest.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
}

impl PlotError {
    /// A malformed CSV file `path`.
    pub fn malformed(path: &std::path::Path, reason: impl Into<String>) -> Self {
        PlotError::Malformed { path: path.to_path_buf(), reason: reason.into() }
    }

    /// An io error on `path` while doing `action`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| PlotError::Io { action, path, source }
    }
}

impl ExitCode for PlotError {
    fn exit_code(&self) -> i32 {
        match self {
            PlotError::BadArgument(_) => BAD_INPUT,
            PlotError::Experiment(e) => e.exit_code(),
            _ => FAILED,
        }
    }
}

/// The plot module's results.
pub type Result<T, E = PlotError> = std::result::Result<T, E>;
