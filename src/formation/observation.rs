//! Local observations (Sections 3.2 and 5: "each robot can observe the
//! position and speed of the target, but can only observe the position and
//! speed of adjacent robots in the formation"; obstacle positions are global
//! knowledge).
//!
//! Robot i's observation, f32, world-aligned axes (actions are world-frame
//! accelerations), positions relative to robot i scaled by `pos` (half the
//! arena) and velocities by `vel` (the robot's max speed):
//!
//! | index | content |
//! |---|---|
//! | 0-1 | target position - own position |
//! | 2-3 | target velocity - own velocity |
//! | 4-5 | own velocity |
//! | 6-7 | own position (the walls) |
//! | 8-11 | clockwise neighbour: relative position, relative velocity |
//! | 12-15 | counter-clockwise neighbour: relative position, relative velocity |
//! | 16-18 | e_rho / rho*, e_phi / pi, e_omega / omega*, each clipped to [-5, 5] |
//! | 19+3k.. | k-th nearest obstacle: relative position, surface gap / pos |
//!
//! Entries 16-18 are functions of entries 0-15 (computed, not extra
//! information); they spare the network from learning atan2. Never the other
//! robots.
//!
//! The Sim III target's observation: own position, own velocity, then each
//! robot's relative position and velocity (robot index order), then the
//! obstacles as above: `4 + 4 n + 3 m` values.

use super::FormationState;
use crate::math::{Pos2, Vec2, PI};
use crate::sim::WorldState;
use crate::spec::FormationSpec;

/// Scales that bring observation entries to order one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObsScale {
    /// Position scale, m (half the arena side).
    pub pos: f64,
    /// Velocity scale, m/s (the robot max speed).
    pub vel: f64,
}

pub fn robot_obs_dim(obstacles: usize) -> usize {
    19 + 3 * obstacles
}

pub fn target_obs_dim(robots: usize, obstacles: usize) -> usize {
    4 + 4 * robots + 3 * obstacles
}

/// Relative margin on [`robot_obs_bounds`] and [`target_obs_bounds`]: the
/// f64 to f32 rounding of an entry at its bound.
const BOUND_MARGIN: f64 = 1e-4;

fn bound(x: f64) -> f32 {
    (x * (1.0 + BOUND_MARGIN)) as f32
}

/// Per-entry bounds `|x| <= b` of a robot's observation (the layout in the
/// module doc), for observation spaces. They follow from invariants the
/// simulator keeps: every centre stays in the arena (relative positions
/// within 2, own position within 1, obstacle gaps within 2 sqrt 2, in units
/// of half the arena), no body exceeds its top speed (the robot's is the
/// velocity unit; `target_speed` is the target's, m/s), and the errors are
/// clipped to 5.
pub fn robot_obs_bounds(obstacles: usize, target_speed: f64, sc: ObsScale) -> Vec<f32> {
    let rel_target = 1.0 + target_speed / sc.vel;
    let mut b = vec![bound(2.0), bound(2.0), bound(rel_target), bound(rel_target), bound(1.0), bound(1.0), bound(1.0), bound(1.0)];
    b.extend([bound(2.0); 8]);
    b.extend([5.0f32; 3]);
    push_obstacle_bounds(obstacles, &mut b);
    b
}

/// [`robot_obs_bounds`] for the learned target's observation.
pub fn target_obs_bounds(robots: usize, obstacles: usize, target_speed: f64, sc: ObsScale) -> Vec<f32> {
    let own = target_speed / sc.vel;
    let rel = 1.0 + own;
    let mut b = vec![bound(1.0), bound(1.0), bound(own), bound(own)];
    for _ in 0..robots {
        b.extend([bound(2.0), bound(2.0), bound(rel), bound(rel)]);
    }
    push_obstacle_bounds(obstacles, &mut b);
    b
}

fn push_obstacle_bounds(obstacles: usize, b: &mut Vec<f32>) {
    for _ in 0..obstacles {
        b.extend([bound(2.0), bound(2.0), bound(2.0 * std::f64::consts::SQRT_2)]);
    }
}

fn push2(out: &mut [f32], at: &mut usize, v: Vec2, scale: f64) {
    out[*at] = (v.x / scale) as f32;
    out[*at + 1] = (v.y / scale) as f32;
    *at += 2;
}

fn clip5(x: f64) -> f32 {
    x.clamp(-5.0, 5.0) as f32
}

