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
    // The aggregate calls a running cell running, not interrupted.
    let o = study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]);
    assert!(stderr(&o).contains("cell 0 (sim1_priority-printed-s4): running now"), "{}", stderr(&o));
    assert!(Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "SIG{signal}: checkpoint and exit 3: {err}");
    // The message names the command that resumes the cell and evaluates it too.
    assert!(err.contains("interrupted after episode") && err.contains("continue with: encircle study") && err.contains("--cell 0") && !err.contains("train --resume"), "{err}");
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

/// A study of one tiny cell, `sim1_priority-printed-s3` (`batch` is its
/// learner.batch_size, to edit the study).
fn one_cell_study(dir: &Path, batch: usize) -> PathBuf {
    let file = dir.join("one.ron");
    let text = format!(
        r#"(name: "one", specs: [{:?}], seeds: [3], variants: [(name: "printed")],
            set: ["episode.steps=30", "learner.batch_size={batch}", "learner.buffer_capacity=500", "eval.episodes=2", "eval.steps=Some(30)"],
            scale: Some((episodes: Some(3), warmup: Some(64))))"#,
        common::repro("sim1_priority.ron")
    );
    std::fs::write(&file, text).unwrap();
    file
}

#[test]
fn jobs_beyond_the_cells_to_run_are_capped_and_said_so() {
    let d = tmp("study-jobs-cap");
    let file = one_cell_study(&d, 32);
    let out = d.join("out");
    let o = study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), "1000".as_ref()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("--jobs 1000 capped at 1, the cells to run") && stderr(&o).contains("1 cells, 1 at a time"), "{}", stderr(&o));
    // Nothing left to run: nothing to cap.
    let o = study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), "1000".as_ref()]);
    assert!(o.status.success() && stderr(&o).contains("already finished") && !stderr(&o).contains("capped"), "{}", stderr(&o));
}

#[test]
fn the_aggregate_refuses_a_cell_of_another_spec_or_with_a_changed_file_naming_it() {
    let d = tmp("study-aggregate-refusals");
    let file = one_cell_study(&d, 32);
    let out = d.join("out");
    ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--cell".as_ref(), "0".as_ref()]));
    let refused = |args: &[&str], why: &str| {
        let mut a: Vec<&std::ffi::OsStr> = vec![file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()];
        a.extend(args.iter().map(|s| std::ffi::OsStr::new(*s)));
        let o = study(&a);
        assert_eq!(o.status.code(), Some(1), "{why}: {}", stderr(&o));
        assert!(stderr(&o).contains("cell 0 (sim1_priority-printed-s3)") && stderr(&o).contains(why), "{}", stderr(&o));
        assert!(!out.join("aggregate").exists(), "a refused aggregate writes nothing");
    };
    // The cell trained 3 episodes; --paper-scale resolves it to the spec's own length.
    refused(&["--paper-scale"], "run under another spec");
    // The study file edited after the cell ran.
    one_cell_study(&d, 16);
    refused(&[], "run under another spec");
    one_cell_study(&d, 32);
    // A file changed after its stage recorded it.
    let eval = out.join("cells/sim1_priority-printed-s3/eval_train.csv");
    let good = std::fs::read(&eval).unwrap();
    std::fs::write(&eval, String::from_utf8(good.clone()).unwrap().replacen("learned,", "learned ,", 1)).unwrap();
    refused(&[], "eval_train.csv does not match the sha256 its manifest records");
    std::fs::write(&eval, good).unwrap();
    // A recorded file the aggregate does not read: the cell is still not what its manifest says.
    let episodes = out.join("cells/sim1_priority-printed-s3/eval_train_episodes.csv");
    let good = std::fs::read(&episodes).unwrap();
    std::fs::write(&episodes, String::from_utf8(good.clone()).unwrap().replacen("learned,", "learned ,", 1)).unwrap();
    refused(&[], "eval_train_episodes.csv does not match the sha256 its manifest records");
    // Gone altogether, its evaluation is not finished.
    std::fs::remove_file(&episodes).unwrap();
    refused(&[], "trained, evaluation missing");
    std::fs::write(&episodes, good).unwrap();
    ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]));
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_cell_whose_eval_failed_is_not_finished_keeps_nothing_of_it_and_reruns_to_identical_bytes() {
    let d = tmp("study-eval-fault");
    let reference = d.join("reference");
    ok(study(&[smoke().as_os_str(), "--out".as_ref(), reference.as_os_str(), "--cell".as_ref(), "0".as_ref()]));
    let name = "cells/sim1_priority-step_gate-s1";
    // An error (as a full disk gives it) and an abort, after 3 evaluation episodes.
    for fault in ["fail-eval:3", "in-eval:3"] {
        let out = d.join(fault.replace(':', "-"));
        let o = bin().env("ENCIRCLE_FAULT", fault).args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&out).args(["--cell", "0"]).output().unwrap();
        assert!(!o.status.success(), "{fault}: the fault must stop the eval");
        let cell = out.join(name);
        let evals: Vec<String> = common::outputs(&cell).into_iter().filter(|f| f.starts_with("eval_") || f.starts_with("trajectory_")).collect();
        assert!(evals.iter().all(|f| f.ends_with(".partial")), "{fault}: no evaluation file under its final name: {evals:?}");
        if fault.starts_with("fail") {
            assert!(evals.is_empty(), "{fault}: a failed eval removes its partial files: {evals:?}");
        }
        // A stray eval_train.csv does not make the cell finished: only the manifest's stage does.
        std::fs::copy(reference.join(name).join("eval_train.csv"), cell.join("eval_train.csv")).unwrap();
        let o = study(&[smoke().as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]);
        assert!(stderr(&o).contains("cell 0 (sim1_priority-step_gate-s1): trained, evaluation missing"), "{fault}: {}", stderr(&o));
        let again = ok(study(&[smoke().as_os_str(), "--out".as_ref(), out.as_os_str(), "--cell".as_ref(), "0".as_ref()]));
        assert!(again.contains("finished") && !again.contains("already finished"), "{fault}: {again}");
        common::assert_identical(&reference.join(name), &cell, fault);
    }
}

