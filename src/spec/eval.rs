use super::TargetMotion;
use serde::{Deserialize, Serialize};

/// Evaluation of trained policies, the baseline and a do-nothing policy on the
/// same seeded episodes (streams `Purpose::Eval`, independent of training).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSpec {
    /// Evaluation episodes per path. Default 20.
    pub episodes: usize,
    /// Steps per evaluation episode; `None` = `episode.steps`.
    pub steps: Option<usize>,
    /// Success = all three errors within the termination thresholds for the
    /// last this many steps. Default 10.
    pub success_window: usize,
    /// Named target paths to evaluate on; empty = the training motion.
    pub paths: Vec<EvalPathSpec>,
}

impl Default for EvalSpec {
    fn default() -> Self {
        EvalSpec { episodes: 20, steps: None, success_window: 10, paths: Vec::new() }
    }
}

/// A named evaluation path, e.g. `(name: "circle", motion: Circle(...))`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalPathSpec {
    pub name: String,
    pub motion: TargetMotion,
}
