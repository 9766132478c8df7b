//! Records the git commit the binary is built from, for run manifests.
//! Outside a git checkout (e.g. a source tarball) the commit is "unknown".

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    // Without optional locks `git status` leaves the index file as it is:
    // a refreshed index is a changed file under `rerun-if-changed` below,
    // so the next cargo command would rebuild the crate for nothing.
    let out = Command::new("git").env("GIT_OPTIONAL_LOCKS", "0").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    let suffix = if dirty { "-dirty" } else { "" };
    println!("cargo:rustc-env=ENCIRCLE_GIT_COMMIT={commit}{suffix}");
    // Ask git where HEAD, the index and the branch refs live: in a linked
    // worktree `.git` is a file and they are elsewhere, so fixed `.git/...`
    // paths would never change and the recorded commit would go stale.
    for p in ["HEAD", "index", "refs/heads"] {
        if let Some(path) = git(&["rev-parse", "--git-path", p]).filter(|path| std::path::Path::new(path).exists()) {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    // Once a build script names what it watches, cargo reruns it for
    // nothing else: without these, an edit to the crate's code in a clean
    // tree was compiled in while the commit stayed recorded as clean.
    for p in ["build.rs", "src", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={p}");
    }
}
