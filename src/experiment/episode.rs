//! One episode: reset, then act / step / record until the environment
//! ends it (early termination or the step limit; Section 5). What a step
//! means is [`crate::env`]'s; this loop adds the controllers, recorders and
//! the episode's summary.

use crate::env::{Env, StepMetrics, StepOutcome};
use crate::formation::FormationState;
use super::ExperimentError;
use crate::math::{Pos2, Vec2};
use crate::sim::World;

/// Anything that chooses accelerations from the environment (baseline, a
/// policy, do-nothing). The learned target's acceleration goes in `target`.
pub trait Controller {
    /// Called before every episode (learners reset their noise here).
    fn start_episode(&mut self) {}
    fn act(&mut self, env: &Env<'_>, robots: &mut [Vec2], target: &mut Vec2);
    /// Called after every step with its outcome (learners store transitions
    /// and update here).
    fn observe(&mut self, _env: &Env<'_>, _outcome: &StepOutcome) -> Result<(), ExperimentError> {
        Ok(())
    }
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

/// Runs one episode of `env` (reset first) under `ctl`; a success needs
/// every error within the thresholds for the env's spec's
/// `eval.success_window` steps in a row (or early termination).
pub fn run_episode(env: &mut Env<'_>, ctl: &mut dyn Controller, rec: &mut dyn EpisodeRecorder) -> Result<EpisodeSummary, ExperimentError> {
    env.reset()?;
    let success_window = env.spec().eval.success_window;
    let n = env.spec().world.robots;
    rec.start(env.world(), env.formation());
    let mut accels = vec![Vec2::zeros(); n];
    let mut sums = vec![RobotSummary { min_separation: f64::INFINITY, ..RobotSummary::default() }; n];
    let mut within_run = 0usize;
    let mut summary = EpisodeSummary::default();
    loop {
        let mut target_accel = Vec2::zeros();
        ctl.act(env, &mut accels, &mut target_accel);
        let outcome = env.step(&accels, target_accel)?;
        let step = env.steps_taken();
        for (i, s) in sums.iter_mut().enumerate() {
            let (r, m) = (&env.formation().robots[i], &env.metrics()[i]);
            s.mean_abs_e_rho += r.e_rho.abs();
            s.mean_abs_e_phi += r.e_phi.abs();
            s.mean_abs_e_omega += r.e_omega.abs();
            s.collisions += m.contacts;
            s.cumulative_reward += m.reward.total;
            s.min_separation = s.min_separation.min(min_separation(env.world(), i));
        }
        rec.step(step - 1, env.world(), env.formation(), env.metrics());
        summary.steps = step;
        within_run = if outcome.within { within_run + 1 } else { 0 };
        ctl.observe(env, &outcome).map_err(|e| ExperimentError::Step { step, source: Box::new(e) })?;
        if outcome.terminated {
            summary.terminated = true;
        }
        if outcome.terminated || outcome.truncated {
            break;
        }
    }
    for (s, r) in sums.iter_mut().zip(&env.formation().robots) {
        let k = summary.steps as f64;
        s.mean_abs_e_rho /= k;
        s.mean_abs_e_phi /= k;
        s.mean_abs_e_omega /= k;
        s.final_abs_e_rho = r.e_rho.abs();
        s.final_abs_e_phi = r.e_phi.abs();
        s.final_abs_e_omega = r.e_omega.abs();
    }
    summary.enclosed = env.formation().enclosed;
    summary.success = within_run >= success_window || summary.terminated;
    summary.robots = sums;
    Ok(summary)
}

/// Distance from robot i's surface to the nearest other surface, m.
fn min_separation(world: &World, i: usize) -> f64 {
    let s = &world.state;
    let me = &s.robots[i];
    let gap = |p: Pos2, r: f64| (me.pos - p).norm() - me.radius - r;
    let robots = s.robots.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, b)| gap(b.pos, b.radius));
    let obstacles = s.obstacles.iter().map(|o| gap(o.pos, o.radius));
    robots.chain(obstacles).chain(std::iter::once(gap(s.target.pos, s.target.radius))).fold(f64::INFINITY, f64::min)
}
