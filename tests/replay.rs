//! `encircle replay` animates exactly the episodes `encircle eval` scores:
//! recorded episode k, run again on its own, gives the per-episode numbers
//! that eval aggregates, and the positions eval writes to its trajectory
//! file, step for step.

use encircle::experiment::{evaluate, record_eval_episode, Driver, EpisodeSummary, Learners, RecordedEpisode};
use encircle::spec::{load_file, to_ron_string, Spec};
use std::path::{Path, PathBuf};

const EPISODES: usize = 3;

/// A run directory with the Sim II spec (random target motion, so the
/// baseline collides) cut to 40-step evaluation episodes, and freshly
/// initialised policies.
fn untrained_run(name: &str) -> (PathBuf, Spec) {
    let mut sp = load_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/sim2_moving.ron")).unwrap();
    sp.eval.episodes = EPISODES;
    sp.eval.steps = Some(40);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("encircle-replay-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("spec.ron"), to_ron_string(&sp)).unwrap();
    Learners::for_spec(&sp, 1).save(&dir.join("policies")).unwrap();
    // Recorded as training records a run: eval and replay read only what a
    // manifest vouches for.
    encircle::experiment::manifest::record_stage(&dir, "train", encircle::experiment::manifest::stage(0.0, 1, None)).unwrap();
    (dir, sp)
}

fn mean_over_robots(s: &EpisodeSummary, f: fn(&encircle::experiment::RobotSummary) -> f64) -> f64 {
    s.robots.iter().map(f).sum::<f64>() / s.robots.len() as f64
}

#[test]
fn recorded_episodes_are_the_episodes_eval_scores() {
    let (run, sp) = untrained_run("same-as-eval");
    let rows = evaluate(&run, &sp, &sp.target_motion, "train", EPISODES).unwrap();
    let drivers = [Driver::Learned, Driver::Baseline];
    let recorded: Vec<Vec<RecordedEpisode>> = (0..EPISODES).map(|k| record_eval_episode(&run, &sp, &sp.target_motion, k, &drivers).unwrap()).collect();
    for (d, driver) in drivers.iter().enumerate() {
        let row = rows.iter().find(|r| r.driver == *driver).unwrap();
        let eps: Vec<&RecordedEpisode> = recorded.iter().map(|r| &r[d]).collect();
        let k = EPISODES as f64;
        let e_rho = eps.iter().map(|e| mean_over_robots(&e.summary, |r| r.final_abs_e_rho)).sum::<f64>() / k;
        let e_phi = eps.iter().map(|e| mean_over_robots(&e.summary, |r| r.final_abs_e_phi)).sum::<f64>() / k;
        assert_eq!((e_rho, e_phi), (row.abs_e_rho, row.abs_e_phi), "{driver:?}: final errors");
        let collisions: Vec<u32> = eps.iter().map(|e| e.summary.robots.iter().map(|r| r.collisions).sum()).collect();
        assert_eq!(collisions.iter().map(|&c| c as f64).sum::<f64>() / k, row.collisions_per_episode, "{driver:?}: collisions");
        for (e, c) in eps.iter().zip(&collisions) {
            let last = e.steps.last().unwrap();
            assert_eq!(last.contacts_so_far, *c, "{driver:?} episode {}: the header's count is eval's", e.episode);
            let drawn: usize = e.steps.iter().map(|s| s.contacts.len()).sum();
            assert_eq!(drawn, *c as usize, "{driver:?} episode {}: every counted contact is drawn", e.episode);
            assert_eq!(last.enclosed, e.summary.enclosed);
            assert_eq!(e.steps.len(), 41, "reset state + 40 steps");
        }
        if *driver == Driver::Baseline {
            assert!(collisions.iter().any(|&c| c > 0), "the test needs contacts to compare: {collisions:?}");
        }
    }
    assert_trajectories_match(&run, &recorded);
}

/// The learned episodes eval writes to trajectory_train.csv (positions at
/// 6 decimals) are the recorded ones.
fn assert_trajectories_match(run: &Path, recorded: &[Vec<RecordedEpisode>]) {
    let text = std::fs::read_to_string(run.join("trajectory_train.csv")).unwrap();
    let mut rows = text.lines().skip(1).filter(|l| !l.contains(",obstacle_"));
    for r in recorded {
        let e = &r[0];
        for (step, s) in e.steps.iter().enumerate() {
            let bodies = std::iter::once(("target".to_string(), s.target)).chain(s.robots.iter().enumerate().map(|(i, p)| (format!("robot_{i}"), *p)));
            for (name, p) in bodies {
                let want = format!("{},{step},{:.6},{name},{:.6},{:.6}", e.episode, s.time, p.x, p.y);
                let got = rows.next().expect("a trajectory row");
                assert!(got.starts_with(&want), "episode {} step {step}: {got} vs {want}", e.episode);
            }
        }
    }
}
