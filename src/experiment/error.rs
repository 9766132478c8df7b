//! Why a training, evaluation or baseline run, or the bookkeeping of its
//! directory (lock, checkpoint, manifest, staged outputs, verify), failed.
//! Every variant names the file or run it is about; an underlying error is
//! the `source`, so a chain (`{:#}`, [`crate::error::Chain`]) names it once.

use super::Interrupted;
use crate::env::EnvError;
use crate::error::{ExitCode, FAILED, INTERRUPTED};
use crate::rl::LearnerError;
use crate::spec::SpecError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A signal stopped training after a checkpoint (exit status 3).
    #[error(transparent)]
    Interrupted(#[from] Interrupted),
    #[error("cannot {action} {path}")]
    Io { action: &'static str, path: PathBuf, source: std::io::Error },
    /// A rename; `hint` says what to do about it (may be empty).
    #[error("cannot move {from} to {to}{hint}")]
    Move { from: PathBuf, to: PathBuf, hint: &'static str, source: std::io::Error },
    /// A committed output moved back to its `.partial` name to resume.
    #[error("cannot move {from} back to {to} to resume")]
    MoveBack { from: PathBuf, to: PathBuf, source: std::io::Error },
    #[error("cannot reopen {} to resume", path.display())]
    Reopen { path: PathBuf, source: std::io::Error },
    #[error("cannot {action} {path}")]
    Csv { action: &'static str, path: PathBuf, source: csv::Error },
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Learner(#[from] LearnerError),
    /// The controller failed in this step of an episode.
    #[error("step {step}")]
    Step { step: usize, source: Box<ExperimentError> },
    /// The parameters went non-finite in the last update of an episode.
    #[error("after the last step")]
    AfterLastStep { source: LearnerError },
    /// A training episode failed; `kept` says what of the run is left.
    #[error("training {name} stopped in episode {episode}{kept}")]
    TrainingStopped { name: String, episode: usize, kept: String, source: Box<ExperimentError> },
    /// A checkpoint could not be written (a full disk); `kept` says what
    /// the run can resume from.
    #[error("training {name} stopped after episode {episode}: its checkpoint could not be written{kept}")]
    CheckpointFailed { name: String, episode: usize, kept: String, source: Box<ExperimentError> },
    #[error("training {name} ran every episode, but its final outputs could not be written; its log and checkpoint are kept: continue with `{resume}`")]
    FinalOutputs { name: String, resume: String, source: Box<ExperimentError> },
    /// Every episode ran, but neither the final checkpoint (`checkpoint`)
    /// nor the outputs (`source`) could be written; `kept` says what the run
    /// can resume from.
    #[error("training {name} ran every episode ({episode}), but neither its final checkpoint ({}) nor its outputs could be written{kept}", crate::error::Chain(checkpoint.as_ref()))]
    FinalOutputsLost { name: String, episode: usize, kept: String, checkpoint: Box<ExperimentError>, source: Box<ExperimentError> },
    /// A fresh run would land on an existing one.
    #[error("{} already has {existing} — {hint} pass --force to delete it and start over", out.display())]
    RunExists { out: PathBuf, existing: String, hint: String },
    #[error("{} is a finished run (episodes.csv is complete and it has no checkpoint): nothing to resume", run.display())]
    Finished { run: PathBuf },
    #[error("{} has no checkpoint ({} is missing): nothing to resume", run.display(), checkpoint.display())]
    NoCheckpoint { run: PathBuf, checkpoint: PathBuf },
    #[error("checkpoint {}: {reason}", path.display())]
    BadCheckpoint { path: PathBuf, reason: String },
    #[error("{} has {have} bytes but its checkpoint saw {len}: the log was cut short, the run cannot resume", path.display())]
    LogCutShort { path: PathBuf, have: u64, len: u64 },
    /// Another process holds the run's (or study's) lock.
    #[error("{} is in use by another encircle process ({holder}); `{command}` waits for nobody: run it again when that one has finished", dir.display())]
    Locked { dir: PathBuf, holder: String, command: String },
    #[error("{} is not a valid spec", path.display())]
    RunSpec { path: PathBuf, source: SpecError },
    /// `hint` follows the message (may be empty).
    #[error("{} is not a manifest{hint}", path.display())]
    NotManifest { path: PathBuf, hint: &'static str, source: serde_json::Error },
    #[error("{} does not match the sha256 its manifest records: it changed after it was written", path.display())]
    Changed { path: PathBuf },
    #[error("{} has no manifest.json: its files cannot be checked against the sha256 `encircle train` records, so none is read", run.display())]
    NoManifest { run: PathBuf },
    #[error("{} is not recorded in {}", path.display(), manifest.display())]
    NotRecorded { path: PathBuf, manifest: PathBuf },
    #[error("cannot read {} (the reference run's manifest)", path.display())]
    ReferenceManifest { path: PathBuf, source: std::io::Error },
    #[error("{} (the reference run's manifest) lists no files: there is nothing to verify against", manifest.display())]
    EmptyReference { manifest: PathBuf },
    /// `what` is "the policies of" a run or "the policy snapshot" folder.
    #[error("cannot load {what} {}", path.display())]
    LoadPolicies { what: &'static str, path: PathBuf, source: LearnerError },
    #[error("this run has no learned target")]
    NoLearnedTarget,
    /// A controller from outside the library (a Python policy) failed.
    #[error("{0}")]
    Controller(String),
    #[error("{}: snapshots are evaluated for a learned target with episode.policy_snapshot_every > 0", run.display())]
    NoSnapshots { run: PathBuf },
    /// A signal stopped an evaluation between episodes (exit status 3):
    /// nothing of it was kept, running it again evaluates from the start.
    #[error("evaluation {label} of {} interrupted by a signal; nothing of it was kept: the same command evaluates it again", run.display())]
    EvalInterrupted { run: PathBuf, label: String },
    /// An evaluation asked for 0 episodes (bad input, exit status 2).
    #[error("an evaluation of 0 episodes evaluates nothing: give at least 1")]
    NoEvalEpisodes,
    /// A crash test's injected failure (`ENCIRCLE_FAULT`).
    #[error("injected fault {0}: no space left on device")]
    InjectedFault(String),
}

impl ExperimentError {
    /// An io error on `path` while doing `action` ("read", "create", ...).
    pub fn io(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| ExperimentError::Io { action, path, source }
    }

    /// A csv error on `path` while doing `action`.
    pub fn csv(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(csv::Error) -> Self {
        let path = path.into();
        move |source| ExperimentError::Csv { action, path, source }
    }

    /// A failed rename of `from` onto `to`, with what to do about it.
    pub fn moving(from: impl Into<PathBuf>, to: impl Into<PathBuf>, hint: &'static str) -> impl FnOnce(std::io::Error) -> Self {
        let (from, to) = (from.into(), to.into());
        move |source| ExperimentError::Move { from, to, hint, source }
    }

    /// Whether a signal stopped the run (possibly under other errors' context).
    pub fn is_interrupted(&self) -> bool {
        match self {
            ExperimentError::Interrupted(_) | ExperimentError::EvalInterrupted { .. } => true,
            ExperimentError::Step { source, .. } | ExperimentError::TrainingStopped { source, .. } | ExperimentError::FinalOutputs { source, .. } => source.is_interrupted(),
            _ => false,
        }
    }
}

impl ExitCode for ExperimentError {
    /// 3 for a resumable interruption; a failed run is 1 (bad specs are
    /// refused before a run starts, as [`SpecError`]s).
    fn exit_code(&self) -> i32 {
        match self {
            ExperimentError::NoEvalEpisodes => crate::error::BAD_INPUT,
            e if e.is_interrupted() => INTERRUPTED,
            _ => FAILED,
        }
    }
}

impl ExitCode for Interrupted {
    fn exit_code(&self) -> i32 {
        INTERRUPTED
    }
}

/// The experiment module's results.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;
