//! Independent DDPG learner (Lillicrap et al. 2016) with a centralised-input
//! critic: the critic sees `[obs, own action, others' actions]`, the actor
//! sees `obs` only.
//!
//! One [`DdpgAgent::update`]:
//! 1. sample `batch_size` transitions uniformly (own sampling stream);
//! 2. `y = r + gamma * Q'(s', [mu'(s'), mu'_j(o'_j) for every peer j])`, or
//!    `y = r` when the transition is *terminated* (truncation never masks).
//!    The peers' next actions exist only for a centralised critic
//!    (`critic_input: AllActions`, MADDPG): their target actors, as they
//!    stood before this environment step's updates ([`PeerTargets`]), on
//!    their next observations stored in the sampled rows, each clipped to
//!    [-1, 1] as the peer itself acts;
//! 3. critic: one Adam step on `mean((Q(s, [a, others]) - y)^2)`;
//! 4. actor: one Adam step on `-mean Q(s, [mu(s), others])` using the
//!    *updated* critic, with dQ/da back-propagated through the critic (the
//!    critic's parameters are not touched by this pass);
//! 5. soft updates `θ' ← τθ + (1−τ)θ'` of both target networks (each done
//!    in the same pass as its online network's Adam step).

use crate::nn::{Activation, Adam, AdamConfig, Mlp, MlpCache, MlpGrads, Rows};
use crate::rl::noise::{Noise, NoiseConfig, NoiseProcess};
use crate::rl::learner::{AgentDims, Learner, LearnerDiagnostics, LearnerError, PeerTargets};
use crate::rl::policy_file;
use crate::rl::replay::{ReplayBuffer, Transition};
use crate::rng::{LearnerStreams, Stream};
use crate::spec::{ActorOutput, LearnerSpec, NoiseSpec};
use serde::{Deserialize, Serialize};

/// DDPG hyperparameters as plain values, converted once from the spec's
/// `learner` section (which holds every default) by
/// [`DdpgConfig::from_learner_spec`].
#[derive(Clone, Debug, PartialEq)]
pub struct DdpgConfig {
    /// Hidden layer widths of actor and critic.
    pub hidden: Vec<usize>,
    /// Actor Adam learning rate.
    pub actor_lr: f32,
    /// Critic Adam learning rate.
    pub critic_lr: f32,
    /// Discount factor per step.
    pub gamma: f32,
    /// Soft target-update rate τ per update.
    pub tau: f32,
    /// Minibatch size.
    pub batch_size: usize,
    /// Replay capacity in transitions.
    pub buffer_capacity: usize,
    /// Transitions stored before updates start; `None` = `buffer_capacity`
    /// ("start when the buffer is full"). Updates also wait for
    /// `batch_size` transitions.
    pub warmup: Option<usize>,
    /// Exploration noise.
    pub noise: NoiseConfig,
    /// The actor's output bound (tanh, or linear with inverted gradients).
    pub actor_output: ActorOutput,
    /// Weight of the penalty on the actor's squared pre-activation output.
    pub actor_preact_l2: f32,
}

impl DdpgConfig {
    /// The spec's learner section as plain values; `dt` (s) is the step of
    /// the Ornstein-Uhlenbeck noise process.
    pub fn from_learner_spec(l: &LearnerSpec, dt: f64) -> Self {
        let noise = match l.noise {
            NoiseSpec::Gaussian { sigma_start, sigma_end, decay_steps } => {
                NoiseConfig { process: NoiseProcess::Gaussian, sigma_start, sigma_end, decay_steps, bound: l.noise_bound }
            }
            NoiseSpec::OrnsteinUhlenbeck { theta, sigma_start, sigma_end, decay_steps } => {
                NoiseConfig { process: NoiseProcess::OrnsteinUhlenbeck { theta, dt }, sigma_start, sigma_end, decay_steps, bound: l.noise_bound }
            }
        };
        DdpgConfig {
            hidden: l.hidden.clone(),
            actor_lr: l.actor_lr as f32,
            critic_lr: l.critic_lr as f32,
            gamma: l.gamma as f32,
            tau: l.tau as f32,
            batch_size: l.batch_size,
            buffer_capacity: l.buffer_capacity,
            warmup: l.warmup,
            noise,
            actor_output: l.actor_output,
            actor_preact_l2: l.actor_preact_l2 as f32,
        }
    }

    /// Effective warm-up length.
    pub fn warmup_len(&self) -> usize {
        self.warmup.unwrap_or(self.buffer_capacity).max(self.batch_size).max(1)
    }
}

