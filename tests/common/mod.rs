//! Helpers shared by the integration tests: the binary, scratch
//! directories, the reproduction specs, byte-for-byte comparison of run
//! directories, and the one rule for tests that need a system tool.
#![allow(dead_code)] // each test binary uses its own subset

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `encircle` binary built for this test run.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_encircle"))
}

/// A reproduction spec of the repository, by file name.
pub fn repro(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions").join(name)
}

/// A fresh, empty scratch directory `encircle-<name>` under this checkout's
/// target directory
/// (not the shared system temp directory: two checkouts testing at once
/// must not remove each other's files).
pub fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("encircle-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The stdout of a command that must succeed (its output shown if not).
pub fn ok(o: Output) -> String {
    assert!(o.status.success(), "exit {:?}\nstdout: {}\nstderr: {}", o.status.code(), String::from_utf8_lossy(&o.stdout), stderr(&o));
    String::from_utf8(o.stdout).unwrap()
}

/// `reproductions/<base>` with each `(from, to)` text replacement applied
/// (each must match), written to `dir/<name>`.
pub fn edited_spec(base: &str, edits: &[(&str, &str)], dir: &Path, name: &str) -> PathBuf {
    let mut text = std::fs::read_to_string(repro(base)).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "test setup: {base} no longer contains {from:?}");
        text = text.replace(from, to);
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Whether the tests run in CI (`CI=true`, as CI services set it, or
/// `ENCIRCLE_REQUIRE_TOOLS=1`, as `.ci/run` sets it): there nothing may be
/// skipped.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1") || std::env::var("ENCIRCLE_REQUIRE_TOOLS").as_deref() == Ok("1")
}

/// Whether `tool` can be run (`tool --version`, or `tool -V` as the Slurm
/// daemons take it, succeeds).
pub fn have_tool(tool: &str) -> bool {
    ["--version", "-V"].iter().any(|flag| Command::new(tool).arg(flag).output().map(|o| o.status.success()).unwrap_or(false))
}

/// Decides whether a test that needs `tool` runs. Returns true when it is
/// there and no skip was asked for (`skip_var=1`). Otherwise, outside CI,
/// prints one loud line (straight to the terminal, past the test harness's
/// output capture) naming the tool and how to install it, and returns false;
/// in CI it fails the test instead.
pub fn require_tool(test: &str, tool: &str, install: &str, skip_var: &str) -> bool {
    let asked_to_skip = std::env::var(skip_var).as_deref() == Ok("1");
    let missing = !asked_to_skip && !have_tool(tool);
    if !asked_to_skip && !missing {
        return true;
    }
    let why = if asked_to_skip { format!("{skip_var}=1 is set") } else { format!("`{tool}` not found; install it with `{install}`") };
    assert!(!in_ci(), "{test}: {why}; CI never skips a test");
    let line = format!("\nSKIPPED {test}: {why}\n\n");
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
    false
}

/// Every file under `dir` but `manifest.json` and the lock file, relative
/// and sorted.
pub fn outputs(dir: &Path) -> Vec<String> {
    fn walk(root: &Path, d: &Path, out: &mut Vec<String>) {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                if rel != "manifest.json" && !rel.ends_with(".lock") {
                    out.push(rel);
                }
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

/// Fails naming the first file (and, for text, the first line) that differs
/// between two directories; `manifest.json` is not compared.
pub fn assert_identical(reference: &Path, other: &Path, what: &str) {
    let files = outputs(reference);
    assert_eq!(files, outputs(other), "{what}: different sets of output files");
    for f in &files {
        assert_same_file(&reference.join(f), &other.join(f), &format!("{what}: {f}"));
    }
}

/// Fails naming the first line (text) or byte (binary) where two files differ.
pub fn assert_same_file(a: &Path, b: &Path, what: &str) {
    let (x, y) = (std::fs::read(a).unwrap_or_else(|e| panic!("{}: {e}", a.display())), std::fs::read(b).unwrap_or_else(|e| panic!("{}: {e}", b.display())));
    if x == y {
        return;
    }
    if let (Ok(ta), Ok(tb)) = (std::str::from_utf8(&x), std::str::from_utf8(&y)) {
        let (n, (la, lb)) = ta.lines().zip(tb.lines()).enumerate().find(|(_, (p, q))| p != q).unwrap_or((ta.lines().count().min(tb.lines().count()), ("<end>", "<end>")));
        panic!("{what} differs first at line {}:\n  reference: {la}\n  other:     {lb}", n + 1);
    }
    let at = x.iter().zip(&y).position(|(p, q)| p != q).unwrap_or(x.len().min(y.len()));
    panic!("{what} differs first at byte {at}");
}

/// A one-cell study long enough to be interrupted: Sim I priority, seed 4,
/// 150 episodes of 30 steps, no periodic checkpoint (cell directory
/// `cells/sim1_priority-printed-s4`).
pub fn long_study(dir: &Path) -> PathBuf {
    let spec = repro("sim1_priority.ron");
    let text = format!(
        r#"(name: "long", specs: [{spec:?}], seeds: [4], variants: [(name: "printed")],
            set: ["episode.steps=30", "episode.checkpoint_every=0", "learner.batch_size=32", "learner.buffer_capacity=500", "eval.episodes=2", "eval.steps=Some(30)"],
            scale: Some((episodes: Some(150), warmup: Some(64))))"#,
    );
    let p = dir.join("long.ron");
    std::fs::write(&p, text).unwrap();
    p
}

/// Copies the directory `from` to `to`, recursively.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}
