//! `manifest.json`: what produced a run directory and a checksum of every
//! file in it.
//!
//! Each command that writes into a run (train, eval, plot) records itself as
//! a stage (its command line, wall time, threads and kernel path) and then
//! re-hashes every file, so the manifest always describes the directory as
//! it is. Wall times and kernel paths differ between machines; every other
//! output file does not.

use super::output::write_atomic;
use super::error::{ExperimentError, Result};
use serde::{Deserialize, Serialize};
use super::digest::sha256_hex;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const MANIFEST: &str = "manifest.json";

/// The commit this binary was built from (see build.rs).
pub const BUILD_COMMIT: &str = env!("ENCIRCLE_GIT_COMMIT");

/// The commit stages record and the study's provenance check reads:
/// [`BUILD_COMMIT`]; builds with the `fault-injection` feature (tests only)
/// take `ENCIRCLE_FAKE_BUILD_COMMIT` instead when it is set, so a test can
/// play a dirty or a clean build.
pub fn build_commit() -> String {
    #[cfg(feature = "fault-injection")]
    if let Ok(fake) = std::env::var("ENCIRCLE_FAKE_BUILD_COMMIT") {
        return fake;
    }
    BUILD_COMMIT.to_string()
}

/// One command that wrote into the run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Stage {
    pub command: Vec<String>,
    pub wall_seconds: f64,
    pub threads: usize,
    /// Matrix kernel path used (`sse2`, `avx2`, `avx512`; a training
    /// resumed on another machine lists each, e.g. `sse2+avx512`); never
    /// changes results.
    pub kernels: String,
    /// Env steps simulated (training and evaluation stages).
    pub env_steps: Option<u64>,
    /// Commit the binary that ran this stage was built from (`-dirty` if the
    /// tree had changes); absent in manifests written before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    /// Every file this stage wrote, by path relative to the run (each also
    /// in [`Manifest::files`] with its sha256): the stage is finished only
    /// while all of them are (see [`stage_finished`]). Absent in manifests
    /// written before stages listed their files.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<String>,
    /// An evaluation stage's plan: the episodes per controller it ran.
    /// Absent in other stages and in manifests written before evaluations
    /// recorded it, which are taken to have run the plan their study says.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_episodes: Option<usize>,
}

impl Stage {
    /// The stage with the outputs it wrote: files, or folders standing for
    /// every file under them (expanded when the stage is recorded).
    pub fn with_files(self, files: Vec<String>) -> Stage {
        Stage { files, ..self }
    }

    /// The evaluation stage with the plan it ran: `episodes` per controller.
    pub fn with_eval_episodes(self, episodes: usize) -> Stage {
        Stage { eval_episodes: Some(episodes), ..self }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    pub format: u32,
    pub experiment: String,
    pub seed: u64,
    /// sha256 of the resolved `spec.ron`.
    pub spec_sha256: String,
    pub crate_version: String,
    /// Commit of the binary that first wrote the run (its training); each
    /// stage also keeps its own.
    pub git_commit: String,
    /// Stages by name (`train`, `eval_circle`, `plot`, ...), last run wins.
    pub stages: BTreeMap<String, Stage>,
    /// sha256 of every other file in the run, by path relative to the run.
    pub files: BTreeMap<String, String>,
    /// sha256 of the files a compaction derived from the run's log
    /// (`curves.csv`, `robot_curves.csv`), recorded by the compaction in the
    /// compact cell's copy of the manifest: the report reads them, so an
    /// edit to them must be refused like an edit to a copied file. Empty
    /// (and left out) in a full run's manifest.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub derived: BTreeMap<String, String>,
}

fn sha256_file(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(ExperimentError::io("read", path))?;
    Ok(sha256_hex(&bytes))
}

/// Every file under `dir`, relative, sorted; skips the manifest itself,
/// temporary `.partial` files, the run's lock file and the checkpoints
/// (resumable state, never an output).
fn run_files(dir: &Path) -> Result<Vec<PathBuf>> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .and_then(|d| d.collect::<std::io::Result<_>>())
            .map_err(ExperimentError::io("list", dir))?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let p = e.path();
            if e.file_type().map_err(ExperimentError::io("list", dir))?.is_dir() {
                if p.strip_prefix(root).is_ok_and(|r| r == Path::new(super::checkpoint::CHECKPOINT_DIR)) {
                    continue;
                }
                walk(root, &p, out)?;
            } else {
                let rel = p.strip_prefix(root).expect("under root").to_path_buf();
                let name = rel.to_string_lossy();
                if name != MANIFEST && name != super::lock::LOCK_FILE && !name.contains(".partial") {
                    out.push(rel);
                }
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out)?;
    Ok(out)
}

