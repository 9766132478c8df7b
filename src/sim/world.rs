//! The world: state as plain data, and `World::step` orchestrating dynamics,
//! target motion and collisions.

use super::{
    integrate, path_pose, resolve_contacts, safe_overlap, spawn_layout, Body, Obstacle, RandomVelocityDriver, SpawnError,
};
use crate::math::{Pos2, Vec2};
use crate::rng::Stream;
use crate::spec::{TargetMotion, WorldSpec};

/// Everything that changes during an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldState {
    pub robots: Vec<Body>,
    pub target: Body,
    pub obstacles: Vec<Obstacle>,
    /// Simulated time since the episode start, s.
    pub time: f64,
}

/// Which body a contact query is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Who {
    Robot(usize),
    Target,
}

pub struct World {
    spec: WorldSpec,
    motion: TargetMotion,
    substeps: usize,
    /// The environment stream: layouts and random target motion.
    env: Stream,
    driver: Option<RandomVelocityDriver>,
    pub state: WorldState,
    scratch: Vec<Body>,
}

impl World {
    /// A world with an empty state; call [`World::reset`] before stepping.
    pub fn new(spec: &WorldSpec, motion: &TargetMotion, env: Stream) -> Self {
        let driver = match *motion {
            TargetMotion::RandomVelocity { resample_every } => Some(RandomVelocityDriver::new(resample_every)),
            _ => None,
        };
        let blank = Body { pos: Pos2::origin(), vel: Vec2::zeros(), radius: 0.0, safe_radius: 0.0, mass: 1.0 };
        World {
            substeps: substeps_for(spec, motion),
            spec: spec.clone(),
            motion: motion.clone(),
            env,
            driver,
            state: WorldState { robots: Vec::new(), target: blank, obstacles: Vec::new(), time: 0.0 },
            scratch: Vec::with_capacity(spec.robots + 1),
        }
    }

    pub fn spec(&self) -> &WorldSpec {
        &self.spec
    }

    /// The environment stream (checkpoints save its position; the world's
    /// other state is rebuilt by every [`reset`](Self::reset)).
    pub fn env_stream(&self) -> &Stream {
        &self.env
    }

    pub fn env_stream_mut(&mut self) -> &mut Stream {
        &mut self.env
    }

    pub fn motion(&self) -> &TargetMotion {
        &self.motion
    }

    /// The driver of a `RandomVelocity` target (what it tracks, for how
    /// long); `None` for other motions.
    pub fn driver(&self) -> Option<&RandomVelocityDriver> {
        self.driver.as_ref()
    }

    /// Integration sub-steps per time step.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Half the arena side, m.
    pub fn half(&self) -> f64 {
        self.spec.arena_size / 2.0
    }

    /// Starts a new episode with a fresh random layout.
    pub fn reset(&mut self) -> Result<(), SpawnError> {
        let start = path_pose(&self.motion, 0.0);
        let layout = spawn_layout(&self.spec, start.map(|p| p.0), &mut self.env)?;
        let r = &self.spec.robot;
        let t = &self.spec.target;
        let target_mass = match self.motion {
            TargetMotion::RandomVelocity { .. } | TargetMotion::Learned => t.mass,
            _ => f64::INFINITY,
        };
        self.state.robots.clear();
        self.state.robots.extend(layout.robots.iter().map(|&pos| Body {
            pos,
            vel: Vec2::zeros(),
            radius: r.radius,
            safe_radius: r.safe_radius,
            mass: r.mass,
        }));
        self.state.target = Body {
            pos: layout.target,
            vel: start.map(|p| p.1).unwrap_or_default(),
            radius: t.radius,
            safe_radius: t.safe_radius,
            mass: target_mass,
        };
        self.state.obstacles = layout.obstacles;
        self.state.time = 0.0;
        if let Some(d) = self.driver.as_mut() {
            d.reset();
        }
        Ok(())
    }

