//! Which build may run a study cell. A cell's numbers are evidence only if
//! the code that produced them can be checked out again, so `study --cell`
//! (and `--jobs`, `--emit-slurm`, which run cells) refuses a binary built
//! from a tree with uncommitted changes, or outside a git checkout, unless
//! `--allow-dirty` is given. Every stage of the cell's `manifest.json`
//! records the commit either way (`-dirty` marks a dirty tree), and the
//! claims report marks such cells.

use crate::experiment::manifest::build_commit;

/// A build whose commit cannot be checked out again.
#[derive(Debug, thiserror::Error)]
#[error(
    "this encircle binary was built from {what} (commit {commit}): a study cell run with it could not be re-run from the same code. Commit the tree and rebuild, or pass --allow-dirty to run anyway (the cell's manifest records the commit)"
)]
pub struct DirtyBuild {
    pub commit: String,
    what: &'static str,
}

impl crate::error::ExitCode for DirtyBuild {
    /// Refused like a usage error: `--allow-dirty` or a clean build fixes it.
    fn exit_code(&self) -> i32 {
        crate::error::BAD_INPUT
    }
}

/// Whether `commit` (as build.rs records it) names a committed tree.
pub fn is_clean(commit: &str) -> bool {
    commit != "unknown" && !commit.ends_with("-dirty")
}

/// Refuses a dirty or unknown build unless `allow_dirty`.
pub fn ensure_clean_build(allow_dirty: bool) -> Result<(), DirtyBuild> {
    let commit = build_commit();
    if allow_dirty || is_clean(&commit) {
        return Ok(());
    }
    let what = if commit == "unknown" { "outside a git checkout" } else { "a tree with uncommitted changes" };
    Err(DirtyBuild { commit, what })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dirty_and_unknown_commits_are_not_clean() {
        assert!(is_clean("9d046cc0b1e8c2a7b3d4e5f60718293a4b5c6d7e"));
        assert!(!is_clean("9d046cc0b1e8c2a7b3d4e5f60718293a4b5c6d7e-dirty"));
        assert!(!is_clean("unknown"));
        assert!(ensure_clean_build(true).is_ok(), "--allow-dirty always runs");
    }
}
