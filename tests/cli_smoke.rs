//! Smoke runs of every subcommand on tiny counts, exit codes, and the
//! thread-count invariance of training.

mod common;

use common::{bin, ok, repro, stderr};
use std::path::Path;

fn tmp(name: &str) -> std::path::PathBuf {
    common::tmp(&format!("cli-{name}"))
}

#[test]
fn check_prints_resolved_spec_and_catches_the_sim1_speed_limit() {
    let out = ok(bin().arg("check").arg(repro("sim1_priority.ron")).output().unwrap());
    assert!(out.contains("batch_size: 64"), "defaults filled in");
    assert!(out.contains("WARN orbit speed"), "{out}");
    assert!(out.contains("0.375 m/s"), "{out}");
    for s in ["sim1_no_priority.ron", "sim2_moving.ron", "sim3_escaping.ron"] {
        ok(bin().arg("check").arg(repro(s)).output().unwrap());
    }
}

#[test]
fn invalid_spec_exits_2_naming_file_and_field() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.ron");
    std::fs::write(&p, "(world: (robots: 1))").unwrap();
    let o = bin().arg("check").arg(&p).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.ron") && err.contains("world.robots"), "{err}");
    let o = bin().arg("train").arg(dir.join("missing.ron")).arg("--out").arg(&dir).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.ron"));
}

