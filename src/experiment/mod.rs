//! Episodes, training and evaluation loops, and their CSV outputs.

mod episode;
mod error;
mod output;
mod baseline_run;
pub mod checkpoint;
pub mod diagnostics;
pub mod digest;
mod driver;
mod eval;
mod faults;
mod learners;
pub mod probe;
pub mod lock;
pub mod manifest;
mod recording;
mod staging;
mod train;
pub mod throughput;
pub mod verify;

pub use baseline_run::{episode_header, episode_row, run_baseline};
pub use eval::{eval_steps, evaluate, evaluate_snapshots, evaluate_with, record_eval_episode, Driver, EvalRow, TRAJECTORY_EPISODES};
pub use recording::{Contact, RecordedEpisode, StepRecord, StepRecorder};
pub use learners::{ddpg_config, policy_file, Learners};
pub use train::{clock, policy_snapshot_dir, POLICY_SNAPSHOTS, train, Interrupted, TrainOptions, TrainReport};
pub use episode::{Controller, EpisodeRecorder, EpisodeSummary, RobotSummary, run_episode};
pub use output::{write_atomic, CsvSink, Fixed, F6};
pub use staging::Staging;
pub use faults::Faults;
pub use error::ExperimentError;
