//! The classical baseline solves the scenarios under the chosen dynamics, to
//! the accuracy those dynamics allow.
//!
//! Bounds and why: omega* = 1.5 rad/s is out of reach under Table 1's limits
//! (Sim I: v_max = 0.2 m/s caps the orbit at 0.8 rad/s; Sims II and III:
//! a_max = 0.3 m/s^2 caps a circular orbit of rho* at ~1.1 rad/s), so e_omega
//! is not bounded here. Radius and spacing are reachable: in Sim I's 6 s
//! episodes at 0.2 m/s a robot can cover 1.1 m but shifting its phase by
//! up to pi/2 relative to a neighbour takes most of an episode, so spacing is
//! bounded on average (mean of final |e_phi| over 20 seeds), radius per robot.
//! On Sim II's circle path (300 steps) both are tight for every robot.

use encircle::experiment::{run_baseline, EpisodeSummary};
use encircle::spec::{load_file, Spec};

fn spec(name: &str) -> Spec {
    load_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions").join(name)).unwrap()
}

fn run(spec: &Spec, path: Option<&str>) -> Vec<EpisodeSummary> {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("encircle-baseline-{}-{}", spec.name, path.unwrap_or("train")));
    let motion = match path {
        Some(n) => &spec.eval.paths.iter().find(|p| p.name == n).unwrap().motion,
        None => &spec.target_motion,
    };
    run_baseline(spec, motion, 20, &dir).unwrap()
}

#[test]
fn baseline_encloses_the_stationary_target_of_sim1() {
    for name in ["sim1_priority.ron", "sim1_no_priority.ron"] {
        let eps = run(&spec(name), None);
        assert_eq!(eps.len(), 20);
        let mut phi_sum = 0.0;
        for (k, e) in eps.iter().enumerate() {
            assert!(e.enclosed, "{name} seed {k}: target not enclosed at the end");
            for (i, r) in e.robots.iter().enumerate() {
                assert!(r.final_abs_e_rho < 0.05, "{name} seed {k} robot {i}: |e_rho| = {}", r.final_abs_e_rho);
            }
            phi_sum += e.robots.iter().map(|r| r.final_abs_e_phi).sum::<f64>() / e.robots.len() as f64;
        }
        let phi_mean = phi_sum / eps.len() as f64;
        assert!(phi_mean < 0.15, "{name}: mean final |e_phi| = {phi_mean}");
    }
}

#[test]
fn baseline_encloses_the_target_on_sim2_circle_and_figure_eight() {
    let sp = spec("sim2_moving.ron");
    for path in ["circle", "figure_eight"] {
        for (k, e) in run(&sp, Some(path)).iter().enumerate() {
            assert!(e.enclosed, "{path} seed {k}: not enclosed");
            for (i, r) in e.robots.iter().enumerate() {
                assert!(r.final_abs_e_rho < 0.02, "{path} seed {k} robot {i}: |e_rho| = {}", r.final_abs_e_rho);
                assert!(r.final_abs_e_phi < 0.1, "{path} seed {k} robot {i}: |e_phi| = {}", r.final_abs_e_phi);
            }
        }
    }
}

#[test]
fn same_spec_and_seed_write_byte_identical_csv() {
    let sp = spec("sim1_priority.ron");
    let motion = &sp.target_motion;
    let a = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-det-a");
    let b = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-det-b");
    run_baseline(&sp, motion, 3, &a).unwrap();
    run_baseline(&sp, motion, 3, &b).unwrap();
    for f in ["steps.csv", "episodes.csv"] {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert!(!x.is_empty());
        assert!(x == y, "{f} differs between two runs");
    }
    let mut other = sp.clone();
    other.seed += 1;
    let c = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-det-c");
    run_baseline(&other, motion, 3, &c).unwrap();
    assert_ne!(std::fs::read(a.join("steps.csv")).unwrap(), std::fs::read(c.join("steps.csv")).unwrap(), "the seed must matter");
}
