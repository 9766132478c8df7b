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
    /// The DDPG learners (Section 4.1): the robots', and the learned
    /// target's too unless `target_learner` gives it its own.
    pub learner: LearnerSpec,
    /// The learner of the learned target (Sim III, learner `n`), when it is
    /// not `learner`. Not in the paper, whose target learns as its robots
    /// do: it exists so that a remedy, or any other change of `learner`,
    /// can be made on the robots alone while the adversary they are judged
    /// against keeps the printed learner (PAPER.md, "Learner collapse").
    /// `None` (the default): the target learns with `learner`. Only a
    /// learned target (`target_motion: Learned`) may have one. It gets
    /// `learner`'s checks on its own fields (its warm-up against its own
    /// buffer) and nothing ties the two but the critic: the target's is
    /// independent whatever either says (only robots read robots), so
    /// `critic_input: AllActions` is refused here unless `learner` has it
    /// too (as a copy of it does). Left out of the resolved spec while
    /// `None`, so the `spec.ron` of every run made before this field
    /// existed keeps its bytes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_learner: Option<LearnerSpec>,
    /// Evaluation of trained policies and the baseline.
    pub eval: EvalSpec,
}

impl Spec {
    /// How many learners train: one per robot, and the target's in Sim III
    /// (learner indices `0..n`, then `n`).
    pub fn learner_count(&self) -> usize {
        self.world.robots + self.target_motion.is_learned() as usize
    }

    /// The learner spec of learner `index`: `learner` for the robots
    /// (`0..n`); for the target (`n`) `target_learner`, or `learner` when
    /// it has none. The one place that choice is made.
    pub fn learner_of(&self, index: usize) -> &LearnerSpec {
        match &self.target_learner {
            Some(target) if index >= self.world.robots => target,
            _ => &self.learner,
        }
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
            target_learner: None,
            eval: EvalSpec::default(),
        }
    }
}