#[test]
fn baseline_writes_both_csv_files() {
    let d = tmp("baseline");
    let out = ok(bin().args(["baseline"]).arg(repro("sim2_moving.ron")).arg("--out").arg(&d).args(["--episodes", "2", "--path", "circle"]).output().unwrap());
    assert!(out.contains("enclosed"), "{out}");
    let steps = std::fs::read_to_string(d.join("steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 1 + 2 * 300 * 4, "header + episodes x steps x robots");
    assert_eq!(std::fs::read_to_string(d.join("episodes.csv")).unwrap().lines().count(), 3);
    let o = bin().args(["baseline"]).arg(repro("sim2_moving.ron")).arg("--out").arg(&d).args(["--path", "square"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "unknown path name is a spec-level error");
}

fn train(threads: usize, out: &Path) {
    train_with(threads, out, &[]);
}

/// Sim I with priority, 6 episodes, warm-up 100, plus `extra` arguments.
fn train_with(threads: usize, out: &Path, extra: &[&str]) {
    ok(bin()
        .arg("train")
        .arg(repro("sim1_priority.ron"))
        .arg("--out")
        .arg(out)
        .args(["--episodes", "6", "--warmup", "100", "--threads", &threads.to_string()])
        .args(extra)
        .output()
        .unwrap());
}

#[test]
fn training_is_byte_identical_for_one_and_two_threads() {
    let (a, b) = (tmp("t1"), tmp("t2"));
    train(1, &a);
    train(2, &b);
    for f in ["spec.ron", "episodes.csv", "policies/robot_0.bin", "policies/robot_1.bin", "policies/robot_2.bin"] {
        let x = std::fs::read(a.join(f)).unwrap();
        assert!(!x.is_empty(), "{f} empty");
        assert!(x == std::fs::read(b.join(f)).unwrap(), "{f} differs between 1 and 2 threads");
    }
    let csv = std::fs::read_to_string(a.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6 * 3);
}

/// Trains [`train_with`]`(extra)` into `a` on one thread and `b` on two,
/// and checks that every output, diagnostics included, is the same bytes.
fn train_on_one_and_two_threads(a: &Path, b: &Path, extra: &[&str], what: &str) {
    train_with(1, a, extra);
    train_with(2, b, extra);
    for f in ["spec.ron", "episodes.csv", "learner_diagnostics.csv", "policies/robot_0.bin", "policies/robot_1.bin", "policies/robot_2.bin"] {
        let x = std::fs::read(a.join(f)).unwrap();
        assert!(!x.is_empty(), "{what}: {f} empty");
        assert!(x == std::fs::read(b.join(f)).unwrap(), "{what}: {f} differs between 1 and 2 threads");
    }
}

/// The centralised critic (`critic_input: AllActions`, MADDPG: the other
/// robots' next actions from their target actors at update time, read as
/// they stood before the step's updates) trains Sim I to the same bytes on
/// one and two threads, with DDPG and with TD3, and differs from the
/// independent critic.
#[test]
fn all_actions_training_is_byte_identical_for_one_and_two_threads() {
    let own = tmp("own-t1");
    train(1, &own);
    for (name, extra) in [("ddpg", vec![]), ("td3", vec!["--set", "learner.algorithm=Td3(())"])] {
        let mut set = vec!["--set", "learner.critic_input=AllActions"];
        set.extend(extra);
        let (a, b) = (tmp(&format!("all-{name}-t1")), tmp(&format!("all-{name}-t2")));
        train_on_one_and_two_threads(&a, &b, &set, name);
        assert!(std::fs::read_to_string(a.join("spec.ron")).unwrap().contains("critic_input: AllActions"));
        if name == "ddpg" {
            assert!(std::fs::read(a.join("policies/robot_0.bin")).unwrap() != std::fs::read(own.join("policies/robot_0.bin")).unwrap(), "the centralised critic is another learner");
        }
    }
}

/// TD3, selected by an override, trains to the same bytes on one and two
/// threads, writes TD3 policy files and evaluates; a DDPG run's spec
/// never names the algorithm.
#[test]
fn td3_training_is_byte_identical_for_one_and_two_threads_and_evaluates() {
    let set = ["--set", "learner.algorithm=Td3(())"];
    let (a, b) = (tmp("td3-t1"), tmp("td3-t2"));
    train_on_one_and_two_threads(&a, &b, &set, "TD3");
    assert!(std::fs::read_to_string(a.join("spec.ron")).unwrap().contains("algorithm: Td3(("));
    assert_eq!(&std::fs::read(a.join("policies/robot_0.bin")).unwrap()[..8], b"ENCTD3_1");
    let out = ok(bin().arg("eval").arg(&a).args(["--episodes", "2"]).output().unwrap());
    assert!(out.contains("learned") && out.contains("baseline"), "{out}");
    // A TD3 policy in a DDPG run is refused naming the file.
    let c = tmp("td3-mismatch");
    train(1, &c);
    assert!(!std::fs::read_to_string(c.join("spec.ron")).unwrap().contains("algorithm"), "DDPG leaves the field out");
    std::fs::copy(a.join("policies/robot_0.bin"), c.join("policies/robot_0.bin")).unwrap();
    // First refused as a file changed after the run; with the digest forged
    // into the manifest too, by the loader.
    let o = bin().arg("eval").arg(&c).args(["--episodes", "1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("robot_0.bin does not match the sha256 its manifest records"), "{}", stderr(&o));
    forge_digest(&c, "policies/robot_0.bin");
    let o = bin().arg("eval").arg(&c).args(["--episodes", "1"]).output().unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("robot_0.bin") && e.contains("a TD3 policy file") && e.contains("this learner is DDPG"), "{e}");
}

#[test]
fn eval_and_plot_run_on_a_tiny_training_run() {
    let d = tmp("evalplot");
    train(1, &d);
    let out = ok(bin().arg("eval").arg(&d).args(["--episodes", "2"]).output().unwrap());
    assert!(out.contains("learned") && out.contains("baseline") && out.contains("do_nothing"), "{out}");
    let csv = std::fs::read_to_string(d.join("eval_train.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "header + three controllers");
    // Per-episode rows: 3 controllers x 2 paired episodes, whose means are
    // the aggregate table's values.
    let per = std::fs::read_to_string(d.join("eval_train_episodes.csv")).unwrap();
    assert_eq!(per.lines().count(), 1 + 3 * 2, "{per}");
    let header: Vec<&str> = per.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let rows: Vec<Vec<&str>> = per.lines().skip(1).map(|l| l.split(',').collect::<Vec<_>>()).filter(|r| r[0] == f[0]).collect();
        assert_eq!(rows.iter().map(|r| r[col("episode")]).collect::<Vec<_>>(), ["0", "1"], "{} rows", f[0]);
        let mean_rho = rows.iter().map(|r| r[col("final_abs_e_rho")].parse::<f64>().unwrap()).sum::<f64>() / 2.0;
        assert!((mean_rho - f[2].parse::<f64>().unwrap()).abs() < 2e-6, "{}: per-episode mean {mean_rho} vs table {}", f[0], f[2]);
    }
    assert!(std::fs::read_to_string(d.join("eval_train.md")).unwrap().contains("| baseline |"));
    // Three learned episodes of 60 steps: 61 states x (target + 3 robots),
    // plus 4 obstacles at step 0.
    let traj = std::fs::read_to_string(d.join("trajectory_train.csv")).unwrap();
    assert_eq!(traj.lines().count(), 1 + 2 * (61 * 4 + 4), "two episodes recorded (only 2 evaluated)");
    ok(bin().arg("plot").arg(&d).arg("--compare").arg(d.join("cmp.png")).output().unwrap());
    let figures = ["training.png", "snapshots_train.png", "paths_train.png"];
    for f in figures {
        let png = std::fs::read(d.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{f}");
    }
    // The manifest lists every output with its checksum.
    let manifest = std::fs::read_to_string(d.join("manifest.json")).unwrap();
    for f in ["spec.ron", "episodes.csv", "eval_train.csv", "trajectory_train.csv", "policies/robot_0.bin"].iter().chain(&figures) {
        assert!(manifest.contains(&format!("\"{f}\": \"")), "manifest lacks {f}: {manifest}");
    }
    for stage in ["\"train\"", "\"eval_train\"", "\"plot\""] {
        assert!(manifest.contains(stage), "manifest lacks stage {stage}");
    }
    // Figures come from the CSV files alone and are deterministic.
    let again = tmp("evalplot-copy");
    std::fs::create_dir_all(&again).unwrap();
    for f in ["spec.ron", "episodes.csv", "trajectory_train.csv"] {
        std::fs::copy(d.join(f), again.join(f)).unwrap();
    }
    ok(bin().arg("plot").arg(&again).output().unwrap());
    for f in figures {
        assert!(std::fs::read(d.join(f)).unwrap() == std::fs::read(again.join(f)).unwrap(), "{f} differs for the same CSV");
    }
}

#[test]
fn bench_prints_its_table_with_the_sse2_baseline_row() {
    let out = ok(bin().args(["bench", "--robots", "2", "--batch", "16", "--threads", "2", "--seconds", "0.2"]).output().unwrap());
    assert!(out.contains("| robots | kernels | env-steps/s"), "{out}");
    let rows: Vec<&str> = out.lines().filter(|l| l.starts_with("| 2 |")).collect();
    assert!(!rows.is_empty() && rows[0].contains("| sse2 |"), "the first row is the SSE2 baseline: {out}");
    for r in rows {
        let rate: f64 = r.split('|').nth(3).unwrap().trim().parse().unwrap();
        assert!(rate > 0.0, "{r}");
        // The environment alone, beside the updates that dominate training.
        let alone: f64 = r.split('|').nth(8).unwrap().trim().parse().unwrap();
        assert!(alone > rate, "stepping the environment is cheaper than updating its learners: {r}");
    }
    // The per-kernel table: every call of one update, and their total.
    assert!(out.contains("dense kernels of one update"), "{out}");
    let total = out.lines().find(|l| l.starts_with("| all kernels |")).expect("total row");
    let calls: usize = total.split('|').nth(4).unwrap().trim().parse().unwrap();
    assert_eq!(calls, 46, "{total}");
}

#[test]
fn replay_writes_a_gif_into_the_run_and_names_bad_arguments() {
    let d = tmp("replay");
    train(1, &d);
    let out = ok(bin().arg("replay").arg(&d).args(["--episode", "1", "--stride", "2"]).output().unwrap());
    assert!(out.contains("learned  episode 1: 60 steps") && out.contains("31 frames of 600x660 px at 200 ms"), "{out}");
    let gif = std::fs::read(d.join("replay_train_1.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    let manifest = std::fs::read_to_string(d.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"replay_train_1.gif\": {") && manifest.contains("\"replay_train_1.gif\": \""), "stage and checksum: {manifest}");
    // Outside the run: written where asked, the run's manifest untouched.
    let elsewhere = tmp("replay-out").join("both.gif");
    std::fs::create_dir_all(elsewhere.parent().unwrap()).unwrap();
    let out = ok(bin().arg("replay").arg(&d).arg("--out").arg(&elsewhere).args(["--with-baseline", "--fps", "20"]).output().unwrap());
    assert!(out.contains("baseline") && out.contains("1200x660 px at 50 ms"), "{out}");
    assert_eq!(std::fs::read_to_string(d.join("manifest.json")).unwrap(), manifest);
    let fails = |args: &[&str], words: &[&str]| {
        let o = bin().arg("replay").args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for w in words {
            assert!(err.contains(w), "{args:?}: {err} lacks {w}");
        }
    };
    let run = d.to_str().unwrap();
    fails(&[run, "--episode", "20"], &["--episode 20", "eval.episodes", "spec.ron"]);
    fails(&[run, "--path", "circle"], &["no path named \"circle\"", "eval.paths"]);
    fails(&[run, "--fps", "0"], &["--fps 0"]);
    fails(&[run, "--stride", "0"], &["--stride 0"]);
    let not_a_run = tmp("replay-not-a-run");
    std::fs::create_dir_all(&not_a_run).unwrap();
    fails(&[not_a_run.to_str().unwrap()], &["encircle-cli-replay-not-a-run", "not a run directory"]);
}

#[test]
fn overrides_are_recorded_in_the_run_and_bad_ones_name_the_override_and_write_nothing() {
    let d = tmp("overrides");
    ok(bin()
        .arg("train")
        .arg(repro("sim1_priority.ron"))
        .arg("--out")
        .arg(&d)
        .args(["--episodes", "3", "--warmup", "100", "--seed", "9", "--set", "learner.batch_size=16", "--set", "reward.rho_gate_scope=Episode"])
        .output()
        .unwrap());
    let spec = encircle::spec::load_file(&d.join("spec.ron")).unwrap();
    assert_eq!((spec.seed, spec.episode.episodes, spec.learner.warmup, spec.learner.batch_size), (9, 3, Some(100), 16));
    assert_eq!(spec.reward.rho_gate_scope, encircle::spec::CollisionGateScope::Episode);
    let csv = std::fs::read_to_string(d.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 3, "the override of episode.episodes took effect");
    let bad = tmp("overrides-bad");
    let cases = [
        (vec!["--set", "learner.bach_size=16"], "`learner` has no field `bach_size`"),
        (vec!["--set", "learner.batch_size=x"], "value \"x\" does not fit"),
        (vec!["--set", "learner.batch_size=0"], "must be at least 1"),
        (vec!["--set", "learner.batch_size"], "expected PATH=VALUE"),
        (vec!["--episodes", "0"], "--episodes 0"),
    ];
    for (args, expect) in cases {
        let o = bin().arg("train").arg(repro("sim1_priority.ron")).arg("--out").arg(bad.join("run")).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: expected {expect:?} in {}", stderr(&o));
        assert!(!bad.join("run").exists(), "{args:?}: a refused override writes nothing");
    }
}

#[test]
fn user_errors_speak_the_users_terms() {
    let d = tmp("user-errors");
    let o = bin().arg("eval").arg(&d).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is not a run directory (no spec.ron written by `encircle train`)"), "{}", stderr(&o));
    let o = bin().arg("train").arg(repro("sim1_priority.ron")).arg("--out").arg(d.join("x")).args(["--threads", "0"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("must be at least 1"), "{}", stderr(&o));
    let two = d.join("two.ron");
    std::fs::write(&two, std::fs::read_to_string(repro("sim1_priority.ron")).unwrap().replace("robots: 3,", "robots: 2,")).unwrap();
    let out = ok(bin().arg("check").arg(&two).output().unwrap());
    assert!(out.contains("WARN robot count") && out.contains("needs at least 3"), "{out}");
}

/// `encircle check SPEC --set ...` on Sim I: (exit code, stdout, stderr).
fn check_with(sets: &[&str]) -> (Option<i32>, String, String) {
    let mut c = bin();
    c.arg("check").arg(repro("sim1_priority.ron"));
    for s in sets {
        c.args(["--set", s]);
    }
    let o = c.output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned(), stderr(&o))
}

#[test]
fn check_errors_when_episodes_times_steps_overflows() {
    let (code, out, err) = check_with(&["episode.episodes=18446744073709551615"]);
    assert_eq!(code, Some(2), "{out}\n{err}");
    assert!(err.contains("sim1_priority.ron") && err.contains("episode.episodes") && err.contains("18446744073709551615 episodes x episode.steps 60 env steps overflows u64"), "{err}");
    assert!(!out.contains("collects at most"), "no wrapped total: {out}");
}

/// A training length that overflows is refused by every command, not only
/// by `check`: `train` would otherwise start a run that never ends.
#[test]
fn train_refuses_a_training_length_that_overflows() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("encircle-overflow-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = bin().args(["train", &repro("sim1_priority.ron").display().to_string(), "--out", &dir.display().to_string(), "--set", "episode.episodes=18446744073709551615"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("overflows u64"));
    assert!(!dir.exists(), "nothing written");
}

#[test]
fn check_errors_when_the_robots_do_not_fit_on_the_ring() {
    let (code, out, err) = check_with(&["world.robots=50"]);
    assert_eq!(code, Some(2), "{out}\n{err}");
    assert!(out.contains("ERROR robot count") && !out.contains("can enclose"), "{out}");
    for w in ["world.robots = 50", "world.robot.safe_radius 0.1 m", "formation.rho_star = 0.25 m", "less than 2 safe radii = 0.2 m", "at most 7 robots fit"] {
        assert!(err.contains(w), "{w:?} not in: {err}");
    }
    // Seven fit: no error.
    let (code, out, err) = check_with(&["world.robots=7"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("ok   robot count            7 robots can enclose the target"), "{out}");
}

#[test]
fn check_warns_on_an_arena_far_larger_than_the_ring_and_refuses_one_that_overflows() {
    let (code, out, err) = check_with(&["world.arena_size=1000.0"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("WARN arena size") && out.contains("world.arena_size 1000 m = 2.000e3 ring diameters (2 rho* = 0.5 m), more than 1000"), "{out}");
    // 1e308 m used to pass check and stop training on a NaN at step 1.
    let (code, out, err) = check_with(&["world.arena_size=1e308"]);
    assert_eq!(code, Some(2), "{out}\n{err}");
    assert!(err.contains("world.arena_size") && err.contains("not finite"), "{err}");
}

#[test]
fn verify_refuses_a_reference_manifest_that_lists_no_files() {
    let d = tmp("verify-empty");
    let (run, reference) = (d.join("run"), d.join("ref"));
    for dir in [&run, &reference] {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::copy(repro("sim1_priority.ron"), dir.join("spec.ron")).unwrap();
    }
    let manifest = r#"{"format": 1, "experiment": "sim1_priority", "seed": 1, "spec_sha256": "", "crate_version": "0.1.0", "git_commit": "", "stages": {}, "files": {}}"#;
    std::fs::write(reference.join("manifest.json"), manifest).unwrap();
    let o = bin().arg("verify").arg(&run).arg("--against").arg(&reference).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(!String::from_utf8_lossy(&o.stdout).contains("VERIFIED"));
    assert!(stderr(&o).contains(&format!("{} (the reference run's manifest) lists no files", reference.join("manifest.json").display())), "{}", stderr(&o));
}

/// Writes the sha256 of `run/file` as it is now into the run's manifest (a
/// forgery, to reach the checks behind the digest).
fn forge_digest(run: &Path, file: &str) {
    let path = run.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    m["files"][file] = encircle::experiment::digest::sha256_hex(&std::fs::read(run.join(file)).unwrap()).into();
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

/// Verify before use: eval, replay, plot and verify check the run's files
/// against its manifest before reading a number; an edited file is refused
/// (exit 1) naming it, and nothing is written or re-recorded.
#[test]
fn every_command_refuses_a_file_changed_after_its_run_and_records_nothing() {
    let d = tmp("intact");
    train(1, &d);
    ok(bin().arg("eval").arg(&d).args(["--episodes", "2"]).output().unwrap());
    let reference = tmp("intact-reference");
    common::copy_dir(&d, &reference);
    let manifest = std::fs::read(d.join("manifest.json")).unwrap();
    let eval_table = std::fs::read(d.join("eval_train.csv")).unwrap();
    let elsewhere = tmp("intact-elsewhere").join("r.gif");
    let refused = |args: &[&std::ffi::OsStr], file: &str| {
        let o = bin().args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let want = format!("{} does not match the sha256 its manifest records", d.join(file).display());
        assert!(stderr(&o).contains(&want), "{args:?}: expected {want:?} in {}", stderr(&o));
        assert!(std::fs::read(d.join("manifest.json")).unwrap() == manifest, "{args:?}: the manifest was rewritten");
        assert!(std::fs::read(d.join("eval_train.csv")).unwrap() == eval_table, "{args:?}: the evaluation was rewritten");
        assert!(!d.join("training.png").exists() && !d.join("replay_train_0.gif").exists() && !elsewhere.exists(), "{args:?}: wrote a figure");
    };
    let commands = |file: &str| {
        refused(&["eval".as_ref(), d.as_os_str(), "--episodes".as_ref(), "2".as_ref()], file);
        refused(&["replay".as_ref(), d.as_os_str()], file);
        refused(&["plot".as_ref(), d.as_os_str()], file);
        refused(&["verify".as_ref(), d.as_os_str(), "--against".as_ref(), reference.as_os_str()], file);
    };
    // A flipped bit in a policy file.
    let policy = d.join("policies/robot_0.bin");
    let good = std::fs::read(&policy).unwrap();
    let mut bad = good.clone();
    let at = bad.len() / 2;
    bad[at] ^= 1;
    std::fs::write(&policy, &bad).unwrap();
    commands("policies/robot_0.bin");
    refused(&["replay".as_ref(), d.as_os_str(), "--out".as_ref(), elsewhere.as_os_str()], "policies/robot_0.bin");
    std::fs::write(&policy, &good).unwrap();
    // One digit changed in the training log.
    let log = d.join("episodes.csv");
    let good = std::fs::read(&log).unwrap();
    let mut bad = good.clone();
    let header = bad.iter().position(|&b| b == b'\n').unwrap();
    let digit = header + bad[header..].iter().position(|b| b.is_ascii_digit()).unwrap();
    bad[digit] = if bad[digit] == b'9' { b'8' } else { bad[digit] + 1 };
    std::fs::write(&log, &bad).unwrap();
    commands("episodes.csv");
    std::fs::write(&log, &good).unwrap();
    // Restored, every command runs again.
    ok(bin().arg("plot").arg(&d).output().unwrap());
    assert!(ok(bin().arg("verify").arg(&d).arg("--against").arg(&reference).output().unwrap()).contains("VERIFIED"));
    // An evaluation of 0 episodes is bad input, refused before anything is written.
    let o = bin().arg("eval").arg(&d).args(["--episodes", "0"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--episodes 0"), "{}", stderr(&o));
    assert!(std::fs::read(d.join("eval_train.csv")).unwrap() == eval_table);
    // A run without a manifest has nothing its files could be checked against.
    std::fs::remove_file(d.join("manifest.json")).unwrap();
    let o = bin().arg("eval").arg(&d).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("has no manifest.json"), "{}", stderr(&o));
}

#[test]
fn eval_names_a_missing_policy_file_and_its_cause_once() {
    let d = tmp("eval-no-policy");
    std::fs::create_dir_all(d.join("policies")).unwrap();
    std::fs::copy(repro("sim1_priority.ron"), d.join("spec.ron")).unwrap();
    // The manifest records a policy the run no longer holds.
    let zeros = "0".repeat(64);
    let manifest = format!(r#"{{"format": 1, "experiment": "sim1_priority", "seed": 1, "spec_sha256": "", "crate_version": "0.1.0", "git_commit": "", "stages": {{}}, "files": {{"policies/robot_0.bin": "{zeros}"}}}}"#);
    std::fs::write(d.join("manifest.json"), manifest).unwrap();
    let o = bin().arg("eval").arg(&d).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains(&format!("cannot read {}", d.join("policies/robot_0.bin").display())), "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
}

fn smoke_study() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/studies/smoke.ron")
}

#[test]
fn a_closed_stdout_pipe_ends_the_command_quietly_as_unix_tools_do() {
    use std::os::unix::process::ExitStatusExt;
    // `encircle study S --list | head -0`: the reader is gone before the
    // first line. The command dies of SIGPIPE, as `ls | head` does, without
    // a panic (which exited 101 with "failed printing to stdout").
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = bin().args(["study"]).arg(smoke_study()).arg("--list").stdout(writer).output().unwrap();
    assert_eq!(o.status.signal(), Some(libc::SIGPIPE), "status {:?}: {}", o.status, stderr(&o));
    assert_eq!(stderr(&o), "", "no panic message");
}

#[test]
fn a_full_stderr_keeps_the_real_exit_code() {
    // An aggregate of cells that never ran fails (exit 1); its error report
    // cannot be written to /dev/full, which made it panic (exit 101).
    let d = tmp("stderr-full");
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let o = bin().args(["study"]).arg(smoke_study()).arg("--out").arg(d.join("out")).arg("--aggregate").stderr(full).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{:?}", o.status);
    // The same command with a working stderr says why.
    let o = bin().args(["study"]).arg(smoke_study()).arg("--out").arg(d.join("out")).arg("--aggregate").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("cells are not finished"), "{}", stderr(&o));
}
