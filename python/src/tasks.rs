//! The reproduction specs built into the package: every spec of
//! `reproductions/` and `reproductions/feasible/`, compiled in as text, so
//! that `parallel_env("sim1_priority")` works from any directory and from
//! a wheel with no checkout beside it. A task is named by its file's stem;
//! `<name>_v<k>` names version `k` of it (every task is at version 0: a
//! change to what a packaged task computes is a new version, the old name
//! keeping the old task).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The version every packaged task is at.
pub const VERSION: u32 = 0;

/// One packaged spec.
pub struct Packaged {
    /// Its path in the repository, for errors and `encircle.tasks()`.
    pub file: &'static str,
    pub text: &'static str,
}

macro_rules! packaged {
    ($($file:literal),* $(,)?) => {
        &[$(Packaged { file: $file, text: include_str!(concat!("../../", $file)) }),*]
    };
}

/// Every spec of `reproductions/` (a test checks this list against the
/// directory).
pub const PACKAGED: &[Packaged] = packaged![
    "reproductions/sim1_no_priority.ron",
    "reproductions/sim1_priority.ron",
    "reproductions/sim2_moving.ron",
    "reproductions/sim3_escaping.ron",
    "reproductions/feasible/sim1_no_priority_feasible.ron",
    "reproductions/feasible/sim1_priority_feasible.ron",
    "reproductions/feasible/sim2_moving_feasible.ron",
    "reproductions/feasible/sim3_escaping_feasible.ron",
];

impl Packaged {
    /// The file's stem: `sim1_priority`.
    pub fn name(&self) -> &'static str {
        let stem = self.file.rsplit('/').next().unwrap_or(self.file);
        stem.strip_suffix(".ron").unwrap_or(stem)
    }

    /// `sim1_priority_v0`.
    pub fn versioned(&self) -> String {
        format!("{}_v{VERSION}", self.name())
    }
}

/// The packaged task `name` (`sim1_priority` or `sim1_priority_v0`);
/// `None` if no task has that name; an error for a version that does not
/// exist.
pub fn find(name: &str) -> PyResult<Option<&'static Packaged>> {
    if let Some(t) = PACKAGED.iter().find(|t| t.name() == name) {
        return Ok(Some(t));
    }
    let Some((base, version)) = name.rsplit_once("_v") else { return Ok(None) };
    let Some(t) = PACKAGED.iter().find(|t| t.name() == base) else { return Ok(None) };
    match version.parse::<u32>() {
        Ok(VERSION) => Ok(Some(t)),
        Ok(_) => Err(PyValueError::new_err(format!("{name}: no such version of {base}; its versions are [{}]", t.versioned()))),
        Err(_) => Ok(None),
    }
}

/// `(versioned name, file, text)` of every packaged task, for
/// `encircle.tasks()`.
#[pyfunction]
pub fn packaged_tasks() -> Vec<(String, &'static str, &'static str)> {
    PACKAGED.iter().map(|t| (t.versioned(), t.file, t.text)).collect()
}
