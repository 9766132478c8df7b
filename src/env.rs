//! The encirclement task as an environment: the one place that says what a
//! step is (Section 5). Training, evaluation, the baseline runs and replays
//! all drive an [`Env`]; learners see it only through observations, rewards
//! and the end of an episode.
//!
//! **Agents.** Robots `0..n`, and in Sim III (`target_motion: Learned`) the
//! target as agent `n`.
//!
//! **Observations** (f32, see [`crate::formation::observation`] for the
//! layout): a robot's local view, `19 + 3 m` values for `m` obstacles (the
//! target, its two angular neighbours, its own formation errors, the
//! obstacles nearest first); the learned target's, `4 + 4 n + 3 m` values
//! (itself, every robot, the obstacles). Positions are scaled by half the
//! arena side, velocities by the robot's top speed.
//!
//! **Actions.** An agent's action is two f32 in `[-1, 1]`, clipped to the
//! unit disc and scaled by its body's `max_accel`: a world-frame
//! acceleration ([`Env::accel`]). Hand-written controllers (the baseline,
//! do-nothing) give accelerations directly to [`Env::step`].
//!
//! **A step** ([`Env::step`]): the world advances by `dt` (dynamics,
//! collisions, target motion: [`crate::sim`]); the formation is measured
//! (eqs. 1-8: [`crate::formation`]); every robot's reward is eq. 20 with
//! its contact counter (eq. 16; per step or per episode, `reward.
//! rho_gate_scope`), plus eq. 22 when the target learns; the learned
//! target's reward is eq. 16 on its own contacts plus eq. 21. The episode
//! *terminates* when every robot's errors are within the termination
//! thresholds (if `episode.terminate.enabled`), and is *truncated* at the
//! step limit.

use crate::formation::{measure, robot_obs_bounds, robot_obs_dim, robot_observation, target_obs_bounds, target_obs_dim, target_observation, FormationState, ObsScale};
use crate::math::Vec2;
use crate::reward::{robot_reward, target_reward, target_state_reward, RewardTerms};
use crate::rng::Stream;
use crate::sim::{Who, World};
use crate::spec::{CollisionGateScope, Spec, TargetMotion};
use std::borrow::Cow;

/// Why an episode cannot go on: the spawn failed, or a command or the state
/// left the real numbers (named by step, body and quantity).
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Spawn(#[from] crate::sim::SpawnError),
    /// A step's command or resulting state was not finite.
    #[error("step {step}: {what}")]
    NonFinite { step: usize, what: NonFinite },
}

/// The non-finite value an [`EnvError::NonFinite`] names.
#[derive(Debug, thiserror::Error)]
pub enum NonFinite {
    /// Robot `robot` is learner `robot`.
    #[error("action: the acceleration of robot {robot} (learner {robot}) is not finite ({x}, {y})")]
    RobotAction { robot: usize, x: f64, y: f64 },
    #[error("action: the acceleration of the target (learner {learner}) is not finite ({x}, {y})")]
    TargetAction { learner: usize, x: f64, y: f64 },
    #[error("state: robot {robot} {quantity} is not finite ({x}, {y})")]
    RobotState { robot: usize, quantity: &'static str, x: f64, y: f64 },
    #[error("state: target {quantity} is not finite ({x}, {y})")]
    TargetState { quantity: &'static str, x: f64, y: f64 },
}

/// What happened to one robot in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepMetrics {
    pub reward: RewardTerms,
    /// This step's collision_counter (contacts within safe radii).
    pub contacts: u32,
}

/// The outcome of one step beyond the robots' [`StepMetrics`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutcome {
    /// Every robot's errors are within the termination thresholds.
    pub within: bool,
    /// The episode ends here because the formation is complete.
    pub terminated: bool,
    /// The episode ends here because the step limit is reached.
    pub truncated: bool,
    /// The learned target's reward (eq. 16 + eq. 21); 0 without one.
    pub target_reward: f64,
    /// The learned target's contacts this step; 0 without one.
    pub target_contacts: u32,
}