/// The current command line, with the program reduced to its file name.
pub fn command_line() -> Vec<String> {
    let mut args: Vec<String> = std::env::args().collect();
    if let Some(first) = args.first_mut() {
        *first = Path::new(first.as_str()).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    }
    args
}

/// Records `stage` under `name` in `run/manifest.json` and re-hashes every
/// file of the run. The experiment, seed and spec hash come from
/// `run/spec.ron`.
pub fn record_stage(run: &Path, name: &str, stage: Stage) -> Result<Manifest> {
    let spec_path = run.join("spec.ron");
    let spec_bytes = std::fs::read(&spec_path).map_err(ExperimentError::io("read", &spec_path))?;
    let spec = crate::spec::parse_str(&String::from_utf8_lossy(&spec_bytes), &spec_path.display().to_string())
        .map_err(|source| ExperimentError::RunSpec { path: spec_path.clone(), source })?;
    let path = run.join(MANIFEST);
    let old = match std::fs::read(&path) {
        Ok(bytes) => Some(
            serde_json::from_slice::<Manifest>(&bytes)
                .map_err(|source| ExperimentError::NotManifest { path: path.clone(), hint: "; move it away to record a new one", source })?,
        ),
        Err(_) => None,
    };
    let mut files = BTreeMap::new();
    for rel in run_files(run)? {
        files.insert(rel.to_string_lossy().replace('\\', "/"), sha256_file(&run.join(&rel))?);
    }
    let outputs = expand_outputs(&stage.files, &files);
    if let Some(old) = &old {
        super::intact::check_unchanged(run, old, &files, &outputs)?;
    }
    let (first_commit, mut stages) = old.map(|o| (o.git_commit, o.stages)).unwrap_or_else(|| (build_commit(), BTreeMap::new()));
    stages.insert(name.to_string(), stage.with_files(outputs));
    let m = Manifest {
        format: 1,
        experiment: spec.name.clone(),
        seed: spec.seed,
        spec_sha256: sha256_hex(&spec_bytes),
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        git_commit: first_commit,
        stages,
        files,
        derived: BTreeMap::new(),
    };
    write_manifest(run, &m)?;
    Ok(m)
}

/// Writes `m` as `dir/manifest.json` (pretty JSON and a newline, atomically).
pub fn write_manifest(dir: &Path, m: &Manifest) -> Result<()> {
    let mut json = serde_json::to_string_pretty(m).expect("manifest serialises");
    json.push('\n');
    write_atomic(&dir.join(MANIFEST), json.as_bytes())
}

/// `names` with every folder replaced by the files under it, as `files`
/// (the run's hashed files) lists them.
fn expand_outputs(names: &[String], files: &BTreeMap<String, String>) -> Vec<String> {
    let mut out = Vec::new();
    for n in names {
        if files.contains_key(n) {
            out.push(n.clone());
        } else {
            let prefix = format!("{n}/");
            out.extend(files.keys().filter(|f| f.starts_with(&prefix)).cloned());
        }
    }
    out
}

