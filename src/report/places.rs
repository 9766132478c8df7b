//! Files as the report names them: relative to the repository holding them,
//! so REPORT.md reads the same wherever the report is run.

use std::path::Path;

/// `path` relative to the repository holding it (the nearest directory
/// above it with `Cargo.toml` and `reproductions/`), so that the report
/// names files the same wherever it is run from; else as given.
pub(crate) fn repo_relative(path: &Path) -> String {
    let abs = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let root = abs.ancestors().skip(1).find(|d| d.join("Cargo.toml").is_file() && d.join("reproductions").is_dir());
    match root.and_then(|r| abs.strip_prefix(r).ok()) {
        Some(rel) => rel.display().to_string(),
        None => path.display().to_string(),
    }
}

/// The claims file, the study file and its directory, relative to the
/// repository holding them (REPORT.md names them so, wherever it is run).
pub struct Places {
    pub claims: String,
    pub study: String,
    pub study_dir: String,
}

impl Places {
    pub(crate) fn of(claims: &Path, study: &Path) -> Places {
        Places { claims: repo_relative(claims), study: repo_relative(study), study_dir: repo_relative(study.parent().unwrap_or(Path::new(""))) }
    }
}
