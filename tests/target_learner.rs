//! The learned target's own learner (`target_learner`): absent, every
//! committed spec and cell keeps its bytes; written out equal to `learner`,
//! a Sim III run trains the same bytes as without it; different, the run
//! changes from the target's first update on, its streams untouched; and
//! the claims study's `remedied_robots` cells remedy the robots alone.

mod common;

use encircle::experiment::digest::sha256_hex;
use encircle::experiment::manifest::Manifest;
use encircle::experiment::{train, TrainOptions};
use encircle::spec::{load_file, to_ron_string, LearnerSpec, NoiseSpec, Spec};
use encircle::study::{load_study, Cell};
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every study cell's `spec.ron` under `dir` (`.../cells/<name>/spec.ron`),
/// sorted.
fn cell_specs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = common::outputs(dir).into_iter().filter(|f| f.contains("cells/") && f.ends_with("/spec.ron")).map(|f| dir.join(f)).collect();
    v.sort();
    v
}

/// Every committed study cell's `spec.ron` (the claims, remedies, Python
/// and smoke studies) is its spec resolved, byte for byte: the field left
/// out while `None` adds nothing to any of them. (The single runs of
/// results/ predate fields added since, which `verify` allows.)
#[test]
fn every_committed_cell_spec_ron_resolves_to_its_own_bytes() {
    let files = cell_specs(&root().join("results"));
    assert!(files.len() >= 200, "results/ holds its studies' cells: {}", files.len());
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let spec = load_file(&f).unwrap_or_else(|e| panic!("{e}"));
        // Only a cell of the `remedied_robots` variant gives the target a
        // learner of its own; every other keeps the robots' learner.
        let own = f.to_string_lossy().contains("-remedied_robots-");
        assert_eq!(spec.target_learner.is_some(), own, "{}", f.display());
        assert!(to_ron_string(&spec) == text, "{}: resolves to other bytes", f.display());
    }
}

/// The claims study's cells.
fn claims_cells() -> Vec<Cell> {
    load_study(&root().join("reproductions/studies/claims_rerun.ron")).unwrap().1
}

/// Every cell committed under results/claims/cells is a cell of the claims
/// study that still resolves to the spec its manifest records.
#[test]
fn committed_claims_cells_resolve_to_the_specs_their_manifests_record() {
    let cells = claims_cells();
    let committed = root().join("results/claims/cells");
    let mut seen = 0;
    for e in std::fs::read_dir(&committed).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let cell = cells.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("{name}: committed, but no cell of the study"));
        let m: Manifest = serde_json::from_slice(&std::fs::read(e.path().join("manifest.json")).unwrap()).unwrap();
        assert_eq!(sha256_hex(to_ron_string(&cell.spec).as_bytes()), m.spec_sha256, "{name}: the study resolves it to another spec");
        seen += 1;
    }
    assert_eq!(seen, 115, "the 115 cells of the committed claims report");
}

fn decay(n: &NoiseSpec) -> u64 {
    match n {
        NoiseSpec::Gaussian { decay_steps, .. } | NoiseSpec::OrnsteinUhlenbeck { decay_steps, .. } => *decay_steps,
    }
}

/// `remedied_robots`: the robots carry the penalty, the target learns with
/// the `base` cell's learner of its seed (no penalty, the study's scale);
/// `remedied_unseen`: the penalty on Sim I over seeds 11-20, the target's
/// learner left out.
#[test]
fn remedied_robots_remedy_the_robots_alone_at_the_study_scale() {
    let cells = claims_cells();
    let of = |name: &str| cells.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no cell {name}"));
    let robots: Vec<&Cell> = cells.iter().filter(|c| c.variant == "remedied_robots").collect();
    assert_eq!(robots.iter().map(|c| c.seed).collect::<Vec<_>>(), [1, 2, 3, 4, 5]);
    for c in robots {
        let base = &of(&format!("sim3_escaping-base-s{}", c.seed)).spec;
        let target = c.spec.target_learner.as_ref().expect("a learner of its own");
        assert_eq!(target, &base.learner, "{}: the target's learner is the base cell's", c.name);
        assert_eq!(c.spec.learner_of(c.spec.world.robots), &base.learner);
        assert_eq!((target.actor_preact_l2, c.spec.learner.actor_preact_l2), (0.0, 0.01), "{}", c.name);
        assert_eq!(c.spec.learner, LearnerSpec { actor_preact_l2: 0.01, ..base.learner.clone() }, "{}: the penalty is the robots' one change", c.name);
        for l in [&c.spec.learner, target] {
            assert_eq!((l.warmup, decay(&l.noise)), (Some(10_000), 150_000), "{}: the study's scale", c.name);
        }
        let remedied = &of(&format!("sim3_escaping-remedied-s{}", c.seed)).spec;
        assert_eq!(Spec { target_learner: None, ..c.spec.clone() }, *remedied, "{}: the older variant but for the target's learner", c.name);
    }
    let unseen: Vec<&Cell> = cells.iter().filter(|c| c.variant == "remedied_unseen").collect();
    assert_eq!(unseen.len(), 20);
    for c in unseen {
        assert!((11..=20).contains(&c.seed) && c.spec_stem().starts_with("sim1_"), "{}", c.name);
        assert_eq!((c.spec.learner.actor_preact_l2, c.spec.target_learner.as_ref()), (0.01, None), "{}", c.name);
        assert_eq!((c.spec.learner.warmup, decay(&c.spec.learner.noise), c.spec.episode.episodes), (Some(10_000), 75_000, 2_500), "{}", c.name);
    }
}

