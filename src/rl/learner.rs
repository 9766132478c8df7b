//! What any learner of one agent offers the harness: acting (with and
//! without exploration), remembering transitions, one update per
//! environment step, and its whole state to and from bytes (policies and
//! checkpoints). [`crate::rl::UpdatePool`] updates any `Learner`; DDPG
//! ([`crate::rl::DdpgAgent`]) and TD3 ([`crate::rl::Td3Agent`]) implement it.
//!
//! A learner whose critic takes the other learners' actions (MADDPG, Lowe
//! et al. 2017; `critic_input: AllActions`) needs their *target* policies at
//! update time: [`Learner::update`] receives them as [`PeerTargets`], a
//! read-only view the pool takes of every peer's target actor before any
//! learner of the step is updated ([`crate::rl::UpdatePool::update_all`]).

use crate::nn::{Mlp, MlpCache};
use crate::rl::replay::Transition;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Input/output sizes of one learner (from the environment, not the spec).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentDims {
    /// Length of the learner's own observation.
    pub obs_dim: usize,
    /// Length of its action (each component in [-1, 1]).
    pub act_dim: usize,
    /// Total length of the other learners' actions fed to the critic (0 for
    /// a fully independent critic).
    pub others_act_dim: usize,
    /// Total length of the other learners' observations each replay row
    /// keeps (their next observations, on which their target actors give
    /// the next actions of the TD target); 0 for an independent critic.
    #[serde(default)]
    pub others_obs_dim: usize,
}

impl AgentDims {
    /// An independent learner: no other learner's action or observation.
    pub const fn independent(obs_dim: usize, act_dim: usize) -> Self {
        AgentDims { obs_dim, act_dim, others_act_dim: 0, others_obs_dim: 0 }
    }
}

/// The target actors of the learners a centralised critic listens to (the
/// robots `0..len()`), as they stood before this environment step's updates.
/// Learner `i` reads every peer `j != i` in index order: its replay rows
/// hold the peers' next observations side by side in that order, and its
/// critic takes their actions side by side in that order.
#[derive(Clone, Copy, Debug)]
pub struct PeerTargets<'a> {
    actors: &'a [Mlp],
}

impl<'a> PeerTargets<'a> {
    /// No peers: an independent learner's update.
    pub const NONE: PeerTargets<'static> = PeerTargets { actors: &[] };

    pub fn new(actors: &'a [Mlp]) -> Self {
        PeerTargets { actors }
    }

    pub fn len(&self) -> usize {
        self.actors.len()
    }
    pub fn is_empty(&self) -> bool {
        self.actors.is_empty()
    }

    /// The peers of learner `me` (every peer but `me` itself), in order.
    pub fn others(&self, me: usize) -> impl Iterator<Item = &'a Mlp> + 'a {
        self.actors.iter().enumerate().filter(move |&(j, _)| j != me).map(|(_, m)| m)
    }

    /// Checks that the peers of learner `me` fill `dims`' other-observation
    /// and other-action widths exactly (a wiring error otherwise).
    pub fn assert_fits(&self, me: usize, dims: AgentDims) {
        let (mut obs, mut act) = (0, 0);
        for m in self.others(me) {
            obs += m.in_dim();
            act += m.out_dim();
        }
        assert!(
            obs == dims.others_obs_dim && act == dims.others_act_dim,
            "learner {me}: its peers' target actors take {obs} observation and give {act} action values, its replay rows hold {} and its critic takes {}",
            dims.others_obs_dim,
            dims.others_act_dim
        );
    }
}

/// How far a learner's actor is from the action box's bounds and how its
/// networks stand, measured on the most recent stored observations
/// ([`Learner::diagnostics`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnerDiagnostics {
    /// Observations probed.
    pub rows: usize,
    /// Share of action components whose pre-activation is saturated
    /// (`|z| >= SATURATION_PREACT` under tanh, `|z| >= 1` linear).
    pub saturated_share: f64,
    /// Mean `|z|` of the actor's pre-activation output.
    pub mean_abs_preact: f64,
    /// Mean action per component (in [-1, 1]); a collapsed actor sits at
    /// one corner, e.g. (1, 1).
    pub mean_action: [f64; 2],
    /// L2 norm of all actor parameters.
    pub actor_norm: f64,
    /// L2 norm of all critic parameters.
    pub critic_norm: f64,
    /// `mean((Q(s, a) - y)^2)` on the probed transitions, `y` from the
    /// target networks as in an update.
    pub critic_loss: f64,
    /// Mean `Q(s, a)` on the probed transitions.
    pub mean_q: f64,
}

