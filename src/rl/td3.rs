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
//!    or `y = r` when the transition is *terminated*. A centralised critic
//!    (`critic_input: AllActions`) takes the peers' next actions as DDPG's
//!    does: their target actors on their stored next observations, clipped
//!    to [-1, 1] and *not* smoothed (the smoothing noise is this learner's
//!    own and regularises its own action only; the smoothing stream draws
//!    `batch x act_dim` normals per update either way);
//! 3. critics 1 then 2: one Adam step each on `mean((Q_k(s, a) - y)^2)`;
//! 4. every `policy_delay`-th update (the 2nd, 4th, ... for a delay of 2,
//!    as in the authors' code): the actor step of DDPG on `-mean Q1(s,
//!    mu(s))` through the updated critic 1, and the soft updates
//!    `θ' ← τθ + (1−τ)θ'` of all three target networks (each in the same
//!    pass as its online network's Adam step). Between them the actor and
//!    every target network stand still.

use crate::nn::{Activation, Adam, AdamConfig, Mlp, MlpCache, Rows};
use crate::rl::ddpg::{critic_error, critic_step, set_action_columns, td_target, DdpgAgent, DdpgConfig};
use crate::rl::learner::{AgentDims, Learner, LearnerDiagnostics, LearnerError, PeerTargets};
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
    /// Builds learner `learner_index` from its streams: DDPG's three as
    /// DDPG uses them (`init` draws the actor, critic 1, then critic 2;
    /// targets are copies) and `smoothing` for the target policy smoothing.
    /// With the same streams, the actor and critic 1 start as DDPG's do.
    pub fn new(dims: AgentDims, config: &Td3Config, streams: LearnerStreams, learner_index: u32) -> Self {
        assert!(config.policy_delay >= 1, "policy_delay must be at least 1");
        let LearnerStreams { mut init, noise, sampling, smoothing } = streams;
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
        Self::new(dims, config, rng::learner_streams(seed, index), index)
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

    /// One update of an independent learner: [`update_with`](Self::update_with)
    /// without peers.
    pub fn update(&mut self) -> Result<Option<Td3Stats>, LearnerError> {
        self.update_with(&PeerTargets::NONE)
    }

    /// One TD3 update (see the module docs), the peers' next actions from
    /// `peers`. `Ok(None)` during warm-up. Errors if a target, Q value or
    /// loss is not finite; the networks are then left as they were before
    /// the failing optimiser step.
    pub fn update_with(&mut self, peers: &PeerTargets<'_>) -> Result<Option<Td3Stats>, LearnerError> {
        self.last_stats = None;
        if !self.base.warmed_up() {
            return Ok(None);
        }
        let AgentDims { obs_dim: od, act_dim: ad, others_act_dim: kd, .. } = self.base.dims;
        let cin = od + ad + kd;
        let (b, gamma, tau) = (self.config.ddpg.batch_size, self.config.ddpg.gamma, self.config.ddpg.tau);
        let delayed = (self.base.updates + 1) % self.config.policy_delay as u64 == 0;

        // 1. sample and gather, the peers' (unsmoothed) target actions
        self.base.gather_minibatch();
        self.base.peer_next_actions(peers);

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
    pub fn diagnostics(&self, rows: usize, peers: &PeerTargets<'_>) -> Option<LearnerDiagnostics> {
        let cin = self.critic2.in_dim();
        let (t1, t2) = (&self.base.critic_target, &self.critic2_target);
        self.base.diagnostics_with(rows, peers, |next, k, cache| {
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
    fn update(&mut self, peers: &PeerTargets<'_>) -> Result<(), LearnerError> {
        Td3Agent::update_with(self, peers).map(|_| ())
    }
    fn target_actor(&self) -> &Mlp {
        &self.base.actor_target
    }
    fn check_finite_params(&self) -> Result<(), LearnerError> {
        Td3Agent::check_finite_params(self)
    }
    fn diagnostics(&self, rows: usize, peers: &PeerTargets<'_>) -> Option<LearnerDiagnostics> {
        Td3Agent::diagnostics(self, rows, peers)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::LearnerSpec;

    fn dims() -> AgentDims {
        AgentDims::independent(5, 2)
    }

    /// The spec's defaults with hidden [16, 16], batch 8, a 50-transition
    /// buffer, warm-up 20 and `policy_delay`.
    fn config(policy_delay: u32) -> Td3Config {
        let l = LearnerSpec { hidden: vec![16, 16], batch_size: 8, buffer_capacity: 50, warmup: Some(20), ..Default::default() };
        Td3Config::new(DdpgConfig::from_learner_spec(&l, 0.1), &Td3Spec { policy_delay, ..Td3Spec::default() })
    }

    /// Learner `idx` of `seed` with `n` random transitions stored.
    fn filled(seed: u64, idx: u32, n: usize, policy_delay: u32) -> Td3Agent {
        let mut a = Td3Agent::with_seed(dims(), &config(policy_delay), seed, idx);
        let mut r = rng::stream(seed, rng::Purpose::Env, idx);
        let mut u = |k: usize| (0..k).map(|_| rng::uniform(&mut r, -1.0, 1.0) as f32).collect::<Vec<_>>();
        for i in 0..n {
            let (o, ac, no, rw) = (u(5), u(2), u(5), u(1));
            let t = Transition { obs: &o, action: &ac, others_action: &[], reward: rw[0], next_obs: &no, others_next_obs: &[], terminated: i % 7 == 0, truncated: i % 11 == 0 };
            a.remember(&t);
        }
        a
    }

    #[test]
    fn the_clipped_double_q_is_the_smaller_twin_and_never_hides_a_nan() {
        assert_eq!(clipped_double_q(1.0, 2.0), 1.0);
        assert_eq!(clipped_double_q(3.0, -1.0), -1.0);
        assert!(clipped_double_q(f32::NAN, 0.0).is_nan());
        assert!(clipped_double_q(0.0, f32::NAN).is_nan());
    }

    /// The smoothing noise is clipped to ±noise_clip before it is added, and
    /// the smoothed action to [-1, 1]; with sd 0 it is the target action.
    #[test]
    fn smoothing_noise_is_clipped_and_the_action_stays_in_the_box() {
        let mut r = rng::stream(1, rng::Purpose::LearnerSmoothing, 0);
        let a = vec![0.0f32; 1000];
        let mut out = vec![0.0f32; 1000];
        smooth_target_actions(&a, &mut out, &mut r, 10.0, 0.5);
        assert!(out.iter().all(|&v| (-0.5..=0.5).contains(&v)), "noise beyond the clip");
        let at_clip = out.iter().filter(|v| v.abs() == 0.5).count();
        assert!(at_clip > 900, "sd 10 clipped at 0.5: almost every draw sits at the clip, {at_clip} of 1000");
        smooth_target_actions(&[0.9, -0.95, 1.7], &mut out[..3], &mut r, 10.0, 0.5);
        assert!(out[..3].iter().all(|&v| (-1.0..=1.0).contains(&v)), "{:?}", &out[..3]);
        assert_eq!(out[2], 1.0, "a linear actor's 1.7 plus at most 0.5 is still clipped to 1");
        smooth_target_actions(&[0.3, -1.4], &mut out[..2], &mut r, 0.0, 0.5);
        assert_eq!(&out[..2], &[0.3, -1.0]);
    }

    /// An update's TD target is `r + gamma min(Q1', Q2')` at the smoothed
    /// target action, recomputed here from a copy of the learner.
    #[test]
    fn the_td_target_is_the_smaller_twin_at_the_smoothed_target_action() {
        let mut a = filled(3, 0, 50, 2);
        // Trained apart (the targets start as the initial networks), so that
        // each twin is the smaller on some rows.
        for _ in 0..300 {
            a.update().unwrap();
        }
        let mut p = a.clone();
        let st = a.update().unwrap().expect("past warm-up");
        let (od, ad) = (5, 2);
        let cin = 7;
        let b = 8;
        p.base.gather_minibatch();
        let next_rows = p.base.s.next_critic_in.clone();
        let mut cache = MlpCache::new(&p.base.actor, b);
        let a_next = p.base.actor_target.forward_rows(Rows { data: &next_rows, ld: cin }, b, &mut cache).to_vec();
        let mut smoothed = vec![0.0f32; b * ad];
        smooth_target_actions(&a_next, &mut smoothed, &mut p.smoothing, 0.2, 0.5);
        for (s, n) in smoothed.iter().zip(&a_next) {
            assert!((s - n).abs() <= 0.5 + 1e-6 && s.abs() <= 1.0);
        }
        assert_ne!(smoothed, a_next, "the target action is smoothed");
        let mut next = next_rows;
        set_action_columns(&mut next, cin, od, &smoothed, ad, false);
        let mut cc = MlpCache::new(&p.base.critic, b);
        let q1 = p.base.critic_target.forward_rows(Rows { data: &next, ld: cin }, b, &mut cc).to_vec();
        let q2 = p.critic2_target.forward_rows(Rows { data: &next, ld: cin }, b, &mut cc).to_vec();
        assert!(q1.iter().zip(&q2).any(|(x, y)| x < y) && q1.iter().zip(&q2).any(|(x, y)| y < x), "both twins are the smaller somewhere: {q1:?} {q2:?}");
        let gamma = p.config.ddpg.gamma;
        let mut sum = 0.0f64;
        for r in 0..b {
            let (rew, term) = (p.base.s.reward[r], p.base.s.terminated[r]);
            let y = td_target(rew, term, gamma, q1[r].min(q2[r]));
            assert!(y <= td_target(rew, term, gamma, q1[r]) && y <= td_target(rew, term, gamma, q2[r]));
            sum += y as f64;
        }
        assert_eq!(st.mean_target, sum / b as f64, "the update's mean target, to the bit");
    }

    /// Between delayed steps the actor and every target network stand still
    /// while both critics learn; every `policy_delay`-th update moves them.
    #[test]
    fn the_actor_and_the_targets_move_only_every_policy_delay_updates() {
        let mut a = filled(4, 1, 50, 3);
        let frozen = |a: &Td3Agent| [a.actor(), a.actor_target(), a.critic(1).1, a.critic(2).1].map(|n| n.params().to_vec());
        let critics = |a: &Td3Agent| [a.critic(1).0, a.critic(2).0].map(|n| n.params().to_vec());
        for cycle in 0..3u64 {
            for k in 1..=3u64 {
                let (before, cbefore) = (frozen(&a), critics(&a));
                let st = a.update().unwrap().unwrap();
                let (after, cafter) = (frozen(&a), critics(&a));
                assert!(cbefore[0] != cafter[0] && cbefore[1] != cafter[1], "both critics step every update");
                if k < 3 {
                    assert_eq!(before, after, "cycle {cycle}, update {k}: actor and targets unchanged");
                    assert!(st.actor_loss.is_none());
                } else {
                    for (i, (x, y)) in before.iter().zip(&after).enumerate() {
                        assert_ne!(x, y, "cycle {cycle}: network {i} moves on the delayed step");
                    }
                    assert!(st.actor_loss.is_some());
                }
                assert_eq!(a.actor_updates(), cycle + k / 3);
            }
        }
        assert_eq!(a.updates(), 9);
    }

    /// A learner restored from a checkpoint taken between two delayed
    /// steps continues to the same bytes as the original.
    #[test]
    fn a_restored_checkpoint_continues_to_identical_bytes() {
        let mut a = filled(5, 2, 40, 2);
        for _ in 0..5 {
            a.update().unwrap();
        }
        let mut w = crate::codec::Writer::default();
        Learner::write_state(&a, &mut w);
        let mut restored = Td3Agent::with_seed(dims(), &config(2), 5, 2);
        restored.read_state(&mut crate::codec::Reader::new(&w.bytes)).unwrap();
        assert_eq!(restored.to_bytes(), a.to_bytes());
        assert_eq!((restored.updates(), restored.actor_updates()), (5, 2));
        for _ in 0..7 {
            a.update().unwrap();
            restored.update().unwrap();
            a.act_noisy(&[0.1; 5], &mut [0.0; 2]);
            restored.act_noisy(&[0.1; 5], &mut [0.0; 2]);
        }
        assert_eq!(restored.to_bytes(), a.to_bytes(), "networks after resuming");
        let (mut w1, mut w2) = (crate::codec::Writer::default(), crate::codec::Writer::default());
        a.write_state(&mut w1);
        restored.write_state(&mut w2);
        assert!(w1.bytes == w2.bytes, "the whole state (optimisers, buffer, every stream, counters)");
        // A DDPG learner's state is no TD3 state, and vice versa.
        let ddpg = DdpgAgent::new(dims(), &config(2).ddpg, rng::learner_streams(5, 2), 2);
        let mut dw = crate::codec::Writer::default();
        ddpg.write_state(&mut dw);
        assert!(restored.read_state(&mut crate::codec::Reader::new(&dw.bytes)).is_err());
        let mut ddpg = ddpg;
        assert!(ddpg.read_state(&mut crate::codec::Reader::new(&w1.bytes)).is_err());
    }

    /// Policy files round-trip, and a file of the other algorithm is refused
    /// naming the file and both algorithms.
    #[test]
    fn a_policy_file_of_the_other_algorithm_is_refused_by_name() {
        let mut a = filled(6, 0, 40, 2);
        for _ in 0..4 {
            a.update().unwrap();
        }
        let dir = std::env::temp_dir().join(format!("encircle_td3_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (td3_file, ddpg_file) = (dir.join("td3.bin"), dir.join("ddpg.bin"));
        a.save(&td3_file).unwrap();
        let mut fresh = Td3Agent::with_seed(dims(), &config(2), 99, 0);
        fresh.load(&td3_file).unwrap();
        assert_eq!(fresh.to_bytes(), a.to_bytes());
        let mut ddpg = DdpgAgent::new(dims(), &config(2).ddpg, rng::learner_streams(6, 0), 0);
        ddpg.save(&ddpg_file).unwrap();
        let e = fresh.load(&ddpg_file).unwrap_err().to_string();
        assert!(e.contains(&ddpg_file.display().to_string()) && e.contains("a DDPG policy file") && e.contains("this learner is TD3"), "{e}");
        let e = ddpg.load(&td3_file).unwrap_err().to_string();
        assert!(e.contains(&td3_file.display().to_string()) && e.contains("a TD3 policy file") && e.contains("this learner is DDPG"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Same streams, same start: TD3's actor and critic 1 are DDPG's
    /// initial networks, and critic 2 is drawn after them.
    #[test]
    fn the_actor_and_critic_1_start_as_ddpgs() {
        let t = Td3Agent::with_seed(dims(), &config(2), 7, 1);
        let d = DdpgAgent::new(dims(), &config(2).ddpg, rng::learner_streams(7, 1), 1);
        assert_eq!(t.actor().params(), d.actor().params());
        assert_eq!(t.critic(1).0.params(), d.critic().params());
        assert_ne!(t.critic(2).0.params(), d.critic().params());
    }

    #[test]
    fn probing_diagnostics_never_changes_training() {
        let (mut a, mut b) = (filled(5, 1, 50, 2), filled(5, 1, 50, 2));
        for k in 0..30 {
            a.update().unwrap();
            b.update().unwrap();
            if k % 7 == 0 {
                let d = b.diagnostics(256, &PeerTargets::NONE).unwrap();
                assert_eq!(d.rows, 50);
                assert!(d.critic_loss.is_finite() && d.actor_norm > 0.0);
            }
        }
        assert_eq!(a.to_bytes(), b.to_bytes());
    }

    #[test]
    fn a_nan_reward_is_reported_as_the_td_target() {
        let mut a = Td3Agent::with_seed(dims(), &config(2), 8, 3);
        let z = [0.0f32; 5];
        for _ in 0..50 {
            let t = Transition { obs: &z, action: &[0.0; 2], others_action: &[], reward: f32::NAN, next_obs: &z, others_next_obs: &[], terminated: false, truncated: false };
            a.remember(&t);
        }
        let before = a.to_bytes();
        let e = a.update().unwrap_err().to_string();
        assert!(e.contains("learner 3") && e.contains("TD target"), "{e}");
        assert_eq!(a.to_bytes(), before, "no network moved");
    }
}
