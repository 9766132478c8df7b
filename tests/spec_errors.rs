//! Malformed and inconsistent specs are rejected with a message naming the
//! file and the field.

use encircle::spec::parse_str;

fn base() -> String {
    std::fs::read_to_string(format!("{}/reproductions/sim1_priority.ron", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn with(from: &str, to: &str) -> String {
    let b = base();
    assert!(b.contains(from), "test setup: {from:?} not in the base spec");
    b.replacen(from, to, 1)
}

#[test]
fn table_of_bad_specs_names_file_and_field() {
    let cases: Vec<(&str, String, &str, &str)> = vec![
        ("unknown field", with("seed: 1,", "seed: 1, critic_lr: 0.1,"), "critic_lr", "sim1.ron:8:"),
        ("unknown nested field", with("mass: 1.0, damping: 0.1, max_speed: 0.2", "mass: 1.0, dampening: 0.1, max_speed: 0.2"), "dampening", "world.robot"),
        ("wrong type", with("robots: 3,", "robots: \"three\","), "world.robots", ":"),
        ("syntax error", with("seed: 1,", "seed: 1,,"), "sim1.ron:", ""),
        ("fewer than 2 robots", with("robots: 3,", "robots: 1,"), "world.robots", "n >= 2"),
        ("rho* <= 0", with("rho_star: 0.25", "rho_star: 0.0"), "formation.rho_star", "> 0"),
        ("inverted radius range", with("radius_min: 0.05, radius_max: 0.07", "radius_min: 0.07, radius_max: 0.05"), "world.obstacles.radius_max", "inverted"),
        ("too many bodies", with("count: 4,", "count: 60,"), "world.obstacles.count", "fits"),
        ("threshold out of range", with("steps: 60)", "steps: 60, terminate: (rho: 0.5))"), "episode.terminate.rho", "(0, 0.25]"),
        ("negative damping", with("damping: 0.1, max_speed: 0.2", "damping: -0.1, max_speed: 0.2"), "world.robot.damping", ">= 0"),
        ("unknown motion", with("target_motion: Stationary", "target_motion: Teleport"), "target_motion", "Teleport"),
        ("zero dt", with("dt: 0.1", "dt: 0.0"), "world.dt", "(0, 1]"),
        ("gamma of 1", with("seed: 1,", "seed: 1, learner: (gamma: 1.0),"), "learner.gamma", "[0, 1)"),
        ("warmup below batch", with("seed: 1,", "seed: 1, learner: (warmup: Some(3)),"), "learner.warmup", "batch_size"),
        ("batch size 0", with("seed: 1,", "seed: 1, learner: (batch_size: 0),"), "learner.batch_size", "at least 1"),
        ("buffer below batch", with("seed: 1,", "seed: 1, learner: (buffer_capacity: 10),"), "learner.buffer_capacity", ">= batch_size"),
        ("warm-up above the buffer", with("seed: 1,", "seed: 1, learner: (buffer_capacity: 1000, warmup: Some(5000)),"), "learner.warmup", "buffer_capacity"),
        ("no hidden layers", with("seed: 1,", "seed: 1, learner: (hidden: []),"), "learner.hidden", "layer widths"),
        ("zero-width layer", with("seed: 1,", "seed: 1, learner: (hidden: [64, 0, 64]),"), "learner.hidden", "[1, 4096]"),
        ("tau above 1", with("seed: 1,", "seed: 1, learner: (tau: 1.5),"), "learner.tau", "1"),
        ("negative noise", with("seed: 1,", "seed: 1, learner: (noise: Gaussian(sigma_start: -0.1, sigma_end: 0.1, decay_steps: 0)),"), "learner.noise.sigma_start", ">= 0"),
        ("unknown critic input", with("seed: 1,", "seed: 1, learner: (critic_input: Everything),"), "learner.critic_input", "Everything"),
        ("TD3 delay 0", with("seed: 1,", "seed: 1, learner: (algorithm: Td3((policy_delay: 0))),"), "learner.algorithm.policy_delay", "at least 1"),
        ("negative TD3 noise", with("seed: 1,", "seed: 1, learner: (algorithm: Td3((policy_noise: -0.2))),"), "learner.algorithm.policy_noise", ">= 0"),
        ("non-finite TD3 clip", with("seed: 1,", "seed: 1, learner: (algorithm: Td3((noise_clip: inf))),"), "learner.algorithm.noise_clip", "finite"),
        ("unknown TD3 field", with("seed: 1,", "seed: 1, learner: (algorithm: Td3((delay: 2))),"), "delay", "policy_delay"),
        ("unknown algorithm", with("seed: 1,", "seed: 1, learner: (algorithm: Sac),"), "learner.algorithm", "Sac"),
        ("zero steps", with("steps: 60)", "steps: 0)"), "episode.steps", "[1, 100000]"),
        ("zero episodes", with("episodes: 40000", "episodes: 0"), "episode.episodes", "at least 1"),
        ("negative seed", with("seed: 1,", "seed: -1,"), "seed", ""),
        ("zero eval episodes", with("seed: 1,", "seed: 1, eval: (episodes: 0),"), "eval.episodes", "at least 1"),
        ("arena whose squared diagonal overflows", with("arena_size: 2.0", "arena_size: 1e200"), "world.arena_size", "not finite"),
        ("safe radius below radius", with("safe_radius: 0.10, mass: 1.0, damping: 0.1, max_speed: 0.2", "safe_radius: 0.01, mass: 1.0, damping: 0.1, max_speed: 0.2"), "world.robot.safe_radius", ">= radius"),
    ];
    assert!(cases.len() >= 25, "the table covers at least 25 bad specs");
    for (what, text, field, hint) in cases {
        let err = parse_str(&text, "sim1.ron").expect_err(what);
        let msg = err.to_string();
        assert!(msg.starts_with("sim1.ron"), "{what}: message does not name the file: {msg}");
        assert!(msg.contains(field), "{what}: message does not name {field:?}: {msg}");
        assert!(msg.contains(hint), "{what}: message lacks {hint:?}: {msg}");
    }
}

/// `target_learner` is refused where the target does not learn (naming the
/// field and why), and checked as `learner` is where it does, its errors
/// naming `target_learner.<field>`.
#[test]
fn target_learner_is_checked_like_learner_and_only_for_a_learned_target() {
    let repro = |name: &str| std::fs::read_to_string(format!("{}/reproductions/{name}.ron", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let sim3 = repro("sim3_escaping");
    let sim3_with = |learner: &str| sim3.replacen("seed: 3,", &format!("seed: 3, target_learner: Some({learner}),"), 1);
    assert!(parse_str(&sim3_with("()"), "sim3.ron").is_ok(), "a learned target may have a learner of its own");
    let cases: Vec<(&str, String, &str, &str)> = vec![
        ("stationary target", with("seed: 1,", "seed: 1, target_learner: Some(()),"), "target_learner", "stationary"),
        ("scripted target", with("target_motion: Stationary", "target_motion: Circle(centre: (0.0, 0.0), radius: 0.5, period: 30.0), target_learner: Some(())"), "target_learner", "scripted"),
        ("random target", repro("sim2_moving").replacen("seed: 2,", "seed: 2, target_learner: Some(()),", 1), "target_learner", "RandomVelocity"),
        ("gamma of 1", sim3_with("(gamma: 1.0)"), "target_learner.gamma", "[0, 1)"),
        ("warm-up above the buffer", sim3_with("(buffer_capacity: 1000, warmup: Some(5000))"), "target_learner.warmup", "buffer_capacity"),
        ("no hidden layers", sim3_with("(hidden: [])"), "target_learner.hidden", "layer widths"),
        ("negative penalty", sim3_with("(actor_preact_l2: -0.01)"), "target_learner.actor_preact_l2", ">= 0"),
        ("negative noise", sim3_with("(noise: Gaussian(sigma_start: -0.1, sigma_end: 0.1, decay_steps: 0))"), "target_learner.noise.sigma_start", ">= 0"),
        ("TD3 delay 0", sim3_with("(algorithm: Td3((policy_delay: 0)))"), "target_learner.algorithm.policy_delay", "at least 1"),
        ("unknown field", sim3_with("(bach_size: 3)"), "bach_size", "batch_size"),
        ("a centralised target critic", sim3_with("(critic_input: AllActions)"), "target_learner.critic_input", "independent"),
    ];
    for (what, text, field, hint) in cases {
        let msg = parse_str(&text, "sim.ron").expect_err(what).to_string();
        assert!(msg.contains(field) && msg.contains(hint), "{what}: expected {field:?} and {hint:?} in: {msg}");
    }
    let both = sim3.replacen("seed: 3,", "seed: 3, learner: (critic_input: AllActions), target_learner: Some((critic_input: AllActions)),", 1);
    assert!(parse_str(&both, "sim3.ron").is_ok(), "beside centralised robots it is what a copy of their learner carries");
}

#[test]
fn parse_errors_carry_line_and_column() {
    let err = parse_str(&with("robots: 3,", "robots: \"three\","), "x.ron").unwrap_err();
    let (line, _col) = err.position.expect("ron gives a position");
    let want = base().lines().position(|l| l.contains("robots: 3,")).unwrap() + 1;
    assert_eq!(line, want);
}

#[test]
fn missing_file_is_named() {
    let err = encircle::spec::load_file(std::path::Path::new("/nonexistent/spec.ron")).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/spec.ron"), "{err}");
}

#[test]
fn every_reproduction_spec_is_valid_and_round_trips() {
    for f in ["sim1_no_priority", "sim1_priority", "sim2_moving", "sim3_escaping"] {
        let path = format!("{}/reproductions/{f}.ron", env!("CARGO_MANIFEST_DIR"));
        let spec = encircle::spec::load_file(std::path::Path::new(&path)).unwrap();
        let resolved = encircle::spec::to_ron_string(&spec);
        assert_eq!(parse_str(&resolved, f).unwrap(), spec, "{f}: resolved spec does not parse back to itself");
    }
}

/// A bad spec writes nothing: the run directory is not even created.
#[test]
fn train_on_a_bad_spec_writes_no_output() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-bad-spec");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("bad.ron");
    std::fs::write(&spec, with("rho_star: 0.25", "rho_star: -1.0")).unwrap();
    let out = dir.join("run");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_encircle")).arg("train").arg(&spec).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "spec errors exit with 2");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad.ron") && e.contains("formation.rho_star"), "{e}");
    assert!(!out.exists(), "nothing may be written for a bad spec");
    let missing = dir.join("missing.ron");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_encircle")).arg("train").arg(&missing).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.ron"));
    assert!(!out.exists());
}
