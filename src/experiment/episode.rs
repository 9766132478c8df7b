//! One episode: reset, then act / step / measure / reward until the step
//! limit or early termination (Section 5).

use crate::formation::{measure, FormationState};
use anyhow::Context;
use crate::math::Vec2;
use crate::reward::{robot_reward, target_state_reward, RewardTerms};
use crate::sim::{Who, World};
use crate::spec::{CollisionGateScope, Spec, TargetMotion};

/// Anything that chooses accelerations from the world (baseline, a policy,
/// do-nothing). The learned target's acceleration goes in `target`.
pub trait Controller {
    fn act(&mut self, world: &World, formation: &FormationState, robots: &mut [Vec2], target: &mut Vec2);
    /// Called after every step with its outcome (learners store transitions
    /// and update here). `terminated`: the formation is complete (Section 5);
    /// `truncated`: the step limit was reached.
    fn observe(&mut self, _world: &World, _formation: &FormationState, _metrics: &[StepMetrics], _terminated: bool, _truncated: bool) -> anyhow::Result<()> {
        Ok(())
    }
}

/// What happened to one robot in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepMetrics {
    pub reward: RewardTerms,
    /// This step's collision_counter (contacts within safe radii).
    pub contacts: u32,
}

/// One robot's summary of an episode.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotSummary {
    pub final_abs_e_rho: f64,
    pub final_abs_e_phi: f64,
    pub final_abs_e_omega: f64,
    pub mean_abs_e_rho: f64,
    pub mean_abs_e_phi: f64,
    pub mean_abs_e_omega: f64,
    /// Sum of per-step contact counts.
    pub collisions: u32,
    pub cumulative_reward: f64,
    /// Smallest distance to any other body or obstacle surface, m.
    pub min_separation: f64,
}

/// An episode's outcome.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeSummary {
    pub steps: usize,
    /// Ended early because every error was below its threshold.
    pub terminated: bool,
    /// Target strictly inside the robots' convex hull at the end.
    pub enclosed: bool,
    /// Every error within the thresholds for the last `success_window` steps.
    pub success: bool,
    pub robots: Vec<RobotSummary>,
}

/// Observes every step (for CSV rows, trails, replay buffers).
pub trait EpisodeRecorder {
    /// Called once after reset, before the first action.
    fn start(&mut self, _world: &World, _formation: &FormationState) {}
    fn step(&mut self, _step: usize, _world: &World, _formation: &FormationState, _metrics: &[StepMetrics]) {}
}

impl EpisodeRecorder for () {}

/// Whether every robot's errors are below the termination thresholds.
pub fn all_within(spec: &Spec, f: &FormationState) -> bool {
    let t = &spec.episode.terminate;
    f.robots.iter().all(|r| r.e_rho.abs() < t.rho && r.e_phi.abs() < t.phi && r.e_omega.abs() < t.omega)
}

