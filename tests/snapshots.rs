//! Snapshots of small, fully determined outputs: the resolved spec, a few
//! baseline episodes and a tiny training run. Any change to physics, rewards,
//! the learner or the CSV layout shows up here; review it with
//! `cargo insta review` and commit the new snapshots with the change.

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
    let dir = std::env::temp_dir().join("encircle-snap-baseline");
    run_baseline(&sp, &sp.target_motion, 3, &dir).unwrap();
    insta::assert_snapshot!(std::fs::read_to_string(dir.join("episodes.csv")).unwrap());
}

#[test]
fn tiny_training_run_of_sim3() {
    let mut sp = spec("sim3_escaping.ron");
    sp.learner.warmup = Some(64);
    sp.learner.batch_size = 32;
    sp.episode.steps = 20;
    let dir = std::env::temp_dir().join("encircle-snap-train");
    let opts = TrainOptions { out: dir.clone(), episodes: Some(4), threads: 2, progress: false, resume: false, force: true };
    train(&sp, &opts).unwrap();
    insta::assert_snapshot!(std::fs::read_to_string(dir.join("episodes.csv")).unwrap());
}
