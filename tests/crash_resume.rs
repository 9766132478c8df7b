//! Crash-safe training: a run killed at any point (between episodes, during
//! a checkpoint write, or by a real SIGKILL at an arbitrary moment) and
//! resumed with `encircle train --resume` ends with the same bytes as a run
//! that was never interrupted; damaged checkpoints are refused by name.
//!
//! The faults are injected through `ENCIRCLE_FAULT`, which only a binary
//! built with the `fault-injection` feature reads (`make test` enables it).

#![cfg_attr(not(feature = "fault-injection"), allow(dead_code, unused_imports))]

mod common;

use common::{bin, stderr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

#[cfg(not(feature = "fault-injection"))]
#[test]
fn crash_tests_need_the_fault_injection_feature() {
    panic!("the crash/resume tests need `--features fault-injection`; run them with `make test`");
}

fn tmp(name: &str) -> PathBuf {
    common::tmp(&format!("crash-{name}"))
}

/// Sim III (five learners, AllActions critic) at smoke scale, `episodes`
/// episodes of 30 steps with a checkpoint every `every`.
fn spec_with(dir: &Path, seed: u64, episodes: usize, every: usize) -> PathBuf {
    spec_of(dir, seed, episodes, every, "Ddpg")
}

/// [`spec_with`] with `learner.algorithm: algorithm`.
fn spec_of(dir: &Path, seed: u64, episodes: usize, every: usize, algorithm: &str) -> PathBuf {
    let episode = format!(
        "episode: (episodes: {episodes}, steps: 30, checkpoint_every: {every}), learner: (algorithm: {algorithm}, warmup: Some(64), batch_size: 32, buffer_capacity: 200, critic_input: AllActions)"
    );
    let seed_line = format!("seed: {seed},");
    let edits = [("episode: (episodes: 60000, steps: 60)", episode.as_str()), ("seed: 3,", seed_line.as_str())];
    let name = format!("spec_{seed}_{episodes}_{every}_{}.ron", algorithm.split('(').next().unwrap_or(algorithm));
    common::edited_spec("sim3_escaping.ron", &edits, dir, &name)
}

/// 12 episodes, a checkpoint every 2.
fn tiny_spec(dir: &Path, seed: u64) -> PathBuf {
    spec_with(dir, seed, 12, 2)
}

fn train(spec: &Path, out: &Path, fault: Option<&str>, threads: &str) -> Output {
    let mut c = bin();
    c.arg("train").arg(spec).arg("--out").arg(out).args(["--threads", threads]);
    if let Some(f) = fault {
        c.env("ENCIRCLE_FAULT", f);
    }
    c.output().unwrap()
}

fn resume(out: &Path, fault: Option<&str>, threads: &str) -> Output {
    let mut c = bin();
    c.arg("train").arg("--resume").arg(out).args(["--threads", threads]);
    if let Some(f) = fault {
        c.env("ENCIRCLE_FAULT", f);
    }
    c.output().unwrap()
}

const OUTPUTS: [&str; 7] = [
    "spec.ron",
    "episodes.csv",
    "policies/robot_0.bin",
    "policies/robot_1.bin",
    "policies/robot_2.bin",
    "policies/robot_3.bin",
    "policies/target.bin",
];

fn assert_same_outputs(reference: &Path, run: &Path, what: &str) {
    for f in OUTPUTS {
        let a = std::fs::read(reference.join(f)).unwrap_or_else(|e| panic!("{}: {e}", reference.join(f).display()));
        let b = std::fs::read(run.join(f)).unwrap_or_else(|e| panic!("{what}: {}: {e}", run.join(f).display()));
        assert!(a == b, "{what}: {f} differs from the uninterrupted run");
    }
    assert!(!run.join("checkpoints").exists(), "{what}: checkpoints are removed when the run completes");
}

#[cfg(feature = "fault-injection")]
#[test]
fn killed_runs_resume_to_identical_bytes() {
    let d = tmp("resume");
    let spec = tiny_spec(&d, 3);
    let reference = d.join("reference");
    let o = train(&spec, &reference, None, "1");
    assert!(o.status.success(), "{}", stderr(&o));

    // Killed after episode 5 (checkpoint of episode 4 stands): resume.
    // Killed halfway through writing the checkpoint of episode 6 (the one of
    // episode 4 stays valid): resume. Each resume may itself be killed.
    let cases: [(&str, &[&str]); 4] = [
        ("after-5", &["after-episode:5"]),
        ("in-ckpt-6", &["in-checkpoint:6"]),
        ("twice", &["after-episode:3", "after-episode:9"]),
        ("ckpt-then-episode", &["in-checkpoint:4", "after-episode:11"]),
    ];
    for (name, faults) in cases {
        let out = d.join(name);
        let first = train(&spec, &out, Some(faults[0]), "2");
        assert!(!first.status.success(), "{name}: the fault must kill the run");
        assert!(!out.join("episodes.csv").exists(), "{name}: a killed run has no final episodes.csv");
        for f in &faults[1..] {
            let o = resume(&out, Some(f), "1");
            assert!(!o.status.success(), "{name}: the second fault must kill the resumed run");
        }
        let o = resume(&out, None, "2");
        assert!(o.status.success(), "{name}: resume failed: {}", stderr(&o));
        assert_same_outputs(&reference, &out, name);
    }
}

/// TD3 (twin critics, smoothing stream, delay counter) is as resumable and
/// as thread-count independent as DDPG: killed on 2 threads after episode
/// 5 and in the checkpoint of episode 8, resumed on 1 and 2, it ends with
/// the bytes of an uninterrupted one-thread run.
#[cfg(feature = "fault-injection")]
#[test]
fn a_killed_td3_run_resumes_to_identical_bytes() {
    let d = tmp("td3");
    let spec = spec_of(&d, 3, 12, 2, "Td3((policy_delay: 3))");
    let reference = d.join("reference");
    let o = train(&spec, &reference, None, "1");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(&std::fs::read(reference.join("policies/robot_0.bin")).unwrap()[..8], b"ENCTD3_1", "a TD3 run");
    let out = d.join("killed");
    assert!(!train(&spec, &out, Some("after-episode:5"), "2").status.success());
    assert!(!resume(&out, Some("in-checkpoint:8"), "1").status.success());
    let o = resume(&out, None, "2");
    assert!(o.status.success(), "resume failed: {}", stderr(&o));
    assert_same_outputs(&reference, &out, "TD3");
    common::assert_same_file(&reference.join("learner_diagnostics.csv"), &out.join("learner_diagnostics.csv"), "TD3 diagnostics");
}

/// A learned target with a learner of its own (TD3 on narrower networks
/// beside the robots' DDPG): its state goes through a checkpoint like the
/// robots', so a run killed on 2 threads and resumed on 1 ends with the
/// bytes of an uninterrupted run, and its policies load for evaluation.
#[cfg(feature = "fault-injection")]
#[test]
fn a_killed_run_with_a_target_learner_of_its_own_resumes_to_identical_bytes() {
    let d = tmp("target-learner");
    let learner = "learner: (warmup: Some(64), batch_size: 32, buffer_capacity: 200)";
    let own = format!("{learner}, target_learner: Some((algorithm: Td3(()), hidden: [16, 16], warmup: Some(96), batch_size: 16, buffer_capacity: 300))");
    let episode = format!("episode: (episodes: 12, steps: 30, checkpoint_every: 2), {own}");
    let spec = common::edited_spec("sim3_escaping.ron", &[("episode: (episodes: 60000, steps: 60)", episode.as_str())], &d, "own_target.ron");
    let reference = d.join("reference");
    let o = train(&spec, &reference, None, "1");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(&std::fs::read(reference.join("policies/target.bin")).unwrap()[..8], b"ENCTD3_1", "the target's own algorithm");
    assert_eq!(&std::fs::read(reference.join("policies/robot_0.bin")).unwrap()[..8], b"ENCDDPG1", "the robots' DDPG");
    let out = d.join("killed");
    assert!(!train(&spec, &out, Some("after-episode:5"), "2").status.success());
    let o = resume(&out, None, "1");
    assert!(o.status.success(), "resume failed: {}", stderr(&o));
    assert_same_outputs(&reference, &out, "target learner of its own");
    common::assert_same_file(&reference.join("learner_diagnostics.csv"), &out.join("learner_diagnostics.csv"), "diagnostics");
    let o = bin().arg("eval").arg(&out).output().unwrap();
    assert!(o.status.success(), "eval: {}", stderr(&o));
}

/// Sim I, 12 episodes of 30 steps with a checkpoint every 2, with
/// `learner.critic_input: critic_input`.
fn sim1_spec(dir: &Path, critic_input: &str) -> PathBuf {
    let edits = [
        ("episode: (episodes: 40000, steps: 60)", "episode: (episodes: 12, steps: 30, checkpoint_every: 2)"),
        ("seed: 1,", &format!("seed: 1, learner: (warmup: Some(64), batch_size: 32, buffer_capacity: 200, critic_input: {critic_input}),")),
    ];
    common::edited_spec("sim1_priority.ron", &edits, dir, &format!("sim1_{critic_input}.ron"))
}

/// `ckpt` rewritten as checkpoint format 2 (the version field, and the
/// trailing sha256 recomputed so only the version speaks).
fn as_format_2(ckpt: &Path) {
    use sha2::{Digest, Sha256};
    let b = std::fs::read(ckpt).unwrap();
    let mut body = b[..b.len() - 32].to_vec();
    assert_eq!(u64::from_le_bytes(body[8..16].try_into().unwrap()), 3, "test setup: this encircle writes format 3");
    body[8..16].copy_from_slice(&2u64.to_le_bytes());
    let digest = Sha256::digest(&body);
    body.extend_from_slice(&digest);
    std::fs::write(ckpt, body).unwrap();
}

/// The centralised critic (MADDPG) of Sim I: its replay rows carry the
/// other robots' next observations through a checkpoint, so a run killed
/// on 2 threads and resumed on 1 and 2 ends with the bytes of an
/// uninterrupted one-thread run. A format-2 checkpoint (no such column) of
/// this run is refused naming the file; one of an independent-critic run,
/// whose bytes format 3 did not change, still resumes.
#[cfg(feature = "fault-injection")]
#[test]
fn a_killed_all_actions_sim1_run_resumes_to_identical_bytes() {
    let d = tmp("all-actions");
    let spec = sim1_spec(&d, "AllActions");
    let reference = d.join("reference");
    let o = train(&spec, &reference, None, "1");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.join("killed");
    assert!(!train(&spec, &out, Some("after-episode:5"), "2").status.success());
    assert!(!resume(&out, Some("in-checkpoint:8"), "1").status.success());
    let o = resume(&out, None, "2");
    assert!(o.status.success(), "resume failed: {}", stderr(&o));
    for f in ["spec.ron", "episodes.csv", "learner_diagnostics.csv", "policies/robot_0.bin", "policies/robot_1.bin", "policies/robot_2.bin"] {
        common::assert_same_file(&reference.join(f), &out.join(f), "AllActions resumed");
    }
    // Format 2 of an AllActions run: refused by name.
    let old = d.join("old");
    assert!(!train(&spec, &old, Some("after-episode:5"), "1").status.success());
    as_format_2(&old.join("checkpoints/latest.ckpt"));
    let o = resume(&old, None, "1");
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("latest.ckpt") && e.contains("format version 2") && e.contains("AllActions") && e.contains("--force"), "{e}");
    // Format 2 of an OwnAction run: resumes to the uninterrupted bytes.
    let own = sim1_spec(&d, "OwnAction");
    let own_ref = d.join("own-reference");
    assert!(train(&own, &own_ref, None, "1").status.success());
    let own_old = d.join("own-old");
    assert!(!train(&own, &own_old, Some("after-episode:5"), "1").status.success());
    as_format_2(&own_old.join("checkpoints/latest.ckpt"));
    let o = resume(&own_old, None, "1");
    assert!(o.status.success(), "a format-2 OwnAction checkpoint resumes: {}", stderr(&o));
    for f in ["episodes.csv", "policies/robot_0.bin", "policies/robot_2.bin"] {
        common::assert_same_file(&own_ref.join(f), &own_old.join(f), "OwnAction from format 2");
    }
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_real_sigkill_at_an_arbitrary_moment_resumes_to_identical_bytes() {
    let d = tmp("sigkill");
    // 150 episodes with a checkpoint every 2: the kill lands soon after the
    // first checkpoint, long before the end.
    let spec = spec_with(&d, 3, 150, 2);
    let reference = d.join("reference");
    assert!(train(&spec, &reference, None, "1").status.success());
    let out = d.join("killed");
    let mut child = bin().arg("train").arg(&spec).arg("--out").arg(&out).args(["--threads", "2"]).spawn().unwrap();
    // Wait for the first checkpoint, then SIGKILL wherever the run is.
    let t0 = Instant::now();
    while !out.join("checkpoints/latest.ckpt").exists() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run finished before the SIGKILL landed, so the resume path was not tested");
    assert!(out.join("checkpoints/latest.ckpt").exists() && !out.join("episodes.csv").exists(), "killed mid-run, with a checkpoint");
    let o = resume(&out, None, "1");
    assert!(o.status.success(), "resume after SIGKILL failed: {}", stderr(&o));
    assert_same_outputs(&reference, &out, "SIGKILL");
}

#[cfg(feature = "fault-injection")]
#[test]
fn refuses_to_overwrite_or_to_resume_nothing() {
    let d = tmp("refuse");
    let spec = tiny_spec(&d, 3);
    let out = d.join("run");
    assert!(train(&spec, &out, None, "1").status.success());
    let before = std::fs::read(out.join("episodes.csv")).unwrap();
    let o = train(&spec, &out, None, "1");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(out.join("episodes.csv")).unwrap(), before, "a refused run leaves the old one alone");
    let o = resume(&out, None, "1");
    assert!(!o.status.success() && stderr(&o).contains("finished run"), "{}", stderr(&o));
    // Killed before its first checkpoint: nothing to resume, and --force starts over.
    let early = d.join("early");
    assert!(!train(&spec, &early, Some("after-episode:1"), "1").status.success());
    let o = resume(&early, None, "1");
    assert!(!o.status.success() && stderr(&o).contains("no checkpoint"), "{}", stderr(&o));
    let o = bin().arg("train").arg(&spec).arg("--out").arg(&early).arg("--force").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(early.join("episodes.csv")).unwrap(), before);
    // --force deletes what the old run wrote (its manifest records it), not
    // the user's own figures and tables beside it.
    assert!(bin().arg("eval").arg(&out).args(["--episodes", "1"]).output().unwrap().status.success());
    std::fs::write(out.join("my_figure.png"), b"mine").unwrap();
    std::fs::write(out.join("eval_mine.csv"), b"mine").unwrap();
    let o = bin().arg("train").arg(&spec).arg("--out").arg(&out).arg("--force").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("eval_train.csv").exists(), "the old run's evaluation goes with it");
    assert_eq!((std::fs::read(out.join("my_figure.png")).unwrap(), std::fs::read(out.join("eval_mine.csv")).unwrap()), (b"mine".to_vec(), b"mine".to_vec()), "the user's files stay");
}

