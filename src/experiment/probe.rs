//! Per-episode measurements that the claims of Section 5 need beyond the
//! episode summary: physical contacts (surfaces touching, apart from the
//! safe-distance violations that eq. 16 counts), the angular gaps ahead of
//! and behind a moving target, and the target's distance to the obstacles.

use super::episode::EpisodeRecorder;
use crate::env::StepMetrics;
use crate::formation::FormationState;
use crate::math::{angle, wrap_2pi, Pos2};
use crate::sim::World;
use std::f64::consts::PI;

/// Two surfaces closer than this touch, m. Contact resolution leaves
/// touching bodies at a gap of 0 up to rounding; 1 micrometre is far below
/// any distance the dynamics move a body in a step (>= 1e-4 m at 1 % of top speed).
pub const CONTACT_TOLERANCE: f64 = 1e-6;

/// Below this target speed, m/s, "ahead of the target" is undefined.
pub const HEADING_MIN_SPEED: f64 = 0.01;

/// Pairs of bodies whose surfaces touch: robot-robot (each pair once),
/// robot-target and robot-obstacle. Walls are not counted.
pub fn surface_contacts(world: &World) -> u32 {
    contact_split(world, &body_positions(world)).total()
}

/// Touching pairs of one step, by which body moved into which (C6.3): over
/// the step, the body that closed more of the distance along the line of
/// centres moved into the other. Robots against robots and obstacles need
/// no split (an obstacle never moves; either robot of a pair is a learner).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ContactSplit {
    pub robot_robot: u32,
    /// The robot closed in at least as far as the target (always so for a
    /// standing target).
    pub robot_into_target: u32,
    /// The target closed in further than the robot, by more than
    /// [`CONTACT_TOLERANCE`]: a moving or escaping target ran into it.
    pub target_into_robot: u32,
    pub robot_obstacle: u32,
}

impl ContactSplit {
    pub fn total(&self) -> u32 {
        self.robot_robot + self.robot_into_target + self.target_into_robot + self.robot_obstacle
    }

    fn add(&mut self, o: ContactSplit) {
        self.robot_robot += o.robot_robot;
        self.robot_into_target += o.robot_into_target;
        self.target_into_robot += o.target_into_robot;
        self.robot_obstacle += o.robot_obstacle;
    }
}

/// Robot positions, then the target's: the layout `contact_split` expects.
fn body_positions(world: &World) -> Vec<Pos2> {
    let mut out = Vec::new();
    store_positions(world, &mut out);
    out
}

/// [`body_positions`] into `out`, reusing its allocation (once per step).
fn store_positions(world: &World, out: &mut Vec<Pos2>) {
    let s = &world.state;
    out.clear();
    out.extend(s.robots.iter().map(|r| r.pos).chain(std::iter::once(s.target.pos)));
}

/// The touching pairs of `world` (as [`surface_contacts`] counts them),
/// split by mover, from the bodies' positions `before` the step (robots,
/// then the target).
pub fn contact_split(world: &World, before: &[Pos2]) -> ContactSplit {
    let s = &world.state;
    let touch = |p: Pos2, r: f64, q: Pos2, d: f64| (p - q).norm() - r - d <= CONTACT_TOLERANCE;
    let target_before = before[s.robots.len()];
    let mut split = ContactSplit::default();
    for (i, a) in s.robots.iter().enumerate() {
        split.robot_robot += s.robots[i + 1..].iter().filter(|b| touch(a.pos, a.radius, b.pos, b.radius)).count() as u32;
        if touch(a.pos, a.radius, s.target.pos, s.target.radius) {
            let n = (target_before - before[i]).try_normalize(0.0).unwrap_or_default();
            let robot_closing = (a.pos - before[i]).dot(&n);
            let target_closing = (target_before - s.target.pos).dot(&n);
            if target_closing > robot_closing + CONTACT_TOLERANCE {
                split.target_into_robot += 1;
            } else {
                split.robot_into_target += 1;
            }
        }
        split.robot_obstacle += s.obstacles.iter().filter(|o| touch(a.pos, a.radius, o.pos, o.radius)).count() as u32;
    }
    split
}