/// The two cells of [`two_long_cells`].
const LONG_CELLS: [&str; 2] = ["sim1_priority-printed-s4", "sim1_priority-printed-s5"];

/// [`long_study`] with seeds 4 and 5: two cells to run side by side.
fn two_long_cells(dir: &Path) -> PathBuf {
    let file = long_study(dir);
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains("seeds: [4]"), "test setup: long_study changed");
    std::fs::write(&file, text.replace("seeds: [4]", "seeds: [4, 5]")).unwrap();
    file
}

/// Starts `study --jobs 2` and returns once both cells are a few episodes in.
fn start_jobs(file: &Path, out: &Path) -> std::process::Child {
    let child = bin().args(["study", "--allow-dirty"]).arg(file).arg("--out").arg(out).args(["--jobs", "2"]).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    for c in LONG_CELLS {
        let log = out.join("cells").join(c).join("episodes.csv.partial");
        while std::fs::metadata(&log).map(|m| m.len() < 2_000).unwrap_or(true) && t0.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    child
}

/// Waits until no process holds `cell`'s run lock (its writer has exited).
fn wait_until_unlocked(cell: &Path) -> bool {
    let t0 = Instant::now();
    let f = std::fs::File::options().write(true).open(cell.join(".lock")).unwrap();
    while t0.elapsed() < Duration::from_secs(60) {
        if f.try_lock().is_ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

#[test]
fn a_signal_to_the_jobs_parent_reaches_every_cell_and_the_parent_exits_3() {
    let d = tmp("study-parent-signals");
    let file = two_long_cells(&d);
    let reference = d.join("reference");
    ok(study(&[file.as_os_str(), "--out".as_ref(), reference.as_os_str(), "--jobs".as_ref(), "2".as_ref()]));
    for signal in ["TERM", "HUP", "INT"] {
        let out = d.join(signal);
        let child = start_jobs(&file, &out);
        assert!(Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap().success());
        let o = child.wait_with_output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(3), "SIG{signal} to the parent: {err}");
        assert!(err.contains("study interrupted: 2 cells stopped with a checkpoint") && err.contains("--jobs 2"), "{err}");
        for c in LONG_CELLS {
            assert!(out.join("cells").join(c).join("checkpoints/latest.ckpt").is_file(), "SIG{signal}: {c} checkpointed");
        }
        ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), "2".as_ref()]));
        for c in LONG_CELLS {
            common::assert_identical(&reference.join("cells").join(c), &out.join("cells").join(c), &format!("{c} after SIG{signal} to the parent"));
        }
    }
}

#[test]
fn a_killed_jobs_parent_takes_its_cells_with_it_and_a_second_parent_is_refused() {
    let d = tmp("study-parent-kill");
    let file = two_long_cells(&d);
    let out = d.join("out");
    let mut parent = start_jobs(&file, &out);
    let o = study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), "2".as_ref()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("in use by another encircle process (an `encircle study --jobs` running its cells)"), "{}", stderr(&o));
    // SIGKILL: the parent cannot pass anything on; the kernel sends each cell SIGTERM.
    parent.kill().unwrap();
    parent.wait().unwrap();
    for c in LONG_CELLS {
        let cell = out.join("cells").join(c);
        assert!(wait_until_unlocked(&cell), "{c} still runs after its parent was killed");
        assert!(cell.join("checkpoints/latest.ckpt").is_file(), "{c} checkpointed on the way out");
    }
    let err = stderr(&bin().args(["study", "--allow-dirty"]).arg(&file).arg("--out").arg(&out).args(["--jobs", "2"]).output().unwrap());
    assert_eq!(err.matches("done in").count(), 2, "both cells resume and finish: {err}");
}

