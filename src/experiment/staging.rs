//! One rule for every file a command writes into a run directory: each
//! output of a stage is written under `<name>.partial` and the stage's
//! outputs are renamed into place together, by [`Staging::commit`], only
//! after the whole stage succeeded. A stage that fails (any error) removes
//! the `.partial` files it made, so nothing half-written keeps disk space or
//! sits under a final name; only then is the stage recorded in the manifest
//! ([`super::manifest::record_stage`]), which is what "finished" means.
//!
//! Training is the one stage that outlives a failure: its logs and policy
//! snapshots are the state its checkpoint refers to, so they are *kept*
//! entries, removed on failure only when no checkpoint stands.

use super::output::{sync_folder, tmp_path, CsvSink};
use super::error::{ExperimentError, Result};
use std::path::{Path, PathBuf};

/// The outputs of one stage, under their `.partial` names until committed.
#[derive(Debug)]
pub struct Staging {
    root: PathBuf,
    entries: Vec<Entry>,
    /// Kept entries survive a failure while this file (the checkpoint
    /// that refers to them) exists.
    kept_while: Option<PathBuf>,
    committed: bool,
}

#[derive(Debug)]
struct Entry {
    /// Path relative to the root, as the manifest names it.
    name: String,
    kept: bool,
}

impl Staging {
    /// A stage writing into `root`.
    pub fn new(root: &Path) -> Self {
        Staging { root: root.to_path_buf(), entries: Vec::new(), kept_while: None, committed: false }
    }

    /// A stage whose kept entries are resumable state while `checkpoint` exists.
    pub fn resumable(root: &Path, checkpoint: PathBuf) -> Self {
        let mut s = Staging::new(root);
        s.kept_while = Some(checkpoint);
        s
    }

    /// A stage that owns every `.partial` entry directly under `root` (a
    /// report's directory, whose files are all its own): those a crashed
    /// stage left there are removed first, so none outlives the next run.
    pub fn sweeping(root: &Path) -> Result<Self> {
        std::fs::create_dir_all(root).map_err(ExperimentError::io("create", root))?;
        for e in std::fs::read_dir(root).map_err(ExperimentError::io("list", root))?.flatten() {
            if e.file_name().to_string_lossy().ends_with(".partial") {
                remove_entry(&e.path()).map_err(ExperimentError::io("remove the stale", e.path()))?;
            }
        }
        Ok(Staging::new(root))
    }

    fn final_path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    fn register(&mut self, name: &str, kept: bool) -> PathBuf {
        self.entries.push(Entry { name: name.to_string(), kept });
        tmp_path(&self.final_path(name))
    }

    /// A typed CSV output (see [`CsvSink::for_rows`]); close it before the commit.
    pub fn rows(&mut self, name: &str) -> Result<CsvSink> {
        self.register(name, false);
        CsvSink::for_rows(&self.final_path(name))
    }

    /// A CSV output with a header made at run time (see [`CsvSink::create`]).
    pub fn table(&mut self, name: &str, header: &[&str]) -> Result<CsvSink> {
        self.register(name, false);
        CsvSink::create(&self.final_path(name), header)
    }

    /// An output that a writer of its own (a figure) writes whole at the
    /// returned `.partial` path.
    pub fn path(&mut self, name: &str) -> PathBuf {
        self.register(name, false)
    }

    /// An output written whole from `bytes` (and synced to disk).
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let tmp = self.register(name, false);
        let write = || -> std::io::Result<()> {
            use std::io::Write;
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(bytes)?;
            f.sync_all()
        };
        write().map_err(ExperimentError::io("write", tmp))
    }

    /// An output directory, created empty under its `.partial` name (a
    /// stale one from an earlier failure is replaced); returns that path.
    pub fn dir(&mut self, name: &str) -> Result<PathBuf> {
        let tmp = self.register(name, false);
        remove_entry(&tmp).map_err(ExperimentError::io("remove the stale", &tmp))?;
        std::fs::create_dir_all(&tmp).map_err(ExperimentError::io("create", &tmp))?;
        Ok(tmp)
    }

    /// An output that is written outside this guard (a training log, which
    /// [`CsvSink::resume`] reopens) and kept on failure while the checkpoint
    /// stands. A commit cut short by a crash may have renamed it already:
    /// then it is moved back under its `.partial` name, so the resumed stage
    /// continues it and commits it again.
    pub fn keep(&mut self, name: &str) -> Result<PathBuf> {
        let tmp = self.register(name, true);
        let done = self.final_path(name);
        if !tmp.exists() && done.exists() {
            std::fs::rename(&done, &tmp).map_err(|source| ExperimentError::MoveBack { from: done, to: tmp.clone(), source })?;
        }
        Ok(tmp)
    }

    /// Renames every output into place, in the order they were added
    /// (replacing an older output directory of the same name; a kept entry
    /// that was never written, such as snapshots a spec does not ask for,
    /// is skipped), and returns the names it moved. If one rename fails,
    /// the ones already made are undone and the error names both paths.
    pub fn commit(mut self) -> Result<Vec<String>> {
        let mut moved: Vec<String> = Vec::new();
        for e in &self.entries {
            let (tmp, done) = (tmp_path(&self.final_path(&e.name)), self.final_path(&e.name));
            if e.kept && !tmp.exists() {
                continue;
            }
            if let Err(err) = move_into_place(&tmp, &done) {
                for name in moved.iter().rev() {
                    let _ = std::fs::rename(self.final_path(name), tmp_path(&self.final_path(name)));
                }
                return Err(err);
            }
            moved.push(e.name.clone());
        }
        sync_folder(&self.root);
        self.committed = true;
        Ok(moved)
    }
}