/// The angular gaps (rad) between consecutive robots around the target that
/// contain the target's direction of motion (ahead) and its opposite
/// (behind); `None` when the target moves slower than [`HEADING_MIN_SPEED`].
pub fn heading_gaps(world: &World, f: &FormationState) -> Option<(f64, f64)> {
    let v = world.state.target.vel;
    if v.norm() < HEADING_MIN_SPEED || f.robots.len() < 2 {
        return None;
    }
    let heading = wrap_2pi(angle(v));
    // Robot `i`'s arc runs counter-clockwise from phi_i over gap_ahead_i.
    let gap_containing = |angle: f64| {
        f.robots.iter().find(|r| wrap_2pi(angle - r.phi) < r.gap_ahead).map(|r| r.gap_ahead).unwrap_or(0.0)
    };
    Some((gap_containing(heading), gap_containing(wrap_2pi(heading + PI))))
}

/// The target's surface distance to the nearest obstacle surface, m.
pub fn target_obstacle_distance(world: &World) -> Option<f64> {
    let t = &world.state.target;
    world.state.obstacles.iter().map(|o| (t.pos - o.pos).norm() - t.radius - o.radius).reduce(f64::min)
}

/// Accumulates the measurements over one episode (steps 1.. after the
/// actions; step 0, the spawn, separately).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeProbe {
    /// Contacting pairs summed over steps 1..
    pub contacts: u32,
    /// Contacting pairs at step 0 (forced by the spawn; never counted above).
    pub spawn_contacts: u32,
    /// `contacts` by which body moved into which.
    pub split: ContactSplit,
    /// Body positions after the previous step (robots, then the target).
    before: Vec<Pos2>,
    gap_ahead_sum: f64,
    gap_behind_sum: f64,
    gap_steps: usize,
    obstacle_sum: f64,
    obstacle_steps: usize,
}

impl EpisodeProbe {
    /// Mean gaps ahead of and behind the target over the steps it moved.
    pub fn mean_gaps(&self) -> Option<(f64, f64)> {
        (self.gap_steps > 0).then(|| (self.gap_ahead_sum / self.gap_steps as f64, self.gap_behind_sum / self.gap_steps as f64))
    }

    /// Mean distance of the target to the nearest obstacle over the steps.
    pub fn mean_obstacle_distance(&self) -> Option<f64> {
        (self.obstacle_steps > 0).then(|| self.obstacle_sum / self.obstacle_steps as f64)
    }
}

impl EpisodeRecorder for EpisodeProbe {
    fn start(&mut self, world: &World, _f: &FormationState) {
        *self = EpisodeProbe { spawn_contacts: surface_contacts(world), before: body_positions(world), ..EpisodeProbe::default() };
    }

    fn step(&mut self, _step: usize, world: &World, f: &FormationState, _m: &[StepMetrics]) {
        let split = contact_split(world, &self.before);
        self.contacts += split.total();
        self.split.add(split);
        store_positions(world, &mut self.before);
        if let Some((a, b)) = heading_gaps(world, f) {
            self.gap_ahead_sum += a;
            self.gap_behind_sum += b;
            self.gap_steps += 1;
        }
        if let Some(d) = target_obstacle_distance(world) {
            self.obstacle_sum += d;
            self.obstacle_steps += 1;
        }
    }
}

/// Two recorders fed the same episode.
pub struct Both<'a, 'b>(pub &'a mut dyn EpisodeRecorder, pub &'b mut dyn EpisodeRecorder);