/// A run killed after episode 5 whose checkpoint is then damaged by `damage`.
fn damaged(d: &Path, name: &str, damage: impl FnOnce(&Path)) -> Output {
    let spec = tiny_spec(d, 3);
    let out = d.join(name);
    assert!(!train(&spec, &out, Some("after-episode:5"), "1").status.success());
    let ckpt = out.join("checkpoints/latest.ckpt");
    damage(&ckpt);
    let before = std::fs::read(out.join("episodes.csv.partial")).unwrap();
    let o = resume(&out, None, "1");
    assert_eq!(o.status.code(), Some(1), "{name}: a damaged checkpoint is an error");
    assert_eq!(std::fs::read(out.join("episodes.csv.partial")).unwrap(), before, "{name}: the log is untouched");
    assert!(!out.join("episodes.csv").exists(), "{name}: nothing is written");
    o
}

#[cfg(feature = "fault-injection")]
#[test]
fn damaged_checkpoints_are_refused_by_name() {
    let d = tmp("damaged");
    let cases: Vec<(&str, Box<dyn FnOnce(&Path)>, &str)> = vec![
        ("truncated", Box::new(|p: &Path| {
            let b = std::fs::read(p).unwrap();
            std::fs::write(p, &b[..b.len() / 2]).unwrap();
        }), "truncated or corrupted"),
        ("flipped-byte", Box::new(|p: &Path| {
            let mut b = std::fs::read(p).unwrap();
            let i = b.len() / 3;
            b[i] ^= 0x40;
            std::fs::write(p, b).unwrap();
        }), "checksum mismatch"),
        ("empty", Box::new(|p: &Path| std::fs::write(p, b"").unwrap()), "not an encircle checkpoint"),
        ("not-a-checkpoint", Box::new(|p: &Path| std::fs::write(p, b"(seed: 3)").unwrap()), "not an encircle checkpoint"),
        ("future-format", Box::new(|p: &Path| {
            let mut b = std::fs::read(p).unwrap();
            b[7] = b'9';
            std::fs::write(p, b).unwrap();
        }), "this encircle reads"),
    ];
    for (name, damage, expect) in cases {
        let o = damaged(&d, name, damage);
        let e = stderr(&o);
        assert!(e.contains("latest.ckpt") && e.contains(expect), "{name}: {e}");
    }
    // A checkpoint from a run of another spec (seed 4) is refused by hash.
    let other_spec = tiny_spec(&d, 4);
    let other = d.join("other");
    assert!(!train(&other_spec, &other, Some("after-episode:5"), "1").status.success());
    let other_ckpt = other.join("checkpoints/latest.ckpt");
    let o = damaged(&d, "foreign", |p| {
        std::fs::copy(&other_ckpt, p).unwrap();
    });
    assert!(stderr(&o).contains("another spec"), "{}", stderr(&o));
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_nan_weight_stops_the_run_by_name_and_keeps_the_last_checkpoint() {
    let d = tmp("nan");
    let spec = tiny_spec(&d, 3);
    let reference = d.join("reference");
    assert!(train(&spec, &reference, None, "1").status.success());
    let out = d.join("nan");
    // A NaN weight in robot 0's actor before episode 3 (0-based).
    let o = train(&spec, &out, Some("nan-weight:3"), "2");
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    for part in ["episode 3", "step 1", "learner 0", "action", "not finite", "last good checkpoint"] {
        assert!(e.contains(part), "error lacks {part:?}: {e}");
    }
    assert!(out.join("checkpoints/latest.ckpt").exists(), "the checkpoint of episode 2 is kept");
    assert!(!out.join("episodes.csv").exists() && !out.join("policies").exists(), "no final outputs from a failed run");
    // The fault was transient: resuming from the kept checkpoint finishes the run.
    let o = resume(&out, None, "1");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_outputs(&reference, &out, "resumed after NaN");
}

#[cfg(feature = "fault-injection")]
#[test]
fn ctrl_c_writes_a_checkpoint_and_the_run_resumes_to_identical_bytes() {
    let d = tmp("ctrl-c");
    // No periodic checkpoints: the only checkpoint is the one Ctrl-C writes.
    let text = std::fs::read_to_string(tiny_spec(&d, 3)).unwrap().replace("episodes: 12, steps: 30, checkpoint_every: 2", "episodes: 150, steps: 30, checkpoint_every: 0");
    assert!(text.contains("checkpoint_every: 0"), "test setup: spec text changed");
    let spec = d.join("ctrl_c.ron");
    std::fs::write(&spec, text).unwrap();
    let reference = d.join("reference");
    assert!(train(&spec, &reference, None, "1").status.success());
    let out = d.join("interrupted");
    let child = bin().arg("train").arg(&spec).arg("--out").arg(&out).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    // A few episodes in (the header and the first rows), far from the end.
    while std::fs::metadata(out.join("episodes.csv.partial")).map(|m| m.len() < 2_000).unwrap_or(true) && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success(), "the run finished before Ctrl-C landed, so the resume path was not tested");
    assert!(stderr(&o).contains("interrupted after episode") && stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert!(out.join("checkpoints/latest.ckpt").exists(), "Ctrl-C writes a checkpoint");
    let o = resume(&out, None, "2");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_outputs(&reference, &out, "Ctrl-C");
}

/// Every `.partial` file left in `run`, relative.
fn partials(run: &Path) -> Vec<String> {
    common::outputs(run).into_iter().filter(|f| f.contains(".partial")).collect()
}

/// A run killed once its log was complete and checkpointed, before its
/// policies were written.
fn killed_before_the_policies(spec: &Path, out: &Path) {
    let o = train(spec, out, Some("before-policies"), "1");
    assert!(!o.status.success(), "the fault must kill the run");
    assert!(out.join("episodes.csv.partial").is_file() && !out.join("episodes.csv").exists() && !out.join("policies").exists());
    assert!(out.join("checkpoints/latest.ckpt").is_file(), "the final checkpoint stands");
}

/// Resumes `out`, which must need no training, and compares it with `reference`.
fn resumes_into_the_final_stage(reference: &Path, out: &Path, what: &str) {
    let o = resume(out, None, "1");
    assert!(o.status.success(), "{what}: {}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("every episode had run before"), "{what}: the resume trained again: {}", String::from_utf8_lossy(&o.stdout));
    assert!(!stderr(&o).contains("env-steps/s"), "{what}: no episode runs: {}", stderr(&o));
    common::assert_identical(reference, out, what);
    assert!(partials(out).is_empty(), "{what}: {:?}", partials(out));
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_run_whose_final_stage_failed_resumes_into_it_without_training_again() {
    let d = tmp("final-stage");
    let spec = tiny_spec(&d, 3);
    let reference = d.join("reference");
    assert!(train(&spec, &reference, None, "1").status.success());

    let out = d.join("before-policies");
    killed_before_the_policies(&spec, &out);
    resumes_into_the_final_stage(&reference, &out, "killed before the policies");

    // Writing the policies fails as on a full disk: exit 1, no half-written
    // policies, and the checkpoint with the log it refers to stay.
    let out = d.join("fail-policies");
    let o = train(&spec, &out, Some("fail-policies"), "1");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no space left on device") && stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert!(!out.join("policies").exists() && !out.join("policies.partial").exists());
    assert_eq!(partials(&out), ["episodes.csv.partial", "learner_diagnostics.csv.partial"], "only the resumable log stays");
    resumes_into_the_final_stage(&reference, &out, "policies failed");

    // Something in the way of the policies (an entry `policies` that is a
    // file) is named; once it is gone the run resumes.
    let out = d.join("in-the-way");
    killed_before_the_policies(&spec, &out);
    std::fs::write(out.join("policies"), b"").unwrap();
    let o = resume(&out, None, "1");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains(&out.join("policies").display().to_string()), "{}", stderr(&o));
    assert!(out.join("episodes.csv.partial").is_file() && !out.join("episodes.csv").exists(), "the renames already made are undone");
    std::fs::remove_file(out.join("policies")).unwrap();
    resumes_into_the_final_stage(&reference, &out, "policies in the way");

    // A crash in the middle of the final renames left the log under its
    // final name: the resume takes it back and commits the stage again.
    let out = d.join("mid-commit");
    killed_before_the_policies(&spec, &out);
    std::fs::rename(out.join("episodes.csv.partial"), out.join("episodes.csv")).unwrap();
    resumes_into_the_final_stage(&reference, &out, "crash between the renames");
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_checkpoint_that_cannot_be_written_leaves_no_partial_file_and_the_run_resumes() {
    let d = tmp("ckpt-enospc");
    let spec = tiny_spec(&d, 3);
    let reference = d.join("reference");
    assert!(train(&spec, &reference, None, "1").status.success());
    let out = d.join("run");
    let o = train(&spec, &out, Some("fail-checkpoint:4"), "1");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no space left on device"), "{}", stderr(&o));
    // The message says how to go on, as an interrupted run's does.
    let hint = format!("its checkpoint could not be written; the last good checkpoint is kept: free some space and continue with `encircle train --resume {}`", out.display());
    assert!(stderr(&o).contains(&hint), "{}", stderr(&o));
    assert!(!out.join("checkpoints/latest.ckpt.partial").exists(), "the half-written checkpoint is removed");
    assert!(out.join("checkpoints/latest.ckpt").is_file(), "the checkpoint of episode 2 stands");
    let o = resume(&out, None, "1");
    assert!(o.status.success(), "{}", stderr(&o));
    common::assert_identical(&reference, &out, "resumed after a failed checkpoint");
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_resumed_training_records_every_kernel_path_it_ran_on() {
    let d = tmp("kernels");
    let spec = tiny_spec(&d, 3);
    let out = d.join("run");
    let o = bin().arg("train").arg(&spec).arg("--out").arg(&out).env("ENCIRCLE_KERNEL", "sse2").env("ENCIRCLE_FAULT", "after-episode:5").output().unwrap();
    assert!(!o.status.success());
    let o = bin().arg("train").arg("--resume").arg(&out).env("ENCIRCLE_KERNEL", "avx2").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let kernels = m["stages"]["train"]["kernels"].as_str().unwrap();
    // avx2 where this CPU has it, else its widest path below that.
    assert!(kernels.starts_with("sse2+") || kernels == "sse2", "both processes: {kernels}");
    assert!(!out.join("checkpoints").exists());
}

/// Finished work is kept: when every episode ran but the final checkpoint
/// cannot be written (a full disk), the outputs are written all the same and
/// the run is finished, identical to one that never failed.
#[cfg(feature = "fault-injection")]
#[test]
fn a_finished_training_whose_final_checkpoint_fails_still_writes_its_outputs() {
    let d = tmp("final-ckpt");
    for every in [0, 5] {
        let spec = spec_with(&d, 3, 12, every);
        let reference = d.join(format!("reference-{every}"));
        assert!(train(&spec, &reference, None, "1").status.success());
        let out = d.join(format!("run-{every}"));
        let o = train(&spec, &out, Some("fail-checkpoint:12"), "1");
        assert!(o.status.success(), "every {every}: {}", stderr(&o));
        assert!(stderr(&o).contains("warning") && stderr(&o).contains("no space left on device") && stderr(&o).contains("the outputs were written without it"), "{}", stderr(&o));
        common::assert_identical(&reference, &out, &format!("final checkpoint failed, checkpoint_every {every}"));
        assert!(!out.join("checkpoints").exists(), "the run is finished: no checkpoint is left");
        let m: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(m["files"], serde_json::from_slice::<serde_json::Value>(&std::fs::read(reference.join("manifest.json")).unwrap()).unwrap()["files"]);
    }
}

/// A failure after the last episode leaves a run `train --resume` finishes
/// into its outputs without training again (the manifest cannot be
/// written); if neither the final checkpoint nor the outputs can be
/// written, both are named and the last good checkpoint stands.
#[cfg(feature = "fault-injection")]
#[test]
fn a_failure_after_the_last_episode_is_finished_by_a_resume() {
    let d = tmp("after-last");
    let spec = tiny_spec(&d, 3);
    let reference = d.join("reference");
    assert!(train(&spec, &reference, None, "1").status.success());

    let out = d.join("fail-manifest");
    let o = train(&spec, &out, Some("fail-manifest"), "1");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("ran every episode") && stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert!(!out.join("manifest.json").exists() && out.join("checkpoints/latest.ckpt").is_file());
    resumes_into_the_final_stage(&reference, &out, "manifest failed");

    let out = d.join("both");
    let o = train(&spec, &out, Some("fail-checkpoint:12,fail-policies"), "1");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("neither its final checkpoint") && e.contains("FailCheckpoint(12)") && e.contains("the last good checkpoint is kept"), "{e}");
    assert!(out.join("checkpoints/latest.ckpt").is_file(), "the checkpoint of episode 10 stands");
    let o = resume(&out, None, "1");
    assert!(o.status.success(), "{}", stderr(&o));
    common::assert_identical(&reference, &out, "resumed after both failed");
}
