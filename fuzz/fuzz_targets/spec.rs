//! Coverage-guided fuzzing of spec parsing and validation: any input must
//! either load or fail with an error naming the file, and a spec that loads
//! must build and reset a world without panicking.
//!
//! cargo +nightly fuzz run spec -- -max_total_time=60

#![no_main]

use encircle::rng::{self, Purpose};
use encircle::sim::World;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match encircle::spec::parse_str(text, "fuzz.ron") {
        Ok(spec) => {
            let mut w = World::new(&spec.world, &spec.target_motion, rng::stream(spec.seed, Purpose::Env, 0));
            let _ = w.reset();
        }
        Err(e) => assert!(e.to_string().starts_with("fuzz.ron"), "{e}"),
    }
});