/// Writes the obstacles nearest to `me` first (ties by index).
fn push_obstacles(s: &WorldState, me: Pos2, my_radius: f64, sc: ObsScale, out: &mut [f32], at: &mut usize) {
    let m = s.obstacles.len();
    // Each distance once (a square root), not once per comparison; the
    // keys are distinct (ties go by index), so any sort gives this order.
    let mut order = [(0.0f64, 0usize); 64];
    for (k, o) in s.obstacles.iter().enumerate() {
        order[k] = ((o.pos - me).norm(), k);
    }
    order[..m].sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for &(dist, k) in &order[..m] {
        let o = &s.obstacles[k];
        push2(out, at, o.pos - me, sc.pos);
        out[*at] = ((dist - o.radius - my_radius) / sc.pos) as f32;
        *at += 1;
    }
}

/// Robot i's local observation into `out` (length [`robot_obs_dim`]).
pub fn robot_observation(s: &WorldState, f: &FormationState, spec: &FormationSpec, i: usize, sc: ObsScale, out: &mut [f32]) {
    debug_assert_eq!(out.len(), robot_obs_dim(s.obstacles.len()));
    let me = &s.robots[i];
    let p = &f.robots[i];
    let mut at = 0;
    push2(out, &mut at, s.target.pos - me.pos, sc.pos);
    push2(out, &mut at, s.target.vel - me.vel, sc.vel);
    push2(out, &mut at, me.vel, sc.vel);
    push2(out, &mut at, me.pos.coords, sc.pos);
    for nb in [p.pred, p.succ] {
        let b = &s.robots[nb];
        push2(out, &mut at, b.pos - me.pos, sc.pos);
        push2(out, &mut at, b.vel - me.vel, sc.vel);
    }
    out[at] = clip5(p.e_rho / spec.rho_star);
    out[at + 1] = clip5(p.e_phi / PI);
    out[at + 2] = clip5(p.e_omega / spec.omega_star);
    at += 3;
    push_obstacles(s, me.pos, me.radius, sc, out, &mut at);
}

/// The learned target's observation into `out` (length [`target_obs_dim`]).
pub fn target_observation(s: &WorldState, sc: ObsScale, out: &mut [f32]) {
    debug_assert_eq!(out.len(), target_obs_dim(s.robots.len(), s.obstacles.len()));
    let t = &s.target;
    let mut at = 0;
    push2(out, &mut at, t.pos.coords, sc.pos);
    push2(out, &mut at, t.vel, sc.vel);
    for b in &s.robots {
        push2(out, &mut at, b.pos - t.pos, sc.pos);
        push2(out, &mut at, b.vel - t.vel, sc.vel);
    }
    push_obstacles(s, t.pos, t.radius, sc, out, &mut at);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::measure;
    use crate::sim::{Body, Obstacle};

    fn body(x: f64, y: f64) -> Body {
        Body { pos: Pos2::new(x, y), vel: Vec2::zeros(), radius: 0.05, safe_radius: 0.1, mass: 1.0 }
    }

    #[test]
    fn observation_holds_target_neighbours_and_sorted_obstacles_only() {
        let s = WorldState {
            robots: vec![body(0.25, 0.0), body(0.0, 0.25), body(-0.25, 0.0), body(0.0, -0.25)],
            target: body(0.0, 0.0),
            obstacles: vec![
                Obstacle { pos: Pos2::new(0.9, 0.9), radius: 0.05, safe_radius: 0.1 },
                Obstacle { pos: Pos2::new(0.5, 0.0), radius: 0.06, safe_radius: 0.11 },
            ],
            time: 0.0,
        };
        let spec = FormationSpec::default();
        let mut f = FormationState::default();
        measure(&s, &spec, &mut f);
        let sc = ObsScale { pos: 1.0, vel: 0.5 };
        let mut o = vec![0.0f32; robot_obs_dim(2)];
        robot_observation(&s, &f, &spec, 0, sc, &mut o);
        assert_eq!(&o[0..2], &[-0.25, 0.0]);
        // clockwise neighbour of robot 0 (phi = 0) is robot 3 (phi = 3 pi / 2)
        assert_eq!(&o[8..10], &[-0.25, -0.25]);
        assert_eq!(&o[12..14], &[-0.25, 0.25]);
        // nearest obstacle first: (0.5, 0) at 0.25 m, surface gap 0.25 - 0.06 - 0.05
        assert_eq!(&o[19..21], &[0.25, 0.0]);
        assert!((o[21] - 0.14).abs() < 1e-6);
        // the opposite robot (index 2) appears nowhere
        assert!(!o.windows(2).any(|w| w == [-0.5, 0.0]));
        let mut t = vec![0.0f32; target_obs_dim(4, 2)];
        target_observation(&s, sc, &mut t);
        assert_eq!(&t[4..6], &[0.25, 0.0]);
    }
}
