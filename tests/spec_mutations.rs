//! Mutation testing of spec parsing and validation on stable Rust (the
//! coverage-guided `cargo fuzz` target is in `fuzz/`): thousands of seeded
//! random edits of every reproduction spec must each either load (and then
//! build and reset a world, or report a spawn error) or be rejected with an
//! error naming the file; nothing may panic or hang. `MUT_DEBUG=1` writes
//! each mutant to /tmp/last_mutant.ron before trying it (to find a hang).

use encircle::rng::{self, Purpose};
use encircle::sim::World;
use encircle::spec::parse_str;

/// Replacement fragments that hit numbers, types, enum names and structure.
const FRAGMENTS: [&str; 16] = ["0", "-1", "1e309", "NaN", "inf", "0.0", "99999999999", "\"x\"", "(", ")", ",", "Some(", "None", "[]", "Learned", "true"];

fn mutate(text: &str, r: &mut rng::Stream) -> String {
    let mut b = text.as_bytes().to_vec();
    for _ in 0..1 + rng::below(r, 3) {
        let at = rng::below(r, b.len());
        match rng::below(r, 4) {
            0 => {
                b[at] = b" (),:0123456789.-eaSN"[rng::below(r, 21)];
            }
            1 => {
                let end = (at + 1 + rng::below(r, 12)).min(b.len());
                b.drain(at..end);
            }
            2 => {
                let f = FRAGMENTS[rng::below(r, FRAGMENTS.len())];
                b.splice(at..at, f.bytes());
            }
            _ => {
                // Replace the number that starts at or after `at`.
                if let Some(s) = (at..b.len()).find(|&i| b[i].is_ascii_digit()) {
                    let e = (s..b.len()).find(|&i| !(b[i].is_ascii_digit() || b[i] == b'.')).unwrap_or(b.len());
                    let f = FRAGMENTS[rng::below(r, 7)];
                    b.splice(s..e, f.bytes());
                }
            }
        }
        if b.is_empty() {
            break;
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

#[test]
fn mutated_specs_load_or_fail_with_a_named_error_and_never_panic() {
    let dir = format!("{}/reproductions", env!("CARGO_MANIFEST_DIR"));
    let mut r = rng::stream(2024, Purpose::Baseline, 99);
    let (mut loaded, mut rejected) = (0, 0);
    for name in ["sim1_no_priority", "sim1_priority", "sim2_moving", "sim3_escaping"] {
        let text = std::fs::read_to_string(format!("{dir}/{name}.ron")).unwrap();
        for _ in 0..1000 {
            let m = mutate(&text, &mut r);
            if std::env::var("MUT_DEBUG").is_ok() { std::fs::write("/tmp/last_mutant.ron", &m).unwrap(); }
            match parse_str(&m, "mutant.ron") {
                Ok(spec) => {
                    loaded += 1;
                    let mut w = World::new(&spec.world, &spec.target_motion, rng::stream(spec.seed, Purpose::Env, 0));
                    if w.reset().is_ok() {
                        w.step(&vec![encircle::math::Vec2::zeros(); spec.world.robots], encircle::math::Vec2::zeros());
                    }
                }
                Err(e) => {
                    rejected += 1;
                    assert!(e.to_string().starts_with("mutant.ron"), "error does not name the file: {e}\n--- spec:\n{m}");
                }
            }
        }
    }
    eprintln!("{loaded} mutants loaded, {rejected} rejected");
    assert!(loaded > 100 && rejected > 1000, "the mutations should exercise both outcomes ({loaded} loaded, {rejected} rejected)");
}