/// The observation length of every agent of `spec`: robots, then a learned
/// target.
pub fn observation_dims(spec: &Spec) -> Vec<usize> {
    let (n, m) = (spec.world.robots, spec.world.obstacles.count);
    let mut dims = vec![robot_obs_dim(m); n];
    if spec.target_motion.is_learned() {
        dims.push(target_obs_dim(n, m));
    }
    dims
}

/// Whether every robot's errors are below the termination thresholds.
pub fn all_within(spec: &Spec, f: &FormationState) -> bool {
    let t = &spec.episode.terminate;
    f.robots.iter().all(|r| r.e_rho.abs() < t.rho && r.e_phi.abs() < t.phi && r.e_omega.abs() < t.omega)
}

/// One encirclement task: a world, its formation and the episode's count.
pub struct Env<'s> {
    /// Borrowed from the run, or owned when the environment outlives any
    /// caller's spec (the Python binding holds `Env<'static>`).
    spec: Cow<'s, Spec>,
    world: World,
    formation: FormationState,
    learned_target: bool,
    /// The target's top speed on its motion, m/s (observation bounds).
    target_speed: f64,
    scale: ObsScale,
    /// Steps per episode before truncation.
    steps: usize,
    /// Steps taken in this episode.
    taken: usize,
    episode_contacts: Vec<u32>,
    metrics: Vec<StepMetrics>,
}

impl<'s> Env<'s> {
    /// The task of `spec` with the target on `motion` (evaluation paths
    /// replace the spec's), drawing spawns from `stream`, `steps` steps per
    /// episode.
    pub fn new(spec: &'s Spec, motion: &TargetMotion, stream: Stream, steps: usize) -> Self {
        Self::with_spec(Cow::Borrowed(spec), motion, stream, steps)
    }

    /// The task `spec` trains on: its own target motion, spawns from
    /// `stream` (the run's environment stream, [`crate::rng::env_stream`]
    /// of the spec's seed), `episode.steps` steps per episode.
    pub fn training(spec: &'s Spec, stream: Stream) -> Self {
        Self::with_spec(Cow::Borrowed(spec), &spec.target_motion, stream, spec.episode.steps)
    }

    /// Every agent's observation length ([`observation_dims`]).
    pub fn observation_dims(&self) -> Vec<usize> {
        observation_dims(&self.spec)
    }