/// Diagnostics of one update.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// `mean((Q(s,a) - y)^2)` before the critic step.
    pub critic_loss: f64,
    /// Mean of `Q(s, a)` over the minibatch (before the critic step).
    pub mean_q: f64,
    /// Mean TD target `y`.
    pub mean_target: f64,
    /// `-mean Q(s, mu(s))` (updated critic, before the actor step).
    pub actor_loss: f64,
}


/// Writes `actions` (`rows x ad`) into columns `od..od + ad` of the
/// `rows x cin` matrix `m`, clipped to [-1, 1] if `clip`.
pub(super) fn set_action_columns(m: &mut [f32], cin: usize, od: usize, actions: &[f32], ad: usize, clip: bool) {
    for (row, a) in m.chunks_exact_mut(cin).zip(actions.chunks_exact(ad)) {
        for (d, &v) in row[od..od + ad].iter_mut().zip(a) {
            *d = if clip { v.clamp(-1.0, 1.0) } else { v };
        }
    }
}

/// Inverting gradients (Hausknecht & Stone 2016, eq. 5) on `d = dLoss/da`
/// of a loss that is *minimised* (`-Q`): a step that raises `a` (`d < 0`)
/// is scaled by `(1 - a) / 2`, one that lowers it by `(a + 1) / 2`. Inside
/// the box both factors lie in [0, 1] and vanish at the bound the step
/// heads for; beyond a bound the factor turns negative and the step points
/// back into the box.
pub fn invert_gradients(d: &mut [f32], a: &[f32]) {
    for (d, &a) in d.iter_mut().zip(a) {
        let factor = if *d < 0.0 { (1.0 - a) * 0.5 } else { (a + 1.0) * 0.5 };
        *d *= factor;
    }
}

/// Saturation bound on the pre-activation output: `|z| >= 3` means
/// `1 - tanh(z)^2 < 0.01`, a gradient factor below 1 %. For a linear actor
/// `|z| >= 1` (at or beyond the bound) counts as saturated.
pub const SATURATION_PREACT: f32 = 3.0;

/// L2 norm of `params`, summed in order in f64.
fn l2_norm(params: &[f32]) -> f64 {
    params.iter().map(|&p| (p as f64) * (p as f64)).sum::<f64>().sqrt()
}

/// Preallocated per-update buffers (TD3 shares them: its critics have one
/// shape).
#[derive(Clone, Debug)]
pub(super) struct Scratch {
    pub(super) idx: Vec<usize>,
    /// Rows `[obs | action | others]`; the actors read the `obs` prefix.
    pub(super) critic_in: Vec<f32>,
    /// Rows `[next_obs | target action | peers' target actions]`.
    pub(super) next_critic_in: Vec<f32>,
    /// The peers' next observations of the minibatch (`batch x
    /// others_obs_dim`; empty for an independent critic).
    pub(super) others_next_obs: Vec<f32>,
    pub(super) reward: Vec<f32>,
    pub(super) terminated: Vec<bool>,
    /// TD targets.
    pub(super) y: Vec<f32>,
    /// dLoss/dQ of the critic step, then of the actor step.
    dq: Vec<f32>,
    dqda: Vec<f32>,
    /// Gradient of the pre-activation penalty (`batch x act_dim`).
    dz_penalty: Vec<f32>,
    pub(super) actor_cache: MlpCache,
    pub(super) critic_cache: MlpCache,
    actor_grads: MlpGrads,
    critic_grads: MlpGrads,
    act_cache: MlpCache,
}

/// The peers' next actions of a centralised critic (MADDPG): for each peer
/// `j` of learner `me` in order, `clip(mu'_j(o'_j), -1, 1)` on the `rows`
/// rows of `others_next_obs` (`rows x dims.others_obs_dim`, the peers'
/// next observations side by side) into its action columns of the
/// critic-input rows `next` (after the learner's own action). Nothing for
/// an independent critic. `cache` is any forward cache (reshaped as
/// needed).
pub(super) fn fill_peer_actions(peers: &PeerTargets<'_>, me: usize, dims: AgentDims, others_next_obs: &[f32], rows: usize, next: &mut [f32], cache: &mut MlpCache) {
    let AgentDims { obs_dim: od, act_dim: ad, others_act_dim: kd, others_obs_dim: kod } = dims;
    if kd == 0 {
        return;
    }
    peers.assert_fits(me, dims);
    let cin = od + ad + kd;
    let (mut obs_at, mut col) = (0, od + ad);
    for peer in peers.others(me) {
        let a = peer.forward_rows(Rows { data: &others_next_obs[obs_at..], ld: kod }, rows, cache);
        set_action_columns(next, cin, col, a, peer.out_dim(), true);
        obs_at += peer.in_dim();
        col += peer.out_dim();
    }
}

