//! Public learning checks: DDPG and TD3 on Gymnasium Pendulum-v1, 20,000
//! steps each.
//!
//! References: RL Zoo's tuned SB3 DDPG reaches -190 ± 113 after 20,000
//! steps. For TD3, RL Zoo's benchmark (DLR-RM/rl-baselines3-zoo,
//! `benchmark.md`) lists SB3's TD3 on Pendulum-v1 at a mean return of
//! -151.855 ± 90.227 after 20k steps (750 deterministic evaluation
//! episodes of one trained agent).

use encircle::rl::Learner;
use encircle::rl::pendulum::{PendulumSetup, evaluate, train, train_td3};

const STEPS: usize = 20_000;

/// The criterion: on each of seeds 0, 1, 2, the deterministic policy after
/// 20,000 steps has a mean return of at least -200 over 10 evaluation
/// episodes (start states drawn in sequence from one seeded stream, as a
/// Gymnasium evaluation does). The 100-episode mean is checked too, so the
/// result does not rest on which 10 start states a seed draws (a 10-episode
/// mean of a well-trained policy has a standard deviation of about 35).
fn learns_on_three_seeds<L: Learner>(name: &str, train: impl Fn(u64, &PendulumSetup) -> L) {
    let setup = PendulumSetup::default();
    for seed in 0..3u64 {
        let agent = train(seed, &setup);
        let r10 = evaluate(&agent, seed, 10);
        let r100 = evaluate(&agent, seed, 100);
        eprintln!("{name} seed {seed}: mean return 10 episodes {r10:.1}, 100 episodes {r100:.1}");
        assert!(r10 >= -200.0, "{name} seed {seed}: 10-episode mean return {r10:.1} < -200");
        assert!(r100 >= -200.0, "{name} seed {seed}: 100-episode mean return {r100:.1} < -200");
    }
}

#[test]
fn pendulum_learns_on_three_seeds() {
    learns_on_three_seeds("DDPG", |seed, setup| train(seed, STEPS, setup));
}

/// TD3 in the DDPG check's setup (networks [64, 64], gamma 0.98, tau
/// 0.005, batch 64, exploration sd 0.1, 1,000 random steps) with the
/// defaults of Fujimoto et al. 2018 (smoothing noise 0.2 clipped at 0.5,
/// policy delay 2).
#[test]
fn td3_pendulum_learns_on_three_seeds() {
    learns_on_three_seeds("TD3", |seed, setup| train_td3(seed, STEPS, setup));
}
