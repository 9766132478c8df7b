//! TD3 (Fujimoto, van Hoof & Meger 2018, "Addressing function approximation
//! error in actor-critic methods"): DDPG with twin critics, target policy
//! smoothing and delayed actor updates. Not in the paper; an alternative
//! learner selected by `learner.algorithm: Td3((...))` (PAPER.md, "TD3").
//!
//! A TD3 learner is a DDPG learner ([`DdpgAgent`]: actor, critic 1, their
//! targets and optimisers, replay buffer, exploration noise, sampling
//! stream) plus a second critic with its target and optimiser, and a
//! stream for the smoothing noise. One [`Td3Agent::update`]:
//! 1. sample `batch_size` transitions uniformly (DDPG's sampling stream);
//! 2. target policy smoothing: `a' = clip(mu'(s') + clip(eps, -c, c), -1, 1)`
//!    with `eps ~ N(0, policy_noise^2)` per action component (`c =
//!    noise_clip`, smoothing stream, rows in order, components in order);
//!    clipped double-Q target `y = r + gamma * min(Q1'(s', a'), Q2'(s', a'))`,
//!    or `y = r` when the transition is *terminated*;
//! 3. critics 1 then 2: one Adam step each on `mean((Q_k(s, a) - y)^2)`;
//! 4. every `policy_delay`-th update (the 2nd, 4th, ... for a delay of 2,
//!    as in the authors' code): the actor step of DDPG on `-mean Q1(s,
//!    mu(s))` through the updated critic 1, and the soft updates
//!    `θ' ← τθ + (1−τ)θ'` of all three target networks (each in the same
//!    pass as its online network's Adam step). Between them the actor and
//!    every target network stand still.

use crate::nn::{Activation, Adam, AdamConfig, Mlp, MlpCache, Rows};
use crate::rl::ddpg::{critic_error, critic_step, set_action_columns, td_target, DdpgAgent, DdpgConfig};
use crate::rl::learner::{AgentDims, Learner, LearnerDiagnostics, LearnerError};
use crate::rl::policy_file;
use crate::rl::replay::Transition;
use crate::rng::{self, LearnerStreams, Stream};
use crate::spec::Td3Spec;

/// TD3 hyperparameters: DDPG's (every other field of the spec's `learner`
/// section) and TD3's own.
#[derive(Clone, Debug, PartialEq)]
pub struct Td3Config {
    pub ddpg: DdpgConfig,
    /// Sd of the target smoothing noise (action units).
    pub policy_noise: f64,
    /// Bound of the smoothing noise before it is added.
    pub noise_clip: f64,
    /// Critic updates per actor (and target) update, at least 1.
    pub policy_delay: u32,
}

impl Td3Config {
    pub fn new(ddpg: DdpgConfig, t: &Td3Spec) -> Self {
        Td3Config { ddpg, policy_noise: t.policy_noise, noise_clip: t.noise_clip, policy_delay: t.policy_delay }
    }
}

/// Diagnostics of one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Td3Stats {
    /// `mean((Q_k(s,a) - y)^2)` of critics 1 and 2 before their steps.
    pub critic_loss: [f64; 2],
    /// Mean `Q1(s, a)` over the minibatch (before the step).
    pub mean_q: f64,
    /// Mean clipped double-Q target `y`.
    pub mean_target: f64,
    /// `-mean Q1(s, mu(s))` on a delayed step, `None` between them.
    pub actor_loss: Option<f64>,
}

/// `min(q1, q2)`, NaN if either is (so a broken twin is reported, not
/// hidden by the other).
#[inline(always)]
pub fn clipped_double_q(q1: f32, q2: f32) -> f32 {
    if q1.is_nan() || q2.is_nan() {
        f32::NAN
    } else if q2 < q1 {
        q2
    } else {
        q1
    }
}

/// Target policy smoothing of the target actor's actions `a_next` into
/// `out`: `clip(a + clip(sigma * n, -c, c), -1, 1)` per component, one
/// standard normal `n` drawn from `rng` per component in order.
pub fn smooth_target_actions(a_next: &[f32], out: &mut [f32], rng: &mut Stream, sigma: f64, clip: f64) {
    for (o, &a) in out.iter_mut().zip(a_next) {
        let eps = (sigma * rng::normal(rng)).clamp(-clip, clip) as f32;
        *o = (a + eps).clamp(-1.0, 1.0);
    }
}

