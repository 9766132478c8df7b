//! Studies on this machine: cell expansion from the command line, idempotent
//! cells, an interrupted cell resumed to identical bytes, and an aggregate
//! whose bytes do not depend on how the cells were scheduled (`--jobs 1`
//! vs `--jobs 2`). The Slurm array is tested in `tests/slurm.rs`.

mod common;

use common::{bin, long_study, ok, stderr, tmp};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn smoke() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/studies/smoke.ron")
}

fn study(args: &[&std::ffi::OsStr]) -> std::process::Output {
    bin().args(["study", "--allow-dirty"]).args(args).output().unwrap()
}

#[test]
fn list_prints_one_line_per_cell_in_a_stable_order() {
    let out = ok(study(&[smoke().as_os_str(), "--list".as_ref()]));
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 8, "2 specs x 2 variants x 2 seeds:\n{out}");
    assert!(lines[0].trim_start().starts_with("0  sim1_priority-step_gate-s1"), "{out}");
    assert!(lines[7].trim_start().starts_with("7  sim1_no_priority-episode_gate-s2"), "{out}");
    let o = study(&[smoke().as_os_str(), "--out".as_ref(), "/nonexistent".as_ref(), "--cell".as_ref(), "8".as_ref()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no cell 8"), "{}", stderr(&o));
}

#[test]
fn the_aggregate_does_not_depend_on_the_schedule_and_cells_are_idempotent() {
    let d = tmp("study-schedule");
    let (one, two) = (d.join("jobs1"), d.join("jobs2"));
    for (out, jobs) in [(&one, "1"), (&two, "2")] {
        let o = study(&[smoke().as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), jobs.as_ref()]);
        assert!(o.status.success(), "--jobs {jobs}: {}", stderr(&o));
        assert_eq!(stderr(&o).matches("done in").count(), 8, "every cell ran once: {}", stderr(&o));
        ok(study(&[smoke().as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]));
    }
    common::assert_identical(&one.join("aggregate"), &two.join("aggregate"), "aggregate of --jobs 2 vs --jobs 1");
    for f in ["cells.csv", "evals.csv", "variants.csv", "variants.md", "training_sim1_priority.png", "training_sim1_no_priority.png"] {
        assert!(one.join("aggregate").join(f).is_file(), "aggregate/{f}");
    }
    // A finished study is not started again.
    let o = study(&[smoke().as_os_str(), "--out".as_ref(), one.as_os_str(), "--jobs".as_ref(), "2".as_ref()]);
    assert!(o.status.success() && stderr(&o).matches("already finished").count() == 8 && !stderr(&o).contains("done in"), "{}", stderr(&o));
    // A finished cell is skipped and keeps its bytes.
    let cell = one.join("cells/sim1_priority-step_gate-s2");
    let before = std::fs::read(cell.join("episodes.csv")).unwrap();
    let out = ok(study(&[smoke().as_os_str(), "--out".as_ref(), one.as_os_str(), "--cell".as_ref(), "1".as_ref()]));
    assert!(out.contains("already finished"), "{out}");
    assert_eq!(std::fs::read(cell.join("episodes.csv")).unwrap(), before);
    // A missing cell makes the aggregate refuse, naming it.
    std::fs::remove_dir_all(&cell).unwrap();
    let o = study(&[smoke().as_os_str(), "--out".as_ref(), one.as_os_str(), "--aggregate".as_ref()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("cell 1 (sim1_priority-step_gate-s2): not started"), "{}", stderr(&o));
    // Running it again fills the gap with the same bytes.
    ok(study(&[smoke().as_os_str(), "--out".as_ref(), one.as_os_str(), "--cell".as_ref(), "1".as_ref()]));
    assert_eq!(std::fs::read(cell.join("episodes.csv")).unwrap(), before);
}

/// Runs the long study's cell, sends `signal` a few episodes in, and checks
/// that it checkpoints, exits 3, logs plain progress lines, and resumes to
/// the bytes of `reference` (an uninterrupted run of the same cell).
fn interrupt_and_resume(file: &Path, reference: &Path, out: &Path, signal: &str) {
    let child = bin().args(["study", "--allow-dirty"]).arg(file).arg("--out").arg(out).args(["--cell", "0"]).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let log = out.join("cells/sim1_priority-printed-s4/episodes.csv.partial");
    let t0 = Instant::now();
    while std::fs::metadata(&log).map(|m| m.len() < 2_000).unwrap_or(true) && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "SIG{signal}: checkpoint and exit 3: {err}");
    assert!(err.contains("interrupted after episode") && err.contains("--resume"), "{err}");
    // stderr is a pipe, not a terminal: plain progress lines, not a bar.
    assert!(err.lines().any(|l| l.starts_with("episode ") && l.contains("env-steps/s") && l.contains("ETA")), "no progress line: {err}");
    assert!(out.join("cells/sim1_priority-printed-s4/checkpoints/latest.ckpt").is_file());
    let again = ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--cell".as_ref(), "0".as_ref()]));
    assert!(again.contains("resumed and finished"), "{again}");
    common::assert_identical(&reference.join("cells/sim1_priority-printed-s4"), &out.join("cells/sim1_priority-printed-s4"), &format!("cell resumed after SIG{signal}"));
}