/// `y = r`, or `r + gamma * q_next` unless the transition is *terminated*
/// (truncation never masks).
#[inline(always)]
pub(super) fn td_target(reward: f32, terminated: bool, gamma: f32, q_next: f32) -> f32 {
    if terminated { reward } else { reward + gamma * q_next }
}

/// The critic step's forward pass on the minibatch rows of `s.critic_in`:
/// fills `s.dq` with dLoss/dQ of `mean((Q - y)^2)` and returns the loss and
/// the mean Q (summed in row order in f64).
pub(super) fn critic_error(critic: &Mlp, s: &mut Scratch, b: usize, cin: usize) -> (f64, f64) {
    let q = critic.forward_rows(Rows { data: &s.critic_in, ld: cin }, b, &mut s.critic_cache);
    let (mut loss, mut sum_q) = (0.0f64, 0.0f64);
    let scale = 2.0 / b as f32;
    for r in 0..b {
        let e = q[r] - s.y[r];
        loss += (e as f64) * (e as f64);
        sum_q += q[r] as f64;
        s.dq[r] = scale * e;
    }
    (loss / b as f64, sum_q / b as f64)
}

/// The critic's Adam step on the gradient of its last [`critic_error`];
/// with `target`, the soft update `θ' ← τθ + (1−τ)θ'` of that target
/// network rides along in the same pass.
pub(super) fn critic_step(critic: &mut Mlp, opt: &mut Adam, target: Option<&mut Mlp>, tau: f32, s: &mut Scratch, cin: usize) {
    critic.backward_rows(&s.critic_cache, Rows { data: &s.critic_in, ld: cin }, &s.dq, &mut s.critic_grads, None);
    match target {
        Some(t) => opt.step_with_target(critic.params_mut(), &s.critic_grads.g, t.params_mut(), tau),
        None => opt.step(critic.params_mut(), &s.critic_grads.g),
    }
}

/// One DDPG learner: networks, optimisers, replay, noise and its own streams.
/// [`crate::rl::Td3Agent`] holds one as its actor, first critic, buffer,
/// noise and sampling stream.
#[derive(Clone, Debug)]
pub struct DdpgAgent {
    pub dims: AgentDims,
    pub config: DdpgConfig,
    pub learner_index: u32,
    pub(super) actor: Mlp,
    pub(super) critic: Mlp,
    pub(super) actor_target: Mlp,
    pub(super) critic_target: Mlp,
    actor_opt: Adam,
    pub(super) critic_opt: Adam,
    pub(super) buffer: ReplayBuffer,
    noise: Noise,
    pub(super) sampling: Stream,
    pub(super) updates: u64,
    last_stats: Option<UpdateStats>,
    pub(super) s: Scratch,
}

impl DdpgAgent {
    /// Builds learner `learner_index` (named in errors) from its streams:
    /// `init` draws the actor's then the critic's initial weights (targets
    /// are copies), `noise` the exploration, `sampling` the minibatches
    /// (`smoothing` is TD3's: DDPG draws none).
    pub fn new(dims: AgentDims, config: &DdpgConfig, streams: LearnerStreams, learner_index: u32) -> Self {
        let LearnerStreams { mut init, noise, sampling, smoothing: _ } = streams;
        Self::from_init(dims, config, &mut init, noise, sampling, learner_index)
    }

