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

impl EvalSpec {
    /// The motion of the evaluation path named `name`, or why there is
    /// none (naming the field and the paths the spec has). `encircle eval`,
    /// `replay`, `baseline` and the Python binding resolve `--path` here.
    pub fn path_motion(&self, name: &str) -> Result<&TargetMotion, String> {
        self.paths.iter().find(|p| p.name == name).map(|p| &p.motion).ok_or_else(|| {
            let known: Vec<&str> = self.paths.iter().map(|p| p.name.as_str()).collect();
            format!("field `eval.paths`: no path named {name:?}; the spec has {known:?}")
        })
    }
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
