//! Snapshots of small, fully determined outputs: the resolved spec, a few
//! baseline episodes, a tiny training run, and the smoke-scale version of
//! every reproduction spec (episodes.csv, an eval table, every figure and a
//! replay GIF). Any change to physics, rewards, the learner, the CSV layout
//! or the drawing shows up here; review it with `cargo insta review` and
//! commit the new snapshots with the change.

use encircle::experiment::{run_baseline, train, TrainOptions};
use encircle::spec::{load_file, to_ron_string, Spec};

fn spec(name: &str) -> Spec {
    load_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions").join(name)).unwrap()
}

#[test]
fn resolved_sim1_priority_spec() {
    insta::assert_snapshot!(to_ron_string(&spec("sim1_priority.ron")));
}

#[test]
fn baseline_episodes_of_sim1_priority() {
    let sp = spec("sim1_priority.ron");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-snap-baseline");
    run_baseline(&sp, &sp.target_motion, 3, &dir).unwrap();
    insta::assert_snapshot!(std::fs::read_to_string(dir.join("episodes.csv")).unwrap());
}

#[test]
fn tiny_training_run_of_sim3() {
    let mut sp = spec("sim3_escaping.ron");
    sp.learner.warmup = Some(64);
    sp.learner.batch_size = 32;
    sp.episode.steps = 20;
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-snap-train");
    sp.episode.episodes = 4;
    let opts = TrainOptions { out: dir.clone(), threads: 2, progress: false, resume: false, force: true, resume_with: None };
    train(&sp, &opts).unwrap();
    insta::assert_snapshot!(std::fs::read_to_string(dir.join("episodes.csv")).unwrap());
}

/// TD3 (`learner.algorithm`) on Sim I with priority, 4 tiny episodes: pins
/// its bytes (twin critics, smoothing stream, delay) as the run above pins
/// DDPG's.
#[test]
fn tiny_td3_training_run_of_sim1() {
    let mut sp = spec("sim1_priority.ron");
    sp.learner.algorithm = encircle::spec::Algorithm::Td3(encircle::spec::Td3Spec::default());
    sp.learner.warmup = Some(64);
    sp.learner.batch_size = 32;
    sp.episode.steps = 30;
    sp.episode.episodes = 4;
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-snap-train-td3");
    let opts = TrainOptions { out: dir.clone(), threads: 2, progress: false, resume: false, force: true, resume_with: None };
    train(&sp, &opts).unwrap();
    insta::assert_snapshot!(std::fs::read_to_string(dir.join("episodes.csv")).unwrap());
}

/// The smoke-scale version of a reproduction spec: the same code path with
/// 4 episodes of 30 steps, a 500-transition buffer, warm-up 64, batch 32,
/// and 2 evaluation episodes of 30 steps.
fn smoke_spec(name: &str, dir: &std::path::Path) -> std::path::PathBuf {
    let mut sp = spec(name);
    sp.episode.episodes = 4;
    sp.episode.steps = 30;
    sp.episode.checkpoint_every = 2;
    sp.learner.warmup = Some(64);
    sp.learner.batch_size = 32;
    sp.learner.buffer_capacity = 500;
    sp.eval.episodes = 2;
    sp.eval.steps = Some(30);
    let p = dir.join(format!("smoke_{name}"));
    std::fs::write(&p, to_ron_string(&sp)).unwrap();
    p
}

fn encircle(args: &[&std::ffi::OsStr]) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_encircle")).args(args).output().unwrap();
    assert!(o.status.success(), "encircle {args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
}

/// Trains, evaluates (on `path`, or the training motion), plots and replays
/// (evaluation episode 1 with `replay_args`) the smoke version of `name`
/// through the CLI, then snapshots its episodes.csv, the eval table, every
/// figure (PNG bytes as binary snapshots) and the replay GIF.
fn smoke_snapshots(name: &str, path: Option<&str>, replay_args: &[&str]) {
    let stem = name.trim_end_matches(".ron");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("encircle-smoke-{stem}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sp = smoke_spec(name, &dir);
    let run = dir.join("run");
    encircle(&["train".as_ref(), sp.as_os_str(), "--out".as_ref(), run.as_os_str(), "--threads".as_ref(), "2".as_ref()]);
    let mut eval: Vec<&std::ffi::OsStr> = vec!["eval".as_ref(), run.as_os_str()];
    if let Some(p) = path {
        eval.push("--path".as_ref());
        eval.push(p.as_ref());
    }
    encircle(&eval);
    encircle(&["plot".as_ref(), run.as_os_str()]);
    let gif = dir.join("replay.gif");
    let mut replay: Vec<&std::ffi::OsStr> = vec!["replay".as_ref(), run.as_os_str(), "--episode".as_ref(), "1".as_ref(), "--out".as_ref(), gif.as_os_str()];
    replay.extend(eval[2..].iter().copied().chain(replay_args.iter().map(|a| a.as_ref())));
    encircle(&replay);
    let label = path.unwrap_or("train");
    let read = |f: &str| std::fs::read(run.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    let text = |f: &str| String::from_utf8(read(f)).unwrap();
    insta::assert_snapshot!(format!("{stem}_episodes_csv"), text("episodes.csv"));
    insta::assert_snapshot!(format!("{stem}_eval_{label}_csv"), text(&format!("eval_{label}.csv")));
    insta::assert_binary_snapshot!(&format!("{stem}_training.png"), read("training.png"));
    insta::assert_binary_snapshot!(&format!("{stem}_snapshots_{label}.png"), read(&format!("snapshots_{label}.png")));
    insta::assert_binary_snapshot!(&format!("{stem}_paths_{label}.png"), read(&format!("paths_{label}.png")));
    insta::assert_binary_snapshot!(&format!("{stem}_replay_{label}.gif"), std::fs::read(&gif).unwrap());
}

#[test]
fn smoke_sim1_no_priority() {
    smoke_snapshots("sim1_no_priority.ron", None, &[]);
}

#[test]
fn smoke_sim1_priority() {
    smoke_snapshots("sim1_priority.ron", None, &["--stride", "2"]);
}

#[test]
fn smoke_sim2_moving_on_the_figure_eight() {
    smoke_snapshots("sim2_moving.ron", Some("figure_eight"), &["--with-baseline"]);
}

#[test]
fn smoke_sim3_escaping() {
    smoke_snapshots("sim3_escaping.ron", None, &["--with-baseline"]);
}
