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
        ("safe radius below radius", with("safe_radius: 0.10, mass: 1.0, damping: 0.1, max_speed: 0.2", "safe_radius: 0.01, mass: 1.0, damping: 0.1, max_speed: 0.2"), "world.robot.safe_radius", ">= radius"),
    ];
    for (what, text, field, hint) in cases {
        let err = parse_str(&text, "sim1.ron").expect_err(what);
        let msg = err.to_string();
        assert!(msg.starts_with("sim1.ron"), "{what}: message does not name the file: {msg}");
        assert!(msg.contains(field), "{what}: message does not name {field:?}: {msg}");
        assert!(msg.contains(hint), "{what}: message lacks {hint:?}: {msg}");
    }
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
