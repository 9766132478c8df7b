//! Random initial layouts ("Randomly Initial Position", Table 1).

use super::Obstacle;
use crate::math::{from_angle, Pos2, TAU};
use crate::rng::{uniform, Stream};
use crate::spec::WorldSpec;

/// Initial positions of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub target: Pos2,
    pub robots: Vec<Pos2>,
    pub obstacles: Vec<Obstacle>,
}

/// No layout satisfying the spawn rules was found.
#[derive(Debug, thiserror::Error)]
#[error("no valid initial layout after {attempts} draws: {what} does not fit (check world.spawn and world.obstacles)")]
pub struct SpawnError {
    pub attempts: usize,
    pub what: String,
}

const MAX_DRAWS: usize = 20_000;

/// Draws a layout: the target in the central square, obstacles anywhere that
/// leaves a robot-sized gap to walls and to each other, robots around the
/// target; every pair keeps `spawn.clearance` free space.
/// `target_at` fixes the target's start (scripted paths start on the path).
pub fn spawn_layout(w: &WorldSpec, target_at: Option<Pos2>, rng: &mut Stream) -> Result<Layout, SpawnError> {
    let half = w.arena_size / 2.0;
    let sp = &w.spawn;
    let tw = sp.target_half_width;
    let drawn = Pos2::new(uniform(rng, -tw, tw), uniform(rng, -tw, tw));
    let target = target_at.unwrap_or(drawn);
    let gap = 2.0 * w.robot.radius + sp.clearance;

    let mut obstacles: Vec<Obstacle> = Vec::with_capacity(w.obstacles.count);
    for k in 0..w.obstacles.count {
        let radius = if w.obstacles.radius_max > w.obstacles.radius_min {
            uniform(rng, w.obstacles.radius_min, w.obstacles.radius_max)
        } else {
            w.obstacles.radius_min
        };
        let lim = half - radius - gap;
        let placed = place(rng, &format!("obstacle {k}"), |rng| {
            let p = Pos2::new(uniform(rng, -lim, lim), uniform(rng, -lim, lim));
            let ok = (p - target).norm() >= w.obstacles.min_distance_to_target.max(radius + w.target.radius + gap)
                && obstacles.iter().all(|o| (p - o.pos).norm() >= o.radius + radius + gap);
            ok.then_some(p)
        })?;
        obstacles.push(Obstacle { pos: placed, radius, safe_radius: radius + w.obstacles.safe_margin });
    }

    let mut robots: Vec<Pos2> = Vec::with_capacity(w.robots);
    let lim = half - w.robot.radius;
    for i in 0..w.robots {
        let p = place(rng, &format!("robot {i}"), |rng| {
            let d = uniform(rng, sp.robot_distance_min, sp.robot_distance_max);
            let a = uniform(rng, 0.0, TAU);
            let p = target + from_angle(a) * d;
            let ok = p.x.abs() <= lim
                && p.y.abs() <= lim
                && (p - target).norm() >= w.robot.radius + w.target.radius + sp.clearance
                && robots.iter().all(|q| (p - *q).norm() >= 2.0 * w.robot.radius + sp.clearance)
                && obstacles.iter().all(|o| (p - o.pos).norm() >= o.radius + w.robot.radius + sp.clearance);
            ok.then_some(p)
        })?;
        robots.push(p);
    }
    Ok(Layout { target, robots, obstacles })
}

fn place(rng: &mut Stream, what: &str, mut try_once: impl FnMut(&mut Stream) -> Option<Pos2>) -> Result<Pos2, SpawnError> {
    for _ in 0..MAX_DRAWS {
        if let Some(p) = try_once(rng) {
            return Ok(p);
        }
    }
    Err(SpawnError { attempts: MAX_DRAWS, what: what.to_string() })
}