    /// [`new`](Self::new) drawing the initial weights from `init`, which
    /// stays the caller's (TD3 draws its second critic from it next).
    pub(super) fn from_init(dims: AgentDims, config: &DdpgConfig, init: &mut Stream, noise: Stream, sampling: Stream, learner_index: u32) -> Self {
        assert!(dims.obs_dim > 0 && dims.act_dim > 0, "obs_dim and act_dim must be positive");
        assert!(config.batch_size > 0);
        let cin = dims.obs_dim + dims.act_dim + dims.others_act_dim;
        let mut asz = vec![dims.obs_dim];
        asz.extend_from_slice(&config.hidden);
        asz.push(dims.act_dim);
        let mut csz = vec![cin];
        csz.extend_from_slice(&config.hidden);
        csz.push(1);
        let out_act = match config.actor_output {
            ActorOutput::Tanh => Activation::Tanh,
            ActorOutput::LinearInvertingGradients => Activation::Identity,
        };
        let actor = Mlp::new(&asz, out_act, init);
        let critic = Mlp::new(&csz, Activation::Identity, init);
        let b = config.batch_size;
        let s = Scratch {
            idx: vec![0; b],
            critic_in: vec![0.0; b * cin],
            next_critic_in: vec![0.0; b * cin],
            others_next_obs: vec![0.0; b * dims.others_obs_dim],
            reward: vec![0.0; b],
            terminated: vec![false; b],
            y: vec![0.0; b],
            dq: vec![0.0; b],
            dqda: vec![0.0; b * dims.act_dim],
            dz_penalty: vec![0.0; b * dims.act_dim],
            actor_cache: MlpCache::new(&actor, b),
            critic_cache: MlpCache::new(&critic, b),
            actor_grads: MlpGrads::new(&actor, b),
            critic_grads: MlpGrads::new(&critic, b),
            act_cache: MlpCache::new(&actor, 1),
        };
        DdpgAgent {
            dims,
            config: config.clone(),
            learner_index,
            actor_opt: Adam::new(actor.n_params(), AdamConfig { lr: config.actor_lr, ..Default::default() }),
            critic_opt: Adam::new(critic.n_params(), AdamConfig { lr: config.critic_lr, ..Default::default() }),
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            buffer: ReplayBuffer::new(config.buffer_capacity, dims),
            noise: Noise::new(config.noise, dims.act_dim, noise),
            sampling,
            updates: 0,
            last_stats: None,
            s,
        }
    }

    pub fn actor(&self) -> &Mlp {
        &self.actor
    }
    pub fn critic(&self) -> &Mlp {
        &self.critic
    }
    pub fn actor_target(&self) -> &Mlp {
        &self.actor_target
    }
    pub fn critic_target(&self) -> &Mlp {
        &self.critic_target
    }
    pub fn buffer(&self) -> &ReplayBuffer {
        &self.buffer
    }
    pub fn noise(&self) -> &Noise {
        &self.noise
    }
    /// Updates performed so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// Stats of the latest [`update`](Self::update) call (`None` if it was
    /// skipped for warm-up).
    pub fn last_stats(&self) -> Option<UpdateStats> {
        self.last_stats
    }

    /// A cache for [`act`](Self::act) (one per thread / caller).
    pub fn act_scratch(&self) -> MlpCache {
        MlpCache::new(&self.actor, 1)
    }

    /// Deterministic policy `mu(obs)`. `obs` may hold several rows
    /// (`rows x obs_dim`); `out` receives `rows x act_dim`.
    pub fn act(&self, obs: &[f32], out: &mut [f32], scratch: &mut MlpCache) {
        let rows = obs.len() / self.dims.obs_dim;
        assert_eq!(rows * self.dims.obs_dim, obs.len(), "obs length not a multiple of obs_dim");
        let y = self.actor.forward(obs, rows, scratch);
        out[..y.len()].copy_from_slice(y);
        self.bound_actions(&mut out[..y.len()]);
    }

    /// Whether the actor's raw output needs clipping to [-1, 1].
    pub(super) fn linear_actor(&self) -> bool {
        self.config.actor_output == ActorOutput::LinearInvertingGradients
    }

    /// Clips a linear actor's output to the action box (tanh is bounded).
    fn bound_actions(&self, a: &mut [f32]) {
        if self.linear_actor() {
            for v in a {
                *v = v.clamp(-1.0, 1.0);
            }
        }
    }

    /// `mu(obs)` plus exploration noise, clipped to [-1, 1] (one row).
    pub fn act_noisy(&mut self, obs: &[f32], out: &mut [f32]) {
        assert_eq!(obs.len(), self.dims.obs_dim);
        let y = self.actor.forward(obs, 1, &mut self.s.act_cache);
        out[..self.dims.act_dim].copy_from_slice(y);
        self.bound_actions(&mut out[..self.dims.act_dim]);
        self.noise.perturb(&mut out[..self.dims.act_dim]);
    }

    /// Uniform random action in [-1, 1) from the noise stream (warm-up).
    pub fn act_random(&mut self, out: &mut [f32]) {
        self.noise.random_action(&mut out[..self.dims.act_dim]);
    }

    /// Resets the exploration noise state (call at each episode start).
    pub fn reset_noise(&mut self) {
        self.noise.reset();
    }

    /// Stores one transition in the replay buffer.
    pub fn remember(&mut self, t: &Transition<'_>) {
        self.buffer.push(t);
    }

    pub(super) fn non_finite(&self, quantity: &'static str, value: f64) -> LearnerError {
        LearnerError::NonFinite { learner: self.learner_index, quantity, value, update: self.updates }
    }