/// [`one_cell_study`] with the study's evaluation plan `eval` (a RON
/// `EvalPlan`).
fn one_cell_study_with_plan(dir: &Path, eval: &str) -> PathBuf {
    let file = one_cell_study(dir, 32);
    let text = std::fs::read_to_string(&file).unwrap().replace("scale: Some(", &format!("eval: {eval}, scale: Some("));
    std::fs::write(&file, text).unwrap();
    file
}

/// Evaluation plans are data: an empty plan is bad input before anything
/// is written; a cell records the plan it was evaluated under, and a plan
/// changed after the cell finished is refused by the aggregate, naming the
/// cell, until running the cell again re-evaluates it.
#[test]
fn a_changed_evaluation_plan_is_refused_by_the_aggregate_and_re_evaluated_by_the_cell() {
    let d = tmp("study-eval-plan");
    let out = d.join("out");
    let file = one_cell_study_with_plan(&d, "(episodes: Some(0))");
    for action in [&["--cell", "0"][..], &["--jobs", "1"], &["--aggregate"]] {
        let mut a: Vec<&std::ffi::OsStr> = vec![file.as_os_str(), "--out".as_ref(), out.as_os_str()];
        a.extend(action.iter().map(|s| std::ffi::OsStr::new(*s)));
        let o = study(&a);
        assert_eq!(o.status.code(), Some(2), "{action:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("one.ron") && stderr(&o).contains("eval.episodes") && stderr(&o).contains("Some(0)"), "{action:?}: {}", stderr(&o));
        assert!(!out.exists(), "{action:?}: a refused plan writes nothing");
    }
    let file = one_cell_study_with_plan(&d, "(episodes: Some(2))");
    ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--cell".as_ref(), "0".as_ref()]));
    ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]));
    let cell = out.join("cells/sim1_priority-printed-s3");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(cell.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["stages"]["eval_train"]["eval_episodes"], 2, "the manifest records the plan");
    let log = std::fs::read(cell.join("episodes.csv")).unwrap();
    // The plan edited after the cell ran: 2 -> 5 episodes.
    let file = one_cell_study_with_plan(&d, "(episodes: Some(5))");
    let o = study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("cell 0 (sim1_priority-printed-s3): eval_train ran 2 episodes, the study's plan is 5"), "{}", stderr(&o));
    // Run again, the cell is re-evaluated (not retrained) under the new plan.
    let again = ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--jobs".as_ref(), "1".as_ref()]));
    assert!(!again.contains("already finished"), "{again}");
    assert_eq!(std::fs::read(cell.join("episodes.csv")).unwrap(), log, "the training is kept");
    let per_episode = std::fs::read_to_string(cell.join("eval_train_episodes.csv")).unwrap();
    assert_eq!(per_episode.lines().count(), 1 + 3 * 5, "three controllers x 5 episodes");
    ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]));
}

/// Signals are handled from the first line of `main`: a SIGTERM early in a
/// cell's run (its start-up, or an allocation that only evaluates) stops it
/// at a safe point with exit 3, never by the signal (exit 143), and the
/// same command finishes the cell.
#[cfg(feature = "fault-injection")]
#[test]
fn a_signal_early_in_a_cell_or_during_its_evaluation_stops_it_with_exit_3() {
    let d = tmp("study-early-signal");
    let out = d.join("out");
    // A long evaluation: 1000 episodes per controller.
    let file = one_cell_study_with_plan(&d, "(episodes: Some(1000))");
    let signalled = |after: Duration| {
        let child = bin().args(["study", "--allow-dirty"]).arg(&file).arg("--out").arg(&out).args(["--cell", "0"]).stderr(std::process::Stdio::piped()).spawn().unwrap();
        std::thread::sleep(after);
        assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
        child.wait_with_output().unwrap()
    };
    let o = signalled(Duration::from_millis(100));
    assert_eq!(o.status.code(), Some(3), "SIGTERM 0.1 s into a fresh cell: {:?} {}", o.status, stderr(&o));
    // Trained (its evaluation failed once), evaluating only: the signal
    // drops the unfinished evaluation.
    let cell = out.join("cells/sim1_priority-printed-s3");
    let o = bin().env("ENCIRCLE_FAULT", "fail-eval:1").args(["study", "--allow-dirty"]).arg(&file).arg("--out").arg(&out).args(["--cell", "0"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(cell.join("policies").is_dir());
    let o = signalled(Duration::from_millis(100));
    assert_eq!(o.status.code(), Some(3), "SIGTERM 0.1 s into an evaluation-only run: {:?} {}", o.status, stderr(&o));
    assert!(stderr(&o).contains("interrupted by a signal"), "{}", stderr(&o));
    assert!(common::outputs(&cell).iter().all(|f| !f.contains(".partial")), "the unfinished evaluation is dropped: {:?}", common::outputs(&cell));
    ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--cell".as_ref(), "0".as_ref()]));
    ok(study(&[file.as_os_str(), "--out".as_ref(), out.as_os_str(), "--aggregate".as_ref()]));
}