/// One TD3 learner (see the module docs).
#[derive(Clone, Debug)]
pub struct Td3Agent {
    pub config: Td3Config,
    /// Actor, critic 1, their targets and optimisers, replay buffer,
    /// exploration noise, sampling stream, update count, scratch.
    base: DdpgAgent,
    critic2: Mlp,
    critic2_target: Mlp,
    critic2_opt: Adam,
    /// Target policy smoothing noise.
    smoothing: Stream,
    /// Actor (and target) updates so far: `updates / policy_delay`.
    actor_updates: u64,
    last_stats: Option<Td3Stats>,
    /// Critic 1's target values of the minibatch (step 2).
    q_next: Vec<f32>,
    /// Smoothed target actions (`batch x act_dim`).
    target_action: Vec<f32>,
}

impl Td3Agent {
    /// Builds learner `learner_index` from DDPG's streams (`init` draws the
    /// actor, critic 1, then critic 2; targets are copies) and its
    /// smoothing stream ([`rng::learner_smoothing_stream`]). With the same
    /// streams, the actor and critic 1 start as DDPG's do.
    pub fn new(dims: AgentDims, config: &Td3Config, streams: LearnerStreams, smoothing: Stream, learner_index: u32) -> Self {
        assert!(config.policy_delay >= 1, "policy_delay must be at least 1");
        let LearnerStreams { mut init, noise, sampling } = streams;
        let base = DdpgAgent::from_init(dims, &config.ddpg, &mut init, noise, sampling, learner_index);
        let critic2 = Mlp::new(base.critic.sizes(), Activation::Identity, &mut init);
        let b = config.ddpg.batch_size;
        Td3Agent {
            config: config.clone(),
            critic2_opt: Adam::new(critic2.n_params(), AdamConfig { lr: config.ddpg.critic_lr, ..Default::default() }),
            critic2_target: critic2.clone(),
            critic2,
            base,
            smoothing,
            actor_updates: 0,
            last_stats: None,
            q_next: vec![0.0; b],
            target_action: vec![0.0; b * dims.act_dim],
        }
    }

    /// Learner `index` of `seed` with its standard streams.
    pub fn with_seed(dims: AgentDims, config: &Td3Config, seed: u64, index: u32) -> Self {
        Self::new(dims, config, rng::learner_streams(seed, index), rng::learner_smoothing_stream(seed, index), index)
    }

    pub fn actor(&self) -> &Mlp {
        &self.base.actor
    }
    /// Critic `k` (1 or 2) and its target.
    pub fn critic(&self, k: usize) -> (&Mlp, &Mlp) {
        match k {
            1 => (&self.base.critic, &self.base.critic_target),
            2 => (&self.critic2, &self.critic2_target),
            _ => panic!("TD3 has critics 1 and 2, not {k}"),
        }
    }
    pub fn actor_target(&self) -> &Mlp {
        &self.base.actor_target
    }
    /// Critic updates so far.
    pub fn updates(&self) -> u64 {
        self.base.updates
    }
    /// Actor updates so far.
    pub fn actor_updates(&self) -> u64 {
        self.actor_updates
    }
    /// Stats of the latest [`update`](Self::update) (`None` in warm-up).
    pub fn last_stats(&self) -> Option<Td3Stats> {
        self.last_stats
    }

