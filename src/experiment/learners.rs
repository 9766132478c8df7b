//! The learners of one experiment (DDPG, or TD3 as `learner.algorithm`
//! says; a learned target's as `target_learner`, if set, says) as a
//! [`Controller`]: robots act on their own local observation; in
//! training every learner stores its transition and is updated once per
//! environment step (Section 4.1).

use super::episode::Controller;
use crate::env::{observation_dims, Env, StepOutcome};
use crate::math::Vec2;
use crate::nn::MlpCache;
use crate::rl::build::build_learner;
use crate::rng::LearnerStreams;
use crate::rl::{AgentDims, Learner, PeerTargets, Transition, UpdatePool};
use crate::spec::{CriticInput, Spec};
use super::error::{ExperimentError, Result};
use std::path::Path;

const ACT: usize = 2;

/// Robots `0..n` and, in Sim III, the target as learner `n`.
pub struct Learners {
    pub agents: Vec<Box<dyn Learner>>,
    n: usize,
    learned_target: bool,
    all_actions: bool,
    training: bool,
    pool: UpdatePool,
    obs: Vec<Vec<f32>>,
    next_obs: Vec<Vec<f32>>,
    actions: Vec<[f32; ACT]>,
    others: Vec<f32>,
    /// The other robots' next observations of one robot's transition.
    others_next_obs: Vec<f32>,
    caches: Vec<MlpCache>,
    /// Sum of the target learner's rewards and contacts in this episode.
    pub target_reward: f64,
    pub target_collisions: u32,
}

impl Learners {
    /// Whether the target is learner `n` (Sim III).
    pub fn has_learned_target(&self) -> bool {
        self.learned_target
    }

    /// Fresh learners for `spec`, initialised from the spec seed.
    pub fn for_spec(spec: &Spec, threads: usize) -> Self {
        let streams = crate::rng::training_streams(spec.seed, spec.learner_count());
        Self::with_dims(spec, &observation_dims(spec), streams.learners, threads)
    }

    /// Fresh learners for `spec`, one per observation length of `obs_dims`
    /// (the environment's, [`Env::observation_dims`]), learner `i` drawing
    /// from `streams[i]` (the run's, [`crate::rng::training_streams`]).
    pub fn with_dims(spec: &Spec, obs_dims: &[usize], streams: Vec<LearnerStreams>, threads: usize) -> Self {
        assert_eq!(obs_dims.len(), streams.len(), "one stream set per learner");
        let n = spec.world.robots;
        let learned_target = spec.target_motion.is_learned();
        // The robots' learner decides: only robots read robots.
        let all_actions = spec.learner.critic_input == CriticInput::AllActions;
        let mut agents: Vec<Box<dyn Learner>> = Vec::with_capacity(obs_dims.len());
        for ((i, &obs_dim), streams) in obs_dims.iter().enumerate().zip(streams) {
            // Only robots see the other robots' actions in their critic;
            // their replay rows keep the other robots' next observations.
            let centralised = i < n && all_actions;
            let others_act_dim = if centralised { ACT * (n - 1) } else { 0 };
            let others_obs_dim = if centralised { (0..n).filter(|&j| j != i).map(|j| obs_dims[j]).sum() } else { 0 };
            let dims = AgentDims { obs_dim, act_dim: ACT, others_act_dim, others_obs_dim };
            agents.push(build_learner(spec.learner_of(i), spec.world.dt, streams, dims, i as u32));
        }
        let others_obs_len = agents.iter().map(|a| a.dims().others_obs_dim).max().unwrap_or(0);
        let obs: Vec<Vec<f32>> = agents.iter().map(|a| vec![0.0; a.dims().obs_dim]).collect();
        let caches = agents.iter().map(|a| a.act_scratch()).collect();
        let k = agents.len();
        Learners {
            n,
            learned_target,
            all_actions,
            training: true,
            pool: UpdatePool::new(threads),
            next_obs: obs.clone(),
            obs,
            actions: vec![[0.0; ACT]; k],
            others: vec![0.0; ACT * (n - 1)],
            others_next_obs: vec![0.0; others_obs_len],
            caches,
            agents,
            target_reward: 0.0,
            target_collisions: 0,
        }
    }

    /// Number of robots (learners `0..robots()`; a learned target follows).
    pub fn robots(&self) -> usize {
        self.n
    }

    /// Switches between training (noisy actions, storing, updating) and
    /// evaluation (deterministic policies, no learning).
    pub fn set_training(&mut self, training: bool) {
        self.training = training;
    }

    /// Call at every episode start.
    pub fn start_episode(&mut self) {
        for a in &mut self.agents {
            a.reset_noise();
        }
        self.target_reward = 0.0;
        self.target_collisions = 0;
    }

    /// Every agent's observation of `env` into `out`.
    fn observe_all(env: &Env<'_>, out: &mut [Vec<f32>]) {
        for (i, o) in out.iter_mut().enumerate() {
            env.observe(i, o);
        }
    }

    /// The other robots' rows (actions or observations) in robot order,
    /// skipping robot `i`, side by side into `out`; returns the length.
    fn gather_others<T: AsRef<[f32]>>(rows: &[T], n: usize, i: usize, out: &mut [f32]) -> usize {
        let mut at = 0;
        for (j, a) in rows.iter().take(n).enumerate() {
            if j != i {
                let a = a.as_ref();
                out[at..at + a.len()].copy_from_slice(a);
                at += a.len();
            }
        }
        at
    }

