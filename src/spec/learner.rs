use serde::{Deserialize, Serialize};

/// The DDPG learners of Section 4.1 (one per robot, and one for the target in Sim III).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerSpec {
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
}

impl Default for LearnerSpec {
    fn default() -> Self {
        LearnerSpec {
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
        }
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