impl EpisodeRecorder for Both<'_, '_> {
    fn start(&mut self, world: &World, f: &FormationState) {
        self.0.start(world, f);
        self.1.start(world, f);
    }
    fn step(&mut self, step: usize, world: &World, f: &FormationState, m: &[StepMetrics]) {
        self.0.step(step, world, f, m);
        self.1.step(step, world, f, m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::measure;
    use crate::math::Vec2;
    use crate::spec::{Spec, TargetMotion};

    fn world_with(robots: &[(f64, f64)], target: (f64, f64), target_vel: (f64, f64)) -> (World, FormationState) {
        let mut spec = Spec::default();
        spec.world.robots = robots.len();
        spec.world.obstacles.count = 0;
        let mut w = World::new(&spec.world, &TargetMotion::Stationary, crate::rng::env_stream(1));
        w.reset().unwrap();
        for (b, &(x, y)) in w.state.robots.iter_mut().zip(robots) {
            b.pos = Pos2::new(x, y);
            b.vel = Vec2::zeros();
        }
        w.state.target.pos = Pos2::new(target.0, target.1);
        w.state.target.vel = Vec2::new(target_vel.0, target_vel.1);
        let mut f = FormationState::default();
        measure(&w.state, &spec.formation, &mut f);
        (w, f)
    }

    #[test]
    fn touching_surfaces_count_once_per_pair_and_near_misses_do_not() {
        // radii 0.05: robots 0 and 1 touch (centres 0.1 apart), robot 2 touches
        // the target, robot 3 misses it by 1 mm.
        let (w, _) = world_with(&[(0.5, 0.5), (0.6, 0.5), (0.1, 0.0), (-0.101, 0.0)], (0.0, 0.0), (0.0, 0.0));
        assert_eq!(surface_contacts(&w), 2);
        let (w, _) = world_with(&[(0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)], (0.0, 0.0), (0.0, 0.0));
        assert_eq!(surface_contacts(&w), 0);
    }

    #[test]
    fn a_contact_is_charged_to_the_body_that_closed_the_distance() {
        // Robot 0 touches robot 1, robot 2 touches the target (centres 0.1
        // apart, radii 0.05), robot 3 stands clear.
        let (w, _) = world_with(&[(0.5, 0.5), (0.6, 0.5), (0.1, 0.0), (-0.5, -0.5)], (0.0, 0.0), (0.0, 0.0));
        let now = body_positions(&w);
        let mut before = now.clone();
        // Robot 2 came 0.03 m toward the standing target.
        before[2] = Pos2::new(0.13, 0.0);
        let s = contact_split(&w, &before);
        assert_eq!(s, ContactSplit { robot_robot: 1, robot_into_target: 1, target_into_robot: 0, robot_obstacle: 0 });
        assert_eq!(s.total(), surface_contacts(&w));
        // The target came 0.03 m toward robot 2, which moved 0.01 m toward it.
        before[2] = Pos2::new(0.11, 0.0);
        before[4] = Pos2::new(-0.03, 0.0);
        assert_eq!(contact_split(&w, &before).target_into_robot, 1);
        // Both closed the same distance: the robot is charged.
        before[2] = Pos2::new(0.115, 0.0);
        before[4] = Pos2::new(-0.015, 0.0);
        assert_eq!(contact_split(&w, &before).robot_into_target, 1);
    }

    #[test]
    fn the_probe_splits_every_contact_it_counts() {
        let (w, f) = world_with(&[(0.5, 0.5), (0.6, 0.5), (0.1, 0.0)], (0.0, 0.0), (0.0, 0.0));
        let mut p = EpisodeProbe::default();
        p.start(&w, &f);
        for step in 1..=3 {
            p.step(step, &w, &f, &[]);
        }
        assert_eq!(p.contacts, 6);
        assert_eq!(p.split, ContactSplit { robot_robot: 3, robot_into_target: 3, target_into_robot: 0, robot_obstacle: 0 });
    }

    #[test]
    fn the_gap_ahead_is_the_one_the_target_moves_into() {
        // Robots at 0, 90 and 180 degrees: gaps 90, 90 and 180 degrees. A
        // target moving toward -y (270 deg) heads into the 180-degree gap;
        // behind it (90 deg) lies the boundary between two 90-degree gaps.
        let (w, f) = world_with(&[(0.25, 0.0), (0.0, 0.25), (-0.25, 0.0)], (0.0, 0.0), (0.0, -0.2));
        let (ahead, behind) = heading_gaps(&w, &f).unwrap();
        assert!((ahead - PI).abs() < 1e-9, "{ahead}");
        assert!((behind - PI / 2.0).abs() < 1e-9, "{behind}");
        // Moving toward +y the other way round.
        let (w, f) = world_with(&[(0.25, 0.0), (0.0, 0.25), (-0.25, 0.0)], (0.0, 0.0), (0.01, 0.2));
        let (ahead, behind) = heading_gaps(&w, &f).unwrap();
        assert!((ahead - PI / 2.0).abs() < 1e-9 && (behind - PI).abs() < 1e-9, "{ahead} {behind}");
        let (w, f) = world_with(&[(0.25, 0.0), (0.0, 0.25), (-0.25, 0.0)], (0.0, 0.0), (0.0, 0.001));
        assert_eq!(heading_gaps(&w, &f), None, "a (nearly) standing target has no heading");
    }
}
