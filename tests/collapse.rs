//! Learner collapse as a measured outcome: the per-robot evidence a study
//! cell keeps (training curves per robot, evaluation rows per robot, the
//! learners' diagnostics) and `encircle collapse`, which counts collapsed
//! robots per group from it and refuses cells without it.

mod common;

use common::{bin, ok, stderr, tmp};
use std::path::{Path, PathBuf};

fn smoke() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/studies/smoke.ron")
}

fn collapse(study_dir: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    bin().arg("collapse").arg(study_dir).arg("--study").arg(smoke()).arg("--out").arg(out).args(extra).output().unwrap()
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).lines().map(str::to_string).collect()
}

#[test]
fn cells_keep_per_robot_evidence_and_collapse_counts_it() {
    let d = tmp("collapse");
    let runs = d.join("runs");
    ok(bin().args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&runs).args(["--jobs", "2"]).output().unwrap());
    let out = d.join("report");
    let log = ok(collapse(&runs, &out, &[]));
    assert!(log.contains("8 cells with data"), "{log}");

    // Per-robot evidence in every compact cell.
    let cell = out.join("cells/sim1_priority-step_gate-s1");
    let curves = lines(&cell.join("robot_curves.csv"));
    assert_eq!(curves[0], "block_start,episodes,robot,final_abs_e_rho,final_abs_e_phi,final_abs_e_omega,collisions");
    for robot in 0..3 {
        assert!(curves.iter().any(|l| l.split(',').nth(2) == Some(&robot.to_string())), "robot {robot} has a curve: {curves:?}");
    }
    let eval = lines(&cell.join("eval_train_robots.csv"));
    assert!(eval[0].starts_with("controller,episode,robot,final_abs_e_rho"), "{}", eval[0]);
    assert_eq!(eval.len(), 1 + 3 * 3 * 3, "3 controllers x 3 episodes x 3 robots");
    let diag = lines(&cell.join("learner_diagnostics.csv"));
    assert!(diag[0].starts_with("episode,learner,updates,noise_sigma,probe_rows,saturated_share,mean_abs_preact"), "{}", diag[0]);
    assert_eq!(diag.len(), 1 + 3, "one probe (the last of 6 episodes) per learner");

    // The table: every group, its seeds, a rate with its interval.
    let md = std::fs::read_to_string(out.join("COLLAPSE.md")).unwrap();
    for g in ["sim1_priority-step_gate", "sim1_priority-episode_gate", "sim1_no_priority-step_gate", "sim1_no_priority-episode_gate"] {
        assert!(md.contains(&format!("| {g} | 2 of 2 |")), "{g} in\n{md}");
    }
    assert_eq!(lines(&out.join("collapse_cells.csv")).len(), 1 + 8 * 3, "one row per cell and robot");
    // Six training episodes leave every robot off the ring: with the rule
    // as stated all collapse, and a bound far above every error none does.
    assert!(md.contains("| 2 | 100 % [34, 100] |"), "{md}");
    ok(collapse(&runs, &out, &["--factor", "1000"]));
    let md = std::fs::read_to_string(out.join("COLLAPSE.md")).unwrap();
    assert!(md.contains("| 0 | 0 % [0, 66] |") && md.contains("No robot collapsed."), "{md}");

    // Bad input is refused, naming what is wrong.
    let o = collapse(&runs, &out, &["--factor", "nan"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--factor"), "{}", stderr(&o));
    // A cell without per-robot curves cannot be judged: refused, naming it.
    std::fs::remove_file(cell.join("robot_curves.csv")).unwrap();
    let o = collapse(&out, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("robot_curves.csv is missing") && stderr(&o).contains("sim1_priority-step_gate-s1"), "{}", stderr(&o));
}