    /// [`Env::new`] on a spec of its own.
    pub fn owning(spec: Spec, motion: &TargetMotion, stream: Stream, steps: usize) -> Env<'static> {
        Env::with_spec(Cow::Owned(spec), motion, stream, steps)
    }

    fn with_spec(spec: Cow<'s, Spec>, motion: &TargetMotion, stream: Stream, steps: usize) -> Self {
        let n = spec.world.robots;
        Env {
            world: World::new(&spec.world, motion, stream),
            formation: FormationState::default(),
            learned_target: motion.is_learned(),
            target_speed: crate::sim::top_speed(motion, spec.world.target.max_speed),
            scale: ObsScale { pos: spec.world.arena_size / 2.0, vel: spec.world.robot.max_speed },
            spec,
            steps,
            taken: 0,
            episode_contacts: vec![0; n],
            metrics: vec![StepMetrics::default(); n],
        }
    }

    /// Starts an episode: a fresh spawn, the formation measured.
    pub fn reset(&mut self) -> Result<(), EnvError> {
        self.world.reset()?;
        measure(&self.world.state, &self.spec.formation, &mut self.formation);
        self.taken = 0;
        self.episode_contacts.iter_mut().for_each(|c| *c = 0);
        self.metrics.iter_mut().for_each(|m| *m = StepMetrics::default());
        Ok(())
    }

    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, for restoring its stream from a checkpoint.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    pub fn formation(&self) -> &FormationState {
        &self.formation
    }

    /// The robots' metrics of the last step.
    pub fn metrics(&self) -> &[StepMetrics] {
        &self.metrics
    }

    /// Steps taken in this episode.
    pub fn steps_taken(&self) -> usize {
        self.taken
    }

    /// Steps per episode before truncation.
    pub fn max_steps(&self) -> usize {
        self.steps
    }

    /// Robots, plus the target if it learns.
    pub fn agents(&self) -> usize {
        self.spec.world.robots + self.learned_target as usize
    }

    /// Agent `agent`'s observation into `out` (length
    /// [`observation_dims`]`[agent]`).
    pub fn observe(&self, agent: usize, out: &mut [f32]) {
        if agent < self.spec.world.robots {
            robot_observation(&self.world.state, &self.formation, &self.spec.formation, agent, self.scale, out);
        } else {
            target_observation(&self.world.state, self.scale, out);
        }
    }

    /// Per-entry bounds `|x| <= b` of every agent's observation (robots,
    /// then a learned target), for observation spaces: see
    /// [`robot_obs_bounds`].
    pub fn observation_bounds(&self) -> Vec<Vec<f32>> {
        let (n, m) = (self.spec.world.robots, self.spec.world.obstacles.count);
        let mut b = vec![robot_obs_bounds(m, self.target_speed, self.scale); n];
        if self.learned_target {
            b.push(target_obs_bounds(n, m, self.target_speed, self.scale));
        }
        b
    }

    /// The acceleration an agent's action asks for: clipped to the unit
    /// disc, times its body's top acceleration.
    pub fn accel(&self, agent: usize, action: &[f32; 2]) -> Vec2 {
        let w = &self.spec.world;
        let max = if agent < w.robots { w.robot.max_accel } else { w.target.max_accel };
        Vec2::new(action[0] as f64, action[1] as f64).cap_magnitude(1.0) * max
    }

    /// Advances the world one step under these accelerations (robots in
    /// order; the target's counts only when it learns), and scores it (see
    /// the module doc). A non-finite command or state is an error naming
    /// the step and body.
    pub fn step(&mut self, robots: &[Vec2], target: Vec2) -> Result<StepOutcome, EnvError> {
        let step = self.taken + 1;
        ensure_finite_actions(robots, target).map_err(|what| EnvError::NonFinite { step, what })?;
        self.world.step(robots, target);
        ensure_finite_state(&self.world).map_err(|what| EnvError::NonFinite { step, what })?;
        measure(&self.world.state, &self.spec.formation, &mut self.formation);
        for i in 0..self.metrics.len() {
            self.metrics[i] = self.robot_step(i);
        }
        self.taken = step;
        let (target_reward, target_contacts) = if self.learned_target { self.target_step() } else { (0.0, 0) };
        let within = all_within(&self.spec, &self.formation);
        let terminated = self.spec.episode.terminate.enabled && within;
        Ok(StepOutcome { within, terminated, truncated: !terminated && step >= self.steps, target_reward, target_contacts })
    }

    /// Robot `i`'s reward and contacts after a step: eq. 20 with its
    /// collision counter (eq. 16), plus eq. 22 in Sim III.
    fn robot_step(&mut self, i: usize) -> StepMetrics {
        let world = &self.world;
        let contacts = world.contacts(Who::Robot(i)).count() as u32;
        self.episode_contacts[i] += contacts;
        let counter = match self.spec.reward.rho_gate_scope {
            CollisionGateScope::Step => contacts,
            CollisionGateScope::Episode => self.episode_contacts[i],
        };
        let mut reward = robot_reward(&self.formation.robots[i], world.contacts(Who::Robot(i)), counter, &self.spec.reward);
        if self.learned_target {
            let t = &world.state.target;
            reward.target = target_state_reward((world.state.robots[i].pos - t.pos).norm(), t.vel.norm(), &self.spec.reward);
            reward.total += reward.target;
        }
        StepMetrics { reward, contacts }
    }

    /// The Sim III target's reward and contacts: eq. 16 (its own contacts)
    /// + eq. 21.
    fn target_step(&self) -> (f64, u32) {
        let world = &self.world;
        let contacts = world.contacts(Who::Target).count() as u32;
        let t = world.state.target.pos;
        let reward = target_reward(world.contacts(Who::Target), world.state.robots.iter().map(|b| (b.pos - t).norm()), &self.spec.reward);
        (reward, contacts)
    }
}

/// Stops an episode whose controller produced a NaN or infinite command
/// (robot `i` is learner `i`; a learned target is learner `n`).
fn ensure_finite_actions(robots: &[Vec2], target: Vec2) -> Result<(), NonFinite> {
    let finite = |a: &Vec2| a.x.is_finite() && a.y.is_finite();
    if let Some(i) = robots.iter().position(|a| !finite(a)) {
        let a = robots[i];
        return Err(NonFinite::RobotAction { robot: i, x: a.x, y: a.y });
    }
    if !finite(&target) {
        return Err(NonFinite::TargetAction { learner: robots.len(), x: target.x, y: target.y });
    }
    Ok(())
}

