//! The global state of a task as one float32 vector, for centralised
//! critics (PettingZoo's `state()`/`state_space`). It holds everything the
//! next step depends on besides the actions: every body's position and
//! velocity, the obstacles, the episode's progress towards truncation, and
//! the target's motion phase where it has one. Units are the
//! observations' (positions over half the arena side, velocities over the
//! robot's top speed), and so are the bounds: the simulator keeps every
//! centre in the arena and every body under its top speed (a target that
//! never moves is bounded as a robot, so that no entry's range is empty).
//!
//! Layout, for `n` robots and `m` obstacles:
//!
//! | entries | what |
//! |---|---|
//! | `4i .. 4i+3` | robot `i`: position x, y, velocity x, y |
//! | `4n .. 4n+3` | target: position x, y, velocity x, y |
//! | `4n+4+3k ..` | obstacle `k` (spawn order): position x, y, radius |
//! | `4n+4+3m` | steps taken / steps of the episode, in [0, 1] |
//! | then | `Circle`, `FigureEight`: cos, sin of 2 pi t / period; `RandomVelocity`: the velocity the target tracks (x, y) and the steps before its next draw / `resample_every`; nothing for `Stationary` and `Learned` |

use encircle::env::Env;
use encircle::math::{cos, sin, Vec2, TAU};
use encircle::spec::{Spec, TargetMotion};

/// Relative margin of the bounds: an entry at its bound rounded to f32
/// (as the observations' bounds allow).
const MARGIN: f64 = 1e-4;

fn bound(x: f64) -> f32 {
    (x * (1.0 + MARGIN)) as f32
}

/// Entries after the obstacles: progress, then the motion phase.
fn motion_dims(motion: &TargetMotion) -> usize {
    match motion {
        TargetMotion::Circle { .. } | TargetMotion::FigureEight { .. } => 2,
        TargetMotion::RandomVelocity { .. } => 3,
        TargetMotion::Stationary | TargetMotion::Learned => 0,
    }
}

pub fn state_dim(spec: &Spec, motion: &TargetMotion) -> usize {
    4 * spec.world.robots + 4 + 3 * spec.world.obstacles.count + 1 + motion_dims(motion)
}

/// `(low, high)` of every entry.
pub fn state_bounds(spec: &Spec, motion: &TargetMotion) -> (Vec<f32>, Vec<f32>) {
    let w = &spec.world;
    let (half, v) = (w.arena_size / 2.0, w.robot.max_speed);
    // A target that never moves gets the robots' bound: no entry's range
    // is a single point.
    let top = encircle::sim::top_speed(motion, w.target.max_speed) / v;
    let target = if top > 0.0 { top } else { 1.0 };
    let mut high = Vec::with_capacity(state_dim(spec, motion));
    for _ in 0..w.robots {
        high.extend([bound(1.0), bound(1.0), bound(1.0), bound(1.0)]);
    }
    high.extend([bound(1.0), bound(1.0), bound(target), bound(target)]);
    for _ in 0..w.obstacles.count {
        high.extend([bound(1.0), bound(1.0), bound(w.obstacles.radius_max / half)]);
    }
    high.push(1.0);
    let mut low: Vec<f32> = high.iter().map(|h| -h).collect();
    // Radii and progress are never negative.
    for k in 0..w.obstacles.count {
        low[4 * w.robots + 4 + 3 * k + 2] = 0.0;
    }
    low[high.len() - 1] = 0.0;
    match motion {
        TargetMotion::Circle { .. } | TargetMotion::FigureEight { .. } => {
            high.extend([1.0, 1.0]);
            low.extend([-1.0, -1.0]);
        }
        TargetMotion::RandomVelocity { .. } => {
            high.extend([bound(target), bound(target), 1.0]);
            low.extend([-bound(target), -bound(target), 0.0]);
        }
        TargetMotion::Stationary | TargetMotion::Learned => {}
    }
    (low, high)
}

/// The state of `env` (on `motion`) into `out`, cleared first.
pub fn global_state(env: &Env<'static>, motion: &TargetMotion, out: &mut Vec<f32>) {
    let spec = env.spec();
    let s = &env.world().state;
    let (half, v) = (spec.world.arena_size / 2.0, spec.world.robot.max_speed);
    out.clear();
    for b in s.robots.iter().chain(std::iter::once(&s.target)) {
        out.extend([(b.pos.x / half) as f32, (b.pos.y / half) as f32, (b.vel.x / v) as f32, (b.vel.y / v) as f32]);
    }
    for k in 0..spec.world.obstacles.count {
        // A layout always has `count` obstacles; zeros keep the length if not.
        match s.obstacles.get(k) {
            Some(o) => out.extend([(o.pos.x / half) as f32, (o.pos.y / half) as f32, (o.radius / half) as f32]),
            None => out.extend([0.0; 3]),
        }
    }
    out.push((env.steps_taken() as f64 / env.max_steps().max(1) as f64).min(1.0) as f32);
    match *motion {
        TargetMotion::Circle { period, .. } | TargetMotion::FigureEight { period, .. } => {
            let a = TAU * s.time / period;
            out.extend([cos(a) as f32, sin(a) as f32]);
        }
        TargetMotion::RandomVelocity { resample_every } => {
            let (desired, left) = env.world().driver().map_or((Vec2::zeros(), 0), |d| (d.desired(), d.steps_left()));
            out.extend([(desired.x / v) as f32, (desired.y / v) as f32, (left as f64 / resample_every.max(1) as f64) as f32]);
        }
        TargetMotion::Stationary | TargetMotion::Learned => {}
    }
}
