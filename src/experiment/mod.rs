//! Episodes, training and evaluation loops, and their CSV outputs.

mod episode;
mod output;
mod baseline_run;
pub mod checkpoint;
mod eval;
mod learners;
pub mod manifest;
mod recording;
mod train;

pub use baseline_run::{episode_header, episode_row, run_baseline, STEP_HEADER};
pub use eval::{eval_steps, evaluate, record_eval_episode, Driver, EvalRow, TRAJECTORY_EPISODES, TRAJECTORY_HEADER};
pub use recording::{Contact, RecordedEpisode, StepRecord};
pub use learners::{ddpg_config, policy_file, Learners};
pub use train::{train, TrainOptions, TrainReport, TRAIN_HEADER};
pub use episode::{Controller, EpisodeRecorder, EpisodeSummary, RobotSummary, StepMetrics, run_episode};
pub use output::{write_atomic, CsvSink};