    /// One TD3 update (see the module docs). `Ok(None)` during warm-up.
    /// Errors if a target, Q value or loss is not finite; the networks are
    /// then left as they were before the failing optimiser step.
    pub fn update(&mut self) -> Result<Option<Td3Stats>, LearnerError> {
        self.last_stats = None;
        if !self.base.warmed_up() {
            return Ok(None);
        }
        let AgentDims { obs_dim: od, act_dim: ad, others_act_dim: kd } = self.base.dims;
        let cin = od + ad + kd;
        let (b, gamma, tau) = (self.config.ddpg.batch_size, self.config.ddpg.gamma, self.config.ddpg.tau);
        let delayed = (self.base.updates + 1) % self.config.policy_delay as u64 == 0;

        // 1. sample and gather
        self.base.gather_minibatch();

        // 2. smoothed target actions, clipped double-Q targets
        let base = &mut self.base;
        let s = &mut base.s;
        let a_next = base.actor_target.forward_rows(Rows { data: &s.next_critic_in, ld: cin }, b, &mut s.actor_cache);
        smooth_target_actions(a_next, &mut self.target_action, &mut self.smoothing, self.config.policy_noise, self.config.noise_clip);
        set_action_columns(&mut s.next_critic_in, cin, od, &self.target_action, ad, false);
        let next = Rows { data: &s.next_critic_in, ld: cin };
        self.q_next.copy_from_slice(base.critic_target.forward_rows(next, b, &mut s.critic_cache));
        let q2_next = self.critic2_target.forward_rows(next, b, &mut s.critic_cache);
        let mut sum_y = 0.0f64;
        for r in 0..b {
            s.y[r] = td_target(s.reward[r], s.terminated[r], gamma, clipped_double_q(self.q_next[r], q2_next[r]));
            sum_y += s.y[r] as f64;
        }
        let mean_y = sum_y / b as f64;

        // 3. both critics; on a delayed step their targets ride along (the
        // actor step reads neither target).
        let (loss1, mean_q) = critic_error(&base.critic, &mut base.s, b, cin);
        base.check_critic_stats(mean_y, mean_q, loss1)?;
        let target1 = if delayed { Some(&mut base.critic_target) } else { None };
        critic_step(&mut base.critic, &mut base.critic_opt, target1, tau, &mut base.s, cin);
        let (loss2, mean_q2) = critic_error(&self.critic2, &mut base.s, b, cin);
        if !mean_q2.is_finite() {
            return Err(base.non_finite("critic 2 mean Q", mean_q2));
        }
        if !loss2.is_finite() {
            return Err(base.non_finite("critic 2 loss", loss2));
        }
        let target2 = if delayed { Some(&mut self.critic2_target) } else { None };
        critic_step(&mut self.critic2, &mut self.critic2_opt, target2, tau, &mut base.s, cin);

        // 4. delayed actor step through critic 1 (the target actor rides along)
        let actor_loss = if delayed { Some(base.actor_step()?) } else { None };
        if delayed {
            self.actor_updates += 1;
        }
        base.updates += 1;
        let st = Td3Stats { critic_loss: [loss1, loss2], mean_q, mean_target: mean_y, actor_loss };
        self.last_stats = Some(st);
        Ok(Some(st))
    }

    /// [`LearnerDiagnostics`] as DDPG's, with critic 1 for the Q values,
    /// loss and critic norm, and the clipped double-Q target without the
    /// smoothing noise (probing draws no stream: it never changes training).
    pub fn diagnostics(&self, rows: usize) -> Option<LearnerDiagnostics> {
        let cin = self.critic2.in_dim();
        let (t1, t2) = (&self.base.critic_target, &self.critic2_target);
        self.base.diagnostics_with(rows, |next, k, cache| {
            let q1 = t1.forward_rows(Rows { data: next, ld: cin }, k, cache).to_vec();
            let q2 = t2.forward_rows(Rows { data: next, ld: cin }, k, cache);
            q1.iter().zip(q2).map(|(&a, &b)| clipped_double_q(a, b)).collect()
        })
    }

    fn nets(&self) -> [&Mlp; 6] {
        let b = &self.base;
        [&b.actor, &b.critic, &self.critic2, &b.actor_target, &b.critic_target, &self.critic2_target]
    }

    /// Policy file bytes: [`policy_file`] format, magic [`policy_file::TD3`],
    /// 6 networks (actor, critic 1, critic 2, then their targets).
    pub fn to_bytes(&self) -> Vec<u8> {
        policy_file::encode(policy_file::TD3, &self.nets())
    }

    /// Loads [`to_bytes`](Self::to_bytes) output (a DDPG file is refused
    /// by name).
    pub fn load_bytes(&mut self, bytes: &[u8], path: &str) -> Result<(), LearnerError> {
        let loaded = policy_file::decode(bytes, policy_file::TD3, &self.nets(), self.base.learner_index, path)?;
        let b = &mut self.base;
        let targets = [&mut b.actor, &mut b.critic, &mut self.critic2, &mut b.actor_target, &mut b.critic_target, &mut self.critic2_target];
        for (net, params) in targets.into_iter().zip(&loaded) {
            net.params_mut().copy_from_slice(params);
        }
        Ok(())
    }

