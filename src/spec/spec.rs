use super::{EpisodeSpec, EvalSpec, FormationSpec, LearnerSpec, RewardSpec, TargetMotion, WorldSpec};
use serde::{Deserialize, Serialize};

/// One experiment: everything needed to run it, and nothing else. The RON
/// file mirrors this struct field for field; omitted fields take the defaults
/// documented on each field (`encircle check` prints them all).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Spec {
    /// Free-form experiment name, used in figure titles and file names.
    pub name: String,
    /// The one seed every random stream is derived from (see `rng`).
    pub seed: u64,
    /// The arena, bodies and physics.
    pub world: WorldSpec,
    /// How the target moves during training.
    pub target_motion: TargetMotion,
    /// The encirclement objectives of Definition 1 (eq. 3).
    pub formation: FormationSpec,
    /// Reward shaping, eqs. 16-22.
    pub reward: RewardSpec,
    /// Episode count, length and early termination (Section 5).
    pub episode: EpisodeSpec,
    /// The DDPG learners (Section 4.1).
    pub learner: LearnerSpec,
    /// Evaluation of trained policies and the baseline.
    pub eval: EvalSpec,
}

impl Spec {
    /// How many learners train: one per robot, and the target's in Sim III
    /// (learner indices `0..n`, then `n`).
    pub fn learner_count(&self) -> usize {
        self.world.robots + self.target_motion.is_learned() as usize
    }
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            name: "unnamed".into(),
            seed: 0,
            world: WorldSpec::default(),
            target_motion: TargetMotion::Stationary,
            formation: FormationSpec::default(),
            reward: RewardSpec::default(),
            episode: EpisodeSpec::default(),
            learner: LearnerSpec::default(),
            eval: EvalSpec::default(),
        }
    }
}
