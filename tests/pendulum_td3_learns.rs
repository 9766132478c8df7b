//! Public learning check: TD3 on Gymnasium Pendulum-v1, 20,000 steps.
//!
//! Reference: RL Zoo's benchmark (DLR-RM/rl-baselines3-zoo, `benchmark.md`)
//! lists SB3's TD3 on Pendulum-v1 at a mean return of -151.855 ± 90.227
//! after 20k steps (750 deterministic evaluation episodes, one run). Our
//! setup is the DDPG check's (`pendulum_learns.rs`: networks [64, 64],
//! gamma 0.98, tau 0.005, batch 64, exploration sd 0.1, 1,000 random steps)
//! with TD3's defaults of Fujimoto et al. 2018 (smoothing noise 0.2 clipped
//! at 0.5, policy delay 2).

use encircle::rl::pendulum::{PendulumSetup, evaluate, train_td3};

const STEPS: usize = 20_000;

/// The criterion, as DDPG's: on each of seeds 0, 1, 2, the deterministic
/// policy after 20,000 steps has a mean return of at least -200 over 10
/// evaluation episodes and over 100 (start states drawn in sequence from
/// one seeded stream, as a Gymnasium evaluation does).
#[test]
fn td3_pendulum_learns_on_three_seeds() {
    let setup = PendulumSetup::default();
    for seed in 0..3u64 {
        let agent = train_td3(seed, STEPS, &setup);
        let r10 = evaluate(&agent, seed, 10);
        let r100 = evaluate(&agent, seed, 100);
        eprintln!("seed {seed}: TD3 mean return 10 episodes {r10:.1}, 100 episodes {r100:.1}");
        assert!(r10 >= -200.0, "seed {seed}: 10-episode mean return {r10:.1} < -200");
        assert!(r100 >= -200.0, "seed {seed}: 100-episode mean return {r100:.1} < -200");
    }
}