    /// Whether the buffer holds `config.warmup_len()` transitions.
    pub(super) fn warmed_up(&self) -> bool {
        self.buffer.len() >= self.config.warmup_len()
    }

    /// Step 1: samples a minibatch (sampling stream) and gathers its two
    /// critic-input rows per transition, the peers' next observations,
    /// rewards and termination flags.
    pub(super) fn gather_minibatch(&mut self) {
        let AgentDims { obs_dim: od, act_dim: ad, others_act_dim: kd, others_obs_dim: kod } = self.dims;
        let cin = od + ad + kd;
        let s = &mut self.s;
        self.buffer.sample_indices(&mut self.sampling, &mut s.idx);
        for &i in &s.idx {
            self.buffer.prefetch(i);
        }
        for (r, &i) in s.idx.iter().enumerate() {
            let (cur, next, others_next_obs) = self.buffer.critic_rows(i);
            s.critic_in[r * cin..(r + 1) * cin].copy_from_slice(cur);
            s.next_critic_in[r * cin..(r + 1) * cin].copy_from_slice(next);
            s.others_next_obs[r * kod..(r + 1) * kod].copy_from_slice(others_next_obs);
            (s.reward[r], s.terminated[r]) = self.buffer.reward_terminated(i);
        }
    }

    /// Errors naming the first non-finite minibatch mean: TD target, Q,
    /// critic loss (in that order).
    pub(super) fn check_critic_stats(&self, mean_y: f64, mean_q: f64, loss: f64) -> Result<(), LearnerError> {
        if !mean_y.is_finite() {
            return Err(self.non_finite("TD target", mean_y));
        }
        if !mean_q.is_finite() {
            return Err(self.non_finite("mean Q", mean_q));
        }
        if !loss.is_finite() {
            return Err(self.non_finite("critic loss", loss));
        }
        Ok(())
    }

    /// Step 4: one Adam step of the actor on `-mean Q(s, [mu(s), others])`
    /// through the (updated) critic, plus the actor's pre-activation
    /// penalty, with the soft update of the target actor in the same pass.
    /// Returns the actor loss; errors (before the step) if it is not finite.
    pub(super) fn actor_step(&mut self) -> Result<f64, LearnerError> {
        let AgentDims { obs_dim: od, act_dim: ad, others_act_dim: kd, .. } = self.dims;
        let cin = od + ad + kd;
        let b = self.config.batch_size;
        let linear = self.linear_actor();
        let s = &mut self.s;
        // The actor reads the obs prefix of `critic_in`; only the action
        // columns change here.
        let obs = Rows { data: &s.critic_in, ld: cin };
        let a_pi = self.actor.forward_rows(obs, b, &mut s.actor_cache);
        // A linear actor's raw output goes to the critic: the inverted
        // gradients below need to see where it stands, in or beyond the box.
        set_action_columns(&mut s.critic_in, cin, od, a_pi, ad, false);
        let q_pi = self.critic.forward_rows(Rows { data: &s.critic_in, ld: cin }, b, &mut s.critic_cache);
        let mut sum_qpi = 0.0f64;
        for &v in q_pi.iter() {
            sum_qpi += v as f64;
        }
        let actor_loss = -sum_qpi / b as f64;
        if !actor_loss.is_finite() {
            return Err(self.non_finite("actor loss", actor_loss));
        }
        let s = &mut self.s;
        s.dq.fill(-1.0 / b as f32);
        self.critic.backward_input(&s.critic_cache, &s.dq, &mut s.critic_grads, od..od + ad, &mut s.dqda);
        if linear {
            invert_gradients(&mut s.dqda, s.actor_cache.output());
        }
        let obs = Rows { data: &s.critic_in, ld: cin };
        let l2 = self.config.actor_preact_l2;
        if l2 > 0.0 {
            // d/dz of l2 * mean_rows(sum_j z_j^2).
            let scale = 2.0 * l2 / b as f32;
            for (d, &z) in s.dz_penalty.iter_mut().zip(s.actor_cache.pre_activation()) {
                *d = scale * z;
            }
            self.actor.backward_rows_with_preact(&s.actor_cache, obs, &s.dqda, &s.dz_penalty, &mut s.actor_grads);
        } else {
            self.actor.backward_rows(&s.actor_cache, obs, &s.dqda, &mut s.actor_grads, None);
        }
        self.actor_opt.step_with_target(self.actor.params_mut(), &s.actor_grads.g, self.actor_target.params_mut(), self.config.tau);
        Ok(actor_loss)
    }

