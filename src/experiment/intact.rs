//! Verify before use: every command that reads a number from a run's files
//! (`eval`, `replay`, `plot`, `verify`, `study --aggregate`, `report`)
//! first checks those files against the sha256 the run's manifest records,
//! through [`check_inputs`]. A file edited after it was written is refused,
//! naming the run and the file, before anything is read from it or written;
//! and [`check_unchanged`] keeps any later stage from re-recording an edited
//! file under a new digest, so an edit is never laundered into a result.

use super::error::{ExperimentError, Result};
use super::manifest::{read_manifest, read_recorded, Manifest, MANIFEST};
use std::collections::BTreeMap;
use std::path::Path;

/// The recorded files `input` stands for: the file itself, or every
/// recorded file under it when it names a folder (`policies`).
fn recorded_under<'a>(m: &'a Manifest, input: &'a str) -> Vec<&'a str> {
    if m.files.contains_key(input) {
        return vec![input];
    }
    let prefix = format!("{input}/");
    m.files.keys().filter(|f| f.starts_with(&prefix)).map(String::as_str).collect()
}

/// Checks the files `inputs` of the run in `run` (paths relative to it; a
/// folder stands for every recorded file under it) against the sha256 its
/// manifest records, and returns the manifest. A run without a manifest,
/// an input it does not record, a missing file or a mismatch is an error
/// naming the file: nothing may be read from it.
pub fn check_inputs(run: &Path, inputs: &[&str]) -> Result<Manifest> {
    check(run, inputs, false)
}

/// [`check_inputs`] for `inputs` and every other file the manifest records
/// (what a command vouches for without reading it, such as the policies of
/// a cell a summary counts).
pub fn check_all(run: &Path, inputs: &[&str]) -> Result<Manifest> {
    check(run, inputs, true)
}

fn check(run: &Path, inputs: &[&str], all: bool) -> Result<Manifest> {
    let m = read_manifest(run)?.ok_or_else(|| ExperimentError::NoManifest { run: run.to_path_buf() })?;
    let mut files: Vec<&str> = Vec::new();
    for input in inputs {
        let under = recorded_under(&m, input);
        if under.is_empty() {
            return Err(ExperimentError::NotRecorded { path: run.join(input), manifest: run.join(MANIFEST) });
        }
        files.extend(under);
    }
    if all {
        let rest: Vec<&str> = m.files.keys().map(String::as_str).filter(|f| !files.contains(f)).collect();
        files.extend(rest);
    }
    for f in files {
        read_recorded(&m, run, f)?;
    }
    Ok(m)
}

/// A stage records its own outputs, never another stage's: a file `old`
/// recorded that is still in the run but no longer has its digest, and is
/// not one of `outputs` (what the recording stage wrote), was edited after
/// it was written, and recording it would launder the edit. `now`: the
/// digests of the run's files as they are.
pub fn check_unchanged(run: &Path, old: &Manifest, now: &BTreeMap<String, String>, outputs: &[String]) -> Result<()> {
    for (f, sha) in &old.files {
        if outputs.contains(f) {
            continue;
        }
        if now.get(f).is_some_and(|s| s != sha) {
            return Err(ExperimentError::Changed { path: run.join(f) });
        }
    }
    Ok(())
}
