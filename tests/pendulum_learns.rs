//! Public learning check: DDPG on Gymnasium Pendulum-v1, 20,000 steps.
//!
//! Reference: RL Zoo's tuned SB3 DDPG reaches -190 ± 113 after 20,000 steps.

use encircle::rl::pendulum::{PendulumSetup, evaluate, train};

const STEPS: usize = 20_000;

/// The criterion: on each of seeds 0, 1, 2, the deterministic policy after
/// 20,000 steps has a mean return of at least -200 over 10 evaluation
/// episodes (start states drawn in sequence from one seeded stream, as a
/// Gymnasium evaluation does). The 100-episode mean is checked too, so the
/// result does not rest on which 10 start states a seed draws (a 10-episode
/// mean of a well-trained policy has a standard deviation of about 35).
#[test]
fn pendulum_learns_on_three_seeds() {
    let setup = PendulumSetup::default();
    for seed in 0..3u64 {
        let agent = train(seed, STEPS, &setup);
        let r10 = evaluate(&agent, seed, 10);
        let r100 = evaluate(&agent, seed, 100);
        eprintln!("seed {seed}: mean return 10 episodes {r10:.1}, 100 episodes {r100:.1}");
        assert!(r10 >= -200.0, "seed {seed}: 10-episode mean return {r10:.1} < -200");
        assert!(r100 >= -200.0, "seed {seed}: 100-episode mean return {r100:.1} < -200");
    }
}