    /// Step 2's peer columns of the minibatch: the peers' target actions
    /// on their stored next observations (nothing for an independent
    /// critic).
    pub(super) fn peer_next_actions(&mut self, peers: &PeerTargets<'_>) {
        let b = self.config.batch_size;
        let s = &mut self.s;
        fill_peer_actions(peers, self.learner_index as usize, self.dims, &s.others_next_obs, b, &mut s.next_critic_in, &mut s.actor_cache);
    }

    /// One update of an independent learner: [`update_with`](Self::update_with)
    /// without peers.
    pub fn update(&mut self) -> Result<Option<UpdateStats>, LearnerError> {
        self.update_with(&PeerTargets::NONE)
    }

    /// One DDPG update (see the module docs), the peers' next actions from
    /// `peers`. `Ok(None)` until the buffer holds `config.warmup_len()`
    /// transitions. Errors if a loss or Q value is NaN/inf; the networks
    /// are then left as they were before the failing optimiser step.
    pub fn update_with(&mut self, peers: &PeerTargets<'_>) -> Result<Option<UpdateStats>, LearnerError> {
        self.last_stats = None;
        if !self.warmed_up() {
            return Ok(None);
        }
        let AgentDims { obs_dim: od, act_dim: ad, others_act_dim: kd, .. } = self.dims;
        let cin = od + ad + kd;
        let b = self.config.batch_size;
        let gamma = self.config.gamma;

        // 1. sample and gather: two record rows per transition (and the
        // peers' next observations)
        self.gather_minibatch();
        self.peer_next_actions(peers);

        // 2. TD targets. The target passes borrow the online networks'
        // caches: the TD targets are copied out before steps 3 and 4
        // overwrite them, and a smaller working set keeps two learners per
        // core in cache.
        let linear = self.linear_actor();
        let s = &mut self.s;
        let a_next = self.actor_target.forward_rows(Rows { data: &s.next_critic_in, ld: cin }, b, &mut s.actor_cache);
        set_action_columns(&mut s.next_critic_in, cin, od, a_next, ad, linear);
        let q_next = self.critic_target.forward_rows(Rows { data: &s.next_critic_in, ld: cin }, b, &mut s.critic_cache);
        let mut sum_y = 0.0f64;
        for r in 0..b {
            s.y[r] = td_target(s.reward[r], s.terminated[r], gamma, q_next[r]);
            sum_y += s.y[r] as f64;
        }

        // 3. critic step. The soft update of the target critic rides along
        // (step 5): the actor step below does not read the target critic.
        let (loss, mean_q) = critic_error(&self.critic, s, b, cin);
        let mean_y = sum_y / b as f64;
        self.check_critic_stats(mean_y, mean_q, loss)?;
        critic_step(&mut self.critic, &mut self.critic_opt, Some(&mut self.critic_target), self.config.tau, &mut self.s, cin);

        // 4. actor step through the updated critic (its target rides along).
        let actor_loss = self.actor_step()?;

        self.updates += 1;
        let st = UpdateStats { critic_loss: loss, mean_q, mean_target: mean_y, actor_loss };
        self.last_stats = Some(st);
        Ok(Some(st))
    }

    /// [`LearnerDiagnostics`] on the `rows` most recently stored
    /// transitions (fewer if the buffer holds fewer; `None` if empty), the
    /// peers' next actions from `peers` as in an update. Reads the networks
    /// and the buffer only: no stream is drawn and nothing changes, so
    /// probing never alters training.
    pub fn diagnostics(&self, rows: usize, peers: &PeerTargets<'_>) -> Option<LearnerDiagnostics> {
        let cin = self.critic.in_dim();
        self.diagnostics_with(rows, peers, |next, k, cache| self.critic_target.forward_rows(Rows { data: next, ld: cin }, k, cache).to_vec())
    }

