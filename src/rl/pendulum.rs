//! Gymnasium `Pendulum-v1`, reimplemented exactly as documented, and the
//! training routine of the public learning checks (DDPG and TD3).
//!
//! Dynamics (g = 10, m = l = 1, dt = 0.05): torque `u` clipped to ±2,
//! `cost = angle_normalize(th)^2 + 0.1 thdot^2 + 0.001 u^2`,
//! `thdot' = clip(thdot + (3g/(2l) sin th + 3/(m l^2) u) dt, ±8)`,
//! `th' = th + thdot' dt`; reward `-cost`; observation
//! `[cos th, sin th, thdot]`; start `th ~ U(-pi, pi)`, `thdot ~ U(-1, 1)`;
//! episodes end by truncation after 200 steps (never terminate).

use crate::math::{self, PI};
use crate::rl::ddpg::{DdpgAgent, DdpgConfig};
use crate::rl::learner::{AgentDims, Learner};
use crate::rl::td3::{Td3Agent, Td3Config};
use crate::rl::noise::{NoiseConfig, NoiseProcess};
use crate::rl::replay::Transition;
use crate::rng::{self, Stream};

pub const G: f64 = 10.0;
pub const M: f64 = 1.0;
pub const L: f64 = 1.0;
pub const DT: f64 = 0.05;
pub const MAX_SPEED: f64 = 8.0;
pub const MAX_TORQUE: f64 = 2.0;
pub const MAX_EPISODE_STEPS: u32 = 200;

/// Pendulum-v1 state and its own random stream (for resets).
#[derive(Clone, Debug)]
pub struct Pendulum {
    pub th: f64,
    pub thdot: f64,
    pub t: u32,
    rng: Stream,
}

/// One step's outcome.
#[derive(Clone, Copy, Debug)]
pub struct Step {
    pub obs: [f32; 3],
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// `((x + pi) mod 2pi) - pi`.
pub fn angle_normalize(x: f64) -> f64 {
    math::wrap_pi(x)
}

impl Pendulum {
    pub fn new(rng: Stream) -> Self {
        Pendulum { th: 0.0, thdot: 0.0, t: 0, rng }
    }

    pub fn obs(&self) -> [f32; 3] {
        [math::cos(self.th) as f32, math::sin(self.th) as f32, self.thdot as f32]
    }

    /// Starts an episode: `th ~ U(-pi, pi)`, then `thdot ~ U(-1, 1)`.
    pub fn reset(&mut self) -> [f32; 3] {
        self.th = rng::uniform(&mut self.rng, -PI, PI);
        self.thdot = rng::uniform(&mut self.rng, -1.0, 1.0);
        self.t = 0;
        self.obs()
    }