/// `tmp` onto `done`; a directory replaces an older directory there, and
/// anything else in the way is an error naming it.
fn move_into_place(tmp: &Path, done: &Path) -> Result<()> {
    if tmp.is_dir() && done.is_dir() {
        std::fs::remove_dir_all(done).map_err(ExperimentError::io("remove the older", done))?;
    }
    std::fs::rename(tmp, done).map_err(ExperimentError::moving(tmp, done, " (remove what is in the way and run the command again)"))
}

/// Removes a file or directory; a missing one is fine.
fn remove_entry(p: &Path) -> std::io::Result<()> {
    let r = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
    match r {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

impl Drop for Staging {
    /// A stage that did not commit failed: its `.partial` outputs go, but
    /// kept entries stay while their checkpoint stands.
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        let resumable = self.kept_while.as_deref().is_some_and(Path::exists);
        for e in &self.entries {
            if !(e.kept && resumable) {
                let _ = remove_entry(&tmp_path(&self.final_path(&e.name)));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("encircle-staging-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn outputs_appear_only_on_commit_and_a_failed_stage_leaves_nothing() {
        let d = scratch("commit");
        let mut s = Staging::new(&d);
        s.write("a.md", b"a").unwrap();
        std::fs::write(s.dir("p").unwrap().join("x.bin"), b"x").unwrap();
        assert_eq!(names(&d), ["a.md.partial", "p.partial"], "nothing under a final name before the commit");
        assert_eq!(s.commit().unwrap(), ["a.md", "p"]);
        assert_eq!(names(&d), ["a.md", "p"]);
        // A stage dropped without commit (an error) removes its partial files.
        let mut s = Staging::new(&d);
        s.write("b.md", b"b").unwrap();
        s.dir("q").unwrap();
        drop(s);
        assert_eq!(names(&d), ["a.md", "p"]);
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_failed_rename_undoes_the_others_and_names_what_is_in_the_way() {
        let d = scratch("undo");
        std::fs::write(d.join("policies"), b"in the way").unwrap();
        let mut s = Staging::new(&d);
        s.write("log.csv", b"rows").unwrap();
        s.dir("policies").unwrap();
        let e = crate::error::Chain(&s.commit().unwrap_err()).to_string();
        assert!(e.contains(&d.join("policies").display().to_string()), "{e}");
        assert_eq!(names(&d), ["policies"], "log.csv moved back and then removed with the failed stage");
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn kept_entries_survive_a_failure_only_while_their_checkpoint_stands() {
        let d = scratch("kept");
        let ckpt = d.join("latest.ckpt");
        std::fs::write(&ckpt, b"c").unwrap();
        let mut s = Staging::resumable(&d, ckpt.clone());
        std::fs::write(s.keep("episodes.csv").unwrap(), b"rows").unwrap();
        drop(s);
        assert_eq!(names(&d), ["episodes.csv.partial", "latest.ckpt"]);
        // A commit cut short left the log under its final name: keep moves it back.
        std::fs::rename(d.join("episodes.csv.partial"), d.join("episodes.csv")).unwrap();
        let mut s = Staging::resumable(&d, ckpt.clone());
        assert_eq!(std::fs::read(s.keep("episodes.csv").unwrap()).unwrap(), b"rows");
        std::fs::remove_file(&ckpt).unwrap();
        drop(s);
        assert!(names(&d).is_empty(), "no checkpoint: the log cannot resume and goes");
        std::fs::remove_dir_all(&d).ok();
    }
}