    /// [`diagnostics`](Self::diagnostics) with the target Q values of the
    /// probed next rows (target actions in place) from `target_q`: DDPG's
    /// target critic, or TD3's lower twin.
    pub(super) fn diagnostics_with(&self, rows: usize, peers: &PeerTargets<'_>, target_q: impl FnOnce(&[f32], usize, &mut MlpCache) -> Vec<f32>) -> Option<LearnerDiagnostics> {
        let k = rows.min(self.buffer.len());
        if k == 0 {
            return None;
        }
        let AgentDims { obs_dim: od, act_dim: ad, others_act_dim: kd, others_obs_dim: kod } = self.dims;
        let cin = od + ad + kd;
        let (mut cur, mut next) = (Vec::with_capacity(k * cin), Vec::with_capacity(k * cin));
        let mut others_next = Vec::with_capacity(k * kod);
        let mut reward_terminated = Vec::with_capacity(k);
        for i in self.buffer.recent(k) {
            let (c, n, o) = self.buffer.critic_rows(i);
            cur.extend_from_slice(c);
            next.extend_from_slice(n);
            others_next.extend_from_slice(o);
            reward_terminated.push(self.buffer.reward_terminated(i));
        }
        let linear = self.linear_actor();
        let mut actor_cache = MlpCache::new(&self.actor, k);
        let mut critic_cache = MlpCache::new(&self.critic, k);
        // The actor on the stored observations.
        self.actor.forward_rows(Rows { data: &cur, ld: cin }, k, &mut actor_cache);
        let bound = if linear { 1.0 } else { SATURATION_PREACT };
        let z = actor_cache.pre_activation();
        let components = z.len();
        let saturated = z.iter().filter(|v| v.abs() >= bound).count();
        let mean_abs_preact = z.iter().map(|v| v.abs() as f64).sum::<f64>() / components as f64;
        let mut mean_action = [0.0f64; 2];
        for row in actor_cache.output().chunks_exact(ad) {
            for (m, &a) in mean_action.iter_mut().zip(row) {
                *m += if linear { a.clamp(-1.0, 1.0) } else { a } as f64 / k as f64;
            }
        }
        // The TD error of the stored actions, as in an update.
        fill_peer_actions(peers, self.learner_index as usize, self.dims, &others_next, k, &mut next, &mut actor_cache);
        let a_next = self.actor_target.forward_rows(Rows { data: &next, ld: cin }, k, &mut actor_cache);
        set_action_columns(&mut next, cin, od, a_next, ad, linear);
        let q_next = target_q(&next, k, &mut critic_cache);
        let q = self.critic.forward_rows(Rows { data: &cur, ld: cin }, k, &mut critic_cache);
        let gamma = self.config.gamma;
        let (mut loss, mut sum_q) = (0.0f64, 0.0f64);
        for ((&q, &qn), &(r, terminated)) in q.iter().zip(&q_next).zip(&reward_terminated) {
            let y = td_target(r, terminated, gamma, qn);
            loss += ((q - y) as f64) * ((q - y) as f64);
            sum_q += q as f64;
        }
        Some(LearnerDiagnostics {
            rows: k,
            saturated_share: saturated as f64 / components as f64,
            mean_abs_preact,
            mean_action,
            actor_norm: l2_norm(self.actor.params()),
            critic_norm: l2_norm(self.critic.params()),
            critic_loss: loss / k as f64,
            mean_q: sum_q / k as f64,
        })
    }

    fn nets(&self) -> [&Mlp; 4] {
        [&self.actor, &self.critic, &self.actor_target, &self.critic_target]
    }

    /// FNV-1a (64-bit) over the bits of every parameter of actor, critic,
    /// target actor, target critic (in that order).
    pub fn params_checksum(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for n in self.nets() {
            for &p in n.params() {
                for byte in p.to_bits().to_le_bytes() {
                    h ^= byte as u64;
                    h = h.wrapping_mul(0x0000_0100_0000_01b3);
                }
            }
        }
        h
    }

    /// Parameter file bytes: [`policy_file`] format, magic
    /// [`policy_file::DDPG`], 4 networks (actor, critic, target actor,
    /// target critic).
    pub fn to_bytes(&self) -> Vec<u8> {
        policy_file::encode(policy_file::DDPG, &self.nets())
    }

    /// Replaces all four networks' parameters from [`to_bytes`](Self::to_bytes)
    /// output; shapes must match this agent, and a TD3 file is refused by
    /// name.
    pub fn load_bytes(&mut self, bytes: &[u8], path: &str) -> Result<(), LearnerError> {
        let loaded = policy_file::decode(bytes, policy_file::DDPG, &self.nets(), self.learner_index, path)?;
        let [a, c, at, ct]: [Vec<f32>; 4] = loaded.try_into().expect("decode checks the count");
        self.actor.params_mut().copy_from_slice(&a);
        self.critic.params_mut().copy_from_slice(&c);
        self.actor_target.params_mut().copy_from_slice(&at);
        self.critic_target.params_mut().copy_from_slice(&ct);
        Ok(())
    }

    /// Appends everything an uninterrupted run would carry into its next
    /// step: all four networks, both optimizers, the replay buffer, the
    /// noise and sampling streams and the update counter.
    pub fn write_state(&self, w: &mut crate::codec::Writer) {
        w.tag(b"AGNT");
        w.usize(self.learner_index as usize);
        for n in self.nets() {
            w.f32s(n.params());
        }
        self.actor_opt.write_state(w);
        self.critic_opt.write_state(w);
        self.buffer.write_state(w);
        self.noise.write_state(w);
        w.stream(&self.sampling);
        w.u64(self.updates);
    }

