//! `encircle verify`: is a freshly reproduced run the committed one? Every
//! file the reference run's `manifest.json` lists must be in the new run with
//! the same sha256. The one exception is `spec.ron`: a committed spec that
//! predates a newly added default field differs in bytes but not in meaning,
//! so it passes when both parse to the same resolved spec (and says so).
//! A reference manifest that lists no files is an error, not a pass, and so
//! is a run whose own files no longer match its own manifest.
//! Files are checked in the order the pipeline writes them (spec, training
//! log, policies, evaluation, figures), so the first difference named is the
//! cause rather than a consequence.

use super::digest::sha256_hex;
use super::manifest::{Manifest, MANIFEST};
use super::error::{ExperimentError, Result};
use std::path::{Path, PathBuf};

/// The outcome of comparing a run with a reference run.
#[derive(Clone, Debug, PartialEq)]
pub struct Verification {
    pub run: PathBuf,
    pub reference: PathBuf,
    /// Files of the reference manifest that were compared.
    pub files: usize,
    /// The first file that differs (or is missing), and how.
    pub first_difference: Option<String>,
    /// Passing remarks (e.g. a spec that only gained defaults).
    pub notes: Vec<String>,
}

impl Verification {
    pub fn identical(&self) -> bool {
        self.first_difference.is_none()
    }

    /// One line for the user: `VERIFIED ...` or `DIFFERS ...`.
    pub fn line(&self) -> String {
        let (run, reference) = (self.run.display(), self.reference.display());
        match &self.first_difference {
            None => {
                let notes = if self.notes.is_empty() { String::new() } else { format!(" ({})", self.notes.join("; ")) };
                format!("VERIFIED {run}: all {} files identical to {reference} (sha256 in its manifest){notes}", self.files)
            }
            Some(d) => format!("DIFFERS  {run}: {d} (compared with {reference})"),
        }
    }
}

/// Pipeline order of a run's files: spec, training log, policies,
/// evaluation outputs, figures, anything else.
fn pipeline_rank(file: &str) -> u8 {
    match file {
        "spec.ron" => 0,
        "episodes.csv" => 1,
        f if f.starts_with("policies/") => 2,
        f if f.starts_with("eval_") || f.starts_with("trajectory_") => 3,
        f if f.ends_with(".png") => 4,
        _ => 5,
    }
}

/// Compares `run` with the committed `reference` run.
pub fn verify(run: &Path, reference: &Path) -> Result<Verification> {
    let manifest_path = reference.join(MANIFEST);
    let bytes = std::fs::read(&manifest_path).map_err(|source| ExperimentError::ReferenceManifest { path: manifest_path.clone(), source })?;
    let manifest: Manifest = serde_json::from_slice(&bytes).map_err(|source| ExperimentError::NotManifest { path: manifest_path.clone(), hint: "", source })?;
    if manifest.files.is_empty() {
        return Err(ExperimentError::EmptyReference { manifest: manifest_path });
    }
    // The run's own files must still be what its manifest recorded: an edit
    // after the run is refused, not compared.
    super::intact::check_all(run, &[])?;
    let mut files: Vec<(&String, &String)> = manifest.files.iter().collect();
    files.sort_by_key(|(f, _)| (pipeline_rank(f), f.to_string()));
    let mut v = Verification { run: run.to_path_buf(), reference: reference.to_path_buf(), files: files.len(), first_difference: None, notes: Vec::new() };
    for (file, sha) in files {
        if let Some(d) = compare_file(run, reference, file, sha, &mut v.notes)? {
            v.first_difference = Some(d);
            break;
        }
    }
    Ok(v)
}

/// `None` when `run/file` matches, else what differs.
fn compare_file(run: &Path, reference: &Path, file: &str, sha: &str, notes: &mut Vec<String>) -> Result<Option<String>> {
    let Ok(mine) = std::fs::read(run.join(file)) else {
        return Ok(Some(format!("{file} is missing")));
    };
    if sha256_hex(&mine) == sha {
        return Ok(None);
    }
    if file == "spec.ron" {
        return Ok(compare_specs(run, reference, notes));
    }
    let theirs = std::fs::read(reference.join(file)).ok();
    Ok(Some(match theirs.as_deref().and_then(|t| first_differing_line(t, &mine)) {
        Some(line) => format!("{file} differs, first at line {line}"),
        None => format!("{file} differs (sha256 {} vs {sha} in the manifest)", &sha256_hex(&mine)[..12]),
    }))
}

/// Two spec files with different bytes pass when they resolve to the same
/// spec (the committed one predates a default the resolver now writes out).
fn compare_specs(run: &Path, reference: &Path, notes: &mut Vec<String>) -> Option<String> {
    let load = |dir: &Path| crate::spec::load_file(&dir.join("spec.ron"));
    match (load(run), load(reference)) {
        (Ok(a), Ok(b)) if a == b => {
            notes.push("spec.ron differs in bytes only: the same resolved spec, written out with defaults the committed file lacks".into());
            None
        }
        (Ok(_), Ok(_)) => Some("spec.ron differs: the run was trained under another resolved spec".into()),
        (Err(e), _) | (_, Err(e)) => Some(format!("spec.ron cannot be compared: {e}")),
    }
}

/// 1-based number of the first line where two UTF-8 texts differ (`None`
/// for binary files or equal texts).
fn first_differing_line(a: &[u8], b: &[u8]) -> Option<usize> {
    let (a, b) = (std::str::from_utf8(a).ok()?, std::str::from_utf8(b).ok()?);
    let (mut la, mut lb) = (a.lines(), b.lines());
    let mut n = 0;
    loop {
        n += 1;
        match (la.next(), lb.next()) {
            (None, None) => return None,
            (x, y) if x != y => return Some(n),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_differing_line_counts_from_one_and_sees_a_shorter_file() {
        assert_eq!(first_differing_line(b"a\nb\nc\n", b"a\nb\nc\n"), None);
        assert_eq!(first_differing_line(b"a\nb\nc\n", b"a\nx\nc\n"), Some(2));
        assert_eq!(first_differing_line(b"a\nb\n", b"a\nb\nc\n"), Some(3));
        assert_eq!(first_differing_line(&[0xff, 0x00], b"a"), None);
    }

    #[test]
    fn files_are_checked_cause_first() {
        let mut f = vec!["training.png", "eval_train.csv", "policies/robot_0.bin", "episodes.csv", "spec.ron"];
        f.sort_by_key(|x| pipeline_rank(x));
        assert_eq!(f, ["spec.ron", "episodes.csv", "policies/robot_0.bin", "eval_train.csv", "training.png"]);
    }
}