/// Runs one episode of `steps` steps on an already built world.
pub fn run_episode(
    spec: &Spec,
    world: &mut World,
    steps: usize,
    success_window: usize,
    ctl: &mut dyn Controller,
    rec: &mut dyn EpisodeRecorder,
) -> anyhow::Result<EpisodeSummary> {
    world.reset()?;
    let learned_target = matches!(world.motion(), TargetMotion::Learned);
    let n = spec.world.robots;
    let mut f = FormationState::default();
    measure(&world.state, &spec.formation, &mut f);
    rec.start(world, &f);
    let mut accels = vec![Vec2::ZERO; n];
    let mut metrics = vec![StepMetrics::default(); n];
    let mut sums = vec![RobotSummary { min_separation: f64::INFINITY, ..RobotSummary::default() }; n];
    let mut episode_contacts = vec![0u32; n];
    let mut within_run = 0usize;
    let mut summary = EpisodeSummary::default();
    for step in 0..steps {
        let mut target_accel = Vec2::ZERO;
        ctl.act(world, &f, &mut accels, &mut target_accel);
        ensure_finite_actions(&accels, target_accel).with_context(|| format!("step {}", step + 1))?;
        world.step(&accels, target_accel);
        ensure_finite_state(world).with_context(|| format!("step {}", step + 1))?;
        measure(&world.state, &spec.formation, &mut f);
        for i in 0..n {
            let contacts = world.contacts(Who::Robot(i)).count() as u32;
            episode_contacts[i] += contacts;
            let counter = match spec.reward.rho_gate_scope {
                CollisionGateScope::Step => contacts,
                CollisionGateScope::Episode => episode_contacts[i],
            };
            let mut reward = robot_reward(&f.robots[i], world.contacts(Who::Robot(i)), counter, &spec.reward);
            if learned_target {
                // Sim III: robots add eq. 22 to eq. 20.
                let t = &world.state.target;
                reward.target = target_state_reward((world.state.robots[i].pos - t.pos).norm(), t.vel.norm(), &spec.reward);
                reward.total += reward.target;
            }
            metrics[i] = StepMetrics { reward, contacts };
            let r = &f.robots[i];
            let s = &mut sums[i];
            s.mean_abs_e_rho += r.e_rho.abs();
            s.mean_abs_e_phi += r.e_phi.abs();
            s.mean_abs_e_omega += r.e_omega.abs();
            s.collisions += contacts;
            s.cumulative_reward += reward.total;
            s.min_separation = s.min_separation.min(min_separation(world, i));
        }
        rec.step(step, world, &f, &metrics);
        summary.steps = step + 1;
        let within = all_within(spec, &f);
        within_run = if within { within_run + 1 } else { 0 };
        let terminated = spec.episode.terminate.enabled && within;
        ctl.observe(world, &f, &metrics, terminated, !terminated && step + 1 == steps).with_context(|| format!("step {}", step + 1))?;
        if terminated {
            summary.terminated = true;
            break;
        }
    }
    for (s, r) in sums.iter_mut().zip(&f.robots) {
        let k = summary.steps as f64;
        s.mean_abs_e_rho /= k;
        s.mean_abs_e_phi /= k;
        s.mean_abs_e_omega /= k;
        s.final_abs_e_rho = r.e_rho.abs();
        s.final_abs_e_phi = r.e_phi.abs();
        s.final_abs_e_omega = r.e_omega.abs();
    }
    summary.enclosed = f.enclosed;
    summary.success = within_run >= success_window || summary.terminated;
    summary.robots = sums;
    Ok(summary)
}

/// Stops an episode whose controller produced a NaN or infinite command
/// (robot `i` is learner `i`; a learned target is learner `n`).
fn ensure_finite_actions(robots: &[Vec2], target: Vec2) -> anyhow::Result<()> {
    let finite = |a: &Vec2| a.x.is_finite() && a.y.is_finite();
    if let Some(i) = robots.iter().position(|a| !finite(a)) {
        let a = robots[i];
        anyhow::bail!("action: the acceleration of robot {i} (learner {i}) is not finite ({}, {})", a.x, a.y);
    }
    if !finite(&target) {
        anyhow::bail!("action: the acceleration of the target (learner {}) is not finite ({}, {})", robots.len(), target.x, target.y);
    }
    Ok(())
}

/// Stops an episode whose bodies left the real numbers (a NaN action or an
/// overflow), naming the body and quantity. Allocates only on failure.
fn ensure_finite_state(world: &World) -> anyhow::Result<()> {
    let s = &world.state;
    let bad = |b: &crate::sim::Body| -> Option<(&'static str, Vec2)> {
        [("position", b.pos), ("velocity", b.vel)].into_iter().find(|(_, v)| !(v.x.is_finite() && v.y.is_finite()))
    };
    if let Some((i, (what, v))) = s.robots.iter().enumerate().find_map(|(i, b)| bad(b).map(|w| (i, w))) {
        anyhow::bail!("state: robot {i} {what} is not finite ({}, {})", v.x, v.y);
    }
    if let Some((what, v)) = bad(&s.target) {
        anyhow::bail!("state: target {what} is not finite ({}, {})", v.x, v.y);
    }
    Ok(())
}

/// Distance from robot i's surface to the nearest other surface, m.
fn min_separation(world: &World, i: usize) -> f64 {
    let s = &world.state;
    let me = &s.robots[i];
    let gap = |p: Vec2, r: f64| (me.pos - p).norm() - me.radius - r;
    let robots = s.robots.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, b)| gap(b.pos, b.radius));
    let obstacles = s.obstacles.iter().map(|o| gap(o.pos, o.radius));
    robots.chain(obstacles).chain(std::iter::once(gap(s.target.pos, s.target.radius))).fold(f64::INFINITY, f64::min)
}