/// Sim III at tiny scale: 6 episodes of 20 steps, updates from transition
/// 64 (in episode 3).
fn tiny_sim3() -> Spec {
    let mut sp = load_file(&common::repro("sim3_escaping.ron")).unwrap();
    sp.learner.warmup = Some(64);
    sp.learner.batch_size = 32;
    sp.learner.buffer_capacity = 500;
    sp.episode.steps = 20;
    sp.episode.episodes = 6;
    sp
}

fn train_into(sp: &Spec, name: &str) -> PathBuf {
    let dir = common::tmp(name);
    let opts = TrainOptions { out: dir.clone(), threads: 2, progress: false, resume: false, force: true, resume_with: None };
    train(sp, &opts).unwrap();
    dir
}

/// What a run learned and logged: every output but its spec.
fn learned(dir: &Path) -> Vec<String> {
    common::outputs(dir).into_iter().filter(|f| f != "spec.ron").collect()
}

/// The target's learner written out equal to `learner` trains the bytes of
/// the shared learner: the training log, diagnostics and every policy.
#[test]
fn a_target_learner_equal_to_the_learner_trains_the_bytes_of_none() {
    let shared = tiny_sim3();
    let written = Spec { target_learner: Some(shared.learner.clone()), ..shared.clone() };
    let (a, b) = (train_into(&shared, "target-learner-none"), train_into(&written, "target-learner-same"));
    assert!(std::fs::read_to_string(b.join("spec.ron")).unwrap().contains("target_learner: Some(("));
    let files = learned(&a);
    assert!(files.contains(&"policies/target.bin".to_string()) && files.contains(&"episodes.csv".to_string()), "{files:?}");
    assert_eq!(files, learned(&b));
    for f in &files {
        common::assert_same_file(&a.join(f), &b.join(f), &format!("target_learner written out: {f}"));
    }
}

/// Another learner for the target (its penalty): the episodes before the
/// first update are the shared learner's (the same streams, the same
/// initial networks), the target's policy and the later episodes differ.
#[test]
fn another_target_learner_changes_the_run_from_the_targets_first_update() {
    let shared = tiny_sim3();
    let own = Spec { target_learner: Some(LearnerSpec { actor_preact_l2: 0.5, ..shared.learner.clone() }), ..shared.clone() };
    let (a, b) = (train_into(&shared, "target-learner-shared"), train_into(&own, "target-learner-own"));
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_ne!(read(&a, "policies/target.bin"), read(&b, "policies/target.bin"), "the target's policy");
    let (ea, eb) = (String::from_utf8(read(&a, "episodes.csv")).unwrap(), String::from_utf8(read(&b, "episodes.csv")).unwrap());
    let before = before_updates(&ea, 64);
    assert!(before.len() > 1 + 5, "at least one whole episode of 5 learners before the first update: {before:?}");
    assert_eq!(before, before_updates(&eb, 64), "no update yet");
    assert_ne!(ea, eb, "the target's updates change the episodes");
}

/// The header and rows of `episodes.csv` (`episode,learner,steps,...`)
/// of the episodes that end before `warmup` transitions are stored.
fn before_updates(csv: &str, warmup: usize) -> Vec<String> {
    let mut lines = csv.lines();
    let mut out = vec![lines.next().unwrap().to_string()];
    let (mut stored, mut episode) = (0, None);
    for l in lines {
        let cols: Vec<&str> = l.split(',').collect();
        if episode != Some(cols[0]) {
            stored += cols[2].parse::<usize>().unwrap();
            episode = Some(cols[0]);
        }
        if stored >= warmup {
            break;
        }
        out.push(l.to_string());
    }
    out
}