    /// Applies torque `u` (N m, clipped to ±2).
    pub fn step(&mut self, u: f64) -> Step {
        let u = u.clamp(-MAX_TORQUE, MAX_TORQUE);
        let (th, thdot) = (self.th, self.thdot);
        let an = angle_normalize(th);
        let cost = an * an + 0.1 * thdot * thdot + 0.001 * (u * u);
        let newthdot = thdot + (3.0 * G / (2.0 * L) * math::sin(th) + 3.0 / (M * L * L) * u) * DT;
        let newthdot = newthdot.clamp(-MAX_SPEED, MAX_SPEED);
        self.th = th + newthdot * DT;
        self.thdot = newthdot;
        self.t += 1;
        Step { obs: self.obs(), reward: -cost, terminated: false, truncated: self.t >= MAX_EPISODE_STEPS }
    }
}

/// Hyperparameters of the pendulum check.
#[derive(Clone, Debug)]
pub struct PendulumSetup {
    pub ddpg: DdpgConfig,
    /// Steps with uniform random actions before the policy acts.
    pub random_steps: usize,
    /// Gradient updates per environment step once updates start.
    pub updates_per_step: usize,
    pub eval_episodes: u32,
}

impl Default for PendulumSetup {
    fn default() -> Self {
        PendulumSetup {
            ddpg: DdpgConfig {
                hidden: vec![64, 64],
                actor_lr: 1e-3,
                critic_lr: 1e-3,
                gamma: 0.98,
                tau: 0.005,
                batch_size: 64,
                buffer_capacity: 100_000,
                warmup: Some(1000),
                noise: NoiseConfig { process: NoiseProcess::Gaussian, sigma_start: 0.1, sigma_end: 0.1, decay_steps: 0, bound: crate::spec::NoiseBound::Clip },
                actor_output: crate::spec::ActorOutput::Tanh,
                actor_preact_l2: 0.0,
            },
            random_steps: 1000,
            updates_per_step: 1,
            eval_episodes: 10,
        }
    }
}

/// Mean undiscounted return of `episodes` deterministic-policy episodes on
/// one evaluation environment, reset before each episode, whose start states
/// come one after another from `rng::eval_stream(seed, 0)`. This is how
/// Gymnasium-based evaluations (RL Zoo's included) draw them: the
/// environment is seeded once and every `reset()` continues its generator.
pub fn evaluate(agent: &impl Learner, seed: u64, episodes: u32) -> f64 {
    let mut scratch = agent.act_scratch();
    let mut total = 0.0;
    let mut a = [0.0f32];
    let mut env = Pendulum::new(rng::eval_stream(seed, 0));
    for _ in 0..episodes {
        let mut obs = env.reset();
        loop {
            agent.act(&obs, &mut a, &mut scratch);
            let st = env.step(a[0] as f64 * MAX_TORQUE);
            total += st.reward;
            obs = st.obs;
            if st.terminated || st.truncated {
                break;
            }
        }
    }
    total / episodes as f64
}

/// The pendulum's learner dimensions.
pub const DIMS: AgentDims = AgentDims::independent(3, 1);

/// Trains a fresh DDPG agent (learner 0 of `seed`) for `steps` environment
/// steps and returns it.
pub fn train(seed: u64, steps: usize, setup: &PendulumSetup) -> DdpgAgent {
    train_learner(DdpgAgent::new(DIMS, &setup.ddpg, rng::learner_streams(seed, 0), 0), seed, steps, setup)
}

/// The TD3 setup of the check: the DDPG setup's networks, rates, buffer and
/// exploration, with TD3's defaults (Fujimoto et al. 2018: smoothing noise
/// 0.2 clipped at 0.5, policy delay 2; as SB3's TD3).
pub fn td3_config(setup: &PendulumSetup) -> Td3Config {
    Td3Config::new(setup.ddpg.clone(), &crate::spec::Td3Spec::default())
}

/// Trains a fresh TD3 agent (learner 0 of `seed`, [`td3_config`]) for
/// `steps` environment steps and returns it.
pub fn train_td3(seed: u64, steps: usize, setup: &PendulumSetup) -> Td3Agent {
    train_learner(Td3Agent::with_seed(DIMS, &td3_config(setup), seed, 0), seed, steps, setup)
}

/// Trains `agent` for `steps` environment steps on the environment of
/// `seed`: `setup.random_steps` uniform random actions, then the noisy
/// policy, `setup.updates_per_step` updates per step.
pub fn train_learner<L: Learner>(mut agent: L, seed: u64, steps: usize, setup: &PendulumSetup) -> L {
    let mut env = Pendulum::new(rng::env_stream(seed));
    let mut obs = env.reset();
    agent.reset_noise();
    let mut a = [0.0f32];
    for step in 0..steps {
        if step < setup.random_steps {
            agent.act_random(&mut a);
        } else {
            agent.act_noisy(&obs, &mut a);
        }
        let st = env.step(a[0] as f64 * MAX_TORQUE);
        agent.remember(&Transition {
            obs: &obs,
            action: &a,
            others_action: &[],
            reward: st.reward as f32,
            next_obs: &st.obs,
            others_next_obs: &[],
            terminated: st.terminated,
            truncated: st.truncated,
        });
        for _ in 0..setup.updates_per_step {
            agent.update(&crate::rl::PeerTargets::NONE).expect("pendulum update");
        }
        obs = st.obs;
        if st.terminated || st.truncated {
            obs = env.reset();
            agent.reset_noise();
        }
    }
    agent
}

/// Trains with the default [`PendulumSetup`] and returns the mean return of
/// 10 deterministic evaluation episodes.
pub fn train_and_evaluate(seed: u64, steps: usize) -> f64 {
    let setup = PendulumSetup::default();
    let agent = train(seed, steps, &setup);
    evaluate(&agent, seed, setup.eval_episodes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamics_match_gymnasium_formula() {
        let mut env = Pendulum::new(rng::env_stream(0));
        env.th = 1.0;
        env.thdot = 0.5;
        let st = env.step(3.0); // clipped to 2
        let cost = 1.0 + 0.1 * 0.25 + 0.001 * 4.0;
        assert!((st.reward + cost).abs() < 1e-12);
        let nd = 0.5 + (15.0 * libm::sin(1.0) + 3.0 * 2.0) * 0.05;
        assert!((env.thdot - nd).abs() < 1e-12);
        assert!((env.th - (1.0 + nd * 0.05)).abs() < 1e-12);
        assert!(!st.truncated && !st.terminated);
        for _ in 1..200 {
            let s = env.step(0.0);
            assert!(env.thdot.abs() <= 8.0);
            if env.t == 200 {
                assert!(s.truncated && !s.terminated);
            }
        }
    }
}