    /// Whether any learner's critic is centralised (`AllActions`).
    pub fn centralised(&self) -> bool {
        self.all_actions
    }

    /// How many learners' target actors the centralised critics read: the
    /// robots with `AllActions`, none otherwise.
    fn peers(&self) -> usize {
        if self.all_actions { self.n } else { 0 }
    }

    /// Learner `i`'s diagnostics (see [`Learner::diagnostics`]), a
    /// centralised critic's peers read from the robots' current target
    /// actors (probes run between episodes, when no update is under way).
    pub fn diagnostics(&self, i: usize, rows: usize) -> Option<crate::rl::LearnerDiagnostics> {
        let peers: Vec<crate::nn::Mlp> = self.agents[..self.peers()].iter().map(|a| a.target_actor().clone()).collect();
        self.agents[i].diagnostics(rows, &PeerTargets::new(&peers))
    }

    /// Saves every policy (actor and critic, online and target) under `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(ExperimentError::io("create", dir))?;
        for (i, a) in self.agents.iter().enumerate() {
            super::output::write_atomic(&dir.join(policy_file(i, self.n)), &a.to_bytes())?;
        }
        Ok(())
    }

    /// Appends every learner's full training state (see
    /// [`Learner::write_state`]).
    pub fn write_state(&self, w: &mut crate::codec::Writer) {
        w.usize(self.agents.len());
        for a in &self.agents {
            a.write_state(w);
        }
    }

    pub fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        let k = r.usize("learner count")?;
        if k != self.agents.len() {
            return r.fail(format!("{k} learners, the spec has {}", self.agents.len()));
        }
        for a in &mut self.agents {
            a.read_state(r)?;
        }
        Ok(())
    }

    /// Errors if any learner's network parameters are not all finite.
    pub fn check_finite_params(&self) -> Result<(), crate::rl::LearnerError> {
        for a in &self.agents {
            a.check_finite_params()?;
        }
        Ok(())
    }

    /// Fault injection for tests: makes learner `i`'s actor produce NaN.
    #[cfg(feature = "fault-injection")]
    pub fn poison_actor(&mut self, i: usize) {
        self.agents[i].poison_actor();
    }

    /// Loads every policy saved by [`Learners::save`].
    pub fn load(&mut self, dir: &Path) -> Result<(), crate::rl::LearnerError> {
        let n = self.n;
        for (i, a) in self.agents.iter_mut().enumerate() {
            a.load(&dir.join(policy_file(i, n)))?;
        }
        Ok(())
    }

    /// Replaces the learned target's policy by the one saved under `dir`
    /// (the robots keep theirs). Errors if this run has no learned target.
    pub fn load_target(&mut self, dir: &Path) -> Result<()> {
        let n = self.n;
        match self.agents.get_mut(n) {
            Some(a) if self.learned_target => Ok(a.load(&dir.join(policy_file(n, n)))?),
            _ => Err(ExperimentError::NoLearnedTarget),
        }
    }
}

/// `robot_<i>.bin`, or `target.bin` for the Sim III target learner.
pub fn policy_file(i: usize, n: usize) -> String {
    if i < n { format!("robot_{i}.bin") } else { "target.bin".to_string() }
}

impl Controller for Learners {
    fn start_episode(&mut self) {
        Learners::start_episode(self);
    }

    fn act(&mut self, env: &Env<'_>, robots: &mut [Vec2], target: &mut Vec2) {
        Self::observe_all(env, &mut self.obs);
        for (i, a) in self.agents.iter_mut().enumerate() {
            let out = &mut self.actions[i];
            if self.training {
                a.act_noisy(&self.obs[i], out);
            } else {
                a.act(&self.obs[i], out, &mut self.caches[i]);
            }
        }
        for (i, r) in robots.iter_mut().enumerate() {
            *r = env.accel(i, &self.actions[i]);
        }
        if self.learned_target {
            *target = env.accel(self.n, &self.actions[self.n]);
        }
    }

    fn observe(&mut self, env: &Env<'_>, outcome: &StepOutcome) -> Result<()> {
        self.target_reward += outcome.target_reward;
        self.target_collisions += outcome.target_contacts;
        if !self.training {
            return Ok(());
        }
        let mut next_obs = std::mem::take(&mut self.next_obs);
        Self::observe_all(env, &mut next_obs);
        for i in 0..self.agents.len() {
            let robot = i < self.n;
            let reward = if robot { env.metrics()[i].reward.total } else { outcome.target_reward };
            // A centralised critic (MADDPG) stores the other robots' actions
            // and next observations; their next actions come from their
            // target actors at update time (see PAPER.md, critic input).
            let (mut k, mut ko) = (0, 0);
            if robot && self.all_actions {
                k = Self::gather_others(&self.actions, self.n, i, &mut self.others);
                ko = Self::gather_others(&next_obs, self.n, i, &mut self.others_next_obs);
            }
            let t = Transition {
                obs: &self.obs[i],
                action: &self.actions[i],
                others_action: &self.others[..k],
                reward: reward as f32,
                next_obs: &next_obs[i],
                others_next_obs: &self.others_next_obs[..ko],
                terminated: outcome.terminated,
                truncated: outcome.truncated,
            };
            self.agents[i].remember(&t);
        }
        self.next_obs = next_obs;
        let peers = self.peers();
        self.pool.update_all(&mut self.agents, peers)?;
        Ok(())
    }
}