    /// Advances one time step. `robot_accels[i]` is robot i's commanded
    /// acceleration (m/s^2, clamped to a_max); `target_accel` is used only
    /// when the target is learned.
    pub fn step(&mut self, robot_accels: &[Vec2], target_accel: Vec2) {
        assert_eq!(robot_accels.len(), self.state.robots.len(), "one acceleration per robot");
        let dt = self.spec.dt;
        let target_cmd = match self.motion {
            TargetMotion::Learned => target_accel,
            TargetMotion::RandomVelocity { .. } => {
                let t = &self.state.target;
                let half = self.half();
                self.driver.as_mut().expect("driver exists for RandomVelocity").accel(t.pos, t.vel, &self.spec.target, half, dt, &mut self.env)
            }
            _ => Vec2::zeros(),
        };
        let h = dt / self.substeps as f64;
        let t0 = self.state.time;
        for k in 0..self.substeps {
            for (b, &a) in self.state.robots.iter_mut().zip(robot_accels) {
                integrate(b, a, &self.spec.robot, h);
            }
            let time = t0 + h * (k + 1) as f64;
            match path_pose(&self.motion, time) {
                Some((p, v)) => {
                    self.state.target.pos = p;
                    self.state.target.vel = v;
                }
                None if self.state.target.mass.is_finite() => {
                    integrate(&mut self.state.target, target_cmd, &self.spec.target, h);
                }
                None => {}
            }
            self.resolve();
        }
        self.state.time = t0 + dt;
    }

    fn resolve(&mut self) {
        self.scratch.clear();
        self.scratch.extend_from_slice(&self.state.robots);
        self.scratch.push(self.state.target);
        let half = self.half();
        resolve_contacts(&mut self.scratch, &self.state.obstacles, half);
        let n = self.state.robots.len();
        self.state.robots.copy_from_slice(&self.scratch[..n]);
        self.state.target = self.scratch[n];
    }

    /// Overlaps `D_i + D_k - |p_i - p_k| >= 0` of `who` with every other
    /// body and obstacle (eq. 16); their count is this step's collision_counter.
    pub fn contacts(&self, who: Who) -> impl Iterator<Item = f64> + '_ {
        self.contact_partners(who).map(|(_, overlap)| overlap)
    }

    /// The same contacts as [`World::contacts`], each with the centre of the
    /// body or obstacle touched: a replay draws exactly what was counted.
    pub fn contact_partners(&self, who: Who) -> impl Iterator<Item = (Pos2, f64)> + '_ {
        let s = &self.state;
        let me = match who {
            Who::Robot(i) => s.robots[i],
            Who::Target => s.target,
        };
        let robots = s.robots.iter().enumerate().filter(move |(j, _)| who != Who::Robot(*j)).map(|(_, b)| (b.pos, b.safe_radius));
        let target = (who != Who::Target).then_some((s.target.pos, s.target.safe_radius));
        let obstacles = s.obstacles.iter().map(|o| (o.pos, o.safe_radius));
        robots
            .chain(target)
            .chain(obstacles)
            .map(move |(p, d)| (p, safe_overlap(me.pos, me.safe_radius, p, d)))
            .filter(|&(_, o)| o >= 0.0)
    }
}

/// Integration sub-steps per time step: `world.substeps`, or (when 0) enough
/// that two bodies approaching head-on at top speed close at most half the
/// smallest body radius per sub-step.
pub fn substeps_for(spec: &WorldSpec, motion: &TargetMotion) -> usize {
    if spec.substeps > 0 {
        return spec.substeps;
    }
    let target_speed = super::target_motion::top_speed(motion, spec.target.max_speed);
    let fastest = spec.robot.max_speed.max(target_speed);
    let r_min = spec.robot.radius.min(spec.target.radius).min(spec.obstacles.radius_min);
    let n = libm::ceil(2.0 * fastest * spec.dt / (0.5 * r_min));
    // `as` saturates: an absurd spec gives usize::MAX, which validation rejects.
    if n.is_finite() { (n as usize).max(1) } else { usize::MAX }
}
