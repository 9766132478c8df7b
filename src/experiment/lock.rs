//! One writer per run directory: `train`, `eval` and `plot` hold an
//! exclusive lock on `RUN/.lock` while they write, so a second process on the
//! same run fails at once with a clear message instead of racing it (and a
//! manifest update can never lose another command's stage). The lock is the
//! operating system's (`File::try_lock`): it goes away with the process,
//! so a killed run leaves nothing stale behind.

use super::ExperimentError;
use std::fs::File;
use std::path::Path;

/// File name of the lock inside a run directory (never hashed or compared).
pub const LOCK_FILE: &str = ".lock";

/// Held while a command writes into a run directory.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// Locks `run` (created if missing) for `command`, or fails naming the run.
pub fn lock_run(run: &Path, command: &str) -> Result<RunLock, ExperimentError> {
    lock_dir(run, command, "a train, eval or plot writing it")
}

/// Locks a study's output directory `out` for the `encircle study` parent
/// that runs its cells (`--jobs`): a second parent on the same directory
/// would start the same cells again and race the first one's children, so
/// it fails at once. The cells themselves are locked as runs.
pub fn lock_study(out: &Path, command: &str) -> Result<RunLock, ExperimentError> {
    lock_dir(out, command, "an `encircle study --jobs` running its cells")
}

/// Whether another process holds the lock of `dir` now (a command is
/// writing it); a directory without a lock file is not in use. Creates
/// nothing.
pub fn in_use(dir: &Path) -> bool {
    let Ok(file) = File::options().write(true).open(dir.join(LOCK_FILE)) else { return false };
    matches!(file.try_lock(), Err(std::fs::TryLockError::WouldBlock))
}

fn lock_dir(dir: &Path, command: &str, holder: &str) -> Result<RunLock, ExperimentError> {
    std::fs::create_dir_all(dir).map_err(ExperimentError::io("create", dir))?;
    let path = dir.join(LOCK_FILE);
    let file = File::options().create(true).truncate(false).write(true).open(&path).map_err(ExperimentError::io("open", &path))?;
    match file.try_lock() {
        Ok(()) => Ok(RunLock { _file: file }),
        Err(std::fs::TryLockError::WouldBlock) => Err(ExperimentError::Locked { dir: dir.to_path_buf(), holder: holder.to_string(), command: command.to_string() }),
        Err(std::fs::TryLockError::Error(e)) => Err(ExperimentError::io("lock", path)(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_the_same_run_fails_and_is_free_again_after_the_first() {
        let dir = std::env::temp_dir().join(format!("encircle-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let first = lock_run(&dir, "train").unwrap();
        let e = lock_run(&dir, "eval").unwrap_err().to_string();
        assert!(e.contains("in use by another encircle process") && e.contains(&dir.display().to_string()), "{e}");
        assert!(in_use(&dir));
        drop(first);
        assert!(!in_use(&dir));
        lock_run(&dir, "eval").unwrap();
        let study = lock_study(&dir, "encircle study --jobs").unwrap();
        let e = lock_study(&dir, "encircle study --jobs").unwrap_err().to_string();
        assert!(e.contains("an `encircle study --jobs` running its cells"), "{e}");
        drop(study);
        std::fs::remove_dir_all(&dir).ok();
    }
}