/// The manifest of `run`, or `None` if it has none yet; an unreadable
/// manifest is an error naming it.
pub fn read_manifest(run: &Path) -> Result<Option<Manifest>> {
    let path = run.join(MANIFEST);
    match std::fs::read(&path) {
        Ok(bytes) => serde_json::from_slice(&bytes).map(Some).map_err(|source| ExperimentError::NotManifest { path, hint: "", source }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(ExperimentError::io("read", path)(e)),
    }
}

/// Whether stage `name` of the run in `run` is finished: recorded in its
/// manifest `m`, with every file the stage wrote recorded with its sha256
/// and still on disk. A stage that failed is never recorded, so its
/// leftovers never count.
pub fn stage_finished(m: &Manifest, run: &Path, name: &str) -> bool {
    m.stages.get(name).is_some_and(|s| s.files.iter().all(|f| m.files.contains_key(f) && run.join(f).is_file()))
}

/// Reads `rel` of the run in `run` and checks it against the sha256 its
/// manifest `m` records; a missing record or a mismatch is an error naming
/// the file.
pub fn read_recorded(m: &Manifest, run: &Path, rel: &str) -> Result<Vec<u8>> {
    let path = run.join(rel);
    let bytes = std::fs::read(&path).map_err(ExperimentError::io("read", &path))?;
    match m.files.get(rel) {
        Some(sha) if *sha == sha256_hex(&bytes) => Ok(bytes),
        Some(_) => Err(ExperimentError::Changed { path }),
        None => Err(ExperimentError::NotRecorded { path, manifest: run.join(MANIFEST) }),
    }
}

/// A stage record for the running command.
pub fn stage(wall_seconds: f64, threads: usize, env_steps: Option<u64>) -> Stage {
    Stage {
        command: command_line(),
        wall_seconds,
        threads,
        kernels: crate::nn::KernelPath::current().name().to_string(),
        env_steps,
        git_commit: Some(build_commit()),
        files: Vec::new(),
        eval_episodes: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_later_stage_keeps_the_training_commit_and_records_its_own() {
        let dir = std::env::temp_dir().join(format!("encircle-manifest-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let spec = crate::spec::Spec { world: crate::spec::WorldSpec { robots: 3, ..Default::default() }, ..Default::default() };
        std::fs::write(dir.join("spec.ron"), crate::spec::to_ron_string(&spec)).unwrap();
        let mut train = stage(1.0, 1, Some(10));
        train.git_commit = Some("trained-at-abc123".into());
        let m = record_stage(&dir, "train", train.clone()).unwrap();
        assert_eq!(m.git_commit, BUILD_COMMIT, "a new manifest takes the writing binary's commit");
        // Pretend the run was trained by another build, then evaluate it.
        let mut old = m.clone();
        old.git_commit = "trained-at-abc123".into();
        std::fs::write(dir.join(MANIFEST), serde_json::to_string_pretty(&old).unwrap()).unwrap();
        std::fs::write(dir.join("eval_train.csv"), "x\n").unwrap();
        let m = record_stage(&dir, "eval_train", stage(2.0, 1, Some(5))).unwrap();
        assert_eq!(m.git_commit, "trained-at-abc123", "the training commit survives an eval");
        assert_eq!(m.stages["train"].git_commit.as_deref(), Some("trained-at-abc123"));
        assert_eq!(m.stages["eval_train"].git_commit.as_deref(), Some(BUILD_COMMIT));
        assert_eq!(m.files.keys().collect::<Vec<_>>(), ["eval_train.csv", "spec.ron"], "every file but the manifest is hashed");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_stage_is_finished_only_while_every_file_it_wrote_is_recorded_and_on_disk() {
        let dir = std::env::temp_dir().join(format!("encircle-manifest-stage-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("p")).unwrap();
        std::fs::create_dir_all(dir.join("checkpoints")).unwrap();
        std::fs::write(dir.join("spec.ron"), crate::spec::to_ron_string(&crate::spec::Spec::default())).unwrap();
        std::fs::write(dir.join("a.csv"), "x\n").unwrap();
        std::fs::write(dir.join("p/x.bin"), "w").unwrap();
        std::fs::write(dir.join("checkpoints/latest.ckpt"), "c").unwrap();
        let m = record_stage(&dir, "eval_a", stage(1.0, 1, None).with_files(vec!["a.csv".into(), "p".into()])).unwrap();
        assert_eq!(m.stages["eval_a"].files, ["a.csv", "p/x.bin"], "a folder stands for the files under it");
        assert!(!m.files.contains_key("checkpoints/latest.ckpt"), "checkpoints are state, not outputs");
        assert!(stage_finished(&m, &dir, "eval_a") && !stage_finished(&m, &dir, "eval_b"));
        assert_eq!(read_recorded(&m, &dir, "a.csv").unwrap(), b"x\n");
        std::fs::write(dir.join("a.csv"), "y\n").unwrap();
        let e = read_recorded(&m, &dir, "a.csv").unwrap_err().to_string();
        assert!(e.contains("a.csv does not match the sha256"), "{e}");
        std::fs::remove_file(dir.join("p/x.bin")).unwrap();
        assert!(!stage_finished(&m, &dir, "eval_a"), "a stage missing one of its files is not finished");
        std::fs::remove_dir_all(&dir).ok();
    }
}