    /// Restores what [`write_state`](Self::write_state) wrote into an agent
    /// built from the same spec.
    pub fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        r.tag(b"AGNT")?;
        let idx = r.usize("learner index")?;
        if idx != self.learner_index as usize {
            return r.fail(format!("learner {idx} where learner {} was expected", self.learner_index));
        }
        for (net, what) in [
            (&mut self.actor, "actor parameters"),
            (&mut self.critic, "critic parameters"),
            (&mut self.actor_target, "target actor parameters"),
            (&mut self.critic_target, "target critic parameters"),
        ] {
            r.f32s_into(what, net.params_mut())?;
        }
        self.actor_opt.read_state(r)?;
        self.critic_opt.read_state(r)?;
        self.buffer.read_state(r)?;
        self.noise.read_state(r)?;
        r.stream_into("sampling stream", &mut self.sampling)?;
        self.updates = r.u64("update count")?;
        self.last_stats = None;
        Ok(())
    }

    /// Errors naming the first network whose parameters are not all finite.
    pub fn check_finite_params(&self) -> Result<(), LearnerError> {
        let names = ["actor weights", "critic weights", "target actor weights", "target critic weights"];
        for (net, name) in self.nets().into_iter().zip(names) {
            if let Some(&bad) = net.params().iter().find(|p| !p.is_finite()) {
                return Err(self.non_finite(name, bad as f64));
            }
        }
        Ok(())
    }

    /// Sets the output bias of the actor and its target (unit tests: a
    /// saturated actor).
    #[cfg(test)]
    pub(super) fn set_actor_output_bias(&mut self, bias: &[f32]) {
        for net in [&mut self.actor, &mut self.actor_target] {
            let n = net.n_params();
            net.params_mut()[n - bias.len()..].copy_from_slice(bias);
        }
    }

    /// Sets the actor's first weight to NaN (fault-injection tests only).
    #[cfg(feature = "fault-injection")]
    pub fn poison_actor(&mut self) {
        self.actor.params_mut()[0] = f32::NAN;
    }
}

impl Learner for DdpgAgent {
    fn dims(&self) -> AgentDims {
        self.dims
    }
    fn act_scratch(&self) -> MlpCache {
        DdpgAgent::act_scratch(self)
    }
    fn act(&self, obs: &[f32], out: &mut [f32], scratch: &mut MlpCache) {
        DdpgAgent::act(self, obs, out, scratch)
    }
    fn act_noisy(&mut self, obs: &[f32], out: &mut [f32]) {
        DdpgAgent::act_noisy(self, obs, out)
    }
    fn act_random(&mut self, out: &mut [f32]) {
        DdpgAgent::act_random(self, out)
    }
    fn reset_noise(&mut self) {
        DdpgAgent::reset_noise(self)
    }
    fn remember(&mut self, t: &Transition<'_>) {
        DdpgAgent::remember(self, t)
    }
    fn update(&mut self, peers: &PeerTargets<'_>) -> Result<(), LearnerError> {
        DdpgAgent::update_with(self, peers).map(|_| ())
    }
    fn target_actor(&self) -> &Mlp {
        &self.actor_target
    }
    fn check_finite_params(&self) -> Result<(), LearnerError> {
        DdpgAgent::check_finite_params(self)
    }
    fn diagnostics(&self, rows: usize, peers: &PeerTargets<'_>) -> Option<LearnerDiagnostics> {
        DdpgAgent::diagnostics(self, rows, peers)
    }
    fn to_bytes(&self) -> Vec<u8> {
        DdpgAgent::to_bytes(self)
    }
    fn load_bytes(&mut self, bytes: &[u8], path: &str) -> Result<(), LearnerError> {
        DdpgAgent::load_bytes(self, bytes, path)
    }
    fn write_state(&self, w: &mut crate::codec::Writer) {
        DdpgAgent::write_state(self, w)
    }
    fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        DdpgAgent::read_state(self, r)
    }
    #[cfg(feature = "fault-injection")]
    fn poison_actor(&mut self) {
        DdpgAgent::poison_actor(self)
    }
    fn index(&self) -> u32 {
        self.learner_index
    }
    fn updates(&self) -> u64 {
        DdpgAgent::updates(self)
    }
    fn exploration_sigma(&self) -> f64 {
        self.noise.sigma()
    }
}
