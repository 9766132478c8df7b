//! Episodes, training and evaluation loops, and their CSV outputs.

mod episode;
mod error;
mod output;
mod progress;
mod baseline_run;
pub mod checkpoint;
pub mod diagnostics;
pub mod digest;
mod driver;
mod eval;
mod faults;
pub mod intact;
mod learners;
pub mod probe;
pub mod lock;
pub mod manifest;
mod recording;
mod snapshots;
mod staging;
mod train;
mod training_log;
pub mod throughput;
pub mod verify;

pub use baseline_run::{episode_header, episode_row, run_baseline};
pub use eval::{eval_steps, evaluate, evaluate_snapshots, evaluate_with, record_eval_episode, Driver, EvalRow, TRAJECTORY_EPISODES};
pub use recording::{Contact, RecordedEpisode, StepRecord, StepRecorder};
pub use learners::{policy_file, Learners};
pub use progress::clock;
pub use snapshots::{policy_snapshot_dir, POLICY_SNAPSHOTS};
pub use train::{train, Interrupted, TrainOptions, TrainReport};
pub use episode::{Controller, EpisodeRecorder, EpisodeSummary, RobotSummary, run_episode};
pub use output::{write_atomic, CsvSink, Fixed, F6};
pub use staging::Staging;
pub use faults::Faults;
pub use error::ExperimentError;