/// A learner's failure: a non-finite value in an update, or a parameter
/// file that cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    #[error("learner {learner}: {quantity} is not finite ({value}) at update {update}")]
    NonFinite { learner: u32, quantity: &'static str, value: f64, update: u64 },
    /// The io error is the source: a chain (`{:#}`) names it once.
    #[error("learner {learner}: cannot {action} {path}")]
    Io { learner: u32, action: &'static str, path: String, source: std::io::Error },
    #[error("learner {learner}: bad parameter file {path}: {reason}")]
    Format { learner: u32, path: String, reason: String },
}

/// One agent's learner. Every method is deterministic given the learner's
/// own streams (see [`crate::rng`]), so learners can be updated on any
/// thread in any grouping.
pub trait Learner: Send {
    /// Observation, action and (centralised critic) other-action lengths.
    fn dims(&self) -> AgentDims;
    /// A cache for [`Learner::act`] (one per caller).
    fn act_scratch(&self) -> MlpCache;
    /// The deterministic policy on `obs` (`rows x obs_dim`) into `out`.
    fn act(&self, obs: &[f32], out: &mut [f32], scratch: &mut MlpCache);
    /// The policy plus exploration noise, within [-1, 1] (one row).
    fn act_noisy(&mut self, obs: &[f32], out: &mut [f32]);
    /// A uniform random action in [-1, 1) from the exploration stream (a
    /// warm-up phase that ignores the policy, as Pendulum's).
    fn act_random(&mut self, out: &mut [f32]);
    /// Starts an episode's exploration anew.
    fn reset_noise(&mut self);
    /// Stores one transition.
    fn remember(&mut self, t: &Transition<'_>);
    /// One update (a no-op during warm-up). On an error the networks are
    /// left as they were before the failing step. `peers` is
    /// [`PeerTargets::NONE`] for an independent critic; a centralised one
    /// takes its peers' next actions from their target actors in `peers`.
    fn update(&mut self, peers: &PeerTargets<'_>) -> Result<(), LearnerError>;
    /// The target actor `mu'` whose output (clipped to [-1, 1]) is this
    /// learner's next action in its peers' centralised TD targets.
    fn target_actor(&self) -> &Mlp;
    /// Errors if any network parameter is not finite.
    fn check_finite_params(&self) -> Result<(), LearnerError>;
    /// Saturation, weight norms and losses over the newest `rows` stored
    /// transitions (`None` before any update); `peers` as in
    /// [`Learner::update`].
    fn diagnostics(&self, rows: usize, peers: &PeerTargets<'_>) -> Option<LearnerDiagnostics>;
    /// The policy file's bytes (networks, online and target).
    fn to_bytes(&self) -> Vec<u8>;
    /// Loads a policy file's bytes; `path` names it in errors.
    fn load_bytes(&mut self, bytes: &[u8], path: &str) -> Result<(), LearnerError>;
    /// Appends the whole training state (networks, optimisers, buffer,
    /// noise, streams) to a checkpoint.
    fn write_state(&self, w: &mut crate::codec::Writer);
    /// Restores what [`Learner::write_state`] wrote.
    fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError>;
    /// Fault injection for tests: the actor's output becomes NaN.
    #[cfg(feature = "fault-injection")]
    fn poison_actor(&mut self);
    /// This learner's index among the experiment's learners (for errors).
    fn index(&self) -> u32;
    /// Updates performed so far.
    fn updates(&self) -> u64;
    /// The exploration noise's current scale (sd in action units).
    fn exploration_sigma(&self) -> f64;

    /// Writes the policy file `path`.
    fn save(&self, path: &Path) -> Result<(), LearnerError> {
        std::fs::write(path, self.to_bytes()).map_err(|source| LearnerError::Io { learner: self.index(), action: "write", path: path.display().to_string(), source })
    }

    /// Loads the policy file `path`.
    fn load(&mut self, path: &Path) -> Result<(), LearnerError> {
        let bytes = std::fs::read(path).map_err(|source| LearnerError::Io { learner: self.index(), action: "read", path: path.display().to_string(), source })?;
        self.load_bytes(&bytes, &path.display().to_string())
    }
}

/// A boxed learner is a learner: an experiment holds its learners as
/// `Box<dyn Learner>` (the algorithm is the spec's choice) and the pool
/// updates them like any other.
impl Learner for Box<dyn Learner> {
    fn dims(&self) -> AgentDims {
        (**self).dims()
    }
    fn act_scratch(&self) -> MlpCache {
        (**self).act_scratch()
    }
    fn act(&self, obs: &[f32], out: &mut [f32], scratch: &mut MlpCache) {
        (**self).act(obs, out, scratch)
    }
    fn act_noisy(&mut self, obs: &[f32], out: &mut [f32]) {
        (**self).act_noisy(obs, out)
    }
    fn act_random(&mut self, out: &mut [f32]) {
        (**self).act_random(out)
    }
    fn reset_noise(&mut self) {
        (**self).reset_noise()
    }
    fn remember(&mut self, t: &Transition<'_>) {
        (**self).remember(t)
    }
    fn update(&mut self, peers: &PeerTargets<'_>) -> Result<(), LearnerError> {
        (**self).update(peers)
    }
    fn target_actor(&self) -> &Mlp {
        (**self).target_actor()
    }
    fn check_finite_params(&self) -> Result<(), LearnerError> {
        (**self).check_finite_params()
    }
    fn diagnostics(&self, rows: usize, peers: &PeerTargets<'_>) -> Option<LearnerDiagnostics> {
        (**self).diagnostics(rows, peers)
    }
    fn to_bytes(&self) -> Vec<u8> {
        (**self).to_bytes()
    }
    fn load_bytes(&mut self, bytes: &[u8], path: &str) -> Result<(), LearnerError> {
        (**self).load_bytes(bytes, path)
    }
    fn write_state(&self, w: &mut crate::codec::Writer) {
        (**self).write_state(w)
    }
    fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        (**self).read_state(r)
    }
    #[cfg(feature = "fault-injection")]
    fn poison_actor(&mut self) {
        (**self).poison_actor()
    }
    fn index(&self) -> u32 {
        (**self).index()
    }
    fn updates(&self) -> u64 {
        (**self).updates()
    }
    fn exploration_sigma(&self) -> f64 {
        (**self).exploration_sigma()
    }
}