    /// Appends the whole state: tag `TD3A`, the DDPG part (`AGNT`: actor,
    /// critic 1 and targets, both optimisers, buffer, noise, sampling
    /// stream, update count), critic 2 and its target, critic 2's
    /// optimiser, the smoothing stream and the actor update count.
    pub fn write_state(&self, w: &mut crate::codec::Writer) {
        w.tag(b"TD3A");
        self.base.write_state(w);
        w.f32s(self.critic2.params());
        w.f32s(self.critic2_target.params());
        self.critic2_opt.write_state(w);
        w.stream(&self.smoothing);
        w.u64(self.actor_updates);
    }

    /// Restores what [`write_state`](Self::write_state) wrote into an
    /// agent built from the same spec.
    pub fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        r.tag(b"TD3A")?;
        self.base.read_state(r)?;
        r.f32s_into("critic 2 parameters", self.critic2.params_mut())?;
        r.f32s_into("target critic 2 parameters", self.critic2_target.params_mut())?;
        self.critic2_opt.read_state(r)?;
        r.stream_into("smoothing stream", &mut self.smoothing)?;
        self.actor_updates = r.u64("actor update count")?;
        let expected = self.base.updates / self.config.policy_delay as u64;
        if self.actor_updates != expected {
            return r.fail(format!("{} actor updates after {} critic updates, policy_delay {} gives {expected}", self.actor_updates, self.base.updates, self.config.policy_delay));
        }
        self.last_stats = None;
        Ok(())
    }

    /// Errors naming the first network whose parameters are not all finite.
    pub fn check_finite_params(&self) -> Result<(), LearnerError> {
        self.base.check_finite_params()?;
        for (net, name) in [(&self.critic2, "critic 2 weights"), (&self.critic2_target, "target critic 2 weights")] {
            if let Some(&bad) = net.params().iter().find(|p| !p.is_finite()) {
                return Err(self.base.non_finite(name, bad as f64));
            }
        }
        Ok(())
    }
}

impl Learner for Td3Agent {
    fn dims(&self) -> AgentDims {
        self.base.dims
    }
    fn act_scratch(&self) -> MlpCache {
        self.base.act_scratch()
    }
    fn act(&self, obs: &[f32], out: &mut [f32], scratch: &mut MlpCache) {
        self.base.act(obs, out, scratch)
    }
    fn act_noisy(&mut self, obs: &[f32], out: &mut [f32]) {
        self.base.act_noisy(obs, out)
    }
    fn act_random(&mut self, out: &mut [f32]) {
        self.base.act_random(out)
    }
    fn reset_noise(&mut self) {
        self.base.reset_noise()
    }
    fn remember(&mut self, t: &Transition<'_>) {
        self.base.remember(t)
    }
    fn update(&mut self) -> Result<(), LearnerError> {
        Td3Agent::update(self).map(|_| ())
    }
    fn check_finite_params(&self) -> Result<(), LearnerError> {
        Td3Agent::check_finite_params(self)
    }
    fn diagnostics(&self, rows: usize) -> Option<LearnerDiagnostics> {
        Td3Agent::diagnostics(self, rows)
    }
    fn to_bytes(&self) -> Vec<u8> {
        Td3Agent::to_bytes(self)
    }
    fn load_bytes(&mut self, bytes: &[u8], path: &str) -> Result<(), LearnerError> {
        Td3Agent::load_bytes(self, bytes, path)
    }
    fn write_state(&self, w: &mut crate::codec::Writer) {
        Td3Agent::write_state(self, w)
    }
    fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        Td3Agent::read_state(self, r)
    }
    #[cfg(feature = "fault-injection")]
    fn poison_actor(&mut self) {
        self.base.poison_actor()
    }
    fn index(&self) -> u32 {
        self.base.learner_index
    }
    fn updates(&self) -> u64 {
        self.base.updates
    }
    fn exploration_sigma(&self) -> f64 {
        Learner::exploration_sigma(&self.base)
    }
}
