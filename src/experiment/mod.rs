//! Episodes, training and evaluation loops, and their CSV outputs.

mod episode;
mod output;
mod baseline_run;

pub use baseline_run::run_baseline;
pub use episode::{Controller, EpisodeRecorder, EpisodeSummary, RobotSummary, StepMetrics, run_episode};
pub use output::{write_atomic, CsvSink};
