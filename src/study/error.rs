//! Why a study could not be loaded, run, aggregated or scripted. A study
//! file that is wrong is a [`StudyFileError`] (file, line:column, field),
//! as a spec's is a [`SpecError`]; both are bad input (exit status 2).

use super::StudyInterrupted;
use crate::error::{ExitCode, FileError, FileKind, BAD_INPUT, FAILED, INTERRUPTED};
use crate::experiment::ExperimentError;
use crate::spec::SpecError;
use std::path::PathBuf;

/// A study file that could not be read, parsed or expanded into cells.
/// Every message names the file, the field (or cell) and what is wrong.
pub type StudyFileError = FileError<OfStudy>;

/// The kind of a [`StudyFileError`]'s file: a study.
pub enum OfStudy {}

impl FileKind for OfStudy {
    const ERROR: &'static str = "StudyFileError";
}

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    File(#[from] StudyFileError),
    /// A spec the study names, resolved for one of its cells.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A signal stopped the study's cells after their checkpoints.
    #[error(transparent)]
    Interrupted(#[from] StudyInterrupted),
    /// A cell's run failed; `stage` is empty or says which evaluation.
    #[error("cell {index} ({name}){stage}")]
    Cell { index: usize, name: String, stage: String, source: ExperimentError },
    /// Another spec than the cell's own in its directory's spec.ron.
    #[error(transparent)]
    CellSpec(SpecError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error("cannot {action} {}", path.display())]
    Io { action: &'static str, path: PathBuf, source: std::io::Error },
    /// `what` says for what the executable was looked for (may be empty).
    #[error("cannot find the encircle executable{what}")]
    NoExecutable { what: &'static str, source: std::io::Error },
    /// A child process of `--jobs` could not be started or watched.
    #[error("cannot {action} cell {cell}")]
    Child { action: &'static str, cell: usize, source: std::io::Error },
    #[error("{} of {cells} cells failed:\n  {}", failed.len(), failed.join("\n  "))]
    CellsFailed { failed: Vec<String>, cells: usize },
    #[error("{} was run under another spec than cell {index} of this study now resolves to (was the study file edited?); delete the directory to run the cell again", dir.display())]
    OtherSpec { dir: PathBuf, index: usize },
    /// The aggregate needs every cell finished.
    #[error("{} of {cells} cells are not finished or not this study's, so there is nothing honest to aggregate yet:\n  {}\nrun them with `encircle study STUDY --out {} --jobs J` (or --cell K)", unfinished.len(), unfinished.join("\n  "), out.display())]
    Unfinished { unfinished: Vec<String>, cells: usize, out: PathBuf },
    /// `--cell K` on an unfinished cell that a learner outside encircle trains.
    #[error("cell {index} ({name}) is trained outside encircle (trained_by: {by:?}) and has not been evaluated yet: train it there and write its evaluations with `encircle.evaluate_cell` (README, \"From Python\"); `encircle study` never trains it")]
    TrainedElsewhere { index: usize, name: String, by: String },
    #[error("cell {index} ({name}): no manifest")]
    NoManifest { index: usize, name: String },
    #[error("cannot read {}", path.display())]
    Csv { path: PathBuf, source: csv::Error },
    /// A cell's CSV output that does not hold what the aggregate reads.
    #[error("{}: {reason}", path.display())]
    Malformed { path: PathBuf, reason: String },
    /// A Slurm script that could not be written safely or honestly.
    #[error("{0}")]
    Script(String),
    /// `--exe` names no executable file, or one that is not encircle
    /// (`source`: why, if the system said).
    #[error("--exe {}: {reason}", exe.display())]
    Exe { exe: PathBuf, reason: String, source: Option<std::io::Error> },
    /// An option or path given to `--emit-slurm` that the scripts cannot
    /// honour (bad input: exit status 2); the message names the flag.
    #[error("{0}")]
    Option(String),
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}

impl StudyError {
    /// An io error on `path` while doing `action` ("create", ...).
    pub fn io(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| StudyError::Io { action, path, source }
    }

    /// The context of cell `index` (`name`) around a failure of its run.
    pub fn cell(index: usize, name: &str, stage: String) -> impl FnOnce(ExperimentError) -> Self {
        let name = name.to_string();
        move |source| StudyError::Cell { index, name, stage, source }
    }
}

impl ExitCode for StudyError {
    /// A bad study, spec or claims file is 2, a stopped study or cell 3.
    fn exit_code(&self) -> i32 {
        match self {
            StudyError::File(_) | StudyError::Spec(_) | StudyError::TrainedElsewhere { .. } | StudyError::Option(_) | StudyError::Exe { .. } => BAD_INPUT,
            StudyError::Interrupted(_) => INTERRUPTED,
            StudyError::Cell { source, .. } | StudyError::Experiment(source) => source.exit_code(),
            _ => FAILED,
        }
    }
}

/// The study module's results.
pub type Result<T, E = StudyError> = std::result::Result<T, E>;