#[test]
fn a_cell_stopped_by_sigterm_or_sighup_exits_3_and_resumes_to_identical_bytes() {
    let d = tmp("study-sigterm");
    let file = long_study(&d);
    let reference = d.join("reference");
    ok(study(&[file.as_os_str(), "--out".as_ref(), reference.as_os_str(), "--cell".as_ref(), "0".as_ref()]));
    interrupt_and_resume(&file, &reference, &d.join("term"), "TERM");
    interrupt_and_resume(&file, &reference, &d.join("hup"), "HUP");
}

#[test]
fn a_second_writer_on_a_running_cell_is_refused() {
    let d = tmp("study-lock");
    let file = long_study(&d);
    let out = d.join("out");
    let mut child = bin().args(["study", "--allow-dirty"]).arg(&file).arg("--out").arg(&out).args(["--cell", "0"]).spawn().unwrap();
    let log = out.join("cells/sim1_priority-printed-s4/episodes.csv.partial");
    let t0 = Instant::now();
    while !log.exists() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let o = bin().arg("train").arg("--resume").arg(out.join("cells/sim1_priority-printed-s4")).output().unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("in use by another encircle process"), "{}", stderr(&o));
}

/// The stage record of `manifest.json` in `cell`.
fn stage_commit(cell: &Path, stage: &str) -> String {
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(cell.join("manifest.json")).unwrap()).unwrap();
    m["stages"][stage]["git_commit"].as_str().unwrap().to_string()
}

#[test]
fn a_cell_refuses_a_dirty_build_unless_allowed_and_the_manifest_records_the_commit() {
    let d = tmp("study-provenance");
    let out = d.join("out");
    let dirty = "0123456789abcdef0123456789abcdef01234567-dirty";
    let run = |commit: &str, allow: bool| {
        let mut c = bin();
        c.env("ENCIRCLE_FAKE_BUILD_COMMIT", commit).arg("study").arg(smoke()).arg("--out").arg(&out).args(["--cell", "0"]);
        if allow {
            c.arg("--allow-dirty");
        }
        c.output().unwrap()
    };
    // Refused before anything is written, for a cell, a local study and Slurm.
    for (commit, why) in [(dirty, "uncommitted changes"), ("unknown", "outside a git checkout")] {
        let o = run(commit, false);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(why) && stderr(&o).contains("--allow-dirty"), "{}", stderr(&o));
        assert!(!out.join("cells").exists(), "a refused cell writes nothing");
    }
    for action in [vec!["--jobs", "1"], vec!["--emit-slurm", "x.sbatch"]] {
        let o = bin().env("ENCIRCLE_FAKE_BUILD_COMMIT", dirty).arg("study").arg(smoke()).arg("--out").arg(&out).args(&action).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{action:?}: {}", stderr(&o));
    }
    assert!(!out.exists(), "nothing written by the refused runs");
    // Allowed, the cell runs and every stage records the dirty commit.
    ok(run(dirty, true));
    let cell = out.join("cells/sim1_priority-step_gate-s1");
    assert_eq!(stage_commit(&cell, "train"), dirty);
    assert_eq!(stage_commit(&cell, "eval_train"), dirty);
    // A clean build needs no flag.
    let clean = d.join("clean");
    let o = bin().env("ENCIRCLE_FAKE_BUILD_COMMIT", "0123456789abcdef0123456789abcdef01234567").arg("study").arg(smoke()).arg("--out").arg(&clean).args(["--cell", "0"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stage_commit(&clean.join("cells/sim1_priority-step_gate-s1"), "train"), "0123456789abcdef0123456789abcdef01234567");
    common::assert_same_file(&cell.join("episodes.csv"), &clean.join("cells/sim1_priority-step_gate-s1/episodes.csv"), "the commit changes no result");
}

#[test]
fn jobs_beyond_the_cells_to_run_are_capped_and_said_so() {
    let d = tmp("study-jobs-cap");
    let file = d.join("one.ron");
    let text = format!(
        r#"(name: "one", specs: [{:?}], seeds: [3], variants: [(name: "printed")],
            set: ["episode.steps=30", "learner.batch_size=32", "learner.buffer_capacity=500", "eval.episodes=2", "eval.steps=Some(30)"],
            scale: Some((episodes: Some(3), warmup: Some(64))))"#,
        common::repro("sim1_priority.ron")
    );
    std::fs::write(&file, text).unwrap();
    let out = d.join("out");
    let o = study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), "1000".as_ref()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("--jobs 1000 capped at 1, the cells to run") && stderr(&o).contains("1 cells, 1 at a time"), "{}", stderr(&o));
    // Nothing left to run: nothing to cap.
    let o = study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), "1000".as_ref()]);
    assert!(o.status.success() && stderr(&o).contains("already finished") && !stderr(&o).contains("capped"), "{}", stderr(&o));
}
