use serde::{Deserialize, Serialize};

/// The learners of Section 4.1 (one per robot, and one for the target in
/// Sim III): DDPG as printed, or TD3 (`algorithm`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerSpec {
    /// The learning algorithm. Default `Ddpg` (the paper's). `Td3((...))`
    /// is an alternative learner, not in the paper (PAPER.md, "TD3"). Left
    /// out of the resolved spec while it is `Ddpg`, so the `spec.ron` of
    /// every run made before this field existed keeps its bytes.
    #[serde(skip_serializing_if = "Algorithm::is_ddpg")]
    pub algorithm: Algorithm,
    /// Hidden layer widths of actor and critic. Default [64, 64, 64] (Fig. 4).
    pub hidden: Vec<usize>,
    /// Actor learning rate alpha_theta (eq. 15). Default 1e-3 (Section 5).
    pub actor_lr: f64,
    /// Critic learning rate alpha_w (eq. 15). Default 1e-3 (Section 5).
    pub critic_lr: f64,
    /// Discount factor gamma (eq. 4, 8). Default 0.9 (Section 5).
    pub gamma: f64,
    /// Soft target update rate tau. Default 0.01 (Section 5).
    pub tau: f64,
    /// Minibatch size. Default 64 (not given by the paper).
    pub batch_size: usize,
    /// Replay buffer capacity. Default 100,000 (Section 5).
    pub buffer_capacity: usize,
    /// Transitions stored before updates start; `None` = `buffer_capacity`
    /// ("the formal iterative training will start when the buffer is full").
    pub warmup: Option<usize>,
    /// What the critic sees besides the learner's own observation.
    pub critic_input: CriticInput,
    /// Exploration noise added to the actor's output during training.
    pub noise: NoiseSpec,
    /// How the actor's output is bounded to the action box [-1, 1]^2.
    /// Default `Tanh` (the DDPG paper's actor). A remedy for the actor
    /// collapse (PAPER.md, "Learner collapse"); not in the paper.
    pub actor_output: ActorOutput,
    /// Weight of a penalty `mean over the minibatch of sum_j z_j^2` on the
    /// actor's pre-activation output `z` (before tanh), added to the actor
    /// loss `-mean Q`. Default 0 (none). A remedy for the actor collapse:
    /// unlike a penalty on the action `tanh(z)` (OpenAI baselines' HER
    /// `action_l2`), its gradient `2 z` does not vanish where tanh saturates.
    pub actor_preact_l2: f64,
    /// What happens to a noisy action outside [-1, 1]. Default `Clip`.
    pub noise_bound: NoiseBound,
}

impl Default for LearnerSpec {
    fn default() -> Self {
        LearnerSpec {
            algorithm: Algorithm::Ddpg,
            hidden: vec![64, 64, 64],
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            gamma: 0.9,
            tau: 0.01,
            batch_size: 64,
            buffer_capacity: 100_000,
            warmup: None,
            critic_input: CriticInput::OwnAction,
            noise: NoiseSpec::default(),
            actor_output: ActorOutput::Tanh,
            actor_preact_l2: 0.0,
            noise_bound: NoiseBound::Clip,
        }
    }
}

/// Which actor-critic learner each agent runs. Every other field of
/// `learner` (networks, rates, replay, exploration noise, actor output)
/// applies to both.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum Algorithm {
    /// DDPG (Lillicrap et al. 2016), as the paper trains (Section 4.1).
    #[default]
    Ddpg,
    /// TD3 (Fujimoto, van Hoof & Meger 2018, "Addressing function
    /// approximation error in actor-critic methods"): twin critics with the
    /// clipped double-Q target, target policy smoothing, delayed actor and
    /// target updates. In RON: `Td3((policy_noise: 0.2, noise_clip: 0.5,
    /// policy_delay: 2))`; omitted fields take those defaults, so `Td3(())`
    /// is the paper's TD3.
    Td3(Td3Spec),
}

impl Algorithm {
    /// Whether this is the default, DDPG (then the resolved spec omits it).
    pub fn is_ddpg(&self) -> bool {
        *self == Algorithm::Ddpg
    }
}

/// TD3's own hyperparameters (defaults: Fujimoto et al. 2018, Section 6.1
/// and their reference implementation). Noise is in action units: every
/// action component lies in [-1, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Spec {
    /// Standard deviation of the Gaussian noise added to the target actor's
    /// action in the TD target (target policy smoothing). Default 0.2.
    pub policy_noise: f64,
    /// The smoothing noise is clipped to [-noise_clip, noise_clip] before
    /// it is added; the noisy target action is then clipped to [-1, 1].
    /// Default 0.5.
    pub noise_clip: f64,
    /// Critic updates per actor update; the target networks are updated
    /// with the actor. Default 2.
    pub policy_delay: u32,
}

impl Default for Td3Spec {
    fn default() -> Self {
        Td3Spec { policy_noise: 0.2, noise_clip: 0.5, policy_delay: 2 }
    }
}

/// Inputs of the critic network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CriticInput {
    /// The learner's own observation and action (independent DDPG).
    OwnAction,
    /// The learner's observation and the actions of all robots (Section 4.1:
    /// "the critic network returns the Q value based on the state of
    /// encirclement and the actions of all the robots").
    AllActions,
}

/// Exploration noise on the actor output (in [-1, 1] action units), its scale
/// decaying linearly from `sigma_start` to `sigma_end` over `decay_steps`
/// environment steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum NoiseSpec {
    Gaussian { sigma_start: f64, sigma_end: f64, decay_steps: u64 },
    OrnsteinUhlenbeck { theta: f64, sigma_start: f64, sigma_end: f64, decay_steps: u64 },
}

impl Default for NoiseSpec {
    fn default() -> Self {
        NoiseSpec::Gaussian { sigma_start: 0.5, sigma_end: 0.05, decay_steps: 1_200_000 }
    }
}

/// The actor's output layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActorOutput {
    /// `a = tanh(z)`: bounded, but `da/dz = 1 - a^2` is exactly 0 in f32
    /// once `|z|` exceeds about 9, so a saturated actor gets no gradient.
    Tanh,
    /// `a = z`, clipped to [-1, 1] when acted on, with the critic's gradient
    /// `dQ/da` inverted at the bounds (Hausknecht & Stone 2016, "Deep
    /// reinforcement learning in parameterized action space", eq. 5):
    /// scaled by `(1 - a)/2` where it pushes `a` up and by `(a + 1)/2` where
    /// it pushes down, so outputs approaching a bound slow down, and outputs
    /// beyond it are pushed back.
    LinearInvertingGradients,
}

/// Handling of a noisy action `a + e` outside [-1, 1].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NoiseBound {
    /// Clipped to the bound: an actor at a bound only ever explores inward,
    /// and half of its noisy actions equal the bound.
    Clip,
    /// Reflected at the bound (`1 + d` becomes `1 - d`), then clipped if the
    /// noise exceeded the box: the perturbed action keeps a spread on the
    /// bound's side instead of a point mass at it.
    Reflect,
}