/// Stops an episode whose bodies left the real numbers (a NaN action or an
/// overflow), naming the body and quantity. Allocates only on failure.
fn ensure_finite_state(world: &World) -> Result<(), NonFinite> {
    let s = &world.state;
    let bad = |b: &crate::sim::Body| -> Option<(&'static str, Vec2)> {
        [("position", b.pos.coords), ("velocity", b.vel)].into_iter().find(|(_, v)| !(v.x.is_finite() && v.y.is_finite()))
    };
    if let Some((i, (what, v))) = s.robots.iter().enumerate().find_map(|(i, b)| bad(b).map(|w| (i, w))) {
        return Err(NonFinite::RobotState { robot: i, quantity: what, x: v.x, y: v.y });
    }
    if let Some((what, v)) = bad(&s.target) {
        return Err(NonFinite::TargetState { quantity: what, x: v.x, y: v.y });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::env_stream;

    fn spec_with(edit: impl Fn(&mut Spec)) -> Spec {
        let mut spec = Spec::default();
        edit(&mut spec);
        spec
    }

    #[test]
    fn every_agent_observes_its_documented_length() {
        for learned in [false, true] {
            let spec = spec_with(|s| {
                if learned {
                    s.target_motion = TargetMotion::Learned;
                }
            });
            let mut env = Env::new(&spec, &spec.target_motion, env_stream(1), 5);
            env.reset().unwrap();
            let dims = observation_dims(&spec);
            assert_eq!(dims.len(), env.agents());
            let (n, m) = (spec.world.robots, spec.world.obstacles.count);
            assert_eq!(dims[0], 19 + 3 * m);
            if learned {
                assert_eq!(dims[n], 4 + 4 * n + 3 * m);
            }
            for (agent, &d) in dims.iter().enumerate() {
                let mut out = vec![f32::NAN; d];
                env.observe(agent, &mut out);
                assert!(out.iter().all(|x| x.is_finite()), "agent {agent}: {out:?}");
            }
        }
    }

    #[test]
    fn observations_stay_within_their_bounds_under_full_thrust_and_collisions() {
        // Every reproduction spec, its training and evaluation motions, and
        // full thrust in random directions: walls, contacts and top speeds.
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/reproductions");
        for name in ["sim1_no_priority.ron", "sim1_priority.ron", "sim2_moving.ron", "sim3_escaping.ron"] {
            let spec = crate::spec::load_file(std::path::Path::new(&format!("{dir}/{name}"))).unwrap();
            let motions: Vec<TargetMotion> = std::iter::once(spec.target_motion.clone()).chain(spec.eval.paths.iter().map(|p| p.motion.clone())).collect();
            for motion in &motions {
                let mut env = Env::new(&spec, motion, env_stream(7), 300);
                let bounds = env.observation_bounds();
                let mut rng = env_stream(3);
                for _ in 0..2 {
                    env.reset().unwrap();
                    loop {
                        let mut dir = || {
                            let a = crate::rng::uniform(&mut rng, 0.0, 2.0 * crate::math::PI);
                            [crate::math::cos(a) as f32, crate::math::sin(a) as f32]
                        };
                        let robots: Vec<Vec2> = (0..spec.world.robots).map(|i| env.accel(i, &dir())).collect();
                        let target = env.accel(spec.world.robots, &dir());
                        let o = env.step(&robots, target).unwrap();
                        for (agent, b) in bounds.iter().enumerate() {
                            let mut out = vec![0.0; b.len()];
                            env.observe(agent, &mut out);
                            for (k, (x, b)) in out.iter().zip(b).enumerate() {
                                assert!(x.abs() <= *b, "{name} {motion:?} agent {agent} entry {k}: {x} beyond {b}");
                            }
                        }
                        if o.terminated || o.truncated {
                            break;
                        }
                    }
                }
            }
        }
    }

    /// One observation per learner the spec counts: robots, then a
    /// learned target, in the order of the run's streams.
    #[test]
    fn every_learner_the_spec_counts_has_an_observation() {
        for motion in [TargetMotion::Stationary, TargetMotion::Learned] {
            let spec = spec_with(|s| s.target_motion = motion.clone());
            let dims = Env::training(&spec, env_stream(1)).observation_dims();
            assert_eq!(dims.len(), spec.learner_count(), "{motion:?}");
            assert_eq!(dims.len(), spec.world.robots + motion.is_learned() as usize);
        }
    }

    #[test]
    fn an_action_is_clipped_to_the_unit_disc_and_scaled_by_its_body() {
        let spec = spec_with(|s| s.target_motion = TargetMotion::Learned);
        let env = Env::new(&spec, &spec.target_motion, env_stream(1), 5);
        let n = spec.world.robots;
        let a = env.accel(0, &[3.0, 4.0]);
        assert!((a.norm() - spec.world.robot.max_accel).abs() < 1e-12 && (a.x / a.y - 0.75).abs() < 1e-12, "{a:?}");
        let small = env.accel(0, &[0.3, 0.4]);
        assert!((small.norm() - 0.5 * spec.world.robot.max_accel).abs() < 1e-6, "inside the disc: unclipped");
        let t = env.accel(n, &[0.0, -1.0]);
        assert_eq!(t, Vec2::new(0.0, -spec.world.target.max_accel));
    }

    #[test]
    fn an_episode_is_truncated_at_its_step_limit_or_terminated_when_within() {
        let spec = spec_with(|s| s.episode.terminate.enabled = false);
        let mut env = Env::new(&spec, &spec.target_motion, env_stream(1), 3);
        env.reset().unwrap();
        let zero = vec![Vec2::zeros(); spec.world.robots];
        let ends: Vec<(bool, bool)> = (0..3).map(|_| env.step(&zero, Vec2::zeros()).map(|o| (o.terminated, o.truncated)).unwrap()).collect();
        assert_eq!(ends, [(false, false), (false, false), (false, true)]);
        assert_eq!(env.steps_taken(), 3);
        // Thresholds no error can exceed: the first step completes the formation.
        let spec = spec_with(|s| {
            s.episode.terminate.rho = 1e9;
            s.episode.terminate.phi = 1e9;
            s.episode.terminate.omega = 1e9;
        });
        let mut env = Env::new(&spec, &spec.target_motion, env_stream(1), 3);
        env.reset().unwrap();
        let o = env.step(&zero, Vec2::zeros()).unwrap();
        assert!(o.within && o.terminated && !o.truncated, "{o:?}");
        env.reset().unwrap();
        assert_eq!(env.steps_taken(), 0, "a reset starts the count again");
    }

    #[test]
    fn only_a_learned_target_is_scored_and_a_non_finite_command_is_refused() {
        let zero = |spec: &Spec| vec![Vec2::zeros(); spec.world.robots];
        let fixed = Spec::default();
        let mut env = Env::new(&fixed, &fixed.target_motion, env_stream(1), 3);
        env.reset().unwrap();
        let o = env.step(&zero(&fixed), Vec2::zeros()).unwrap();
        assert_eq!((o.target_reward, o.target_contacts), (0.0, 0));
        assert!(env.metrics().iter().all(|m| m.reward.target == 0.0), "eq. 22 only in Sim III");
        let learned = spec_with(|s| s.target_motion = TargetMotion::Learned);
        let mut env = Env::new(&learned, &learned.target_motion, env_stream(1), 3);
        env.reset().unwrap();
        let o = env.step(&zero(&learned), Vec2::zeros()).unwrap();
        assert_ne!(o.target_reward, 0.0, "eq. 21 scores the learned target");
        assert!(env.metrics().iter().all(|m| m.reward.target != 0.0), "eq. 22 adds to every robot's reward");
        let mut bad = zero(&learned);
        bad[1] = Vec2::new(f64::NAN, 0.0);
        let e = format!("{:#}", env.step(&bad, Vec2::zeros()).unwrap_err());
        assert!(e.contains("step 2") && e.contains("robot 1 (learner 1) is not finite"), "{e}");
    }
}
